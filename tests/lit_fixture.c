/* lit_fixture - writes a .svol of known layout with the tests' own encoder (formats_fixture.h,
 * not the library), for tests/test_lit_reference.sh: boxes of constant density.
 *
 *   lit_fixture OUT.svol NX,NY,NZ [X0,Y0,Z0,X1,Y1,Z1,DENSITY ...]
 *
 * Each box fills the voxels X0 <= i < X1, Y0 <= j < Y1, Z0 <= k < Z1 (clipped to the grid)
 * with DENSITY (a float, > 0; 0 clears), later boxes over earlier ones; the rest is empty.
 * Voxel size 1, index_min 0: svo-pack and svo-view place it like any other volume.
 */
#include <math.h>

#include "formats_fixture.h"

enum { LIT_FX_MAX_VOXELS = 256 * 256 * 256 };

static int parse_box(const char *s, const int n[3], float *grid)
{
    long b[6];
    float d;
    char tail;
    if (sscanf(s, "%ld,%ld,%ld,%ld,%ld,%ld,%f%c", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5], &d,
               &tail) != 7 || !(d >= 0.0f) || !(d < INFINITY))
        return 0;
    for (int a = 0; a < 3; a++) {
        b[a] = b[a] < 0 ? 0 : b[a];
        b[3 + a] = b[3 + a] > n[a] ? n[a] : b[3 + a];
    }
    for (long k = b[2]; k < b[5]; k++)
        for (long j = b[1]; j < b[4]; j++)
            for (long i = b[0]; i < b[3]; i++)
                grid[((size_t)k * (size_t)n[1] + (size_t)j) * (size_t)n[0] + (size_t)i] = d;
    return 1;
}

/* The brick records of the grid, in ascending linear brick order (FORMAT.md); *size gets
 * the bytes, f its counts and range. */
static unsigned char *encode_bricks(const int n[3], const float *grid, fx_svol_fields *f,
                                    size_t *size)
{
    int nb[3] = {(n[0] + 7) / 8, (n[1] + 7) / 8, (n[2] + 7) / 8};
    size_t cap = (size_t)nb[0] * nb[1] * nb[2] * SVOL_RECORD_MAX, at = 0;
    unsigned char *out = calloc(cap ? cap : 1, 1);
    f->vmin = INFINITY;
    for (int bz = 0; out && bz < nb[2]; bz++)
        for (int by = 0; by < nb[1]; by++)
            for (int bx = 0; bx < nb[0]; bx++) {
                unsigned char *r = out + at;
                uint32_t count = 0;
                for (int v = 0; v < 512; v++) {
                    int i = 8 * bx + v % 8, j = 8 * by + v / 8 % 8, k = 8 * bz + v / 64;
                    if (i >= n[0] || j >= n[1] || k >= n[2])
                        continue;
                    float d = grid[((size_t)k * (size_t)n[1] + (size_t)j) * (size_t)n[0] + (size_t)i];
                    if (!(d > 0.0f))
                        continue;
                    r[16 + v / 8] |= (unsigned char)(1u << (v % 8)); /* bit v & 63 of word v >> 6, LE */
                    fx_put_f32(r + SVOL_RECORD_FIXED + 4 * count++, d);
                    f->vmin = d < f->vmin ? d : f->vmin;
                    f->vmax = d > f->vmax ? d : f->vmax;
                }
                if (count == 0)
                    continue;
                fx_put_i32(r, bx);
                fx_put_i32(r + 4, by);
                fx_put_i32(r + 8, bz);
                fx_put_u32(r + 12, count);
                at += SVOL_RECORD_FIXED + 4 * (size_t)count;
                f->bricks++;
                f->active += count;
            }
    if (f->active == 0)
        f->vmin = 0.0f;
    *size = at;
    return out;
}

int main(int argc, char **argv)
{
    int n[3];
    char tail;
    if (argc < 3 || sscanf(argv[2], "%d,%d,%d%c", &n[0], &n[1], &n[2], &tail) != 3 || n[0] < 1 ||
        n[1] < 1 || n[2] < 1 || (double)n[0] * n[1] * n[2] > LIT_FX_MAX_VOXELS) {
        fprintf(stderr, "usage: lit_fixture OUT.svol NX,NY,NZ [X0,Y0,Z0,X1,Y1,Z1,DENSITY ...]\n");
        return 2;
    }
    float *grid = calloc((size_t)n[0] * n[1] * n[2], sizeof(float));
    for (int a = 3; grid && a < argc; a++)
        if (!parse_box(argv[a], n, grid)) {
            fprintf(stderr, "lit_fixture: '%s' is not X0,Y0,Z0,X1,Y1,Z1,DENSITY\n", argv[a]);
            return 2;
        }
    fx_svol_fields f = {.major = 1, .minor = 0, .dims = {n[0], n[1], n[2]}, .edge = 8};
    f.xform[0] = f.xform[5] = f.xform[10] = 1.0;
    size_t payload_size = 0, size;
    unsigned char *payload = grid ? encode_bricks(n, grid, &f, &payload_size) : NULL;
    if (!payload) {
        fprintf(stderr, "lit_fixture: out of memory\n");
        return 1;
    }
    f.decoded = payload_size;
    unsigned char *file = fx_svol_bytes(&f, payload, payload_size, 0, fx_crc(payload, payload_size), &size);
    if (fx_write_file(argv[1], file, size) != 0) {
        fprintf(stderr, "lit_fixture: %s: cannot write\n", argv[1]);
        return 1;
    }
    free(file);
    free(payload);
    free(grid);
    return 0;
}
