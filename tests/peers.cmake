# The benchmark peers (NanoVDB's HDDA in C++ and PNanoVDB's in GLSL) against svo-view: the
# same per-pixel optical depth, so tools/bench/bench.sh peers times equal work. Only when the
# peers are built (libnanovdb-dev installed).
if(TARGET bench_nanovdb AND TARGET bench_pnanovdb AND TARGET svo-view)
  add_test(NAME test_peers COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_peers.sh)
  set_tests_properties(test_peers PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS "vdb;view"
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endif()
