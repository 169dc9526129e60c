/* cpu_render.h - the --cpu path: shaders/svo_scene.h compiled as C, on threads.
 *
 *   svo_cpu_ctx ctx = {0};
 *   svo_view_scene_fill(&pl, &st, &packed, &ctx.scene, &err);
 *   ctx.nodes = packed.nodes;                        // octree mode
 *   ctx.texels = texels; ctx.tex_dims[0..2] = dims;  // texture mode (svo_view_make_texels)
 *   svo_cpu_render(&ctx, 0, &frame, &err);           // 0 threads: one per core
 *
 *   svo_cpu_pool *pool;                              // or, for many frames:
 *   svo_cpu_pool_create(0, &pool, &err);
 *   svo_cpu_pool_render(pool, &ctx, &frame, &err);   // ... each frame
 *   svo_cpu_pool_destroy(pool);
 *
 * Each pixel is exactly what the compute shader computes (the same source), rounded by the
 * host's float arithmetic instead of the GPU's; the pixels outside svo_view_pixel_rect are
 * svo_miss_pixel, as svo_render_pixel would make them. The colour is converted to 8 bits as GL
 * does for an rgba8 image (round to nearest), and kept as it is in the frame's radiance
 * buffer when it has one.
 */
#ifndef SVO_CPU_RENDER_H
#define SVO_CPU_RENDER_H

#include "svo_common.h"
#include "svo_shared.h"
#include "view_output.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Renders ctx->scene.image.x by .y pixels into f (which must have that size). */
svo_status svo_cpu_render(const svo_cpu_ctx *ctx, int threads, svo_view_frame *f,
                          svo_error *err);

/* Threads kept for the frames of a view, created once. svo_cpu_render starts its threads
 * afresh for each frame; on a 2-core VM the new thread then often shared the caller's core
 * for the whole frame (docs/viewer.md). threads: as svo_cpu_render's (the caller's thread
 * is one of them); fewer where a thread cannot be had. */
typedef struct svo_cpu_pool svo_cpu_pool;
svo_status svo_cpu_pool_create(int threads, svo_cpu_pool **out, svo_error *err);
void svo_cpu_pool_destroy(svo_cpu_pool *pool);
/* svo_cpu_render on the pool's threads and the caller's; one frame at a time. */
svo_status svo_cpu_pool_render(svo_cpu_pool *pool, const svo_cpu_ctx *ctx, svo_view_frame *f,
                               svo_error *err);

/* Number of online processors (at least 1). */
int svo_cpu_count(void);

#ifdef __cplusplus
}
#endif

#endif
