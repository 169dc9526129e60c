/* .svol reading and writing; the layout is in formats/FORMAT.md. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "svo_io.h"
#include "svo_packed.h"
#include "svo_volume.h"

static const unsigned char SVOL_MAGIC[8] = {'S', 'V', 'O', 'L', '\r', '\n', 0x1a, '\n'};
/* A brick record: coords (3 x i32), active count (u32), 512-bit occupancy mask (8 x u64,
 * bit i = voxel i), then the active voxels' values in voxel order. Zeros are not stored: a
 * 512^3 thesis volume decodes 35 MB instead of the 220 MB that full bricks would take. */
enum { RECORD_FIXED = 12 + 4 + 64, RECORD_MAX = RECORD_FIXED + 4 * SVO_BRICK_VOXELS, MAX_HEADER = 4096 };

static int64_t bricks_along(int32_t dim) { return ((int64_t)dim + SVO_BRICK - 1) / SVO_BRICK; }

/* Encodes one brick; returns the record's length. */
static size_t encode_record(unsigned char *rec, const int32_t *c, const float *vals)
{
    uint64_t mask[8] = {0};
    uint32_t count = 0;
    unsigned char *out = rec + RECORD_FIXED;
    for (int i = 0; i < SVO_BRICK_VOXELS; i++)
        if (vals[i] > 0.0f) {
            mask[i >> 6] |= 1ull << (i & 63);
            svo_put_f32(out + 4 * count++, vals[i]);
        }
    for (int a = 0; a < 3; a++)
        svo_put_i32(rec + 4 * a, c[a]);
    svo_put_u32(rec + 12, count);
    for (int w = 0; w < 8; w++)
        svo_put_u64(rec + 16 + 8 * w, mask[w]);
    return RECORD_FIXED + 4 * (size_t)count;
}

svo_status svo_volume_write(const char *path, const svo_volume *v, const svo_write_options *opt,
                            svo_error *err)
{
    svo_write_options defaults = {0};
    if (!opt)
        opt = &defaults;
    svo_volume_stats stats;
    svo_volume_stats_compute(v, &stats);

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
    unsigned char *rec = malloc(RECORD_MAX);
    uint64_t decoded = 0;
    if (st == SVO_OK && !rec)
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    for (size_t b = 0; st == SVO_OK && b < v->brick_count; b++) {
        size_t n = encode_record(rec, &v->brick_coords[3 * b], &v->brick_values[(size_t)SVO_BRICK_VOXELS * b]);
        decoded += n;
        st = svo_payload_writer_write(&pw, rec, n, err);
        if (opt->progress && (b & 255) == 0)
            opt->progress((double)b / (double)v->brick_count, opt->user);
    }
    free(rec);
    if (st == SVO_OK)
        st = svo_payload_writer_end(&pw, err);
    if (st == SVO_OK) {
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
        svo_put_u64(h + 144, stats.active_voxels);
        svo_put_f32(h + 152, stats.min);
        svo_put_f32(h + 156, stats.max);
        svo_put_u32(h + 160, SVO_BRICK);
        svo_put_u32(h + 164, pw.encoding);
        svo_put_u64(h + 168, pw.payload_size);
        svo_put_u64(h + 176, decoded);
        svo_put_u32(h + 184, pw.crc);
        svo_put_u32(h + 188, (uint32_t)crc32(0L, h, 188));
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
    const double *m = v->index_to_world;
    double det = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                 m[2] * (m[4] * m[9] - m[5] * m[8]);
    if (!(fabs(det) > 0.0))
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 40: transform is singular", path);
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

/* Checks a record's brick position and order; fills lim with the voxels inside dims. */
static svo_status check_brick_position(const char *path, uint32_t encoding, uint32_t header_size,
                                       uint64_t at, const svo_volume *v, const int32_t *c,
                                       int32_t lim[3], svo_error *err)
{
    char where[64];
    for (int a = 0; a < 3; a++) {
        if (c[a] < 0 || c[a] >= bricks_along(v->dims[a]))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: %s: brick %d,%d,%d lies outside the grid",
                                 path, record_place(where, sizeof where, encoding, header_size, at),
                                 c[0], c[1], c[2]);
        int32_t left = v->dims[a] - c[a] * SVO_BRICK;
        lim[a] = left < SVO_BRICK ? left : SVO_BRICK;
    }
    if (v->brick_count > 0 &&
        svo_volume_brick_key(v, &v->brick_coords[3 * (v->brick_count - 1)]) >= svo_volume_brick_key(v, c))
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: %s: brick %d,%d,%d is out of ascending order or repeated", path,
                             record_place(where, sizeof where, encoding, header_size, at), c[0], c[1], c[2]);
    return SVO_OK;
}

svo_status svo_volume_read(const char *path, const svo_read_options *opt, svo_volume *out,
                           svo_file_info *info, svo_error *err)
{
    svo_read_options defaults = {0};
    if (!opt)
        opt = &defaults;
    memset(out, 0, sizeof *out);
    svo_reader r;
    svo_status st = svo_reader_open(&r, path, err);
    if (st != SVO_OK)
        return st;
    unsigned char fixed[16] = {0}; /* read below even when the file is shorter */
    unsigned char *h = NULL, *rec = NULL;
    svo_payload_reader *pr = NULL;
    svo_volume v = {0};
    st = svo_reader_read(&r, fixed, sizeof fixed, err);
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
    if (st == SVO_OK && !(h = malloc(header_size)))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK) {
        memcpy(h, fixed, sizeof fixed);
        st = svo_reader_read(&r, h + 16, header_size - 16, err);
    }
    uint64_t bricks = 0, active = 0, payload = 0, decoded = 0;
    uint32_t encoding = 0, crc = 0;
    float vmin = 0, vmax = 0;
    if (st == SVO_OK)
        st = parse_header(path, h, header_size, r.size, &v, &bricks, &active, &vmin, &vmax,
                          &encoding, &payload, &decoded, &crc, err);
    if (st == SVO_OK && !((pr = malloc(sizeof *pr)) && (rec = malloc(RECORD_MAX))))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK)
        st = svo_payload_reader_begin(pr, &r, encoding, payload, decoded, err);
    /* Grow as records actually arrive: a forged count never allocates more than the data. */
    uint64_t seen_active = 0;
    float seen_min = INFINITY, seen_max = 0.0f;
    char where[64];
    for (uint64_t b = 0; st == SVO_OK && b < bricks; b++) {
        uint64_t at = pr->decoded_pos;
        st = svo_payload_reader_read(pr, rec, RECORD_FIXED, err);
        if (st != SVO_OK)
            break;
        int32_t c[3], lim[3] = {SVO_BRICK, SVO_BRICK, SVO_BRICK};
        for (int a = 0; a < 3; a++)
            c[a] = svo_get_i32(rec + 4 * a);
        uint32_t count = svo_get_u32(rec + 12), bits = 0;
        uint64_t mask[8];
        for (int w = 0; w < 8; w++) {
            mask[w] = svo_get_u64(rec + 16 + 8 * w);
            bits += (uint32_t)__builtin_popcountll(mask[w]);
        }
        if (count != bits || count == 0) {
            st = svo_error_set(err, SVO_ERR_FORMAT,
                               "%s: %s: brick %d,%d,%d says %u active voxels, its mask holds %u", path,
                               record_place(where, sizeof where, encoding, header_size, at),
                               c[0], c[1], c[2], count, bits);
            break;
        }
        st = check_brick_position(path, encoding, header_size, at, &v, c, lim, err);
        if (st == SVO_OK)
            st = svo_payload_reader_read(pr, rec + RECORD_FIXED, 4 * (size_t)count, err);
        if (st == SVO_OK && v.brick_count == v.brick_capacity)
            st = svo_volume_reserve(&v, v.brick_capacity ? v.brick_capacity * 2 : 64, err);
        if (st != SVO_OK)
            break;
        /* Values go straight into the volume; only the mask's set bits are visited. */
        float *vals = &v.brick_values[(size_t)SVO_BRICK_VOXELS * v.brick_count];
        memset(vals, 0, SVO_BRICK_VOXELS * sizeof *vals);
        const unsigned char *src = rec + RECORD_FIXED;
        int edge = lim[0] < SVO_BRICK || lim[1] < SVO_BRICK || lim[2] < SVO_BRICK;
        for (int w = 0; w < 8 && st == SVO_OK; w++)
            for (uint64_t m = mask[w]; m; m &= m - 1) {
                int i = 64 * w + __builtin_ctzll(m);
                float d = svo_get_f32(src);
                src += 4;
                int x = i % SVO_BRICK, y = (i / SVO_BRICK) % SVO_BRICK, z = i / (SVO_BRICK * SVO_BRICK);
                if (!(d > 0.0f) || d == INFINITY || (edge && (x >= lim[0] || y >= lim[1] || z >= lim[2]))) {
                    st = svo_error_set(err, SVO_ERR_FORMAT, "%s: %s: voxel %d,%d,%d holds %g (%s)", path,
                                       record_place(where, sizeof where, encoding, header_size, at),
                                       c[0] * SVO_BRICK + x, c[1] * SVO_BRICK + y, c[2] * SVO_BRICK + z,
                                       (double)d,
                                       d > 0.0f && d != INFINITY ? "outside the grid"
                                                                 : "marked active but not a finite density > 0");
                    break;
                }
                vals[i] = d;
                seen_min = d < seen_min ? d : seen_min;
                seen_max = d > seen_max ? d : seen_max;
            }
        if (st != SVO_OK)
            break;
        seen_active += count;
        memcpy(&v.brick_coords[3 * v.brick_count], c, sizeof c);
        v.brick_count++;
        if (opt->progress && (b & 255) == 0)
            opt->progress((double)b / (double)bricks, opt->user);
    }
    if (!seen_active)
        seen_min = 0.0f;
    if (st == SVO_OK && pr->decoded_left != 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 176: %llu decoded bytes follow the last brick",
                           path, (unsigned long long)pr->decoded_left);
    uint32_t got_crc = 0;
    if (st == SVO_OK)
        st = svo_payload_reader_end(pr, &got_crc, err);
    if (st == SVO_OK && got_crc != crc)
        st = svo_error_set(err, SVO_ERR_CHECKSUM,
                           "%s: byte 184: payload CRC-32 is %08x, the data gives %08x", path, crc, got_crc);
    if (st == SVO_OK && (seen_active != active || seen_min != vmin || seen_max != vmax))
        st = svo_error_set(err, SVO_ERR_FORMAT,
                           "%s: byte 144: header says %llu active voxels in %g..%g, the bricks hold %llu in %g..%g",
                           path, (unsigned long long)active, (double)vmin, (double)vmax,
                           (unsigned long long)seen_active, (double)seen_min, (double)seen_max);
    if (pr)
        svo_payload_reader_free(pr);
    free(pr);
    free(rec);
    if (st == SVO_OK && info) {
        info->major = major;
        info->minor = minor;
        info->header_size = header_size;
        info->encoding = encoding;
        info->payload_size = payload;
        info->file_size = r.size;
    }
    free(h);
    svo_reader_close(&r);
    if (st != SVO_OK) {
        svo_volume_free(&v);
        return st;
    }
    *out = v;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}
