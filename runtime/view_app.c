#include "view_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "cpu_render.h"
#include "gl_context.h"
#include "gl_render.h"
#include "gl_shadow_cache.h"
#include "shadow_cache.h"
#include "svo_packed.h"
#include "view_output.h"
#include "view_scene.h"

const char *svo_view_mode_name(int mode)
{
    return mode == SVO_MODE_OCTREE ? "octree" : (mode == SVO_MODE_TEXTURE ? "texture" : NULL);
}

const char *svo_view_traversal_name(int traversal)
{
    switch (traversal) {
    case SVO_TRAVERSAL_REVELLES: return "revelles";
    case SVO_TRAVERSAL_HDDA: return "hdda";
    case SVO_TRAVERSAL_LATTICE: return "lattice";
    default: return NULL;
    }
}

const char *svo_view_composite_name(int composite)
{
    return composite == SVO_COMPOSITE_BEER ? "beer"
                                           : (composite == SVO_COMPOSITE_THESIS ? "thesis" : NULL);
}

const char *svo_view_lighting_name(int lighting)
{
    return lighting == SVO_LIGHTING_ABSORB ? "absorb"
                                           : (lighting == SVO_LIGHTING_SCATTER ? "scatter" : NULL);
}

const char *svo_view_shadows_name(int shadows)
{
    switch (shadows) {
    case SVO_SHADOWS_OFF: return "off";
    case SVO_SHADOWS_RAY: return "ray";
    case SVO_SHADOWS_CACHE: return "cache";
    default: return NULL;
    }
}

/* What the shadow cache of a mode was built for: when any of it changes, it is rebuilt. */
typedef struct cache_key {
    int traversal, directional, up, no_ray_stop;
    double light[3], light_dir[3], sigma_scale, shadow_step;
} cache_key;

/* The shadow cache (--shadows cache), per mode (SVO_MODE_*): made on first use. */
typedef struct app_cache {
    svo_shadow_cache_lists lists;  /* the octree's work lists */
    float *cpu[2];                 /* the --cpu path's cache buffer and T_light texels */
    int32_t tex_dims[3];           /* the T_light texture's texels */
    svo_gl_shadow_cache gl;
    int made[2], valid[2];
    cache_key key[2];
    double ms;                     /* the last rebuild's time */
    int rebuilt;                   /* 1 once a rebuild was made */
} app_cache;

typedef struct app {
    const svo_view_options *o;
    svo_view_hooks hooks;
    svo_packed packed;
    svo_view_placement pl;
    svo_view_state st;
    int filter_linear;
    int use_gpu;
    svo_gl_context gc;
    svo_gl_renderer gr;
    int have_gr;
    float *texels;
    uint8_t *masks; /* the --cpu path's occupancy bytes (svo_view_node_masks) */
    float *means;   /* --lod's node means (svo_view_node_means) */
    svo_cpu_ctx cpu;
    svo_cpu_pool *pool; /* the --cpu frames' threads */
    double load_seconds[4]; /* svo_view_stats.load_seconds */
    svo_view_frame frame;
    int up; /* the placement's svo_view_up (the U key cycles it) */
    app_cache cache;
} app;

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void note(const app *a, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void note(const app *a, const char *fmt, ...)
{
    if (!a->o->note)
        return;
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    a->o->note(msg, a->o->user);
}

/* The options' lighting over the state's defaults. */
static void app_load_lighting(app *a)
{
    const svo_view_options *o = a->o;
    svo_view_state *st = &a->st;
    st->lighting = o->lighting > 0 ? o->lighting - 1 : SVO_LIGHTING_DEFAULT;
    if (o->has_light_dir) {
        st->directional = 1;
        memcpy(st->light_dir, o->light_dir, sizeof o->light_dir);
    }
    if (o->has_light_color)
        memcpy(st->light_color, o->light_color, sizeof o->light_color);
    if (o->has_albedo)
        st->albedo = o->albedo;
    st->phase_g = o->phase_g;
    if (o->has_ambient)
        memcpy(st->ambient, o->ambient, sizeof o->ambient);
    if (o->has_background)
        memcpy(st->background, o->background, sizeof o->background);
    st->shadow_step = o->shadow_step;
}

static svo_status app_load(app *a, int width, int height, svo_error *err)
{
    const svo_view_options *o = a->o;
    double t0 = now_seconds();
    svo_status s = svo_packed_read(o->path, NULL, &a->packed, NULL, err);
    if (s != SVO_OK)
        return s;
    double t1 = now_seconds();
    a->load_seconds[0] = t1 - t0;
    a->up = o->up;
    svo_view_place_options po = {o->volume_size, o->world_units, o->up};
    s = svo_view_place(&a->packed, &po, &a->pl, err);
    if (s != SVO_OK)
        return s;
    svo_view_state_defaults(&a->st, &a->pl, &a->packed, width, height);
    if (o->has_eye)
        memcpy(a->st.eye, o->eye, sizeof o->eye);
    if (o->has_target)
        memcpy(a->st.target, o->target, sizeof o->target);
    if (o->has_light)
        memcpy(a->st.light, o->light, sizeof o->light);
    if (o->fov > 0.0)
        a->st.fov_deg = o->fov;
    if (o->sigma_scale > 0.0)
        a->st.sigma_scale = o->sigma_scale;
    if (o->step > 0.0)
        a->st.step = o->step;
    a->st.mode = o->mode;
    a->st.traversal = o->traversal > 0 ? o->traversal - 1 : SVO_TRAVERSAL_DEFAULT;
    a->st.composite = o->composite;
    a->st.volume_only = o->volume_only;
    a->st.no_ray_stop = o->no_ray_stop;
    app_load_lighting(a);
    /* The default: the cache for the lit smoke (a shadow ray per segment costs it 15-51x),
     * shadow rays for absorb's platform. */
    int cache = a->st.lighting == SVO_LIGHTING_SCATTER;
    a->st.shadows = o->shadows > 0 ? o->shadows - 1 : (cache ? SVO_SHADOWS_CACHE : SVO_SHADOWS_RAY);
    if (o->no_shadows)
        a->st.shadows = SVO_SHADOWS_OFF;
    if (o->shadow_depth > (int)a->packed.depth)
        return svo_error_set(err, SVO_ERR_ARG, "--shadow-depth: %d is not allowed (allowed: 1..%u, "
                             "the tree's depth)", o->shadow_depth, (unsigned)a->packed.depth);
    a->st.shadow_depth = o->shadow_depth;
    /* --lod integrates nodes whole in the lattice traversal: nothing else has it (svo-view's
     * options refuse the others; this is the library's own check). */
    if (o->lod > 0.0 && (a->st.mode != SVO_MODE_OCTREE || a->st.traversal != SVO_TRAVERSAL_LATTICE))
        return svo_error_set(err, SVO_ERR_ARG, "--lod: only with octree mode and the lattice traversal");
    a->st.lod = o->lod;
    a->filter_linear = o->filter_linear;
    a->cpu.tex_linear = o->filter_linear;
    a->load_seconds[1] = now_seconds() - t1;
    s = svo_view_frame_alloc(&a->frame, width, height, err);
    if (s == SVO_OK && o->radiance)
        s = svo_view_frame_want_radiance(&a->frame, err);
    return s;
}

/* --lod's node means, the first time they are needed (on the GPU as well). */
static svo_status app_prepare_means(app *a, svo_error *err)
{
    if (a->means)
        return SVO_OK;
    svo_status s = svo_view_node_means(&a->packed, &a->means, &a->cpu.mean_count, err);
    if (s == SVO_OK && a->use_gpu)
        s = svo_gl_upload_means(&a->gr, a->means, a->cpu.mean_count, err);
    if (s != SVO_OK) {
        free(a->means);
        a->means = NULL;
        a->cpu.mean_count = 0;
        return s;
    }
    a->cpu.means = a->means;
    return SVO_OK;
}

/* Makes what a mode reads, the first time it is used: the texture is built only then. */
static svo_status app_prepare_mode(app *a, int mode, svo_error *err)
{
    if (mode == SVO_MODE_OCTREE) {
        a->cpu.nodes = a->packed.nodes;
        if (!a->use_gpu && !a->masks) {
            size_t bytes;
            svo_status s = svo_view_node_masks(&a->packed, &a->masks, &bytes, err);
            if (s != SVO_OK)
                return s;
            a->cpu.masks = a->masks;
        }
        if (a->st.lod > 0.0) {
            svo_status s = app_prepare_means(a, err);
            if (s != SVO_OK)
                return s;
        }
        if (a->use_gpu && !a->gr.has_octree)
            return svo_gl_upload_octree(&a->gr, &a->packed, err);
        return SVO_OK;
    }
    if (!a->texels) {
        svo_status s = a->use_gpu ? svo_gl_texture_check(&a->gr, a->packed.dims, a->o->half, err) : SVO_OK;
        if (s == SVO_OK)
            s = svo_view_make_texels(&a->packed, a->o->half, &a->texels, err);
        if (s != SVO_OK)
            return s;
        a->cpu.texels = a->texels;
        memcpy(a->cpu.tex_dims, a->packed.dims, sizeof a->cpu.tex_dims);
    }
    if (a->use_gpu && !a->gr.has_texture) {
        svo_status s = svo_gl_upload_texture(&a->gr, a->texels, a->packed.dims, a->o->half, err);
        if (s != SVO_OK)
            return s;
        svo_gl_set_filter(&a->gr, a->filter_linear);
    }
    return SVO_OK;
}

static svo_status app_fill(app *a, svo_error *err)
{
    return svo_view_scene_fill(&a->pl, &a->st, &a->packed, &a->cpu.scene, err);
}

/* The settings the mode's shadow cache depends on (the camera is not one of them: the cache
 * holds T_light, which the eye does not change). */
static cache_key app_cache_key(const app *a)
{
    cache_key k;
    memset(&k, 0, sizeof k);
    const svo_view_state *st = &a->st;
    k.traversal = st->mode == SVO_MODE_OCTREE ? st->traversal : 0;
    k.directional = st->directional;
    k.up = a->up;
    k.no_ray_stop = st->no_ray_stop;
    if (st->directional) /* the light keys move the point light, which it does not use */
        memcpy(k.light_dir, st->light_dir, sizeof k.light_dir);
    else
        memcpy(k.light, st->light, sizeof k.light);
    k.sigma_scale = st->sigma_scale;
    if (st->mode == SVO_MODE_TEXTURE)
        k.shadow_step = st->shadow_step > 0.0 ? st->shadow_step : 2.0 * st->step;
    return k;
}

/* Makes the mode's cache (its lists and buffers) the first time it is used. */
static svo_status app_cache_make(app *a, int mode, svo_error *err)
{
    app_cache *c = &a->cache;
    if (c->made[mode])
        return SVO_OK;
    svo_status s = SVO_OK;
    if (mode == SVO_MODE_OCTREE) {
        int depth = a->st.shadow_depth; /* 0: the level the image's point budget allows */
        if (depth == 0)
            s = svo_shadow_cache_default_depth(
                &a->packed, svo_shadow_cache_point_budget(a->frame.width, a->frame.height), &depth, err);
        if (s == SVO_OK)
            s = svo_shadow_cache_lists_make(&a->packed, depth, a->st.lod > 0.0, &c->lists, err);
        if (s == SVO_OK && a->use_gpu)
            s = svo_gl_shadow_cache_octree(&c->gl, &a->gr, &c->lists, a->packed.int_count, err);
        else if (s == SVO_OK)
            s = svo_shadow_cache_octree_alloc(&c->lists, a->packed.int_count, &c->cpu[mode], err);
    } else {
        int edge;
        s = svo_shadow_cache_texture_size(a->packed.dims, c->tex_dims, &edge, err);
        size_t n = (size_t)c->tex_dims[0] * (size_t)c->tex_dims[1] * (size_t)c->tex_dims[2];
        if (s == SVO_OK && a->use_gpu)
            s = svo_gl_shadow_cache_texture(&c->gl, &a->gr, c->tex_dims, err);
        else if (s == SVO_OK)
            s = svo_shadow_cache_alloc(n, &c->cpu[mode], err);
    }
    c->made[mode] = s == SVO_OK;
    return s;
}

/* The octree cache is made again (and rebuilt) when next read. */
static void app_cache_forget_octree(app *a)
{
    app_cache *c = &a->cache;
    if (a->cpu.tlight == c->cpu[SVO_MODE_OCTREE])
        a->cpu.tlight = NULL;
    free(c->cpu[SVO_MODE_OCTREE]);
    c->cpu[SVO_MODE_OCTREE] = NULL;
    svo_shadow_cache_lists_free(&c->lists);
    c->made[SVO_MODE_OCTREE] = c->valid[SVO_MODE_OCTREE] = 0;
}

/* After a resize: the octree cache at its default level follows the image's point budget,
 * so a cache whose level that changes is made again (and rebuilt) when next read. */
static svo_status app_cache_relevel(app *a, svo_error *err)
{
    app_cache *c = &a->cache;
    if (a->st.shadow_depth != 0 || !c->made[SVO_MODE_OCTREE])
        return SVO_OK;
    int depth = 0;
    svo_status s = svo_shadow_cache_default_depth(
        &a->packed, svo_shadow_cache_point_budget(a->frame.width, a->frame.height), &depth, err);
    if (s != SVO_OK || depth == c->lists.depth)
        return s;
    app_cache_forget_octree(a);
    return SVO_OK;
}

/* The D key: --lod on (its F, or 1) and off. The octree cache's lists with and without
 * every parent's value differ, so the cache is made again when next read. */
static int app_toggle_lod(app *a)
{
    svo_error err = {0};
    double f = a->st.lod > 0.0 ? 0.0 : (a->o->lod > 0.0 ? a->o->lod : 1.0);
    if (f > 0.0 && app_prepare_means(a, &err) != SVO_OK) {
        note(a, "%s", err.message);
        return 0;
    }
    a->st.lod = f;
    if (a->cache.made[SVO_MODE_OCTREE])
        app_cache_forget_octree(a);
    return 1;
}

/* Rebuilds the shadow cache of the scene's mode when the frame reads it (scatter lighting,
 * --shadows cache) and what it depends on changed since it was built; the scene must be
 * filled. Points the CPU path at the mode's cache. */
static svo_status app_cache_update(app *a, svo_error *err)
{
    app_cache *c = &a->cache;
    int mode = a->st.mode;
    if (a->st.lighting != SVO_LIGHTING_SCATTER || a->st.shadows != SVO_SHADOWS_CACHE)
        return SVO_OK;
    svo_status s = app_cache_make(a, mode, err);
    if (s != SVO_OK)
        return s;
    a->cpu.tlight = c->cpu[mode];
    a->cpu.tlight_count = mode == SVO_MODE_OCTREE ? c->lists.count : 0;
    a->cpu.scene.lighting.z = mode == SVO_MODE_OCTREE && c->lists.split_count > 0;
    memcpy(a->cpu.tlight_dims, c->tex_dims, sizeof c->tex_dims);
    cache_key k = app_cache_key(a);
    if (c->valid[mode] && memcmp(&k, &c->key[mode], sizeof k) == 0)
        return SVO_OK;
    double t0 = now_seconds();
    if (a->use_gpu)
        s = svo_gl_shadow_cache_rebuild(&c->gl, &a->gr, &a->cpu.scene, err);
    else if (mode == SVO_MODE_OCTREE)
        s = svo_shadow_cache_cpu_rebuild(&a->cpu, &c->lists, c->cpu[mode], a->o->threads, err);
    else
        s = svo_shadow_cache_cpu_texture(&a->cpu, c->tex_dims, c->cpu[mode], a->o->threads, err);
    if (s != SVO_OK)
        return s;
    c->ms = 1000.0 * (now_seconds() - t0);
    c->rebuilt = 1;
    c->valid[mode] = 1;
    c->key[mode] = k;
    return SVO_OK;
}

/* The --cpu frame on the app's threads, started at its first frame. */
static svo_status app_cpu_render(app *a, svo_error *err)
{
    if (!a->pool) {
        svo_status s = svo_cpu_pool_create(a->o->threads, &a->pool, err);
        if (s != SVO_OK)
            return s;
    }
    return svo_cpu_pool_render(a->pool, &a->cpu, &a->frame, err);
}

/* One whole frame, waited for. */
static svo_status app_render(app *a, svo_error *err)
{
    svo_status s = app_fill(a, err);
    if (s == SVO_OK)
        s = app_cache_update(a, err);
    if (s != SVO_OK)
        return s;
    if (!a->use_gpu)
        return app_cpu_render(a, err);
    s = svo_gl_begin_frame(&a->gr, &a->cpu.scene, err);
    if (s != SVO_OK)
        return s;
    int n = svo_gl_tile_count(&a->gr);
    for (int k = 0; k < n; k++)
        svo_gl_dispatch_tile(&a->gr, k);
    glFinish();
    return SVO_OK;
}

static svo_status app_start_gpu(app *a, svo_error *err)
{
    svo_status s = svo_gl_renderer_init(&a->gr, err);
    a->have_gr = 1;
    if (s != SVO_OK)
        return s;
    if (a->o->tile > 0)
        a->gr.tile = a->o->tile;
    if (a->hooks.limit_ssbo_bytes > 0 && a->hooks.limit_ssbo_bytes < a->gr.max_ssbo_bytes)
        a->gr.max_ssbo_bytes = a->hooks.limit_ssbo_bytes;
    if (a->hooks.limit_3d_texture > 0 && a->hooks.limit_3d_texture < a->gr.max_3d_texture)
        a->gr.max_3d_texture = a->hooks.limit_3d_texture;
    return svo_gl_renderer_resize(&a->gr, a->st.width, a->st.height, err);
}

static void app_free(app *a)
{
    svo_cpu_pool_destroy(a->pool);
    if (a->have_gr) {
        svo_gl_shadow_cache_destroy(&a->cache.gl, &a->gr);
        svo_gl_renderer_destroy(&a->gr);
    }
    svo_shadow_cache_lists_free(&a->cache.lists);
    free(a->cache.cpu[0]);
    free(a->cache.cpu[1]);
    svo_gl_context_destroy(&a->gc);
    svo_view_frame_free(&a->frame);
    free(a->texels);
    free(a->masks);
    free(a->means);
    svo_packed_free(&a->packed);
}

static const char *device_name(const app *a)
{
    return a->use_gpu ? a->gr.device : "cpu";
}

/* What a headless run reports (--stats, --json): the settings as rendered, the frame times. */
static void fill_stats(const app *a, int w, int h, int warm, int frames, const double *ms,
                       svo_view_stats *st)
{
    const svo_view_options *o = a->o;
    memset(st, 0, sizeof *st);
    st->version = o->version;
    st->input = o->path;
    memcpy(st->dims, a->packed.dims, sizeof st->dims);
    st->depth = a->packed.depth;
    st->device = device_name(a);
    st->mode = svo_view_mode_name(a->st.mode);
    st->traversal = svo_view_traversal_name(a->st.traversal);
    st->lod = a->st.lod;
    st->step = a->st.step;
    st->filter = a->filter_linear ? "linear" : "nearest";
    st->half = o->half;
    st->composite = svo_view_composite_name(a->st.composite);
    st->sigma_scale = a->st.sigma_scale;
    st->shadows = a->st.shadows;
    st->volume_only = a->st.volume_only;
    st->ray_stop = !a->st.no_ray_stop;
    memcpy(st->eye, a->st.eye, sizeof st->eye);
    memcpy(st->target, a->st.target, sizeof st->target);
    st->fov_degrees = a->st.fov_deg;
    memcpy(st->light, a->st.light, sizeof st->light);
    st->up = svo_view_up_name(a->up);
    st->world_units = o->world_units;
    st->volume_size = a->pl.extent;
    memcpy(st->box_min, a->pl.box_min, sizeof st->box_min);
    memcpy(st->box_max, a->pl.box_max, sizeof st->box_max);
    st->width = w;
    st->height = h;
    st->warmup_frames = warm;
    st->frames = frames;
    st->frame_ms = ms;
    memcpy(st->load_seconds, a->load_seconds, sizeof st->load_seconds);
    st->screenshot = o->screenshot;
    st->optical_depth = o->optical_depth;
    st->stats = o->stats;
    struct rusage ru; /* Linux reports KiB */
    st->peak_rss_bytes = getrusage(RUSAGE_SELF, &ru) == 0 ? (uint64_t)ru.ru_maxrss * 1024u : 0;
    st->lighting = svo_view_lighting_name(a->st.lighting);
    st->shadow_method = svo_view_shadows_name(a->st.shadows);
    st->shadow_step = a->st.shadow_step > 0.0 ? a->st.shadow_step : 2.0 * a->st.step;
    st->albedo = a->st.albedo;
    st->phase_g = a->st.phase_g;
    memcpy(st->light_color, a->st.light_color, sizeof st->light_color);
    memcpy(st->ambient, a->st.ambient, sizeof st->ambient);
    memcpy(st->background, a->st.background, sizeof st->background);
    st->directional = a->st.directional;
    double l = sqrt(a->st.light_dir[0] * a->st.light_dir[0] + a->st.light_dir[1] * a->st.light_dir[1] +
                    a->st.light_dir[2] * a->st.light_dir[2]);
    for (int k = 0; k < 3; k++)
        st->light_dir[k] = l > 0.0 ? a->st.light_dir[k] / l : 0.0;
    st->radiance = o->radiance;
    st->shadow_depth = a->cache.lists.depth > 0 ? a->cache.lists.depth : (int)a->packed.depth;
    st->cache_ms = a->cache.rebuilt ? a->cache.ms : -1.0;
    memcpy(st->cache_texels, a->cache.tex_dims, sizeof st->cache_texels);
}

static svo_status run_headless(app *a, svo_error *err)
{
    const svo_view_options *o = a->o;
    int w = o->width > 0 ? o->width : 640, h = o->height > 0 ? o->height : 480;
    svo_status s = app_load(a, w, h, err);
    if (s != SVO_OK)
        return s;
    a->use_gpu = !o->cpu;
    if (a->use_gpu) {
        svo_error gerr = {0};
        svo_gl_context_options co = {o->egl_platform};
        s = svo_gl_context_headless(&a->gc, &co, &gerr);
        if (s == SVO_OK)
            s = app_start_gpu(a, &gerr);
        if (s != SVO_OK) {
            if (o->gpu_only) {
                if (a->gr.log[0])
                    note(a, "%s", a->gr.log);
                *err = gerr;
                return s;
            }
            note(a, "%s; rendering on the CPU (--cpu)", gerr.message);
            if (a->have_gr)
                svo_gl_renderer_destroy(&a->gr);
            a->have_gr = 0;
            svo_gl_context_destroy(&a->gc);
            a->use_gpu = 0;
        }
    }
    double t0 = now_seconds();
    s = app_prepare_mode(a, a->st.mode, err);
    if (s != SVO_OK)
        return s;
    a->load_seconds[2] = now_seconds() - t0;
    a->gr.want_radiance = o->radiance != NULL;

    int warm = o->stats || o->json ? 1 : 0;
    /* The shadow cache before the frames (as the window makes it at start); when the frames
     * are timed, after a warm-up rebuild, as they come after a warm-up frame. */
    s = app_fill(a, err);
    for (int k = 0; k < 1 + warm && s == SVO_OK; k++) {
        a->cache.valid[a->st.mode] = 0;
        s = app_cache_update(a, err);
    }
    if (s != SVO_OK)
        return s;
    int frames = o->frames > 0 ? o->frames : 1;
    double *ms = calloc((size_t)frames, sizeof *ms);
    if (!ms)
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for frame times");
    for (int k = 0; k < warm + frames && s == SVO_OK; k++) {
        double t0 = now_seconds();
        s = app_render(a, err);
        double t1 = now_seconds();
        if (k == 0)
            a->load_seconds[3] = t1 - t0;
        if (k >= warm)
            ms[k - warm] = 1000.0 * (t1 - t0);
    }
    if (s == SVO_OK && a->use_gpu)
        s = svo_gl_read_frame(&a->gr, &a->frame, err);
    if (s == SVO_OK && o->screenshot)
        s = svo_view_write_png(o->screenshot, &a->frame, err);
    if (s == SVO_OK && o->optical_depth)
        s = svo_view_write_pfm(o->optical_depth, &a->frame, err);
    if (s == SVO_OK && o->radiance)
        s = svo_view_write_radiance_pfm(o->radiance, &a->frame, err);
    if (s == SVO_OK && (o->stats || o->json)) {
        svo_view_stats st;
        fill_stats(a, w, h, warm, frames, ms, &st);
        if (o->stats)
            s = svo_view_write_stats(o->stats, &st, &a->frame, err);
        if (s == SVO_OK && o->json)
            s = svo_view_write_stats("-", &st, &a->frame, err);
    }
    free(ms);
    return s;
}

/* ---- The window. */

typedef struct input {
    int dragging;
    double last_x, last_y;
    double drag_x, drag_y;   /* accumulated since the last frame, pixels */
    double scroll;
    int keys[32];
    int nkeys;
    int resized;
} input;

static void on_key(GLFWwindow *w, int key, int scancode, int action, int mods)
{
    (void)scancode;
    (void)mods;
    input *in = glfwGetWindowUserPointer(w);
    if ((action == GLFW_PRESS || action == GLFW_REPEAT) && in->nkeys < 32)
        in->keys[in->nkeys++] = key;
}

static void on_button(GLFWwindow *w, int button, int action, int mods)
{
    (void)mods;
    input *in = glfwGetWindowUserPointer(w);
    if (button == GLFW_MOUSE_BUTTON_LEFT) {
        in->dragging = action == GLFW_PRESS;
        glfwGetCursorPos(w, &in->last_x, &in->last_y);
    }
}

static void on_cursor(GLFWwindow *w, double x, double y)
{
    input *in = glfwGetWindowUserPointer(w);
    if (in->dragging) {
        in->drag_x += x - in->last_x;
        in->drag_y += y - in->last_y;
    }
    in->last_x = x;
    in->last_y = y;
}

static void on_scroll(GLFWwindow *w, double dx, double dy)
{
    (void)dx;
    input *in = glfwGetWindowUserPointer(w);
    in->scroll += dy;
}

static void on_resize(GLFWwindow *w, int width, int height)
{
    (void)width;
    (void)height;
    input *in = glfwGetWindowUserPointer(w);
    in->resized = 1;
}

static const char keys_help[] =
    "svo-view keys: drag orbit, wheel zoom, arrows/PageUp/PageDown move the light, "
    "M mode, T traversal, F filter, C composite, L lighting, H shadows (ray, cache, off), "
    "-/= step, ,/. sigma, U up axis, R reset view, P screenshot, Q/Esc quit";

static void save_shot(app *a, int *count)
{
    char name[64];
    const char *path = a->o->screenshot;
    if (!path) {
        snprintf(name, sizeof name, "svo-view-%03d.png", (*count)++);
        path = name;
    }
    svo_error err = {0};
    svo_status s = SVO_OK;
    if (a->use_gpu)
        s = svo_gl_read_frame(&a->gr, &a->frame, &err);
    if (s == SVO_OK)
        s = svo_view_write_png(path, &a->frame, &err);
    if (s == SVO_OK)
        note(a, "wrote %s", path);
    else
        note(a, "screenshot: %s", err.message);
}

/* Turns the volume to the next up axis; the camera and light go to that placement's
 * defaults (the old positions were chosen around the old box). */
static int cycle_up(app *a, svo_view_state *initial)
{
    int up = (a->up + 1) % SVO_VIEW_UP_COUNT;
    svo_view_place_options po = {a->o->volume_size, a->o->world_units, up};
    svo_view_placement pl;
    svo_error err = {0};
    if (svo_view_place(&a->packed, &po, &pl, &err) != SVO_OK) {
        note(a, "--up %s: %s", svo_view_up_name(up), err.message);
        return 0;
    }
    svo_view_state d;
    svo_view_state_defaults(&d, &pl, &a->packed, a->st.width, a->st.height);
    a->pl = pl;
    a->up = up;
    memcpy(a->st.eye, d.eye, sizeof d.eye);
    memcpy(a->st.target, d.target, sizeof d.target);
    memcpy(a->st.light, d.light, sizeof d.light);
    *initial = a->st;
    note(a, "up %s", svo_view_up_name(up));
    return 1;
}

/* Handles one key; returns 1 when the picture changes. */
static int handle_key(app *a, GLFWwindow *w, int key, svo_view_state *initial, int *shot)
{
    svo_view_state *st = &a->st;
    double v = a->pl.extent;
    svo_error err = {0};
    switch (key) {
    case GLFW_KEY_ESCAPE:
    case GLFW_KEY_Q:
        glfwSetWindowShouldClose(w, 1);
        return 0;
    case GLFW_KEY_LEFT: st->light[0] -= v / 16.0; return 1;
    case GLFW_KEY_RIGHT: st->light[0] += v / 16.0; return 1;
    case GLFW_KEY_UP: st->light[2] -= v / 16.0; return 1;
    case GLFW_KEY_DOWN: st->light[2] += v / 16.0; return 1;
    case GLFW_KEY_PAGE_UP: st->light[1] += v / 16.0; return 1;
    case GLFW_KEY_PAGE_DOWN: st->light[1] -= v / 16.0; return 1;
    case GLFW_KEY_M: {
        int next = st->mode == SVO_MODE_OCTREE ? SVO_MODE_TEXTURE : SVO_MODE_OCTREE;
        if (app_prepare_mode(a, next, &err) != SVO_OK) {
            note(a, "%s", err.message);
            return 0;
        }
        st->mode = next;
        return 1;
    }
    case GLFW_KEY_T: st->traversal = (st->traversal + 1) % SVO_TRAVERSAL_COUNT; return 1;
    case GLFW_KEY_F:
        a->filter_linear = !a->filter_linear;
        a->cpu.tex_linear = a->filter_linear;
        if (a->use_gpu) {
            svo_gl_set_filter(&a->gr, a->filter_linear);
            if (svo_gl_shadow_cache_filter(&a->cache.gl, a->filter_linear, &err) != SVO_OK)
                note(a, "%s", err.message);
        }
        return 1;
    case GLFW_KEY_C: st->composite = 1 - st->composite; return 1;
    case GLFW_KEY_D: return app_toggle_lod(a);
    case GLFW_KEY_H: /* ray, cache, off; the cache is rebuilt when the frame needs it */
        st->shadows = st->shadows == SVO_SHADOWS_RAY     ? SVO_SHADOWS_CACHE
                      : st->shadows == SVO_SHADOWS_CACHE ? SVO_SHADOWS_OFF
                                                         : SVO_SHADOWS_RAY;
        return 1;
    case GLFW_KEY_L:
        st->lighting = st->lighting == SVO_LIGHTING_SCATTER ? SVO_LIGHTING_ABSORB : SVO_LIGHTING_SCATTER;
        return 1;
    case GLFW_KEY_EQUAL:
    case GLFW_KEY_KP_ADD:
        if (st->step * 1.25 <= v) st->step *= 1.25;
        return 1;
    case GLFW_KEY_MINUS:
    case GLFW_KEY_KP_SUBTRACT:
        if (st->step / 1.25 >= 1e-4 * v) st->step /= 1.25;
        return 1;
    case GLFW_KEY_COMMA: st->sigma_scale /= 1.25; return 1;
    case GLFW_KEY_PERIOD: st->sigma_scale *= 1.25; return 1;
    case GLFW_KEY_R:
        memcpy(st->eye, initial->eye, sizeof st->eye);
        memcpy(st->target, initial->target, sizeof st->target);
        return 1;
    case GLFW_KEY_P: *shot = 1; return 0;
    case GLFW_KEY_U: return cycle_up(a, initial);
    default: return 0;
    }
}

/* The window's loop state. */
typedef struct window {
    input in;
    svo_view_state initial; /* where R puts the camera back */
    int fbw, fbh;           /* framebuffer pixels */
    int tile, tiles;        /* the next GPU tile of the open frame, and their count */
    int frame_open, shot, shots;
    double frame_start, last_ms, title_time;
} window;

/* The GLFW key of a name of svo_view_hooks.keys (n characters), or GLFW_KEY_UNKNOWN. */
static int key_of_name(const char *name, size_t n)
{
    static const struct { const char *name; int key; } named[] = {
        {"RIGHT", GLFW_KEY_RIGHT}, {"LEFT", GLFW_KEY_LEFT}, {"UP", GLFW_KEY_UP}, {"DOWN", GLFW_KEY_DOWN},
        {"PAGE_UP", GLFW_KEY_PAGE_UP}, {"PAGE_DOWN", GLFW_KEY_PAGE_DOWN}, {"ESCAPE", GLFW_KEY_ESCAPE},
        {"MINUS", GLFW_KEY_MINUS}, {"EQUAL", GLFW_KEY_EQUAL}, {"COMMA", GLFW_KEY_COMMA},
        {"PERIOD", GLFW_KEY_PERIOD}};
    if (n == 1 && name[0] >= 'A' && name[0] <= 'Z')
        return GLFW_KEY_A + (name[0] - 'A');
    if (n == 1 && name[0] >= '0' && name[0] <= '9')
        return GLFW_KEY_0 + (name[0] - '0');
    for (size_t i = 0; i < sizeof named / sizeof named[0]; i++)
        if (strlen(named[i].name) == n && strncmp(named[i].name, name, n) == 0)
            return named[i].key;
    return GLFW_KEY_UNKNOWN;
}

/* The next key of the hook's script once the open frame is finished (quits at its end). */
static void scripted_key(app *a, window *w)
{
    const char *k = a->hooks.keys;
    if (!k || w->frame_open || w->in.nkeys > 0)
        return;
    if (!*k) {
        glfwSetWindowShouldClose(a->gc.window, 1);
        return;
    }
    size_t n = strcspn(k, ",");
    int key = key_of_name(k, n), sw = 0, sh = 0;
    if (n > 5 && strncmp(k, "SIZE=", 5) == 0 && sscanf(k + 5, "%dx%d", &sw, &sh) == 2 && sw > 0 && sh > 0) {
        /* A resize, waited for (X answers later), so the next key sees the new size. */
        glfwSetWindowSize(a->gc.window, sw, sh);
        for (int i = 0; i < 50 && (w->fbw != sw || w->fbh != sh) && !w->in.resized; i++) {
            glfwWaitEventsTimeout(0.05);
            glfwGetFramebufferSize(a->gc.window, &w->fbw, &w->fbh);
        }
        w->in.resized = 1;
    } else if (key == GLFW_KEY_UNKNOWN)
        note(a, "SVO_VIEW_KEYS: '%.*s' is not a key name: skipped", (int)n, k);
    else
        w->in.keys[w->in.nkeys++] = key;
    a->hooks.keys = k[n] ? k + n + 1 : k + n;
}

/* Applies the input since the last frame; *changed is 1 when the picture changes. */
static svo_status window_events(app *a, window *w, int *changed, svo_error *err)
{
    GLFWwindow *win = a->gc.window;
    glfwPollEvents();
    scripted_key(a, w);
    *changed = 0;
    for (int k = 0; k < w->in.nkeys; k++)
        *changed |= handle_key(a, win, w->in.keys[k], &w->initial, &w->shot);
    w->in.nkeys = 0;
    if (w->in.drag_x != 0.0 || w->in.drag_y != 0.0) {
        svo_view_orbit(&a->st, -w->in.drag_x * 0.01, w->in.drag_y * 0.01);
        w->in.drag_x = w->in.drag_y = 0.0;
        *changed = 1;
    }
    if (w->in.scroll != 0.0) {
        svo_view_zoom(&a->st, w->in.scroll > 0 ? 0.9 : 1.0 / 0.9);
        w->in.scroll = 0.0;
        *changed = 1;
    }
    if (w->in.resized) {
        w->in.resized = 0;
        glfwGetFramebufferSize(win, &w->fbw, &w->fbh);
        if (w->fbw > 0 && w->fbh > 0 && (w->fbw != a->st.width || w->fbh != a->st.height)) {
            svo_view_frame_free(&a->frame);
            a->st.width = w->fbw;
            a->st.height = w->fbh;
            svo_status s = svo_view_frame_alloc(&a->frame, w->fbw, w->fbh, err);
            if (s == SVO_OK)
                s = svo_gl_renderer_resize(&a->gr, w->fbw, w->fbh, err);
            if (s == SVO_OK)
                s = app_cache_relevel(a, err);
            if (s != SVO_OK)
                return s;
            *changed = 1;
        }
    }
    return SVO_OK;
}

/* The mode, the frame rate and the device in the title, at most 4 times a second; with
 * the cache, its last rebuild's time. */
static void window_title(app *a, window *w)
{
    double t = now_seconds();
    if (t - w->title_time > 0.25) {
        char title[512], cache[64] = "";
        if (a->st.lighting == SVO_LIGHTING_SCATTER && a->st.shadows == SVO_SHADOWS_CACHE &&
            a->cache.rebuilt)
            snprintf(cache, sizeof cache, " (rebuilt in %.0f ms)", a->cache.ms);
        char lod[48] = ""; /* --lod, where the keys left a mode that has it */
        if (a->cpu.scene.shadow.z > 0.0f)
            snprintf(lod, sizeof lod, " lod %.3g", a->st.lod);
        snprintf(title, sizeof title,
                 "svo-view - %s%s%s%s - %s - shadows %s%s - %.1f fps (%.1f ms) - step %.3g - %s",
                 svo_view_mode_name(a->st.mode),
                 a->st.mode == SVO_MODE_OCTREE ? "/" : (a->filter_linear ? "/linear" : "/nearest"),
                 a->st.mode == SVO_MODE_OCTREE ? svo_view_traversal_name(a->st.traversal) : "", lod,
                 a->st.lighting == SVO_LIGHTING_SCATTER ? "scatter"
                                                        : svo_view_composite_name(a->st.composite),
                 svo_view_shadows_name(a->st.shadows), cache, 1000.0 / w->last_ms, w->last_ms,
                 a->st.step, device_name(a));
        glfwSetWindowTitle(a->gc.window, title);
        w->title_time = t;
    }
}

/* Renders the frame's next tiles for about 30 ms (on the CPU: all of it) and shows them;
 * a new frame starts when the picture changed or the last one is done. */
static svo_status window_frame(app *a, window *w, int changed, svo_error *err)
{
    svo_status s;
    if (changed || !w->frame_open) {
        s = app_fill(a, err);
        if (s == SVO_OK)
            s = app_cache_update(a, err); /* after a light move, a sigma change, ... */
        if (s != SVO_OK)
            return s;
        w->frame_open = 1;
        w->tile = 0;
        w->frame_start = now_seconds();
        if (a->use_gpu) {
            s = svo_gl_begin_frame(&a->gr, &a->cpu.scene, err);
            if (s != SVO_OK)
                return s;
            w->tiles = svo_gl_tile_count(&a->gr);
        }
    }
    int done = 0;
    if (a->use_gpu) {
        double budget_end = now_seconds() + 0.030;
        while (w->tile < w->tiles) {
            svo_gl_dispatch_tile(&a->gr, w->tile++);
            glFinish();
            if (now_seconds() > budget_end)
                break;
        }
        done = w->tile >= w->tiles;
    } else {
        s = app_cpu_render(a, err);
        if (s != SVO_OK)
            return s;
        svo_gl_upload_frame(&a->gr, &a->frame);
        done = 1;
    }
    svo_gl_present(&a->gr, w->fbw, w->fbh);
    glfwSwapBuffers(a->gc.window);
    if (done) {
        w->last_ms = 1000.0 * (now_seconds() - w->frame_start);
        w->frame_open = 0;
        if (w->shot) {
            save_shot(a, &w->shots);
            w->shot = 0;
        }
        window_title(a, w);
    }
    return SVO_OK;
}

static svo_status run_window(app *a, svo_error *err)
{
    const svo_view_options *o = a->o;
    int width = o->width > 0 ? o->width : 1024, height = o->height > 0 ? o->height : 768;
    svo_status s = svo_gl_context_window(&a->gc, width, height, "svo-view", err);
    if (s != SVO_OK)
        return s;
    window w;
    memset(&w, 0, sizeof w);
    glfwGetFramebufferSize(a->gc.window, &w.fbw, &w.fbh);
    s = app_load(a, w.fbw, w.fbh, err);
    if (s != SVO_OK)
        return s;
    /* The window needs the GL renderer to present even when --cpu renders. */
    a->use_gpu = 1;
    s = app_start_gpu(a, err);
    if (s != SVO_OK) {
        if (a->gr.log[0])
            note(a, "%s", a->gr.log);
        return s;
    }
    a->use_gpu = !o->cpu;
    s = app_prepare_mode(a, a->st.mode, err);
    if (s != SVO_OK)
        return s;
    note(a, "%s", keys_help);

    GLFWwindow *win = a->gc.window;
    glfwSetWindowUserPointer(win, &w.in);
    glfwSetKeyCallback(win, on_key);
    glfwSetMouseButtonCallback(win, on_button);
    glfwSetCursorPosCallback(win, on_cursor);
    glfwSetScrollCallback(win, on_scroll);
    glfwSetFramebufferSizeCallback(win, on_resize);
    w.initial = a->st;
    while (!glfwWindowShouldClose(win)) {
        int changed;
        s = window_events(a, &w, &changed, err);
        if (s != SVO_OK)
            return s;
        if (w.fbw <= 0 || w.fbh <= 0) {
            glfwWaitEventsTimeout(0.1); /* minimized */
            continue;
        }
        s = window_frame(a, &w, changed, err);
        if (s != SVO_OK)
            return s;
    }
    return SVO_OK;
}

svo_status svo_view_run_hooked(const svo_view_options *o, const svo_view_hooks *hooks,
                               svo_error *err)
{
    app a;
    memset(&a, 0, sizeof a);
    a.o = o;
    if (hooks)
        a.hooks = *hooks;
    svo_status s = o->headless ? run_headless(&a, err) : run_window(&a, err);
    app_free(&a);
    return s;
}

svo_status svo_view_run(const svo_view_options *o, svo_error *err)
{
    return svo_view_run_hooked(o, NULL, err);
}
