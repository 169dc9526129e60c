/* fuzz_svo.c - libFuzzer harness: .svo bytes through svo_packed_read (header checks,
 * payload decoding, the structural validator), once as given and once with both CRC-32s
 * repaired so that mutations get past the checksums to the structure. A tree the reader
 * accepts is walked by the stats and the decoders, which trust validation. */
#include <stdlib.h>
#include <string.h>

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

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > (4u << 20))
        return 0;
    read_one(data, size);
    uint8_t *copy = malloc(size ? size : 1);
    if (!copy)
        return 0;
    memcpy(copy, data, size);
    if (fuzz_repair_svo(copy, size))
        read_one(copy, size);
    free(copy);
    return 0;
}
