# Numerical stability at the extremes (tests/test_stability.c): exact rays through the C and
# the GLSL build of shaders/svo_traverse.h against a double-precision reference, and svo-view
# frames. `gl` needs headless OpenGL 4.3 (llvmpipe through EGL in CI); it fails without it
# unless SVO_TEST_ALLOW_NO_GL=1, which turns that into a skip.
if(TARGET svo_view)
  svo_test(NAME test_stability SOURCES test_stability.c LIBS svo_view ARGS cpu
           TIMEOUT 300 LABELS stability)
  foreach(what gl depth)
    add_test(NAME test_stability_${what} COMMAND test_stability ${what}
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(test_stability_${what} PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
      LABELS stability
      ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  endforeach()
  add_dependencies(test_stability svo-view svo-pack)
endif()
