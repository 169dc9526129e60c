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

find_path(SVO_SECCOMP_INCLUDE_DIR seccomp.h)
find_library(SVO_SECCOMP_LIBRARY seccomp)

# The C++ half is a module of its own (internal/svo_vdb_module.h), loaded with dlopen the first
# time a .vdb file is read or written: a program that never touches one never pays OpenVDB's
# start-up (45 ms of symbol binding here, docs/sandbox.md), and a sandboxed read pays it in
# its child, forked from a parent that never maps OpenVDB. It links its own copy of the
# formats room, hidden. Its OpenVDB templates keep default visibility: hidden, they split
# OpenVDB's once-initialised statics from the library's (openvdb::initialize then crashes).
include(GNUInstallDirs)
file(RELATIVE_PATH SVO_VDB_MODULE_BESIDE ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR}/svo)
get_filename_component(SVO_VDB_MODULE_DIR ${PROJECT_BINARY_DIR}/bin/${SVO_VDB_MODULE_BESIDE} ABSOLUTE)
add_library(svo_vdb_module MODULE svo_vdb.cpp svo_vdb_fd.cpp)
set_target_properties(svo_vdb_module PROPERTIES OUTPUT_NAME svo_vdb_openvdb
  LIBRARY_OUTPUT_DIRECTORY ${SVO_VDB_MODULE_DIR})
target_compile_features(svo_vdb_module PRIVATE cxx_std_17)
target_include_directories(svo_vdb_module PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
  ${SVO_FORMATS_INTERNAL_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/internal)
target_link_libraries(svo_vdb_module PRIVATE svo_formats OpenVDB::openvdb)
target_link_options(svo_vdb_module PRIVATE LINKER:--exclude-libs,ALL)

# The C half: the public API, the sandbox (every read of an untrusted file runs in a child,
# svo_vdb_sandbox.c) and the module's loader. Its system-call filter comes from Debian's
# libseccomp-dev. Without it the bridge still builds: the child and its limits remain, and
# each read says through its note callback that the filter is missing.
add_library(svo_vdb STATIC svo_vdb_api.c svo_vdb_module.c svo_vdb_sandbox.c)
# internal/ (the module's table, the sandbox's hooks) is for the bridge and its tests.
target_include_directories(svo_vdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  PRIVATE ${SVO_FORMATS_INTERNAL_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/internal)
set(SVO_VDB_INTERNAL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/internal CACHE INTERNAL "")
target_compile_definitions(svo_vdb PRIVATE SVO_VDB_MODULE_BESIDE="${SVO_VDB_MODULE_BESIDE}"
  SVO_VDB_MODULE_INSTALLED="${CMAKE_INSTALL_FULL_LIBDIR}/svo")
target_link_libraries(svo_vdb PUBLIC svo_formats PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(svo_vdb svo_vdb_module)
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

# For C++ code that builds fixtures with the OpenVDB API (tests, the benchmarks): the
# imported target is local to this directory, an interface target is visible everywhere.
add_library(svo_vdb_openvdb INTERFACE)
target_link_libraries(svo_vdb_openvdb INTERFACE svo_vdb OpenVDB::openvdb)

# The libraries a program linking the installed static libsvo_vdb needs (tools/sdk): only
# libseccomp when the filter was built; OpenVDB is the module's.
set(_svo_vdb_link "")
if(SVO_SECCOMP_INCLUDE_DIR AND SVO_SECCOMP_LIBRARY)
  list(APPEND _svo_vdb_link ${SVO_SECCOMP_LIBRARY})
endif()
set(SVO_VDB_LINK_FILES "${_svo_vdb_link}" CACHE INTERNAL "")
