# svo-accuracy: exact reference and error metrics for tools/bench_accuracy.sh. It uses the
# viewer's placement (runtime/view_scene.c), so it is built only with the viewer.
if(SVO_WITH_VIEWER)
  find_package(PNG REQUIRED)
  add_executable(svo-accuracy svo_accuracy.c)
  target_link_libraries(svo-accuracy PRIVATE svo_view_cpu svo_formats PNG::PNG m)
endif()
