/* test_view.c - svo-view: the traversal, the CPU path and the headless GPU path against an
 * independent double-precision reference, plus images, hostile files and options.
 *
 *   test_view traverse   C build of shaders/svo_traverse.h, ray by ray, vs a 3D DDA
 *   test_view cpu        --cpu-equivalent images (svo_cpu_render) vs the DDA image
 *   test_view cull       svo_cpu_render, which copies one miss outside the pixels that may
 *                        see a box, against svo_render_pixel at every pixel (same bytes),
 *                        and svo_cpu_pool_render's frames against it
 *   test_view units      include expander, half floats, placement, defaults
 *   test_view octree     svo-view --headless --mode octree --optical-depth vs the DDA
 *   test_view texture    texture mode converges to the DDA as --step shrinks
 *   test_view agree      the GPU and --cpu images agree
 *   test_view image      screenshot sanity (lit platform, shadow, background, compositing)
 *   test_view frame      smoke above empty space (axis-aligned, rotated): the platform's top at
 *                        its lowest corner, the default camera framing it (--cpu and --gpu)
 *   test_view hostile    corrupted files: exit 1 with the reader's message
 *   test_view options    bad options: exit 2 naming the option; a good run's three files
 *   test_view limits     a file beyond the GL's SSBO / 3D texture limit: exit 1 for that mode
 *
 * The reference (dda_tau) knows nothing of the octree: it walks the decoded voxel grid
 * (svo_packed_decode) with Amanatides and Woo's DDA in doubles, builds the camera ray from
 * docs/viewer.md's convention and places the box by its placement formula.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cpu_render.h"
#include "svo_scene.h"
#include "shader_source.h"
#include "svo_build.h"
#include "svo_packed.h"
#include "svo_traverse.h"
#include "svo_volume.h"
#include "svo_oracle_image.h"
#include "svo_oracle_ray.h"
#include "testutil.h"
#include "view_internal.h"
#include "view_output.h"
#include "view_scene.h"

/* ---- Fixtures ---------------------------------------------------------------------- */

typedef struct fixture {
    const char *name;
    svo_packed tree;
    float *grid;      /* decoded, dims product, x fastest */
    double max_density;
    char path[600];   /* the .svo written for the binary */
} fixture;

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;
static double rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 9007199254740992.0;
}

enum { FX_SPARSE, FX_ONE, FX_FULL, FX_NPOT, FX_MERGED, FX_COUNT };
/* Smoke only in the upper half of its box, as a grid with an emitter's empty space below
 * has it; axis-aligned, and rotated by FX_ROTATION (test_view frame only). */
enum { FX_UPPER = FX_COUNT, FX_UPPER_ROT, FX_BIG, FX_ALL };

/* Dense values for each fixture kind. */
static float fixture_value(int kind, int x, int y, int z, const int d[3])
{
    switch (kind) {
    case FX_SPARSE:
        return rnd() < 0.12 ? (float)(0.2 + 1.8 * rnd()) : 0.0f;
    case FX_ONE:
        return (x == 5 && y == 9 && z == 3) ? 1.5f : 0.0f;
    case FX_FULL:
        return (float)(0.5 + rnd());
    case FX_NPOT: {
        double cx = x - d[0] * 0.4, cy = y - d[1] * 0.55, cz = z - d[2] * 0.5;
        double r2 = cx * cx / (d[0] * d[0] * 0.1) + cy * cy / (d[1] * d[1] * 0.1) +
                    cz * cz / (d[2] * d[2] * 0.1);
        return r2 < 1.0 && rnd() < 0.7 ? (float)(0.3 + rnd()) : 0.0f;
    }
    case FX_BIG: /* a constant corner (coarse leaves) beside half-filled voxels (test_view units) */
        if (x < 64 && y < 64 && z < 32)
            return 0.75f;
        return rnd() < 0.5 ? (float)(0.1 + 2.0 * rnd()) : 0.0f;
    case FX_UPPER:
    case FX_UPPER_ROT: { /* an ellipsoid in y 18..30 of 32, over voxels 0..17 left empty */
        double cx = (x - 12.0) / 8.0, cy = (y - 24.0) / 6.0, cz = (z - 10.0) / 7.0;
        return cx * cx + cy * cy + cz * cz < 1.0 ? (float)(0.3 + rnd()) : 0.0f;
    }
    default: { /* smooth blocks: the tolerance merges them into coarse leaves */
        int bx = x / 4, by = y / 4, bz = z / 4;
        double v = 0.5 + 0.25 * ((bx * 7 + by * 3 + bz * 5) % 4) + 0.01 * rnd();
        return (x + y + z) % 29 == 0 ? 0.0f : (float)v;
    }
    }
}

/* FX_UPPER_ROT's index_to_world: 0.1 x a rotation by 35 degrees about (0.3, 0.2, 1)
 * (which tilts index y), then a translation. */
static const double FX_ROTATION[12] = {
    0.0833555863770, -0.0529972776968, 0.0155927796262, 2.0,
    0.0549177869609, 0.0825553741836, -0.0129864109250, -1.0,
    -0.0059902333053, 0.0193881084723, 0.0979194482971, 3.0};

static int make_fixture(fixture *f, int kind)
{
    static const char *names[FX_ALL] = {"sparse", "one_voxel", "full", "npot", "merged",
                                        "upper", "upper_rotated", "big"};
    int dims[FX_ALL][3] = {{40, 40, 40}, {16, 16, 16}, {16, 16, 16}, {37, 21, 50}, {32, 32, 32},
                           {24, 32, 20}, {24, 32, 20}, {128, 128, 128}};
    memset(f, 0, sizeof *f);
    f->name = names[kind];
    const int *d = dims[kind];
    int32_t d32[3] = {d[0], d[1], d[2]};
    size_t n = (size_t)d[0] * d[1] * d[2];
    float *dense = calloc(n, sizeof(float));
    for (int z = 0; z < d[2]; z++)
        for (int y = 0; y < d[1]; y++)
            for (int x = 0; x < d[0]; x++)
                dense[((size_t)z * d[1] + y) * d[0] + x] = fixture_value(kind, x, y, z, d);

    svo_error err = {0};
    svo_volume vol = {0};
    int ok = svo_volume_init(&vol, d32, &err) == SVO_OK;
    /* Anisotropic voxels away from the origin for the odd-shaped one. */
    double vs_iso[3] = {1.0, 1.0, 1.0}, vs_aniso[3] = {0.5, 1.25, 0.75};
    double corner[3] = {3.5, -2.0, 10.0};
    ok = ok && svo_volume_set_voxel_size(&vol, kind == FX_NPOT ? vs_aniso : vs_iso,
                                         kind == FX_NPOT ? corner : NULL, &err) == SVO_OK;
    float brick[SVO_BRICK_VOXELS];
    int nb[3] = {(d[0] + 7) / 8, (d[1] + 7) / 8, (d[2] + 7) / 8};
    for (int bz = 0; bz < nb[2] && ok; bz++)
        for (int by = 0; by < nb[1] && ok; by++)
            for (int bx = 0; bx < nb[0] && ok; bx++) {
                for (int k = 0; k < 8; k++)
                    for (int j = 0; j < 8; j++)
                        for (int i = 0; i < 8; i++) {
                            int x = bx * 8 + i, y = by * 8 + j, z = bz * 8 + k;
                            brick[i + 8 * (j + 8 * k)] =
                                (x < d[0] && y < d[1] && z < d[2])
                                    ? dense[((size_t)z * d[1] + y) * d[0] + x]
                                    : 0.0f;
                        }
                int32_t c[3] = {bx, by, bz};
                ok = svo_volume_add_brick(&vol, c, brick, &err) == SVO_OK;
            }
    free(dense);
    svo_build_options bo = {0};
    if (kind == FX_MERGED)
        bo.tolerance = 0.05f;
    ok = ok && svo_build(&vol, &bo, &f->tree, NULL, &err) == SVO_OK;
    svo_volume_free(&vol);
    CHECKF(ok, "fixture %s: %s", f->name, err.message);
    if (!ok)
        return 0;
    if (kind == FX_UPPER_ROT) {
        memcpy(f->tree.index_to_world, FX_ROTATION, sizeof FX_ROTATION);
        svo_packed_update_world_box(&f->tree);
    }
    f->grid = calloc(n, sizeof(float));
    ok = svo_packed_decode(&f->tree, f->grid, n, &err) == SVO_OK;
    CHECKF(ok, "decode %s: %s", f->name, err.message);
    for (size_t i = 0; i < n; i++)
        if (f->grid[i] > f->max_density)
            f->max_density = f->grid[i];
    snprintf(f->path, sizeof f->path, "%s", svo_test_path(f->name));
    strcat(f->path, ".svo");
    ok = ok && svo_packed_write(f->path, &f->tree, NULL, &err) == SVO_OK;
    CHECKF(ok, "write %s: %s", f->path, err.message);
    return ok;
}

static void free_fixture(fixture *f)
{
    svo_packed_free(&f->tree);
    free(f->grid);
}

/* ---- The reference ------------------------------------------------------------------ */

typedef struct ref_scene {
    double box_min[3], box_max[3], cell[3];
    double plat_c[3], plat_h[3];
    int dims[3];
    const float *grid;
    double sigma;
} ref_scene;

/* docs/viewer.md's placement: s = V / max(E); scene = s (w - centre) + (0, V/8 + s E.y / 2, 0);
 * the platform centred under the box, half extents (V, V/32, V), its top face at the
 * bottom of the lowest non-empty voxel (the box's bottom when there is none). */
static void ref_place(ref_scene *r, const fixture *f, double v, double sigma)
{
    const svo_packed *p = &f->tree;
    double e[3], longest = 0;
    for (int a = 0; a < 3; a++) {
        e[a] = p->world_max[a] - p->world_min[a];
        longest = fmax(longest, e[a]);
    }
    double s = v / longest;
    for (int a = 0; a < 3; a++) {
        double c = 0.5 * (p->world_min[a] + p->world_max[a]);
        double off = a == 1 ? v / 8.0 + s * e[1] / 2.0 : 0.0;
        r->box_min[a] = s * (p->world_min[a] - c) + off;
        r->box_max[a] = s * (p->world_max[a] - c) + off;
        r->cell[a] = (r->box_max[a] - r->box_min[a]) / p->dims[a];
        r->dims[a] = p->dims[a];
    }
    int lowest = p->dims[1];
    for (int y = 0; y < p->dims[1] && lowest == p->dims[1]; y++)
        for (size_t k = 0; k < (size_t)p->dims[0] * p->dims[2] && lowest == p->dims[1]; k++) {
            size_t x = k % (size_t)p->dims[0], z = k / (size_t)p->dims[0];
            if (f->grid[(z * p->dims[1] + (size_t)y) * p->dims[0] + x] > 0.0f)
                lowest = y;
        }
    if (lowest == p->dims[1])
        lowest = 0;
    r->plat_c[0] = 0.0;
    r->plat_c[1] = r->box_min[1] + lowest * r->cell[1] - v / 32.0;
    r->plat_c[2] = 0.0;
    r->plat_h[0] = v;
    r->plat_h[1] = v / 32.0;
    r->plat_h[2] = v;
    r->grid = f->grid;
    r->sigma = sigma;
}

/* Amanatides and Woo over the grid: sigma * sum(density * length) over [tmin, tmax]. */
static double dda_tau(const ref_scene *r, const double o[3], const double d[3], double tmin,
                      double tmax)
{
    double t0, t1;
    svo_oracle_slab(o, d, r->box_min, r->box_max, &t0, &t1);
    t0 = fmax(t0, tmin);
    t1 = fmin(t1, tmax);
    if (!(t0 < t1))
        return 0.0;
    int idx[3], step[3];
    double tnext[3];
    for (int a = 0; a < 3; a++) {
        double p = d[a] == 0.0 ? o[a] : o[a] + d[a] * t0;
        int i = (int)floor((p - r->box_min[a]) / r->cell[a]);
        idx[a] = i < 0 ? 0 : (i >= r->dims[a] ? r->dims[a] - 1 : i);
        step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
    }
    double sum = 0.0, t = t0;
    for (int guard = 0; guard < 1 << 20; guard++) {
        for (int a = 0; a < 3; a++) {
            if (step[a] == 0)
                tnext[a] = INFINITY;
            else
                tnext[a] = (r->box_min[a] + (idx[a] + (step[a] > 0)) * r->cell[a] - o[a]) / d[a];
        }
        int ax = tnext[0] < tnext[1] ? (tnext[0] < tnext[2] ? 0 : 2) : (tnext[1] < tnext[2] ? 1 : 2);
        double te = fmin(tnext[ax], t1);
        size_t k = ((size_t)idx[2] * r->dims[1] + idx[1]) * r->dims[0] + idx[0];
        if (te > t)
            sum += r->grid[k] * (te - t);
        t = fmax(t, te);
        if (t >= t1)
            break;
        idx[ax] += step[ax];
        if (idx[ax] < 0 || idx[ax] >= r->dims[ax])
            break;
    }
    return r->sigma * sum;
}

typedef struct ref_camera {
    double eye[3], target[3], fov;
    int w, h;
} ref_camera;

/* docs/viewer.md's camera ray of pixel (i, j), normalized (svo_oracle_ray.h). */
static void ref_ray(const ref_camera *c, int i, int j, double d[3])
{
    svo_oracle_camera oc;
    svo_oracle_camera_init(&oc, c->eye, c->target, c->fov, c->w, c->h);
    svo_oracle_camera_dir(&oc, i, j, d);
}

/* tau of pixel (i, j), 0 when the platform is in front of the volume. */
static double ref_pixel_tau(const ref_scene *r, const ref_camera *c, int i, int j)
{
    double d[3];
    ref_ray(c, i, j, d);
    double p0, p1;
    svo_oracle_slab(c->eye, d, (double[3]){r->plat_c[0] - r->plat_h[0], r->plat_c[1] - r->plat_h[1],
                                r->plat_c[2] - r->plat_h[2]},
         (double[3]){r->plat_c[0] + r->plat_h[0], r->plat_c[1] + r->plat_h[1],
                     r->plat_c[2] + r->plat_h[2]},
         &p0, &p1);
    double tmax = (p0 < p1 && p1 > 0.0) ? fmax(p0, 0.0) : INFINITY;
    return dda_tau(r, c->eye, d, 0.0, tmax);
}

/* ---- Comparing tau images ---------------------------------------------------------- */

/* The absolute floor of image comparisons: 1e-4 of the tau of one crossing of the smallest
 * voxel at the largest density. The GPU and --cpu build camera rays in float, the reference
 * in double; at grazing incidence a ray's length inside a voxel magnifies that difference
 * (by 1 / sin of the angle to the face), and this bounds it. */
static double image_floor(const ref_scene *r, const fixture *f)
{
    double c = fmin(r->cell[0], fmin(r->cell[1], r->cell[2]));
    return 1e-4 * r->sigma * f->max_density * c;
}

static const double tau_stop = 6.907755278982137; /* ln(1000): rays stop past 0.999 opacity */

typedef struct tau_cmp {
    double max_rel;   /* max |a - r| / r over pixels with r > floor */
    double max_rel_1pct; /* the same over pixels with r > 1% of the image's largest r */
    double max_use;   /* max |a - r| / (rel * r + floor): 1 is the tolerance */
    double max_abs;
    int bad;          /* pixels beyond rel * r + floor */
    int first_i, first_j;
    double first_a, first_r;
    int nonzero;      /* pixels with r > 0 */
    int hidden;       /* the eye is under the platform's top face, so it sees no smoke */
} tau_cmp;

/* Rays stop early past tau_stop, so both sides are clamped there. */
static void compare_tau(const float *img, const ref_scene *r, const ref_camera *c, double rel,
                        double floor_abs, tau_cmp *out)
{
    memset(out, 0, sizeof *out);
    out->first_i = -1;
    double ref_max = 0;
    for (int j = 0; j < c->h; j++)
        for (int i = 0; i < c->w; i++)
            ref_max = fmax(ref_max, fmin(ref_pixel_tau(r, c, i, j), tau_stop));
    for (int j = 0; j < c->h; j++)
        for (int i = 0; i < c->w; i++) {
            double ref = fmin(ref_pixel_tau(r, c, i, j), tau_stop);
            double a = fmin((double)img[(size_t)j * c->w + i], tau_stop);
            double e = fabs(a - ref);
            if (ref > 0)
                out->nonzero++;
            if (e > out->max_abs)
                out->max_abs = e;
            if (ref > floor_abs && e / ref > out->max_rel)
                out->max_rel = e / ref;
            if (ref > 0.01 * ref_max && e / ref > out->max_rel_1pct)
                out->max_rel_1pct = e / ref;
            out->max_use = fmax(out->max_use, e / (rel * ref + floor_abs));
            if (!(e <= rel * ref + floor_abs)) {
                if (out->bad++ == 0) {
                    out->first_i = i;
                    out->first_j = j;
                    out->first_a = a;
                    out->first_r = ref;
                }
            }
        }
}

/* ---- Running svo-view ----------------------------------------------------------------- */

static const char *view_bin(void) { return svo_test_bin("svo-view"); }

/* Renders tau with the binary; extra holds mode options. Returns the image or NULL. */
static float *run_tau(const fixture *f, double v, const ref_camera *c, double sigma,
                      const char *extra, const char *tag)
{
    char out[700], cmd[4096];
    snprintf(out, sizeof out, "%s", svo_test_path(tag));
    strcat(out, ".pfm");
    snprintf(cmd, sizeof cmd,
             "'%s' --headless --size %dx%d --volume-size %.17g --eye %.17g,%.17g,%.17g "
             "--target %.17g,%.17g,%.17g --fov %.17g --sigma-scale %.17g --optical-depth '%s' %s '%s'",
             view_bin(), c->w, c->h, v, c->eye[0], c->eye[1], c->eye[2], c->target[0],
             c->target[1], c->target[2], c->fov, sigma, out, extra, f->path);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
    if (rc != 0)
        return NULL;
    int w, h;
    float *img = svo_oracle_read_pfm_strict(out, 1, &w, &h);
    CHECKF(img && w == c->w && h == c->h, "%s: bad PFM", out);
    return img;
}

/* The cameras of the image tests, for a placement of longest edge v. */
enum { CAM_OUTSIDE, CAM_INSIDE, CAM_AXIS_Z, CAM_AXIS_DOWN, CAM_AXIS_X, CAM_COUNT };
static const char *cam_names[CAM_COUNT] = {"outside", "inside", "axis_z", "axis_down", "axis_x"};

static void make_camera(ref_camera *c, const ref_scene *r, int kind, double v)
{
    double ctr[3];
    for (int a = 0; a < 3; a++)
        ctr[a] = 0.5 * (r->box_min[a] + r->box_max[a]);
    /* Odd sizes: the centre row and column are exactly axis-aligned on the axis cameras. */
    c->w = 63;
    c->h = 47;
    c->fov = 45.0;
    memcpy(c->target, ctr, sizeof ctr);
    switch (kind) {
    case CAM_OUTSIDE:
        c->eye[0] = ctr[0] + 1.3 * v;
        c->eye[1] = ctr[1] + 0.9 * v;
        c->eye[2] = ctr[2] + 1.7 * v;
        break;
    case CAM_INSIDE:
        c->eye[0] = r->box_min[0] + 0.31 * (r->box_max[0] - r->box_min[0]);
        c->eye[1] = r->box_min[1] + 0.42 * (r->box_max[1] - r->box_min[1]);
        c->eye[2] = r->box_min[2] + 0.77 * (r->box_max[2] - r->box_min[2]);
        c->target[0] = r->box_max[0];
        c->target[1] = ctr[1] + 0.1 * v;
        c->target[2] = r->box_min[2];
        c->fov = 70.0;
        break;
    case CAM_AXIS_Z:
        memcpy(c->eye, ctr, sizeof ctr);
        c->eye[2] = r->box_max[2] + 1.5 * v;
        break;
    case CAM_AXIS_DOWN: /* straight down: the camera's right vector is +x */
        memcpy(c->eye, ctr, sizeof ctr);
        c->eye[1] = r->box_max[1] + 1.5 * v;
        break;
    default: /* along -x from the -x side, looking +x */
        memcpy(c->eye, ctr, sizeof ctr);
        c->eye[0] = r->box_min[0] - 1.4 * v;
        break;
    }
}

/* ---- traverse: the C build of svo_traverse.h against the DDA, ray by ray ----------- */

static void setup_ctx(svo_cpu_ctx *ctx, const fixture *f, double v, double sigma,
                      svo_view_placement *pl)
{
    memset(ctx, 0, sizeof *ctx);
    svo_error err = {0};
    CHECK(svo_view_place(&f->tree, &(svo_view_place_options){v, 0, 0}, pl, &err) == SVO_OK);
    svo_view_state st;
    svo_view_state_defaults(&st, pl, &f->tree, 63, 47);
    st.sigma_scale = sigma;
    CHECK(svo_view_scene_fill(pl, &st, &f->tree, &ctx->scene, &err) == SVO_OK);
    ctx->nodes = f->tree.nodes;
}

static double test_rays(const fixture *f, double v, int traversal)
{
    double sigma = 2.0 / (f->max_density * v);
    svo_cpu_ctx ctxv, *ctx = &ctxv;
    svo_view_placement pl;
    setup_ctx(ctx, f, v, sigma, &pl);
    ctx->scene.mode.y = traversal;
    ref_scene r;
    ref_place(&r, f, v, sigma);
    /* The rays here are scene rays, so the traversal gets the box in scene units (svo-view
     * hands it the lattice; the frame tests below cover that). */
    for (int a = 0; a < 3; a++) {
        (&ctx->scene.data_min.x)[a] = (float)r.box_min[a];
        (&ctx->scene.data_max.x)[a] = (float)r.box_max[a];
        (&ctx->scene.root_max.x)[a] = (float)(r.box_min[a] + ldexp(r.cell[a], (int)f->tree.depth));
        (&ctx->scene.cell.x)[a] = (float)r.cell[a];
    }
    ctx->scene.cell.w = (float)(sigma * f->tree.value_scale);
    double worst = 0.0;
    int bad = 0;
    for (int k = 0; k < 3000; k++) {
        float o[3], d[3];
        int kind = k % 6;
        double lo[3], hi[3];
        for (int a = 0; a < 3; a++) {
            lo[a] = r.box_min[a];
            hi[a] = r.box_max[a];
        }
        if (kind <= 1) { /* outside, aimed at a point inside */
            double tgt[3], len = 0;
            for (int a = 0; a < 3; a++) {
                o[a] = (float)(0.5 * (lo[a] + hi[a]) + (rnd() - 0.5) * 4.0 * v);
                tgt[a] = lo[a] + rnd() * (hi[a] - lo[a]);
                d[a] = (float)(tgt[a] - o[a]);
                len += (double)d[a] * d[a];
            }
            for (int a = 0; a < 3; a++)
                d[a] = (float)(d[a] / sqrt(len));
        } else if (kind == 2) { /* inside, any direction */
            double len = 0;
            for (int a = 0; a < 3; a++) {
                o[a] = (float)(lo[a] + rnd() * (hi[a] - lo[a]));
                d[a] = (float)(rnd() - 0.5);
                len += (double)d[a] * d[a];
            }
            for (int a = 0; a < 3; a++)
                d[a] = (float)(d[a] / sqrt(len));
        } else { /* axis-aligned and one-zero rays, +0.0 and -0.0, origins on cell planes */
            int axis = (int)(rnd() * 3) % 3;
            for (int a = 0; a < 3; a++) {
                int cellk = (int)(rnd() * r.dims[a]);
                double frac = kind == 3 ? 0.0 : (kind == 4 ? 0.5 : rnd());
                o[a] = (float)(lo[a] + (cellk + frac) * r.cell[a]);
                d[a] = (rnd() < 0.5) ? 0.0f : -0.0f;
            }
            if (kind == 5) { /* a diagonal in one plane: one exact zero */
                int b = (axis + 1) % 3;
                d[axis] = (rnd() < 0.5 ? 0.6f : -0.6f);
                d[b] = (rnd() < 0.5 ? 0.8f : -0.8f);
                o[axis] = (float)(d[axis] > 0 ? lo[axis] - v : hi[axis] + v);
            } else {
                d[axis] = rnd() < 0.5 ? 1.0f : -1.0f;
                o[axis] = (float)(d[axis] > 0 ? lo[axis] - 0.5 * v : hi[axis] + 0.5 * v);
            }
        }
        svo_vec3 ov = svo_v3(o[0], o[1], o[2]), dv = svo_v3(d[0], d[1], d[2]);
        svo_span s = svo_box_span(ov, dv, svo_xyz(ctx->scene.data_min),
                                  svo_xyz(ctx->scene.data_max));
        double od[3] = {o[0], o[1], o[2]}, dd[3] = {d[0], d[1], d[2]};
        double ref = dda_tau(&r, od, dd, 0.0, INFINITY);
        double got = 0.0;
        if (s.hit)
            got = svo_integrate_octree(ctx, ov, dv, svo_maxf(s.t0, 0.0f), s.t1, 1e30f).tau;
        double e = fabs(got - ref);
        double floor_abs = 1e-6 * sigma * f->max_density * v;
        if (kind == 3) {
            /* The ray runs exactly along cell faces: either cell beside each face is right,
             * and float vs double rounding of the box picks which. Take the nearest of the
             * (up to 4) columns a nudge off the faces gives. */
            for (int nudge = 0; nudge < 9; nudge++) {
                double on[3] = {od[0], od[1], od[2]};
                int u = 0;
                for (int a = 0; a < 3; a++)
                    if (dd[a] == 0.0)
                        on[a] += (((nudge >> u++) & 1) ? 1e-4 : -1e-4) * r.cell[a];
                double alt = dda_tau(&r, on, dd, 0.0, INFINITY);
                if (fabs(got - alt) < e) {
                    e = fabs(got - alt);
                    ref = alt;
                }
            }
        }
        /* A grazing ray's plane crossings are ill-conditioned in float: a plane's position
         * carries a rounding of eps * |coordinate|, which moves the crossing's t by that
         * over |d_a| (0.24 degrees off a plane: 240x). Two such crossings per leaf, each
         * worth at most the largest extinction, bound what any float traversal can do. */
        double reach = 0.0, dmin = 1.0;
        for (int a = 0; a < 3; a++) {
            reach = fmax(reach, fabs(od[a]) + fmax(fabs(lo[a]), fabs(hi[a])));
            if (dd[a] != 0.0)
                dmin = fmin(dmin, fabs(dd[a]));
        }
        floor_abs += 2.0 * sigma * f->max_density * 0x1p-24 * reach / dmin;
        if (ref > floor_abs && e / ref > worst)
            worst = e / ref;
        if (!(e <= 1e-4 * ref + floor_abs)) {
            if (bad++ < 5)
                fprintf(stderr,
                        "%s V=%g ray %d (kind %d) o=(%.9g,%.9g,%.9g) d=(%g,%g,%g): got %.9g ref %.9g\n",
                        f->name, v, k, kind, o[0], o[1], o[2], d[0], d[1], d[2], got, ref);
        }
    }
    CHECKF(bad == 0, "%s V=%g %s: %d of 3000 rays off the DDA", f->name, v,
           svo_view_traversal_name(traversal), bad);
    return worst;
}

static int cmd_traverse(void)
{
    const double sizes[4] = {8, 16, 32, 64};
    for (int k = 0; k < FX_COUNT; k++) {
        fixture f;
        if (!make_fixture(&f, k))
            continue;
        for (int s = 0; s < 4; s++)
            for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++) {
                double worst = test_rays(&f, sizes[s], t);
                printf("traverse %-9s V=%-3g %-8s max rel err %.3g\n", f.name, sizes[s],
                       svo_view_traversal_name(t), worst);
            }
        free_fixture(&f);
    }
    /* A hand-made tree: the root's octant 4 (x upper) is a leaf, octant 1 (z upper) a parent
     * of one leaf at its octant 2 (y upper). Catches an x/z swap of the octant bits. */
    int32_t nodes[16] = {0, 8, 0, 0, -3, 0, 0, 0, 0, 0, -5, 0, 0, 0, 0, 0};
    svo_cpu_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.nodes = nodes;
    ctx.scene.data_min = (svo_vec4){0, 0, 0, 0};
    ctx.scene.data_max = (svo_vec4){4, 4, 4, 0};
    ctx.scene.root_max = (svo_vec4){4, 4, 4, 0};
    ctx.scene.cell = (svo_vec4){1, 1, 1, 1};
    ctx.scene.mode.w = 2;
    ctx.scene.image.w = 16; /* the array's ints */
    for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++) {
        const char *tn = svo_view_traversal_name(t);
        ctx.scene.mode.y = t;
        /* Along +x through y,z in [0,1): only the octant-4 leaf (x in [2,4)): tau = 3 * 2. */
        svo_march m = svo_integrate_octree(&ctx, svo_v3(-1, 0.5f, 0.5f), svo_v3(1, 0, 0), 0, 100, 1e30f);
        CHECKF(fabsf(m.tau - 6.0f) < 1e-5f, "%s: x leaf: tau %g", tn, m.tau);
        /* Along -z at x in [0,1), y = 1.5 (octant 2 of the z-upper parent: y in [1,2), z [2,3)). */
        m = svo_integrate_octree(&ctx, svo_v3(0.5f, 1.5f, 9), svo_v3(0, 0, -1), 0, 100, 1e30f);
        CHECKF(fabsf(m.tau - 5.0f) < 1e-5f, "%s: z parent's y leaf: tau %g", tn, m.tau);
        /* Same ray with -0.0 components. */
        m = svo_integrate_octree(&ctx, svo_v3(0.5f, 1.5f, 9), svo_v3(-0.0f, -0.0f, -1), 0, 100, 1e30f);
        CHECKF(fabsf(m.tau - 5.0f) < 1e-5f, "%s: -0.0 components: tau %g", tn, m.tau);
        /* tmin/tmax clip a leaf: along +x from inside the leaf, over [0.5, 1.0] of it. */
        m = svo_integrate_octree(&ctx, svo_v3(2.5f, 0.5f, 0.5f), svo_v3(1, 0, 0), 0.5f, 1.0f, 1e30f);
        CHECKF(fabsf(m.tau - 1.5f) < 1e-5f, "%s: clipped leaf: tau %g", tn, m.tau);
        /* The stop threshold ends the ray after the leaf that crosses it. */
        m = svo_integrate_octree(&ctx, svo_v3(-1, 0.5f, 0.5f), svo_v3(1, 0, 0), 0, 100, 1.0f);
        CHECKF(m.tau >= 1.0f && m.samples == 1, "%s: stop: tau %g, %d leaves", tn, m.tau, m.samples);
    }
    return svo_test_finish("test_view traverse");
}

/* ---- cpu: svo_cpu_render's tau image against the DDA image --------------------------- */

static double cpu_case(const fixture *f, double v, int cam)
{
    double sigma = 2.0 / (f->max_density * v);
    ref_scene r;
    ref_place(&r, f, v, sigma);
    ref_camera c;
    make_camera(&c, &r, cam, v);
    svo_view_placement pl;
    svo_error err = {0};
    CHECK(svo_view_place(&f->tree, &(svo_view_place_options){v, 0, 0}, &pl, &err) == SVO_OK);
    svo_view_state st;
    svo_view_state_defaults(&st, &pl, &f->tree, c.w, c.h);
    memcpy(st.eye, c.eye, sizeof c.eye);
    memcpy(st.target, c.target, sizeof c.target);
    st.fov_deg = c.fov;
    st.sigma_scale = sigma;
    svo_cpu_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    CHECK(svo_view_scene_fill(&pl, &st, &f->tree, &ctx.scene, &err) == SVO_OK);
    ctx.nodes = f->tree.nodes;
    svo_view_frame fr;
    CHECK(svo_view_frame_alloc(&fr, c.w, c.h, &err) == SVO_OK);
    CHECK(svo_cpu_render(&ctx, 2, &fr, &err) == SVO_OK);
    float *tau = malloc((size_t)c.w * c.h * sizeof(float));
    for (int k = 0; k < c.w * c.h; k++)
        tau[k] = fr.aux[k * 4];
    tau_cmp cmp;
    compare_tau(tau, &r, &c, 1e-4, image_floor(&r, f), &cmp);
    CHECKF(cmp.bad == 0, "cpu %s V=%g %s: %d pixels off, first (%d,%d) %.9g vs %.9g", f->name, v,
           cam_names[cam], cmp.bad, cmp.first_i, cmp.first_j, cmp.first_a, cmp.first_r);
    /* An eye under the platform's top face sees no smoke: it all stands on that face. */
    CHECKF(cmp.nonzero > 0 || c.eye[1] <= r.plat_c[1] + r.plat_h[1], "cpu %s %s: the volume is not in view",
           f->name, cam_names[cam]);
    free(tau);
    svo_view_frame_free(&fr);
    return cmp.max_rel_1pct;
}

static int cmd_cpu(void)
{
    const double sizes[4] = {8, 16, 32, 64};
    for (int k = 0; k < FX_COUNT; k++) {
        fixture f;
        if (!make_fixture(&f, k))
            continue;
        for (int cam = 0; cam < CAM_COUNT; cam++) {
            double worst = 0;
            for (int s = 0; s < 4; s++)
                worst = fmax(worst, cpu_case(&f, sizes[s], cam));
            printf("cpu %-9s %-9s V=8..64 max rel err %.3g (pixels with tau > 1%% of max)\n",
                   f.name, cam_names[cam], worst);
        }
        free_fixture(&f);
    }
    return svo_test_finish("test_view cpu");
}

/* ---- cull: svo_cpu_render's rectangle of pixels that may see a box ---------------------- */

/* Renders f from eye toward target and checks every pixel of svo_cpu_render against
 * svo_render_pixel there (the colour's bytes, the radiance, tau and the counts); returns
 * the pixels that see the volume or the platform (those not equal to the corner's miss). */
static int cull_case(const fixture *f, const double eye[3], const double target[3], double fov,
                     int lighting, int volume_only, const char *tag)
{
    svo_view_placement pl;
    svo_error err = {0};
    CHECK(svo_view_place(&f->tree, &(svo_view_place_options){8, 0, 0}, &pl, &err) == SVO_OK);
    svo_view_state st;
    int w = 61, h = 45;
    svo_view_state_defaults(&st, &pl, &f->tree, w, h);
    memcpy(st.eye, eye, sizeof st.eye);
    memcpy(st.target, target, sizeof st.target);
    st.fov_deg = fov;
    st.lighting = lighting;
    st.shadows = SVO_SHADOWS_RAY;
    st.volume_only = volume_only;
    svo_cpu_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    CHECKF(svo_view_scene_fill(&pl, &st, &f->tree, &ctx.scene, &err) == SVO_OK, "%s: %s", tag,
           err.message);
    ctx.nodes = f->tree.nodes;
    svo_view_frame fr;
    CHECK(svo_view_frame_alloc(&fr, w, h, &err) == SVO_OK);
    CHECK(svo_view_frame_want_radiance(&fr, &err) == SVO_OK);
    CHECK(svo_cpu_render(&ctx, 2, &fr, &err) == SVO_OK);
    int bad = 0, seen = 0;
    for (int j = 0; j < h; j++)
        for (int i = 0; i < w; i++) {
            svo_pixel px = svo_render_pixel(&ctx, i, j);
            size_t k = ((size_t)j * w + i) * 4;
            float want[8] = {px.color.x, px.color.y, px.color.z, 1.0f, px.tau, (float)px.nodes,
                             (float)px.samples, 1.0f};
            int same = memcmp(fr.radiance + k, want, 4 * sizeof(float)) == 0 &&
                       memcmp(fr.aux + k, want + 4, 4 * sizeof(float)) == 0;
            for (int c = 0; c < 3; c++) {
                float v = want[c] < 0.0f ? 0.0f : (want[c] > 1.0f ? 1.0f : want[c]);
                same = same && fr.rgba[k + c] == (uint8_t)(v * 255.0f + 0.5f);
            }
            if (!same && bad++ == 0)
                fprintf(stderr, "cull %s %s: pixel (%d,%d) tau %.9g vs %.9g\n", f->name, tag, i, j,
                        fr.aux[k], px.tau);
            seen += memcmp(fr.radiance + k, fr.radiance, 4 * sizeof(float)) != 0 ||
                    fr.aux[k] != fr.aux[0] || fr.aux[k + 1] != fr.aux[1];
        }
    CHECKF(bad == 0, "cull %s %s: %d of %d pixels differ from svo_render_pixel", f->name, tag, bad,
           w * h);
    /* The same frame twice on a pool of 3 threads (a worker may start after the first frame
     * is handed out): the same bytes. */
    svo_cpu_pool *pool = NULL;
    CHECK(svo_cpu_pool_create(3, &pool, &err) == SVO_OK);
    for (int k = 0; pool && k < 2; k++) {
        svo_view_frame fp;
        CHECK(svo_view_frame_alloc(&fp, w, h, &err) == SVO_OK);
        CHECK(svo_view_frame_want_radiance(&fp, &err) == SVO_OK);
        CHECK(svo_cpu_pool_render(pool, &ctx, &fp, &err) == SVO_OK);
        size_t n = (size_t)w * h * 4;
        CHECKF(memcmp(fp.rgba, fr.rgba, n) == 0 && memcmp(fp.aux, fr.aux, n * sizeof(float)) == 0 &&
                   memcmp(fp.radiance, fr.radiance, n * sizeof(float)) == 0,
               "cull %s %s: the pool's frame %d differs", f->name, tag, k);
        svo_view_frame_free(&fp);
    }
    svo_cpu_pool_destroy(pool);
    svo_view_frame_free(&fr);
    return seen;
}

static int cmd_cull(void)
{
    /* FX_FULL: every ray that meets the box gets smoke, so a pixel left out of the
     * rectangle wrongly differs. */
    const int kinds[4] = {FX_FULL, FX_SPARSE, FX_NPOT, FX_UPPER_ROT};
    for (int q = 0; q < 4; q++) {
        fixture f;
        if (!make_fixture(&f, kinds[q]))
            continue;
        svo_view_placement pl;
        svo_error err = {0};
        CHECK(svo_view_place(&f.tree, &(svo_view_place_options){8, 0, 0}, &pl, &err) == SVO_OK);
        double c[3], e = 0;
        for (int a = 0; a < 3; a++) {
            c[a] = (pl.box_min[a] + pl.box_max[a]) / 2;
            e = fmax(e, pl.box_max[a] - pl.box_min[a]);
        }
        /* name, eye (offset from the box's centre, in box edges), target offset, fov; the
         * visible flag: the view holds some of a box */
        struct { const char *name; double eye[3], target[3], fov; int visible; } views[] = {
            {"three_quarter", {1.3, 0.9, 1.7}, {0, 0, 0}, 45, 1},
            {"far", {40, 25, 60}, {0, 0, 0}, 45, 1},
            {"very_far", {4e3, 2e3, 5e3}, {0, 0, 0}, 2, 1},
            {"edge_left", {1.3, 0.9, 1.7}, {0.9, 0, -0.6}, 40, 1},
            {"edge_top", {0.2, 2.2, 1.9}, {0, -1.1, 0.4}, 30, 1},
            {"turned_away", {1.3, 0.9, 1.7}, {2.6, 1.8, 3.4}, 45, 0},
            {"inside", {0.1, 0.05, -0.1}, {0.5, 0.2, 0.3}, 70, 1},
            {"grazing", {0.0, 0.0, 1.2}, {0.0, 0.0, 0.0}, 100, 1},
            {"behind_plane", {0.0, 0.45, 0.8}, {0.0, 0.6, 2.0}, 60, 0},
        };
        int nv = (int)(sizeof views / sizeof views[0]);
        for (int k = 0; k < nv; k++) {
            double eye[3], tg[3];
            for (int a = 0; a < 3; a++) {
                eye[a] = c[a] + views[k].eye[a] * e;
                tg[a] = c[a] + views[k].target[a] * e;
            }
            for (int lit = 0; lit < 2; lit++)
                for (int vo = 0; vo < 2; vo++) {
                    char tag[96];
                    snprintf(tag, sizeof tag, "%s %s%s", views[k].name, lit ? "scatter" : "absorb",
                             vo ? " volume-only" : "");
                    int seen = cull_case(&f, eye, tg, views[k].fov,
                                         lit ? SVO_LIGHTING_SCATTER : SVO_LIGHTING_ABSORB, vo, tag);
                    if (views[k].visible && vo)
                        CHECKF(seen > 0, "cull %s %s: nothing in view", f.name, tag);
                }
        }
        free_fixture(&f);
    }
    return svo_test_finish("test_view cull");
}

/* ---- units ---------------------------------------------------------------------------- */

/* The include expander: nested, once only (templates at every #include), <...> blanked,
 * #line marks; and the embedded table holds the real shader, which expands. */
static void units_expander(void)
{
    static const svo_shader_file files[] = {
        {"main.comp", "#version 430\n#include \"a.h\"\n#include \"a.h\"\nmain\n", 0},
        {"a.h", "#include <math.h>\n#include \"b.h\"\nA\n", 0},
        {"b.h", "B\n", 0},
        {"loop.h", "#include \"missing.h\"\n", 0},
    };
    svo_shader_file t[4];
    memcpy(t, files, sizeof t);
    for (int k = 0; k < 4; k++)
        t[k].size = strlen(t[k].text);
    char *out = NULL;
    svo_error err = {0};
    CHECK(svo_shader_expand_from(t, 4, "main.comp", &out, &err) == SVO_OK);
    CHECKF(out && strcmp(out, "#version 430\n#line 1 1\n\n#line 1 2\nB\n#line 3 1\nA\n"
                              "#line 3 0\n#line 4 0\nmain\n") == 0,
           "expanded: [%s]", out ? out : "");
    free(out);
    CHECK(svo_shader_expand_from(t, 4, "loop.h", &out, &err) == SVO_ERR_ARG);
    CHECK(strstr(err.message, "missing.h") != NULL);
    /* A template (the line // svo_shader_template) is expanded at every #include. */
    static const svo_shader_file tpl[] = {
        {"tpl.comp", "#include \"t.h\"\n#include \"t.h\"\n", 0},
        {"t.h", "// svo_shader_template\nT\n", 0},
    };
    svo_shader_file u[2];
    memcpy(u, tpl, sizeof u);
    for (int k = 0; k < 2; k++)
        u[k].size = strlen(u[k].text);
    CHECK(svo_shader_expand_from(u, 2, "tpl.comp", &out, &err) == SVO_OK);
    CHECKF(out && strcmp(out, "#line 1 1\n// svo_shader_template\nT\n#line 2 0\n#line 1 1\n"
                              "// svo_shader_template\nT\n#line 3 0\n") == 0,
           "template expanded: [%s]", out ? out : "");
    free(out);
    /* The embedded table holds the real shader and it expands. */
    CHECK(svo_shader_expand("svo_view.comp", &out, &err) == SVO_OK);
    CHECK(out && strstr(out, "svo_traverse_revelles") && strstr(out, "#version 430") == out);
    CHECK(out && !strstr(out, "\n#include") && !strstr(out, "\n #include"));
    free(out);
}

/* Halves: exact values survive, rounding is to nearest even, huge clamps to 65504. */
static void units_halves(void)
{
    CHECK(svo_view_half_to_float(svo_view_float_to_half(1.0f)) == 1.0f);
    CHECK(svo_view_half_to_float(svo_view_float_to_half(0.333333f)) == 0.333251953125f);
    CHECK(svo_view_half_to_float(svo_view_float_to_half(1e6f)) == 65504.0f);
    CHECK(svo_view_half_to_float(svo_view_float_to_half(1.0f + 1.0f / 2048.0f)) == 1.0f);
    CHECK(svo_view_half_to_float(svo_view_float_to_half(6e-8f)) == 5.9604644775390625e-8f);
    CHECK(svo_view_half_to_float(svo_view_float_to_half(0.0f)) == 0.0f);
    for (int k = 0; k < 2000; k++) {
        float x = (float)(rnd() * 1000.0);
        float y = svo_view_half_to_float(svo_view_float_to_half(x));
        CHECKF(fabsf(x - y) <= x * (1.0f / 2048.0f), "half(%g) = %g", x, y);
    }
}

/* Placement: documented numbers for f, a 40x20x10 box of unit voxels, at V = 8. */
static void units_placement(const fixture *f)
{
    svo_error err = {0};
    svo_view_placement pl;
    CHECK(svo_view_place(&f->tree, &(svo_view_place_options){8.0, 0, 0}, &pl, &err) == SVO_OK);
    ref_scene r;
    ref_place(&r, f, 8.0, 1.0);
    for (int a = 0; a < 3; a++) {
        CHECK(fabs(pl.box_min[a] - r.box_min[a]) < 1e-12);
        CHECK(fabs(pl.box_max[a] - r.box_max[a]) < 1e-12);
    }
    double e[3] = {37 * 0.5, 21 * 1.25, 50 * 0.75};
    CHECK(fabs(pl.box_max[2] - pl.box_min[2] - 8.0) < 1e-12);  /* z is the longest */
    CHECK(fabs((pl.box_max[0] - pl.box_min[0]) - 8.0 * e[0] / e[2]) < 1e-12);
    CHECK(fabs(pl.box_min[1] - 1.0) < 1e-12);                   /* V/8 above y = 0 */
    /* The ellipsoid leaves the lowest rows empty: the platform's top rises to its foot. */
    double top = r.plat_c[1] + r.plat_h[1];
    CHECKF(top > pl.box_min[1] + 1.0 && fabs(pl.platform_c[1] + pl.platform_h[1] - top) < 1e-12,
           "platform top %.17g, the lowest non-empty voxel's bottom %.17g",
           pl.platform_c[1] + pl.platform_h[1], top);
    for (int a = 0; a < 3; a++)
        CHECK(fabs(pl.platform_h[a] - r.plat_h[a]) < 1e-12 && (a == 1 || fabs(pl.platform_c[a]) < 1e-12));
    CHECK(svo_view_place(&f->tree, &(svo_view_place_options){8.0, 1, 0}, &pl, &err) == SVO_OK);
    for (int a = 0; a < 3; a++)
        CHECK(pl.box_min[a] == f->tree.world_min[a] && pl.box_max[a] == f->tree.world_max[a]);
}

/* --up on f's placement, and the names of the axes. */
static void units_up_axes(const fixture *f)
{
    svo_error err = {0};
    svo_view_placement pl;
    /* --up: world axis `from` (sign sg) goes to scene +y, the turn is proper, and the
     * two maps are inverse; each checked on the lattice corners against the file's own
     * transform, written out here per axis. */
    static const struct { const char *name; int from, sg; } ups[] = {
        {"+y", 1, 1}, {"+z", 2, 1}, {"+x", 0, 1}, {"-y", 1, -1}, {"-z", 2, -1}, {"-x", 0, -1}};
    for (int u = 0; u < 6; u++) {
        int id = svo_view_up_parse(ups[u].name);
        CHECKF(id >= 0 && strcmp(svo_view_up_name(id), ups[u].name) == 0, "up %s", ups[u].name);
        CHECK(svo_view_place(&f->tree, &(svo_view_place_options){0, 1, id}, &pl, &err) == SVO_OK);
        for (int corner = 0; corner < 8; corner++) {
            double lu[3], w[3], sc[3], back[3];
            for (int a = 0; a < 3; a++)
                lu[a] = ((corner >> a) & 1) ? f->tree.dims[a] : 0.0;
            for (int r = 0; r < 3; r++) {
                w[r] = f->tree.index_to_world[4 * r + 3];
                for (int a = 0; a < 3; a++)
                    w[r] += f->tree.index_to_world[4 * r + a] *
                            (f->tree.index_min[a] + lu[a] - 0.5);
            }
            for (int r = 0; r < 3; r++) {
                sc[r] = pl.to_scene[4 * r + 3];
                for (int a = 0; a < 3; a++)
                    sc[r] += pl.to_scene[4 * r + a] * lu[a];
            }
            for (int r = 0; r < 3; r++) {
                back[r] = pl.to_lattice[4 * r + 3];
                for (int a = 0; a < 3; a++)
                    back[r] += pl.to_lattice[4 * r + a] * sc[a];
                CHECKF(fabs(back[r] - lu[r]) < 1e-9, "up %s corner %d: lattice %g back as %g",
                       ups[u].name, corner, lu[r], back[r]);
            }
            CHECKF(fabs(sc[1] - ups[u].sg * w[ups[u].from]) < 1e-9, "up %s: scene y %g, world %g",
                   ups[u].name, sc[1], w[ups[u].from]);
            double dot = 0.0; /* the other two world axes stay in the horizontal plane */
            for (int r = 0; r < 3; r++)
                dot += w[r] * w[r] - sc[r] * sc[r];
            CHECKF(fabs(dot) < 1e-9 * (1.0 + fabs(w[0]) + fabs(w[1]) + fabs(w[2])),
                   "up %s is not a rotation (|w|^2 - |scene|^2 = %g)", ups[u].name, dot);
        }
        /* Proper: the turned map keeps the file's orientation (det R = +1). */
        const double *m = pl.to_scene, *g = f->tree.index_to_world;
        double dm = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                    m[2] * (m[4] * m[9] - m[5] * m[8]);
        double dg = g[0] * (g[5] * g[10] - g[6] * g[9]) - g[1] * (g[4] * g[10] - g[6] * g[8]) +
                    g[2] * (g[4] * g[9] - g[5] * g[8]);
        CHECKF(fabs(dm - dg) < 1e-12 * fabs(dg), "up %s: det %g, the file's %g", ups[u].name, dm, dg);
    }
    CHECK(svo_view_up_parse("z") == -1 && svo_view_up_name(6) == NULL);
}

/* The density statistics of f against its grid. */
static void units_density(const fixture *f)
{
    /* FX_BIG takes the parallel sum (a tree of more than 2^20 ints, at least 4 deep). */
    if (strcmp(f->name, "big") == 0)
        CHECKF(f->tree.int_count >= ((size_t)1 << 20) && f->tree.depth >= 4,
               "big: %zu ints, depth %u", f->tree.int_count, (unsigned)f->tree.depth);
    double mean, mx;
    svo_view_density_stats(&f->tree, &mean, &mx);
    CHECKF(fabs(mx - f->max_density) < 1e-6 * mx, "max %g vs %g", mx, f->max_density);
    double sum = 0;
    size_t n = 0, cnt = (size_t)f->tree.dims[0] * f->tree.dims[1] * f->tree.dims[2];
    for (size_t i = 0; i < cnt; i++)
        if (f->grid[i] > 0) {
            sum += f->grid[i];
            n++;
        }
    CHECKF(fabs(mean - sum / n) < 1e-6 * mean, "mean %g vs %g", mean, sum / n);
}

/* The occupancy block (made in parts, one a thread, for a big array) against its
 * definition: bit k of byte g set where slot 8 g + k is not 0, the padding 0. */
static void units_masks(const fixture *f)
{
    uint8_t *m = NULL;
    size_t bytes = 0;
    svo_error err = {0};
    CHECKF(svo_view_node_masks(&f->tree, &m, &bytes, &err) == SVO_OK, "%s: masks: %s", f->name,
           err.message);
    if (!m)
        return;
    size_t groups = f->tree.int_count / 8, bad = 0;
    CHECKF(bytes == (groups + 3) / 4 * 4, "%s: %zu occupancy bytes for %zu groups", f->name, bytes,
           groups);
    for (size_t g = 0; g < bytes; g++) {
        unsigned want = 0;
        for (unsigned k = 0; g < groups && k < 8; k++)
            if (f->tree.nodes[8 * g + k] != 0)
                want |= 1u << k;
        bad += m[g] != want;
    }
    CHECKF(bad == 0, "%s: %zu of %zu occupancy bytes wrong", f->name, bad, bytes);
    free(m);
}

static int cmd_units(void)
{
    units_expander();
    units_halves();
    fixture f;
    if (make_fixture(&f, FX_NPOT)) {
        units_placement(&f);
        units_up_axes(&f);
        units_density(&f);
        units_masks(&f);
        free_fixture(&f);
    }
    if (make_fixture(&f, FX_BIG)) {
        units_density(&f);
        units_masks(&f);
        free_fixture(&f);
    }
    return svo_test_finish("test_view units");
}

/* ---- octree: the GPU through the binary ----------------------------------------------- */

static int gl_available(void)
{
    fixture f;
    if (!make_fixture(&f, FX_ONE))
        return 0;
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless --gpu --size 8x8 --stats '%s' '%s'", view_bin(),
             svo_test_path("probe.json"), f.path);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    free_fixture(&f);
    if (rc != 0) {
        fprintf(stderr, "no headless OpenGL 4.3: %s\n", log);
        return 0;
    }
    return 1;
}

/* One GPU octree image of f at volume size v from camera cam against the reference, with
 * traversal t (-1: svo-view's default, no --traversal); 0 when svo-view did not run. */
static int gpu_octree_case(const fixture *f, double v, int cam, int t, const char *tag,
                           tau_cmp *cmp)
{
    double sigma = 2.0 / (f->max_density * v);
    ref_scene r;
    ref_place(&r, f, v, sigma);
    ref_camera c;
    make_camera(&c, &r, cam, v);
    char extra[96] = "--gpu --mode octree";
    if (t >= 0)
        snprintf(extra, sizeof extra, "--gpu --mode octree --traversal %s",
                 svo_view_traversal_name(t));
    float *img = run_tau(f, v, &c, sigma, extra, tag);
    if (!img)
        return 0;
    compare_tau(img, &r, &c, 1e-4, image_floor(&r, f), cmp);
    cmp->hidden = c.eye[1] <= r.plat_c[1] + r.plat_h[1];
    CHECKF(cmp->bad == 0, "gpu %s %s V=%g %s: %d pixels off, first (%d,%d) %.9g vs %.9g",
           t >= 0 ? svo_view_traversal_name(t) : "default", f->name, v, cam_names[cam], cmp->bad,
           cmp->first_i, cmp->first_j, cmp->first_a, cmp->first_r);
    free(img);
    return 1;
}

static int cmd_octree(void)
{
    if (!gl_available())
        return svo_test_allow_no_gl() ? svo_test_skip("test_view octree", "no headless GL") : 1;
    const double sizes[4] = {8, 16, 32, 64};
    for (int k = 0; k < FX_COUNT; k++) {
        fixture f;
        if (!make_fixture(&f, k))
            continue;
        for (int cam = 0; cam < CAM_COUNT; cam++) {
            double worst = 0, worst_abs = 0, worst_use = 0;
            /* Every camera at two volume sizes, every size with every fixture. */
            for (int s = 0; s < 4; s++) {
                if ((s + cam) % 2 != 0 && !(cam == CAM_OUTSIDE))
                    continue;
                char tag[64];
                snprintf(tag, sizeof tag, "oct_%s_%d_%d", f.name, cam, s);
                tau_cmp cmp;
                if (!gpu_octree_case(&f, sizes[s], cam, -1, tag, &cmp))
                    continue;
                CHECKF(cmp.nonzero > 0 || cmp.hidden, "%s %s: volume not in view", f.name, cam_names[cam]);
                worst = fmax(worst, cmp.max_rel_1pct);
                worst_abs = fmax(worst_abs, cmp.max_abs);
                worst_use = fmax(worst_use, cmp.max_use);
            }
            printf("octree gpu %-9s %-9s max rel err %.3g (tau > 1%% of max), max abs %.3g, "
                   "%.0f%% of the tolerance\n",
                   f.name, cam_names[cam], worst, worst_abs, 100.0 * worst_use);
        }
        /* svo-view compiles one program per traversal: every other traversal's program,
         * on this fixture, from outside and from inside, against the same reference. */
        for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++) {
            if (t == SVO_TRAVERSAL_DEFAULT)
                continue; /* the runs above */
            for (int cam = CAM_OUTSIDE; cam <= CAM_INSIDE; cam++) {
                char tag[64];
                snprintf(tag, sizeof tag, "oct_%s_%d_t%d", f.name, cam, t);
                tau_cmp cmp;
                gpu_octree_case(&f, 8.0, cam, t, tag, &cmp);
            }
        }
        free_fixture(&f);
    }
    return svo_test_finish("test_view octree");
}

/* ---- texture: convergence with the step ----------------------------------------------- */

static int cmd_texture(void)
{
    if (!gl_available())
        return svo_test_allow_no_gl() ? svo_test_skip("test_view texture", "no headless GL") : 1;
    const int kinds[2] = {FX_SPARSE, FX_NPOT};
    for (int q = 0; q < 2; q++) {
        fixture f;
        if (!make_fixture(&f, kinds[q]))
            continue;
        double v = 8.0, sigma = 2.0 / (f.max_density * v);
        ref_scene r;
        ref_place(&r, &f, v, sigma);
        ref_camera c;
        make_camera(&c, &r, CAM_OUTSIDE, v);
        c.w = 48;
        c.h = 36;
        const double steps[4] = {0.4, 0.1, 0.025, 0.00625};
        double prev = INFINITY;
        for (int s = 0; s < 4; s++) {
            char extra[128], tag[64];
            snprintf(extra, sizeof extra, "--gpu --mode texture --filter nearest --step %g",
                     steps[s]);
            snprintf(tag, sizeof tag, "tex_%s_%d", f.name, s);
            float *img = run_tau(&f, v, &c, sigma, extra, tag);
            if (!img)
                continue;
            double err_sum = 0, ref_sum = 0;
            for (int j = 0; j < c.h; j++)
                for (int i = 0; i < c.w; i++) {
                    double rt = fmin(ref_pixel_tau(&r, &c, i, j), tau_stop);
                    err_sum += fabs(fmin(img[j * c.w + i], tau_stop) - rt);
                    ref_sum += rt;
                }
            double rel = err_sum / ref_sum;
            printf("texture %-6s step %-7g mean |tau - ref| / mean ref = %.4g\n", f.name,
                   steps[s], rel);
            CHECKF(rel < prev, "%s: error %g at step %g did not shrink (was %g)", f.name, rel,
                   steps[s], prev);
            prev = rel;
            free(img);
        }
        CHECKF(prev < 0.01, "%s: finest step still %g off", f.name, prev);
        free_fixture(&f);
    }
    return svo_test_finish("test_view texture");
}

/* ---- agree: GPU vs --cpu ------------------------------------------------------------- */

static int run_both(const fixture *f, const char *opts, const char *tag, float **tau_g,
                    float **tau_c, unsigned char **png_g, unsigned char **png_c, int *w, int *h)
{
    const char *dev[2] = {"--gpu", "--cpu"};
    for (int k = 0; k < 2; k++) {
        char pfm[700], png[700], cmd[4096];
        snprintf(pfm, sizeof pfm, "%s_%d.pfm", svo_test_path(tag), k);
        snprintf(png, sizeof png, "%s_%d.png", svo_test_path(tag), k);
        snprintf(cmd, sizeof cmd, "'%s' --headless %s %s --optical-depth '%s' --screenshot '%s' '%s'",
                 view_bin(), dev[k], opts, pfm, png, f->path);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
        if (rc != 0)
            return 0;
        float **t = k ? tau_c : tau_g;
        unsigned char **p = k ? png_c : png_g;
        *t = svo_oracle_read_pfm_strict(pfm, 1, w, h);
        *p = svo_oracle_read_png(png, w, h);
        CHECK(*t && *p);
        if (!*t || !*p)
            return 0;
    }
    return 1;
}

static int cmd_agree(void)
{
    if (!gl_available())
        return svo_test_allow_no_gl() ? svo_test_skip("test_view agree", "no headless GL") : 1;
    fixture f;
    if (!make_fixture(&f, FX_SPARSE))
        return svo_test_finish("test_view agree");
    const char *cases[] = {
        "--size 64x48 --mode octree",
        "--size 64x48 --mode octree --volume-size 32 --composite thesis",
        "--size 64x48 --mode texture --filter nearest",
        "--size 64x48 --mode texture --filter nearest --half --step 0.05",
        "--size 64x48 --mode texture --filter linear",
    };
    for (int q = 0; q < 5; q++) {
        int texture = strstr(cases[q], "texture") != NULL;
        int linear = strstr(cases[q], "linear") != NULL;
        float *tg = NULL, *tc = NULL;
        unsigned char *pg = NULL, *pc = NULL;
        int w = 0, h = 0;
        char tag[32];
        snprintf(tag, sizeof tag, "agree%d", q);
        if (run_both(&f, cases[q], tag, &tg, &tc, &pg, &pc, &w, &h)) {
            /* Octree: the same float arithmetic up to the GPU's division and FMA rounding.
             * Texture: a sample that falls within rounding of a texel boundary may take
             * the neighbour on one side, and GPUs blend linear filtering with 8-bit
             * weights, so those agree per-pixel in the bulk, not everywhere. */
            double tol = texture ? (linear ? 1e-2 : 1e-3) : 1e-4;
            int bad = 0, col_bad = 0, n = w * h;
            double max_rel = 0, max_col = 0, max_tau = 0;
            for (int k = 0; k < n; k++)
                max_tau = fmax(max_tau, tc[k]);
            /* Rays grazing a voxel's face magnify the two sides' rounding differences:
             * an absolute floor of 1e-5 of the image's largest tau covers them. */
            double fl = 1e-5 * max_tau;
            for (int k = 0; k < n; k++) {
                double a = tg[k], b = tc[k];
                double e = fabs(a - b);
                if (b > 0.01 * max_tau)
                    max_rel = fmax(max_rel, e / b);
                if (!(e <= tol * b + fl))
                    bad++;
                for (int ch = 0; ch < 3; ch++) {
                    double dc = fabs((double)pg[k * 3 + ch] - pc[k * 3 + ch]);
                    max_col = fmax(max_col, dc);
                    if (dc > 2)
                        col_bad++;
                }
            }
            int allowed = texture ? n / 100 : 0;
            printf("agree %-62s max rel tau %.3g (tau > 1%% of max), %d/%d px beyond %g; max colour diff %g\n",
                   cases[q], max_rel, bad, n, tol, max_col);
            CHECKF(bad <= allowed, "%s: %d pixels differ beyond %g", cases[q], bad, tol);
            CHECKF(col_bad <= allowed, "%s: %d colour channels differ by > 2", cases[q], col_bad);
        }
        free(tg);
        free(tc);
        free(pg);
        free(pc);
    }
    free_fixture(&f);
    return svo_test_finish("test_view agree");
}

/* ---- image: screenshot sanity ------------------------------------------------------- */

/* Projects a scene point to pixel coordinates with docs/viewer.md's camera. */
static void project(const ref_camera *c, const double p[3], double *pi, double *pj)
{
    svo_oracle_camera oc;
    svo_oracle_camera_init(&oc, c->eye, c->target, c->fov, c->w, c->h);
    const double *f = oc.fwd, *r = oc.right, *u = oc.up;
    double v[3];
    for (int a = 0; a < 3; a++)
        v[a] = p[a] - c->eye[a];
    double z = v[0] * f[0] + v[1] * f[1] + v[2] * f[2];
    double x = (v[0] * r[0] + v[1] * r[1] + v[2] * r[2]) / z;
    double y = (v[0] * u[0] + v[1] * u[1] + v[2] * u[2]) / z;
    double th = oc.tan_half;
    *pi = (x / (th * c->w / c->h) + 1.0) * c->w / 2.0 - 0.5;
    *pj = (1.0 - y / th) * c->h / 2.0 - 0.5;
}

static double luma_at(const unsigned char *img, int w, int h, double fi, double fj, int r)
{
    int i0 = (int)lround(fi), j0 = (int)lround(fj);
    double s = 0;
    int n = 0;
    for (int j = j0 - r; j <= j0 + r; j++)
        for (int i = i0 - r; i <= i0 + r; i++)
            if (i >= 0 && j >= 0 && i < w && j < h) {
                const unsigned char *p = img + ((size_t)j * w + i) * 3;
                s += 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
                n++;
            }
    return n ? s / n : -1;
}

static int cmd_image(void)
{
    if (!gl_available())
        return svo_test_allow_no_gl() ? svo_test_skip("test_view image", "no headless GL") : 1;
    fixture f;
    if (!make_fixture(&f, FX_FULL)) /* a dense cube of smoke: a clear shadow */
        return svo_test_finish("test_view image");
    double v = 8.0;
    ref_scene r;
    ref_place(&r, &f, v, 1.0);
    /* Seen from +x and above, lit from -x and above: the box's shadow falls on the +x side
     * of the platform, in view. */
    ref_camera c = {{2.6 * v, 2.0 * v, 0.6 * v}, {0.0, 0.25 * v, 0.0}, 50.0, 96, 72};
    double light[3] = {-1.5 * v, 3.0 * v, 0.0};
    double ctr[3] = {0, 0.5 * (r.box_min[1] + r.box_max[1]), 0};
    /* The shadow of the middle of the box's top face on the platform, whose top face is
     * the full box's bottom: beside the box, on the +x side. */
    double top = r.plat_c[1] + r.plat_h[1], ys = r.box_max[1];
    double s = (light[1] - top) / (light[1] - ys);
    double shadow[3] = {light[0] + (0.0 - light[0]) * s, top, light[2] + (0.0 - light[2]) * s};
    double lit[3] = {0.0, top, 0.85 * v}; /* near the platform's +z edge, out of the shadow */
    /* The test's own premises: the eye sees both points past the box, the lit point sees
     * the light past it, and the shadow point's light ray crosses the box. */
    const double *pts[2] = {shadow, lit};
    for (int q = 0; q < 2; q++) {
        double de[3], dl[3], t0, t1;
        for (int a = 0; a < 3; a++) {
            de[a] = c.eye[a] - pts[q][a];
            dl[a] = light[a] - pts[q][a];
        }
        svo_oracle_slab(pts[q], de, r.box_min, r.box_max, &t0, &t1);
        CHECKF(!(t0 < t1 && t1 > 0 && t0 < 1), "point %d is hidden behind the box", q);
        svo_oracle_slab(pts[q], dl, r.box_min, r.box_max, &t0, &t1);
        int crosses = t0 < t1 && t1 > 0 && t0 < 1;
        CHECKF(crosses == (q == 0), "point %d: light ray crosses the box: %d", q, crosses);
    }
    const char *dev[2] = {"--gpu", "--cpu"};
    for (int k = 0; k < 2; k++) {
        char png[700], cmd[4096];
        snprintf(png, sizeof png, "%s_%d.png", svo_test_path("scene"), k);
        snprintf(cmd, sizeof cmd,
                 "'%s' --headless %s --size %dx%d --eye %g,%g,%g --target %g,%g,%g --fov %g "
                 "--light %g,%g,%g --sigma-scale 1 --screenshot '%s' '%s'",
                 view_bin(), dev[k], c.w, c.h, c.eye[0], c.eye[1], c.eye[2], c.target[0],
                 c.target[1], c.target[2], c.fov, light[0], light[1], light[2], png, f.path);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        CHECKF(rc == 0, "%s: %s", cmd, log);
        int w, h;
        unsigned char *img = rc == 0 ? svo_oracle_read_png(png, &w, &h) : NULL;
        CHECK(img && w == c.w && h == c.h);
        if (!img)
            continue;
        double si, sj, li, lj;
        project(&c, shadow, &si, &sj);
        project(&c, lit, &li, &lj);
        double l_shadow = luma_at(img, w, h, si, sj, 1);
        double l_lit = luma_at(img, w, h, li, lj, 1);
        /* The top-left corner looks over the platform into the background. */
        const unsigned char *bg = img;
        printf("image %s: lit platform %.1f at (%.0f,%.0f), shadow %.1f at (%.0f,%.0f), "
               "background %d,%d,%d\n",
               dev[k], l_lit, li, lj, l_shadow, si, sj, bg[0], bg[1], bg[2]);
        CHECKF(l_lit > 120, "lit platform too dark: %g", l_lit);
        CHECKF(l_shadow >= 0 && l_shadow < 0.6 * l_lit, "shadow %g not darker than lit %g",
               l_shadow, l_lit);
        const unsigned char *lp = img + ((size_t)lround(lj) * w + lround(li)) * 3;
        CHECKF(lp[0] > lp[2] + 20, "platform is not its warm colour: %d,%d,%d", lp[0], lp[1], lp[2]);
        /* Background (0.18, 0.22, 0.30) -> 46, 56, 77 */
        CHECKF(abs(bg[0] - 46) <= 1 && abs(bg[1] - 56) <= 1 && abs(bg[2] - 77) <= 1,
               "background %d,%d,%d", bg[0], bg[1], bg[2]);
        free(img);
    }

    /* Compositing: above the horizon only background lies behind the smoke, so each pixel
     * is mix(background, smoke, opacity(tau)) for the rule in force. */
    for (int rule = 0; rule < 2; rule++) {
        ref_camera side = {{0.0, ctr[1], 2.2 * v}, {0.0, ctr[1], 0.0}, 45.0, 64, 48};
        char png[700], pfm[700], cmd[4096];
        snprintf(png, sizeof png, "%s_%d.png", svo_test_path("comp"), rule);
        snprintf(pfm, sizeof pfm, "%s_%d.pfm", svo_test_path("comp"), rule);
        snprintf(cmd, sizeof cmd,
                 "'%s' --headless --gpu --size %dx%d --eye %g,%g,%g --target %g,%g,%g "
                 "--sigma-scale 0.05 --lighting absorb --composite %s --screenshot '%s' "
                 "--optical-depth '%s' '%s'",
                 view_bin(), side.w, side.h, side.eye[0], side.eye[1], side.eye[2],
                 side.target[0], side.target[1], side.target[2], rule ? "thesis" : "beer", png,
                 pfm, f.path);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        CHECKF(rc == 0, "%s: %s", cmd, log);
        int w = 0, h = 0;
        unsigned char *img = rc == 0 ? svo_oracle_read_png(png, &w, &h) : NULL;
        float *tau = rc == 0 ? svo_oracle_read_pfm_strict(pfm, 1, &w, &h) : NULL;
        CHECK(img && tau);
        int checked = 0, bad = 0, partial = 0;
        const double bgc[3] = {0.18, 0.22, 0.30}, smoke[3] = {0.92, 0.92, 0.94};
        for (int j = 0; img && tau && j < h / 2; j++)
            for (int i = 0; i < w; i++) {
                double t = tau[j * w + i];
                double a = rule ? fmin(1.0, t) : 1.0 - exp(-t);
                if (a > 0.05 && a < 0.95)
                    partial++;
                for (int ch = 0; ch < 3; ch++) {
                    double want = 255.0 * (bgc[ch] + (smoke[ch] - bgc[ch]) * a);
                    if (fabs(img[(j * w + i) * 3 + ch] - want) > 1.01)
                        bad++;
                }
                checked++;
            }
        printf("composite %s: %d pixels checked, %d semi-transparent, %d channels off\n",
               rule ? "thesis" : "beer", checked, partial, bad);
        CHECK(checked > 0 && bad == 0 && partial > 50);
        free(img);
        free(tau);
    }
    free_fixture(&f);
    return svo_test_finish("test_view image");
}

/* ---- frame: the default camera frames the smoke, the platform stands under it ---------- */

/* docs/viewer.md's scene map, written out again: lattice point u is index index_min + u - 1/2,
 * world = A c + t; B, the box around world over the data's corners, gets s = V / max(E) and
 * scene = s (world - centre(B)) + (0, V/8 + s E.y / 2, 0). m: rows of [M | b]; blo, bhi: B
 * in the scene. */
static void ref_scene_map(const svo_packed *p, double v, double m[12], double blo[3], double bhi[3])
{
    const double *g = p->index_to_world;
    double lin[12], wlo[3], whi[3], e[3], longest = 0;
    for (int r = 0; r < 3; r++) {
        lin[4 * r + 3] = g[4 * r + 3];
        for (int a = 0; a < 3; a++) {
            lin[4 * r + a] = g[4 * r + a];
            lin[4 * r + 3] += g[4 * r + a] * (p->index_min[a] - 0.5);
        }
        wlo[r] = INFINITY;
        whi[r] = -INFINITY;
        for (int c = 0; c < 8; c++) {
            double w = lin[4 * r + 3];
            for (int a = 0; a < 3; a++)
                w += lin[4 * r + a] * ((c >> a) & 1 ? p->dims[a] : 0);
            wlo[r] = fmin(wlo[r], w);
            whi[r] = fmax(whi[r], w);
        }
        e[r] = whi[r] - wlo[r];
        longest = fmax(longest, e[r]);
    }
    double s = v / longest;
    for (int r = 0; r < 3; r++) {
        double off = -s * 0.5 * (wlo[r] + whi[r]) + (r == 1 ? v / 8.0 + s * e[1] / 2.0 : 0.0);
        for (int a = 0; a < 3; a++)
            m[4 * r + a] = s * lin[4 * r + a];
        m[4 * r + 3] = s * lin[4 * r + 3] + off;
        blo[r] = s * wlo[r] + off;
        bhi[r] = s * whi[r] + off;
    }
}

/* The scene box of the corners of every non-empty voxel's cube of the decoded grid; 0 when
 * there is none. */
static int ref_smoke_box(const fixture *f, const double m[12], double lo[3], double hi[3])
{
    const int32_t *d = f->tree.dims;
    int found = 0;
    for (int a = 0; a < 3; a++) {
        lo[a] = INFINITY;
        hi[a] = -INFINITY;
    }
    for (int z = 0; z < d[2]; z++)
        for (int y = 0; y < d[1]; y++)
            for (int x = 0; x < d[0]; x++) {
                if (!(f->grid[((size_t)z * d[1] + y) * d[0] + x] > 0.0f))
                    continue;
                found = 1;
                for (int c = 0; c < 8; c++) {
                    double u[3] = {x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1)};
                    for (int r = 0; r < 3; r++) {
                        double w = m[4 * r + 3] + m[4 * r] * u[0] + m[4 * r + 1] * u[1] + m[4 * r + 2] * u[2];
                        lo[r] = fmin(lo[r], w);
                        hi[r] = fmax(hi[r], w);
                    }
                }
            }
    return found;
}

/* Runs svo-view on f and reads its screenshot (png) or optical depth (pfm != 0). */
static void *run_image(const fixture *f, const char *dev, const char *opts, int pfm, const char *tag,
                       int w, int h)
{
    char out[700], cmd[4096];
    snprintf(out, sizeof out, "%s.%s", svo_test_path(tag), pfm ? "pfm" : "png");
    snprintf(cmd, sizeof cmd, "'%s' --headless %s --size %dx%d %s %s '%s' '%s'", view_bin(), dev, w,
             h, opts, pfm ? "--optical-depth" : "--screenshot", out, f->path);
    const char *log;
    int rc = svo_test_run(cmd, &log);
    CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
    if (rc != 0)
        return NULL;
    int gw = 0, gh = 0;
    void *img = pfm ? (void *)svo_oracle_read_pfm_strict(out, 1, &gw, &gh)
                    : (void *)svo_oracle_read_png(out, &gw, &gh);
    CHECKF(img && gw == w && gh == h, "%s: bad output", out);
    if (img && (gw != w || gh != h)) {
        free(img);
        img = NULL;
    }
    return img;
}

static int is_platform(const unsigned char *p) { return p[0] > p[2] + 10; } /* warm, not smoke */

/* The platform's top face against the smoke's lowest corner, seen level from in front of
 * the platform with the eye delta below that corner and a view 4 delta / V high over V:
 * its front face fills the rows whose rays meet it at or under the top, those below the
 * middle of row H/4. Returns the columns whose first platform row is not H/4. */
static int side_check(const fixture *f, const char *dev, double v, double top, double cell)
{
    const int w = 32, h = 48;
    double delta = v / 128.0, eye_y = top - delta;
    char opts[1024];
    snprintf(opts, sizeof opts,
             "--volume-size %.17g --eye 0,%.17g,%.17g --target 0,%.17g,0 --fov %.17g "
             "--light 0,%.17g,%.17g",
             v, eye_y, 2.0 * v, eye_y, 2.0 * atan(2.0 * delta / v) * 180.0 / M_PI, top + v, 3.0 * v);
    unsigned char *img = run_image(f, dev, opts, 0, "side", w, h);
    if (!img)
        return w;
    int off = 0, first = -1;
    for (int i = 0; i < w; i++) {
        int j = 0;
        while (j < h && !is_platform(img + ((size_t)j * w + i) * 3))
            j++;
        int below = 1; /* and every row under it */
        for (int k = j; k < h; k++)
            below &= is_platform(img + ((size_t)k * w + i) * 3);
        if (i == w / 2)
            first = j;
        off += j != h / 4 || !below;
    }
    /* Rows are 4 delta / h apart at the face: a quarter voxel is this many of them. */
    double rows = 0.25 * cell / (4.0 * delta / h);
    printf("frame %s %s: side view: top face's edge before row %d (expected %d), %d of %d columns "
           "elsewhere; a quarter voxel is %.1f rows\n",
           f->name, dev, first, h / 4, off, w, rows);
    CHECKF(rows >= 2.0, "%s: the side view cannot resolve a quarter voxel", f->name);
    free(img);
    return off;
}

/* The default camera (no camera option) on f: the smoke box's corners project inside the
 * image and span at least half its height or width; the smoke's pixels do too and stay off
 * the border; the platform and the smoke's shadow on it are in view. */
static void framing_check(const fixture *f, const char *dev, double v, const double slo[3],
                          const double shi[3])
{
    const int w = 96, h = 72;
    svo_view_placement pl;
    svo_error err = {0};
    CHECK(svo_view_place(&f->tree, &(svo_view_place_options){v, 0, 0}, &pl, &err) == SVO_OK);
    svo_view_state st;
    svo_view_state_defaults(&st, &pl, &f->tree, w, h);
    ref_camera c = {{st.eye[0], st.eye[1], st.eye[2]}, {st.target[0], st.target[1], st.target[2]},
                    st.fov_deg, w, h};
    double imin = INFINITY, imax = -INFINITY, jmin = INFINITY, jmax = -INFINITY;
    for (int k = 0; k < 8; k++) {
        double q[3] = {(k & 1) ? shi[0] : slo[0], (k & 2) ? shi[1] : slo[1], (k & 4) ? shi[2] : slo[2]};
        double pi, pj;
        project(&c, q, &pi, &pj);
        imin = fmin(imin, pi);
        imax = fmax(imax, pi);
        jmin = fmin(jmin, pj);
        jmax = fmax(jmax, pj);
    }
    double fw = (imax - imin) / w, fh = (jmax - jmin) / h;
    CHECKF(imin >= -0.5 && jmin >= -0.5 && imax <= w - 0.5 && jmax <= h - 0.5 && fmax(fw, fh) >= 0.5,
           "%s: the smoke box projects to columns %.1f..%.1f, rows %.1f..%.1f of %dx%d", f->name,
           imin, imax, jmin, jmax, w, h);

    float *tau = run_image(f, dev, "--volume-only --no-ray-stop", 1, "default", w, h);
    /* The thesis's look (absorb): the shadow is told from the warm platform by luma. */
    unsigned char *img = run_image(f, dev, "--lighting absorb", 0, "default", w, h);
    if (!tau || !img) {
        free(tau);
        free(img);
        return;
    }
    double tmax = 0;
    for (int k = 0; k < w * h; k++)
        tmax = fmax(tmax, tau[k]);
    int r0 = h, r1 = -1, c0 = w, c1 = -1, border = 0;
    for (int j = 0; j < h; j++)
        for (int i = 0; i < w; i++) {
            double t = tau[j * w + i];
            if (t > 0 && (i == 0 || j == 0 || i == w - 1 || j == h - 1))
                border++;
            if (t > 0.01 * tmax) {
                r0 = j < r0 ? j : r0;
                r1 = j > r1 ? j : r1;
                c0 = i < c0 ? i : c0;
                c1 = i > c1 ? i : c1;
            }
        }
    double sh = (r1 - r0 + 1) / (double)h, sw = (c1 - c0 + 1) / (double)w;
    /* The platform: in view, and partly in the smoke's shadow (under 60% of its brightest). */
    int plat = 0, dark = 0;
    double brightest = 0;
    for (int k = 0; k < w * h; k++)
        if (is_platform(img + 3 * k))
            brightest = fmax(brightest, luma_at(img, w, h, k % w, k / w, 0));
    for (int k = 0; k < w * h; k++)
        if (is_platform(img + 3 * k)) {
            plat++;
            dark += luma_at(img, w, h, k % w, k / w, 0) < 0.6 * brightest;
        }
    printf("frame %s %s: default view %dx%d: smoke box %.0f%% of the height, %.0f%% of the width; smoke "
           "(tau > 1%% of max) rows %d..%d (%.0f%%), columns %d..%d (%.0f%%), %d border pixels with "
           "smoke; platform %.0f%% of the image, %.0f%% of it in shadow\n",
           f->name, dev, w, h, 100 * fh, 100 * fw, r0, r1, 100 * sh, c0, c1, 100 * sw, border,
           100.0 * plat / (w * h), plat ? 100.0 * dark / plat : 0.0);
    CHECKF(border == 0 && fmax(sh, sw) >= 0.5, "%s %s: the smoke is cut or small in the default view",
           f->name, dev);
    CHECKF(plat >= w * h / 10 && dark >= plat / 20, "%s %s: platform %d pixels, %d in shadow", f->name,
           dev, plat, dark);
    free(tau);
    free(img);
}

static int cmd_frame(void)
{
    int gl = gl_available();
    CHECKF(gl || svo_test_allow_no_gl(),
           "no headless GL (SVO_TEST_ALLOW_NO_GL=1 skips the GPU half)");
    const double v = 8.0;
    for (int kind = FX_UPPER; kind <= FX_UPPER_ROT; kind++) {
        fixture f;
        if (!make_fixture(&f, kind))
            continue;
        double m[12], blo[3], bhi[3], slo[3], shi[3];
        ref_scene_map(&f.tree, v, m, blo, bhi);
        CHECK(ref_smoke_box(&f, m, slo, shi));
        /* The premise: a good part of the box under the smoke is empty. */
        CHECKF(slo[1] - blo[1] > 0.3 * (bhi[1] - blo[1]), "%s: smoke from %g in a box from %g to %g",
               f.name, slo[1], blo[1], bhi[1]);
        svo_view_placement pl;
        svo_error err = {0};
        CHECK(svo_view_place(&f.tree, &(svo_view_place_options){v, 0, 0}, &pl, &err) == SVO_OK);
        double worst = 0;
        for (int a = 0; a < 3; a++)
            worst = fmax(worst, fmax(fabs(pl.smoke_min[a] - slo[a]), fabs(pl.smoke_max[a] - shi[a])));
        double top = pl.platform_c[1] + pl.platform_h[1];
        printf("frame %s: box y %.6g..%.6g, smoke %.6g..%.6g, platform top %.17g (the lowest corner "
               "%.17g); smoke box off by %.3g\n",
               f.name, blo[1], bhi[1], slo[1], shi[1], top, slo[1], worst);
        CHECKF(pl.has_smoke && worst <= 1e-12 * v, "%s: smoke box off by %g", f.name, worst);
        CHECKF(fabs(top - slo[1]) <= 1e-12 * v, "%s: platform top %.17g, smoke's lowest corner %.17g",
               f.name, top, slo[1]);
        CHECK(fabs(pl.platform_c[0]) < 1e-12 && fabs(pl.platform_c[2]) < 1e-12 &&
              pl.platform_h[0] == v && pl.platform_h[1] == v / 32.0 && pl.platform_h[2] == v);
        /* The voxel edge in the scene, for the side view's resolution. */
        double cell = sqrt(m[0] * m[0] + m[4] * m[4] + m[8] * m[8]);
        const char *devs[2] = {"--cpu", "--gpu"};
        for (int d = 0; d < (gl ? 2 : 1); d++) {
            int off = side_check(&f, devs[d], v, slo[1], cell);
            CHECKF(off == 0, "%s %s: the platform's top face is not at the smoke's lowest corner "
                             "(%d columns)", f.name, devs[d], off);
            framing_check(&f, devs[d], v, slo, shi);
        }
        free_fixture(&f);
    }

    /* The other fixtures' smoke boxes and platforms (merged leaves, odd dims, one voxel). */
    for (int kind = 0; kind < FX_COUNT; kind++) {
        fixture f;
        if (!make_fixture(&f, kind))
            continue;
        double m[12], blo[3], bhi[3], slo[3], shi[3], worst = 0;
        ref_scene_map(&f.tree, v, m, blo, bhi);
        CHECK(ref_smoke_box(&f, m, slo, shi));
        svo_view_placement pl;
        svo_error err = {0};
        CHECK(svo_view_place(&f.tree, &(svo_view_place_options){v, 0, 0}, &pl, &err) == SVO_OK);
        for (int a = 0; a < 3; a++)
            worst = fmax(worst, fmax(fabs(pl.smoke_min[a] - slo[a]), fabs(pl.smoke_max[a] - shi[a])));
        worst = fmax(worst, fabs(pl.platform_c[1] + pl.platform_h[1] - slo[1]));
        CHECKF(pl.has_smoke && worst <= 1e-12 * v, "%s: smoke box or platform top off by %g", f.name, worst);
        free_fixture(&f);
    }

    /* No smoke at all: the box stands in for it, on the platform, framed the same way. */
    svo_volume vol = {0};
    svo_packed empty = {0};
    svo_error err = {0};
    int32_t d8[3] = {8, 8, 8};
    CHECK(svo_volume_init(&vol, d8, &err) == SVO_OK);
    CHECK(svo_build(&vol, &(svo_build_options){0}, &empty, NULL, &err) == SVO_OK);
    svo_volume_free(&vol);
    svo_view_placement pl;
    CHECK(svo_view_place(&empty, &(svo_view_place_options){v, 0, 0}, &pl, &err) == SVO_OK);
    CHECK(!pl.has_smoke && fabs(pl.platform_c[1] + pl.platform_h[1] - pl.box_min[1]) < 1e-12);
    for (int a = 0; a < 3; a++)
        CHECK(pl.smoke_min[a] == pl.box_min[a] && pl.smoke_max[a] == pl.box_max[a]);
    svo_view_state st;
    svo_view_state_defaults(&st, &pl, &empty, 64, 48);
    ref_camera c = {{st.eye[0], st.eye[1], st.eye[2]}, {st.target[0], st.target[1], st.target[2]},
                    st.fov_deg, 64, 48};
    for (int k = 0; k < 8; k++) {
        double q[3], pi, pj;
        for (int a = 0; a < 3; a++)
            q[a] = (k >> a) & 1 ? pl.box_max[a] : pl.box_min[a];
        project(&c, q, &pi, &pj);
        CHECKF(pi >= -0.5 && pj >= -0.5 && pi <= 63.5 && pj <= 47.5, "empty: corner %d at %g,%g", k, pi, pj);
    }
    svo_packed_free(&empty);
    return svo_test_finish("test_view frame");
}

/* ---- hostile files ------------------------------------------------------------------- */

static int write_bytes(const char *path, const unsigned char *b, size_t n)
{
    FILE *fp = fopen(path, "wb");
    if (!fp)
        return 0;
    int ok = fwrite(b, 1, n, fp) == n;
    return fclose(fp) == 0 && ok;
}

static int cmd_hostile(void)
{
    fixture f;
    if (!make_fixture(&f, FX_SPARSE))
        return svo_test_finish("test_view hostile");
    FILE *fp = fopen(f.path, "rb");
    CHECK(fp != NULL);
    if (!fp)
        return svo_test_finish("test_view hostile");
    fseek(fp, 0, SEEK_END);
    size_t n = (size_t)ftell(fp);
    fseek(fp, 0, SEEK_SET);
    unsigned char *good = malloc(n), *b = malloc(n);
    CHECK(fread(good, 1, n, fp) == n);
    fclose(fp);

    struct { const char *name; size_t len; long flip; } cases[] = {
        {"truncated", 0, -1}, {"header_only", 256, -1}, {"empty", 0, -1},
        {"flip_magic", 0, 0}, {"flip_header", 0, 40}, {"flip_payload", 0, -2},
        {"flip_last", 0, -3},
    };
    for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
        memcpy(b, good, n);
        size_t len = n;
        if (q == 0) len = n / 2;
        if (q == 1) len = 256;
        if (q == 2) len = 0;
        long flip = cases[q].flip;
        if (flip == -2) flip = (long)(256 + (n - 256) / 3);
        if (flip == -3) flip = (long)n - 1;
        if (flip >= 0) b[flip] ^= 0x5a;
        char path[700];
        snprintf(path, sizeof path, "%s.svo", svo_test_path(cases[q].name));
        CHECK(write_bytes(path, b, len));
        /* The reader's own message, to find in svo-view's stderr. */
        svo_packed p = {0};
        svo_error err = {0};
        svo_status st = svo_packed_read(path, NULL, &p, NULL, &err);
        CHECKF(st != SVO_OK, "%s: the reader accepts it", cases[q].name);
        svo_packed_free(&p);
        for (int mode = 0; mode < 2; mode++) {
            char cmd[2048];
            snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --size 16x12 --mode %s --stats '%s' '%s'",
                     view_bin(), mode ? "texture" : "octree", svo_test_path("h.json"), path);
            const char *log;
            int rc = svo_test_run(cmd, &log);
            CHECKF(rc == 1, "%s: exit %d (want 1): %s", cases[q].name, rc, log);
            CHECKF(strstr(log, err.message) != NULL, "%s: stderr [%s] lacks [%s]", cases[q].name,
                   log, err.message);
        }
    }
    /* A missing file and a directory. */
    const char *missing[2] = {svo_test_path("nope.svo"), svo_test_tmpdir()};
    for (int q = 0; q < 2; q++) {
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "'%s' --headless --cpu --stats '%s' '%s'", view_bin(),
                 svo_test_path("m.json"), missing[q]);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        CHECKF(rc == 1 && strstr(log, missing[q]), "%s: exit %d: %s", missing[q], rc, log);
    }
    free(good);
    free(b);
    free_fixture(&f);
    return svo_test_finish("test_view hostile");
}

/* ---- limits: a file too large for the GL is refused for that mode only ------------ */

/* A 1024^3 grid holding one brick (a 4 GiB R32F texture, a file of a few hundred bytes) at
 * path; 1 when written. */
static int write_huge_sparse(const char *path)
{
    svo_error err = {0};
    svo_volume vol = {0};
    int32_t dims[3] = {1024, 1024, 1024}, c[3] = {60, 61, 62};
    float brick[SVO_BRICK_VOXELS];
    for (int i = 0; i < SVO_BRICK_VOXELS; i++)
        brick[i] = 0.5f;
    svo_packed tree = {0};
    svo_build_options bo = {0};
    int ok = svo_volume_init(&vol, dims, &err) == SVO_OK && svo_volume_add_brick(&vol, c, brick, &err) == SVO_OK &&
             svo_build(&vol, &bo, &tree, NULL, &err) == SVO_OK && svo_packed_write(path, &tree, NULL, &err) == SVO_OK;
    CHECKF(ok, "%s: %s", path, err.message);
    svo_volume_free(&vol);
    svo_packed_free(&tree);
    return ok;
}

/* Texture mode asks the GL (its proxy texture) before it makes the texels: a texture it
 * cannot hold is refused at once, naming the bytes and octree mode, which renders it. */
static void check_texture_refused(void)
{
    char svo[700], png[700], cmd[2048];
    snprintf(svo, sizeof svo, "%s.svo", svo_test_path("huge_sparse"));
    snprintf(png, sizeof png, "%s.png", svo_test_path("huge_sparse"));
    if (!write_huge_sparse(svo))
        return;
    for (int half = 0; half < 2; half++) {
        snprintf(cmd, sizeof cmd, "'%s' --headless --gpu --size 16x12 --mode texture%s --screenshot '%s' '%s'",
                 view_bin(), half ? " --half" : "", png, svo);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        /* llvmpipe holds neither 4 nor 2 GiB; a GL that holds it renders instead. (Before,
         * the texels were made first, 4.2 GB and 21 s here, and the upload then failed with
         * GL_OUT_OF_MEMORY: that message fails this check.) */
        int refused = rc == 1 && strstr(log, half ? "2147483648 bytes" : "4294967296 bytes") &&
                      strstr(log, "cannot hold") && strstr(log, "--mode octree");
        CHECKF(refused || rc == 0, "%s: exit %d: %s", cmd, rc, log);
        printf("texture %s 1024^3: %s\n", half ? "R16F" : "R32F", refused ? "refused" : "rendered");
    }
    snprintf(cmd, sizeof cmd, "'%s' --headless --gpu --size 16x12 --mode octree --screenshot '%s' '%s'", view_bin(),
             png, svo);
    const char *log;
    CHECKF(svo_test_run(cmd, &log) == 0, "%s: %s", cmd, log);
}

static int cmd_limits(void)
{
    if (!gl_available())
        return svo_test_allow_no_gl() ? svo_test_skip("test_view limits", "no headless GL") : 1;
    fixture f;
    if (!make_fixture(&f, FX_SPARSE))
        return svo_test_finish("test_view limits");
    /* The SSBO holds the array and one occupancy byte per group of 8, padded to an int. */
    long long bytes = (long long)f.tree.int_count * 4 + (long long)(f.tree.int_count / 8 + 3) / 4 * 4;
    /* Beyond one block the array is bound in chunks (cmd_chunks); 16 of them are too many. */
    long long small = bytes / 16;
    struct { const char *env; long long value; const char *mode; int rc; const char *word; } cases[] = {
        {"SVO_VIEW_LIMIT_SSBO", small, "octree", 1, "GL_MAX_SHADER_STORAGE_BLOCK_SIZE"},
        {"SVO_VIEW_LIMIT_SSBO", bytes, "octree", 0, NULL},
        {"SVO_VIEW_LIMIT_SSBO", small, "texture", 0, NULL},
        {"SVO_VIEW_LIMIT_3D_TEXTURE", 39, "texture", 1, "GL_MAX_3D_TEXTURE_SIZE"},
        {"SVO_VIEW_LIMIT_3D_TEXTURE", 40, "texture", 0, NULL},
        {"SVO_VIEW_LIMIT_3D_TEXTURE", 39, "octree", 0, NULL},
    };
    for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "%s=%lld '%s' --headless --gpu --size 16x12 --mode %s --stats '%s' '%s'",
                 cases[q].env, cases[q].value, view_bin(), cases[q].mode, svo_test_path("l.json"),
                 f.path);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        CHECKF(rc == cases[q].rc && (!cases[q].word || strstr(log, cases[q].word)),
               "%s: exit %d: %s", cmd, rc, log);
    }
    /* The same refusals through the library, whose test hooks svo-view fills from those
     * variables (view_internal.h), and an EGL platform that does not exist. */
    svo_view_options o = {0};
    o.path = f.path;
    o.headless = 1;
    o.gpu_only = 1;
    o.width = 16;
    o.height = 12;
    o.stats = svo_test_path("l2.json");
    svo_view_hooks hooks = {0};
    hooks.limit_ssbo_bytes = small;
    svo_error err = {0};
    CHECKF(svo_view_run_hooked(&o, &hooks, &err) == SVO_ERR_LIMIT &&
               strstr(err.message, "GL_MAX_SHADER_STORAGE_BLOCK_SIZE"),
           "SSBO hook: %s", err.message);
    hooks.limit_ssbo_bytes = 0;
    hooks.limit_3d_texture = 39;
    o.mode = SVO_MODE_TEXTURE;
    CHECKF(svo_view_run_hooked(&o, &hooks, &err) == SVO_ERR_LIMIT &&
               strstr(err.message, "GL_MAX_3D_TEXTURE_SIZE"),
           "3D texture hook: %s", err.message);
    CHECKF(svo_view_run(&o, &err) == SVO_OK, "no hooks: %s", err.message);
    o.egl_platform = "none";
    CHECKF(svo_view_run(&o, &err) != SVO_OK && strstr(err.message, "no EGL platform"),
           "egl_platform none: %s", err.message);
    free_fixture(&f);
    check_texture_refused();
    return svo_test_finish("test_view limits");
}

/* 1 when both files exist and hold the same bytes. */
static int same_bytes(const char *a, const char *b)
{
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    int same = fa && fb;
    while (same) {
        int ca = fgetc(fa), cb = fgetc(fb);
        same = ca == cb;
        if (ca == EOF)
            break;
    }
    if (fa)
        fclose(fa);
    if (fb)
        fclose(fb);
    return same;
}

/* ---- chunks: a node buffer beyond one shader storage block ---------------------------- */

/* The chunks svo_chunks.h's rule gives a buffer of bytes under a block limit of limit
 * bytes: chunks of the largest power of two ints the limit holds (1: no chunks). */
static long long chunks_for(long long bytes, long long limit)
{
    if (bytes <= limit)
        return 1;
    long long chunk = 4;
    while (chunk * 2 <= limit)
        chunk *= 2;
    return (bytes + chunk - 1) / chunk;
}

/* Each lighting, shadow method and traversal with the node buffer (and the cache buffer)
 * forced into 2 to 7 chunks: the same image and optical depth, to the byte, as one block;
 * more chunks than SVO_MAX_CHUNKS are refused. */
static void chunks_forced(const fixture *f)
{
    long long bytes = (long long)f->tree.int_count * 4 + (long long)(f->tree.int_count / 8 + 3) / 4 * 4;
    static const char *opts[] = {
        "--lighting absorb", "--lighting absorb --traversal revelles", "--lighting absorb --traversal hdda",
        "", "--shadows ray --traversal hdda", "--shadows cache --shadow-depth 3 --traversal revelles",
    };
    /* The first leaves the cache buffer one block beside a chunked node buffer. */
    const long long limits[] = {bytes - 4, bytes / 2 - 4, bytes / 5, bytes / 7};
    for (size_t q = 0; q < sizeof opts / sizeof opts[0]; q++) {
        char ref_png[700], ref_pfm[700], png[700], pfm[700], cmd[4096];
        snprintf(ref_png, sizeof ref_png, "%s_%zu.png", svo_test_path("chunks_ref"), q);
        snprintf(ref_pfm, sizeof ref_pfm, "%s_%zu.pfm", svo_test_path("chunks_ref"), q);
        snprintf(cmd, sizeof cmd, "'%s' --headless --gpu --size 48x36 %s --screenshot '%s' --optical-depth '%s' '%s'",
                 view_bin(), opts[q], ref_png, ref_pfm, f->path);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
        if (rc != 0)
            continue;
        for (size_t k = 0; k < sizeof limits / sizeof limits[0]; k++) {
            long long n = chunks_for(bytes, limits[k]);
            snprintf(png, sizeof png, "%s_%zu_%zu.png", svo_test_path("chunks"), q, k);
            snprintf(pfm, sizeof pfm, "%s_%zu_%zu.pfm", svo_test_path("chunks"), q, k);
            snprintf(cmd, sizeof cmd,
                     "SVO_VIEW_LIMIT_SSBO=%lld '%s' --headless --gpu --size 48x36 %s --screenshot '%s' "
                     "--optical-depth '%s' '%s'",
                     limits[k], view_bin(), opts[q], png, pfm, f->path);
            rc = svo_test_run(cmd, &log);
            if (n > SVO_MAX_CHUNKS) {
                CHECKF(rc == 1 && strstr(log, "GL_MAX_SHADER_STORAGE_BLOCK_SIZE"), "%s: exit %d: %s", cmd, rc, log);
                continue;
            }
            CHECKF(rc == 0, "%s: exit %d: %s", cmd, rc, log);
            CHECKF(rc != 0 || (same_bytes(png, ref_png) && same_bytes(pfm, ref_pfm)),
                   "'%s' in %lld chunks (a block of %lld bytes): not the one-block image", opts[q], n, limits[k]);
            if (q == 0)
                printf("chunks: %lld-byte node buffer under a %lld-byte block: %lld chunks\n", bytes, limits[k], n);
        }
    }
}

/* A 1024^3 grid with a slab 40 voxels deep of alternating densities (no two neighbours
 * merge: 42 M leaves, a 170 MB array, beyond llvmpipe's 128 MiB block) at path. */
static int write_big_slab(const char *path, long long *ints)
{
    svo_error err = {0};
    svo_volume vol = {0};
    int32_t dims[3] = {1024, 1024, 1024};
    float brick[SVO_BRICK_VOXELS];
    int ok = svo_volume_init(&vol, dims, &err) == SVO_OK;
    for (int bz = 0; bz < 5 && ok; bz++)
        for (int by = 0; by < 128 && ok; by++)
            for (int bx = 0; bx < 128 && ok; bx++) {
                for (int i = 0; i < SVO_BRICK_VOXELS; i++) {
                    int x = bx * 8 + i % 8, y = by * 8 + i / 8 % 8, z = bz * 8 + i / 64;
                    brick[i] = ((x ^ y ^ z) & 1) ? 0.004f : 0.002f + 0.001f * (float)((x + 3 * y) % 5) / 4.0f;
                }
                int32_t c[3] = {bx, by, bz};
                ok = svo_volume_add_brick(&vol, c, brick, &err) == SVO_OK;
            }
    svo_packed tree = {0};
    svo_build_options bo = {0};
    ok = ok && svo_build(&vol, &bo, &tree, NULL, &err) == SVO_OK &&
         svo_packed_write(path, &tree, NULL, &err) == SVO_OK;
    CHECKF(ok, "%s: %s", path, err.message);
    *ints = (long long)tree.int_count;
    svo_volume_free(&vol);
    svo_packed_free(&tree);
    return ok;
}

/* The 1024^3 slab on this GL as it is, absorbed and lit: what the GPU draws agrees with
 * --cpu (no limit on its array) within float rounding. */
static void chunks_big(void)
{
    fixture f;
    memset(&f, 0, sizeof f);
    long long ints = 0;
    snprintf(f.path, sizeof f.path, "%s.svo", svo_test_path("big_slab"));
    if (!write_big_slab(f.path, &ints))
        return;
    const char *opts[2] = {"--size 48x36 --lighting absorb", "--size 48x36"};
    for (int k = 0; k < 2; k++) {
        float *tg = NULL, *tc = NULL;
        unsigned char *pg = NULL, *pc = NULL;
        int w = 0, h = 0;
        if (run_both(&f, opts[k], k ? "big_lit" : "big", &tg, &tc, &pg, &pc, &w, &h)) {
            double top = 0.0, worst = 0.0;
            int colour = 0;
            for (int i = 0; i < w * h; i++)
                top = tc[i] > top ? tc[i] : top;
            for (int i = 0; i < w * h; i++) {
                if (tc[i] > 0.01 * top)
                    worst = fmax(worst, fabs(tg[i] - tc[i]) / tc[i]);
                for (int c = 0; c < 3; c++)
                    colour = abs(pg[3 * i + c] - pc[3 * i + c]) > colour ? abs(pg[3 * i + c] - pc[3 * i + c]) : colour;
            }
            CHECKF(top > 0.1 && worst < 1e-3 && colour <= 1,
                   "1024^3 slab '%s': GPU vs --cpu: max tau %g, max rel tau %g, max colour diff %d", opts[k], top,
                   worst, colour);
            printf("chunks: 1024^3 slab, %lld ints (%.0f MiB) '%s': GPU vs --cpu max rel tau %.3g, colour %d\n",
                   ints, (double)ints * 4.0 / 1048576.0, opts[k], worst, colour);
        }
        free(tg);
        free(tc);
        free(pg);
        free(pc);
    }
}

static int cmd_chunks(void)
{
    if (!gl_available())
        return svo_test_allow_no_gl() ? svo_test_skip("test_view chunks", "no headless GL") : 1;
    fixture f;
    if (make_fixture(&f, FX_SPARSE)) {
        chunks_forced(&f);
        free_fixture(&f);
    }
    chunks_big();
    return svo_test_finish("test_view chunks");
}

/* ---- options --------------------------------------------------------------------------- */

static int cmd_options(void)
{
    fixture f;
    if (!make_fixture(&f, FX_ONE))
        return svo_test_finish("test_view options");
    struct { const char *args; const char *names; } cases[] = {
        {"--mode voxels", "--mode"},
        {"--traversal dda", "--traversal"},
        {"--composite add", "--composite"},
        {"--filter cubic", "--filter"},
        {"--size 0x10", "--size"},
        {"--size 640", "--size"},
        {"--step -1", "--step"},
        {"--step nan", "--step"},
        {"--sigma-scale 0", "--sigma-scale"},
        {"--volume-size abc", "--volume-size"},
        {"--fov 180", "--fov"},
        {"--eye 1,2", "--eye"},
        {"--frames 0", "--frames"},
        {"--bogus", "--bogus"},
        {"--world-units --volume-size 16", "--volume-size"},
        {"--cpu --gpu", "--gpu"},
    };
    for (size_t q = 0; q < sizeof cases / sizeof cases[0]; q++) {
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "'%s' --headless %s '%s'", view_bin(), cases[q].args, f.path);
        const char *log;
        int rc = svo_test_run(cmd, &log);
        int lines = 0;
        for (const char *p = log; *p; p++)
            lines += *p == '\n';
        CHECKF(rc == 2 && strstr(log, cases[q].names) && lines == 1,
               "[%s]: exit %d, %d lines: %s", cases[q].args, rc, lines, log);
    }
    const char *log;
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "'%s' --headless", view_bin());
    CHECK(svo_test_run(cmd, &log) == 2);
    snprintf(cmd, sizeof cmd, "'%s' --optical-depth x.pfm '%s'", view_bin(), f.path);
    CHECKF(svo_test_run(cmd, &log) == 2 && strstr(log, "--headless"), "%s", log);
    snprintf(cmd, sizeof cmd, "'%s' --help", view_bin());
    CHECK(svo_test_run(cmd, &log) == 0 && strstr(log, "--optical-depth") && strstr(log, "--mode"));
    /* A good run on the CPU writes all three files; stats hold the documented keys. */
    snprintf(cmd, sizeof cmd,
             "'%s' --headless --cpu --size 20x10 --frames 3 --stats '%s' --screenshot '%s' "
             "--optical-depth '%s' '%s'",
             view_bin(), svo_test_path("s.json"), svo_test_path("s.png"), svo_test_path("s.pfm"),
             f.path);
    CHECKF(svo_test_run(cmd, &log) == 0, "%s", log);
    FILE *fp = fopen(svo_test_path("s.json"), "r");
    char json[4096] = {0};
    if (fp) {
        size_t got = fread(json, 1, sizeof json - 1, fp);
        json[got] = 0;
        fclose(fp);
    }
    /* docs/json.md; tests/test_json.sh parses it with jq. */
    CHECKF(strncmp(json, "{\n  \"tool\": \"svo-view\",\n  \"version\": \"", 38) == 0 &&
               strstr(json, "\n  \"schema\": 1,\n") && strstr(json, "\"median\"") &&
               strstr(json, "\"nodes_visited\"") && strstr(json, "\"samples_taken\"") &&
               strstr(json, "\"frames\": 3") && strstr(json, "\"device\": \"cpu\"") &&
               strstr(json, "\"width\": 20,") && strstr(json, "\"height\": 10,") &&
               strstr(json, "\"screenshot\": ") && strstr(json, "\"optical_depth\": "),
           "stats: %s", json);
    int w, h;
    float *t = svo_oracle_read_pfm_strict(svo_test_path("s.pfm"), 1, &w, &h);
    CHECK(t && w == 20 && h == 10);
    free(t);
    /* Zero options are svo-view's defaults: the library called directly writes the same
     * bytes. */
    svo_view_options o = {0};
    o.path = f.path;
    o.headless = 1;
    o.cpu = 1;
    o.width = 20;
    o.height = 10;
    o.screenshot = svo_test_path("z.png");
    o.optical_depth = svo_test_path("z.pfm");
    svo_error err = {0};
    CHECKF(svo_view_run(&o, &err) == SVO_OK, "svo_view_run: %s", err.message);
    CHECK(same_bytes(svo_test_path("s.png"), svo_test_path("z.png")));
    CHECK(same_bytes(svo_test_path("s.pfm"), svo_test_path("z.pfm")));
    free_fixture(&f);
    return svo_test_finish("test_view options");
}

int main(int argc, char **argv)
{
    const char *what = argc > 1 ? argv[1] : "";
    if (strcmp(what, "traverse") == 0) return cmd_traverse();
    if (strcmp(what, "cpu") == 0) return cmd_cpu();
    if (strcmp(what, "cull") == 0) return cmd_cull();
    if (strcmp(what, "units") == 0) return cmd_units();
    if (strcmp(what, "octree") == 0) return cmd_octree();
    if (strcmp(what, "texture") == 0) return cmd_texture();
    if (strcmp(what, "agree") == 0) return cmd_agree();
    if (strcmp(what, "image") == 0) return cmd_image();
    if (strcmp(what, "frame") == 0) return cmd_frame();
    if (strcmp(what, "hostile") == 0) return cmd_hostile();
    if (strcmp(what, "options") == 0) return cmd_options();
    if (strcmp(what, "limits") == 0) return cmd_limits();
    if (strcmp(what, "chunks") == 0) return cmd_chunks();
    fprintf(stderr, "usage: test_view traverse|cpu|cull|units|octree|texture|agree|image|frame|hostile|options|limits|chunks\n");
    return 2;
}
