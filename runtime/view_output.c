#include "view_output.h"

#include <png.h>
#include <setjmp.h>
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

void svo_view_frame_free(svo_view_frame *f)
{
    free(f->rgba);
    free(f->aux);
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

svo_status svo_view_write_pfm(const char *path, const svo_view_frame *f, svo_error *err)
{
    size_t w = (size_t)f->width;
    float *row = malloc(w * sizeof(float));
    if (!row)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: no memory", path);
    svo_atomic a;
    svo_status s = svo_atomic_begin(&a, path, err);
    if (s != SVO_OK) {
        free(row);
        return s;
    }
    char header[64];
    int n = snprintf(header, sizeof header, "Pf\n%d %d\n-1.0\n", f->width, f->height);
    s = svo_atomic_write(&a, header, (size_t)n, err);
    for (int j = f->height - 1; j >= 0 && s == SVO_OK; j--) {
        for (size_t i = 0; i < w; i++) {
            float v = f->aux[((size_t)j * w + i) * 4];
            /* Little-endian on every host. */
            uint32_t x;
            memcpy(&x, &v, 4);
            unsigned char b[4] = {(unsigned char)x, (unsigned char)(x >> 8),
                                  (unsigned char)(x >> 16), (unsigned char)(x >> 24)};
            memcpy(&row[i], b, 4);
        }
        s = svo_atomic_write(&a, row, w * sizeof(float), err);
    }
    free(row);
    if (s != SVO_OK) {
        svo_atomic_abort(&a);
        return s;
    }
    return svo_atomic_commit(&a, err);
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

static void json_string(char *out, size_t cap, const char *s)
{
    size_t o = 0;
    for (; s && *s && o + 7 < cap; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\') {
            out[o++] = '\\';
            out[o++] = (char)ch;
        } else if (ch < 0x20) {
            o += (size_t)snprintf(out + o, cap - o, "\\u%04x", ch);
        } else {
            out[o++] = (char)ch;
        }
    }
    out[o] = 0;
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
    size_t cap = 4096 + (size_t)s->frames * 24;
    char *buf = malloc(cap);
    if (!buf)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: no memory", path);
    char dev[300], mode[64], trav[64];
    json_string(dev, sizeof dev, s->device);
    json_string(mode, sizeof mode, s->mode);
    json_string(trav, sizeof trav, s->traversal);
    size_t o = (size_t)snprintf(buf, cap,
        "{\n  \"device\": \"%s\",\n  \"mode\": \"%s\",\n  \"traversal\": \"%s\",\n"
        "  \"width\": %d,\n  \"height\": %d,\n  \"volume_size\": %.9g,\n"
        "  \"sigma_scale\": %.9g,\n  \"step\": %.9g,\n  \"warmup_frames\": %d,\n"
        "  \"frames\": %d,\n  \"frame_ms\": {\"median\": %.6f, \"min\": %.6f, \"max\": %.6f, "
        "\"all\": [",
        dev, mode, trav, s->width, s->height, s->volume_size, s->sigma_scale, s->step,
        s->warmup_frames, s->frames, svo_view_median(s->frame_ms, s->frames), mn, mx);
    for (int i = 0; i < s->frames && o < cap; i++)
        o += (size_t)snprintf(buf + o, cap - o, "%s%.6f", i ? ", " : "", s->frame_ms[i]);
    if (o < cap)
        o += (size_t)snprintf(buf + o, cap - o,
            "]},\n  \"nodes_visited\": {\"mean\": %.6f, \"max\": %.0f},\n"
            "  \"samples_taken\": {\"mean\": %.6f, \"max\": %.0f}\n}\n",
            n ? nodes_sum / (double)n : 0.0, nodes_max, n ? samples_sum / (double)n : 0.0,
            samples_max);
    if (o >= cap) {
        free(buf);
        return svo_error_set(err, SVO_ERR_LIMIT, "%s: stats too long", path);
    }
    svo_atomic a;
    svo_status st = svo_atomic_begin_text(&a, path, err); /* "-" on a terminal is fine */
    if (st == SVO_OK) {
        st = svo_atomic_write(&a, buf, o, err);
        if (st == SVO_OK)
            st = svo_atomic_commit(&a, err);
        else
            svo_atomic_abort(&a);
    }
    free(buf);
    return st;
}
