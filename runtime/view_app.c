#include "view_app.h"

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

void svo_view_options_defaults(svo_view_options *o)
{
    memset(o, 0, sizeof *o);
    o->mode = SVO_MODE_OCTREE;
    o->traversal = SVO_TRAVERSAL_DEFAULT;
    o->composite = SVO_COMPOSITE_BEER;
}

typedef struct app {
    const svo_view_options *o;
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
    svo_cpu_ctx cpu;
    svo_view_frame frame;
    int up; /* the placement's svo_view_up (the U key cycles it) */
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

static svo_status app_load(app *a, int width, int height, svo_error *err)
{
    const svo_view_options *o = a->o;
    svo_status s = svo_packed_read(o->path, NULL, &a->packed, NULL, err);
    if (s != SVO_OK)
        return s;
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
    a->st.traversal = o->traversal;
    a->st.composite = o->composite;
    a->st.shadows = !o->no_shadows;
    a->st.volume_only = o->volume_only;
    a->st.no_ray_stop = o->no_ray_stop;
    a->filter_linear = o->filter_linear;
    a->cpu.tex_linear = o->filter_linear;
    return svo_view_frame_alloc(&a->frame, width, height, err);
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
        if (a->use_gpu && !a->gr.has_octree)
            return svo_gl_upload_octree(&a->gr, &a->packed, err);
        return SVO_OK;
    }
    if (!a->texels) {
        svo_status s = svo_view_make_texels(&a->packed, a->o->half, &a->texels, err);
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

/* One whole frame, waited for. */
static svo_status app_render(app *a, svo_error *err)
{
    svo_status s = app_fill(a, err);
    if (s != SVO_OK)
        return s;
    if (!a->use_gpu)
        return svo_cpu_render(&a->cpu, a->o->threads, &a->frame, err);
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
    return svo_gl_renderer_resize(&a->gr, a->st.width, a->st.height, err);
}

static void app_free(app *a)
{
    if (a->have_gr)
        svo_gl_renderer_destroy(&a->gr);
    svo_gl_context_destroy(&a->gc);
    svo_view_frame_free(&a->frame);
    free(a->texels);
    free(a->masks);
    svo_packed_free(&a->packed);
}

static const char *device_name(const app *a)
{
    return a->use_gpu ? a->gr.device : "cpu";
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
        s = svo_gl_context_headless(&a->gc, &gerr);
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
    s = app_prepare_mode(a, a->st.mode, err);
    if (s != SVO_OK)
        return s;

    int warm = o->stats || o->json ? 1 : 0;
    int frames = o->frames > 0 ? o->frames : 1;
    double *ms = calloc((size_t)frames, sizeof *ms);
    if (!ms)
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for frame times");
    for (int k = 0; k < warm + frames && s == SVO_OK; k++) {
        double t0 = now_seconds();
        s = app_render(a, err);
        double t1 = now_seconds();
        if (k >= warm)
            ms[k - warm] = 1000.0 * (t1 - t0);
    }
    if (s == SVO_OK && a->use_gpu)
        s = svo_gl_read_frame(&a->gr, &a->frame, err);
    if (s == SVO_OK && o->screenshot)
        s = svo_view_write_png(o->screenshot, &a->frame, err);
    if (s == SVO_OK && o->optical_depth)
        s = svo_view_write_pfm(o->optical_depth, &a->frame, err);
    if (s == SVO_OK && (o->stats || o->json)) {
        svo_view_stats st = {0};
        st.version = o->version;
        st.input = o->path;
        memcpy(st.dims, a->packed.dims, sizeof st.dims);
        st.depth = a->packed.depth;
        st.device = device_name(a);
        st.mode = svo_view_mode_name(a->st.mode);
        st.traversal = svo_view_traversal_name(a->st.traversal);
        st.step = a->st.step;
        st.filter = a->filter_linear ? "linear" : "nearest";
        st.half = o->half;
        st.composite = svo_view_composite_name(a->st.composite);
        st.sigma_scale = a->st.sigma_scale;
        st.shadows = a->st.shadows;
        st.volume_only = a->st.volume_only;
        st.ray_stop = !a->st.no_ray_stop;
        memcpy(st.eye, a->st.eye, sizeof st.eye);
        memcpy(st.target, a->st.target, sizeof st.target);
        st.fov_degrees = a->st.fov_deg;
        memcpy(st.light, a->st.light, sizeof st.light);
        st.up = svo_view_up_name(a->up);
        st.world_units = o->world_units;
        st.volume_size = a->pl.extent;
        memcpy(st.box_min, a->pl.box_min, sizeof st.box_min);
        memcpy(st.box_max, a->pl.box_max, sizeof st.box_max);
        st.width = w;
        st.height = h;
        st.warmup_frames = warm;
        st.frames = frames;
        st.frame_ms = ms;
        st.screenshot = o->screenshot;
        st.optical_depth = o->optical_depth;
        st.stats = o->stats;
        struct rusage ru; /* Linux reports KiB */
        st.peak_rss_bytes = getrusage(RUSAGE_SELF, &ru) == 0 ? (uint64_t)ru.ru_maxrss * 1024u : 0;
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
    "M mode, T traversal, F filter, C composite, H shadows, -/= step, ,/. sigma, "
    "U up axis, R reset view, P screenshot, Q/Esc quit";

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

/* Handles one key; returns 1 when the picture changes. */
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
        if (a->use_gpu)
            svo_gl_set_filter(&a->gr, a->filter_linear);
        return 1;
    case GLFW_KEY_C: st->composite = 1 - st->composite; return 1;
    case GLFW_KEY_H: st->shadows = !st->shadows; return 1;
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

static svo_status run_window(app *a, svo_error *err)
{
    const svo_view_options *o = a->o;
    int w = o->width > 0 ? o->width : 1024, h = o->height > 0 ? o->height : 768;
    svo_status s = svo_gl_context_window(&a->gc, w, h, "svo-view", err);
    if (s != SVO_OK)
        return s;
    int fbw, fbh;
    glfwGetFramebufferSize(a->gc.window, &fbw, &fbh);
    s = app_load(a, fbw, fbh, err);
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
    input in;
    memset(&in, 0, sizeof in);
    glfwSetWindowUserPointer(win, &in);
    glfwSetKeyCallback(win, on_key);
    glfwSetMouseButtonCallback(win, on_button);
    glfwSetCursorPosCallback(win, on_cursor);
    glfwSetScrollCallback(win, on_scroll);
    glfwSetFramebufferSizeCallback(win, on_resize);

    svo_view_state initial = a->st;
    int tile = 0, tiles = 0, frame_open = 0, shot = 0, shots = 0;
    double frame_start = 0.0, last_ms = 0.0, title_time = 0.0;
    while (!glfwWindowShouldClose(win)) {
        glfwPollEvents();
        int changed = 0;
        for (int k = 0; k < in.nkeys; k++)
            changed |= handle_key(a, win, in.keys[k], &initial, &shot);
        in.nkeys = 0;
        if (in.drag_x != 0.0 || in.drag_y != 0.0) {
            svo_view_orbit(&a->st, -in.drag_x * 0.01, in.drag_y * 0.01);
            in.drag_x = in.drag_y = 0.0;
            changed = 1;
        }
        if (in.scroll != 0.0) {
            svo_view_zoom(&a->st, in.scroll > 0 ? 0.9 : 1.0 / 0.9);
            in.scroll = 0.0;
            changed = 1;
        }
        if (in.resized) {
            in.resized = 0;
            glfwGetFramebufferSize(win, &fbw, &fbh);
            if (fbw > 0 && fbh > 0 && (fbw != a->st.width || fbh != a->st.height)) {
                svo_view_frame_free(&a->frame);
                a->st.width = fbw;
                a->st.height = fbh;
                s = svo_view_frame_alloc(&a->frame, fbw, fbh, err);
                if (s == SVO_OK)
                    s = svo_gl_renderer_resize(&a->gr, fbw, fbh, err);
                if (s != SVO_OK)
                    return s;
                changed = 1;
            }
        }
        if (fbw <= 0 || fbh <= 0) {
            glfwWaitEventsTimeout(0.1); /* minimized */
            continue;
        }
        if (changed || !frame_open) {
            s = app_fill(a, err);
            if (s != SVO_OK)
                return s;
            frame_open = 1;
            tile = 0;
            frame_start = now_seconds();
            if (a->use_gpu) {
                s = svo_gl_begin_frame(&a->gr, &a->cpu.scene, err);
                if (s != SVO_OK)
                    return s;
                tiles = svo_gl_tile_count(&a->gr);
            }
        }
        int done = 0;
        if (a->use_gpu) {
            /* Dispatch tiles for about 30 ms, then go back to the events. */
            double budget_end = now_seconds() + 0.030;
            while (tile < tiles) {
                svo_gl_dispatch_tile(&a->gr, tile++);
                glFinish();
                if (now_seconds() > budget_end)
                    break;
            }
            done = tile >= tiles;
        } else {
            s = svo_cpu_render(&a->cpu, o->threads, &a->frame, err);
            if (s != SVO_OK)
                return s;
            svo_gl_upload_frame(&a->gr, &a->frame);
            done = 1;
        }
        svo_gl_present(&a->gr, fbw, fbh);
        glfwSwapBuffers(win);
        if (done) {
            last_ms = 1000.0 * (now_seconds() - frame_start);
            frame_open = 0;
            if (shot) {
                save_shot(a, &shots);
                shot = 0;
            }
            double t = now_seconds();
            if (t - title_time > 0.25) {
                char title[512];
                snprintf(title, sizeof title,
                         "svo-view - %s%s%s - %s - %.1f fps (%.1f ms) - step %.3g - %s",
                         svo_view_mode_name(a->st.mode),
                         a->st.mode == SVO_MODE_OCTREE ? "/" : (a->filter_linear ? "/linear" : "/nearest"),
                         a->st.mode == SVO_MODE_OCTREE ? svo_view_traversal_name(a->st.traversal) : "",
                         svo_view_composite_name(a->st.composite), 1000.0 / last_ms, last_ms,
                         a->st.step, device_name(a));
                glfwSetWindowTitle(win, title);
                title_time = t;
            }
        }
    }
    return SVO_OK;
}

svo_status svo_view_run(const svo_view_options *o, svo_error *err)
{
    app a;
    memset(&a, 0, sizeof a);
    a.o = o;
    svo_status s = o->headless ? run_headless(&a, err) : run_window(&a, err);
    app_free(&a);
    return s;
}
