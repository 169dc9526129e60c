/* svo_oracle_ray.h - svo-view's pinhole camera (docs/viewer.md) and the ray/box slab test,
 * in double and independent of the runtime and the shaders. Shared by the tests and
 * svo-accuracy.
 *
 *   svo_oracle_camera cam;
 *   svo_oracle_camera_init(&cam, eye, target, 60.0, w, h);
 *   double d[3], t0, t1;
 *   svo_oracle_camera_dir(&cam, i, j, d);                     // pixel (i, j), unit length
 *   if (svo_oracle_slab(eye, d, box_lo, box_hi, &t0, &t1))    // the ray inside the box
 *       ...;
 */
#ifndef SVO_ORACLE_RAY_H
#define SVO_ORACLE_RAY_H

#ifdef __cplusplus
extern "C" {
#endif

/* fwd = normalize(target - eye), right = normalize(fwd x +y) (+x when looking straight up or
 * down), up = right x fwd; tan_half = tan(fov / 2). */
typedef struct svo_oracle_camera {
    double fwd[3], right[3], up[3], tan_half;
    int width, height;
} svo_oracle_camera;

/* The camera frame of a width x height image seen from eye towards target. */
void svo_oracle_camera_init(svo_oracle_camera *c, const double eye[3], const double target[3],
                            double fov_degrees, int width, int height);

/* Pixel (i, j), j = 0 the top row, looks along
 * fwd + right (2i + 1 - w) / w tan(fov/2) w/h + up (h - 2j - 1) / h tan(fov/2): returned in d
 * as it is (through the image plane at distance 1, not normalized). */
void svo_oracle_camera_ray(const svo_oracle_camera *c, int i, int j, double d[3]);

/* The same direction, normalized. */
void svo_oracle_camera_dir(const svo_oracle_camera *c, int i, int j, double d[3]);

/* The normalized direction through the image plane's point (x, y), in pixels from the top
 * left corner (pixel (i, j)'s centre is (i + 0.5, j + 0.5)): supersampling. */
void svo_oracle_camera_dir_at(const svo_oracle_camera *c, double x, double y, double d[3]);

/* [*t0, *t1] of the ray o + t d inside the box [lo, hi) per axis; a zero component of d
 * tests the position (half-open; a NaN one is outside). Returns *t0 < *t1; both are always
 * written (+inf and -inf when a zero component's position is outside). */
int svo_oracle_slab(const double o[3], const double d[3], const double lo[3], const double hi[3],
                    double *t0, double *t1);

#ifdef __cplusplus
}
#endif

#endif
