/* bench_pnanovdb: the GLSL peer of tools/bench/bench.sh peers. PNanoVDB.h's HDDA (pnanovdb_hdda_*)
 * in a GLSL 4.50 compute shader renders the optical depth of svo-view --volume-only's
 * primary rays through the NanoVDB grid of a .vdb, headless (runtime/gl_context.c: Mesa's
 * llvmpipe here), timed like svo-view --stats: the frame's tiles dispatched, then glFinish.
 *
 *   bench_pnanovdb smoke.vdb --eye 60,40,90 --target 0,0,0 --size 512x384 \
 *       --sigma-scale 0.01 --frames 3 --optical-depth tau.pfm --stats s.json
 *
 * The shader is our own small main() over the system's PNanoVDB.h, read at run time from
 * --pnanovdb PATH (default: the header CMake found, SVO_PNANOVDB_HEADER) with PNANOVDB_GLSL
 * defined: its text is never part of this repository. The grid buffer goes whole into
 * SSBO 0 (pnanovdb_buf_data). Per pixel: svo-view's camera ray in float (svo_scene.h's
 * svo_camera_ray), mapped to the grid's index space (+0.5, so voxel c is the HDDA's cell
 * [c, c + 1)), clipped to the active box, then the loop of svo_nanovdb.cpp's integrate():
 * the cell's dim asked at the middle of its chord, pnanovdb_hdda_update while it differs
 * (down any number of levels, up once per step), value times chord for active voxels and tiles, pnanovdb_hdda_step.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <epoxy/gl.h>

#include "gl_context.h"
#include "svo_nanovdb.h"

#ifndef SVO_PNANOVDB_HEADER
#define SVO_PNANOVDB_HEADER "/usr/include/nanovdb/PNanoVDB.h"
#endif

#define TILE 128

static const char shader_prologue[] =
    "#version 450\n"
    "#define PNANOVDB_GLSL\n"
    "layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;\n"
    "layout(std430, binding = 0) readonly buffer pnanovdb_block { uint pnanovdb_buf_data[]; };\n"
    "#line 1 1\n";

static const char shader_main[] =
    "#line 1 2\n"
    "layout(r32f, binding = 0) writeonly uniform image2D u_tau;\n"
    "layout(location = 0) uniform ivec2 u_tile;\n"
    "layout(location = 1) uniform ivec2 u_size;\n"
    "layout(location = 2) uniform vec3 u_eye;      // shifted index space\n"
    "layout(location = 3) uniform mat3 u_to_index; // world direction -> index direction\n"
    "layout(location = 6) uniform vec3 u_fwd;\n"
    "layout(location = 7) uniform vec3 u_right;\n"
    "layout(location = 8) uniform vec3 u_up;\n"
    "layout(location = 9) uniform vec2 u_tan;      // tan(fov/2) W/H, tan(fov/2)\n"
    "layout(location = 10) uniform vec2 u_sigma;   // sigma, stop (before sigma; 3e38: none)\n"
    "layout(location = 11) uniform vec3 u_lo;      // active box, shifted index space\n"
    "layout(location = 12) uniform vec3 u_hi;\n"
    "\n"
    "bool clip_box(vec3 o, vec3 d, out float t0, out float t1)\n"
    "{\n"
    "    t0 = 0.0;\n"
    "    t1 = 3.0e38;\n"
    "    for (int a = 0; a < 3; a++) {\n"
    "        if (d[a] == 0.0) {\n"
    "            if (o[a] < u_lo[a] || o[a] >= u_hi[a]) return false;\n"
    "            continue;\n"
    "        }\n"
    "        float ta = (u_lo[a] - o[a]) / d[a], tb = (u_hi[a] - o[a]) / d[a];\n"
    "        t0 = max(t0, min(ta, tb));\n"
    "        t1 = min(t1, max(ta, tb));\n"
    "    }\n"
    "    return t0 < t1;\n"
    "}\n"
    "\n"
    "void main()\n"
    "{\n"
    "    ivec2 p = ivec2(gl_GlobalInvocationID.xy) + u_tile;\n"
    "    if (p.x >= u_size.x || p.y >= u_size.y) return;\n"
    "    float sx = float(2 * p.x + 1 - u_size.x) / float(u_size.x) * u_tan.x;\n"
    "    float sy = float(u_size.y - 2 * p.y - 1) / float(u_size.y) * u_tan.y;\n"
    "    vec3 dw = normalize(u_fwd + (u_right * sx + u_up * sy));\n"
    "    vec3 o = u_eye;\n"
    "    vec3 d = u_to_index * dw;\n"
    "    float tau = 0.0, t0, t1;\n"
    "    if (clip_box(o, d, t0, t1)) {\n"
    "        pnanovdb_buf_t buf;\n"
    "        pnanovdb_grid_handle_t grid;\n"
    "        grid.address = pnanovdb_address_null();\n"
    "        pnanovdb_root_handle_t root = pnanovdb_tree_get_root(buf, pnanovdb_grid_get_tree(buf, grid));\n"
    "        pnanovdb_readaccessor_t acc;\n"
    "        pnanovdb_readaccessor_init(acc, root);\n"
    "        pnanovdb_vec3_t start = pnanovdb_hdda_ray_start(o, t0, d);\n"
    "        pnanovdb_coord_t ijk = pnanovdb_hdda_pos_to_ijk(start);\n"
    "        int dim = int(pnanovdb_readaccessor_get_dim(PNANOVDB_GRID_TYPE_FLOAT, buf, acc, ijk));\n"
    "        pnanovdb_hdda_t hdda;\n"
    "        pnanovdb_hdda_init(hdda, o, t0, d, t1, dim);\n"
    "        bool raised = false;\n"
    "        for (int guard = 0; guard < 16777216; guard++) {\n"
    "            float ta = hdda.tmin;\n"
    "            float tn = min(min(hdda.next.x, hdda.next.y), min(hdda.next.z, t1));\n"
    "            pnanovdb_vec3_t mid = pnanovdb_hdda_ray_start(o, 0.5 * (ta + tn), d);\n"
    "            ijk = pnanovdb_hdda_pos_to_ijk(mid);\n"
    "            dim = int(pnanovdb_readaccessor_get_dim(PNANOVDB_GRID_TYPE_FLOAT, buf, acc, ijk));\n"
    "            if (dim < hdda.dim || (dim > hdda.dim && !raised)) {\n"
    "                raised = raised || dim > hdda.dim;\n"
    "                pnanovdb_hdda_update(hdda, o, d, dim);\n"
    "                continue;\n"
    "            }\n"
    "            raised = false;\n"
    "            float v = 0.0;\n"
    "            if (pnanovdb_readaccessor_is_active(PNANOVDB_GRID_TYPE_FLOAT, buf, acc, ijk))\n"
    "                v = pnanovdb_read_float(buf, pnanovdb_readaccessor_get_value_address(PNANOVDB_GRID_TYPE_FLOAT, buf, acc, ijk));\n"
    "            bool more = pnanovdb_hdda_step(hdda);\n"
    "            float tb = min(hdda.tmin, t1);\n"
    "            if (v > 0.0 && tb > ta) {\n"
    "                tau += v * (tb - ta);\n"
    "                if (tau > u_sigma.y) break;\n"
    "            }\n"
    "            if (!more) break;\n"
    "        }\n"
    "    }\n"
    "    imageStore(u_tau, p, vec4(u_sigma.x * tau, 0.0, 0.0, 0.0));\n"
    "}\n";

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e3 * (double)ts.tv_sec + 1e-6 * (double)ts.tv_nsec;
}

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *buf = NULL;
    if (fseek(f, 0, SEEK_END) == 0) {
        long n = ftell(f);
        if (n > 0 && fseek(f, 0, SEEK_SET) == 0 && (buf = malloc((size_t)n + 1)) != NULL) {
            if (fread(buf, 1, (size_t)n, f) != (size_t)n) {
                free(buf);
                buf = NULL;
            } else {
                buf[n] = 0;
            }
        }
    }
    fclose(f);
    return buf;
}

static GLuint build_program(const char *header_path, svo_error *err)
{
    char *header = read_text(header_path);
    if (!header) {
        svo_error_set(err, SVO_ERR_IO, "%s: cannot read PNanoVDB.h (install libnanovdb-dev, or "
                      "give --pnanovdb PATH)", header_path);
        return 0;
    }
    const char *srcs[3] = {shader_prologue, header, shader_main};
    /* The compiler's messages read "K:LINE": file 1 is the header, 2 our main. */
    char what[160];
    snprintf(what, sizeof what, "the PNanoVDB shader (file 1 is %s, 2 ours)", header_path);
    GLuint prog = 0;
    svo_gl_compute_program(srcs, NULL, 3, what, NULL, 0, &prog, err);
    free(header);
    return prog;
}

/* The camera and the map, in double here, handed to the shader as floats (as svo-view
 * hands it its scene). */
static void set_uniforms(GLuint prog, const svo_nanovdb_info *info, const svo_peer_view *v,
                         const svo_nanovdb_render_options *render)
{
    /* Eye: B eye + u + 0.5 (voxel c is the cell [c, c + 1)). */
    const double *m = info->world_to_index;
    float eye[3], to_index[9], lo[3], hi[3];
    for (int r = 0; r < 3; r++) {
        eye[r] = (float)(m[4 * r] * v->eye[0] + m[4 * r + 1] * v->eye[1] +
                         m[4 * r + 2] * v->eye[2] + m[4 * r + 3] + 0.5);
        for (int c = 0; c < 3; c++)
            to_index[3 * c + r] = (float)m[4 * r + c]; /* column-major */
        lo[r] = (float)info->bbox_min[r];
        hi[r] = (float)info->bbox_max[r] + 1.0f;
    }
    double sigma = render->sigma_scale;
    float stop = render->tau_stop > 0.0 ? (float)(render->tau_stop / sigma) : 3.0e38f;
    glUseProgram(prog);
    glUniform2i(1, v->width, v->height);
    glUniform3fv(2, 1, eye);
    glUniformMatrix3fv(3, 1, GL_FALSE, to_index);
    glUniform3f(6, (float)v->fwd[0], (float)v->fwd[1], (float)v->fwd[2]);
    glUniform3f(7, (float)v->right[0], (float)v->right[1], (float)v->right[2]);
    glUniform3f(8, (float)v->up[0], (float)v->up[1], (float)v->up[2]);
    glUniform2f(9, (float)v->tan_x, (float)v->tan_y);
    glUniform2f(10, (float)sigma, stop);
    glUniform3fv(11, 1, lo);
    glUniform3fv(12, 1, hi);
}

/* One warm-up frame, then frames timed frames into ms: the tiles, then glFinish. */
static void render_frames(const svo_peer_view *v, int frames, double *ms)
{
    int tx = (v->width + TILE - 1) / TILE, ty = (v->height + TILE - 1) / TILE;
    for (int k = 0; k < 1 + frames; k++) {
        double t0 = now_ms();
        for (int t = 0; t < tx * ty; t++) {
            int x = (t % tx) * TILE, y = (t / tx) * TILE;
            int w = v->width - x < TILE ? v->width - x : TILE;
            int h = v->height - y < TILE ? v->height - y : TILE;
            glUniform2i(0, x, y);
            glDispatchCompute((GLuint)(w + 7) / 8, (GLuint)(h + 7) / 8, 1);
        }
        glFinish();
        if (k > 0)
            ms[k - 1] = now_ms() - t0;
    }
}

int main(int argc, char **argv)
{
    const char *tool = "bench_pnanovdb";
    svo_peer_args a;
    int rc = svo_peer_parse_args(tool, "  --pnanovdb PATH        PNanoVDB.h to compile (default " SVO_PNANOVDB_HEADER ")\n"
                                 "(--threads does nothing here: the GL's driver decides.)\n",
                                 argc, argv, &a);
    if (rc >= 0)
        return rc;
    const char *header = a.shader_header ? a.shader_header : SVO_PNANOVDB_HEADER;
    svo_error err = {0};
    svo_nanovdb_grid *g = NULL;
    svo_peer_view v;
    svo_gl_context gc;
    memset(&gc, 0, sizeof gc);
    if (svo_peer_view_make(&a.camera, &v, &err) != SVO_OK ||
        svo_nanovdb_load(a.path, a.grid, &g, &err) != SVO_OK ||
        svo_gl_context_headless(&gc, NULL, &err) != SVO_OK) {
        fprintf(stderr, "%s: %s\n", tool, err.message);
        svo_nanovdb_free(g);
        return 1;
    }
    const char *renderer = (const char *)glGetString(GL_RENDERER);
    if (epoxy_gl_version() < 45) {
        fprintf(stderr, "%s: GLSL 4.50 needs OpenGL 4.5; %s gives %d.%d\n", tool,
                renderer ? renderer : "this GL", epoxy_gl_version() / 10, epoxy_gl_version() % 10);
        return 1;
    }
    GLuint prog = build_program(header, &err);
    if (!prog) {
        fprintf(stderr, "%s: %s\n", tool, err.message);
        return 1;
    }
    svo_nanovdb_info info;
    svo_nanovdb_get_info(g, &info);
    size_t bytes = 0;
    const void *data = svo_nanovdb_buffer(g, &bytes);
    GLint64 max_ssbo = 0;
    glGetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &max_ssbo);
    if ((GLint64)bytes > max_ssbo) {
        fprintf(stderr, "%s: the NanoVDB grid is %zu bytes, more than this GL's SSBO limit %lld\n",
                tool, bytes, (long long)max_ssbo);
        return 1;
    }
    GLuint ssbo, tex;
    glGenBuffers(1, &ssbo);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, ssbo);
    glBufferData(GL_SHADER_STORAGE_BUFFER, (GLsizeiptr)bytes, data, GL_STATIC_DRAW);
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_2D, tex);
    glTexStorage2D(GL_TEXTURE_2D, 1, GL_R32F, v.width, v.height);

    set_uniforms(prog, &info, &v, &a.render);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, ssbo);
    glBindImageTexture(0, tex, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_R32F);
    GLenum e = glGetError();
    if (e != GL_NO_ERROR) {
        fprintf(stderr, "%s: GL setup failed (0x%x)\n", tool, e);
        return 1;
    }

    double *ms = calloc((size_t)a.frames, sizeof *ms);
    svo_view_frame frame;
    if (!ms || svo_view_frame_alloc(&frame, v.width, v.height, &err) != SVO_OK) {
        fprintf(stderr, "%s: %s\n", tool, ms ? err.message : "no memory");
        return 1;
    }
    render_frames(&v, a.frames, ms);
    glMemoryBarrier(GL_TEXTURE_UPDATE_BARRIER_BIT);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glBindTexture(GL_TEXTURE_2D, tex);
    glGetTexImage(GL_TEXTURE_2D, 0, GL_RGBA, GL_FLOAT, frame.aux); /* tau, 0, 0, 1 */
    double mn = ms[0], mx = ms[0];
    for (int k = 1; k < a.frames; k++) {
        mn = ms[k] < mn ? ms[k] : mn;
        mx = ms[k] > mx ? ms[k] : mx;
    }
    printf("%s: %s grid '%s' (%llu active voxels, NanoVDB %zu bytes), %dx%d, %s, tau stop %g: "
           "%.3f ms per frame (median of %d after 1 warm-up; min %.3f, max %.3f)\n",
           tool, a.path, info.name, (unsigned long long)info.active_voxels, bytes, v.width,
           v.height, renderer ? renderer : "?", a.render.tau_stop,
           svo_view_median(ms, a.frames), a.frames, mn, mx);
    int status = 0;
    if (svo_peer_write_outputs(&a, &info, renderer ? renderer : "?", &frame, ms, &err) != SVO_OK) {
        fprintf(stderr, "%s: %s\n", tool, err.message);
        status = 1;
    }
    free(ms);
    svo_view_frame_free(&frame);
    glDeleteTextures(1, &tex);
    glDeleteBuffers(1, &ssbo);
    glDeleteProgram(prog);
    svo_gl_context_destroy(&gc);
    svo_nanovdb_free(g);
    return status;
}
