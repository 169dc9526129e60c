/* svo_shared.h - the C/GLSL common subset that svo_traverse.h and svo_scene.h are written in.
 *
 *   GLSL:  #version 430
 *          #define SVO_GLSL 1
 *          ...declare u_scene (uniform block), svo_nodes[] (SSBO), u_volume (sampler3D)...
 *          #include "svo_scene.h"
 *   C:     #include "svo_scene.h"   // then call svo_render_pixel(&ctx, i, j)
 *
 * The same source compiles as GLSL 4.30 (compute shader) and as C11, the way PNanoVDB.h is
 * written: vector math goes through svo_* helpers that are macros over GLSL built-ins and
 * static inline functions in C; every function that reads the scene, the node array or the
 * 3D texture takes SVO_CTX_PARAM first (a pointer in C, nothing in GLSL, where those are
 * globals). Rules of the subset: no pointers, no recursion, fixed-size arrays, float
 * literals with an f suffix (GLSL 4.x accepts it; in C it keeps the arithmetic in float so
 * the CPU path rounds like the GPU), no infinities or NaNs on purpose (GLSL does not
 * promise IEEE semantics for them).
 */
#ifndef SVO_SHARED_H
#define SVO_SHARED_H

/* Rendering modes, traversals and compositing rules (svo_scene.mode.x / .y / .z). */
#define SVO_MODE_OCTREE 0
#define SVO_MODE_TEXTURE 1
#define SVO_TRAVERSAL_REVELLES 0
#define SVO_TRAVERSAL_HDDA 1
#define SVO_TRAVERSAL_LATTICE 2
#define SVO_TRAVERSAL_COUNT 3
#define SVO_TRAVERSAL_DEFAULT SVO_TRAVERSAL_LATTICE /* the fastest (tools/dev bench traversal) */
#define SVO_COMPOSITE_BEER 0
#define SVO_COMPOSITE_THESIS 1
/* Lighting (svo_scene.lighting.x): today's constant-colour smoke, or single scattering
 * (svo_light.h); the light (.y): a point at light.xyz, or at infinity toward light.xyz. */
#define SVO_LIGHTING_ABSORB 0
#define SVO_LIGHTING_SCATTER 1
/* scatter: with its shadow cache it costs 1.3-1.5x an absorb frame (docs/lighting.md). */
#define SVO_LIGHTING_DEFAULT SVO_LIGHTING_SCATTER
#define SVO_LIGHT_POINT 0
#define SVO_LIGHT_DIRECTIONAL 1
/* Shadows (svo_scene.image.z): none (T_light = 1), a shadow ray per sample, or T_light
 * read from the shadow cache (svo_shadow_cache.h; the cache buffer below). */
#define SVO_SHADOWS_OFF 0
#define SVO_SHADOWS_RAY 1
#define SVO_SHADOWS_CACHE 2
/* The smoke's shadow rays stop past this optical depth (T_light < 5e-18; svo_scene.shadow.y
 * unless --no-ray-stop): an error far below any colour's rounding. */
#define SVO_SHADOW_TAU_STOP 40.0
/* Work (node reads plus samples, svo_light.h) of one scatter pass (svo_scene.h) of a pixel. Why passes:
 * Mesa's llvmpipe ends every loop of a shader invocation once all its loops together have
 * run 65535 iterations (LP_MAX_TGSI_LOOP_ITERATIONS, shared by the 8 pixels of a SIMD
 * batch), and the shadow rays nested in the camera ray's traversal pass that on dense
 * smoke: the pixels came out cut short. A pass stops after the leaf that spends its
 * budget, and the next one (svo-view dispatches them until every pixel is done; the C
 * build loops) goes on from there, so 8 pixels' budgets plus a shadow ray stay below. */
#define SVO_SCATTER_BUDGET 4096
/* Passes a pixel may take (each integrates at least one segment). */
#define SVO_SCATTER_PASSES 65536

/* A node buffer or cache buffer larger than one shader storage block is bound as up to
 * SVO_MAX_CHUNKS blocks (shaders/svo_chunks.h): chunk k at these bindings. */
#define SVO_MAX_CHUNKS 7
#define SVO_NODE_CHUNK_BINDING(k) ((k) == 0 ? 0 : 4 + (k))
#define SVO_TLIGHT_CHUNK_BINDING(k) ((k) == 0 ? 2 : 10 + (k))
/* --lod's node means (SSBO binding 3, programs built with SVO_LOD; svo_cpu_ctx.means). */
#define SVO_MEANS_BINDING 3

/* Deepest tree the traversal's fixed stack holds (= SVO_MAX_DEPTH of svo_common.h). */
#define SVO_STACK_DEPTH 16

/* A finite stand-in for infinity: t-values of an axis the ray is parallel to. */
#define SVO_BIG 1.0e30f

#ifdef SVO_GLSL

#define SVO_INLINE
#define svo_vec3 vec3
#define svo_vec4 vec4
#define svo_ivec4 ivec4
#define SVO_STRUCT_BEGIN(name) struct name {
#define SVO_STRUCT_END(name) };
#define SVO_CTX_PARAM
#define SVO_CTX
#define SVO_SCENE u_scene
#define SVO_NODE(i) svo_nodes[(i)]
/* Ints bound (the array and its occupancy block); svo_chunks.h redefines these three, and
 * the cache buffer's below, for a buffer bound in chunks. */
#define SVO_NODE_LENGTH int(svo_nodes.length())
/* Ints the traversal may read: the scene's count, and never more than the bound buffer. */
#define SVO_NODE_COUNT min(u_scene.image.w, SVO_NODE_LENGTH)
/* Normalized texture coordinates of the data box; the sampler holds the filter mode. */
#define SVO_TEX3(u, v, w) textureLod(u_volume, vec3((u), (v), (w)), 0.0).r
/* The shadow cache (see "The cache buffer" below): slot i's T_light (1 past the buffer),
 * and the T_light texture at normalized coordinates of its own box (svo_scene.tlight_box). */
#define SVO_TLIGHT(i) ((i) >= 0 && (i) < int(svo_tlight.length()) ? svo_tlight[(i)] : 1.0)
#define SVO_TLIGHT_LENGTH int(svo_tlight.length())
#define SVO_TLIGHT_STORE(i, v) svo_tlight[(i)] = (v)
#define SVO_TEX3_TLIGHT(u, v, w) textureLod(u_tlight, vec3((u), (v), (w)), 0.0).r

#define svo_v3(x, y, z) vec3((x), (y), (z))
#define svo_xyz(v) ((v).xyz)
#define svo_add(a, b) ((a) + (b))
#define svo_sub(a, b) ((a) - (b))
#define svo_scale(a, s) ((a) * (s))
#define svo_madd(a, b, s) ((a) + (b) * (s))
#define svo_dot(a, b) dot((a), (b))
#define svo_length(a) length(a)
#define svo_normalize(a) normalize(a)
#define svo_mix3(a, b, s) mix((a), (b), (s))
#define svo_minf(a, b) min((a), (b))
#define svo_maxf(a, b) max((a), (b))
#define svo_absf(a) abs(a)
#define svo_floorf(a) floor(a)
#define svo_expf(a) exp(a)
#define svo_powf(a, b) pow((a), (b))
#define svo_sqrtf(a) sqrt(a)
#define svo_itof(i) float(i)
#define svo_ftoi(x) int(x)
#define SVO_PRECISE precise
/* a * b + c with the product exact, as C's fmaf: GLSL's fma may round its product (Mesa
 * lowers it to a multiply and an add, even where precise), so the product is split into
 * 12-bit halves (Veltkamp) whose partial products are exact (Dekker); precise keeps the
 * compiler from simplifying the split away. Error: a few ulps of the result. */
float svo_fmaf(float a, float b, float c)
{
    precise float ca = 4097.0 * a;
    precise float ah = ca - (ca - a);
    precise float al = a - ah;
    precise float cb = 4097.0 * b;
    precise float bh = cb - (cb - b);
    precise float bl = b - bh;
    precise float hi = ah * bh;
    precise float mid = ah * bl + al * bh;
    precise float s = c + hi;
    precise float r = (s + mid) + al * bl;
    return r;
}

#else /* C */

#include <math.h>
#include <stdint.h>

#define SVO_INLINE static inline
#define SVO_STRUCT_BEGIN(name) typedef struct name {
#define SVO_STRUCT_END(name) } name;
#define SVO_CTX_PARAM const svo_cpu_ctx *ctx,
#define SVO_CTX ctx,
#define SVO_SCENE (ctx->scene)
#define SVO_NODE(i) (ctx->nodes[(i)])
#define SVO_NODE_COUNT (ctx->scene.image.w)
#ifndef SVO_TEX3
#define SVO_TEX3(u, v, w) svo_cpu_tex_fetch(ctx, (u), (v), (w))
#endif
#define SVO_TLIGHT(i) svo_cpu_tlight(ctx, (i))
#define SVO_TEX3_TLIGHT(u, v, w) \
    svo_cpu_sample3(ctx->tlight, ctx->tlight_dims, ctx->tex_linear, (u), (v), (w))

typedef struct svo_vec3 { float x, y, z; } svo_vec3;
typedef struct svo_vec4 { float x, y, z, w; } svo_vec4;
typedef struct svo_ivec4 { int32_t x, y, z, w; } svo_ivec4;

SVO_INLINE svo_vec3 svo_v3(float x, float y, float z)
{
    svo_vec3 r;
    r.x = x;
    r.y = y;
    r.z = z;
    return r;
}
SVO_INLINE svo_vec3 svo_xyz(svo_vec4 v) { return svo_v3(v.x, v.y, v.z); }
SVO_INLINE svo_vec3 svo_add(svo_vec3 a, svo_vec3 b) { return svo_v3(a.x + b.x, a.y + b.y, a.z + b.z); }
SVO_INLINE svo_vec3 svo_sub(svo_vec3 a, svo_vec3 b) { return svo_v3(a.x - b.x, a.y - b.y, a.z - b.z); }
SVO_INLINE svo_vec3 svo_scale(svo_vec3 a, float s) { return svo_v3(a.x * s, a.y * s, a.z * s); }
SVO_INLINE svo_vec3 svo_madd(svo_vec3 a, svo_vec3 b, float s)
{
    return svo_v3(a.x + b.x * s, a.y + b.y * s, a.z + b.z * s);
}
SVO_INLINE float svo_dot(svo_vec3 a, svo_vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
SVO_INLINE float svo_length(svo_vec3 a) { return sqrtf(svo_dot(a, a)); }
SVO_INLINE svo_vec3 svo_normalize(svo_vec3 a) { return svo_scale(a, 1.0f / svo_length(a)); }
SVO_INLINE svo_vec3 svo_mix3(svo_vec3 a, svo_vec3 b, float s)
{
    return svo_v3(a.x + (b.x - a.x) * s, a.y + (b.y - a.y) * s, a.z + (b.z - a.z) * s);
}
/* GLSL's definitions (min(x, y) = y < x ? y : x), not fminf's NaN rules. */
SVO_INLINE float svo_minf(float a, float b) { return b < a ? b : a; }
SVO_INLINE float svo_maxf(float a, float b) { return a < b ? b : a; }
SVO_INLINE float svo_absf(float a) { return fabsf(a); }
SVO_INLINE float svo_floorf(float a) { return floorf(a); }
SVO_INLINE float svo_expf(float a) { return expf(a); }
SVO_INLINE float svo_powf(float a, float b) { return powf(a, b); }
SVO_INLINE float svo_sqrtf(float a) { return sqrtf(a); }
SVO_INLINE float svo_itof(int i) { return (float)i; }
SVO_INLINE int svo_ftoi(float x) { return (int)x; }
SVO_INLINE float svo_fmaf(float a, float b, float c) { return fmaf(a, b, c); }
#define SVO_PRECISE

#endif

/* Everything a frame needs, as one std140 uniform block in GLSL (all members are vec4 or
 * ivec4, so the C struct has the same layout with no padding rules to mirror).
 *
 * Two spaces. Scene positions (the platform, the light, the camera's rays) are relative
 * to the eye, which is the origin: a float then resolves what lies near the camera, however
 * far both are from the scene's origin. The volume is traversed in its lattice space: the
 * voxel (i, j, k) of the data is the unit cube [i, i+1) x [j, j+1) x [k, k+1), shifted by
 * an integer anchor near the eye (computed on the host in double) so that data_min,
 * data_max and root_max are small exact integers and a ray's origin keeps its fraction of
 * a voxel. A scene direction d maps to lat_x/y/z.xyz . d (not renormalized), so the ray
 * parameter t is the scene distance in both spaces and a leaf's t-span is its scene chord.
 * See runtime/view_scene.h for how the host fills it. */
SVO_STRUCT_BEGIN(svo_scene)
    svo_vec4 lat_x;      /* xyz: row 0 of the scene-to-lattice linear map; w: the eye's */
    svo_vec4 lat_y;      /*      lattice x (y, z) relative to the anchor */
    svo_vec4 lat_z;
    svo_vec4 cam_right;  /* xyz: unit right vector; w: tan(fov_y / 2) * width / height */
    svo_vec4 cam_up;     /* xyz: unit up vector;    w: tan(fov_y / 2) */
    svo_vec4 cam_fwd;    /* xyz: unit view direction; w: far distance of sphere tracing */
    svo_vec4 lat_fwd;    /* xyz: cam_fwd, cam_right and cam_up mapped to lattice space (in */
    svo_vec4 lat_right;  /*      double on the host), so a pixel's lattice direction takes */
    svo_vec4 lat_up;     /*      two roundings, not a normalize and a matrix product */
    svo_vec4 data_min;   /* xyz: lattice box of the data's cells, relative to the anchor */
    svo_vec4 data_max;
    svo_vec4 root_max;   /* xyz: far corner of the octree's root (its near corner is data_min) */
    svo_vec4 cell;       /* xyz: one voxel's edge per axis (1 in lattice space; the tests'
                            own scenes use others); w: sigma_scale * value_scale */
    svo_vec4 platform_c; /* xyz: the platform's centre (eye-relative); w: 1 for the volume
                            alone over the background (--volume-only: no platform) */
    svo_vec4 platform_h; /* xyz: the platform's half extents */
    svo_vec4 light;      /* xyz: point light position (eye-relative), or the direction
                            toward a directional light (lighting.y) */
    svo_vec4 params;     /* x: sigma_scale, y: texture step, z: tau at which rays stop,
                            w: hit threshold EPSILON (a hit is sdf < EPSILON * t) */
    svo_vec4 background; /* rgb */
    svo_vec4 smoke;      /* rgb: the smoke's colour (absorb) */
    svo_vec4 albedo;     /* rgb: the platform's diffuse colour; w: specular weight */
    svo_ivec4 mode;      /* x: SVO_MODE_*, y: SVO_TRAVERSAL_*, z: SVO_COMPOSITE_*, w: depth */
    svo_ivec4 image;     /* x, y: width, height; z: SVO_SHADOWS_*; w: ints in the node
                            array (the traversal reads no slot at or past it) */
    svo_ivec4 lighting;  /* x: SVO_LIGHTING_*, y: SVO_LIGHT_* (directional: light.xyz is
                            the unit scene direction toward the light); z: 1 when the
                            octree's shadow cache has split leaves (svo-view then runs the
                            program that reads them); w: 0 */
    svo_vec4 light_color; /* rgb: the light's colour (scatter); w: the phase's g */
    svo_vec4 ambient;    /* rgb: the unshadowed sky term (scatter); w: the smoke's albedo */
    svo_vec4 shadow;     /* x: texture mode's shadow-ray step; y: tau at which the smoke's
                            shadow rays stop; z: --lod's K (0: off): a ray integrates a
                            node whole, at its mean, when the node's edge in voxels is
                            below K times its distance from the eye (svo_traverse.h); w: 0 */
    svo_vec4 to_scene_x; /* xyz: row 0 of the lattice-to-scene linear map (the inverse of */
    svo_vec4 to_scene_y; /*      lat_x/y/z's); the shadow cache's point light measures its */
    svo_vec4 to_scene_z; /*      distances with it; w: 0 */
    svo_vec4 lat_light;  /* xyz: the point light in lattice space, relative to the anchor */
    svo_vec4 tlight_box; /* texture mode's T_light texture: xyz: 1 / its lattice extent per
                            axis (it starts at data_min); w: its texel's edge in voxels */
SVO_STRUCT_END(svo_scene)

/* The node buffer (SSBO binding 0; svo_cpu_ctx.nodes and .masks in C): the packed array
 * (formats/svo_packed.h), int_count = svo_scene.image.w ints, then its occupancy block, which
 * the lattice traversal reads to skip empty children without reading them. The block holds
 * one byte per group of 8 slots (group g is slots 8 g .. 8 g + 7, g < int_count / 8), bit k
 * set when slot 8 g + k is not 0; byte g is bits 8 (g % 4) .. 8 (g % 4) + 7 of the buffer's
 * int int_count + g / 4 (the bytes in order on a little-endian host), and the block is zero
 * padded to whole ints: svo_node_mask_bytes(int_count) bytes, svo_node_buffer_bytes(int_count)
 * in all. A buffer that ends before the block reads every group as occupied. A buffer
 * larger than GL_MAX_SHADER_STORAGE_BLOCK_SIZE is bound in chunks (svo_chunks.h). */

/* The cache buffer (SSBO binding 2; svo_cpu_ctx.tlight in C), read with --shadows cache in
 * octree mode: one float per slot of the packed array (int_count floats), then a side
 * table. Float s >= 0 is the T_light of the leaf at slot s, so that a camera ray reads
 * cache[s] where it reads the leaf's value. A coarse leaf may be split instead (its cube
 * larger than the cache's grain: shadow_cache.h): float s is then -(e + 1), and the side
 * table at int_count + e holds log2 of the leaf's edge in voxels (L), log2 of the split
 * per axis (N), then 2^(3N) optical depths toward the light at the centres of sub-cubes
 * (i, j, k) of edge 2^(L - N) voxels (i along x), at e + 2 + (i 2^N + j) 2^N + k: the
 * segment's midpoint blends them (svo_tlight_leaf). Slots that
 * are not leaves hold what the rebuild left there (a parent at the cache's level holds the
 * value its leaves copy) and are never read by a camera ray. A float past the buffer reads
 * 1. Texture mode's cache is a second 3D texture instead
 * (sampler unit 1, svo_cpu_ctx.tlight with tlight_dims), over the box that starts at
 * data_min and spans 1 / tlight_box.xyz voxels, filtered as the density is. How both are
 * filled: svo_shadow_cache.h. */

#ifndef SVO_GLSL
#include <stddef.h>

/* What the C build reads in place of the GPU's uniform block, SSBOs and 3D textures. */
typedef struct svo_cpu_ctx {
    svo_scene scene;
    const int32_t *nodes;   /* the packed array (octree mode) */
    const uint8_t *masks;   /* optional: the occupancy block (svo_node_mask_fill); NULL:
                               each byte derived from the slots when read */
    const float *texels;    /* dims[0]*dims[1]*dims[2] densities, x fastest (texture mode) */
    int32_t tex_dims[3];
    int tex_linear;         /* 0: GL_NEAREST, 1: GL_LINEAR, both with GL_CLAMP_TO_EDGE */
    const float *tlight;    /* --shadows cache: octree mode, the cache buffer (tlight_count
                               floats); texture mode, the T_light texels (tlight_dims, x
                               fastest); NULL: T_light reads 1 */
    size_t tlight_count;
    int32_t tlight_dims[3];
    const float *means;     /* --lod: the node means (svo_node_means_fill), mean_count floats */
    size_t mean_count;
} svo_cpu_ctx;

/* Bytes of the occupancy block of an array of int_count ints, and of the whole buffer. */
SVO_INLINE size_t svo_node_mask_bytes(size_t int_count) { return (int_count / 8 + 3) / 4 * 4; }
SVO_INLINE size_t svo_node_buffer_bytes(size_t int_count)
{
    return int_count * 4 + svo_node_mask_bytes(int_count);
}

/* Writes the occupancy block of nodes[0 .. int_count) into masks[0 ..
 * svo_node_mask_bytes(int_count)), padding included. */
SVO_INLINE void svo_node_mask_fill(const int32_t *nodes, size_t int_count, uint8_t *masks)
{
    size_t groups = int_count / 8;
    size_t bytes = svo_node_mask_bytes(int_count);
    for (size_t g = 0; g < bytes; g++) {
        unsigned bits = 0;
        for (unsigned k = 0; k < 8 && g < groups; k++)
            bits |= (unsigned)(nodes[8 * g + k] != 0) << k;
        masks[g] = (uint8_t)bits;
    }
}

/* The node means that --lod integrates (shader storage block 3 on the GPU): float g is the
 * mean density, in the array's leaf units (-v of a leaf v), over the whole cube of the node
 * whose children are group g (slots 8 g .. 8 g + 7), empty space counting 0; int_count / 8
 * floats, in the order of the groups. A child group always lies after its parent's slot
 * (svo_packed_validate), so one pass from the last group back fills them all; a slot that
 * breaks that rule counts as empty. */
SVO_INLINE size_t svo_node_mean_count(size_t int_count) { return int_count / 8; }
SVO_INLINE void svo_node_means_fill(const int32_t *nodes, size_t int_count, float *means)
{
    size_t groups = int_count / 8;
    for (size_t g = groups; g-- > 0;) {
        double sum = 0.0;
        for (unsigned k = 0; k < 8; k++) {
            int32_t v = nodes[8 * g + k];
            if (v < 0)
                sum -= (double)v;
            else if (v > 0 && (size_t)v / 8 > g && (size_t)v / 8 < groups)
                sum += (double)means[(size_t)v / 8];
        }
        means[g] = (float)(sum / 8.0);
    }
}

/* GL's sampling of a 3D texture with GL_CLAMP_TO_EDGE: nearest takes texel floor(u * N);
 * linear blends the 8 texels around u * N - 0.5 with clamped indices. */
SVO_INLINE float svo_cpu_texel3(const float *texels, const int32_t dims[3], int x, int y, int z)
{
    int nx = dims[0], ny = dims[1], nz = dims[2];
    x = x < 0 ? 0 : (x >= nx ? nx - 1 : x);
    y = y < 0 ? 0 : (y >= ny ? ny - 1 : y);
    z = z < 0 ? 0 : (z >= nz ? nz - 1 : z);
    return texels[((size_t)z * (size_t)ny + (size_t)y) * (size_t)nx + (size_t)x];
}

SVO_INLINE float svo_cpu_texel(const svo_cpu_ctx *ctx, int x, int y, int z)
{
    return svo_cpu_texel3(ctx->texels, ctx->tex_dims, x, y, z);
}

/* texture(sampler, (u, v, w)).r of a texture of dims texels (x fastest), nearest or
 * linear; 0 without texels. */
SVO_INLINE float svo_cpu_sample3(const float *t, const int32_t dims[3], int linear, float u,
                                 float v, float w)
{
    if (!t)
        return 0.0f;
    float fx = u * (float)dims[0];
    float fy = v * (float)dims[1];
    float fz = w * (float)dims[2];
    if (!linear)
        return svo_cpu_texel3(t, dims, (int)floorf(fx), (int)floorf(fy), (int)floorf(fz));
    fx -= 0.5f;
    fy -= 0.5f;
    fz -= 0.5f;
    float bx = floorf(fx), by = floorf(fy), bz = floorf(fz);
    float ax = fx - bx, ay = fy - by, az = fz - bz;
    int x = (int)bx, y = (int)by, z = (int)bz;
    float c00 = svo_cpu_texel3(t, dims, x, y, z) * (1.0f - ax) + svo_cpu_texel3(t, dims, x + 1, y, z) * ax;
    float c10 = svo_cpu_texel3(t, dims, x, y + 1, z) * (1.0f - ax) +
                svo_cpu_texel3(t, dims, x + 1, y + 1, z) * ax;
    float c01 = svo_cpu_texel3(t, dims, x, y, z + 1) * (1.0f - ax) +
                svo_cpu_texel3(t, dims, x + 1, y, z + 1) * ax;
    float c11 = svo_cpu_texel3(t, dims, x, y + 1, z + 1) * (1.0f - ax) +
                svo_cpu_texel3(t, dims, x + 1, y + 1, z + 1) * ax;
    float c0 = c00 * (1.0f - ay) + c10 * ay;
    float c1 = c01 * (1.0f - ay) + c11 * ay;
    return c0 * (1.0f - az) + c1 * az;
}

/* The C stand-in for texture(u_volume, (u, v, w)).r; 0 without texels. A program with a
 * texture of its own defines SVO_TEX3(u, v, w) before including these headers instead. */
SVO_INLINE float svo_cpu_tex_fetch(const svo_cpu_ctx *ctx, float u, float v, float w)
{
    return svo_cpu_sample3(ctx->texels, ctx->tex_dims, ctx->tex_linear, u, v, w);
}

/* The cache buffer's float i (1 without a cache or past it). */
SVO_INLINE float svo_cpu_tlight(const svo_cpu_ctx *ctx, int i)
{
    return ctx->tlight && i >= 0 && (size_t)i < ctx->tlight_count ? ctx->tlight[i] : 1.0f;
}
#endif

#endif
