add_executable(svo-pack main.c)
target_link_libraries(svo-pack PRIVATE svo_octree svo_toolutil svo_toolvolume)

install(TARGETS svo-pack RUNTIME DESTINATION bin)
