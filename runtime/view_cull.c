/* view_cull.c - svo_view_pixel_rect: the pixels whose rays may meet the volume's box or
 * the platform's, from the boxes' corners projected (docs/viewer.md, "Empty pixels"). */
#include "view_scene.h"

#include <math.h>

/* Widens [lo, hi] (pixel coordinates, i or j) by the projection of the eye-relative scene
 * point q; 0 when q is not in front of the eye (no bound then). */
static int rect_add(const svo_scene *sc, const double q[3], double lo[2], double hi[2])
{
    double z = q[0] * sc->cam_fwd.x + q[1] * sc->cam_fwd.y + q[2] * sc->cam_fwd.z;
    double r = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    if (!(z > 1e-3 * r) || !isfinite(r))
        return 0;
    double sx = (q[0] * sc->cam_right.x + q[1] * sc->cam_right.y + q[2] * sc->cam_right.z) / z;
    double sy = (q[0] * sc->cam_up.x + q[1] * sc->cam_up.y + q[2] * sc->cam_up.z) / z;
    /* svo_camera_ray's sx = (2 i + 1 - W) / W * cam_right.w, sy = (H - 2 j - 1) / H * cam_up.w */
    double w = sc->image.x, h = sc->image.y;
    double pi = (sx / sc->cam_right.w * w + w - 1.0) / 2.0;
    double pj = (h - 1.0 - sy / sc->cam_up.w * h) / 2.0;
    lo[0] = fmin(lo[0], pi);
    hi[0] = fmax(hi[0], pi);
    lo[1] = fmin(lo[1], pj);
    hi[1] = fmax(hi[1], pj);
    return isfinite(pi) && isfinite(pj);
}

/* Widens the bounds by the 8 corners of the eye-relative scene box c +- e, each grown by
 * a margin: the box's projection lies in their corners' (it is convex and in front). */
static int rect_add_box(const svo_scene *sc, const double c[3], const double e[3],
                        double lo[2], double hi[2])
{
    double far = 0.0;
    for (int a = 0; a < 3; a++)
        far += (fabs(c[a]) + fabs(e[a])) * (fabs(c[a]) + fabs(e[a]));
    /* The sphere tracer's hit is sdf < EPSILON t (params.w), the slab tests round by
     * 1e-6 of t or so: 1e-3 of the farthest corner's distance covers both. */
    double grow = (1e-3 + 4.0 * fabs(sc->params.w)) * sqrt(far);
    for (int k = 0; k < 8; k++) {
        double q[3];
        for (int a = 0; a < 3; a++)
            q[a] = c[a] + ((k >> a) & 1 ? 1.0 : -1.0) * (e[a] + grow);
        if (!rect_add(sc, q, lo, hi))
            return 0;
    }
    return 1;
}

void svo_view_pixel_rect(const svo_scene *sc, int rect[4])
{
    int w = sc->image.x, h = sc->image.y;
    rect[0] = 0;
    rect[1] = 0;
    rect[2] = w - 1;
    rect[3] = h - 1;
    double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    /* The volume's lattice box in the scene: its corners by the inverse of lat_x/y/z, from
     * the eye's lattice point. */
    double m[9] = {sc->lat_x.x, sc->lat_x.y, sc->lat_x.z, sc->lat_y.x, sc->lat_y.y,
                   sc->lat_y.z, sc->lat_z.x, sc->lat_z.y, sc->lat_z.z};
    double inv[9] = {m[4] * m[8] - m[5] * m[7], m[2] * m[7] - m[1] * m[8], m[1] * m[5] - m[2] * m[4],
                     m[5] * m[6] - m[3] * m[8], m[0] * m[8] - m[2] * m[6], m[2] * m[3] - m[0] * m[5],
                     m[3] * m[7] - m[4] * m[6], m[1] * m[6] - m[0] * m[7], m[0] * m[4] - m[1] * m[3]};
    double det = m[0] * inv[0] + m[1] * inv[3] + m[2] * inv[6];
    if (!(fabs(det) > 0.0) || !isfinite(det))
        return;
    double eye[3] = {sc->lat_x.w, sc->lat_y.w, sc->lat_z.w};
    double dmin[3] = {sc->data_min.x, sc->data_min.y, sc->data_min.z};
    double dmax[3] = {sc->data_max.x, sc->data_max.y, sc->data_max.z};
    for (int k = 0; k < 8; k++) {
        double p[3], q[3];
        for (int a = 0; a < 3; a++)
            p[a] = ((k >> a) & 1 ? dmax[a] : dmin[a]) - eye[a];
        for (int a = 0; a < 3; a++)
            q[a] = (inv[3 * a] * p[0] + inv[3 * a + 1] * p[1] + inv[3 * a + 2] * p[2]) / det;
        /* Each corner as a box of its own, so the margin grows it as it grows the platform. */
        double zero[3] = {0.0, 0.0, 0.0};
        if (!rect_add_box(sc, q, zero, lo, hi))
            return;
    }
    if (sc->platform_c.w == 0.0f) {
        double c[3] = {sc->platform_c.x, sc->platform_c.y, sc->platform_c.z};
        double e[3] = {sc->platform_h.x, sc->platform_h.y, sc->platform_h.z};
        if (!rect_add_box(sc, c, e, lo, hi))
            return;
    }
    /* Two pixels more on each side for the rounding of the rays' own directions. */
    double i0 = floor(lo[0]) - 2.0, i1 = ceil(hi[0]) + 2.0;
    double j0 = floor(lo[1]) - 2.0, j1 = ceil(hi[1]) + 2.0;
    rect[0] = i0 > 0.0 ? (i0 < w ? (int)i0 : w) : 0;
    rect[1] = j0 > 0.0 ? (j0 < h ? (int)j0 : h) : 0;
    rect[2] = i1 < w - 1.0 ? (i1 >= -1.0 ? (int)i1 : -1) : w - 1;
    rect[3] = j1 < h - 1.0 ? (j1 >= -1.0 ? (int)j1 : -1) : h - 1;
}
