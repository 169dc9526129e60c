add_library(svo_gen STATIC svo_noise.c svo_gen.c)
target_include_directories(svo_gen PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_gen PUBLIC svo_formats Threads::Threads m)

add_executable(svo-gen main.c)
target_link_libraries(svo-gen PRIVATE svo_gen svo_toolutil)
