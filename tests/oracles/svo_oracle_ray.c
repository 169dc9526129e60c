/* svo_oracle_ray.c - see svo_oracle_ray.h. */
#include "svo_oracle_ray.h"

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

void svo_oracle_camera_init(svo_oracle_camera *c, const double eye[3], const double target[3],
                            double fov_degrees, int width, int height)
{
    double *f = c->fwd, *r = c->right, *u = c->up;
    for (int a = 0; a < 3; a++)
        f[a] = target[a] - eye[a];
    double l = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    for (int a = 0; a < 3; a++)
        f[a] /= l;
    r[0] = r[1] = r[2] = 0.0;
    l = sqrt(f[2] * f[2] + f[0] * f[0]);
    if (l < 1e-12) {
        r[0] = 1.0;
    } else {
        r[0] = -f[2] / l;
        r[2] = f[0] / l;
    }
    u[0] = r[1] * f[2] - r[2] * f[1];
    u[1] = r[2] * f[0] - r[0] * f[2];
    u[2] = r[0] * f[1] - r[1] * f[0];
    c->tan_half = tan(fov_degrees * M_PI / 360.0);
    c->width = width;
    c->height = height;
}

/* The ray through the image plane's point (x, y), not normalized. */
static void camera_ray_at(const svo_oracle_camera *c, double x, double y, double d[3])
{
    double w = c->width, h = c->height;
    double sx = (2.0 * x - w) / w * c->tan_half * w / h;
    double sy = (h - 2.0 * y) / h * c->tan_half;
    for (int a = 0; a < 3; a++)
        d[a] = c->fwd[a] + c->right[a] * sx + c->up[a] * sy;
}

static void normalize3(double d[3])
{
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int a = 0; a < 3; a++)
        d[a] /= l;
}

void svo_oracle_camera_ray(const svo_oracle_camera *c, int i, int j, double d[3])
{
    camera_ray_at(c, i + 0.5, j + 0.5, d);
}

void svo_oracle_camera_dir_at(const svo_oracle_camera *c, double x, double y, double d[3])
{
    camera_ray_at(c, x, y, d);
    normalize3(d);
}

void svo_oracle_camera_dir(const svo_oracle_camera *c, int i, int j, double d[3])
{
    svo_oracle_camera_ray(c, i, j, d);
    normalize3(d);
}

int svo_oracle_slab(const double o[3], const double d[3], const double lo[3], const double hi[3],
                    double *t0, double *t1)
{
    double a0 = -INFINITY, a1 = INFINITY;
    for (int a = 0; a < 3; a++) {
        if (d[a] == 0.0) {
            if (!(o[a] >= lo[a] && o[a] < hi[a])) {
                *t0 = INFINITY;
                *t1 = -INFINITY;
                return 0;
            }
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        a0 = fmax(a0, fmin(ta, tb));
        a1 = fmin(a1, fmax(ta, tb));
    }
    *t0 = a0;
    *t1 = a1;
    return a0 < a1;
}
