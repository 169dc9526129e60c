# Hostile input (issue 6): the libFuzzer harnesses of tests/fuzz, replayed over their
# regression inputs in every build; hostile node arrays on both render paths; every tool's
# command line; safe output under SIGKILL, a full disk and output == input.
#
# -DSVO_FUZZ=ON (tools/dev fuzz: clang, -fsanitize=fuzzer-no-link plus SVO_SANITIZE) links
# the harnesses with libFuzzer as fuzz_svo, fuzz_svol, ...; every other build links them
# with tests/fuzz/fuzz_main.c as replay_svo, ... which run the files given to them once.
option(SVO_FUZZ "Link the tests/fuzz harnesses with libFuzzer (clang only)" OFF)

set(SVO_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR}/fuzz)
add_library(svo_fuzzutil STATIC fuzz/fuzz_util.c)
target_include_directories(svo_fuzzutil PUBLIC ${SVO_FUZZ_DIR})
target_link_libraries(svo_fuzzutil PUBLIC ZLIB::ZLIB)

set(SVO_FUZZ_HARNESSES svo svol options)
set(SVO_FUZZ_LIBS_svo svo_formats)
set(SVO_FUZZ_LIBS_svol svo_formats)
set(SVO_FUZZ_LIBS_options svo_toolutil)
set(SVO_FUZZ_SRC_svo fuzz/fuzz_svo.c)
set(SVO_FUZZ_SRC_svol fuzz/fuzz_svol.c)
set(SVO_FUZZ_SRC_options fuzz/fuzz_options.c)
# The traversal is shaders/svo_traverse.h compiled as C: a header, nothing to link.
list(APPEND SVO_FUZZ_HARNESSES traverse)
set(SVO_FUZZ_SRC_traverse fuzz/fuzz_traverse.c)
if(TARGET svo_vdb)
  list(APPEND SVO_FUZZ_HARNESSES vdb)
  set(SVO_FUZZ_LIBS_vdb svo_vdb)
  set(SVO_FUZZ_SRC_vdb fuzz/fuzz_vdb.cpp)
endif()

foreach(h ${SVO_FUZZ_HARNESSES})
  if(SVO_FUZZ)
    set(exe fuzz_${h})
    add_executable(${exe} ${SVO_FUZZ_SRC_${h}})
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    set(exe replay_${h})
    add_executable(${exe} ${SVO_FUZZ_SRC_${h}} fuzz/fuzz_main.c)
  endif()
  target_link_libraries(${exe} PRIVATE svo_fuzzutil ${SVO_FUZZ_LIBS_${h}} m)
  if(h STREQUAL "traverse")
    target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR}/shaders)
  endif()
  if(h STREQUAL "vdb")
    set_target_properties(${exe} PROPERTIES LINKER_LANGUAGE CXX)
    # It forges the child's replies through the bridge's fault hook.
    target_include_directories(${exe} PRIVATE ${SVO_VDB_INTERNAL_DIR})
  endif()
  # Every crash the fuzzers found, replayed (tests/fuzz/regressions/<harness>/).
  if(NOT SVO_FUZZ AND EXISTS ${SVO_FUZZ_DIR}/regressions/${h})
    add_test(NAME fuzz_regressions_${h} COMMAND ${exe} ${SVO_FUZZ_DIR}/regressions/${h})
    # Under the sanitizers, the library leaks proven in tests/sanitize/ are suppressed.
    set_tests_properties(fuzz_regressions_${h} PROPERTIES TIMEOUT 300 LABELS hardening
      ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sanitize/lsan.supp:print_suppressions=0")
  endif()
endforeach()

# Hostile node arrays through the CPU path and the compute shader.
if(TARGET svo_view)
  svo_test(NAME test_gpu_hostile SOURCES test_gpu_hostile.c LIBS svo_view svo_octree ARGS cpu
           TIMEOUT 300 LABELS hardening)
  add_test(NAME test_gpu_hostile_gl COMMAND test_gpu_hostile gl)
  set_tests_properties(test_gpu_hostile_gl PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS hardening)
endif()

# Every tool's command line, and safe output, from the shell.
foreach(script test_cli_hostile test_safe_output)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${script}.sh)
    add_test(NAME ${script} COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/${script}.sh)
    set_tests_properties(${script} PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS hardening
      ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
  endif()
endforeach()
