#include "view_output.h"

#include <png.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "svo_atomic.h"

svo_status svo_view_frame_alloc(svo_view_frame *f, int width, int height, svo_error *err)
{
    memset(f, 0, sizeof *f);
    if (width < 1 || height < 1 || width > 16384 || height > 16384)
        return svo_error_set(err, SVO_ERR_ARG, "image size %dx%d is outside 1..16384", width,
                             height);
    size_t n = (size_t)width * (size_t)height;
    f->rgba = calloc(n, 4);
    f->aux = calloc(n * 4, sizeof(float));
    if (!f->rgba || !f->aux) {
        svo_view_frame_free(f);
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for a %dx%d frame", width, height);
    }
    f->width = width;
    f->height = height;
    return SVO_OK;
}

svo_status svo_view_frame_want_radiance(svo_view_frame *f, svo_error *err)
{
    if (f->radiance)
        return SVO_OK;
    f->radiance = calloc((size_t)f->width * (size_t)f->height * 4, sizeof(float));
    if (!f->radiance)
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for a %dx%d radiance image",
                             f->width, f->height);
    return SVO_OK;
}

void svo_view_frame_free(svo_view_frame *f)
{
    free(f->rgba);
    free(f->aux);
    free(f->radiance);
    memset(f, 0, sizeof *f);
}

/* libpng reports errors by longjmp; the message is kept for the svo_error. */
typedef struct png_failure {
    jmp_buf jump;
    char message[200];
} png_failure;

static void png_fail(png_structp png, png_const_charp msg)
{
    png_failure *pf = png_get_error_ptr(png);
    snprintf(pf->message, sizeof pf->message, "%s", msg);
    longjmp(pf->jump, 1);
}

static void png_warn(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

static svo_status write_png_stream(FILE *fp, const svo_view_frame *f, const char *path,
                                   svo_error *err)
{
    /* Everything libpng touches across the setjmp is volatile or set before it. */
    png_failure pf;
    pf.message[0] = 0;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &pf, png_fail, png_warn);
    if (!png)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: cannot start libpng", path);
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, NULL);
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: cannot start libpng", path);
    }
    if (setjmp(pf.jump)) {
        png_destroy_write_struct(&png, &info);
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, pf.message);
    }
    png_init_io(png, fp);
    png_set_IHDR(png, info, (png_uint_32)f->width, (png_uint_32)f->height, 8,
                 PNG_COLOR_TYPE_RGB_ALPHA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int j = 0; j < f->height; j++)
        png_write_row(png, f->rgba + (size_t)j * (size_t)f->width * 4);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return SVO_OK;
}

svo_status svo_view_write_png(const char *path, const svo_view_frame *f, svo_error *err)
{
    svo_atomic a;
    svo_status s = svo_atomic_begin(&a, path, err);
    if (s != SVO_OK)
        return s;
    s = write_png_stream(a.stream, f, path, err);
    if (s != SVO_OK) {
        svo_atomic_abort(&a);
        return s;
    }
    return svo_atomic_commit(&a, err);
}

/* A PFM of channels floats per pixel, taken from src (4 floats a pixel, top row first):
 * magic "Pf" (1 channel) or "PF" (3), rows bottom to top, little-endian on every host. */
static svo_status write_pfm_channels(const char *path, const svo_view_frame *f, const float *src,
                                     int channels, svo_error *err)
{
    size_t w = (size_t)f->width, n = w * (size_t)channels;
    float *row = malloc(n * sizeof(float));
    if (!row)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: no memory", path);
    svo_atomic a;
    svo_status s = svo_atomic_begin(&a, path, err);
    if (s != SVO_OK) {
        free(row);
        return s;
    }
    char header[64];
    int hn = snprintf(header, sizeof header, "%s\n%d %d\n-1.0\n", channels == 1 ? "Pf" : "PF",
                      f->width, f->height);
    s = svo_atomic_write(&a, header, (size_t)hn, err);
    for (int j = f->height - 1; j >= 0 && s == SVO_OK; j--) {
        for (size_t k = 0; k < n; k++) {
            float v = src[((size_t)j * w + k / (size_t)channels) * 4 + k % (size_t)channels];
            uint32_t x;
            memcpy(&x, &v, 4);
            unsigned char b[4] = {(unsigned char)x, (unsigned char)(x >> 8),
                                  (unsigned char)(x >> 16), (unsigned char)(x >> 24)};
            memcpy(&row[k], b, 4);
        }
        s = svo_atomic_write(&a, row, n * sizeof(float), err);
    }
    free(row);
    if (s != SVO_OK) {
        svo_atomic_abort(&a);
        return s;
    }
    return svo_atomic_commit(&a, err);
}

svo_status svo_view_write_pfm(const char *path, const svo_view_frame *f, svo_error *err)
{
    return write_pfm_channels(path, f, f->aux, 1, err);
}

svo_status svo_view_write_radiance_pfm(const char *path, const svo_view_frame *f,
                                       svo_error *err)
{
    if (!f->radiance)
        return svo_error_set(err, SVO_ERR_ARG, "%s: the frame has no radiance image", path);
    return write_pfm_channels(path, f, f->radiance, 3, err);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

double svo_view_median(const double *v, int n)
{
    if (n <= 0)
        return 0.0;
    double *c = malloc((size_t)n * sizeof *c);
    if (!c)
        return v[0];
    memcpy(c, v, (size_t)n * sizeof *c);
    qsort(c, (size_t)n, sizeof *c, cmp_double);
    double m = n % 2 ? c[n / 2] : 0.5 * (c[n / 2 - 1] + c[n / 2]);
    free(c);
    return m;
}

/* A growing text buffer; failed is set once an allocation fails. */
typedef struct text {
    char *p;
    size_t n, cap;
    int failed;
} text;

static void put(text *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void put(text *t, const char *fmt, ...)
{
    if (t->failed)
        return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int k = vsnprintf(t->p ? t->p + t->n : NULL, t->p ? t->cap - t->n : 0, fmt, ap);
        va_end(ap);
        if (k < 0) {
            t->failed = 1;
            return;
        }
        if (t->p && t->n + (size_t)k < t->cap) {
            t->n += (size_t)k;
            return;
        }
        size_t cap = (t->cap ? t->cap : 4096) * 2 + (size_t)k;
        char *p = realloc(t->p, cap);
        if (!p) {
            t->failed = 1;
            return;
        }
        t->p = p;
        t->cap = cap;
    }
}

/* s as a JSON string literal, or null. */
static void put_string(text *t, const char *s)
{
    if (!s) {
        put(t, "null");
        return;
    }
    put(t, "\"");
    for (; *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\')
            put(t, "\\%c", ch);
        else if (ch < 0x20)
            put(t, "\\u%04x", ch);
        else
            put(t, "%c", ch);
    }
    put(t, "\"");
}

static void put_vec3(text *t, const double v[3])
{
    put(t, "[%.17g, %.17g, %.17g]", v[0], v[1], v[2]);
}

static const char *json_bool(int v) { return v ? "true" : "false"; }

/* The lighting's keys, after ray_stop: lighting, the scatter model's and texture mode's
 * shadow step (with scatter), the shadow method, the background. */
static void put_lighting(text *t, const svo_view_stats *s, int texture)
{
    put(t, ",\n  \"lighting\": ");
    put_string(t, s->lighting);
    int scatter = s->lighting && strcmp(s->lighting, "scatter") == 0;
    if (scatter) {
        put(t, ",\n  \"albedo\": %.17g,\n  \"phase_g\": %.17g,\n  \"light_color\": ", s->albedo,
            s->phase_g);
        put_vec3(t, s->light_color);
        put(t, ",\n  \"ambient\": ");
        put_vec3(t, s->ambient);
    }
    put(t, ",\n  \"shadow_method\": ");
    put_string(t, s->shadow_method);
    if (texture && scatter) /* absorb's platform shadows march at the step */
        put(t, ",\n  \"shadow_step\": %.9g", s->shadow_step);
    if (scatter && s->shadow_method && strcmp(s->shadow_method, "cache") == 0) {
        if (texture)
            put(t, ",\n  \"cache_texels\": [%d, %d, %d]", (int)s->cache_texels[0],
                (int)s->cache_texels[1], (int)s->cache_texels[2]);
        else
            put(t, ",\n  \"shadow_depth\": %d", s->shadow_depth);
        if (s->cache_ms >= 0.0)
            put(t, ",\n  \"cache_ms\": %.6f", s->cache_ms);
    }
    put(t, ",\n  \"background\": ");
    put_vec3(t, s->background);
}

svo_status svo_view_write_stats(const char *path, const svo_view_stats *s,
                                const svo_view_frame *f, svo_error *err)
{
    size_t n = (size_t)f->width * (size_t)f->height;
    double nodes_sum = 0, nodes_max = 0, samples_sum = 0, samples_max = 0;
    for (size_t i = 0; i < n; i++) {
        double nv = f->aux[i * 4 + 1], sv = f->aux[i * 4 + 2];
        nodes_sum += nv;
        samples_sum += sv;
        if (nv > nodes_max) nodes_max = nv;
        if (sv > samples_max) samples_max = sv;
    }
    double mn = 0, mx = 0;
    for (int i = 0; i < s->frames; i++) {
        double v = s->frame_ms[i];
        if (i == 0 || v < mn) mn = v;
        if (i == 0 || v > mx) mx = v;
    }
    int texture = s->mode && strcmp(s->mode, "texture") == 0;
    text t = {0};
    put(&t, "{\n  \"tool\": ");
    put_string(&t, s->tool ? s->tool : "svo-view");
    put(&t, ",\n  \"version\": ");
    put_string(&t, s->version);
    put(&t, ",\n  \"schema\": %d,\n  \"input\": ", SVO_VIEW_JSON_SCHEMA);
    put_string(&t, s->input);
    put(&t, ",\n  \"dims\": [%d, %d, %d],\n  \"depth\": %u,\n  \"device\": ", (int)s->dims[0],
        (int)s->dims[1], (int)s->dims[2], (unsigned)s->depth);
    put_string(&t, s->device);
    put(&t, ",\n  \"width\": %d,\n  \"height\": %d,\n  \"mode\": ", s->width, s->height);
    put_string(&t, s->mode);
    if (texture) {
        put(&t, ",\n  \"step\": %.9g,\n  \"filter\": ", s->step);
        put_string(&t, s->filter);
        put(&t, ",\n  \"half\": %s", json_bool(s->half));
    } else {
        put(&t, ",\n  \"traversal\": ");
        put_string(&t, s->traversal);
        if (s->lod > 0.0)
            put(&t, ",\n  \"lod\": %.9g", s->lod);
    }
    put(&t, ",\n  \"composite\": ");
    put_string(&t, s->composite);
    put(&t, ",\n  \"sigma_scale\": %.9g,\n  \"shadows\": %s,\n  \"volume_only\": %s,\n"
        "  \"ray_stop\": %s", s->sigma_scale, json_bool(s->shadows), json_bool(s->volume_only),
        json_bool(s->ray_stop));
    put_lighting(&t, s, texture);
    put(&t, ",\n  \"camera\": {\"eye\": ");
    put_vec3(&t, s->eye);
    put(&t, ", \"target\": ");
    put_vec3(&t, s->target);
    put(&t, ", \"fov_degrees\": %.17g},\n  \"%s\": ", s->fov_degrees,
        s->directional ? "light_dir" : "light");
    put_vec3(&t, s->directional ? s->light_dir : s->light);
    put(&t, ",\n  \"placement\": {\"up\": ");
    put_string(&t, s->up);
    put(&t, ", \"world_units\": %s, \"volume_size\": %.17g, \"box_min\": ",
        json_bool(s->world_units), s->volume_size);
    put_vec3(&t, s->box_min);
    put(&t, ", \"box_max\": ");
    put_vec3(&t, s->box_max);
    put(&t, "},\n  \"warmup_frames\": %d,\n  \"frames\": %d,\n"
        "  \"frame_ms\": {\"median\": %.6f, \"min\": %.6f, \"max\": %.6f, \"all\": [",
        s->warmup_frames, s->frames, svo_view_median(s->frame_ms, s->frames), mn, mx);
    for (int i = 0; i < s->frames; i++)
        put(&t, "%s%.6f", i ? ", " : "", s->frame_ms[i]);
    put(&t, "]},\n  \"read_seconds\": %.6f,\n  \"setup_seconds\": %.6f,\n  \"prepare_seconds\": %.6f,\n"
        "  \"first_frame_seconds\": %.6f,\n", s->load_seconds[0], s->load_seconds[1],
        s->load_seconds[2], s->load_seconds[3]);
    if (!texture) /* texture mode reads no nodes */
        put(&t, "  \"nodes_visited\": {\"mean\": %.6f, \"max\": %.0f},\n",
            n ? nodes_sum / (double)n : 0.0, nodes_max);
    put(&t, "  \"samples_taken\": {\"mean\": %.6f, \"max\": %.0f},\n  \"outputs\": {",
        n ? samples_sum / (double)n : 0.0, samples_max);
    const char *names[4] = {"screenshot", "optical_depth", "radiance", "stats"};
    const char *files[4] = {s->screenshot, s->optical_depth, s->radiance, s->stats};
    for (int i = 0, k = 0; i < 4; i++) {
        if (!files[i])
            continue;
        put(&t, "%s\"%s\": ", k++ ? ", " : "", names[i]);
        put_string(&t, files[i]);
    }
    put(&t, "},\n  \"peak_rss_bytes\": %llu\n}\n", (unsigned long long)s->peak_rss_bytes);
    if (t.failed) {
        free(t.p);
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: no memory for the report", path);
    }
    svo_atomic a;
    svo_status st = svo_atomic_begin_text(&a, path, err); /* "-" on a terminal is fine */
    if (st == SVO_OK) {
        st = svo_atomic_write(&a, t.p, t.n, err);
        if (st == SVO_OK)
            st = svo_atomic_commit(&a, err);
        else
            svo_atomic_abort(&a);
    }
    free(t.p);
    return st;
}
