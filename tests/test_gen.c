/* test_gen.c - svo_gen_volume: the same bytes for any thread count, threshold semantics
 * against the double reference noise (itself checked against an independent
 * implementation in test_noise.c), edge bricks of odd dims, seeds, offsets, limits, and a
 * zero-initialised svo_gen_options as the defaults. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "svo_gen.h"
#include "svo_gen_internal.h"
#include "testutil.h"

static int same_volume(const svo_volume *a, const svo_volume *b)
{
    return a->brick_count == b->brick_count && memcmp(a->dims, b->dims, sizeof a->dims) == 0 &&
           memcmp(a->index_to_world, b->index_to_world, sizeof a->index_to_world) == 0 &&
           memcmp(a->brick_coords, b->brick_coords, a->brick_count * 3 * sizeof(int32_t)) == 0 &&
           memcmp(a->brick_values, b->brick_values,
                  a->brick_count * SVO_BRICK_VOXELS * sizeof(float)) == 0;
}

/* The defaults (threshold 230 included): only the dims set. */
static svo_gen_options thesis(int x, int y, int z)
{
    svo_gen_options o = {0};
    o.dims[0] = x;
    o.dims[1] = y;
    o.dims[2] = z;
    return o;
}

/* The threshold o asks for, by the header's rule (not through svo_gen_options_resolve). */
static double threshold_of(const svo_gen_options *o)
{
    return o->threshold == 0.0 && !o->threshold_set ? SVO_GEN_DEFAULT_THRESHOLD : o->threshold;
}

static int gen_knobs(const svo_gen_options *o, const svo_gen_knobs *k, svo_volume *v,
                     svo_gen_stats *st)
{
    svo_error err = {0};
    memset(v, 0, sizeof *v);
    svo_status s = svo_gen_volume_knobs(o, k, v, st, &err);
    CHECKF(s == SVO_OK, "svo_gen_volume: %s", err.message);
    return s == SVO_OK;
}

static int gen(const svo_gen_options *o, svo_volume *v, svo_gen_stats *st)
{
    svo_error err = {0};
    memset(v, 0, sizeof *v);
    svo_status s = svo_gen_volume(o, v, st, &err);
    CHECKF(s == SVO_OK, "svo_gen_volume: %s", err.message);
    return s == SVO_OK;
}

static void test_threads(void)
{
    /* Odd dims so rows differ in length and edge bricks are partial; an offset puts the
     * volume across the threshold (about half its voxels are stored). */
    svo_gen_options o = thesis(61, 45, 50);
    o.offset[0] = 100.5;
    o.offset[1] = -37.0;
    o.offset[2] = 12.25;
    static const int counts[] = {1, 2, 3, 7};
    svo_volume vols[4];
    svo_gen_stats st[4];
    for (int i = 0; i < 4; i++) {
        o.threads = counts[i];
        if (!gen(&o, &vols[i], &st[i]))
            return;
        CHECK(st[i].threads == counts[i]);
    }
    CHECKF(vols[0].brick_count > 10 && vols[0].brick_count < st[0].bricks_total,
           "%zu of %llu bricks: pick a case with some empty bricks", vols[0].brick_count,
           (unsigned long long)st[0].bricks_total);
    for (int i = 1; i < 4; i++) {
        CHECKF(same_volume(&vols[0], &vols[i]), "%d threads differ from 1", counts[i]);
        CHECK(st[i].active_voxels == st[0].active_voxels);
        CHECK(st[i].sum == st[0].sum && st[i].min == st[0].min && st[i].max == st[0].max);
    }
    /* Stats against the volume's own (independent) computation. */
    svo_volume_stats vs;
    svo_volume_stats_compute(&vols[0], &vs);
    CHECK(vs.active_voxels == st[0].active_voxels);
    CHECK(st[0].voxels == 61ull * 45 * 50);
    CHECK(st[0].empty_voxels + st[0].active_voxels == st[0].voxels);
    CHECK(vs.min == st[0].min && vs.max == st[0].max);
    CHECKF(fabs(vs.mean - st[0].mean) <= 1e-9 * fabs(vs.mean), "mean %.17g vs %.17g", vs.mean,
           st[0].mean);
    CHECK(st[0].bricks == vols[0].brick_count);
    CHECK(st[0].evaluations == st[0].voxels * 8);
    for (int i = 0; i < 4; i++)
        svo_volume_free(&vols[i]);
}

/* Every voxel of the grid against the double reference: stored iff above the threshold;
 * exactly the reference's value when v came from the reference path. */
static void check_against_reference(const svo_gen_options *o, int reference, const svo_volume *v)
{
    double thr = threshold_of(o);
    svo_noise n;
    svo_noise_init(&n, o->seed);
    int oct = o->octaves ? o->octaves : SVO_GEN_DEFAULT_OCTAVES;
    double p = o->persistence ? o->persistence : 1.0, s = o->scale ? o->scale : 0.0015;
    double lo = o->low, hi = o->high;
    if (lo == 0 && hi == 0)
        lo = -70, hi = 400;
    double tol = 1e-5 * (hi - lo);
    long bad_stored = 0, bad_empty = 0, bad_value = 0, jumps = 0, ambiguous = 0, n_vox = 0;
    for (int k = 0; k < o->dims[2]; k++)
        for (int j = 0; j < o->dims[1]; j++)
            for (int i = 0; i < o->dims[0]; i++) {
                double ref = svo_noise_scaled_octave(&n, oct, p, s, lo, hi, i + o->offset[0],
                                                     j + o->offset[1], k + o->offset[2]);
                float got = svo_volume_get(v, i, j, k);
                n_vox++;
                if (got != 0.0f && !((double)got > thr))
                    bad_stored++;
                if (reference) {
                    float want = (double)(float)ref > thr ? (float)ref : 0.0f;
                    bad_value += got != want;
                    continue;
                }
                if (fabs(ref - thr) <= 1e-3 * (hi - lo)) {
                    ambiguous++;
                    continue;
                }
                if (ref > thr) {
                    if (got == 0.0f)
                        bad_empty++;
                    else if (fabs(got - ref) > tol)
                        jumps += fabs(got - ref) <= 1e-3 * (hi - lo) ? 1 : 1000000;
                } else if (got != 0.0f) {
                    bad_stored++;
                }
            }
    CHECKF(bad_stored == 0, "%ld voxels stored at or below the threshold %g", bad_stored, thr);
    CHECKF(bad_empty == 0, "%ld voxels above the threshold are empty", bad_empty);
    CHECKF(bad_value == 0, "%ld reference-path voxels differ from the reference", bad_value);
    CHECKF(jumps * 1000 < n_vox, "%ld voxels off the reference by > 1e-5 of the range", jumps);
    CHECKF(ambiguous * 20 < n_vox, "%ld of %ld voxels within 1e-3 of the threshold", ambiguous,
           n_vox);
}

static void test_threshold(void)
{
    svo_gen_options o = thesis(40, 33, 24);
    o.offset[0] = 100.5;
    o.offset[1] = -37.0;
    o.offset[2] = 12.25;
    svo_volume v;
    svo_gen_stats st;
    for (int ref = 0; ref < 2; ref++) {
        svo_gen_knobs k = {0};
        k.reference = ref;
        if (!gen_knobs(&o, &k, &v, &st))
            return;
        CHECKF(st.active_voxels > 0 && st.empty_voxels > 0, "%llu active: not a useful case",
               (unsigned long long)st.active_voxels);
        CHECK(st.min > SVO_GEN_DEFAULT_THRESHOLD);
        check_against_reference(&o, ref, &v);
        svo_volume_free(&v);
    }
    /* Threshold 0 asked for: every positive voxel kept (thesis values are all > 0 here). */
    o = thesis(16, 16, 16);
    o.threshold = 0.0;
    o.threshold_set = 1;
    if (gen(&o, &v, &st)) {
        CHECK(st.active_voxels == 16 * 16 * 16 && v.brick_count == 8);
        check_against_reference(&o, 0, &v);
        svo_volume_free(&v);
    }
    /* A different range, persistence and octave count. */
    o = thesis(30, 17, 21);
    o.octaves = 4;
    o.persistence = 0.5;
    o.scale = 0.05;
    o.low = -1.0;
    o.high = 1.0;
    o.threshold = 0.1;
    if (gen(&o, &v, &st)) {
        CHECK(st.active_voxels > 0 && st.empty_voxels > 0);
        check_against_reference(&o, 0, &v);
        svo_volume_free(&v);
    }
}

static void test_odd_dims(void)
{
    svo_gen_options o = thesis(37, 20, 9);
    o.threshold = 0.0; /* every voxel inside dims is stored */
    o.threshold_set = 1;
    o.voxel_size[0] = 0.5;
    o.voxel_size[1] = 0.25;
    o.voxel_size[2] = 2.0;
    svo_volume v;
    svo_gen_stats st;
    if (!gen(&o, &v, &st))
        return;
    CHECK(v.dims[0] == 37 && v.dims[1] == 20 && v.dims[2] == 9);
    CHECK(st.bricks_total == 5 * 3 * 2 && v.brick_count == 30);
    CHECK(st.active_voxels == 37 * 20 * 9);
    double vs[3];
    svo_volume_voxel_size(&v, vs);
    CHECK(vs[0] == 0.5 && vs[1] == 0.25 && vs[2] == 2.0);
    long outside_nonzero = 0, inside_zero = 0, order_bad = 0;
    for (size_t b = 0; b < v.brick_count; b++) {
        const int32_t *c = v.brick_coords + 3 * b;
        if (b > 0 && svo_volume_brick_key(&v, c) <= svo_volume_brick_key(&v, c - 3))
            order_bad++;
        const float *val = v.brick_values + SVO_BRICK_VOXELS * b;
        for (int z = 0; z < 8; z++)
            for (int y = 0; y < 8; y++)
                for (int x = 0; x < 8; x++) {
                    int gx = c[0] * 8 + x, gy = c[1] * 8 + y, gz = c[2] * 8 + z;
                    float f = val[x + 8 * (y + 8 * z)];
                    int inside = gx < 37 && gy < 20 && gz < 9;
                    if (!inside && f != 0.0f)
                        outside_nonzero++;
                    if (inside && !(f > 0.0f))
                        inside_zero++;
                }
    }
    CHECK(order_bad == 0);
    CHECKF(outside_nonzero == 0, "%ld voxels outside dims are not 0", outside_nonzero);
    CHECK(inside_zero == 0);
    check_against_reference(&o, 0, &v);
    svo_volume_free(&v);

    /* 1x1x1 and a long thin row. */
    o = thesis(1, 1, 1);
    o.threshold = 0.0;
    o.threshold_set = 1;
    if (gen(&o, &v, &st)) {
        CHECK(v.brick_count == 1 && st.active_voxels == 1);
        svo_volume_free(&v);
    }
    o = thesis(1000, 1, 3);
    o.threads = 3;
    if (gen(&o, &v, &st)) {
        check_against_reference(&o, 0, &v);
        svo_volume_free(&v);
    }
}

static void test_seeds(void)
{
    svo_gen_options o = thesis(24, 24, 24);
    o.threshold = 150.0;
    svo_volume a, b, c;
    o.seed = 5;
    if (!gen(&o, &a, NULL))
        return;
    o.threads = 3;
    if (!gen(&o, &b, NULL))
        return;
    CHECK(same_volume(&a, &b));
    o.seed = 6;
    if (!gen(&o, &c, NULL))
        return;
    CHECK(!same_volume(&a, &c));
    check_against_reference(&o, 0, &c);
    svo_volume_free(&c);
    /* Seed 0 is Perlin's table: the reference with the unshuffled table. */
    o.seed = 0;
    if (gen(&o, &c, NULL)) {
        CHECK(!same_volume(&a, &c));
        check_against_reference(&o, 0, &c);
        svo_noise n;
        svo_noise_init(&n, 0);
        CHECK(memcmp(n.perm, svo_noise_perlin_table, 256) == 0);
        svo_volume_free(&c);
    }
    svo_volume_free(&a);
    svo_volume_free(&b);
}

static void test_errors(void)
{
    svo_error err;
    svo_gen_options o = thesis(8, 8, 8), r;
    svo_volume v = {0};

    o.threshold = -1.0;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG && strstr(err.message, "threshold"));
    CHECK(svo_gen_volume(&o, &v, NULL, &err) == SVO_ERR_ARG && v.brick_count == 0);
    o.threshold = NAN;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG);
    o = thesis(8, 8, 8);
    o.octaves = -1;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG && strstr(err.message, "octaves"));
    o = thesis(0, 8, 8);
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG && strstr(err.message, "dims"));
    o = thesis(8, 8, SVO_MAX_DIM + 1);
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG);
    o = thesis(8, 8, 8);
    o.low = 5;
    o.high = 5;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG && strstr(err.message, "low"));
    o = thesis(8, 8, 8);
    o.offset[1] = 1e9;
    o.octaves = 30;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG && strstr(err.message, "lattice"));
    o = thesis(8, 8, 8);
    o.threads = -2;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG);
    o.threads = 0;
    o.voxel_size[0] = 1;
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_ERR_ARG && strstr(err.message, "voxel"));

    /* Defaults filled in. */
    o = thesis(8, 8, 8);
    CHECK(svo_gen_options_resolve(&o, &r, &err) == SVO_OK);
    CHECK(r.octaves == 8 && r.persistence == 1.0 && r.scale == 0.0015 && r.low == -70.0 &&
          r.high == 400.0 && r.threshold == 230.0 && r.threshold_set && r.threads >= 1 &&
          r.voxel_size[2] == 1.0 && r.max_bytes == SVO_GEN_DEFAULT_MAX_BYTES);

    /* Too big: all bricks non-empty with threshold 0, refused up front naming the bytes. */
    o = thesis(4096, 4096, 4096);
    o.threshold = 0.0;
    o.threshold_set = 1;
    double t = 0;
    (void)t;
    CHECK(svo_gen_volume(&o, &v, NULL, &err) == SVO_ERR_LIMIT && strstr(err.message, "bytes"));
    CHECK(v.brick_count == 0 && v.brick_values == NULL);
    /* Worst case over the limit but sparse: the estimate lets it through. */
    o = thesis(8192, 16, 16);
    o.threshold = 300.0;
    o.max_bytes = 1u << 20; /* worst case 4 MiB */
    svo_gen_stats st;
    svo_status s = svo_gen_volume(&o, &v, &st, &err);
    CHECKF(s == SVO_OK, "sparse request refused: %s", err.message);
    if (s == SVO_OK) {
        CHECK(st.bricks * (SVO_BRICK_VOXELS * 4 + 12) <= o.max_bytes);
        svo_volume_free(&v);
    }
    /* And a dense one over a small limit. */
    o.threshold = 0.0;
    o.threshold_set = 1;
    CHECK(svo_gen_volume(&o, &v, &st, &err) == SVO_ERR_LIMIT);
}

static int progress_calls;
static double progress_last;
static void on_progress(double f, void *user)
{
    (void)user;
    CHECK(f >= progress_last && f <= 1.0);
    progress_last = f;
    progress_calls++;
}

static void test_progress(void)
{
    svo_gen_options o = thesis(20, 20, 20);
    o.progress = on_progress;
    o.threads = 2;
    svo_volume v;
    if (gen(&o, &v, NULL)) {
        CHECK(progress_calls == 9 && progress_last == 1.0);
        svo_volume_free(&v);
    }
}

/* Zero means default, threshold included; threshold_set asks for a literal 0; a resolved
 * struct resolves to itself; the old spelling (every default written out) still works. */
static void test_zero_defaults(void)
{
    svo_error err = {0};
    svo_gen_options zero = thesis(24, 24, 24), r, rr;
    CHECKF(svo_gen_options_resolve(&zero, &r, &err) == SVO_OK, "%s", err.message);
    CHECK(r.threshold == SVO_GEN_DEFAULT_THRESHOLD && r.threshold_set);
    CHECKF(svo_gen_options_resolve(&r, &rr, &err) == SVO_OK, "%s", err.message);
    CHECK(rr.threshold == r.threshold && rr.threshold_set && rr.octaves == r.octaves &&
          rr.persistence == r.persistence && rr.scale == r.scale && rr.low == r.low &&
          rr.high == r.high && rr.threads == r.threads && rr.max_bytes == r.max_bytes &&
          memcmp(rr.voxel_size, r.voxel_size, sizeof r.voxel_size) == 0);

    svo_gen_options old = thesis(24, 24, 24);
    old.threshold = SVO_GEN_DEFAULT_THRESHOLD;
    old.octaves = SVO_GEN_DEFAULT_OCTAVES;
    old.persistence = SVO_GEN_DEFAULT_PERSISTENCE;
    old.scale = SVO_GEN_DEFAULT_SCALE;
    old.low = SVO_GEN_DEFAULT_LOW;
    old.high = SVO_GEN_DEFAULT_HIGH;
    svo_volume a, b, c, d;
    svo_gen_stats sa, sb;
    if (!gen(&zero, &a, &sa))
        return;
    if (gen(&old, &b, &sb)) {
        CHECK(same_volume(&a, &b) && sa.active_voxels == sb.active_voxels);
        svo_volume_free(&b);
    }
    if (gen(&r, &b, NULL)) {
        CHECK(same_volume(&a, &b));
        svo_volume_free(&b);
    }
    CHECKF(sa.active_voxels > 0 && sa.empty_voxels > 0, "%llu active: not a useful case",
           (unsigned long long)sa.active_voxels);

    /* A literal 0 keeps every voxel here (all > 0); 150 is 150 with or without the flag. */
    svo_gen_options lit = zero;
    lit.threshold_set = 1;
    if (gen(&lit, &b, &sb)) {
        CHECK(sb.active_voxels == sb.voxels && sb.active_voxels > sa.active_voxels);
        svo_volume_free(&b);
    }
    lit.threshold = 150.0;
    zero.threshold = 150.0;
    if (gen(&lit, &c, NULL) && gen(&zero, &d, NULL)) {
        CHECK(same_volume(&c, &d) && !same_volume(&a, &c));
        svo_volume_free(&c);
        svo_volume_free(&d);
    }
    lit.threshold = -1.0;
    CHECK(svo_gen_options_resolve(&lit, &r, &err) == SVO_ERR_ARG && strstr(err.message, "threshold"));
    svo_volume_free(&a);
}

/* A generated volume survives svo_volume_write / svo_volume_read unchanged. */
static void test_roundtrip(void)
{
    svo_gen_options o = thesis(29, 31, 17);
    o.threshold = 200.0;
    svo_volume v, back = {0};
    svo_error err = {0};
    if (!gen(&o, &v, NULL))
        return;
    const char *path = svo_test_path("gen.svol");
    CHECKF(svo_volume_write(path, &v, NULL, &err) == SVO_OK, "%s", err.message);
    CHECKF(svo_volume_read(path, NULL, &back, NULL, &err) == SVO_OK, "%s", err.message);
    CHECK(same_volume(&v, &back));
    svo_volume_free(&v);
    svo_volume_free(&back);
}

/* test_gen --read FILE X Y Z ACTIVE: used by test_gen_cli.sh to read svo-gen's output. */
static int read_mode(char **argv)
{
    svo_volume v = {0};
    svo_error err = {0};
    if (svo_volume_read(argv[2], NULL, &v, NULL, &err) != SVO_OK) {
        printf("%s\n", err.message);
        return 1;
    }
    svo_volume_stats st;
    svo_volume_stats_compute(&v, &st);
    int ok = v.dims[0] == atoi(argv[3]) && v.dims[1] == atoi(argv[4]) &&
             v.dims[2] == atoi(argv[5]) && st.active_voxels == strtoull(argv[6], NULL, 10);
    printf("%s: %dx%dx%d, %llu active\n", argv[2], (int)v.dims[0], (int)v.dims[1],
           (int)v.dims[2], (unsigned long long)st.active_voxels);
    svo_volume_free(&v);
    return ok ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc == 7 && strcmp(argv[1], "--read") == 0)
        return read_mode(argv);
    test_roundtrip();
    test_threads();
    test_threshold();
    test_odd_dims();
    test_seeds();
    test_errors();
    test_progress();
    test_zero_defaults();
    return svo_test_finish("test_gen");
}
