/* svo_traverse.h - ray integration through the packed octree and through the 3D texture,
 * written once for GLSL and C (see svo_shared.h for the common subset).
 *
 * In C (C11, GCC or Clang, -lm) this header stands alone: a ray's optical depth through a
 * .svo's array, in the tree's lattice (voxel (i, j, k) is the cube [i, i+1) x [j, j+1) x
 * [k, k+1)):
 *
 *   svo_cpu_ctx ctx = {0};                // in place of the GPU's bindings (svo_shared.h)
 *   ctx.nodes = p.nodes;                  // p: svo_packed_read (formats/svo_packed.h)
 *   svo_cpu_lattice_scene(&ctx.scene, p.dims, p.depth, p.int_count, sigma, p.value_scale);
 *   svo_march m = svo_integrate_segment(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG); // |d| = 1
 *   // m.tau = sigma * sum(density * length) along o + t d, t in voxels
 *
 * In GLSL, and inside svo_scene.h, the same functions take SVO_CTX first:
 *
 *   svo_span s = svo_box_span(o, d, svo_xyz(SVO_SCENE.data_min), svo_xyz(SVO_SCENE.data_max));
 *   svo_march m = svo_traverse_revelles(SVO_CTX o, d, s.t0, s.t1, tau_stop);
 *   // m.tau: sigma_scale * sum(density * length) over [t0, t1]; m.nodes, m.samples: counts
 *
 * Rays are o + t d with |d| = 1, so t is a distance in scene units. The octree's root spans
 * data_min .. root_max (2^depth voxels per axis; the data's dims are a corner of it, the
 * rest is empty), and every leaf is integrated exactly: its density times the length of
 * the ray inside it. A traversal is one function taking (o, d, tmin, tmax, tau_stop); to
 * add one, give it an SVO_TRAVERSAL_* number in svo_shared.h and a case in
 * svo_integrate_octree() below.
 */
#ifndef SVO_TRAVERSE_H
#define SVO_TRAVERSE_H

#include "svo_shared.h"

/* Upper bound on texture samples along one ray, so a tiny --step cannot hang a GPU. */
#define SVO_MAX_SAMPLES 1048576

/* A direction component below this in magnitude is taken as parallel to its axis (no
 * division: t-values stay below SVO_BIG for coordinates up to 1e9). Over a path of length L
 * the true ray moves less than 1e-20 L along that axis, which no float position resolves. */
#define SVO_TINY_DIR 1.0e-20f
/* A parallel axis's side rule: a component <= -SVO_NEG_SIDE (a normal float, so GPUs that
 * flush subnormals agree with C) keeps the ray in cells (lo, hi], anything else (+0.0, -0.0,
 * subnormals, tiny positives) in [lo, hi). So a ray starting exactly on a face goes where
 * its sign sends it, and +-0.0 and subnormals behave as +0.0. */
#define SVO_NEG_SIDE 1.0e-37f
/* Extinction (sigma * density, tau per scene unit) is capped here, so tau stays finite for
 * any density and --sigma-scale: such a voxel is opaque over any chord longer than 1e-29. */
#define SVO_MAX_EXTINCTION 1.0e30f

/* Upper bound on loop iterations of one octree traversal, so no array can hang a GPU. A
 * line crosses at most 3 * 2^L - 2 of the 8^L cells of level L, so a valid tree of depth
 * 16 has fewer than 3 * 2^17 frames, each of at most 4 children and one pop: under 2^21
 * iterations. Twice that never cuts a valid ray short. */
#define SVO_MAX_VISITS 4194304

SVO_STRUCT_BEGIN(svo_march)
    float tau;    /* optical depth, sigma_scale applied */
    int nodes;    /* octree slots read */
    int samples;  /* leaves integrated (octree) or texture fetches (texture) */
SVO_STRUCT_END(svo_march)

SVO_STRUCT_BEGIN(svo_span)
    float t0;
    float t1;
    int hit;      /* 1 when t0 < t1 */
SVO_STRUCT_END(svo_span)

/* No optical depth, nothing read: a ray that misses. */
SVO_INLINE svo_march svo_march_none(void)
{
    svo_march r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;
    return r;
}

/* 1 when the ray is taken as parallel to an axis (|d| < SVO_TINY_DIR). */
SVO_INLINE int svo_dir_parallel(float d) { return svo_absf(d) < SVO_TINY_DIR ? 1 : 0; }

/* 1 when o lies in the slab of a parallel axis: [lo, hi), or (lo, hi] for d <= -NEG_SIDE. */
SVO_INLINE int svo_parallel_inside(float o, float d, float lo, float hi)
{
    if (d <= -SVO_NEG_SIDE)
        return (o > lo && o <= hi) ? 1 : 0;
    return (o >= lo && o < hi) ? 1 : 0;
}

/* Entry and exit t of the slab lo <= x < hi along one axis. A parallel axis (see
 * SVO_TINY_DIR; +0.0 and -0.0 included) is tested by position instead of divided by, so no
 * infinity or NaN is ever made: inside the slab the axis does not limit the ray
 * (-BIG, BIG), outside it the ray misses (BIG, -BIG). */
SVO_INLINE float svo_slab_enter(float o, float d, float lo, float hi)
{
    if (svo_dir_parallel(d) != 0)
        return svo_parallel_inside(o, d, lo, hi) != 0 ? -SVO_BIG : SVO_BIG;
    return d > 0.0f ? (lo - o) / d : (hi - o) / d;
}

SVO_INLINE float svo_slab_exit(float o, float d, float lo, float hi)
{
    if (svo_dir_parallel(d) != 0)
        return svo_parallel_inside(o, d, lo, hi) != 0 ? SVO_BIG : -SVO_BIG;
    return d > 0.0f ? (hi - o) / d : (lo - o) / d;
}

SVO_INLINE float svo_max3(float a, float b, float c) { return svo_maxf(a, svo_maxf(b, c)); }
SVO_INLINE float svo_min3(float a, float b, float c) { return svo_minf(a, svo_minf(b, c)); }

/* The part of the ray o + t d (t unbounded) inside the box [lo, hi). */
SVO_INLINE svo_span svo_box_span(svo_vec3 o, svo_vec3 d, svo_vec3 lo, svo_vec3 hi)
{
    svo_span s;
    s.t0 = svo_max3(svo_slab_enter(o.x, d.x, lo.x, hi.x), svo_slab_enter(o.y, d.y, lo.y, hi.y),
                    svo_slab_enter(o.z, d.z, lo.z, hi.z));
    s.t1 = svo_min3(svo_slab_exit(o.x, d.x, lo.x, hi.x), svo_slab_exit(o.y, d.y, lo.y, hi.y),
                    svo_slab_exit(o.z, d.z, lo.z, hi.z));
    s.hit = s.t0 < s.t1 ? 1 : 0;
    return s;
}

/* 1 when the span may hold part of the ray: t0 < t1 up to the rounding of t-values taken
 * from a far origin (1e-6 relative, a few float ulps). At t = 1e5 a float resolves 0.008, so
 * a box 1e-3 across could otherwise be missed; svo_integrate_segment decides exactly. */
SVO_INLINE int svo_span_maybe(svo_span s)
{
    return s.t0 - s.t1 <= 1.0e-6f * (svo_absf(s.t0) + svo_absf(s.t1)) ? 1 : 0;
}

/* ---- Revelles, Urena and Lastra (2000), "An efficient parametric algorithm for octree
 * traversal", iterative with a fixed stack of one frame per level.
 *
 * The ray is mirrored so every direction component is >= 0: for an axis with d < 0 the
 * entry and exit planes swap and bit a of that axis is set, and the child visited as octant
 * c in mirrored space is octant c ^ a in memory. Octant bits are ours, x = 4, y = 2, z = 1
 * (the paper's Table 1 has the x and z bits the other way round; its published errata swap
 * them). An axis with d == 0 (either sign) is not mirrored: its t0, t1 are -BIG, BIG, and
 * its mid-plane value tm, which the paper defines as +-infinity depending on which side of
 * the mid-plane the origin lies, is taken from the bits of the voxel column holding the
 * origin (parallel_cell), so it stays exact at every level. */

/* tm of one axis for a node at the given level: the t where the ray crosses the node's
 * mid-plane. shift = depth - 1 - level selects the bit of parallel_cell for that split. */
SVO_INLINE float svo_revelles_mid(float t0, float t1, int parallel, int parallel_cell, int shift)
{
    if (parallel != 0)
        return ((parallel_cell >> shift) & 1) != 0 ? -SVO_BIG : SVO_BIG;
    return 0.5f * (t0 + t1);
}

/* First child hit (the paper's first_node): the entry plane is the axis of the largest t0;
 * along each other axis the ray is in the upper half if it crossed that mid-plane first. */
SVO_INLINE int svo_revelles_first(float t0x, float t0y, float t0z, float tmx, float tmy,
                                  float tmz)
{
    int c = 0;
    if (t0x >= t0y && t0x >= t0z) {
        if (tmy < t0x) c |= 2;
        if (tmz < t0x) c |= 1;
    } else if (t0y >= t0z) {
        if (tmx < t0y) c |= 4;
        if (tmz < t0y) c |= 1;
    } else {
        if (tmx < t0z) c |= 4;
        if (tmy < t0z) c |= 2;
    }
    return c;
}

/* Next child after c (the paper's new_node): leave through the nearest exit plane; 8 when
 * that plane is the parent's own. */
SVO_INLINE int svo_revelles_next(int c, float t1x, float t1y, float t1z)
{
    if (t1x < t1y) {
        if (t1x < t1z)
            return (c & 4) != 0 ? 8 : (c | 4);
    } else if (t1y < t1z) {
        return (c & 2) != 0 ? 8 : (c | 2);
    }
    return (c & 1) != 0 ? 8 : (c | 1);
}

/* The octant bits a ray is mirrored by (x = 4, y = 2, z = 1): the axes it falls along.
 * Parallel axes are never mirrored (their octant comes from svo_parallel_column). */
SVO_INLINE int svo_mirror_bits(svo_vec3 d)
{
    return ((svo_dir_parallel(d.x) == 0 && d.x < 0.0f) ? 4 : 0) |
           ((svo_dir_parallel(d.y) == 0 && d.y < 0.0f) ? 2 : 0) |
           ((svo_dir_parallel(d.z) == 0 && d.z < 0.0f) ? 1 : 0);
}

SVO_INLINE int svo_parallel_cell(float o, float d, float lo, float cell, int depth)
{
    /* Clamped as a float: a far origin (or NaN) must not reach the int conversion. The
     * side rule of svo_parallel_inside: exactly on a plane, (lo, hi] takes the cell below.
     * On svo-view's lattice (cell 1, lo an integer) the origin's own floor is taken, as
     * o - lo would round a fraction within a float ulp of the next plane up to it. */
    int lattice = (cell == 1.0f && svo_floorf(lo) == lo) ? 1 : 0;
    float u = lattice != 0 ? o : (o - lo) / cell;
    float f = svo_floorf(u);
    if (d <= -SVO_NEG_SIDE && f == u)
        f = f - 1.0f;
    if (lattice != 0)
        f = svo_maxf(-1.0f, svo_minf(svo_itof(1 << depth), f - lo));
    int last = (1 << depth) - 1;
    return f >= 0.0f ? (f < svo_itof(last) ? svo_ftoi(f) : last) : 0;
}

/* The origin's voxel column along a parallel axis (svo_parallel_cell), 0 along any other. */
SVO_INLINE int svo_parallel_column(float o, float d, float lo, float cell, int depth)
{
    return svo_dir_parallel(d) != 0 ? svo_parallel_cell(o, d, lo, cell, depth) : 0;
}

/* A tree depth clamped to 1..SVO_STACK_DEPTH, so no header value can overrun a traversal's
 * per-level arrays. */
SVO_INLINE int svo_stack_depth(int depth)
{
    return depth < 1 ? 1 : (depth > SVO_STACK_DEPTH ? SVO_STACK_DEPTH : depth);
}

/* ---- The traversals. Each file holds one traversal as a template (svo_shader_template:
 * expanded at every #include), made here for the optical depth alone and again by
 * svo_light.h for the lit image, so that both are the same source: the includer names the
 * function (SVO_TRAV_REVELLES, _HDDA, _LATTICE, and _TEXTURE below), its result (SVO_TRAV_RESULT, with tau,
 * nodes and samples), its parameters after tau_stop (SVO_TRAV_PARAMS) and what it does to
 * the result r at its start (SVO_TRAV_INIT(r)) and at each leaf span [ta, tb] of
 * extinction ext before adding the leaf's optical depth (SVO_TRAV_LEAF(r, ext, ta, tb,
 * slot), slot the leaf's index in the node array; texture mode: the step's number),
 * and when, besides tau > tau_stop, it stops after a leaf (SVO_TRAV_PAUSE(r)). Here none
 * does anything, which leaves the optical depth's code as it was. The lattice traversal
 * also takes SVO_TRAV_LOD(hs, t): when defined and true for a parent whose cube (edge hs
 * voxels) the ray enters at t, the parent is integrated as one leaf of its mean density
 * (svo_integrate_segment_lod below; svo_light.h's lit instance), its own slot passed to
 * SVO_TRAV_LEAF. */
#define SVO_TRAV_RESULT svo_march
#define SVO_TRAV_PARAMS
#define SVO_TRAV_INIT(r)
#define SVO_TRAV_LEAF(r, ext, ta, tb, slot)
#define SVO_TRAV_PAUSE(r) (0 != 0)
#define SVO_TRAV_REVELLES svo_traverse_revelles
#define SVO_TRAV_HDDA svo_traverse_hdda
#define SVO_TRAV_LATTICE svo_traverse_lattice
#include "svo_traverse_revelles.h"
#include "svo_traverse_hdda.h"
#include "svo_traverse_lattice.h"
#undef SVO_TRAV_RESULT
#undef SVO_TRAV_PARAMS
#undef SVO_TRAV_INIT
#undef SVO_TRAV_LEAF
#undef SVO_TRAV_PAUSE
#undef SVO_TRAV_REVELLES
#undef SVO_TRAV_HDDA
#undef SVO_TRAV_LATTICE

/* The octree integration of the current traversal (SVO_SCENE.mode.y). */
SVO_INLINE svo_march svo_integrate_octree(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                          float tmax, float tau_stop)
{
#if defined(SVO_ONLY_TRAVERSAL)
    /* A compiled variant (see SVO_ONLY_MODE below) holds its one traversal. */
#if SVO_ONLY_TRAVERSAL == SVO_TRAVERSAL_HDDA
    return svo_traverse_hdda(SVO_CTX o, d, tmin, tmax, tau_stop);
#elif SVO_ONLY_TRAVERSAL == SVO_TRAVERSAL_LATTICE
    return svo_traverse_lattice(SVO_CTX o, d, tmin, tmax, tau_stop);
#else
    return svo_traverse_revelles(SVO_CTX o, d, tmin, tmax, tau_stop);
#endif
#else
    /* One case per SVO_TRAVERSAL_*; Revelles is the fallback. */
    if (SVO_SCENE.mode.y == SVO_TRAVERSAL_HDDA)
        return svo_traverse_hdda(SVO_CTX o, d, tmin, tmax, tau_stop);
    if (SVO_SCENE.mode.y == SVO_TRAVERSAL_LATTICE)
        return svo_traverse_lattice(SVO_CTX o, d, tmin, tmax, tau_stop);
    return svo_traverse_revelles(SVO_CTX o, d, tmin, tmax, tau_stop);
#endif
}

#define SVO_TRAV_RESULT svo_march
#define SVO_TRAV_PARAMS
#define SVO_TRAV_INIT(r)
#define SVO_TRAV_LEAF(r, ext, ta, tb, slot)
#define SVO_TRAV_PAUSE(r) (0 != 0)
#define SVO_TRAV_FIRST_STEP 0
#define SVO_TRAV_TEXTURE svo_march_texture_step
#include "svo_traverse_texture.h"
#undef SVO_TRAV_RESULT
#undef SVO_TRAV_PARAMS
#undef SVO_TRAV_INIT
#undef SVO_TRAV_LEAF
#undef SVO_TRAV_PAUSE
#undef SVO_TRAV_FIRST_STEP
#undef SVO_TRAV_TEXTURE

/* Texture mode at the scene's step, SVO_SCENE.params.y. */
SVO_INLINE svo_march svo_march_texture(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                       float tmax, float tau_stop)
{
    return svo_march_texture_step(SVO_CTX o, d, tmin, tmax, tau_stop, SVO_SCENE.params.y);
}

/* Optical depth along o + t d, t in [tmin, tmax], by the scene's mode.
 *
 * SVO_ONLY_MODE and SVO_ONLY_TRAVERSAL, when defined (svo-view compiles one program per
 * mode and traversal: runtime/gl_render.c), fix the mode and traversal at compile time
 * instead of reading them from the scene. On a SIMD GPU, llvmpipe included, code that a
 * uniform branch skips still costs: every traversal compiled in keeps its locals and stack
 * arrays in every invocation, and with all three in, a frame of nothing but background took
 * 60 ms on llvmpipe at 512x384 where one traversal takes 15. The C build and the tests'
 * own harnesses leave them undefined and switch on the scene. */
SVO_INLINE svo_march svo_integrate(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin, float tmax,
                                   float tau_stop)
{
#if defined(SVO_ONLY_MODE)
#if SVO_ONLY_MODE == SVO_MODE_TEXTURE
    return svo_march_texture(SVO_CTX o, d, tmin, tmax, tau_stop);
#else
    return svo_integrate_octree(SVO_CTX o, d, tmin, tmax, tau_stop);
#endif
#else
    if (SVO_SCENE.mode.x == SVO_MODE_TEXTURE)
        return svo_march_texture(SVO_CTX o, d, tmin, tmax, tau_stop);
    return svo_integrate_octree(SVO_CTX o, d, tmin, tmax, tau_stop);
#endif
}

/* Where svo_integrate_segment starts a ray's traversal: at p = o + t0 d, over [u0, u1]
 * from p; hit 0 when the segment misses the data box. */
SVO_STRUCT_BEGIN(svo_rebase)
    svo_vec3 p;
    float t0;
    float u0;
    float u1;
    int hit;
SVO_STRUCT_END(svo_rebase)

/* The part of [tmin, tmax] of o + t d inside the data box, with the ray re-based at that
 * part's start p = o + t0 d (one rounding, by fma, so p stays on the line): the traversal's
 * t-values are then distances inside the box, as precise for an eye 1e5 units away as for
 * one beside the box. The ends are the box's entry and exit seen from p, or the caller's
 * limits where those come first (tmax - t0 loses the precision the re-basing wins, so
 * callers pass SVO_BIG for "to the box's exit"). */
SVO_INLINE svo_rebase svo_rebase_segment(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                         float tmax)
{
    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    svo_vec3 hi = svo_xyz(SVO_SCENE.data_max);
    svo_span s = svo_box_span(o, d, lo, hi);
    svo_span c;
    c.t0 = svo_maxf(s.t0, tmin);
    c.t1 = svo_minf(s.t1, tmax);
    c.hit = 0;
    float t0 = svo_span_maybe(s) != 0 && svo_span_maybe(c) != 0 ? c.t0 : 0.0f;
    /* A parallel axis keeps o's coordinate exactly (its side rule decides, not rounding).
     * precise: GLSL compilers may otherwise split fma into a multiply and an add, and at
     * t0 = 1e5 the product's rounding moves p 0.004 off the line. */
    SVO_PRECISE float px = svo_fmaf(d.x, t0, o.x);
    SVO_PRECISE float py = svo_fmaf(d.y, t0, o.y);
    SVO_PRECISE float pz = svo_fmaf(d.z, t0, o.z);
    svo_rebase b;
    b.p = svo_v3(svo_dir_parallel(d.x) != 0 ? o.x : px, svo_dir_parallel(d.y) != 0 ? o.y : py,
                 svo_dir_parallel(d.z) != 0 ? o.z : pz);
    b.t0 = t0;
    svo_span q = svo_box_span(b.p, d, lo, hi);
    b.hit = (svo_span_maybe(s) != 0 && svo_span_maybe(c) != 0 && q.hit != 0) ? 1 : 0;
    /* From p, the box's entry is q.t0 (about 0, either sign: t0 carries a rounding of
     * its own, so p may even lie past a small box: q's t-values are then negative); the
     * caller's tmin, when it comes later, is p itself. q decides whether the ray hits. */
    b.u0 = s.t0 >= tmin ? q.t0 : 0.0f;
    b.u1 = tmax < s.t1 ? tmax - t0 : q.t1;
    return b;
}

/* Optical depth along o + t d over the part of [tmin, tmax] inside the data box, re-based
 * as svo_rebase_segment says. */
SVO_INLINE svo_march svo_integrate_segment(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                           float tmax, float tau_stop)
{
    svo_rebase b = svo_rebase_segment(SVO_CTX o, d, tmin, tmax);
    if (b.hit == 0)
        return svo_march_none();
    return svo_integrate(SVO_CTX b.p, d, b.u0, b.u1, tau_stop);
}

/* ---- Level of detail (--lod): the lattice traversal once more, stopping its descent at a
 * parent whose edge in voxels, hs, is below lod_a + lod_b t at the t where the ray enters it,
 * and integrating that parent whole at its mean density (svo_node_means_fill: SVO_MEAN).
 * A camera ray passes lod_a = 0, lod_b = K (svo_scene.shadow.z): a node smaller than K times
 * its distance from the eye, that is smaller than --lod F pixels' footprint there. GLSL
 * programs have it only when built with SVO_LOD (their means buffer); the C build always. */
#if !defined(SVO_GLSL) || defined(SVO_LOD)
#define SVO_TRAV_RESULT svo_march
#define SVO_TRAV_PARAMS , float lod_a, float lod_b
#define SVO_TRAV_INIT(r)
#define SVO_TRAV_LEAF(r, ext, ta, tb, slot)
#define SVO_TRAV_PAUSE(r) (0 != 0)
#define SVO_TRAV_LOD(hs, t) (svo_itof(hs) < lod_a + lod_b * (t))
#define SVO_TRAV_LATTICE svo_traverse_lattice_lod
#include "svo_traverse_lattice.h"
#undef SVO_TRAV_RESULT
#undef SVO_TRAV_PARAMS
#undef SVO_TRAV_INIT
#undef SVO_TRAV_LEAF
#undef SVO_TRAV_PAUSE
#undef SVO_TRAV_LOD
#undef SVO_TRAV_LATTICE

/* svo_integrate_segment with level of detail: lod_a + lod_b t is the edge (voxels) below
 * which a parent met at t along o + t d is integrated whole. The lattice traversal only. */
SVO_INLINE svo_march svo_integrate_segment_lod(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                               float tmax, float tau_stop, float lod_a,
                                               float lod_b)
{
    svo_rebase b = svo_rebase_segment(SVO_CTX o, d, tmin, tmax);
    if (b.hit == 0)
        return svo_march_none();
    /* The traversal's t starts at b.t0 along the caller's ray. */
    return svo_traverse_lattice_lod(SVO_CTX b.p, d, b.u0, b.u1, tau_stop, lod_a + lod_b * b.t0, lod_b);
}
#endif

#ifndef SVO_GLSL
/* A scene for rays in a packed tree's own lattice: the data is [0, dims), the root
 * [0, 2^depth); octree mode with the default traversal (mode.y picks another), each leaf's
 * density (q * value_scale) times sigma. The occupancy block is optional (svo_cpu_ctx.masks,
 * svo_node_mask_fill). Texture mode: set mode.x, the ctx's texels and tex_dims, and the
 * step params.y (1 voxel here). */
SVO_INLINE void svo_cpu_lattice_scene(svo_scene *s, const int32_t dims[3], int depth,
                                      size_t int_count, double sigma, double value_scale)
{
    svo_vec4 zero = {0.0f, 0.0f, 0.0f, 0.0f};
    float n = svo_itof(1 << svo_stack_depth(depth));
    s->data_min = zero;
    s->data_max = zero;
    s->data_max.x = svo_itof(dims[0]);
    s->data_max.y = svo_itof(dims[1]);
    s->data_max.z = svo_itof(dims[2]);
    s->root_max = zero;
    s->root_max.x = n;
    s->root_max.y = n;
    s->root_max.z = n;
    s->cell.x = 1.0f;
    s->cell.y = 1.0f;
    s->cell.z = 1.0f;
    s->cell.w = (float)(sigma * value_scale);
    s->params.x = (float)sigma;
    s->params.y = 1.0f;
    s->params.z = SVO_BIG; /* read by svo_render_pixel only: integrate calls pass their own */
    s->params.w = 0.0f;
    s->mode.x = SVO_MODE_OCTREE;
    s->mode.y = SVO_TRAVERSAL_DEFAULT;
    s->mode.z = SVO_COMPOSITE_BEER;
    s->mode.w = svo_stack_depth(depth);
    s->image.w = int_count <= 2147483647u ? (int32_t)int_count : 2147483647;
}
#endif

#endif
