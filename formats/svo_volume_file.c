/* .svol reading and writing; the layout is in formats/FORMAT.md. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "svo_io.h"
#include "svo_packed.h"
#include "svo_transform.h"
#include "svo_volume.h"

static const unsigned char SVOL_MAGIC[8] = {'S', 'V', 'O', 'L', '\r', '\n', 0x1a, '\n'};
/* A brick record: coords (3 x i32), active count (u32), 512-bit occupancy mask (8 x u64,
 * bit i = voxel i), then the active voxels' values in voxel order. Zeros are not stored: a
 * 512^3 thesis volume decodes 35 MB instead of the 220 MB that full bricks would take. */
enum { RECORD_FIXED = 12 + 4 + 64, RECORD_MAX = RECORD_FIXED + 4 * SVO_BRICK_VOXELS, MAX_HEADER = 4096 };

static int64_t bricks_along(int32_t dim) { return ((int64_t)dim + SVO_BRICK - 1) / SVO_BRICK; }

/* Encodes one brick and widens *mn, *mx by its active values; returns the record's length.
 * The mask first, then only its set bits: smoke's mixed bricks make a branch per voxel
 * mispredict (the sandbox's stream of a 256^3 import spent 23 ms on it). */
static size_t encode_record(unsigned char *rec, const int32_t *c, const float *vals, float *mn, float *mx)
{
    unsigned char *out = rec + RECORD_FIXED;
    uint32_t count = 0;
    float lo = *mn, hi = *mx;
    for (int w = 0; w < 8; w++) {
        const float *v = vals + 64 * w;
        uint64_t mask = 0;
        for (int k = 0; k < 64; k++)
            mask |= (uint64_t)(v[k] > 0.0f) << k;
        svo_put_u64(rec + 16 + 8 * w, mask);
        for (; mask; mask &= mask - 1) {
            float d = v[__builtin_ctzll(mask)];
            svo_put_f32(out + 4 * count++, d);
            lo = d < lo ? d : lo;
            hi = d > hi ? d : hi;
        }
    }
    for (int a = 0; a < 3; a++)
        svo_put_i32(rec + 4 * a, c[a]);
    svo_put_u32(rec + 12, count);
    *mn = lo;
    *mx = hi;
    return RECORD_FIXED + 4 * (size_t)count;
}

/* Record encoding on threads: each encodes a run of bricks into its own buffer, the
 * caller writes the buffers in order, so the bytes never depend on the thread count. */
enum { ENCODE_BRICKS = 2048 };

typedef struct encode_part {
    unsigned char *buf;       /* cap bytes: room for ENCODE_BRICKS records (svo_huge_alloc) */
    size_t cap;
    size_t lo, hi, len;
    uint64_t active;
    float mn, mx;
    uint32_t crc;             /* of buf[0, len), when the job asks for it */
} encode_part;

typedef struct encode_job {
    const svo_volume *v;
    int crc;                  /* 1: each part also takes its CRC-32 (raw output to a descriptor) */
    encode_part part[SVO_PARALLEL_MAX_THREADS];
} encode_job;

static void encode_range(void *ctx, int t)
{
    encode_job *j = ctx;
    encode_part *p = &j->part[t];
    p->len = 0;
    for (size_t b = p->lo; b < p->hi; b++) {
        const float *vals = &j->v->brick_values[(size_t)SVO_BRICK_VOXELS * b];
        unsigned char *rec = p->buf + p->len;
        size_t n = encode_record(rec, &j->v->brick_coords[3 * b], vals, &p->mn, &p->mx);
        p->active += (n - RECORD_FIXED) / 4;
        p->len += n;
    }
    if (j->crc)
        p->crc = (uint32_t)crc32(0L, p->buf, (uInt)p->len);
}

/* Encodes the next threads x ENCODE_BRICKS bricks from brick b, one range per thread. */
static void encode_next(encode_job *job, int threads, size_t b)
{
    size_t n = job->v->brick_count;
    for (int t = 0; t < threads; t++) {
        size_t lo = b + (size_t)t * ENCODE_BRICKS;
        job->part[t].lo = lo < n ? lo : n;
        job->part[t].hi = lo + ENCODE_BRICKS < n ? lo + ENCODE_BRICKS : n;
    }
    svo_parallel_for(threads, encode_range, job);
}

/* A job of threads parts for v, each buffer sized for its share of the bricks; NULL when
 * out of memory. */
static encode_job *encode_job_new(const svo_volume *v, int threads, int crc)
{
    encode_job *job = calloc(1, sizeof *job);
    if (!job)
        return NULL;
    job->v = v;
    job->crc = crc;
    /* A small volume's records need less room than a whole part. */
    size_t bricks = v->brick_count < ENCODE_BRICKS ? (v->brick_count ? v->brick_count : 1) : ENCODE_BRICKS;
    for (int t = 0; t < threads; t++) {
        job->part[t].cap = bricks * RECORD_MAX;
        job->part[t].buf = svo_huge_alloc(job->part[t].cap);
        job->part[t].mn = INFINITY;
        if (!job->part[t].buf) {
            for (int k = 0; k < t; k++)
                svo_huge_free(job->part[k].buf, job->part[k].cap);
            free(job);
            return NULL;
        }
    }
    return job;
}

/* The header's active count, minimum and maximum over every part; frees job (may be NULL). */
static void encode_job_free(encode_job *job, int threads, uint64_t *active, float *vmin,
                            float *vmax)
{
    *active = 0;
    *vmin = INFINITY;
    *vmax = 0.0f;
    for (int t = 0; job && t < threads; t++) {
        *active += job->part[t].active;
        *vmin = job->part[t].mn < *vmin ? job->part[t].mn : *vmin;
        *vmax = job->part[t].mx > *vmax ? job->part[t].mx : *vmax;
        svo_huge_free(job->part[t].buf, job->part[t].cap);
    }
    free(job);
    if (!*active)
        *vmin = *vmax = 0.0f;
}

/* The 192-byte header (FORMAT.md), its CRC included. */
static void fill_header(unsigned char *h, const svo_volume *v, uint64_t active, float vmin, float vmax,
                        uint32_t encoding, uint64_t payload, uint64_t decoded, uint32_t crc)
{
    memcpy(h, SVOL_MAGIC, 8);
    svo_put_u16(h + 8, SVO_VOLUME_VERSION_MAJOR);
    svo_put_u16(h + 10, SVO_VOLUME_VERSION_MINOR);
    svo_put_u32(h + 12, SVO_VOLUME_HEADER_SIZE);
    for (int a = 0; a < 3; a++) {
        svo_put_i32(h + 16 + 4 * a, v->dims[a]);
        svo_put_i32(h + 28 + 4 * a, v->index_min[a]);
    }
    for (int i = 0; i < 12; i++)
        svo_put_f64(h + 40 + 8 * i, v->index_to_world[i]);
    svo_put_u64(h + 136, v->brick_count);
    svo_put_u64(h + 144, active);
    svo_put_f32(h + 152, vmin);
    svo_put_f32(h + 156, vmax);
    svo_put_u32(h + 160, SVO_BRICK);
    svo_put_u32(h + 164, encoding);
    svo_put_u64(h + 168, payload);
    svo_put_u64(h + 176, decoded);
    svo_put_u32(h + 184, crc);
    svo_put_u32(h + 188, (uint32_t)crc32(0L, h, 188));
}

svo_status svo_volume_write(const char *path, const svo_volume *v, const svo_write_options *opt,
                            svo_error *err)
{
    svo_write_options defaults = {0};
    if (!opt)
        opt = &defaults;
    svo_atomic out;
    svo_status st = svo_atomic_begin(&out, path, err);
    if (st != SVO_OK)
        return st;
    unsigned char h[SVO_VOLUME_HEADER_SIZE] = {0};
    svo_payload_writer pw;
    memset(&pw, 0, sizeof pw); /* freed below even when begin is never reached */
    st = svo_atomic_write(&out, h, sizeof h, err); /* placeholder; filled in below */
    if (st == SVO_OK)
        st = svo_payload_writer_begin(&pw, &out, opt->zlib_level, opt->threads, err);
    int threads = v->brick_count >= 2 * ENCODE_BRICKS ? svo_parallel_threads() : 1;
    if (opt->threads > 0 && opt->threads < threads)
        threads = opt->threads;
    encode_job *job = st == SVO_OK ? encode_job_new(v, threads, 0) : NULL;
    if (st == SVO_OK && !job)
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    uint64_t decoded = 0;
    for (size_t b = 0; st == SVO_OK && b < v->brick_count;) {
        encode_next(job, threads, b);
        for (int t = 0; st == SVO_OK && t < threads; t++) {
            decoded += job->part[t].len;
            st = svo_payload_writer_write(&pw, job->part[t].buf, job->part[t].len, err);
        }
        b = job->part[threads - 1].hi;
        if (opt->progress)
            opt->progress((double)b / (double)v->brick_count, opt->user);
    }
    uint64_t active;
    float vmin, vmax;
    encode_job_free(job, threads, &active, &vmin, &vmax);
    if (st == SVO_OK)
        st = svo_payload_writer_end(&pw, err);
    if (st == SVO_OK) {
        fill_header(h, v, active, vmin, vmax, pw.encoding, pw.payload_size, decoded, pw.crc);
        st = svo_atomic_write_at(&out, 0, h, sizeof h, err);
    }
    svo_payload_writer_free(&pw);
    if (st == SVO_OK)
        st = svo_atomic_commit(&out, err);
    else
        svo_atomic_abort(&out);
    if (opt->progress && st == SVO_OK)
        opt->progress(1.0, opt->user);
    return st;
}

/* All of data, through short writes and EINTR. */
static svo_status put_all(int fd, const char *name, const void *data, size_t n, svo_error *err)
{
    const unsigned char *p = data;
    while (n > 0) {
        ssize_t w = write(fd, p, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", name,
                                 w < 0 ? strerror(errno) : "no progress");
        p += w;
        n -= (size_t)w;
    }
    return SVO_OK;
}

svo_status svo_volume_write_stream(int fd, const char *name, const svo_volume *v, int threads,
                                   svo_error *err)
{
    if (!name)
        name = "(stream)";
    if (threads <= 0 || threads > SVO_PARALLEL_MAX_THREADS)
        threads = svo_parallel_threads();
    if (v->brick_count < 2 * ENCODE_BRICKS)
        threads = 1;
    encode_job *job = encode_job_new(v, threads, 1);
    if (!job)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", name);
    svo_status st = SVO_OK;
    uint64_t payload = 0;
    uint32_t crc = (uint32_t)crc32(0L, Z_NULL, 0);
    for (size_t b = 0; st == SVO_OK && b < v->brick_count;) {
        encode_next(job, threads, b);
        for (int t = 0; st == SVO_OK && t < threads; t++) {
            encode_part *p = &job->part[t];
            crc = (uint32_t)crc32_combine(crc, p->crc, (z_off_t)p->len);
            st = put_all(fd, name, p->buf, p->len, err);
            payload += p->len;
        }
        b = job->part[threads - 1].hi;
    }
    uint64_t active;
    float vmin, vmax;
    encode_job_free(job, threads, &active, &vmin, &vmax);
    if (st == SVO_OK) {
        unsigned char h[SVO_VOLUME_HEADER_SIZE] = {0};
        fill_header(h, v, active, vmin, vmax, SVO_ENCODING_RAW, payload, payload, crc);
        st = put_all(fd, name, h, sizeof h, err);
    }
    return st;
}

/* Checks the fixed header; fills *v's placement and the counts the payload must match. */
static svo_status parse_header(const char *path, const unsigned char *h, uint32_t header_size,
                               uint64_t file_size, svo_volume *v, uint64_t *brick_count,
                               uint64_t *active, float *vmin, float *vmax, uint32_t *encoding,
                               uint64_t *payload, uint64_t *decoded, uint32_t *crc, svo_error *err)
{
    uint32_t stored_crc = svo_get_u32(h + header_size - 4);
    uint32_t header_crc = (uint32_t)crc32(0L, h, header_size - 4);
    if (stored_crc != header_crc)
        return svo_error_set(err, SVO_ERR_CHECKSUM,
                             "%s: byte %u: header CRC-32 is %08x, the header's bytes give %08x",
                             path, header_size - 4, stored_crc, header_crc);
    for (int a = 0; a < 3; a++) {
        v->dims[a] = svo_get_i32(h + 16 + 4 * a);
        v->index_min[a] = svo_get_i32(h + 28 + 4 * a);
        if (v->dims[a] < 1 || v->dims[a] > SVO_MAX_DIM)
            return svo_error_set(err, v->dims[a] < 1 ? SVO_ERR_FORMAT : SVO_ERR_LIMIT,
                                 "%s: byte %d: dimension %d is not in 1..%d",
                                 path, 16 + 4 * a, v->dims[a], SVO_MAX_DIM);
    }
    for (int i = 0; i < 12; i++) {
        v->index_to_world[i] = svo_get_f64(h + 40 + 8 * i);
        if (!isfinite(v->index_to_world[i]))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: transform entry is not finite",
                                 path, 40 + 8 * i);
    }
    /* Near-singular is refused too (a relative test): world -> index would divide by almost
     * nothing. */
    svo_error why;
    if (svo_transform_check(v->index_to_world, &why) != SVO_OK)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 40: %s", path, why.message);
    *brick_count = svo_get_u64(h + 136);
    *active = svo_get_u64(h + 144);
    *vmin = svo_get_f32(h + 152);
    *vmax = svo_get_f32(h + 156);
    uint32_t edge = svo_get_u32(h + 160);
    *encoding = svo_get_u32(h + 164);
    *payload = svo_get_u64(h + 168);
    *decoded = svo_get_u64(h + 176);
    *crc = svo_get_u32(h + 184);
    if (edge != SVO_BRICK)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 160: brick edge %u is not %d", path,
                             edge, SVO_BRICK);
    if (*encoding > SVO_ENCODING_ZLIB)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 164: unknown payload encoding %u", path,
                             *encoding);
    uint64_t grid_bricks = (uint64_t)bricks_along(v->dims[0]) * (uint64_t)bricks_along(v->dims[1]) *
                           (uint64_t)bricks_along(v->dims[2]);
    if (*brick_count > grid_bricks)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 136: %llu bricks do not fit a %dx%dx%d grid",
                             path, (unsigned long long)*brick_count, v->dims[0], v->dims[1], v->dims[2]);
    if (*decoded < *brick_count * (RECORD_FIXED + 4) || *decoded > *brick_count * RECORD_MAX)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 176: decoded size %llu cannot hold %llu bricks of %d..%d bytes", path,
                             (unsigned long long)*decoded, (unsigned long long)*brick_count,
                             RECORD_FIXED + 4, RECORD_MAX);
    if (*payload != file_size - header_size)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 168: payload size %llu does not match the file (%llu bytes after the header)",
                             path, (unsigned long long)*payload, (unsigned long long)(file_size - header_size));
    if (*encoding == SVO_ENCODING_RAW && *payload != *decoded)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 168: raw payload size %llu is not %llu",
                             path, (unsigned long long)*payload, (unsigned long long)*decoded);
    if (*encoding == SVO_ENCODING_ZLIB && *decoded / SVO_ZLIB_MAX_RATIO > *payload + 64)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 176: %llu decoded bytes cannot come from %llu compressed bytes",
                             path, (unsigned long long)*decoded, (unsigned long long)*payload);
    if (*active > *brick_count * SVO_BRICK_VOXELS)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 144: %llu active voxels do not fit %llu bricks",
                             path, (unsigned long long)*active, (unsigned long long)*brick_count);
    return SVO_OK;
}

/* Where a record starts, for messages: a file offset in a raw payload, else an offset
 * within the decoded payload. Formatted only when something is wrong. */
static const char *record_place(char *buf, size_t size, uint32_t encoding, uint32_t header_size,
                                uint64_t at)
{
    snprintf(buf, size, encoding ? "decoded payload byte %llu" : "byte %llu",
             (unsigned long long)(encoding ? at : header_size + at));
    return buf;
}

/* The value pass over bricks [lo, hi) of a decoded payload whose records were already
 * checked for shape (count, mask, position, order): each value must be a finite density > 0
 * inside dims. Threads take contiguous ranges, so the first failing brick of the lowest
 * failing range is the first in the file. */
typedef struct values_part {
    size_t lo, hi;
    uint64_t active;
    float mn, mx;
    svo_status st;
    svo_error err;
} values_part;

typedef struct values_job {
    const char *path;
    uint32_t encoding, header_size;
    const unsigned char *buf;
    const uint64_t *offs; /* record start per brick, within buf */
    svo_volume *v;
    values_part part[SVO_PARALLEL_MAX_THREADS];
} values_job;

static void values_range(void *ctx, int t)
{
    values_job *j = ctx;
    values_part *p = &j->part[t];
    svo_volume *v = j->v;
    p->active = 0;
    p->mn = INFINITY;
    p->mx = 0.0f;
    p->st = SVO_OK;
    char where[64];
    for (size_t b = p->lo; b < p->hi; b++) {
        const unsigned char *rec = j->buf + j->offs[b];
        const int32_t *c = &v->brick_coords[3 * b];
        int32_t lim[3];
        for (int a = 0; a < 3; a++) {
            int32_t left = v->dims[a] - c[a] * SVO_BRICK;
            lim[a] = left < SVO_BRICK ? left : SVO_BRICK;
        }
        int edge = lim[0] < SVO_BRICK || lim[1] < SVO_BRICK || lim[2] < SVO_BRICK;
        /* Values go straight into the volume, zeroed here brick by brick (it is in the cache
         * now); only the mask's set bits are visited. */
        float *vals = v->brick_values ? &v->brick_values[(size_t)SVO_BRICK_VOXELS * b] : NULL;
        if (vals)
            memset(vals, 0, SVO_BRICK_VOXELS * sizeof *vals);
        const unsigned char *src = rec + RECORD_FIXED;
        float mn = p->mn, mx = p->mx;
        for (int w = 0; w < 8; w++)
            for (uint64_t m = svo_get_u64(rec + 16 + 8 * w); m; m &= m - 1) {
                int i = 64 * w + __builtin_ctzll(m);
                float d = svo_get_f32(src);
                src += 4;
                int x = i % SVO_BRICK, y = (i / SVO_BRICK) % SVO_BRICK, z = i / (SVO_BRICK * SVO_BRICK);
                if (!(d > 0.0f) || d == INFINITY || (edge && (x >= lim[0] || y >= lim[1] || z >= lim[2]))) {
                    p->st = svo_error_set(&p->err, SVO_ERR_FORMAT, "%s: %s: voxel %d,%d,%d holds %g (%s)",
                                          j->path,
                                          record_place(where, sizeof where, j->encoding, j->header_size,
                                                       j->offs[b]),
                                          c[0] * SVO_BRICK + x, c[1] * SVO_BRICK + y, c[2] * SVO_BRICK + z,
                                          (double)d,
                                          d > 0.0f && d != INFINITY ? "outside the grid"
                                                                    : "marked active but not a finite density > 0");
                    return;
                }
                if (vals)
                    vals[i] = d;
                mn = d < mn ? d : mn;
                mx = d > mx ? d : mx;
            }
        p->mn = mn;
        p->mx = mx;
        p->active += svo_get_u32(rec + 12);
    }
}

/* A reader over bytes in memory (fmemopen: the checks see a file of that size). */
static svo_status reader_from_memory(svo_reader *r, const void *data, size_t size, const char *name,
                                     svo_error *err)
{
    memset(r, 0, sizeof *r);
    r->path = name;
    static unsigned char none[1];
    r->f = fmemopen(size ? (void *)data : none, size ? size : 1, "rb");
    if (!r->f)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: %s", name, strerror(errno));
    r->size = size;
    return SVO_OK;
}

/* CRC-32 of n bytes, in pieces on threads, combined. */
typedef struct crc_job {
    const unsigned char *p;
    size_t n;
    int parts;
    uint32_t crc[SVO_PARALLEL_MAX_THREADS];
} crc_job;

static void crc_range(void *ctx, int t)
{
    crc_job *j = ctx;
    size_t lo = j->n * (size_t)t / (size_t)j->parts, hi = j->n * (size_t)(t + 1) / (size_t)j->parts;
    uint32_t c = (uint32_t)crc32(0L, Z_NULL, 0);
    for (size_t at = lo; at < hi;) {
        size_t k = hi - at < (1u << 30) ? hi - at : (1u << 30);
        c = (uint32_t)crc32(c, j->p + at, (uInt)k);
        at += k;
    }
    j->crc[t] = c;
}

static uint32_t parallel_crc(const unsigned char *p, size_t n)
{
    crc_job j;
    j.p = p;
    j.n = n;
    j.parts = n >= (16u << 20) ? svo_parallel_threads() : 1;
    svo_parallel_for(j.parts, crc_range, &j);
    uint32_t c = j.crc[0];
    for (int t = 1; t < j.parts; t++) {
        size_t len = n * (size_t)(t + 1) / (size_t)j.parts - n * (size_t)t / (size_t)j.parts;
        c = (uint32_t)crc32_combine(c, j.crc[t], (z_off_t)len);
    }
    return c;
}

/* One .svol read under way: what the header says, then the decoded payload, where each
 * record starts in it and what its values add up to. */
typedef struct svol_read {
    const char *path;
    svo_reader r;
    uint16_t major, minor;
    uint32_t header_size, encoding, crc;
    uint64_t bricks, active, payload, decoded;
    float vmin, vmax;
    svo_volume v;             /* the header's dims and placement, then the bricks */
    svo_payload_reader *pr;   /* NULL when the payload is borrowed */
    unsigned char *buf;       /* the decoded payload */
    int borrowed;             /* buf lies in the caller's image: not ours to free */
    uint32_t borrowed_crc;
    uint64_t *offs;           /* record start per brick, within buf */
    size_t n;                 /* records */
    uint64_t seen_active;
    float seen_min, seen_max;
} svol_read;

/* The fixed fields (magic, version, header size), then the whole header, checked. */
static svo_status read_header(svol_read *s, svo_error *err)
{
    const char *path = s->path;
    unsigned char fixed[16] = {0}; /* read below even when the file is shorter */
    svo_status st = svo_reader_read(&s->r, fixed, sizeof fixed, err);
    if (st == SVO_OK && memcmp(fixed, SVOL_MAGIC, 8) != 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 0: not a .svol volume file (bad magic)", path);
    uint16_t major = svo_get_u16(fixed + 8), minor = svo_get_u16(fixed + 10);
    uint32_t header_size = svo_get_u32(fixed + 12);
    if (st == SVO_OK && major > SVO_VOLUME_VERSION_MAJOR)
        st = svo_error_set(err, SVO_ERR_VERSION,
                           "%s: byte 8: file version %u.%u is newer than this build (supports up to %d.%d)",
                           path, major, minor, SVO_VOLUME_VERSION_MAJOR, SVO_VOLUME_VERSION_MINOR);
    if (st == SVO_OK && major == 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 8: version %u.%u does not exist", path, major, minor);
    if (st == SVO_OK && (header_size < SVO_VOLUME_HEADER_SIZE || header_size > MAX_HEADER))
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 12: header size %u is not in %d..%d", path,
                           header_size, SVO_VOLUME_HEADER_SIZE, MAX_HEADER);
    unsigned char *h = NULL;
    if (st == SVO_OK && !(h = malloc(header_size)))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK) {
        memcpy(h, fixed, sizeof fixed);
        st = svo_reader_read(&s->r, h + 16, header_size - 16, err);
    }
    if (st == SVO_OK)
        st = parse_header(path, h, header_size, s->r.size, &s->v, &s->bricks, &s->active, &s->vmin,
                          &s->vmax, &s->encoding, &s->payload, &s->decoded, &s->crc, err);
    free(h);
    s->major = major;
    s->minor = minor;
    s->header_size = header_size;
    return st;
}

/* 1. The whole decoded payload into memory (about 1/6 of the bricks it describes), in
 *    pieces, grown as bytes actually arrive: a forged size allocates no more than the data
 *    holds. A raw payload already in memory (data, the image) is checked where it is (its
 *    size is the image's, as parse_header checked): no copy, its CRC-32 taken on threads. */
static svo_status read_payload(svol_read *s, const void *data, int expand, const svo_read_options *opt,
                               svo_error *err)
{
    const char *path = s->path;
    const uint64_t decoded = s->decoded;
    s->borrowed = data && expand && s->encoding == SVO_ENCODING_RAW;
    if (s->borrowed) {
        s->buf = (unsigned char *)data + s->header_size;
        s->borrowed_crc = parallel_crc(s->buf, (size_t)decoded);
        return SVO_OK;
    }
    if (!(s->pr = malloc(sizeof *s->pr)))
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    svo_status st = svo_payload_reader_begin(s->pr, &s->r, s->encoding, s->payload, decoded, err);
    size_t have = 0, cap = 0;
    /* The first allocation: all of it where the file's bytes make that plausible (zlib's
     * 1032:1 would allow a forged size 1000 times the file). */
    uint64_t first = s->encoding == SVO_ENCODING_RAW ? decoded : 16 * s->payload + (1u << 20);
    while (st == SVO_OK && have < decoded) {
        size_t piece = decoded - have < (4u << 20) ? (size_t)(decoded - have) : (4u << 20);
        if (have + piece > cap) {
            size_t want = cap ? 2 * cap : first > (8u << 20) ? (size_t)first : (8u << 20);
            if (want > decoded)
                want = (size_t)decoded;
            unsigned char *grown = realloc(s->buf, want);
            if (!grown)
                return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory for %zu decoded bytes", path, want);
            s->buf = grown;
            cap = want;
            svo_advise_huge(s->buf, cap);
        }
        st = svo_payload_reader_read(s->pr, s->buf + have, piece, err);
        have += piece;
        if (st == SVO_OK && opt->progress)
            opt->progress(0.5 * (double)have / (double)decoded, opt->user);
    }
    return st;
}

/* count x size bytes for free() (the volume's arrays, the records' offsets), not zeroed.
 * From 256 KiB on, whole aligned 2 MiB pages, which the kernel can back with huge pages: 512
 * times fewer page faults, where each costs far more than zeroing its page. */
static void *alloc_for_free(size_t count, size_t size)
{
    const size_t huge = (size_t)2 << 20;
    if (size && count > (SIZE_MAX - huge) / size)
        return NULL;
    size_t bytes = count * size;
    if (bytes < ((size_t)256 << 10))
        return malloc(bytes ? bytes : 1);
    bytes = (bytes + huge - 1) & ~(huge - 1);
    void *p = NULL;
    if (posix_memalign(&p, huge, bytes) != 0)
        return NULL;
    svo_advise_huge(p, bytes);
    return p;
}

/* 2. The records' shape, in order: counts, masks, positions, ascending order; s->offs gets
 *    where each starts. */
static svo_status check_records(svol_read *s, svo_error *err)
{
    const char *path = s->path;
    const unsigned char *buf = s->buf;
    const uint64_t decoded = s->decoded;
    const uint32_t encoding = s->encoding, header_size = s->header_size;
    const svo_volume *v = &s->v;
    size_t n = 0, offs_cap = 0;
    uint64_t at = 0, prev_key = 0;
    uint64_t *offs = NULL;
    char where[64];
    for (uint64_t b = 0; b < s->bricks; b++) {
        if (decoded - at < RECORD_FIXED)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: payload is shorter than its records",
                                 path, (unsigned long long)(encoding ? s->r.pos : header_size + at));
        const unsigned char *rec = buf + at;
        int32_t c[3];
        for (int a = 0; a < 3; a++)
            c[a] = svo_get_i32(rec + 4 * a);
        uint32_t count = svo_get_u32(rec + 12), bits = 0;
        for (int w = 0; w < 8; w++)
            bits += (uint32_t)__builtin_popcountll(svo_get_u64(rec + 16 + 8 * w));
        if (count != bits || count == 0)
            return svo_error_set(err, SVO_ERR_FORMAT,
                                 "%s: %s: brick %d,%d,%d says %u active voxels, its mask holds %u", path,
                                 record_place(where, sizeof where, encoding, header_size, at),
                                 c[0], c[1], c[2], count, bits);
        for (int a = 0; a < 3; a++)
            if (c[a] < 0 || c[a] >= bricks_along(v->dims[a]))
                return svo_error_set(err, SVO_ERR_FORMAT, "%s: %s: brick %d,%d,%d lies outside the grid",
                                     path, record_place(where, sizeof where, encoding, header_size, at),
                                     c[0], c[1], c[2]);
        uint64_t key = svo_volume_brick_key(v, c);
        if (n > 0 && prev_key >= key)
            return svo_error_set(err, SVO_ERR_FORMAT,
                                 "%s: %s: brick %d,%d,%d is out of ascending order or repeated", path,
                                 record_place(where, sizeof where, encoding, header_size, at), c[0], c[1], c[2]);
        prev_key = key;
        if (decoded - at - RECORD_FIXED < 4 * (uint64_t)count)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: payload is shorter than its records",
                                 path, (unsigned long long)(encoding ? s->r.pos : header_size + at + RECORD_FIXED));
        if (n == offs_cap) {
            /* All of them at once: parse_header checked that the decoded payload, which is in
             * memory now, holds at least RECORD_FIXED + 4 bytes per brick. */
            size_t want = offs_cap ? 2 * offs_cap : (size_t)s->bricks;
            uint64_t *grown = offs_cap ? realloc(offs, want * sizeof *offs) : alloc_for_free(want, sizeof *offs);
            if (!grown)
                return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
            s->offs = offs = grown;
            offs_cap = want;
        }
        offs[n++] = at;
        at += RECORD_FIXED + 4 * (uint64_t)count;
    }
    s->n = n;
    if (decoded != at)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 176: %llu decoded bytes follow the last brick",
                             path, (unsigned long long)(decoded - at));
    return SVO_OK;
}

/* 3. The bricks, exactly as many as the records (with expand; else their coordinates only);
 *    the values checked (and with expand, stored) on threads, each brick independent of the
 *    others. */
static svo_status read_values(svol_read *s, int expand, svo_error *err)
{
    const char *path = s->path;
    size_t n = s->n;
    svo_volume *v = &s->v;
    s->seen_active = 0;
    s->seen_min = INFINITY;
    s->seen_max = 0.0f;
    svo_status st = SVO_OK;
    if (n > 0) {
        v->brick_coords = alloc_for_free(n, 3 * sizeof *v->brick_coords);
        /* Not zeroed here: values_range zeroes each brick as it fills it. */
        v->brick_values = expand ? alloc_for_free(n, SVO_BRICK_VOXELS * sizeof *v->brick_values) : NULL;
        if (!v->brick_coords || (expand && !v->brick_values))
            st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory for %zu bricks (%zu MiB)", path, n,
                               expand ? n * SVO_BRICK_VOXELS * sizeof(float) >> 20 : n * 12 >> 20);
        v->brick_capacity = st == SVO_OK ? n : 0;
    }
    values_job *job = NULL;
    if (st == SVO_OK && n > 0) {
        v->brick_count = n;
        for (size_t b = 0; b < n; b++)
            for (int a = 0; a < 3; a++)
                v->brick_coords[3 * b + a] = svo_get_i32(s->buf + s->offs[b] + 4 * a);
        if (!(job = malloc(sizeof *job)))
            st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    }
    if (job) {
        int threads = n < 2048 ? 1 : svo_parallel_threads();
        job->path = path;
        job->encoding = s->encoding;
        job->header_size = s->header_size;
        job->buf = s->buf;
        job->offs = s->offs;
        job->v = v;
        for (int t = 0; t < threads; t++) {
            job->part[t].lo = n * (size_t)t / (size_t)threads;
            job->part[t].hi = n * (size_t)(t + 1) / (size_t)threads;
        }
        svo_parallel_for(threads, values_range, job);
        for (int t = 0; t < threads; t++) {
            values_part *p = &job->part[t];
            if (p->st != SVO_OK) {
                st = p->st;
                if (err)
                    *err = p->err;
                break;
            }
            s->seen_active += p->active;
            s->seen_min = p->mn < s->seen_min ? p->mn : s->seen_min;
            s->seen_max = p->mx > s->seen_max ? p->mx : s->seen_max;
        }
        free(job);
    }
    if (!s->seen_active)
        s->seen_min = 0.0f;
    return st;
}

/* The payload's CRC-32 (and nothing after its end), then the header's count and range
 * against what the bricks hold. */
static svo_status check_totals(svol_read *s, svo_error *err)
{
    uint32_t got_crc = s->borrowed_crc;
    svo_status st = s->borrowed ? SVO_OK : svo_payload_reader_end(s->pr, &got_crc, err);
    if (st == SVO_OK && got_crc != s->crc)
        st = svo_error_set(err, SVO_ERR_CHECKSUM,
                           "%s: byte 184: payload CRC-32 is %08x, the data gives %08x", s->path, s->crc, got_crc);
    if (st == SVO_OK && (s->seen_active != s->active || s->seen_min != s->vmin || s->seen_max != s->vmax))
        st = svo_error_set(err, SVO_ERR_FORMAT,
                           "%s: byte 144: header says %llu active voxels in %g..%g, the bricks hold %llu in %g..%g",
                           s->path, (unsigned long long)s->active, (double)s->vmin, (double)s->vmax,
                           (unsigned long long)s->seen_active, (double)s->seen_min, (double)s->seen_max);
    return st;
}

/* Reads and checks a .svol file; with expand, into whole bricks (*out's volume), else
 * keeping the decoded records (out->data, out->offsets; out->vol.brick_values NULL). */
static svo_status read_svol(const char *path, const void *data, size_t size, const svo_read_options *opt,
                            int expand, svo_volume_records *out, svo_file_info *info, svo_error *err)
{
    svo_read_options defaults = {0};
    if (!opt)
        opt = &defaults;
    memset(out, 0, sizeof *out);
    svol_read s;
    memset(&s, 0, sizeof s);
    s.path = path;
    svo_status st = data ? reader_from_memory(&s.r, data, size, path, err) : svo_reader_open(&s.r, path, err);
    if (st != SVO_OK)
        return st;
    st = read_header(&s, err);
    if (st == SVO_OK)
        st = read_payload(&s, data, expand, opt, err);
    if (st == SVO_OK)
        st = check_records(&s, err);
    if (st == SVO_OK)
        st = read_values(&s, expand, err);
    if (st == SVO_OK)
        st = check_totals(&s, err);
    if (s.pr)
        svo_payload_reader_free(s.pr);
    free(s.pr);
    if (expand || st != SVO_OK) {
        if (!s.borrowed)
            free(s.buf);
        free(s.offs);
        s.buf = NULL;
        s.offs = NULL;
    }
    if (st == SVO_OK && info) {
        info->major = s.major;
        info->minor = s.minor;
        info->header_size = s.header_size;
        info->encoding = s.encoding;
        info->payload_size = s.payload;
        info->file_size = s.r.size;
    }
    svo_reader_close(&s.r);
    if (st != SVO_OK) {
        svo_volume_free(&s.v);
        return st;
    }
    out->vol = s.v;
    out->data = s.buf;
    out->offsets = s.offs;
    out->active = s.seen_active;
    out->min = s.seen_min;
    out->max = s.seen_max;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}

svo_status svo_volume_read(const char *path, const svo_read_options *opt, svo_volume *out,
                           svo_file_info *info, svo_error *err)
{
    svo_volume_records r;
    svo_status st = read_svol(path, NULL, 0, opt, 1, &r, info, err);
    *out = r.vol;
    return st;
}

svo_status svo_volume_read_memory(const void *data, size_t size, const char *name,
                                  const svo_read_options *opt, svo_volume *out, svo_file_info *info,
                                  svo_error *err)
{
    static const unsigned char empty[1];
    svo_volume_records r;
    svo_status st = read_svol(name ? name : "(memory)", data ? data : empty, data ? size : 0, opt, 1,
                              &r, info, err);
    *out = r.vol;
    return st;
}

svo_status svo_volume_read_records(const char *path, const svo_read_options *opt,
                                   svo_volume_records *out, svo_file_info *info, svo_error *err)
{
    return read_svol(path, NULL, 0, opt, 0, out, info, err);
}

void svo_volume_records_brick(const svo_volume_records *r, size_t b, float *vals)
{
    memset(vals, 0, SVO_BRICK_VOXELS * sizeof *vals);
    const unsigned char *rec = r->data + r->offsets[b], *src = rec + RECORD_FIXED;
    for (int w = 0; w < 8; w++)
        for (uint64_t m = svo_get_u64(rec + 16 + 8 * w); m; m &= m - 1) {
            vals[64 * w + __builtin_ctzll(m)] = svo_get_f32(src);
            src += 4;
        }
}

const unsigned char *svo_volume_records_active(const svo_volume_records *r, size_t b, uint64_t mask[8])
{
    const unsigned char *rec = r->data + r->offsets[b];
    for (int w = 0; w < 8; w++)
        mask[w] = svo_get_u64(rec + 16 + 8 * w);
    return rec + RECORD_FIXED;
}

void svo_volume_records_free(svo_volume_records *r)
{
    svo_volume_free(&r->vol);
    free(r->data);
    free(r->offsets);
    memset(r, 0, sizeof *r);
}
