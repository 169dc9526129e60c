#include "svo_io.h"

#include <errno.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <pthread.h>
#include <stdlib.h>
#include <unistd.h>

void svo_put_f64(unsigned char *p, double v) { uint64_t u; memcpy(&u, &v, 8); svo_put_u64(p, u); }
double svo_get_f64(const unsigned char *p) { uint64_t u = svo_get_u64(p); double v; memcpy(&v, &u, 8); return v; }

int svo_host_is_little_endian(void)
{
    const uint32_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

void svo_advise_huge(void *p, size_t n)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const uintptr_t huge = (uintptr_t)2 << 20;
    uintptr_t a = ((uintptr_t)p + huge - 1) & ~(huge - 1), e = ((uintptr_t)p + n) & ~(huge - 1);
    if (p && e > a)
        (void)madvise((void *)a, e - a, MADV_HUGEPAGE);
#else
    (void)p;
    (void)n;
#endif
}

void *svo_huge_alloc(size_t n)
{
    if (n < SVO_HUGE_MIN)
        return calloc(n ? n : 1, 1);
#if defined(__linux__) && defined(MAP_ANONYMOUS)
    const size_t huge = (size_t)2 << 20;
    if (n > SIZE_MAX - 2 * huge)
        return NULL;
    const size_t len = (n + huge - 1) & ~(huge - 1);
    /* Room to slide to a 2 MiB boundary; the ends that are not needed go back at once. */
    unsigned char *raw = mmap(NULL, len + huge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED)
        return NULL;
    unsigned char *p = (unsigned char *)(((uintptr_t)raw + huge - 1) & ~(uintptr_t)(huge - 1));
    if (p > raw)
        munmap(raw, (size_t)(p - raw));
    if (raw + len + huge > p + len)
        munmap(p + len, (size_t)(raw + len + huge - (p + len)));
    svo_advise_huge(p, len);
    return p;
#else
    return calloc(n, 1);
#endif
}

void svo_huge_free(void *p, size_t n)
{
    if (!p)
        return;
#if defined(__linux__) && defined(MAP_ANONYMOUS)
    if (n >= SVO_HUGE_MIN) {
        const size_t huge = (size_t)2 << 20;
        munmap(p, (n + huge - 1) & ~(huge - 1));
        return;
    }
#endif
    (void)n;
    free(p);
}

int svo_parallel_threads(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : n > SVO_PARALLEL_MAX_THREADS ? SVO_PARALLEL_MAX_THREADS : (int)n;
}

typedef struct parallel_arg {
    void (*fn)(void *ctx, int i);
    void *ctx;
    int i;
} parallel_arg;

static void *parallel_main(void *p)
{
    parallel_arg *a = p;
    a->fn(a->ctx, a->i);
    return NULL;
}

void svo_parallel_for(int count, void (*fn)(void *ctx, int i), void *ctx)
{
    pthread_t tid[SVO_PARALLEL_MAX_THREADS];
    parallel_arg args[SVO_PARALLEL_MAX_THREADS];
    int started[SVO_PARALLEL_MAX_THREADS] = {0};
    if (count > SVO_PARALLEL_MAX_THREADS)
        count = SVO_PARALLEL_MAX_THREADS;
    for (int i = 1; i < count; i++) {
        args[i] = (parallel_arg){fn, ctx, i};
        started[i] = pthread_create(&tid[i], NULL, parallel_main, &args[i]) == 0;
    }
    if (count > 0)
        fn(ctx, 0);
    for (int i = 1; i < count; i++) {
        if (started[i])
            pthread_join(tid[i], NULL);
        else
            fn(ctx, i);
    }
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
                                    int threads, svo_error *err)
{
    memset(pw, 0, sizeof *pw);
    pw->out = out;
    pw->crc = (uint32_t)crc32(0L, Z_NULL, 0);
    pw->adler = (uint32_t)adler32(0L, Z_NULL, 0);
    if (zlib_level < -1 || zlib_level > 9)
        return svo_error_set(err, SVO_ERR_ARG, "%s: zlib level %d is not in -1..9", out->path, zlib_level);
    pw->encoding = zlib_level < 0 ? 0 : 1;
    if (pw->encoding == 0)
        return SVO_OK;
    /* The default: level 1 with run-length matches only. Measured on 512^3 thesis noise
     * (4 MiB blocks): the .svo array 0.8% smaller and 2.2x faster to compress than plain
     * level 1, the .svol records 0.9% larger and 2.4x faster; both inflate a little faster. */
    pw->level = zlib_level == 0 ? 1 : zlib_level;
    pw->strategy = zlib_level == 0 ? Z_RLE : Z_DEFAULT_STRATEGY;
    if (threads <= 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        threads = n > 0 ? (int)n : 1;
    }
    pw->threads = threads > SVO_DEFLATE_MAX_THREADS ? SVO_DEFLATE_MAX_THREADS : threads;
    pw->pending = 1;
    /* zlib header: deflate, 32 KiB window, no dictionary, "fastest" level hint. */
    static const unsigned char header[2] = {0x78, 0x01};
    pw->payload_size = 2;
    return svo_atomic_write(out, header, 2, err);
}

typedef struct deflate_job {
    const unsigned char *in;
    size_t in_len;
    int level, strategy;
    unsigned char **out;      /* the writer's buffer for this slot, grown here when short */
    size_t *out_cap;
    size_t out_len;
    uint32_t adler, crc;
    int ok;
} deflate_job;

/* One block as raw deflate ended by a sync flush: byte-aligned and not final, so blocks
 * concatenate. */
static void *deflate_block(void *arg)
{
    deflate_job *j = arg;
    z_stream z;
    memset(&z, 0, sizeof z);
    j->ok = 0;
    j->adler = (uint32_t)adler32(1L, j->in, (uInt)j->in_len);
    j->crc = (uint32_t)crc32(0L, j->in, (uInt)j->in_len);
    if (deflateInit2(&z, j->level, Z_DEFLATED, -15, 8, j->strategy) != Z_OK)
        return NULL;
    size_t cap = deflateBound(&z, (uLong)j->in_len) + 16;
    if (*j->out_cap < cap) {
        svo_huge_free(*j->out, *j->out_cap);
        *j->out_cap = 0;
        if ((*j->out = svo_huge_alloc(cap)))
            *j->out_cap = cap;
    }
    if (*j->out) {
        z.next_in = (unsigned char *)(uintptr_t)j->in;
        z.avail_in = (uInt)j->in_len;
        z.next_out = *j->out;
        z.avail_out = (uInt)cap;
        int zr = deflate(&z, Z_SYNC_FLUSH);
        j->out_len = cap - z.avail_out;
        j->ok = (zr == Z_OK || zr == Z_BUF_ERROR) && z.avail_in == 0;
    }
    deflateEnd(&z);
    return NULL;
}

/* Compresses blocks (in[i], len[i]), on threads when there are several, and writes them
 * in order; the CRC-32 and Adler-32 of each are combined in order too. */
static svo_status deflate_blocks(svo_payload_writer *pw, int count, const unsigned char *const *in,
                                 const size_t *len, svo_error *err)
{
    deflate_job jobs[SVO_DEFLATE_MAX_THREADS];
    pthread_t tid[SVO_DEFLATE_MAX_THREADS];
    int started[SVO_DEFLATE_MAX_THREADS] = {0};
    for (int i = 0; i < count; i++) {
        jobs[i] = (deflate_job){in[i], len[i], pw->level, pw->strategy, &pw->zout[i], &pw->zout_cap[i], 0, 0, 0, 0};
        if (i > 0)
            started[i] = pthread_create(&tid[i], NULL, deflate_block, &jobs[i]) == 0;
    }
    if (count > 0)
        deflate_block(&jobs[0]);
    for (int i = 1; i < count; i++) {
        if (started[i])
            pthread_join(tid[i], NULL);
        else
            deflate_block(&jobs[i]); /* no thread to be had: do it here */
    }
    svo_status st = SVO_OK;
    for (int i = 0; i < count; i++) {
        if (st == SVO_OK && !jobs[i].ok)
            st = svo_error_set(err, SVO_ERR_NOMEM, "%s: zlib compression failed (out of memory?)",
                               pw->out->path);
        if (st == SVO_OK)
            st = svo_atomic_write(pw->out, pw->zout[i], jobs[i].out_len, err);
        if (st == SVO_OK) {
            pw->payload_size += jobs[i].out_len;
            pw->adler = (uint32_t)adler32_combine(pw->adler, jobs[i].adler, (z_off_t)len[i]);
            pw->crc = (uint32_t)crc32_combine(pw->crc, jobs[i].crc, (z_off_t)len[i]);
        }
    }
    return st;
}

/* Compresses the waiting blocks and writes them in order. */
static svo_status flush_blocks(svo_payload_writer *pw, int count, svo_error *err)
{
    const unsigned char *in[SVO_DEFLATE_MAX_THREADS] = {0};
    for (int i = 0; i < count; i++)
        in[i] = pw->in[i];
    svo_status st = deflate_blocks(pw, count, in, pw->in_len, err);
    for (int i = 0; i < count; i++)
        pw->in_len[i] = 0;
    pw->pending = 1;
    pw->fill = 0;
    return st;
}

svo_status svo_payload_writer_write(svo_payload_writer *pw, const void *data, size_t n,
                                    svo_error *err)
{
    const unsigned char *p = data;
    if (pw->encoding == 0) {
        for (size_t left = n; left > 0;) {
            size_t take = left > (1u << 30) ? (1u << 30) : left;
            pw->crc = (uint32_t)crc32(pw->crc, p + (n - left), (uInt)take);
            left -= take;
        }
        pw->payload_size += n;
        return svo_atomic_write(pw->out, data, n, err);
    }
    while (n > 0) {
        if (pw->fill == 0 && pw->pending == 1 && n >= SVO_DEFLATE_BLOCK) {
            /* Nothing waits: whole blocks straight from the caller's memory, no copy. The
             * blocks are the same as the copying path's, so are the bytes. */
            const unsigned char *in[SVO_DEFLATE_MAX_THREADS];
            size_t len[SVO_DEFLATE_MAX_THREADS];
            int count = 0;
            while (count < pw->threads && n >= SVO_DEFLATE_BLOCK) {
                in[count] = p;
                len[count++] = SVO_DEFLATE_BLOCK;
                p += SVO_DEFLATE_BLOCK;
                n -= SVO_DEFLATE_BLOCK;
            }
            svo_status st = deflate_blocks(pw, count, in, len, err);
            if (st != SVO_OK)
                return st;
            continue;
        }
        int b = pw->pending - 1;
        if (!pw->in[b]) {
            /* Huge pages when the data comes in big pieces (it will fill the block); a small
             * payload touches a few small pages, which cost less than one huge page. */
            pw->in_huge[b] = n >= ((size_t)256 << 10);
            pw->in[b] = pw->in_huge[b] ? svo_huge_alloc(SVO_DEFLATE_BLOCK) : malloc(SVO_DEFLATE_BLOCK);
            if (!pw->in[b])
                return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory for compression", pw->out->path);
        }
        size_t take = SVO_DEFLATE_BLOCK - pw->fill < n ? SVO_DEFLATE_BLOCK - pw->fill : n;
        memcpy(pw->in[b] + pw->fill, p, take);
        pw->fill += take;
        pw->in_len[b] = pw->fill;
        p += take;
        n -= take;
        if (pw->fill == SVO_DEFLATE_BLOCK) {
            if (pw->pending == pw->threads) {
                svo_status st = flush_blocks(pw, pw->pending, err);
                if (st != SVO_OK)
                    return st;
            } else {
                pw->pending++;
                pw->fill = 0;
            }
        }
    }
    return SVO_OK;
}

svo_status svo_payload_writer_end(svo_payload_writer *pw, svo_error *err)
{
    if (pw->encoding == 0)
        return SVO_OK;
    int count = pw->fill > 0 ? pw->pending : pw->pending - 1;
    svo_status st = flush_blocks(pw, count, err);
    if (st != SVO_OK)
        return st;
    /* A final empty fixed-Huffman block (BFINAL = 1, BTYPE = 01, end code), then Adler-32,
     * big-endian. */
    unsigned char tail[6] = {0x03, 0x00, (unsigned char)(pw->adler >> 24), (unsigned char)(pw->adler >> 16),
                             (unsigned char)(pw->adler >> 8), (unsigned char)pw->adler};
    pw->payload_size += sizeof tail;
    return svo_atomic_write(pw->out, tail, sizeof tail, err);
}

void svo_payload_writer_free(svo_payload_writer *pw)
{
    for (int i = 0; i < SVO_DEFLATE_MAX_THREADS; i++) {
        if (pw->in_huge[i])
            svo_huge_free(pw->in[i], SVO_DEFLATE_BLOCK);
        else
            free(pw->in[i]);
        svo_huge_free(pw->zout[i], pw->zout_cap[i]);
        pw->in[i] = pw->zout[i] = NULL;
        pw->in_huge[i] = 0;
        pw->zout_cap[i] = 0;
    }
}
