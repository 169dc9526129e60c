add_executable(svo-gen main.c)
target_link_libraries(svo-gen PRIVATE svo_noise svo_toolutil svo_toolvolume)
# --reference, --kernel, --no-early-exit: the noise library's test knobs.
target_include_directories(svo-gen PRIVATE ${SVO_NOISE_INTERNAL_DIR})

install(TARGETS svo-gen RUNTIME DESTINATION bin)
