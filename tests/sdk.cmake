# The installed SDK: a staged install, the example built with pkg-config and find_package.
add_executable(sdk_fixture sdk_fixture.c)
target_link_libraries(sdk_fixture PRIVATE svo_formats svo_testutil)
add_test(NAME test_sdk COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_sdk.sh)
# A sanitized build installs sanitized archives: the consumers link with the same flags.
set(SVO_SDK_FLAGS "")
if(SVO_SANITIZE)
  set(SVO_SDK_FLAGS "-fsanitize=address,undefined")
endif()
set_tests_properties(test_sdk PROPERTIES TIMEOUT 300 LABELS sdk
  ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR};SVO_SDK_FLAGS=${SVO_SDK_FLAGS}")
