/* fuzz_traverse.c - libFuzzer harness: the C build of shaders/svo_traverse.h handed an
 * UNVALIDATED node array (defence in depth: the GPU gets the same code). Whatever the
 * array holds - pointers past the end, backwards, into cycles, INT32_MIN leaves, fewer than
 * 8 ints - and whatever depth the scene claims, the traversal must stay inside the array
 * (ASan checks every read: the array is allocated to its exact size) and inside its stack,
 * end, and give a finite optical depth >= 0, in every traversal (Revelles, HDDA, ...).
 *
 * Input: byte 0 picks the claimed depth (1..20), bytes 1..12 an extra ray's origin and
 * direction, the rest is the int32 array (little-endian, any length). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_util.h"
#include "svo_traverse.h"

static svo_vec4 v4(float x, float y, float z, float w)
{
    svo_vec4 r = {x, y, z, w};
    return r;
}

static void one_ray(svo_cpu_ctx *ctx, svo_vec3 o, svo_vec3 d)
{
    float n = sqrtf(d.x * d.x + d.y * d.y + d.z * d.z);
    if (!(n > 1e-6f) || !isfinite(n))
        return;
    d = svo_scale(d, 1.0f / n);
    svo_span s = svo_box_span(o, d, svo_xyz(ctx->scene.data_min), svo_xyz(ctx->scene.data_max));
    if (!s.hit)
        return;
    /* Every traversal the shader has (svo_shared.h's SVO_TRAVERSAL_*). */
    for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++) {
        ctx->scene.mode.y = t;
        svo_march m = svo_integrate(ctx, o, d, svo_maxf(s.t0, 0.0f), s.t1, 1e30f);
        if (!isfinite(m.tau) || m.tau < 0.0f || m.nodes < 0)
            abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 13 || size > (1u << 20))
        return 0;
    int depth = 1 + data[0] % 20;
    size_t n = (size - 13) / 4;
    int32_t *nodes = malloc(n ? n * sizeof *nodes : 1);
    if (!nodes)
        return 0;
    memcpy(nodes, data + 13, n * sizeof *nodes);
    svo_cpu_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.nodes = nodes;
    /* The root cube [0, 1)^3; the data's box a corner of it, as svo-view places them. */
    float cell = ldexpf(1.0f, -(depth > 16 ? 16 : depth));
    ctx.scene.data_min = v4(0, 0, 0, 0);
    ctx.scene.data_max = v4(1.0f, 0.75f, 0.5f, 0);
    ctx.scene.root_max = v4(1, 1, 1, 0);
    ctx.scene.cell = v4(cell, cell, cell, 1e-9f);
    ctx.scene.params = v4(1, 0.1f, 1e30f, 1e-4f);
    ctx.scene.mode.x = SVO_MODE_OCTREE;
    ctx.scene.mode.w = depth;
    ctx.scene.image.w = (int32_t)n; /* what svo_view_scene_fill puts there: the array's ints */

    static const float rays[][6] = {
        {-1, 0.3f, 0.2f, 1, 0.1f, 0.05f},  {2, 2, 2, -1, -1, -1},         {0.5f, 0.4f, 3, 0, 0, -1},
        {0.5f, 5, 0.25f, -0.0f, -1, 0.0f}, {-3, 0.5f, 0.25f, 1, 0, 0},    {0.999f, 0.001f, -2, -0.3f, 0.2f, 1},
        {0.5f, 0.5f, 0.25f, 0.6f, -0.7f, 0.3f}, /* from inside */
    };
    for (size_t r = 0; r < sizeof rays / sizeof rays[0]; r++)
        one_ray(&ctx, svo_v3(rays[r][0], rays[r][1], rays[r][2]), svo_v3(rays[r][3], rays[r][4], rays[r][5]));
    /* The input's own ray: origin within [-2, 3), direction any. */
    float o[3], d[3];
    for (int a = 0; a < 3; a++) {
        o[a] = -2.0f + 5.0f * (float)(data[1 + 2 * a] | data[2 + 2 * a] << 8) / 65536.0f;
        d[a] = (float)(int8_t)data[7 + 2 * a] / 127.0f + (float)(int8_t)data[8 + 2 * a] / 32768.0f;
    }
    one_ray(&ctx, svo_v3(o[0], o[1], o[2]), svo_v3(d[0], d[1], d[2]));
    free(nodes);
    return 0;
}
