#version 430 core
// svo_shadow_cache.comp - the shadow cache's rebuild (svo_shadow_cache.h): one invocation per
// item of one chunk of a stage.
//
// The host binds what svo_view.comp reads for a shadow ray (the scene, uniform block 0; the
// node buffer, SSBO 0; the density texture, unit 0) and compiles one program per mode and
// traversal (SVO_ONLY_MODE, SVO_ONLY_TRAVERSAL, as svo-view's programs). Stages (u_stage):
//   0: octree points: item k of the chunk of points bound at SSBO 3 (4 ints each) writes
//      its T_light into the cache buffer (SSBO 2) at its slot;
//   1: octree copies: item k of the chunk of pairs bound at SSBO 4 (to, from) copies the
//      cache's float (after stage 0, with a barrier between), a program of its own
//      (SVO_CACHE_COPIES defined);
//   2: texture mode: texel u_first + k (x fastest, u_dims texels) of the T_light texture,
//      image unit 0 (r32f).
// #include is resolved by svo-view (runtime/shader_source.c), not by the GLSL compiler.

#define SVO_GLSL 1
/* Only the shadow rays: none of the lit instances of the traversals. */
#define SVO_ONLY_LIGHTING SVO_LIGHTING_ABSORB
#include "svo_shared.h"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(std140, binding = 0) uniform svo_scene_block {
    svo_scene u_scene;
};

#ifdef SVO_CHUNK_SHIFT
#define SVO_TLIGHT_WRITE 1
#include "svo_chunks.h"
#else
layout(std430, binding = 0) readonly buffer svo_nodes_block {
    int svo_nodes[];
};

layout(std430, binding = 2) buffer svo_tlight_block {
    float svo_tlight[];
};
#endif

layout(std430, binding = 3) readonly buffer svo_cache_points_block {
    int svo_cache_points[];
};

layout(std430, binding = 4) readonly buffer svo_cache_copies_block {
    int svo_cache_copies[];
};

layout(binding = 0) uniform sampler3D u_volume;
layout(r32f, binding = 0) writeonly uniform image3D u_tlight_image;
layout(location = 0) uniform int u_stage;
layout(location = 1) uniform int u_first;
layout(location = 2) uniform int u_count;
layout(location = 3) uniform ivec3 u_dims;

#include "svo_shadow_cache.h"

#ifdef SVO_CACHE_COPIES
/* Stage 1 is a program of its own (SVO_CACHE_COPIES; it has no u_stage or u_first): in one
 * program with the shadow ray, llvmpipe ran the ray's code under an empty mask in every copy,
 * and 2.1M copies cost about what 0.1M points did. */
void main()
{
    int k = int(gl_GlobalInvocationID.x);
    if (k >= u_count)
        return;
    int to = svo_cache_copies[2 * k];
    int from = svo_cache_copies[2 * k + 1];
    if (to >= 0 && to < SVO_TLIGHT_LENGTH && from >= 0 && from < SVO_TLIGHT_LENGTH)
        SVO_TLIGHT_STORE(to, SVO_TLIGHT(from));
}
#else
void main()
{
    int k = int(gl_GlobalInvocationID.x);
    if (k >= u_count)
        return;
    /* One call site of the shadow ray for both stages (each call site is a copy of the
     * traversal, which every invocation pays for). */
    int index = 0;
    ivec3 texel = ivec3(0);
    vec3 c;
    if (u_stage == 0) {
        ivec4 q = ivec4(svo_cache_points[4 * k], svo_cache_points[4 * k + 1],
                        svo_cache_points[4 * k + 2], svo_cache_points[4 * k + 3]);
        index = q.w;
        c = svo_cache_point_centre(q);
    } else {
        int n = u_first + k;
        texel = ivec3(n % u_dims.x, (n / u_dims.x) % u_dims.y, n / (u_dims.x * u_dims.y));
        c = svo_cache_texel_centre(texel.x, texel.y, texel.z);
    }
    float tau = svo_cache_tau_at(c);
    if (u_stage == 0) {
        if (index >= 0 && index < SVO_TLIGHT_LENGTH)
            SVO_TLIGHT_STORE(index, svo_cache_point_value(index, tau));
    } else {
        imageStore(u_tlight_image, texel, vec4(exp(-tau), 0.0, 0.0, 1.0));
    }
}
#endif
