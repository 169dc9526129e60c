# The OpenVDB bridge (formats/vdb). Only when the bridge is part of the build.
if(TARGET svo_vdb)
  svo_test(NAME test_vdb SOURCES test_vdb.cpp LIBS svo_vdb_openvdb LABELS vdb TIMEOUT 300)
  # The real files of ../shared/testdata/vdb (exit 77, skipped, when the folder is absent).
  add_test(NAME test_vdb_real COMMAND test_vdb --real WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(test_vdb_real PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS vdb
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  # svo-gen --import / -o .vdb and svo-pack IN.vdb, checked with OpenVDB's vdb_print.
  add_test(NAME test_import_cli COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_import_cli.sh)
  set_tests_properties(test_import_cli PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS vdb
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
