/* svo_noise_avx2.c - the AVX2 + FMA row kernel (this file alone is built with -mavx2 -mfma
 * and only runs after svo_noise_kernel_supported said yes).
 *
 * 8 voxels per step, all octaves, then the next 8. The same operations as the AVX-512
 * kernel and svo_noise.c's noise3_fast (see svo_noise_avx512.c); without a byte permute
 * over 256 entries the hash reads the doubled int32 tables with gathers (12 per octave),
 * and the gradient components come from two 8-entry permutes and a blend.
 */
#include "svo_noise_simd.h"

#include <immintrin.h>

/* The 8-bit mask of 8 lanes as all-ones/zero int32 lanes. */
static inline __m256i expand8(unsigned m)
{
    const __m256i bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    return _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32((int)m), bits), bits);
}

/* Gradient component table (12 entries, 16 with padding) at h, h in 0..15. */
static inline __m256 grad_at(__m256 lo, __m256 hi, __m256i h)
{
    __m256 a = _mm256_permutevar8x32_ps(lo, h), b = _mm256_permutevar8x32_ps(hi, h);
    return _mm256_blendv_ps(a, b, _mm256_castsi256_ps(_mm256_slli_epi32(h, 28)));
}

typedef struct grads {
    __m256 xlo, xhi, ylo, yhi, zlo, zhi;
} grads;

static inline __m256 corner(__m256 x, __m256 y, __m256 z, __m256i h, const grads *g)
{
    __m256 t = _mm256_sub_ps(_mm256_set1_ps(0.6f), _mm256_mul_ps(x, x));
    t = _mm256_sub_ps(t, _mm256_mul_ps(y, y));
    t = _mm256_sub_ps(t, _mm256_mul_ps(z, z));
    t = _mm256_max_ps(t, _mm256_setzero_ps());
    t = _mm256_mul_ps(t, t);
    __m256 d = _mm256_mul_ps(grad_at(g->xlo, g->xhi, h), x);
    d = _mm256_fmadd_ps(grad_at(g->ylo, g->yhi, h), y, d);
    d = _mm256_fmadd_ps(grad_at(g->zlo, g->zhi, h), z, d);
    return _mm256_mul_ps(_mm256_mul_ps(t, t), d);
}

typedef struct half_cell {
    __m128 x0, y0, z0;
    int xy, yz, xz;       /* 4-bit masks */
    __m128i ci, cj, ck;   /* the cells, int32 */
} half_cell;

static inline half_cell cell4(__m256d px, __m256d f, __m256d yin, __m256d zin)
{
    const __m256d F3 = _mm256_set1_pd(1.0 / 3.0), G3 = _mm256_set1_pd(1.0 / 6.0);
    half_cell c;
    __m256d xin = _mm256_mul_pd(px, f);
    __m256d s = _mm256_mul_pd(_mm256_add_pd(_mm256_add_pd(xin, yin), zin), F3);
    __m256d fi = _mm256_floor_pd(_mm256_add_pd(xin, s));
    __m256d fj = _mm256_floor_pd(_mm256_add_pd(yin, s));
    __m256d fk = _mm256_floor_pd(_mm256_add_pd(zin, s));
    __m256d t = _mm256_mul_pd(_mm256_add_pd(_mm256_add_pd(fi, fj), fk), G3);
    __m256d dx = _mm256_sub_pd(xin, _mm256_sub_pd(fi, t));
    __m256d dy = _mm256_sub_pd(yin, _mm256_sub_pd(fj, t));
    __m256d dz = _mm256_sub_pd(zin, _mm256_sub_pd(fk, t));
    c.xy = _mm256_movemask_pd(_mm256_cmp_pd(dx, dy, _CMP_GE_OQ));
    c.yz = _mm256_movemask_pd(_mm256_cmp_pd(dy, dz, _CMP_GE_OQ));
    c.xz = _mm256_movemask_pd(_mm256_cmp_pd(dx, dz, _CMP_GE_OQ));
    c.x0 = _mm256_cvtpd_ps(dx);
    c.y0 = _mm256_cvtpd_ps(dy);
    c.z0 = _mm256_cvtpd_ps(dz);
    /* Exact: the floors are integers within int32 (the lattice limit); NaN gives INT_MIN. */
    c.ci = _mm256_cvttpd_epi32(fi);
    c.cj = _mm256_cvttpd_epi32(fj);
    c.ck = _mm256_cvttpd_epi32(fk);
    return c;
}

void svo_noise_rows_avx2(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                         double y, double z, float *out)
{
    const svo_noise_octaves *o = &r->oct;
    const int *perm = r->perm512, *grad = r->grad512;
    grads g;
    g.xlo = _mm256_loadu_ps(r->gx), g.xhi = _mm256_loadu_ps(r->gx + 8);
    g.ylo = _mm256_loadu_ps(r->gy), g.yhi = _mm256_loadu_ps(r->gy + 8);
    g.zlo = _mm256_loadu_ps(r->gz), g.zhi = _mm256_loadu_ps(r->gz + 8);
    const __m256i m255 = _mm256_set1_epi32(255);
    const float g3 = (float)(1.0 / 6.0);
    const __m256 one = _mm256_set1_ps(1.0f), c1 = _mm256_set1_ps(g3);
    const __m256 c2 = _mm256_set1_ps(2.0f * g3), c3 = _mm256_set1_ps(3.0f * g3);
    const __m256d lanes_lo = _mm256_setr_pd(0, 1, 2, 3), lanes_hi = _mm256_setr_pd(4, 5, 6, 7);
    const __m256d ox = _mm256_set1_pd(offset_x);
    const __m256 half = _mm256_set1_ps(o->half_range_f), mid = _mm256_set1_ps(o->mid_f);
    const __m256 thr = _mm256_set1_ps(r->threshold_f);
    const int octaves = o->count, early = r->early_exit;

    for (int x = 0; x < count; x += 8) {
        int left = count - x;
        unsigned live = left >= 8 ? 0xFFu : (1u << left) - 1u;
        __m256d base = _mm256_set1_pd((double)(x_begin + x));
        __m256d px_lo = _mm256_add_pd(_mm256_add_pd(base, lanes_lo), ox);
        __m256d px_hi = _mm256_add_pd(_mm256_add_pd(base, lanes_hi), ox);
        __m256 total = _mm256_setzero_ps();
        int k = 0;
        for (; k < octaves; k++) {
            double f = o->frequency[k];
            __m256d fv = _mm256_set1_pd(f), yin = _mm256_set1_pd(y * f);
            __m256d zin = _mm256_set1_pd(z * f);
            half_cell a = cell4(px_lo, fv, yin, zin), b = cell4(px_hi, fv, yin, zin);
            __m256 x0 = _mm256_set_m128(b.x0, a.x0), y0 = _mm256_set_m128(b.y0, a.y0);
            __m256 z0 = _mm256_set_m128(b.z0, a.z0);
            unsigned xy = (unsigned)(a.xy | b.xy << 4), yz = (unsigned)(a.yz | b.yz << 4);
            unsigned xz = (unsigned)(a.xz | b.xz << 4);
            unsigned yx = ~xy & 0xFFu, zx = ~xz & 0xFFu, zy = ~yz & 0xFFu;
            __m256i i1 = expand8(xy & xz), j1 = expand8(yx & yz), k1 = expand8(zx & zy);
            __m256i i2 = expand8(xy | xz), j2 = expand8(yx | yz), k2 = expand8(zx | zy);
            __m256i ii = _mm256_and_si256(_mm256_set_m128i(b.ci, a.ci), m255);
            __m256i jj = _mm256_and_si256(_mm256_set_m128i(b.cj, a.cj), m255);
            __m256i kk = _mm256_and_si256(_mm256_set_m128i(b.ck, a.ck), m255);

            /* gi = grad[ii + i_c + perm[jj + j_c + perm[kk + k_c]]]; a mask is -1, so the
             * offset is a subtraction. */
#define HASH(di, dj, dk)                                                                        \
    _mm256_i32gather_epi32(                                                                     \
        grad,                                                                                   \
        _mm256_add_epi32(_mm256_sub_epi32(ii, di),                                              \
                         _mm256_i32gather_epi32(                                                \
                             perm,                                                              \
                             _mm256_add_epi32(_mm256_sub_epi32(jj, dj),                         \
                                              _mm256_i32gather_epi32(                           \
                                                  perm, _mm256_sub_epi32(kk, dk), 4)),          \
                             4)),                                                               \
        4)
            const __m256i zero_i = _mm256_setzero_si256(), minus1 = _mm256_set1_epi32(-1);
            __m256i h0 = HASH(zero_i, zero_i, zero_i);
            __m256i h1 = HASH(i1, j1, k1);
            __m256i h2 = HASH(i2, j2, k2);
            __m256i h3 = HASH(minus1, minus1, minus1);
#undef HASH

            __m256 x1 = _mm256_add_ps(_mm256_sub_ps(x0, _mm256_and_ps(_mm256_castsi256_ps(i1), one)), c1);
            __m256 y1 = _mm256_add_ps(_mm256_sub_ps(y0, _mm256_and_ps(_mm256_castsi256_ps(j1), one)), c1);
            __m256 z1 = _mm256_add_ps(_mm256_sub_ps(z0, _mm256_and_ps(_mm256_castsi256_ps(k1), one)), c1);
            __m256 x2 = _mm256_add_ps(_mm256_sub_ps(x0, _mm256_and_ps(_mm256_castsi256_ps(i2), one)), c2);
            __m256 y2 = _mm256_add_ps(_mm256_sub_ps(y0, _mm256_and_ps(_mm256_castsi256_ps(j2), one)), c2);
            __m256 z2 = _mm256_add_ps(_mm256_sub_ps(z0, _mm256_and_ps(_mm256_castsi256_ps(k2), one)), c2);
            __m256 x3 = _mm256_add_ps(_mm256_sub_ps(x0, one), c3);
            __m256 y3 = _mm256_add_ps(_mm256_sub_ps(y0, one), c3);
            __m256 z3 = _mm256_add_ps(_mm256_sub_ps(z0, one), c3);

            __m256 sum = corner(x0, y0, z0, h0, &g);
            sum = _mm256_add_ps(sum, corner(x1, y1, z1, h1, &g));
            sum = _mm256_add_ps(sum, corner(x2, y2, z2, h2, &g));
            sum = _mm256_add_ps(sum, corner(x3, y3, z3, h3, &g));
            total = _mm256_add_ps(total, _mm256_mul_ps(sum, _mm256_set1_ps(r->amp32[k])));
            if (early) {
                unsigned dead = (unsigned)_mm256_movemask_ps(
                    _mm256_cmp_ps(total, _mm256_set1_ps(r->cut[k]), _CMP_LE_OQ));
                if ((dead & live) == live)
                    break;
            }
        }
        __m256 v = _mm256_setzero_ps();
        if (k == octaves) {
            v = _mm256_add_ps(_mm256_mul_ps(total, half), mid);
            v = _mm256_and_ps(v, _mm256_cmp_ps(v, thr, _CMP_GT_OQ));
        }
        if (live == 0xFFu) {
            _mm256_storeu_ps(out + x, v);
        } else {
            float tmp[8];
            _mm256_storeu_ps(tmp, v);
            for (int l = 0; l < left; l++)
                out[x + l] = tmp[l];
        }
    }
}
