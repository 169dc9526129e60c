add_library(svo_toolutil STATIC common/tool_util.c common/progress.c)
target_include_directories(svo_toolutil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(svo_toolutil PUBLIC svo_formats)

# Volumes in and out of every file kind the tools know (.svol, .svo, and .vdb through the
# OpenVDB bridge when it is built): svo-gen --import / -o and svo-pack's input.
add_library(svo_toolvolume STATIC common/volume_io.c)
target_link_libraries(svo_toolvolume PUBLIC svo_toolutil svo_formats)
if(TARGET svo_vdb)
  target_link_libraries(svo_toolvolume PUBLIC svo_vdb)
  target_compile_definitions(svo_toolvolume PRIVATE SVO_HAVE_VDB=1)
endif()

foreach(tool svo-gen svo-pack svo-info svo-bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${tool}/CMakeLists.txt)
    add_subdirectory(${tool})
  endif()
endforeach()
