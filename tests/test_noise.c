/* test_noise.c - svo_noise against an independent double-precision simplex noise written
 * here in textbook form (its own floor, gradient table, permutation copy and a sorted
 * ranking instead of the reference's branch tree), the octave sums, the float path's
 * bound, and the seeded permutations. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "svo_noise.h"
#include "testutil.h"

/* ---- the independent reference ------------------------------------------------------ */

/* Ken Perlin's permutation, typed again for the test. */
static const int perlin[256] = {
    151,160,137,91,90,15,131,13,201,95,96,53,194,233,7,225,140,36,103,30,69,142,8,99,37,240,
    21,10,23,190,6,148,247,120,234,75,0,26,197,62,94,252,219,203,117,35,11,32,57,177,33,88,
    237,149,56,87,174,20,125,136,171,168,68,175,74,165,71,134,139,48,27,166,77,146,158,231,
    83,111,229,122,60,211,133,230,220,105,92,41,55,46,245,40,244,102,143,54,65,25,63,161,1,
    216,80,73,209,76,132,187,208,89,18,169,200,196,135,130,116,188,159,86,164,100,109,198,
    173,186,3,64,52,217,226,250,124,123,5,202,38,147,118,126,255,82,85,212,207,206,59,227,47,
    16,58,17,182,189,28,42,223,183,170,213,119,248,152,2,44,154,163,70,221,153,101,155,167,
    43,172,9,129,22,39,253,19,98,108,110,79,113,224,232,178,185,112,104,218,246,97,228,251,
    34,242,193,238,210,144,12,191,179,162,241,81,51,145,235,249,14,239,107,49,192,214,31,181,
    199,106,157,184,84,204,176,115,121,50,45,127,4,150,254,138,236,205,93,222,114,67,29,24,
    72,243,141,128,195,78,66,215,61,156,180};

typedef struct { double x, y, z; } vec3;

/* The 12 cube-edge midpoints in the reference's order. */
static const vec3 edge_grad[12] = {
    {1, 1, 0}, {-1, 1, 0}, {1, -1, 0}, {-1, -1, 0}, {1, 0, 1}, {-1, 0, 1},
    {1, 0, -1}, {-1, 0, -1}, {0, 1, 1}, {0, -1, 1}, {0, 1, -1}, {0, -1, -1}};

static int ref_perm[512];

static void ref_set_perm(const int p[256])
{
    for (int i = 0; i < 512; i++)
        ref_perm[i] = p[i % 256];
}

static int wrap256(long v) { return (int)(((v % 256) + 256) % 256); }

/* wrong_floor != 0 uses the classic "x > 0 ? (int)x : (int)x - 1" to show the test can tell
 * the difference. margin (optional) gets how close the point is to a simplex face: the
 * smallest gap between offsets or from a skewed coordinate to an integer. */
static double ref_noise(double x, double y, double z, int wrong_floor, double *margin)
{
    const double skew = 1.0 / 3.0, unskew = 1.0 / 6.0;
    double s = (x + y + z) * skew;
    double in[3] = {x, y, z}, cell[3];
    for (int a = 0; a < 3; a++) {
        double v = in[a] + s;
        cell[a] = wrong_floor ? (v > 0 ? (double)(long)v : (double)((long)v - 1)) : floor(v);
    }
    double t = (cell[0] + cell[1] + cell[2]) * unskew;
    double d[3];
    for (int a = 0; a < 3; a++)
        d[a] = in[a] - (cell[a] - t);

    /* Axes by decreasing offset, ties to the lower axis (what the reference's branches do). */
    int order[3] = {0, 1, 2};
    for (int i = 1; i < 3; i++)
        for (int j = i; j > 0 && d[order[j]] > d[order[j - 1]]; j--) {
            int tmp = order[j];
            order[j] = order[j - 1];
            order[j - 1] = tmp;
        }
    if (margin) {
        double m = fmin(fabs(d[0] - d[1]), fmin(fabs(d[1] - d[2]), fabs(d[0] - d[2])));
        for (int a = 0; a < 3; a++) {
            double v = in[a] + s;
            m = fmin(m, fabs(v - floor(v + 0.5)));
        }
        *margin = fmin(*margin, m);
    }
    int corner[4][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {1, 1, 1}};
    corner[1][order[0]] = 1;
    corner[2][order[0]] = 1;
    corner[2][order[1]] = 1;

    double sum = 0.0;
    for (int c = 0; c < 4; c++) {
        double o[3];
        for (int a = 0; a < 3; a++)
            o[a] = d[a] - corner[c][a] + c * unskew;
        int ci = wrap256((long)cell[0] + corner[c][0]);
        int cj = wrap256((long)cell[1] + corner[c][1]);
        int ck = wrap256((long)cell[2] + corner[c][2]);
        const vec3 *g = &edge_grad[ref_perm[ci + ref_perm[cj + ref_perm[ck]]] % 12];
        double r = 0.6 - (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
        if (r > 0.0)
            sum += pow(r, 4.0) * (g->x * o[0] + g->y * o[1] + g->z * o[2]);
    }
    return 32.0 * sum;
}

static double ref_octave(int oct, double p, double s, double x, double y, double z,
                         double *margin)
{
    double num = 0.0, den = 0.0;
    for (int i = 0; i < oct; i++) {
        double w = pow(p, i), f = ldexp(s, i);
        num += w * ref_noise(f * x, f * y, f * z, 0, margin);
        den += w;
    }
    return num / den;
}

/* ---- helpers ------------------------------------------------------------------------ */

static uint64_t test_splitmix(uint64_t *s)
{
    *s += 0x9E3779B97F4A7C15ull;
    uint64_t z = *s;
    z ^= z >> 30;
    z *= 0xBF58476D1CE4E5B9ull;
    z ^= z >> 27;
    z *= 0x94D049BB133111EBull;
    z ^= z >> 31;
    return z;
}

/* The documented shuffle, written from the documentation. */
static void test_shuffle(uint64_t seed, int out[256])
{
    memcpy(out, perlin, sizeof perlin);
    uint64_t st = seed;
    for (int i = 255; i > 0; i--) {
        uint64_t n = (uint64_t)i + 1, r;
        uint64_t rem = (UINT64_MAX % n + 1) % n; /* 2^64 mod n */
        do
            r = test_splitmix(&st);
        while (r > UINT64_MAX - rem);
        int j = (int)(r % n);
        int tmp = out[i];
        out[i] = out[j];
        out[j] = tmp;
    }
}

/* ---- tests -------------------------------------------------------------------------- */

static void test_fixed_points(const svo_noise *n)
{
    ref_set_perm(perlin);
    /* Integers and negative integers (where a wrong floor goes off by one), points with a
     * skewed coordinate on an integer, ties between offsets, and ordinary points. */
    static const double pts[][3] = {
        {0, 0, 0},       {1, 2, 3},         {-1, -2, -3},       {-1, 0.5, 0.5},
        {-2, 0.25, 0.75}, {0.3, 0.3, 0.3},  {0.7, 0.7, 0.1},    {-0.4, -0.4, 0.9},
        {0.1, 0.9, 0.9}, {12.5, -7.25, 3.125}, {-100.5, 33.3, -0.001}, {255.9, 256.1, -256.5},
        {1e5 + 0.37, -2e5 + 0.11, 3e4 + 0.93}, {-3, -3, -3}, {-0.5, -1.5, 2.5},
        {0.6, -0.2, 0.2}};
    int n_pts = (int)(sizeof pts / sizeof pts[0]), differs_with_wrong_floor = 0;
    for (int i = 0; i < n_pts; i++) {
        double want = ref_noise(pts[i][0], pts[i][1], pts[i][2], 0, NULL);
        double got = svo_noise3(n, pts[i][0], pts[i][1], pts[i][2]);
        CHECKF(fabs(got - want) <= 1e-12, "noise3(%g,%g,%g) = %.17g, reference %.17g", pts[i][0],
               pts[i][1], pts[i][2], got, want);
        double wrong = ref_noise(pts[i][0], pts[i][1], pts[i][2], 1, NULL);
        differs_with_wrong_floor += fabs(wrong - want) > 1e-9;
    }
    /* The fixed points include cases the wrong floor gets wrong: the check above would
     * catch a library using it. */
    CHECKF(differs_with_wrong_floor >= 1, "no fixed point tells the floors apart");

    /* Many random points across scales. */
    double worst = 0.0;
    for (int i = 0; i < 200000; i++) {
        double sc = i % 3 == 0 ? 2.0 : i % 3 == 1 ? 300.0 : 5e4;
        double x = (svo_test_rnd() * 2 - 1) * sc, y = (svo_test_rnd() * 2 - 1) * sc, z = (svo_test_rnd() * 2 - 1) * sc;
        if (i % 7 == 0) /* snap to quarter points: faces, edges and ties */
            x = floor(x * 4) / 4, y = floor(y * 4) / 4, z = floor(z * 4) / 4;
        double e = fabs(svo_noise3(n, x, y, z) - ref_noise(x, y, z, 0, NULL));
        worst = fmax(worst, e);
    }
    CHECKF(worst <= 1e-12, "noise3 vs reference: max error %.3g", worst);
}

static void test_range(const svo_noise *n)
{
    double lo = 1e9, hi = -1e9;
    double slo = 1e9, shi = -1e9;
    for (int i = 0; i < 500000; i++) {
        double x = svo_test_rnd() * 512 - 256, y = svo_test_rnd() * 512 - 256, z = svo_test_rnd() * 512 - 256;
        double v = svo_noise3(n, x, y, z);
        float f = svo_noise3f(n, x, y, z);
        lo = fmin(lo, fmin(v, f));
        hi = fmax(hi, fmax(v, f));
        double s = svo_noise_scaled_octave(n, 8, 1.0, 0.0015, -70.0, 400.0, x * 100, y * 100,
                                           z * 100);
        slo = fmin(slo, s);
        shi = fmax(shi, s);
    }
    CHECKF(lo >= -1.0 && hi <= 1.0, "noise range %g..%g outside [-1, 1]", lo, hi);
    CHECKF(lo < -0.8 && hi > 0.8, "noise range %g..%g suspiciously narrow", lo, hi);
    CHECKF(slo >= -70.0 && shi <= 400.0, "scaled octave range %g..%g", slo, shi);
    CHECKF(slo < 100.0 && shi > 230.0, "scaled octave range %g..%g suspiciously narrow", slo,
           shi);
}

static void test_octaves(const svo_noise *n)
{
    static const struct { int oct; double p, s, lo, hi; } cases[] = {
        {8, 1.0, 0.0015, -70, 400}, {1, 0.5, 0.1, 0, 1}, {5, 0.5, 0.02, -1, 1},
        {3, 2.0, 1.0, 10, 20}, {12, 0.7, 0.001, -5, 500}};
    double worst = 0.0;
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++)
        for (int i = 0; i < 2000; i++) {
            double x = svo_test_rnd() * 2000 - 1000, y = svo_test_rnd() * 2000 - 1000, z = svo_test_rnd() * 2000 - 1000;
            double want = ref_octave(cases[c].oct, cases[c].p, cases[c].s, x, y, z, NULL);
            double got = svo_noise_octave(n, cases[c].oct, cases[c].p, cases[c].s, x, y, z);
            worst = fmax(worst, fabs(got - want));
            double ws = want * (cases[c].hi - cases[c].lo) / 2 + (cases[c].hi + cases[c].lo) / 2;
            double gs = svo_noise_scaled_octave(n, cases[c].oct, cases[c].p, cases[c].s,
                                                cases[c].lo, cases[c].hi, x, y, z);
            worst = fmax(worst, fabs(gs - ws) / (cases[c].hi - cases[c].lo));
            svo_noise_octaves o;
            svo_noise_octaves_init(&o, cases[c].oct, cases[c].p, cases[c].s, cases[c].lo,
                                   cases[c].hi);
            CHECK(svo_noise_octaves_eval(n, &o, x, y, z) == gs);
            CHECK(svo_noise_octaves_evalf(n, &o, x, y, z) ==
                  svo_noise_scaled_octavef(n, cases[c].oct, cases[c].p, cases[c].s, cases[c].lo,
                                           cases[c].hi, x, y, z));
        }
    CHECKF(worst <= 1e-12, "octave vs reference: max error %.3g", worst);
}

/* The float path within 1e-5 of the range, except at points whose float rounding picks the
 * neighbouring simplex: those must be near a face (in the reference), few, and small. */
static void test_float_bound(const svo_noise *n)
{
    const int oct = 8;
    const double p = 1.0, s = 0.0015, lo = -70.0, hi = 400.0, range = hi - lo;
    long samples = 0, jumps = 0, unexplained = 0;
    double worst = 0.0, worst_regular = 0.0;
    svo_noise_octaves o;
    svo_noise_octaves_init(&o, oct, p, s, lo, hi);
    ref_set_perm(perlin);
    for (int pass = 0; pass < 2; pass++) {
        long count = pass == 0 ? 64L * 64 * 64 : 300000;
        for (long i = 0; i < count; i++) {
            double x, y, z;
            if (pass == 0) {
                x = (double)(i % 64);
                y = (double)(i / 64 % 64);
                z = (double)(i / 4096);
            } else {
                x = svo_test_rnd() * 65536, y = svo_test_rnd() * 65536, z = svo_test_rnd() * 65536;
                if (i % 2)
                    x = floor(x), y = floor(y), z = floor(z);
            }
            double d = svo_noise_octaves_eval(n, &o, x, y, z);
            float f = svo_noise_octaves_evalf(n, &o, x, y, z);
            double e = fabs((double)f - d) / range;
            samples++;
            worst = fmax(worst, e);
            if (e > 1e-5) {
                jumps++;
                double margin = 1e9;
                ref_octave(oct, p, s, x, y, z, &margin);
                unexplained += margin > 1e-5;
            } else {
                worst_regular = fmax(worst_regular, e);
            }
        }
    }
    printf("float vs double: %ld samples, max error %.3g of range (%.3g away from faces), "
           "%ld beyond 1e-5 (all near a simplex face: %s)\n",
           samples, worst, worst_regular, jumps, unexplained ? "no" : "yes");
    CHECKF(unexplained == 0, "%ld points off by > 1e-5 of the range away from simplex faces",
           unexplained);
    CHECKF(jumps * 200 < samples, "%ld of %ld points beyond 1e-5 of the range", jumps,
           samples);
    CHECKF(worst <= 1e-3, "float path max error %.3g of the range", worst);
}

static void test_seeds(void)
{
    svo_noise a, b;
    svo_noise_init(&a, 0);
    int same = 1;
    for (int i = 0; i < 512; i++) {
        same &= a.perm[i] == perlin[i & 255];
        same &= a.perm_mod12[i] == perlin[i & 255] % 12;
    }
    CHECKF(same, "seed 0 is not Perlin's table");
    for (int i = 0; i < 256; i++)
        CHECK(svo_noise_perlin_table[i] == perlin[i]);

    /* splitmix64's published first output for state 0. */
    uint64_t st = 0;
    CHECK(svo_noise_splitmix64(&st) == 0xE220A8397B1DCDAFull);
    st = 0;
    CHECK(test_splitmix(&st) == 0xE220A8397B1DCDAFull);

    static const uint64_t seeds[] = {1, 2, 3, 42, 0xdeadbeefull, UINT64_MAX};
    int prev[256] = {0};
    for (size_t s = 0; s < sizeof seeds / sizeof seeds[0]; s++) {
        int want[256], seen[256] = {0}, match = 1, ok = 1;
        test_shuffle(seeds[s], want);
        svo_noise_init(&a, seeds[s]);
        svo_noise_init(&b, seeds[s]);
        CHECK(memcmp(&a, &b, sizeof a) == 0);
        for (int i = 0; i < 512; i++)
            match &= a.perm[i] == want[i & 255] && a.perm_mod12[i] == want[i & 255] % 12;
        for (int i = 0; i < 256; i++)
            seen[a.perm[i]]++;
        for (int i = 0; i < 256; i++)
            ok &= seen[i] == 1;
        CHECKF(match, "seed %llu: not the documented shuffle", (unsigned long long)seeds[s]);
        CHECKF(ok, "seed %llu: not a permutation", (unsigned long long)seeds[s]);
        CHECKF(memcmp(want, perlin, sizeof want) != 0, "seed %llu kept Perlin's table",
               (unsigned long long)seeds[s]);
        if (s > 0)
            CHECK(memcmp(want, prev, sizeof want) != 0);
        memcpy(prev, want, sizeof want);

        /* The noise follows the seeded table: compare with the reference on it. */
        ref_set_perm(want);
        double worst = 0.0;
        for (int i = 0; i < 2000; i++) {
            double x = svo_test_rnd() * 600 - 300, y = svo_test_rnd() * 600 - 300, z = svo_test_rnd() * 600 - 300;
            worst = fmax(worst, fabs(svo_noise3(&a, x, y, z) - ref_noise(x, y, z, 0, NULL)));
        }
        CHECKF(worst <= 1e-12, "seed %llu: noise vs reference %.3g",
               (unsigned long long)seeds[s], worst);
    }
    ref_set_perm(perlin);
}

static void test_limits(const svo_noise *n)
{
    /* Beyond the lattice and NaN: unspecified values (the float path may give NaN), but no
     * crash and no UB (the sanitizer build checks the int conversions). */
    volatile double big = 1e300;
    double v = svo_noise3(n, big, -big, NAN);
    float f = svo_noise3f(n, NAN, big, 3.0);
    f += svo_noise3f(n, -big, 1e12, -1e15);
    CHECK(isfinite(v));
    (void)f;
    /* Near the documented limit the paths still agree with the reference. */
    double x = SVO_NOISE_MAX_COORD * 0.999 + 0.123, y = -x + 0.5, z = 1234.75;
    ref_set_perm(perlin);
    CHECK(fabs(svo_noise3(n, x, y, z) - ref_noise(x, y, z, 0, NULL)) <= 1e-9);
}

int main(void)
{
    svo_noise n;
    svo_noise_init(&n, 0);
    test_fixed_points(&n);
    test_range(&n);
    test_octaves(&n);
    test_float_bound(&n);
    test_seeds();
    test_limits(&n);
    return svo_test_finish("test_noise");
}
