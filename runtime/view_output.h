/* view_output.h - a rendered frame in memory and the files svo-view writes from it.
 *
 *   svo_view_frame f;
 *   svo_view_frame_alloc(&f, 64, 48, &err);
 *   ...render into f.rgba (8-bit RGBA) and f.aux (tau, nodes, samples, 1 per pixel)...
 *   svo_view_write_png("shot.png", &f, &err);          // atomic (svo_atomic.h)
 *   svo_view_write_pfm("tau.pfm", &f, &err);
 *   svo_view_frame_want_radiance(&f, &err);           // ...render: f.radiance is filled
 *   svo_view_write_radiance_pfm("c.pfm", &f, &err);
 *   svo_view_write_stats("-", &stats, &f, &err);       // "-": standard output
 *   svo_view_frame_free(&f);
 *
 * Every output goes through svo_atomic.h: a regular file (or a symbolic link's target) is
 * replaced atomically, a device, FIFO or "-" written directly, anything else refused. The
 * PNG and PFM are binary and refused on a terminal; the stats JSON is text and is not.
 *
 * Rows are stored top row first (row j = 0 is the top of the image) in both buffers.
 * The PFM is the standard single-channel "Pf" file: header "Pf\nW H\n-1.0\n" (negative
 * scale = little-endian), then W*H 32-bit floats with the rows from the BOTTOM of the
 * image to the top, as the format prescribes; each value is the primary ray's optical
 * depth tau through the volume before compositing (0 where the ray misses the volume).
 * The radiance PFM is the 3-channel "PF" file, laid out the same way: each pixel's linear
 * colour before any display encoding (the PNG holds each channel clamped to 0..1, times
 * 255, + 0.5, truncated).
 */
#ifndef SVO_VIEW_OUTPUT_H
#define SVO_VIEW_OUTPUT_H

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_view_frame {
    int width, height;
    uint8_t *rgba;   /* width * height * 4 */
    float *aux;      /* width * height * 4: tau, nodes visited, samples taken, 1 */
    float *radiance; /* NULL, or width * height * 4: linear r, g, b, 1 (renderers fill it
                        when it is there: svo_view_frame_want_radiance) */
} svo_view_frame;

svo_status svo_view_frame_alloc(svo_view_frame *f, int width, int height, svo_error *err);
/* Allocates f->radiance (zeros) if it has none. */
svo_status svo_view_frame_want_radiance(svo_view_frame *f, svo_error *err);
void svo_view_frame_free(svo_view_frame *f);

svo_status svo_view_write_png(const char *path, const svo_view_frame *f, svo_error *err);
svo_status svo_view_write_pfm(const char *path, const svo_view_frame *f, svo_error *err);
/* f->radiance as a "PF" file; SVO_ERR_ARG when the frame has none. */
svo_status svo_view_write_radiance_pfm(const char *path, const svo_view_frame *f,
                                       svo_error *err);

/* What a headless run rendered, as --stats and --json write it (docs/json.md): the
 * settings, per-frame times and per-pixel counters. Strings may be NULL (then omitted, or
 * null where the key is always there). */
typedef struct svo_view_stats {
    const char *tool;        /* the "tool" key; NULL: "svo-view" */
    const char *version;     /* the tool's version for the "version" key */
    const char *input;       /* the .svo rendered */
    int32_t dims[3];         /* its data bounds in voxels */
    uint32_t depth;
    const char *device;      /* "cpu" or the GL_RENDERER string */
    const char *mode;        /* "octree" / "texture" */
    const char *traversal;   /* octree mode */
    double lod;              /* octree mode: --lod's F; 0: exact (no "lod" key) */
    double step;             /* texture mode: march step, scene units */
    const char *filter;      /* texture mode: "nearest" / "linear" */
    int half;                /* texture mode: R16F */
    const char *composite;   /* "beer" / "thesis" */
    double sigma_scale;
    int shadows, volume_only, ray_stop;
    const char *lighting;    /* "absorb" / "scatter" */
    const char *shadow_method; /* "ray" / "off" / "cache" */
    int shadow_depth;        /* cache, octree mode: the cache's level */
    double cache_ms;         /* cache: the rebuild's time; < 0: none was made */
    int32_t cache_texels[3]; /* cache, texture mode: the T_light texture's size */
    double shadow_step;      /* texture mode */
    double albedo, phase_g, light_color[3], ambient[3]; /* scatter */
    double background[3];
    int directional;         /* 1: light_dir, not light */
    double light_dir[3];     /* unit */
    double eye[3], target[3], fov_degrees, light[3];
    const char *up;          /* "+y", ... */
    int world_units;
    double volume_size;      /* V, the box's longest edge in scene units */
    double box_min[3], box_max[3]; /* the volume's box in the scene */
    int width, height;
    int warmup_frames;
    int frames;              /* timed frames */
    const double *frame_ms;  /* frames values */
    double load_seconds[4];  /* the file read; the placement and its defaults (the density
                              * mean among them); the mode's data made and uploaded; the
                              * first frame (warm-up or timed) */
    const char *screenshot, *optical_depth, *stats; /* the files written; NULL: not asked */
    const char *radiance;
    uint64_t peak_rss_bytes;
} svo_view_stats;

/* The "schema" key's value: SVO_TOOL_JSON_SCHEMA (tools/common/tool_util.h), which the
 * runtime does not include; svo-view's main checks that the two agree. */
#define SVO_VIEW_JSON_SCHEMA 1

/* Writes the JSON object, one top-level key per line: the settings above (the scatter
 * ones with scatter lighting, shadow_step in texture mode, light or light_dir), frame_ms
 * {median, min, max, all}, nodes_visited {mean, max} (octree mode) and samples_taken
 * {mean, max} per pixel (from f.aux). "-" is standard output. */
svo_status svo_view_write_stats(const char *path, const svo_view_stats *s,
                                const svo_view_frame *f, svo_error *err);

/* The median of n values (sorts a copy); 0 when n == 0. */
double svo_view_median(const double *v, int n);

#ifdef __cplusplus
}
#endif

#endif
