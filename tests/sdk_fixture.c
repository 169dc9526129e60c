/* sdk_fixture - writes a .svol with the tests' own encoder (formats_fixture.h, not the
 * library) and prints the exact optical depth of rays along +z, for tests/test_sdk.sh.
 *
 *   sdk_fixture OUT.svol    # stdout: "X Y TAU" per ray, TAU in double
 *
 * The volume: dims 24^3, two full bricks (1,1,1) and (1,1,2), density
 * (1 + i + 2 j + 3 k) / 8 at voxel (i, j, k) and empty elsewhere, so a ray through column
 * (i, j) of the bricks crosses 8 empty voxels, then 16 voxels of known density.
 */
#include "formats_fixture.h"

static double density(int i, int j, int k) { return (1.0 + i + 2.0 * j + 3.0 * k) / 8.0; }

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: sdk_fixture OUT.svol\n");
        return 2;
    }
    enum { RECORD = SVOL_RECORD_FIXED + 4 * 512 };
    static unsigned char payload[2 * RECORD];
    fx_svol_fields f = {.major = 1, .minor = 0, .dims = {24, 24, 24}, .bricks = 2,
                        .active = 1024, .edge = 8, .decoded = sizeof payload};
    f.xform[0] = f.xform[5] = f.xform[10] = 1.0;
    f.vmin = 1e30f;
    for (int b = 0; b < 2; b++) {
        unsigned char *r = payload + (size_t)b * RECORD;
        int bz = 1 + b;
        fx_put_i32(r, 1);
        fx_put_i32(r + 4, 1);
        fx_put_i32(r + 8, bz);
        fx_put_u32(r + 12, 512);
        memset(r + 16, 0xff, 64);
        for (int v = 0; v < 512; v++) {
            float d = (float)density(8 + v % 8, 8 + v / 8 % 8, 8 * bz + v / 64);
            fx_put_f32(r + 80 + 4 * v, d);
            f.vmin = d < f.vmin ? d : f.vmin;
            f.vmax = d > f.vmax ? d : f.vmax;
        }
    }
    size_t n;
    unsigned char *file = fx_svol_bytes(&f, payload, sizeof payload, 0, fx_crc(payload, sizeof payload), &n);
    if (fx_write_file(argv[1], file, n) != 0) {
        fprintf(stderr, "sdk_fixture: %s: cannot write\n", argv[1]);
        return 1;
    }
    free(file);
    /* Rays through three columns of the bricks and one beside them (tau 0). */
    const int cols[4][2] = {{8, 8}, {11, 14}, {15, 15}, {3, 12}};
    for (int c = 0; c < 4; c++) {
        double tau = 0.0;
        int i = cols[c][0], j = cols[c][1];
        for (int k = 8; k < 24 && i >= 8 && j >= 8; k++)
            tau += (double)(float)density(i, j, k);
        printf("%.1f %.1f %.17g\n", i + 0.5, j + 0.5, tau);
    }
    return 0;
}
