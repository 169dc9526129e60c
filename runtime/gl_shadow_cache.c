#include "gl_shadow_cache.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <epoxy/gl.h>

#include "gl_context.h"
#include "shader_source.h"

/* The program of a mode and traversal (k: a traversal, SVO_TRAVERSAL_COUNT texture mode,
 * SVO_TRAVERSAL_COUNT + 1 the copies): svo_shadow_cache.comp with SVO_ONLY_MODE and
 * SVO_ONLY_TRAVERSAL (or SVO_CACHE_COPIES) after its #version line, as svo-view's programs
 * have them. */
static svo_status cache_program(svo_gl_shadow_cache *c, const svo_gl_renderer *r, int k,
                                svo_error *err)
{
    /* Octree programs are built for the node and cache buffers' chunks (svo_chunks.h). */
    char chunks[160] = "";
    unsigned key = k == SVO_TRAVERSAL_COUNT ? 0 : svo_gl_chunk_defines(r, 1, chunks, sizeof chunks);
    if (c->programs[k] && c->program_key[k] == key)
        return SVO_OK;
    if (c->programs[k])
        glDeleteProgram(c->programs[k]);
    c->programs[k] = 0;
    char *src = NULL;
    svo_status s = svo_shader_expand("svo_shadow_cache.comp", &src, err);
    if (s != SVO_OK)
        return s;
    char defs[320];
    snprintf(defs, sizeof defs, "#define SVO_ONLY_MODE %d\n#define SVO_ONLY_TRAVERSAL %d\n%s%s",
             k == SVO_TRAVERSAL_COUNT ? SVO_MODE_TEXTURE : SVO_MODE_OCTREE,
             k >= SVO_TRAVERSAL_COUNT ? SVO_TRAVERSAL_REVELLES : k,
             k == SVO_TRAVERSAL_COUNT + 1 ? "#define SVO_CACHE_COPIES 1\n" : "", chunks);
    c->program_key[k] = key;
    char *nl = strchr(src, '\n');
    size_t head = nl ? (size_t)(nl + 1 - src) : 0;
    const char *srcs[3] = {src, defs, src + head};
    const int lens[3] = {(int)head, (int)strlen(defs), -1};
    s = svo_gl_compute_program(srcs, lens, 3, "svo_shadow_cache.comp", c->log, sizeof c->log,
                               &c->programs[k], err);
    free(src);
    return s;
}

/* A buffer of bytes bytes holding data (without data: floats of 1). */
static svo_status cache_buffer(unsigned *buf, const void *data, uint64_t bytes, const char *what,
                               svo_error *err)
{
    float *ones = NULL;
    if (!data) {
        ones = malloc(bytes ? bytes : 4);
        if (!ones)
            return svo_error_set(err, SVO_ERR_NOMEM, "--shadows cache: no memory for the %s", what);
        for (uint64_t i = 0; i < bytes / 4; i++)
            ones[i] = 1.0f;
        data = ones;
    }
    while (glGetError() != GL_NO_ERROR) {
    }
    if (!*buf)
        glGenBuffers(1, buf);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, *buf);
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)(bytes ? bytes : 4), data, GL_STATIC_DRAW);
    free(ones);
    if (glGetError() != GL_NO_ERROR)
        return svo_error_set(err, SVO_ERR_LIMIT, "--shadows cache: the %s (%llu bytes) do not fit "
                             "in this GL's memory", what, (unsigned long long)bytes);
    return SVO_OK;
}

svo_status svo_gl_shadow_cache_octree(svo_gl_shadow_cache *c, svo_gl_renderer *r,
                                      const svo_shadow_cache_lists *l, size_t int_count,
                                      svo_error *err)
{
    /* The cache buffer is bound as the node buffer is (whole, or in chunks); the lists a
     * chunk at a time. */
    uint64_t cache_bytes = (uint64_t)l->count * 4u;
    int chunks = 1;
    svo_status s = svo_gl_chunks(r, cache_bytes, "--shadows cache: the cache buffer's floats", &chunks, err);
    if (s != SVO_OK)
        return s;
    int nodes = r->node_chunks > 1 ? r->node_chunks : 1;
    /* The rebuild's program binds both buffers' chunks, the points and the copies. */
    if (chunks + nodes > 2 && r->max_blocks > 0 && chunks + nodes + 2 > r->max_blocks)
        return svo_error_set(err, SVO_ERR_LIMIT,
                             "--shadows cache: the node and cache buffers take %d shader storage "
                             "blocks, more than this GL's GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS (%d "
                             "on %s) leaves; try --shadows ray",
                             chunks + nodes, r->max_blocks, r->device);
    float *init;
    s = svo_shadow_cache_octree_alloc(l, int_count, &init, err);
    if (s != SVO_OK)
        return s;
    s = cache_buffer(&c->tlight_ssbo, init, cache_bytes, "cache buffer", err);
    free(init);
    if (s == SVO_OK)
        s = cache_buffer(&c->points_ssbo, l->points, (uint64_t)l->point_count * 16u,
                         "cache's points", err);
    if (s == SVO_OK)
        s = cache_buffer(&c->copies_ssbo, l->copies, (uint64_t)l->copy_count * 8u,
                         "cache's copies", err);
    if (s != SVO_OK)
        return s;
    c->point_count = l->point_count;
    c->copy_count = l->copy_count;
    r->tlight_ssbo = c->tlight_ssbo;
    r->tlight_chunks = chunks;
    r->tlight_bytes = cache_bytes;
    return SVO_OK;
}

svo_status svo_gl_shadow_cache_texture(svo_gl_shadow_cache *c, svo_gl_renderer *r,
                                       const int32_t dims[3], svo_error *err)
{
    size_t n = (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2];
    float *ones = malloc((n ? n : 1) * sizeof *ones);
    if (!ones)
        return svo_error_set(err, SVO_ERR_NOMEM, "--shadows cache: no memory for %dx%dx%d texels",
                             dims[0], dims[1], dims[2]);
    for (size_t i = 0; i < n; i++)
        ones[i] = 1.0f;
    while (glGetError() != GL_NO_ERROR) {
    }
    if (c->tlight_tex)
        glDeleteTextures(1, &c->tlight_tex);
    glGenTextures(1, &c->tlight_tex);
    glBindTexture(GL_TEXTURE_3D, c->tlight_tex);
    glTexStorage3D(GL_TEXTURE_3D, 1, GL_R32F, dims[0], dims[1], dims[2]);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, 0, dims[0], dims[1], dims[2], GL_RED, GL_FLOAT, ones);
    free(ones);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
    GLint filter = GL_NEAREST;
    if (r->volume_tex) {
        glBindTexture(GL_TEXTURE_3D, r->volume_tex);
        glGetTexParameteriv(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, &filter);
    }
    svo_status fs = svo_gl_shadow_cache_filter(c, filter == GL_LINEAR, NULL);
    if (fs != SVO_OK || glGetError() != GL_NO_ERROR) {
        glDeleteTextures(1, &c->tlight_tex);
        c->tlight_tex = 0;
        return svo_error_set(err, SVO_ERR_LIMIT, "--shadows cache: a %dx%dx%d R32F texture failed",
                             dims[0], dims[1], dims[2]);
    }
    memcpy(c->tex_dims, dims, sizeof c->tex_dims);
    r->tlight_tex = c->tlight_tex;
    return SVO_OK;
}

svo_status svo_gl_shadow_cache_filter(svo_gl_shadow_cache *c, int linear, svo_error *err)
{
    if (!c->tlight_tex)
        return SVO_OK;
    glBindTexture(GL_TEXTURE_3D, c->tlight_tex);
    GLint f = linear ? GL_LINEAR : GL_NEAREST;
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, f);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, f);
    GLenum e = glGetError();
    if (e != GL_NO_ERROR)
        return svo_error_set(err, SVO_ERR_ARG, "--shadows cache: the T_light texture's filter: GL "
                             "error 0x%x", (unsigned)e);
    return SVO_OK;
}

/* Dispatches stage (0 points, 1 copies, 2 texels) over count items in chunks; the lists'
 * chunk is bound at its binding (stride bytes an item), the texels need none. */
static void cache_stage(int stage, size_t count, unsigned buf, int binding, size_t stride)
{
    if (stage != 1) /* the copies' program has no u_stage, no u_first */
        glUniform1i(0, stage);
    for (size_t first = 0; first < count; first += SVO_GL_CACHE_CHUNK) {
        size_t n = count - first < SVO_GL_CACHE_CHUNK ? count - first : SVO_GL_CACHE_CHUNK;
        if (buf)
            glBindBufferRange(GL_SHADER_STORAGE_BUFFER, (GLuint)binding, buf,
                              (GLintptr)(first * stride), (GLsizeiptr)(n * stride));
        if (stage != 1)
            glUniform1i(1, (GLint)first);
        glUniform1i(2, (GLint)n);
        glDispatchCompute((GLuint)((n + 63) / 64), 1, 1);
    }
    /* The chunks write distinct slots; the next stage (or frame) reads them. */
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT);
}

svo_status svo_gl_shadow_cache_rebuild(svo_gl_shadow_cache *c, svo_gl_renderer *r,
                                       const svo_scene *scene, svo_error *err)
{
    int texture = scene->mode.x == SVO_MODE_TEXTURE;
    int k = texture ? SVO_TRAVERSAL_COUNT
                    : (scene->mode.y >= 0 && scene->mode.y < SVO_TRAVERSAL_COUNT ? scene->mode.y
                                                                                  : SVO_TRAVERSAL_REVELLES);
    if (texture ? !c->tlight_tex || !r->volume_tex : !c->tlight_ssbo || !r->ssbo)
        return svo_error_set(err, SVO_ERR_ARG, "--shadows cache: the %s's cache is not made",
                             texture ? "texture" : "octree");
    svo_status s = cache_program(c, r, k, err);
    if (s == SVO_OK && !texture && c->copy_count > 0)
        s = cache_program(c, r, SVO_TRAVERSAL_COUNT + 1, err);
    if (s != SVO_OK)
        return s;
    glUseProgram(c->programs[k]);
    glBindBuffer(GL_UNIFORM_BUFFER, r->ubo);
    glBufferSubData(GL_UNIFORM_BUFFER, 0, sizeof *scene, scene);
    glBindBufferBase(GL_UNIFORM_BUFFER, 0, r->ubo);
    unsigned key = texture ? 0 : c->program_key[k];
    svo_gl_bind_buffer(r, key, 0, texture ? 0 : r->ssbo);
    svo_gl_bind_buffer(r, key, 1, texture ? 0 : c->tlight_ssbo);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_3D, texture ? r->volume_tex : r->dummy_tex);
    if (texture) {
        glBindImageTexture(0, c->tlight_tex, 0, GL_TRUE, 0, GL_WRITE_ONLY, GL_R32F);
        glUniform3i(3, c->tex_dims[0], c->tex_dims[1], c->tex_dims[2]);
        cache_stage(2, (size_t)c->tex_dims[0] * (size_t)c->tex_dims[1] * (size_t)c->tex_dims[2], 0, 0, 0);
        glMemoryBarrier(GL_TEXTURE_FETCH_BARRIER_BIT);
    } else {
        cache_stage(0, c->point_count, c->points_ssbo, 3, 16);
        if (c->copy_count > 0) {
            glUseProgram(c->programs[SVO_TRAVERSAL_COUNT + 1]);
            cache_stage(1, c->copy_count, c->copies_ssbo, 4, 8);
        }
    }
    glFinish();
    GLenum e = glGetError();
    if (e != GL_NO_ERROR)
        return svo_error_set(err, SVO_ERR_ARG, "--shadows cache: the rebuild failed (GL error 0x%x)",
                             (unsigned)e);
    return SVO_OK;
}

void svo_gl_shadow_cache_destroy(svo_gl_shadow_cache *c, svo_gl_renderer *r)
{
    for (int k = 0; k <= SVO_TRAVERSAL_COUNT + 1; k++)
        if (c->programs[k])
            glDeleteProgram(c->programs[k]);
    GLuint bufs[3] = {c->points_ssbo, c->copies_ssbo, c->tlight_ssbo};
    glDeleteBuffers(3, bufs);
    if (c->tlight_tex)
        glDeleteTextures(1, &c->tlight_tex);
    if (r) {
        r->tlight_ssbo = 0;
        r->tlight_tex = 0;
        r->tlight_chunks = 0;
        r->tlight_bytes = 0;
    }
    memset(c, 0, sizeof *c);
}
