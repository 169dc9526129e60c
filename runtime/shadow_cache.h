/* shadow_cache.h - the host side of --shadows cache (shaders/svo_shadow_cache.h): the
 * octree's work lists, derived from the packed array when a file is loaded (as the
 * occupancy block is), the T_light texture's size, and the rebuild on the CPU: the
 * shader's functions compiled as C, over threads.
 *
 *   svo_shadow_cache_lists l;
 *   svo_shadow_cache_lists_make(&packed, 0, 0, &l, &err);    // 0: per leaf (the tree's depth)
 *   float *cache;                                            // l.count floats
 *   svo_shadow_cache_octree_alloc(&l, packed.int_count, &cache, &err);
 *   svo_shadow_cache_cpu_rebuild(&ctx, &l, cache, 0, &err);   // ctx.scene: the frame's scene
 *   ctx.tlight = cache;                                       // then svo_cpu_render
 *   svo_shadow_cache_lists_free(&l);
 *
 * Texture mode: svo_shadow_cache_texture_size gives the T_light texture's texels and edge
 * (scene.tlight_box comes from them: svo_view_scene_fill), svo_shadow_cache_cpu_texture
 * fills it.
 */
#ifndef SVO_SHADOW_CACHE_HOST_H
#define SVO_SHADOW_CACHE_HOST_H

#include "svo_packed.h"
#include "svo_shared.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The octree's work lists, laid out as svo_shadow_cache.h says. */
typedef struct svo_shadow_cache_lists {
    int32_t *points;      /* point_count x (x2, y2, z2, index), in the array's pre-order */
    size_t point_count;
    int32_t *copies;      /* copy_count x (to, from) */
    size_t copy_count;
    int32_t *splits;      /* split_count x (slot, table offset, log2 edge << 8 | log2 n): the
                             coarse leaves split into n^3 sub-cubes */
    size_t split_count;
    size_t count;         /* the cache buffer's floats: int_count, then the side table */
    int depth;            /* the cache's level D, 1..the tree's depth */
} svo_shadow_cache_lists;

/* A coarse leaf is split into at most this many sub-cubes per axis (512 values). */
#define SVO_SHADOW_CACHE_SPLIT 8
/* The side table's floats at most: its offsets are then exact in a float (2^24). */
#define SVO_SHADOW_CACHE_TABLE_MAX ((size_t)1 << 24)

/* The lists of a valid tree for the cache at level depth (0: the tree's depth, one value per
 * leaf); parents 1: every parent's slot gets a T_light too (for --lod, which integrates a
 * node whole and reads its slot): a point at its cube's centre down to level depth, its
 * ancestor's value at that level below it (without, parents' slots hold 1 or their level's
 * value). SVO_ERR_ARG (message "--shadow-depth ...") when depth is past the tree's,
 * SVO_ERR_NOMEM. On failure *out is empty. */
svo_status svo_shadow_cache_lists_make(const svo_packed *p, int depth, int parents,
                                       svo_shadow_cache_lists *out, svo_error *err);
void svo_shadow_cache_lists_free(svo_shadow_cache_lists *l);

/* The default level (no --shadow-depth): the deepest whose lists have at most the point
 * budget of an image of pixels (a shadow ray per point, a camera ray per pixel: a rebuild
 * within a few frames' time; docs/lighting.md, "The shadow cache"), level 1 if none has. */
#define SVO_SHADOW_CACHE_POINTS_PER_PIXEL 2.5
/* Budgets below this many points are raised to it: a tree that small rebuilds in well under
 * a second at any image size, so it keeps a value per leaf. */
#define SVO_SHADOW_CACHE_POINTS_MIN ((size_t)1 << 18)
size_t svo_shadow_cache_point_budget(int width, int height);
svo_status svo_shadow_cache_default_depth(const svo_packed *p, size_t budget, int *depth, svo_error *err);

/* Allocates count floats of 1 (T_light where nothing is cached): the T_light texels.
 * free() it. */
svo_status svo_shadow_cache_alloc(size_t count, float **out, svo_error *err);

/* Allocates the cache buffer of the lists (l->count floats, free() it): 1 where nothing
 * is cached, the split leaves' slots and the side table's headers as svo_shadow_cache.h
 * lays them out; what the rebuilds then fill. */
svo_status svo_shadow_cache_octree_alloc(const svo_shadow_cache_lists *l, size_t int_count, float **out,
                                         svo_error *err);

/* Fills cache (l->count floats, from svo_shadow_cache_octree_alloc) at the lists' indices:
 * the points' T_light, then the copies, for ctx's scene (octree mode; ctx->nodes and,
 * optionally, masks set). threads: 0 one per core (at most SVO_PARALLEL_MAX_THREADS). */
svo_status svo_shadow_cache_cpu_rebuild(const svo_cpu_ctx *ctx, const svo_shadow_cache_lists *l,
                                        float *cache, int threads, svo_error *err);

/* The T_light texture of a volume of dims voxels: a texel per edge^3 voxels, edge 1 up to
 * SVO_SHADOW_CACHE_FULL_VOXELS voxels, else 2 (out: ceil(dims / edge)); SVO_ERR_ARG when a
 * dimension is below 1. Why half above: docs/lighting.md, "The shadow cache". */
#define SVO_SHADOW_CACHE_FULL_VOXELS (128u * 128u * 128u)
svo_status svo_shadow_cache_texture_size(const int32_t dims[3], int32_t out[3], int *edge,
                                         svo_error *err);

/* Fills texels (dims[0] * dims[1] * dims[2], x fastest: svo_shadow_cache_texture_size's)
 * with T_light at each texel's centre, marched through ctx's texture (texture mode). */
svo_status svo_shadow_cache_cpu_texture(const svo_cpu_ctx *ctx, const int32_t dims[3], float *texels,
                                        int threads, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
