# The viewer's libraries (svo-view's main is tools/svo-view): svo_view_cpu (scene placement,
# the CPU path, outputs) and svo_view (GL context and renderer), which the tests link too.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
pkg_check_modules(GLFW REQUIRED IMPORTED_TARGET glfw3)
find_package(PNG REQUIRED)

# Every file of shaders/ goes into the binary as a C table (shader_source.h).
file(GLOB SVO_SHADER_FILES CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/shaders/*.h ${PROJECT_SOURCE_DIR}/shaders/*.comp)
list(SORT SVO_SHADER_FILES)
set(SVO_SHADERS_C ${CMAKE_CURRENT_BINARY_DIR}/shaders_embedded.c)
add_custom_command(OUTPUT ${SVO_SHADERS_C}
  COMMAND ${CMAKE_COMMAND} "-DOUT=${SVO_SHADERS_C}" "-DFILES=${SVO_SHADER_FILES}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  DEPENDS ${SVO_SHADER_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  COMMENT "Embedding shaders/ into svo-view"
  VERBATIM)

# The CPU half (no GL): what a test of the traversal or the scene needs.
add_library(svo_view_cpu STATIC view_scene.c view_density.c cpu_render.c view_output.c shadow_cache.c)
target_include_directories(svo_view_cpu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/shaders)
target_link_libraries(svo_view_cpu PUBLIC svo_formats PNG::PNG Threads::Threads m)
# The traversal compiled as C may then turn its float selects into blends (no arm of a ?:
# can trap): the same values, the --cpu frame 6-10% faster (docs/viewer.md). Nothing here
# reads the floating-point exception flags; test_view cull holds the bytes to a copy
# compiled without it.
include(CheckCCompilerFlag)
check_c_compiler_flag(-fno-trapping-math SVO_CC_NO_TRAPPING_MATH)
if(SVO_CC_NO_TRAPPING_MATH)
  target_compile_options(svo_view_cpu PRIVATE -fno-trapping-math)
endif()

add_library(svo_view STATIC shader_source.c ${SVO_SHADERS_C} gl_context.c gl_render.c
  gl_shadow_cache.c view_app.c)
target_include_directories(svo_view PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(svo_view PUBLIC svo_view_cpu PkgConfig::EPOXY PkgConfig::GLFW)
