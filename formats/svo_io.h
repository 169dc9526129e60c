/* svo_io.h - internal: little-endian fields, bounded file reading and the payload codec
 * (raw or zlib) shared by the .svol and .svo readers and writers. Not a public API.
 *
 *   svo_reader r;  svo_reader_open(&r, path, &err);     // knows the file's size
 *   svo_reader_read(&r, header, 256, &err);             // "PATH: byte 40: file ends ..."
 *   svo_payload_reader pr;  svo_payload_reader_begin(&pr, &r, encoding, payload, decoded, &err);
 *   svo_payload_reader_read(&pr, buf, n, &err);         // exactly n decoded bytes, CRC'd
 *   svo_payload_reader_end(&pr, &err);                  // nothing left over
 */
#ifndef SVO_IO_H
#define SVO_IO_H

#include <stdio.h>
#include <string.h>
#include <zlib.h>

#include "svo_atomic.h"
#include "svo_common.h"

static inline void svo_put_u16(unsigned char *p, uint16_t v) { p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8); }
static inline void svo_put_u32(unsigned char *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static inline void svo_put_u64(unsigned char *p, uint64_t v) { for (int i = 0; i < 8; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static inline uint16_t svo_get_u16(const unsigned char *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t svo_get_u32(const unsigned char *p) { uint32_t v = 0; for (int i = 3; i >= 0; i--) v = (v << 8) | p[i]; return v; }
static inline uint64_t svo_get_u64(const unsigned char *p) { uint64_t v = 0; for (int i = 7; i >= 0; i--) v = (v << 8) | p[i]; return v; }
static inline void svo_put_i32(unsigned char *p, int32_t v) { svo_put_u32(p, (uint32_t)v); }
static inline int32_t svo_get_i32(const unsigned char *p) { return (int32_t)svo_get_u32(p); }
void svo_put_f64(unsigned char *p, double v);
double svo_get_f64(const unsigned char *p);
/* Inline: the .svol reader and svo-pack's builder call these once per stored voxel. */
static inline void svo_put_f32(unsigned char *p, float v) { uint32_t u; memcpy(&u, &v, 4); svo_put_u32(p, u); }
static inline float svo_get_f32(const unsigned char *p) { uint32_t u = svo_get_u32(p); float v; memcpy(&v, &u, 4); return v; }

/* 1 when this machine stores int32/float in little-endian order (then arrays are copied
 * as they are). */
int svo_host_is_little_endian(void);

typedef struct svo_reader {
    FILE *f;
    const char *path;
    uint64_t size; /* the file's length */
    uint64_t pos;
} svo_reader;

svo_status svo_reader_open(svo_reader *r, const char *path, svo_error *err);
svo_status svo_reader_read(svo_reader *r, void *buf, size_t n, svo_error *err);
void svo_reader_close(svo_reader *r);

/* Asks the kernel to back [p, p + n) with transparent huge pages where it can (Linux,
 * THP in "madvise" mode): a large buffer then takes 512x fewer page faults. A hint only. */
void svo_advise_huge(void *p, size_t n);

/* Threads for parallel work: online CPUs, at most SVO_IO_MAX_THREADS. */
enum { SVO_IO_MAX_THREADS = 8 };
int svo_io_threads(void);

/* Runs fn(ctx, i) for i = 0..count-1 (count <= SVO_IO_MAX_THREADS), i = 0 on the calling
 * thread and the others on threads of their own (or on the calling thread, in turn, where
 * a thread cannot be had). Returns when all are done. */
void svo_io_parallel(int count, void (*fn)(void *ctx, int i), void *ctx);

/* zlib cannot expand data by more than about 1032:1; a declared decoded size beyond that
 * for the payload's length is a forgery (a zlib bomb is stopped by the declared size). */
#define SVO_ZLIB_MAX_RATIO 1032u

typedef struct svo_payload_reader {
    svo_reader *r;
    uint32_t encoding;
    uint64_t payload_left;   /* compressed bytes not yet read from the file */
    uint64_t decoded_left;   /* decoded bytes still expected */
    uint64_t decoded_pos;
    uint64_t payload_start;
    uint32_t crc;
    int stream_ended;
    z_stream z;
    int z_live;
    unsigned char in[1 << 16];
} svo_payload_reader;

svo_status svo_payload_reader_begin(svo_payload_reader *pr, svo_reader *r, uint32_t encoding,
                                    uint64_t payload_size, uint64_t decoded_size, svo_error *err);
svo_status svo_payload_reader_read(svo_payload_reader *pr, void *out, size_t n, svo_error *err);
/* Checks that the payload ends exactly here; returns the CRC-32 of everything decoded. */
svo_status svo_payload_reader_end(svo_payload_reader *pr, uint32_t *crc, svo_error *err);
void svo_payload_reader_free(svo_payload_reader *pr);

/* The zlib writer compresses 4 MiB blocks independently, several at a time on threads,
 * each ended by a sync flush, and stitches them into one standard zlib stream (header,
 * the blocks, a final empty block, the combined Adler-32): any inflate reads it, and the
 * bytes depend only on the data and the level, never on the thread count. */
enum { SVO_DEFLATE_BLOCK = 4 << 20, SVO_DEFLATE_MAX_THREADS = 8 };

typedef struct svo_payload_writer {
    svo_atomic *out;
    uint32_t encoding;
    int level, strategy;
    int threads;
    uint64_t payload_size;
    uint32_t crc;
    uint32_t adler;
    int pending;                      /* full blocks waiting, plus the one being filled */
    size_t fill;                      /* bytes in the block being filled */
    unsigned char *in[SVO_DEFLATE_MAX_THREADS];
    size_t in_len[SVO_DEFLATE_MAX_THREADS];
} svo_payload_writer;

/* zlib_level: 0 = default (level 1, Z_RLE strategy), 1..9 (default strategy), -1 = raw.
 * threads: 0 = online CPUs (at most 8). Whole blocks given to one write call are compressed
 * from the caller's memory without a copy. */
svo_status svo_payload_writer_begin(svo_payload_writer *pw, svo_atomic *out, int zlib_level,
                                    int threads, svo_error *err);
svo_status svo_payload_writer_write(svo_payload_writer *pw, const void *data, size_t n,
                                    svo_error *err);
svo_status svo_payload_writer_end(svo_payload_writer *pw, svo_error *err);
/* Safe on a writer zeroed with memset, whether or not begin ran. */
void svo_payload_writer_free(svo_payload_writer *pw);

#endif
