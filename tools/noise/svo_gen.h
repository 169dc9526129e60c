/* svo_gen.h - fills a sparse volume with thresholded simplex-noise smoke, multi-threaded.
 *
 *   svo_gen_options opt = {0};           // the defaults: the thesis's noise, threshold 230
 *   opt.dims[0] = opt.dims[1] = opt.dims[2] = 256;
 *   svo_volume vol = {0};
 *   svo_gen_stats st;
 *   if (svo_gen_volume(&opt, &vol, &st, &err) != SVO_OK) ...
 *   svo_volume_write("smoke.svol", &vol, NULL, &err);
 *   svo_volume_free(&vol);
 *
 * Voxel (i,j,k) holds scaled_octave(octaves, persistence, scale, low, high, i+ox, j+oy, k+oz)
 * (svo_noise.h) when that value, as stored in float, is > threshold; otherwise it is empty
 * (0). Work is cut into brick rows (all bricks with the same by, bz); worker threads take
 * rows in order, keep only non-empty bricks, and the calling thread appends the rows to the
 * volume in ascending brick order. Every voxel is computed independently and statistics
 * are combined in row order, so the volume and the stats are the same bytes for any thread
 * count. No dense grid is ever held: the peak is the volume plus at most 2 * threads rows.
 *
 * A zero-initialised svo_gen_options means every default. A threshold of 0 (store every
 * voxel > 0) is asked for with threshold_set:
 *
 *   opt.threshold = 0.0;
 *   opt.threshold_set = 1;
 *
 * Knobs for tests and benchmarks (the kernel, the reference path, the early exit) are in
 * svo_gen_internal.h.
 */
#ifndef SVO_GEN_H
#define SVO_GEN_H

#include "svo_noise.h"
#include "svo_noise_simd.h"
#include "svo_volume.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Defaults: the thesis's scaled_octave_noise_3d(8, 1, 0.0015, -70, 400, x, y, z). */
#define SVO_GEN_DEFAULT_OCTAVES 8
#define SVO_GEN_DEFAULT_PERSISTENCE 1.0
#define SVO_GEN_DEFAULT_SCALE 0.0015
#define SVO_GEN_DEFAULT_LOW -70.0
#define SVO_GEN_DEFAULT_HIGH 400.0
/* The default threshold. With the defaults above and offset 0 it leaves 87.4% of a
 * 256^3 volume empty (the thesis's Table 3.1 has 80-95%); 128^3: 73.9%, 64^3: 61.1%, since
 * the noise is higher near the origin. Measured with svo-gen --res N --json. */
#define SVO_GEN_DEFAULT_THRESHOLD 230.0
/* Refuse requests whose stored bricks would exceed this (bytes), unless max_bytes says. */
#define SVO_GEN_DEFAULT_MAX_BYTES (16ull << 30)

typedef struct svo_gen_options {
    int32_t dims[3];        /* required: each 1..SVO_MAX_DIM */
    int octaves;            /* 0: 8; else 1..SVO_NOISE_MAX_OCTAVES */
    double persistence;     /* 0: 1 (use octaves = 1 for a single octave) */
    double scale;           /* 0: 0.0015 */
    double low, high;       /* both 0: -70, 400; else low < high (setting one leaves the
                               other at 0, not at its default) */
    double threshold;       /* values <= threshold are empty; 0: SVO_GEN_DEFAULT_THRESHOLD
                               unless threshold_set; else a finite number > 0 */
    int threshold_set;      /* non-zero: threshold as given, 0 included (every voxel > 0 kept) */
    double offset[3];       /* voxel (i,j,k) samples the noise at (i,j,k) + offset */
    uint64_t seed;          /* 0: Perlin's table (svo_noise_init) */
    double voxel_size[3];   /* all 0: 1; else each > 0 */
    int threads;            /* 0: online CPUs; at most 1024 */
    uint64_t max_bytes;     /* 0: SVO_GEN_DEFAULT_MAX_BYTES */
    svo_progress_fn progress; /* called from the calling thread, fraction of rows done */
    void *user;
} svo_gen_options;

typedef struct svo_gen_stats {
    uint64_t voxels;        /* dims product */
    uint64_t empty_voxels;  /* <= threshold: skipped, never stored */
    uint64_t active_voxels; /* stored, > threshold */
    float min, max;         /* over active voxels; 0 when none */
    double mean;            /* over active voxels; 0 when none */
    double sum;
    uint64_t bricks;        /* non-empty bricks stored */
    uint64_t bricks_total;  /* bricks covering dims */
    uint64_t evaluations;   /* 3D noise evaluations: voxels * octaves */
    int threads;            /* worker threads used */
    int kernel;             /* svo_noise_kernel (svo_noise_simd.h) that ran: the best this
                               CPU has */
    double seconds;         /* generation wall time */
} svo_gen_stats;

/* Copies *in to *out with every default filled in (threshold_set then 1, so *out resolves to
 * itself), and checks it: ranges, low < high, threshold >= 0, and that the noise
 * coordinates stay within SVO_NOISE_MAX_COORD. The message names the option ("octaves: -1
 * is out of range (allowed: 1..32)"). */
svo_status svo_gen_options_resolve(const svo_gen_options *in, svo_gen_options *out,
                                   svo_error *err);

/* Generates into *out, which must be zeroed (allocates; free with svo_volume_free). On
 * failure *out is left zeroed. Refuses with SVO_ERR_LIMIT, before generating, a request
 * whose stored bricks are estimated (from a sample when the worst case is over the limit)
 * to exceed max_bytes, and stops with SVO_ERR_LIMIT if the volume outgrows it. stats may be
 * NULL. */
svo_status svo_gen_volume(const svo_gen_options *opt, svo_volume *out, svo_gen_stats *stats,
                          svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
