# The installed SDK (docs/ARCHITECTURE.md): libsvo (the formats, the octree builder and the
# noise generator in one archive), libsvo_vdb (the OpenVDB bridge) when it is built, their
# public headers under include/svo/, the traversal headers for C (include/svo/) and GLSL
# (share/svo/shaders/), a pkg-config file per library and a CMake package (find_package(svo)).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
# The .pc files find the prefix from their own place, so a staged or moved install works.
file(RELATIVE_PATH SVO_PC_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
string(REGEX REPLACE "/$" "" SVO_PC_PREFIX "${SVO_PC_PREFIX}")

# The same objects the tools link, in one archive a program can link.
add_library(svo STATIC $<TARGET_OBJECTS:svo_formats> $<TARGET_OBJECTS:svo_octree>
                       $<TARGET_OBJECTS:svo_noise>)
set_target_properties(svo PROPERTIES LINKER_LANGUAGE C)
target_link_libraries(svo PUBLIC ZLIB::ZLIB Threads::Threads m)

set(SVO_PUBLIC_HEADERS
  ${PROJECT_SOURCE_DIR}/formats/svo_common.h
  ${PROJECT_SOURCE_DIR}/formats/svo_atomic.h
  ${PROJECT_SOURCE_DIR}/formats/svo_bytes.h
  ${PROJECT_SOURCE_DIR}/formats/svo_parallel.h
  ${PROJECT_SOURCE_DIR}/formats/svo_transform.h
  ${PROJECT_SOURCE_DIR}/formats/svo_volume.h
  ${PROJECT_SOURCE_DIR}/formats/svo_packed.h
  ${PROJECT_SOURCE_DIR}/tools/octree/svo_build.h
  ${PROJECT_SOURCE_DIR}/tools/noise/svo_gen.h
  ${PROJECT_SOURCE_DIR}/tools/noise/svo_noise.h
  ${PROJECT_SOURCE_DIR}/tools/noise/svo_noise_simd.h)
file(GLOB SVO_SHADER_HEADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.h)
file(GLOB SVO_SHADER_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*)

set(SVO_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/svo)
install(TARGETS svo ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES ${SVO_PUBLIC_HEADERS} ${SVO_SHADER_HEADERS}
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/svo)
install(FILES ${SVO_SHADER_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/svo/shaders)

# The bridge for consumers: libsvo_vdb (C) and its OpenVDB module in <libdir>/svo, which a
# program finds through its run path; the link line adds libseccomp when the sandbox's
# filter was built, and threads.
set(SVO_VDB_LIBS "")
if(TARGET svo_vdb)
  install(TARGETS svo_vdb ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(TARGETS svo_vdb_module LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/svo)
  install(FILES ${PROJECT_SOURCE_DIR}/formats/vdb/svo_vdb.h
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/svo)
  list(JOIN SVO_VDB_LINK_FILES " " SVO_VDB_LIBS)
  string(APPEND SVO_VDB_LIBS " -pthread")
  configure_file(svo-vdb.pc.in ${CMAKE_CURRENT_BINARY_DIR}/svo-vdb.pc @ONLY)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/svo-vdb.pc
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endif()

configure_file(svo.pc.in ${CMAKE_CURRENT_BINARY_DIR}/svo.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/svo.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

configure_package_config_file(svoConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/svoConfig.cmake
  INSTALL_DESTINATION ${SVO_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/svoConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/svoConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/svoConfigVersion.cmake
        DESTINATION ${SVO_CMAKE_DIR})
