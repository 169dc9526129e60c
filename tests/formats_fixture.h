/* formats_fixture.h - what the formats tests (and test_pack, for its volumes) share: the
 * on-disk layouts written out as the test's own constants, an independent encoder for .svol
 * and .svo bytes (so files can be forged with every CRC right), the fixtures' generator and
 * dense-to-volume copy, file helpers and error-message checks (files are read back with
 * testutil.h's svo_test_read_file).
 *
 *   size_t n;
 *   unsigned char *b = fx_svo_bytes(&fields, payload, payload_size, enc, data_crc, &n);
 *   fx_put_u64(b + SVOP_INT_COUNT, 16);  fx_fix_crc(b, SVOP_HEADER);
 *   fx_write_file(path, b, n);
 *   CHECK_ERR(svo_packed_read(path, NULL, &p, NULL, &err), err, SVO_ERR_FORMAT, path, "byte 208:");
 *
 * Nothing here calls the library's encoders: expectations must not come from the code
 * under test. Every helper is static so each test file stands alone.
 */
#ifndef FORMATS_FIXTURE_H
#define FORMATS_FIXTURE_H

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

#include "svo_common.h"
#include "svo_packed.h"
#include "svo_volume.h"
#include "testutil.h"

/* .svol header: 192 bytes, little endian (formats/FORMAT.md); a brick record is 80 fixed
 * bytes and 4 per active voxel. */
enum {
    SVOL_MAGIC_AT = 0, SVOL_MAJOR = 8, SVOL_MINOR = 10, SVOL_HSIZE = 12, SVOL_DIMS = 16,
    SVOL_INDEX_MIN = 28, SVOL_XFORM = 40, SVOL_BRICKS = 136, SVOL_ACTIVE = 144, SVOL_VMIN = 152,
    SVOL_VMAX = 156, SVOL_EDGE = 160, SVOL_ENCODING = 164, SVOL_PAYLOAD = 168, SVOL_DECODED = 176,
    SVOL_DATA_CRC = 184, SVOL_HEADER_CRC = 188, SVOL_HEADER = 192,
    SVOL_RECORD_FIXED = 12 + 4 + 64, SVOL_RECORD_MAX = SVOL_RECORD_FIXED + 4 * 512
};

/* .svo header: 256 bytes, little endian (formats/FORMAT.md). */
enum {
    SVOP_MAGIC_AT = 0, SVOP_MAJOR = 8, SVOP_MINOR = 10, SVOP_HSIZE = 12, SVOP_DEPTH = 16,
    SVOP_RES = 20, SVOP_DIMS = 24, SVOP_INDEX_MIN = 36, SVOP_XFORM = 48, SVOP_WMIN = 144,
    SVOP_WMAX = 168, SVOP_SCALE = 192, SVOP_INT_COUNT = 200, SVOP_PARENTS = 208,
    SVOP_LEAVES = 216, SVOP_EMPTIES = 224, SVOP_ENCODING = 232, SVOP_PAYLOAD = 240,
    SVOP_DATA_CRC = 248, SVOP_HEADER_CRC = 252, SVOP_HEADER = 256
};

static const unsigned char FX_SVOL_MAGIC[8] = {'S', 'V', 'O', 'L', '\r', '\n', 0x1a, '\n'};
static const unsigned char FX_SVOP_MAGIC[8] = {'S', 'V', 'O', 'P', '\r', '\n', 0x1a, '\n'};

static inline void fx_put_u16(unsigned char *p, uint16_t v) { p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8); }
static inline void fx_put_u32(unsigned char *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static inline void fx_put_u64(unsigned char *p, uint64_t v) { for (int i = 0; i < 8; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static inline uint32_t fx_get_u32(const unsigned char *p) { return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24; }
static inline uint64_t fx_get_u64(const unsigned char *p) { return (uint64_t)fx_get_u32(p) | (uint64_t)fx_get_u32(p + 4) << 32; }
static inline void fx_put_i32(unsigned char *p, int32_t v) { fx_put_u32(p, (uint32_t)v); }
static inline void fx_put_f32(unsigned char *p, float v) { uint32_t u; memcpy(&u, &v, 4); fx_put_u32(p, u); }
static inline void fx_put_f64(unsigned char *p, double v) { uint64_t u; memcpy(&u, &v, 8); fx_put_u64(p, u); }

static inline uint32_t fx_crc(const void *data, size_t n)
{
    return (uint32_t)crc32(crc32(0L, Z_NULL, 0), (const Bytef *)data, (uInt)n);
}

/* Recomputes the header CRC (the last 4 bytes of the header). */
static inline void fx_fix_crc(unsigned char *file, size_t header_size)
{
    fx_put_u32(file + header_size - 4, fx_crc(file, header_size - 4));
}

static inline int fx_write_file(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    int ok = (n == 0 || fwrite(data, 1, n, f) == n);
    ok &= fclose(f) == 0;
    return ok ? 0 : -1;
}

/* fx_write_file, a failed write counted as a failed check. */
static inline void fx_write_bytes(const char *path, const unsigned char *b, size_t n)
{
    CHECKF(fx_write_file(path, b, n) == 0, "cannot write %s", path);
}

static inline int fx_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* The fixtures' generator: x = 1664525 x + 1013904223 (mod 2^32), its top 24 bits; a test
 * rebuilds a fixture identically by resetting *state to the fixture's seed. */
static inline uint32_t fx_rng(uint32_t *state)
{
    *state = *state * 1664525u + 1013904223u;
    return *state >> 8;
}

/* A dense grid (x fastest) into a volume, brick by brick in ascending order. */
static inline void fx_volume_from_dense(svo_volume *v, const int32_t dims[3], const float *dense)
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

/* svo_packed_write_fill's fill, svo_build_write's way: src's array in consecutive pieces
 * (checked: each asked in order, a multiple of 8 ints), its counts into target only after
 * the last. */
typedef struct fx_piece_fill {
    const svo_packed *src;
    svo_packed *target;
    size_t next;
    int calls;
} fx_piece_fill;

static inline svo_status fx_fill_pieces(void *user, int32_t *dst, size_t first, size_t count,
                                        svo_error *err)
{
    (void)err;
    fx_piece_fill *f = user;
    CHECK(first == f->next && count % 8 == 0);
    memcpy(dst, f->src->nodes + first, count * sizeof *dst);
    f->next = first + count;
    f->calls++;
    if (f->next == f->src->int_count) {
        f->target->parent_count = f->src->parent_count;
        f->target->leaf_count = f->src->leaf_count;
        f->target->empty_count = f->src->empty_count;
    }
    return SVO_OK;
}

/* Compresses with zlib (compress2), independent of the library's stream writer. */
static inline unsigned char *fx_deflate(const void *data, size_t n, int level, size_t *out_n)
{
    *out_n = 0;
    uLongf cap = compressBound((uLong)n);
    unsigned char *out = malloc(cap);
    if (!out || compress2(out, &cap, (const Bytef *)data, (uLong)n, level) != Z_OK) {
        free(out);
        return NULL;
    }
    *out_n = (size_t)cap;
    return out;
}

/* A zlib bomb: head (head_n bytes, none when NULL) and then mb MiB of zeros, deflated at
 * level 9 a MiB at a time (malloc'd, *n bytes). */
static inline unsigned char *fx_deflate_bomb(const void *head, size_t head_n, size_t mb, size_t *n)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    CHECK(deflateInit(&z, 9) == Z_OK);
    size_t cap = 1 << 20, have = 0, chunks = (head ? 1 : 0) + mb;
    unsigned char *out = malloc(cap);
    unsigned char *zeros = calloc(1, 1 << 20);
    for (size_t chunk = 0; chunk < chunks; chunk++) {
        int first = head && chunk == 0;
        z.next_in = first ? (Bytef *)head : zeros;
        z.avail_in = first ? (uInt)head_n : 1u << 20;
        int flush = chunk + 1 == chunks ? Z_FINISH : Z_NO_FLUSH, zr;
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

/* Fields of a .svo header, set by the test. */
typedef struct fx_svo_fields {
    uint16_t major, minor;
    uint32_t depth;
    int32_t dims[3], index_min[3];
    double xform[12], wmin[3], wmax[3], scale;
    uint64_t int_count, parents, leaves, empties;
} fx_svo_fields;

/* A .svo file: header from f, then the payload as given (already encoded), data_crc the
 * CRC-32 of the decoded array. Both CRCs right. */
static inline unsigned char *fx_svo_bytes(const fx_svo_fields *f, const void *payload,
                                          size_t payload_size, uint32_t encoding,
                                          uint32_t data_crc, size_t *size)
{
    unsigned char *b = calloc(1, SVOP_HEADER + payload_size);
    memcpy(b, FX_SVOP_MAGIC, 8);
    fx_put_u16(b + SVOP_MAJOR, f->major);
    fx_put_u16(b + SVOP_MINOR, f->minor);
    fx_put_u32(b + SVOP_HSIZE, SVOP_HEADER);
    fx_put_u32(b + SVOP_DEPTH, f->depth);
    fx_put_u32(b + SVOP_RES, f->depth < 32 ? 1u << f->depth : 0);
    for (int a = 0; a < 3; a++) {
        fx_put_i32(b + SVOP_DIMS + 4 * a, f->dims[a]);
        fx_put_i32(b + SVOP_INDEX_MIN + 4 * a, f->index_min[a]);
        fx_put_f64(b + SVOP_WMIN + 8 * a, f->wmin[a]);
        fx_put_f64(b + SVOP_WMAX + 8 * a, f->wmax[a]);
    }
    for (int i = 0; i < 12; i++)
        fx_put_f64(b + SVOP_XFORM + 8 * i, f->xform[i]);
    fx_put_f64(b + SVOP_SCALE, f->scale);
    fx_put_u64(b + SVOP_INT_COUNT, f->int_count);
    fx_put_u64(b + SVOP_PARENTS, f->parents);
    fx_put_u64(b + SVOP_LEAVES, f->leaves);
    fx_put_u64(b + SVOP_EMPTIES, f->empties);
    fx_put_u32(b + SVOP_ENCODING, encoding);
    fx_put_u64(b + SVOP_PAYLOAD, payload_size);
    fx_put_u32(b + SVOP_DATA_CRC, data_crc);
    if (payload_size)
        memcpy(b + SVOP_HEADER, payload, payload_size);
    fx_fix_crc(b, SVOP_HEADER);
    *size = SVOP_HEADER + payload_size;
    return b;
}

/* Fields of a .svol header; the test fills the counts it wants (forged or not). */
typedef struct fx_svol_fields {
    uint16_t major, minor;
    int32_t dims[3], index_min[3];
    double xform[12];
    uint64_t bricks, active;
    float vmin, vmax;
    uint32_t edge;
    uint64_t decoded;
} fx_svol_fields;

static inline unsigned char *fx_svol_bytes(const fx_svol_fields *f, const void *payload,
                                           size_t payload_size, uint32_t encoding,
                                           uint32_t data_crc, size_t *size)
{
    unsigned char *b = calloc(1, SVOL_HEADER + payload_size);
    memcpy(b, FX_SVOL_MAGIC, 8);
    fx_put_u16(b + SVOL_MAJOR, f->major);
    fx_put_u16(b + SVOL_MINOR, f->minor);
    fx_put_u32(b + SVOL_HSIZE, SVOL_HEADER);
    for (int a = 0; a < 3; a++) {
        fx_put_i32(b + SVOL_DIMS + 4 * a, f->dims[a]);
        fx_put_i32(b + SVOL_INDEX_MIN + 4 * a, f->index_min[a]);
    }
    for (int i = 0; i < 12; i++)
        fx_put_f64(b + SVOL_XFORM + 8 * i, f->xform[i]);
    fx_put_u64(b + SVOL_BRICKS, f->bricks);
    fx_put_u64(b + SVOL_ACTIVE, f->active);
    fx_put_f32(b + SVOL_VMIN, f->vmin);
    fx_put_f32(b + SVOL_VMAX, f->vmax);
    fx_put_u32(b + SVOL_EDGE, f->edge);
    fx_put_u32(b + SVOL_ENCODING, encoding);
    fx_put_u64(b + SVOL_PAYLOAD, payload_size);
    fx_put_u64(b + SVOL_DECODED, f->decoded);
    fx_put_u32(b + SVOL_DATA_CRC, data_crc);
    if (payload_size)
        memcpy(b + SVOL_HEADER, payload, payload_size);
    fx_fix_crc(b, SVOL_HEADER);
    *size = SVOL_HEADER + payload_size;
    return b;
}

/* 1 when msg is "PATH: ..." and holds "byte N" (N decimal) after the path. */
static inline int fx_msg_ok(const char *msg, const char *path, int need_byte)
{
    size_t n = strlen(path);
    if (strncmp(msg, path, n) != 0 || msg[n] != ':' || msg[n + 1] != ' ')
        return 0;
    if (!need_byte)
        return 1;
    for (const char *s = msg + n; (s = strstr(s, "byte ")) != NULL; s += 5)
        if (s[5] >= '0' && s[5] <= '9')
            return 1;
    return 0;
}

static inline int fx_all_zero(const void *p, size_t n)
{
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++)
        if (b[i])
            return 0;
    return 1;
}

/* Checks a failed read: the status, err's copy of it, the message's shape and (if not
 * NULL) a substring it must hold. */
#define CHECK_ERR(call, err, want, path, needle)                                              \
    do {                                                                                      \
        svo_status st_ = (call);                                                              \
        const char *needle_ = (needle);                                                       \
        CHECKF(st_ == (want) && (err).status == (want), "%s: status %d, want %d: %s", (path), \
               (int)st_, (int)(want), (err).message);                                         \
        CHECKF(fx_msg_ok((err).message, (path), (want) != SVO_ERR_IO), "message \"%s\"",     \
               (err).message);                                                                \
        if (needle_)                                                                          \
            CHECKF(strstr((err).message, needle_) != NULL, "message \"%s\" lacks \"%s\"",     \
                   (err).message, needle_);                                                   \
    } while (0)

#endif
