add_executable(svo-view main.c)
target_link_libraries(svo-view PRIVATE svo_view svo_toolutil)
install(TARGETS svo-view RUNTIME DESTINATION bin)
