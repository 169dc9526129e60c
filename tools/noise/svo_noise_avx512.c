/* svo_noise_avx512.c - the AVX-512 row kernel (F, BW, VL, VBMI, FMA; this file alone is
 * built with those flags and only runs after svo_noise_kernel_supported said yes).
 *
 * 16 voxels of a row per step, all octaves, then the next 16. Per octave:
 *  - the cell and the simplex in double, two registers of 8, giving exactly the values of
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
 * The cell in octave-0 units. Octave k's frequency is frequency[0] * 2^k exactly, and a
 * product or sum of doubles scaled by a power of two is the scaled product or sum as long
 * as nothing is subnormal. So octave k's inputs, skew and skewed coordinates are octave 0's
 * times 2^k, computed once per 16 voxels (base8), and each octave's cell (cell8_scaled)
 * runs the reference's remaining operations on values divided by 2^k: the floor is one
 * add rounded down onto the 2^-k grid of 1.5 * 2^(52-k), which also leaves the integer
 * cell in the low mantissa bits; t, the offsets and the comparisons follow unchanged, and
 * the float offsets are multiplied back by 2^k in float. Every step is exact where each
 * octave-0 coordinate is 0 or at least 2^-40 in magnitude: the inputs are then multiples
 * of 2^-92, so the skew's product is normal, t's (integer times G3) always is, and every
 * offset is a multiple of 2^-92, so no float offset is subnormal. Any group with another
 * coordinate, and any octave table whose frequencies do not double exactly, takes the
 * reference's per-octave cell (cell8).
 * It saves 7 of the 28 double operations per 8 voxels and octave; measured results and
 * what was tried are in docs/benchmarks.md ("svo-gen 512^3 against issue 7's 0.8 s").
 *
 * Why the cell stays in double (tried 2026-12-15): a float cell picks another simplex than
 * the reference at the exact ties that the thesis grid is full of (about 1 voxel in 125 per
 * octave and axis), and falling back to double near them ran for a third of the groups.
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

/* The double part of one octave for 8 voxels: offsets (in octave-0 units on the scaled
 * path: x0 * 2^k is the octave's), ranking masks, and the cell coordinates as integers in
 * the low bits of each 64-bit lane (floor + 1.5 * 2^52, scaled by 2^-k on that path). */
typedef struct half_cell {
    __m256 x0, y0, z0;
    __mmask8 xy, yz, xz;
    __m512i ci, cj, ck;
} half_cell;

/* The ranking masks and the float offsets from the double offsets, as noise3_fast has them. */
static inline void cell_offsets(half_cell *c, __m512d dx, __m512d dy, __m512d dz)
{
    c->xy = _mm512_cmp_pd_mask(dx, dy, _CMP_GE_OQ);
    c->yz = _mm512_cmp_pd_mask(dy, dz, _CMP_GE_OQ);
    c->xz = _mm512_cmp_pd_mask(dx, dz, _CMP_GE_OQ);
    c->x0 = _mm512_cvtpd_ps(dx);
    c->y0 = _mm512_cvtpd_ps(dy);
    c->z0 = _mm512_cvtpd_ps(dz);
}

/* The reference's operations for 8 voxels at one octave's frequency f. */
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
    cell_offsets(&c, dx, dy, dz);
    /* The integer cells are exact in [-2^51, 2^51]: two's complement in the low bits. */
    c.ci = _mm512_castpd_si512(_mm512_add_pd(fi, magic));
    c.cj = _mm512_castpd_si512(_mm512_add_pd(fj, magic));
    c.ck = _mm512_castpd_si512(_mm512_add_pd(fk, magic));
    return c;
}

/* Octave 0's input and skewed coordinates of 8 voxels: every octave's are these times
 * 2^k, exactly (see the header comment). */
typedef struct half_base {
    __m512d xin, u, v, w;
} half_base;

static inline half_base base8(__m512d px, __m512d f0, __m512d yin0, __m512d zin0)
{
    const __m512d F3 = _mm512_set1_pd(1.0 / 3.0);
    half_base b;
    b.xin = _mm512_mul_pd(px, f0);
    __m512d s = _mm512_mul_pd(_mm512_add_pd(_mm512_add_pd(b.xin, yin0), zin0), F3);
    b.u = _mm512_add_pd(b.xin, s);
    b.v = _mm512_add_pd(yin0, s);
    b.w = _mm512_add_pd(zin0, s);
    return b;
}

/* cell8 at octave k from octave 0's values, all of it divided by 2^k: a sum rounded down
 * onto the 2^-k grid of 1.5 * 2^(52-k) (mk) is floor(2^k u) / 2^k plus mk, and holds the
 * integer cell in its low bits as cell8's does; then the same operations as cell8. */
static inline half_cell cell8_scaled(const half_base *b, __m512d yin0, __m512d zin0, __m512d mk)
{
    const __m512d G3 = _mm512_set1_pd(1.0 / 6.0);
    half_cell c;
    __m512d bi = _mm512_add_round_pd(b->u, mk, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512d bj = _mm512_add_round_pd(b->v, mk, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512d bk = _mm512_add_round_pd(b->w, mk, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512d fi = _mm512_sub_pd(bi, mk), fj = _mm512_sub_pd(bj, mk), fk = _mm512_sub_pd(bk, mk);
    __m512d t = _mm512_mul_pd(_mm512_add_pd(_mm512_add_pd(fi, fj), fk), G3);
    __m512d dx = _mm512_sub_pd(b->xin, _mm512_sub_pd(fi, t));
    __m512d dy = _mm512_sub_pd(yin0, _mm512_sub_pd(fj, t));
    __m512d dz = _mm512_sub_pd(zin0, _mm512_sub_pd(fk, t));
    cell_offsets(&c, dx, dy, dz);
    c.ci = _mm512_castpd_si512(bi);
    c.cj = _mm512_castpd_si512(bj);
    c.ck = _mm512_castpd_si512(bk);
    return c;
}

/* Lanes whose octave-0 coordinate is neither 0 nor at least 2^-40 in magnitude: there the
 * scaled path's float offsets could be subnormal, so the group takes cell8. */
static inline __mmask8 tiny8(__m512d v)
{
    __mmask8 small = _mm512_cmp_pd_mask(_mm512_abs_pd(v), _mm512_set1_pd(0x1p-40), _CMP_LT_OQ);
    return small & _mm512_cmp_pd_mask(v, _mm512_setzero_pd(), _CMP_NEQ_OQ);
}

/* The registers every octave reads: the tables and the constants. */
typedef struct kernel_regs {
    __m512i p0, p1, p2, p3, q0, q1, q2, q3; /* permutation and perm % 12, 64 bytes each */
    __m512 gxt, gyt, gzt;                   /* gradient components */
    __m512i spread;                         /* byte 4l + c <- the cell of voxel l */
    __m512i off1, off2, off3;               /* corner offsets in bytes 1, 2, 3 of a dword */
    __m512 one, c1, c2, c3;                 /* 1, G3, 2 G3, 3 G3 in float */
} kernel_regs;

static inline void kernel_regs_load(const svo_noise_rows *r, kernel_regs *k)
{
    k->p0 = _mm512_loadu_si512(r->perm), k->p1 = _mm512_loadu_si512(r->perm + 64);
    k->p2 = _mm512_loadu_si512(r->perm + 128), k->p3 = _mm512_loadu_si512(r->perm + 192);
    k->q0 = _mm512_loadu_si512(r->grad), k->q1 = _mm512_loadu_si512(r->grad + 64);
    k->q2 = _mm512_loadu_si512(r->grad + 128), k->q3 = _mm512_loadu_si512(r->grad + 192);
    k->gxt = _mm512_loadu_ps(r->gx), k->gyt = _mm512_loadu_ps(r->gy);
    k->gzt = _mm512_loadu_ps(r->gz);
    /* Byte 4l + c <- byte 0 of 64-bit lane l of (lo, hi): the cell of voxel l, 4 copies. */
    uint8_t spread_b[64];
    for (int b = 0; b < 64; b++) {
        int l = b >> 2;
        spread_b[b] = (uint8_t)(l < 8 ? 8 * l : 64 + 8 * (l - 8));
    }
    k->spread = _mm512_loadu_si512(spread_b);
    k->off1 = _mm512_set1_epi32(0x100), k->off2 = _mm512_set1_epi32(0x10000);
    k->off3 = _mm512_set1_epi32(0x1000000);
    const float g3 = (float)(1.0 / 6.0);
    k->one = _mm512_set1_ps(1.0f), k->c1 = _mm512_set1_ps(g3);
    k->c2 = _mm512_set1_ps(2.0f * g3), k->c3 = _mm512_set1_ps(3.0f * g3);
}

/* One octave's noise / 32 for 16 voxels from their two half cells; dscale (2^k on the
 * scaled path, else 1) brings the float offsets to the octave's units, exactly. */
static inline __m512 simplex16(const kernel_regs *k, const half_cell *a, const half_cell *b,
                               __m512 dscale)
{
    __m512 x0 = _mm512_mul_ps(join_ps(a->x0, b->x0), dscale);
    __m512 y0 = _mm512_mul_ps(join_ps(a->y0, b->y0), dscale);
    __m512 z0 = _mm512_mul_ps(join_ps(a->z0, b->z0), dscale);
    __mmask16 xy = _mm512_kunpackb(b->xy, a->xy), yz = _mm512_kunpackb(b->yz, a->yz);
    __mmask16 xz = _mm512_kunpackb(b->xz, a->xz);
    /* The ranking as in noise3_fast. */
    __mmask16 yx = (__mmask16)~xy, zx = (__mmask16)~xz, zy = (__mmask16)~yz;
    __mmask16 i1 = xy & xz, j1 = yx & yz, k1 = zx & zy;
    __mmask16 i2 = xy | xz, j2 = yx | yz, k2 = zx | zy;

    __m512i ii = _mm512_permutex2var_epi8(a->ci, k->spread, b->ci);
    __m512i jj = _mm512_permutex2var_epi8(a->cj, k->spread, b->cj);
    __m512i kk = _mm512_permutex2var_epi8(a->ck, k->spread, b->ck);
    __m512i oi = _mm512_mask_or_epi32(k->off3, i1, k->off3, k->off1);
    oi = _mm512_mask_or_epi32(oi, i2, oi, k->off2);
    __m512i oj = _mm512_mask_or_epi32(k->off3, j1, k->off3, k->off1);
    oj = _mm512_mask_or_epi32(oj, j2, oj, k->off2);
    __m512i ok = _mm512_mask_or_epi32(k->off3, k1, k->off3, k->off1);
    ok = _mm512_mask_or_epi32(ok, k2, ok, k->off2);
    __m512i h = lut256(k->p0, k->p1, k->p2, k->p3, _mm512_add_epi8(kk, ok));
    h = lut256(k->p0, k->p1, k->p2, k->p3, _mm512_add_epi8(_mm512_add_epi8(jj, oj), h));
    h = lut256(k->q0, k->q1, k->q2, k->q3, _mm512_add_epi8(_mm512_add_epi8(ii, oi), h));

    /* Corner offsets: (x0 - i1) + G3 and so on, the scalar code's two roundings. */
    const __m512 one = k->one;
    __m512 x1 = _mm512_add_ps(_mm512_mask_sub_ps(x0, i1, x0, one), k->c1);
    __m512 y1 = _mm512_add_ps(_mm512_mask_sub_ps(y0, j1, y0, one), k->c1);
    __m512 z1 = _mm512_add_ps(_mm512_mask_sub_ps(z0, k1, z0, one), k->c1);
    __m512 x2 = _mm512_add_ps(_mm512_mask_sub_ps(x0, i2, x0, one), k->c2);
    __m512 y2 = _mm512_add_ps(_mm512_mask_sub_ps(y0, j2, y0, one), k->c2);
    __m512 z2 = _mm512_add_ps(_mm512_mask_sub_ps(z0, k2, z0, one), k->c2);
    __m512 x3 = _mm512_add_ps(_mm512_sub_ps(x0, one), k->c3);
    __m512 y3 = _mm512_add_ps(_mm512_sub_ps(y0, one), k->c3);
    __m512 z3 = _mm512_add_ps(_mm512_sub_ps(z0, one), k->c3);

    __m512 sum = corner(x0, y0, z0, h, k->gxt, k->gyt, k->gzt);
    sum = _mm512_add_ps(sum, corner(x1, y1, z1, _mm512_srli_epi32(h, 8), k->gxt, k->gyt, k->gzt));
    sum = _mm512_add_ps(sum, corner(x2, y2, z2, _mm512_srli_epi32(h, 16), k->gxt, k->gyt, k->gzt));
    return _mm512_add_ps(sum, corner(x3, y3, z3, _mm512_srli_epi32(h, 24), k->gxt, k->gyt, k->gzt));
}

/* The octave sum of 16 voxels at px_lo/px_hi into *total; returns o->count, or the octave
 * after which the early exit found every live voxel empty. */
static inline int octaves16(const svo_noise_rows *r, const kernel_regs *kr, __m512d px_lo,
                            __m512d px_hi, double y, double z, __mmask16 live, __m512 *total)
{
    const svo_noise_octaves *o = &r->oct;
    const int octaves = o->count, early = r->early_exit;
    const double f0 = o->frequency[0];
    const __m512d f0v = _mm512_set1_pd(f0), yin0 = _mm512_set1_pd(y * f0);
    const __m512d zin0 = _mm512_set1_pd(z * f0);
    half_base ba = base8(px_lo, f0v, yin0, zin0), bb = base8(px_hi, f0v, yin0, zin0);
    int scaled = r->octaves_scaled && !(tiny8(yin0) | tiny8(zin0) | tiny8(ba.xin) | tiny8(bb.xin));
    __m512 sum_total = _mm512_setzero_ps();
    int k = 0;
    for (; k < octaves; k++) {
        half_cell a, b;
        __m512 dscale = kr->one;
        if (scaled) {
            __m512d mk = _mm512_set1_pd(r->cell_bias[k]);
            a = cell8_scaled(&ba, yin0, zin0, mk);
            b = cell8_scaled(&bb, yin0, zin0, mk);
            dscale = _mm512_set1_ps(r->octave_unit[k]);
        } else {
            double f = o->frequency[k];
            __m512d fv = _mm512_set1_pd(f), yin = _mm512_set1_pd(y * f);
            __m512d zin = _mm512_set1_pd(z * f);
            a = cell8(px_lo, fv, yin, zin);
            b = cell8(px_hi, fv, yin, zin);
        }
        __m512 sum = simplex16(kr, &a, &b, dscale);
        /* total += (32 sum) * amplitude: 32 * amplitude is exact, so one rounding. */
        sum_total = _mm512_add_ps(sum_total, _mm512_mul_ps(sum, _mm512_set1_ps(r->amp32[k])));
        if (early) {
            __mmask16 dead = _mm512_cmp_ps_mask(sum_total, _mm512_set1_ps(r->cut[k]), _CMP_LE_OQ);
            if ((dead & live) == live)
                break;
        }
    }
    *total = sum_total;
    return k;
}

void svo_noise_rows_avx512(const svo_noise_rows *r, int32_t x_begin, int count, double offset_x,
                           double y, double z, float *out)
{
    const svo_noise_octaves *o = &r->oct;
    kernel_regs kr;
    kernel_regs_load(r, &kr);
    const __m512d lanes_lo = _mm512_set_pd(7, 6, 5, 4, 3, 2, 1, 0);
    const __m512d lanes_hi = _mm512_set_pd(15, 14, 13, 12, 11, 10, 9, 8);
    const __m512d ox = _mm512_set1_pd(offset_x);
    const __m512 half = _mm512_set1_ps(o->half_range_f), mid = _mm512_set1_ps(o->mid_f);
    const __m512 thr = _mm512_set1_ps(r->threshold_f);

    for (int x = 0; x < count; x += 16) {
        int left = count - x;
        __mmask16 live = left >= 16 ? (__mmask16)0xFFFF : (__mmask16)((1u << left) - 1u);
        /* (double)(x_begin + x + l) + offset_x, as the scalar loop: the integer sum is exact. */
        __m512d base = _mm512_set1_pd((double)(x_begin + x));
        __m512d px_lo = _mm512_add_pd(_mm512_add_pd(base, lanes_lo), ox);
        __m512d px_hi = _mm512_add_pd(_mm512_add_pd(base, lanes_hi), ox);
        __m512 total;
        __m512 v = _mm512_setzero_ps();
        if (octaves16(r, &kr, px_lo, px_hi, y, z, live, &total) == o->count) {
            v = _mm512_add_ps(_mm512_mul_ps(total, half), mid);
            v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(v, thr, _CMP_GT_OQ), v);
        }
        _mm512_mask_storeu_ps(out + x, live, v);
    }
}
