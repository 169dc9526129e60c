/* The annotated hex dumps in formats/FORMAT.md, checked against what the code writes. */
#include <stdio.h>
#include <string.h>
#include <zlib.h>

#include "svo_build.h"
#include "svo_packed.h"
#include "testutil.h"

static uint32_t get_u32(const unsigned char *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

/* The same tree in the default encoding, split: version 1.1, encoding 2, one chunk whose
 * header and 5 streams inflate to the bytes FORMAT.md gives. */
static void check_split(const svo_packed *p)
{
    svo_error err;
    const char *path = svo_test_path("example-split.svo");
    CHECK(svo_packed_write(path, p, NULL, &err) == SVO_OK);
    unsigned char b[1024];
    FILE *f = fopen(path, "rb");
    size_t n = f ? fread(b, 1, sizeof b, f) : 0;
    if (f)
        fclose(f);
    CHECKF(n > 256 + 24 && n < sizeof b, "file is %zu bytes", n);
    CHECK(b[10] == 1 && b[11] == 0 && get_u32(b + 0xe8) == 2 && get_u32(b + 0xf0) == n - 256);
    CHECK(get_u32(b + 0x100) == 2); /* leaves */
    static const unsigned char want[5][2] = {{0x01, 0x01}, {0, 0}, {0, 0}, {0, 0}, {0x20, 0x30}};
    size_t at = 0x118;
    for (int s = 0; s < 5; s++) {
        uint32_t len = get_u32(b + 0x104 + 4 * s);
        unsigned char out[4] = {0};
        uLongf got = sizeof out;
        CHECKF(at + len <= n && uncompress(out, &got, b + at, len) == Z_OK && got == 2 &&
                   memcmp(out, want[s], 2) == 0,
               "stream %d inflates to %lu bytes %02x %02x", s, (unsigned long)got, out[0], out[1]);
        at += len;
    }
    CHECK(at == n);
}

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
    check_split(&p);
    svo_packed_free(&p);
    svo_volume_free(&vol);
    return svo_test_finish("test_format_example");
}
