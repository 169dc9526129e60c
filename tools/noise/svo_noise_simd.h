/* svo_noise_simd.h - the generator's row kernels: the float octave noise (svo_noise.h) of a
 * run of voxels along x, vectorised, with run-time dispatch and a proven early exit.
 *
 *   svo_noise_rows r;
 *   if (svo_noise_rows_init(&r, &noise, &oct, SVO_NOISE_KERNEL_AUTO, 230.0, 1, &err) != SVO_OK)
 *       ...
 *   // out[i] = value at (x_begin + i + offset_x, y, z) if it is > 230, else 0
 *   svo_noise_rows_eval(&r, x_begin, count, offset_x, y, z, out);
 *
 * Kernels: avx512 (AVX-512 F/BW/VL/VBMI + FMA: 16 voxels per register, the 256-entry
 * permutation held in four registers and read with vpermi2b), avx2 (AVX2 + FMA: 8 voxels,
 * the tables read with gathers) and scalar (portable C). AUTO takes the best one the CPU
 * supports (__builtin_cpu_supports), so one binary runs everywhere.
 *
 * Exactness: every kernel computes exactly svo_noise_octaves_evalf's operations in the
 * same order (cell, simplex ranking and corner offsets in double as the reference does, the
 * kernels in float; a fused multiply-add appears only where the unfused form rounds the same:
 * products by the 0/+-1 gradient components are exact; avx512 computes the cell from
 * octave 0's values scaled by 2^k, which gives the same doubles: see svo_noise_avx512.c).
 * So all kernels give the same bits as svo_noise_octaves_evalf, and as each other: a
 * volume's bytes depend neither on the thread count nor on the machine
 * (tests/test_noise_simd.c checks every kernel the CPU has).
 * Precondition as in svo_noise.h: |coordinate| <= SVO_NOISE_MAX_COORD; outside it (or NaN)
 * the values are unspecified and may differ between kernels.
 *
 * Early exit: with early_exit set, the kernel stops a group of voxels (16 for avx512, 8 for
 * avx2, 1 for scalar) after octave k when every voxel's partial sum plus the largest
 * contribution the remaining octaves could make is still below the threshold. It rests on
 * |noise3| <= SVO_NOISE_BOUND for every point and permutation (see below); such voxels would
 * have been empty anyway, so the output is the same bits with or without it. A voxel that
 * can still cross the threshold gets every octave.
 */
#ifndef SVO_NOISE_SIMD_H
#define SVO_NOISE_SIMD_H

#include "svo_common.h"
#include "svo_noise.h"

#ifdef __cplusplus
extern "C" {
#endif

/* An upper bound on |noise3| (scaled by 32) for every point and every permutation table.
 * With d_k the offsets to the four corners of the point's simplex and t_k = 0.6 - |d_k|^2,
 * |noise3| <= 32 sum_k max(t_k, 0)^4 max_g |g . d_k| and, for the 12 edge gradients,
 * max_g |g . d| is the sum of the two largest |d| components. That gradient-free function
 * of the point has maximum 0.97872 over the simplex (the same on all six, by symmetry);
 * a Lipschitz branch and bound (constant 29.6) proves it <= 0.98872, re-run by
 * tests/test_noise_simd.c against this constant. The float kernels' own rounding adds well
 * under 1e-5. */
#define SVO_NOISE_BOUND 0.99

typedef enum svo_noise_kernel {
    SVO_NOISE_KERNEL_AUTO = 0, /* the best one the CPU supports */
    SVO_NOISE_KERNEL_SCALAR,
    SVO_NOISE_KERNEL_AVX2,
    SVO_NOISE_KERNEL_AVX512
} svo_noise_kernel;

/* "auto", "scalar", "avx2", "avx512". */
const char *svo_noise_kernel_name(svo_noise_kernel k);
/* Parses a name above; returns 0 if unknown. */
int svo_noise_kernel_parse(const char *name, svo_noise_kernel *k);
/* Whether this build and this CPU can run k (AUTO and SCALAR always). */
int svo_noise_kernel_supported(svo_noise_kernel k);
/* The kernel AUTO resolves to on this CPU. */
svo_noise_kernel svo_noise_kernel_best(void);

typedef struct svo_noise_rows svo_noise_rows;
typedef void (*svo_noise_row_fn)(const svo_noise_rows *r, int32_t x_begin, int count,
                                 double offset_x, double y, double z, float *out);

/* Everything a kernel reads, copied in by svo_noise_rows_init (no pointers into the
 * caller's data). Read-only afterwards: one can serve any number of threads. */
struct svo_noise_rows {
    svo_noise_kernel kernel;    /* resolved, never AUTO */
    svo_noise_row_fn fn;
    svo_noise noise;
    svo_noise_octaves oct;
    double threshold;
    float threshold_f;          /* largest float <= threshold: v > it iff (double)v > threshold */
    int early_exit;
    int octaves_scaled;         /* frequency[k] is frequency[0] * 2^k, exactly (avx512) */
    double cell_bias[SVO_NOISE_MAX_OCTAVES]; /* 1.5 * 2^(52-k) */
    float octave_unit[SVO_NOISE_MAX_OCTAVES]; /* 2^k */
    /* Partial sum (normalised, octaves 0..k) at or below cut[k]: the voxel ends <= threshold. */
    float cut[SVO_NOISE_MAX_OCTAVES];
    float amp32[SVO_NOISE_MAX_OCTAVES]; /* 32 * amplitude_f: the scale folded in (exact) */
    uint8_t perm[256];          /* the permutation */
    uint8_t grad[256];          /* perm[i] % 12 */
    int32_t perm512[512], grad512[512]; /* the same as int32, doubled (gathers) */
    float gx[16], gy[16], gz[16]; /* the 12 gradients, padded with zeros */
};

/* Fills *r. threshold: values <= it come out as 0 (-INFINITY: keep every value). early_exit
 * needs a finite threshold. Fails (SVO_ERR_ARG) if the kernel is not supported here. */
svo_status svo_noise_rows_init(svo_noise_rows *r, const svo_noise *n, const svo_noise_octaves *o,
                               svo_noise_kernel kernel, double threshold, int early_exit,
                               svo_error *err);

/* out[i] for i < count: v = svo_noise_octaves_evalf(n, o, (double)(x_begin + i) + offset_x,
 * y, z), written as v if v > threshold, else 0 (bit for bit; see the header comment).
 * x_begin + count must not overflow int32. */
static inline void svo_noise_rows_eval(const svo_noise_rows *r, int32_t x_begin, int count,
                                       double offset_x, double y, double z, float *out)
{
    r->fn(r, x_begin, count, offset_x, y, z, out);
}

/* The kernels (internal; called through svo_noise_rows_eval). */
void svo_noise_rows_scalar(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                           double y, double z, float *out);
void svo_noise_rows_avx2(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                         double y, double z, float *out);
void svo_noise_rows_avx512(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                           double y, double z, float *out);

#ifdef __cplusplus
}
#endif

#endif
