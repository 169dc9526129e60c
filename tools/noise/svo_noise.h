/* svo_noise.h - 3D simplex noise (Gustavson's reference) and Eshelman's octave sums.
 *
 *   svo_noise n;
 *   svo_noise_init(&n, 0);                                   // seed 0: Ken Perlin's table
 *   double d = svo_noise_scaled_octave(&n, 8, 1.0, 0.0015, -70.0, 400.0, x, y, z);
 *   float  f = svo_noise_scaled_octavef(&n, 8, 1.0, 0.0015, -70.0, 400.0, x, y, z);
 *
 * The noise follows "Simplex noise demystified" exactly: skew F3 = 1/3, unskew G3 = 1/6,
 * the 12 cube-edge gradients, Perlin's 256-entry permutation doubled to 512, kernel
 * (0.6 - r^2)^4 and the sum scaled by 32. Values lie in about [-1, 1].
 *
 * Two paths. The double functions (svo_noise3, svo_noise_octave, svo_noise_scaled_octave) are
 * the double-precision reference. The *f functions are the fast path: the lattice cell and
 * the simplex are chosen in double with the reference's own arithmetic (so large offsets
 * stay exact, and the path never picks a neighbouring simplex: with the 0.6 kernel radius
 * the noise jumps across simplex faces, by up to ~4e-4 of the range on integer grids where
 * near-ties are common), then the corner offsets, kernels, gradient dots and the octave sum
 * run in float without branches. Measured difference from the reference: at most 1.9e-7 of
 * (high - low) over 562k points (tests/test_noise.c). Scalar, the two run at about the same
 * speed (30-37 M noise evaluations/s per core on the 2.1 GHz EPYC dev box); the float
 * layout is for the SIMD path to come.
 *
 * Coordinates must satisfy |x|, |y|, |z| <= SVO_NOISE_MAX_COORD (integer lattice limits);
 * beyond it the result is unspecified (the float path may give NaN), never undefined
 * behaviour.
 *
 * Seeds: 0 keeps Perlin's table. Any other seed shuffles that table with Fisher-Yates
 * (i = 255 down to 1, swap p[i] with p[j], j drawn uniformly from 0..i) driven by
 * splitmix64 with its state starting at the seed. The draw for 0..n-1 takes the next 64-bit
 * output r, rejects r > 2^64 - 1 - (2^64 mod n) and returns r mod n, so it is unbiased and
 * the same on every machine.
 */
#ifndef SVO_NOISE_H
#define SVO_NOISE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Lattice coordinates are held in int32 with room for the skew (which adds up to the sum
 * of the three coordinates / 3): 2^29 keeps every intermediate below 2^31. */
#define SVO_NOISE_MAX_COORD 536870912.0

typedef struct svo_noise {
    uint8_t perm[512];       /* the 256-entry permutation, twice */
    uint8_t perm_mod12[512]; /* perm[i] % 12: the gradient index */
} svo_noise;

/* Fills *n from a seed (see the header comment). */
void svo_noise_init(svo_noise *n, uint64_t seed);

/* Ken Perlin's permutation table (256 entries). */
extern const uint8_t svo_noise_perlin_table[256];

/* splitmix64 step used for seeding: advances *state and returns the next output. */
uint64_t svo_noise_splitmix64(uint64_t *state);

/* Double-precision reference. */
double svo_noise3(const svo_noise *n, double x, double y, double z);
/* sum_{i<octaves} p^i noise(2^i s x, ...) / sum_{i<octaves} p^i  (octaves >= 1). */
double svo_noise_octave(const svo_noise *n, int octaves, double persistence, double scale,
                        double x, double y, double z);
/* octave(...) * (high - low) / 2 + (high + low) / 2 */
double svo_noise_scaled_octave(const svo_noise *n, int octaves, double persistence, double scale,
                               double low, double high, double x, double y, double z);

/* Fast path: double coordinates in, float arithmetic inside, float out. */
float svo_noise3f(const svo_noise *n, double x, double y, double z);
float svo_noise_octavef(const svo_noise *n, int octaves, double persistence, double scale,
                        double x, double y, double z);
float svo_noise_scaled_octavef(const svo_noise *n, int octaves, double persistence, double scale,
                               double low, double high, double x, double y, double z);

/* Precomputed octave weights and frequencies for evaluating many points with the same
 * parameters (the generator's inner loop). Filled by svo_noise_octaves_init. */
#define SVO_NOISE_MAX_OCTAVES 32
typedef struct svo_noise_octaves {
    int count;
    double frequency[SVO_NOISE_MAX_OCTAVES];  /* scale * 2^i */
    double amplitude[SVO_NOISE_MAX_OCTAVES];  /* persistence^i */
    double max_amplitude;                     /* sum of amplitude[] */
    float amplitude_f[SVO_NOISE_MAX_OCTAVES]; /* persistence^i / max_amplitude */
    double half_range, mid;                   /* (high - low) / 2, (high + low) / 2 */
    float half_range_f, mid_f;
} svo_noise_octaves;

/* octaves is clamped to 1..SVO_NOISE_MAX_OCTAVES. */
void svo_noise_octaves_init(svo_noise_octaves *o, int octaves, double persistence, double scale,
                            double low, double high);
/* The same values as svo_noise_scaled_octave / svo_noise_scaled_octavef. */
double svo_noise_octaves_eval(const svo_noise *n, const svo_noise_octaves *o, double x, double y,
                              double z);
float svo_noise_octaves_evalf(const svo_noise *n, const svo_noise_octaves *o, double x, double y,
                              double z);

#ifdef __cplusplus
}
#endif

#endif
