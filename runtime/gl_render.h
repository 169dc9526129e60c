/* gl_render.h - the GPU path: compiles shaders/svo_view.comp, holds the octree SSBO or the
 * 3D texture, dispatches the frame in tiles and reads it back.
 *
 *   svo_gl_renderer r;
 *   svo_gl_renderer_init(&r, &err);                  // needs a current 4.3 context
 *   svo_gl_renderer_resize(&r, 640, 480, &err);
 *   svo_gl_upload_octree(&r, &packed, &err);         // or svo_gl_upload_texture
 *   svo_gl_begin_frame(&r, &scene, &err);           // builds the scene's variant once
 *   for (int k = 0; k < svo_gl_tile_count(&r); k++) svo_gl_dispatch_tile(&r, k);
 *   svo_gl_read_frame(&r, &frame, &err);             // waits for the GPU
 *   svo_gl_renderer_destroy(&r);
 *
 * Tiles (tile x tile pixels, one glDispatchCompute each) keep a window responsive where a
 * whole frame in one dispatch would block: llvmpipe runs a dispatch to completion inside
 * glDispatchCompute, and a slow GPU may hit a driver watchdog.
 *
 * The uploads refuse what exceeds max_ssbo_bytes and max_3d_texture, which init reads from
 * the GL; a caller may lower them after init (svo_view_run's test hooks, view_internal.h).
 */
#ifndef SVO_GL_RENDER_H
#define SVO_GL_RENDER_H

#include "svo_packed.h"
#include "svo_shared.h"
#include "view_output.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Programs: one per lighting (scatter three times: with shadow rays or none, reading the
 * shadow cache, and reading one with split leaves), mode and traversal (octree with each
 * traversal, then texture); last, the lattice traversal of each lighting with --lod (SVO_LOD). */
#define SVO_GL_LOD_VARIANT (4 * (SVO_TRAVERSAL_COUNT + 1))
#define SVO_GL_VARIANTS (SVO_GL_LOD_VARIANT + 4)

typedef struct svo_gl_renderer {
    unsigned programs[SVO_GL_VARIANTS]; /* absorb's variants, then scatter's (rays, then the
                                           cache's, then with split leaves); 0 until used */
    unsigned ubo, ssbo, volume_tex, color_tex, aux_tex, dummy_tex, dummy_ssbo, fbo;
    unsigned radiance_tex;     /* rgba32f: each pixel's linear colour, written when asked */
    unsigned state_tex[2];     /* rgba32f: a scatter pixel's state between passes */
    unsigned pending_ssbo;     /* the count of pixels a scatter pass left unfinished */
    unsigned means_ssbo;       /* --lod: the node means (SSBO 3); 0: not uploaded */
    unsigned tlight_ssbo;      /* scatter: the shadow cache to bind (SSBO 2) and the T_light */
    unsigned tlight_tex;       /* texture (unit 1); 0: none. Set by svo_gl_shadow_cache, which
                                  owns them */
    int scatter;               /* the frame's lighting is scatter: tiles take passes */
    int passes;                /* dispatches of the last frame (all tiles, all passes) */
    int want_radiance;         /* 1: the frame writes radiance_tex (svo_gl_read_frame reads
                                  it into a frame that has a radiance buffer) */
    int width, height;
    int tile;                  /* pixels; 0 at init means 128 */
    int has_octree, has_texture;
    int64_t max_ssbo_bytes;    /* GL_MAX_SHADER_STORAGE_BLOCK_SIZE, or lower */
    /* A node or cache buffer larger than max_ssbo_bytes is bound in chunks of
     * 2^chunk_shift ints (shaders/svo_chunks.h), and the programs that read it are built
     * for that layout (program_key). */
    int chunk_shift;
    int node_chunks;           /* 1: the node buffer is one block, the programs as before */
    int tlight_chunks;         /* the cache buffer's (svo_gl_shadow_cache sets it) */
    uint64_t node_bytes;       /* the node buffer's, occupancy block included */
    uint64_t tlight_bytes;
    int max_blocks;            /* GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS */
    int ssbo_align;            /* GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT */
    unsigned program_key[SVO_GL_VARIANTS];
    int max_3d_texture;        /* GL_MAX_3D_TEXTURE_SIZE, or lower */
    char device[200];          /* GL_RENDERER */
    char log[8192];            /* the compiler's full log after a failed build */
} svo_gl_renderer;

svo_status svo_gl_renderer_init(svo_gl_renderer *r, svo_error *err);
svo_status svo_gl_renderer_resize(svo_gl_renderer *r, int width, int height, svo_error *err);

/* Fails with SVO_ERR_LIMIT (and uploads nothing) when the array needs more than
 * SVO_MAX_CHUNKS blocks of GL_MAX_SHADER_STORAGE_BLOCK_SIZE or the GL runs out of memory. */
svo_status svo_gl_upload_octree(svo_gl_renderer *r, const svo_packed *p, svo_error *err);

/* --lod's node means (svo_node_means_fill: count floats) for the SVO_LOD program. Fails
 * with SVO_ERR_LIMIT, uploading nothing, beyond one shader storage block or the GL's memory. */
svo_status svo_gl_upload_means(svo_gl_renderer *r, const float *means, size_t count, svo_error *err);

/* SVO_ERR_LIMIT, naming the bytes and the alternative, when a dims texture (R16F with half,
 * else R32F) exceeds GL_MAX_3D_TEXTURE_SIZE or the GL's proxy texture refuses it: called
 * before the texels are made, so a texture the GL cannot hold costs no memory. */
svo_status svo_gl_texture_check(svo_gl_renderer *r, const int32_t dims[3], int half, svo_error *err);
/* texels: dims product floats (svo_view_make_texels); half: store as R16F. Fails with
 * SVO_ERR_LIMIT as svo_gl_texture_check does, or when memory runs out. */
svo_status svo_gl_upload_texture(svo_gl_renderer *r, const float *texels,
                                 const int32_t dims[3], int half, svo_error *err);
void svo_gl_set_filter(svo_gl_renderer *r, int linear);

/* Binds the program of the scene's lighting, mode and traversal (compiled on first use:
 * svo_view.comp with SVO_ONLY_LIGHTING, SVO_ONLY_MODE and SVO_ONLY_TRAVERSAL defined, see
 * shaders/svo_traverse.h and svo_scene.h) and the frame's buffers. Fails only when that
 * program does not build. */
svo_status svo_gl_begin_frame(svo_gl_renderer *r, const svo_scene *scene, svo_error *err);
int svo_gl_tile_count(const svo_gl_renderer *r);
/* Renders tile k; with scatter lighting as many passes as its pixels take (svo_view.comp),
 * each waited for. */
void svo_gl_dispatch_tile(svo_gl_renderer *r, int k);

/* Waits for the dispatched tiles and copies both images into f (same size), and the
 * radiance image when f has a radiance buffer and the frame wrote it (want_radiance). */
svo_status svo_gl_read_frame(svo_gl_renderer *r, svo_view_frame *f, svo_error *err);

/* Replaces the colour image with f's pixels (the --cpu path in a window). */
void svo_gl_upload_frame(svo_gl_renderer *r, const svo_view_frame *f);

/* Draws the colour image into the bound window's framebuffer (fb_w x fb_h), top row up. */
void svo_gl_present(svo_gl_renderer *r, int fb_w, int fb_h);

void svo_gl_renderer_destroy(svo_gl_renderer *r);
/* The chunks a buffer of bytes takes (1 when it fits one block), for uploads; SVO_ERR_LIMIT
 * naming what when it needs more than SVO_MAX_CHUNKS or its chunks cannot be bound. */
svo_status svo_gl_chunks(svo_gl_renderer *r, uint64_t bytes, const char *what, int *chunks,
                         svo_error *err);
/* The defines that build an octree program for the buffers' layout into out ("" when every
 * buffer is one block); tlight: the program reads the cache buffer. Returns the layout's key
 * (0 for ""). */
unsigned svo_gl_chunk_defines(const svo_gl_renderer *r, int tlight, char *out, size_t size);
/* Binds the node buffer (tlight 0) or the cache buffer buf (tlight 1) as the program of key
 * reads it: whole, or chunk by chunk. */
void svo_gl_bind_buffer(const svo_gl_renderer *r, unsigned key, int tlight, unsigned buf);

#ifdef __cplusplus
}
#endif

#endif
