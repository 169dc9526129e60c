# The --json reports of svo-gen, svo-pack, svo-info and svo-view (docs/json.md), read with
# jq and checked against each other and against other programs' view of the same files.
add_test(NAME test_json COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_json.sh)
set_tests_properties(test_json PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
  ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
