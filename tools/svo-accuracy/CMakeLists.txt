# svo-accuracy: the exact reference and error metrics (tools/bench/bench_accuracy.sh). It
# places the scene as the viewer does (runtime/view_scene.c), so it is built with the viewer.
find_package(PNG REQUIRED)
add_executable(svo-accuracy main.c)
target_link_libraries(svo-accuracy PRIVATE svo_view_cpu svo_formats PNG::PNG m)
install(TARGETS svo-accuracy RUNTIME DESTINATION bin)
