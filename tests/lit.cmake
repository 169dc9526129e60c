# Issue 15: the lit image's independent reference (svo-accuracy lit) against closed forms,
# an awk quadrature and its own invariants, on volumes written by the tests' own encoder.
if(TARGET svo-accuracy)
  add_executable(lit_fixture lit_fixture.c)
  target_link_libraries(lit_fixture PRIVATE svo_formats svo_testutil)
  add_test(NAME test_lit_reference COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_lit_reference.sh)
  set_tests_properties(test_lit_reference PROPERTIES TIMEOUT 300 LABELS view
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
# Issue 15's shadow cache (--shadows cache): test_lighting's cache part (the executable and
# its other parts: view.cmake).
if(TARGET svo_view)
  add_test(NAME test_lighting_cache COMMAND test_lighting cache
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(test_lighting_cache PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS view
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
