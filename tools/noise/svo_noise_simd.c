/* svo_noise_simd.c - kernel dispatch, the shared tables and cut-offs, the portable kernel. */
#include "svo_noise_simd.h"

#include <math.h>
#include <string.h>

static const char *const kernel_names[] = {"auto", "scalar", "avx2", "avx512"};

const char *svo_noise_kernel_name(svo_noise_kernel k)
{
    return (unsigned)k < 4 ? kernel_names[k] : "unknown";
}

int svo_noise_kernel_parse(const char *name, svo_noise_kernel *k)
{
    for (int i = 0; i < 4; i++)
        if (strcmp(name, kernel_names[i]) == 0) {
            *k = (svo_noise_kernel)i;
            return 1;
        }
    return 0;
}

int svo_noise_kernel_supported(svo_noise_kernel k)
{
    switch (k) {
    case SVO_NOISE_KERNEL_AUTO:
    case SVO_NOISE_KERNEL_SCALAR:
        return 1;
#if defined(SVO_HAVE_AVX2) && (defined(__GNUC__) || defined(__clang__))
    case SVO_NOISE_KERNEL_AVX2:
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#endif
#if defined(SVO_HAVE_AVX512) && (defined(__GNUC__) || defined(__clang__))
    case SVO_NOISE_KERNEL_AVX512:
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
               __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vbmi") &&
               __builtin_cpu_supports("fma");
#endif
    default:
        return 0;
    }
}

svo_noise_kernel svo_noise_kernel_best(void)
{
    if (svo_noise_kernel_supported(SVO_NOISE_KERNEL_AVX512))
        return SVO_NOISE_KERNEL_AVX512;
    if (svo_noise_kernel_supported(SVO_NOISE_KERNEL_AVX2))
        return SVO_NOISE_KERNEL_AVX2;
    return SVO_NOISE_KERNEL_SCALAR;
}

/* The largest float <= v (v finite or -inf). */
static float float_at_or_below(double v)
{
    float f = (float)v;
    if ((double)f > v)
        f = nextafterf(f, -INFINITY);
    return f;
}

/* Same table as svo_noise.c's grad3. */
static const float grad3[12][3] = {{1, 1, 0},  {-1, 1, 0},  {1, -1, 0}, {-1, -1, 0},
                                   {1, 0, 1},  {-1, 0, 1},  {1, 0, -1}, {-1, 0, -1},
                                   {0, 1, 1},  {0, -1, 1},  {0, 1, -1}, {0, -1, -1}};

svo_status svo_noise_rows_init(svo_noise_rows *r, const svo_noise *n, const svo_noise_octaves *o,
                               svo_noise_kernel kernel, double threshold, int early_exit,
                               svo_error *err)
{
    if (!r || !n || !o)
        return svo_error_set(err, SVO_ERR_ARG, "svo_noise_rows_init: NULL argument");
    if (kernel == SVO_NOISE_KERNEL_AUTO)
        kernel = svo_noise_kernel_best();
    if (!svo_noise_kernel_supported(kernel))
        return svo_error_set(err, SVO_ERR_ARG,
                             "kernel: %s is not supported by this build or CPU (best: %s)",
                             svo_noise_kernel_name(kernel),
                             svo_noise_kernel_name(svo_noise_kernel_best()));
    if (isnan(threshold))
        return svo_error_set(err, SVO_ERR_ARG, "threshold: NaN");
    memset(r, 0, sizeof *r);
    r->kernel = kernel;
    r->fn = kernel == SVO_NOISE_KERNEL_AVX512 ? svo_noise_rows_avx512
            : kernel == SVO_NOISE_KERNEL_AVX2 ? svo_noise_rows_avx2
                                              : svo_noise_rows_scalar;
    r->noise = *n;
    r->oct = *o;
    r->threshold = threshold;
    r->threshold_f = float_at_or_below(threshold);
    for (int i = 0; i < 256; i++) {
        r->perm[i] = n->perm[i];
        r->grad[i] = n->perm_mod12[i];
    }
    for (int i = 0; i < 512; i++) {
        r->perm512[i] = n->perm[i];
        r->grad512[i] = n->perm_mod12[i];
    }
    for (int g = 0; g < 12; g++) {
        r->gx[g] = grad3[g][0];
        r->gy[g] = grad3[g][1];
        r->gz[g] = grad3[g][2];
    }
    for (int i = 0; i < o->count; i++)
        r->amp32[i] = 32.0f * o->amplitude_f[i];
    /* Then every octave's cell is octave 0's scaled by 2^k (svo_noise_avx512.c); a normal
     * frequency[0] keeps the products of the coordinates scalable. */
    r->octaves_scaled = o->frequency[0] >= 0x1p-900 && o->count <= 32;
    for (int i = 0; i < o->count; i++) {
        r->octaves_scaled &= o->frequency[i] == ldexp(o->frequency[0], i);
        r->cell_bias[i] = ldexp(1.5, 52 - i);
        r->octave_unit[i] = ldexpf(1.0f, i);
    }

    /* The final value is fl(fl(total * h) + m) with float h, m. total <= c_final keeps it
     * at or below the threshold with a margin (1e-4 of the normalised range, scaled by the
     * magnitudes involved) far above the few roundings of that step and of the octave sum.
     * The octaves after k add at most SVO_NOISE_BOUND * amplitude_f[i] each (with 1e-6 for
     * the rounding of each product). */
    double h = o->half_range_f, m = o->mid_f;
    r->early_exit = early_exit && isfinite(threshold) && h > 0.0 && isfinite(h) && isfinite(m);
    if (r->early_exit) {
        double margin = 1e-4 * (1.0 + (fabs(threshold) + fabs(m)) / h);
        double c_final = (threshold - m) / h - margin;
        double rest = 0.0;
        for (int k = o->count - 1; k >= 0; k--) {
            r->cut[k] = float_at_or_below(c_final - SVO_NOISE_BOUND * (1.0 + 1e-6) * rest);
            rest += o->amplitude_f[k];
        }
    }
    return SVO_OK;
}

/* The portable kernel: svo_noise_octaves_evalf's loop with the exit test added. */
void svo_noise_rows_scalar(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                           double y, double z, float *out)
{
    const svo_noise_octaves *o = &r->oct;
    for (int i = 0; i < count; i++) {
        double px = (double)(x_begin + i) + offset_x;
        float total = 0.0f;
        int k = 0;
        for (; k < o->count; k++) {
            double f = o->frequency[k];
            total += svo_noise3f(&r->noise, px * f, y * f, z * f) * o->amplitude_f[k];
            if (r->early_exit && total <= r->cut[k])
                break;
        }
        float v = 0.0f;
        if (k == o->count) {
            v = total * o->half_range_f + o->mid_f;
            if (!(v > r->threshold_f))
                v = 0.0f;
        }
        out[i] = v;
    }
}

/* Builds without the x86 kernels still link; dispatch never picks these. */
#ifndef SVO_HAVE_AVX2
void svo_noise_rows_avx2(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                         double y, double z, float *out)
{
    svo_noise_rows_scalar(r, x_begin, count, offset_x, y, z, out);
}
#endif
#ifndef SVO_HAVE_AVX512
void svo_noise_rows_avx512(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                           double y, double z, float *out)
{
    svo_noise_rows_scalar(r, x_begin, count, offset_x, y, z, out);
}
#endif
