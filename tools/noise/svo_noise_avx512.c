/* svo_noise_avx512.c - the AVX-512 row kernel (F, BW, VL, VBMI, FMA; this file alone is
 * built with those flags and only runs after svo_noise_kernel_supported said yes).
 *
 * 16 voxels of a row per step, all octaves, then the next 16. Per octave:
 *  - the cell and the simplex in double, two registers of 8, with exactly the operations of
 *    svo_noise.c's noise3_fast (so the ranking and the float offsets are the same bits);
 *  - the hash: the four corners of the 16 voxels are 64 bytes, byte 4 * voxel + corner, so
 *    one 256-entry lookup (two vpermi2b over the four registers holding the table, a blend
 *    on the index's top bit) serves all four corners; byte arithmetic wraps mod 256 as the
 *    doubled table does. The last lookup gives perm % 12, and with that layout corner c's
 *    gradient index is already in the low bits of each dword after a shift by 8c: vpermps
 *    reads only those four bits;
 *  - the kernels in float. The gradient dot is one multiply and two FMAs: the products by
 *    0 or +-1 are exact, so that rounds like the scalar code's three products and two adds.
 * Everything else is plain IEEE add/sub/mul/max in the scalar code's order (no contraction:
 * the file is built with -ffp-contract=off).
 *
 * Why the cell stays in double (tried 2026-12-15, thread CPU time on the 2-core EPYC dev VM,
 * 512x512x32 thesis rows, all octaves, alternating builds in one run):
 *  - This kernel: about 570 M evaluations/s per core, 5.4-6 cycles each (~3.1-3.5 GHz).
 *    With the double cell replaced by a dummy of a few ops (wrong values, same hash and
 *    kernels): 970 M/s. So the cell is ~40% of the time and the hash, corner offsets and
 *    kernels ~60%; the three byte-table lookups alone are ~8%, the ranking masks ~10%.
 *  - A float cell (coordinates split exactly into a multiple of 3 plus a remainder |r| <= 3
 *    in double, then skew, floor and ranking in float over 16 lanes) ran at 500-550 M/s: no
 *    faster, and it picks a different simplex than the reference wherever a skewed
 *    coordinate or an offset difference is within ~1e-6 of an integer or a tie. On the
 *    thesis grid those are exact ties, not rare near-misses: f = 3 * 2^k / 2000, so
 *    2^k (4X + Y + Z) / 2000 is an integer for about 1 in 125 voxels per octave and axis,
 *    and (X - Y) f is one on the diagonals and at X - Y = 125 m; the double reference's
 *    choice there is its own rounding. Result: 0.71% of voxels off by more than 1e-5 of
 *    the range (up to 5.5e-4), on a 262k-voxel sample of 512^3.
 *  - The same float cell falling back to this double cell for any 16 voxels with a
 *    decision inside a proven margin: no jumps left (max error 1.7e-7), but the fallback
 *    ran for 31-34% of the 16-voxel octaves, and the kernel fell to ~440 M/s.
 *  - Two octaves per loop step (more independent work in flight): no change; the core is
 *    not waiting on latency. Fused multiply-adds in the kernels (other bits): +4%.
 */
#include "svo_noise_simd.h"

#include <immintrin.h>
#include <math.h>

/* A 256-entry byte table in four registers, looked up for 64 indices. */
static inline __m512i lut256(__m512i t0, __m512i t1, __m512i t2, __m512i t3, __m512i idx)
{
    __m512i lo = _mm512_permutex2var_epi8(t0, idx, t1);
    __m512i hi = _mm512_permutex2var_epi8(t2, idx, t3);
    return _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), lo, hi);
}

/* One corner's contribution, as svo_noise.c's corner_f: t = 0.6 - x^2 - y^2 - z^2,
 * max(t, 0)^4 * (g . d). max(t, 0) is what 0.5 (t + |t|) gives for every non-NaN t. */
static inline __m512 corner(__m512 x, __m512 y, __m512 z, __m512i h, __m512 gxt, __m512 gyt,
                            __m512 gzt)
{
    __m512 t = _mm512_sub_ps(_mm512_set1_ps(0.6f), _mm512_mul_ps(x, x));
    t = _mm512_sub_ps(t, _mm512_mul_ps(y, y));
    t = _mm512_sub_ps(t, _mm512_mul_ps(z, z));
    t = _mm512_max_ps(t, _mm512_setzero_ps());
    t = _mm512_mul_ps(t, t);
    __m512 d = _mm512_mul_ps(_mm512_permutexvar_ps(h, gxt), x);
    d = _mm512_fmadd_ps(_mm512_permutexvar_ps(h, gyt), y, d);
    d = _mm512_fmadd_ps(_mm512_permutexvar_ps(h, gzt), z, d);
    return _mm512_mul_ps(_mm512_mul_ps(t, t), d);
}

/* Two 8-float halves into one register (AVX512F only; insertf32x8 would need DQ). */
static inline __m512 join_ps(__m256 lo, __m256 hi)
{
    return _mm512_castpd_ps(_mm512_insertf64x4(_mm512_castps_pd(_mm512_castps256_ps512(lo)),
                                               _mm256_castps_pd(hi), 1));
}

/* The double part of one octave for 8 voxels: offsets, ranking masks, and the cell
 * coordinates as integers in the low bits of each 64-bit lane (floor + 1.5 * 2^52). */
typedef struct half_cell {
    __m256 x0, y0, z0;
    __mmask8 xy, yz, xz;
    __m512i ci, cj, ck;
} half_cell;

static inline half_cell cell8(__m512d px, __m512d f, __m512d yin, __m512d zin)
{
    const __m512d F3 = _mm512_set1_pd(1.0 / 3.0), G3 = _mm512_set1_pd(1.0 / 6.0);
    const __m512d magic = _mm512_set1_pd(6755399441055744.0); /* 1.5 * 2^52 */
    half_cell c;
    __m512d xin = _mm512_mul_pd(px, f);
    __m512d s = _mm512_mul_pd(_mm512_add_pd(_mm512_add_pd(xin, yin), zin), F3);
    __m512d fi = _mm512_roundscale_pd(_mm512_add_pd(xin, s), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512d fj = _mm512_roundscale_pd(_mm512_add_pd(yin, s), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512d fk = _mm512_roundscale_pd(_mm512_add_pd(zin, s), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512d t = _mm512_mul_pd(_mm512_add_pd(_mm512_add_pd(fi, fj), fk), G3);
    __m512d dx = _mm512_sub_pd(xin, _mm512_sub_pd(fi, t));
    __m512d dy = _mm512_sub_pd(yin, _mm512_sub_pd(fj, t));
    __m512d dz = _mm512_sub_pd(zin, _mm512_sub_pd(fk, t));
    c.xy = _mm512_cmp_pd_mask(dx, dy, _CMP_GE_OQ);
    c.yz = _mm512_cmp_pd_mask(dy, dz, _CMP_GE_OQ);
    c.xz = _mm512_cmp_pd_mask(dx, dz, _CMP_GE_OQ);
    c.x0 = _mm512_cvtpd_ps(dx);
    c.y0 = _mm512_cvtpd_ps(dy);
    c.z0 = _mm512_cvtpd_ps(dz);
    /* The integer cells are exact in [-2^51, 2^51]: two's complement in the low bits. */
    c.ci = _mm512_castpd_si512(_mm512_add_pd(fi, magic));
    c.cj = _mm512_castpd_si512(_mm512_add_pd(fj, magic));
    c.ck = _mm512_castpd_si512(_mm512_add_pd(fk, magic));
    return c;
}

void svo_noise_rows_avx512(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                           double y, double z, float *out)
{
    const svo_noise_octaves *o = &r->oct;
    const __m512i p0 = _mm512_loadu_si512(r->perm), p1 = _mm512_loadu_si512(r->perm + 64);
    const __m512i p2 = _mm512_loadu_si512(r->perm + 128), p3 = _mm512_loadu_si512(r->perm + 192);
    const __m512i q0 = _mm512_loadu_si512(r->grad), q1 = _mm512_loadu_si512(r->grad + 64);
    const __m512i q2 = _mm512_loadu_si512(r->grad + 128), q3 = _mm512_loadu_si512(r->grad + 192);
    const __m512 gxt = _mm512_loadu_ps(r->gx), gyt = _mm512_loadu_ps(r->gy);
    const __m512 gzt = _mm512_loadu_ps(r->gz);
    /* Byte 4l + c <- byte 0 of 64-bit lane l of (lo, hi): the cell of voxel l, 4 copies. */
    uint8_t spread_b[64];
    for (int b = 0; b < 64; b++) {
        int l = b >> 2;
        spread_b[b] = (uint8_t)(l < 8 ? 8 * l : 64 + 8 * (l - 8));
    }
    const __m512i spread = _mm512_loadu_si512(spread_b);
    /* Corner offsets in bytes 1, 2 (masked) and 3 (always) of each dword. */
    const __m512i off1 = _mm512_set1_epi32(0x100), off2 = _mm512_set1_epi32(0x10000);
    const __m512i off3 = _mm512_set1_epi32(0x1000000);
    const float g3 = (float)(1.0 / 6.0);
    const __m512 one = _mm512_set1_ps(1.0f), c1 = _mm512_set1_ps(g3);
    const __m512 c2 = _mm512_set1_ps(2.0f * g3), c3 = _mm512_set1_ps(3.0f * g3);
    const __m512d lanes_lo = _mm512_set_pd(7, 6, 5, 4, 3, 2, 1, 0);
    const __m512d lanes_hi = _mm512_set_pd(15, 14, 13, 12, 11, 10, 9, 8);
    const __m512d ox = _mm512_set1_pd(offset_x);
    const __m512 half = _mm512_set1_ps(o->half_range_f), mid = _mm512_set1_ps(o->mid_f);
    const __m512 thr = _mm512_set1_ps(r->threshold_f);
    const int octaves = o->count, early = r->early_exit;

    for (int x = 0; x < count; x += 16) {
        int left = count - x;
        __mmask16 live = left >= 16 ? (__mmask16)0xFFFF : (__mmask16)((1u << left) - 1u);
        /* (double)(x_begin + x + l) + offset_x, as the scalar loop: the integer sum is exact. */
        __m512d base = _mm512_set1_pd((double)(x_begin + x));
        __m512d px_lo = _mm512_add_pd(_mm512_add_pd(base, lanes_lo), ox);
        __m512d px_hi = _mm512_add_pd(_mm512_add_pd(base, lanes_hi), ox);
        __m512 total = _mm512_setzero_ps();
        int k = 0;
        for (; k < octaves; k++) {
            double f = o->frequency[k];
            __m512d fv = _mm512_set1_pd(f), yin = _mm512_set1_pd(y * f);
            __m512d zin = _mm512_set1_pd(z * f);
            half_cell a = cell8(px_lo, fv, yin, zin), b = cell8(px_hi, fv, yin, zin);
            __m512 x0 = join_ps(a.x0, b.x0), y0 = join_ps(a.y0, b.y0), z0 = join_ps(a.z0, b.z0);
            __mmask16 xy = _mm512_kunpackb(b.xy, a.xy), yz = _mm512_kunpackb(b.yz, a.yz);
            __mmask16 xz = _mm512_kunpackb(b.xz, a.xz);
            /* The ranking as in noise3_fast. */
            __mmask16 yx = (__mmask16)~xy, zx = (__mmask16)~xz, zy = (__mmask16)~yz;
            __mmask16 i1 = xy & xz, j1 = yx & yz, k1 = zx & zy;
            __mmask16 i2 = xy | xz, j2 = yx | yz, k2 = zx | zy;

            __m512i ii = _mm512_permutex2var_epi8(a.ci, spread, b.ci);
            __m512i jj = _mm512_permutex2var_epi8(a.cj, spread, b.cj);
            __m512i kk = _mm512_permutex2var_epi8(a.ck, spread, b.ck);
            __m512i oi = _mm512_mask_or_epi32(off3, i1, off3, off1);
            oi = _mm512_mask_or_epi32(oi, i2, oi, off2);
            __m512i oj = _mm512_mask_or_epi32(off3, j1, off3, off1);
            oj = _mm512_mask_or_epi32(oj, j2, oj, off2);
            __m512i ok = _mm512_mask_or_epi32(off3, k1, off3, off1);
            ok = _mm512_mask_or_epi32(ok, k2, ok, off2);
            __m512i h = lut256(p0, p1, p2, p3, _mm512_add_epi8(kk, ok));
            h = lut256(p0, p1, p2, p3, _mm512_add_epi8(_mm512_add_epi8(jj, oj), h));
            h = lut256(q0, q1, q2, q3, _mm512_add_epi8(_mm512_add_epi8(ii, oi), h));

            /* Corner offsets: (x0 - i1) + G3 and so on, the scalar code's two roundings. */
            __m512 x1 = _mm512_add_ps(_mm512_mask_sub_ps(x0, i1, x0, one), c1);
            __m512 y1 = _mm512_add_ps(_mm512_mask_sub_ps(y0, j1, y0, one), c1);
            __m512 z1 = _mm512_add_ps(_mm512_mask_sub_ps(z0, k1, z0, one), c1);
            __m512 x2 = _mm512_add_ps(_mm512_mask_sub_ps(x0, i2, x0, one), c2);
            __m512 y2 = _mm512_add_ps(_mm512_mask_sub_ps(y0, j2, y0, one), c2);
            __m512 z2 = _mm512_add_ps(_mm512_mask_sub_ps(z0, k2, z0, one), c2);
            __m512 x3 = _mm512_add_ps(_mm512_sub_ps(x0, one), c3);
            __m512 y3 = _mm512_add_ps(_mm512_sub_ps(y0, one), c3);
            __m512 z3 = _mm512_add_ps(_mm512_sub_ps(z0, one), c3);

            __m512 sum = corner(x0, y0, z0, h, gxt, gyt, gzt);
            sum = _mm512_add_ps(sum, corner(x1, y1, z1, _mm512_srli_epi32(h, 8), gxt, gyt, gzt));
            sum = _mm512_add_ps(sum, corner(x2, y2, z2, _mm512_srli_epi32(h, 16), gxt, gyt, gzt));
            sum = _mm512_add_ps(sum, corner(x3, y3, z3, _mm512_srli_epi32(h, 24), gxt, gyt, gzt));
            /* total += (32 sum) * amplitude: 32 * amplitude is exact, so one rounding. */
            total = _mm512_add_ps(total, _mm512_mul_ps(sum, _mm512_set1_ps(r->amp32[k])));
            if (early) {
                __mmask16 dead = _mm512_cmp_ps_mask(total, _mm512_set1_ps(r->cut[k]), _CMP_LE_OQ);
                if ((dead & live) == live)
                    break;
            }
        }
        __m512 v = _mm512_setzero_ps();
        if (k == octaves) {
            v = _mm512_add_ps(_mm512_mul_ps(total, half), mid);
            v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(v, thr, _CMP_GT_OQ), v);
        }
        _mm512_mask_storeu_ps(out + x, live, v);
    }
}
