#include "cpu_render.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <unistd.h>

#include "svo_scene.h"

/* The pixels whose rays may meet the volume's box or the platform's, [i0, i1] x [j0, j1]:
 * every pixel outside it misses both, and a miss is the same pixel wherever it is (the
 * background, tau 0, nothing read), so it is computed once (miss) and copied. */
typedef struct cpu_rect {
    int i0, i1, j0, j1;
    svo_pixel miss;
} cpu_rect;

/* What every thread of a frame shares: rows are handed out one at a time (next_row). */
typedef struct cpu_job {
    const svo_cpu_ctx *ctx;
    svo_view_frame *frame;
    cpu_rect rect;
    _Alignas(64) atomic_int next_row; /* a cache line of its own: rect is read at every pixel */
} cpu_job;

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

/* The rectangle of the scene's pixels that may see something; the whole image where it
 * cannot be bounded (a box reaching behind the eye, a singular map). */
static void cpu_rect_make(const svo_cpu_ctx *ctx, cpu_rect *r)
{
    const svo_scene *sc = &ctx->scene;
    int w = sc->image.x, h = sc->image.y;
    r->i0 = 0;
    r->i1 = w - 1;
    r->j0 = 0;
    r->j1 = h - 1;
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
    r->i0 = i0 > 0.0 ? (i0 < w ? (int)i0 : w) : 0;
    r->i1 = i1 < w - 1.0 ? (i1 >= -1.0 ? (int)i1 : -1) : w - 1;
    r->j0 = j0 > 0.0 ? (j0 < h ? (int)j0 : h) : 0;
    r->j1 = j1 < h - 1.0 ? (j1 >= -1.0 ? (int)j1 : -1) : h - 1;
    /* The miss, from a pixel outside the rectangle (none: the rectangle is the image). */
    int mi = r->i0 > 0 ? 0 : (r->i1 < w - 1 ? w - 1 : -1);
    int mj = r->j0 > 0 ? 0 : (r->j1 < h - 1 ? h - 1 : -1);
    if (mi >= 0)
        r->miss = svo_render_pixel(ctx, mi, 0);
    else if (mj >= 0)
        r->miss = svo_render_pixel(ctx, 0, mj);
}

static uint8_t to_unorm8(float c)
{
    c = c < 0.0f ? 0.0f : (c > 1.0f ? 1.0f : c);
    return (uint8_t)(c * 255.0f + 0.5f);
}

static void *render_rows(void *arg)
{
    cpu_job *job = arg;
    const svo_cpu_ctx *ctx = job->ctx;
    const cpu_rect *r = &job->rect;
    svo_view_frame *f = job->frame;
    /* A row at a time to whichever thread is free: a row's cost depends on where the smoke
     * is, and a core the machine slows for a while takes fewer rows. */
    for (int j; (j = atomic_fetch_add_explicit(&job->next_row, 1, memory_order_relaxed)) < f->height;) {
        int row_in = j >= r->j0 && j <= r->j1;
        for (int i = 0; i < f->width; i++) {
            svo_pixel px = row_in && i >= r->i0 && i <= r->i1 ? svo_render_pixel(ctx, i, j) : r->miss;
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
    cpu_rect_make(ctx, &job->rect);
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
