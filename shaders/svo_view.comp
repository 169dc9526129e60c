#version 430 core
// svo_view.comp - svo-view's ray marcher: one invocation per pixel of one tile.
//
// The host binds the scene (uniform block 0), the packed octree (SSBO 0, octree mode), the
// density texture (unit 0, texture mode), the colour image (image unit 0, rgba8), the
// per-pixel data image (image unit 1, rgba32f: tau, nodes, samples, 1) and the radiance
// image (image unit 2, rgba32f: the linear colour, 1; written when u_radiance is 1), sets
// u_tile to the tile's top-left pixel, u_cull to the rectangle of the pixels that may see a
// box (the others are svo_miss_pixel) and dispatches ceil(tile / 8) groups. With scatter
// lighting a pixel takes passes (svo_scatter_pass in svo_scene.h): the host dispatches
// the tile with u_pass = 0, 1, ... until svo_pending (SSBO 1, zeroed before each pass)
// stays 0; a pixel keeps its state between passes in image units 3 and 4 (rgba32f: t,
// tau, nodes, samples; colour, done) and writes the outputs in the pass that finishes it.
// Scatter programs also read the shadow cache (svo_shared.h, "The cache buffer"): the cache
// buffer at SSBO 2 (octree mode; with SVO_CHUNK_SHIFT defined the node and cache buffers
// are bound in chunks, shaders/svo_chunks.h) and the T_light texture at unit 1 (texture mode); with
// SVO_ONLY_SHADOW_CACHE 1 or 2 (split leaves) they read it in place of shadow rays. Row j
// of the images is image row j (j = 0 the top row). Everything that is not plumbing lives in svo_scene.h, which
// runtime/cpu_render.c compiles as C for --cpu. With SVO_LOD (absorb, octree, lattice: --lod)
// the node means are at SSBO 3 (svo_shared.h, svo_node_means_fill). #include is resolved by svo-view
// (runtime/shader_source.c), not by the GLSL compiler.

#define SVO_GLSL 1
#include "svo_shared.h"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std140, binding = 0) uniform svo_scene_block {
    svo_scene u_scene;
};

#ifdef SVO_CHUNK_SHIFT
#include "svo_chunks.h"
#else
layout(std430, binding = 0) readonly buffer svo_nodes_block {
    int svo_nodes[];
};
#endif

#ifdef SVO_LOD
layout(std430, binding = SVO_MEANS_BINDING) readonly buffer svo_means_block {
    float svo_means[];
};
#endif

layout(binding = 0) uniform sampler3D u_volume;
layout(rgba8, binding = 0) writeonly uniform image2D u_color;
layout(rgba32f, binding = 1) writeonly uniform image2D u_aux;
layout(rgba32f, binding = 2) writeonly uniform image2D u_radiance_image;
layout(location = 0) uniform ivec2 u_tile;
layout(location = 1) uniform int u_radiance;
layout(location = 3) uniform ivec4 u_cull; /* the pixels that may see a box: svo_view_pixel_rect */
#if SVO_ONLY_LIGHTING == SVO_LIGHTING_SCATTER
layout(rgba32f, binding = 3) uniform image2D u_state0;
layout(rgba32f, binding = 4) uniform image2D u_state1;
layout(std430, binding = 1) buffer svo_pending_block {
    uint svo_pending;
};
layout(location = 2) uniform int u_pass;
#ifndef SVO_CHUNK_SHIFT
layout(std430, binding = 2) readonly buffer svo_tlight_block {
    float svo_tlight[];
};
#endif
layout(binding = 1) uniform sampler3D u_tlight;
#endif

#include "svo_scene.h"

void main()
{
    ivec2 p = ivec2(gl_GlobalInvocationID.xy) + u_tile;
    if (p.x >= u_scene.image.x || p.y >= u_scene.image.y)
        return;
    bool seen = p.x >= u_cull.x && p.y >= u_cull.y && p.x <= u_cull.z && p.y <= u_cull.w;
#if SVO_ONLY_LIGHTING == SVO_LIGHTING_SCATTER
    svo_scatter_state st = svo_scatter_begin();
    if (u_pass > 0) {
        vec4 s0 = imageLoad(u_state0, p);
        vec4 s1 = imageLoad(u_state1, p);
        st.t = s0.x;
        st.tau = s0.y;
        st.nodes = int(s0.z);
        st.samples = int(s0.w);
        st.color = s1.xyz;
        st.done = s1.w != 0.0 ? 1 : 0;
        if (st.done != 0)
            return;
    }
    if (seen) {
        st = svo_scatter_pass(p.x, p.y, st);
    } else {
        st.color = svo_miss_pixel(u_scene.background.xyz).color;
        st.done = 1;
    }
    imageStore(u_state0, p, vec4(st.t, st.tau, float(st.nodes), float(st.samples)));
    imageStore(u_state1, p, vec4(st.color, float(st.done)));
    if (st.done == 0) {
        atomicAdd(svo_pending, 1u);
        return;
    }
    svo_pixel px;
    px.color = st.color;
    px.tau = st.tau;
    px.nodes = st.nodes;
    px.samples = st.samples;
#else
    svo_pixel px = seen ? svo_render_pixel(p.x, p.y) : svo_miss_pixel(u_scene.background.xyz);
#endif
    imageStore(u_color, p, vec4(clamp(px.color, 0.0, 1.0), 1.0));
    imageStore(u_aux, p, vec4(px.tau, float(px.nodes), float(px.samples), 1.0));
    if (u_radiance != 0)
        imageStore(u_radiance_image, p, vec4(px.color, 1.0));
}
