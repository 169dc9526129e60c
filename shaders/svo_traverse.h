/* svo_traverse.h - ray integration through the packed octree and through the 3D texture,
 * written once for GLSL and C (see svo_shared.h for the common subset).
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

SVO_INLINE svo_march svo_traverse_revelles(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                           float tmax, float tau_stop)
{
    svo_march r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;

    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    svo_vec3 hi = svo_xyz(SVO_SCENE.root_max);
    /* Defence in depth (svo-view only uploads validated arrays): the depth is clamped to
     * the stack, and a child group is entered only when all 8 of its slots lie inside the
     * array, so even a hostile array is never indexed outside its bounds. */
    int depth = svo_stack_depth(SVO_SCENE.mode.w);
    int node_count = SVO_NODE_COUNT;
    float leaf_scale = SVO_SCENE.cell.w;

    int px = svo_dir_parallel(d.x);
    int py = svo_dir_parallel(d.y);
    int pz = svo_dir_parallel(d.z);
    int a = svo_mirror_bits(d);
    int cx = svo_parallel_column(o.x, d.x, lo.x, SVO_SCENE.cell.x, depth);
    int cy = svo_parallel_column(o.y, d.y, lo.y, SVO_SCENE.cell.y, depth);
    int cz = svo_parallel_column(o.z, d.z, lo.z, SVO_SCENE.cell.z, depth);

    float t0x = svo_slab_enter(o.x, d.x, lo.x, hi.x);
    float t0y = svo_slab_enter(o.y, d.y, lo.y, hi.y);
    float t0z = svo_slab_enter(o.z, d.z, lo.z, hi.z);
    float t1x = svo_slab_exit(o.x, d.x, lo.x, hi.x);
    float t1y = svo_slab_exit(o.y, d.y, lo.y, hi.y);
    float t1z = svo_slab_exit(o.z, d.z, lo.z, hi.z);
    float e0 = svo_max3(t0x, t0y, t0z);
    float e1 = svo_min3(t1x, t1y, t1z);
    if (!(e0 < e1) || e1 <= tmin || e0 >= tmax || node_count < 8)
        return r;

    /* One frame per level: the node's t-interval per axis, the group of its 8 children,
     * and the next child to visit (in mirrored octant numbering; 8 = done). */
    float s0x[SVO_STACK_DEPTH], s0y[SVO_STACK_DEPTH], s0z[SVO_STACK_DEPTH];
    float s1x[SVO_STACK_DEPTH], s1y[SVO_STACK_DEPTH], s1z[SVO_STACK_DEPTH];
    int sbase[SVO_STACK_DEPTH];
    int snext[SVO_STACK_DEPTH];

    int sp = 0;
    s0x[0] = t0x; s0y[0] = t0y; s0z[0] = t0z;
    s1x[0] = t1x; s1y[0] = t1y; s1z[0] = t1z;
    sbase[0] = 0; /* the root is not stored: its children are slots 0..7 */
    snext[0] = svo_revelles_first(t0x, t0y, t0z,
                                  svo_revelles_mid(t0x, t1x, px, cx, depth - 1),
                                  svo_revelles_mid(t0y, t1y, py, cy, depth - 1),
                                  svo_revelles_mid(t0z, t1z, pz, cz, depth - 1));

    for (int visit = 0; sp >= 0 && visit < SVO_MAX_VISITS; visit++) {
        int c = snext[sp];
        if (c >= 8) {
            sp--;
            continue;
        }
        int shift = depth - 1 - sp;
        float tmx = svo_revelles_mid(s0x[sp], s1x[sp], px, cx, shift);
        float tmy = svo_revelles_mid(s0y[sp], s1y[sp], py, cy, shift);
        float tmz = svo_revelles_mid(s0z[sp], s1z[sp], pz, cz, shift);
        float c0x = (c & 4) != 0 ? tmx : s0x[sp];
        float c1x = (c & 4) != 0 ? s1x[sp] : tmx;
        float c0y = (c & 2) != 0 ? tmy : s0y[sp];
        float c1y = (c & 2) != 0 ? s1y[sp] : tmy;
        float c0z = (c & 1) != 0 ? tmz : s0z[sp];
        float c1z = (c & 1) != 0 ? s1z[sp] : tmz;
        snext[sp] = svo_revelles_next(c, c1x, c1y, c1z);

        float ce0 = svo_max3(c0x, c0y, c0z);
        float ce1 = svo_min3(c1x, c1y, c1z);
        if (ce0 >= tmax)
            break; /* children come in ray order: everything after this one is further */
        if (ce1 <= tmin)
            continue;

        int v = SVO_NODE(sbase[sp] + (c ^ a));
        r.nodes++;
        if (v < 0) {
            float len = svo_minf(ce1, tmax) - svo_maxf(ce0, tmin);
            if (len > 0.0f) {
                /* not itof(-v): v may be INT32_MIN; capped: see SVO_MAX_EXTINCTION */
                r.tau += svo_minf(leaf_scale * -svo_itof(v), SVO_MAX_EXTINCTION) * len;
                r.samples++;
                if (r.tau > tau_stop)
                    break;
            }
        } else if (v > 0 && sp + 1 < depth && v <= node_count - 8) {
            /* A validated tree has parents only above the leaf level, pointing inside the
             * array, so both tests always hold there; they keep a bad array from indexing
             * past the stack or the array. */
            sp++;
            s0x[sp] = c0x; s0y[sp] = c0y; s0z[sp] = c0z;
            s1x[sp] = c1x; s1y[sp] = c1y; s1z[sp] = c1z;
            sbase[sp] = v;
            int sh = depth - 1 - sp;
            snext[sp] = svo_revelles_first(c0x, c0y, c0z,
                                           svo_revelles_mid(c0x, c1x, px, cx, sh),
                                           svo_revelles_mid(c0y, c1y, py, cy, sh),
                                           svo_revelles_mid(c0z, c1z, pz, cz, sh));
        }
    }
    return r;
}

#include "svo_traverse_hdda.h"
#include "svo_traverse_lattice.h"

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

/* ---- The thesis's texture mode: fixed steps of SVO_SCENE.params.y from tmin, the last
 * one shortened to end at tmax, one texture fetch at the middle of each (midpoint rule,
 * so with nearest filtering it converges to the exact integral as the step shrinks). */
SVO_INLINE svo_march svo_march_texture(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                       float tmax, float tau_stop)
{
    svo_march r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;
    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    svo_vec3 size = svo_sub(svo_xyz(SVO_SCENE.data_max), lo);
    float ix = 1.0f / size.x;
    float iy = 1.0f / size.y;
    float iz = 1.0f / size.z;
    float sigma = SVO_SCENE.params.x;
    float step_len = SVO_SCENE.params.y;
    for (int k = 0; k < SVO_MAX_SAMPLES; k++) {
        float ta = tmin + svo_itof(k) * step_len;
        if (!(ta < tmax))
            break;
        float tb = svo_minf(tmin + svo_itof(k + 1) * step_len, tmax);
        svo_vec3 p = svo_madd(o, d, 0.5f * (ta + tb));
        float density = SVO_TEX3((p.x - lo.x) * ix, (p.y - lo.y) * iy, (p.z - lo.z) * iz);
        r.tau += svo_minf(sigma * density, SVO_MAX_EXTINCTION) * (tb - ta);
        r.samples++;
        if (r.tau > tau_stop)
            break;
    }
    return r;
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

/* Optical depth along o + t d over the part of [tmin, tmax] inside the data box, with the
 * ray re-based at that part's start p = o + t0 d (one rounding, by fma, so p stays on the
 * line): the traversal's t-values are then distances inside the box, as precise for an eye
 * 1e5 units away as for one beside the box. The ends are the box's entry and exit seen
 * from p, or the caller's limits where those come first (tmax - t0 loses the precision the
 * re-basing wins, so callers pass SVO_BIG for "to the box's exit"). */
SVO_INLINE svo_march svo_integrate_segment(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                           float tmax, float tau_stop)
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
    svo_vec3 p = svo_v3(svo_dir_parallel(d.x) != 0 ? o.x : px, svo_dir_parallel(d.y) != 0 ? o.y : py,
                        svo_dir_parallel(d.z) != 0 ? o.z : pz);
    svo_span q = svo_box_span(p, d, lo, hi);
    if (svo_span_maybe(s) == 0 || svo_span_maybe(c) == 0 || q.hit == 0) {
        svo_march r;
        r.tau = 0.0f;
        r.nodes = 0;
        r.samples = 0;
        return r;
    }
    /* From p, the box's entry is q.t0 (about 0, either sign: t0 carries a rounding of
     * its own, so p may even lie past a small box: q's t-values are then negative); the
     * caller's tmin, when it comes later, is p itself. q decides whether the ray hits. */
    float u0 = s.t0 >= tmin ? q.t0 : 0.0f;
    float u1 = tmax < s.t1 ? tmax - t0 : q.t1;
    return svo_integrate(SVO_CTX p, d, u0, u1, tau_stop);
}

#endif
