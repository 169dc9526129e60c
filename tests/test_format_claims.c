/* test_format_claims.c - measures FORMAT.md's quantization claims for .svo against an
 * independent double computation, and checks a few of its stated rules on hand-made arrays.
 *
 * Volumes with values spread over 34 binary exponents below their maximum are packed
 * (svo_build, lossless, full depth), written and read back; this file's own walk of the
 * array gives every voxel its q, and q x scale in double is compared with the input float.
 * With max = m 2^e (0.5 <= m < 1) and scale = 2^(e-30):
 *   - every voxel with d >= scale/2 is within 2^(e-31) (and some voxel reaches it: tight);
 *   - a voxel with d < scale/2 reads as scale (q = 1), an error below scale;
 *   - every d >= 2^(e-7) is exact, and a d in [max/128, 2^(e-7)) with an odd mantissa is not
 *     (the old claim "d >= max/128 is exact" fails on it, so this cannot pass vacuously).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "formats_fixture.h"
#include "svo_build.h"
#include "svo_packed.h"
#include "svo_volume.h"
#include "testutil.h"

/* fx_rng's state: the measured values are this seed's draws. */
static uint32_t rng_state = 20261214u;

enum { NX = 32, NY = 32, NZ = 16 };

static size_t at(int x, int y, int z) { return (size_t)x + NX * ((size_t)y + NY * (size_t)z); }

/* The array rule of FORMAT.md, walked here: a group's slot c is the octant
 * (x >= mid) << 2 | (y >= mid) << 1 | (z >= mid) of its parent's cube, mid the cube's
 * midpoint in voxels; a leaf's cube, clipped to dims, gets q. */
static void walk(const svo_packed *p, size_t base, const int64_t origin[3], int64_t size, int64_t *q)
{
    int64_t half = size / 2;
    for (int c = 0; c < 8; c++) {
        int32_t v = p->nodes[base + (size_t)c];
        int64_t o[3] = {origin[0] + ((c >> 2) & 1) * half, origin[1] + ((c >> 1) & 1) * half,
                        origin[2] + (c & 1) * half};
        if (v > 0) {
            walk(p, (size_t)v, o, half, q);
        } else if (v < 0) {
            for (int64_t z = o[2]; z < o[2] + half && z < p->dims[2]; z++)
                for (int64_t y = o[1]; y < o[1] + half && y < p->dims[1]; y++)
                    for (int64_t x = o[0]; x < o[0] + half && x < p->dims[0]; x++)
                        q[at((int)x, (int)y, (int)z)] = -(int64_t)v;
        }
    }
}

static float odd_mantissa_at_or_above(float x)
{
    uint32_t u;
    memcpy(&u, &x, 4);
    if (!(u & 1u))
        u++;
    memcpy(&x, &u, 4);
    return x;
}

typedef struct tally {
    double worst_rel;       /* worst error / max over voxels with d >= scale/2 */
    double worst_of_bound;  /* the same error / 2^(e-31) */
    uint64_t checked, exact_zone, floored, old_claim_misses;
} tally;

static void measure(float vmax, tally *all)
{
    const int32_t dims[3] = {NX, NY, NZ};
    size_t n = (size_t)NX * NY * NZ;
    float *d = calloc(n, sizeof *d);
    int64_t *q = calloc(n, sizeof *q);
    CHECK(d && q);
    int e;
    frexp((double)vmax, &e);
    const double scale = ldexp(1.0, e - 30), bound = ldexp(1.0, e - 31), exact_from = ldexp(1.0, e - 7);
    for (size_t i = 0; i < n; i++) {
        if (fx_rng(&rng_state) % 8 == 0)
            continue; /* empty */
        int k = 1 + (int)(fx_rng(&rng_state) % 34); /* 2^(e-35) .. just below 2^(e-1): some below scale/2 */
        float mant = (float)(0x800000u | (fx_rng(&rng_state) & 0x7fffffu)) / 16777216.0f;
        d[i] = ldexpf(mant, e - k);
    }
    d[at(0, 0, 0)] = vmax;
    d[at(1, 0, 0)] = (float)(3.0 * bound); /* 1.5 scale: rounds half up to q = 2, error = bound */
    /* The counterexample to "d >= max / 128 is exact": in [max/128, 2^(e-7)), odd mantissa. */
    const float cx = odd_mantissa_at_or_above(vmax / 128.0f);
    CHECKF(cx >= vmax / 128.0f && (double)cx < exact_from && cx < vmax / 64.0f,
           "max %g: counterexample %.9g not in [max/128, 2^(e-7))", (double)vmax, (double)cx);
    d[at(2, 0, 0)] = cx;

    svo_volume vol;
    fx_volume_from_dense(&vol, dims, d);
    svo_packed built = {0}, p = {0};
    svo_error err = {0};
    CHECKF(svo_build(&vol, NULL, &built, NULL, &err) == SVO_OK, "build: %s", err.message);
    CHECKF(built.value_scale == scale, "max %g: scale %g, expected 2^(e-30) = %g", (double)vmax,
           built.value_scale, scale);
    const char *path = svo_test_path("claims.svo");
    CHECKF(svo_packed_write(path, &built, NULL, &err) == SVO_OK, "write: %s", err.message);
    CHECKF(svo_packed_read(path, NULL, &p, NULL, &err) == SVO_OK, "read: %s", err.message);
    CHECK(p.value_scale == scale && p.depth == 5);

    int64_t origin[3] = {0, 0, 0};
    if (p.nodes)
        walk(&p, 0, origin, (int64_t)1 << p.depth, q);
    double worst = 0.0;
    uint64_t misses = 0;
    for (size_t i = 0; i < n; i++) {
        if (d[i] == 0.0f) {
            CHECKF(q[i] == 0, "voxel %zu: empty input reads q = %lld", i, (long long)q[i]);
            continue;
        }
        double ref = (double)d[i], got = (double)q[i] * p.value_scale, error = fabs(got - ref);
        CHECKF(q[i] >= 1 && q[i] <= (1 << 30), "voxel %zu: q = %lld", i, (long long)q[i]);
        if (ref >= bound) {
            CHECKF(error <= bound, "voxel %zu: d %.9g, error %g > 2^(e-31) = %g", i, ref, error, bound);
            worst = error > worst ? error : worst;
            all->checked++;
        } else {
            CHECKF(q[i] == 1 && error < scale, "voxel %zu: d %.9g below scale/2 reads q = %lld",
                   i, ref, (long long)q[i]);
            all->floored++;
        }
        if (ref >= exact_from) {
            CHECKF(error == 0.0, "voxel %zu: d %.9g >= 2^(e-7) is not exact (error %g)", i, ref, error);
            all->exact_zone++;
        } else if (ref >= (double)vmax / 128.0 && error != 0.0) {
            misses++;
        }
    }
    double cx_err = fabs((double)q[at(2, 0, 0)] * p.value_scale - (double)cx);
    CHECKF(cx_err > 0.0, "max %g: d = %.9g (>= max/128, < 2^(e-7)) came back exact", (double)vmax, (double)cx);
    CHECKF(worst >= bound / 2, "max %g: worst error %g is not within 2 of the bound %g", (double)vmax, worst, bound);
    printf("max %-12.7g e %4d: worst error %.3g = %.4f x 2^(e-31) = %.3g of max; %llu voxels in "
           "[max/128, 2^(e-7)) not exact\n",
           (double)vmax, e, worst, worst / bound, worst / (double)vmax, (unsigned long long)misses);
    all->old_claim_misses += misses;
    if (worst / (double)vmax > all->worst_rel)
        all->worst_rel = worst / (double)vmax;
    if (worst / bound > all->worst_of_bound)
        all->worst_of_bound = worst / bound;
    svo_packed_free(&p);
    svo_packed_free(&built);
    svo_volume_free(&vol);
    free(d);
    free(q);
}

/* FORMAT.md: an empty volume packs to the root's 8 empty slots with value scale 1, and a
 * group whose 8 children are all empty is accepted. */
static void test_empty_rules(void)
{
    const int32_t dims[3] = {5, 3, 2};
    svo_volume vol;
    svo_error err = {0};
    CHECK(svo_volume_init(&vol, dims, &err) == SVO_OK);
    svo_packed p = {0}, back = {0};
    CHECKF(svo_build(&vol, NULL, &p, NULL, &err) == SVO_OK, "build: %s", err.message);
    CHECK(p.value_scale == 1.0 && p.int_count == 8 && p.empty_count == 8 && p.leaf_count == 0);
    const char *path = svo_test_path("empty.svo");
    CHECKF(svo_packed_write(path, &p, NULL, &err) == SVO_OK, "write: %s", err.message);
    CHECKF(svo_packed_read(path, NULL, &back, NULL, &err) == SVO_OK, "read: %s", err.message);
    CHECK(back.value_scale == 1.0);
    svo_packed_free(&back);
    svo_packed_free(&p);
    svo_volume_free(&vol);

    int32_t nodes[16] = {8, 0, 0, 0, 0, 0, 0, 0};
    svo_packed h = {0};
    h.depth = 2;
    h.dims[0] = h.dims[1] = h.dims[2] = 4;
    h.value_scale = 0.25; /* any power of two: no leaf uses it */
    h.int_count = 16;
    h.nodes = nodes;
    h.parent_count = 1;
    h.empty_count = 15;
    CHECKF(svo_packed_validate(&h, &err) == SVO_OK, "a group of 8 empty children: %s", err.message);
}

int main(void)
{
    tally all = {0};
    const float maxima[] = {0.5f, 0.75f, 1.0f, 0.99999994f, 12345.678f, 3.0e-12f, 7.0e20f};
    for (size_t i = 0; i < sizeof maxima / sizeof *maxima; i++)
        measure(maxima[i], &all);
    CHECKF(all.worst_rel <= ldexp(1.0, -30), "worst error %g of max is beyond 2^-30", all.worst_rel);
    CHECKF(all.worst_rel > ldexp(1.0, -31), "worst error %g of max: the old 2^-31 claim was not shown false",
           all.worst_rel);
    CHECK(all.old_claim_misses > 0 && all.exact_zone > 0 && all.floored > 0);
    printf("all: %llu voxels >= scale/2, worst %.4f x 2^(e-31), %.4g x 2^-30 of max (old claim 2^-31: "
           "%.2f x); %llu floored to q = 1; %llu exact above 2^(e-7); %llu not exact in [max/128, 2^(e-7))\n",
           (unsigned long long)all.checked, all.worst_of_bound, all.worst_rel / ldexp(1.0, -30),
           all.worst_rel / ldexp(1.0, -31), (unsigned long long)all.floored,
           (unsigned long long)all.exact_zone, (unsigned long long)all.old_claim_misses);
    test_empty_rules();
    return svo_test_finish("test_format_claims");
}
