add_library(svo_pack STATIC svo_build.c)
target_include_directories(svo_pack PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_pack PUBLIC svo_formats m)

add_executable(svo-pack main.c)
target_link_libraries(svo-pack PRIVATE svo_pack svo_toolutil svo_toolvolume)

install(TARGETS svo-pack RUNTIME DESTINATION bin)
