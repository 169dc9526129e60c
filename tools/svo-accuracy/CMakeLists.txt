# svo-accuracy: the exact reference and error metrics (tools/bench/bench_accuracy.sh). It
# places the scene as the viewer does (runtime/view_scene.c), so it is built with the viewer;
# it reads images back and casts svo-view's camera rays with the test oracles (svo_oracle:
# tests/oracles/svo_oracle_image.h, svo_oracle_ray.h).
add_executable(svo-accuracy main.c lit.c)
target_link_libraries(svo-accuracy PRIVATE svo_view_cpu svo_oracle svo_toolutil svo_formats m)
install(TARGETS svo-accuracy RUNTIME DESTINATION bin)
