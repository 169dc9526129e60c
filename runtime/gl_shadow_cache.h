/* gl_shadow_cache.h - the shadow cache on the GPU (--shadows cache): its buffers, and its
 * rebuild by shaders/svo_shadow_cache.comp, one invocation per point of the work lists
 * (octree) or per texel of the T_light texture (texture mode).
 *
 *   svo_gl_shadow_cache c = {0};
 *   svo_gl_shadow_cache_octree(&c, &r, &lists, packed.int_count, &err); // uploads the lists
 *   svo_gl_shadow_cache_texture(&c, &r, tex_dims, &err);               // or: texture mode
 *   svo_gl_shadow_cache_rebuild(&c, &r, &scene, &err);   // after a light move; waits
 *   ...svo_gl_begin_frame binds r.tlight_ssbo / r.tlight_tex, which these set...
 *   svo_gl_shadow_cache_destroy(&c, &r);
 *
 * The work is dispatched in chunks of SVO_GL_CACHE_CHUNK items, each a glDispatchCompute of
 * its own over a range of the lists' buffer, so no list is bound larger than a chunk.
 */
#ifndef SVO_GL_SHADOW_CACHE_H
#define SVO_GL_SHADOW_CACHE_H

#include "gl_render.h"
#include "shadow_cache.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SVO_GL_CACHE_CHUNK 65536

typedef struct svo_gl_shadow_cache {
    unsigned programs[SVO_TRAVERSAL_COUNT + 2]; /* octree per traversal, texture, the copies */
    unsigned program_key[SVO_TRAVERSAL_COUNT + 2]; /* the buffers' layout each was built for */
    unsigned points_ssbo, copies_ssbo;
    unsigned tlight_ssbo;       /* the cache buffer (svo_shared.h): the lists' count floats */
    unsigned tlight_tex;        /* the T_light texture (R32F) */
    size_t point_count, copy_count;
    int32_t tex_dims[3];
    char log[8192];             /* the compiler's log after a failed build */
} svo_gl_shadow_cache;

/* Uploads the octree's work lists and makes the cache buffer (svo_shadow_cache_octree_alloc's
 * contents) for an array of int_count ints; points r at it. SVO_ERR_LIMIT when a buffer
 * exceeds the GL's limits. */
svo_status svo_gl_shadow_cache_octree(svo_gl_shadow_cache *c, svo_gl_renderer *r,
                                      const svo_shadow_cache_lists *l, size_t int_count,
                                      svo_error *err);

/* Makes the T_light texture (dims texels, all 1; filtered as the density texture is) and
 * points r at it. */
svo_status svo_gl_shadow_cache_texture(svo_gl_shadow_cache *c, svo_gl_renderer *r,
                                       const int32_t dims[3], svo_error *err);

/* Recomputes the cache of the scene's mode for the scene (its light, sigma, traversal)
 * and waits for it. Fails when the program does not build or the mode's cache is not
 * made. */
svo_status svo_gl_shadow_cache_rebuild(svo_gl_shadow_cache *c, svo_gl_renderer *r,
                                       const svo_scene *scene, svo_error *err);

/* Sets the T_light texture's filter (the density's: svo_gl_set_filter); SVO_ERR_ARG when
 * the GL reports an error. Nothing to do without the texture. */
svo_status svo_gl_shadow_cache_filter(svo_gl_shadow_cache *c, int linear, svo_error *err);

void svo_gl_shadow_cache_destroy(svo_gl_shadow_cache *c, svo_gl_renderer *r);

#ifdef __cplusplus
}
#endif

#endif
