# The reference pack (svo_reference.h): the thesis's naive build, shared by tests/test_pack.c
# (it must make svo_build's array) and svo-pack-reference (tools/bench.sh core times it).
add_library(svo_reference STATIC svo_reference.c)
target_include_directories(svo_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_reference PUBLIC svo_formats m)

add_executable(svo-pack-reference pack_reference.c)
target_link_libraries(svo-pack-reference PRIVATE svo_reference svo_toolutil svo_toolvolume)

# svo-accuracy: exact reference and error metrics for tools/bench_accuracy.sh. It uses the
# viewer's placement (runtime/view_scene.c), so it is built only with the viewer.
if(SVO_WITH_VIEWER)
  find_package(PNG REQUIRED)
  add_executable(svo-accuracy svo_accuracy.c)
  target_link_libraries(svo-accuracy PRIVATE svo_view_cpu svo_formats PNG::PNG m)
endif()

# bench_pnanovdb: the GLSL peer of tools/bench.sh peers (PNanoVDB.h's HDDA in a compute
# shader, headless through the viewer's GL context). Only with NanoVDB and the viewer.
if(TARGET svo_nanovdb AND SVO_WITH_VIEWER)
  add_executable(bench_pnanovdb bench_pnanovdb.c)
  target_link_libraries(bench_pnanovdb PRIVATE svo_nanovdb svo_view)
  target_compile_definitions(bench_pnanovdb PRIVATE SVO_PNANOVDB_HEADER="${SVO_PNANOVDB_HEADER}")
  set_target_properties(bench_pnanovdb PROPERTIES LINKER_LANGUAGE CXX)
endif()
