# svo-gen: the noise library, the generator and the command line.
if(TARGET svo_noise)
  svo_test(NAME test_noise SOURCES test_noise.c LIBS svo_noise)
  svo_test(NAME test_gen SOURCES test_gen.c LIBS svo_noise)
  target_include_directories(test_gen PRIVATE ${SVO_NOISE_INTERNAL_DIR})
  # Every row kernel the CPU supports (the portable one always) against evalf and the
  # double reference; the early exit; the same bytes for every kernel and thread count.
  svo_test(NAME test_noise_simd SOURCES test_noise_simd.c LIBS svo_noise TIMEOUT 120)
  target_include_directories(test_noise_simd PRIVATE ${SVO_NOISE_INTERNAL_DIR})
  add_test(NAME test_gen_cli COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_gen_cli.sh)
  set_tests_properties(test_gen_cli PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
