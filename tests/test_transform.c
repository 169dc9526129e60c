/* test_transform.c - svo_transform's decomposition of index_to_world against transforms the
 * test builds itself (Rodrigues' formula times diag(s), a half turn as 2 n n^T - I, mirrors,
 * shears), its usability rule, and the .svol and .svo readers refusing a near-singular
 * transform in a written file whose header is patched (CRC recomputed with zlib). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "formats_fixture.h"
#include "svo_build.h"
#include "svo_packed.h"
#include "svo_transform.h"
#include "svo_volume.h"
#include "testutil.h"

static const double PI = 3.14159265358979323846;

static void normalize(double v[3])
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int a = 0; a < 3; a++)
        v[a] /= n;
}

/* R = I + sin(t) K + (1 - cos(t)) K^2, K the cross-product matrix of unit n. */
static void rodrigues(const double n[3], double radians, double R[3][3])
{
    const double K[3][3] = {{0, -n[2], n[1]}, {n[2], 0, -n[0]}, {-n[1], n[0], 0}};
    double s = sin(radians), c = 1.0 - cos(radians);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double k2 = 0.0;
            for (int l = 0; l < 3; l++)
                k2 += K[i][l] * K[l][j];
            R[i][j] = (i == j) + s * K[i][j] + c * k2;
        }
}

/* The half turn about unit n, exactly symmetric: 2 n n^T - I. */
static void half_turn(const double n[3], double R[3][3])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            R[i][j] = 2.0 * (n[i] * n[j]) - (i == j);
}

/* Rows of [L diag(s) | t]. */
static void compose(const double L[3][3], const double s[3], const double t[3], double m[12])
{
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++)
            m[4 * r + c] = L[r][c] * s[c];
        m[4 * r + 3] = t[r];
    }
}

static double max_diff3(const double a[3], const double b[3], double sign)
{
    double d = 0.0;
    for (int i = 0; i < 3; i++)
        d = fmax(d, fabs(a[i] - sign * b[i]));
    return d;
}

static double max_rel3(const double a[3], const double b[3])
{
    double d = 0.0;
    for (int i = 0; i < 3; i++)
        d = fmax(d, fabs(a[i] - b[i]) / fabs(b[i]));
    return d;
}

/* Decomposes [R diag(s) | t] and compares with what it was built from. either_sign: a half
 * turn, where n and -n are the same rotation. */
static void expect_rotation(const char *what, const double R[3][3], const double s[3], const double t[3],
                            const double axis[3], double degrees, int either_sign)
{
    double m[12];
    compose(R, s, t, m);
    svo_transform_parts tp;
    svo_error err = {0};
    CHECKF(svo_transform_decompose(m, &tp, &err) == SVO_OK, "%s: %s", what, err.message);
    CHECKF(tp.scaled_rotation && !tp.mirrored && !tp.sheared, "%s: scaled %d mirrored %d sheared %d", what,
           tp.scaled_rotation, tp.mirrored, tp.sheared);
    CHECKF(max_rel3(tp.voxel_size, s) <= 1e-12, "%s: voxel size %.17g %.17g %.17g", what, tp.voxel_size[0],
           tp.voxel_size[1], tp.voxel_size[2]);
    CHECKF(memcmp(tp.translation, t, sizeof tp.translation) == 0, "%s: translation", what);
    CHECKF(fabs(tp.degrees - degrees) <= 1e-12, "%s: %.17g degrees, want %.17g", what, tp.degrees, degrees);
    double d = max_diff3(tp.axis, axis, 1.0);
    if (either_sign)
        d = fmin(d, max_diff3(tp.axis, axis, -1.0));
    CHECKF(d <= 1e-12, "%s: axis (%.17g, %.17g, %.17g) off by %g", what, tp.axis[0], tp.axis[1], tp.axis[2], d);
}

static void test_identity_and_diagonal(void)
{
    static const double I[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const double one[3] = {1, 1, 1}, zero[3] = {0, 0, 0}, x[3] = {1, 0, 0};
    expect_rotation("identity", I, one, zero, x, 0.0, 0);
    const double s[3] = {0.01, 0.02, 0.01}, t[3] = {1000, -250, 77};
    expect_rotation("diag(0.01, 0.02, 0.01)", I, s, t, x, 0.0, 0);
    double m[12];
    compose(I, s, t, m);
    svo_transform_parts tp;
    CHECK(svo_transform_decompose(m, &tp, NULL) == SVO_OK);
    /* A diagonal A is what svo-gen writes: its sizes and angle are exact, not merely close. */
    CHECK(tp.degrees == 0.0 && memcmp(tp.voxel_size, s, sizeof s) == 0);
    char note[128] = "x";
    svo_transform_note(&tp, note, sizeof note);
    CHECKF(note[0] == '\0', "note \"%s\"", note);
}

static void test_known_rotations(void)
{
    const double s[3] = {0.01, 0.02, 0.01}, t[3] = {1000, -250, 77};
    const double y[3] = {0, 1, 0};
    double R[3][3];
    rodrigues(y, PI / 4, R);
    expect_rotation("45 deg about y", R, s, t, y, 45.0, 0);
    double n[3] = {1, -2, 3};
    normalize(n);
    rodrigues(n, 2.0, R);
    expect_rotation("2 rad about (1,-2,3)", R, s, t, n, 2.0 * 180.0 / PI, 0);
    /* Near 0 the axis is only as good as the angle is large; the angle stays exact. */
    static const double small[] = {1e-3, 1e-6, 1e-9};
    for (int i = 0; i < 3; i++) {
        rodrigues(n, small[i] * PI / 180.0, R);
        double m[12];
        compose(R, s, t, m);
        svo_transform_parts tp;
        CHECK(svo_transform_decompose(m, &tp, NULL) == SVO_OK && tp.scaled_rotation);
        CHECKF(fabs(tp.degrees - small[i]) <= 1e-12, "%g deg: got %.17g", small[i], tp.degrees);
        double rv = tp.degrees * PI / 180.0, want = small[i] * PI / 180.0, d = 0.0;
        for (int a = 0; a < 3; a++)
            d = fmax(d, fabs(tp.axis[a] * rv - n[a] * want));
        CHECKF(d <= 1e-15, "%g deg: rotation vector off by %g", small[i], d);
    }
    /* Near and at 180 degrees: the diagonal, not the trace, carries the axis. */
    rodrigues(n, (180.0 - 1e-6) * PI / 180.0, R);
    expect_rotation("180 - 1e-6 deg", R, s, t, n, 180.0 - 1e-6, 0);
    rodrigues(n, PI, R);
    expect_rotation("pi by Rodrigues (sin pi is not 0)", R, s, t, n, 180.0, 1);
    double diag[3] = {1, 1, 1};
    normalize(diag);
    half_turn(diag, R);
    expect_rotation("half turn about (1,1,1)", R, s, t, diag, 180.0, 1);
    const double flipped[3] = {-n[0], -n[1], -n[2]};
    half_turn(flipped, R);
    double m[12];
    compose(R, s, t, m);
    svo_transform_parts tp;
    CHECK(svo_transform_decompose(m, &tp, NULL) == SVO_OK);
    /* n and -n give the same half turn: the axis reported is the one with its largest
     * component (here z, 3/sqrt(14)) positive. */
    CHECKF(tp.degrees == 180.0 && max_diff3(tp.axis, n, 1.0) <= 1e-12, "half turn about -n: %.17g deg, "
           "axis (%.17g, %.17g, %.17g)", tp.degrees, tp.axis[0], tp.axis[1], tp.axis[2]);
}

static void test_random_rotations(void)
{
    long before = svo_test_failures;
    for (int i = 0; i < 5000 && svo_test_failures - before < 5; i++) {
        double n[3];
        do {
            for (int a = 0; a < 3; a++)
                n[a] = 2.0 * svo_test_rnd() - 1.0;
        } while (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] < 0.01 || n[0] * n[0] + n[1] * n[1] + n[2] * n[2] > 1.0);
        normalize(n);
        double degrees = 0.5 + 179.0 * svo_test_rnd(), s[3], t[3], R[3][3];
        for (int a = 0; a < 3; a++) {
            s[a] = pow(10.0, 12.0 * svo_test_rnd() - 6.0); /* 1e-6 .. 1e6 */
            t[a] = 1e4 * (2.0 * svo_test_rnd() - 1.0);
        }
        rodrigues(n, degrees * PI / 180.0, R);
        char what[64];
        snprintf(what, sizeof what, "random rotation %d", i);
        expect_rotation(what, R, s, t, n, degrees, 0);
    }
}

static svo_transform_parts parts_of(const double L[3][3], const double s[3])
{
    const double t[3] = {1, 2, 3};
    double m[12];
    compose(L, s, t, m);
    svo_transform_parts tp;
    memset(&tp, 0, sizeof tp);
    svo_error err = {0};
    CHECKF(svo_transform_decompose(m, &tp, &err) == SVO_OK, "%s", err.message);
    return tp;
}

static void expect_note(const svo_transform_parts *tp, const char *want)
{
    char note[128];
    svo_transform_note(tp, note, sizeof note);
    CHECKF(strcmp(note, want) == 0, "note \"%s\", want \"%s\"", note, want);
}

static void test_mirrors_and_shears(void)
{
    const double s[3] = {0.5, 2, 4};
    static const double mirror_y[3][3] = {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}};
    svo_transform_parts tp = parts_of(mirror_y, s);
    CHECK(tp.mirrored && !tp.sheared && !tp.scaled_rotation && tp.degrees == 0.0);
    CHECK(max_rel3(tp.voxel_size, s) == 0.0);
    expect_note(&tp, "mirrored");
    /* A rotation times a mirror is still mirrored. */
    double n[3] = {3, 1, -2}, R[3][3], RM[3][3];
    normalize(n);
    rodrigues(n, 1.0, R);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            RM[i][j] = R[i][j] * (j == 2 ? -1.0 : 1.0);
    tp = parts_of(RM, s);
    CHECK(tp.mirrored && !tp.sheared && !tp.scaled_rotation);
    double m[12];
    const double zero[3] = {0, 0, 0};
    compose(RM, s, zero, m);
    CHECKF(fabs(svo_transform_relative_det(m) + 1.0) <= 1e-15, "relative det of a mirror: %.17g",
           svo_transform_relative_det(m));

    /* Columns (1,0,0) and (0.2,1,0) meet at acos(0.2 / sqrt(1.04)) = 78.69 degrees. */
    static const double shear[3][3] = {{1, 0.2, 0}, {0, 1, 0}, {0, 0, 1}};
    const double one[3] = {1, 1, 1};
    tp = parts_of(shear, one);
    double want = acos(0.2 / sqrt(1.04)) * 180.0 / PI;
    CHECK(tp.sheared && !tp.mirrored && !tp.scaled_rotation);
    CHECK(tp.shear_columns[0] == 0 && tp.shear_columns[1] == 1);
    CHECKF(fabs(tp.shear_degrees - want) <= 1e-12, "shear %.17g, want %.17g", tp.shear_degrees, want);
    CHECKF(fabs(tp.voxel_size[1] - sqrt(1.04)) <= 1e-15, "sheared column's length %.17g", tp.voxel_size[1]);
    expect_note(&tp, "sheared (columns 0,1 at 78.7 deg)");
    static const double both[3][3] = {{1, 0.2, 0}, {0, 1, 0}, {0, 0, -1}};
    tp = parts_of(both, one);
    CHECK(tp.sheared && tp.mirrored && !tp.scaled_rotation);
    expect_note(&tp, "mirrored, sheared (columns 0,1 at 78.7 deg)");
    /* The worst pair is named: columns 1 and 2 at 119.8 degrees beat 0 and 1 at 84.3. */
    static const double worst[3][3] = {{1, 0.1, 0}, {0, 1, -0.5}, {0, 0, 0.8660254037844386}};
    tp = parts_of(worst, one);
    CHECK(tp.shear_columns[0] == 1 && tp.shear_columns[1] == 2);
    /* Tolerance: a cosine of 1e-10 between columns is orthogonal; 1e-8 is sheared, and the
     * note does not round its angle (90 - 1e-8 rad = 89.999999427 deg) to 90. */
    static const double tiny[3][3] = {{1, 1e-10, 0}, {0, 1, 0}, {0, 0, 1}};
    tp = parts_of(tiny, one);
    CHECK(tp.scaled_rotation && !tp.sheared);
    static const double small[3][3] = {{1, 1e-8, 0}, {0, 1, 0}, {0, 0, 1}};
    tp = parts_of(small, one);
    CHECK(tp.sheared && !tp.scaled_rotation);
    char note[128];
    svo_transform_note(&tp, note, sizeof note);
    CHECKF(strstr(note, "at 89.999999427 deg") != NULL, "note \"%s\"", note);
    char cut[10];
    svo_transform_note(&tp, cut, sizeof cut);
    CHECKF(strlen(cut) == sizeof cut - 1 && strncmp(cut, note, sizeof cut - 1) == 0, "cut note \"%s\"", cut);
}

static void set_columns(double m[12], const double c0[3], const double c1[3], const double c2[3], double k)
{
    memset(m, 0, 12 * sizeof *m);
    for (int r = 0; r < 3; r++) {
        m[4 * r + 0] = k * c0[r];
        m[4 * r + 1] = k * c1[r];
        m[4 * r + 2] = k * c2[r];
        m[4 * r + 3] = 5.0 * r;
    }
}

static void test_usability(void)
{
    const double e0[3] = {1, 0, 0}, e1[3] = {0, 1, 0}, e2[3] = {0, 0, 1};
    const double almost_e0[3] = {1, 0, 1e-13}, barely[3] = {1, 0, 1e-11};
    double m[12];
    svo_error err = {0};
    /* Scale-free: cells of 1e-120 or 1e120 are fine (det A under- or overflows double). */
    static const double scales[] = {1e-120, 1e-6, 1.0, 1e6, 1e120};
    for (int i = 0; i < 5; i++) {
        set_columns(m, e0, e1, e2, scales[i]);
        CHECKF(svo_transform_check(m, &err) == SVO_OK, "scale %g: %s", scales[i], err.message);
        CHECKF(svo_transform_relative_det(m) == 1.0, "scale %g: relative det %.17g", scales[i],
               svo_transform_relative_det(m));
        set_columns(m, e0, e1, almost_e0, scales[i]);
        memset(&err, 0, sizeof err);
        CHECKF(svo_transform_check(m, &err) == SVO_ERR_ARG && err.status == SVO_ERR_ARG &&
                   strncmp(err.message, "transform is singular (", 23) == 0,
               "scale %g, relative det 1e-13: %d \"%s\"", scales[i], (int)err.status, err.message);
        set_columns(m, e0, e1, barely, scales[i]);
        CHECKF(svo_transform_check(m, &err) == SVO_OK, "scale %g, relative det 1e-11: %s", scales[i], err.message);
    }
    set_columns(m, e0, e1, e2, 1.0);
    m[5] = 0.0; /* column 1 is zero */
    CHECK(svo_transform_check(m, &err) == SVO_ERR_ARG && strstr(err.message, "singular"));
    memset(m, 0, sizeof m);
    CHECK(svo_transform_check(m, &err) == SVO_ERR_ARG && strstr(err.message, "singular"));
    set_columns(m, e0, e1, e2, 1.0);
    m[5] = NAN;
    CHECK(svo_transform_check(m, &err) == SVO_ERR_ARG && strcmp(err.message, "transform entry 5 is not finite") == 0);
    CHECK(isnan(svo_transform_relative_det(m)));
    m[5] = 1.0;
    m[11] = INFINITY; /* the translation counts too */
    CHECK(svo_transform_check(m, &err) == SVO_ERR_ARG && strstr(err.message, "entry 11"));
    CHECK(svo_transform_check(m, NULL) == SVO_ERR_ARG);
    /* A failed decomposition leaves *out as it was. */
    svo_transform_parts tp, before;
    memset(&tp, 0xAB, sizeof tp);
    before = tp;
    CHECK(svo_transform_decompose(m, &tp, &err) == SVO_ERR_ARG && memcmp(&tp, &before, sizeof tp) == 0);
}

/* Rewrites the 12 doubles at xform_at, fixes the header CRC and writes the file anew. */
static void patch_transform(const char *path, const unsigned char *good, size_t n, size_t xform_at,
                            size_t header_size, const double m[12])
{
    unsigned char *b = malloc(n);
    memcpy(b, good, n);
    for (int i = 0; i < 12; i++)
        fx_put_f64(b + xform_at + 8 * i, m[i]);
    fx_fix_crc(b, header_size);
    CHECKF(fx_write_file(path, b, n) == 0, "cannot write %s", path);
    free(b);
}

/* A small volume with one brick of smoke, as a .svol and as a .svo. */
static void write_fixtures(const char *svol, const char *svo)
{
    svo_volume v = {0};
    svo_packed p = {0};
    svo_error err = {0};
    const int32_t dims[3] = {8, 8, 8}, at[3] = {0, 0, 0};
    float vals[SVO_BRICK_VOXELS] = {0};
    for (int i = 0; i < SVO_BRICK_VOXELS; i += 3)
        vals[i] = 1.0f + (float)(i % 7);
    CHECK(svo_volume_init(&v, dims, &err) == SVO_OK && svo_volume_add_brick(&v, at, vals, &err) == SVO_OK);
    CHECKF(svo_volume_write(svol, &v, NULL, &err) == SVO_OK, "%s", err.message);
    CHECKF(svo_build(&v, NULL, &p, NULL, &err) == SVO_OK, "%s", err.message);
    CHECKF(svo_packed_write(svo, &p, NULL, &err) == SVO_OK, "%s", err.message);
    svo_packed_free(&p);
    svo_volume_free(&v);
}

static svo_status read_any(int packed, const char *path, svo_error *err)
{
    if (packed) {
        svo_packed p = {0};
        svo_status st = svo_packed_read(path, NULL, &p, NULL, err);
        svo_packed_free(&p);
        return st;
    }
    svo_volume v = {0};
    svo_status st = svo_volume_read(path, NULL, &v, NULL, err);
    svo_volume_free(&v);
    return st;
}

static void test_readers_refuse_near_singular(void)
{
    const char *svol = svo_test_path("t.svol"), *svo = svo_test_path("t.svo");
    write_fixtures(svol, svo);
    const double e0[3] = {1, 0, 0}, e1[3] = {0, 1, 0}, almost_e0[3] = {1, 0, 1e-13}, barely[3] = {1, 0, 1e-11};
    for (int packed = 0; packed < 2; packed++) {
        const char *src = packed ? svo : svol;
        size_t n = 0;
        unsigned char *good = svo_test_read_file(src, &n);
        CHECKF(good != NULL, "cannot read %s", src);
        if (!good)
            continue;
        size_t xform_at = packed ? SVOP_XFORM : SVOL_XFORM, header = packed ? SVOP_HEADER : SVOL_HEADER;
        const char *path = svo_test_path(packed ? "patched.svo" : "patched.svol");
        char needle[64];
        snprintf(needle, sizeof needle, "byte %zu: transform is singular (", xform_at);
        double m[12];
        /* 0.01-sized voxels: det A is 1e-19, which a test for exactly 0 lets through. */
        set_columns(m, e0, e1, almost_e0, 0.01);
        patch_transform(path, good, n, xform_at, header, m);
        svo_error err = {0};
        CHECK_ERR(read_any(packed, path, &err), err, SVO_ERR_FORMAT, path, needle);
        set_columns(m, e0, e1, barely, 0.01);
        patch_transform(path, good, n, xform_at, header, m);
        memset(&err, 0, sizeof err);
        CHECKF(read_any(packed, path, &err) == SVO_OK, "%s, relative det 1e-11: %s", path, err.message);
        free(good);
    }
}

int main(void)
{
    svo_test_rnd_seed(0x9e3779b97f4a7c15ull); /* the seed the random rotations were drawn with */
    test_identity_and_diagonal();
    test_known_rotations();
    test_random_rotations();
    test_mirrors_and_shears();
    test_usability();
    test_readers_refuse_near_singular();
    return svo_test_finish("formats_transform");
}
