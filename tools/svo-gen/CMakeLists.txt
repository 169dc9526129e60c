add_executable(svo-gen main.c)
target_link_libraries(svo-gen PRIVATE svo_noise svo_toolutil svo_toolvolume)

install(TARGETS svo-gen RUNTIME DESTINATION bin)
