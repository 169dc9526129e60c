add_library(svo_formats STATIC
  svo_error.c
  svo_atomic.c
  svo_io.c
  svo_transform.c
  svo_volume.c
  svo_volume_file.c
  svo_packed.c
  svo_packed_file.c)
target_include_directories(svo_formats PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_formats PUBLIC ZLIB::ZLIB Threads::Threads m)

# The OpenVDB bridge (the project's only C++) lives in formats/vdb.
if(SVO_WITH_VDB AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/vdb/CMakeLists.txt)
  add_subdirectory(vdb)
endif()
