/* test_noise_simd.c - the row kernels (svo_noise_simd.h): every kernel this CPU supports, and
 * the portable one always, gives svo_noise_octaves_evalf's bits (so the same as each other);
 * their error against the double reference, with simplex-face jumps counted; the early exit
 * changes no output bit and the bound it rests on is re-proved; svo_gen_volume gives the
 * same bytes for every kernel, thread count and with or without the early exit. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "svo_gen.h"
#include "svo_gen_internal.h"
#include "svo_noise_simd.h"
#include "testutil.h"

static svo_noise_kernel kernels[3];
static int n_kernels;

static int bits_equal(float a, float b) { return memcmp(&a, &b, sizeof a) == 0; }

/* Error bookkeeping against the double reference, in units of the range. */
typedef struct err_stats {
    long samples, jumps, bad_jumps, mismatches;
    double worst_regular, worst;
} err_stats;

static void account(err_stats *e, double got, double ref, double range)
{
    double d = fabs(got - ref) / range;
    e->samples++;
    e->worst = fmax(e->worst, d);
    if (d > 1e-5) {
        e->jumps++;
        e->bad_jumps += d > 1e-3;
    } else {
        e->worst_regular = fmax(e->worst_regular, d);
    }
}

/* One row through every kernel, raw values: bits equal to evalf's; error vs the reference
 * accounted once (all kernels have the same bits). */
static void check_row(const svo_noise *n, const svo_noise_octaves *o, int32_t xb, int count,
                      double ox, double y, double z, err_stats *e, int with_reference)
{
    float want[300], got[300];
    for (int i = 0; i < count; i++)
        want[i] = svo_noise_octaves_evalf(n, o, (double)(xb + i) + ox, y, z);
    for (int k = 0; k < n_kernels; k++) {
        svo_noise_rows r;
        if (svo_noise_rows_init(&r, n, o, kernels[k], -INFINITY, 0, NULL) != SVO_OK) {
            CHECK(0);
            continue;
        }
        memset(got, 0xff, sizeof got);
        svo_noise_rows_eval(&r, xb, count, ox, y, z, got);
        long bad = 0;
        for (int i = 0; i < count; i++)
            bad += !bits_equal(got[i], want[i]);
        CHECK(got[count] != got[count] || !bits_equal(got[count], 0.0f)); /* untouched: NaN */
        if (bad && e->mismatches < 5)
            fprintf(stderr, "%s: row x %d+%d (%.17g, %.17g, %.17g): %ld values differ, e.g. "
                    "%.9g vs %.9g\n", svo_noise_kernel_name(kernels[k]), (int)xb, count, ox, y, z,
                    bad, got[0], want[0]);
        e->mismatches += bad;
    }
    if (with_reference) {
        double range = 2.0 * o->half_range;
        for (int i = 0; i < count; i++)
            account(e, want[i], svo_noise_octaves_eval(n, o, (double)(xb + i) + ox, y, z), range);
    }
}

static void report(const char *what, const err_stats *e)
{
    printf("%-34s %8ld samples, max error %.3g of range (%.3g away from faces), %ld jumps "
           "> 1e-5, %ld kernel mismatches\n",
           what, e->samples, e->worst, e->worst_regular, e->jumps, e->mismatches);
    CHECKF(e->mismatches == 0, "%s: %ld values differ between kernels", what, e->mismatches);
    CHECKF(e->worst_regular <= 1e-5, "%s: error %.3g", what, e->worst_regular);
    CHECKF(e->jumps * 1000 < e->samples, "%s: %ld of %ld values jump", what, e->jumps,
           e->samples);
    CHECKF(e->bad_jumps == 0, "%s: %ld jumps beyond 1e-3 of the range", what, e->bad_jumps);
}

static void test_values(void)
{
    svo_noise n;
    svo_noise_octaves o;
    svo_noise_init(&n, 0);
    svo_noise_octaves_init(&o, 8, 1.0, 0.0015, -70.0, 400.0);

    /* The thesis grid: 64^3 at offset 0 (integer coordinates: many near-ties). */
    err_stats e = {0};
    for (int z = 0; z < 64; z++)
        for (int y = 0; y < 64; y++)
            check_row(&n, &o, 0, 64, 0.0, (double)y, (double)z, &e, 1);
    report("thesis 64^3", &e);

    /* Random rows: offsets with fractions, odd lengths (tails), integer and not. */
    memset(&e, 0, sizeof e);
    for (int i = 0; i < 3000; i++) {
        double ox = (svo_test_rnd() * 2 - 1) * 1e5, y = (svo_test_rnd() * 2 - 1) * 1e5, z = (svo_test_rnd() * 2 - 1) * 1e5;
        if (i % 2)
            ox = floor(ox), y = floor(y), z = floor(z);
        int count = 1 + (int)(svo_test_rnd() * 99), xb = (int)(svo_test_rnd() * 2000) - 1000;
        check_row(&n, &o, xb, count, ox, y, z, &e, 1);
    }
    report("random offsets", &e);

    /* Near the lattice limit: the finest octave at up to 0.9999 * 2^29. */
    memset(&e, 0, sizeof e);
    double far = SVO_NOISE_MAX_COORD / (0.0015 * 128.0) * 0.9999;
    for (int i = 0; i < 400; i++) {
        double s = i % 2 ? -1.0 : 1.0;
        double ox = s * far - 300.0 + svo_test_rnd(), y = -s * far + svo_test_rnd() * 100, z = far * (svo_test_rnd() * 2 - 1);
        if (i % 4 < 2)
            ox = floor(ox), y = floor(y), z = floor(z);
        check_row(&n, &o, (int)(svo_test_rnd() * 200), 64, ox, y, z, &e, 1);
    }
    report("huge offsets", &e);

    /* Other parameters and seeds; a single octave at scale 1 near its own limit. */
    static const struct { int oct; double p, s, lo, hi, reach; uint64_t seed; } cases[] = {
        {3, 0.5, 0.05, -1.0, 1.0, 1e4, 7},
        {12, 0.7, 0.001, -5.0, 500.0, 1e3, 12345},
        {1, 1.0, 1.0, 0.0, 1.0, 5.3e8, 3},
        {5, 2.0, 0.3, 10.0, 20.0, 1e6, 0}};
    memset(&e, 0, sizeof e);
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        svo_noise ns;
        svo_noise_octaves oc;
        svo_noise_init(&ns, cases[c].seed);
        svo_noise_octaves_init(&oc, cases[c].oct, cases[c].p, cases[c].s, cases[c].lo,
                               cases[c].hi);
        for (int i = 0; i < 400; i++) {
            double r = cases[c].reach;
            double ox = (svo_test_rnd() * 2 - 1) * r, y = (svo_test_rnd() * 2 - 1) * r, z = (svo_test_rnd() * 2 - 1) * r;
            if (i % 2)
                ox = floor(ox), y = floor(y), z = floor(z);
            check_row(&ns, &oc, 0, 37, ox, y, z, &e, 1);
        }
    }
    report("other parameters and seeds", &e);

    /* The AVX-512 kernel's two cells: octave-0 units where frequencies double exactly and
     * coordinates are 0 or >= 2^-40, else the per-octave double cell, also for part of a
     * group (x = 0 exactly, -0, tiny and subnormal coordinates; a frequency not doubled). */
    memset(&e, 0, sizeof e);
    static const double tiny_y[] = {0.0, -0.0, 1e-300, 3e-13, 4.9e-324, 7.0};
    static const double tiny_ox[] = {0.0, 1e-13, -1e-13, 2.5e-10, 0.5};
    for (size_t a = 0; a < sizeof tiny_y / sizeof tiny_y[0]; a++)
        for (size_t b = 0; b < sizeof tiny_ox / sizeof tiny_ox[0]; b++)
            check_row(&n, &o, -20, 45, tiny_ox[b], tiny_y[a], tiny_y[(a + b) % 6], &e, 1);
    svo_noise_octaves odd = o;
    odd.frequency[3] *= 1.5;
    svo_noise_rows probe;
    CHECK(svo_noise_rows_init(&probe, &n, &o, SVO_NOISE_KERNEL_SCALAR, -INFINITY, 0, NULL) ==
              SVO_OK && probe.octaves_scaled);
    CHECK(svo_noise_rows_init(&probe, &n, &odd, SVO_NOISE_KERNEL_SCALAR, -INFINITY, 0, NULL) ==
              SVO_OK && !probe.octaves_scaled);
    for (int z = 0; z < 8; z++)
        for (int y = 0; y < 8; y++)
            check_row(&n, &odd, 0, 64, 0.0, (double)y, (double)z, &e, 1);
    report("cell paths (zero, tiny, odd frequency)", &e);
}

/* Thresholded output: with and without the early exit, every kernel, the same bits as
 * evalf thresholded. Also counts how often the exit could fire (so the test is not
 * vacuous). */
static void test_early_exit(void)
{
    svo_noise n;
    svo_noise_octaves o;
    svo_noise_init(&n, 0);
    svo_noise_octaves_init(&o, 8, 1.0, 0.0015, -70.0, 400.0);
    static const double thresholds[] = {230.0, 150.0, 300.0, 0.0, 380.0};
    static const double offsets[][3] = {{0, 0, 0}, {300.5, -41.0, 1000.25}, {-5000, 777, 3.5}};
    float want[128], got[128];
    long mismatches = 0, exitable = 0, voxels = 0, stored = 0;
    for (size_t t = 0; t < sizeof thresholds / sizeof thresholds[0]; t++)
        for (size_t f = 0; f < sizeof offsets / sizeof offsets[0]; f++) {
            svo_noise_rows rk[3][2];
            for (int k = 0; k < n_kernels; k++)
                for (int ee = 0; ee < 2; ee++)
                    CHECK(svo_noise_rows_init(&rk[k][ee], &n, &o, kernels[k], thresholds[t], ee,
                                              NULL) == SVO_OK);
            CHECK(rk[0][1].early_exit);
            for (int z = 0; z < 24; z++)
                for (int y = 0; y < 24; y++) {
                    double py = y + offsets[f][1], pz = z + offsets[f][2];
                    for (int i = 0; i < 128; i++) {
                        double px = (double)i + offsets[f][0];
                        float v = svo_noise_octaves_evalf(&n, &o, px, py, pz);
                        want[i] = (double)v > thresholds[t] ? v : 0.0f;
                        stored += want[i] != 0.0f;
                        /* Would the scalar exit fire for this voxel? */
                        float total = 0.0f;
                        for (int k = 0; k < o.count; k++) {
                            double fr = o.frequency[k];
                            total += svo_noise3f(&n, px * fr, py * fr, pz * fr) * o.amplitude_f[k];
                            if (total <= rk[0][1].cut[k]) {
                                exitable++;
                                CHECK(want[i] == 0.0f);
                                break;
                            }
                        }
                        voxels++;
                    }
                    for (int k = 0; k < n_kernels; k++)
                        for (int ee = 0; ee < 2; ee++) {
                            svo_noise_rows_eval(&rk[k][ee], 0, 128, offsets[f][0], py, pz, got);
                            for (int i = 0; i < 128; i++)
                                mismatches += !bits_equal(got[i], want[i]);
                        }
                }
        }
    printf("early exit: %ld voxels, %ld stored, %ld could exit early, %ld mismatches\n", voxels,
           stored, exitable, mismatches);
    CHECKF(mismatches == 0, "%ld thresholded values differ (kernel or early exit)", mismatches);
    CHECKF(exitable * 10 > voxels, "the early exit fires for only %ld of %ld voxels", exitable,
           voxels);
    CHECK(stored * 20 > voxels && stored * 20 < voxels * 19);
}

/* The generator: the same bytes for every kernel, thread count and exit setting. */
static int same_volume(const svo_volume *a, const svo_volume *b)
{
    return a->brick_count == b->brick_count &&
           memcmp(a->brick_coords, b->brick_coords, a->brick_count * 3 * sizeof(int32_t)) == 0 &&
           memcmp(a->brick_values, b->brick_values,
                  a->brick_count * SVO_BRICK_VOXELS * sizeof(float)) == 0;
}

static void test_gen_identity(void)
{
    svo_gen_options o = {0};
    o.dims[0] = 77;
    o.dims[1] = 40;
    o.dims[2] = 33;
    o.offset[0] = 90.5;
    o.offset[1] = -3.0;
    o.offset[2] = 12.0; /* threshold 0: SVO_GEN_DEFAULT_THRESHOLD */
    svo_volume first = {0};
    svo_gen_stats st0;
    int have = 0;
    static const int threads[] = {1, 2, 5};
    for (int k = 0; k < n_kernels; k++)
        for (int ee = 0; ee < 2; ee++)
            for (int t = 0; t < 3; t++) {
                svo_gen_knobs knobs = {0};
                knobs.kernel = (int)kernels[k];
                knobs.no_early_exit = !ee;
                o.threads = threads[t];
                svo_volume v = {0};
                svo_gen_stats st;
                svo_error err = {0};
                if (svo_gen_volume_knobs(&o, &knobs, &v, &st, &err) != SVO_OK) {
                    CHECKF(0, "%s", err.message);
                    continue;
                }
                CHECK(st.kernel == (int)kernels[k]);
                if (!have) {
                    first = v;
                    st0 = st;
                    have = 1;
                    CHECKF(v.brick_count > 5 && st.empty_voxels > st.voxels / 10 &&
                               st.active_voxels > st.voxels / 20,
                           "pick a case with empty and stored voxels (%llu active)",
                           (unsigned long long)st.active_voxels);
                    continue;
                }
                CHECKF(same_volume(&first, &v), "%s, early exit %d, %d threads: other bytes",
                       svo_noise_kernel_name(kernels[k]), ee, threads[t]);
                CHECK(st.sum == st0.sum && st.min == st0.min && st.max == st0.max &&
                      st.active_voxels == st0.active_voxels);
                svo_volume_free(&v);
            }
    svo_volume_free(&first);

    svo_error err;
    svo_gen_options r;
    svo_gen_knobs bad = {0}, rk;
    bad.kernel = 99;
    CHECK(svo_gen_options_resolve_knobs(&o, &bad, &r, &rk, &err) == SVO_ERR_ARG &&
          strstr(err.message, "kernel"));
    /* No knobs: the best kernel, early exit on. */
    CHECK(svo_gen_options_resolve_knobs(&o, NULL, &r, &rk, &err) == SVO_OK &&
          rk.kernel == (int)svo_noise_kernel_best() && !rk.reference && !rk.no_early_exit);
}

/* Re-proves SVO_NOISE_BOUND (see svo_noise_simd.h): a branch and bound over the skewed
 * simplex u >= v >= w of the gradient-free majorant, with a Lipschitz constant of 29.6
 * (32 * 4 * sqrt(2) * max_u (0.6 - u)^3 (0.6 + 7u), u = |d|^2). Boxes are pruned once their
 * bound is below the constant minus 1e-3 (room for the float kernels' rounding). */
static double majorant(double u, double v, double w)
{
    static const double G3 = 1.0 / 6.0;
    static const int off[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {1, 1, 1}};
    double s = (u + v + w) * G3, p[3] = {u - s, v - s, w - s}, sum = 0.0;
    for (int k = 0; k < 4; k++) {
        double a[3], r2 = 0.0;
        for (int c = 0; c < 3; c++) {
            double d = p[c] - (off[k][c] - k * G3);
            r2 += d * d;
            a[c] = fabs(d);
        }
        double t = 0.6 - r2;
        if (t > 0.0)
            sum += t * t * t * t * (a[0] + a[1] + a[2] - fmin(a[0], fmin(a[1], a[2])));
    }
    return 32.0 * sum;
}

static void test_bound(void)
{
    const double L = 29.6, limit = SVO_NOISE_BOUND - 1e-3;
    typedef struct { double c[3], h; } box;
    size_t cap = 1 << 16, n = 0;
    box *stack = malloc(cap * sizeof *stack);
    if (!stack) {
        CHECK(0);
        return;
    }
    stack[n++] = (box){{0.5, 0.5, 0.5}, 0.5};
    double best = 0.0;
    long boxes = 0, violations = 0;
    while (n) {
        box b = stack[--n];
        if (b.c[1] - b.h > b.c[0] + b.h || b.c[2] - b.h > b.c[1] + b.h)
            continue; /* entirely outside u >= v >= w */
        double f = majorant(b.c[0], b.c[1], b.c[2]);
        boxes++;
        if (b.c[0] >= b.c[1] && b.c[1] >= b.c[2])
            best = fmax(best, f);
        if (f > limit)
            violations++;
        if (f + L * b.h * sqrt(3.0) <= limit || b.h < 1e-6)
            continue;
        if (n + 8 > cap) {
            cap *= 2;
            box *s = realloc(stack, cap * sizeof *s);
            if (!s) {
                CHECK(0);
                free(stack);
                return;
            }
            stack = s;
        }
        double h = b.h / 2;
        for (int i = 0; i < 8; i++)
            stack[n++] = (box){{b.c[0] + (i & 1 ? h : -h), b.c[1] + (i & 2 ? h : -h),
                                b.c[2] + (i & 4 ? h : -h)},
                               h};
    }
    free(stack);
    printf("noise bound: majorant max %.6f (sampled), proved <= %.4f with %ld boxes\n", best,
           limit, boxes);
    CHECKF(violations == 0, "majorant above %.4f at %ld box centres", limit, violations);
    CHECK(best > 0.97);

    /* And the float noise itself stays inside it, at random points and cells. */
    svo_noise nz;
    svo_noise_init(&nz, 0);
    double worst = 0.0;
    for (int i = 0; i < 300000; i++) {
        double x = (svo_test_rnd() * 2 - 1) * 300, y = (svo_test_rnd() * 2 - 1) * 300, z = (svo_test_rnd() * 2 - 1) * 300;
        worst = fmax(worst, fabs((double)svo_noise3f(&nz, x, y, z)));
    }
    printf("noise bound: max |noise3f| over 300k points %.6f\n", worst);
    CHECK(worst <= SVO_NOISE_BOUND && worst > 0.8);
}

int main(void)
{
    static const svo_noise_kernel all[] = {SVO_NOISE_KERNEL_SCALAR, SVO_NOISE_KERNEL_AVX2,
                                           SVO_NOISE_KERNEL_AVX512};
    printf("kernels:");
    for (int k = 0; k < 3; k++)
        if (svo_noise_kernel_supported(all[k])) {
            kernels[n_kernels++] = all[k];
            printf(" %s", svo_noise_kernel_name(all[k]));
        } else {
            printf(" (%s: not on this CPU, skipped)", svo_noise_kernel_name(all[k]));
        }
    printf("; auto = %s\n", svo_noise_kernel_name(svo_noise_kernel_best()));
    CHECK(kernels[0] == SVO_NOISE_KERNEL_SCALAR);
    svo_noise_kernel k;
    CHECK(svo_noise_kernel_parse("avx512", &k) && k == SVO_NOISE_KERNEL_AVX512);
    CHECK(!svo_noise_kernel_parse("sse9", &k));

    test_values();
    test_early_exit();
    test_gen_identity();
    test_bound();
    return svo_test_finish("test_noise_simd");
}
