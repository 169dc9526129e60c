# Each area registers its tests in its own fragment, tests/<area>.cmake, with svo_test().
#   svo_test(NAME test_foo SOURCES test_foo.c LIBS svo_formats [ARGS ...] [TIMEOUT s])
function(svo_test)
  cmake_parse_arguments(T "" "NAME;TIMEOUT" "SOURCES;LIBS;ARGS;LABELS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} svo_testutil m)
  add_test(NAME ${T_NAME} COMMAND ${T_NAME} ${T_ARGS} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  # Exit code 77 means "skipped" (for example ../shared/testdata absent).
  set_tests_properties(${T_NAME} PROPERTIES TIMEOUT ${T_TIMEOUT} SKIP_RETURN_CODE 77
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  if(T_LABELS)
    set_tests_properties(${T_NAME} PROPERTIES LABELS "${T_LABELS}")
  endif()
endfunction()

add_library(svo_testutil STATIC testutil.c)
target_include_directories(svo_testutil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# The test oracles: independent computations the code under test is compared with. The
# reference pack (svo_reference.h) is the thesis's naive build, which svo_build's array
# must equal (test_pack); svo-pack-reference (tools/bench) times it.
add_library(svo_reference STATIC oracles/svo_reference.c)
target_include_directories(svo_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/oracles)
target_link_libraries(svo_reference PUBLIC svo_formats m)
# The images the references compare, read back, and svo-view's camera and the slab test in
# double (svo-accuracy and the viewer's tests).
if(SVO_WITH_VIEWER)
  add_library(svo_oracle STATIC oracles/svo_oracle_image.c oracles/svo_oracle_ray.c)
  target_include_directories(svo_oracle PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/oracles)
  find_package(PNG REQUIRED)
  target_link_libraries(svo_oracle PUBLIC PNG::PNG m)
  # The viewer's tests read its images back and cast its rays with the oracles;
  # testutil_oracle.c keeps testutil.h's names for them.
  target_sources(svo_testutil PRIVATE testutil_oracle.c)
  target_link_libraries(svo_testutil PUBLIC svo_oracle)
endif()

file(GLOB SVO_TEST_FRAGMENTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
list(SORT SVO_TEST_FRAGMENTS)
foreach(fragment ${SVO_TEST_FRAGMENTS})
  get_filename_component(area ${fragment} NAME_WE)
  if((area STREQUAL "vdb" AND NOT SVO_WITH_VDB) OR (area STREQUAL "view" AND NOT SVO_WITH_VIEWER))
    continue()
  endif()
  include(${fragment})
endforeach()
