add_executable(svo-info main.c)
target_link_libraries(svo-info PRIVATE svo_toolutil svo_formats)
