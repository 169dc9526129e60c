/* .svo reading and writing; the layout is in formats/FORMAT.md. */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "svo_io.h"
#include "svo_packed.h"
#include "svo_transform.h"

static const unsigned char SVOP_MAGIC[8] = {'S', 'V', 'O', 'P', '\r', '\n', 0x1a, '\n'};
enum { MAX_HEADER = 4096, CHUNK_INTS = 1 << 18 };

/* One buffer's compression, on a thread of its own while the next buffer is filled. */
typedef struct compress_job {
    svo_payload_writer *pw;
    const void *data;
    size_t n;
    svo_status st;
    svo_error err;
} compress_job;

static void *compress_run(void *arg)
{
    compress_job *j = arg;
    j->st = svo_payload_writer_write(j->pw, j->data, j->n, &j->err);
    return NULL;
}

typedef struct array_fill {
    const int32_t *nodes;
} array_fill;

static svo_status fill_from_array(void *user, int32_t *dst, size_t first, size_t count, svo_error *err)
{
    (void)err;
    memcpy(dst, ((const array_fill *)user)->nodes + first, count * sizeof *dst);
    return SVO_OK;
}

svo_status svo_packed_write(const char *path, const svo_packed *p, const svo_write_options *opt,
                            svo_error *err)
{
    svo_error verr;
    if (svo_packed_validate(p, &verr) != SVO_OK)
        return svo_error_set(err, verr.status, "%s: refusing to write an invalid tree: %s", path,
                             verr.message);
    array_fill af = {p->nodes};
    svo_packed copy = *p;
    return svo_packed_write_fill(path, &copy, fill_from_array, &af, opt, err);
}

svo_status svo_packed_write_fill(const char *path, svo_packed *p, svo_packed_fill_fn fill,
                                 void *user, const svo_write_options *opt, svo_error *err)
{
    svo_write_options defaults = {0};
    if (!opt)
        opt = &defaults;
    if (p->int_count < 8 || p->int_count % 8 != 0 || p->int_count > (size_t)INT32_MAX - 7)
        return svo_error_set(err, SVO_ERR_ARG, "%s: int count %zu is not a multiple of 8 in 8..%d",
                             path, p->int_count, INT32_MAX - 7);
    svo_atomic out;
    svo_status st = svo_atomic_begin(&out, path, err);
    if (st != SVO_OK)
        return st;
    unsigned char h[SVO_PACKED_HEADER_SIZE] = {0};
    svo_payload_writer pw;
    memset(&pw, 0, sizeof pw); /* freed below even when begin is never reached */
    st = svo_atomic_write(&out, h, sizeof h, err);
    if (st == SVO_OK)
        st = svo_payload_writer_begin(&pw, &out, opt->zlib_level, opt->threads, err);
    /* On a little-endian host the ints are the payload's bytes: an array is compressed
     * where it lies; a fill goes to two buffers in turn, one filled while the other is
     * compressed, each of one block, or two from 4 compression threads on (a fill is on
     * threads of its own, and the buffers are the write's memory: with 2 threads, 8 MiB
     * less at the peak of svo-pack 512^3).
     * Elsewhere the ints are converted to little-endian first. */
    const int as_is = svo_host_is_little_endian();
    const int32_t *whole = as_is && fill == fill_from_array ? ((const array_fill *)user)->nodes : NULL;
    if (whole) {
        const size_t step = 4 * (size_t)SVO_DEFLATE_BLOCK / 4; /* ints: 4 blocks */
        for (size_t i = 0; st == SVO_OK && i < p->int_count; i += step) {
            size_t n = p->int_count - i < step ? p->int_count - i : step;
            st = svo_payload_writer_write(&pw, whole + i, 4 * n, err);
            if (opt->progress)
                opt->progress((double)i / (double)p->int_count, opt->user);
        }
    } else if (as_is) {
        const size_t step = (size_t)(pw.threads >= 4 ? 2 : 1) * SVO_DEFLATE_BLOCK / 4;
        int32_t *buf[2] = {malloc(step * sizeof(int32_t)), malloc(step * sizeof(int32_t))};
        if (st == SVO_OK && (!buf[0] || !buf[1]))
            st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
        size_t n = p->int_count < step ? p->int_count : step;
        if (st == SVO_OK)
            st = fill(user, buf[0], 0, n, err);
        for (size_t i = 0, k = 0; st == SVO_OK && i < p->int_count; k ^= 1) {
            size_t next = i + n, m = p->int_count - next < step ? p->int_count - next : step;
            compress_job job = {&pw, buf[k], 4 * n, SVO_OK, {0}};
            pthread_t tid;
            int threaded = next < p->int_count && pthread_create(&tid, NULL, compress_run, &job) == 0;
            if (!threaded)
                compress_run(&job);
            svo_status fst = next < p->int_count ? fill(user, buf[k ^ 1], next, m, err) : SVO_OK;
            if (threaded)
                pthread_join(tid, NULL);
            if (job.st != SVO_OK) {
                st = job.st;
                if (err)
                    *err = job.err;
            } else {
                st = fst;
            }
            i = next;
            n = m;
            if (opt->progress)
                opt->progress((double)next / (double)p->int_count, opt->user);
        }
        free(buf[0]);
        free(buf[1]);
    } else {
        const size_t step = CHUNK_INTS;
        int32_t *ints = malloc(step * sizeof *ints);
        unsigned char *chunk = malloc(step * 4);
        if (st == SVO_OK && (!ints || !chunk))
            st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
        for (size_t i = 0; st == SVO_OK && i < p->int_count; i += step) {
            size_t n = p->int_count - i < step ? p->int_count - i : step;
            const int32_t *src = whole ? whole + i : ints;
            if (!whole && (st = fill(user, ints, i, n, err)) != SVO_OK)
                break;
            for (size_t k = 0; k < n; k++)
                svo_put_i32(chunk + 4 * k, src[k]);
            st = svo_payload_writer_write(&pw, chunk, 4 * n, err);
            if (opt->progress)
                opt->progress((double)i / (double)p->int_count, opt->user);
        }
        free(ints);
        free(chunk);
    }
    if (st == SVO_OK)
        st = svo_payload_writer_end(&pw, err);
    if (st == SVO_OK) {
        memcpy(h, SVOP_MAGIC, 8);
        svo_put_u16(h + 8, SVO_PACKED_VERSION_MAJOR);
        svo_put_u16(h + 10, SVO_PACKED_VERSION_MINOR);
        svo_put_u32(h + 12, SVO_PACKED_HEADER_SIZE);
        svo_put_u32(h + 16, p->depth);
        svo_put_u32(h + 20, 1u << p->depth);
        for (int a = 0; a < 3; a++) {
            svo_put_i32(h + 24 + 4 * a, p->dims[a]);
            svo_put_i32(h + 36 + 4 * a, p->index_min[a]);
            svo_put_f64(h + 144 + 8 * a, p->world_min[a]);
            svo_put_f64(h + 168 + 8 * a, p->world_max[a]);
        }
        for (int i = 0; i < 12; i++)
            svo_put_f64(h + 48 + 8 * i, p->index_to_world[i]);
        svo_put_f64(h + 192, p->value_scale);
        svo_put_u64(h + 200, p->int_count);
        svo_put_u64(h + 208, p->parent_count);
        svo_put_u64(h + 216, p->leaf_count);
        svo_put_u64(h + 224, p->empty_count);
        svo_put_u32(h + 232, pw.encoding);
        svo_put_u64(h + 240, pw.payload_size);
        svo_put_u32(h + 248, pw.crc);
        svo_put_u32(h + 252, (uint32_t)crc32(0L, h, 252));
        st = svo_atomic_write_at(&out, 0, h, sizeof h, err);
    }
    svo_payload_writer_free(&pw);
    if (st == SVO_OK)
        st = svo_atomic_commit(&out, err);
    else
        svo_atomic_abort(&out);
    if (st == SVO_OK && opt->progress)
        opt->progress(1.0, opt->user);
    return st;
}

static svo_status parse_header(const char *path, const unsigned char *h, uint32_t header_size,
                               uint64_t file_size, svo_packed *p, uint32_t *encoding,
                               uint64_t *payload, uint32_t *crc, svo_error *err)
{
    uint32_t stored = svo_get_u32(h + header_size - 4), got = (uint32_t)crc32(0L, h, header_size - 4);
    if (stored != got)
        return svo_error_set(err, SVO_ERR_CHECKSUM,
                             "%s: byte %u: header CRC-32 is %08x, the header's bytes give %08x", path,
                             header_size - 4, stored, got);
    p->depth = svo_get_u32(h + 16);
    uint32_t res = svo_get_u32(h + 20);
    if (p->depth < 1 || p->depth > SVO_MAX_DEPTH)
        return svo_error_set(err, p->depth < 1 ? SVO_ERR_FORMAT : SVO_ERR_LIMIT, "%s: byte 16: depth %u is not in 1..%d (the deepest this format allows)",
                             path, p->depth, SVO_MAX_DEPTH);
    if (res != 1u << p->depth)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 20: resolution %u is not 2^%u", path, res, p->depth);
    for (int a = 0; a < 3; a++) {
        p->dims[a] = svo_get_i32(h + 24 + 4 * a);
        p->index_min[a] = svo_get_i32(h + 36 + 4 * a);
        if (p->dims[a] < 1 || (uint32_t)p->dims[a] > res)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: data bound %d is not in 1..%u",
                                 path, 24 + 4 * a, p->dims[a], res);
        p->world_min[a] = svo_get_f64(h + 144 + 8 * a);
        p->world_max[a] = svo_get_f64(h + 168 + 8 * a);
        if (!isfinite(p->world_min[a]) || !isfinite(p->world_max[a]) || !(p->world_min[a] < p->world_max[a]))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: world box is empty or not finite",
                                 path, 144 + 8 * a);
    }
    for (int i = 0; i < 12; i++) {
        p->index_to_world[i] = svo_get_f64(h + 48 + 8 * i);
        if (!isfinite(p->index_to_world[i]))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: transform entry is not finite",
                                 path, 48 + 8 * i);
    }
    /* Near-singular is refused too (a relative test): world -> index would divide by almost
     * nothing. */
    svo_error why;
    if (svo_transform_check(p->index_to_world, &why) != SVO_OK)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 48: %s", path, why.message);
    p->value_scale = svo_get_f64(h + 192);
    int e2;
    if (!(p->value_scale > 0.0) || !isfinite(p->value_scale) || frexp(p->value_scale, &e2) != 0.5)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 192: value scale %g is not a finite power of two > 0", path,
                             p->value_scale);
    uint64_t ints = svo_get_u64(h + 200);
    p->parent_count = svo_get_u64(h + 208);
    p->leaf_count = svo_get_u64(h + 216);
    p->empty_count = svo_get_u64(h + 224);
    *encoding = svo_get_u32(h + 232);
    *payload = svo_get_u64(h + 240);
    *crc = svo_get_u32(h + 248);
    if (ints < 8 || ints % 8 != 0 || ints > (uint64_t)INT32_MAX - 7)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 200: int count %llu is not a multiple of 8 in 8..%d",
                             path, (unsigned long long)ints, INT32_MAX - 7);
    if (p->parent_count + p->leaf_count + p->empty_count != ints || p->parent_count > ints ||
        p->leaf_count > ints || p->empty_count > ints)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 208: %llu parents + %llu leaves + %llu empty is not %llu ints", path,
                             (unsigned long long)p->parent_count, (unsigned long long)p->leaf_count,
                             (unsigned long long)p->empty_count, (unsigned long long)ints);
    if (p->parent_count != ints / 8 - 1)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 208: %llu parents cannot own %llu groups (one parent per group but the root's)",
                             path, (unsigned long long)p->parent_count, (unsigned long long)(ints / 8));
    if (*encoding > SVO_ENCODING_ZLIB)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 232: unknown payload encoding %u", path, *encoding);
    if (svo_get_u32(h + 236) != 0) /* FORMAT.md: reserved, 0; a newer minor appends instead */
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 236: reserved field is %u, not 0", path,
                             svo_get_u32(h + 236));
    if (*payload != file_size - header_size)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 240: payload size %llu does not match the file (%llu bytes after the header)",
                             path, (unsigned long long)*payload, (unsigned long long)(file_size - header_size));
    if (*encoding == SVO_ENCODING_RAW && *payload != ints * 4)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 240: raw payload of %llu bytes cannot hold %llu ints",
                             path, (unsigned long long)*payload, (unsigned long long)ints);
    if (*encoding == SVO_ENCODING_ZLIB && ints * 4 / SVO_ZLIB_MAX_RATIO > *payload + 64)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 200: %llu ints cannot come from %llu compressed bytes", path,
                             (unsigned long long)ints, (unsigned long long)*payload);
    p->int_count = (size_t)ints;
    return SVO_OK;
}

svo_status svo_packed_read(const char *path, const svo_read_options *opt, svo_packed *out,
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
    svo_packed p = {0};
    unsigned char fixed[16] = {0}, *h = NULL, *chunk = NULL; /* fixed is read even after a short read */
    svo_payload_reader *pr = NULL;
    st = svo_reader_read(&r, fixed, sizeof fixed, err);
    if (st == SVO_OK && memcmp(fixed, SVOP_MAGIC, 8) != 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 0: not a packed .svo file (bad magic)", path);
    uint16_t major = svo_get_u16(fixed + 8), minor = svo_get_u16(fixed + 10);
    uint32_t header_size = svo_get_u32(fixed + 12);
    if (st == SVO_OK && major > SVO_PACKED_VERSION_MAJOR)
        st = svo_error_set(err, SVO_ERR_VERSION,
                           "%s: byte 8: file version %u.%u is newer than this build (supports up to %d.%d)",
                           path, major, minor, SVO_PACKED_VERSION_MAJOR, SVO_PACKED_VERSION_MINOR);
    if (st == SVO_OK && major == 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 8: version %u.%u does not exist", path, major, minor);
    if (st == SVO_OK && (header_size < SVO_PACKED_HEADER_SIZE || header_size > MAX_HEADER))
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 12: header size %u is not in %d..%d", path,
                           header_size, SVO_PACKED_HEADER_SIZE, MAX_HEADER);
    if (st == SVO_OK && !(h = malloc(header_size)))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK) {
        memcpy(h, fixed, sizeof fixed);
        st = svo_reader_read(&r, h + 16, header_size - 16, err);
    }
    uint32_t encoding = 0, crc = 0;
    uint64_t payload = 0;
    if (st == SVO_OK)
        st = parse_header(path, h, header_size, r.size, &p, &encoding, &payload, &crc, err);
    if (st == SVO_OK && !((pr = malloc(sizeof *pr)) && (chunk = malloc((size_t)CHUNK_INTS * 4))))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK)
        st = svo_payload_reader_begin(pr, &r, encoding, payload, (uint64_t)p.int_count * 4, err);
    /* Grow as data arrives, so a forged count costs no more memory than the data really holds. */
    size_t capacity = 0;
    for (size_t i = 0; st == SVO_OK && i < p.int_count; i += CHUNK_INTS) {
        size_t n = p.int_count - i < CHUNK_INTS ? p.int_count - i : CHUNK_INTS;
        st = svo_payload_reader_read(pr, chunk, 4 * n, err);
        if (st != SVO_OK)
            break;
        if (i + n > capacity) {
            size_t want = capacity ? 2 * capacity : CHUNK_INTS;
            if (want > p.int_count)
                want = p.int_count;
            int32_t *grown = realloc(p.nodes, want * sizeof *grown);
            if (!grown) {
                st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory for %zu ints", path, want);
                break;
            }
            p.nodes = grown;
            capacity = want;
        }
        for (size_t k = 0; k < n; k++)
            p.nodes[i + k] = svo_get_i32(chunk + 4 * k);
        if (opt->progress)
            opt->progress((double)i / (double)p.int_count, opt->user);
    }
    uint32_t got = 0;
    if (st == SVO_OK)
        st = svo_payload_reader_end(pr, &got, err);
    if (st == SVO_OK && got != crc)
        st = svo_error_set(err, SVO_ERR_CHECKSUM, "%s: byte 248: array CRC-32 is %08x, the data gives %08x",
                           path, crc, got);
    if (st == SVO_OK) {
        svo_error verr;
        size_t slot;
        if (svo_packed_validate_slot(&p, &slot, &verr) != SVO_OK) {
            if (slot == SIZE_MAX) /* parse_header checked the rest: only the counts remain */
                st = svo_error_set(err, verr.status, "%s: byte 208: %s", path, verr.message);
            else if (encoding == SVO_ENCODING_RAW)
                st = svo_error_set(err, verr.status, "%s: byte %llu: %s", path,
                                   (unsigned long long)header_size + 4ull * slot, verr.message);
            else
                st = svo_error_set(err, verr.status, "%s: decoded array byte %llu: %s", path,
                                   4ull * slot, verr.message);
        }
    }
    if (pr)
        svo_payload_reader_free(pr);
    free(pr);
    free(chunk);
    free(h);
    if (st == SVO_OK && info) {
        info->major = major;
        info->minor = minor;
        info->header_size = header_size;
        info->encoding = encoding;
        info->payload_size = payload;
        info->file_size = r.size;
    }
    svo_reader_close(&r);
    if (st != SVO_OK) {
        svo_packed_free(&p);
        return st;
    }
    *out = p;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}
