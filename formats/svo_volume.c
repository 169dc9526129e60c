#include "svo_volume.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static int64_t bricks_along(int32_t dim) { return ((int64_t)dim + SVO_BRICK - 1) / SVO_BRICK; }

svo_status svo_volume_init(svo_volume *v, const int32_t dims[3], svo_error *err)
{
    for (int a = 0; a < 3; a++)
        if (dims[a] < 1 || dims[a] > SVO_MAX_DIM)
            return svo_error_set(err, SVO_ERR_LIMIT, "volume dims %d,%d,%d: each must be 1..%d",
                                 dims[0], dims[1], dims[2], SVO_MAX_DIM);
    memset(v, 0, sizeof *v);
    memcpy(v->dims, dims, sizeof v->dims);
    const double one[3] = {1.0, 1.0, 1.0};
    return svo_volume_set_voxel_size(v, one, NULL, err);
}

svo_status svo_volume_set_voxel_size(svo_volume *v, const double vs[3], const double *min_corner,
                                     svo_error *err)
{
    for (int a = 0; a < 3; a++)
        if (!(vs[a] > 0.0) || !isfinite(vs[a]) || (min_corner && !isfinite(min_corner[a])))
            return svo_error_set(err, SVO_ERR_ARG, "voxel size %g,%g,%g: each must be finite and > 0",
                                 vs[0], vs[1], vs[2]);
    memset(v->index_to_world, 0, sizeof v->index_to_world);
    for (int a = 0; a < 3; a++) {
        double lo = min_corner ? min_corner[a] : 0.0;
        v->index_to_world[4 * a + a] = vs[a];
        /* Cell of voxel 0 spans index -0.5..0.5 around index_min: its low face lands on lo. */
        v->index_to_world[4 * a + 3] = lo + (0.5 - (double)v->index_min[a]) * vs[a];
    }
    return SVO_OK;
}

uint64_t svo_volume_brick_key(const svo_volume *v, const int32_t c[3])
{
    uint64_t nbx = (uint64_t)bricks_along(v->dims[0]), nby = (uint64_t)bricks_along(v->dims[1]);
    return ((uint64_t)c[2] * nby + (uint64_t)c[1]) * nbx + (uint64_t)c[0];
}

svo_status svo_volume_reserve(svo_volume *v, size_t n, svo_error *err)
{
    if (n <= v->brick_capacity)
        return SVO_OK;
    if (n > SIZE_MAX / (SVO_BRICK_VOXELS * sizeof(float)))
        return svo_error_set(err, SVO_ERR_NOMEM, "volume: %zu bricks do not fit in memory", n);
    int32_t *c = realloc(v->brick_coords, n * 3 * sizeof *c);
    if (!c)
        return svo_error_set(err, SVO_ERR_NOMEM, "volume: out of memory for %zu bricks", n);
    v->brick_coords = c;
    float *vals = realloc(v->brick_values, n * SVO_BRICK_VOXELS * sizeof *vals);
    if (!vals)
        return svo_error_set(err, SVO_ERR_NOMEM, "volume: out of memory for %zu bricks (%zu MiB)", n,
                             n * SVO_BRICK_VOXELS * sizeof(float) >> 20);
    v->brick_values = vals;
    v->brick_capacity = n;
    return SVO_OK;
}

svo_status svo_volume_add_brick(svo_volume *v, const int32_t c[3], const float *values,
                                svo_error *err)
{
    int32_t lim[3];
    for (int a = 0; a < 3; a++) {
        if (c[a] < 0 || c[a] >= bricks_along(v->dims[a]))
            return svo_error_set(err, SVO_ERR_ARG, "brick %d,%d,%d lies outside the %dx%dx%d grid",
                                 c[0], c[1], c[2], v->dims[0], v->dims[1], v->dims[2]);
        int32_t left = v->dims[a] - c[a] * SVO_BRICK;
        lim[a] = left < SVO_BRICK ? left : SVO_BRICK;
    }
    if (v->brick_count > 0 &&
        svo_volume_brick_key(v, &v->brick_coords[3 * (v->brick_count - 1)]) >= svo_volume_brick_key(v, c))
        return svo_error_set(err, SVO_ERR_ARG, "brick %d,%d,%d comes out of ascending order",
                             c[0], c[1], c[2]);
    int any = 0;
    for (int z = 0; z < SVO_BRICK; z++)
        for (int y = 0; y < SVO_BRICK; y++)
            for (int x = 0; x < SVO_BRICK; x++) {
                float d = values[x + SVO_BRICK * (y + SVO_BRICK * z)];
                if (!isfinite(d) || d < 0.0f)
                    return svo_error_set(err, SVO_ERR_ARG,
                                         "voxel %d,%d,%d holds %g: densities must be finite and >= 0",
                                         c[0] * SVO_BRICK + x, c[1] * SVO_BRICK + y,
                                         c[2] * SVO_BRICK + z, (double)d);
                if (d > 0.0f) {
                    if (x >= lim[0] || y >= lim[1] || z >= lim[2])
                        return svo_error_set(err, SVO_ERR_ARG,
                                             "voxel %d,%d,%d holds %g but lies outside the grid",
                                             c[0] * SVO_BRICK + x, c[1] * SVO_BRICK + y,
                                             c[2] * SVO_BRICK + z, (double)d);
                    any = 1;
                }
            }
    if (!any)
        return SVO_OK;
    if (v->brick_count == v->brick_capacity) {
        size_t want = v->brick_capacity ? v->brick_capacity * 2 : 64;
        svo_status st = svo_volume_reserve(v, want, err);
        if (st != SVO_OK)
            return st;
    }
    memcpy(&v->brick_coords[3 * v->brick_count], c, 3 * sizeof *c);
    memcpy(&v->brick_values[(size_t)SVO_BRICK_VOXELS * v->brick_count], values,
           SVO_BRICK_VOXELS * sizeof *values);
    v->brick_count++;
    return SVO_OK;
}

float svo_volume_get(const svo_volume *v, int32_t x, int32_t y, int32_t z)
{
    if (x < 0 || y < 0 || z < 0 || x >= v->dims[0] || y >= v->dims[1] || z >= v->dims[2])
        return 0.0f;
    int32_t c[3] = {x / SVO_BRICK, y / SVO_BRICK, z / SVO_BRICK};
    uint64_t key = svo_volume_brick_key(v, c);
    size_t lo = 0, hi = v->brick_count;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        uint64_t k = svo_volume_brick_key(v, &v->brick_coords[3 * mid]);
        if (k == key)
            return v->brick_values[(size_t)SVO_BRICK_VOXELS * mid +
                                   (size_t)(x % SVO_BRICK + SVO_BRICK * (y % SVO_BRICK + SVO_BRICK * (z % SVO_BRICK)))];
        if (k < key)
            lo = mid + 1;
        else
            hi = mid;
    }
    return 0.0f;
}

void svo_volume_stats_compute(const svo_volume *v, svo_volume_stats *s)
{
    memset(s, 0, sizeof *s);
    s->voxels = (uint64_t)v->dims[0] * (uint64_t)v->dims[1] * (uint64_t)v->dims[2];
    float lo = INFINITY, hi = 0.0f;
    const float *p = v->brick_values;
    for (size_t i = 0; i < v->brick_count * SVO_BRICK_VOXELS; i++) {
        float d = p[i];
        if (d > 0.0f) {
            s->active_voxels++;
            s->sum += d;
            if (d < lo)
                lo = d;
            if (d > hi)
                hi = d;
        }
    }
    if (s->active_voxels) {
        s->min = lo;
        s->max = hi;
        s->mean = s->sum / (double)s->active_voxels;
    }
}

svo_status svo_volume_scale(svo_volume *v, double scale, svo_error *err)
{
    if (!v || !(scale > 0.0) || !isfinite(scale))
        return svo_error_set(err, SVO_ERR_ARG, "scale %g: must be finite and > 0", scale);
    svo_volume_stats st;
    svo_volume_stats_compute(v, &st);
    if (st.active_voxels && !((double)st.max * scale <= FLT_MAX))
        return svo_error_set(err, SVO_ERR_ARG,
                             "scale %g: the largest density %g would be %g, beyond float's range",
                             scale, st.max, (double)st.max * scale);
    if (st.active_voxels && !((float)((double)st.min * scale) >= FLT_MIN))
        return svo_error_set(err, SVO_ERR_ARG,
                             "scale %g: the smallest density %g would be %g, below float's normal "
                             "range",
                             scale, st.min, (double)st.min * scale);
    float *p = v->brick_values;
    for (size_t i = 0; i < v->brick_count * SVO_BRICK_VOXELS; i++)
        p[i] = (float)((double)p[i] * scale);
    return SVO_OK;
}

void svo_volume_voxel_size(const svo_volume *v, double out[3])
{
    for (int a = 0; a < 3; a++) {
        const double *m = v->index_to_world;
        out[a] = sqrt(m[a] * m[a] + m[4 + a] * m[4 + a] + m[8 + a] * m[8 + a]);
    }
}

void svo_volume_free(svo_volume *v)
{
    free(v->brick_coords);
    free(v->brick_values);
    memset(v, 0, sizeof *v);
}
