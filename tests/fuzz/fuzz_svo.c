/* fuzz_svo.c - libFuzzer harness: .svo bytes through svo_packed_read (header checks,
 * payload decoding in all three encodings, the structural validator), once as given and
 * once with both CRC-32s repaired so that mutations get past the checksums to the
 * structure. A tree the reader accepts is walked by the stats and the decoders, which
 * trust validation. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "fuzz_util.h"
#include "svo_packed.h"

static void read_one(const uint8_t *data, size_t size)
{
    const char *path = fuzz_file(data, size);
    if (!path)
        abort();
    svo_packed p = {0};
    svo_error err = {0};
    svo_file_info info;
    if (svo_packed_read(path, NULL, &p, &info, &err) != SVO_OK) {
        if (p.nodes || err.message[0] == 0 || strlen(err.message) >= sizeof err.message)
            abort(); /* a failed read leaves *out zeroed and always says why */
        return;
    }
    if (svo_packed_validate(&p, &err) != SVO_OK)
        abort(); /* the reader returned a tree its own validator rejects */
    svo_packed_stats st;
    svo_packed_stats_compute(&p, &st);
    uint64_t n = (uint64_t)p.dims[0] * (uint64_t)p.dims[1] * (uint64_t)p.dims[2];
    if (n <= (1u << 18)) {
        float *grid = malloc((size_t)n * sizeof *grid);
        if (grid && svo_packed_decode(&p, grid, (size_t)n, &err) != SVO_OK)
            abort();
        free(grid);
        svo_volume v = {0};
        if (svo_packed_to_volume(&p, &v, &err) == SVO_OK)
            svo_volume_free(&v);
    }
    svo_packed_free(&p);
}

/* A split payload's CRC-32 covers the array rebuilt from it, which fuzz_repair_svo cannot
 * make: the reader's complaint names it ("the data gives X"), so it is put in the header
 * (and the header's CRC-32 fixed). Returns 1 when the bytes were changed. */
static int repair_split_crc(uint8_t *b, size_t size)
{
    const char *path = fuzz_file(b, size);
    svo_packed p = {0};
    svo_error err = {0};
    if (!path || svo_packed_read(path, NULL, &p, NULL, &err) == SVO_OK) {
        svo_packed_free(&p);
        return 0;
    }
    const char *at = strstr(err.message, "byte 248: array CRC-32 is ");
    const char *gives = at ? strstr(at, "the data gives ") : NULL;
    unsigned crc;
    uint32_t hs = size >= 256 ? (uint32_t)b[12] | (uint32_t)b[13] << 8 | (uint32_t)b[14] << 16 | (uint32_t)b[15] << 24 : 0;
    if (!gives || sscanf(gives, "the data gives %8x", &crc) != 1 || hs < 256 || hs > size)
        return 0;
    for (int i = 0; i < 4; i++)
        b[248 + i] = (uint8_t)(crc >> (8 * i));
    uint32_t h = (uint32_t)crc32(0L, b, hs - 4);
    for (int i = 0; i < 4; i++)
        b[hs - 4 + i] = (uint8_t)(h >> (8 * i));
    return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static fuzz_repair *const repairs[] = {fuzz_repair_svo, repair_split_crc};
    return fuzz_read_repaired(data, size, read_one, repairs, 2);
}
