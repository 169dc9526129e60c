/* Octree builder tests. References, independent of the builder:
 *  - the reference pack (tests/oracles/svo_reference.h: the thesis's naive build, every
 *    voxel inserted from the root, equal leaf siblings merged, flattened depth first),
 *    which must make the same array, byte for byte;
 *  - a point-query decoder for the packed array;
 *  - brute-force means for --max-depth. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "formats_fixture.h" /* fx_volume_from_dense */
#include "svo_build.h"
#include "svo_packed.h"
#include "svo_reference.h"
#include "testutil.h"

/* ---- the volume fixtures ---- */

typedef struct dense {
    int32_t dims[3];
    float *v; /* x fastest */
} dense;

static float *at(dense *d, int x, int y, int z)
{
    return &d->v[(size_t)x + (size_t)d->dims[0] * ((size_t)y + (size_t)d->dims[1] * (size_t)z)];
}

static dense dense_new(int x, int y, int z)
{
    dense d = {{x, y, z}, calloc((size_t)x * (size_t)y * (size_t)z, sizeof(float))};
    return d;
}

static svo_volume to_volume(const dense *d)
{
    svo_volume v;
    fx_volume_from_dense(&v, d->dims, d->v);
    return v;
}

/* ---- independent reference: point query on the packed array ---- */

static int32_t query(const svo_packed *p, int x, int y, int z, int *level_out)
{
    size_t base = 0;
    int half = 1 << (p->depth - 1);
    int ox = 0, oy = 0, oz = 0;
    for (int level = 1; level <= (int)p->depth; level++) {
        int cx = x >= ox + half, cy = y >= oy + half, cz = z >= oz + half;
        int32_t v = p->nodes[base + (size_t)(cx << 2 | cy << 1 | cz)];
        if (v <= 0) {
            if (level_out)
                *level_out = level;
            return v;
        }
        ox += cx * half;
        oy += cy * half;
        oz += cz * half;
        base = (size_t)v;
        half /= 2;
    }
    return 1; /* a parent below the last level: never valid */
}

static double decoded(const svo_packed *p, int x, int y, int z)
{
    int32_t v = query(p, x, y, z, NULL);
    return v < 0 ? (double)-(int64_t)v * p->value_scale : 0.0;
}

/* The structure, checked independently of svo_packed_validate: pre-order numbering. */
static size_t expect_group;
static int check_preorder(const svo_packed *p, size_t base, int level)
{
    int ok = 1;
    for (int s = 0; s < 8 && ok; s++) {
        int32_t v = p->nodes[base + (size_t)s];
        if (v > 0) {
            ok &= (size_t)v == 8 * expect_group && (size_t)v > base + (size_t)s && v % 8 == 0 &&
                  level < (int)p->depth && (size_t)v + 8 <= p->int_count;
            expect_group++;
            if (ok)
                ok &= check_preorder(p, (size_t)v, level + 1);
        }
    }
    return ok;
}

/* ---- the checks ---- */

static int same_tree(const svo_packed *a, const svo_packed *b)
{
    return a->int_count == b->int_count && a->depth == b->depth && a->value_scale == b->value_scale &&
           a->parent_count == b->parent_count && a->leaf_count == b->leaf_count &&
           a->empty_count == b->empty_count && memcmp(a->nodes, b->nodes, a->int_count * 4) == 0;
}

/* The reference pack of vol (threshold opt's) against p, svo_build's tree of it. */
static void check_reference(const char *name, const svo_volume *vol, const svo_build_options *opt,
                            const svo_packed *p)
{
    svo_reference_options ro = {0};
    ro.threshold = opt ? opt->threshold : 0.0f;
    svo_packed ref;
    svo_error err = {0};
    svo_reference_stats rs;
    CHECKF(svo_reference_build(vol, &ro, &ref, &rs, &err) == SVO_OK, "%s: reference: %s", name, err.message);
    CHECKF(svo_packed_validate(&ref, &err) == SVO_OK, "%s: reference: validate: %s", name, err.message);
    CHECKF(same_tree(&ref, p), "%s: the reference pack makes another array (%zu ints, %zu from svo_build)",
           name, ref.int_count, p->int_count);
    svo_packed_free(&ref);
}


static double expected_scale(const dense *d)
{
    float m = 0.0f;
    size_t n = (size_t)d->dims[0] * (size_t)d->dims[1] * (size_t)d->dims[2];
    for (size_t i = 0; i < n; i++)
        if (d->v[i] > m)
            m = d->v[i];
    if (m == 0.0f)
        return 1.0;
    /* The smallest power of two s with m / s <= 2^30 ... strictly below 2^30 for the writer's
     * rule 2^(ceil(log2(m)) - 30) when m is not itself a power of two. */
    double s = 1.0;
    while (m / s > 1073741824.0)
        s *= 2.0;
    while (m / (s / 2.0) <= 1073741824.0)
        s /= 2.0;
    return s;
}

static void check_lossless(const char *name, dense *d)
{
    svo_volume vol = to_volume(d);
    svo_packed p;
    svo_error err = {0};
    svo_build_stats st;
    svo_status s = svo_build(&vol, NULL, &p, &st, &err);
    CHECKF(s == SVO_OK, "%s: build: %s", name, err.message);
    if (s != SVO_OK) {
        svo_volume_free(&vol);
        return;
    }
    CHECKF(svo_packed_validate(&p, &err) == SVO_OK, "%s: validate: %s", name, err.message);
    expect_group = 1;
    CHECKF(check_preorder(&p, 0, 1) && 8 * expect_group == p.int_count, "%s: pre-order layout", name);
    int maxdim = d->dims[0] > d->dims[1] ? d->dims[0] : d->dims[1];
    maxdim = maxdim > d->dims[2] ? maxdim : d->dims[2];
    int depth = 1;
    while ((1 << depth) < maxdim)
        depth++;
    CHECKF((int)p.depth == depth, "%s: depth %u, expected %d", name, p.depth, depth);
    /* The scale the format promises: a power of two within a factor 2 of max / 2^30. */
    double scale = expected_scale(d);
    int e;
    CHECKF(frexp(p.value_scale, &e) == 0.5, "%s: scale %g is not a power of two", name, p.value_scale);
    CHECKF(p.value_scale <= scale * 2.0 && p.value_scale >= scale / 2.0, "%s: scale %g vs %g", name,
           p.value_scale, scale);

    /* Every voxel comes back exactly as the quantizer defines it, outside voxels are empty. */
    long bad = 0;
    uint64_t active = 0;
    for (int z = 0; z < (1 << depth); z++)
        for (int y = 0; y < (1 << depth); y++)
            for (int x = 0; x < (1 << depth); x++) {
                int inside = x < d->dims[0] && y < d->dims[1] && z < d->dims[2];
                float want = inside ? *at(d, x, y, z) : 0.0f;
                int32_t got = query(&p, x, y, z, NULL);
                if (want > 0.0f) {
                    long long q = llround((double)want / p.value_scale);
                    q = q < 1 ? 1 : q;
                    bad += got != -q;
                    active++;
                } else {
                    bad += got != 0;
                }
            }
    CHECKF(bad == 0, "%s: %ld voxels decode wrong", name, bad);
    CHECKF(st.voxels_active == active, "%s: active %llu vs %llu", name,
           (unsigned long long)st.voxels_active, (unsigned long long)active);
    CHECKF(st.parents + st.leaves + st.empties == p.int_count, "%s: stats counts", name);

    /* The reference pack (the thesis's naive build): the same array, slot for slot. */
    check_reference(name, &vol, NULL, &p);
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

static void fixtures_lossless(void)
{
    dense d;

    d = dense_new(16, 16, 16);
    check_lossless("empty", &d);
    free(d.v);

    d = dense_new(16, 16, 16);
    for (size_t i = 0; i < 16 * 16 * 16; i++)
        d.v[i] = 3.5f;
    check_lossless("full", &d);
    free(d.v);

    d = dense_new(32, 32, 32);
    *at(&d, 13, 7, 29) = 1.25f;
    check_lossless("one voxel", &d);
    free(d.v);

    d = dense_new(32, 32, 32);
    for (int c = 0; c < 8; c++)
        *at(&d, (c & 4) ? 31 : 0, (c & 2) ? 31 : 0, (c & 1) ? 31 : 0) = (float)(c + 1);
    check_lossless("corners", &d);
    free(d.v);

    d = dense_new(16, 16, 16);
    for (int z = 0; z < 16; z++)
        for (int y = 0; y < 16; y++)
            for (int x = 0; x < 16; x++)
                *at(&d, x, y, z) = ((x + y + z) & 1) ? 2.0f : 0.0f;
    check_lossless("checkerboard", &d);
    free(d.v);

    d = dense_new(40, 40, 40);
    for (size_t i = 0; i < 40 * 40 * 40; i++)
        d.v[i] = svo_test_rnd() < 0.03 ? (float)(svo_test_rnd() * 100.0 + 1e-3) : 0.0f;
    check_lossless("random sparse", &d);
    free(d.v);

    d = dense_new(37, 20, 9);
    for (size_t i = 0; i < 37 * 20 * 9; i++)
        d.v[i] = svo_test_rnd() < 0.5 ? (float)(svo_test_rnd() * 5.0) : 0.0f;
    check_lossless("non-power-of-two", &d);
    free(d.v);

    d = dense_new(1, 1, 1);
    d.v[0] = 7.0f;
    check_lossless("1x1x1", &d);
    free(d.v);

    d = dense_new(3, 2, 1);
    d.v[1] = 1e-30f;
    d.v[4] = 1e30f;
    check_lossless("tiny and huge", &d);
    free(d.v);

    /* Blocks of equal values that must collapse to coarse leaves. */
    d = dense_new(64, 64, 64);
    for (int z = 0; z < 64; z++)
        for (int y = 0; y < 64; y++)
            for (int x = 0; x < 64; x++)
                *at(&d, x, y, z) = (x < 32 && z >= 16) ? 4.0f : ((x / 8 + y / 8) % 3 == 0 ? 1.0f : 0.0f);
    check_lossless("blocks", &d);
    free(d.v);
}

/* Tolerance: no voxel moves by more than E, empty stays empty, and the tree shrinks. */
static void check_tolerance(void)
{
    dense d = dense_new(64, 48, 40);
    for (int z = 0; z < 40; z++)
        for (int y = 0; y < 48; y++)
            for (int x = 0; x < 64; x++) {
                double r = sqrt((x - 32.0) * (x - 32.0) + (y - 24.0) * (y - 24.0) + (z - 20.0) * (z - 20.0));
                /* r < 22 holds whole 16^3 blocks, which only tolerance 2 may merge. */
                *at(&d, x, y, z) = r < 22.0 ? (float)(10.0 + 0.05 * x + 0.01 * svo_test_rnd()) : 0.0f;
            }
    svo_volume vol = to_volume(&d);
    size_t previous = SIZE_MAX;
    float tols[] = {0.0f, 0.02f, 0.1f, 0.5f, 2.0f};
    for (int t = 0; t < 5; t++) {
        svo_build_options opt = {0};
        opt.tolerance = tols[t];
        svo_packed p;
        svo_error err;
        CHECK(svo_build(&vol, &opt, &p, NULL, &err) == SVO_OK);
        CHECK(svo_packed_validate(&p, &err) == SVO_OK);
        double worst = 0.0;
        long flips = 0;
        for (int z = 0; z < 40; z++)
            for (int y = 0; y < 48; y++)
                for (int x = 0; x < 64; x++) {
                    double want = *at(&d, x, y, z), got = decoded(&p, x, y, z);
                    flips += (want > 0.0) != (got > 0.0);
                    if (fabs(got - want) > worst)
                        worst = fabs(got - want);
                }
        CHECKF(worst <= tols[t] + p.value_scale, "tolerance %g: a voxel moved by %g", tols[t], worst);
        CHECKF(flips == 0, "tolerance %g: %ld voxels changed emptiness", tols[t], flips);
        CHECKF(p.int_count <= previous, "tolerance %g: %zu ints, more than %zu", tols[t], p.int_count, previous);
        if (t == 4)
            CHECKF(p.int_count < previous, "tolerance 2 did not merge anything (%zu ints)", p.int_count);
        previous = p.int_count;
        svo_packed_free(&p);
    }
    svo_volume_free(&vol);
    free(d.v);
}

/* Max depth: every leaf at level D holds the mean of its cell (empty = 0). */
static void check_max_depth(void)
{
    dense d = dense_new(32, 32, 32);
    for (size_t i = 0; i < 32 * 32 * 32; i++)
        d.v[i] = svo_test_rnd() < 0.3 ? (float)(svo_test_rnd() * 8.0) : 0.0f;
    svo_volume vol = to_volume(&d);
    for (int D = 1; D <= 5; D++) {
        svo_build_options opt = {0};
        opt.max_depth = D;
        svo_packed p;
        svo_error err;
        CHECKF(svo_build(&vol, &opt, &p, NULL, &err) == SVO_OK, "max depth %d: %s", D, err.message);
        CHECK(svo_packed_validate(&p, &err) == SVO_OK);
        int cell = 32 >> D;
        double worst = 0.0;
        int deepest = 0;
        for (int cz = 0; cz < 32; cz += cell)
            for (int cy = 0; cy < 32; cy += cell)
                for (int cx = 0; cx < 32; cx += cell) {
                    double sum = 0.0;
                    for (int z = cz; z < cz + cell; z++)
                        for (int y = cy; y < cy + cell; y++)
                            for (int x = cx; x < cx + cell; x++)
                                sum += *at(&d, x, y, z);
                    double mean = sum / ((double)cell * cell * cell);
                    int level = 99;
                    query(&p, cx, cy, cz, &level);
                    if (level > deepest)
                        deepest = level;
                    for (int z = cz; z < cz + cell; z++)
                        for (int y = cy; y < cy + cell; y++)
                            for (int x = cx; x < cx + cell; x++) {
                                double e = fabs(decoded(&p, x, y, z) - mean);
                                if (e > worst)
                                    worst = e;
                            }
                }
        CHECKF(worst <= 1e-6 * 8.0, "max depth %d: mean off by %g", D, worst);
        CHECKF(deepest <= D, "max depth %d: a leaf at level %d", D, deepest);
        svo_packed_free(&p);
    }
    svo_build_options bad = {0};
    bad.max_depth = 6;
    svo_packed p;
    svo_error err;
    CHECK(svo_build(&vol, &bad, &p, NULL, &err) == SVO_ERR_ARG);
    svo_volume_free(&vol);
    free(d.v);
}

/* A sparse 4096^3 grid: the build visits bricks, not the box. */
static void check_sparse_deep(void)
{
    int32_t dims[3] = {4096, 4096, 4096};
    svo_volume vol;
    svo_error err;
    CHECK(svo_volume_init(&vol, dims, &err) == SVO_OK);
    float vals[512];
    int32_t coords[][3] = {{0, 0, 0}, {511, 0, 0}, {17, 300, 2}, {3, 3, 511}, {511, 511, 511}};
    for (int i = 0; i < 5; i++) {
        for (int k = 0; k < 512; k++)
            vals[k] = (float)((k * 7 + i) % 5);
        CHECKF(svo_volume_add_brick(&vol, coords[i], vals, &err) == SVO_OK, "%s", err.message);
    }
    svo_packed p;
    CHECK(svo_build(&vol, NULL, &p, NULL, &err) == SVO_OK);
    CHECK(p.depth == 12);
    CHECK(svo_packed_validate(&p, &err) == SVO_OK);
    long bad = 0;
    for (int i = 0; i < 5; i++)
        for (int k = 0; k < 512; k++) {
            int x = coords[i][0] * 8 + k % 8, y = coords[i][1] * 8 + (k / 8) % 8, z = coords[i][2] * 8 + k / 64;
            double want = (double)((k * 7 + i) % 5);
            bad += fabs(decoded(&p, x, y, z) - want) > 1e-6;
        }
    CHECKF(bad == 0, "sparse 4096^3: %ld voxels wrong", bad);
    CHECKF(p.int_count < 5 * 600 + 12 * 8 * 5, "sparse 4096^3: %zu ints for 5 bricks", p.int_count);
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

/* The build's other paths against the single-threaded build of the same volume (itself
 * checked against the reference pack by check_lossless): any thread count, bricks from a
 * .svol's records, and the streamed write, which must give svo_packed_write's bytes. */
static void check_paths(void)
{
    dense d = dense_new(96, 80, 72); /* 1080 bricks: the threaded path */
    for (int z = 0; z < 72; z++)
        for (int y = 0; y < 80; y++)
            for (int x = 0; x < 96; x++) {
                float v = 0.0f;
                if (x >= 64 && y < 32)
                    v = 2.5f; /* merges to coarse leaves */
                else if ((x / 8 + y / 8 + z / 8) % 4 == 0)
                    v = 0.0f; /* empty bricks */
                else if (svo_test_rnd() < 0.2)
                    v = (float)(svo_test_rnd() * 40.0 + 0.01);
                *at(&d, x, y, z) = v;
            }
    check_lossless("threaded 96x80x72", &d);
    svo_volume vol = to_volume(&d);
    const char *svol = svo_test_path("paths.svol");
    svo_error err = {0};
    CHECKF(svo_volume_write(svol, &vol, NULL, &err) == SVO_OK, "write: %s", err.message);
    svo_volume_records recs;
    CHECKF(svo_volume_read_records(svol, NULL, &recs, NULL, &err) == SVO_OK, "records: %s", err.message);
    svo_build_options opts[6];
    memset(opts, 0, sizeof opts);
    opts[1].tolerance = 0.5f;
    opts[2].max_depth = 5;
    opts[3].threshold = 20.0f;
    opts[4].max_depth = 1; /* above the threads' level */
    opts[5].max_depth = 2; /* at it */
    for (int o = 0; o < 6; o++) {
        svo_build_options one = opts[o];
        one.threads = 1;
        svo_packed ref;
        CHECKF(svo_build(&vol, &one, &ref, NULL, &err) == SVO_OK, "options %d: %s", o, err.message);
        if (opts[o].tolerance == 0.0f && opts[o].max_depth == 0)
            check_reference(o ? "threshold 20" : "lossless", &vol, &opts[o], &ref);
        const int counts[] = {2, 3, 5, 8};
        for (int t = 0; t < 4; t++) {
            svo_build_options many = opts[o];
            many.threads = counts[t];
            svo_packed p;
            CHECKF(svo_build(&vol, &many, &p, NULL, &err) == SVO_OK, "%s", err.message);
            CHECKF(same_tree(&ref, &p), "options %d: %d threads build another tree", o, counts[t]);
            svo_packed_free(&p);
            CHECKF(svo_build_records(&recs, &many, &p, NULL, &err) == SVO_OK, "%s", err.message);
            CHECKF(same_tree(&ref, &p), "options %d: %d threads from records build another tree", o,
                   counts[t]);
            svo_packed_free(&p);
        }
        /* The streamed write: the same file as writing the array. */
        const char *a = svo_test_path("paths-array.svo"), *b = svo_test_path("paths-stream.svo");
        const char *c = svo_test_path("paths-stream-records.svo");
        CHECKF(svo_packed_write(a, &ref, NULL, &err) == SVO_OK, "%s", err.message);
        svo_packed hdr;
        svo_build_stats st;
        CHECKF(svo_build_write(&vol, NULL, &opts[o], b, NULL, &hdr, &st, &err) == SVO_OK, "%s", err.message);
        CHECK(hdr.nodes == NULL && hdr.int_count == ref.int_count && hdr.leaf_count == ref.leaf_count);
        CHECK(st.parents == ref.parent_count && st.leaves == ref.leaf_count && st.empties == ref.empty_count);
        CHECKF(svo_build_write(NULL, &recs, &opts[o], c, NULL, &hdr, NULL, &err) == SVO_OK, "%s", err.message);
        size_t na = 0, nb = 0, nc = 0;
        unsigned char *fa = svo_test_read_file(a, &na), *fb = svo_test_read_file(b, &nb), *fc = svo_test_read_file(c, &nc);
        CHECKF(fa && fb && na == nb && memcmp(fa, fb, na) == 0, "options %d: streamed .svo differs", o);
        CHECKF(fa && fc && na == nc && memcmp(fa, fc, na) == 0, "options %d: streamed .svo from records differs", o);
        free(fa);
        free(fb);
        free(fc);
        svo_packed back;
        CHECKF(svo_packed_read(b, NULL, &back, NULL, &err) == SVO_OK, "read back: %s", err.message);
        CHECK(same_tree(&ref, &back));
        svo_packed_free(&back);
        svo_packed_free(&ref);
    }
    svo_volume_records_free(&recs);
    svo_volume_free(&vol);
    free(d.v);
}

int main(void)
{
    svo_test_rnd_seed(88172645463325252ULL); /* the seed the random volumes were drawn with */
    fixtures_lossless();
    check_paths();
    check_tolerance();
    check_max_depth();
    check_sparse_deep();
    return svo_test_finish("test_pack");
}
