# The tools room (docs/ARCHITECTURE.md): the offline libraries first (octree/ builds the
# tree, noise/ makes volumes), then common/ (what the tools' mains share), then one folder
# per tool holding its main, and bench/ (benchmarks and peers) on top.
add_subdirectory(octree)
add_subdirectory(noise)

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

foreach(tool svo-gen svo-pack svo-info)
  add_subdirectory(${tool})
endforeach()
if(TARGET svo_view)
  add_subdirectory(svo-view)
  add_subdirectory(svo-accuracy)
endif()
add_subdirectory(bench)
add_subdirectory(sdk)
