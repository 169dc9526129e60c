/* test_packed_file.c - .svo round trips, the reader's corruption handling, the structural
 * validator on hand-made arrays, and the decoders against an independent point query.
 *
 * Trees come from svo_build (fixtures) or are written out by hand; expected bytes come from
 * formats_fixture.h's encoder and zlib directly. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "formats_fixture.h"
#include "svo_build.h"
#include "svo_packed.h"
#include "svo_volume.h"
#include "testutil.h"

static uint32_t rng_state = 4242u;
static uint32_t rng(void)
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return rng_state >> 8;
}

static double seconds_since(const struct timespec *t0)
{
    struct timespec t1;
    clock_gettime(CLOCK_MONOTONIC, &t1);
    return (double)(t1.tv_sec - t0->tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0->tv_nsec);
}

/* ---- fixtures ------------------------------------------------------------------------ */

enum { FIX_EMPTY, FIX_ONE_VOXEL, FIX_NPOT, FIX_SPARSE, FIX_UNIT, FIX_LONG, FIX_UNIFORM, FIX_COUNT };
static const char *fixture_name[FIX_COUNT] = {"empty", "one-voxel", "37x20x9", "sparse",
                                              "1x1x1", "200x8x8", "uniform 24^3"};

/* Dense values, x fastest. Every value is a small dyadic number, so the lossless build
 * quantizes it exactly and decoded values must equal the input bit for bit. */
static float *fixture_dense(int which, int32_t dims[3])
{
    static const int32_t dims_of[FIX_COUNT][3] = {{16, 16, 16}, {10, 10, 10}, {37, 20, 9},
                                                  {64, 48, 40}, {1, 1, 1}, {200, 8, 8}, {24, 24, 24}};
    memcpy(dims, dims_of[which], 3 * sizeof *dims);
    size_t n = (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2];
    float *d = calloc(n, sizeof *d);
    rng_state = 99u + (uint32_t)which;
    for (size_t i = 0; i < n; i++) {
        switch (which) {
        case FIX_NPOT: d[i] = (rng() % 3 == 0) ? 0.0f : (float)(1 + rng() % 1000) / 64.0f; break;
        case FIX_SPARSE: d[i] = (rng() % 97 == 0) ? (float)(1 + rng() % 4096) / 256.0f : 0.0f; break;
        case FIX_LONG: d[i] = (float)((i * 7) % 13) * 0.25f; break;
        case FIX_UNIFORM: d[i] = 0.5f; break;
        default: break;
        }
    }
    if (which == FIX_ONE_VOXEL)
        d[3 + 10 * (4 + 10 * 5)] = 0.75f;
    if (which == FIX_UNIT)
        d[0] = 2.5f;
    return d;
}

static void volume_from_dense(svo_volume *v, const int32_t dims[3], const float *dense)
{
    svo_error err = {0};
    CHECK(svo_volume_init(v, dims, &err) == SVO_OK);
    int32_t nb[3];
    for (int a = 0; a < 3; a++)
        nb[a] = (dims[a] + 7) / 8;
    float vals[512];
    for (int32_t bz = 0; bz < nb[2]; bz++)
        for (int32_t by = 0; by < nb[1]; by++)
            for (int32_t bx = 0; bx < nb[0]; bx++) {
                memset(vals, 0, sizeof vals);
                for (int z = 0; z < 8; z++)
                    for (int y = 0; y < 8; y++)
                        for (int x = 0; x < 8; x++) {
                            int32_t gx = bx * 8 + x, gy = by * 8 + y, gz = bz * 8 + z;
                            if (gx < dims[0] && gy < dims[1] && gz < dims[2])
                                vals[x + 8 * (y + 8 * z)] =
                                    dense[(size_t)gx + (size_t)dims[0] * ((size_t)gy + (size_t)dims[1] * (size_t)gz)];
                        }
                int32_t c[3] = {bx, by, bz};
                CHECKF(svo_volume_add_brick(v, c, vals, &err) == SVO_OK, "add_brick: %s", err.message);
            }
}

static void make_tree(int which, svo_volume *vol, float **dense, svo_packed *p)
{
    int32_t dims[3];
    *dense = fixture_dense(which, dims);
    volume_from_dense(vol, dims, *dense);
    vol->index_min[0] = 3;
    vol->index_min[1] = -40;
    vol->index_min[2] = 1000;
    const double m[12] = {0.25, 0.0, 0.0, -1.0, 0.0, 0.0, 0.5, 2.0, 0.0, -0.75, 0.0, 7.5};
    memcpy(vol->index_to_world, m, sizeof m);
    svo_error err = {0};
    svo_status st = svo_build(vol, NULL, p, NULL, &err);
    CHECKF(st == SVO_OK, "%s: build: %s", fixture_name[which], err.message);
}

static fx_svo_fields fields_of(const svo_packed *p)
{
    fx_svo_fields f;
    memset(&f, 0, sizeof f);
    f.major = 1;
    f.depth = p->depth;
    memcpy(f.dims, p->dims, sizeof f.dims);
    memcpy(f.index_min, p->index_min, sizeof f.index_min);
    memcpy(f.xform, p->index_to_world, sizeof f.xform);
    memcpy(f.wmin, p->world_min, sizeof f.wmin);
    memcpy(f.wmax, p->world_max, sizeof f.wmax);
    f.scale = p->value_scale;
    f.int_count = p->int_count;
    /* Counts by the test's own tally of the array. */
    for (size_t i = 0; i < p->int_count; i++) {
        if (p->nodes[i] > 0)
            f.parents++;
        else if (p->nodes[i] < 0)
            f.leaves++;
        else
            f.empties++;
    }
    return f;
}

static unsigned char *le_ints(const int32_t *nodes, size_t n)
{
    unsigned char *b = malloc(4 * n + 1);
    for (size_t i = 0; i < n; i++)
        fx_put_i32(b + 4 * i, nodes[i]);
    return b;
}

/* The file the format says this array makes (fields as given), built by the test alone. */
static unsigned char *svo_file(const fx_svo_fields *f, const int32_t *nodes, size_t n, int zlib,
                               size_t *size)
{
    unsigned char *le = le_ints(nodes, n);
    uint32_t crc = fx_crc(le, 4 * n);
    unsigned char *out;
    if (zlib) {
        size_t zn = 0;
        unsigned char *z = fx_deflate(le, 4 * n, 6, &zn);
        out = fx_svo_bytes(f, z, zn, 1, crc, size);
        free(z);
    } else {
        out = fx_svo_bytes(f, le, 4 * n, 0, crc, size);
    }
    free(le);
    return out;
}

static int packed_identical(const svo_packed *a, const svo_packed *b)
{
    return a->depth == b->depth && memcmp(a->dims, b->dims, sizeof a->dims) == 0 &&
           memcmp(a->index_min, b->index_min, sizeof a->index_min) == 0 &&
           memcmp(a->index_to_world, b->index_to_world, sizeof a->index_to_world) == 0 &&
           memcmp(a->world_min, b->world_min, sizeof a->world_min) == 0 &&
           memcmp(a->world_max, b->world_max, sizeof a->world_max) == 0 &&
           memcmp(&a->value_scale, &b->value_scale, sizeof a->value_scale) == 0 &&
           a->int_count == b->int_count && a->parent_count == b->parent_count &&
           a->leaf_count == b->leaf_count && a->empty_count == b->empty_count &&
           memcmp(a->nodes, b->nodes, a->int_count * sizeof *a->nodes) == 0;
}

static void write_bytes(const char *path, const unsigned char *b, size_t n)
{
    CHECKF(fx_write_file(path, b, n) == 0, "cannot write %s", path);
}

static void expect_read_fail(const char *path, svo_status want, const char *needle, const char *what)
{
    svo_packed out;
    memset(&out, 0xAB, sizeof out);
    svo_error err;
    memset(&err, 0, sizeof err);
    svo_status st = svo_packed_read(path, NULL, &out, NULL, &err);
    CHECKF(st == want && err.status == want, "%s: status %d, want %d: %s", what, (int)st, (int)want,
           err.message);
    CHECKF(fx_msg_ok(err.message, path, want != SVO_ERR_IO), "%s: message \"%s\"", what, err.message);
    if (needle)
        CHECKF(strstr(err.message, needle), "%s: message \"%s\" lacks \"%s\"", what, err.message, needle);
    CHECKF(fx_all_zero(&out, sizeof out), "%s: *out not zeroed", what);
    if (st == SVO_OK)
        svo_packed_free(&out);
}

/* ---- the independent decoder: descend from the root for one voxel ---------------------- */

static float point_query(const svo_packed *p, int64_t x, int64_t y, int64_t z)
{
    int64_t size = (int64_t)1 << p->depth, ox = 0, oy = 0, oz = 0;
    size_t base = 0;
    for (uint32_t level = 1; level <= p->depth; level++) {
        size /= 2;
        int hx = x >= ox + size, hy = y >= oy + size, hz = z >= oz + size;
        ox += hx * size;
        oy += hy * size;
        oz += hz * size;
        int32_t v = p->nodes[base + (size_t)(hx << 2 | hy << 1 | hz)];
        if (v == 0)
            return 0.0f;
        if (v < 0)
            return (float)((double)-(int64_t)v * p->value_scale);
        base = (size_t)v;
    }
    return NAN; /* a parent below the deepest level: invalid tree */
}

/* ---- round trips ----------------------------------------------------------------------- */

static void test_round_trips_and_decode(void)
{
    for (int fx = 0; fx < FIX_COUNT; fx++) {
        svo_volume vol = {0};
        float *dense;
        svo_packed p = {0};
        make_tree(fx, &vol, &dense, &p);
        if (!p.nodes)
            continue;
        svo_error err = {0};
        CHECKF(svo_packed_validate(&p, &err) == SVO_OK, "%s: built tree invalid: %s", fixture_name[fx], err.message);
        if (fx == FIX_EMPTY)
            CHECK(p.int_count == 8 && p.empty_count == 8);
        if (fx == FIX_UNIFORM)
            CHECK(p.leaf_count > 0 && p.leaf_count < 100); /* merged, not 24^3 leaves */

        /* Decoders: dense, sparse and the point query agree with each other and the input. */
        size_t n = (size_t)p.dims[0] * (size_t)p.dims[1] * (size_t)p.dims[2];
        float *dec = malloc(n * sizeof *dec);
        CHECKF(svo_packed_decode(&p, dec, n, &err) == SVO_OK, "decode: %s", err.message);
        svo_volume sv = {0};
        CHECKF(svo_packed_to_volume(&p, &sv, &err) == SVO_OK, "to_volume: %s", err.message);
        long before = svo_test_failures;
        for (int32_t z = 0; z < p.dims[2] && svo_test_failures - before < 5; z++)
            for (int32_t y = 0; y < p.dims[1]; y++)
                for (int32_t x = 0; x < p.dims[0]; x++) {
                    size_t i = (size_t)x + (size_t)p.dims[0] * ((size_t)y + (size_t)p.dims[1] * (size_t)z);
                    float q = point_query(&p, x, y, z), s = svo_volume_get(&sv, x, y, z);
                    CHECKF(memcmp(&q, &dec[i], 4) == 0 && memcmp(&q, &s, 4) == 0 && q == dense[i],
                           "%s: voxel %d,%d,%d: point %g, decode %g, to_volume %g, input %g",
                           fixture_name[fx], x, y, z, (double)q, (double)dec[i], (double)s, (double)dense[i]);
                }
        /* The sparse decode is the input volume itself, brick for brick. */
        CHECK(memcmp(sv.dims, vol.dims, sizeof sv.dims) == 0);
        CHECK(memcmp(sv.index_min, vol.index_min, sizeof sv.index_min) == 0);
        CHECK(memcmp(sv.index_to_world, vol.index_to_world, sizeof sv.index_to_world) == 0);
        CHECKF(sv.brick_count == vol.brick_count, "%s: %zu bricks decoded, %zu built", fixture_name[fx],
               sv.brick_count, vol.brick_count);
        if (sv.brick_count == vol.brick_count && sv.brick_count) {
            CHECK(memcmp(sv.brick_coords, vol.brick_coords, 3 * sizeof(int32_t) * sv.brick_count) == 0);
            CHECK(memcmp(sv.brick_values, vol.brick_values, 512 * sizeof(float) * sv.brick_count) == 0);
        }
        svo_volume_free(&sv);
        CHECK(svo_packed_decode(&p, dec, n + 1, &err) == SVO_ERR_ARG);
        free(dec);

        for (int zlib = 0; zlib < 2; zlib++) {
            char name[64];
            snprintf(name, sizeof name, "rt-%d-%d.svo", fx, zlib);
            const char *path = svo_test_path(name);
            svo_write_options wo = {0};
            wo.zlib_level = zlib ? 9 : -1;
            CHECKF(svo_packed_write(path, &p, &wo, &err) == SVO_OK, "write: %s", err.message);
            svo_packed back;
            memset(&back, 0xAB, sizeof back);
            svo_file_info info;
            memset(&info, 0xCD, sizeof info);
            svo_status st = svo_packed_read(path, NULL, &back, &info, &err);
            CHECKF(st == SVO_OK, "%s zlib %d: read: %s", fixture_name[fx], zlib, err.message);
            if (st != SVO_OK)
                continue;
            CHECKF(packed_identical(&p, &back), "%s zlib %d: tree differs after a round trip",
                   fixture_name[fx], zlib);
            size_t size = 0;
            unsigned char *file = fx_read_file(path, &size);
            CHECK(info.major == 1 && info.minor == 0 && info.header_size == SVOP_HEADER);
            CHECK(info.encoding == (uint32_t)zlib && info.file_size == size &&
                  info.payload_size == size - SVOP_HEADER);
            fx_svo_fields f = fields_of(&p);
            size_t esize;
            unsigned char *expect = svo_file(&f, p.nodes, p.int_count, zlib, &esize);
            if (!zlib) {
                CHECKF(esize == size && memcmp(expect, file, size) == 0,
                       "%s: raw file differs from the format's bytes", fixture_name[fx]);
            } else {
                CHECK(memcmp(expect, file, SVOP_PAYLOAD) == 0);
                CHECK(fx_get_u32(file + SVOP_DATA_CRC) == fx_get_u32(expect + SVOP_DATA_CRC));
                CHECK(fx_get_u32(file + SVOP_HEADER_CRC) == fx_crc(file, SVOP_HEADER_CRC));
                unsigned char *le = le_ints(p.nodes, p.int_count);
                uLongf got = (uLongf)(4 * p.int_count + 1);
                unsigned char *inflated = malloc(4 * p.int_count + 1);
                int zr = uncompress(inflated, &got, file + SVOP_HEADER, (uLong)(size - SVOP_HEADER));
                CHECK(zr == Z_OK && got == 4 * p.int_count && memcmp(inflated, le, got) == 0);
                free(inflated);
                free(le);
                /* The test's own zlib encoding reads back to the same tree. */
                const char *own = svo_test_path("own.svo");
                write_bytes(own, expect, esize);
                svo_packed o = {0};
                CHECKF(svo_packed_read(own, NULL, &o, NULL, &err) == SVO_OK, "own: %s", err.message);
                CHECK(packed_identical(&p, &o));
                svo_packed_free(&o);
            }
            free(expect);
            free(file);
            svo_packed_free(&back);
        }
        free(dense);
        svo_packed_free(&p);
        svo_volume_free(&vol);
    }
}

/* A tree made by hand, decoded by hand: depth 2 (4^3 root), data 3^3. */
static void test_hand_tree_decode(void)
{
    int32_t nodes[16] = {-4, 8, 0, 0, 0, 0, 0, 0, /* octant 0: a 2^3 leaf; octant 1 (z >= 2) */
                         -1, 0, -2, 0, -3, 0, -5, 0}; /* z = 2 cells; z = 3 lies outside */
    svo_packed p = {0};
    p.depth = 2;
    p.dims[0] = p.dims[1] = p.dims[2] = 3;
    p.index_to_world[0] = p.index_to_world[5] = p.index_to_world[10] = 1.0;
    svo_packed_update_world_box(&p);
    p.value_scale = 0.5;
    p.int_count = 16;
    p.parent_count = 1;
    p.leaf_count = 5;
    p.empty_count = 10;
    p.nodes = nodes;
    svo_error err = {0};
    CHECKF(svo_packed_validate(&p, &err) == SVO_OK, "%s", err.message);
    float expect[27] = {0};
    for (int z = 0; z < 2; z++)
        for (int y = 0; y < 2; y++)
            for (int x = 0; x < 2; x++)
                expect[x + 3 * (y + 3 * z)] = 2.0f;
    expect[0 + 3 * (0 + 3 * 2)] = 0.5f;
    expect[0 + 3 * (1 + 3 * 2)] = 1.0f;
    expect[1 + 3 * (0 + 3 * 2)] = 1.5f;
    expect[1 + 3 * (1 + 3 * 2)] = 2.5f;
    float got[27];
    CHECK(svo_packed_decode(&p, got, 27, &err) == SVO_OK);
    CHECK(memcmp(got, expect, sizeof got) == 0);
    svo_volume v = {0};
    CHECK(svo_packed_to_volume(&p, &v, &err) == SVO_OK);
    CHECK(v.brick_count == 1);
    for (int i = 0; i < 27; i++)
        CHECKF(svo_volume_get(&v, i % 3, (i / 3) % 3, i / 9) == expect[i] &&
               point_query(&p, i % 3, (i / 3) % 3, i / 9) == expect[i], "voxel %d", i);
    svo_volume_free(&v);
    for (int a = 0; a < 3; a++)
        CHECK(p.world_min[a] == -0.5 && p.world_max[a] == 2.5);
}

/* ---- the structural validator ---------------------------------------------------------- */

#define L (-1)
typedef struct shape_case {
    const char *what;
    uint32_t depth;
    int32_t dims[3];
    size_t n;
    int32_t nodes[32];
    size_t bad_slot;
    const char *needle;
} shape_case;

static const shape_case shapes[] = {
    {"pointer to an earlier group", 3, {8, 8, 8}, 32,
     {8, 16, L, 0, 0, 0, 0, 0, L, L, L, L, L, L, L, L, 8, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L},
     16, "backwards"},
    {"pointer to its own group", 3, {8, 8, 8}, 32,
     {8, 16, L, 0, 0, 0, 0, 0, L, L, L, L, L, L, L, L, L, 16, L, L, L, L, L, L, L, L, L, L, L, L, L, L},
     17, "backwards"},
    {"pointer not a multiple of 8", 2, {4, 4, 4}, 16, {9, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 0,
     "multiple of 8"},
    {"pointer past the end", 2, {4, 4, 4}, 16, {16, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 0, "past"},
    {"pointer far past the end", 2, {4, 4, 4}, 16,
     {INT32_MAX - 7, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 0, "past"},
    {"two parents pointing at one group", 2, {4, 4, 4}, 24,
     {8, 8, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 1, "depth-first"},
    {"pointer skipping a group", 2, {4, 4, 4}, 24,
     {16, 8, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 0, "depth-first"},
    {"group never reached", 2, {4, 4, 4}, 24,
     {8, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L, 8, L, L, L, L, L, L, L}, 16, "never reached"},
    {"parent at the deepest level", 2, {4, 4, 4}, 24,
     {8, L, L, L, L, L, L, L, 16, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 8, "depth"},
    {"parent below a depth-1 root", 1, {2, 2, 2}, 16, {8, L, L, L, L, L, L, L, L, L, L, L, L, L, L, L}, 0,
     "depth"},
    {"INT32_MIN leaf", 2, {4, 4, 4}, 8, {INT32_MIN, L, L, L, L, L, L, L}, 0, "out of range"},
    {"leaf outside the data bounds", 2, {2, 2, 2}, 8, {L, 0, 0, 0, 0, 0, 0, L}, 7, "outside"},
    {"parent outside the data bounds", 2, {2, 4, 4}, 16, {0, 0, 0, 0, 8, 0, 0, 0, L, L, L, L, L, L, L, L}, 4,
     "outside"},
};
#undef L
enum { SHAPES = sizeof shapes / sizeof shapes[0] };

static svo_packed shape_tree(const shape_case *c, int32_t *nodes)
{
    svo_packed p = {0};
    p.depth = c->depth;
    memcpy(p.dims, c->dims, sizeof p.dims);
    p.index_to_world[0] = p.index_to_world[5] = p.index_to_world[10] = 1.0;
    svo_packed_update_world_box(&p);
    p.value_scale = 1.0;
    p.int_count = c->n;
    memcpy(nodes, c->nodes, c->n * sizeof *nodes);
    p.nodes = nodes;
    for (size_t i = 0; i < c->n; i++) {
        if (nodes[i] > 0)
            p.parent_count++;
        else if (nodes[i] < 0)
            p.leaf_count++;
        else
            p.empty_count++;
    }
    return p;
}

static void test_validator(void)
{
    int32_t nodes[32];
    for (int k = 0; k < SHAPES; k++) {
        const shape_case *c = &shapes[k];
        svo_packed p = shape_tree(c, nodes);
        svo_error err = {0};
        size_t slot = 12345;
        svo_status st = svo_packed_validate_slot(&p, &slot, &err);
        char want[32];
        snprintf(want, sizeof want, "slot %zu: ", c->bad_slot);
        CHECKF(st == SVO_ERR_FORMAT && err.status == SVO_ERR_FORMAT, "%s: status %d", c->what, (int)st);
        CHECKF(slot == c->bad_slot, "%s: bad slot %zu, want %zu (%s)", c->what, slot, c->bad_slot, err.message);
        CHECKF(strncmp(err.message, want, strlen(want)) == 0 && strstr(err.message, c->needle),
               "%s: message \"%s\"", c->what, err.message);
        CHECK(svo_packed_validate(&p, &err) == SVO_ERR_FORMAT);
        /* The writer refuses it, and leaves nothing behind. */
        const char *path = svo_test_path("refused.svo");
        CHECK(svo_packed_write(path, &p, NULL, &err) == SVO_ERR_FORMAT && !fx_exists(path));
    }

    /* Header-level problems: no slot to name. */
    const shape_case *ok = &shapes[2];
    int32_t good[16] = {8, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1};
    struct { const char *what; svo_status want; const char *needle; } hc[] = {
        {"depth 0", SVO_ERR_FORMAT, "depth"},           {"depth 17", SVO_ERR_LIMIT, "depth"},
        {"dims beyond the root", SVO_ERR_FORMAT, "bounds"}, {"dims 0", SVO_ERR_FORMAT, "bounds"},
        {"scale 0", SVO_ERR_FORMAT, "scale"},           {"scale 0.3", SVO_ERR_FORMAT, "scale"},
        {"scale NaN", SVO_ERR_FORMAT, "scale"},         {"int count 12", SVO_ERR_FORMAT, "int count"},
        {"int count 0", SVO_ERR_FORMAT, "int count"},   {"no nodes", SVO_ERR_ARG, "node"},
        {"leaf/empty counts swapped", SVO_ERR_FORMAT, "counts"},
        {"parent count +1", SVO_ERR_FORMAT, "counts"},
    };
    for (size_t k = 0; k < sizeof hc / sizeof hc[0]; k++) {
        svo_packed p = shape_tree(ok, nodes);
        memcpy(nodes, good, sizeof good);
        switch (k) {
        case 0: p.depth = 0; break;
        case 1: p.depth = 17; break;
        case 2: p.dims[1] = 5; break;
        case 3: p.dims[2] = 0; break;
        case 4: p.value_scale = 0.0; break;
        case 5: p.value_scale = 0.3; break;
        case 6: p.value_scale = NAN; break;
        case 7: p.int_count = 12; break;
        case 8: p.int_count = 0; break;
        case 9: p.nodes = NULL; break;
        case 10: p.leaf_count = 0; p.empty_count = 15; break;
        case 11: p.parent_count = 2; p.leaf_count = 14; break;
        }
        svo_error err = {0};
        size_t slot = 0;
        svo_status st = svo_packed_validate_slot(&p, &slot, &err);
        CHECKF(st == hc[k].want && slot == SIZE_MAX && strstr(err.message, hc[k].needle),
               "%s: status %d slot %zu \"%s\"", hc[k].what, (int)st, slot, err.message);
    }
    svo_packed p = shape_tree(ok, nodes);
    memcpy(nodes, good, sizeof good);
    svo_error err = {0};
    CHECKF(svo_packed_validate(&p, &err) == SVO_OK, "the good tree: %s", err.message);
}

/* The same shapes as files (raw and zlib), every CRC right: the validator must catch them
 * in the reader, and the message must point at the slot's byte. */
static void test_shape_files(void)
{
    int32_t nodes[32];
    for (int k = 0; k < SHAPES; k++)
        for (int zlib = 0; zlib < 2; zlib++) {
            const shape_case *c = &shapes[k];
            svo_packed p = shape_tree(c, nodes);
            fx_svo_fields f = fields_of(&p);
            size_t size = 0;
            unsigned char *file = svo_file(&f, nodes, c->n, zlib, &size);
            const char *path = svo_test_path("shape.svo");
            write_bytes(path, file, size);
            char needle[64], what[96];
            if (zlib)
                snprintf(needle, sizeof needle, ": decoded array byte %zu: slot %zu: ", 4 * c->bad_slot, c->bad_slot);
            else
                snprintf(needle, sizeof needle, ": byte %zu: slot %zu: ", SVOP_HEADER + 4 * c->bad_slot, c->bad_slot);
            snprintf(what, sizeof what, "%s (zlib %d)", c->what, zlib);
            expect_read_fail(path, SVO_ERR_FORMAT, needle, what);
            free(file);
        }
}

/* ---- file corruption ------------------------------------------------------------------- */

static void small_tree(svo_packed *p, svo_volume *vol)
{
    float *dense;
    make_tree(FIX_ONE_VOXEL, vol, &dense, p);
    free(dense);
}

static void test_truncation(void)
{
    svo_volume vol = {0};
    svo_packed p = {0};
    small_tree(&p, &vol);
    fx_svo_fields f = fields_of(&p);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *file = svo_file(&f, p.nodes, p.int_count, zlib, &size);
        const char *path = svo_test_path("trunc.svo");
        long before = svo_test_failures;
        for (size_t k = 0; k < size && svo_test_failures - before < 5; k++) {
            write_bytes(path, file, k);
            char what[128];
            snprintf(what, sizeof what, "truncated at %zu of %zu (zlib %d)", k, size, zlib);
            expect_read_fail(path, SVO_ERR_FORMAT, NULL, what);
        }
        free(file);
    }
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

static void test_bit_flips(void)
{
    svo_volume vol = {0};
    svo_packed p = {0};
    small_tree(&p, &vol);
    fx_svo_fields f = fields_of(&p);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *file = svo_file(&f, p.nodes, p.int_count, zlib, &size);
        const char *path = svo_test_path("flip.svo");
        long before = svo_test_failures;
        for (size_t byte = 0; byte < SVOP_HEADER && svo_test_failures - before < 5; byte++)
            for (int bit = 0; bit < 8; bit++) {
                file[byte] ^= (unsigned char)(1u << bit);
                write_bytes(path, file, size);
                svo_status want = SVO_ERR_CHECKSUM;
                int either = 0;
                if (byte < 8) {
                    want = SVO_ERR_FORMAT;
                } else if (byte < 10) {
                    unsigned major = (unsigned)(file[8] | file[9] << 8);
                    want = major == 0 ? SVO_ERR_FORMAT : SVO_ERR_VERSION;
                } else if (byte >= 12 && byte < 16) {
                    uint32_t hs = fx_get_u32(file + 12);
                    want = SVO_ERR_FORMAT;
                    either = hs >= SVOP_HEADER && hs <= 4096 && hs <= size;
                }
                file[byte] ^= (unsigned char)(1u << bit);
                char what[128];
                snprintf(what, sizeof what, "header byte %zu bit %d (zlib %d)", byte, bit, zlib);
                if (either) {
                    svo_packed out;
                    svo_error err = {0};
                    svo_status st = svo_packed_read(path, NULL, &out, NULL, &err);
                    CHECKF(st == SVO_ERR_FORMAT || st == SVO_ERR_CHECKSUM, "%s: %d", what, (int)st);
                    CHECKF(fx_msg_ok(err.message, path, 1), "%s: \"%s\"", what, err.message);
                    CHECK(fx_all_zero(&out, sizeof out));
                } else {
                    expect_read_fail(path, want, want == SVO_ERR_CHECKSUM && byte >= 16 ? "byte 252:" : NULL, what);
                }
            }
        int same = 0;
        for (int s = 0; s < 300; s++) {
            size_t byte = SVOP_HEADER + (size_t)rng() % (size - SVOP_HEADER);
            int bit = (int)(rng() % 8);
            file[byte] ^= (unsigned char)(1u << bit);
            write_bytes(path, file, size);
            file[byte] ^= (unsigned char)(1u << bit);
            svo_packed out;
            svo_error err = {0};
            svo_status st = svo_packed_read(path, NULL, &out, NULL, &err);
            if (st == SVO_OK) {
                /* Only a flip that leaves the inflated data as it was may pass. */
                CHECKF(zlib && packed_identical(&p, &out), "payload byte %zu bit %d accepted", byte, bit);
                same++;
                svo_packed_free(&out);
                continue;
            }
            CHECKF(st == SVO_ERR_FORMAT || st == SVO_ERR_CHECKSUM, "payload byte %zu bit %d: %d %s", byte,
                   bit, (int)st, err.message);
            CHECKF(fx_msg_ok(err.message, path, 1), "payload flip: \"%s\"", err.message);
            CHECK(fx_all_zero(&out, sizeof out));
        }
        (void)same; /* deflate is redundant (a run of zeros copies from distance 1 or 4 alike) */
        free(file);
    }
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

static void test_header_forgeries(void)
{
    svo_volume vol = {0};
    svo_packed p = {0};
    float *dense;
    make_tree(FIX_NPOT, &vol, &dense, &p);
    free(dense);
    fx_svo_fields fields = fields_of(&p);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *good = svo_file(&fields, p.nodes, p.int_count, zlib, &size);
        unsigned char *f = malloc(size + 16);
        const char *path = svo_test_path("forge.svo");
        uint64_t ints = p.int_count;
#define RESET() memcpy(f, good, size)
#define FAIL_FIXED(want, needle, what) (fx_fix_crc(f, SVOP_HEADER), write_bytes(path, f, size), \
                                         expect_read_fail(path, want, needle, what))
        RESET();
        write_bytes(path, f, size);
        svo_packed ok = {0};
        svo_error err = {0};
        CHECKF(svo_packed_read(path, NULL, &ok, NULL, &err) == SVO_OK, "unforged: %s", err.message);
        svo_packed_free(&ok);

        RESET(); f[0] = 'Z'; write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte 0:", "wrong magic");
        RESET(); memcpy(f, FX_SVOL_MAGIC, 8); FAIL_FIXED(SVO_ERR_FORMAT, "byte 0:", ".svol magic");
        RESET(); fx_put_u16(f + SVOP_MAJOR, 2); write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_VERSION,
                         "byte 8: file version 2.0 is newer than this build (supports up to 1.0)",
                         "version 2.0, stale CRC");
        RESET(); fx_put_u16(f + SVOP_MAJOR, 2);
        FAIL_FIXED(SVO_ERR_VERSION, "file version 2.0 is newer than this build (supports up to 1.0)",
                   "version 2.0, CRC fixed");
        RESET(); fx_put_u16(f + SVOP_MAJOR, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 8:", "version 0");
        RESET(); fx_put_u16(f + SVOP_MINOR, 9); fx_fix_crc(f, SVOP_HEADER); write_bytes(path, f, size);
        {
            svo_packed m = {0};
            svo_file_info info = {0};
            CHECKF(svo_packed_read(path, NULL, &m, &info, &err) == SVO_OK, "minor 1.9: %s", err.message);
            CHECK(info.minor == 9 && packed_identical(&p, &m));
            svo_packed_free(&m);
        }
        RESET(); fx_put_u32(f + 236, 1); FAIL_FIXED(SVO_ERR_FORMAT, "byte 236:", "reserved field set");
        {
            /* A newer minor appends header fields before the CRC (FORMAT.md): a 264-byte
             * header with its CRC at 260 reads. */
            unsigned char *big = malloc(size + 8);
            memcpy(big, good, 252);
            memset(big + 252, 0x5a, 8);
            fx_put_u16(big + SVOP_MINOR, 1);
            fx_put_u32(big + SVOP_HSIZE, 264);
            fx_put_u64(big + SVOP_PAYLOAD, size - SVOP_HEADER);
            memcpy(big + 264, good + SVOP_HEADER, size - SVOP_HEADER);
            fx_fix_crc(big, 264);
            write_bytes(path, big, size + 8);
            svo_packed m = {0};
            svo_file_info info = {0};
            CHECKF(svo_packed_read(path, NULL, &m, &info, &err) == SVO_OK, "264-byte header: %s", err.message);
            CHECK(info.header_size == 264 && info.minor == 1 && packed_identical(&p, &m));
            svo_packed_free(&m);
            fx_fix_crc(big, SVOP_HEADER); /* the CRC in the old place only */
            write_bytes(path, big, size + 8);
            expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 260:", "264-byte header, CRC at 252");
            free(big);
        }
        RESET(); fx_put_u32(f + SVOP_HSIZE, 255); FAIL_FIXED(SVO_ERR_FORMAT, "byte 12:", "header size 255");
        RESET(); fx_put_u32(f + SVOP_HSIZE, 4097); FAIL_FIXED(SVO_ERR_FORMAT, "byte 12:", "header size 4097");

        RESET(); fx_put_u32(f + SVOP_DEPTH, 17); write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 252:", "depth 17, stale CRC");
        RESET(); fx_put_u32(f + SVOP_DEPTH, 17); fx_put_u32(f + SVOP_RES, 1u << 17);
        FAIL_FIXED(SVO_ERR_LIMIT, "byte 16:", "depth 17");
        RESET(); fx_put_u32(f + SVOP_DEPTH, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 16:", "depth 0");
        RESET(); fx_put_u32(f + SVOP_RES, 33); FAIL_FIXED(SVO_ERR_FORMAT, "byte 20:", "resolution");
        RESET(); fx_put_i32(f + SVOP_DIMS, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 24:", "dims 0");
        RESET(); fx_put_i32(f + SVOP_DIMS + 8, 65); FAIL_FIXED(SVO_ERR_FORMAT, "byte 32:", "dims beyond the root");
        RESET(); fx_put_f64(f + SVOP_XFORM + 16, NAN); FAIL_FIXED(SVO_ERR_FORMAT, "byte 64:", "NaN transform");
        RESET(); for (int i = 0; i < 4; i++) fx_put_f64(f + SVOP_XFORM + 8 * i, 0.0);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 48:", "singular transform");
        RESET(); fx_put_f64(f + SVOP_WMIN + 8, INFINITY); FAIL_FIXED(SVO_ERR_FORMAT, "byte 152:", "world box inf");
        RESET(); fx_put_f64(f + SVOP_WMAX, p.world_min[0]); FAIL_FIXED(SVO_ERR_FORMAT, "byte 144:", "world box empty");
        RESET(); fx_put_f64(f + SVOP_SCALE, 0.0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 192:", "scale 0");
        RESET(); fx_put_f64(f + SVOP_SCALE, -1.0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 192:", "scale -1");
        RESET(); fx_put_f64(f + SVOP_SCALE, INFINITY); FAIL_FIXED(SVO_ERR_FORMAT, "byte 192:", "scale inf");
        RESET(); fx_put_f64(f + SVOP_SCALE, 0.3); FAIL_FIXED(SVO_ERR_FORMAT, "byte 192:", "scale 0.3");
        RESET(); fx_put_u64(f + SVOP_INT_COUNT, ints + 4); FAIL_FIXED(SVO_ERR_FORMAT, "byte 200:", "int count +4");
        RESET(); fx_put_u64(f + SVOP_INT_COUNT, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 200:", "int count 0");
        RESET(); fx_put_u64(f + SVOP_INT_COUNT, 1ull << 40); FAIL_FIXED(SVO_ERR_FORMAT, "byte 200:", "int count 2^40");
        RESET(); fx_put_u64(f + SVOP_INT_COUNT, ints + 8); FAIL_FIXED(SVO_ERR_FORMAT, "byte 208:", "int count +8");
        RESET(); fx_put_u64(f + SVOP_INT_COUNT, ints + 8); fx_put_u64(f + SVOP_EMPTIES, fields.empties + 7);
        fx_put_u64(f + SVOP_PARENTS, fields.parents + 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte ", "int count +8 with counts to match");
        RESET(); fx_put_u64(f + SVOP_PARENTS, fields.parents + 1); fx_put_u64(f + SVOP_LEAVES, fields.leaves - 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 208:", "parents +1, leaves -1");
        RESET(); fx_put_u64(f + SVOP_LEAVES, fields.leaves + 1); fx_put_u64(f + SVOP_EMPTIES, fields.empties - 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 208:", "leaves +1, empties -1");
        RESET(); fx_put_u64(f + SVOP_LEAVES, UINT64_MAX); fx_put_u64(f + SVOP_EMPTIES, fields.empties + fields.leaves + 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 208:", "leaf count wrapping around");
        RESET(); fx_put_u32(f + SVOP_ENCODING, 7); FAIL_FIXED(SVO_ERR_FORMAT, "byte 232:", "encoding 7");
        RESET(); fx_put_u32(f + SVOP_ENCODING, zlib ? 0 : 1); FAIL_FIXED(SVO_ERR_FORMAT, "byte ", "encoding swapped");
        RESET(); fx_put_u64(f + SVOP_PAYLOAD, size - SVOP_HEADER - 1); FAIL_FIXED(SVO_ERR_FORMAT, "byte 240:", "payload -1");
        RESET(); fx_put_u64(f + SVOP_PAYLOAD, UINT64_MAX); FAIL_FIXED(SVO_ERR_FORMAT, "byte 240:", "payload 2^64-1");
        RESET(); fx_put_u32(f + SVOP_DATA_CRC, fx_get_u32(good + SVOP_DATA_CRC) + 1);
        FAIL_FIXED(SVO_ERR_CHECKSUM, "byte 248:", "array CRC");
        RESET(); f[SVOP_HEADER_CRC + 2] ^= 0x10; write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 252:", "header CRC");

        RESET(); memset(f + size, 0, 12); write_bytes(path, f, size + 12);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte 240:", "trailing zeros");
        fx_put_u64(f + SVOP_PAYLOAD, size + 12 - SVOP_HEADER); fx_fix_crc(f, SVOP_HEADER);
        write_bytes(path, f, size + 12);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte ", "trailing zeros inside the payload size");
#undef RESET
#undef FAIL_FIXED
        free(f);
        free(good);
    }
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

/* 100 MB of zeros behind a header declaring 8 ints. */
static unsigned char *zero_bomb(size_t mb, size_t *n)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    CHECK(deflateInit(&z, 9) == Z_OK);
    size_t cap = 1 << 20, have = 0;
    unsigned char *out = malloc(cap);
    unsigned char *zeros = calloc(1, 1 << 20);
    for (size_t chunk = 0; chunk < mb; chunk++) {
        z.next_in = zeros;
        z.avail_in = 1u << 20;
        int flush = chunk + 1 == mb ? Z_FINISH : Z_NO_FLUSH, zr;
        do {
            if (cap - have < 65536)
                out = realloc(out, cap *= 2);
            z.next_out = out + have;
            z.avail_out = (uInt)(cap - have);
            zr = deflate(&z, flush);
            have = cap - z.avail_out;
        } while (z.avail_in > 0 || (flush == Z_FINISH && zr != Z_STREAM_END));
    }
    deflateEnd(&z);
    free(zeros);
    *n = have;
    return out;
}

static void test_zlib_bombs(void)
{
    fx_svo_fields f;
    memset(&f, 0, sizeof f);
    f.major = 1;
    f.depth = 1;
    f.dims[0] = f.dims[1] = f.dims[2] = 2;
    f.xform[0] = f.xform[5] = f.xform[10] = 1.0;
    for (int a = 0; a < 3; a++) {
        f.wmin[a] = -0.5;
        f.wmax[a] = 1.5;
    }
    f.scale = 1.0;
    f.int_count = 8;
    f.empties = 8;
    size_t zn = 0, size = 0;
    unsigned char *z = zero_bomb(100, &zn);
    unsigned char zeros32[32] = {0};
    unsigned char *file = fx_svo_bytes(&f, z, zn, 1, fx_crc(zeros32, 32), &size);
    free(z);
    const char *path = svo_test_path("bomb.svo");
    write_bytes(path, file, size);
    free(file);
    /* In a child, so its peak memory can be measured on its own. */
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        long failed_before = svo_test_failures;
        struct rusage r0, r1;
        getrusage(RUSAGE_SELF, &r0);
        struct timespec t0;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        expect_read_fail(path, SVO_ERR_FORMAT, "inflates beyond", "zlib bomb");
        double secs = seconds_since(&t0);
        getrusage(RUSAGE_SELF, &r1);
        CHECKF(secs < 0.5, "zlib bomb took %.3f s", secs);
        CHECKF(r1.ru_maxrss - r0.ru_maxrss < 16 * 1024, "zlib bomb grew the peak by %ld KiB",
               r1.ru_maxrss - r0.ru_maxrss);
        fflush(NULL);
        _exit(svo_test_failures != failed_before ? 1 : 0);
    }
    int status = 0;
    CHECK(pid > 0 && waitpid(pid, &status, 0) == pid);
    CHECKF(WIFEXITED(status) && WEXITSTATUS(status) == 0, "zlib bomb child: status %d", status);

    /* Declared 2^24 ints from a stream of a few dozen bytes: rejected from the header alone. */
    unsigned char *z2 = fx_deflate(zeros32, 32, 9, &zn);
    f.depth = 16;
    f.dims[0] = f.dims[1] = f.dims[2] = 2;
    f.int_count = 1u << 24;
    f.parents = f.int_count / 8 - 1;
    f.empties = f.int_count - f.parents;
    file = fx_svo_bytes(&f, z2, zn, 1, fx_crc(zeros32, 32), &size);
    write_bytes(path, file, size);
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte 200:", "declared size beyond zlib's ratio");
    CHECKF(seconds_since(&t0) < 0.1, "ratio check slow");
    free(file);
    /* A declared size within the ratio that the stream does not reach. */
    f.depth = 2;
    f.int_count = 16;
    f.parents = 1;
    f.empties = 15;
    file = fx_svo_bytes(&f, z2, zn, 1, fx_crc(zeros32, 32), &size);
    write_bytes(path, file, size);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte ", "stream shorter than declared");
    free(file);
    free(z2);
}

static void test_bad_inputs(void)
{
    expect_read_fail(svo_test_tmpdir(), SVO_ERR_IO, "not a regular file", "a directory");
    expect_read_fail(svo_test_path("missing.svo"), SVO_ERR_IO, "No such file", "a missing file");
    const char *empty = svo_test_path("empty.svo");
    write_bytes(empty, (const unsigned char *)"", 0);
    expect_read_fail(empty, SVO_ERR_FORMAT, "byte 0:", "an empty file");
}

int main(void)
{
    test_round_trips_and_decode();
    test_hand_tree_decode();
    test_validator();
    test_shape_files();
    test_truncation();
    test_bit_flips();
    test_header_forgeries();
    test_zlib_bombs();
    test_bad_inputs();
    return svo_test_finish("test_packed_file");
}
