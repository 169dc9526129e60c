# The OpenVDB bridge: the project's only C++ (C++17, what OpenVDB 10 needs).
#
# Debian 12's libopenvdb-dev ships no OpenVDBConfig.cmake, only FindOpenVDB.cmake in
# <libdir>/cmake/OpenVDB (it needs libboost-iostreams-dev). It defines OpenVDB::openvdb,
# whose include directory (/usr/include) consumers see as SYSTEM, so OpenVDB's own
# warnings never fail a -Werror build.
list(APPEND CMAKE_MODULE_PATH
  /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB
  /usr/local/lib/cmake/OpenVDB
  /usr/lib/cmake/OpenVDB)
find_package(OpenVDB REQUIRED COMPONENTS openvdb)
message(STATUS "OpenVDB ${OpenVDB_VERSION} for the svo_vdb bridge")

# Every read of a .vdb file runs in a sandboxed child (svo_vdb_sandbox.c), whose system-call
# filter comes from Debian's libseccomp-dev. Without it the bridge still builds: the child
# and its limits remain, and each read says through its note callback that the filter is
# missing.
find_path(SVO_SECCOMP_INCLUDE_DIR seccomp.h)
find_library(SVO_SECCOMP_LIBRARY seccomp)
add_library(svo_vdb STATIC svo_vdb.cpp svo_vdb_fd.cpp svo_vdb_sandbox.c)
target_compile_features(svo_vdb PRIVATE cxx_std_17)
target_include_directories(svo_vdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_vdb PUBLIC svo_formats PRIVATE OpenVDB::openvdb)
if(SVO_SECCOMP_INCLUDE_DIR AND SVO_SECCOMP_LIBRARY)
  message(STATUS "libseccomp: ${SVO_SECCOMP_LIBRARY} (the OpenVDB sandbox's filter)")
  target_compile_definitions(svo_vdb PRIVATE SVO_HAVE_SECCOMP)
  target_include_directories(svo_vdb SYSTEM PRIVATE ${SVO_SECCOMP_INCLUDE_DIR})
  target_link_libraries(svo_vdb PRIVATE ${SVO_SECCOMP_LIBRARY})
  if(SVO_SANITIZE)
    # The sanitizers' own probes need a few more system calls in the child (docs/sandbox.md).
    target_compile_definitions(svo_vdb PRIVATE SVO_SANITIZE_BUILD)
  endif()
else()
  message(WARNING "No libseccomp (libseccomp-dev): the OpenVDB sandbox runs without its "
                  "system-call filter (tools/dev setup installs it)")
endif()
# C executables that link the static svo_vdb are linked by the C++ driver: CMake picks the
# linker language from the static libraries too, and this makes it explicit.
set_target_properties(svo_vdb PROPERTIES LINKER_LANGUAGE CXX)

# For C++ code that builds fixtures with the OpenVDB API (tests, the benchmark): the
# imported target is local to this directory, an interface target is visible everywhere.
add_library(svo_vdb_openvdb INTERFACE)
target_link_libraries(svo_vdb_openvdb INTERFACE svo_vdb OpenVDB::openvdb)

# Not a test: timings for tools/dev bench.
add_executable(bench_vdb bench_vdb.cpp)
target_link_libraries(bench_vdb PRIVATE svo_vdb_openvdb)
# Where ../shared/testdata/vdb is looked for when SVO_SOURCE_DIR is not set.
target_compile_definitions(bench_vdb PRIVATE SVO_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The benchmark peers (tools/bench.sh peers): NanoVDB's HDDA over the same grid. Only when
# Debian's libnanovdb-dev is installed (a benchmark-only dependency: header-only).
if(SVO_WITH_PEERS)
  find_path(SVO_NANOVDB_INCLUDE_DIR nanovdb/NanoVDB.h)
endif()
if(SVO_WITH_PEERS AND SVO_NANOVDB_INCLUDE_DIR)
  message(STATUS "NanoVDB in ${SVO_NANOVDB_INCLUDE_DIR}: building the benchmark peers")
  add_library(svo_nanovdb STATIC svo_nanovdb.cpp)
  target_include_directories(svo_nanovdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
    SYSTEM PRIVATE ${SVO_NANOVDB_INCLUDE_DIR})
  target_link_libraries(svo_nanovdb PUBLIC svo_formats Threads::Threads PRIVATE OpenVDB::openvdb)
  set_target_properties(svo_nanovdb PROPERTIES LINKER_LANGUAGE CXX)
  # PNanoVDB.h is read at run time by the GLSL peer (never copied into this repository).
  set(SVO_PNANOVDB_HEADER ${SVO_NANOVDB_INCLUDE_DIR}/nanovdb/PNanoVDB.h CACHE INTERNAL "")
  add_executable(bench_nanovdb bench_nanovdb.cpp)
  target_link_libraries(bench_nanovdb PRIVATE svo_nanovdb)
else()
  message(STATUS "No benchmark peers (SVO_WITH_PEERS is OFF, or no nanovdb/NanoVDB.h: libnanovdb-dev)")
endif()
