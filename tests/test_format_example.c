/* The annotated hex dump in formats/FORMAT.md, checked against what the code writes. */
#include <stdio.h>
#include <string.h>

#include "svo_build.h"
#include "svo_packed.h"
#include "testutil.h"

int main(void)
{
    int32_t dims[3] = {2, 1, 1};
    svo_volume vol;
    svo_error err;
    CHECK(svo_volume_init(&vol, dims, &err) == SVO_OK);
    float vals[SVO_BRICK_VOXELS] = {0};
    vals[0] = 2.0f;
    vals[1] = 3.0f;
    int32_t c[3] = {0, 0, 0};
    CHECK(svo_volume_add_brick(&vol, c, vals, &err) == SVO_OK);
    svo_packed p;
    CHECK(svo_build(&vol, NULL, &p, NULL, &err) == SVO_OK);
    svo_write_options raw = {0};
    raw.zlib_level = -1;
    const char *path = svo_test_path("example.svo");
    CHECK(svo_packed_write(path, &p, &raw, &err) == SVO_OK);
    unsigned char b[512];
    FILE *f = fopen(path, "rb");
    size_t n = f ? fread(b, 1, sizeof b, f) : 0;
    if (f)
        fclose(f);
    CHECKF(n == 256 + 32, "file is %zu bytes", n);
    static const unsigned char array[32] = {
        0x00, 0x00, 0x00, 0xe0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        0x00, 0x00, 0x00, 0xd0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    CHECK(memcmp(b + 0x100, array, 32) == 0);
    static const unsigned char magic[8] = {0x53, 0x56, 0x4f, 0x50, 0x0d, 0x0a, 0x1a, 0x0a};
    CHECK(memcmp(b, magic, 8) == 0);
    CHECK(b[16] == 1 && b[20] == 2);                       /* depth 1, resolution 2 */
    CHECK(b[0xc8] == 8 && b[0xd0] == 0 && b[0xd8] == 2 && b[0xe0] == 6);
    double scale;
    memcpy(&scale, b + 192, 8);                            /* little-endian host */
    CHECKF(scale == 1.0 / 268435456.0, "scale %g", scale);
    svo_packed_free(&p);
    svo_volume_free(&vol);
    return svo_test_finish("test_format_example");
}
