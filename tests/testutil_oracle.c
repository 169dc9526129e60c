/* testutil_oracle.c - testutil.h's camera ray and PFM readers, thin over the oracles
 * (tests/oracles/), for the tests that still call them by these names. Built where the
 * oracle library is (SVO_WITH_VIEWER). */
#include "svo_oracle_image.h"
#include "svo_oracle_ray.h"
#include "testutil.h"

void svo_test_camera_ray(const double eye[3], const double target[3], double fov_degrees, int w,
                         int h, int i, int j, double d[3])
{
    svo_oracle_camera c;
    svo_oracle_camera_init(&c, eye, target, fov_degrees, w, h);
    svo_oracle_camera_ray(&c, i, j, d);
}

float *svo_test_read_pfm(const char *path, int *w, int *h)
{
    return svo_oracle_read_pfm_strict(path, 1, w, h);
}

float *svo_test_read_pfm_channels(const char *path, int channels, int *w, int *h)
{
    return svo_oracle_read_pfm_strict(path, channels, w, h);
}
