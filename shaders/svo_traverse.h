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

/* Entry and exit t of the slab lo <= x < hi along one axis. A zero direction component
 * (+0.0 or -0.0) is tested by position instead of divided by, so no infinity or NaN is
 * ever made: inside the slab the axis does not limit the ray (-BIG, BIG), outside it the
 * ray misses (BIG, -BIG). */
SVO_INLINE float svo_slab_enter(float o, float d, float lo, float hi)
{
    if (d > 0.0f)
        return (lo - o) / d;
    if (d < 0.0f)
        return (hi - o) / d;
    return (o >= lo && o < hi) ? -SVO_BIG : SVO_BIG;
}

SVO_INLINE float svo_slab_exit(float o, float d, float lo, float hi)
{
    if (d > 0.0f)
        return (hi - o) / d;
    if (d < 0.0f)
        return (lo - o) / d;
    return (o >= lo && o < hi) ? SVO_BIG : -SVO_BIG;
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

SVO_INLINE int svo_parallel_cell(float o, float lo, float cell, int depth)
{
    int c = svo_ftoi(svo_floorf((o - lo) / cell));
    int last = (1 << depth) - 1;
    return c < 0 ? 0 : (c > last ? last : c);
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
    int depth = SVO_SCENE.mode.w;
    float leaf_scale = SVO_SCENE.cell.w;

    int a = 0;
    if (d.x < 0.0f) a |= 4;
    if (d.y < 0.0f) a |= 2;
    if (d.z < 0.0f) a |= 1;
    int px = d.x == 0.0f ? 1 : 0;
    int py = d.y == 0.0f ? 1 : 0;
    int pz = d.z == 0.0f ? 1 : 0;
    int cx = px != 0 ? svo_parallel_cell(o.x, lo.x, SVO_SCENE.cell.x, depth) : 0;
    int cy = py != 0 ? svo_parallel_cell(o.y, lo.y, SVO_SCENE.cell.y, depth) : 0;
    int cz = pz != 0 ? svo_parallel_cell(o.z, lo.z, SVO_SCENE.cell.z, depth) : 0;

    float t0x = svo_slab_enter(o.x, d.x, lo.x, hi.x);
    float t0y = svo_slab_enter(o.y, d.y, lo.y, hi.y);
    float t0z = svo_slab_enter(o.z, d.z, lo.z, hi.z);
    float t1x = svo_slab_exit(o.x, d.x, lo.x, hi.x);
    float t1y = svo_slab_exit(o.y, d.y, lo.y, hi.y);
    float t1z = svo_slab_exit(o.z, d.z, lo.z, hi.z);
    float e0 = svo_max3(t0x, t0y, t0z);
    float e1 = svo_min3(t1x, t1y, t1z);
    if (!(e0 < e1) || e1 <= tmin || e0 >= tmax)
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

    while (sp >= 0) {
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
                r.tau += leaf_scale * svo_itof(-v) * len;
                r.samples++;
                if (r.tau > tau_stop)
                    break;
            }
        } else if (v > 0 && sp + 1 < depth) {
            /* A validated tree has parents only above the leaf level, so sp + 1 < depth
             * always holds there; the test keeps a bad array from indexing past the stack. */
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

/* The octree integration of the current traversal (SVO_SCENE.mode.y). */
SVO_INLINE svo_march svo_integrate_octree(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                          float tmax, float tau_stop)
{
    /* One case per SVO_TRAVERSAL_*; Revelles is the default and the fallback. */
    return svo_traverse_revelles(SVO_CTX o, d, tmin, tmax, tau_stop);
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
        r.tau += sigma * density * (tb - ta);
        r.samples++;
        if (r.tau > tau_stop)
            break;
    }
    return r;
}

/* Optical depth along o + t d, t in [tmin, tmax], by the scene's mode. */
SVO_INLINE svo_march svo_integrate(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin, float tmax,
                                   float tau_stop)
{
    if (SVO_SCENE.mode.x == SVO_MODE_TEXTURE)
        return svo_march_texture(SVO_CTX o, d, tmin, tmax, tau_stop);
    return svo_integrate_octree(SVO_CTX o, d, tmin, tmax, tau_stop);
}

#endif
