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

/* fx_rng's state; each fixture and random tree starts it from its own seed. */
static uint32_t rng_state = 4242u;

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
        case FIX_NPOT: d[i] = (fx_rng(&rng_state) % 3 == 0) ? 0.0f : (float)(1 + fx_rng(&rng_state) % 1000) / 64.0f; break;
        case FIX_SPARSE: d[i] = (fx_rng(&rng_state) % 97 == 0) ? (float)(1 + fx_rng(&rng_state) % 4096) / 256.0f : 0.0f; break;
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

static void make_tree(int which, svo_volume *vol, float **dense, svo_packed *p)
{
    int32_t dims[3];
    *dense = fixture_dense(which, dims);
    fx_volume_from_dense(vol, dims, *dense);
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

/* ---- the split encoding (FORMAT.md "Payload encoding 2: split"), by the test alone ------- */

enum { SPLIT_CHUNK = 1 << 18, SPLIT_HEADER = 24 };

typedef struct bytes {
    unsigned char *b;
    size_t n, cap;
} bytes;

static void bytes_add(bytes *o, const void *p, size_t n)
{
    if (o->n + n > o->cap) {
        o->cap = 2 * (o->n + n) + 64;
        o->b = realloc(o->b, o->cap);
    }
    memcpy(o->b + o->n, p, n);
    o->n += n;
}

/* One chunk: its header, the 2-bit slot codes and the 4 value byte planes, each compressed
 * with zlib's compress2 at level. */
static void split_chunk_bytes(bytes *o, const int32_t *nodes, size_t n, int level)
{
    unsigned char *codes = calloc(1, n / 4 + 1), *planes = malloc(4 * n + 1);
    size_t leaves = 0;
    for (size_t i = 0; i < n; i++) {
        unsigned code = nodes[i] > 0 ? 2u : nodes[i] < 0 ? 1u : 0u;
        codes[i / 4] |= (unsigned char)(code << (2 * (i % 4)));
        if (nodes[i] < 0) {
            uint32_t q = (uint32_t)(-(int64_t)nodes[i]);
            for (int b = 0; b < 4; b++)
                planes[(size_t)b * n + leaves] = (unsigned char)(q >> (8 * b));
            leaves++;
        }
    }
    unsigned char h[SPLIT_HEADER];
    fx_put_u32(h, (uint32_t)leaves);
    unsigned char *z[5];
    size_t zn[5];
    for (int s = 0; s < 5; s++) {
        z[s] = s ? fx_deflate(planes + (size_t)(s - 1) * n, leaves, level, &zn[s]) : fx_deflate(codes, n / 4, level, &zn[s]);
        fx_put_u32(h + 4 + 4 * s, (uint32_t)zn[s]);
    }
    bytes_add(o, h, sizeof h);
    for (int s = 0; s < 5; s++) {
        bytes_add(o, z[s], zn[s]);
        free(z[s]);
    }
    free(codes);
    free(planes);
}

static unsigned char *split_payload(const int32_t *nodes, size_t n, int level, size_t *size)
{
    bytes o = {0};
    for (size_t i = 0; i < n; i += SPLIT_CHUNK)
        split_chunk_bytes(&o, nodes + i, n - i < SPLIT_CHUNK ? n - i : SPLIT_CHUNK, level);
    *size = o.n;
    return o.b;
}

/* Gives the pointers by recursion: the k-th parent met in pre-order points at 8 k. */
static void assign_pointers(int32_t *nodes, const unsigned char *kind, size_t groups, size_t group, size_t *next)
{
    for (size_t j = 0; j < 8; j++) {
        size_t i = 8 * group + j;
        if (kind[i] == 2 && *next < groups) {
            size_t child = (*next)++;
            nodes[i] = (int32_t)(8 * child);
            assign_pointers(nodes, kind, groups, child, next);
        }
    }
}

/* Decodes a split payload of n ints by the format's text (zlib's uncompress, a recursion);
 * NULL when it does not hold exactly n ints. */
static int32_t *split_decode(const unsigned char *pl, size_t size, size_t n)
{
    int32_t *nodes = calloc(n, sizeof *nodes);
    unsigned char *kind = calloc(n, 1);
    size_t at = 0;
    int ok = 1;
    for (size_t first = 0; ok && first < n; first += SPLIT_CHUNK) {
        size_t cn = n - first < SPLIT_CHUNK ? n - first : SPLIT_CHUNK;
        ok = at + SPLIT_HEADER <= size;
        uint32_t leaves = ok ? fx_get_u32(pl + at) : 0, len[5];
        size_t pos = at + SPLIT_HEADER;
        unsigned char *planes = malloc(4 * (size_t)leaves + 1), *codes = malloc(cn / 4);
        for (int s = 0; ok && s < 5; s++) {
            len[s] = fx_get_u32(pl + at + 4 + 4 * s);
            uLongf want = s ? leaves : (uLongf)(cn / 4), got = want;
            ok = pos + len[s] <= size &&
                 uncompress(s ? planes + (size_t)(s - 1) * leaves : codes, &got, pl + pos, len[s]) == Z_OK && got == want;
            pos += len[s];
        }
        for (size_t i = 0, k = 0; ok && i < cn; i++) {
            kind[first + i] = (unsigned char)(codes[i / 4] >> (2 * (i % 4)) & 3u);
            if (kind[first + i] == 1) {
                uint32_t q = 0;
                for (int b = 0; b < 4; b++)
                    q |= (uint32_t)planes[(size_t)b * leaves + k] << (8 * b);
                nodes[first + i] = -(int32_t)q;
                k++;
            }
        }
        free(planes);
        free(codes);
        at = pos;
    }
    size_t next = 1;
    if (ok)
        assign_pointers(nodes, kind, n / 8, 0, &next);
    free(kind);
    if (!ok || at != size || next != n / 8) {
        free(nodes);
        return NULL;
    }
    return nodes;
}

/* The file the format says this array makes (fields as given), built by the test alone:
 * enc 0 raw, 1 zlib, 2 split (then version 1.1). */
static unsigned char *svo_file(const fx_svo_fields *f, const int32_t *nodes, size_t n, int enc,
                               size_t *size)
{
    unsigned char *le = le_ints(nodes, n);
    uint32_t crc = fx_crc(le, 4 * n);
    unsigned char *out;
    if (enc == 2) {
        size_t sn = 0;
        unsigned char *sp = split_payload(nodes, n, 9, &sn);
        fx_svo_fields f11 = *f;
        f11.minor = 1;
        out = fx_svo_bytes(&f11, sp, sn, 2, crc, size);
        free(sp);
    } else if (enc == 1) {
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

/* A split file the library wrote (file) against the format: its header is the test's own
 * (expect), its payload decodes by the test's decoder to p's array, which is also what the
 * raw encoding of the same tree reads back as; the test's own split file reads back too. */
static void check_split_file(const char *what, const svo_packed *p, const unsigned char *file, size_t size,
                             const unsigned char *expect, size_t esize)
{
    CHECKF(memcmp(expect, file, SVOP_PAYLOAD) == 0, "%s: split header differs from the format's", what);
    CHECK(fx_get_u32(file + SVOP_DATA_CRC) == fx_get_u32(expect + SVOP_DATA_CRC));
    CHECK(fx_get_u32(file + SVOP_HEADER_CRC) == fx_crc(file, SVOP_HEADER_CRC));
    int32_t *dec = split_decode(file + SVOP_HEADER, size - SVOP_HEADER, p->int_count);
    CHECKF(dec && memcmp(dec, p->nodes, 4 * p->int_count) == 0, "%s: the test's decoder disagrees", what);
    free(dec);
    svo_error err = {0};
    svo_write_options raw = {0};
    raw.zlib_level = -1;
    const char *rawpath = svo_test_path("split-vs-raw.svo"), *own = svo_test_path("own-split.svo");
    svo_packed r = {0}, s = {0}, o = {0};
    fx_write_bytes(svo_test_path("split.svo"), file, size);
    CHECK(svo_packed_write(rawpath, p, &raw, &err) == SVO_OK);
    CHECKF(svo_packed_read(rawpath, NULL, &r, NULL, &err) == SVO_OK, "%s: raw: %s", what, err.message);
    CHECKF(svo_packed_read(svo_test_path("split.svo"), NULL, &s, NULL, &err) == SVO_OK, "%s: split: %s", what,
           err.message);
    CHECKF(r.nodes && s.nodes && packed_identical(&r, &s), "%s: split and raw read differently", what);
    fx_write_bytes(own, expect, esize);
    CHECKF(svo_packed_read(own, NULL, &o, NULL, &err) == SVO_OK, "%s: own split: %s", what, err.message);
    CHECK(o.nodes && packed_identical(p, &o));
    svo_packed_free(&r);
    svo_packed_free(&s);
    svo_packed_free(&o);
}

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

        for (int zlib = 0; zlib < 3; zlib++) { /* raw, zlib, split */
            char name[64];
            snprintf(name, sizeof name, "rt-%d-%d.svo", fx, zlib);
            const char *path = svo_test_path(name);
            svo_write_options wo = {0};
            wo.zlib_level = zlib == 2 ? 0 : zlib ? 9 : -1;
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
            unsigned char *file = svo_test_read_file(path, &size);
            CHECK(info.major == 1 && info.minor == (zlib == 2) && info.header_size == SVOP_HEADER);
            CHECK(info.encoding == (uint32_t)zlib && info.file_size == size &&
                  info.payload_size == size - SVOP_HEADER);
            fx_svo_fields f = fields_of(&p);
            size_t esize;
            unsigned char *expect = svo_file(&f, p.nodes, p.int_count, zlib, &esize);
            if (!zlib) {
                CHECKF(esize == size && memcmp(expect, file, size) == 0,
                       "%s: raw file differs from the format's bytes", fixture_name[fx]);
            } else if (zlib == 2) {
                check_split_file(fixture_name[fx], &p, file, size, expect, esize);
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
                fx_write_bytes(own, expect, esize);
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

/* The same shapes as files (raw, zlib and split), every CRC right: the validator must catch
 * them in the reader, and the message must point at the slot's byte. The split encoding has
 * no pointers to forge: a shape wrong only in its pointers reads as a tree whose CRC-32 is
 * not the file's. */
static void test_shape_files(void)
{
    int32_t nodes[32];
    for (int k = 0; k < SHAPES; k++)
        for (int zlib = 0; zlib < 3; zlib++) {
            const shape_case *c = &shapes[k];
            svo_packed p = shape_tree(c, nodes);
            fx_svo_fields f = fields_of(&p);
            size_t size = 0;
            unsigned char *file = svo_file(&f, nodes, c->n, zlib, &size);
            const char *path = svo_test_path("shape.svo");
            fx_write_bytes(path, file, size);
            char needle[64], what[96];
            if (zlib)
                snprintf(needle, sizeof needle, ": decoded array byte %zu: slot %zu: ", 4 * c->bad_slot, c->bad_slot);
            else
                snprintf(needle, sizeof needle, ": byte %zu: slot %zu: ", SVOP_HEADER + 4 * c->bad_slot, c->bad_slot);
            snprintf(what, sizeof what, "%s (encoding %d)", c->what, zlib);
            const char *shape_only[] = {"never reached", "depth", "out of range", "outside"};
            int pointers_only = zlib == 2;
            for (int w = 0; w < 4; w++)
                pointers_only = pointers_only && strcmp(c->needle, shape_only[w]) != 0;
            if (pointers_only)
                expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 248: array CRC-32", what);
            else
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
    for (int zlib = 0; zlib < 3; zlib++) {
        size_t size = 0;
        unsigned char *file = svo_file(&f, p.nodes, p.int_count, zlib, &size);
        const char *path = svo_test_path("trunc.svo");
        long before = svo_test_failures;
        for (size_t k = 0; k < size && svo_test_failures - before < 5; k++) {
            fx_write_bytes(path, file, k);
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
    for (int zlib = 0; zlib < 3; zlib++) {
        size_t size = 0;
        unsigned char *file = svo_file(&f, p.nodes, p.int_count, zlib, &size);
        const char *path = svo_test_path("flip.svo");
        long before = svo_test_failures;
        for (size_t byte = 0; byte < SVOP_HEADER && svo_test_failures - before < 5; byte++)
            for (int bit = 0; bit < 8; bit++) {
                file[byte] ^= (unsigned char)(1u << bit);
                fx_write_bytes(path, file, size);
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
            size_t byte = SVOP_HEADER + (size_t)fx_rng(&rng_state) % (size - SVOP_HEADER);
            int bit = (int)(fx_rng(&rng_state) % 8);
            file[byte] ^= (unsigned char)(1u << bit);
            fx_write_bytes(path, file, size);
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

/* One forged header's session: the good file, its copy f to forge (with 16 bytes of room
 * after it) and the path both are written to. */
typedef struct forge {
    const unsigned char *good;
    unsigned char *f;
    size_t size;
    const char *path;
    int zlib;
} forge;

#define RESET() memcpy(f, good, size)
#define FAIL_FIXED(want, needle, what) (fx_fix_crc(f, SVOP_HEADER), fx_write_bytes(path, f, size), \
                                         expect_read_fail(path, want, needle, what))

/* The unforged file, then the magic, the version and the header's size. */
static void forge_versions(const forge *g, const svo_packed *p)
{
    const unsigned char *good = g->good;
    unsigned char *f = g->f;
    size_t size = g->size;
    const char *path = g->path;
    int zlib = g->zlib;

    RESET();
    fx_write_bytes(path, f, size);
    svo_packed ok = {0};
    svo_error err = {0};
    CHECKF(svo_packed_read(path, NULL, &ok, NULL, &err) == SVO_OK, "unforged: %s", err.message);
    svo_packed_free(&ok);

    RESET(); f[0] = 'Z'; fx_write_bytes(path, f, size);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte 0:", "wrong magic");
    RESET(); memcpy(f, FX_SVOL_MAGIC, 8); FAIL_FIXED(SVO_ERR_FORMAT, "byte 0:", ".svol magic");
    RESET(); fx_put_u16(f + SVOP_MAJOR, 2); fx_write_bytes(path, f, size);
    expect_read_fail(path, SVO_ERR_VERSION,
                     zlib == 2 ? "byte 8: file version 2.1 is newer than this build (supports up to 1.1)"
                               : "byte 8: file version 2.0 is newer than this build (supports up to 1.1)",
                     "version 2.0, stale CRC");
    RESET(); fx_put_u16(f + SVOP_MAJOR, 2);
    FAIL_FIXED(SVO_ERR_VERSION, "is newer than this build (supports up to 1.1)",
               "version 2.0, CRC fixed");
    RESET(); fx_put_u16(f + SVOP_MAJOR, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 8:", "version 0");
    RESET(); fx_put_u16(f + SVOP_MINOR, 9); fx_fix_crc(f, SVOP_HEADER); fx_write_bytes(path, f, size);
    {
        svo_packed m = {0};
        svo_file_info info = {0};
        CHECKF(svo_packed_read(path, NULL, &m, &info, &err) == SVO_OK, "minor 1.9: %s", err.message);
        CHECK(info.minor == 9 && packed_identical(p, &m));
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
        fx_write_bytes(path, big, size + 8);
        svo_packed m = {0};
        svo_file_info info = {0};
        CHECKF(svo_packed_read(path, NULL, &m, &info, &err) == SVO_OK, "264-byte header: %s", err.message);
        CHECK(info.header_size == 264 && info.minor == 1 && packed_identical(p, &m));
        svo_packed_free(&m);
        fx_fix_crc(big, SVOP_HEADER); /* the CRC in the old place only */
        fx_write_bytes(path, big, size + 8);
        expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 260:", "264-byte header, CRC at 252");
        free(big);
    }
    RESET(); fx_put_u32(f + SVOP_HSIZE, 255); FAIL_FIXED(SVO_ERR_FORMAT, "byte 12:", "header size 255");
    RESET(); fx_put_u32(f + SVOP_HSIZE, 4097); FAIL_FIXED(SVO_ERR_FORMAT, "byte 12:", "header size 4097");
}

/* The tree's fields: depth, resolution, dims, transform, world box, scale and counts. */
static void forge_tree_fields(const forge *g, const svo_packed *p, fx_svo_fields fields)
{
    const unsigned char *good = g->good;
    unsigned char *f = g->f;
    size_t size = g->size;
    const char *path = g->path;
    uint64_t ints = p->int_count;

    RESET(); fx_put_u32(f + SVOP_DEPTH, 17); fx_write_bytes(path, f, size);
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
    RESET(); fx_put_f64(f + SVOP_WMAX, p->world_min[0]); FAIL_FIXED(SVO_ERR_FORMAT, "byte 144:", "world box empty");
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
}

/* The payload's fields: encoding, size and CRC, the header's CRC, bytes after the payload. */
static void forge_payload_fields(const forge *g)
{
    const unsigned char *good = g->good;
    unsigned char *f = g->f;
    size_t size = g->size;
    const char *path = g->path;
    int zlib = g->zlib;

    RESET(); fx_put_u32(f + SVOP_ENCODING, 7); FAIL_FIXED(SVO_ERR_FORMAT, "byte 232:", "encoding 7");
    RESET(); fx_put_u32(f + SVOP_ENCODING, 2); fx_put_u16(f + SVOP_MINOR, 0);
    FAIL_FIXED(SVO_ERR_FORMAT, "byte 232: payload encoding 2 (split) needs version 1.1", "split in a 1.0 file");
    RESET(); fx_put_u32(f + SVOP_ENCODING, zlib ? 0 : 1); FAIL_FIXED(SVO_ERR_FORMAT, "byte ", "encoding swapped");
    RESET(); fx_put_u64(f + SVOP_PAYLOAD, size - SVOP_HEADER - 1); FAIL_FIXED(SVO_ERR_FORMAT, "byte 240:", "payload -1");
    RESET(); fx_put_u64(f + SVOP_PAYLOAD, UINT64_MAX); FAIL_FIXED(SVO_ERR_FORMAT, "byte 240:", "payload 2^64-1");
    RESET(); fx_put_u32(f + SVOP_DATA_CRC, fx_get_u32(good + SVOP_DATA_CRC) + 1);
    FAIL_FIXED(SVO_ERR_CHECKSUM, "byte 248:", "array CRC");
    RESET(); f[SVOP_HEADER_CRC + 2] ^= 0x10; fx_write_bytes(path, f, size);
    expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 252:", "header CRC");

    RESET(); memset(f + size, 0, 12); fx_write_bytes(path, f, size + 12);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte 240:", "trailing zeros");
    fx_put_u64(f + SVOP_PAYLOAD, size + 12 - SVOP_HEADER); fx_fix_crc(f, SVOP_HEADER);
    fx_write_bytes(path, f, size + 12);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte ", "trailing zeros inside the payload size");
}
#undef RESET
#undef FAIL_FIXED

static void test_header_forgeries(void)
{
    svo_volume vol = {0};
    svo_packed p = {0};
    float *dense;
    make_tree(FIX_NPOT, &vol, &dense, &p);
    free(dense);
    fx_svo_fields fields = fields_of(&p);
    for (int zlib = 0; zlib < 3; zlib++) {
        size_t size = 0;
        unsigned char *good = svo_file(&fields, p.nodes, p.int_count, zlib, &size);
        forge g = {good, malloc(size + 16), size, svo_test_path("forge.svo"), zlib};
        forge_versions(&g, &p);
        forge_tree_fields(&g, &p, fields);
        forge_payload_fields(&g);
        free(g.f);
        free(good);
    }
    svo_packed_free(&p);
    svo_volume_free(&vol);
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
    unsigned char *z = fx_deflate_bomb(NULL, 0, 100, &zn); /* behind a header declaring 8 ints */
    unsigned char zeros32[32] = {0};
    unsigned char *file = fx_svo_bytes(&f, z, zn, 1, fx_crc(zeros32, 32), &size);
    free(z);
    const char *path = svo_test_path("bomb.svo");
    fx_write_bytes(path, file, size);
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
    fx_write_bytes(path, file, size);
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
    fx_write_bytes(path, file, size);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte ", "stream shorter than declared");
    free(file);
    free(z2);
}

/* ---- the split encoding: many chunks, the writer's paths, forgeries -------------------- */

/* A valid tree of depth 8 drawn at random, `groups` groups (several chunks' worth), with
 * empty slots, the largest leaf value and values of every width. */
static void random_tree(svo_packed *p, size_t groups)
{
    memset(p, 0, sizeof *p);
    p->depth = 8;
    p->dims[0] = p->dims[1] = p->dims[2] = 256;
    p->index_to_world[0] = p->index_to_world[5] = p->index_to_world[10] = 1.0;
    svo_packed_update_world_box(p);
    p->value_scale = 1.0 / 1024.0;
    p->nodes = calloc(8 * groups, sizeof *p->nodes);
    struct { size_t base; int slot; } stack[9];
    int sp = 1;
    stack[0].base = 0;
    stack[0].slot = 0;
    size_t next = 1;
    rng_state = 777u;
    while (sp > 0) {
        if (stack[sp - 1].slot == 8) {
            sp--;
            continue;
        }
        size_t i = stack[sp - 1].base + (size_t)stack[sp - 1].slot++;
        uint32_t r = fx_rng(&rng_state);
        if (sp < 8 && next < groups && r % 3 != 0) {
            p->nodes[i] = (int32_t)(8 * next);
            stack[sp].base = 8 * next++;
            stack[sp++].slot = 0;
        } else if (r % 5 == 0) {
            p->nodes[i] = 0;
        } else {
            uint32_t q = (fx_rng(&rng_state) << 8 ^ fx_rng(&rng_state)) >> (r % 24);
            p->nodes[i] = -(int32_t)(q % INT32_MAX + 1);
        }
    }
    p->nodes[8 * next - 1] = -INT32_MAX;
    p->int_count = 8 * next;
    for (size_t i = 0; i < p->int_count; i++) {
        if (p->nodes[i] > 0)
            p->parent_count++;
        else if (p->nodes[i] < 0)
            p->leaf_count++;
        else
            p->empty_count++;
    }
}

/* Several chunks: any thread count and the fill path give the same bytes, which the test's
 * decoder and the reader both turn back into the array. */
static void test_split_chunks(void)
{
    svo_packed p;
    random_tree(&p, 90000); /* 720000 ints: 3 chunks, the last partial */
    svo_error err = {0};
    CHECKF(svo_packed_validate(&p, &err) == SVO_OK, "random tree: %s", err.message);
    CHECK(p.int_count > 2 * SPLIT_CHUNK && p.int_count % SPLIT_CHUNK != 0);
    const char *path = svo_test_path("chunks.svo");
    size_t first_len = 0;
    unsigned char *first = NULL;
    const int threads[] = {1, 2, 3, 8, 0};
    for (int t = 0; t < 5; t++) {
        svo_write_options wo = {0};
        wo.threads = threads[t];
        CHECKF(svo_packed_write(path, &p, &wo, &err) == SVO_OK, "threads %d: %s", threads[t], err.message);
        size_t n = 0;
        unsigned char *b = svo_test_read_file(path, &n);
        if (!first) {
            first = b;
            first_len = n;
            CHECK(fx_get_u32(b + SVOP_ENCODING) == 2 && (b[SVOP_MINOR] | b[SVOP_MINOR + 1] << 8) == 1);
            int32_t *dec = split_decode(b + SVOP_HEADER, n - SVOP_HEADER, p.int_count);
            CHECKF(dec && memcmp(dec, p.nodes, 4 * p.int_count) == 0, "the test's decoder disagrees");
            free(dec);
            svo_packed back;
            CHECKF(svo_packed_read(path, NULL, &back, NULL, &err) == SVO_OK, "read: %s", err.message);
            CHECK(packed_identical(&p, &back));
            svo_packed_free(&back);
        } else {
            CHECKF(b && n == first_len && memcmp(b, first, n) == 0, "threads %d: other bytes", threads[t]);
            free(b);
        }
        svo_packed q = p;
        q.nodes = NULL;
        q.parent_count = q.leaf_count = q.empty_count = 0;
        fx_piece_fill pf = {&p, &q, 0, 0};
        const char *fpath = svo_test_path("chunks-fill.svo");
        CHECKF(svo_packed_write_fill(fpath, &q, fx_fill_pieces, &pf, &wo, &err) == SVO_OK, "fill: %s", err.message);
        CHECKF(pf.next == p.int_count && (threads[t] != 1 || pf.calls == 3), "fill: %zu ints in %d calls",
               pf.next, pf.calls);
        b = svo_test_read_file(fpath, &n);
        CHECKF(b && n == first_len && memcmp(b, first, n) == 0, "threads %d: the fill gives other bytes",
               threads[t]);
        free(b);
    }
    /* A multi-chunk file at level 9 by the test's encoder reads back too. */
    fx_svo_fields f = fields_of(&p);
    size_t size = 0;
    unsigned char *own = svo_file(&f, p.nodes, p.int_count, 2, &size);
    fx_write_bytes(path, own, size);
    svo_packed back;
    CHECKF(svo_packed_read(path, NULL, &back, NULL, &err) == SVO_OK, "own: %s", err.message);
    CHECK(packed_identical(&p, &back));
    svo_packed_free(&back);
    free(own);
    free(first);
    free(p.nodes);
}

/* The writer refuses an array that is not in the depth-first layout or does not match its
 * counts (a fill's trees are not validated first), and leaves nothing. */
static void test_split_writer_refusals(void)
{
    svo_packed p;
    random_tree(&p, 40000);
    int32_t a = -1, b = -1;
    size_t ia = 0, ib = 0;
    for (size_t i = 0; i < p.int_count && b < 0; i++)
        if (p.nodes[i] > 0 && i > SPLIT_CHUNK) {
            for (size_t j = i + 1; j < (i | 7) + 1; j++)
                if (p.nodes[j] > 0) {
                    ia = i, ib = j, a = p.nodes[i], b = p.nodes[j];
                    break;
                }
        }
    CHECK(a > 0 && b > 0);
    const char *path = svo_test_path("refused-split.svo");
    svo_error err = {0};
    for (int k = 0; k < 3; k++) {
        svo_packed q = p;
        q.nodes = NULL;
        fx_piece_fill pf = {&p, &q, 0, 0};
        if (k == 0) {
            p.nodes[ia] = b; /* two siblings' groups swapped */
            p.nodes[ib] = a;
        }
        if (k == 1)
            p.leaf_count++;
        if (k == 2)
            p.nodes[p.int_count - 1] = 0; /* a leaf gone, the counts as before */
        svo_status st = svo_packed_write_fill(path, &q, fx_fill_pieces, &pf, NULL, &err);
        CHECKF(st == SVO_ERR_ARG && strstr(err.message, "refusing") && !fx_exists(path), "case %d: %d %s", k,
               (int)st, err.message);
        if (k == 0) {
            char want[64];
            snprintf(want, sizeof want, "slot %zu: pointer %d", ia, b);
            CHECKF(strstr(err.message, want), "\"%s\" lacks \"%s\"", err.message, want);
            p.nodes[ia] = a;
            p.nodes[ib] = b;
        }
        if (k == 1)
            p.leaf_count--;
    }
    free(p.nodes);
}

/* A split file of p's array whose payload bytes are edited by edit (the header's payload
 * size and CRC made to fit), read: it must fail with want and needle. */
static void expect_split_edit(const svo_packed *p, void (*edit)(bytes *pl, size_t slots, int arg), int arg,
                              svo_status want, const char *needle, const char *what)
{
    fx_svo_fields f = fields_of(p);
    f.minor = 1;
    unsigned char *le = le_ints(p->nodes, p->int_count);
    bytes pl = {0};
    size_t n = 0;
    pl.b = split_payload(p->nodes, p->int_count, 6, &n);
    pl.n = pl.cap = n;
    edit(&pl, p->int_count, arg);
    size_t size = 0;
    unsigned char *file = fx_svo_bytes(&f, pl.b, pl.n, 2, fx_crc(le, 4 * p->int_count), &size);
    const char *path = svo_test_path("split-forged.svo");
    fx_write_bytes(path, file, size);
    expect_read_fail(path, want, needle, what);
    free(file);
    free(pl.b);
    free(le);
}

/* Edits of the first chunk's header: arg picks the field (0 leaves, 1.. stream sizes). */
static void edit_set_leaves(bytes *pl, size_t slots, int arg)
{
    fx_put_u32(pl->b, arg ? (uint32_t)(slots < SPLIT_CHUNK ? slots : SPLIT_CHUNK) + 1 : fx_get_u32(pl->b) + 1);
}
static void edit_stream_size(bytes *pl, size_t slots, int arg)
{
    (void)slots;
    uint32_t v[] = {0, 7, 0x7fffffffu, UINT32_MAX};
    fx_put_u32(pl->b + 4 + 4 * (arg % 5), v[arg / 5]);
}
static void edit_shift_size(bytes *pl, size_t slots, int arg)
{
    (void)slots;
    uint32_t a = fx_get_u32(pl->b + 4 + 4 * arg), b = fx_get_u32(pl->b + 8 + 4 * arg);
    fx_put_u32(pl->b + 4 + 4 * arg, a + 1);
    fx_put_u32(pl->b + 8 + 4 * arg, b - 1);
}
static void edit_truncate(bytes *pl, size_t slots, int arg)
{
    (void)slots;
    pl->n = (size_t)arg;
}
static void edit_append(bytes *pl, size_t slots, int arg)
{
    (void)slots;
    unsigned char z[SPLIT_HEADER + 64] = {0};
    bytes_add(pl, z, (size_t)arg);
}
/* The chunk at byte `at` of the payload (n slots) with slot `slot`'s code replaced by 3, its
 * structure stream recompressed (sizes fixed). */
static void code3_at(bytes *pl, size_t at, size_t n, size_t slot)
{
    uLongf got = (uLongf)(n / 4);
    unsigned char *codes = malloc(n / 4);
    CHECK(uncompress(codes, &got, pl->b + at + SPLIT_HEADER, fx_get_u32(pl->b + at + 4)) == Z_OK);
    codes[slot / 4] |= (unsigned char)(3u << (2 * (slot % 4)));
    size_t zn = 0;
    unsigned char *z = fx_deflate(codes, n / 4, 6, &zn);
    bytes o = {0};
    bytes_add(&o, pl->b, at + SPLIT_HEADER);
    fx_put_u32(o.b + at + 4, (uint32_t)zn);
    bytes_add(&o, z, zn);
    size_t old = fx_get_u32(pl->b + at + 4);
    bytes_add(&o, pl->b + at + SPLIT_HEADER + old, pl->n - at - SPLIT_HEADER - old);
    free(pl->b);
    *pl = o;
    free(z);
    free(codes);
}

/* A structure stream with slot `arg`'s code replaced by 3, recompressed (sizes fixed). */
static void edit_code3(bytes *pl, size_t slots, int arg)
{
    code3_at(pl, 0, slots < SPLIT_CHUNK ? slots : SPLIT_CHUNK, (size_t)arg);
}

/* The byte where chunk c of a split payload starts. */
static size_t chunk_at(const bytes *pl, int c)
{
    size_t at = 0;
    for (int k = 0; k < c; k++) {
        size_t next = at + SPLIT_HEADER;
        for (int s = 0; s < 5; s++)
            next += fx_get_u32(pl->b + at + 4 + 4 * s);
        at = next;
    }
    return at;
}

/* Chunk 1 of 3 with a code 3 at its slot 40 and, with arg, the payload cut 30 bytes into
 * chunk 2: chunk 1's error comes first, as a reader going chunk by chunk meets it, though
 * the reader has chunk 2's bytes in hand while it builds chunk 1. */
static void edit_code3_then_cut(bytes *pl, size_t slots, int arg)
{
    (void)slots;
    code3_at(pl, chunk_at(pl, 1), SPLIT_CHUNK, 40);
    if (arg)
        pl->n = chunk_at(pl, 2) + 30;
}

static void test_split_forgeries(void)
{
    svo_volume vol = {0};
    svo_packed p = {0};
    float *dense;
    make_tree(FIX_NPOT, &vol, &dense, &p);
    free(dense);
    char what[96];
    expect_split_edit(&p, edit_set_leaves, 0, SVO_ERR_FORMAT, "value stream ends after", "leaf count +1");
    expect_split_edit(&p, edit_set_leaves, 1, SVO_ERR_FORMAT, "leaves in", "more leaves than slots");
    for (int k = 0; k < 20; k++) {
        snprintf(what, sizeof what, "stream %d size forged (%d)", k % 5, k / 5);
        expect_split_edit(&p, edit_stream_size, k, SVO_ERR_FORMAT, "is not in 8..", what);
    }
    for (int k = 0; k < 4; k++) {
        snprintf(what, sizeof what, "streams %d and %d split elsewhere", k, k + 1);
        expect_split_edit(&p, edit_shift_size, k, SVO_ERR_FORMAT, "stream ", what);
    }
    expect_split_edit(&p, edit_append, 1, SVO_ERR_FORMAT, "1 bytes follow the last chunk", "a byte after the chunk");
    expect_split_edit(&p, edit_append, SPLIT_HEADER + 40, SVO_ERR_FORMAT, "follow the last chunk", "a chunk too many");
    expect_split_edit(&p, edit_code3, 5, SVO_ERR_FORMAT, "decoded array byte 20: slot 5: slot code 3", "code 3");
    /* Cut anywhere (every byte of the chunk header and the streams' first bytes, then every
     * 13th), the payload size made to match: never accepted. */
    size_t n = 0;
    unsigned char *pl = split_payload(p.nodes, p.int_count, 6, &n);
    free(pl);
    long before = svo_test_failures;
    for (size_t k = 0; k < n && svo_test_failures - before < 5; k += k < 256 ? 1 : 13) {
        snprintf(what, sizeof what, "payload cut at %zu of %zu", k, n);
        expect_split_edit(&p, edit_truncate, (int)k, SVO_ERR_FORMAT, k < 64 ? "byte 240:" : "byte ", what);
    }
    /* The chunks of a multi-chunk tree, one short: the file ends where the next is due. */
    svo_packed big;
    random_tree(&big, 70000);
    pl = split_payload(big.nodes, big.int_count, 6, &n);
    size_t c0 = SPLIT_HEADER, c1;
    for (int s = 0; s < 5; s++)
        c0 += fx_get_u32(pl + 4 + 4 * s);
    c1 = c0 + SPLIT_HEADER;
    for (int s = 0; s < 5; s++)
        c1 += fx_get_u32(pl + c0 + 4 + 4 * s);
    free(pl);
    snprintf(what, sizeof what, "the last of 3 chunks missing");
    expect_split_edit(&big, edit_truncate, (int)c1, SVO_ERR_FORMAT, "file ends", what);
    char want[96];
    snprintf(want, sizeof want, "decoded array byte %d: slot %d: slot code 3", 4 * (SPLIT_CHUNK + 40), SPLIT_CHUNK + 40);
    expect_split_edit(&big, edit_code3_then_cut, 0, SVO_ERR_FORMAT, want, "code 3 in chunk 1");
    expect_split_edit(&big, edit_code3_then_cut, 1, SVO_ERR_FORMAT, want, "code 3 in chunk 1, chunk 2 cut");
    free(big.nodes);
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

/* A header declaring 2^27 ints (512 chunks, 512 MiB) over 512 x 64 bytes of zeros: refused
 * at the first chunk, without memory for the declared array. */
static void test_split_memory(void)
{
    fx_svo_fields f;
    memset(&f, 0, sizeof f);
    f.major = 1;
    f.minor = 1;
    f.depth = 16;
    f.dims[0] = f.dims[1] = f.dims[2] = 2;
    f.xform[0] = f.xform[5] = f.xform[10] = 1.0;
    for (int a = 0; a < 3; a++) {
        f.wmin[a] = -0.5;
        f.wmax[a] = 1.5;
    }
    f.scale = 1.0;
    f.int_count = 1u << 27;
    f.parents = f.int_count / 8 - 1;
    f.empties = f.int_count - f.parents;
    size_t zn = 512 * 64, size = 0;
    unsigned char *zeros = calloc(1, zn);
    unsigned char *file = fx_svo_bytes(&f, zeros, zn - 1, 2, 0, &size);
    const char *path = svo_test_path("split-short.svo");
    fx_write_bytes(path, file, size);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte 240: split payload of 32767 bytes cannot hold the 512 chunks",
                     "payload too short for its chunks");
    free(file);
    file = fx_svo_bytes(&f, zeros, zn, 2, 0, &size);
    fx_write_bytes(path, file, size);
    free(file);
    free(zeros);
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        long failed_before = svo_test_failures;
        struct rusage r0, r1;
        getrusage(RUSAGE_SELF, &r0);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte 260: chunk 0: stream 0 of 0 bytes", "512 chunks of zeros");
        getrusage(RUSAGE_SELF, &r1);
        CHECKF(r1.ru_maxrss - r0.ru_maxrss < 16 * 1024, "the forged count grew the peak by %ld KiB",
               r1.ru_maxrss - r0.ru_maxrss);
        fflush(NULL);
        _exit(svo_test_failures != failed_before ? 1 : 0);
    }
    int status = 0;
    CHECK(pid > 0 && waitpid(pid, &status, 0) == pid);
    CHECKF(WIFEXITED(status) && WEXITSTATUS(status) == 0, "split memory child: status %d", status);
}

/* Version 1.0 files, raw and zlib, as the format's 1.0 text makes them (the test's bytes),
 * read into the same tree as the 1.1 split file this build writes. */
static void test_version_1_0_files(void)
{
    svo_volume vol = {0};
    svo_packed p = {0};
    float *dense;
    make_tree(FIX_SPARSE, &vol, &dense, &p);
    free(dense);
    svo_error err = {0};
    const char *split = svo_test_path("v11.svo");
    CHECK(svo_packed_write(split, &p, NULL, &err) == SVO_OK);
    svo_packed s = {0};
    svo_file_info info = {0};
    CHECKF(svo_packed_read(split, NULL, &s, &info, &err) == SVO_OK, "1.1: %s", err.message);
    CHECK(info.minor == 1 && info.encoding == 2 && strcmp(svo_packed_encoding_name(info.encoding), "split") == 0);
    fx_svo_fields f = fields_of(&p);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *file = svo_file(&f, p.nodes, p.int_count, zlib, &size);
        CHECK(file[SVOP_MINOR] == 0 && file[SVOP_MINOR + 1] == 0);
        const char *path = svo_test_path("v10.svo");
        fx_write_bytes(path, file, size);
        svo_packed o = {0};
        CHECKF(svo_packed_read(path, NULL, &o, &info, &err) == SVO_OK, "1.0 %s: %s", zlib ? "zlib" : "raw",
               err.message);
        CHECK(info.minor == 0 && info.encoding == (uint32_t)zlib && packed_identical(&s, &o));
        svo_packed_free(&o);
        free(file);
        /* This build still writes them as 1.0, for 1.0 readers. */
        svo_write_options wo = {0};
        wo.zlib_level = zlib ? SVO_PACKED_ZLIB : -1;
        CHECK(svo_packed_write(path, &p, &wo, &err) == SVO_OK);
        CHECK(svo_packed_read(path, NULL, &o, &info, &err) == SVO_OK);
        CHECK(info.minor == 0 && info.encoding == (uint32_t)zlib && packed_identical(&s, &o));
        svo_packed_free(&o);
    }
    CHECK(strcmp(svo_packed_encoding_name(7), "unknown") == 0);
    svo_packed_free(&s);
    svo_packed_free(&p);
    svo_volume_free(&vol);
}

static void test_bad_inputs(void)
{
    expect_read_fail(svo_test_tmpdir(), SVO_ERR_IO, "not a regular file", "a directory");
    expect_read_fail(svo_test_path("missing.svo"), SVO_ERR_IO, "No such file", "a missing file");
    const char *empty = svo_test_path("empty.svo");
    fx_write_bytes(empty, (const unsigned char *)"", 0);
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
    test_split_chunks();
    test_split_writer_refusals();
    test_split_forgeries();
    test_split_memory();
    test_version_1_0_files();
    test_bad_inputs();
    return svo_test_finish("test_packed_file");
}
