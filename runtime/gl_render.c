#include "gl_render.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <epoxy/gl.h>

#include "gl_context.h"
#include "shader_source.h"
#include "view_scene.h"

_Static_assert(sizeof(svo_scene) % 16 == 0, "svo_scene must be a whole number of vec4s");

static const char *gl_error_name(GLenum e)
{
    switch (e) {
    case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
    case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY";
    case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
    default: return "GL error";
    }
}

/* Clears the error flags; returns the first one seen (GL_NO_ERROR when none). */
static GLenum gl_take_error(void)
{
    GLenum first = glGetError(), e;
    int guard = 0;
    while ((e = glGetError()) != GL_NO_ERROR && guard++ < 16) {
    }
    return first;
}

/* Program index of a lighting, shadow method, mode and traversal: absorb's traversals, then
 * its texture mode; then scatter's with shadow rays (or none); then scatter's reading the
 * shadow cache, without split leaves and with them (splits: svo_scene.lighting.z); last,
 * with lod (--lod's K > 0 and its means uploaded), the lattice traversal of each of those
 * four with SVO_LOD. */
static int variant_of(int lighting, int shadows, int splits, int mode, int traversal, int lod)
{
    int base = lighting == SVO_LIGHTING_SCATTER ? SVO_TRAVERSAL_COUNT + 1 : 0;
    if (lighting == SVO_LIGHTING_SCATTER && shadows == SVO_SHADOWS_CACHE)
        base = (splits != 0 && mode == SVO_MODE_OCTREE ? 3 : 2) * (SVO_TRAVERSAL_COUNT + 1);
    if (lod && mode == SVO_MODE_OCTREE && traversal == SVO_TRAVERSAL_LATTICE)
        return SVO_GL_LOD_VARIANT + base / (SVO_TRAVERSAL_COUNT + 1);
    if (mode == SVO_MODE_TEXTURE)
        return base + SVO_TRAVERSAL_COUNT;
    return base + (traversal >= 0 && traversal < SVO_TRAVERSAL_COUNT ? traversal
                                                                      : SVO_TRAVERSAL_REVELLES);
}

/* Builds r->programs[variant]: svo_view.comp with the variant's SVO_ONLY_* defines after
 * its #version line (which GLSL wants first). */
static svo_status build_program(svo_gl_renderer *r, int variant, svo_error *err)
{
    char *src = NULL;
    svo_status s = svo_shader_expand("svo_view.comp", &src, err);
    if (s != SVO_OK)
        return s;
    int lod = variant >= SVO_GL_LOD_VARIANT;
    int k = lod ? SVO_TRAVERSAL_LATTICE : variant % (SVO_TRAVERSAL_COUNT + 1);
    int block = lod ? variant - SVO_GL_LOD_VARIANT : variant / (SVO_TRAVERSAL_COUNT + 1);
    int scatter = block > 0;
    char defs[400];
    int n = snprintf(defs, sizeof defs,
             "#define SVO_ONLY_LIGHTING %d\n#define SVO_ONLY_MODE %d\n#define SVO_ONLY_TRAVERSAL %d\n%s",
             scatter ? SVO_LIGHTING_SCATTER : SVO_LIGHTING_ABSORB,
             k == SVO_TRAVERSAL_COUNT ? SVO_MODE_TEXTURE : SVO_MODE_OCTREE,
             k == SVO_TRAVERSAL_COUNT ? SVO_TRAVERSAL_REVELLES : k, lod ? "#define SVO_LOD 1\n" : "");
    if (block > 0 && n > 0 && (size_t)n < sizeof defs)
        n += snprintf(defs + n, sizeof defs - (size_t)n, "#define SVO_ONLY_SHADOW_CACHE %d\n", block - 1);
    unsigned key = 0;
    if (k != SVO_TRAVERSAL_COUNT && n > 0 && (size_t)n < sizeof defs)
        key = svo_gl_chunk_defines(r, scatter, defs + n, sizeof defs - (size_t)n);
    char *nl = strchr(src, '\n');
    size_t head = nl ? (size_t)(nl + 1 - src) : 0;
    const char *srcs[3] = {src, defs, src + head};
    const int lens[3] = {(int)head, (int)strlen(defs), -1};
    /* Messages read "K:LINE"; K indexes the embedded files. */
    s = svo_gl_compute_program(srcs, lens, 3, "svo_view.comp", r->log, sizeof r->log,
                               &r->programs[variant], err);
    r->program_key[variant] = key;
    free(src);
    return s;
}

svo_status svo_gl_chunks(svo_gl_renderer *r, uint64_t bytes, const char *what, int *chunks,
                         svo_error *err)
{
    *chunks = 1;
    if ((int64_t)bytes <= r->max_ssbo_bytes)
        return SVO_OK;
    int shift = 0;
    while (shift < 30 && (4ll << (shift + 1)) <= r->max_ssbo_bytes)
        shift++;
    uint64_t chunk = 4ull << shift;
    uint64_t n = (bytes + chunk - 1) / chunk;
    if (n > SVO_MAX_CHUNKS || bytes / 4 > INT32_MAX)
        return svo_error_set(err, SVO_ERR_LIMIT,
                             "%s are %llu bytes, more than %d blocks of this GL's "
                             "GL_MAX_SHADER_STORAGE_BLOCK_SIZE (%lld bytes on %s); try --mode "
                             "texture or --cpu",
                             what, (unsigned long long)bytes, SVO_MAX_CHUNKS,
                             (long long)r->max_ssbo_bytes, r->device);
    if (r->ssbo_align > 0 && chunk % (uint64_t)r->ssbo_align != 0)
        return svo_error_set(err, SVO_ERR_LIMIT,
                             "%s are %llu bytes, more than one block of this GL's "
                             "GL_MAX_SHADER_STORAGE_BLOCK_SIZE (%lld bytes on %s), whose chunks "
                             "of %llu bytes it cannot bind (offset alignment %d); try --cpu",
                             what, (unsigned long long)bytes, (long long)r->max_ssbo_bytes,
                             r->device, (unsigned long long)chunk, r->ssbo_align);
    r->chunk_shift = shift;
    *chunks = (int)n;
    return SVO_OK;
}

unsigned svo_gl_chunk_defines(const svo_gl_renderer *r, int tlight, char *out, size_t size)
{
    int n = r->ssbo && r->node_chunks > 1 ? r->node_chunks : 1;
    int m = !tlight ? 0 : r->tlight_ssbo && r->tlight_chunks > 1 ? r->tlight_chunks : 1;
    if (out && size)
        out[0] = 0;
    if (n == 1 && m <= 1)
        return 0;
    if (out)
        snprintf(out, size, "#define SVO_CHUNK_SHIFT %d\n#define SVO_NODE_CHUNKS %d\n"
                 "#define SVO_TLIGHT_CHUNKS %d\n", r->chunk_shift, n, m);
    return 1u + (unsigned)n + 8u * (unsigned)m + 64u * (unsigned)r->chunk_shift;
}

void svo_gl_bind_buffer(const svo_gl_renderer *r, unsigned key, int tlight, unsigned buf)
{
    int chunks = tlight ? r->tlight_chunks : r->node_chunks;
    if (!buf || !key || chunks <= 1) {
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, tlight ? 2 : 0, buf ? buf : r->dummy_ssbo);
        return;
    }
    uint64_t bytes = tlight ? r->tlight_bytes : r->node_bytes, chunk = 4ull << r->chunk_shift;
    for (int k = 0; k < chunks; k++) {
        uint64_t at = (uint64_t)k * chunk, n = bytes - at < chunk ? bytes - at : chunk;
        GLuint binding = (GLuint)(tlight ? SVO_TLIGHT_CHUNK_BINDING(k) : SVO_NODE_CHUNK_BINDING(k));
        glBindBufferRange(GL_SHADER_STORAGE_BUFFER, binding, buf, (GLintptr)at, (GLsizeiptr)n);
    }
}

svo_status svo_gl_renderer_init(svo_gl_renderer *r, svo_error *err)
{
    memset(r, 0, sizeof *r);
    r->tile = 128;
    const char *dev = (const char *)glGetString(GL_RENDERER);
    snprintf(r->device, sizeof r->device, "%s", dev ? dev : "unknown");
    if (epoxy_gl_version() < 43 && !epoxy_has_gl_extension("GL_ARB_compute_shader"))
        return svo_error_set(err, SVO_ERR_ARG, "OpenGL 4.3 needed, %s has %d.%d", r->device,
                             epoxy_gl_version() / 10, epoxy_gl_version() % 10);
    GLint64 ssbo = 0;
    glGetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &ssbo);
    r->max_ssbo_bytes = ssbo;
    glGetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &r->max_blocks);
    glGetIntegerv(GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT, &r->ssbo_align);
    GLint t3 = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &t3);
    r->max_3d_texture = t3;
    /* The default variant now, so a GL that cannot build the shader is found at start
     * (svo-view then falls back to --cpu); the others when a frame first needs them. */
    svo_status s = build_program(r, variant_of(SVO_LIGHTING_ABSORB, SVO_SHADOWS_RAY, 0,
                                               SVO_MODE_OCTREE, SVO_TRAVERSAL_DEFAULT, 0), err);
    if (s != SVO_OK)
        return s;

    glGenBuffers(1, &r->ubo);
    glBindBuffer(GL_UNIFORM_BUFFER, r->ubo);
    glBufferData(GL_UNIFORM_BUFFER, sizeof(svo_scene), NULL, GL_DYNAMIC_DRAW);

    /* Bound in the mode that does not use them, so every binding is always valid. */
    static const int32_t zeros[8] = {0};
    glGenBuffers(1, &r->dummy_ssbo);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, r->dummy_ssbo);
    glBufferData(GL_SHADER_STORAGE_BUFFER, sizeof zeros, zeros, GL_STATIC_DRAW);
    glGenTextures(1, &r->dummy_tex);
    glBindTexture(GL_TEXTURE_3D, r->dummy_tex);
    const float zero = 0.0f;
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, 1, 1, 1, 0, GL_RED, GL_FLOAT, &zero);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glGenFramebuffers(1, &r->fbo);
    const GLuint none = 0;
    glGenBuffers(1, &r->pending_ssbo);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, r->pending_ssbo);
    glBufferData(GL_SHADER_STORAGE_BUFFER, sizeof none, &none, GL_DYNAMIC_READ);
    GLenum e = gl_take_error();
    if (e != GL_NO_ERROR)
        return svo_error_set(err, SVO_ERR_ARG, "GL setup failed: %s", gl_error_name(e));
    return SVO_OK;
}

static void make_image(GLuint *tex, GLenum format, int w, int h)
{
    if (*tex)
        glDeleteTextures(1, tex);
    glGenTextures(1, tex);
    glBindTexture(GL_TEXTURE_2D, *tex);
    glTexStorage2D(GL_TEXTURE_2D, 1, format, w, h);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
}

svo_status svo_gl_renderer_resize(svo_gl_renderer *r, int width, int height, svo_error *err)
{
    if (width == r->width && height == r->height && r->color_tex)
        return SVO_OK;
    make_image(&r->color_tex, GL_RGBA8, width, height);
    make_image(&r->aux_tex, GL_RGBA32F, width, height);
    make_image(&r->radiance_tex, GL_RGBA32F, width, height);
    make_image(&r->state_tex[0], GL_RGBA32F, width, height);
    make_image(&r->state_tex[1], GL_RGBA32F, width, height);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, r->fbo);
    glFramebufferTexture2D(GL_READ_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D,
                           r->color_tex, 0);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
    r->width = width;
    r->height = height;
    GLenum e = gl_take_error();
    if (e != GL_NO_ERROR)
        return svo_error_set(err, SVO_ERR_LIMIT, "%dx%d output images: %s", width, height,
                             gl_error_name(e));
    return SVO_OK;
}

svo_status svo_gl_upload_octree(svo_gl_renderer *r, const svo_packed *p, svo_error *err)
{
    /* The node buffer as shaders/svo_shared.h lays it out: the array, then its occupancy
     * block at int int_count (svo_view_node_masks). */
    uint8_t *masks;
    size_t mask_bytes;
    svo_status st = svo_view_node_masks(p, &masks, &mask_bytes, err);
    if (st != SVO_OK)
        return st;
    uint64_t bytes = svo_node_buffer_bytes(p->int_count);
    uint64_t node_bytes = bytes - mask_bytes;
    int chunks = 1;
    st = svo_gl_chunks(r, bytes, "octree mode: the packed array and its occupancy bytes", &chunks, err);
    /* A scatter frame binds the chunks, the pending count and a cache buffer. */
    if (st == SVO_OK && chunks > 1 && r->max_blocks > 0 && chunks + 2 > r->max_blocks)
        st = svo_error_set(err, SVO_ERR_LIMIT,
                           "octree mode: the packed array and its occupancy bytes (%llu bytes) "
                           "take %d shader storage blocks, more than this GL's "
                           "GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS (%d on %s) leaves; try --cpu",
                           (unsigned long long)bytes, chunks, r->max_blocks, r->device);
    if (st != SVO_OK) {
        free(masks);
        return st;
    }
    gl_take_error();
    if (!r->ssbo)
        glGenBuffers(1, &r->ssbo);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, r->ssbo);
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)bytes, NULL, GL_STATIC_DRAW);
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, (GLsizeiptr)node_bytes, p->nodes);
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, (GLintptr)node_bytes, (GLsizeiptr)mask_bytes, masks);
    free(masks);
    GLenum e = gl_take_error();
    if (e != GL_NO_ERROR) {
        glDeleteBuffers(1, &r->ssbo);
        r->ssbo = 0;
        return svo_error_set(err, SVO_ERR_LIMIT, "octree mode: uploading %llu bytes failed: %s",
                             (unsigned long long)bytes, gl_error_name(e));
    }
    r->node_chunks = chunks;
    r->node_bytes = bytes;
    r->has_octree = 1;
    return SVO_OK;
}

svo_status svo_gl_upload_means(svo_gl_renderer *r, const float *means, size_t count, svo_error *err)
{
    uint64_t bytes = (uint64_t)count * sizeof *means;
    if ((int64_t)bytes > r->max_ssbo_bytes)
        return svo_error_set(err, SVO_ERR_LIMIT,
                             "--lod: the node means are %llu bytes, more than this GL's "
                             "GL_MAX_SHADER_STORAGE_BLOCK_SIZE (%lld bytes on %s); try --cpu",
                             (unsigned long long)bytes, (long long)r->max_ssbo_bytes, r->device);
    gl_take_error();
    GLuint buf = 0;
    glGenBuffers(1, &buf);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, buf);
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)(bytes ? bytes : 4), count ? means : NULL,
                 GL_STATIC_DRAW);
    GLenum e = gl_take_error();
    if (e != GL_NO_ERROR) {
        glDeleteBuffers(1, &buf);
        return svo_error_set(err, SVO_ERR_LIMIT, "--lod: uploading %llu bytes of node means failed: %s",
                             (unsigned long long)bytes, gl_error_name(e));
    }
    if (r->means_ssbo)
        glDeleteBuffers(1, &r->means_ssbo);
    r->means_ssbo = buf;
    return SVO_OK;
}

/* The proxy texture: whether the GL could hold a dims texture, asked without its memory. */
static int proxy_holds(const int32_t dims[3], int half)
{
    gl_take_error();
    glTexImage3D(GL_PROXY_TEXTURE_3D, 0, half ? GL_R16F : GL_R32F, dims[0], dims[1], dims[2], 0, GL_RED,
                 half ? GL_HALF_FLOAT : GL_FLOAT, NULL);
    GLint width = 0;
    glGetTexLevelParameteriv(GL_PROXY_TEXTURE_3D, 0, GL_TEXTURE_WIDTH, &width);
    return gl_take_error() == GL_NO_ERROR && width != 0;
}

svo_status svo_gl_texture_check(svo_gl_renderer *r, const int32_t dims[3], int half, svo_error *err)
{
    for (int a = 0; a < 3; a++)
        if (dims[a] > r->max_3d_texture)
            return svo_error_set(err, SVO_ERR_LIMIT,
                                 "texture mode: %dx%dx%d voxels exceed this GL's "
                                 "GL_MAX_3D_TEXTURE_SIZE (%d on %s); try --mode octree",
                                 dims[0], dims[1], dims[2], r->max_3d_texture, r->device);
    if (!proxy_holds(dims, half)) {
        unsigned long long bytes = (unsigned long long)dims[0] * (unsigned long long)dims[1] *
                                   (unsigned long long)dims[2] * (half ? 2u : 4u);
        return svo_error_set(err, SVO_ERR_LIMIT,
                             "texture mode: %dx%dx%d voxels need a %s texture of %llu bytes, which "
                             "this GL (%s) cannot hold; try --mode octree%s",
                             dims[0], dims[1], dims[2], half ? "R16F" : "R32F", bytes, r->device,
                             !half && proxy_holds(dims, 1) ? " or --half" : "");
    }
    return SVO_OK;
}

svo_status svo_gl_upload_texture(svo_gl_renderer *r, const float *texels,
                                 const int32_t dims[3], int half, svo_error *err)
{
    svo_status st = svo_gl_texture_check(r, dims, half, err);
    if (st != SVO_OK)
        return st;
    size_t n = (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2];
    uint16_t *halves = NULL;
    if (half) {
        halves = malloc(n * sizeof *halves);
        if (!halves)
            return svo_error_set(err, SVO_ERR_NOMEM, "texture mode: no memory for R16F texels");
        for (size_t i = 0; i < n; i++)
            halves[i] = svo_view_float_to_half(texels[i]);
    }
    gl_take_error();
    if (!r->volume_tex)
        glGenTextures(1, &r->volume_tex);
    glBindTexture(GL_TEXTURE_3D, r->volume_tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    if (half)
        glTexImage3D(GL_TEXTURE_3D, 0, GL_R16F, dims[0], dims[1], dims[2], 0, GL_RED,
                     GL_HALF_FLOAT, halves);
    else
        glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, dims[0], dims[1], dims[2], 0, GL_RED, GL_FLOAT,
                     texels);
    free(halves);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
    GLenum e = gl_take_error();
    if (e != GL_NO_ERROR) {
        glDeleteTextures(1, &r->volume_tex);
        r->volume_tex = 0;
        return svo_error_set(err, SVO_ERR_LIMIT, "texture mode: a %dx%dx%d %s texture failed: %s",
                             dims[0], dims[1], dims[2], half ? "R16F" : "R32F", gl_error_name(e));
    }
    r->has_texture = 1;
    svo_gl_set_filter(r, 0);
    return SVO_OK;
}

void svo_gl_set_filter(svo_gl_renderer *r, int linear)
{
    if (!r->volume_tex)
        return;
    glBindTexture(GL_TEXTURE_3D, r->volume_tex);
    GLint f = linear ? GL_LINEAR : GL_NEAREST;
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, f);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, f);
}

svo_status svo_gl_begin_frame(svo_gl_renderer *r, const svo_scene *scene, svo_error *err)
{
    int v = variant_of(scene->lighting.x, scene->image.z, scene->lighting.z, scene->mode.x,
                       scene->mode.y, scene->shadow.z > 0.0f && r->means_ssbo);
    int scatter = scene->lighting.x == SVO_LIGHTING_SCATTER;
    unsigned key = scene->mode.x == SVO_MODE_TEXTURE ? 0 : svo_gl_chunk_defines(r, scatter, NULL, 0);
    if (r->programs[v] && r->program_key[v] != key) {
        glDeleteProgram(r->programs[v]);
        r->programs[v] = 0;
    }
    if (!r->programs[v]) {
        svo_status s = build_program(r, v, err);
        if (s != SVO_OK)
            return s;
    }
    glUseProgram(r->programs[v]);
    glBindBuffer(GL_UNIFORM_BUFFER, r->ubo);
    glBufferSubData(GL_UNIFORM_BUFFER, 0, sizeof *scene, scene);
    glBindBufferBase(GL_UNIFORM_BUFFER, 0, r->ubo);
    int octree = scene->mode.x == SVO_MODE_OCTREE && r->ssbo;
    svo_gl_bind_buffer(r, key, 0, octree ? r->ssbo : 0);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, SVO_MEANS_BINDING,
                     v >= SVO_GL_LOD_VARIANT ? r->means_ssbo : r->dummy_ssbo);
    glActiveTexture(GL_TEXTURE0);
    int texture = scene->mode.x == SVO_MODE_TEXTURE && r->volume_tex;
    glBindTexture(GL_TEXTURE_3D, texture ? r->volume_tex : r->dummy_tex);
    glBindImageTexture(0, r->color_tex, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
    glBindImageTexture(1, r->aux_tex, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA32F);
    glBindImageTexture(2, r->radiance_tex, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA32F);
    glUniform1i(1, r->want_radiance ? 1 : 0);
    int rect[4];
    svo_view_pixel_rect(scene, rect);
    glUniform4i(3, rect[0], rect[1], rect[2], rect[3]);
    r->scatter = scene->lighting.x == SVO_LIGHTING_SCATTER;
    r->passes = 0;
    if (r->scatter) {
        glBindImageTexture(3, r->state_tex[0], 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32F);
        glBindImageTexture(4, r->state_tex[1], 0, GL_FALSE, 0, GL_READ_WRITE, GL_RGBA32F);
        glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, r->pending_ssbo);
        /* The shadow cache (svo_gl_shadow_cache), or the dummies where there is none. */
        svo_gl_bind_buffer(r, key, 1, octree ? r->tlight_ssbo : 0);
        glActiveTexture(GL_TEXTURE1);
        glBindTexture(GL_TEXTURE_3D, r->tlight_tex ? r->tlight_tex : r->dummy_tex);
        glActiveTexture(GL_TEXTURE0);
    }
    return SVO_OK;
}

int svo_gl_tile_count(const svo_gl_renderer *r)
{
    int tx = (r->width + r->tile - 1) / r->tile;
    int ty = (r->height + r->tile - 1) / r->tile;
    return tx * ty;
}

void svo_gl_dispatch_tile(svo_gl_renderer *r, int k)
{
    int tx = (r->width + r->tile - 1) / r->tile;
    int x = (k % tx) * r->tile, y = (k / tx) * r->tile;
    int w = r->width - x < r->tile ? r->width - x : r->tile;
    int h = r->height - y < r->tile ? r->height - y : r->tile;
    glUniform2i(0, x, y);
    for (int pass = 0; pass < SVO_SCATTER_PASSES; pass++) {
        const GLuint none = 0;
        if (r->scatter) {
            glUniform1i(2, pass);
            glBindBuffer(GL_SHADER_STORAGE_BUFFER, r->pending_ssbo);
            glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, sizeof none, &none);
        }
        glDispatchCompute((GLuint)(w + 7) / 8, (GLuint)(h + 7) / 8, 1);
        r->passes++;
        if (!r->scatter)
            return;
        /* The state images and the count, as the next pass and the host read them. */
        glMemoryBarrier(GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
        GLuint pending = 0;
        glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, sizeof pending, &pending);
        if (pending == 0)
            return;
    }
}

svo_status svo_gl_read_frame(svo_gl_renderer *r, svo_view_frame *f, svo_error *err)
{
    if (f->width != r->width || f->height != r->height)
        return svo_error_set(err, SVO_ERR_ARG, "frame size does not match the renderer");
    glMemoryBarrier(GL_TEXTURE_UPDATE_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glBindTexture(GL_TEXTURE_2D, r->color_tex);
    glGetTexImage(GL_TEXTURE_2D, 0, GL_RGBA, GL_UNSIGNED_BYTE, f->rgba);
    glBindTexture(GL_TEXTURE_2D, r->aux_tex);
    glGetTexImage(GL_TEXTURE_2D, 0, GL_RGBA, GL_FLOAT, f->aux);
    if (f->radiance && r->want_radiance) {
        glBindTexture(GL_TEXTURE_2D, r->radiance_tex);
        glGetTexImage(GL_TEXTURE_2D, 0, GL_RGBA, GL_FLOAT, f->radiance);
    }
    GLenum e = gl_take_error();
    if (e != GL_NO_ERROR)
        return svo_error_set(err, SVO_ERR_ARG, "reading the frame back failed: %s",
                             gl_error_name(e));
    return SVO_OK;
}

void svo_gl_upload_frame(svo_gl_renderer *r, const svo_view_frame *f)
{
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glBindTexture(GL_TEXTURE_2D, r->color_tex);
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, f->width, f->height, GL_RGBA, GL_UNSIGNED_BYTE,
                    f->rgba);
}

void svo_gl_present(svo_gl_renderer *r, int fb_w, int fb_h)
{
    glMemoryBarrier(GL_FRAMEBUFFER_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, r->fbo);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    glViewport(0, 0, fb_w, fb_h);
    glClearColor(0.0f, 0.0f, 0.0f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    /* Image row 0 is the top: flip while blitting into GL's bottom-up framebuffer. */
    glBlitFramebuffer(0, 0, r->width, r->height, 0, fb_h, fb_w, 0, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
}

void svo_gl_renderer_destroy(svo_gl_renderer *r)
{
    for (int k = 0; k < SVO_GL_VARIANTS; k++)
        if (r->programs[k])
            glDeleteProgram(r->programs[k]);
    GLuint bufs[5] = {r->ubo, r->ssbo, r->dummy_ssbo, r->pending_ssbo, r->means_ssbo};
    glDeleteBuffers(5, bufs);
    GLuint texs[7] = {r->volume_tex, r->color_tex,    r->aux_tex,     r->dummy_tex,
                      r->radiance_tex, r->state_tex[0], r->state_tex[1]};
    glDeleteTextures(7, texs);
    if (r->fbo)
        glDeleteFramebuffers(1, &r->fbo);
    memset(r, 0, sizeof *r);
}
