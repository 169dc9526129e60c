# svo-pack and svo-info on the command line.
add_test(NAME test_pack_cli COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_pack_cli.sh)
set_tests_properties(test_pack_cli PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
  ENVIRONMENT "SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
# tools/dev: help, per-job package lists, refusals.
add_test(NAME test_dev COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_dev.sh)
set_tests_properties(test_dev PROPERTIES TIMEOUT 60
  ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
