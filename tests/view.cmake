# svo-view (runtime/, shaders/): one executable, one ctest per area so they run in parallel.
# The GL ones need headless OpenGL 4.3 (Mesa's llvmpipe through EGL in CI); they fail
# without it unless SVO_TEST_ALLOW_NO_GL=1, which turns that into a skip.
if(TARGET svo_view)
  svo_test(NAME test_view SOURCES test_view.c LIBS svo_view svo_octree ARGS traverse
           TIMEOUT 300 LABELS view)
  foreach(what cpu cull units octree texture agree image frame hostile options limits chunks)
    add_test(NAME test_view_${what} COMMAND test_view ${what}
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(test_view_${what} PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS view
      ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  endforeach()
  # The binary under test must be built before these run.
  add_dependencies(test_view svo-view)
endif()
# The traversal headers alone (no runtime): every traversal against an exact double walk.
svo_test(NAME test_traverse_header SOURCES test_traverse_header.c LIBS svo_formats LABELS view)
target_include_directories(test_traverse_header PRIVATE ${PROJECT_SOURCE_DIR}/shaders)
if(TARGET svo_view)
  # Issue 15: scatter lighting against the old formula, closed forms, the GPU, the reference.
  svo_test(NAME test_lighting SOURCES test_lighting.c LIBS svo_view svo_octree ARGS absorb
           TIMEOUT 300 LABELS view)
  foreach(what energy slab finite agree reference options)
    add_test(NAME test_lighting_${what} COMMAND test_lighting ${what}
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(test_lighting_${what} PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS view
      ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  endforeach()
  add_dependencies(test_lighting svo-view)
  if(TARGET svo-accuracy)
    add_dependencies(test_lighting svo-accuracy)
  endif()
  # The window (GLFW) on an X server in memory, driven by SVO_VIEW_KEYS (skipped without
  # xvfb-run, which tools/dev setup test installs).
  add_test(NAME test_window COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_window.sh)
  set(SVO_WINDOW_PRELOAD "")
  if(SVO_SANITIZE)
    # Mesa's GLX driver loses a static list when it is unloaded: tests/sanitize/keep_modules.c.
    add_library(svo_keep_modules MODULE ${CMAKE_CURRENT_SOURCE_DIR}/sanitize/keep_modules.c)
    target_compile_options(svo_keep_modules PRIVATE -fno-sanitize=all)
    target_link_options(svo_keep_modules PRIVATE -fno-sanitize=all)
    add_dependencies(svo-view svo_keep_modules)
    set(SVO_WINDOW_PRELOAD $<TARGET_FILE:svo_keep_modules>)
  endif()
  set_tests_properties(test_window PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77 LABELS view
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR};SVO_WINDOW_PRELOAD=${SVO_WINDOW_PRELOAD}")
endif()
# Issue 16's level of detail (svo-view --lod) against supersampled references.
if(TARGET svo_view AND TARGET svo-accuracy)
  add_test(NAME test_lod COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_lod.sh)
  set_tests_properties(test_lod PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS view
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
