/* svo-accuracy: the exact reference of tools/bench/bench_accuracy.sh, and the error of a render
 * against it. Independent of the renderer's integration: the test oracles' double-precision
 * rays and slab tests (tests/oracles/svo_oracle_ray.h) and its own cell walks; only the
 * placement (svo_view_place), default camera and default sigma are svo-view's, so both look
 * at the same scene.
 *
 *   svo-accuracy ref FILE.svo --size WxH [--volume-size V] [--linear] [--eye X,Y,Z]
 *                    [--target X,Y,Z] [--supersample N] -o REF.pfm
 *       tau of every pixel's ray, exact in double: nearest, the sum over voxels of density
 *       times the chord; --linear, the trilinear field of the texel centres (clamped at the
 *       edges as GL_CLAMP_TO_EDGE), integrated per dual cell by Simpson's rule, exact for
 *       the cubic the field is along a ray (well inside 1e-9 per cell). --eye and --target
 *       as svo-view's (default: its default camera); --supersample N: the mean tau of N x N
 *       rays through the centres of an N x N grid over the pixel (what the pixel covers:
 *       --lod's reference).
 *   svo-accuracy range FILE.svo
 *       prints the largest density (svo-pack --tolerance takes fractions of it)
 *   svo-accuracy compare REF.pfm GOT.pfm BEHIND.png
 *       prints "tau_mean_abs,tau_max_abs,tau_rel,pix_differ,psnr": errors of tau (clamped
 *       at ln 1000, where rays stop), mean relative error over pixels with ref tau > 0.01,
 *       share of pixels whose 8-bit colour differs, and PSNR (dB) of the 8-bit image. The
 *       colours are svo-view's compositing without shadows: the smoke (0.92, 0.92, 0.94)
 *       over BEHIND.png (svo-view's render with no smoke and no shadows) at opacity
 *       1 - e^-tau, rounded to 8 bits, for the reference tau and for the render's tau
 *       alike, so the backdrop's own 8-bit rounding is an error of neither.
 *   svo-accuracy agree REF.pfm GOT.pfm [--max-rel R] [--mean-rel R] [--clamp T]
 *       prints "compared,max_rel,mean_rel,max_abs,worst_i,worst_j,ref,got": per-pixel
 *       |got - ref| / max(ref, got) over the pixels where max(ref, got) > 1e-3 of the image's
 *       largest tau (fainter ones are corner clips of a voxel, all rounding), its maximum
 *       (and where) and mean, and the largest |got - ref| over all pixels; exit 1 when
 *       max_rel > R or mean_rel > R (tools/bench/bench.sh peers and the peers test: equal work).
 *       --clamp T compares min(tau, T): with rays that stop once tau > T, how far past T a
 *       ray got depends on which voxel float rounding puts the crossing in.
 *   svo-accuracy lit FILE.svo --size WxH -o REF.pfm [options], lit-compare REF.pfm GOT.pfm
 *       the lit image's reference (issue 15) and the error of a render against it: lit.c.
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lit.h"
#include "svo_oracle_image.h"
#include "svo_oracle_ray.h"
#include "svo_packed.h"
#include "tool_util.h"
#include "view_scene.h"

#define TAU_STOP 6.907755278982137

typedef struct grid {
    int n[3];
    double lo[3], cell[3];
    const float *v;
    double sigma;
} grid;

static double at(const grid *g, int x, int y, int z)
{
    x = x < 0 ? 0 : (x >= g->n[0] ? g->n[0] - 1 : x);
    y = y < 0 ? 0 : (y >= g->n[1] ? g->n[1] - 1 : y);
    z = z < 0 ? 0 : (z >= g->n[2] ? g->n[2] - 1 : z);
    return g->v[((size_t)z * g->n[1] + y) * g->n[0] + x];
}

/* Trilinear field (texel centres at lo + (i + 0.5) cell) at p. */
static double trilinear(const grid *g, const double p[3])
{
    double f[3];
    int b[3];
    for (int a = 0; a < 3; a++) {
        double u = (p[a] - g->lo[a]) / g->cell[a] - 0.5;
        b[a] = (int)floor(u);
        f[a] = u - b[a];
    }
    double s = 0;
    for (int k = 0; k < 8; k++) {
        double w = 1;
        for (int a = 0; a < 3; a++)
            w *= ((k >> a) & 1) ? f[a] : 1 - f[a];
        s += w * at(g, b[0] + (k & 1), b[1] + ((k >> 1) & 1), b[2] + ((k >> 2) & 1));
    }
    return s;
}

/* Walks the lattice lo + k * cell (shift 0: voxel faces; 0.5: texel centres) from t0 to t1
 * and integrates each piece: nearest, density of the voxel times length; linear, Simpson. */
static double walk(const grid *g, const double o[3], const double d[3], double t0, double t1,
                   int linear)
{
    double shift = linear ? 0.5 : 0.0, sum = 0, t = t0;
    for (int guard = 0; guard < 1 << 22 && t < t1; guard++) {
        double tn = t1;
        double pm[3];
        for (int a = 0; a < 3; a++) {
            if (d[a] == 0)
                continue;
            double u = (o[a] + d[a] * t - g->lo[a]) / g->cell[a] - shift;
            double k = d[a] > 0 ? floor(u) + 1 : ceil(u) - 1;
            double tp = (g->lo[a] + (k + shift) * g->cell[a] - o[a]) / d[a];
            if (tp <= t) /* rounding: the plane we stand on */
                tp = (g->lo[a] + (k + shift + (d[a] > 0 ? 1 : -1)) * g->cell[a] - o[a]) / d[a];
            tn = fmin(tn, tp);
        }
        if (!linear) {
            double tm = 0.5 * (t + tn);
            for (int a = 0; a < 3; a++)
                pm[a] = o[a] + d[a] * tm;
            int ix = (int)floor((pm[0] - g->lo[0]) / g->cell[0]);
            int iy = (int)floor((pm[1] - g->lo[1]) / g->cell[1]);
            int iz = (int)floor((pm[2] - g->lo[2]) / g->cell[2]);
            sum += at(g, ix, iy, iz) * (tn - t);
        } else {
            double pa[3], pb[3];
            for (int a = 0; a < 3; a++) {
                pa[a] = o[a] + d[a] * t;
                pb[a] = o[a] + d[a] * tn;
                pm[a] = 0.5 * (pa[a] + pb[a]);
            }
            sum += (tn - t) / 6.0 * (trilinear(g, pa) + 4 * trilinear(g, pm) + trilinear(g, pb));
        }
        t = tn;
    }
    return g->sigma * sum;
}

static int write_pfm(const char *path, const float *v, int w, int h)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return 0;
    fprintf(f, "Pf\n%d %d\n-1.0\n", w, h);
    for (int j = h - 1; j >= 0; j--)
        fwrite(v + (size_t)j * w, sizeof(float), (size_t)w, f);
    return fclose(f) == 0;
}

/* What the reference's threads share; each takes every step-th row from first. */
typedef struct ref_job {
    const grid *g;
    const svo_oracle_camera *cam;
    const double *eye, *box_lo, *box_hi, *plat_lo, *plat_hi;
    int linear, ss, first, step;
    float *tau;
} ref_job;

static void *ref_rows(void *arg)
{
    const ref_job *r = arg;
    int w = r->cam->width, h = r->cam->height, ss = r->ss;
    for (int j = r->first; j < h; j += r->step)
        for (int i = 0; i < w; i++) {
            double sum = 0;
            for (int k = 0; k < ss * ss; k++) {
                double d[3], t0, t1, p0, p1;
                svo_oracle_camera_dir_at(r->cam, i + (k % ss + 0.5) / ss, j + (k / ss + 0.5) / ss, d);
                if (!svo_oracle_slab(r->eye, d, r->box_lo, r->box_hi, &t0, &t1) || t1 <= 0)
                    continue;
                if (svo_oracle_slab(r->eye, d, r->plat_lo, r->plat_hi, &p0, &p1) && p1 > 0 && p0 < t0)
                    continue; /* the platform is in front */
                sum += walk(r->g, r->eye, d, fmax(t0, 0.0), t1, r->linear);
            }
            r->tau[(size_t)j * w + i] = (float)(sum / (ss * ss));
        }
    return NULL;
}

/* The rows on every core (the sum of each pixel is the same whichever thread makes it). */
static void ref_rows_parallel(const ref_job *job)
{
    enum { MAX_THREADS = 64 };
    long cpus = sysconf(_SC_NPROCESSORS_ONLN);
    int n = cpus < 1 ? 1 : cpus > MAX_THREADS ? MAX_THREADS : (int)cpus;
    pthread_t tid[MAX_THREADS];
    ref_job jobs[MAX_THREADS];
    int started = 0;
    for (int t = 0; t < n; t++) {
        jobs[t] = *job;
        jobs[t].first = t;
        jobs[t].step = n;
    }
    for (int t = 1; t < n && pthread_create(&tid[t], NULL, ref_rows, &jobs[t]) == 0; t++)
        started = t;
    for (int t = started + 1; t < n; t++) /* threads that did not start: their rows here */
        ref_rows(&jobs[t]);
    ref_rows(&jobs[0]);
    for (int t = 1; t <= started; t++)
        pthread_join(tid[t], NULL);
}

static int cmd_ref(int argc, char **argv)
{
    const char *in = NULL, *out = NULL;
    int w = 320, h = 240, linear = 0, ss = 1, has_eye = 0, has_target = 0;
    double v = 0, eye[3], target[3];
    for (int i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--size") && i + 1 < argc && sscanf(argv[i + 1], "%dx%d", &w, &h) == 2)
            i++;
        else if ((!strcmp(argv[i], "--eye") || !strcmp(argv[i], "--target")) && i + 1 < argc) {
            int is_eye = argv[i][2] == 'e';
            if (!svo_tool_parse_double3("svo-accuracy", argv[i], argv[i + 1], -1e9, 1e9, 0,
                                        is_eye ? eye : target))
                return 2;
            *(is_eye ? &has_eye : &has_target) = 1;
            i++;
        }
        else if (!strcmp(argv[i], "--supersample") && i + 1 < argc && sscanf(argv[i + 1], "%d", &ss) == 1 &&
                 ss >= 1 && ss <= 64)
            i++;
        else if (!strcmp(argv[i], "--volume-size") && i + 1 < argc)
            v = atof(argv[++i]);
        else if (!strcmp(argv[i], "--linear"))
            linear = 1;
        else if (!strcmp(argv[i], "-o") && i + 1 < argc)
            out = argv[++i];
        else if (argv[i][0] != '-')
            in = argv[i];
        else {
            fprintf(stderr, "svo-accuracy: unknown option %s\n", argv[i]);
            return 2;
        }
    }
    if (!in || !out || w < 1 || h < 1) {
        fprintf(stderr, "usage: svo-accuracy ref FILE.svo --size WxH [--volume-size V] [--linear] "
                "[--eye X,Y,Z] [--target X,Y,Z] [--supersample N (1..64)] -o REF.pfm\n");
        return 2;
    }
    svo_packed p = {0};
    svo_error err = {0};
    svo_view_placement pl;
    if (svo_packed_read(in, NULL, &p, NULL, &err) != SVO_OK ||
        svo_view_place(&p, &(svo_view_place_options){v, 0, 0}, &pl, &err) != SVO_OK) {
        fprintf(stderr, "svo-accuracy: %s\n", err.message);
        return 1;
    }
    size_t n = (size_t)p.dims[0] * p.dims[1] * p.dims[2];
    float *vox = malloc(n * sizeof(float));
    if (!vox || svo_packed_decode(&p, vox, n, &err) != SVO_OK) {
        fprintf(stderr, "svo-accuracy: %s: %s\n", in, vox ? err.message : "no memory");
        return 1;
    }
    svo_view_state st;
    svo_view_state_defaults(&st, &pl, &p, w, h);
    if (has_eye)
        memcpy(st.eye, eye, sizeof eye);
    if (has_target)
        memcpy(st.target, target, sizeof target);
    grid g = {{p.dims[0], p.dims[1], p.dims[2]}, {0}, {0}, vox, st.sigma_scale};
    for (int a = 0; a < 3; a++) {
        g.lo[a] = pl.box_min[a];
        g.cell[a] = pl.cell[a];
    }
    /* svo-view's camera (docs/viewer.md), in double. */
    svo_oracle_camera cam;
    svo_oracle_camera_init(&cam, st.eye, st.target, st.fov_deg, w, h);
    double plo[3], phi[3];
    for (int a = 0; a < 3; a++) {
        plo[a] = pl.platform_c[a] - pl.platform_h[a];
        phi[a] = pl.platform_c[a] + pl.platform_h[a];
    }
    float *tau = calloc((size_t)w * h, sizeof(float));
    ref_job job = {&g, &cam, st.eye, pl.box_min, pl.box_max, plo, phi, linear, ss, 0, 1, tau};
    ref_rows_parallel(&job);
    int ok = write_pfm(out, tau, w, h);
    if (!ok)
        fprintf(stderr, "svo-accuracy: cannot write %s\n", out);
    free(tau);
    free(vox);
    svo_packed_free(&p);
    return ok ? 0 : 1;
}

static int cmd_compare(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: svo-accuracy compare REF.pfm GOT.pfm BEHIND.png\n");
        return 2;
    }
    int w, h, w2, h2, w3, h3;
    float *ref = svo_oracle_read_pfm(argv[2], 1, &w, &h), *got = svo_oracle_read_pfm(argv[3], 1, &w2, &h2);
    unsigned char *behind = svo_oracle_read_png(argv[4], &w3, &h3);
    if (!ref || !got || !behind || w != w2 || h != h2 || w != w3 || h != h3) {
        fprintf(stderr, "svo-accuracy: missing or mismatched inputs\n");
        free(ref);
        free(got);
        free(behind);
        return 1;
    }
    static const double smoke[3] = {0.92, 0.92, 0.94};
    double sum_abs = 0, max_abs = 0, sum_rel = 0, se = 0;
    long nrel = 0, differ = 0, npx = (long)w * h;
    for (long k = 0; k < npx; k++) {
        double r = fmin(ref[k], TAU_STOP), g = fmin(got[k], TAU_STOP), e = fabs(g - r);
        sum_abs += e;
        max_abs = fmax(max_abs, e);
        if (r > 0.01) {
            sum_rel += e / r;
            nrel++;
        }
        double op_r = 1.0 - exp(-(double)ref[k]), op_g = 1.0 - exp(-(double)got[k]);
        int dif = 0;
        for (int c = 0; c < 3; c++) {
            double b = behind[3 * k + c] / 255.0;
            int qr = (int)((b + (smoke[c] - b) * op_r) * 255.0 + 0.5);
            int qg = (int)((b + (smoke[c] - b) * op_g) * 255.0 + 0.5);
            int diff = qg - qr;
            se += (double)diff * diff;
            if (diff != 0)
                dif = 1;
        }
        differ += dif;
    }
    double mse = se / (3.0 * npx);
    double psnr = mse > 0 ? 10.0 * log10(255.0 * 255.0 / mse) : 99.0;
    printf("%.6g,%.6g,%.6g,%.6g,%.3f\n", sum_abs / npx, max_abs, nrel ? sum_rel / nrel : 0.0,
           (double)differ / npx, psnr);
    free(ref);
    free(got);
    free(behind);
    return 0;
}

static int cmd_agree(int argc, char **argv)
{
    double lim_max = 1e300, lim_mean = 1e300, clamp = 1e300;
    int ok_args = argc >= 4;
    for (int a = 4; a + 1 < argc + 1 && ok_args; a += 2) {
        if (a + 1 >= argc) ok_args = 0;
        else if (strcmp(argv[a], "--max-rel") == 0) lim_max = atof(argv[a + 1]);
        else if (strcmp(argv[a], "--mean-rel") == 0) lim_mean = atof(argv[a + 1]);
        else if (strcmp(argv[a], "--clamp") == 0) clamp = atof(argv[a + 1]);
        else ok_args = 0;
    }
    if (!ok_args) {
        fprintf(stderr, "usage: svo-accuracy agree REF.pfm GOT.pfm [--max-rel R] [--mean-rel R] [--clamp T]\n");
        return 2;
    }
    int w, h, w2, h2;
    float *ref = svo_oracle_read_pfm(argv[2], 1, &w, &h), *got = svo_oracle_read_pfm(argv[3], 1, &w2, &h2);
    if (!ref || !got || w != w2 || h != h2) {
        fprintf(stderr, "svo-accuracy: missing or mismatched inputs %s, %s\n", argv[2], argv[3]);
        free(ref);
        free(got);
        return 1;
    }
    long npx = (long)w * h, n = 0, worst = 0;
    for (long k = 0; k < npx; k++) {
        ref[k] = (float)fmin(ref[k], clamp);
        got[k] = (float)fmin(got[k], clamp);
    }
    double top = 0, max_rel = 0, sum_rel = 0, max_abs = 0;
    for (long k = 0; k < npx; k++)
        top = fmax(top, fmax(ref[k], got[k]));
    for (long k = 0; k < npx; k++) {
        double r = ref[k], g = got[k], e = fabs(g - r), m = fmax(r, g);
        max_abs = fmax(max_abs, e);
        if (!(m > 1e-3 * top))
            continue;
        double rel = e / m;
        n++;
        sum_rel += rel;
        if (rel > max_rel) {
            max_rel = rel;
            worst = k;
        }
    }
    double mean_rel = n ? sum_rel / n : 0.0;
    printf("%ld,%.3g,%.3g,%.3g,%ld,%ld,%.9g,%.9g\n", n, max_rel, mean_rel, max_abs, worst % w,
           worst / w, ref[worst], got[worst]);
    int fail = !(max_rel <= lim_max) || !(mean_rel <= lim_mean) || (n == 0 && top > 0);
    if (fail)
        fprintf(stderr, "svo-accuracy agree: %s vs %s: max_rel %.3g (limit %.3g), mean_rel %.3g "
                "(limit %.3g)\n", argv[2], argv[3], max_rel, lim_max, mean_rel, lim_mean);
    free(ref);
    free(got);
    return fail ? 1 : 0;
}

static int cmd_range(int argc, char **argv)
{
    svo_packed p = {0};
    svo_error err = {0};
    if (argc != 3 || svo_packed_read(argv[2], NULL, &p, NULL, &err) != SVO_OK) {
        fprintf(stderr, "svo-accuracy range FILE.svo: %s\n", argc != 3 ? "usage" : err.message);
        return argc != 3 ? 2 : 1;
    }
    double mean, max;
    svo_view_density_stats(&p, &mean, &max);
    printf("%.9g\n", max);
    svo_packed_free(&p);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "range"))
        return cmd_range(argc, argv);
    if (argc > 1 && !strcmp(argv[1], "ref"))
        return cmd_ref(argc, argv);
    if (argc > 1 && !strcmp(argv[1], "compare"))
        return cmd_compare(argc, argv);
    if (argc >= 2 && strcmp(argv[1], "agree") == 0)
        return cmd_agree(argc, argv);
    if (argc > 1 && (!strcmp(argv[1], "lit") || !strcmp(argv[1], "lit-compare")))
        return svo_lit_command(argc, argv);
    fprintf(stderr, "usage: svo-accuracy ref|compare|agree|range|lit|lit-compare ... (see the source's header)\n");
    return 2;
}
