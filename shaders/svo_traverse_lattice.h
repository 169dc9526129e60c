/* svo_traverse_lattice.h - Revelles's ray order with t-values taken from the integer lattice:
 * `--traversal lattice`. Included by svo_traverse.h (after its primitives); GLSL and C.
 *
 *   svo_march m = svo_traverse_lattice(SVO_CTX o, d, tmin, tmax, tau_stop);
 *
 * Why a third traversal: Revelles et al. carry six t-values per level on a stack, halve
 * them on the way down and read every child slot the ray crosses, empty or not; on 256^3
 * noise that is 66 slot reads per pixel for 9.6 leaves, each iteration with its stack
 * traffic (on llvmpipe this traversal takes 0.43 of Revelles's frame time:
 * docs/benchmarks.md, `tools/dev bench traversal`). Here the current node is its corner on the voxel lattice (three ints, in
 * mirrored coordinates: every direction component >= 0) and every t-value is computed from
 * the plane's lattice index (svo_lattice_t), so neighbouring cells share their faces'
 * t-values exactly. Children are visited in ray order, as in Revelles, so the early stop
 * at tau_stop sees the same prefix of the ray; but a node's children are listed once, on
 * entry, in the order the ray crosses them (at most 4 of 8), and the empty ones are left
 * out of that list by the group's occupancy byte (svo_node_mask_fill): an empty child is
 * never read, and a child whose crossed children are all empty is never entered. The stack
 * keeps two ints per level (the group of the children, the list still to visit), written
 * on a push only when that list is not empty; a bit mask of such levels lets a pop go
 * straight to the deepest one, in the same iteration that visits its next child.
 *
 * Parallel axes (|d| < SVO_TINY_DIR) keep Revelles's rule: never mirrored, t-values -BIG
 * and BIG, and the mid-plane's side taken from the bits of the origin's voxel column.
 * (Handing such rays to Revelles instead would compile Revelles into this traversal's
 * program: measured on llvmpipe, that costs every pixel more than the selects here.)
 *
 * A template (see "The traversals" in svo_traverse.h): the helpers once, the traversal at
 * every #include under the name SVO_TRAV_LATTICE; included on its own, this file is
 * svo_traverse.h, which makes it. */
// svo_shader_template
#include "svo_traverse.h"

#ifndef SVO_TRAVERSE_LATTICE_H
#define SVO_TRAVERSE_LATTICE_H

/* One axis of the ray in mirrored lattice coordinates: plane k lies at base + step k
 * (base = lo, step = cell along a rising axis; base = root_max, step = -cell along a falling
 * one), and the ray meets it at t = (base + step k - o) * inv. The plane is placed first and
 * the origin subtracted after, so t carries the rounding of one position (a few 1e-8 of the
 * box) divided by |d|, as the slab test does; A + B k with A = (base - o) / d would lose
 * the rounding of A, |A| being as large as the box's t-span. parallel: |d| < SVO_TINY_DIR,
 * column: then the origin's voxel column (svo_parallel_column). */
SVO_STRUCT_BEGIN(svo_lattice_axis)
    float base;
    float step;
    float o;
    float inv;
    int parallel;
    int column;
SVO_STRUCT_END(svo_lattice_axis)

SVO_INLINE svo_lattice_axis svo_lattice_setup(float o, float d, float lo, float hi, float cell,
                                              int depth)
{
    svo_lattice_axis ax;
    ax.parallel = svo_dir_parallel(d);
    ax.column = svo_parallel_column(o, d, lo, cell, depth);
    ax.o = o;
    ax.inv = ax.parallel != 0 ? 0.0f : 1.0f / d;
    ax.base = (ax.parallel == 0 && d < 0.0f) ? hi : lo;
    ax.step = (ax.parallel == 0 && d < 0.0f) ? -cell : cell;
    return ax;
}

/* t of mirrored lattice plane k; big (-SVO_BIG for an entry, SVO_BIG for an exit) on a
 * parallel axis. */
SVO_INLINE float svo_lattice_t(svo_lattice_axis ax, int k, float big)
{
    return ax.parallel != 0 ? big : (ax.base + ax.step * svo_itof(k) - ax.o) * ax.inv;
}

/* t of the mid-plane of a node with corner k and half edge hs. On a parallel axis the
 * origin's column lies in the upper half (crossed "before" entry: -BIG) or the lower one
 * (never crossed: BIG), Revelles's rule. */
SVO_INLINE float svo_lattice_mid(svo_lattice_axis ax, int k, int hs)
{
    if (ax.parallel != 0)
        return (ax.column & hs) != 0 ? -SVO_BIG : SVO_BIG;
    return svo_lattice_t(ax, k + hs, 0.0f);
}

/* First child (mirrored octant) of a node entered at t0: the mid-planes already crossed. */
SVO_INLINE int svo_lattice_first(float t0, float mx, float my, float mz)
{
    return (mx < t0 ? 4 : 0) | (my < t0 ? 2 : 0) | (mz < t0 ? 1 : 0);
}

/* The children of a node that the ray crosses over [t0, t1), in ray order, keeping those
 * whose memory octant (mirrored octant ^ a) is set in mask: a list of 4-bit entries
 * 8 | mirrored octant, first child lowest, 0 when none is left. The ray enters the first
 * child, then crosses the mid-planes it had not crossed before t0 and meets before t1, in
 * the order of their t (ties: x, then y, then z), each crossing setting that axis's bit. */
SVO_INLINE int svo_lattice_list(float t0, float t1, float mx, float my, float mz, int a, int mask)
{
    int c0 = svo_lattice_first(t0, mx, my, mz);
    int cx = ((c0 & 4) == 0 && mx < t1) ? 1 : 0;
    int cy = ((c0 & 2) == 0 && my < t1) ? 1 : 0;
    int cz = ((c0 & 1) == 0 && mz < t1) ? 1 : 0;
    int rx = ((cy != 0 && my < mx) ? 1 : 0) + ((cz != 0 && mz < mx) ? 1 : 0);
    int ry = ((cx != 0 && mx <= my) ? 1 : 0) + ((cz != 0 && mz < my) ? 1 : 0);
    int rz = ((cx != 0 && mx <= mz) ? 1 : 0) + ((cy != 0 && my <= mz) ? 1 : 0);
    int crossings = cx + cy + cz;
    int list = 0;
    int shift = 0;
    for (int k = 0; k < 4; k++) {
        int c = c0 | ((cx != 0 && rx < k) ? 4 : 0) | ((cy != 0 && ry < k) ? 2 : 0) |
                ((cz != 0 && rz < k) ? 1 : 0);
        if (k <= crossings && ((mask >> (c ^ a)) & 1) != 0) {
            list = list | ((8 | c) << shift);
            shift = shift + 4;
        }
    }
    return list;
}

#ifdef SVO_GLSL
/* The occupancy of child group g, from the block after the node array (the node buffer's
 * layout, svo_shared.h); past the buffer, every slot counts as occupied. */
int svo_node_mask(int g)
{
    int w = u_scene.image.w + (g >> 2);
    return w >= 0 && w < SVO_NODE_LENGTH ? ((SVO_NODE(w) >> ((g & 3) * 8)) & 255) : 255;
}
#define SVO_MASK(g) svo_node_mask(g)
#else
/* The C path reads ctx->masks, or derives the byte from the slots when there is none. */
SVO_INLINE int svo_node_mask_c(const svo_cpu_ctx *ctx, int g)
{
    if (ctx->masks != 0)
        return ctx->masks[g];
    int m = 0;
    for (int k = 0; k < 8; k++)
        if (8 * g + k < ctx->scene.image.w && ctx->nodes[8 * g + k] != 0)
            m |= 1 << k;
    return m;
}
#define SVO_MASK(g) svo_node_mask_c(ctx, (g))
#endif

/* --lod's node mean of group g (svo_node_means_fill), 0 past the means. */
#ifdef SVO_GLSL
#ifdef SVO_LOD
float svo_node_mean(int g) { return g >= 0 && g < int(svo_means.length()) ? svo_means[g] : 0.0; }
#define SVO_MEAN(g) svo_node_mean(g)
#endif
#else
SVO_INLINE float svo_node_mean_c(const svo_cpu_ctx *ctx, int g)
{
    return ctx->means != 0 && g >= 0 && (size_t)g < ctx->mean_count ? ctx->means[g] : 0.0f;
}
#define SVO_MEAN(g) svo_node_mean_c(ctx, (g))
#endif

#endif

#ifdef SVO_TRAV_LATTICE
SVO_INLINE SVO_TRAV_RESULT SVO_TRAV_LATTICE(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                            float tmax, float tau_stop SVO_TRAV_PARAMS)
{
    SVO_TRAV_RESULT r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;
    SVO_TRAV_INIT(r);

    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    svo_vec3 hi = svo_xyz(SVO_SCENE.root_max);
    /* Defence in depth as in Revelles: depth clamped to the stack, child groups entered
     * only when all 8 slots lie inside the array. */
    int depth = svo_stack_depth(SVO_SCENE.mode.w);
    int node_count = SVO_NODE_COUNT;
    float leaf_scale = SVO_SCENE.cell.w;
    int n = 1 << depth;

    int a = svo_mirror_bits(d);

    float e0 = svo_max3(svo_slab_enter(o.x, d.x, lo.x, hi.x), svo_slab_enter(o.y, d.y, lo.y, hi.y),
                        svo_slab_enter(o.z, d.z, lo.z, hi.z));
    float e1 = svo_min3(svo_slab_exit(o.x, d.x, lo.x, hi.x), svo_slab_exit(o.y, d.y, lo.y, hi.y),
                        svo_slab_exit(o.z, d.z, lo.z, hi.z));
    if (!(e0 < e1) || e1 <= tmin || e0 >= tmax || node_count < 8)
        return r;

    svo_lattice_axis lx = svo_lattice_setup(o.x, d.x, lo.x, hi.x, SVO_SCENE.cell.x, depth);
    svo_lattice_axis ly = svo_lattice_setup(o.y, d.y, lo.y, hi.y, SVO_SCENE.cell.y, depth);
    svo_lattice_axis lz = svo_lattice_setup(o.z, d.z, lo.z, hi.z, SVO_SCENE.cell.z, depth);

    /* The current node: its level, children's group, mirrored corner and edge (voxels),
     * and the list of its children still to visit. A parallel axis's corner is unmirrored.
     * An ancestor with children left has them in slist and its bit in pending; a pop goes
     * straight to the deepest such ancestor, in the same iteration as its next child. */
    int sbase[SVO_STACK_DEPTH];
    int slist[SVO_STACK_DEPTH];
    int pending = 0;
    int level = 0;
    int base = 0; /* the root is not stored: its children are slots 0..7 */
    int kx = 0;
    int ky = 0;
    int kz = 0;
    int size = n;
    int list = svo_lattice_list(e0, e1, svo_lattice_mid(lx, 0, n >> 1), svo_lattice_mid(ly, 0, n >> 1),
                                svo_lattice_mid(lz, 0, n >> 1), a, SVO_MASK(0));

    for (int visit = 0; visit < SVO_MAX_VISITS; visit++) {
        if (list == 0) {
            if (pending == 0)
                break;
            level = svo_msb(pending);
            pending = pending ^ (1 << level);
            base = sbase[level];
            list = slist[level];
            size = n >> level;
            kx = kx & ~(size - 1);
            ky = ky & ~(size - 1);
            kz = kz & ~(size - 1);
        }
        int c = list & 7;
        list = list >> 4;
        int hs = size >> 1;
        int qx = kx + ((c & 4) != 0 ? hs : 0);
        int qy = ky + ((c & 2) != 0 ? hs : 0);
        int qz = kz + ((c & 1) != 0 ? hs : 0);
        float ce0 = svo_max3(svo_lattice_t(lx, qx, -SVO_BIG), svo_lattice_t(ly, qy, -SVO_BIG),
                             svo_lattice_t(lz, qz, -SVO_BIG));
        float ce1 = svo_min3(svo_lattice_t(lx, qx + hs, SVO_BIG), svo_lattice_t(ly, qy + hs, SVO_BIG),
                             svo_lattice_t(lz, qz + hs, SVO_BIG));
        if (ce0 >= tmax)
            break; /* children come in ray order: everything after this one is further */
        if (ce1 <= tmin)
            continue;

        int v = SVO_NODE(base + (c ^ a));
        r.nodes++;
#ifdef SVO_TRAV_LOD
        /* Level of detail: a parent small enough for the ray's footprint where the ray
         * enters it is one leaf of its mean density (in leaf units: -v of a leaf). Decided
         * at its entry, not at tmin, so a pass that goes on inside it decides as the first. */
        float whole = (v > 0 && v <= node_count - 8 && SVO_TRAV_LOD(hs, ce0))
                          ? SVO_MEAN(v >> 3) : -1.0f;
#define SVO_LATTICE_IS_LEAF (v < 0 || whole >= 0.0f)
#define SVO_LATTICE_VALUE (v < 0 ? -svo_itof(v) : whole)
#else
#define SVO_LATTICE_IS_LEAF (v < 0)
#define SVO_LATTICE_VALUE (-svo_itof(v))
#endif
        if (SVO_LATTICE_IS_LEAF) {
            float len = svo_minf(ce1, tmax) - svo_maxf(ce0, tmin);
            if (len > 0.0f) {
                SVO_TRAV_LEAF(r, svo_minf(leaf_scale * SVO_LATTICE_VALUE, SVO_MAX_EXTINCTION),
                              svo_maxf(ce0, tmin), svo_minf(ce1, tmax), base + (c ^ a));
                /* not itof(-v): v may be INT32_MIN; capped: see SVO_MAX_EXTINCTION */
                r.tau += svo_minf(leaf_scale * SVO_LATTICE_VALUE, SVO_MAX_EXTINCTION) * len;
                r.samples++;
                if (r.tau > tau_stop || SVO_TRAV_PAUSE(r))
                    break;
            }
        } else if (v > 0 && level + 1 < depth && v <= node_count - 8) {
            /* Both tests always hold in a validated tree (see Revelles). A child whose
             * crossed children are all empty is not entered at all. */
            int h2 = hs >> 1;
            int cl = svo_lattice_list(ce0, ce1, svo_lattice_mid(lx, qx, h2),
                                      svo_lattice_mid(ly, qy, h2), svo_lattice_mid(lz, qz, h2),
                                      a, SVO_MASK(v >> 3));
            if (cl != 0) {
                if (list != 0) {
                    sbase[level] = base;
                    slist[level] = list;
                    pending = pending | (1 << level);
                }
                level++;
                base = v;
                kx = qx;
                ky = qy;
                kz = qz;
                size = hs;
                list = cl;
            }
        }
    }
    return r;
}
#undef SVO_LATTICE_IS_LEAF
#undef SVO_LATTICE_VALUE

#endif
