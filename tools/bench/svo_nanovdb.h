/* svo_nanovdb.h - the benchmark peers: NanoVDB's grid and its hierarchical DDA, with a C API.
 *
 *   svo_nanovdb_grid *g;
 *   if (svo_nanovdb_load("smoke.vdb", NULL, &g, &err) != SVO_OK) ...   // OpenVDB -> NanoVDB
 *   svo_peer_camera cam = {{60, 40, 90}, {0, 0, 0}, 45.0, 512, 384};
 *   svo_peer_view view;
 *   svo_peer_view_make(&cam, &view, &err);            // svo-view's pinhole, in double
 *   svo_nanovdb_render_options opt = {0};
 *   opt.sigma_scale = 0.01; opt.tau_stop = 0.0;     // 0: integrate the whole ray
 *   opt.threads = 2;
 *   svo_view_frame f;
 *   svo_view_frame_alloc(&f, 512, 384, &err);          // runtime/view_output.h
 *   svo_nanovdb_render_tau(g, &view, &opt, &f, &err);  // tau into f.aux, top row first
 *   svo_view_write_pfm("tau.pfm", &f, &err);           // as svo-view --optical-depth writes it
 *   svo_view_frame_free(&f);
 *   svo_nanovdb_free(g);
 *
 * Not part of svo: built only when Debian's libnanovdb-dev (nanovdb/NanoVDB.h) is found, for
 * tools/bench/bench.sh peers and the agreement test, which compare svo-view with the strongest
 * public renderer of the same data: nanovdb::HDDA (nanovdb/util/HDDA.h) over the NanoVDB
 * tree in double precision here, and PNanoVDB.h's pnanovdb_hdda_* in a GLSL compute shader
 * (tools/bench/bench_pnanovdb.c), on the grid buffer svo_nanovdb_buffer() returns.
 *
 * The work is svo-view's --volume-only frame: for each pixel the optical depth
 *   tau = sigma_scale * sum over the voxels the primary ray crosses of density * chord,
 * voxels piecewise constant (nearest), zero outside active voxels, negative values taken as
 * zero (as svo-gen --import does). Placement is OpenVDB's: voxel c covers index space
 * [c - 0.5, c + 0.5] around its centre A c + t in world space, which is the box svo-pack
 * gives the same voxel, so svo-view --world-units and these peers see the same world. Rays
 * are built in world space and mapped to index space with the grid's map (t stays the world
 * distance), shifted by +0.5 so that voxel c is the HDDA's cell [c, c + 1).
 */
#ifndef SVO_NANOVDB_H
#define SVO_NANOVDB_H

#include <stddef.h>
#include <stdint.h>

#include "svo_common.h"
#include "view_output.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_nanovdb_grid svo_nanovdb_grid;

typedef struct svo_nanovdb_info {
    char name[128];
    uint64_t active_voxels;
    int32_t bbox_min[3];        /* active index bounding box, inclusive */
    int32_t bbox_max[3];
    double voxel_size[3];
    double world_to_index[12];  /* rows of [B|u]: index = B world + u (OpenVDB's inverse map) */
    size_t buffer_bytes;        /* the NanoVDB grid buffer */
} svo_nanovdb_info;

/* Reads a float grid of a .vdb (grid NULL: "density" if there, else the first float grid)
 * with OpenVDB and converts it with nanovdb::openToNanoVDB. Allocates *out. */
svo_status svo_nanovdb_load(const char *path, const char *grid, svo_nanovdb_grid **out,
                            svo_error *err);
void svo_nanovdb_free(svo_nanovdb_grid *g);
void svo_nanovdb_get_info(const svo_nanovdb_grid *g, svo_nanovdb_info *out);
/* The NanoVDB grid buffer (what PNanoVDB reads from an SSBO); *bytes is a multiple of 4. */
const void *svo_nanovdb_buffer(const svo_nanovdb_grid *g, size_t *bytes);

/* svo-view's camera (docs/viewer.md): a pinhole at eye, fwd = normalize(target -
 * eye), right = normalize(fwd x +y) (+x when looking straight up or down), up = right x fwd;
 * pixel (i, j), j = 0 the top row, looks along fwd + right (2i + 1 - W)/W tan(fov/2) W/H
 * + up (H - 2j - 1)/H tan(fov/2). */
typedef struct svo_peer_camera {
    double eye[3], target[3];
    double fov_deg;             /* vertical */
    int width, height;
} svo_peer_camera;

typedef struct svo_peer_view {
    double eye[3], right[3], up[3], fwd[3];
    double tan_x, tan_y;        /* tan(fov/2) W/H, tan(fov/2) */
    int width, height;
} svo_peer_view;

svo_status svo_peer_view_make(const svo_peer_camera *c, svo_peer_view *out, svo_error *err);
/* The unit direction of pixel (i, j). */
void svo_peer_view_ray(const svo_peer_view *v, int i, int j, double dir[3]);

typedef struct svo_nanovdb_render_options {
    double sigma_scale;         /* 0: 1 */
    double tau_stop;            /* a ray stops after the voxel that takes tau past this, as
                                   svo-view's rays do; 0: never (the whole ray) */
    int threads;                /* 0: one per core */
} svo_nanovdb_render_options;

/* tau of every pixel's primary ray into out->aux's first channel (out is a frame of v's
 * size; the other channels are left as they are), by nanovdb::HDDA in double precision on
 * threads (rows interleaved). */
svo_status svo_nanovdb_render_tau(const svo_nanovdb_grid *g, const svo_peer_view *v,
                                  const svo_nanovdb_render_options *opt, svo_view_frame *out,
                                  svo_error *err);

/* What both peers' command lines take (the names and meanings of svo-view's options):
 *   PEER FILE.vdb --eye X,Y,Z --target X,Y,Z [--fov DEG] [--size WxH] [--sigma-scale S]
 *        [--tau-stop T | --no-ray-stop] [--threads N] [--frames N] [--grid NAME]
 *        [--optical-depth OUT.pfm] [--stats OUT.json]
 * Defaults: fov 45, 512x384, sigma 1, tau stop ln(1000) (svo-view's, Beer-Lambert),
 * threads 2, frames 3 (after 1 warm-up). */
typedef struct svo_peer_args {
    const char *tool;          /* the peer's name, for its messages and its stats' "tool" */
    const char *path, *grid, *optical_depth, *stats, *shader_header;
    svo_peer_camera camera;
    svo_nanovdb_render_options render;
    int frames;
} svo_peer_args;

/* Parses argv into *out (values through tools/common/tool_util.h's parsers); prints usage
 * (usage_extra appended: the peer's own options, such as "--pnanovdb PATH") or a one-line
 * error naming tool. Returns -1 to go on, else the exit status (0 for --help, 2 for a
 * usage error). --pnanovdb PATH sets shader_header. */
int svo_peer_parse_args(const char *tool, const char *usage_extra, int argc, char **argv,
                        svo_peer_args *out);

/* Writes what a->optical_depth and a->stats ask for with svo-view's own writers:
 * svo_view_write_pfm of f, and svo_view_write_stats (svo-view --stats's JSON, which
 * tools/bench/bench.sh reads the median from) of device, a's settings, info's active box as
 * "dims" and the frames' times; keys a peer has no value for are 0, false or null. */
svo_status svo_peer_write_outputs(const svo_peer_args *a, const svo_nanovdb_info *info,
                                  const char *device, const svo_view_frame *f,
                                  const double *frame_ms, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
