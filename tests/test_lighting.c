/* test_lighting.c - svo-view's lighting (issue 15, docs/lighting.md) through the binary:
 * --lighting absorb is today's image, scatter against closed forms and energy identities,
 * no NaN or Inf at extremes, the GPU against --cpu, and --shadows ray against the
 * independent double-precision reference (svo-accuracy lit).
 *
 *   test_lighting absorb     absorb is the old formula, to the bit (--cpu; GPU to 2e-6)
 *   test_lighting energy     albedo 0, ambient alone, shadows off: exact identities
 *   test_lighting slab       a uniform slab against its discrete and continuous forms
 *   test_lighting finite     densities 1e-30..1e30, lights at a corner, inside, 1e5 away
 *   test_lighting agree      the GPU (llvmpipe) and --cpu radiance within 1e-4
 *   test_lighting reference  ray within 1e-3 of svo-accuracy lit on small grids
 *   test_lighting options    bad values: exit 2 and one line naming the option; the report
 *   test_lighting cache      --shadows cache within its bound of ray and of the reference,
 *                            exact where it must be, GPU = CPU, finite, its options
 *
 * The GL cases need headless OpenGL 4.3 (llvmpipe through EGL); without it they fail, or
 * skip (exit 77) with SVO_TEST_ALLOW_NO_GL=1, as test_view's do. The fixtures are written
 * with the library's builder from dense grids (identical neighbours merge into coarse
 * leaves, which the cases below take into account).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "svo_build.h"
#include "svo_packed.h"
#include "svo_shared.h"
#include "svo_volume.h"
#include "shadow_cache.h"
#include "svo_oracle_image.h"
#include "testutil.h"

/* svo-view's defaults (view_scene.c), as floats where the image is compared bit for bit. */
static const float BG[3] = {0.18f, 0.22f, 0.30f};
static const float SMOKE[3] = {0.92f, 0.92f, 0.94f};
static const double ALBEDO = 0.9, AMBIENT = 0.15;

/* ---- Fixtures ------------------------------------------------------------------------ */

enum { GRID_SPARSE, GRID_SLAB, GRID_ONE, GRID_CHECKER, GRID_BLOCK, GRID_DENSE, GRID_CUBE, GRID_BOX };

/* The density of voxel (x, y, z) of a grid of kind k and dims d; v scales GRID_CUBE's. */
static float grid_value(int k, int x, int y, int z, const int d[3], float v)
{
    switch (k) {
    case GRID_SPARSE: return svo_test_rnd() < 0.15 ? (float)(0.2 + 1.8 * svo_test_rnd()) : 0.0f;
    case GRID_SLAB: /* fall through: uniform, the grid is the slab */
    case GRID_ONE: return 1.0f;
    case GRID_CHECKER: /* uniform to 1e-2, yet no two neighbours equal: no coarse leaves */
        return (x + y + z) % 2 ? 1.0f : 1.01f;
    case GRID_BLOCK: /* smoke at the bottom, a dense block above it (checkered as well) */
        if (y < d[1] / 4)
            return (x + y + z) % 2 ? 1.0f : 1.01f;
        if (y >= d[1] / 2 && y < 3 * d[1] / 4 && x >= d[0] / 4 && x < 3 * d[0] / 4 &&
            z >= d[2] / 4 && z < 3 * d[2] / 4)
            return (x + y + z) % 2 ? 8.0f : 8.08f;
        return 0.0f;
    case GRID_DENSE: return (float)(0.5 + svo_test_rnd());
    case GRID_BOX: /* a uniform box an eighth of the grid in from each side (64^3: leaves of 16^3) */
        return x >= d[0] / 8 && x < d[0] - d[0] / 8 && y >= d[1] * 3 / 16 && y < d[1] - d[1] * 3 / 16 &&
               z >= d[2] / 8 && z < d[2] - d[2] / 8 ? 1.0f : 0.0f;
    default: return v;
    }
}

/* Writes a grid of kind k as NAME.svo in the test's directory; returns its path (static). */
static const char *write_grid(const char *name, int k, const int d[3], float v)
{
    static char paths[8][600];
    static int next;
    char *path = paths[next++ % 8];
    snprintf(path, 600, "%s.svo", svo_test_path(name));
    svo_error err = {0};
    svo_volume vol = {0};
    int32_t d32[3] = {d[0], d[1], d[2]};
    int ok = svo_volume_init(&vol, d32, &err) == SVO_OK;
    float brick[SVO_BRICK_VOXELS];
    for (int bz = 0; bz < (d[2] + 7) / 8 && ok; bz++)
        for (int by = 0; by < (d[1] + 7) / 8 && ok; by++)
            for (int bx = 0; bx < (d[0] + 7) / 8 && ok; bx++) {
                for (int n = 0; n < SVO_BRICK_VOXELS; n++) {
                    int x = bx * 8 + n % 8, y = by * 8 + n / 8 % 8, z = bz * 8 + n / 64;
                    brick[n] = x < d[0] && y < d[1] && z < d[2] ? grid_value(k, x, y, z, d, v) : 0.0f;
                }
                int32_t c[3] = {bx, by, bz};
                ok = svo_volume_add_brick(&vol, c, brick, &err) == SVO_OK;
            }
    svo_build_options bo = {0};
    svo_packed tree = {0};
    ok = ok && svo_build(&vol, &bo, &tree, NULL, &err) == SVO_OK;
    ok = ok && svo_packed_write(path, &tree, NULL, &err) == SVO_OK;
    CHECKF(ok, "fixture %s: %s", name, err.message);
    svo_volume_free(&vol);
    svo_packed_free(&tree);
    return path;
}

/* ---- Running the tools --------------------------------------------------------------- */

typedef struct image {
    int w, h;
    float *rgb;          /* --radiance, top row first */
    float *tau;          /* --optical-depth */
    unsigned char *png;  /* --screenshot, RGB */
} image;

static void image_free(image *im)
{
    free(im->rgb);
    free(im->tau);
    free(im->png);
    memset(im, 0, sizeof *im);
}

/* svo-view --headless OPTS SVO with all three images; 1 when it ran and wrote them. */
static int view(const char *svo, const char *opts, const char *tag, image *im)
{
    memset(im, 0, sizeof *im);
    char rad[700], tau[700], png[700], cmd[4096];
    snprintf(rad, sizeof rad, "%s.pfm", svo_test_path(tag));
    snprintf(tau, sizeof tau, "%s_tau.pfm", svo_test_path(tag));
    snprintf(png, sizeof png, "%s.png", svo_test_path(tag));
    /* Scatter unless the case names its lighting; the tag "default" renders the default. The
     * scatter the helper adds casts shadow rays (the accuracy anchor) unless the case names
     * its shadows. */
    int shadows = strstr(opts, "--shadows") || strstr(opts, "--no-shadows");
    const char *lit = strstr(opts, "--lighting") || !strcmp(tag, "default") ? ""
                      : shadows                                             ? "--lighting scatter "
                                                                            : "--lighting scatter --shadows ray ";
    snprintf(cmd, sizeof cmd,
             "'%s' --headless %s%s --radiance '%s' --optical-depth '%s' --screenshot '%s' '%s'",
             svo_test_bin("svo-view"), lit, opts, rad, tau, png, svo);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
    if (rc != 0)
        return 0;
    int w, h, w2, h2, w3, h3;
    im->rgb = svo_test_read_pfm_channels(rad, 3, &w, &h);
    im->tau = svo_test_read_pfm(tau, &w2, &h2);
    im->png = svo_oracle_read_png(png, &w3, &h3);
    int ok = im->rgb && im->tau && im->png && w == w2 && w == w3 && h == h2 && h == h3;
    CHECKF(ok, "%s: missing or mismatched outputs", tag);
    im->w = w;
    im->h = h;
    if (!ok)
        image_free(im);
    return ok;
}

static int gl_available(const char *svo)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless --gpu --size 8x8 --json '%s' >/dev/null",
             svo_test_bin("svo-view"), svo);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    if (rc != 0)
        fprintf(stderr, "no headless OpenGL 4.3: %s\n", log);
    return rc == 0;
}

/* The PNG's encoding of a linear value (docs/lighting.md): clamp, * 255 + 0.5, truncated. */
static unsigned char encode8(float c)
{
    c = c < 0.0f ? 0.0f : (c > 1.0f ? 1.0f : c);
    return (unsigned char)(c * 255.0f + 0.5f);
}

/* ---- absorb: today's image ----------------------------------------------------------- */

/* Every pixel of an absorb render over the background against the old formula,
 * mix(background, smoke, opacity(tau)) in float as the shader had it; exact (tol 0) or
 * within tol. Returns the pixels off. */
static int absorb_off(const image *im, int thesis, float tol)
{
    int off = 0;
    for (int k = 0; k < im->w * im->h; k++) {
        float t = im->tau[k];
        float op = thesis ? (1.0f < t ? 1.0f : t) : (t > 0.0f ? 1.0f - expf(-t) : 0.0f);
        for (int c = 0; c < 3; c++) {
            float want = BG[c] + (SMOKE[c] - BG[c]) * op;
            float got = im->rgb[3 * k + c];
            int bad = tol == 0.0f ? got != want : !(fabsf(got - want) <= tol);
            bad |= tol == 0.0f ? im->png[3 * k + c] != encode8(want)
                               : abs(im->png[3 * k + c] - encode8(want)) > 1;
            off += bad;
        }
    }
    return off;
}

static int cmd_absorb(void)
{
    const int d[3] = {24, 24, 24};
    const char *svo = write_grid("sparse", GRID_SPARSE, d, 0);
    int gl = gl_available(svo);
    if (!gl && !svo_test_allow_no_gl())
        return 1;
    static const char *const devs[2] = {"--cpu", "--gpu"};
    for (int g = 0; g < 1 + gl; g++)
        for (int thesis = 0; thesis < 2; thesis++) {
            char opts[256];
            snprintf(opts, sizeof opts, "%s --size 40x30 --volume-only --lighting absorb%s",
                     devs[g], thesis ? " --composite thesis" : "");
            image im;
            if (!view(svo, opts, "absorb", &im))
                continue;
            int smoky = 0;
            for (int k = 0; k < im.w * im.h; k++)
                smoky += im.tau[k] > 0.1f;
            int off = absorb_off(&im, thesis, g ? 2e-6f : 0.0f);
            printf("absorb %s: %d of %d values off the old formula, %d pixels with tau > 0.1\n",
                   opts, off, 3 * im.w * im.h, smoky);
            CHECKF(off == 0 && smoky > 100, "%s: %d values off, %d smoky pixels", opts, off, smoky);
            image_free(&im);
        }
    /* The default is scatter with the shadow cache (the same bytes); absorb and scatter: the
     * same optical depth, to the bit, another colour. */
    image a = {0}, s = {0}, dflt = {0}, sc = {0};
    if (view(svo, "--cpu --size 40x30 --lighting scatter --shadows cache", "sc_full", &sc) &&
        view(svo, "--cpu --size 40x30", "default", &dflt)) {
        int same = memcmp(sc.rgb, dflt.rgb, sizeof(float) * 3 * (size_t)(sc.w * sc.h)) == 0 &&
                   memcmp(sc.png, dflt.png, 3 * (size_t)(sc.w * sc.h)) == 0;
        CHECKF(same, "the default is not scatter's image with the cache");
    }
    image_free(&dflt);
    image_free(&sc);
    view(svo, "--cpu --size 40x30 --lighting absorb", "abs_full", &a);
    if (a.rgb && view(svo, "--cpu --size 40x30 --lighting scatter", "scatter", &s)) {
        int same_tau = memcmp(a.tau, s.tau, sizeof(float) * (size_t)(a.w * a.h)) == 0;
        int diff = 0, png_ok = 1;
        for (int k = 0; k < 3 * a.w * a.h; k++) {
            diff += a.rgb[k] != s.rgb[k];
            png_ok &= a.png[k] == encode8(a.rgb[k]) && s.png[k] == encode8(s.rgb[k]);
        }
        CHECKF(same_tau && diff > 100 && png_ok, "scatter vs absorb: same tau %d, %d values differ, "
               "PNG = encoded radiance %d", same_tau, diff, png_ok);
    }
    image_free(&a);
    image_free(&s);
    return svo_test_finish("test_lighting absorb");
}

/* ---- energy: identities of the model ------------------------------------------------- */

/* The camera of the energy cases and the unit direction of pixel (i, j) (docs/viewer.md). */
static const double E_EYE[3] = {9.0, 8.0, 13.0}, E_TARGET[3] = {0.0, 4.5, 0.0}, E_FOV = 40.0;
static void pixel_dir(int w, int h, int i, int j, double d[3])
{
    svo_test_camera_ray(E_EYE, E_TARGET, E_FOV, w, h, i, j, d);
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int a = 0; a < 3; a++)
        d[a] /= l;
}

static double phase_hg(double g, double c)
{
    double q = 1.0 + g * g - 2.0 * g * c;
    return (1.0 - g * g) / (q * sqrt(q));
}

/* Albedo 0: the pixel is T_cam(end) times what lies behind, exactly: the background over
 * the volume alone, and with the platform the absorb image less its smoke. */
static void energy_albedo0(const char *svo, const char *dev)
{
    char opts[256];
    image a0 = {0}, ab = {0};
    snprintf(opts, sizeof opts, "%s --size 48x36 --volume-only --albedo 0", dev);
    if (view(svo, opts, "a0", &a0)) {
        int off = 0;
        for (int k = 0; k < a0.w * a0.h; k++)
            for (int c = 0; c < 3; c++) {
                float want = BG[c] * expf(-a0.tau[k]);
                off += dev[2] == 'c' ? a0.rgb[3 * k + c] != want
                                     : !(fabsf(a0.rgb[3 * k + c] - want) <= 1e-6f);
            }
        printf("energy %s: %d values off T_cam(end) * background\n", opts, off);
        CHECKF(off == 0, "%s: %d values off", opts, off);
    }
    image_free(&a0);
    /* Both shadow rays exact (--no-ray-stop): then only roundings differ. */
    snprintf(opts, sizeof opts, "%s --size 48x36 --no-ray-stop --albedo 0", dev);
    char opts2[256];
    snprintf(opts2, sizeof opts2, "%s --size 48x36 --no-ray-stop --lighting absorb", dev);
    if (view(svo, opts, "a0p", &a0) && view(svo, opts2, "abp", &ab)) {
        double worst = 0;
        for (int k = 0; k < a0.w * a0.h; k++) {
            float op = ab.tau[k] > 0.0f ? 1.0f - expf(-ab.tau[k]) : 0.0f;
            for (int c = 0; c < 3; c++)
                worst = fmax(worst, fabs(a0.rgb[3 * k + c] - (ab.rgb[3 * k + c] - SMOKE[c] * op)));
        }
        printf("energy %s: worst %.3g against the absorb image less its smoke\n", opts, worst);
        CHECKF(worst <= 2e-6, "%s: %.3g", opts, worst);
    }
    image_free(&a0);
    image_free(&ab);
}

/* Light colour 0 (the ambient alone) and shadows off under a directional light: the sum
 * over segments telescopes to A (p E + a)(1 - T_cam(end)) + T_cam(end) b, p constant
 * along a ray; within float rounding. */
static void energy_closed(const char *svo, const char *dev)
{
    static const char *const cases[3] = {
        "--light-color 0,0,0 --ambient 0.3,0.2,0.1",
        "--shadows off --light-dir 0.3,1,-0.4 --phase-g 0.6 --light-color 1,0.5,0.25",
        "--shadows off --light-dir -1,0.2,0.5 --phase-g -0.8 --albedo 0.5",
    };
    const double E[3][3] = {{0, 0, 0}, {1, 0.5, 0.25}, {1, 1, 1}};
    const double amb[3][3] = {{0.3, 0.2, 0.1}, {AMBIENT, AMBIENT, AMBIENT}, {AMBIENT, AMBIENT, AMBIENT}};
    const double L[3][3] = {{0, 1, 0}, {0.3, 1, -0.4}, {-1, 0.2, 0.5}};
    const double g[3] = {0, 0.6, -0.8}, A[3] = {ALBEDO, ALBEDO, 0.5};
    for (int q = 0; q < 3; q++) {
        char opts[512];
        snprintf(opts, sizeof opts, "%s --size 48x36 --volume-only --eye %g,%g,%g --target %g,%g,%g "
                 "--fov %g %s", dev, E_EYE[0], E_EYE[1], E_EYE[2], E_TARGET[0], E_TARGET[1],
                 E_TARGET[2], E_FOV, cases[q]);
        image im;
        if (!view(svo, opts, "closed", &im))
            continue;
        double ln = sqrt(L[q][0] * L[q][0] + L[q][1] * L[q][1] + L[q][2] * L[q][2]), worst = 0;
        for (int j = 0; j < im.h; j++)
            for (int i = 0; i < im.w; i++) {
                double d[3];
                pixel_dir(im.w, im.h, i, j, d);
                double p = phase_hg(g[q], (L[q][0] * d[0] + L[q][1] * d[1] + L[q][2] * d[2]) / ln);
                double t = exp(-(double)im.tau[j * im.w + i]);
                for (int c = 0; c < 3; c++) {
                    double want = A[q] * (p * E[q][c] + amb[q][c]) * (1.0 - t) + t * BG[c];
                    double e = fabs(im.rgb[3 * (j * im.w + i) + c] - want) / fmax(1.0, want);
                    worst = fmax(worst, e);
                }
            }
        printf("energy %s: worst relative %.3g against the closed form\n", cases[q], worst);
        CHECKF(worst <= 1e-5, "%s %s: %.3g", dev, cases[q], worst);
        image_free(&im);
    }
}

static int cmd_energy(void)
{
    const int d[3] = {24, 24, 24};
    const char *svo = write_grid("sparse", GRID_SPARSE, d, 0);
    int gl = gl_available(svo);
    if (!gl && !svo_test_allow_no_gl())
        return 1;
    energy_albedo0(svo, "--cpu");
    energy_closed(svo, "--cpu");
    if (gl) {
        energy_albedo0(svo, "--gpu");
        energy_closed(svo, "--gpu");
    }
    return svo_test_finish("test_lighting energy");
}

/* ---- slab: a uniform slab ------------------------------------------------------------ */

/* The slab: 16 x 16 x 1 voxels of density 1, placed by svo-view in x, y in [-4, 4] x [1, 9],
 * z in [-H, H], H = 0.25 (a voxel is 0.5: no two of its leaves merge, the other half of
 * every 2^3 block being outside the grid), seen from (0, 5, 20) toward -z, fov 15, every
 * ray crossing both faces. A directional light along z: front (--light-dir 0,0,1, behind
 * the camera) gives T_light(z) = exp(-sigma (H - z)), back (0,0,-1) exp(-sigma (z + H)).
 * The renderer's sum over a ray's segments (its crossings of the voxels' x and y planes),
 * each T_cam(start) (1 - exp(-sigma l)) A (p E T_light(mid) + a), plus T_cam(end) b, in
 * double; and the integral, sigma e^(-sigma s) in place of the segment's weight: with
 * mu = -d.z and tau_c = 2 H sigma / mu,
 *   front: A p E (1 - e^(-(1 + mu) tau_c)) / (1 + mu),
 *   back:  A p E e^(-2 H sigma) (1 - e^(-(1 - mu) tau_c)) / (1 - mu)   (tau_c e^(-2 H sigma) at mu = 1),
 * plus A a (1 - e^(-tau_c)) + e^(-tau_c) b. On one segment of optical depth x the two
 * differ by the factor exp(m (2 + m) x^2 / 24 + O(x^4)), m = mu front, -mu back: within
 * x^2 / 8 for the largest segment's x. At sigma 1.5 (x up to 0.77) the renderer splits
 * the segments (SVO_SPLIT_TAU, svo_light.h) and follows T_light's linear change across
 * each piece, so it is held to the integral; the sum is what one shadow ray a segment gave. */
#define SLAB_H 0.25
static const double S_EYE[3] = {0.0, 5.0, 20.0};

static void slab_expect(int w, int h, int i, int j, double sigma, double g, int back,
                        double disc[3], double cont[3])
{
    double d[3];
    svo_test_camera_ray(S_EYE, (double[3]){0.0, 5.0, 0.0}, 15.0, w, h, i, j, d);
    double n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int a = 0; a < 3; a++)
        d[a] /= n;
    double s_in = (SLAB_H - S_EYE[2]) / d[2], s_out = (-SLAB_H - S_EYE[2]) / d[2];
    double cuts[128];
    int nc = 0;
    cuts[nc++] = s_in;
    for (int a = 0; a < 2; a++)
        for (int k = 0; k <= 16; k++) {
            double plane = (a == 0 ? -4.0 : 1.0) + 0.5 * k;
            double s = d[a] != 0.0 ? (plane - S_EYE[a]) / d[a] : -1.0;
            if (s > s_in && s < s_out)
                cuts[nc++] = s;
        }
    cuts[nc++] = s_out;
    for (int x = 1; x < nc; x++) /* insertion sort */
        for (int y = x; y > 0 && cuts[y] < cuts[y - 1]; y--) {
            double t = cuts[y];
            cuts[y] = cuts[y - 1];
            cuts[y - 1] = t;
        }
    double p = phase_hg(g, back ? -d[2] : d[2]), mu = -d[2], single = 0;
    for (int k = 1; k < nc; k++) {
        double zm = S_EYE[2] + d[2] * 0.5 * (cuts[k - 1] + cuts[k]);
        double tl = exp(-sigma * (back ? zm + SLAB_H : SLAB_H - zm));
        single += exp(-sigma * (cuts[k - 1] - s_in)) * (1.0 - exp(-sigma * (cuts[k] - cuts[k - 1]))) * tl;
    }
    double tc = sigma * (s_out - s_in), q = back ? 1.0 - mu : 1.0 + mu;
    double integral = back && q < 1e-12 ? tc * exp(-2.0 * SLAB_H * sigma)
                                        : (back ? exp(-2.0 * SLAB_H * sigma) : 1.0) * (1.0 - exp(-q * tc)) / q;
    for (int c = 0; c < 3; c++) {
        double rest = ALBEDO * AMBIENT * (1.0 - exp(-tc)) + exp(-tc) * BG[c];
        disc[c] = ALBEDO * p * single + rest;
        cont[c] = ALBEDO * p * integral + rest;
    }
}

static int cmd_slab(void)
{
    const int d[3] = {16, 16, 1};
    const char *svo = write_grid("slab", GRID_SLAB, d, 0);
    const double sigma = 1.5;
    for (int q = 0; q < 4; q++) {
        int back = q & 1;
        double g = q < 2 ? 0.0 : 0.5;
        char opts[512];
        snprintf(opts, sizeof opts, "--cpu --size 33x25 --volume-only --no-ray-stop --eye 0,5,20 "
                 "--target 0,5,0 --fov 15 --sigma-scale %g --light-dir 0,0,%d --phase-g %g",
                 sigma, back ? -1 : 1, g);
        image im;
        if (!view(svo, opts, "slab", &im))
            continue;
        double worst = 0, gap = 0, bound = 0;
        for (int j = 0; j < im.h; j++)
            for (int i = 0; i < im.w; i++) {
                double disc[3], cont[3];
                slab_expect(im.w, im.h, i, j, sigma, g, back, disc, cont);
                for (int c = 0; c < 3; c++) {
                    worst = fmax(worst, fabs(im.rgb[3 * (j * im.w + i) + c] - cont[c]) / cont[c]);
                    gap = fmax(gap, fabs(disc[c] - cont[c]) / cont[c]);
                }
            }
        /* The largest segment: at most the chord of the most oblique ray (the corner's). */
        double th = tan(7.5 * M_PI / 180.0), aspect = 33.0 / 25.0;
        double x = sigma * 2.0 * SLAB_H * sqrt(1.0 + th * th * (1.0 + aspect * aspect));
        bound = x * x / 8.0;
        /* Head-on (the centre pixel, x0 = 2 H sigma): the closed forms of the integral,
         * front A p E (1 - e^(-2 x0)) / 2, back A p E x0 e^(-x0) (the single sample's sum:
         * (1 - e^(-2 x0)) / (2 cosh(x0 / 2)) and 2 sinh(x0 / 2) e^(-x0)). */
        double x0 = 2.0 * SLAB_H * sigma, p0 = phase_hg(g, back ? 1.0 : -1.0);
        double head = ALBEDO * p0 * (back ? x0 * exp(-x0) : 0.5 * (1.0 - exp(-2.0 * x0)));
        double want0 = head + ALBEDO * AMBIENT * (1.0 - exp(-x0)) + exp(-x0) * BG[0];
        double got0 = im.rgb[3 * (12 * im.w + 16)];
        printf("slab %s g %g: worst relative %.3g against the integral (a shadow ray a segment: "
               "%.3g, bound x^2/8 = %.3g); head-on %.7g, closed form %.7g\n",
               back ? "back-lit" : "front-lit", g, worst, gap, bound, got0, want0);
        CHECKF(worst <= 2e-5, "%s: %.3g off the integral", opts, worst);
        CHECKF(fabs(got0 - want0) <= 2e-5 * want0, "%s: head-on %.9g, closed form %.9g", opts, got0, want0);
        image_free(&im);
    }
    return svo_test_finish("test_lighting slab");
}

/* ---- finite: extremes ---------------------------------------------------------------- */

/* Every value finite, >= 0 and at most the brightest the model allows (A (p_max E + a) +
 * b with E = 1, a = 0.15); returns the values that are not. */
static int not_finite(const image *im, double g)
{
    double top = ALBEDO * (phase_hg(fabs(g), 1.0) + AMBIENT) + 1.0;
    int bad = 0;
    for (int k = 0; k < im->w * im->h; k++) {
        bad += !(isfinite(im->tau[k]) && im->tau[k] >= 0.0f);
        for (int c = 0; c < 3; c++)
            bad += !(isfinite(im->rgb[3 * k + c]) && im->rgb[3 * k + c] >= 0.0f &&
                     im->rgb[3 * k + c] <= top);
    }
    return bad;
}

/* The box is [-4, 4] x [1, 9] x [-4, 4]: (4,9,4) its corner, (0,5,0) its centre (a lattice
 * corner), then far, directional, and the eye far away. */
static const char *const EXTREME_LIGHTS[] = {"--light 4,9,4", "--light 0,5,0", "--light 1e5,1e5,1e5",
                                             "--light-dir 1,1,1", "--light 4,9,4 --eye 1e5,1e5,1e5 --target 0,5,0"};

/* Renders the thin and the dense cube under every extreme light with each of more[] (after
 * extra), on the CPU and, with gl, the GPU: every value finite and in range; with more[bg_m]
 * the thin cube is the background. Prints "NAME: N renders, ...". */
static void finite_sweep(const char *name, const char *tag, const char *thin, const char *dense,
                         const char *extra, const char *const *more, size_t n_more, size_t bg_m,
                         int gl)
{
    int runs = 0, bad_runs = 0;
    for (int g = 0; g < 1 + gl; g++)
        for (int f = 0; f < 2; f++)
            for (size_t l = 0; l < sizeof EXTREME_LIGHTS / sizeof *EXTREME_LIGHTS; l++)
                for (size_t m = 0; m < n_more; m++) {
                    char opts[512];
                    snprintf(opts, sizeof opts, "%s --size 24x18%s %s %s", g ? "--gpu" : "--cpu",
                             extra, EXTREME_LIGHTS[l], more[m]);
                    image im;
                    if (!view(f ? dense : thin, opts, tag, &im))
                        continue;
                    int bad = not_finite(&im, strstr(more[m], "0.99") ? 0.99 : 0.0);
                    runs++;
                    bad_runs += bad > 0;
                    CHECKF(bad == 0, "density %s, %s: %d values not finite or out of range",
                           f ? "1e30" : "1e-30", opts, bad);
                    /* Thin smoke at sigma 1 is the background; dense, where hit, absorbs all. */
                    if (f == 0 && m == bg_m)
                        for (int k = 0; k < 3 * im.w * im.h; k++)
                            CHECKF(fabsf(im.rgb[k] - BG[k % 3]) <= 1e-6f, "%s: %g", opts, im.rgb[k]);
                    image_free(&im);
                }
    printf("%s: %d renders, %d with a value not finite or out of range\n", name, runs, bad_runs);
}

static int cmd_finite(void)
{
    const int d[3] = {4, 4, 4};
    const char *thin = write_grid("thin", GRID_CUBE, d, 1e-30f);
    const char *dense = write_grid("dense", GRID_CUBE, d, 1e30f);
    int gl = gl_available(thin);
    if (!gl && !svo_test_allow_no_gl())
        return 1;
    static const char *const more[] = {"--volume-only", "--volume-only --sigma-scale 1",
                                       "--sigma-scale 1e30 --phase-g 0.99", "--phase-g -0.99 --mode texture"};
    finite_sweep("finite", "finite", thin, dense, "", more, sizeof more / sizeof *more, 1, gl);
    return svo_test_finish("test_lighting finite");
}

/* ---- agree: the GPU and --cpu -------------------------------------------------------- */

/* The GPU and --cpu radiance within 1e-4 (relative past 1) for every case of extra, with
 * SHADOWS before them, on svo; then once on dense, whose pixels take several passes on
 * llvmpipe. WHAT names the sweep in the output, TAG its files. */
static void agree_sweep(const char *what, const char *tag, const char *shadows, const char *svo,
                        const char *dense, const char *const *cases, int n)
{
    for (int q = 0; q <= n; q++) {
        const char *file = q == n ? dense : svo;
        const char *extra = q == n ? "--light 0,5,0 --sigma-scale 0.2 --no-ray-stop" : cases[q];
        image g = {0}, c = {0};
        char opts[512], tg[64], tc[64];
        snprintf(tg, sizeof tg, "%s_gpu", tag);
        snprintf(tc, sizeof tc, "%s_cpu", tag);
        snprintf(opts, sizeof opts, "--gpu --size 48x36 %s%s", shadows, extra);
        int ok = view(file, opts, tg, &g);
        snprintf(opts, sizeof opts, "--cpu --size 48x36 %s%s", shadows, extra);
        ok = ok && view(file, opts, tc, &c);
        if (ok) {
            int bad = 0, nv = 3 * g.w * g.h;
            double worst = 0;
            for (int k = 0; k < nv; k++) {
                double e = fabs(g.rgb[k] - c.rgb[k]) / fmax(1.0, fabs(c.rgb[k]));
                worst = fmax(worst, e);
                bad += !(e <= 1e-4);
            }
            /* Texture mode: a sample within rounding of a texel's face may take the
             * neighbour on one side (test_view agree), in 1% of the values at most. */
            int allowed = strstr(extra, "texture") ? nv / 100 : 0;
            printf("%s [%s]: worst %.3g, %d of %d values beyond 1e-4\n", what, extra, worst, bad, nv);
            CHECKF(bad <= allowed, "%s [%s]: %d values beyond 1e-4 (worst %.3g)", what, extra, bad, worst);
        }
        image_free(&g);
        image_free(&c);
    }
}

static int cmd_agree(void)
{
    const int d[3] = {24, 24, 24}, dd[3] = {64, 64, 64};
    const char *svo = write_grid("sparse", GRID_SPARSE, d, 0);
    const char *dense = write_grid("dense", GRID_DENSE, dd, 0);
    if (!gl_available(svo))
        return svo_test_allow_no_gl() ? svo_test_skip("test_lighting agree", "no headless GL") : 1;
    static const char *const cases[] = {
        "", "--traversal revelles", "--traversal hdda", "--volume-only --light 0,5,0",
        "--light-dir 1,0.4,-2 --phase-g 0.8", "--shadows off --phase-g -0.5",
        "--no-ray-stop --light-color 2,1,0.5", "--composite thesis --albedo 0.3",
        "--mode texture", "--mode texture --filter linear --shadow-step 0.3",
        "--mode texture --step 0.05 --half",
    };
    agree_sweep("agree", "agree", "", svo, dense, cases, (int)(sizeof cases / sizeof *cases));
    /* The dense case did take passes: some pixel's work is several budgets. */
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --lighting scatter --shadows ray --size 48x36 "
             "--light 0,5,0 --sigma-scale 0.2 --no-ray-stop --json '%s'", svo_test_bin("svo-view"), dense);
    const char *log, *at;
    CHECK(svo_test_run(cmd, &log) == 0);
    at = strstr(log, "\"nodes_visited\": {\"mean\": ");
    double mean = 0, max = 0;
    CHECKF(at && sscanf(at, "\"nodes_visited\": {\"mean\": %lf, \"max\": %lf", &mean, &max) == 2 &&
               max > 2.0 * SVO_SCATTER_BUDGET,
           "the dense case's work per pixel: mean %g, max %g (a pass: %d)", mean, max, SVO_SCATTER_BUDGET);
    printf("agree: the dense case reads %.0f nodes a pixel on average, %.0f at most (a pass: %d)\n",
           mean, max, SVO_SCATTER_BUDGET);
    return svo_test_finish("test_lighting agree");
}

/* ---- reference: svo-accuracy lit ----------------------------------------------------- */

/* svo-view --cpu/--gpu OPTS VIEW_OPTS against svo-accuracy lit OPTS REF_OPTS (its own walk,
 * in double, 16 sub-intervals per voxel unless REF_OPTS says otherwise): the max |view -
 * reference| over every value, and in *worst_rel (may be NULL) the max of it over
 * max(1, |reference|); -1 when a tool failed. */
static double against_reference_full(const char *svo, const char *dev, const char *opts, const char *ref_opts,
                                     const char *view_opts, double *worst_rel)
{
    char ref[700], cmd[4096];
    snprintf(ref, sizeof ref, "%s.pfm", svo_test_path("ref"));
    snprintf(cmd, sizeof cmd, "'%s' lit '%s' --size 33x25 %s %s -o '%s'", svo_test_bin("svo-accuracy"),
             svo, opts, ref_opts, ref);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
    char vopts[2200];
    snprintf(vopts, sizeof vopts, "%s --size 33x25 --volume-only --no-ray-stop %s %s", dev, opts,
             view_opts);
    image im;
    if (worst_rel)
        *worst_rel = -1;
    if (rc != 0 || !view(svo, vopts, "lit", &im))
        return -1;
    int w, h;
    float *r = svo_test_read_pfm_channels(ref, 3, &w, &h);
    double worst = -1, rel = -1;
    if (r && w == im.w && h == im.h) {
        worst = rel = 0;
        for (int k = 0; k < 3 * w * h; k++) {
            double e = fabs((double)im.rgb[k] - r[k]);
            worst = fmax(worst, e);
            rel = fmax(rel, e / fmax(1.0, fabs((double)r[k])));
        }
    }
    CHECKF(worst >= 0, "%s: the reference's image is missing or of another size", ref);
    free(r);
    image_free(&im);
    if (worst_rel)
        *worst_rel = rel;
    return worst;
}

static double against_reference_with(const char *svo, const char *dev, const char *opts,
                                     const char *view_opts)
{
    return against_reference_full(svo, dev, opts, "", view_opts, NULL);
}

static double against_reference(const char *svo, const char *dev, const char *opts)
{
    return against_reference_with(svo, dev, opts, "");
}

/* Max |view - reference| / max(1, |reference|) of svo-view --shadows ray against svo-accuracy
 * lit OPTS REF_OPTS (its sub-intervals), *worst_abs the absolute; -1 when a tool failed. */
static double against_reference_rel(const char *svo, const char *dev, const char *opts, const char *ref_opts,
                                    double *worst_abs)
{
    double rel;
    *worst_abs = against_reference_full(svo, dev, opts, ref_opts, "--shadows ray", &rel);
    return rel;
}

/* The leaves of the tree at path, for a fixture that must have merged ones. */
static long leaf_count(const char *path)
{
    svo_packed p = {0};
    svo_error err = {0};
    long n = -1;
    if (svo_packed_read(path, NULL, &p, NULL, &err) == SVO_OK) {
        n = 0;
        for (size_t k = 0; k < p.int_count; k++)
            n += p.nodes[k] < 0;
    }
    CHECKF(n >= 0, "%s: %s", path, err.message);
    svo_packed_free(&p);
    return n;
}

/* Thick merged leaves: one leaf spans many voxels (identical neighbours merged), so one
 * T_light per segment was far off (the 16x16x2 slab: 0.029 at g 0, 5.5 at g 0.9); ray
 * splits such segments (svo_light.h, SVO_SPLIT_TAU). Against the reference at 256
 * sub-intervals per voxel (at its 16 the reference's own midpoint rule is 9e-3 off where
 * p is 190), within 1e-3 of max(1, the value): the values reach 57 at g 0.9, where the
 * float phase's rounding near its peak alone is 2e-5 of them. The box (leaves of 16^3,
 * sigma 4) takes more than one pass (nodes past SVO_SCATTER_BUDGET), paused inside leaves. */
static void reference_thick(int gl)
{
    const int ds[3] = {16, 16, 2}, dc[3] = {16, 16, 16}, db[3] = {64, 64, 64};
    const char *slab = write_grid("thick", GRID_SLAB, ds, 0);
    const char *cube = write_grid("cube16", GRID_CUBE, dc, 1.0f);
    const char *box = write_grid("box64", GRID_BOX, db, 0);
    CHECKF(leaf_count(slab) == 64 && leaf_count(cube) == 8, "the thick fixtures' leaves: %ld, %ld (want 64 "
           "of 2^3, 8 of 8^3)", leaf_count(slab), leaf_count(cube));
    static const char sl[] = "--eye 0,5,20 --target 0,5,0 --fov 15 --sigma-scale 1.5 ";
    static const char cb[] = "--eye 0,5,20 --target 0,5,0 --fov 30 --sigma-scale 1.5 ";
    struct { const char *name, *svo, *cam, *opts, *ref; double limit; } cases[] = {
        {"the 16x16x2 slab (2^3 leaves) lit from behind, g 0", slab, sl, "--light-dir 0,0,-1", "--subsamples 256", 1e-3},
        {"the same, g 0.9", slab, sl, "--light-dir 0,0,-1 --phase-g 0.9", "--subsamples 256", 1e-3},
        {"the same lit obliquely, g 0.9", slab, sl, "--light-dir 1,0.5,-1 --phase-g 0.9", "--subsamples 256", 1e-3},
        {"a 16^3 cube (8^3 leaves) lit from behind, g 0.9", cube, cb, "--light-dir 0,0,-1 --phase-g 0.9",
         "--subsamples 256", 1e-3},
        {"the cube under the default point light, g 0", cube, "--sigma-scale 1.5 ", "", "--subsamples 256", 1e-3},
        {"the same, g 0.9", cube, "--sigma-scale 1.5 ", "--phase-g 0.9", "--subsamples 256", 1e-3},
        {"a box of 16^3 leaves (64^3), sigma 0.4", box, "--sigma-scale 0.4 ", "--light-dir 0.3,1,0.2", "", 1e-3},
        {"limit: the box at sigma 4, its shadow's kinks in its leaves", box, "--sigma-scale 4 ",
         "--light-dir 0.3,1,0.2", "--subsamples 64", 3e-3},
    };
    for (size_t q = 0; q < sizeof cases / sizeof *cases; q++)
        for (int g = 0; g < 1 + gl; g++) {
            char opts[512];
            snprintf(opts, sizeof opts, "%s%s", cases[q].cam, cases[q].opts);
            double abs_err = -1;
            double worst = against_reference_rel(cases[q].svo, g ? "--gpu" : "--cpu", opts, cases[q].ref, &abs_err);
            printf("reference, thick leaves: %s (%s): max |ray - reference| %.3g, relative to max(1, it) %.3g\n",
                   cases[q].name, g ? "gpu" : "cpu", abs_err, worst);
            CHECKF(worst >= 0 && worst <= cases[q].limit, "%s [%s] %s: %.3g", cases[q].name, opts,
                   g ? "gpu" : "cpu", worst);
        }
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --size 33x25 --volume-only --no-ray-stop --lighting scatter "
             "--shadows ray --sigma-scale 4 --light-dir 0.3,1,0.2 --json '%s'", svo_test_bin("svo-view"), box);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    const char *mx = strstr(log, "\"nodes_visited\"");
    mx = mx ? strstr(mx, "\"max\"") : NULL;
    double most = mx ? atof(mx + 6) : 0; /* past "max": */
    CHECKF(rc == 0 && most > SVO_SCATTER_BUDGET, "the box at sigma 4 takes one pass a pixel: nodes %.0f", most);
}

static int reference_available(void)
{
    char cmd[1024];
    snprintf(cmd, sizeof cmd, "'%s' lit --help >/dev/null 2>&1", svo_test_bin("svo-accuracy"));
    return svo_test_run(cmd, NULL) == 0;
}

/* The cases are chosen where one T_light and one phase per leaf is accurate (leaves thin
 * along the camera ray, T_light and the phase smooth across each leaf): there --shadows ray
 * is within 1e-3 of the reference's integral. Where a shadow's edge or a near light's
 * phase changes across a leaf, the single sample per leaf is off to first order in the
 * leaf's size: those cases ("limit") are held to 3e-2 and their errors reported. */
static int cmd_reference(void)
{
    if (!reference_available())
        return svo_test_skip("test_lighting reference", "svo-accuracy has no lit command");
    const int d1[3] = {1, 1, 1}, ds[3] = {16, 16, 1}, dc[3] = {16, 16, 16}, db[3] = {32, 32, 32};
    const char *one = write_grid("one", GRID_ONE, d1, 0);
    const char *slab = write_grid("slab", GRID_SLAB, ds, 0);
    const char *checker = write_grid("checker", GRID_CHECKER, dc, 0);
    const char *block = write_grid("block", GRID_BLOCK, db, 0);
    int gl = gl_available(one);
    if (!gl && !svo_test_allow_no_gl())
        return 1;
    static const char slab_cam[] = "--eye 0,5,20 --target 0,5,0 --fov 15 --sigma-scale 0.05 ";
    /* The block's camera sees the smoke under it and its shadow, not the block's voxels. */
    static const char block_cam[] = "--eye 0,3.5,14 --target 0,1.8,0 --fov 20 --sigma-scale 0.1 ";
    struct { const char *name, *svo, *cam, *opts; double limit; } cases[] = {
        {"a single voxel", one, "", "--sigma-scale 0.01", 1e-3},
        {"a single voxel, g 0.5", one, "", "--sigma-scale 0.01 --light-dir 1,2,0.5 --phase-g 0.5", 1e-3},
        {"a single voxel, g -0.9", one, "", "--sigma-scale 0.01 --light-dir 1,2,0.5 --phase-g -0.9", 1e-3},
        {"the slab lit from behind, g -0.9", slab, slab_cam, "--light-dir 0,0,-1 --phase-g -0.9", 1e-3},
        {"the slab lit from behind, g 0", slab, slab_cam, "--light-dir 0,0,-1 --phase-g 0", 1e-3},
        {"the slab lit from behind, g 0.9", slab, slab_cam, "--light-dir 0,0,-1 --phase-g 0.9", 1e-3},
        {"the slab lit from the front, g -0.9", slab, slab_cam, "--light-dir 0,0,1 --phase-g -0.9", 1e-3},
        {"the slab lit from the front, g 0.9", slab, slab_cam, "--light-dir 0,0,1 --phase-g 0.9", 1e-3},
        {"a block between the light and the smoke", block, block_cam, "--light-dir 0,1,0", 1e-3},
        {"the same, g 0.9", block, block_cam, "--light-dir 0,1,0 --phase-g 0.9", 1e-3},
        {"the light inside the volume", checker, "", "--sigma-scale 0.1 --light 0.3,5.2,0.1", 1e-3},
        {"the light on a lattice corner", checker, "", "--sigma-scale 0.1 --light 0.5,5,0", 1e-3},
        {"the light on a lattice plane", checker, "", "--sigma-scale 0.1 --light 1,5.3,0.2", 1e-3},
        {"limit: the block's shadow edge across voxels", block, block_cam, "--light 0,30,0", 3e-2},
        {"limit: a light beside a single voxel, g 0.5", one, "", "--sigma-scale 0.01 --light 5,3,2 "
         "--phase-g 0.5", 3e-2},
        {"limit: the light inside, g 0.9", checker, "", "--sigma-scale 0.1 --light 1,5.3,0.2 "
         "--phase-g 0.9", 3e-2},
    };
    for (size_t q = 0; q < sizeof cases / sizeof *cases; q++)
        for (int g = 0; g < 1 + gl; g++) {
            char opts[512];
            snprintf(opts, sizeof opts, "%s%s", cases[q].cam, cases[q].opts);
            double worst = against_reference(cases[q].svo, g ? "--gpu" : "--cpu", opts);
            printf("reference %s (%s): max |ray - reference| %.3g\n", cases[q].name,
                   g ? "gpu" : "cpu", worst);
            CHECKF(worst >= 0 && worst <= cases[q].limit, "%s [%s] %s: %.3g", cases[q].name, opts,
                   g ? "gpu" : "cpu", worst);
        }
    reference_thick(gl);
    /* The block does shadow the smoke in view. */
    image lit = {0}, off = {0};
    char opts[512];
    snprintf(opts, sizeof opts, "--cpu --size 33x25 --volume-only %s --light-dir 0,1,0", block_cam);
    if (view(block, opts, "lit", &lit)) {
        strcat(opts, " --shadows off");
        if (view(block, opts, "off", &off)) {
            double most = 0;
            for (int k = 0; k < 3 * lit.w * lit.h; k++)
                most = fmax(most, off.rgb[k] - lit.rgb[k]);
            printf("reference: the block's shadow takes up to %.3g off a value\n", most);
            CHECKF(most > 0.02, "the block casts no shadow in view: %.3g", most);
        }
    }
    image_free(&lit);
    image_free(&off);
    return svo_test_finish("test_lighting reference");
}

/* ---- cache: --shadows cache ----------------------------------------------------------- */

/* The cache's bound (docs/lighting.md, "The shadow cache"): where the smoke is laterally
 * uniform across a cached cube (its density a function of the coordinate along the light's
 * direction l only, over the cube), T_light at the cube's centre c and at a segment's
 * midpoint m in it differ by the factor exp(+-x), x = sigma rho_max |(m - c) . l| <=
 * sigma rho_max (w_x |l_x| + w_y |l_y| + w_z |l_z|), w the cube's half edges (clipped to the
 * data) and rho_max its largest density; summed over a pixel's segments, whose weights add
 * up to A (1 - T_cam(end)):
 *     |C_cache - C_ray| <= A E p_max (e^x - 1) (1 - T_cam(end)).
 * x is given per case (scene units); a case with x 0 has no bound (a shadow's edge or a
 * near point light across a cube) and is held to a measured limit. Returns the largest
 * |cache - ray| over the values and, in *over, the values past the bound. */
static double cache_vs_ray(const image *c, const image *r, double x, double pmax, int *over)
{
    double worst = 0;
    *over = 0;
    for (int k = 0; k < c->w * c->h; k++) {
        double b = ALBEDO * pmax * (exp(x) - 1.0) * (1.0 - exp(-(double)r->tau[k])) + 1e-6;
        for (int ch = 0; ch < 3; ch++) {
            double e = fabs((double)c->rgb[3 * k + ch] - r->rgb[3 * k + ch]);
            worst = fmax(worst, e);
            *over += x > 0.0 && !(e <= b);
        }
    }
    return worst;
}

/* A case: the scene's options (the reference's too), the cache's own (--shadow-depth), the
 * bound's x (0: none, held to limit instead), the phase's g, and whether to hold the cache
 * to the reference as well. */
typedef struct cache_spec {
    const char *name, *svo, *opts, *cache_opts;
    double x, g, limit;
    int ref;
} cache_spec;

/* Renders the case with --shadows ray and cache on dev; the worst |cache - ray|, checked
 * against the bound x (or the limit) and, with ref, |cache - reference| against the same
 * plus ray's 1e-3. */
static void cache_case(const cache_spec *q, const char *dev)
{
    char o[700];
    image c = {0}, r = {0};
    const char *name = q->name, *svo = q->svo, *opts = q->opts;
    double x = q->x, g = q->g, limit = q->limit;
    snprintf(o, sizeof o, "%s --size 33x25 --volume-only --no-ray-stop --shadows ray %s", dev, opts);
    int ok = view(svo, o, "cray", &r);
    snprintf(o, sizeof o, "%s --size 33x25 --volume-only --no-ray-stop --shadows cache %s %s", dev, opts,
             q->cache_opts);
    ok = ok && view(svo, o, "ccache", &c);
    if (ok) {
        int over;
        double pmax = phase_hg(fabs(g), 1.0), worst = cache_vs_ray(&c, &r, x, pmax, &over);
        double bound = ALBEDO * pmax * (exp(x) - 1.0);
        printf("cache %s (%s): max |cache - ray| %.3g, bound %s%.3g\n", name, dev, worst,
               x > 0.0 ? "A p_max (e^x - 1) = " : "(none; limit) ", x > 0.0 ? bound : limit);
        CHECKF(x > 0.0 ? over == 0 : worst <= limit, "%s [%s] %s: %.3g (%d values past the bound)",
               name, opts, dev, worst, over);
        if (q->ref) {
            snprintf(o, sizeof o, "--shadows cache %s", q->cache_opts);
            double e = against_reference_with(svo, dev, opts, o);
            printf("cache %s (%s): max |cache - reference| %.3g\n", name, dev, e);
            CHECKF(e >= 0 && e <= (x > 0.0 ? bound : limit) + 1e-3, "%s [%s] %s: %.3g off the reference",
                   name, opts, dev, e);
        }
    }
    image_free(&c);
    image_free(&r);
}

/* The bound on small grids, and the cases it does not cover, measured. */
static void cache_bounds(const char *dev)
{
    const int d1[3] = {1, 1, 1}, ds[3] = {16, 16, 1}, dc[3] = {16, 16, 16}, db[3] = {32, 32, 32};
    const char *one = write_grid("one", GRID_ONE, d1, 0);
    const char *slab = write_grid("slab", GRID_SLAB, ds, 0);
    const char *checker = write_grid("checker", GRID_CHECKER, dc, 0);
    const char *block = write_grid("block", GRID_BLOCK, db, 0);
#define SLAB_CAM "--eye 0,5,20 --target 0,5,0 --fov 15 --sigma-scale 0.05 "
#define BLOCK_CAM "--eye 0,3.5,14 --target 0,1.8,0 --fov 20 --sigma-scale 0.1 "
    const cache_spec cases[] = {
        /* One voxel of edge 8 lit along y: x = sigma rho h / 2 = 0.04. */
        {"a single voxel lit from above", one, "--sigma-scale 0.01 --light-dir 0,1,0", "", 0.04, 0, 0, 1},
        {"the same, g 0.5", one, "--sigma-scale 0.01 --light-dir 0,1,0 --phase-g 0.5", "", 0.04, 0.5, 0, 1},
        /* The slab's voxels (0.5 across, 1 thick) lit along z: x = 0.05 * 0.5 / 2. */
        {"the slab lit from behind", slab, SLAB_CAM "--light-dir 0,0,-1", "", 0.0125, 0, 0, 1},
        {"the slab lit from the front, g 0.9", slab, SLAB_CAM "--light-dir 0,0,1 --phase-g 0.9", "", 0.0125,
         0.9, 0, 1},
        /* The block lit from above: a voxel's shadow rays stay in its column, so x =
         * 0.1 * 8.08 * 0.25 / 2 (the densest voxel's). */
        {"a block between the light and the smoke", block, BLOCK_CAM "--light-dir 0,1,0", "", 0.101, 0, 0, 1},
        /* No bound: a near point light (its direction turns across a voxel), the light
         * inside the volume, a shadow's edge across voxels. */
        {"a single voxel, the default light", one, "--sigma-scale 0.01", "", 0, 0, 2e-2, 1},
        {"the light inside the volume", checker, "--sigma-scale 0.1 --light 0.3,5.2,0.1", "", 0, 0, 2e-2, 1},
        {"the block's shadow edge (point light)", block, BLOCK_CAM "--light 0,30,0", "", 0, 0, 3e-2, 1},
        /* Coarser levels: the checker (uniform to 1%) lit from above, 2^(4 - D) voxels of
         * 0.5 a cube: x = 0.1 (1.01 h_D / 2 + 0.01 h), the columns' sums differing by one
         * voxel's 1%. */
        {"the checker lit from above", checker, "--sigma-scale 0.1 --light-dir 0,1,0", "", 0.1 * (1.01 * 0.25 + 0.005),
         0, 0, 1},
        {"the same, --shadow-depth 3", checker, "--sigma-scale 0.1 --light-dir 0,1,0", "--shadow-depth 3",
         0.1 * (1.01 * 0.5 + 0.005), 0, 0, 0},
        {"the same, --shadow-depth 2", checker, "--sigma-scale 0.1 --light-dir 0,1,0", "--shadow-depth 2",
         0.1 * (1.01 * 1.0 + 0.005), 0, 0, 0},
        {"the same, --shadow-depth 1", checker, "--sigma-scale 0.1 --light-dir 0,1,0", "--shadow-depth 1",
         0.1 * (1.01 * 2.0 + 0.005), 0, 0, 1},
    };
#undef SLAB_CAM
#undef BLOCK_CAM
    for (size_t k = 0; k < sizeof cases / sizeof *cases; k++)
        cache_case(&cases[k], dev);
}

/* Where the cache must equal ray: a segment whose midpoint is its leaf's centre under a
 * directional light (the same shadow ray from the same point): the single voxel seen head-on,
 * the centre pixel of an odd image (the other pixels: within the bound), thin enough (x 0.024)
 * that ray does not split the segment (SVO_SPLIT_TAU). And
 * --shadow-depth at the tree's depth is the default, to the bit. */
static void cache_exact(const char *dev, int exact)
{
    const int d1[3] = {1, 1, 1}, d[3] = {24, 24, 24};
    const char *one = write_grid("one", GRID_ONE, d1, 0);
    const char *sparse = write_grid("sparse", GRID_SPARSE, d, 0);
    static const char *const lights[] = {"--light-dir 0,0,1", "--light-dir 0.3,1,-0.2 --phase-g 0.6"};
    for (int l = 0; l < 2; l++) {
        char o[512];
        image c = {0}, r = {0};
        snprintf(o, sizeof o, "%s --size 33x25 --volume-only --eye 0,5,20 --target 0,5,0 --fov 40 "
                 "--sigma-scale 0.003 %s --shadows ", dev, lights[l]);
        char oc[600];
        snprintf(oc, sizeof oc, "%scache", o);
        strcat(o, "ray");
        if (view(one, o, "xray", &r) && view(one, oc, "xcache", &c)) {
            int k = 12 * 33 + 16;
            double e = 0;
            for (int ch = 0; ch < 3; ch++)
                e = fmax(e, fabs((double)c.rgb[3 * k + ch] - r.rgb[3 * k + ch]));
            printf("cache exact (%s, %s): head-on pixel %.9g vs ray %.9g (off %.3g)\n", dev, lights[l],
                   c.rgb[3 * k], r.rgb[3 * k], e);
            CHECKF(r.tau[k] > 0.0f && (exact ? e == 0.0 : e <= 1e-6), "%s %s: head-on cache %.9g, ray %.9g",
                   dev, lights[l], c.rgb[3 * k], r.rgb[3 * k]);
        }
        image_free(&c);
        image_free(&r);
    }
    image a = {0}, b = {0};
    char o[256];
    snprintf(o, sizeof o, "%s --size 40x30 --shadows cache --light 2,12,3", dev);
    char o2[300];
    snprintf(o2, sizeof o2, "%s --shadow-depth 5", o);
    if (view(sparse, o, "dflt", &a) && view(sparse, o2, "d5", &b)) {
        size_t n = (size_t)a.w * (size_t)a.h;
        CHECKF(memcmp(a.rgb, b.rgb, 3 * n * sizeof(float)) == 0 && memcmp(a.png, b.png, 3 * n) == 0,
               "%s: --shadow-depth 5 (the tree's depth) is not the default", dev);
    }
    image_free(&a);
    image_free(&b);
}

/* The GPU and --cpu caches agree within 1e-4, over traversals, lights, levels, texture mode
 * and the dense grid whose pixels take passes. */
static void cache_agree(void)
{
    const int d[3] = {24, 24, 24}, dd[3] = {64, 64, 64};
    const char *svo = write_grid("sparse", GRID_SPARSE, d, 0);
    const char *dense = write_grid("dense", GRID_DENSE, dd, 0);
    static const char *const cases[] = {
        "", "--traversal revelles", "--traversal hdda --phase-g 0.7", "--volume-only --light 0,5,0",
        "--light-dir 1,0.4,-2 --phase-g 0.8", "--shadow-depth 2", "--mode texture",
        "--mode texture --filter linear --shadow-step 0.3", "--mode texture --half --phase-g -0.4",
    };
    agree_sweep("cache agree", "cagree", "--shadows cache ", svo, dense, cases, (int)(sizeof cases / sizeof *cases));
}

/* The finite part's extremes with the cache: every value finite and in range. */
static void cache_finite(int gl)
{
    const int d[3] = {4, 4, 4};
    const char *thin = write_grid("thin", GRID_CUBE, d, 1e-30f);
    const char *dense = write_grid("dense4", GRID_CUBE, d, 1e30f);
    static const char *const more[] = {"--sigma-scale 1", "--sigma-scale 1e30 --phase-g 0.99 --volume-only",
                                       "--mode texture --phase-g -0.99", "--shadow-depth 1"};
    /* No background check here (bg_m past the list): the platform is in view. */
    finite_sweep("cache finite", "cfinite", thin, dense, " --shadows cache", more,
                 sizeof more / sizeof *more, sizeof more / sizeof *more, gl);
}

/* Coarse leaves (identical neighbours merged: one value for the whole cube) and texture
 * mode's T_light texture, measured against ray (reported; held to loose limits). */
static void cache_measured(const char *dev)
{
    const int d2[3] = {16, 16, 2}, db[3] = {32, 32, 32};
    const char *thick = write_grid("thick", GRID_SLAB, d2, 0);
    const char *block = write_grid("block", GRID_BLOCK, db, 0);
    const cache_spec cases[] = {
        /* The 16x16x2 slab's 2^3 blocks are single leaves (x = sigma * 1.5 per leaf). */
        {"coarse leaves: a 16x16x2 slab, sigma 1.5, lit from behind", thick,
         "--eye 0,5,20 --target 0,5,0 --fov 15 --sigma-scale 1.5 --light-dir 0,0,-1", "", 0, 0, 0.1, 1},
        {"coarse leaves: the same lit obliquely", thick,
         "--eye 0,5,20 --target 0,5,0 --fov 15 --sigma-scale 1.5 --light-dir 1,0.5,-1", "", 0, 0, 0.1, 0},
        {"texture mode: the block lit from above", block,
         "--eye 0,3.5,14 --target 0,1.8,0 --fov 20 --sigma-scale 0.1 --light-dir 0,1,0 --mode texture", "", 0, 0,
         3e-2, 0},
        {"texture mode, linear: the block's shadow edge", block,
         "--eye 0,3.5,14 --target 0,1.8,0 --fov 20 --sigma-scale 0.1 --light 0,30,0 --mode texture "
         "--filter linear", "", 0, 0, 3e-2, 0},
    };
    for (size_t k = 0; k < sizeof cases / sizeof *cases; k++)
        cache_case(&cases[k], dev);
}

/* The report's shadow_depth of svo-view --cpu OPTS FILE; -1 when it failed. */
static int reported_depth(const char *svo, const char *opts)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --lighting scatter --volume-only %s --json '%s'",
             svo_test_bin("svo-view"), opts, svo);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    const char *at = strstr(log, "\"shadow_depth\"");
    CHECKF(rc == 0 && at, "%s: exit %d: %s", cmd, rc, log);
    return rc == 0 && at ? atoi(at + 15) : -1; /* past "shadow_depth": */
}

/* The default level (docs/lighting.md, "The shadow cache"): the deepest whose points (a
 * shadow ray each) number at most 2.5 a pixel, and at least 2^18. A sparse 128^3 grid (a
 * leaf per filled voxel, none merged, 64^3 nodes at most a level above): level 7, a value per
 * leaf, where the image's budget holds its leaves, else level 6, whose image is that of
 * --shadow-depth 6 to the bit; --shadow-depth still forces a level. */
static void cache_default_depth(void)
{
    const int d[3] = {128, 128, 128};
    const char *svo = write_grid("sparse128", GRID_SPARSE, d, 0);
    long leaves = leaf_count(svo);
    CHECKF(leaves > 262144 && leaves <= 491520, "the fixture's leaves: %ld (want 2^18..2.5 x 512 x 384)", leaves);
    struct { const char *opts; int want; } cases[] = {
        {"--size 33x25", leaves <= 262144 ? 7 : 6},
        {"--size 512x384", leaves <= (long)(2.5 * 512 * 384) ? 7 : 6},
        {"--size 33x25 --shadow-depth 7", 7},
        {"--size 512x384 --shadow-depth 5", 5},
    };
    for (size_t q = 0; q < sizeof cases / sizeof *cases; q++) {
        int got = reported_depth(svo, cases[q].opts);
        printf("cache default depth: %ld leaves, %s: level %d\n", leaves, cases[q].opts, got);
        CHECKF(got == cases[q].want, "%s: shadow_depth %d, want %d (%ld leaves)", cases[q].opts, got, cases[q].want,
               leaves);
    }
    image a = {0}, b = {0};
    if (view(svo, "--cpu --size 33x25 --volume-only --shadows cache", "dd", &a) &&
        view(svo, "--cpu --size 33x25 --volume-only --shadows cache --shadow-depth 6", "d6", &b))
        CHECKF(memcmp(a.rgb, b.rgb, sizeof(float) * 3 * (size_t)a.w * (size_t)a.h) == 0,
               "the default at 33x25 is not --shadow-depth 6");
    image_free(&a);
    image_free(&b);
}

/* The default level's search counts every level's points in one walk: for each level D of
 * a few trees (leaves per voxel, coarse leaves that split, both), the level it picks for a
 * budget of exactly D's points (and one fewer) is the deepest whose lists (made per level by
 * svo_shadow_cache_lists_make, a walk of their own) have at most that many. And the lists
 * for --lod hold a point more per parent above D and a copy more per parent below it. */
static void cache_level_counts(void)
{
    const int d64[3] = {64, 64, 64}, d32[3] = {32, 32, 32};
    const char *svos[3] = {write_grid("lc_sparse", GRID_SPARSE, d64, 0), write_grid("lc_box", GRID_BOX, d64, 0),
                           write_grid("lc_block", GRID_BLOCK, d32, 0)};
    for (int t = 0; t < 3; t++) {
        svo_packed p = {0};
        svo_error err = {0};
        int read = svo_packed_read(svos[t], NULL, &p, NULL, &err) == SVO_OK;
        CHECKF(read, "%s", err.message);
        if (!read)
            continue;
        size_t counts[SVO_STACK_DEPTH + 1] = {0};
        for (int dd = 1; dd <= (int)p.depth; dd++) {
            svo_shadow_cache_lists l;
            CHECKF(svo_shadow_cache_lists_make(&p, dd, 0, &l, &err) == SVO_OK, "%s", err.message);
            counts[dd] = l.point_count;
            svo_shadow_cache_lists_free(&l);
        }
        int bad = 0;
        for (int dd = 1; dd <= (int)p.depth; dd++)
            for (size_t less = 0; less < 2; less++) {
                size_t budget = counts[dd] - (counts[dd] > 0 ? less : 0);
                int want = (int)p.depth, got = -1;
                while (want > 1 && counts[want] > budget)
                    want--;
                CHECK(svo_shadow_cache_default_depth(&p, budget, &got, &err) == SVO_OK);
                bad += got != want;
            }
        printf("cache level counts: %s, depth %u: levels %zu .. %zu points, %d wrong picks\n", svos[t],
               (unsigned)p.depth, counts[1], counts[p.depth], bad);
        CHECKF(bad == 0, "%s: the default level's counts differ from the lists'", svos[t]);
        /* --lod's lists: a point more for each parent above the level, a copy more for each
         * below it (parents per level counted here by a walk of the test's own). */
        size_t per_level[SVO_STACK_DEPTH + 2] = {0};
        struct { size_t base; int next; } st[SVO_STACK_DEPTH + 1] = {{0, 0}};
        for (int sp = 0; sp >= 0;) {
            if (st[sp].next == 8) {
                sp--;
                continue;
            }
            int32_t v = p.nodes[st[sp].base + (size_t)st[sp].next++];
            if (v > 0) {
                per_level[sp + 1]++;
                st[++sp].base = (size_t)v;
                st[sp].next = 0;
            }
        }
        for (int dd = 1; dd <= (int)p.depth; dd++) {
            svo_shadow_cache_lists a, b;
            CHECK(svo_shadow_cache_lists_make(&p, dd, 0, &a, &err) == SVO_OK);
            CHECK(svo_shadow_cache_lists_make(&p, dd, 1, &b, &err) == SVO_OK);
            size_t above = 0, below = 0;
            for (int k = 1; k <= (int)p.depth; k++)
                *(k < dd ? &above : &below) += k == dd ? 0 : per_level[k];
            CHECKF(b.point_count == a.point_count + above && b.copy_count == a.copy_count + below &&
                   b.count == a.count, "%s level %d: with parents %zu points, %zu copies; without %zu, %zu; "
                   "parents above %zu, below %zu", svos[t], dd, b.point_count, b.copy_count, a.point_count,
                   a.copy_count, above, below);
            svo_shadow_cache_lists_free(&a);
            svo_shadow_cache_lists_free(&b);
        }
        svo_packed_free(&p);
    }
}

/* The cache's option errors: exit 2, one line naming the option. */
static void cache_options(void)
{
    const int d[3] = {8, 8, 8};
    const char *svo = write_grid("sparse8", GRID_SPARSE, d, 0);
    struct { const char *args, *names; } cases[] = {
        {"--shadow-depth 0", "--shadow-depth"},  {"--shadow-depth 17", "--shadow-depth"},
        {"--shadow-depth x", "--shadow-depth"},  {"--shadow-depth 4", "--shadow-depth"},
        {"--shadow-depth 2 --shadows ray", "--shadow-depth"}, {"--shadow-depth 2 --no-shadows", "--shadow-depth"},
        {"--no-shadows --shadows cache", "--shadows"}, {"--shadows Cache", "--shadows"},
    };
    for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --lighting scatter --screenshot '%s' %s '%s'",
                 svo_test_bin("svo-view"), svo_test_path("x.png"), cases[q].args, svo);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        int lines = 0;
        for (const char *p = log; *p; p++)
            lines += *p == '\n';
        CHECKF(rc == 2 && strstr(log, cases[q].names) && lines == 1, "[%s]: exit %d, %d lines: %s",
               cases[q].args, rc, lines, log);
    }
}

static int cmd_cache(void)
{
    const int d1[3] = {1, 1, 1};
    const char *one = write_grid("one", GRID_ONE, d1, 0);
    int gl = gl_available(one);
    if (!gl && !svo_test_allow_no_gl())
        return 1;
    cache_options();
    cache_default_depth();
    cache_level_counts();
    int ref = reference_available();
    for (int g = 0; g < 1 + gl; g++) {
        const char *dev = g ? "--gpu" : "--cpu";
        if (ref) {
            cache_bounds(dev);
            cache_measured(dev);
        }
        cache_exact(dev, g == 0);
    }
    if (gl)
        cache_agree();
    cache_finite(gl);
    return svo_test_finish("test_lighting cache");
}

/* ---- options ------------------------------------------------------------------------- */

static int cmd_options(void)
{
    const int d[3] = {8, 8, 8};
    const char *svo = write_grid("sparse", GRID_SPARSE, d, 0);
    struct { const char *args, *names; } cases[] = {
        {"--phase-g 1", "--phase-g"},        {"--phase-g -0.995", "--phase-g"},
        {"--phase-g nan", "--phase-g"},      {"--albedo -0.1", "--albedo"},
        {"--albedo 1.01", "--albedo"},       {"--light 1,2,3 --light-dir 0,1,0", "--light-dir"},
        {"--light-dir 0,0,0", "--light-dir"}, {"--light-dir inf,1,0", "--light-dir"},
        {"--light-dir 1,nan,0", "--light-dir"}, {"--light-dir 1,2", "--light-dir"},
        {"--light-color -1,1,1", "--light-color"}, {"--light-color 1,1e31,1", "--light-color"},
        {"--ambient 0.1,0.1", "--ambient"},  {"--background x,0,0", "--background"},
        {"--lighting glow", "--lighting"},   {"--shadows rays", "--shadows"},
        {"--shadow-step 0", "--shadow-step"}, {"--no-shadows --shadows ray", "--shadows"},
        {"--radiance r.png", "--radiance"},
    };
    for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --screenshot '%s' %s '%s'",
                 svo_test_bin("svo-view"), svo_test_path("x.png"), cases[q].args, svo);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        int lines = 0;
        for (const char *p = log; *p; p++)
            lines += *p == '\n';
        CHECKF(rc == 2 && strstr(log, cases[q].names) && lines == 1, "[%s]: exit %d, %d lines: %s",
               cases[q].args, rc, lines, log);
    }
    /* --no-shadows is --shadows off, to the byte; the report holds the settings. */
    image a = {0}, b = {0};
    if (view(svo, "--cpu --size 20x16 --no-shadows", "ns", &a) &&
        view(svo, "--cpu --size 20x16 --shadows off", "so", &b))
        CHECK(memcmp(a.rgb, b.rgb, sizeof(float) * 3 * 20 * 16) == 0 &&
              memcmp(a.png, b.png, 3 * 20 * 16) == 0);
    image_free(&a);
    image_free(&b);
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --lighting scatter --size 20x16 --json "
             "--light-dir 0,2,0 --phase-g 0.25 --radiance '%s' '%s'", svo_test_bin("svo-view"),
             svo_test_path("j.pfm"), svo);
    const char *log;
    CHECKF(svo_test_run(cmd, &log) == 0 && strstr(log, "\"lighting\": \"scatter\"") &&
               strstr(log, "\"albedo\": 0.9") && strstr(log, "\"phase_g\": 0.25") &&
               strstr(log, "\"light_color\": [1, 1, 1]") && strstr(log, "\"ambient\": [0.1") &&
               strstr(log, "\"shadow_method\": \"cache\"") && strstr(log, "\"shadow_depth\": 3") &&
               strstr(log, "\"cache_ms\": ") && strstr(log, "\"background\": [0.17") &&
               strstr(log, "\"light_dir\": [0, 1, 0]") && !strstr(log, "\"light\":") &&
               strstr(log, "\"radiance\": "),
           "report: %s", log);
    return svo_test_finish("test_lighting options");
}

int main(int argc, char **argv)
{
    const char *what = argc > 1 ? argv[1] : "";
    if (strcmp(what, "absorb") == 0) return cmd_absorb();
    if (strcmp(what, "energy") == 0) return cmd_energy();
    if (strcmp(what, "slab") == 0) return cmd_slab();
    if (strcmp(what, "finite") == 0) return cmd_finite();
    if (strcmp(what, "agree") == 0) return cmd_agree();
    if (strcmp(what, "reference") == 0) return cmd_reference();
    if (strcmp(what, "options") == 0) return cmd_options();
    if (strcmp(what, "cache") == 0) return cmd_cache();
    fprintf(stderr, "usage: test_lighting absorb|energy|slab|finite|agree|reference|options|cache\n");
    return 2;
}
