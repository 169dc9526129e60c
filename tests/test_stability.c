/* test_stability.c - numerical stability of the shared traversal at the extremes, on the
 * C build (the --cpu path) and on the GLSL build (the real shader on headless GL).
 *
 *   test_stability cpu     exact rays through svo_integrate_segment (C), and svo-view --cpu frames
 *   test_stability gl      the same rays through the GLSL build, and svo-view --gpu frames
 *   test_stability depth   depth 16 is accepted; 17 is refused by the reader, svo-pack, svo-view
 *
 * Ray cases: direction components +-0.0, +-1e-30, subnormal; rays along voxel faces and
 * edges and through lattice corners; grazing rays; the eye inside the box, on its faces and
 * 1e5 units away; boxes of 1e-3 and 1e4 units; trees of depth 4, 12 (a sparse 4096^3 grid)
 * and 16 (SVO_MAX_DEPTH); densities 1e-30 and 1e30, extinction past float's range. Frame
 * cases: the same through svo-view, camera and all.
 *
 * Every case checks what docs/accuracy.md's "Numerical bounds" promise:
 *   - tau, nodes and samples finite; tau >= 0;
 *   - octree nodes read <= the number of tree cells the segment touches (counted here), and
 *     never more than sum over levels l of (3 * 2^l - 2);
 *   - octree |tau - ref| <= 1e-5 * ref + sigma * rho_max * E * 2^-24 * (K + 1) * BOUND_ULPS,
 *     E the root's edge, K the voxel faces the segment crosses, ref the exact tau of the ray
 *     or of one displaced by <= 2^-21 E along the axes (float's resolution in the box);
 *   - texture (nearest) |tau - ref| <= sigma * rho_max * step * K + the same float floor;
 *   - tau past the stop threshold (or overflowing) is finite and the pixel opaque.
 * The reference (ref_tau) knows nothing of octrees or t-intervals: it is the sum over the
 * tree's leaves, each an axis-aligned box, of density times the length of the ray inside
 * it, by slab intersection in double. Leaves are listed by the test and packed into the
 * array by the test's own builder (pack_leaves), not by svo-pack.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include <epoxy/gl.h>

#include "gl_context.h"
#include "view_app.h"
#include "shader_source.h"
#include "svo_packed.h"
#include "svo_traverse.h"
#include "svo_oracle_image.h"
#include "svo_oracle_ray.h"
#include "testutil.h"
#include "view_scene.h"

/* Float rounding allowance of the octree bound, in units of 2^-24 E per crossed face. */
#define BOUND_ULPS 8.0
static const double tau_stop_beer = 6.907755278982137; /* ln(1000) */

/* ---- Trees from leaf lists --------------------------------------------------------- */

typedef struct leaf {
    int level;     /* 1..depth; a leaf at level l covers 2^(depth - l) voxels per axis */
    int c[3];      /* its cell at that level */
    int32_t q;     /* density = q * value_scale */
} leaf;

typedef struct tcase {
    const char *name;
    int depth;
    int dims[3];          /* the data box in voxels (leaves lie inside it) */
    double lo[3], cell;   /* scene box: voxel i spans lo + i cell .. lo + (i + 1) cell */
    double value_scale, sigma;
    leaf leaves[512];
    int nleaves;
    svo_packed tree;
    uint8_t *masks;       /* the tree's occupancy bytes (svo_view_node_masks) */
    size_t mask_bytes;
    float *texels;        /* dense grid when small enough for texture mode */
} tcase;

typedef struct pnode {
    int child[8];         /* index into the pool, -1 none */
    int32_t val[8];       /* leaf slot value (-q) or 0 */
} pnode;

typedef struct pool {
    pnode *n;
    int count, cap;
    int32_t *out;
    size_t out_count;
    uint64_t parents, leaves, empties;
} pool;

static int pool_new(pool *p)
{
    if (p->count == p->cap) {
        p->cap = p->cap ? 2 * p->cap : 64;
        p->n = realloc(p->n, (size_t)p->cap * sizeof *p->n);
    }
    memset(&p->n[p->count], 0, sizeof p->n[0]);
    for (int k = 0; k < 8; k++)
        p->n[p->count].child[k] = -1;
    return p->count++;
}

/* Writes node k's group at the end of out (pre-order: each parent's group follows the
 * groups of every parent met before it), returns the group's index. */
static size_t emit(pool *p, int k)
{
    size_t base = p->out_count;
    p->out_count += 8;
    p->out = realloc(p->out, p->out_count * sizeof(int32_t));
    for (int s = 0; s < 8; s++) {
        if (p->n[k].child[s] >= 0) {
            size_t g = emit(p, p->n[k].child[s]);
            p->out[base + s] = (int32_t)g;
            p->parents++;
        } else {
            p->out[base + s] = p->n[k].val[s];
            if (p->n[k].val[s] < 0)
                p->leaves++;
            else
                p->empties++;
        }
    }
    return base;
}

/* Packs c->leaves into c->tree (world box: lo + cell * index, so --world-units gives the
 * scene box back). Leaves must not overlap. */
static int pack_leaves(tcase *c)
{
    pool p = {0};
    pool_new(&p);
    for (int i = 0; i < c->nleaves; i++) {
        const leaf *l = &c->leaves[i];
        int k = 0;
        for (int lev = 1; lev <= l->level; lev++) {
            int sh = l->level - lev;
            int s = (((l->c[0] >> sh) & 1) << 2) | (((l->c[1] >> sh) & 1) << 1) | ((l->c[2] >> sh) & 1);
            if (lev == l->level) {
                p.n[k].val[s] = -l->q;
            } else {
                if (p.n[k].child[s] < 0) {
                    int nk = pool_new(&p);
                    p.n[k].child[s] = nk;
                }
                k = p.n[k].child[s];
            }
        }
    }
    emit(&p, 0);
    svo_packed *t = &c->tree;
    memset(t, 0, sizeof *t);
    t->depth = (uint32_t)c->depth;
    for (int a = 0; a < 3; a++) {
        t->dims[a] = c->dims[a];
        t->index_to_world[4 * a + a] = c->cell;
        t->index_to_world[4 * a + 3] = c->lo[a] + 0.5 * c->cell;
    }
    svo_packed_update_world_box(t);
    t->value_scale = c->value_scale;
    t->int_count = p.out_count;
    t->parent_count = p.parents;
    t->leaf_count = p.leaves;
    t->empty_count = p.empties;
    t->nodes = p.out;
    free(p.n);
    svo_error err = {0};
    int ok = svo_packed_validate(t, &err) == SVO_OK;
    CHECKF(ok, "%s: the test's tree is invalid: %s", c->name, err.message);
    return ok;
}

static double leaf_density(const tcase *c, const leaf *l) { return (double)l->q * c->value_scale; }

static double rho_max(const tcase *c)
{
    double m = 0;
    for (int i = 0; i < c->nleaves; i++)
        m = fmax(m, leaf_density(c, &c->leaves[i]));
    return m;
}

static void leaf_box(const tcase *c, const leaf *l, double lo[3], double hi[3])
{
    double size = ldexp(c->cell, c->depth - l->level);
    for (int a = 0; a < 3; a++) {
        lo[a] = c->lo[a] + l->c[a] * size;
        hi[a] = lo[a] + size;
    }
}

static void make_texels(tcase *c)
{
    size_t n = (size_t)c->dims[0] * c->dims[1] * c->dims[2];
    c->texels = calloc(n, sizeof(float));
    for (int i = 0; i < c->nleaves; i++) {
        const leaf *l = &c->leaves[i];
        int size = 1 << (c->depth - l->level);
        for (int z = l->c[2] * size; z < (l->c[2] + 1) * size; z++)
            for (int y = l->c[1] * size; y < (l->c[1] + 1) * size; y++)
                for (int x = l->c[0] * size; x < (l->c[0] + 1) * size; x++)
                    if (x < c->dims[0] && y < c->dims[1] && z < c->dims[2])
                        c->texels[((size_t)z * c->dims[1] + y) * c->dims[0] + x] =
                            (float)leaf_density(c, l);
    }
}

/* ---- The reference ------------------------------------------------------------------ */

/* Sum over leaves of sigma * density * |ray inside the leaf, t >= 0|, the extinction
 * sigma * density capped at 1e30 per unit as documented (SVO_MAX_EXTINCTION). */
static double ref_tau(const tcase *c, const double o[3], const double d[3], double tmax)
{
    double sum = 0;
    for (int i = 0; i < c->nleaves; i++) {
        double lo[3], hi[3], t0, t1;
        leaf_box(c, &c->leaves[i], lo, hi);
        if (svo_oracle_slab(o, d, lo, hi, &t0, &t1)) {
            t0 = fmax(t0, 0.0);
            t1 = fmin(t1, tmax);
            if (t1 > t0)
                sum += fmin(c->sigma * leaf_density(c, &c->leaves[i]), 1e30) * (t1 - t0);
        }
    }
    return sum;
}

/* The data box, grown by float's resolution of it (2^-22 E), as rounding may grow it. */
static void data_box(const tcase *c, double lo[3], double hi[3])
{
    double eps = ldexp(c->cell, c->depth - 22);
    for (int a = 0; a < 3; a++) {
        lo[a] = c->lo[a] - eps;
        hi[a] = c->lo[a] + c->dims[a] * c->cell + eps;
    }
}

/* Faces of the finest lattice the segment (inside the data box, t >= 0) crosses (K), and
 * the tree cells it touches over all levels, each face within 1e-6 E counted (an upper
 * bound on the nodes a traversal may read). */
static void ref_counts(const tcase *c, const double o[3], const double d[3], double *faces,
                       double *cells)
{
    double lo[3], hi[3], t0, t1;
    data_box(c, lo, hi);
    *faces = 0;
    *cells = 0;
    if (!svo_oracle_slab(o, d, lo, hi, &t0, &t1) || t1 <= 0)
        return;
    t0 = fmax(t0, 0.0);
    double e = ldexp(c->cell, c->depth);
    for (int l = 1; l <= c->depth; l++) {
        double size = ldexp(c->cell, c->depth - l), n = 1;
        for (int a = 0; a < 3; a++) {
            double p0 = o[a] + d[a] * t0, p1 = o[a] + d[a] * t1;
            double u0 = (fmin(p0, p1) - c->lo[a] - 1e-6 * e) / size;
            double u1 = (fmax(p0, p1) - c->lo[a] + 1e-6 * e) / size;
            double k = floor(u1) - ceil(u0) + 1; /* planes i * size inside [u0, u1] */
            n += k > 0 ? k : 0;
            if (l == c->depth)
                *faces += k > 0 ? k : 0;
        }
        *cells += n;
    }
}

static double hard_node_bound(int depth)
{
    double s = 0;
    for (int l = 1; l <= depth; l++)
        s += 3.0 * ldexp(1.0, l) - 2.0;
    return s;
}

/* ---- Cases --------------------------------------------------------------------------- */

enum { T_LATTICE, T_SMALL, T_LARGE, T_DEPTH12, T_DEPTH16, T_TINY_RHO, T_HUGE_RHO, T_COUNT };

static void add_leaf(tcase *c, int level, int x, int y, int z, int32_t q)
{
    if (c->nleaves >= 512)
        return;
    /* Skip overlaps with earlier leaves (a leaf inside or around another). */
    for (int i = 0; i < c->nleaves; i++) {
        const leaf *o = &c->leaves[i];
        int lmin = level < o->level ? level : o->level;
        int same = 1;
        for (int a = 0; a < 3; a++) {
            int mine = (a == 0 ? x : (a == 1 ? y : z)) >> (level - lmin);
            if (mine != o->c[a] >> (o->level - lmin))
                same = 0;
        }
        if (same)
            return;
    }
    leaf *l = &c->leaves[c->nleaves++];
    l->level = level;
    l->c[0] = x;
    l->c[1] = y;
    l->c[2] = z;
    l->q = q;
}

static int make_case(tcase *c, int kind)
{
    memset(c, 0, sizeof *c);
    int depth = 4;
    double edge = 8.0;          /* the root's edge */
    c->value_scale = ldexp(1.0, -10);
    double qmax = 1000;
    switch (kind) {
    case T_LATTICE: c->name = "depth4"; break;
    case T_SMALL: c->name = "size1e-3"; depth = 5; edge = 1e-3; break;
    case T_LARGE: c->name = "size1e4"; depth = 5; edge = 1e4; break;
    case T_DEPTH12: c->name = "depth12"; depth = 12; break;
    case T_DEPTH16: c->name = "depth16"; depth = 16; break;
    case T_TINY_RHO: c->name = "rho1e-30"; c->value_scale = ldexp(1.0, -110); qmax = 2600; break;
    default: c->name = "rho1e30"; c->value_scale = ldexp(1.0, 90); qmax = 1600; break;
    }
    c->depth = depth;
    int res = 1 << depth;
    c->cell = edge / res;
    for (int a = 0; a < 3; a++) {
        c->lo[a] = -0.5 * edge;
        c->dims[a] = res;
    }
    if (kind == T_LATTICE) /* a data box smaller than the root on one axis */
        c->dims[1] = 13;
    if (depth <= 5) {
        /* Random voxels and a few coarse leaves. */
        for (int k = 0; k < 4; k++)
            add_leaf(c, 2, (int)(svo_test_rnd() * 4), (int)(svo_test_rnd() * 2), (int)(svo_test_rnd() * 4),
                     1 + (int32_t)(svo_test_rnd() * qmax));
        for (int k = 0; k < 400; k++) {
            int x = (int)(svo_test_rnd() * res), y = (int)(svo_test_rnd() * c->dims[1]), z = (int)(svo_test_rnd() * res);
            add_leaf(c, depth, x, y, z, 1 + (int32_t)(svo_test_rnd() * qmax));
        }
    } else {
        /* Sparse: voxels at the deepest level around the centre and along the axes and the
         * diagonal through it, a block of coarse leaves, and voxels at the far corners. */
        int h = res / 2;
        for (int k = -6; k < 6; k++) {
            add_leaf(c, depth, h + k, h, h, 1 + (int32_t)(svo_test_rnd() * qmax));
            add_leaf(c, depth, h, h + k, h, 1 + (int32_t)(svo_test_rnd() * qmax));
            add_leaf(c, depth, h, h, h + k, 1 + (int32_t)(svo_test_rnd() * qmax));
            add_leaf(c, depth, h + k, h + k, h + k, 1 + (int32_t)(svo_test_rnd() * qmax));
            add_leaf(c, depth, h + k, h - k - 1, h + 2, 1 + (int32_t)(svo_test_rnd() * qmax));
        }
        for (int lv = 3; lv < depth; lv += 3)
            add_leaf(c, lv, 1, 0, 1 << (lv - 1), 1 + (int32_t)(svo_test_rnd() * qmax));
        add_leaf(c, depth, 0, 0, 0, 77);
        add_leaf(c, depth, res - 1, res - 1, res - 1, 99);
        add_leaf(c, depth, res - 1, 0, res - 1, 55);
    }
    double mean = 0;
    for (int i = 0; i < c->nleaves; i++)
        mean += leaf_density(c, &c->leaves[i]);
    mean /= c->nleaves;
    /* tau ~ 1 per root edge of average smoke in most cases; the extreme densities keep
     * sigma = 1 (tau 1e-29, and tau far past float's range). */
    c->sigma = (kind == T_TINY_RHO || kind == T_HUGE_RHO) ? 1.0 : 4.0 / (mean * edge);
    if (!pack_leaves(c))
        return 0;
    svo_error err;
    if (svo_view_node_masks(&c->tree, &c->masks, &c->mask_bytes, &err) != SVO_OK)
        return 0;
    if (depth <= 5)
        make_texels(c);
    return 1;
}

static void free_case(tcase *c)
{
    svo_packed_free(&c->tree);
    free(c->masks);
    free(c->texels);
}

/* The uniform block for a case, as svo_view_scene_fill would make it for scene = world. */
static void case_scene(const tcase *c, int mode, double step, double tau_stop, svo_scene *s)
{
    memset(s, 0, sizeof *s);
    double lo[3], hi[3], e = ldexp(c->cell, c->depth);
    for (int a = 0; a < 3; a++) {
        lo[a] = c->lo[a];
        hi[a] = c->lo[a] + c->dims[a] * c->cell;
    }
    s->data_min = (svo_vec4){(float)lo[0], (float)lo[1], (float)lo[2], 0};
    s->data_max = (svo_vec4){(float)hi[0], (float)hi[1], (float)hi[2], 0};
    s->root_max = (svo_vec4){(float)(lo[0] + e), (float)(lo[1] + e), (float)(lo[2] + e), 0};
    double ls = c->sigma * c->value_scale;
    s->cell = (svo_vec4){(float)c->cell, (float)c->cell, (float)c->cell,
                         (float)(ls < 1e38 ? ls : 1e38)};
    s->params = (svo_vec4){(float)c->sigma, (float)step, (float)tau_stop, 1e-4f};
    s->mode.x = mode;
    s->mode.w = c->depth;
    s->image.x = 1;
    s->image.y = 1;
    s->image.w = (int32_t)c->tree.int_count;
}

typedef struct ray {
    float o[3], d[3];
    int kind;
} ray;

enum { R_AXIS, R_TINY, R_SUBNORMAL, R_CORNER, R_GRAZE, R_FAR, R_INSIDE, R_FACE, R_RANDOM, R_KINDS };
static const char *ray_names[R_KINDS] = {"axis/face/edge", "+-1e-30", "subnormal", "corner",
                                         "grazing", "far 1e5", "inside", "on a face", "random"};

static double lattice(const tcase *c, int a, double u) { return c->lo[a] + u * c->cell; }

/* Points inside the data box where the tree has something: a leaf's centre or corner. */
static void target_point(const tcase *c, double p[3], int corner)
{
    const leaf *l = &c->leaves[(int)(svo_test_rnd() * c->nleaves) % c->nleaves];
    double lo[3], hi[3];
    leaf_box(c, l, lo, hi);
    for (int a = 0; a < 3; a++)
        p[a] = corner ? lo[a] : 0.5 * (lo[a] + hi[a]) + (svo_test_rnd() - 0.5) * 0.9 * (hi[a] - lo[a]);
}

static void set_dir(ray *r, const double d[3])
{
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int a = 0; a < 3; a++)
        r->d[a] = (float)(d[a] / l);
}

static int make_rays(const tcase *c, ray *rays, int max)
{
    int n = 0;
    double lo[3], hi[3];
    data_box(c, lo, hi);
    double e = ldexp(c->cell, c->depth);
    static const float tiny[4] = {1e-30f, -1e-30f, 1e-40f, -1e-40f};
    for (int k = 0; n < max; k++) {
        ray *r = &rays[n];
        int kind = k % R_KINDS;
        r->kind = kind;
        double p[3], d[3];
        switch (kind) {
        case R_AXIS: { /* along an axis, origin on 0, 1 or 2 lattice planes of the others */
            int ax = (int)(svo_test_rnd() * 3) % 3;
            target_point(c, p, 1);
            for (int a = 0; a < 3; a++) {
                int on = (int)(svo_test_rnd() * 3) != 0;
                double u = floor((p[a] - c->lo[a]) / c->cell) + (on ? 0.0 : 0.37);
                r->o[a] = (float)lattice(c, a, u);
                r->d[a] = svo_test_rnd() < 0.5 ? 0.0f : -0.0f;
            }
            r->d[ax] = svo_test_rnd() < 0.5 ? 1.0f : -1.0f;
            double where = svo_test_rnd();
            r->o[ax] = (float)(where < 0.4 ? (r->d[ax] > 0 ? lo[ax] - 0.3 * e : hi[ax] + 0.3 * e)
                               : (where < 0.7 ? lattice(c, ax, floor(svo_test_rnd() * c->dims[ax]))
                                              : (r->d[ax] > 0 ? lo[ax] : hi[ax])));
            break;
        }
        case R_TINY:
        case R_SUBNORMAL: { /* a diagonal with one or two near-zero components */
            target_point(c, p, svo_test_rnd() < 0.5);
            for (int a = 0; a < 3; a++)
                d[a] = svo_test_rnd() - 0.5;
            set_dir(r, d);
            int zaxes = 1 + (int)(svo_test_rnd() * 2);
            for (int z = 0; z < zaxes; z++) {
                int ax = (int)(svo_test_rnd() * 3) % 3;
                r->d[ax] = tiny[(kind == R_SUBNORMAL ? 2 : 0) + (int)(svo_test_rnd() * 2) % 2];
            }
            double l = 0;
            for (int a = 0; a < 3; a++)
                l += (double)r->d[a] * r->d[a];
            for (int a = 0; a < 3; a++)
                if (fabsf(r->d[a]) > 1e-20f)
                    r->d[a] = (float)(r->d[a] / sqrt(l));
            /* Back from the target, so the origin is outside or inside at random. */
            double back = (svo_test_rnd() * 1.2) * e;
            for (int a = 0; a < 3; a++)
                r->o[a] = (float)(p[a] - back * r->d[a]);
            break;
        }
        case R_CORNER: { /* through a lattice corner, from a lattice point further back */
            target_point(c, p, 1);
            int m = 1 + (int)(svo_test_rnd() * 5);
            double s[3];
            for (int a = 0; a < 3; a++)
                s[a] = (svo_test_rnd() < 0.5 ? -1 : 1) * (1 + (int)(svo_test_rnd() * 3));
            for (int a = 0; a < 3; a++) {
                r->o[a] = (float)(p[a] - m * s[a] * c->cell);
                d[a] = s[a];
            }
            set_dir(r, d);
            break;
        }
        case R_GRAZE: { /* nearly parallel to a box face, just inside or on it */
            int ax = (int)(svo_test_rnd() * 3) % 3;
            for (int a = 0; a < 3; a++)
                d[a] = svo_test_rnd() - 0.5;
            d[ax] = (svo_test_rnd() - 0.5) * 1e-6;
            set_dir(r, d);
            for (int a = 0; a < 3; a++)
                r->o[a] = (float)(0.5 * (lo[a] + hi[a]) - 0.9 * e * r->d[a]);
            r->o[ax] = (float)(svo_test_rnd() < 0.5 ? lo[ax] + (svo_test_rnd() < 0.5 ? 0.0 : 1e-3 * c->cell) : hi[ax]);
            break;
        }
        case R_FAR: { /* 1e5 units away, aimed at the tree's contents */
            target_point(c, p, 0);
            for (int a = 0; a < 3; a++)
                d[a] = svo_test_rnd() - 0.5;
            double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            for (int a = 0; a < 3; a++) {
                r->o[a] = (float)(p[a] + 1e5 * d[a] / l);
                d[a] = p[a] - r->o[a];
            }
            set_dir(r, d);
            break;
        }
        case R_INSIDE:
        case R_FACE:
        case R_RANDOM: {
            target_point(c, p, 0);
            for (int a = 0; a < 3; a++) {
                r->o[a] = (float)(lo[a] + svo_test_rnd() * (hi[a] - lo[a]));
                if (kind == R_RANDOM)
                    r->o[a] = (float)(0.5 * (lo[a] + hi[a]) + (svo_test_rnd() - 0.5) * 3 * e);
            }
            if (kind == R_FACE) {
                int ax = (int)(svo_test_rnd() * 3) % 3;
                r->o[ax] = (float)(svo_test_rnd() < 0.5 ? lo[ax] : hi[ax]);
            }
            for (int a = 0; a < 3; a++)
                d[a] = p[a] - r->o[a];
            if (d[0] == 0 && d[1] == 0 && d[2] == 0)
                d[0] = 1;
            set_dir(r, d);
            break;
        }
        }
        n++;
    }
    return n;
}

/* ---- Checking one ray ----------------------------------------------------------------- */

typedef struct stats {
    int rays, bad;
    double worst_use;     /* max |err| / bound (1 = at the bound) */
    double worst_rel;     /* max |err| / ref over rays with ref > 1e-3 of the largest */
    double worst_nodes;   /* max nodes / counted cells */
} stats;

/* The renderer's answer for a ray: tau, nodes, samples. */
typedef struct answer {
    float tau, nodes, samples;
} answer;

static void check_ray(const tcase *c, const ray *r, int mode, double step, double tau_stop,
                      const answer *got, const char *where, stats *st)
{
    double o[3] = {r->o[0], r->o[1], r->o[2]};
    double d[3] = {r->d[0], r->d[1], r->d[2]};
    /* Subnormal components are +0.0 to the renderer (GPUs may flush them; see
     * SVO_NEG_SIDE); off the lattice planes, the 1e-40 drift is far below any rounding. */
    for (int a = 0; a < 3; a++)
        if (fabs(d[a]) < FLT_MIN)
            d[a] = 0.0;
    double ref = ref_tau(c, o, d, INFINITY);
    double faces, cells;
    ref_counts(c, o, d, &faces, &cells);
    double rho = rho_max(c);
    double e = ldexp(c->cell, c->depth);
    double floor_abs = c->sigma * rho * e * ldexp(1.0, -24) * (faces + 1) * BOUND_ULPS;
    double bound_rel = 1e-5;
    if (mode == SVO_MODE_TEXTURE)
        floor_abs += c->sigma * rho * step * faces;
    /* Float resolves positions in the box to about 2^-24 E: the exact answer is taken as
     * the range of the exact tau over the ray and the 26 rays displaced by 2^-21 E along
     * the axes (for a ray along a face, an edge or grazing one, both sides of it). */
    double eps = ldexp(e, -21), lo_t = INFINITY, hi_t = -INFINITY;
    for (int k = 0; k < 27; k++) {
        double on[3] = {o[0] + (k % 3 - 1) * eps, o[1] + (k / 3 % 3 - 1) * eps,
                        o[2] + (k / 9 - 1) * eps};
        double alt = fmin(k == 13 ? ref : ref_tau(c, on, d, INFINITY), tau_stop);
        lo_t = fmin(lo_t, alt);
        hi_t = fmax(hi_t, alt);
    }
    double a_tau = fmin((double)got->tau, tau_stop);
    double a_ref = a_tau < lo_t ? lo_t : (a_tau > hi_t ? hi_t : a_tau);
    double err = fabs(a_tau - a_ref);
    double bound = bound_rel * a_ref + floor_abs;
    int finite = isfinite(got->tau) && isfinite(got->nodes) && isfinite(got->samples) &&
                 got->tau >= 0.0f;
    int nodes_ok = mode != SVO_MODE_OCTREE ||
                   (got->nodes <= cells && got->nodes <= hard_node_bound(c->depth));
    int samples_ok = mode != SVO_MODE_TEXTURE ||
                     got->samples <= ceil(sqrt(3.0) * e / step) + 2;
    int ok = finite && nodes_ok && samples_ok && err <= bound;
    st->rays++;
    if (bound > 0)
        st->worst_use = fmax(st->worst_use, err / bound);
    if (a_ref > 1e-3 * c->sigma * rho * e)
        st->worst_rel = fmax(st->worst_rel, err / a_ref);
    if (mode == SVO_MODE_OCTREE && cells > 0)
        st->worst_nodes = fmax(st->worst_nodes, got->nodes / cells);
    if (!ok && st->bad++ < 6)
        fprintf(stderr,
                "%s %s %s ray (%s) o=(%.9g,%.9g,%.9g) d=(%.9g,%.9g,%.9g): tau %.9g ref %.9g "
                "(bound %.3g) nodes %g of %g samples %g%s\n",
                where, c->name, mode == SVO_MODE_OCTREE ? "octree" : "texture",
                ray_names[r->kind], r->o[0], r->o[1], r->o[2], r->d[0], r->d[1], r->d[2],
                got->tau, ref, bound, got->nodes, cells, got->samples,
                finite ? "" : " NOT FINITE");
}

/* ---- The C build -------------------------------------------------------------------- */

static answer cpu_answer(const svo_cpu_ctx *ctx, const ray *r)
{
    svo_vec3 o = svo_v3(r->o[0], r->o[1], r->o[2]), d = svo_v3(r->d[0], r->d[1], r->d[2]);
    svo_march m = svo_integrate_segment(ctx, o, d, 0.0f, SVO_BIG, ctx->scene.params.z);
    answer a = {m.tau, (float)m.nodes, (float)m.samples};
    return a;
}

#define NRAYS 600
#define TEX_STEP_CELLS 0.25 /* texture step, in voxels */

static const double stops[2] = {1e30, 6.907755278982137};

static const char *mode_name(int mode, int traversal)
{
    if (mode != SVO_MODE_OCTREE)
        return "texture";
    return svo_view_traversal_name(traversal);
}

static void report(const char *where, const tcase *c, int mode, int traversal, const stats *st)
{
    printf("%s %-9s %-8s %5d rays: worst %.3f of the bound, max rel err %.3g, nodes <= %.2f of "
           "the cells touched\n",
           where, c->name, mode_name(mode, traversal), st->rays, st->worst_use, st->worst_rel,
           st->worst_nodes);
    CHECKF(st->bad == 0, "%s %s %s: %d of %d rays outside the bounds", where, c->name,
           mode_name(mode, traversal), st->bad, st->rays);
}

static void cpu_rays(tcase *c)
{
    static ray rays[NRAYS];
    int n = make_rays(c, rays, NRAYS);
    for (int mode = 0; mode < 2; mode++)
        for (int t = 0; t < (mode == SVO_MODE_OCTREE ? SVO_TRAVERSAL_COUNT : 1); t++) {
        if (mode == SVO_MODE_TEXTURE && !c->texels)
            continue;
        double step = TEX_STEP_CELLS * c->cell;
        stats st = {0};
        for (int s = 0; s < 2; s++) {
            svo_cpu_ctx ctx;
            memset(&ctx, 0, sizeof ctx);
            case_scene(c, mode, step, stops[s], &ctx.scene);
            ctx.scene.mode.y = t;
            ctx.nodes = c->tree.nodes;
            ctx.masks = c->masks;
            ctx.texels = c->texels;
            memcpy(ctx.tex_dims, c->dims, sizeof ctx.tex_dims);
            for (int k = 0; k < n; k++) {
                answer a = cpu_answer(&ctx, &rays[k]);
                check_ray(c, &rays[k], mode, step, stops[s], &a, "cpu", &st);
            }
        }
        report("cpu", c, mode, t, &st);
        }
}

/* ---- The GLSL build ------------------------------------------------------------------ */

static const char harness_src[] =
    "#version 430 core\n"
    "// The test's harness around shaders/svo_traverse.h: one exact ray per invocation.\n"
    "#define SVO_GLSL 1\n"
    "#include \"svo_shared.h\"\n"
    "layout(local_size_x = 64) in;\n"
    "layout(std140, binding = 0) uniform svo_scene_block { svo_scene u_scene; };\n"
    "layout(std430, binding = 0) readonly buffer svo_nodes_block { int svo_nodes[]; };\n"
    "layout(binding = 0) uniform sampler3D u_volume;\n"
    "layout(std430, binding = 1) readonly buffer rays_block { vec4 rays[]; };\n"
    "layout(std430, binding = 2) writeonly buffer out_block { vec4 results[]; };\n"
    "layout(location = 0) uniform int u_count;\n"
    "#include \"svo_traverse.h\"\n"
    "void main() {\n"
    "    int k = int(gl_GlobalInvocationID.x);\n"
    "    if (k >= u_count) return;\n"
    "    svo_march m = svo_integrate_segment(rays[2 * k].xyz, rays[2 * k + 1].xyz, 0.0,\n"
    "                                        SVO_BIG, u_scene.params.z);\n"
    "    results[k] = vec4(m.tau, float(m.nodes), float(m.samples), 1.0);\n"
    "}\n";

typedef struct harness {
    svo_gl_context gc;
    GLuint prog, ubo, nodes, tex, rays, out;
} harness;

static int harness_init(harness *h)
{
    memset(h, 0, sizeof *h);
    svo_error err = {0};
    if (svo_gl_context_headless(&h->gc, NULL, &err) != SVO_OK) {
        fprintf(stderr, "no headless GL: %s\n", err.message);
        return 0;
    }
    if (epoxy_gl_version() < 43) {
        fprintf(stderr, "GL %d < 4.3\n", epoxy_gl_version());
        return 0;
    }
    /* The embedded shader table plus the harness. */
    svo_shader_file *files = calloc(svo_shader_file_count + 1, sizeof *files);
    memcpy(files, svo_shader_files, svo_shader_file_count * sizeof *files);
    files[svo_shader_file_count].name = "stability.comp";
    files[svo_shader_file_count].text = harness_src;
    files[svo_shader_file_count].size = sizeof harness_src - 1;
    char *src = NULL;
    svo_status s = svo_shader_expand_from(files, svo_shader_file_count + 1, "stability.comp",
                                          &src, &err);
    free(files);
    CHECKF(s == SVO_OK, "expand: %s", err.message);
    if (s != SVO_OK)
        return 0;
    GLuint sh = glCreateShader(GL_COMPUTE_SHADER);
    const GLchar *srcs[1] = {src};
    glShaderSource(sh, 1, srcs, NULL);
    glCompileShader(sh);
    free(src);
    GLint ok = 0;
    char log[4096] = "";
    glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
    if (!ok)
        glGetShaderInfoLog(sh, sizeof log, NULL, log);
    CHECKF(ok, "the harness does not compile: %s", log);
    if (!ok)
        return 0;
    h->prog = glCreateProgram();
    glAttachShader(h->prog, sh);
    glLinkProgram(h->prog);
    glDeleteShader(sh);
    glGetProgramiv(h->prog, GL_LINK_STATUS, &ok);
    CHECK(ok);
    glGenBuffers(1, &h->ubo);
    glGenBuffers(1, &h->nodes);
    glGenBuffers(1, &h->rays);
    glGenBuffers(1, &h->out);
    glGenTextures(1, &h->tex);
    return ok;
}

static void harness_case(harness *h, const tcase *c)
{
    /* The node array and its occupancy bytes after it, as svo-view uploads them. */
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, h->nodes);
    size_t node_bytes = c->tree.int_count * 4;
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)(node_bytes + c->mask_bytes), NULL,
                 GL_STATIC_DRAW);
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, (GLsizeiptr)node_bytes, c->tree.nodes);
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, (GLintptr)node_bytes, (GLsizeiptr)c->mask_bytes,
                    c->masks);
    glBindTexture(GL_TEXTURE_3D, h->tex);
    float zero = 0.0f;
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    if (c->texels)
        glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, c->dims[0], c->dims[1], c->dims[2], 0, GL_RED,
                     GL_FLOAT, c->texels);
    else
        glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, 1, 1, 1, 0, GL_RED, GL_FLOAT, &zero);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
}

static int harness_run(harness *h, const svo_scene *sc, const ray *rays, int n, answer *out)
{
    float *buf = malloc((size_t)n * 8 * sizeof(float));
    for (int k = 0; k < n; k++)
        for (int a = 0; a < 4; a++) {
            buf[8 * k + a] = a < 3 ? rays[k].o[a] : 1.0f;
            buf[8 * k + 4 + a] = a < 3 ? rays[k].d[a] : 0.0f;
        }
    glUseProgram(h->prog);
    glBindBuffer(GL_UNIFORM_BUFFER, h->ubo);
    glBufferData(GL_UNIFORM_BUFFER, sizeof *sc, sc, GL_DYNAMIC_DRAW);
    glBindBufferBase(GL_UNIFORM_BUFFER, 0, h->ubo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, h->nodes);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, h->rays);
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)n * 32, buf, GL_STATIC_DRAW);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, h->rays);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, h->out);
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)n * 16, NULL, GL_DYNAMIC_READ);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, h->out);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_3D, h->tex);
    glUniform1i(0, n);
    glDispatchCompute((GLuint)(n + 63) / 64, 1, 1);
    glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT);
    glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, (GLsizeiptr)n * 16, buf);
    for (int k = 0; k < n; k++) {
        out[k].tau = buf[4 * k];
        out[k].nodes = buf[4 * k + 1];
        out[k].samples = buf[4 * k + 2];
    }
    free(buf);
    GLenum e = glGetError();
    CHECKF(e == GL_NO_ERROR, "GL error 0x%x", e);
    return e == GL_NO_ERROR;
}

static void gl_rays(harness *h, tcase *c)
{
    static ray rays[NRAYS];
    static answer ans[NRAYS];
    int n = make_rays(c, rays, NRAYS);
    harness_case(h, c);
    for (int mode = 0; mode < 2; mode++)
        for (int t = 0; t < (mode == SVO_MODE_OCTREE ? SVO_TRAVERSAL_COUNT : 1); t++) {
        if (mode == SVO_MODE_TEXTURE && !c->texels)
            continue;
        double step = TEX_STEP_CELLS * c->cell;
        stats st = {0};
        for (int s = 0; s < 2; s++) {
            svo_scene sc;
            case_scene(c, mode, step, stops[s], &sc);
            sc.mode.y = t;
            if (!harness_run(h, &sc, rays, n, ans))
                return;
            for (int k = 0; k < n; k++)
                check_ray(c, &rays[k], mode, step, stops[s], &ans[k], "gl", &st);
        }
        report("gl", c, mode, t, &st);
        }
}

/* ---- Frames through svo-view ---------------------------------------------------------- */

static const char *view_bin(void) { return svo_test_bin("svo-view"); }

/* A number from svo-view's --stats JSON: "key": {... "field": N */
static double json_field(const char *path, const char *key, const char *field)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return NAN;
    char buf[65536];
    size_t n = fread(buf, 1, sizeof buf - 1, fp);
    fclose(fp);
    buf[n] = 0;
    char pat[128];
    snprintf(pat, sizeof pat, "\"%s\"", key);
    char *p = strstr(buf, pat);
    if (!p)
        return NAN;
    snprintf(pat, sizeof pat, "\"%s\":", field);
    p = strstr(p, pat);
    return p ? strtod(p + strlen(pat), NULL) : NAN;
}

typedef struct fcam {
    const char *name;
    double eye[3], target[3], fov, volume_size, sigma; /* sigma 0: the default */
    int w, h;
} fcam;

/* Renders c's tree through svo-view and checks every pixel; device "--cpu" or "--gpu". */
static void frame_case(const tcase *c0, const fcam *cam, const char *device)
{
    /* The case placed as svo-view places it: the reference works in that box. */
    tcase c = *c0;
    svo_view_placement pl;
    svo_error err = {0};
    CHECK(svo_view_place(&c0->tree, &(svo_view_place_options){cam->volume_size, 0, 0}, &pl, &err) == SVO_OK);
    for (int a = 0; a < 3; a++)
        c.lo[a] = pl.box_min[a];
    c.cell = pl.cell[0];
    c.sigma = cam->sigma > 0 ? cam->sigma : svo_view_default_sigma(&c0->tree, &pl);
    char svo[700], pfm[700], png[700], json[700], cmd[4096];
    snprintf(svo, sizeof svo, "%s", svo_test_path(c0->name));
    strcat(svo, ".svo");
    snprintf(pfm, sizeof pfm, "%s", svo_test_path("f.pfm"));
    snprintf(png, sizeof png, "%s", svo_test_path("f.png"));
    snprintf(json, sizeof json, "%s", svo_test_path("f.json"));
    FILE *probe = fopen(svo, "rb");
    if (probe)
        fclose(probe);
    else
        CHECK(svo_packed_write(svo, &c0->tree, NULL, &err) == SVO_OK);
    snprintf(cmd, sizeof cmd,
             "'%s' --headless %s --lighting absorb --size %dx%d --volume-size %.17g "
             "--eye %.17g,%.17g,%.17g --target %.17g,%.17g,%.17g --fov %.17g %s%.17g "
             "--optical-depth '%s' --screenshot '%s' --stats '%s' '%s'",
             view_bin(), device, cam->w, cam->h, cam->volume_size, cam->eye[0], cam->eye[1],
             cam->eye[2], cam->target[0], cam->target[1], cam->target[2], cam->fov,
             cam->sigma > 0 ? "--sigma-scale " : "--frames 1 --threads ",
             cam->sigma > 0 ? cam->sigma : 2.0, pfm, png, json, svo);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
    if (rc != 0)
        return;
    int w, h, pw, ph;
    float *tau = svo_oracle_read_pfm_strict(pfm, 1, &w, &h);
    unsigned char *rgb = svo_oracle_read_png(png, &pw, &ph);
    CHECKF(tau && rgb && w == cam->w && h == cam->h && pw == w && ph == h, "%s: bad outputs",
           cam->name);
    if (!tau || !rgb) {
        free(tau);
        free(rgb);
        return;
    }
    /* The float camera ray is within delta of the double one: compare against the exact tau
     * of the double ray and of 24 rays displaced by up to delta across it (a grid: where
     * tau peaks between its points, a far camera's pixel may fall outside; 1% may). The
     * box's own float resolution does not enter: svo-view traverses the lattice relative to
     * the eye's voxel. The floor is the placement contract's, a millionth of a voxel's. */
    double reach = 0;
    for (int a = 0; a < 3; a++)
        reach = fmax(reach, fabs(cam->eye[a]) + fabs(cam->eye[a] - cam->target[a]));
    double delta = 2e-7 * reach;
    double rho = rho_max(&c);
    double floor_abs = c.sigma * rho * c.cell * sqrt(3.0) * 1e-6;
    svo_oracle_camera oc;
    svo_oracle_camera_init(&oc, cam->eye, cam->target, cam->fov, cam->w, cam->h);
    int bad = 0, opaque = 0, nonzero = 0, misses = 0;
    double worst = 0;
    for (int j = 0; j < h; j++)
        for (int i = 0; i < w; i++) {
            double d[3];
            svo_oracle_camera_dir(&oc, i, j, d);
            /* Two unit vectors across the ray. */
            double ax[3] = {fabs(d[0]) < 0.9 ? 1.0 : 0.0, fabs(d[0]) < 0.9 ? 0.0 : 1.0, 0.0};
            double u[3] = {d[1] * ax[2] - d[2] * ax[1], d[2] * ax[0] - d[0] * ax[2],
                           d[0] * ax[1] - d[1] * ax[0]};
            double ul = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
            for (int a = 0; a < 3; a++)
                u[a] /= ul;
            double v[3] = {d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2],
                           d[0] * u[1] - d[1] * u[0]};
            /* Hidden behind the platform? (its exact box, as svo_render_pixel decides). */
            double plo[3], phi[3], bt0, bt1, pt0, pt1, blo[3], bhi[3];
            for (int a = 0; a < 3; a++) {
                plo[a] = pl.platform_c[a] - pl.platform_h[a];
                phi[a] = pl.platform_c[a] + pl.platform_h[a];
                blo[a] = pl.box_min[a];
                bhi[a] = pl.box_max[a];
            }
            int hidden = svo_oracle_slab(cam->eye, d, plo, phi, &pt0, &pt1) && pt1 > 0 &&
                         svo_oracle_slab(cam->eye, d, blo, bhi, &bt0, &bt1) && pt0 < bt0;
            double lo = INFINITY, hi = -INFINITY;
            for (int k = 0; k < 25; k++) {
                double o[3];
                double su = (k % 5 - 2) * delta / 2, sv = (k / 5 - 2) * delta / 2;
                for (int a = 0; a < 3; a++)
                    o[a] = cam->eye[a] + su * u[a] + sv * v[a];
                double t = hidden ? 0.0 : fmin(ref_tau(&c, o, d, INFINITY), tau_stop_beer);
                lo = fmin(lo, t);
                hi = fmax(hi, t);
            }
            double g = tau[(size_t)j * w + i];
            int fin = isfinite(g) && g >= 0;
            double gc = fmin(g, tau_stop_beer);
            double near = gc < lo ? lo : (gc > hi ? hi : gc);
            double errv = fabs(gc - near);
            double bound = 1e-4 * near + floor_abs;
            if (hi > 0)
                nonzero++;
            worst = fmax(worst, errv / bound);
            const unsigned char *px = rgb + ((size_t)j * w + i) * 3;
            int opaque_ok = 1;
            if (g >= tau_stop_beer) {
                opaque++;
                /* The smoke colour (0.92, 0.92, 0.94) at >= 99.9% opacity. */
                opaque_ok = abs(px[0] - 235) <= 1 && abs(px[1] - 235) <= 1 && abs(px[2] - 240) <= 1;
            }
            if (fin && opaque_ok && errv > bound && reach > 100 * pl.extent) {
                misses++;
                continue;
            }
            if (!(fin && errv <= bound && opaque_ok) && bad++ < 5)
                fprintf(stderr,
                        "%s %s %s (%d,%d): tau %.9g, exact %.9g..%.9g (bound %.3g)%s%s\n", device,
                        c.name, cam->name, i, j, g, lo, hi, bound, fin ? "" : " NOT FINITE",
                        opaque_ok ? "" : " opaque pixel not smoke-coloured");
        }
    double nmax = json_field(json, "nodes_visited", "max");
    double tmed = json_field(json, "frame_ms", "median");
    CHECKF(isfinite(nmax) && nmax <= 2 * hard_node_bound(c.depth), "%s: nodes max %g", cam->name,
           nmax);
    CHECKF(isfinite(tmed), "%s: frame time not finite", cam->name);
    CHECKF(bad == 0, "%s %s %s: %d pixels outside the bounds", device, c.name, cam->name, bad);
    CHECKF(misses <= w * h / 100, "%s %s %s: %d pixels outside the sampled range", device, c.name,
           cam->name, misses);
    CHECKF(nonzero > 0, "%s %s: the volume is not in view", c.name, cam->name);
    printf("%s frame %-9s %-12s V=%-6g worst %.3f of the bound (%d grid misses), %d opaque, "
           "nodes max %g\n",
           device, c.name, cam->name, cam->volume_size, worst, misses, opaque, nmax);
    free(tau);
    free(rgb);
}

static void frames(const char *device)
{
    tcase *c = malloc(sizeof *c);
    for (int kind = 0; kind < T_COUNT; kind++) {
        if (!make_case(c, kind))
            continue;
        double v = kind == T_SMALL ? 1e-3 : (kind == T_LARGE ? 1e4 : 8.0);
        svo_view_placement pl;
        svo_error err = {0};
        CHECK(svo_view_place(&c->tree, &(svo_view_place_options){v, 0, 0}, &pl, &err) == SVO_OK);
        double ctr[3];
        for (int a = 0; a < 3; a++)
            ctr[a] = pl.centre[a];
        fcam cams[6];
        int nc = 0;
        fcam base = {"outside", {0}, {0}, 40.0, v, 0.0, 31, 23};
        memcpy(base.target, ctr, sizeof ctr);
        fcam f = base;
        f.eye[0] = ctr[0] + 1.3 * v;
        f.eye[1] = ctr[1] + 0.9 * v;
        f.eye[2] = ctr[2] + 1.7 * v;
        cams[nc++] = f;
        if (kind == T_LATTICE || kind == T_DEPTH12) {
            f = base; /* 1e5 away, a narrow view */
            f.name = "far 1e5";
            f.eye[0] = ctr[0] + 0.6e5;
            f.eye[1] = ctr[1] + 0.36e5;
            f.eye[2] = ctr[2] + 0.714e5;
            f.fov = 0.0075;
            cams[nc++] = f;
            f = base; /* inside */
            f.name = "inside";
            for (int a = 0; a < 3; a++)
                f.eye[a] = pl.box_min[a] + (0.3 + 0.2 * a) * (pl.box_max[a] - pl.box_min[a]);
            f.fov = 90;
            cams[nc++] = f;
            f = base; /* on the +z face, looking along it: the centre column runs in the face */
            f.name = "on a face";
            memcpy(f.eye, ctr, sizeof ctr);
            f.eye[2] = pl.box_max[2];
            f.eye[0] = pl.box_min[0] - 0.5 * v;
            f.target[2] = pl.box_max[2];
            f.fov = 60;
            cams[nc++] = f;
            f = base; /* on two lattice planes, straight down -z: the centre ray on an edge */
            f.name = "lattice edge";
            f.eye[0] = pl.box_min[0] + 3 * pl.cell[0];
            f.eye[1] = pl.box_min[1] + 5 * pl.cell[1];
            f.eye[2] = pl.box_max[2] + 2 * v;
            memcpy(f.target, f.eye, sizeof f.eye);
            f.target[2] = ctr[2];
            cams[nc++] = f;
        }
        if (kind == T_HUGE_RHO) {
            f = cams[0]; /* sigma 1e30 with density 1e30: extinction far past float's range */
            f.name = "sigma 1e30";
            f.sigma = 1e30;
            cams[nc++] = f;
        }
        if (kind == T_TINY_RHO) {
            f = cams[0];
            f.name = "sigma 1";
            f.sigma = 1.0;
            cams[nc++] = f;
        }
        for (int k = 0; k < nc; k++)
            frame_case(c, &cams[k], device);
        free_case(c);
    }
    free(c);
}

/* ---- Commands ------------------------------------------------------------------------- */

static int cmd_cpu(void)
{
    tcase *c = malloc(sizeof *c);
    for (int kind = 0; kind < T_COUNT; kind++) {
        if (!make_case(c, kind))
            continue;
        cpu_rays(c);
        free_case(c);
    }
    free(c);
    frames("--cpu");
    return svo_test_finish("test_stability cpu");
}

static int cmd_gl(void)
{
    harness h;
    if (!harness_init(&h)) {
        if (svo_test_allow_no_gl() && svo_test_failures == 0)
            return svo_test_skip("test_stability gl", "no headless GL 4.3");
        CHECKF(0, "no headless GL 4.3 (SVO_TEST_ALLOW_NO_GL=1 skips)");
        return svo_test_finish("test_stability gl");
    }
    tcase *c = malloc(sizeof *c);
    for (int kind = 0; kind < T_COUNT; kind++) {
        if (!make_case(c, kind))
            continue;
        gl_rays(&h, c);
        free_case(c);
    }
    free(c);
    svo_gl_context_destroy(&h.gc);
    frames("--gpu");
    return svo_test_finish("test_stability gl");
}

/* Depth 16 packs, writes, reads and renders; a file claiming 17 is refused with a message
 * naming the limit, and so are svo-pack --max-depth 17 and a 65537-voxel axis. */
static int cmd_depth(void)
{
    tcase *c = malloc(sizeof *c);
    CHECK(make_case(c, T_DEPTH16));
    char path[700], bad[700], cmd[2048];
    snprintf(path, sizeof path, "%s", svo_test_path("d16.svo"));
    snprintf(bad, sizeof bad, "%s", svo_test_path("d17.svo"));
    svo_error err = {0};
    CHECK(svo_packed_write(path, &c->tree, NULL, &err) == SVO_OK);
    svo_packed back = {0};
    CHECKF(svo_packed_read(path, NULL, &back, NULL, &err) == SVO_OK && back.depth == 16,
           "depth 16 read: %s", err.message);
    svo_packed_free(&back);
    /* The same file with the depth field (byte 16) set to 17 and the header CRC redone. */
    FILE *fp = fopen(path, "rb");
    unsigned char *buf = malloc(1 << 20);
    size_t n = fp ? fread(buf, 1, 1 << 20, fp) : 0;
    if (fp)
        fclose(fp);
    CHECK(n > SVO_PACKED_HEADER_SIZE);
    buf[16] = 17;
    buf[17] = buf[18] = buf[19] = 0;
    uint32_t crc = (uint32_t)crc32(0L, buf, SVO_PACKED_HEADER_SIZE - 4);
    for (int k = 0; k < 4; k++)
        buf[SVO_PACKED_HEADER_SIZE - 4 + k] = (unsigned char)(crc >> (8 * k));
    fp = fopen(bad, "wb");
    CHECK(fp && fwrite(buf, 1, n, fp) == n);
    if (fp)
        fclose(fp);
    free(buf);
    CHECK(svo_packed_read(bad, NULL, &back, NULL, &err) != SVO_OK);
    CHECKF(strstr(err.message, "17") && strstr(err.message, "16"), "reader: %s", err.message);
    const char *log;
    snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --size 8x8 --stats '%s' '%s'", view_bin(),
             svo_test_path("d17.json"), bad);
    int rc = svo_test_run(cmd, &log);
    CHECKF(rc == 1 && strstr(log, "depth 17"), "svo-view on depth 17: exit %d: %s", rc, log);
    snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --size 8x8 --stats '%s' '%s'", view_bin(),
             svo_test_path("d16.json"), path);
    rc = svo_test_run(cmd, &log);
    CHECKF(rc == 0, "svo-view on depth 16: exit %d: %s", rc, log);
    snprintf(cmd, sizeof cmd, "'%s' --max-depth 17 '%s' -o '%s'", svo_test_bin("svo-pack"), path,
             svo_test_path("x.svo"));
    rc = svo_test_run(cmd, &log);
    CHECKF(rc == 2 && strstr(log, "--max-depth"), "svo-pack --max-depth 17: exit %d: %s", rc, log);
    svo_volume vol = {0};
    int32_t dims[3] = {65537, 1, 1};
    CHECK(svo_volume_init(&vol, dims, &err) != SVO_OK);
    CHECKF(strstr(err.message, "65536"), "65537 voxels: %s", err.message);
    free_case(c);
    free(c);
    return svo_test_finish("test_stability depth");
}

int main(int argc, char **argv)
{
    const char *what = argc > 1 ? argv[1] : "cpu";
    if (strcmp(what, "cpu") == 0)
        return cmd_cpu();
    if (strcmp(what, "gl") == 0)
        return cmd_gl();
    if (strcmp(what, "depth") == 0)
        return cmd_depth();
    fprintf(stderr, "usage: test_stability cpu|gl|depth\n");
    return 2;
}
