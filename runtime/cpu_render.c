#include "cpu_render.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <unistd.h>

#include "svo_scene.h"
#include "view_scene.h"

/* What every thread of a frame shares: the pixels that may see a box (svo_view_pixel_rect:
 * i0, j0, i1, j1), the miss copied to every other pixel, and the next row to render. */
typedef struct cpu_job {
    const svo_cpu_ctx *ctx;
    svo_view_frame *frame;
    int rect[4];
    svo_pixel miss;
    _Alignas(64) atomic_int next_row; /* a cache line of its own: rect is read at every pixel */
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
    const int *r = job->rect;
    svo_view_frame *f = job->frame;
    /* A row at a time to whichever thread is free: a row's cost depends on where the smoke
     * is, and a core the machine slows for a while takes fewer rows. */
    for (int j; (j = atomic_fetch_add_explicit(&job->next_row, 1, memory_order_relaxed)) < f->height;) {
        int row_in = j >= r[1] && j <= r[3];
        for (int i = 0; i < f->width; i++) {
            svo_pixel px = row_in && i >= r[0] && i <= r[2] ? svo_render_pixel(ctx, i, j) : job->miss;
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

/* The frame's size and the data its mode reads. */
static svo_status check_frame(const svo_cpu_ctx *ctx, const svo_view_frame *f, svo_error *err)
{
    if (f->width != ctx->scene.image.x || f->height != ctx->scene.image.y)
        return svo_error_set(err, SVO_ERR_ARG, "frame is %dx%d, scene wants %dx%d", f->width,
                             f->height, ctx->scene.image.x, ctx->scene.image.y);
    if (ctx->scene.mode.x == SVO_MODE_OCTREE && !ctx->nodes)
        return svo_error_set(err, SVO_ERR_ARG, "octree mode without nodes");
    if (ctx->scene.mode.x == SVO_MODE_TEXTURE && !ctx->texels)
        return svo_error_set(err, SVO_ERR_ARG, "texture mode without texels");
    return SVO_OK;
}

static void job_init(cpu_job *job, const svo_cpu_ctx *ctx, svo_view_frame *f)
{
    job->ctx = ctx;
    job->frame = f;
    svo_view_pixel_rect(&ctx->scene, job->rect);
    job->miss = svo_miss_pixel(svo_xyz(ctx->scene.background));
    atomic_init(&job->next_row, 0);
}

svo_status svo_cpu_render(const svo_cpu_ctx *ctx, int threads, svo_view_frame *f,
                          svo_error *err)
{
    svo_status st = check_frame(ctx, f, err);
    if (st != SVO_OK)
        return st;
    if (threads <= 0)
        threads = svo_cpu_count();
    if (threads > f->height)
        threads = f->height;
    pthread_t tid[256];
    if (threads > 256)
        threads = 256;
    cpu_job job;
    job_init(&job, ctx, f);
    /* The calling thread renders too; a failed pthread_create leaves its rows to the
     * threads there are, so the frame is always complete. */
    int started = 1;
    while (started < threads && pthread_create(&tid[started], NULL, render_rows, &job) == 0)
        started++;
    render_rows(&job);
    for (int t = 1; t < started; t++)
        pthread_join(tid[t], NULL);
    return SVO_OK;
}

/* Workers that wait for a frame (gen changes), render rows and report (busy reaches 0). */
struct svo_cpu_pool {
    pthread_mutex_t mu;
    pthread_cond_t go, done;
    pthread_t tid[255];
    int workers;
    unsigned gen;
    int busy, quit;
    cpu_job *job;
};

static void *pool_worker(void *arg)
{
    svo_cpu_pool *p = arg;
    unsigned seen = 0; /* the pool's gen when it was made: a frame may come before this runs */
    pthread_mutex_lock(&p->mu);
    for (;;) {
        while (p->gen == seen && !p->quit)
            pthread_cond_wait(&p->go, &p->mu);
        if (p->quit)
            break;
        seen = p->gen;
        cpu_job *job = p->job;
        pthread_mutex_unlock(&p->mu);
        render_rows(job);
        pthread_mutex_lock(&p->mu);
        if (--p->busy == 0)
            pthread_cond_signal(&p->done);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

svo_status svo_cpu_pool_create(int threads, svo_cpu_pool **out, svo_error *err)
{
    if (threads <= 0)
        threads = svo_cpu_count();
    if (threads > 256)
        threads = 256;
    svo_cpu_pool *p = calloc(1, sizeof *p);
    if (!p)
        return svo_error_set(err, SVO_ERR_NOMEM, "out of memory for a thread pool");
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->go, NULL);
    pthread_cond_init(&p->done, NULL);
    /* As svo_cpu_render: fewer workers where a thread cannot be had. */
    while (p->workers < threads - 1 && pthread_create(&p->tid[p->workers], NULL, pool_worker, p) == 0)
        p->workers++;
    *out = p;
    return SVO_OK;
}

void svo_cpu_pool_destroy(svo_cpu_pool *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    for (int t = 0; t < p->workers; t++)
        pthread_join(p->tid[t], NULL);
    pthread_cond_destroy(&p->done);
    pthread_cond_destroy(&p->go);
    pthread_mutex_destroy(&p->mu);
    free(p);
}

svo_status svo_cpu_pool_render(svo_cpu_pool *p, const svo_cpu_ctx *ctx, svo_view_frame *f,
                               svo_error *err)
{
    svo_status st = check_frame(ctx, f, err);
    if (st != SVO_OK)
        return st;
    cpu_job job;
    job_init(&job, ctx, f);
    pthread_mutex_lock(&p->mu);
    p->job = &job;
    p->busy = p->workers;
    p->gen++;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    render_rows(&job);
    pthread_mutex_lock(&p->mu);
    while (p->busy > 0)
        pthread_cond_wait(&p->done, &p->mu);
    pthread_mutex_unlock(&p->mu);
    return SVO_OK;
}
