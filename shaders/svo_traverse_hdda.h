/* svo_traverse_hdda.h - a hierarchical DDA through the packed octree: `--traversal hdda`.
 * Included by svo_traverse.h (after its primitives); GLSL and C as the rest.
 *
 *   svo_march m = svo_traverse_hdda(SVO_CTX o, d, tmin, tmax, tau_stop);
 *
 * Why a second traversal: Revelles et al. keep a frame of six t-values per level and walk
 * children in ray order, so neighbouring rays that end up at different depths run
 * different code paths (the divergence that made the thesis's octree 4-55x slower than its
 * texture). This one does the same few steps every iteration, whatever the level:
 *
 *   1. descend from the deepest still-valid level to the node holding voxel v (integer
 *      coordinates): read one slot per level, stop at a leaf or an empty slot;
 *   2. that node is a cube of 2^(depth - level) voxels; its exit t is the nearest of
 *      three planes (one multiply-add each, with 1/d precomputed);
 *   3. a leaf adds density * (t_exit - t): leaves are integrated exactly;
 *   4. step v: exit axes move to the neighbouring cube by integer arithmetic, the others
 *      are recomputed from the exit point and clamped into the cube (so rounding never
 *      leaves it or skips a voxel), and the highest bit in which the old and new v differ
 *      says which ancestor holds both: the descent of the next iteration resumes there
 *      (the pop of Laine & Karras's ESVO, without its float bit tricks).
 *
 * A slot's cube along a parallel axis (|d| < SVO_TINY_DIR) is chosen by svo_parallel_cell,
 * with the same side rule as Revelles; such an axis never exits. A length is never
 * negative: a v that rounding put one cell early gets length 0 and is stepped past.
 *
 * A template (see "The traversals" in svo_traverse.h): the helpers once, the traversal at
 * every #include under the name SVO_TRAV_HDDA; included on its own, this file is
 * svo_traverse.h, which makes it. */
// svo_shader_template
#include "svo_traverse.h"

#ifndef SVO_TRAVERSE_HDDA_H
#define SVO_TRAVERSE_HDDA_H

#ifdef SVO_GLSL
#define svo_msb(x) findMSB(x)
#else
SVO_INLINE int svo_msb(int x) { return x == 0 ? -1 : 31 - __builtin_clz((unsigned)x); }
#endif

/* The voxel coordinate along one non-parallel axis at voxel-unit position u, for a ray
 * going d: floor(u), or the cell below when d < 0 and u lies exactly on a plane. */
SVO_INLINE int svo_hdda_cell(float u, float d, int lo, int hi)
{
    float f = svo_floorf(u);
    if (d < 0.0f && f == u)
        f = f - 1.0f;
    /* Clamped as a float first: a far or NaN u must not reach the int conversion. */
    f = f >= svo_itof(lo) ? (f <= svo_itof(hi) ? f : svo_itof(hi)) : svo_itof(lo);
    return svo_ftoi(f);
}

/* t where the ray leaves the slab [c, c + size) of voxel columns along one axis (BIG for
 * a parallel axis). */
SVO_INLINE float svo_hdda_exit(float o, float d, float inv, float lo, float cell, int c, int size,
                               int parallel)
{
    if (parallel != 0)
        return SVO_BIG;
    float plane = lo + cell * svo_itof(d > 0.0f ? c + size : c);
    return (plane - o) * inv;
}

#endif

#ifdef SVO_TRAV_HDDA
SVO_INLINE SVO_TRAV_RESULT SVO_TRAV_HDDA(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                         float tmax, float tau_stop SVO_TRAV_PARAMS)
{
    SVO_TRAV_RESULT r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;
    SVO_TRAV_INIT(r);

    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    svo_vec3 hi = svo_xyz(SVO_SCENE.root_max);
    svo_vec3 cell = svo_xyz(SVO_SCENE.cell);
    /* Defence in depth as in Revelles: depth clamped to the stack, child groups entered
     * only when all 8 slots lie inside the array. */
    int depth = svo_stack_depth(SVO_SCENE.mode.w);
    int node_count = SVO_NODE_COUNT;
    float leaf_scale = SVO_SCENE.cell.w;
    int last = (1 << depth) - 1;

    int px = svo_dir_parallel(d.x);
    int py = svo_dir_parallel(d.y);
    int pz = svo_dir_parallel(d.z);
    float e0 = svo_max3(svo_slab_enter(o.x, d.x, lo.x, hi.x), svo_slab_enter(o.y, d.y, lo.y, hi.y),
                        svo_slab_enter(o.z, d.z, lo.z, hi.z));
    float e1 = svo_min3(svo_slab_exit(o.x, d.x, lo.x, hi.x), svo_slab_exit(o.y, d.y, lo.y, hi.y),
                        svo_slab_exit(o.z, d.z, lo.z, hi.z));
    if (px != 0 && svo_parallel_inside(o.x, d.x, lo.x, hi.x) == 0) return r;
    if (py != 0 && svo_parallel_inside(o.y, d.y, lo.y, hi.y) == 0) return r;
    if (pz != 0 && svo_parallel_inside(o.z, d.z, lo.z, hi.z) == 0) return r;
    float t = svo_maxf(e0, tmin);
    float tend = svo_minf(e1, tmax);
    if (!(t < tend) || node_count < 8)
        return r;

    float ix = px != 0 ? 0.0f : 1.0f / d.x;
    float iy = py != 0 ? 0.0f : 1.0f / d.y;
    float iz = pz != 0 ? 0.0f : 1.0f / d.z;

    /* The voxel at the start; entering through a face, that axis's coordinate is the
     * face's own (0 or last) after the clamp. */
    int vx = px != 0 ? svo_parallel_cell(o.x, d.x, lo.x, cell.x, depth)
                     : svo_hdda_cell((o.x + t * d.x - lo.x) / cell.x, d.x, 0, last);
    int vy = py != 0 ? svo_parallel_cell(o.y, d.y, lo.y, cell.y, depth)
                     : svo_hdda_cell((o.y + t * d.y - lo.y) / cell.y, d.y, 0, last);
    int vz = pz != 0 ? svo_parallel_cell(o.z, d.z, lo.z, cell.z, depth)
                     : svo_hdda_cell((o.z + t * d.z - lo.z) / cell.z, d.z, 0, last);

    /* base[l]: the first slot of the group at level l (l = 1: the root's children). Valid
     * for levels 1..level; the descent extends it. */
    int base[SVO_STACK_DEPTH + 1];
    base[0] = 0;
    base[1] = 0;
    int level = 1;

    for (int visit = 0; visit < SVO_MAX_VISITS; visit++) {
        /* 1. Descend to the node holding v. */
        int v = 1, slot = 0;
        for (int k = 0; k < SVO_STACK_DEPTH && v > 0; k++) {
            int shift = depth - level;
            int oct = (((vx >> shift) & 1) << 2) | (((vy >> shift) & 1) << 1) | ((vz >> shift) & 1);
            slot = base[level] + oct;
            v = SVO_NODE(slot);
            r.nodes++;
            if (v > 0) {
                if (level >= depth || v > node_count - 8) {
                    v = 0; /* a bad array: treat the slot as empty */
                } else {
                    level++;
                    base[level] = v;
                }
            }
        }
        /* 2. The node's cube and the ray's exit from it. */
        int size = 1 << (depth - level);
        int cx = vx & ~(size - 1);
        int cy = vy & ~(size - 1);
        int cz = vz & ~(size - 1);
        float tx = svo_hdda_exit(o.x, d.x, ix, lo.x, cell.x, cx, size, px);
        float ty = svo_hdda_exit(o.y, d.y, iy, lo.y, cell.y, cy, size, py);
        float tz = svo_hdda_exit(o.z, d.z, iz, lo.z, cell.z, cz, size, pz);
        float te = svo_minf(svo_min3(tx, ty, tz), tend);
        /* 3. A leaf is integrated exactly (capped: see SVO_MAX_EXTINCTION). */
        if (v < 0) {
            float len = te - t;
            if (len > 0.0f) {
                SVO_TRAV_LEAF(r, svo_minf(leaf_scale * -svo_itof(v), SVO_MAX_EXTINCTION), t, te, slot);
                r.tau += svo_minf(leaf_scale * -svo_itof(v), SVO_MAX_EXTINCTION) * len;
                r.samples++;
                if (r.tau > tau_stop || SVO_TRAV_PAUSE(r))
                    break;
            }
        }
        if (te >= tend)
            break;
        /* 4. Step into the next cube. */
        int nx = vx;
        int ny = vy;
        int nz = vz;
        if (px == 0)
            nx = tx <= te ? (d.x > 0.0f ? cx + size : cx - 1)
                          : svo_hdda_cell((o.x + te * d.x - lo.x) / cell.x, d.x, cx, cx + size - 1);
        if (py == 0)
            ny = ty <= te ? (d.y > 0.0f ? cy + size : cy - 1)
                          : svo_hdda_cell((o.y + te * d.y - lo.y) / cell.y, d.y, cy, cy + size - 1);
        if (pz == 0)
            nz = tz <= te ? (d.z > 0.0f ? cz + size : cz - 1)
                          : svo_hdda_cell((o.z + te * d.z - lo.z) / cell.z, d.z, cz, cz + size - 1);
        if (nx < 0 || nx > last || ny < 0 || ny > last || nz < 0 || nz > last)
            break;
        /* The deepest group holding both cubes: every bit above the highest differing one
         * agrees, and the group at level l splits on bit depth - l. */
        int h = svo_msb((nx ^ vx) | (ny ^ vy) | (nz ^ vz));
        int keep = depth - h;
        level = keep < level ? keep : level;
        level = level < 1 ? 1 : level;
        vx = nx;
        vy = ny;
        vz = nz;
        t = svo_maxf(t, te);
    }
    return r;
}

#endif
