# The octree builder (svo_build.h): a volume in, the thesis's flattened array out.
add_library(svo_octree STATIC svo_build.c)
target_include_directories(svo_octree PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_octree PUBLIC svo_formats m)
