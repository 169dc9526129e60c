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
# internal/ (the descriptor readers, the sandbox's hooks) is for the bridge and its tests.
target_include_directories(svo_vdb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  PRIVATE ${SVO_FORMATS_INTERNAL_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/internal)
set(SVO_VDB_INTERNAL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/internal CACHE INTERNAL "")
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
# Programs that read .vdb files bind every symbol at start (full RELRO): a forked child then
# resolves nothing lazily, which cost each sandboxed read 2.6-5.2 ms (docs/sandbox.md).
target_link_options(svo_vdb INTERFACE $<BUILD_INTERFACE:LINKER:-z,now>)
# C executables that link the static svo_vdb are linked by the C++ driver: CMake picks the
# linker language from the static libraries too, and this makes it explicit.
set_target_properties(svo_vdb PROPERTIES LINKER_LANGUAGE CXX)

# For C++ code that builds fixtures with the OpenVDB API (tests, the benchmarks): the
# imported target is local to this directory, an interface target is visible everywhere.
add_library(svo_vdb_openvdb INTERFACE)
target_link_libraries(svo_vdb_openvdb INTERFACE svo_vdb OpenVDB::openvdb)

# The libraries a program linking the installed static libsvo_vdb needs (tools/sdk): the
# files behind OpenVDB's imported targets, which only this directory sees.
set(_svo_vdb_link "")
foreach(t OpenVDB::openvdb Imath::Imath IlmBase::Half TBB::tbb Boost::iostreams)
  if(TARGET ${t})
    get_target_property(_cfgs ${t} IMPORTED_CONFIGURATIONS)
    set(_props IMPORTED_LOCATION)
    foreach(c ${_cfgs})
      list(APPEND _props IMPORTED_LOCATION_${c})
    endforeach()
    foreach(p ${_props})
      get_target_property(_loc ${t} ${p})
      if(_loc)
        list(APPEND _svo_vdb_link ${_loc})
        break()
      endif()
    endforeach()
  endif()
endforeach()
if(SVO_SECCOMP_INCLUDE_DIR AND SVO_SECCOMP_LIBRARY)
  list(APPEND _svo_vdb_link ${SVO_SECCOMP_LIBRARY})
endif()
set(SVO_VDB_LINK_FILES "${_svo_vdb_link}" CACHE INTERNAL "")
