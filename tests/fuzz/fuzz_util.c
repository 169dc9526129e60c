#define _GNU_SOURCE 1 /* memfd_create */
#include "fuzz_util.h"

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>
#include <zlib.h>

static int fuzz_fd = -1;
static char fuzz_path[64];

const char *fuzz_file(const uint8_t *data, size_t size)
{
    if (fuzz_fd < 0) {
        fuzz_fd = memfd_create("svo-fuzz", 0);
        if (fuzz_fd < 0)
            return NULL;
        snprintf(fuzz_path, sizeof fuzz_path, "/proc/self/fd/%d", fuzz_fd);
    }
    if (ftruncate(fuzz_fd, 0) != 0)
        return NULL;
    for (size_t done = 0; done < size;) {
        ssize_t w = pwrite(fuzz_fd, data + done, size - done, (off_t)done);
        if (w <= 0)
            return NULL;
        done += (size_t)w;
    }
    return fuzz_path;
}

int fuzz_read_repaired(const uint8_t *data, size_t size, fuzz_reader *read,
                       fuzz_repair *const *repairs, int count)
{
    if (size > (4u << 20))
        return 0;
    read(data, size);
    uint8_t *copy = malloc(size ? size : 1);
    if (!copy)
        return 0;
    memcpy(copy, data, size);
    for (int k = 0; k < count && repairs[k](copy, size); k++)
        read(copy, size);
    free(copy);
    return 0;
}

void fuzz_quiet_stderr(void)
{
    /* Only the stdio stream: libFuzzer's and the sanitizers' reports go to fd 2 itself. */
    FILE *null = fopen("/dev/null", "w");
    if (null)
        stderr = null;
}

static uint32_t get_u32(const uint8_t *p) { return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24; }
static uint64_t get_u64(const uint8_t *p) { return (uint64_t)get_u32(p) | (uint64_t)get_u32(p + 4) << 32; }
static void put_u32(uint8_t *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i)); }

/* CRC-32 of what the payload decodes to, at most `decoded` bytes (and 64 MiB). */
static uint32_t payload_crc(const uint8_t *payload, size_t n, uint32_t encoding, uint64_t decoded)
{
    uint32_t crc = (uint32_t)crc32(0L, Z_NULL, 0);
    if (encoding == 0)
        return (uint32_t)crc32(crc, payload, (uInt)n);
    const uint64_t cap = 64u << 20;
    if (decoded > cap)
        decoded = cap;
    z_stream z;
    memset(&z, 0, sizeof z);
    if (inflateInit(&z) != Z_OK)
        return crc;
    unsigned char out[1 << 15];
    z.next_in = (unsigned char *)(uintptr_t)payload;
    z.avail_in = (uInt)n;
    while (decoded > 0) {
        z.next_out = out;
        z.avail_out = decoded < sizeof out ? (uInt)decoded : (uInt)sizeof out;
        int zr = inflate(&z, Z_NO_FLUSH);
        size_t got = (size_t)(z.next_out - out);
        crc = (uint32_t)crc32(crc, out, (uInt)got);
        decoded -= got;
        if (zr != Z_OK || got == 0)
            break;
    }
    inflateEnd(&z);
    return crc;
}

/* Both formats: header size at 12, header CRC in its last 4 bytes. */
static int repair(uint8_t *b, size_t n, size_t min_header, size_t enc_at, size_t decoded_at,
                  int decoded_is_ints, size_t crc_at)
{
    if (n < min_header)
        return 0;
    uint32_t hs = get_u32(b + 12);
    if (hs < min_header || hs > 4096 || hs > n)
        return 0;
    uint32_t encoding = get_u32(b + enc_at);
    uint64_t decoded = get_u64(b + decoded_at);
    if (decoded_is_ints)
        decoded = decoded > UINT64_MAX / 4 ? UINT64_MAX : decoded * 4;
    put_u32(b + crc_at, payload_crc(b + hs, n - hs, encoding, decoded));
    put_u32(b + hs - 4, (uint32_t)crc32(0L, b, hs - 4));
    return 1;
}

int fuzz_repair_svo(uint8_t *b, size_t n) { return repair(b, n, 256, 232, 200, 1, 248); }
int fuzz_repair_svol(uint8_t *b, size_t n) { return repair(b, n, 192, 164, 176, 0, 184); }
