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
#include "svo_bytes.h"
#include "svo_common.h"
#include "svo_parallel.h"

/* 1 when this machine stores int32/float in little-endian order (then arrays are copied
 * as they are). */
int svo_host_is_little_endian(void);

/* A zeroed scratch buffer of n bytes for the writers and readers: from SVO_HUGE_MIN bytes on,
 * whole aligned 2 MiB pages from mmap advised for huge pages, because on a cold heap (a fresh
 * process's, or one whose read ran in a sandboxed child) each 4 KiB page fault costs far more
 * than zeroing its page; below that, calloc. NULL when out of memory. svo_huge_free takes the
 * same n (p may be NULL). */
enum { SVO_HUGE_MIN = 1 << 20 };
void *svo_huge_alloc(size_t n);
void svo_huge_free(void *p, size_t n);

typedef struct svo_reader {
    FILE *f;
    const char *path;
    uint64_t size; /* the file's length */
    uint64_t pos;
} svo_reader;

svo_status svo_reader_open(svo_reader *r, const char *path, svo_error *err);
svo_status svo_reader_read(svo_reader *r, void *buf, size_t n, svo_error *err);
void svo_reader_close(svo_reader *r);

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
    unsigned char *in[SVO_DEFLATE_MAX_THREADS];   /* SVO_DEFLATE_BLOCK each */
    size_t in_len[SVO_DEFLATE_MAX_THREADS];
    int in_huge[SVO_DEFLATE_MAX_THREADS];         /* in[i] came from svo_huge_alloc (else malloc) */
    unsigned char *zout[SVO_DEFLATE_MAX_THREADS]; /* each slot's compressed block, kept for the next */
    size_t zout_cap[SVO_DEFLATE_MAX_THREADS];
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
