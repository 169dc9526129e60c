/* svo_traverse_revelles.h - Revelles, Urena and Lastra (2000) through the packed octree:
 * `--traversal revelles`. Included by svo_traverse.h (after its primitives, which the
 * comment above svo_revelles_mid describes); GLSL and C as the rest.
 *
 *   svo_march m = svo_traverse_revelles(SVO_CTX o, d, tmin, tmax, tau_stop);
 *
 * A template (see "The traversals" in svo_traverse.h): the function is made at every
 * #include under the name SVO_TRAV_REVELLES; included on its own, this file is
 * svo_traverse.h, which makes it.
 */
// svo_shader_template
#include "svo_traverse.h"

#ifdef SVO_TRAV_REVELLES
SVO_INLINE SVO_TRAV_RESULT SVO_TRAV_REVELLES(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                             float tmax, float tau_stop SVO_TRAV_PARAMS)
{
    SVO_TRAV_RESULT r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;
    SVO_TRAV_INIT(r);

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
                SVO_TRAV_LEAF(r, svo_minf(leaf_scale * -svo_itof(v), SVO_MAX_EXTINCTION),
                              svo_maxf(ce0, tmin), svo_minf(ce1, tmax), sbase[sp] + (c ^ a));
                /* not itof(-v): v may be INT32_MIN; capped: see SVO_MAX_EXTINCTION */
                r.tau += svo_minf(leaf_scale * -svo_itof(v), SVO_MAX_EXTINCTION) * len;
                r.samples++;
                if (r.tau > tau_stop || SVO_TRAV_PAUSE(r))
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

#endif
