#include "svo_noise.h"

#include <math.h>
#include <string.h>

const uint8_t svo_noise_perlin_table[256] = {
    151, 160, 137, 91,  90,  15,  131, 13,  201, 95,  96,  53,  194, 233, 7,   225, 140, 36,
    103, 30,  69,  142, 8,   99,  37,  240, 21,  10,  23,  190, 6,   148, 247, 120, 234, 75,
    0,   26,  197, 62,  94,  252, 219, 203, 117, 35,  11,  32,  57,  177, 33,  88,  237, 149,
    56,  87,  174, 20,  125, 136, 171, 168, 68,  175, 74,  165, 71,  134, 139, 48,  27,  166,
    77,  146, 158, 231, 83,  111, 229, 122, 60,  211, 133, 230, 220, 105, 92,  41,  55,  46,
    245, 40,  244, 102, 143, 54,  65,  25,  63,  161, 1,   216, 80,  73,  209, 76,  132, 187,
    208, 89,  18,  169, 200, 196, 135, 130, 116, 188, 159, 86,  164, 100, 109, 198, 173, 186,
    3,   64,  52,  217, 226, 250, 124, 123, 5,   202, 38,  147, 118, 126, 255, 82,  85,  212,
    207, 206, 59,  227, 47,  16,  58,  17,  182, 189, 28,  42,  223, 183, 170, 213, 119, 248,
    152, 2,   44,  154, 163, 70,  221, 153, 101, 155, 167, 43,  172, 9,   129, 22,  39,  253,
    19,  98,  108, 110, 79,  113, 224, 232, 178, 185, 112, 104, 218, 246, 97,  228, 251, 34,
    242, 193, 238, 210, 144, 12,  191, 179, 162, 241, 81,  51,  145, 235, 249, 14,  239, 107,
    49,  192, 214, 31,  181, 199, 106, 157, 184, 84,  204, 176, 115, 121, 50,  45,  127, 4,
    150, 254, 138, 236, 205, 93,  222, 114, 67,  29,  24,  72,  243, 141, 128, 195, 78,  66,
    215, 61,  156, 180};

/* The midpoints of the 12 edges of a cube, as in the reference. */
static const int grad3[12][3] = {{1, 1, 0},  {-1, 1, 0},  {1, -1, 0}, {-1, -1, 0},
                                 {1, 0, 1},  {-1, 0, 1},  {1, 0, -1}, {-1, 0, -1},
                                 {0, 1, 1},  {0, -1, 1},  {0, 1, -1}, {0, -1, -1}};
/* Padded to 4 so a row is 16 bytes: the index becomes a shift. */
static const float grad3f[12][4] = {{1, 1, 0, 0},  {-1, 1, 0, 0},  {1, -1, 0, 0}, {-1, -1, 0, 0},
                                    {1, 0, 1, 0},  {-1, 0, 1, 0},  {1, 0, -1, 0}, {-1, 0, -1, 0},
                                    {0, 1, 1, 0},  {0, -1, 1, 0},  {0, 1, -1, 0}, {0, -1, -1, 0}};

static const double F3 = 1.0 / 3.0;
static const double G3 = 1.0 / 6.0;

uint64_t svo_noise_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Uniform in 0..n-1 (n >= 1): reject the top 2^64 mod n outputs so every residue is
 * equally likely. */
static uint32_t bounded_draw(uint64_t *state, uint32_t n)
{
    uint64_t limit = UINT64_MAX - ((UINT64_MAX % n) + 1) % n; /* count limit+1 = k*n */
    for (;;) {
        uint64_t r = svo_noise_splitmix64(state);
        if (r <= limit)
            return (uint32_t)(r % n);
    }
}

void svo_noise_init(svo_noise *n, uint64_t seed)
{
    uint8_t p[256];
    memcpy(p, svo_noise_perlin_table, sizeof p);
    if (seed != 0) {
        uint64_t state = seed;
        for (int i = 255; i >= 1; i--) {
            uint32_t j = bounded_draw(&state, (uint32_t)i + 1);
            uint8_t t = p[i];
            p[i] = p[j];
            p[j] = t;
        }
    }
    for (int i = 0; i < 512; i++) {
        n->perm[i] = p[i & 255];
        n->perm_mod12[i] = (uint8_t)(p[i & 255] % 12);
    }
}

/* floor() for the lattice: exact for |x| < 2^30 (also at integers and negative integers,
 * where the "x > 0 ? (int)x : (int)x - 1" shortcut is off by one). The input is clamped
 * first (NaN goes to the lower bound) so the int conversion is never undefined; the two
 * selects compile to maxsd/minsd, no branch. */
static inline int lattice_floor(double x)
{
    x = x > -1073741824.0 ? x : -1073741824.0;
    x = x < 1073741824.0 ? x : 1073741824.0;
    int i = (int)x;
    return i - (x < (double)i);
}

/* The kernels are forced inline into the octave loops (GCC otherwise keeps them out of
 * line: about 4% on the thesis octaves); the public functions are thin wrappers. */
#if defined(__GNUC__)
#define NOISE_INLINE __attribute__((always_inline)) static inline
#else
#define NOISE_INLINE static inline
#endif

NOISE_INLINE double noise3_ref(const svo_noise *n, double xin, double yin, double zin)
{
    /* Skew the input space to find the simplex cell. */
    double s = (xin + yin + zin) * F3;
    int i = lattice_floor(xin + s);
    int j = lattice_floor(yin + s);
    int k = lattice_floor(zin + s);
    double t = ((double)i + (double)j + (double)k) * G3;
    double x0 = xin - ((double)i - t);
    double y0 = yin - ((double)j - t);
    double z0 = zin - ((double)k - t);

    /* Which of the six tetrahedra: rank the offsets (ties as in the reference). */
    int i1, j1, k1, i2, j2, k2;
    if (x0 >= y0) {
        if (y0 >= z0) {
            i1 = 1; j1 = 0; k1 = 0; i2 = 1; j2 = 1; k2 = 0;
        } else if (x0 >= z0) {
            i1 = 1; j1 = 0; k1 = 0; i2 = 1; j2 = 0; k2 = 1;
        } else {
            i1 = 0; j1 = 0; k1 = 1; i2 = 1; j2 = 0; k2 = 1;
        }
    } else {
        if (y0 < z0) {
            i1 = 0; j1 = 0; k1 = 1; i2 = 0; j2 = 1; k2 = 1;
        } else if (x0 < z0) {
            i1 = 0; j1 = 1; k1 = 0; i2 = 0; j2 = 1; k2 = 1;
        } else {
            i1 = 0; j1 = 1; k1 = 0; i2 = 1; j2 = 1; k2 = 0;
        }
    }

    double x1 = x0 - i1 + G3, y1 = y0 - j1 + G3, z1 = z0 - k1 + G3;
    double x2 = x0 - i2 + 2.0 * G3, y2 = y0 - j2 + 2.0 * G3, z2 = z0 - k2 + 2.0 * G3;
    double x3 = x0 - 1.0 + 3.0 * G3, y3 = y0 - 1.0 + 3.0 * G3, z3 = z0 - 1.0 + 3.0 * G3;

    /* Conversion to unsigned is defined modulo 2^32, so & 255 is the residue mod 256 also
     * for negative cells. */
    unsigned ii = (unsigned)i & 255u, jj = (unsigned)j & 255u, kk = (unsigned)k & 255u;
    const uint8_t *p = n->perm, *pm = n->perm_mod12;
    int gi0 = pm[ii + p[jj + p[kk]]];
    int gi1 = pm[ii + i1 + p[jj + j1 + p[kk + k1]]];
    int gi2 = pm[ii + i2 + p[jj + j2 + p[kk + k2]]];
    int gi3 = pm[ii + 1 + p[jj + 1 + p[kk + 1]]];

    double n0 = 0.0, n1 = 0.0, n2 = 0.0, n3 = 0.0;
    double t0 = 0.6 - x0 * x0 - y0 * y0 - z0 * z0;
    if (t0 >= 0.0) {
        t0 *= t0;
        n0 = t0 * t0 * (grad3[gi0][0] * x0 + grad3[gi0][1] * y0 + grad3[gi0][2] * z0);
    }
    double t1 = 0.6 - x1 * x1 - y1 * y1 - z1 * z1;
    if (t1 >= 0.0) {
        t1 *= t1;
        n1 = t1 * t1 * (grad3[gi1][0] * x1 + grad3[gi1][1] * y1 + grad3[gi1][2] * z1);
    }
    double t2 = 0.6 - x2 * x2 - y2 * y2 - z2 * z2;
    if (t2 >= 0.0) {
        t2 *= t2;
        n2 = t2 * t2 * (grad3[gi2][0] * x2 + grad3[gi2][1] * y2 + grad3[gi2][2] * z2);
    }
    double t3 = 0.6 - x3 * x3 - y3 * y3 - z3 * z3;
    if (t3 >= 0.0) {
        t3 *= t3;
        n3 = t3 * t3 * (grad3[gi3][0] * x3 + grad3[gi3][1] * y3 + grad3[gi3][2] * z3);
    }
    return 32.0 * (n0 + n1 + n2 + n3);
}

/* One corner's contribution without a branch. 0.5 (t + |t|) is exactly max(t, 0) (doubling
 * and halving are exact), so this equals the reference's "t < 0 ? 0 : t^4 dot" up to the
 * sign of a zero; written as a select, GCC emits a branch that mispredicts about as often
 * as a corner leaves the kernel, which cost a third of the time. */
static inline float corner_f(const float g[3], float x, float y, float z)
{
    float t = 0.6f - x * x - y * y - z * z;
    t = 0.5f * (t + fabsf(t));
    t *= t;
    return t * t * (g[0] * x + g[1] * y + g[2] * z);
}

/* 0 or 1 as float by a load: nine int-to-float conversions were a visible cost. */
static const float bit_f[2] = {0.0f, 1.0f};

NOISE_INLINE float noise3_fast(const svo_noise *n, double xin, double yin, double zin)
{
    /* The cell and the simplex in double, exactly as the reference picks them: float would
     * lose the fraction at large offsets, and a ranking from float offsets flips near-ties
     * (frequent on integer grids, where (X - Y) * 2^i * scale is often an integer), and
     * with the 0.6 kernel radius the noise jumps across those faces by up to ~4e-4 of the
     * octave range. Only the kernels run in float. */
    double s = (xin + yin + zin) * F3;
    int i = lattice_floor(xin + s);
    int j = lattice_floor(yin + s);
    int k = lattice_floor(zin + s);
    double t = ((double)i + (double)j + (double)k) * G3;
    double dx = xin - ((double)i - t);
    double dy = yin - ((double)j - t);
    double dz = zin - ((double)k - t);

    /* The reference's six-way ranking as comparisons; equal to it for every input,
     * ties included (checked case by case against its branches). */
    int xy = dx >= dy, yz = dy >= dz, xz = dx >= dz;
    int yx = xy ^ 1, zx = xz ^ 1, zy = yz ^ 1;
    int i1 = xy & xz, j1 = yx & yz, k1 = zx & zy;
    int i2 = xy | xz, j2 = yx | yz, k2 = zx | zy;

    float x0 = (float)dx, y0 = (float)dy, z0 = (float)dz;
    const float g3 = (float)G3;
    float x1 = x0 - bit_f[i1] + g3, y1 = y0 - bit_f[j1] + g3, z1 = z0 - bit_f[k1] + g3;
    float x2 = x0 - bit_f[i2] + 2.0f * g3, y2 = y0 - bit_f[j2] + 2.0f * g3,
          z2 = z0 - bit_f[k2] + 2.0f * g3;
    float x3 = x0 - 1.0f + 3.0f * g3, y3 = y0 - 1.0f + 3.0f * g3, z3 = z0 - 1.0f + 3.0f * g3;

    unsigned ii = (unsigned)i & 255u, jj = (unsigned)j & 255u, kk = (unsigned)k & 255u;
    const uint8_t *p = n->perm, *pm = n->perm_mod12;
    int gi0 = pm[ii + p[jj + p[kk]]];
    int gi1 = pm[ii + (unsigned)i1 + p[jj + (unsigned)j1 + p[kk + (unsigned)k1]]];
    int gi2 = pm[ii + (unsigned)i2 + p[jj + (unsigned)j2 + p[kk + (unsigned)k2]]];
    int gi3 = pm[ii + 1 + p[jj + 1 + p[kk + 1]]];

    float sum = corner_f(grad3f[gi0], x0, y0, z0) + corner_f(grad3f[gi1], x1, y1, z1) +
                corner_f(grad3f[gi2], x2, y2, z2) + corner_f(grad3f[gi3], x3, y3, z3);
    return 32.0f * sum;
}

double svo_noise3(const svo_noise *n, double x, double y, double z)
{
    return noise3_ref(n, x, y, z);
}

float svo_noise3f(const svo_noise *n, double x, double y, double z)
{
    return noise3_fast(n, x, y, z);
}

void svo_noise_octaves_init(svo_noise_octaves *o, int octaves, double persistence, double scale,
                            double low, double high)
{
    if (octaves < 1)
        octaves = 1;
    if (octaves > SVO_NOISE_MAX_OCTAVES)
        octaves = SVO_NOISE_MAX_OCTAVES;
    memset(o, 0, sizeof *o);
    o->count = octaves;
    /* The same running products as Eshelman's loop, so the reference matches it. */
    double frequency = scale, amplitude = 1.0, max_amplitude = 0.0;
    for (int i = 0; i < octaves; i++) {
        o->frequency[i] = frequency;
        o->amplitude[i] = amplitude;
        frequency *= 2.0;
        max_amplitude += amplitude;
        amplitude *= persistence;
    }
    o->max_amplitude = max_amplitude;
    for (int i = 0; i < octaves; i++)
        o->amplitude_f[i] = (float)(o->amplitude[i] / max_amplitude);
    o->half_range = (high - low) / 2.0;
    o->mid = (high + low) / 2.0;
    o->half_range_f = (float)o->half_range;
    o->mid_f = (float)o->mid;
}

static double octave_sum(const svo_noise *n, const svo_noise_octaves *o, double x, double y,
                         double z)
{
    double total = 0.0;
    for (int i = 0; i < o->count; i++) {
        double f = o->frequency[i];
        total += noise3_ref(n, x * f, y * f, z * f) * o->amplitude[i];
    }
    return total / o->max_amplitude;
}

static float octave_sumf(const svo_noise *n, const svo_noise_octaves *o, double x, double y,
                         double z)
{
    float total = 0.0f;
    for (int i = 0; i < o->count; i++) {
        double f = o->frequency[i];
        total += noise3_fast(n, x * f, y * f, z * f) * o->amplitude_f[i];
    }
    return total;
}

double svo_noise_octaves_eval(const svo_noise *n, const svo_noise_octaves *o, double x, double y,
                              double z)
{
    return octave_sum(n, o, x, y, z) * o->half_range + o->mid;
}

float svo_noise_octaves_evalf(const svo_noise *n, const svo_noise_octaves *o, double x, double y,
                              double z)
{
    return octave_sumf(n, o, x, y, z) * o->half_range_f + o->mid_f;
}

double svo_noise_octave(const svo_noise *n, int octaves, double persistence, double scale,
                        double x, double y, double z)
{
    svo_noise_octaves o;
    svo_noise_octaves_init(&o, octaves, persistence, scale, -1.0, 1.0);
    return octave_sum(n, &o, x, y, z);
}

float svo_noise_octavef(const svo_noise *n, int octaves, double persistence, double scale,
                        double x, double y, double z)
{
    svo_noise_octaves o;
    svo_noise_octaves_init(&o, octaves, persistence, scale, -1.0, 1.0);
    return octave_sumf(n, &o, x, y, z);
}

double svo_noise_scaled_octave(const svo_noise *n, int octaves, double persistence, double scale,
                               double low, double high, double x, double y, double z)
{
    svo_noise_octaves o;
    svo_noise_octaves_init(&o, octaves, persistence, scale, low, high);
    return svo_noise_octaves_eval(n, &o, x, y, z);
}

float svo_noise_scaled_octavef(const svo_noise *n, int octaves, double persistence, double scale,
                               double low, double high, double x, double y, double z)
{
    svo_noise_octaves o;
    svo_noise_octaves_init(&o, octaves, persistence, scale, low, high);
    return svo_noise_octaves_evalf(n, &o, x, y, z);
}
