/* lit.c - svo-accuracy lit and lit-compare: the double-precision reference of the lit image
 * (issue 15), independent of the renderer: its own camera rays, its own walk over the voxel
 * lattice, its own shadow walks. Only the placement (svo_view_place), the default camera,
 * light and sigma (svo_view_state_defaults) and the background are svo-view's, so both
 * look at the same scene.
 *
 *   svo-accuracy lit FILE.svo --size WxH -o REF.pfm [options]
 *       the radiance (linear RGB) of every pixel of the scene svo-view --volume-only
 *       renders: the smoke over the background, no platform. Per camera ray, over every
 *       voxel it crosses (nearest: one constant density rho per voxel of the decoded grid),
 *       N equal sub-intervals of length dl; on each
 *           C += T_cam(start) (1 - exp(-sigma rho dl)) A (p light_color T_light(mid) + ambient)
 *       (exact for the constant density), then C += T_cam(end) background. T_light at each
 *       sub-interval's midpoint is exp(-sigma * the exact sum of density times length) of
 *       its own walk to the light (a point light: the segment to it; a directional one: to
 *       the volume's exit). p is Henyey-Greenstein times 4 pi between the light's direction
 *       of travel and the direction back to the eye. The ray never stops early: compare
 *       with renders made with svo-view --no-ray-stop (with the stop, what lies past
 *       opacity 0.999 is missing from the render). --lighting absorb gives today's image
 *       instead: smoke (0.92, 0.92, 0.94) over the background at opacity 1 - T_cam(end).
 *       Options (defaults are svo-view's):
 *         --lighting absorb|scatter (scatter)  --albedo A (0.9; 0..1)
 *         --light X,Y,Z (svo-view's default light) | --light-dir X,Y,Z (toward the light)
 *         --light-color R,G,B (1,1,1)  --phase-g G (0; -0.99..0.99)
 *         --ambient R,G,B (0.15 each)  --background R,G,B (0.18,0.22,0.30)
 *         --sigma-scale S (svo_view_default_sigma)  --eye X,Y,Z --target X,Y,Z --fov DEG
 *         --volume-size V | --world-units  --up AXIS  --subsamples N (16; 16..65536)
 *         --supersample N (1; 1..64): the mean radiance of N x N rays per pixel, through
 *         the centres of an N x N grid over it (what the pixel covers: --lod's reference)
 *         --threads N (0: one per online CPU; the image does not depend on it)
 *   svo-accuracy lit-compare REF.pfm GOT.pfm [--max-abs E]
 *       prints "mean_abs,max_abs,mean_abs8,max_abs8,psnr8,worst_i,worst_j": the mean and
 *       largest |got - ref| over every channel of every pixel of two 3-channel PFMs, the same
 *       of their 8-bit encodings (clamp to [0, 1], * 255 + 0.5, truncated; NaN encodes as
 *       0), the PSNR (dB) of the 8-bit images ("inf" when equal) and the pixel of the
 *       largest linear error (j = 0 the top row). Exit 1 when max_abs > E (or is NaN).
 */
#include "lit.h"

#include <math.h>
#include <pthread.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "svo_oracle_image.h"
#include "svo_oracle_ray.h"
#include "svo_packed.h"
#include "tool_util.h"
#include "view_scene.h"

#define LIT_MAX_THREADS 256
/* exp(-x) is 0 in double beyond this: a shadow walk stops there. */
#define LIT_TAU_ZERO 800.0

static const double lit_smoke[3] = {0.92, 0.92, 0.94};
/* svo_view_scene_fill's background, the colour behind the smoke in svo-view today. */
static const double lit_default_background[3] = {0.18, 0.22, 0.30};

typedef struct lit_options {
    const char *in, *out;
    int width, height;
    int absorb;
    int has_light, has_light_dir, has_eye, has_target, world_units, up;
    double light[3], light_dir[3], light_color[3], ambient[3], background[3];
    double eye[3], target[3];
    double albedo, phase_g, sigma, fov, volume_size;
    int subsamples, threads, supersample;
} lit_options;

/* What a pixel needs, resolved: the grid, the lattice map, the camera and the light. */
typedef struct lit_scene {
    int n[3];
    const float *v;
    double m[12];           /* rows of [M^-1 | -M^-1 b]: scene to lattice */
    double eye[3], eye_lat[3];
    svo_oracle_camera cam;
    int width, height;
    int absorb, directional;
    int lit;                /* 0: albedo or light colour 0, so no light reaches the eye */
    double light[3];        /* point: scene position; directional: unit vector toward it */
    double light_lat[3];    /* point: lattice position; directional: lattice image of light */
    double light_color[3], ambient[3], background[3];
    double albedo, g, sigma;
    int subsamples;
    int supersample;        /* rays per pixel per axis (the mean of their radiance) */
} lit_scene;

/* ---- the lattice walk ---- */

/* One ray through the voxels of [0, n)^3 in lattice space, piece by piece; t is the ray's
 * parameter (the scene distance for the camera and directional light, a fraction of the
 * segment for a point light). Cells are half-open, as the lattice's are. */
typedef struct lit_walk {
    double o[3], d[3], tn[3];
    int idx[3], step[3];
    double t, t1;
} lit_walk;

/* Clips [t0, t1] to the grid's box; 0 when the ray misses it. */
static int walk_begin(lit_walk *w, const lit_scene *s, const double o[3], const double d[3],
                      double t0, double t1)
{
    const double lo[3] = {0.0, 0.0, 0.0}, hi[3] = {s->n[0], s->n[1], s->n[2]};
    double b0, b1;
    if (!svo_oracle_slab(o, d, lo, hi, &b0, &b1))
        return 0;
    t0 = fmax(t0, b0);
    t1 = fmin(t1, b1);
    if (!(t0 < t1))
        return 0;
    for (int a = 0; a < 3; a++) {
        w->o[a] = o[a];
        w->d[a] = d[a];
        double u = floor(o[a] + d[a] * t0);
        int i = u < 0.0 ? 0 : (u >= (double)s->n[a] ? s->n[a] - 1 : (int)u);
        w->idx[a] = i;
        w->step[a] = d[a] > 0.0 ? 1 : (d[a] < 0.0 ? -1 : 0);
        w->tn[a] = d[a] != 0.0 ? ((double)(i + (d[a] > 0.0)) - o[a]) / d[a] : INFINITY;
    }
    w->t = t0;
    w->t1 = t1;
    return 1;
}

/* The next piece [*ta, *tb] and its voxel's density; 0 when the walk is done. A rounding
 * at the entry can make the first piece empty (*tb == *ta); it is still returned. */
static int walk_next(lit_walk *w, const lit_scene *s, double *ta, double *tb, double *rho)
{
    if (!(w->t < w->t1))
        return 0;
    double tmin = fmin(w->tn[0], fmin(w->tn[1], w->tn[2]));
    *ta = w->t;
    *tb = fmax(fmin(tmin, w->t1), w->t);
    *rho = s->v[((size_t)w->idx[2] * (size_t)s->n[1] + (size_t)w->idx[1]) * (size_t)s->n[0] +
                (size_t)w->idx[0]];
    w->t = *tb >= w->t1 ? w->t1 : *tb;
    /* Every axis whose plane lies at tmin is crossed: an edge or a corner in one step. */
    for (int a = 0; a < 3; a++) {
        if (w->tn[a] > tmin)
            continue;
        w->idx[a] += w->step[a];
        if (w->idx[a] < 0 || w->idx[a] >= s->n[a]) {
            w->t = w->t1;
            break;
        }
        w->tn[a] = ((double)(w->idx[a] + (w->step[a] > 0)) - w->o[a]) / w->d[a];
    }
    return 1;
}

/* ---- the model ---- */

static void to_lattice_point(const double m[12], const double p[3], double out[3])
{
    for (int a = 0; a < 3; a++)
        out[a] = m[4 * a] * p[0] + m[4 * a + 1] * p[1] + m[4 * a + 2] * p[2] + m[4 * a + 3];
}

static void to_lattice_dir(const double m[12], const double v[3], double out[3])
{
    for (int a = 0; a < 3; a++)
        out[a] = m[4 * a] * v[0] + m[4 * a + 1] * v[1] + m[4 * a + 2] * v[2];
}

/* Henyey-Greenstein times 4 pi: 1 for g = 0. */
static double phase_hg(double g, double cos_theta)
{
    double k = 1.0 + g * g - 2.0 * g * cos_theta;
    return (1.0 - g * g) / (k * sqrt(k));
}

/* T_light at x (scene xs, lattice xl) and the phase there for the camera direction d. */
static void light_at(const lit_scene *s, const double xs[3], const double xl[3],
                     const double d[3], double *t_light, double *phase)
{
    double dl[3], w_in[3], len = 1.0, t1 = INFINITY;
    if (s->directional) {
        memcpy(dl, s->light_lat, sizeof dl);
        for (int a = 0; a < 3; a++)
            w_in[a] = -s->light[a];
    } else {
        double v[3];
        for (int a = 0; a < 3; a++) {
            v[a] = xs[a] - s->light[a];
            dl[a] = s->light_lat[a] - xl[a];
        }
        len = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        t1 = 1.0;
        if (!(len > 0.0)) { /* at the light itself: nothing between, no direction */
            *t_light = 1.0;
            *phase = 1.0;
            return;
        }
        for (int a = 0; a < 3; a++)
            w_in[a] = v[a] / len;
    }
    *phase = phase_hg(s->g, -(w_in[0] * d[0] + w_in[1] * d[1] + w_in[2] * d[2]));
    double sum = 0.0, ta, tb, rho;
    lit_walk w;
    double scale = s->sigma * len;
    if (walk_begin(&w, s, xl, dl, 0.0, t1))
        while (walk_next(&w, s, &ta, &tb, &rho) && scale * sum < LIT_TAU_ZERO)
            sum += (double)rho * (tb - ta);
    *t_light = exp(-scale * sum);
}

/* The scattering of one voxel's piece [ta, tb] of density rho into c; *tcam is the camera
 * transmittance at ta on entry, at tb on return. */
static void scatter_piece(const lit_scene *s, const double d[3], const double ld[3], double ta,
                          double tb, double rho, double *tcam, double c[3])
{
    int n = s->subsamples;
    double dl = (tb - ta) / n, k = s->sigma * rho * dl;
    double absorbed = -expm1(-k), kept = exp(-k);
    for (int i = 0; i < n && *tcam > 0.0; i++) {
        double tm = ta + (i + 0.5) * dl, xs[3], xl[3], tl, p;
        for (int a = 0; a < 3; a++) {
            xs[a] = s->eye[a] + d[a] * tm;
            xl[a] = s->eye_lat[a] + ld[a] * tm;
        }
        tl = p = 0.0;
        if (s->lit)
            light_at(s, xs, xl, d, &tl, &p);
        double wgt = *tcam * absorbed * s->albedo;
        for (int ch = 0; ch < 3; ch++)
            c[ch] += wgt * (p * s->light_color[ch] * tl + s->ambient[ch]);
        *tcam *= kept;
    }
}

/* The ray through the image plane's point (x, y) (pixel (i, j)'s centre is i + 0.5,
 * j + 0.5), j = 0 the top row, through svo-view's pinhole camera (docs/viewer.md). */
static void lit_ray(const lit_scene *s, double x, double y, double c[3])
{
    double d[3], ld[3];
    svo_oracle_camera_dir_at(&s->cam, x, y, d);
    to_lattice_dir(s->m, d, ld);
    c[0] = c[1] = c[2] = 0.0;
    double tcam = 1.0, tau = 0.0, ta, tb, rho;
    lit_walk w;
    if (walk_begin(&w, s, s->eye_lat, ld, 0.0, INFINITY))
        while (tcam > 0.0 && walk_next(&w, s, &ta, &tb, &rho)) {
            if (!(rho > 0.0) || !(tb > ta))
                continue;
            if (s->absorb)
                tau += s->sigma * rho * (tb - ta);
            else
                scatter_piece(s, d, ld, ta, tb, rho, &tcam, c);
        }
    if (s->absorb) {
        tcam = exp(-tau);
        for (int ch = 0; ch < 3; ch++)
            c[ch] = lit_smoke[ch] * -expm1(-tau);
    }
    for (int ch = 0; ch < 3; ch++)
        c[ch] += tcam * s->background[ch];
}

/* Pixel (i, j): one ray through its centre, or the mean of the supersample grid's. */
static void lit_pixel(const lit_scene *s, int i, int j, double c[3])
{
    int n = s->supersample > 1 ? s->supersample : 1;
    c[0] = c[1] = c[2] = 0.0;
    for (int k = 0; k < n * n; k++) {
        double one[3];
        lit_ray(s, i + (k % n + 0.5) / n, j + (k / n + 0.5) / n, one);
        for (int ch = 0; ch < 3; ch++)
            c[ch] += one[ch];
    }
    for (int ch = 0; ch < 3; ch++)
        c[ch] /= (double)(n * n);
}

/* ---- rendering on threads ---- */

typedef struct lit_job {
    const lit_scene *s;
    float *rgb;
    int first, stride;
} lit_job;

static void *render_rows(void *arg)
{
    const lit_job *job = arg;
    const lit_scene *s = job->s;
    for (int j = job->first; j < s->height; j += job->stride)
        for (int i = 0; i < s->width; i++) {
            double c[3];
            lit_pixel(s, i, j, c);
            float *out = job->rgb + 3 * ((size_t)j * (size_t)s->width + (size_t)i);
            for (int ch = 0; ch < 3; ch++)
                out[ch] = (float)c[ch];
        }
    return NULL;
}

/* Every pixel into rgb (3 floats a pixel, the top row first), rows dealt out in turn. */
static void lit_render(const lit_scene *s, int threads, float *rgb)
{
    if (threads < 1) {
        long online = sysconf(_SC_NPROCESSORS_ONLN);
        threads = online > 0 ? (int)online : 1;
    }
    if (threads > LIT_MAX_THREADS)
        threads = LIT_MAX_THREADS;
    if (threads > s->height)
        threads = s->height;
    lit_job jobs[LIT_MAX_THREADS];
    pthread_t tid[LIT_MAX_THREADS];
    int started[LIT_MAX_THREADS] = {0};
    for (int t = 0; t < threads; t++)
        jobs[t] = (lit_job){s, rgb, t, threads};
    for (int t = 1; t < threads; t++)
        started[t] = pthread_create(&tid[t], NULL, render_rows, &jobs[t]) == 0;
    render_rows(&jobs[0]);
    for (int t = 1; t < threads; t++) {
        if (started[t])
            pthread_join(tid[t], NULL);
        else
            render_rows(&jobs[t]); /* a thread that did not start: its rows here */
    }
}

/* ---- the scene from the file and the options ---- */

static double normalize3(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0.0)
        for (int a = 0; a < 3; a++)
            v[a] /= l;
    return l;
}

/* svo-view's camera frame from the eye and the target (the oracles' copy of
 * svo_view_scene_fill's rule). */
static svo_status lit_camera(lit_scene *s, const double eye[3], const double target[3],
                             double fov_deg, svo_error *err)
{
    double f[3];
    for (int a = 0; a < 3; a++) {
        s->eye[a] = eye[a];
        f[a] = target[a] - eye[a];
    }
    if (!(normalize3(f) > 0.0))
        return svo_error_set(err, SVO_ERR_ARG, "eye and target are the same point");
    svo_oracle_camera_init(&s->cam, eye, target, fov_deg, s->width, s->height);
    to_lattice_point(s->m, s->eye, s->eye_lat);
    return SVO_OK;
}

/* Reads and decodes the file (*vox to free()), places it as svo-view does and resolves the
 * options' defaults from svo-view's. */
static svo_status lit_load(const lit_options *o, svo_packed *p, float **vox, lit_scene *s,
                           svo_error *err)
{
    svo_view_placement pl;
    svo_view_place_options po = {o->volume_size, o->world_units, o->up};
    svo_status st = svo_packed_read(o->in, NULL, p, NULL, err);
    if (st != SVO_OK)
        return st;
    if ((st = svo_view_place(p, &po, &pl, err)) != SVO_OK)
        return st;
    uint64_t n = (uint64_t)p->dims[0] * (uint64_t)p->dims[1] * (uint64_t)p->dims[2];
    if (n > SIZE_MAX / sizeof(float) || !(*vox = malloc((size_t)n * sizeof(float))))
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: no memory for %dx%dx%d voxels", o->in,
                             p->dims[0], p->dims[1], p->dims[2]);
    if ((st = svo_packed_decode(p, *vox, (size_t)n, err)) != SVO_OK)
        return st;
    svo_view_state vs;
    svo_view_state_defaults(&vs, &pl, p, o->width, o->height);
    memset(s, 0, sizeof *s);
    memcpy(s->n, p->dims, sizeof s->n);
    s->v = *vox;
    memcpy(s->m, pl.to_lattice, sizeof s->m);
    s->width = o->width;
    s->height = o->height;
    s->absorb = o->absorb;
    s->albedo = o->albedo;
    s->g = o->phase_g;
    s->sigma = o->sigma > 0.0 ? o->sigma : vs.sigma_scale;
    s->subsamples = o->subsamples;
    s->supersample = o->supersample;
    s->lit = o->albedo > 0.0 && (o->light_color[0] > 0.0 || o->light_color[1] > 0.0 ||
                                 o->light_color[2] > 0.0);
    memcpy(s->light_color, o->light_color, sizeof s->light_color);
    memcpy(s->ambient, o->ambient, sizeof s->ambient);
    memcpy(s->background, o->background, sizeof s->background);
    s->directional = o->has_light_dir;
    if (s->directional) {
        memcpy(s->light, o->light_dir, sizeof s->light);
        normalize3(s->light);
        to_lattice_dir(s->m, s->light, s->light_lat);
    } else {
        memcpy(s->light, o->has_light ? o->light : vs.light, sizeof s->light);
        to_lattice_point(s->m, s->light, s->light_lat);
    }
    return lit_camera(s, o->has_eye ? o->eye : vs.eye, o->has_target ? o->target : vs.target,
                      o->fov > 0.0 ? o->fov : vs.fov_deg, err);
}

/* 3-channel PFM: "PF", little-endian (scale -1.0), the bottom row first. */
static int write_pfm3(const char *path, const float *rgb, int w, int h)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return 0;
    fprintf(f, "PF\n%d %d\n-1.0\n", w, h);
    int ok = 1;
    for (int j = h - 1; j >= 0 && ok; j--)
        ok = fwrite(rgb + 3 * (size_t)j * (size_t)w, sizeof(float), 3 * (size_t)w, f) ==
             3 * (size_t)w;
    return fclose(f) == 0 && ok;
}

/* ---- options ---- */

#define LIT_USAGE                                                                             \
    "usage: svo-accuracy lit FILE.svo --size WxH -o REF.pfm [--lighting absorb|scatter] "      \
    "[--light X,Y,Z | --light-dir X,Y,Z] [--light-color R,G,B] [--albedo A] [--phase-g G] "   \
    "[--ambient R,G,B] [--background R,G,B] [--sigma-scale S] [--eye X,Y,Z] [--target X,Y,Z] " \
    "[--fov DEG] [--volume-size V | --world-units] [--up AXIS] [--subsamples N] [--supersample N] [--threads N]\n"

static void lit_help(void)
{
    printf(LIT_USAGE
"The radiance (linear RGB, a 3-channel PFM) of every pixel of the scene svo-view\n"
"--volume-only renders (the smoke over the background; no platform), under the\n"
"single-scattering model of issue 15, in double: per voxel a camera ray crosses, N equal\n"
"sub-intervals, each with the exact camera transmittance and T_light at its midpoint from\n"
"its own exact walk to the light. The ray never stops early (compare with svo-view\n"
"--no-ray-stop). Defaults are svo-view's: camera, point light, sigma, background\n"
"0.18,0.22,0.30; --albedo 0.9, --phase-g 0, --ambient 0.15,0.15,0.15, --light-color\n"
"1,1,1, --subsamples 16 (16..65536), --supersample 1 (N x N rays per pixel, 1..64),\n"
"--threads 0 (one per online CPU).\n"
"Exit status: 0 ok, 1 a file error, 2 a usage error.\n");
}

static int lit_bad(const char *opt, const char *arg, const char *allowed)
{
    fprintf(stderr, "svo-accuracy lit: %s: '%s' is not allowed (allowed: %s)\n", opt, arg, allowed);
    return 2;
}

static int parse_number(const char *s, double lo, double hi, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end != 0 || !isfinite(v) || v < lo || v > hi)
        return 0;
    *out = v;
    return 1;
}

static int parse_triple(const char *s, double lo, double hi, double out[3])
{
    char buf[256];
    if (strlen(s) >= sizeof buf)
        return 0;
    strcpy(buf, s);
    char *a = buf, *b = strchr(a, ','), *c = b ? strchr(b + 1, ',') : NULL;
    if (!b || !c || strchr(c + 1, ','))
        return 0;
    *b++ = 0;
    *c++ = 0;
    return parse_number(a, lo, hi, &out[0]) && parse_number(b, lo, hi, &out[1]) &&
           parse_number(c, lo, hi, &out[2]);
}

/* An option with a number or a triple: 1 taken, 0 not one of these, 2 a bad value. */
static int parse_value_option(const char *opt, const char *arg, lit_options *o)
{
    static const struct {
        const char *name;
        int triple;
        double lo, hi;
        size_t at;
        const char *allowed;
    } table[] = {
        {"--albedo", 0, 0.0, 1.0, offsetof(lit_options, albedo), "0..1"},
        {"--phase-g", 0, -0.99, 0.99, offsetof(lit_options, phase_g), "-0.99..0.99"},
        {"--sigma-scale", 0, 1e-30, 1e30, offsetof(lit_options, sigma), "1e-30..1e30"},
        {"--fov", 0, 0.001, 179.0, offsetof(lit_options, fov), "0.001..179"},
        {"--volume-size", 0, 1e-6, 1e9, offsetof(lit_options, volume_size), "1e-6..1e9"},
        {"--light", 1, -1e9, 1e9, offsetof(lit_options, light), "X,Y,Z each -1e9..1e9"},
        {"--light-dir", 1, -1e9, 1e9, offsetof(lit_options, light_dir),
         "X,Y,Z each -1e9..1e9, not all 0"},
        {"--light-color", 1, 0.0, 1e30, offsetof(lit_options, light_color), "R,G,B each 0..1e30"},
        {"--ambient", 1, 0.0, 1e30, offsetof(lit_options, ambient), "R,G,B each 0..1e30"},
        {"--background", 1, 0.0, 1e30, offsetof(lit_options, background), "R,G,B each 0..1e30"},
        {"--eye", 1, -1e9, 1e9, offsetof(lit_options, eye), "X,Y,Z each -1e9..1e9"},
        {"--target", 1, -1e9, 1e9, offsetof(lit_options, target), "X,Y,Z each -1e9..1e9"},
    };
    for (size_t k = 0; k < sizeof table / sizeof table[0]; k++) {
        if (strcmp(opt, table[k].name) != 0)
            continue;
        double *dst = (double *)((char *)o + table[k].at);
        int ok = table[k].triple ? parse_triple(arg, table[k].lo, table[k].hi, dst)
                                 : parse_number(arg, table[k].lo, table[k].hi, dst);
        if (ok && dst == o->light_dir && dst[0] == 0.0 && dst[1] == 0.0 && dst[2] == 0.0)
            ok = 0;
        if (!ok)
            return lit_bad(opt, arg, table[k].allowed);
        o->has_light |= dst == o->light;
        o->has_light_dir |= dst == o->light_dir;
        o->has_eye |= dst == o->eye;
        o->has_target |= dst == o->target;
        return 1;
    }
    return 0;
}

/* The other options; 1 taken, 0 unknown, 2 a bad value. */
static int parse_other_option(const char *opt, const char *arg, lit_options *o)
{
    double v;
    if (!strcmp(opt, "--size"))
        return svo_tool_parse_wxh(arg, &o->width, &o->height) ? 1 : lit_bad(opt, arg, "WxH, 1..16384 each");
    if (!strcmp(opt, "-o")) {
        o->out = arg;
        return 1;
    }
    if (!strcmp(opt, "--lighting")) {
        if (strcmp(arg, "absorb") && strcmp(arg, "scatter"))
            return lit_bad(opt, arg, "absorb, scatter");
        o->absorb = !strcmp(arg, "absorb");
        return 1;
    }
    if (!strcmp(opt, "--up")) {
        o->up = svo_view_up_parse(arg);
        return o->up >= 0 ? 1 : lit_bad(opt, arg, "+x, -x, +y, -y, +z, -z");
    }
    if (!strcmp(opt, "--supersample")) {
        if (!parse_number(arg, 1, 64, &v) || v != floor(v))
            return lit_bad(opt, arg, "an integer 1..64");
        o->supersample = (int)v;
        return 1;
    }
    if (!strcmp(opt, "--subsamples") || !strcmp(opt, "--threads")) {
        int sub = opt[2] == 's';
        if (!parse_number(arg, sub ? 16 : 0, sub ? 65536 : LIT_MAX_THREADS, &v) || v != floor(v))
            return lit_bad(opt, arg, sub ? "an integer 16..65536" : "an integer 0..256");
        *(sub ? &o->subsamples : &o->threads) = (int)v;
        return 1;
    }
    return 0;
}

/* The command line into o; -1 when the run goes on, else the exit code. */
static int lit_parse(int argc, char **argv, lit_options *o)
{
    memset(o, 0, sizeof *o);
    o->albedo = 0.9;
    o->subsamples = 16;
    o->supersample = 1;
    for (int a = 0; a < 3; a++) {
        o->light_color[a] = 1.0;
        o->ambient[a] = 0.15;
        o->background[a] = lit_default_background[a];
    }
    for (int i = 2; i < argc; i++) {
        const char *opt = argv[i];
        if (!strcmp(opt, "--help") || !strcmp(opt, "-h")) {
            lit_help();
            return 0;
        }
        if (!strcmp(opt, "--world-units")) {
            o->world_units = 1;
            continue;
        }
        if (opt[0] != '-' || !opt[1]) {
            if (o->in) {
                fprintf(stderr, "svo-accuracy lit: %s: only one FILE.svo is allowed\n", opt);
                return 2;
            }
            o->in = opt;
            continue;
        }
        int r = i + 1 < argc ? parse_value_option(opt, argv[i + 1], o) : 0;
        if (r == 0 && i + 1 < argc)
            r = parse_other_option(opt, argv[i + 1], o);
        if (r == 2)
            return 2;
        if (r == 0) {
            fprintf(stderr, "svo-accuracy lit: unknown option %s%s\n", opt,
                    i + 1 < argc ? "" : " (or its value is missing)");
            return 2;
        }
        i++;
    }
    return -1;
}

/* Options that do not go together, or are missing; -1 when they hold, else 2. */
static int lit_check(const lit_options *o)
{
    const char *why = NULL;
    if (!o->in || !o->out || o->width < 1)
        why = "FILE.svo, --size WxH and -o REF.pfm are required";
    else if (o->has_light && o->has_light_dir)
        why = "--light and --light-dir: only one light is allowed";
    else if (o->world_units && o->volume_size > 0.0)
        why = "--volume-size is not allowed with --world-units";
    else if (o->has_eye && o->has_target && o->eye[0] == o->target[0] &&
             o->eye[1] == o->target[1] && o->eye[2] == o->target[2])
        why = "--eye and --target are the same point";
    if (!why)
        return -1;
    fprintf(stderr, "svo-accuracy lit: %s (see svo-accuracy lit --help)\n", why);
    return 2;
}

static int cmd_lit(int argc, char **argv)
{
    lit_options o;
    int rc = lit_parse(argc, argv, &o);
    if (rc < 0)
        rc = lit_check(&o);
    if (rc >= 0)
        return rc;
    svo_packed p = {0};
    svo_error err = {0};
    float *vox = NULL, *rgb = NULL;
    lit_scene s;
    svo_status st = lit_load(&o, &p, &vox, &s, &err);
    if (st == SVO_OK && !(rgb = malloc(3 * (size_t)o.width * (size_t)o.height * sizeof(float))))
        st = svo_error_set(&err, SVO_ERR_NOMEM, "no memory for a %dx%d image", o.width, o.height);
    if (st != SVO_OK) {
        fprintf(stderr, "svo-accuracy lit: %s\n", err.message);
        rc = 1;
    } else {
        lit_render(&s, o.threads, rgb);
        rc = write_pfm3(o.out, rgb, o.width, o.height) ? 0 : 1;
        if (rc)
            fprintf(stderr, "svo-accuracy lit: cannot write %s\n", o.out);
    }
    free(rgb);
    free(vox);
    svo_packed_free(&p);
    return rc;
}

/* ---- lit-compare ---- */

/* The display encoding of a linear value: clamp to [0, 1], * 255 + 0.5, truncated. */
static int encode8(float v)
{
    double c = v > 0.0f ? (v < 1.0f ? (double)v : 1.0) : 0.0; /* NaN: 0 */
    return (int)(c * 255.0 + 0.5);
}

static int cmd_lit_compare(int argc, char **argv)
{
    double limit = -1.0;
    int ok_args = argc == 4 || (argc == 6 && !strcmp(argv[4], "--max-abs") &&
                                parse_number(argv[5], 0.0, 1e300, &limit));
    if (!ok_args) {
        fprintf(stderr, "usage: svo-accuracy lit-compare REF.pfm GOT.pfm [--max-abs E]\n");
        return 2;
    }
    int w, h, w2, h2;
    float *ref = svo_oracle_read_pfm(argv[2], 3, &w, &h), *got = svo_oracle_read_pfm(argv[3], 3, &w2, &h2);
    if (!ref || !got || w != w2 || h != h2) {
        fprintf(stderr, "svo-accuracy lit-compare: missing, not 3-channel PFMs, or mismatched "
                        "inputs %s, %s\n", argv[2], argv[3]);
        free(ref);
        free(got);
        return 1;
    }
    size_t values = 3 * (size_t)w * (size_t)h, worst = 0;
    double sum = 0.0, max_abs = 0.0, sum8 = 0.0, se8 = 0.0;
    int max8 = 0, nan = 0;
    for (size_t k = 0; k < values; k++) {
        double e = fabs((double)got[k] - (double)ref[k]);
        sum += e;
        if (isnan(e) && !nan) { /* a NaN is the worst error; the first one is reported */
            nan = 1;
            max_abs = NAN;
            worst = k;
        } else if (!nan && e > max_abs) {
            max_abs = e;
            worst = k;
        }
        int e8 = abs(encode8(got[k]) - encode8(ref[k]));
        sum8 += e8;
        se8 += (double)e8 * e8;
        max8 = e8 > max8 ? e8 : max8;
    }
    char psnr[32];
    if (se8 > 0.0)
        snprintf(psnr, sizeof psnr, "%.3f", 10.0 * log10(255.0 * 255.0 * (double)values / se8));
    else
        snprintf(psnr, sizeof psnr, "inf");
    size_t px = worst / 3;
    printf("%.6g,%.6g,%.6g,%d,%s,%zu,%zu\n", sum / (double)values, max_abs, sum8 / (double)values,
           max8, psnr, px % (size_t)w, px / (size_t)w);
    int fail = limit >= 0.0 && !(max_abs <= limit);
    if (fail)
        fprintf(stderr, "svo-accuracy lit-compare: %s vs %s: max_abs %.6g (limit %.6g)\n", argv[2],
                argv[3], max_abs, limit);
    free(ref);
    free(got);
    return fail ? 1 : 0;
}

int svo_lit_command(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "lit-compare"))
        return cmd_lit_compare(argc, argv);
    return cmd_lit(argc, argv);
}
