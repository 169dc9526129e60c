/* test_traverse_header.c - shaders/svo_traverse.h compiled as C on its own, as a program
 * outside the viewer would use it: this file includes the shader headers and formats/ only
 * (no runtime library), builds packed trees, and integrates rays through their node arrays
 * with svo_cpu_lattice_scene and svo_integrate_segment, in every traversal, with and
 * without the occupancy block (svo_node_mask_fill), and through the texture with the
 * header's own fetch.
 *
 *   test_traverse_header            generated trees (a dense grid packed here, pre-order)
 *   test_traverse_header FILE.svo   the same rays through a file's tree
 *
 * --lod's node means are checked against each parent's cube summed from the decoded grid,
 * and its traversal against the exact tau of the grid of block means at each parent level.
 *
 * Each tau is compared with the exact one, computed in double from the decoded grid
 * (svo_packed_decode) by cutting the ray at every voxel face it crosses, within the bounds
 * of docs/accuracy.md: octree 1e-5 tau* + 8 * 2^-24 sigma rho E (K + 1), texture (nearest)
 * that plus sigma rho step K (E the root's edge, K the faces crossed, rho the largest
 * density).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "svo_packed.h"
#include "svo_traverse.h"
#include "testutil.h"

/* ---- A packed tree from a grid of leaf values (q, 0 empty), as formats/svo_packed.h
 * describes the array: merged uniform cubes, groups in pre-order. */

typedef struct builder {
    const uint32_t *q;
    int32_t dims[3];
    int32_t *nodes;
    size_t count, cap;
    uint64_t parents, leaves, empties;
} builder;

/* The cube's value when uniform (0: empty; outside dims counts as empty), -1 when mixed. */
static long cube_value(const builder *b, int x0, int y0, int z0, int size)
{
    long v = -2;
    for (int z = z0; z < z0 + size; z++)
        for (int y = y0; y < y0 + size; y++)
            for (int x = x0; x < x0 + size; x++) {
                int in = x < b->dims[0] && y < b->dims[1] && z < b->dims[2];
                long q = in ? (long)b->q[((size_t)z * b->dims[1] + y) * b->dims[0] + x] : 0;
                if (v == -2)
                    v = q;
                else if (v != q)
                    return -1;
            }
    return v;
}

static size_t new_group(builder *b)
{
    if (b->count + 8 > b->cap) {
        b->cap = b->cap ? 2 * b->cap : 64;
        b->nodes = realloc(b->nodes, b->cap * sizeof *b->nodes);
        if (!b->nodes)
            abort();
    }
    size_t g = b->count;
    b->count += 8;
    return g;
}

/* The children of the node of edge size at (x0, y0, z0) into the group at base. */
static void emit(builder *b, size_t base, int x0, int y0, int z0, int size)
{
    int h = size / 2;
    for (int c = 0; c < 8; c++) {
        int cx = x0 + ((c & 4) ? h : 0), cy = y0 + ((c & 2) ? h : 0), cz = z0 + ((c & 1) ? h : 0);
        long v = cube_value(b, cx, cy, cz, h);
        if (v == 0) {
            b->nodes[base + c] = 0;
            b->empties++;
        } else if (v > 0) {
            b->nodes[base + c] = -(int32_t)v;
            b->leaves++;
        } else {
            size_t g = new_group(b);
            b->nodes[base + c] = (int32_t)g;
            b->parents++;
            emit(b, g, cx, cy, cz, h);
        }
    }
}

static int pack_grid(const uint32_t *q, const int32_t dims[3], uint32_t depth, svo_packed *p)
{
    builder b = {q, {dims[0], dims[1], dims[2]}, NULL, 0, 0, 0, 0, 0};
    emit(&b, new_group(&b), 0, 0, 0, 1 << depth);
    memset(p, 0, sizeof *p);
    p->depth = depth;
    memcpy(p->dims, dims, sizeof p->dims);
    for (int r = 0; r < 3; r++)
        p->index_to_world[4 * r + r] = 1.0;
    p->value_scale = 1.0 / 64.0;
    p->int_count = b.count;
    p->parent_count = b.parents;
    p->leaf_count = b.leaves;
    p->empty_count = b.empties;
    p->nodes = b.nodes;
    svo_packed_update_world_box(p);
    svo_error err = {0};
    svo_status s = svo_packed_validate(p, &err);
    CHECKF(s == SVO_OK, "the test's own tree is not valid: %s", err.message);
    return s == SVO_OK;
}

/* Blocks of 4^3: empty, uniform (merged into leaves above the voxels) or noise. */
static uint32_t *make_grid(const int32_t dims[3])
{
    size_t n = (size_t)dims[0] * dims[1] * dims[2];
    uint32_t *q = calloc(n, sizeof *q);
    for (int bz = 0; bz < dims[2]; bz += 4)
        for (int by = 0; by < dims[1]; by += 4)
            for (int bx = 0; bx < dims[0]; bx += 4) {
                double kind = svo_test_rnd();
                uint32_t u = 1 + (uint32_t)(svo_test_rnd() * 255.0);
                for (int z = bz; z < bz + 4 && z < dims[2]; z++)
                    for (int y = by; y < by + 4 && y < dims[1]; y++)
                        for (int x = bx; x < bx + 4 && x < dims[0]; x++) {
                            uint32_t v = kind < 0.35 ? 0 : kind < 0.6 ? u
                                                     : (svo_test_rnd() < 0.3 ? 0 : 1 + (uint32_t)(svo_test_rnd() * 1000.0));
                            q[((size_t)z * dims[1] + y) * dims[0] + x] = v;
                        }
            }
    return q;
}

/* ---- The exact tau, in double: the ray cut at every voxel face inside the box. */

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* tau* of o + t d, t >= 0, through the grid (densities, x fastest); *faces: K. */
static double exact_tau(const float *grid, const int32_t dims[3], const double o[3],
                        const double d[3], double sigma, int *faces)
{
    double t0 = 0.0, t1 = 1e300;
    *faces = 0;
    for (int a = 0; a < 3; a++) {
        if (d[a] == 0.0) {
            if (o[a] < 0.0 || o[a] >= dims[a])
                t1 = -1.0;
            continue;
        }
        double ta = (0.0 - o[a]) / d[a], tb = (dims[a] - o[a]) / d[a];
        t0 = fmax(t0, fmin(ta, tb));
        t1 = fmin(t1, fmax(ta, tb));
    }
    if (!(t0 < t1))
        return 0.0;
    size_t cap = 2 + (size_t)dims[0] + dims[1] + dims[2] + 3, n = 0;
    double *t = malloc(cap * sizeof *t);
    t[n++] = t0;
    t[n++] = t1;
    for (int a = 0; a < 3; a++)
        for (int i = 0; d[a] != 0.0 && i <= dims[a]; i++) {
            double ti = (i - o[a]) / d[a];
            if (ti > t0 && ti < t1)
                t[n++] = ti;
        }
    qsort(t, n, sizeof *t, cmp_double);
    *faces = (int)n - 2;
    double tau = 0.0;
    for (size_t k = 0; k + 1 < n; k++) {
        double tm = 0.5 * (t[k] + t[k + 1]);
        int v[3];
        for (int a = 0; a < 3; a++) {
            v[a] = (int)floor(o[a] + tm * d[a]);
            v[a] = v[a] < 0 ? 0 : (v[a] >= dims[a] ? dims[a] - 1 : v[a]);
        }
        tau += grid[((size_t)v[2] * dims[1] + v[1]) * dims[0] + v[0]] * (t[k + 1] - t[k]);
    }
    free(t);
    return sigma * tau;
}

/* ---- The rays. */

/* From outside the box towards a point in it, or from inside in any direction. */
static void make_ray(const int32_t dims[3], int inside, svo_vec3 *o, svo_vec3 *d)
{
    double c[3], p[3], q[3], u[3], len = 0.0, r = 0.0;
    for (int a = 0; a < 3; a++) {
        c[a] = 0.5 * dims[a];
        r += c[a] * c[a];
        p[a] = svo_test_rnd() * dims[a];
        u[a] = 2.0 * svo_test_rnd() - 1.0;
        len += u[a] * u[a];
    }
    r = 1.5 * sqrt(r) + 1.0;
    for (int a = 0; a < 3; a++)
        q[a] = inside ? p[a] : c[a] + r * u[a] / sqrt(len);
    double dir[3], dl = 0.0;
    for (int a = 0; a < 3; a++) {
        dir[a] = inside ? u[a] : p[a] - q[a];
        dl += dir[a] * dir[a];
    }
    dl = sqrt(dl);
    *o = svo_v3((float)q[0], (float)q[1], (float)q[2]);
    *d = svo_v3((float)(dir[0] / dl), (float)(dir[1] / dl), (float)(dir[2] / dl));
}

typedef struct worst {
    double use;   /* largest |tau - tau*| / bound */
    int bad;
} worst;

static void check(const char *what, int ray, float tau, double ref, double bound, worst *w)
{
    double err = fabs((double)tau - ref);
    int ok = isfinite(tau) && tau >= 0.0f && err <= bound;
    w->use = fmax(w->use, err / bound);
    if (!ok && w->bad++ < 5)
        fprintf(stderr, "%s ray %d: tau %.9g, exact %.9g, bound %.3g\n", what, ray, (double)tau,
                ref, bound);
}

/* Ray k (make_ray) of p's box: its exact tau through grid, the faces it crosses and the
 * bound on an octree's error (docs/accuracy.md), rho the largest density. */
static double ray_case(const svo_packed *p, const float *grid, int k, double sigma, double rho,
                       svo_vec3 *o, svo_vec3 *d, double *bound, int *faces)
{
    make_ray(p->dims, k % 3 == 0, o, d);
    double od[3] = {o->x, o->y, o->z}, dd[3] = {d->x, d->y, d->z};
    double ref = exact_tau(grid, p->dims, od, dd, sigma, faces);
    *bound = 1e-5 * ref + 8.0 * 0x1p-24 * sigma * rho * (double)(1u << p->depth) * (*faces + 1);
    return ref;
}

/* The C context of p's tree in its own lattice (svo_cpu_lattice_scene). */
static svo_cpu_ctx lattice_ctx(const svo_packed *p, double sigma)
{
    svo_cpu_ctx ctx = {0};
    ctx.nodes = p->nodes;
    svo_cpu_lattice_scene(&ctx.scene, p->dims, (int)p->depth, p->int_count, sigma, p->value_scale);
    return ctx;
}

/* Rays through p's tree (octree: every traversal, with and without the occupancy block)
 * and its decoded grid (texture, nearest, a quarter-voxel step). */
static void run_rays(const char *name, const svo_packed *p, int nrays)
{
    size_t n = (size_t)p->dims[0] * p->dims[1] * p->dims[2];
    float *grid = malloc(n * sizeof *grid);
    svo_error err = {0};
    CHECKF(svo_packed_decode(p, grid, n, &err) == SVO_OK, "%s: decode: %s", name, err.message);
    float rho = 0.0f;
    for (size_t i = 0; i < n; i++)
        rho = grid[i] > rho ? grid[i] : rho;
    uint8_t *masks = malloc(svo_node_mask_bytes(p->int_count) + 1);
    svo_node_mask_fill(p->nodes, p->int_count, masks);
    double sigma = 0.5, step = 0.25;
    worst oct[SVO_TRAVERSAL_COUNT] = {{0}}, tex = {0};
    int same = 1;
    for (int k = 0; k < nrays; k++) {
        svo_vec3 o, d;
        int faces;
        double bound, ref = ray_case(p, grid, k, sigma, rho, &o, &d, &bound, &faces);
        svo_cpu_ctx ctx = lattice_ctx(p, sigma);
        for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++) {
            ctx.scene.mode.y = t;
            ctx.masks = NULL;
            svo_march m = svo_integrate_segment(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG);
            check(name, k, m.tau, ref, bound, &oct[t]);
            ctx.masks = masks;
            svo_march mm = svo_integrate_segment(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG);
            same &= mm.tau == m.tau && mm.nodes == m.nodes;
        }
        ctx.scene.mode.x = SVO_MODE_TEXTURE;
        ctx.scene.params.y = (float)step;
        ctx.texels = grid;
        memcpy(ctx.tex_dims, p->dims, sizeof ctx.tex_dims);
        svo_march m = svo_integrate_segment(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG);
        check(name, k, m.tau, ref, bound + sigma * rho * step * faces, &tex);
    }
    for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++) {
        printf("%s: octree traversal %d, %d rays: worst %.3f of the bound\n", name, t, nrays,
               oct[t].use);
        CHECKF(oct[t].bad == 0, "%s traversal %d: %d rays outside the bound", name, t, oct[t].bad);
    }
    printf("%s: texture, %d rays: worst %.3f of the bound\n", name, nrays, tex.use);
    CHECKF(tex.bad == 0, "%s texture: %d rays outside the bound", name, tex.bad);
    CHECKF(same, "%s: the occupancy block changes a result", name);
    free(masks);
    free(grid);
}

/* ---- Level of detail (--lod): the node means and the traversal that integrates them. */

/* The mean of q (in leaf units) over the cube at (x0, y0, z0) of edge size, 0 outside dims. */
static double cube_mean(const float *grid, const int32_t dims[3], double scale, int x0, int y0,
                        int z0, int size)
{
    double sum = 0.0;
    for (int z = z0; z < z0 + size && z < dims[2]; z++)
        for (int y = y0; y < y0 + size && y < dims[1]; y++)
            for (int x = x0; x < x0 + size && x < dims[0]; x++)
                sum += grid[((size_t)z * dims[1] + y) * dims[0] + x];
    return sum / scale / ((double)size * size * size);
}

/* svo_node_means_fill against each parent's cube summed from the decoded grid, found by a
 * pre-order walk of its own (the fill runs over the groups backwards). */
static void check_means(const char *name, const svo_packed *p, const float *grid)
{
    size_t groups = svo_node_mean_count(p->int_count);
    CHECK(groups == p->int_count / 8);
    float *means = malloc((groups + 1) * sizeof *means);
    means[groups] = -7.0f;
    svo_node_means_fill(p->nodes, p->int_count, means);
    struct { size_t base; int x, y, z, size; } st[SVO_STACK_DEPTH + 1];
    int slot[SVO_STACK_DEPTH + 1] = {0}; /* the next child of st[k] to visit */
    int sp = 0, bad = 0, parents = 0;
    st[0].base = 0;
    st[0].x = st[0].y = st[0].z = 0;
    st[0].size = 1 << p->depth;
    double worst = 0.0, want0 = cube_mean(grid, p->dims, p->value_scale, 0, 0, 0, st[0].size);
    bad += fabs(means[0] - want0) > 1e-6 * want0; /* group 0: the root's */
    for (;;) {
        if (slot[sp] == 8) {
            slot[sp] = 0;
            if (sp-- == 0)
                break;
            continue;
        }
        int k = slot[sp]++, h = st[sp].size / 2;
        int32_t v = p->nodes[st[sp].base + (size_t)k];
        if (v <= 0)
            continue;
        int x = st[sp].x + ((k & 4) ? h : 0), y = st[sp].y + ((k & 2) ? h : 0), z = st[sp].z + ((k & 1) ? h : 0);
        double want = cube_mean(grid, p->dims, p->value_scale, x, y, z, h);
        double got = means[(size_t)v / 8];
        worst = fmax(worst, fabs(got - want) / want);
        bad += !(fabs(got - want) <= 1e-6 * want);
        parents++;
        sp++;
        st[sp].base = (size_t)v;
        st[sp].x = x;
        st[sp].y = y;
        st[sp].z = z;
        st[sp].size = h;
    }
    printf("%s: node means of %d parents: worst %.2g relative\n", name, parents, worst);
    CHECKF(bad == 0 && means[groups] == -7.0f, "%s: %d node means wrong", name, bad);
    free(means);
}

/* The grid with every voxel replaced by the mean of its aligned e^3 block (0 outside dims). */
static float *block_means(const float *grid, const int32_t dims[3], int e)
{
    size_t n = (size_t)dims[0] * dims[1] * dims[2];
    float *out = malloc(n * sizeof *out);
    for (int z = 0; z < dims[2]; z++)
        for (int y = 0; y < dims[1]; y++)
            for (int x = 0; x < dims[0]; x++)
                out[((size_t)z * dims[1] + y) * dims[0] + x] =
                    (float)cube_mean(grid, dims, 1.0, x / e * e, y / e * e, z / e * e, e);
    return out;
}

/* svo_integrate_segment_lod: with no level of detail it is the lattice traversal, to the bit;
 * with a fixed threshold lod_a (lod_b 0) between e and 2e voxels every parent of edge e is
 * one leaf of its mean, so its tau is the exact tau of the grid of e^3 block means. */
static void run_lod_rays(const char *name, const svo_packed *p, const float *grid, int nrays)
{
    size_t n = (size_t)p->dims[0] * p->dims[1] * p->dims[2];
    float rho = 0.0f;
    for (size_t i = 0; i < n; i++)
        rho = grid[i] > rho ? grid[i] : rho;
    float *means = malloc((svo_node_mean_count(p->int_count) + 1) * sizeof *means);
    svo_node_means_fill(p->nodes, p->int_count, means);
    double sigma = 0.5;
    int same = 1;
    for (int e = 2; e < (1 << p->depth); e *= 2) {
        float *coarse = block_means(grid, p->dims, e);
        worst w = {0};
        for (int k = 0; k < nrays; k++) {
            svo_vec3 o, d;
            int faces;
            double bound, ref = ray_case(p, coarse, k, sigma, rho, &o, &d, &bound, &faces);
            svo_cpu_ctx ctx = lattice_ctx(p, sigma);
            ctx.means = means;
            ctx.mean_count = svo_node_mean_count(p->int_count);
            svo_march m = svo_integrate_segment_lod(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG, 1.5f * (float)e, 0.0f);
            check(name, k, m.tau, ref, bound, &w);
            if (e == 2) {
                ctx.scene.mode.y = SVO_TRAVERSAL_LATTICE;
                svo_march a = svo_integrate_segment(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG);
                svo_march b = svo_integrate_segment_lod(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG, 0.0f, 0.0f);
                same &= a.tau == b.tau && a.nodes == b.nodes && a.samples == b.samples;
            }
        }
        printf("%s: lod at parents of edge %d, %d rays: worst %.3f of the bound\n", name, e, nrays, w.use);
        CHECKF(w.bad == 0, "%s: lod at edge %d: %d rays outside the bound", name, e, w.bad);
        free(coarse);
    }
    CHECKF(same, "%s: the lod traversal without level of detail differs from the lattice traversal", name);
    free(means);
}

/* The occupancy block's layout (svo_shared.h): a byte per group, zero padding to an int. */
static void check_masks(const svo_packed *p)
{
    size_t bytes = svo_node_mask_bytes(p->int_count), groups = p->int_count / 8;
    CHECK(bytes % 4 == 0 && bytes >= groups && bytes < groups + 4);
    CHECK(svo_node_buffer_bytes(p->int_count) == 4 * p->int_count + bytes);
    uint8_t *m = malloc(bytes + 1);
    memset(m, 0xa5, bytes + 1);
    svo_node_mask_fill(p->nodes, p->int_count, m);
    int bad = 0;
    for (size_t g = 0; g < bytes; g++)
        for (int k = 0; k < 8; k++) {
            int want = g < groups && p->nodes[8 * g + k] != 0;
            bad += ((m[g] >> k) & 1) != want;
        }
    CHECKF(bad == 0 && m[bytes] == 0xa5, "occupancy block: %d wrong bits", bad);
    free(m);
}

int main(int argc, char **argv)
{
    if (argc > 1) {
        svo_packed p = {0};
        svo_error err = {0};
        CHECKF(svo_packed_read(argv[1], NULL, &p, NULL, &err) == SVO_OK, "%s", err.message);
        if (p.nodes) {
            check_masks(&p);
            run_rays(argv[1], &p, 300);
        }
        svo_packed_free(&p);
        return svo_test_finish("test_traverse_header");
    }
    static const struct { int32_t dims[3]; uint32_t depth; } cases[] = {
        {{29, 32, 21}, 5}, {{64, 7, 40}, 6}, {{2, 2, 1}, 1}, {{13, 1, 9}, 4}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        uint32_t *q = make_grid(cases[c].dims);
        svo_packed p;
        char name[64];
        snprintf(name, sizeof name, "%dx%dx%d depth %u", cases[c].dims[0], cases[c].dims[1],
                 cases[c].dims[2], cases[c].depth);
        if (pack_grid(q, cases[c].dims, cases[c].depth, &p)) {
            check_masks(&p);
            run_rays(name, &p, 600);
            size_t n = (size_t)cases[c].dims[0] * cases[c].dims[1] * cases[c].dims[2];
            float *grid = malloc(n * sizeof *grid);
            svo_error err = {0};
            CHECKF(svo_packed_decode(&p, grid, n, &err) == SVO_OK, "%s: decode: %s", name, err.message);
            check_means(name, &p, grid);
            run_lod_rays(name, &p, grid, 300);
            free(grid);
        }
        free(p.nodes);
        free(q);
    }
    return svo_test_finish("test_traverse_header");
}
