#include "cpu_render.h"

#include <pthread.h>
#include <stdlib.h>
#include <unistd.h>

#include "svo_scene.h"

typedef struct cpu_job {
    const svo_cpu_ctx *ctx;
    svo_view_frame *frame;
    int first_row, row_step;
} cpu_job;

static uint8_t to_unorm8(float c)
{
    c = c < 0.0f ? 0.0f : (c > 1.0f ? 1.0f : c);
    return (uint8_t)(c * 255.0f + 0.5f);
}

static void *render_rows(void *arg)
{
    cpu_job *job = arg;
    const svo_cpu_ctx *ctx = job->ctx;
    svo_view_frame *f = job->frame;
    /* Rows interleaved across threads: the cost of a row depends on where the smoke is. */
    for (int j = job->first_row; j < f->height; j += job->row_step) {
        for (int i = 0; i < f->width; i++) {
            svo_pixel px = svo_render_pixel(ctx, i, j);
            size_t k = ((size_t)j * (size_t)f->width + (size_t)i) * 4;
            f->rgba[k + 0] = to_unorm8(px.color.x);
            f->rgba[k + 1] = to_unorm8(px.color.y);
            f->rgba[k + 2] = to_unorm8(px.color.z);
            f->rgba[k + 3] = 255;
            f->aux[k + 0] = px.tau;
            f->aux[k + 1] = (float)px.nodes;
            f->aux[k + 2] = (float)px.samples;
            f->aux[k + 3] = 1.0f;
            if (f->radiance) {
                f->radiance[k + 0] = px.color.x;
                f->radiance[k + 1] = px.color.y;
                f->radiance[k + 2] = px.color.z;
                f->radiance[k + 3] = 1.0f;
            }
        }
    }
    return NULL;
}

int svo_cpu_count(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : (n > 256 ? 256 : (int)n);
}

svo_status svo_cpu_render(const svo_cpu_ctx *ctx, int threads, svo_view_frame *f,
                          svo_error *err)
{
    if (f->width != ctx->scene.image.x || f->height != ctx->scene.image.y)
        return svo_error_set(err, SVO_ERR_ARG, "frame is %dx%d, scene wants %dx%d", f->width,
                             f->height, ctx->scene.image.x, ctx->scene.image.y);
    if (ctx->scene.mode.x == SVO_MODE_OCTREE && !ctx->nodes)
        return svo_error_set(err, SVO_ERR_ARG, "octree mode without nodes");
    if (ctx->scene.mode.x == SVO_MODE_TEXTURE && !ctx->texels)
        return svo_error_set(err, SVO_ERR_ARG, "texture mode without texels");
    if (threads <= 0)
        threads = svo_cpu_count();
    if (threads > f->height)
        threads = f->height;
    pthread_t tid[256];
    cpu_job jobs[256];
    if (threads > 256)
        threads = 256;
    int started = 0;
    for (int t = 0; t < threads; t++) {
        jobs[t].ctx = ctx;
        jobs[t].frame = f;
        jobs[t].first_row = t;
        jobs[t].row_step = threads;
    }
    /* Thread 0's rows run on the calling thread; a failed pthread_create folds its rows
     * back there too, so the frame is always complete. */
    for (int t = 1; t < threads; t++) {
        if (pthread_create(&tid[t], NULL, render_rows, &jobs[t]) != 0)
            break;
        started = t;
    }
    if (started + 1 < threads) {
        for (int t = started + 1; t < threads; t++)
            render_rows(&jobs[t]);
    }
    render_rows(&jobs[0]);
    for (int t = 1; t <= started; t++)
        pthread_join(tid[t], NULL);
    return SVO_OK;
}
