# The OpenVDB bridge (formats/vdb). Only when the bridge is part of the build.
if(TARGET svo_vdb)
  svo_test(NAME test_vdb SOURCES test_vdb.cpp LIBS svo_vdb_openvdb LABELS vdb TIMEOUT 300)
  # Issue 17: forged files, the sandbox's hooks and limits, a lying child, and the same
  # volumes with and without the sandbox (the shared real files too, when present).
  svo_test(NAME test_vdb_sandbox SOURCES test_vdb_sandbox.cpp LIBS svo_vdb_openvdb LABELS vdb
           TIMEOUT 300)
  # It forges the sandbox's replies with the formats room's own encoder (internal/svo_io.h)
  # and calls the bridge's hooks (formats/vdb/internal/svo_vdb_internal.h).
  target_include_directories(test_vdb_sandbox PRIVATE ${SVO_FORMATS_INTERNAL_DIR} ${SVO_VDB_INTERNAL_DIR})
  if(SVO_SANITIZE)
    target_compile_definitions(test_vdb_sandbox PRIVATE SVO_SANITIZE_BUILD)
  endif()
  # The OpenVDB module loaded only where a .vdb is decoded (a C program, as the tools are).
  svo_test(NAME test_vdb_module SOURCES test_vdb_module.c LIBS svo_vdb LABELS vdb)
  # The real files of ../shared/testdata/vdb (exit 77, skipped, when the folder is absent).
  add_test(NAME test_vdb_real COMMAND test_vdb --real WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(test_vdb_real PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS vdb
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  # svo-gen --import / -o .vdb and svo-pack IN.vdb, checked with OpenVDB's vdb_print.
  add_test(NAME test_import_cli COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_import_cli.sh)
  set_tests_properties(test_import_cli PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS vdb
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
# Issue 12's placement contract: grids built with the OpenVDB API (rotated, anisotropic,
# sheared, tiles, far from the origin, depth 16, --up), packed and rendered by the tools,
# every pixel's tau against a double reference. The GL one fails without headless GL 4.3
# unless SVO_TEST_ALLOW_NO_GL=1, which turns that into a skip (exit 77).
if(TARGET svo_vdb AND TARGET svo-view)
  add_executable(test_placement test_placement.cpp)
  # The shadow case reads svo-view's --screenshot with the oracles' PNG reader.
  target_link_libraries(test_placement PRIVATE svo_vdb_openvdb svo_testutil svo_oracle m)
  add_dependencies(test_placement svo-pack svo-info svo-view)
  foreach(backend cpu gl)
    add_test(NAME test_placement_${backend} COMMAND test_placement ${backend}
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(test_placement_${backend} PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
      LABELS placement
      ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  endforeach()
endif()
