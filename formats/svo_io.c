#include "svo_io.h"

#include <errno.h>
#include <string.h>
#include <sys/stat.h>

void svo_put_f64(unsigned char *p, double v) { uint64_t u; memcpy(&u, &v, 8); svo_put_u64(p, u); }
double svo_get_f64(const unsigned char *p) { uint64_t u = svo_get_u64(p); double v; memcpy(&v, &u, 8); return v; }
void svo_put_f32(unsigned char *p, float v) { uint32_t u; memcpy(&u, &v, 4); svo_put_u32(p, u); }
float svo_get_f32(const unsigned char *p) { uint32_t u = svo_get_u32(p); float v; memcpy(&v, &u, 4); return v; }

int svo_host_is_little_endian(void)
{
    const uint32_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

svo_status svo_reader_open(svo_reader *r, const char *path, svo_error *err)
{
    memset(r, 0, sizeof *r);
    r->path = path;
    struct stat st;
    if (stat(path, &st) != 0)
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(errno));
    if (!S_ISREG(st.st_mode))
        return svo_error_set(err, SVO_ERR_IO, "%s: not a regular file", path);
    r->f = fopen(path, "rb");
    if (!r->f)
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(errno));
    r->size = (uint64_t)st.st_size;
    return SVO_OK;
}

svo_status svo_reader_read(svo_reader *r, void *buf, size_t n, svo_error *err)
{
    if (n > r->size - r->pos)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte %llu: file ends after %llu bytes, %zu more needed", r->path,
                             (unsigned long long)r->pos, (unsigned long long)r->size,
                             (size_t)(n - (r->size - r->pos)));
    if (n && fread(buf, 1, n, r->f) != n)
        return svo_error_set(err, SVO_ERR_IO, "%s: byte %llu: read failed: %s", r->path,
                             (unsigned long long)r->pos, ferror(r->f) ? strerror(errno) : "short read");
    r->pos += n;
    return SVO_OK;
}

void svo_reader_close(svo_reader *r)
{
    if (r->f)
        fclose(r->f);
    r->f = NULL;
}

svo_status svo_payload_reader_begin(svo_payload_reader *pr, svo_reader *r, uint32_t encoding,
                                    uint64_t payload_size, uint64_t decoded_size, svo_error *err)
{
    memset(pr, 0, offsetof(svo_payload_reader, in));
    pr->r = r;
    pr->encoding = encoding;
    pr->payload_left = payload_size;
    pr->decoded_left = decoded_size;
    pr->payload_start = r->pos;
    pr->crc = (uint32_t)crc32(0L, Z_NULL, 0);
    if (encoding == 1) {
        if (inflateInit(&pr->z) != Z_OK)
            return svo_error_set(err, SVO_ERR_NOMEM, "%s: zlib initialisation failed", r->path);
        pr->z_live = 1;
    }
    return SVO_OK;
}

svo_status svo_payload_reader_read(svo_payload_reader *pr, void *out, size_t n, svo_error *err)
{
    svo_reader *r = pr->r;
    if (n > pr->decoded_left)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: payload is shorter than its records",
                             r->path, (unsigned long long)r->pos);
    if (pr->encoding == 0) {
        svo_status st = svo_reader_read(r, out, n, err);
        if (st != SVO_OK)
            return st;
        pr->payload_left -= n;
    } else {
        pr->z.next_out = out;
        pr->z.avail_out = (uInt)n;
        while (pr->z.avail_out > 0) {
            if (pr->stream_ended)
                return svo_error_set(err, SVO_ERR_FORMAT,
                                     "%s: byte %llu: compressed payload ends after %llu of %llu decoded bytes",
                                     r->path, (unsigned long long)r->pos,
                                     (unsigned long long)(pr->decoded_pos + n - pr->z.avail_out),
                                     (unsigned long long)(pr->decoded_pos + pr->decoded_left));
            if (pr->z.avail_in == 0) {
                if (pr->payload_left == 0)
                    return svo_error_set(err, SVO_ERR_FORMAT,
                                         "%s: byte %llu: compressed payload is truncated", r->path,
                                         (unsigned long long)r->pos);
                size_t chunk = pr->payload_left < sizeof pr->in ? (size_t)pr->payload_left : sizeof pr->in;
                svo_status st = svo_reader_read(r, pr->in, chunk, err);
                if (st != SVO_OK)
                    return st;
                pr->payload_left -= chunk;
                pr->z.next_in = pr->in;
                pr->z.avail_in = (uInt)chunk;
            }
            int zr = inflate(&pr->z, Z_NO_FLUSH);
            if (zr == Z_STREAM_END) {
                pr->stream_ended = 1;
            } else if (zr != Z_OK && zr != Z_BUF_ERROR) {
                return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: corrupt compressed payload (%s)",
                                     r->path,
                                     (unsigned long long)(r->pos - pr->z.avail_in),
                                     pr->z.msg ? pr->z.msg : "zlib error");
            }
        }
    }
    pr->crc = (uint32_t)crc32(pr->crc, out, (uInt)n);
    pr->decoded_left -= n;
    pr->decoded_pos += n;
    return SVO_OK;
}

svo_status svo_payload_reader_end(svo_payload_reader *pr, uint32_t *crc, svo_error *err)
{
    svo_reader *r = pr->r;
    if (pr->encoding == 1 && !pr->stream_ended) {
        /* All declared bytes are out; the stream must end now with nothing more to give. */
        unsigned char extra;
        pr->z.next_out = &extra;
        pr->z.avail_out = 1;
        for (;;) {
            if (pr->z.avail_in == 0 && pr->payload_left > 0) {
                size_t chunk = pr->payload_left < sizeof pr->in ? (size_t)pr->payload_left : sizeof pr->in;
                svo_status st = svo_reader_read(r, pr->in, chunk, err);
                if (st != SVO_OK)
                    return st;
                pr->payload_left -= chunk;
                pr->z.next_in = pr->in;
                pr->z.avail_in = (uInt)chunk;
            }
            int zr = inflate(&pr->z, Z_NO_FLUSH);
            if (zr == Z_STREAM_END && pr->z.avail_out == 1) {
                pr->stream_ended = 1;
                break;
            }
            if (pr->z.avail_out == 0)
                return svo_error_set(err, SVO_ERR_FORMAT,
                                     "%s: byte %llu: compressed payload inflates beyond its declared %llu bytes",
                                     r->path, (unsigned long long)(r->pos - pr->z.avail_in),
                                     (unsigned long long)pr->decoded_pos);
            if (zr != Z_OK || (pr->z.avail_in == 0 && pr->payload_left == 0))
                return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: compressed payload does not end properly",
                                     r->path, (unsigned long long)r->pos);
        }
    }
    if (pr->encoding == 1 && (pr->z.avail_in > 0 || pr->payload_left > 0))
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: %llu bytes follow the compressed payload",
                             r->path, (unsigned long long)(r->pos - pr->z.avail_in),
                             (unsigned long long)(pr->z.avail_in + pr->payload_left));
    if (r->pos != r->size)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: %llu unexpected bytes after the payload",
                             r->path, (unsigned long long)r->pos, (unsigned long long)(r->size - r->pos));
    if (crc)
        *crc = pr->crc;
    return SVO_OK;
}

void svo_payload_reader_free(svo_payload_reader *pr)
{
    if (pr->z_live)
        inflateEnd(&pr->z);
    pr->z_live = 0;
}

svo_status svo_payload_writer_begin(svo_payload_writer *pw, svo_atomic *out, int zlib_level,
                                    svo_error *err)
{
    memset(pw, 0, offsetof(svo_payload_writer, buf));
    pw->out = out;
    pw->crc = (uint32_t)crc32(0L, Z_NULL, 0);
    if (zlib_level < -1 || zlib_level > 9)
        return svo_error_set(err, SVO_ERR_ARG, "%s: zlib level %d is not in -1..9", out->path, zlib_level);
    pw->encoding = zlib_level < 0 ? 0 : 1;
    if (pw->encoding == 1) {
        if (deflateInit(&pw->z, zlib_level == 0 ? 1 : zlib_level) != Z_OK)
            return svo_error_set(err, SVO_ERR_NOMEM, "%s: zlib initialisation failed", out->path);
        pw->z_live = 1;
    }
    return SVO_OK;
}

static svo_status deflate_step(svo_payload_writer *pw, int flush, svo_error *err)
{
    int zr;
    do {
        pw->z.next_out = pw->buf;
        pw->z.avail_out = sizeof pw->buf;
        zr = deflate(&pw->z, flush);
        if (zr == Z_STREAM_ERROR)
            return svo_error_set(err, SVO_ERR_IO, "%s: zlib compression failed", pw->out->path);
        size_t have = sizeof pw->buf - pw->z.avail_out;
        svo_status st = svo_atomic_write(pw->out, pw->buf, have, err);
        if (st != SVO_OK)
            return st;
        pw->payload_size += have;
    } while (pw->z.avail_out == 0 || (flush == Z_FINISH && zr != Z_STREAM_END));
    return SVO_OK;
}

svo_status svo_payload_writer_write(svo_payload_writer *pw, const void *data, size_t n,
                                    svo_error *err)
{
    pw->crc = (uint32_t)crc32(pw->crc, data, (uInt)n);
    if (pw->encoding == 0) {
        pw->payload_size += n;
        return svo_atomic_write(pw->out, data, n, err);
    }
    pw->z.next_in = (unsigned char *)(uintptr_t)data;
    pw->z.avail_in = (uInt)n;
    return deflate_step(pw, Z_NO_FLUSH, err);
}

svo_status svo_payload_writer_end(svo_payload_writer *pw, svo_error *err)
{
    if (pw->encoding == 0)
        return SVO_OK;
    pw->z.next_in = NULL;
    pw->z.avail_in = 0;
    return deflate_step(pw, Z_FINISH, err);
}

void svo_payload_writer_free(svo_payload_writer *pw)
{
    if (pw->z_live)
        deflateEnd(&pw->z);
    pw->z_live = 0;
}
