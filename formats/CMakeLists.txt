# The formats room: the files (.svol, .svo), their errors, transforms and atomic output. It
# depends on nothing of ours; everything else depends on it (docs/ARCHITECTURE.md).
add_library(svo_formats STATIC
  svo_error.c
  svo_atomic.c
  svo_io.c
  svo_transform.c
  svo_volume.c
  svo_volume_file.c
  svo_packed.c
  svo_packed_file.c)
# Public headers only: internal/ (svo_io.h) is for this room and the VDB bridge.
target_include_directories(svo_formats PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/internal)
target_link_libraries(svo_formats PUBLIC ZLIB::ZLIB Threads::Threads m)
# Position-independent: the OpenVDB module (formats/vdb) links a copy of it.
set_target_properties(svo_formats PROPERTIES POSITION_INDEPENDENT_CODE ON)
set(SVO_FORMATS_INTERNAL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/internal CACHE INTERNAL "")

# The OpenVDB bridge (the project's only C++) lives in formats/vdb.
if(SVO_WITH_VDB AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/vdb/CMakeLists.txt)
  add_subdirectory(vdb)
endif()
