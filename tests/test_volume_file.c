/* test_volume_file.c - .svol round trips and every corruption class of the reader.
 *
 * Expected bytes come from formats_fixture.h's own encoder and zlib called directly; the
 * library's writer output is compared against them, never against itself. */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "formats_fixture.h"
#include "svo_packed.h"
#include "svo_volume.h"
#include "testutil.h"

/* fx_rng's state; each fixture starts it from its own seed. */
static uint32_t rng_state = 12345u;

/* ---- fixtures ------------------------------------------------------------------------ */

enum { FIX_EMPTY, FIX_ONE_VOXEL, FIX_NPOT, FIX_SPARSE, FIX_UNIT, FIX_LONG, FIX_COUNT };
static const char *fixture_name[FIX_COUNT] = {"empty", "one-voxel", "37x20x9", "sparse", "1x1x1", "200x8x8"};

static void make_fixture(int which, svo_volume *v)
{
    static const int32_t dims_of[FIX_COUNT][3] = {
        {16, 16, 16}, {10, 10, 10}, {37, 20, 9}, {64, 48, 40}, {1, 1, 1}, {200, 8, 8}};
    const int32_t *dims = dims_of[which];
    size_t n = (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2];
    float *d = calloc(n, sizeof *d);
    rng_state = 777u + (uint32_t)which;
    for (size_t i = 0; i < n; i++) {
        switch (which) {
        case FIX_NPOT: d[i] = (fx_rng(&rng_state) % 3 == 0) ? 0.0f : (float)(fx_rng(&rng_state) % 1000) / 64.0f; break;
        case FIX_SPARSE: d[i] = (fx_rng(&rng_state) % 97 == 0) ? (float)(1 + fx_rng(&rng_state) % 4096) / 256.0f : 0.0f; break;
        case FIX_LONG: d[i] = (float)((i * 7) % 13) * 0.25f; break;
        default: break;
        }
    }
    if (which == FIX_ONE_VOXEL)
        d[3 + 10 * (4 + 10 * 5)] = 0.75f;
    if (which == FIX_UNIT)
        d[0] = 2.5f;
    if (which == FIX_NPOT) {
        /* Values the file must keep bit for bit: the extremes and a denormal. */
        d[0] = FLT_MAX;
        d[1] = FLT_MIN;
        d[2] = 1.0e-45f;
        d[n - 1] = 3.0f; /* the far corner, inside the last edge brick */
    }
    fx_volume_from_dense(v, dims, d);
    free(d);
    /* A placement that is not the default: an offset index box, a rotation and scale. */
    v->index_min[0] = -5;
    v->index_min[1] = 7;
    v->index_min[2] = 100 + which;
    const double m[12] = {0.0, -0.5, 0.0, 1.25, 0.5, 0.0, 0.0, -3.5, 0.0, 0.0, 0.125, 1e6};
    memcpy(v->index_to_world, m, sizeof m);
}

/* One record as FORMAT.md defines it: coords (3 x i32), n (u32), mask (8 x u64, bit i & 63
 * of word i >> 6 = voxel i), then n f32 values. mask/n/values are written as given, so a
 * test can forge any of them; returns the record's length. */
static size_t put_record(unsigned char *r, const int32_t c[3], uint32_t n, const uint64_t mask[8],
                         const float *values, uint32_t nvalues)
{
    for (int a = 0; a < 3; a++)
        fx_put_i32(r + 4 * a, c[a]);
    fx_put_u32(r + 12, n);
    for (int w = 0; w < 8; w++)
        fx_put_u64(r + 16 + 8 * w, mask[w]);
    for (uint32_t k = 0; k < nvalues; k++)
        fx_put_f32(r + SVOL_RECORD_FIXED + 4 * k, values[k]);
    return SVOL_RECORD_FIXED + 4 * (size_t)nvalues;
}

/* A brick's honest record: the voxels > 0. */
static size_t brick_record(unsigned char *r, const int32_t c[3], const float *vals)
{
    uint64_t mask[8] = {0};
    float active[512];
    uint32_t n = 0;
    for (int i = 0; i < 512; i++)
        if (vals[i] > 0.0f) {
            mask[i >> 6] |= 1ull << (i & 63);
            active[n++] = vals[i];
        }
    return put_record(r, c, n, mask, active, n);
}

/* The decoded payload of v, built by the test alone. */
static unsigned char *records_of(const svo_volume *v, size_t *n)
{
    unsigned char *b = malloc(v->brick_count * SVOL_RECORD_MAX + 1);
    *n = 0;
    for (size_t i = 0; i < v->brick_count; i++)
        *n += brick_record(b + *n, &v->brick_coords[3 * i], &v->brick_values[512 * i]);
    return b;
}

static fx_svol_fields fields_of(const svo_volume *v)
{
    fx_svol_fields f;
    memset(&f, 0, sizeof f);
    f.major = 1;
    f.minor = 0;
    memcpy(f.dims, v->dims, sizeof f.dims);
    memcpy(f.index_min, v->index_min, sizeof f.index_min);
    memcpy(f.xform, v->index_to_world, sizeof f.xform);
    f.bricks = v->brick_count;
    f.edge = 8;
    size_t decoded;
    free(records_of(v, &decoded));
    f.decoded = decoded;
    float lo = INFINITY, hi = 0.0f;
    for (size_t i = 0; i < v->brick_count * 512; i++) {
        float d = v->brick_values[i];
        if (d > 0.0f) {
            f.active++;
            lo = d < lo ? d : lo;
            hi = d > hi ? d : hi;
        }
    }
    f.vmin = f.active ? lo : 0.0f;
    f.vmax = f.active ? hi : 0.0f;
    return f;
}

/* The file the format says v makes, built by the test alone. */
static unsigned char *expected_file(const svo_volume *v, int zlib, size_t *size)
{
    size_t n;
    unsigned char *rec = records_of(v, &n);
    fx_svol_fields f = fields_of(v);
    uint32_t crc = fx_crc(rec, n);
    unsigned char *out;
    if (zlib) {
        size_t zn = 0;
        unsigned char *z = fx_deflate(rec, n, 6, &zn);
        out = fx_svol_bytes(&f, z, zn, 1, crc, size);
        free(z);
    } else {
        out = fx_svol_bytes(&f, rec, n, 0, crc, size);
    }
    free(rec);
    return out;
}

static int volumes_identical(const svo_volume *a, const svo_volume *b)
{
    return memcmp(a->dims, b->dims, sizeof a->dims) == 0 &&
           memcmp(a->index_min, b->index_min, sizeof a->index_min) == 0 &&
           memcmp(a->index_to_world, b->index_to_world, sizeof a->index_to_world) == 0 &&
           a->brick_count == b->brick_count &&
           (a->brick_count == 0 ||
            (memcmp(a->brick_coords, b->brick_coords, a->brick_count * 3 * sizeof(int32_t)) == 0 &&
             memcmp(a->brick_values, b->brick_values, a->brick_count * 512 * sizeof(float)) == 0));
}

/* Reads path expecting failure with `want`; checks the message and that *out stays zeroed. */
static void expect_read_fail(const char *path, svo_status want, const char *needle, const char *what)
{
    svo_volume out;
    memset(&out, 0xAB, sizeof out);
    svo_error err;
    memset(&err, 0, sizeof err);
    svo_status st = svo_volume_read(path, NULL, &out, NULL, &err);
    CHECKF(st == want && err.status == want, "%s: status %d, want %d: %s", what, (int)st, (int)want,
           err.message);
    CHECKF(fx_msg_ok(err.message, path, want != SVO_ERR_IO), "%s: message \"%s\"", what, err.message);
    if (needle)
        CHECKF(strstr(err.message, needle), "%s: message \"%s\" lacks \"%s\"", what, err.message, needle);
    CHECKF(fx_all_zero(&out, sizeof out), "%s: *out not zeroed", what);
    if (st == SVO_OK)
        svo_volume_free(&out);
    /* The records reader checks the same things and says the same. */
    svo_volume_records rec;
    memset(&rec, 0xAB, sizeof rec);
    svo_error rerr;
    memset(&rerr, 0, sizeof rerr);
    svo_status rst = svo_volume_read_records(path, NULL, &rec, NULL, &rerr);
    CHECKF(rst == st && strcmp(rerr.message, err.message) == 0, "%s: records reader: %d \"%s\"", what,
           (int)rst, rerr.message);
    CHECKF(fx_all_zero(&rec, sizeof rec), "%s: records not zeroed", what);
    if (rst == SVO_OK)
        svo_volume_records_free(&rec);
}

/* ---- round trips ----------------------------------------------------------------------- */

static void test_round_trips(void)
{
    const int levels[4] = {-1, 0, 1, 9};
    for (int fx = 0; fx < FIX_COUNT; fx++) {
        svo_volume v = {0};
        make_fixture(fx, &v);
        if (fx == FIX_EMPTY)
            CHECK(v.brick_count == 0);
        if (fx == FIX_ONE_VOXEL || fx == FIX_UNIT)
            CHECK(v.brick_count == 1);
        if (fx == FIX_NPOT)
            CHECK(v.brick_count == 5 * 3 * 2);
        if (fx == FIX_LONG)
            CHECK(v.brick_count == 25);
        for (int l = 0; l < 4; l++) {
            char name[64];
            snprintf(name, sizeof name, "rt-%d-%d.svol", fx, l);
            const char *path = svo_test_path(name);
            svo_write_options wo = {0};
            wo.zlib_level = levels[l];
            svo_error err = {0};
            svo_status st = svo_volume_write(path, &v, &wo, &err);
            CHECKF(st == SVO_OK, "%s: write: %s", fixture_name[fx], err.message);

            svo_volume back;
            memset(&back, 0xAB, sizeof back);
            svo_file_info info;
            memset(&info, 0xCD, sizeof info);
            st = svo_volume_read(path, NULL, &back, &info, &err);
            CHECKF(st == SVO_OK, "%s level %d: read: %s", fixture_name[fx], levels[l], err.message);
            if (st != SVO_OK)
                continue;
            CHECKF(volumes_identical(&v, &back), "%s level %d: volume differs after a round trip",
                   fixture_name[fx], levels[l]);
            /* The records reader: the same bricks, expanded one at a time. */
            svo_volume_records recs;
            st = svo_volume_read_records(path, NULL, &recs, NULL, &err);
            CHECKF(st == SVO_OK, "%s level %d: records: %s", fixture_name[fx], levels[l], err.message);
            if (st == SVO_OK) {
                fx_svol_fields want = fields_of(&v);
                CHECK(recs.vol.brick_count == v.brick_count && recs.vol.brick_values == NULL);
                CHECK(recs.active == want.active && recs.min == want.vmin && recs.max == want.vmax);
                CHECK(v.brick_count == 0 || memcmp(recs.vol.brick_coords, v.brick_coords,
                                                   v.brick_count * 3 * sizeof(int32_t)) == 0);
                size_t differ = 0;
                float vals[512];
                for (size_t b = 0; b < v.brick_count; b++) {
                    svo_volume_records_brick(&recs, b, vals);
                    differ += memcmp(vals, &v.brick_values[512 * b], sizeof vals) != 0;
                }
                CHECKF(differ == 0, "%s level %d: %zu bricks differ from the records", fixture_name[fx],
                       levels[l], differ);
                svo_volume_records_free(&recs);
            }
            size_t size = 0;
            unsigned char *file = svo_test_read_file(path, &size);
            CHECK(info.major == 1 && info.minor == 0 && info.header_size == SVOL_HEADER);
            CHECK(info.encoding == (levels[l] < 0 ? 0u : 1u));
            CHECK(info.file_size == size && info.payload_size == size - SVOL_HEADER);
            /* The writer's bytes against the test's own encoder: identical for raw; for zlib the
             * header fields other than the payload size and CRC, and the inflated payload. */
            size_t esize;
            unsigned char *expect = expected_file(&v, levels[l] >= 0, &esize);
            if (levels[l] < 0) {
                CHECKF(size == esize && memcmp(file, expect, size) == 0,
                       "%s: raw file differs from the format's bytes", fixture_name[fx]);
            } else {
                CHECK(memcmp(file, expect, SVOL_PAYLOAD) == 0);
                CHECK(memcmp(file + SVOL_DECODED, expect + SVOL_DECODED, 12) == 0);
                CHECK(fx_get_u32(file + SVOL_HEADER_CRC) == fx_crc(file, SVOL_HEADER_CRC));
                size_t rn;
                unsigned char *rec = records_of(&v, &rn);
                uLongf got = (uLongf)rn + 1;
                unsigned char *inflated = malloc(rn + 1);
                int zr = uncompress(inflated, &got, file + SVOL_HEADER, (uLong)(size - SVOL_HEADER));
                CHECKF(zr == Z_OK && got == rn && memcmp(inflated, rec, rn) == 0,
                       "%s level %d: payload does not inflate to the records", fixture_name[fx], levels[l]);
                free(inflated);
                free(rec);
            }
            /* The test's own zlib file reads back the same. */
            if (levels[l] == 0) {
                const char *p2 = svo_test_path("rt-own.svol");
                fx_write_bytes(p2, expect, esize);
                svo_volume own = {0};
                CHECKF(svo_volume_read(p2, NULL, &own, NULL, &err) == SVO_OK, "own file: %s", err.message);
                CHECK(volumes_identical(&v, &own));
                svo_volume_free(&own);
            }
            free(expect);
            free(file);
            svo_volume_free(&back);
        }
        svo_volume_free(&v);
    }
}

/* ---- corruption ------------------------------------------------------------------------ */

static void test_truncation(void)
{
    svo_volume v = {0};
    make_fixture(FIX_ONE_VOXEL, &v);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *file = expected_file(&v, zlib, &size);
        const char *path = svo_test_path(zlib ? "trunc-z.svol" : "trunc.svol");
        long bad = svo_test_failures;
        for (size_t k = 0; k < size && svo_test_failures - bad < 5; k++) {
            fx_write_bytes(path, file, k);
            char what[128];
            snprintf(what, sizeof what, "truncated at %zu of %zu (zlib %d)", k, size, zlib);
            expect_read_fail(path, SVO_ERR_FORMAT, NULL, what);
        }
        free(file);
    }
    svo_volume_free(&v);
}

/* The status a flipped header must give; file already holds the flip. */
static svo_status expected_header_flip(const unsigned char *file, size_t size, size_t byte)
{
    if (byte < 8)
        return SVO_ERR_FORMAT;
    if (byte == 8 || byte == 9) {
        unsigned major = (unsigned)(file[8] | file[9] << 8); /* file is the flipped one */
        return major == 0 ? SVO_ERR_FORMAT : SVO_ERR_VERSION;
    }
    if (byte >= 12 && byte < 16) {
        uint32_t hs = fx_get_u32(file + 12);
        if (hs < SVOL_HEADER || hs > 4096 || hs > size)
            return SVO_ERR_FORMAT;
    }
    return SVO_ERR_CHECKSUM; /* minor version and every field after the fixed 16 bytes */
}

static void test_bit_flips(void)
{
    svo_volume v = {0};
    make_fixture(FIX_NPOT, &v);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *file = expected_file(&v, zlib, &size);
        const char *path = svo_test_path("flip.svol");
        long bad = svo_test_failures;
        for (size_t byte = 0; byte < SVOL_HEADER && svo_test_failures - bad < 5; byte++)
            for (int bit = 0; bit < 8; bit++) {
                file[byte] ^= (unsigned char)(1u << bit);
                fx_write_bytes(path, file, size);
                svo_status want = expected_header_flip(file, size, byte);
                file[byte] ^= (unsigned char)(1u << bit);
                /* byte 12..15 flips to a larger header size still inside the file can end in
                 * either check; everywhere else the expected status is exact. */
                char what[128];
                snprintf(what, sizeof what, "header byte %zu bit %d (zlib %d)", byte, bit, zlib);
                if (byte >= 12 && byte < 16 && want == SVO_ERR_CHECKSUM) {
                    svo_volume out;
                    svo_error err = {0};
                    svo_status st = svo_volume_read(path, NULL, &out, NULL, &err);
                    CHECKF(st == SVO_ERR_CHECKSUM || st == SVO_ERR_FORMAT, "%s: status %d", what, (int)st);
                    CHECKF(fx_msg_ok(err.message, path, 1), "%s: \"%s\"", what, err.message);
                    CHECK(fx_all_zero(&out, sizeof out));
                } else {
                    expect_read_fail(path, want, want == SVO_ERR_CHECKSUM && byte >= 16 ? "byte 188:" : NULL, what);
                }
            }
        /* A sample of payload bits: never accepted with different data, never a crash. */
        int accepted_same = 0;
        for (int s = 0; s < 300; s++) {
            size_t byte = SVOL_HEADER + (size_t)fx_rng(&rng_state) % (size - SVOL_HEADER);
            int bit = (int)(fx_rng(&rng_state) % 8);
            file[byte] ^= (unsigned char)(1u << bit);
            fx_write_bytes(path, file, size);
            file[byte] ^= (unsigned char)(1u << bit);
            svo_volume out;
            svo_error err = {0};
            svo_status st = svo_volume_read(path, NULL, &out, NULL, &err);
            if (st == SVO_OK) {
                /* Only a deflate padding bit may flip unnoticed: the data must be unchanged. */
                CHECKF(zlib && volumes_identical(&v, &out), "payload byte %zu bit %d accepted", byte, bit);
                accepted_same++;
                svo_volume_free(&out);
                continue;
            }
            CHECKF(st == SVO_ERR_FORMAT || st == SVO_ERR_CHECKSUM, "payload byte %zu bit %d: status %d: %s",
                   byte, bit, (int)st, err.message);
            CHECKF(fx_msg_ok(err.message, path, 1), "payload flip: \"%s\"", err.message);
            CHECK(fx_all_zero(&out, sizeof out));
        }
        (void)accepted_same; /* deflate is redundant: some flips inflate to the same bytes */
        free(file);
    }
    svo_volume_free(&v);
}

static void test_header_forgeries(void)
{
    svo_volume v = {0};
    make_fixture(FIX_NPOT, &v);
    for (int zlib = 0; zlib < 2; zlib++) {
        size_t size = 0;
        unsigned char *good = expected_file(&v, zlib, &size);
        unsigned char *f = malloc(size + 16);
        const char *path = svo_test_path("forge.svol");
#define RESET() memcpy(f, good, size)
#define FAIL_FIXED(want, needle, what) (fx_fix_crc(f, SVOL_HEADER), fx_write_bytes(path, f, size), \
                                         expect_read_fail(path, want, needle, what))
        RESET();
        fx_write_bytes(path, f, size);
        svo_volume ok = {0};
        svo_error err = {0};
        CHECKF(svo_volume_read(path, NULL, &ok, NULL, &err) == SVO_OK, "unforged: %s", err.message);
        svo_volume_free(&ok);

        RESET(); f[3] = 'X'; fx_write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte 0:", "wrong magic");
        RESET(); memcpy(f, FX_SVOP_MAGIC, 8); FAIL_FIXED(SVO_ERR_FORMAT, "byte 0:", ".svo magic in a .svol");

        /* Version: checked before the CRC, so both orders give VERSION with the same text. */
        RESET(); fx_put_u16(f + SVOL_MAJOR, 2); fx_write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_VERSION,
                         "byte 8: file version 2.0 is newer than this build (supports up to 1.0)",
                         "version 2.0, stale CRC");
        RESET(); fx_put_u16(f + SVOL_MAJOR, 2);
        FAIL_FIXED(SVO_ERR_VERSION, "file version 2.0 is newer than this build (supports up to 1.0)",
                   "version 2.0, CRC fixed");
        RESET(); fx_put_u16(f + SVOL_MAJOR, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 8:", "version 0");
        RESET(); fx_put_u16(f + SVOL_MINOR, 7); fx_fix_crc(f, SVOL_HEADER); fx_write_bytes(path, f, size);
        {
            svo_volume m = {0};
            svo_file_info info = {0};
            CHECKF(svo_volume_read(path, NULL, &m, &info, &err) == SVO_OK, "minor 1.7: %s", err.message);
            CHECK(info.minor == 7 && volumes_identical(&v, &m));
            svo_volume_free(&m);
        }
        {
            /* A newer minor appends header fields before the CRC (FORMAT.md). */
            unsigned char *big = malloc(size + 16);
            memcpy(big, good, 188);
            memset(big + 188, 0xa5, 16);
            fx_put_u16(big + SVOL_MINOR, 3);
            fx_put_u32(big + SVOL_HSIZE, 208);
            memcpy(big + 208, good + SVOL_HEADER, size - SVOL_HEADER);
            fx_fix_crc(big, 208);
            fx_write_bytes(path, big, size + 16);
            svo_volume m = {0};
            svo_file_info info = {0};
            CHECKF(svo_volume_read(path, NULL, &m, &info, &err) == SVO_OK, "208-byte header: %s", err.message);
            CHECK(info.header_size == 208 && info.minor == 3 && volumes_identical(&v, &m));
            svo_volume_free(&m);
            free(big);
        }
        RESET(); fx_put_u32(f + SVOL_HSIZE, 100); FAIL_FIXED(SVO_ERR_FORMAT, "byte 12:", "header size 100");
        RESET(); fx_put_u32(f + SVOL_HSIZE, 1u << 20); FAIL_FIXED(SVO_ERR_FORMAT, "byte 12:", "header size 1M");

        /* Header CRC: a forged field with a stale CRC is a CHECKSUM error; with the CRC fixed
         * the semantic check must still catch it. */
        RESET(); fx_put_i32(f + SVOL_DIMS, 0); fx_write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 188:", "dims 0, stale CRC");
        RESET(); fx_put_i32(f + SVOL_DIMS, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 16:", "dims 0");
        RESET(); fx_put_i32(f + SVOL_DIMS + 8, -3); FAIL_FIXED(SVO_ERR_FORMAT, "byte 24:", "dims -3");
        RESET(); fx_put_i32(f + SVOL_DIMS + 4, SVO_MAX_DIM + 1); FAIL_FIXED(SVO_ERR_LIMIT, "byte 20:", "dims 65537");
        RESET(); fx_put_f64(f + SVOL_XFORM + 8 * 5, NAN); FAIL_FIXED(SVO_ERR_FORMAT, "byte 80:", "NaN transform");
        RESET(); fx_put_f64(f + SVOL_XFORM + 8 * 11, INFINITY); FAIL_FIXED(SVO_ERR_FORMAT, "byte 128:", "inf translation");
        RESET(); for (int i = 0; i < 12; i++) fx_put_f64(f + SVOL_XFORM + 8 * i, 0.0);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 40:", "singular transform");
        /* FIX_NPOT fills its whole 5x3x2 brick grid: 30 bricks. */
        RESET(); fx_put_u64(f + SVOL_BRICKS, v.brick_count + 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 136:", "more bricks than the grid holds");
        RESET(); fx_put_u64(f + SVOL_BRICKS, v.brick_count - 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 176:", "brick count -1 (records left over)");
        RESET(); fx_put_u64(f + SVOL_BRICKS, 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 176:", "brick count 1 (decoded size too large for it)");
        RESET(); fx_put_u64(f + SVOL_BRICKS, UINT64_MAX); FAIL_FIXED(SVO_ERR_FORMAT, "byte 136:", "brick count 2^64-1");
        RESET(); fx_put_u64(f + SVOL_DECODED, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 176:", "decoded 0");
        RESET(); fx_put_u64(f + SVOL_DECODED, UINT64_MAX); FAIL_FIXED(SVO_ERR_FORMAT, "byte 176:", "decoded 2^64-1");
        RESET(); fx_put_u64(f + SVOL_ACTIVE, fx_get_u64(good + SVOL_ACTIVE) + 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 144:", "active voxels +1");
        RESET(); fx_put_u64(f + SVOL_ACTIVE, v.brick_count * 512 + 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte 144:", "active voxels beyond the bricks");
        RESET(); fx_put_f32(f + SVOL_VMAX, 1.0f); FAIL_FIXED(SVO_ERR_FORMAT, "byte 144:", "max forged");
        RESET(); fx_put_f32(f + SVOL_VMIN, NAN); FAIL_FIXED(SVO_ERR_FORMAT, "byte 144:", "min NaN");
        RESET(); fx_put_u32(f + SVOL_EDGE, 16); FAIL_FIXED(SVO_ERR_FORMAT, "byte 160:", "brick edge 16");
        RESET(); fx_put_u32(f + SVOL_ENCODING, 2); FAIL_FIXED(SVO_ERR_FORMAT, "byte 164:", "encoding 2");
        RESET(); fx_put_u32(f + SVOL_ENCODING, zlib ? 0 : 1);
        FAIL_FIXED(SVO_ERR_FORMAT, "byte ", "encoding swapped");
        RESET(); fx_put_u64(f + SVOL_PAYLOAD, size - SVOL_HEADER + 1); FAIL_FIXED(SVO_ERR_FORMAT, "byte 168:", "payload +1");
        RESET(); fx_put_u64(f + SVOL_PAYLOAD, 0); FAIL_FIXED(SVO_ERR_FORMAT, "byte 168:", "payload 0");
        /* raw: the payload no longer matches the decoded size; zlib: bytes missing at the end. */
        RESET(); fx_put_u64(f + SVOL_DECODED, fx_get_u64(good + SVOL_DECODED) + 4);
        FAIL_FIXED(SVO_ERR_FORMAT, zlib ? "byte " : "byte 168:", "decoded +4");
        RESET(); fx_put_u64(f + SVOL_DECODED, fx_get_u64(good + SVOL_DECODED) - 4);
        FAIL_FIXED(SVO_ERR_FORMAT, zlib ? "byte " : "byte 168:", "decoded -4");
        RESET(); fx_put_u32(f + SVOL_DATA_CRC, fx_get_u32(good + SVOL_DATA_CRC) ^ 1);
        FAIL_FIXED(SVO_ERR_CHECKSUM, "byte 184:", "payload CRC");
        RESET(); fx_put_u32(f + SVOL_HEADER_CRC, fx_get_u32(good + SVOL_HEADER_CRC) ^ 0x80000000u);
        fx_write_bytes(path, f, size);
        expect_read_fail(path, SVO_ERR_CHECKSUM, "byte 188:", "header CRC");

        /* Trailing garbage: as is, then with the payload size grown to cover it. */
        RESET(); memcpy(f + size, "garbage!", 8); fx_write_bytes(path, f, size + 8);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte 168:", "trailing garbage");
        fx_put_u64(f + SVOL_PAYLOAD, size + 8 - SVOL_HEADER); fx_fix_crc(f, SVOL_HEADER);
        fx_write_bytes(path, f, size + 8);
        expect_read_fail(path, SVO_ERR_FORMAT, "byte ", "trailing garbage inside the payload size");
#undef RESET
#undef FAIL_FIXED
        free(f);
        free(good);
    }
    svo_volume_free(&v);
}

/* Records forged with every CRC right: the record checks are what must fire. Two bricks in
 * a 20x9x16 grid (3x2x2 bricks); the second record is the bad one unless noted. */
static void test_record_forgeries(void)
{
    const int32_t dims[3] = {20, 9, 16};
    const double eye[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    enum { CASES = 15 };
    const char *what[CASES] = {"brick outside the grid", "negative coord", "bricks out of order",
                               "repeated brick", "NaN voxel", "negative voxel", "infinite voxel",
                               "smoke outside dims in an edge brick", "an active voxel holding 0",
                               "count above the mask", "count below the mask", "brick with no voxel",
                               "count 513", "decoded size past the last record",
                               "decoded size inside the last record"};
    for (int zlib = 0; zlib < 2; zlib++)
        for (int c = 0; c < CASES; c++) {
            int32_t coords[2][3] = {{0, 0, 0}, {2, 1, 1}};
            uint64_t mask[2][8] = {{0}};
            float vals[2][512];
            uint32_t count[2], nvals[2];
            for (int b = 0; b < 2; b++) {
                /* voxels 0..3 (x < 4, y = z = 0), values 0.5 + b .. */
                mask[b][0] = 0xf;
                for (int k = 0; k < 4; k++)
                    vals[b][k] = 0.5f + (float)b + 0.25f * (float)k;
                count[b] = nvals[b] = 4;
            }
            switch (c) {
            case 0: coords[1][0] = 3; break;
            case 1: coords[1][1] = -1; break;
            case 2: coords[0][0] = 2; coords[0][1] = 1; coords[0][2] = 1;
                    coords[1][0] = 0; coords[1][1] = 0; coords[1][2] = 1; break;
            case 3: memcpy(coords[1], coords[0], sizeof coords[0]); break;
            case 4: vals[1][3] = NAN; break;
            case 5: vals[1][3] = -1.0f; break;
            case 6: vals[1][3] = INFINITY; break;
            case 7: mask[1][0] = 0x2f; vals[1][4] = 1.0f; count[1] = nvals[1] = 5; break; /* x = 21 */
            case 8: vals[1][2] = 0.0f; break;
            case 9: count[1] = nvals[1] = 5; vals[1][4] = 1.0f; break;
            case 10: count[1] = nvals[1] = 3; break;
            case 11: mask[1][0] = 0; count[1] = nvals[1] = 0; break;
            case 12: count[1] = 513; break;
            default: break;
            }
            unsigned char rec[2 * SVOL_RECORD_MAX + 16];
            size_t n0 = put_record(rec, coords[0], count[0], mask[0], vals[0], nvals[0]);
            size_t n = n0 + put_record(rec + n0, coords[1], count[1], mask[1], vals[1], nvals[1]);
            fx_svol_fields f;
            memset(&f, 0, sizeof f);
            f.major = 1;
            memcpy(f.dims, dims, sizeof f.dims);
            memcpy(f.xform, eye, sizeof eye);
            f.bricks = 2;
            f.edge = 8;
            f.active = 8;
            f.vmin = 0.5f;
            f.vmax = 2.25f;
            if (c == 13) {
                memset(rec + n, 0, 8);
                n += 8;
            }
            if (c == 14)
                n -= 4;
            f.decoded = n;
            size_t size = 0;
            unsigned char *file;
            if (zlib) {
                size_t zn = 0;
                unsigned char *z = fx_deflate(rec, n, 6, &zn);
                file = fx_svol_bytes(&f, z, zn, 1, fx_crc(rec, n), &size);
                free(z);
            } else {
                file = fx_svol_bytes(&f, rec, n, 0, fx_crc(rec, n), &size);
            }
            const char *path = svo_test_path("record.svol");
            fx_write_bytes(path, file, size);
            char label[96];
            snprintf(label, sizeof label, "%s (zlib %d)", what[c], zlib);
            /* Named by the bad record's first byte: in the file (raw) or the decoded payload. */
            char needle[48];
            if (c == 13)
                snprintf(needle, sizeof needle, "byte 176:");
            else if (c == 14)
                snprintf(needle, sizeof needle, "byte ");
            else if (zlib)
                snprintf(needle, sizeof needle, "decoded payload byte %zu:", n0);
            else
                snprintf(needle, sizeof needle, ": byte %zu:", SVOL_HEADER + n0);
            expect_read_fail(path, SVO_ERR_FORMAT, needle, label);
            free(file);
        }

    /* The honest version of the same file reads. */
    int32_t c0[3] = {0, 0, 0};
    float vals[512] = {0};
    vals[0] = 1.0f;
    unsigned char rec[SVOL_RECORD_MAX];
    size_t n = brick_record(rec, c0, vals);
    CHECK(n == SVOL_RECORD_FIXED + 4);
    fx_svol_fields f;
    memset(&f, 0, sizeof f);
    f.major = 1;
    memcpy(f.dims, dims, sizeof f.dims);
    memcpy(f.xform, eye, sizeof eye);
    f.bricks = 1;
    f.edge = 8;
    f.active = 1;
    f.vmin = f.vmax = 1.0f;
    f.decoded = n;
    size_t size = 0;
    unsigned char *file = fx_svol_bytes(&f, rec, n, 0, fx_crc(rec, n), &size);
    const char *path = svo_test_path("record-ok.svol");
    fx_write_bytes(path, file, size);
    svo_volume v = {0};
    svo_error err = {0};
    CHECKF(svo_volume_read(path, NULL, &v, NULL, &err) == SVO_OK, "%s", err.message);
    CHECK(v.brick_count == 1 && svo_volume_get(&v, 0, 0, 0) == 1.0f && svo_volume_get(&v, 1, 0, 0) == 0.0f);
    svo_volume_free(&v);
    free(file);
}

/* Declared 1 brick; the stream goes on to 100 MB of zeros. Must stop at once. */
static void test_zlib_bombs(void)
{
    const double eye[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    unsigned char rec[SVOL_RECORD_MAX];
    const int32_t c0[3] = {0, 0, 0};
    float one[512] = {0};
    one[0] = 1.0f;
    const size_t rn = brick_record(rec, c0, one);
    size_t have = 0;
    unsigned char *out = fx_deflate_bomb(rec, rn, 100, &have);
    fx_svol_fields f;
    memset(&f, 0, sizeof f);
    f.major = 1;
    f.dims[0] = f.dims[1] = f.dims[2] = 8;
    memcpy(f.xform, eye, sizeof eye);
    f.bricks = 1;
    f.edge = 8;
    f.decoded = rn;
    f.active = 1;
    f.vmin = f.vmax = 1.0f;
    size_t size = 0;
    unsigned char *file = fx_svol_bytes(&f, out, have, 1, fx_crc(rec, rn), &size);
    const char *path = svo_test_path("bomb.svol");
    fx_write_bytes(path, file, size);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    expect_read_fail(path, SVO_ERR_FORMAT, "inflates beyond", "zlib bomb");
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    CHECKF(secs < 0.5, "zlib bomb took %.3f s to reject", secs);
    free(file);

    /* A declared size no zlib stream of this length can produce: rejected from the header. */
    size_t zn = 0;
    unsigned char *z1 = fx_deflate(rec, rn, 9, &zn);
    f.dims[0] = f.dims[1] = f.dims[2] = 8192;
    f.bricks = 1u << 20;
    f.decoded = (uint64_t)f.bricks * rn;
    file = fx_svol_bytes(&f, z1, zn, 1, fx_crc(rec, rn), &size);
    fx_write_bytes(path, file, size);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte 176:", "declared size beyond zlib's ratio");
    clock_gettime(CLOCK_MONOTONIC, &t1);
    secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    CHECKF(secs < 0.1, "ratio check took %.3f s", secs);
    free(file);
    /* ...and a declared size zlib could reach but this stream does not: caught as it ends. */
    f.dims[0] = f.dims[1] = f.dims[2] = 16;
    f.bricks = 2;
    f.decoded = 2 * rn;
    file = fx_svol_bytes(&f, z1, zn, 1, fx_crc(rec, rn), &size);
    fx_write_bytes(path, file, size);
    expect_read_fail(path, SVO_ERR_FORMAT, "byte ", "stream shorter than declared");
    free(file);
    free(z1);
    free(out);
}

static void test_bad_inputs(void)
{
    expect_read_fail(svo_test_tmpdir(), SVO_ERR_IO, NULL, "a directory");
    expect_read_fail(svo_test_path("no-such-file.svol"), SVO_ERR_IO, "No such file", "a missing file");
    const char *empty = svo_test_path("empty.svol");
    fx_write_bytes(empty, (const unsigned char *)"", 0);
    expect_read_fail(empty, SVO_ERR_FORMAT, "byte 0:", "an empty file");
    /* A .svo file handed to the volume reader. */
    svo_volume v = {0};
    make_fixture(FIX_UNIT, &v);
    svo_packed p = {0};
    p.depth = 1;
    p.dims[0] = p.dims[1] = p.dims[2] = 1;
    memcpy(p.index_to_world, v.index_to_world, sizeof p.index_to_world);
    svo_packed_update_world_box(&p);
    p.value_scale = 1.0;
    p.int_count = 8;
    int32_t nodes[8] = {-1, 0, 0, 0, 0, 0, 0, 0};
    p.nodes = nodes;
    p.leaf_count = 1;
    p.empty_count = 7;
    svo_error err = {0};
    const char *svo = svo_test_path("really.svo");
    CHECKF(svo_packed_write(svo, &p, NULL, &err) == SVO_OK, "%s", err.message);
    expect_read_fail(svo, SVO_ERR_FORMAT, "byte 0:", "a .svo file");
    svo_volume_free(&v);
}

/* Enough bricks for the reader's threads (a range each): the error named is the first bad
 * voxel in the file, whichever range it is in. One voxel per brick, raw, so record b starts
 * at byte 192 + 84 b. */
static void test_many_bricks(void)
{
    int32_t dims[3] = {160, 120, 120}; /* 20 x 15 x 15 = 4500 bricks */
    svo_volume v;
    svo_error err = {0};
    CHECK(svo_volume_init(&v, dims, &err) == SVO_OK);
    float vals[512] = {0};
    for (int b = 0; b < 4500; b++) {
        int32_t c[3] = {b % 20, b / 20 % 15, b / 300};
        vals[0] = 1.0f + (float)b;
        CHECK(svo_volume_add_brick(&v, c, vals, &err) == SVO_OK);
    }
    const char *path = svo_test_path("many.svol");
    svo_write_options raw = {0};
    raw.zlib_level = -1;
    CHECK(svo_volume_write(path, &v, &raw, &err) == SVO_OK);
    size_t size = 0;
    unsigned char *good = svo_test_read_file(path, &size);
    CHECK(good && size == 192 + 84 * 4500);
    /* Records are encoded on threads: the same bytes for any count, raw or zlib. */
    for (int zl = -1; zl <= 0; zl++) {
        unsigned char *first = NULL;
        size_t first_size = 0;
        for (int t = 1; t <= 3; t++) {
            svo_write_options wo = {0};
            wo.zlib_level = zl;
            wo.threads = t;
            const char *tp = svo_test_path("many-threads.svol");
            CHECK(svo_volume_write(tp, &v, &wo, &err) == SVO_OK);
            size_t n = 0;
            unsigned char *b = svo_test_read_file(tp, &n);
            if (t == 1) {
                first = b;
                first_size = n;
                CHECK(zl != -1 || (n == size && memcmp(b, good, n) == 0));
                svo_volume back1;
                CHECK(svo_volume_read(tp, NULL, &back1, NULL, &err) == SVO_OK && volumes_identical(&v, &back1));
                svo_volume_free(&back1);
            } else {
                CHECKF(b && n == first_size && memcmp(b, first, n) == 0, "zlib %d, %d threads: other bytes", zl, t);
                free(b);
            }
        }
        free(first);
    }
    svo_volume back;
    CHECK(svo_volume_read(path, NULL, &back, NULL, &err) == SVO_OK && volumes_identical(&v, &back));
    svo_volume_free(&back);
    const int bad[][2] = {{1000, 4400}, {2900, 4450}, {10, 4499}};
    for (int k = 0; k < 3 && good; k++) {
        unsigned char *file = malloc(size);
        memcpy(file, good, size);
        for (int i = 0; i < 2; i++) {
            const float minus = -1.0f;
            memcpy(file + 192 + 84 * (size_t)bad[k][i] + 80, &minus, 4); /* little-endian hosts */
        }
        /* The header CRC covers only the header: the value check speaks first. */
        fx_write_bytes(path, file, size);
        char needle[48];
        snprintf(needle, sizeof needle, ": byte %d:", 192 + 84 * bad[k][0]);
        expect_read_fail(path, SVO_ERR_FORMAT, needle, "bad voxels in two ranges");
        free(file);
    }
    free(good);
    svo_volume_free(&v);
}

int main(void)
{
    test_round_trips();
    test_many_bricks();
    test_truncation();
    test_bit_flips();
    test_header_forgeries();
    test_record_forgeries();
    test_zlib_bombs();
    test_bad_inputs();
    return svo_test_finish("test_volume_file");
}
