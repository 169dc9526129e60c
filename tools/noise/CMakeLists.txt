# The noise library (svo_noise.h, svo_gen.h): simplex noise and the volumes made of it.
# The noise library: the portable path, and x86 row kernels each built with its own ISA
# flags (only that file: the rest of the binary runs on any x86-64, the kernel is picked at
# run time). -ffp-contract=off everywhere: the kernels promise the same bits as the
# portable path, which an implicit multiply-add would break.
include(CheckCCompilerFlag)
set(SVO_NOISE_SOURCES svo_noise.c svo_noise_simd.c svo_gen.c)
set(SVO_NOISE_DEFS)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  check_c_compiler_flag("-mavx512f -mavx512bw -mavx512vl -mavx512vbmi -mfma" SVO_CC_AVX512)
  check_c_compiler_flag("-mavx2 -mfma" SVO_CC_AVX2)
  if(SVO_CC_AVX512)
    list(APPEND SVO_NOISE_SOURCES svo_noise_avx512.c)
    list(APPEND SVO_NOISE_DEFS SVO_HAVE_AVX512)
    set_source_files_properties(svo_noise_avx512.c PROPERTIES
      COMPILE_OPTIONS "-mavx512f;-mavx512bw;-mavx512vl;-mavx512vbmi;-mfma")
  endif()
  if(SVO_CC_AVX2)
    list(APPEND SVO_NOISE_SOURCES svo_noise_avx2.c)
    list(APPEND SVO_NOISE_DEFS SVO_HAVE_AVX2)
    set_source_files_properties(svo_noise_avx2.c PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
  endif()
endif()

add_library(svo_noise STATIC ${SVO_NOISE_SOURCES})
# internal/ (svo_gen_internal.h: test knobs) is for svo-gen, its tests and benchmarks only.
target_include_directories(svo_noise PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/internal)
set(SVO_NOISE_INTERNAL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/internal CACHE INTERNAL "")
target_compile_definitions(svo_noise PRIVATE ${SVO_NOISE_DEFS})
check_c_compiler_flag("-ffp-contract=off" SVO_CC_FP_CONTRACT)
if(SVO_CC_FP_CONTRACT)
  target_compile_options(svo_noise PRIVATE -ffp-contract=off)
endif()
target_link_libraries(svo_noise PUBLIC svo_formats Threads::Threads m)
