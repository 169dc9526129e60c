#version 430 core
// svo_view.comp - svo-view's ray marcher: one invocation per pixel of one tile.
//
// The host binds the scene (uniform block 0), the packed octree (SSBO 0, octree mode), the
// density texture (unit 0, texture mode), the colour image (image unit 0, rgba8) and the
// per-pixel data image (image unit 1, rgba32f: tau, nodes, samples, 1), sets u_tile to the
// tile's top-left pixel and dispatches ceil(tile / 8) groups. Row j of the images is image
// row j (j = 0 the top row). Everything that is not plumbing lives in svo_scene.h, which
// runtime/cpu_render.c compiles as C for --cpu. #include is resolved by svo-view
// (runtime/shader_source.c), not by the GLSL compiler.

#define SVO_GLSL 1
#include "svo_shared.h"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std140, binding = 0) uniform svo_scene_block {
    svo_scene u_scene;
};

layout(std430, binding = 0) readonly buffer svo_nodes_block {
    int svo_nodes[];
};

layout(binding = 0) uniform sampler3D u_volume;
layout(rgba8, binding = 0) writeonly uniform image2D u_color;
layout(rgba32f, binding = 1) writeonly uniform image2D u_aux;
layout(location = 0) uniform ivec2 u_tile;

#include "svo_scene.h"

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy) + u_tile;
    if (p.x >= u_scene.image.x || p.y >= u_scene.image.y)
        return;
    svo_pixel px = svo_render_pixel(p.x, p.y);
    imageStore(u_color, p, vec4(clamp(px.color, 0.0, 1.0), 1.0));
    imageStore(u_aux, p, vec4(px.tau, float(px.nodes), float(px.samples), 1.0));
}
