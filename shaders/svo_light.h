/* svo_light.h - single scattering along a camera ray, leaf by leaf through the octree or
 * step by step through the texture, with a shadow ray per segment; GLSL and C (see
 * svo_shared.h). The model is docs/lighting.md's (issue 15):
 *
 *   C = sum over segments of T_cam(start) (1 - exp(-sigma_t l)) A (p light T_light(mid) + ambient)
 *
 * with p Henyey-Greenstein times 4 pi (1 at g = 0) and T_light by a shadow ray from the
 * segment's midpoint to the light (--shadows ray; a thick octree segment is split into
 * pieces, a ray each: svo_lit_segment), read from the shadow cache (--shadows
 * cache: the leaf's slot of the cache buffer, or the T_light texture at the midpoint; see
 * svo_shared.h and svo_shadow_cache.h) or 1 (--shadows off). svo_scene.h adds T_cam(end)
 * times what lies behind. SVO_ONLY_SHADOW_CACHE, when defined (svo-view's scatter
 * programs), fixes at compile time whether T_light is the cache's (1: a cache without
 * split leaves, 2: with them) or a ray's or 1 (0), so that a cache program holds no shadow
 * ray inside its camera ray's loop.
 *
 *   svo_lit_march m = svo_integrate_lit(SVO_CTX o, d, sd, -SVO_BIG, 0.0f, tau_stop, budget);
 *   // lattice o, d; scene sd. m.color: the sum above; m.tau: the ray's optical depth;
 *   // m.nodes, m.samples: the work of the camera ray and of its shadow rays; m.pause: 1
 *   // when the budget ran out after the segment ending at m.t_end (go on from there)
 *
 * The segments are the traversals' own leaf spans (texture mode: the steps): the lit
 * integration is an instance of each traversal's template (svo_traverse.h, "The
 * traversals") whose leaf step calls svo_lit_leaf, so the camera ray's optical depth is
 * the one svo_integrate_segment computes, to the bit. The shadow rays are the plain
 * instances (no recursion, which GLSL forbids).
 */
#ifndef SVO_LIGHT_H
#define SVO_LIGHT_H

#include "svo_traverse.h"

/* A scene direction in lattice space: not renormalized, so t stays the scene distance. */
SVO_INLINE svo_vec3 svo_to_lattice(SVO_CTX_PARAM svo_vec3 v)
{
    return svo_v3(svo_dot(svo_xyz(SVO_SCENE.lat_x), v), svo_dot(svo_xyz(SVO_SCENE.lat_y), v),
                  svo_dot(svo_xyz(SVO_SCENE.lat_z), v));
}

/* The way from a scene point to the light. */
SVO_STRUCT_BEGIN(svo_light_path)
    svo_vec3 l;   /* unit scene direction toward the light */
    float dist;   /* scene distance to it; SVO_BIG for a directional light */
SVO_STRUCT_END(svo_light_path)

/* The light seen from the eye-relative scene point p: a point light at SVO_SCENE.light
 * (at p itself: any direction, distance 0), or the directional light's direction. */
SVO_INLINE svo_light_path svo_light_from(SVO_CTX_PARAM svo_vec3 p)
{
    svo_light_path r;
    r.l = svo_xyz(SVO_SCENE.light);
    r.dist = SVO_BIG;
    if (SVO_SCENE.lighting.y != SVO_LIGHT_DIRECTIONAL) {
        svo_vec3 to_light = svo_sub(svo_xyz(SVO_SCENE.light), p);
        r.dist = svo_length(to_light);
        r.l = r.dist > 0.0f ? svo_scale(to_light, 1.0f / r.dist) : svo_v3(0.0f, 1.0f, 0.0f);
    }
    return r;
}

/* Henyey-Greenstein times 4 pi at cos = w_in . w_out: (1 - g^2) / (1 + g^2 - 2 g cos)^1.5,
 * 1 at g = 0; |g| <= 0.99 keeps the denominator above 1e-6. */
SVO_INLINE float svo_phase_hg(float g, float c)
{
    float q = 1.0f + g * g - 2.0f * g * svo_maxf(-1.0f, svo_minf(1.0f, c));
    return (1.0f - g * g) / (q * svo_sqrtf(q));
}

/* 1 - exp(-x) for x >= 0, without the cancellation of the subtraction for small x (a
 * float's 1 - exp(-1e-4) keeps 3 digits): the series below 1/32 (error under x^5 / 120). */
SVO_INLINE float svo_one_minus_exp(float x)
{
    if (x < 0.03125f)
        return x * (1.0f - x * (0.5f - x * (0.16666667f - x * 0.041666668f)));
    return 1.0f - svo_expf(-x);
}


/* Optical depth from the lattice point o along the lattice direction d (t the scene
 * distance) over [0, dist] inside the data box: the smoke's shadow rays and, in scatter
 * lighting, the platform's. Texture mode marches at the shadow step (SVO_SCENE.shadow.x). */
SVO_INLINE svo_march svo_shadow_march(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float dist)
{
    svo_rebase b = svo_rebase_segment(SVO_CTX o, d, 0.0f, dist);
    float stop = SVO_SCENE.shadow.y;
    if (b.hit == 0)
        return svo_march_none();
#if defined(SVO_ONLY_MODE)
#if SVO_ONLY_MODE == SVO_MODE_TEXTURE
    return svo_march_texture_step(SVO_CTX b.p, d, b.u0, b.u1, stop, SVO_SCENE.shadow.x);
#else
    return svo_integrate_octree(SVO_CTX b.p, d, b.u0, b.u1, stop);
#endif
#else
    if (SVO_SCENE.mode.x == SVO_MODE_TEXTURE)
        return svo_march_texture_step(SVO_CTX b.p, d, b.u0, b.u1, stop, SVO_SCENE.shadow.x);
    return svo_integrate_octree(SVO_CTX b.p, d, b.u0, b.u1, stop);
#endif
}

/* What the lit instances return: svo_march's counts, the in-scattered colour, the
 * segments integrated, and where the integration paused (pause 1: after the segment
 * ending at t_end, its work budget spent; 0: the ray is done). */
SVO_STRUCT_BEGIN(svo_lit_march)
    float tau;
    int nodes;
    int samples;
    svo_vec3 color;
    int segments;
    float t_end;
    int pause;
SVO_STRUCT_END(svo_lit_march)

/* A camera ray as its segments need it: the traversal's lattice origin o (re-based inside
 * the box, svo_rebase_segment) and direction d, the unit scene direction sd, t0, the
 * scene distance from the eye (the scene's origin) to o, tau0, the optical depth of the
 * part already integrated by earlier passes, the pass's budget of work (nodes read plus
 * samples taken, shadow rays' included) after which it pauses, in texture mode the step
 * of the march's grid it starts at, and --lod's K (svo_scene.shadow.z; 0: exact). */
SVO_STRUCT_BEGIN(svo_lit_ray)
    svo_vec3 o;
    svo_vec3 d;
    svo_vec3 sd;
    float t0;
    float tau0;
    int budget;
    int first_step;
    float lod;
SVO_STRUCT_END(svo_lit_ray)

#if !defined(SVO_ONLY_LIGHTING) || SVO_ONLY_LIGHTING == SVO_LIGHTING_SCATTER
/* T_light from the T_light texture at the lattice point p (texture mode's cache). */
SVO_INLINE float svo_tlight_texture(SVO_CTX_PARAM svo_vec3 p)
{
    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    return SVO_TEX3_TLIGHT((p.x - lo.x) * SVO_SCENE.tlight_box.x, (p.y - lo.y) * SVO_SCENE.tlight_box.y,
                           (p.z - lo.z) * SVO_SCENE.tlight_box.z);
}

/* The optical depth toward the light at a sub-cube's centre: entry (i, j, k) of the split
 * of 2^ln per axis whose table starts at float e (indices clamped to the split, as
 * GL_CLAMP_TO_EDGE clamps a texture's). */
SVO_INLINE float svo_tlight_sub(SVO_CTX_PARAM int e, int ln, int i, int j, int k)
{
    int last = (1 << ln) - 1;
    i = i < 0 ? 0 : (i > last ? last : i);
    j = j < 0 ? 0 : (j > last ? last : j);
    k = k < 0 ? 0 : (k > last ? last : k);
    return SVO_TLIGHT(e + 2 + (((i << ln) + j) << ln) + k);
}

/* The sub-cube coordinate of the lattice point u (from the root's corner) along one axis of
 * a leaf of edge 2^ls split 2^ln times: in sub-cube edges from the leaf's corner, less 1/2
 * (so the centres are at integers). The voxel holding u is clamped as a float (see
 * svo_parallel_cell) to find the corner. */
SVO_INLINE float svo_tlight_sub_coord(float u, float last, int ls, int ln)
{
    int v = svo_ftoi(svo_maxf(0.0f, svo_minf(last, svo_floorf(u))));
    float corner = svo_itof(v & ~((1 << ls) - 1));
    return (u - corner) * svo_itof(1 << ln) / svo_itof(1 << ls) - 0.5f;
}

/* The octree's cached T_light for the leaf at slot and a segment's midpoint p in it
 * (lattice): the slot's float, or, for a split leaf (a negative float), exp(-tau) of the
 * trilinear blend of the optical depths at its sub-cubes' centres around p (the cache
 * buffer's layout: svo_shared.h). Blending tau, not T_light, keeps a linear change of tau
 * across a uniform leaf exact. */
SVO_INLINE float svo_tlight_leaf(SVO_CTX_PARAM svo_vec3 p, int slot)
{
    float v = SVO_TLIGHT(slot);
#if defined(SVO_ONLY_SHADOW_CACHE) && SVO_ONLY_SHADOW_CACHE == 1
    /* A program for a cache without split leaves (svo_scene.lighting.z 0): llvmpipe runs
     * every branch of the leaf step at every step of the traversal, reads included. */
    return v;
#else
    if (v >= 0.0f)
        return v;
    int e = SVO_SCENE.image.w + svo_ftoi(svo_minf(-v, 16777216.0f)) - 1;
    int ls = svo_ftoi(SVO_TLIGHT(e));
    int ln = svo_ftoi(SVO_TLIGHT(e + 1));
    float last = svo_itof((1 << svo_stack_depth(SVO_SCENE.mode.w)) - 1);
    svo_vec3 u = svo_sub(p, svo_xyz(SVO_SCENE.data_min));
    float fx = svo_tlight_sub_coord(u.x, last, ls, ln);
    float fy = svo_tlight_sub_coord(u.y, last, ls, ln);
    float fz = svo_tlight_sub_coord(u.z, last, ls, ln);
    float bx = svo_floorf(fx), by = svo_floorf(fy), bz = svo_floorf(fz);
    float ax = fx - bx, ay = fy - by, az = fz - bz;
    int i = svo_ftoi(svo_maxf(-1.0f, bx)), j = svo_ftoi(svo_maxf(-1.0f, by)), k = svo_ftoi(svo_maxf(-1.0f, bz));
    float c00 = svo_tlight_sub(SVO_CTX e, ln, i, j, k) * (1.0f - ax) + svo_tlight_sub(SVO_CTX e, ln, i + 1, j, k) * ax;
    float c10 = svo_tlight_sub(SVO_CTX e, ln, i, j + 1, k) * (1.0f - ax) +
                svo_tlight_sub(SVO_CTX e, ln, i + 1, j + 1, k) * ax;
    float c01 = svo_tlight_sub(SVO_CTX e, ln, i, j, k + 1) * (1.0f - ax) +
                svo_tlight_sub(SVO_CTX e, ln, i + 1, j, k + 1) * ax;
    float c11 = svo_tlight_sub(SVO_CTX e, ln, i, j + 1, k + 1) * (1.0f - ax) +
                svo_tlight_sub(SVO_CTX e, ln, i + 1, j + 1, k + 1) * ax;
    float tau = (c00 * (1.0f - ay) + c10 * ay) * (1.0f - az) + (c01 * (1.0f - ay) + c11 * ay) * az;
    return svo_expf(-tau);
#endif
}

/* --shadows cache: T_light of the leaf at slot (octree), or of the texture at the
 * segment's midpoint p (texture mode). */
SVO_INLINE float svo_cached_tlight(SVO_CTX_PARAM svo_vec3 p, int slot)
{
#if defined(SVO_ONLY_MODE)
#if SVO_ONLY_MODE == SVO_MODE_TEXTURE
    return svo_tlight_texture(SVO_CTX p);
#else
    return svo_tlight_leaf(SVO_CTX p, slot);
#endif
#else
    if (SVO_SCENE.mode.x == SVO_MODE_TEXTURE)
        return svo_tlight_texture(SVO_CTX p);
    return svo_tlight_leaf(SVO_CTX p, slot);
#endif
}

/* The phase at a segment's midpoint (scene distance lr.t0 + tm from the eye): 1 at g = 0,
 * where the light's direction is not needed. w_in . w_out = (-l) . (-sd) = l . sd for the
 * direction l toward the light. */
SVO_INLINE float svo_lit_phase(SVO_CTX_PARAM svo_lit_ray lr, float tm)
{
    float g = SVO_SCENE.light_color.w;
    float p = 1.0f;
    if (g != 0.0f)
        p = svo_phase_hg(g, svo_dot(svo_light_from(SVO_CTX svo_scale(lr.sd, lr.t0 + tm)).l, lr.sd));
    return p;
}

/* A segment of optical depth x with --shadows cache: T_cam = exp(-tau) of the optical depth
 * in front of it (as svo_lit_segment has it), T_light from the cache at its midpoint tm (the
 * leaf at slot), the phase p. */
SVO_INLINE svo_lit_march svo_lit_cached(SVO_CTX_PARAM svo_lit_ray lr, svo_lit_march r, float x, float tm,
                                        float p, int slot)
{
    float lit = p * svo_cached_tlight(SVO_CTX svo_madd(lr.o, lr.d, tm), slot);
    float w = svo_expf(-(lr.tau0 + r.tau)) * svo_one_minus_exp(x) * SVO_SCENE.ambient.w;
    svo_vec3 c = svo_add(svo_scale(svo_xyz(SVO_SCENE.light_color), lit), svo_xyz(SVO_SCENE.ambient));
    r.color = svo_madd(r.color, c, w);
    return r;
}

/* The sub-segments of an octree segment of optical depth x under --shadows ray: enough that
 * each has at most SVO_SPLIT_TAU, at most SVO_SPLIT_MAX (1: not split). One T_light per
 * segment errs by a factor of about exp(x^2 / 24) on a thick merged leaf (docs/lighting.md,
 * "Accuracy"), so thick segments take a shadow ray per sub-segment. Texture mode's segments
 * are its march's steps, which --step sets: not split. */
#define SVO_SPLIT_TAU 0.03125f
#define SVO_SPLIT_MAX 64
SVO_INLINE int svo_lit_split_count(SVO_CTX_PARAM float x)
{
    if (SVO_SCENE.image.z != SVO_SHADOWS_RAY || !(x > SVO_SPLIT_TAU))
        return 1;
#if defined(SVO_ONLY_MODE)
#if SVO_ONLY_MODE == SVO_MODE_TEXTURE
    return 1;
#endif
#else
    if (SVO_SCENE.mode.x == SVO_MODE_TEXTURE)
        return 1;
#endif
    return svo_ftoi(svo_minf(svo_itof(SVO_SPLIT_MAX), -svo_floorf(-x / SVO_SPLIT_TAU)));
}

/* (1 - exp(-z)) / z, 1 at z = 0. */
SVO_INLINE float svo_lit_g(float z)
{
    return z > 0.0f ? svo_one_minus_exp(z) / z : 1.0f;
}

/* A sub-segment of camera optical depth y whose optical depth toward the light changes by q
 * across it, linearly (q from its neighbours' shadow rays): the integral of T_cam T_light
 * over it against the midpoint's (1 - exp(-y)) T_light(mid), exp(q/2) g(y + q) / g(y),
 * so that a uniform leaf's linear change of tau is integrated exactly. q is clamped to
 * |q| <= y, what the leaf's own smoke can change (more is an edge, which a line would
 * overshoot), to T_light <= 1 at both ends, and to 1; y to 1e6, where the ratio is 1 to
 * 1e-6 (g(inf) would be 0 / 0). */
SVO_INLINE float svo_lit_linear(float y, float q, float tau_mid)
{
    y = svo_minf(y, 1e6f);
    float lim = svo_minf(svo_minf(y, 2.0f * tau_mid), 1.0f);
    q = svo_maxf(-lim, svo_minf(lim, q));
    return svo_expf(0.5f * q) * svo_lit_g(y + q) / svo_lit_g(y);
}

/* Where piece k of n of the segment [ta, tb] begins (piece k - 1 ends): ta, ta + k h, tb. */
SVO_INLINE float svo_lit_cut(float ta, float tb, float h, int k, int n)
{
    return k == 0 ? ta : (k == n ? tb : ta + svo_itof(k) * h);
}

/* A piece of camera optical depth y: T_cam = exp(-(tau0 + front)), T_light t_light, the
 * phase p. */
SVO_INLINE svo_lit_march svo_lit_piece(SVO_CTX_PARAM svo_lit_ray lr, svo_lit_march r, float y, float front,
                                       float t_light, float p)
{
    float w = svo_expf(-(lr.tau0 + front)) * svo_one_minus_exp(y) * SVO_SCENE.ambient.w;
    float lit = p * t_light;
    svo_vec3 c = svo_add(svo_scale(svo_xyz(SVO_SCENE.light_color), lit), svo_xyz(SVO_SCENE.ambient));
    r.color = svo_madd(r.color, c, w);
    return r;
}

/* A segment [ta, tb] of extinction ext with --shadows ray or off, in n equal pieces
 * (svo_lit_split_count; 1: the segment itself), each with its exact T_cam = exp(-tau) of the
 * optical depth in front of it (the ray's tau0 with r's and the pieces' before), its phase
 * and T_light by a shadow ray from its midpoint through the same traversal (or 1). The
 * rays are cast one piece ahead (one call site, which llvmpipe runs at every step of the
 * traversal whether a lane needs it or not), so that a piece of a split segment knows its
 * neighbours' and follows T_light's slope (svo_lit_linear). When the pass's budget runs out
 * before the last piece the pass pauses inside the leaf at r.t_end (r.pause 1), with r.tau
 * set so that the traversal's adding ext (tb - ta) leaves the optical depth up to there:
 * the next pass goes on from that point. */
SVO_INLINE svo_lit_march svo_lit_segment(SVO_CTX_PARAM svo_lit_ray lr, svo_lit_march r, float ext, float ta,
                                         float tb, int n)
{
    float tau = r.tau;
    float h = (tb - ta) / svo_itof(n);
    /* Pieces k - 2 and k - 1: optical depths toward the light (past 64, T_light < 2e-28,
     * taken as 64 for the slope), and k - 1's own depth and phase. */
    float c2 = 0.0f, c1 = 0.0f, raw1 = 0.0f, p1 = 1.0f;
    for (int k = 0; k <= n; k++) {
        float raw = 0.0f, pk = 1.0f;
        if (k < n) {
            float tm = 0.5f * (svo_lit_cut(ta, tb, h, k, n) + svo_lit_cut(ta, tb, h, k + 1, n));
            svo_light_path lp = svo_light_from(SVO_CTX svo_scale(lr.sd, lr.t0 + tm));
            if (SVO_SCENE.image.z == SVO_SHADOWS_RAY) {
                svo_march m = svo_shadow_march(SVO_CTX svo_madd(lr.o, lr.d, tm), svo_to_lattice(SVO_CTX lp.l),
                                               lp.dist);
                raw = m.tau;
                r.nodes += m.nodes;
                r.samples += m.samples;
            }
            pk = svo_phase_hg(SVO_SCENE.light_color.w, svo_dot(lp.l, lr.sd));
        }
        float ck = svo_minf(raw, 64.0f);
        if (k > 0) {
            float s0 = svo_lit_cut(ta, tb, h, k - 1, n), s1 = svo_lit_cut(ta, tb, h, k, n);
            float y = ext * (s1 - s0);
            float t_light = SVO_SCENE.image.z == SVO_SHADOWS_RAY ? svo_expf(-raw1) : 1.0f;
            if (n > 1)
                t_light *= svo_lit_linear(y, k == 1 ? ck - c1 : (k == n ? c1 - c2 : 0.5f * (ck - c2)), c1);
            r = svo_lit_piece(SVO_CTX lr, r, y, k == 1 ? tau : tau + ext * (s0 - ta), t_light, p1);
            if (k < n && r.nodes + r.samples >= lr.budget) {
                r.tau = tau + ext * (s1 - ta) - ext * (tb - ta);
                r.t_end = s1;
                r.pause = 1;
                return r;
            }
        }
        c2 = c1;
        c1 = ck;
        raw1 = raw;
        p1 = pk;
    }
    return r;
}

/* One segment [ta, tb] of extinction ext (per scene unit), the leaf at slot (texture mode:
 * the step's number), added to r, whose tau with the ray's tau0 is the optical depth in
 * front of it: its opacity and the light scattered toward the eye at its midpoint, in
 * shadow by a ray through the same traversal or by the cache. */
SVO_INLINE svo_lit_march svo_lit_leaf(SVO_CTX_PARAM svo_lit_ray lr, svo_lit_march r, float ext,
                                      float ta, float tb, int slot)
{
#if defined(SVO_ONLY_SHADOW_CACHE) && SVO_ONLY_SHADOW_CACHE != 0
    float tm = 0.5f * (ta + tb);
    r = svo_lit_cached(SVO_CTX lr, r, ext * (tb - ta), tm, svo_lit_phase(SVO_CTX lr, tm), slot);
#elif defined(SVO_ONLY_SHADOW_CACHE)
    r = svo_lit_segment(SVO_CTX lr, r, ext, ta, tb, svo_lit_split_count(SVO_CTX ext * (tb - ta)));
#else
    float tm = 0.5f * (ta + tb);
    if (SVO_SCENE.image.z == SVO_SHADOWS_CACHE)
        r = svo_lit_cached(SVO_CTX lr, r, ext * (tb - ta), tm, svo_lit_phase(SVO_CTX lr, tm), slot);
    else
        r = svo_lit_segment(SVO_CTX lr, r, ext, ta, tb, svo_lit_split_count(SVO_CTX ext * (tb - ta)));
#endif
    r.segments++;
#if defined(SVO_ONLY_SHADOW_CACHE) && SVO_ONLY_SHADOW_CACHE != 0
    r.t_end = tb;
    r.pause = r.nodes + r.samples >= lr.budget ? 1 : 0;
#else
    if (r.pause == 0) { /* else svo_lit_segment paused inside the leaf */
        r.t_end = tb;
        r.pause = r.nodes + r.samples >= lr.budget ? 1 : 0;
    }
#endif
    return r;
}

/* r with nothing scattered, not paused. */
SVO_INLINE svo_lit_march svo_lit_begin(svo_lit_march r)
{
    r.color = svo_v3(0.0f, 0.0f, 0.0f);
    r.segments = 0;
    r.t_end = 0.0f;
    r.pause = 0;
    return r;
}

/* The lit instances of the traversals: their leaf step is svo_lit_leaf. With --lod (the C
 * build, and GLSL programs built with SVO_LOD) the lattice traversal integrates a node
 * smaller than K times its distance from the eye whole, its slot's T_light being the node's
 * (svo_shadow_cache_lists_make's parents). */
#if !defined(SVO_GLSL) || defined(SVO_LOD)
#define SVO_TRAV_LOD(hs, t) (svo_itof(hs) < lit.lod * (lit.t0 + (t)))
#endif
#define SVO_TRAV_RESULT svo_lit_march
#define SVO_TRAV_PARAMS , svo_lit_ray lit
#define SVO_TRAV_INIT(r) r = svo_lit_begin(r)
#define SVO_TRAV_LEAF(r, ext, ta, tb, slot) r = svo_lit_leaf(SVO_CTX lit, r, ext, ta, tb, slot)
#define SVO_TRAV_PAUSE(r) (r.pause != 0)
#define SVO_TRAV_FIRST_STEP lit.first_step
#define SVO_TRAV_REVELLES svo_traverse_revelles_lit
#define SVO_TRAV_HDDA svo_traverse_hdda_lit
#define SVO_TRAV_LATTICE svo_traverse_lattice_lit
#define SVO_TRAV_TEXTURE svo_march_texture_lit
#include "svo_traverse_revelles.h"
#include "svo_traverse_hdda.h"
#include "svo_traverse_lattice.h"
#include "svo_traverse_texture.h"
#undef SVO_TRAV_RESULT
#undef SVO_TRAV_PARAMS
#undef SVO_TRAV_INIT
#undef SVO_TRAV_LEAF
#undef SVO_TRAV_PAUSE
#undef SVO_TRAV_FIRST_STEP
#undef SVO_TRAV_REVELLES
#undef SVO_TRAV_HDDA
#undef SVO_TRAV_LATTICE
#undef SVO_TRAV_TEXTURE
#undef SVO_TRAV_LOD

/* Texture mode's lit march over the re-based ray b from the ray's first_step, its t_end
 * the step to go on from. */
SVO_INLINE svo_lit_march svo_lit_texture(SVO_CTX_PARAM svo_rebase b, svo_vec3 d, float stop,
                                         svo_lit_ray lr)
{
    svo_lit_march r = svo_march_texture_lit(SVO_CTX b.p, d, b.u0, b.u1, stop, SVO_SCENE.params.y, lr);
    r.t_end = svo_itof(lr.first_step + r.segments);
    return r;
}

/* The lit integration of the camera ray from the lattice point o along the lattice
 * direction d (scene direction sd, from the eye at the scene's origin) up to the box's
 * exit, re-based as svo_integrate_segment(o, d, 0, SVO_BIG, tau_stop) is, so its tau is
 * that one's; by the scene's mode and traversal (SVO_ONLY_* as in svo_integrate). A pass
 * (svo_scene.h's svo_scatter_pass) goes on from t (a previous pass's t_end; any t below
 * the box's entry starts there) with the optical depth tau0 in front, for a budget of work.
 * In texture mode t and t_end are steps of the march's grid instead (t < 0: step 0), so a
 * pass goes on with the very steps one march would take. */
SVO_INLINE svo_lit_march svo_integrate_lit(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, svo_vec3 sd,
                                           float t, float tau0, float tau_stop, int budget)
{
    svo_rebase b = svo_rebase_segment(SVO_CTX o, d, 0.0f, SVO_BIG);
    svo_lit_ray lr;
    lr.o = b.p;
    lr.d = d;
    lr.sd = sd;
    lr.t0 = b.t0;
    lr.tau0 = tau0;
    lr.budget = budget;
    lr.first_step = t > 0.0f ? svo_ftoi(t) : 0;
    lr.lod = SVO_SCENE.shadow.z;
    if (b.hit == 0) {
        svo_lit_march r;
        r.tau = 0.0f;
        r.nodes = 0;
        r.samples = 0;
        return svo_lit_begin(r);
    }
    float u0 = svo_maxf(b.u0, t);
    float stop = tau_stop - tau0;
#if defined(SVO_ONLY_MODE)
#if SVO_ONLY_MODE == SVO_MODE_TEXTURE
    return svo_lit_texture(SVO_CTX b, d, stop, lr);
#elif SVO_ONLY_TRAVERSAL == SVO_TRAVERSAL_HDDA
    return svo_traverse_hdda_lit(SVO_CTX b.p, d, u0, b.u1, stop, lr);
#elif SVO_ONLY_TRAVERSAL == SVO_TRAVERSAL_LATTICE
    return svo_traverse_lattice_lit(SVO_CTX b.p, d, u0, b.u1, stop, lr);
#else
    return svo_traverse_revelles_lit(SVO_CTX b.p, d, u0, b.u1, stop, lr);
#endif
#else
    if (SVO_SCENE.mode.x == SVO_MODE_TEXTURE)
        return svo_lit_texture(SVO_CTX b, d, stop, lr);
    if (SVO_SCENE.mode.y == SVO_TRAVERSAL_HDDA)
        return svo_traverse_hdda_lit(SVO_CTX b.p, d, u0, b.u1, stop, lr);
    if (SVO_SCENE.mode.y == SVO_TRAVERSAL_LATTICE)
        return svo_traverse_lattice_lit(SVO_CTX b.p, d, u0, b.u1, stop, lr);
    return svo_traverse_revelles_lit(SVO_CTX b.p, d, u0, b.u1, stop, lr);
#endif
}
#endif

#endif
