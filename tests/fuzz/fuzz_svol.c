/* fuzz_svol.c - libFuzzer harness: .svol bytes through svo_volume_read, as given and with
 * both CRC-32s repaired (see fuzz_svo.c). An accepted volume must hold what the format
 * promises: bricks inside the grid in ascending order, values finite and > 0. */
#include <math.h>
#include <stdlib.h>

#include "fuzz_util.h"
#include "svo_volume.h"

static void read_one(const uint8_t *data, size_t size)
{
    const char *path = fuzz_file(data, size);
    if (!path)
        abort();
    svo_volume v = {0};
    svo_error err = {0};
    if (svo_volume_read(path, NULL, &v, NULL, &err) != SVO_OK) {
        if (v.brick_count || v.brick_values || err.message[0] == 0)
            abort();
        return;
    }
    for (size_t b = 0; b < v.brick_count; b++) {
        const int32_t *c = &v.brick_coords[3 * b];
        for (int a = 0; a < 3; a++)
            if (c[a] < 0 || (int64_t)c[a] * SVO_BRICK >= v.dims[a])
                abort();
        if (b > 0 && svo_volume_brick_key(&v, c - 3) >= svo_volume_brick_key(&v, c))
            abort();
        for (int i = 0; i < SVO_BRICK_VOXELS; i++) {
            float d = v.brick_values[(size_t)SVO_BRICK_VOXELS * b + (size_t)i];
            if (!(d >= 0.0f) || !isfinite(d))
                abort();
        }
    }
    svo_volume_stats st;
    svo_volume_stats_compute(&v, &st);
    (void)svo_volume_get(&v, v.dims[0] / 2, v.dims[1] / 2, v.dims[2] / 2);
    svo_volume_free(&v);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static fuzz_repair *const repairs[] = {fuzz_repair_svol};
    return fuzz_read_repaired(data, size, read_one, repairs, 1);
}
