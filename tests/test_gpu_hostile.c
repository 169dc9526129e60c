/* test_gpu_hostile.c - defence in depth for the renderer: UNVALIDATED node arrays handed
 * straight to both render paths, past the reader's validation (this test is the hook: it
 * calls the runtime library's upload and render entry points itself, which svo-view only
 * ever calls with a validated tree).
 *
 *   test_gpu_hostile cpu   svo_cpu_render (the shader source compiled as C; under the
 *                          sanitize build ASan checks every node read against the array's
 *                          exact allocation)
 *   test_gpu_hostile gl    the compute shader on headless GL (llvmpipe in CI), the array in
 *                          an SSBO of exactly its size
 *
 * Every case must finish (the ctest timeout is the hang detector) with a finite optical
 * depth >= 0 in every pixel. Arrays: pointers past the end, into cycles (a complete tree
 * to the claimed depth), off the group grid, INT32_MIN leaves, fewer than 8 ints, a depth
 * beyond the stack, random words. Two controls make the checks mean something: a valid
 * tree gives smoke (tau > 0) on both paths, and an array of fewer than 8 ints gives none.
 * GL missing fails the gl case unless SVO_TEST_ALLOW_NO_GL=1 (then it is skipped).
 * The cpu case also checks that texture mode refuses a huge grid before allocating.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <epoxy/gl.h>

#include "cpu_render.h"
#include "gl_context.h"
#include "gl_render.h"
#include "svo_build.h"
#include "svo_packed.h"
#include "testutil.h"
#include "view_output.h"
#include "view_scene.h"

enum { W = 24, H = 18 };

/* A valid 16^3 tree (a ball of density 1..2) for placement, camera and the control. */
static int make_valid(svo_packed *out)
{
    int32_t d[3] = {16, 16, 16};
    svo_volume vol = {0};
    svo_error err = {0};
    int ok = svo_volume_init(&vol, d, &err) == SVO_OK;
    float brick[SVO_BRICK_VOXELS];
    for (int bz = 0; bz < 2 && ok; bz++)
        for (int by = 0; by < 2 && ok; by++)
            for (int bx = 0; bx < 2 && ok; bx++) {
                for (int i = 0; i < SVO_BRICK_VOXELS; i++) {
                    double x = bx * 8 + i % 8 - 7.5, y = by * 8 + (i / 8) % 8 - 7.5, z = bz * 8 + i / 64 - 7.5;
                    double r = sqrt(x * x + y * y + z * z);
                    brick[i] = r < 7.0 ? (float)(1.0 + r / 7.0) : 0.0f;
                }
                int32_t c[3] = {bx, by, bz};
                ok = svo_volume_add_brick(&vol, c, brick, &err) == SVO_OK;
            }
    svo_build_options bo = {0};
    ok = ok && svo_build(&vol, &bo, out, NULL, &err) == SVO_OK;
    svo_volume_free(&vol);
    CHECKF(ok, "valid tree: %s", err.message);
    return ok;
}

typedef struct hostile {
    const char *name;
    uint32_t depth;   /* what the header would claim */
    size_t count;
    int32_t *nodes;
    int expect;       /* 1: smoke somewhere, 0: none anywhere, -1: anything finite */
} hostile;

static int make_cases(const svo_packed *valid, hostile *c)
{
    int n = 0;
    size_t vc = valid->int_count;
    /* 0: the control, the valid tree itself. */
    c[n] = (hostile){"valid", valid->depth, vc, malloc(vc * 4), 1};
    memcpy(c[n].nodes, valid->nodes, vc * 4);
    n++;
    /* Pointers past the end: one group, every parent slot out of range. */
    c[n] = (hostile){"past_end", 4, 8, malloc(8 * 4), -1};
    int32_t pe[8] = {INT32_MAX, 8, 1 << 30, 16, -1, 0, 1, 2147483640};
    memcpy(c[n].nodes, pe, sizeof pe);
    n++;
    /* The valid tree with its last parent pointing 4 ints before the end (half a group). */
    c[n] = (hostile){"half_group", valid->depth, vc, malloc(vc * 4), -1};
    memcpy(c[n].nodes, valid->nodes, vc * 4);
    for (size_t i = vc; i-- > 0;)
        if (c[n].nodes[i] > 0) {
            c[n].nodes[i] = (int32_t)vc - 4;
            break;
        }
    n++;
    /* A cycle: every slot of both groups points at group 1, which points at itself, so the
     * tree is complete down to the claimed depth (16: the worst case for the loop bound). */
    c[n] = (hostile){"cycle", 16, 16, malloc(16 * 4), -1};
    for (int i = 0; i < 16; i++)
        c[n].nodes[i] = 8;
    c[n].nodes[15] = -5;
    n++;
    /* The same cycle with no leaf at all: every ray walks the complete tree of depth 16
     * (what the loop bound SVO_MAX_VISITS is for) and finds nothing. */
    c[n] = (hostile){"cycle_empty", 16, 16, malloc(16 * 4), 0};
    for (int i = 0; i < 16; i++)
        c[n].nodes[i] = 8;
    n++;
    /* Pointers off the group grid and backwards. */
    c[n] = (hostile){"misaligned", 8, 24, malloc(24 * 4), -1};
    for (int i = 0; i < 24; i++)
        c[n].nodes[i] = i % 3 == 0 ? 1 + i % 7 : (i % 3 == 1 ? -(i + 1) : 3);
    n++;
    /* INT32_MIN leaves: their negation overflows an int. */
    c[n] = (hostile){"int_min", 3, 8, malloc(8 * 4), 1};
    for (int i = 0; i < 8; i++)
        c[n].nodes[i] = INT32_MIN;
    n++;
    /* Fewer than 8 ints: the root's children are not all there; nothing may be read. */
    c[n] = (hostile){"short", 4, 3, malloc(3 * 4), 0};
    c[n].nodes[0] = -7;
    c[n].nodes[1] = 8;
    c[n].nodes[2] = -1;
    n++;
    /* A depth beyond the traversal's 16-frame stack, over a cycle. */
    c[n] = (hostile){"deep", 40, 16, malloc(16 * 4), -1};
    for (int i = 0; i < 16; i++)
        c[n].nodes[i] = i % 2 ? 8 : -3;
    n++;
    /* Random words, mostly small pointers and leaves. */
    c[n] = (hostile){"random", 12, 4096, malloc(4096 * 4), -1};
    for (int i = 0; i < 4096; i++) {
        uint32_t r = (uint32_t)(svo_test_rnd() * 4294967296.0);
        c[n].nodes[i] = (r & 3) == 0 ? (int32_t)(r >> 2) : ((r & 3) == 1 ? (int32_t)(r >> 20)
                                                             : ((r & 3) == 2 ? -(int32_t)(r >> 8) : 0));
    }
    n++;
    return n;
}

/* The hostile array in place of the valid one, as a hook uploading unvalidated data would
 * do: placement and camera from the valid tree, the scene from the hostile header. */
static int fill_scene(const svo_packed *valid, const hostile *h, svo_packed *fake, svo_scene *sc)
{
    svo_error err = {0};
    svo_view_placement pl;
    CHECK(svo_view_place(valid, &(svo_view_place_options){8.0, 0, 0}, &pl, &err) == SVO_OK);
    svo_view_state st;
    svo_view_state_defaults(&st, &pl, valid, W, H);
    *fake = *valid;
    fake->depth = h->depth;
    fake->int_count = h->count;
    fake->nodes = h->nodes;
    int ok = svo_view_scene_fill(&pl, &st, fake, sc, &err) == SVO_OK;
    CHECKF(ok, "%s: scene: %s", h->name, err.message);
    return ok;
}

/* Pixels whose tau differs between the two paths by more than 1e-3 relative (the same
 * source; only float rounding differs). */
static int count_disagree(const svo_view_frame *a, const svo_view_frame *b)
{
    int n = 0;
    for (int i = 0; i < W * H; i++) {
        float x = a->aux[4 * i], y = b->aux[4 * i];
        n += !(fabsf(x - y) <= 1e-3f * fmaxf(1.0f, fabsf(y)));
    }
    return n;
}

static void check_frame(const char *path, int traversal, const hostile *h, const svo_view_frame *f)
{
    int bad = 0, smoke = 0;
    float worst = 0.0f;
    for (int i = 0; i < W * H; i++) {
        float tau = f->aux[4 * i];
        if (!isfinite(tau) || tau < 0.0f || !isfinite(f->aux[4 * i + 1])) {
            bad++;
            worst = tau;
        }
        smoke += tau > 0.0f;
    }
    CHECKF(bad == 0, "%s traversal %d %s: %d pixels with a tau that is not finite and >= 0 (e.g. %g)",
           path, traversal, h->name, bad, (double)worst);
    if (h->expect == 1)
        CHECKF(smoke > 0, "%s traversal %d %s: no smoke in the image", path, traversal, h->name);
    if (h->expect == 0)
        CHECKF(smoke == 0, "%s traversal %d %s: %d pixels of smoke from an array of %zu ints", path,
               traversal, h->name, smoke, h->count);
    printf("%-4s traversal %d %-11s depth %2u, %5zu ints: %4d of %d pixels with smoke\n", path,
           traversal, h->name, h->depth, h->count, smoke, W * H);
}

static int run(int gl)
{
    const char *name = gl ? "test_gpu_hostile gl" : "test_gpu_hostile cpu";
    svo_packed valid = {0};
    if (!make_valid(&valid))
        return svo_test_finish(name);
    hostile cases[16];
    int n = make_cases(&valid, cases);
    svo_error err = {0};
    svo_gl_context gc;
    memset(&gc, 0, sizeof gc);
    svo_gl_renderer gr;
    memset(&gr, 0, sizeof gr);
    if (gl) {
        if (svo_gl_context_headless(&gc, NULL, &err) != SVO_OK || svo_gl_renderer_init(&gr, &err) != SVO_OK ||
            svo_gl_renderer_resize(&gr, W, H, &err) != SVO_OK) {
            fprintf(stderr, "no headless OpenGL 4.3: %s\n", err.message);
            svo_gl_renderer_destroy(&gr);
            svo_gl_context_destroy(&gc);
            svo_packed_free(&valid);
            for (int k = 0; k < n; k++)
                free(cases[k].nodes);
            return svo_test_allow_no_gl() ? svo_test_skip(name, "no headless GL") : 1;
        }
    }
    svo_view_frame f, fc;
    CHECK(svo_view_frame_alloc(&f, W, H, &err) == SVO_OK);
    CHECK(svo_view_frame_alloc(&fc, W, H, &err) == SVO_OK);
    for (int q = 0; q < n * SVO_TRAVERSAL_COUNT; q++) {
        int k = q / SVO_TRAVERSAL_COUNT; /* every case in every traversal */
        svo_packed fake;
        svo_cpu_ctx ctx;
        memset(&ctx, 0, sizeof ctx);
        if (!fill_scene(&valid, &cases[k], &fake, &ctx.scene))
            continue;
        ctx.scene.mode.y = q % SVO_TRAVERSAL_COUNT;
        memset(f.aux, 0xff, (size_t)W * H * 4 * sizeof(float)); /* NaN until written */
        if (gl) {
            /* A fresh SSBO of exactly the array's size for each case. */
            gr.has_octree = 0;
            svo_status s = svo_gl_upload_octree(&gr, &fake, &err);
            CHECKF(s == SVO_OK, "%s: upload: %s", cases[k].name, err.message);
            if (s != SVO_OK)
                continue;
            s = svo_gl_begin_frame(&gr, &ctx.scene, &err);
            CHECKF(s == SVO_OK, "%s: program: %s", cases[k].name, err.message);
            if (s != SVO_OK)
                continue;
            for (int t = 0; t < svo_gl_tile_count(&gr); t++)
                svo_gl_dispatch_tile(&gr, t);
            s = svo_gl_read_frame(&gr, &f, &err);
            CHECKF(s == SVO_OK, "%s: read back: %s", cases[k].name, err.message);
            /* The GPU must handle the array exactly as the C build does. */
            ctx.nodes = cases[k].nodes;
            CHECK(svo_cpu_render(&ctx, 0, &fc, &err) == SVO_OK);
            int off = count_disagree(&f, &fc);
            CHECKF(off <= W * H / 50, "%s: %d of %d pixels differ between GL and the CPU path",
                   cases[k].name, off, W * H);
        } else {
            ctx.nodes = cases[k].nodes;
            CHECKF(svo_cpu_render(&ctx, 0, &f, &err) == SVO_OK, "%s: %s", cases[k].name, err.message);
        }
        check_frame(gl ? "gl" : "cpu", ctx.scene.mode.y, &cases[k], &f);
    }
    if (!gl) {
        /* Resource limit: texture mode refuses a huge sparse grid (a small valid file can
         * declare 2048x2048x1024) up front, with the bytes it would need, not by trying. */
        svo_packed big = valid;
        big.dims[0] = 2048;
        big.dims[1] = 2048;
        big.dims[2] = 1024;
        float *texels = NULL;
        svo_status s = svo_view_make_texels(&big, 0, &texels, &err);
        CHECKF(s == SVO_ERR_LIMIT && !texels && strstr(err.message, "17179869184 bytes"),
               "huge texture: status %d: %s", (int)s, err.message);
        free(texels);
    }
    svo_view_frame_free(&f);
    svo_view_frame_free(&fc);
    if (gl) {
        svo_gl_renderer_destroy(&gr);
        svo_gl_context_destroy(&gc);
    }
    for (int k = 0; k < n; k++)
        free(cases[k].nodes);
    svo_packed_free(&valid);
    return svo_test_finish(name);
}

int main(int argc, char **argv)
{
    const char *what = argc > 1 ? argv[1] : "";
    if (strcmp(what, "cpu") == 0)
        return run(0);
    if (strcmp(what, "gl") == 0)
        return run(1);
    fprintf(stderr, "usage: test_gpu_hostile cpu|gl\n");
    return 2;
}
