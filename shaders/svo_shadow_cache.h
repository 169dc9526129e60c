/* svo_shadow_cache.h - --shadows cache: T_light computed once per leaf (octree) or per texel
 * of a second 3D texture (texture mode) by the shadow ray --shadows ray casts (svo_light.h's
 * svo_shadow_march), when the file is loaded and whenever the light or sigma changes; the
 * camera ray then reads it (svo_cached_tlight) and casts no shadow ray. GLSL and C (see
 * svo_shared.h): svo_shadow_cache.comp runs one invocation per item, runtime/shadow_cache.c
 * the same functions over threads.
 *
 *   // octree: a point of the work list (below) writes cache[q.w]; then every copy pair
 *   float tau = svo_cache_tau_at(SVO_CTX svo_cache_point_centre(SVO_CTX q));
 *   cache[q.w] = svo_cache_point_value(SVO_CTX q.w, tau);
 *   cache[c.x] = cache[c.y];
 *   // texture mode: texel (i, j, k) of the T_light texture
 *   tl[(k * ny + j) * nx + i] = exp(-svo_cache_tau_at(SVO_CTX svo_cache_texel_centre(SVO_CTX i, j, k)));
 *
 * The octree's work lists (SSBO 3 and 4 of the pass; runtime/shadow_cache.h makes them from
 * the packed array when the file is loaded, as the occupancy block is made):
 * - points, 4 ints each (x2, y2, z2, index): one for every node at the cache's level D
 *   (--shadow-depth, 1..depth, the root's children being level 1) that is a leaf or a
 *   parent, and one for every leaf above that level; a leaf larger than the cache's grain
 *   (2^(depth - D) voxels) is split instead (shadow_cache.h), a point per sub-cube. (x2, y2,
 *   z2) is twice the lattice centre of the cube clipped to the data's cells [0, dims),
 *   relative to the root's corner (so it is an exact integer: lo + hi), and index the
 *   float of the cache buffer it writes: a slot (T_light), or an entry of the side table
 *   (the optical depth; svo_shared.h has the layout).
 * - copies, 2 ints each (to, from): every leaf below level D and the slot of its ancestor
 *   at level D, whose value it takes. At D = depth there are none.
 * The clip keeps the centre of a leaf that hangs over the data's edge (a power-of-two cube
 * over odd dims) where the camera's segments through it are.
 *
 * The T_light texture (texture mode) has a texel per tlight_box.w^3 voxels (its edge in
 * voxels: 1 or 2, runtime/shadow_cache.h), texel (i, j, k) T_light at its centre, marched
 * through the density texture at the shadow step as texture mode's shadow rays are.
 */
#ifndef SVO_SHADOW_CACHE_H
#define SVO_SHADOW_CACHE_H

#include "svo_light.h"

/* The optical depth toward the light from the lattice point c (relative to the anchor): a
 * shadow ray through the scene's mode and traversal, toward the directional light, or to
 * the point light at lat_light, its direction and distance measured in the scene
 * (to_scene_x/y/z) so that t stays the scene distance, as svo_lit_leaf's rays have it. */
SVO_INLINE float svo_cache_tau_at(SVO_CTX_PARAM svo_vec3 c)
{
    svo_vec3 d = svo_to_lattice(SVO_CTX svo_xyz(SVO_SCENE.light));
    float dist = SVO_BIG;
    if (SVO_SCENE.lighting.y != SVO_LIGHT_DIRECTIONAL) {
        svo_vec3 v = svo_sub(svo_xyz(SVO_SCENE.lat_light), c);
        svo_vec3 s = svo_v3(svo_dot(svo_xyz(SVO_SCENE.to_scene_x), v),
                            svo_dot(svo_xyz(SVO_SCENE.to_scene_y), v),
                            svo_dot(svo_xyz(SVO_SCENE.to_scene_z), v));
        dist = svo_length(s);
        /* At the light itself: any direction, distance 0 (svo_light_from's rule). */
        d = dist > 0.0f ? svo_scale(v, 1.0f / dist) : svo_to_lattice(SVO_CTX svo_v3(0.0f, 1.0f, 0.0f));
    }
    svo_march m = svo_shadow_march(SVO_CTX c, d, dist);
    return m.tau;
}

/* An octree work point's (x2, y2, z2, index) centre: data_min + (x2, y2, z2) / 2. */
SVO_INLINE svo_vec3 svo_cache_point_centre(SVO_CTX_PARAM svo_ivec4 q)
{
    return svo_madd(svo_xyz(SVO_SCENE.data_min), svo_v3(svo_itof(q.x), svo_itof(q.y), svo_itof(q.z)), 0.5f);
}

/* What a work point stores for the optical depth tau at its centre: T_light at a slot
 * (index < int_count), tau itself in the side table (a split leaf's sub-cube, blended
 * before the exp: svo_tlight_leaf). */
SVO_INLINE float svo_cache_point_value(SVO_CTX_PARAM int index, float tau)
{
    return index >= SVO_SCENE.image.w ? tau : svo_expf(-tau);
}

/* The centre of texel (i, j, k) of the T_light texture, whose T_light it holds. */
SVO_INLINE svo_vec3 svo_cache_texel_centre(SVO_CTX_PARAM int i, int j, int k)
{
    return svo_madd(svo_xyz(SVO_SCENE.data_min),
                    svo_v3(svo_itof(i) + 0.5f, svo_itof(j) + 0.5f, svo_itof(k) + 0.5f),
                    SVO_SCENE.tlight_box.w);
}

#endif
