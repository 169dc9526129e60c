# Benchmarks and peers (tools/dev bench; docs/benchmarks.md): not tests, not installed. The
# top of the tools room: it may use every library, and nothing uses it.

# Evaluations/s per noise kernel and thread count.
add_executable(bench_noise bench_noise.c)
target_link_libraries(bench_noise PRIVATE svo_noise)
target_include_directories(bench_noise PRIVATE ${SVO_NOISE_INTERNAL_DIR})

# svo-pack-reference: the thesis's naive build (tests/oracles/svo_reference.h) as a tool,
# which `tools/bench/bench.sh core` times against svo-pack.
add_executable(svo-pack-reference pack_reference.c)
target_link_libraries(svo-pack-reference PRIVATE svo_reference svo_toolutil svo_toolvolume)

if(TARGET svo_vdb)
  # Import and export timings, and the sandbox's cost.
  add_executable(bench_vdb bench_vdb.cpp)
  target_link_libraries(bench_vdb PRIVATE svo_vdb_openvdb)
  # What bench_vdb spawns for its process-per-import timings: linked as the tools are.
  add_executable(bench_vdb_import bench_vdb_import.c)
  target_link_libraries(bench_vdb_import PRIVATE svo_vdb)
  add_dependencies(bench_vdb bench_vdb_import)
  # Where ../shared/testdata/vdb is looked for when SVO_SOURCE_DIR is not set.
  target_compile_definitions(bench_vdb PRIVATE SVO_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

  # The peers (bench.sh peers): NanoVDB's HDDA over the same grid, in C++ and in GLSL. Only
  # when Debian's libnanovdb-dev is installed (a benchmark-only dependency: header-only) and
  # the viewer's libraries are built: the peers parse options with the tools' parsers and
  # write their files with svo-view's writers.
  if(SVO_WITH_PEERS)
    find_path(SVO_NANOVDB_INCLUDE_DIR nanovdb/NanoVDB.h)
  endif()
  if(SVO_WITH_PEERS AND SVO_NANOVDB_INCLUDE_DIR AND TARGET svo_view_cpu)
    message(STATUS "NanoVDB in ${SVO_NANOVDB_INCLUDE_DIR}: building the benchmark peers")
    add_library(svo_nanovdb STATIC svo_nanovdb.cpp peer_cli.c)
    target_include_directories(svo_nanovdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
      SYSTEM PRIVATE ${SVO_NANOVDB_INCLUDE_DIR})
    target_link_libraries(svo_nanovdb PUBLIC svo_formats svo_view_cpu Threads::Threads
      PRIVATE svo_vdb_openvdb svo_toolutil)
    set_target_properties(svo_nanovdb PROPERTIES LINKER_LANGUAGE CXX)
    add_executable(bench_nanovdb bench_nanovdb.cpp)
    target_link_libraries(bench_nanovdb PRIVATE svo_nanovdb)
    # PNanoVDB.h is read at run time by the GLSL peer (never copied into this repository).
    if(TARGET svo_view)
      add_executable(bench_pnanovdb bench_pnanovdb.c)
      target_link_libraries(bench_pnanovdb PRIVATE svo_nanovdb svo_view)
      target_compile_definitions(bench_pnanovdb PRIVATE
        SVO_PNANOVDB_HEADER="${SVO_NANOVDB_INCLUDE_DIR}/nanovdb/PNanoVDB.h")
      set_target_properties(bench_pnanovdb PROPERTIES LINKER_LANGUAGE CXX)
    endif()
  else()
    message(STATUS "No benchmark peers (SVO_WITH_PEERS is OFF, no nanovdb/NanoVDB.h: "
      "libnanovdb-dev, or no viewer: SVO_WITH_VIEWER is OFF)")
  endif()
endif()
