# svo-gen: the noise library, the generator and the command line.
if(TARGET svo_gen)
  svo_test(NAME test_noise SOURCES test_noise.c LIBS svo_gen)
  svo_test(NAME test_gen SOURCES test_gen.c LIBS svo_gen)
  add_test(NAME test_gen_cli COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_gen_cli.sh)
  set_tests_properties(test_gen_cli PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
