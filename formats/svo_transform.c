/* Index-to-world transforms: whether one is usable, and its voxel size, rotation and
 * translation (svo_transform.h). */
#include "svo_transform.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const double DEGREES_PER_RADIAN = 180.0 / 3.14159265358979323846;

/* Column a of A over its length, which it returns; hypot, so that a column of huge entries
 * does not overflow on the way to its length. A zero column stays zero. */
static double unit_column(const double m[12], int a, double u[3])
{
    double s = hypot(hypot(m[a], m[4 + a]), m[8 + a]);
    for (int r = 0; r < 3; r++)
        u[r] = s > 0.0 ? m[4 * r + a] / s : 0.0;
    return s;
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* u[0] . (u[1] x u[2]): the determinant of the matrix whose columns are u[0..2]. */
static double det_of_columns(const double u[3][3])
{
    double cross[3] = {u[1][1] * u[2][2] - u[1][2] * u[2][1], u[1][2] * u[2][0] - u[1][0] * u[2][2],
                       u[1][0] * u[2][1] - u[1][1] * u[2][0]};
    return dot3(u[0], cross);
}

double svo_transform_relative_det(const double m[12])
{
    for (int r = 0; r < 3; r++)
        for (int a = 0; a < 3; a++)
            if (!isfinite(m[4 * r + a]))
                return NAN;
    double u[3][3];
    for (int a = 0; a < 3; a++)
        unit_column(m, a, u[a]);
    return det_of_columns(u);
}

svo_status svo_transform_check(const double m[12], svo_error *err)
{
    for (int i = 0; i < 12; i++)
        if (!isfinite(m[i]))
            return svo_error_set(err, SVO_ERR_ARG, "transform entry %d is not finite", i);
    double d = svo_transform_relative_det(m);
    if (!(fabs(d) > SVO_TRANSFORM_SINGULAR))
        return svo_error_set(err, SVO_ERR_ARG,
                             "transform is singular (det A / (|A e0| |A e1| |A e2|) = %.3g; %g or "
                             "less in magnitude is refused)",
                             d, SVO_TRANSFORM_SINGULAR);
    return SVO_OK;
}

/* Unit quaternion (w, x, y, z) of rotation R, after Shepperd: the root is taken of the
 * largest of 1 + trace and 1 + 2 R_ii - trace, at least 2/3, so that neither a small angle
 * (from the trace) nor one near 180 degrees (from the diagonal) loses precision. */
static void quaternion_of(const double R[3][3], double q[4])
{
    double trace = R[0][0] + R[1][1] + R[2][2];
    int i = 0;
    if (R[1][1] > R[i][i])
        i = 1;
    if (R[2][2] > R[i][i])
        i = 2;
    if (trace >= R[i][i]) {
        double r = sqrt(1.0 + trace); /* 2 w */
        q[0] = 0.5 * r;
        q[1] = (R[2][1] - R[1][2]) / (2.0 * r);
        q[2] = (R[0][2] - R[2][0]) / (2.0 * r);
        q[3] = (R[1][0] - R[0][1]) / (2.0 * r);
        return;
    }
    int j = (i + 1) % 3, k = (i + 2) % 3;
    double r = sqrt(1.0 + R[i][i] - R[j][j] - R[k][k]); /* 2 |q_i| */
    q[1 + i] = 0.5 * r;
    q[1 + j] = (R[j][i] + R[i][j]) / (2.0 * r);
    q[1 + k] = (R[k][i] + R[i][k]) / (2.0 * r);
    q[0] = (R[k][j] - R[j][k]) / (2.0 * r);
}

/* Axis and angle (0..180 degrees) of the rotation whose columns are u[0..2]. */
static void axis_angle_of(const double u[3][3], double axis[3], double *degrees)
{
    double R[3][3], q[4];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            R[r][c] = u[c][r];
    quaternion_of(R, q);
    /* q and -q are the same rotation: w >= 0 keeps the angle in 0..180. */
    if (q[0] < 0.0)
        for (int n = 0; n < 4; n++)
            q[n] = -q[n];
    double len = hypot(hypot(q[1], q[2]), q[3]);
    *degrees = 2.0 * atan2(len, q[0]) * DEGREES_PER_RADIAN;
    if (!(len > 0.0)) {
        axis[0] = 1.0, axis[1] = 0.0, axis[2] = 0.0;
        return;
    }
    /* At exactly 180 degrees (w = 0) n and -n are the same rotation; quaternion_of then took
     * the largest component's root, so that component is positive and the choice is stable. */
    for (int a = 0; a < 3; a++)
        axis[a] = q[1 + a] / len + 0.0; /* + 0.0: no "-0" in reports */
}

/* The cosine of the pair of columns furthest from orthogonal, and which pair it is. */
static double least_orthogonal_pair(const double u[3][3], int pair[2])
{
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    double worst = 0.0;
    pair[0] = 0, pair[1] = 1;
    for (int p = 0; p < 3; p++) {
        double c = dot3(u[pairs[p][0]], u[pairs[p][1]]);
        if (fabs(c) > fabs(worst)) {
            worst = c;
            pair[0] = pairs[p][0], pair[1] = pairs[p][1];
        }
    }
    return worst;
}

svo_status svo_transform_decompose(const double m[12], svo_transform_parts *out, svo_error *err)
{
    svo_status st = svo_transform_check(m, err);
    if (st != SVO_OK)
        return st;
    svo_transform_parts tp;
    memset(&tp, 0, sizeof tp);
    double u[3][3]; /* u[a]: column a of A over its length, R's column when A = R diag(s) */
    for (int a = 0; a < 3; a++) {
        tp.voxel_size[a] = unit_column(m, a, u[a]);
        tp.translation[a] = m[4 * a + 3];
    }
    tp.mirrored = det_of_columns(u) < 0.0;
    int pair[2];
    double c = least_orthogonal_pair(u, pair);
    tp.sheared = fabs(c) > SVO_TRANSFORM_ORTHOGONAL;
    if (tp.sheared) {
        tp.shear_columns[0] = pair[0], tp.shear_columns[1] = pair[1];
        tp.shear_degrees = acos(fmax(-1.0, fmin(1.0, c))) * DEGREES_PER_RADIAN;
    }
    tp.scaled_rotation = !tp.mirrored && !tp.sheared;
    if (tp.scaled_rotation)
        axis_angle_of(u, tp.axis, &tp.degrees);
    *out = tp;
    return SVO_OK;
}

/* Significant digits that keep an angle just off 90 degrees from printing as 90. */
static int angle_digits(double degrees)
{
    double off = fabs(90.0 - degrees);
    int digits = 3;
    if (off > 0.0)
        digits += (int)fmax(0.0, floor(log10(90.0 / off)));
    return digits > 17 ? 17 : digits;
}

void svo_transform_note(const svo_transform_parts *tp, char *buf, size_t size)
{
    if (size == 0)
        return;
    buf[0] = '\0';
    int n = tp->mirrored ? snprintf(buf, size, "mirrored") : 0;
    if (tp->sheared && n >= 0 && (size_t)n < size)
        snprintf(buf + n, size - (size_t)n, "%ssheared (columns %d,%d at %.*g deg)", n ? ", " : "",
                 tp->shear_columns[0], tp->shear_columns[1], angle_digits(tp->shear_degrees),
                 tp->shear_degrees);
}
