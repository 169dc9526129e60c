/* svo_volume.h - sparse density volumes in memory and in .svol files.
 *
 *   svo_volume vol = {0};
 *   int32_t dims[3] = {100, 60, 80};
 *   svo_volume_init(&vol, dims, &err);               // empty, voxel size 1
 *   svo_volume_add_brick(&vol, coord, values, &err); // ascending brick order
 *   svo_volume_write("a.svol", &vol, NULL, &err);    // atomic: temp file + fsync + rename
 *   svo_volume_free(&vol);
 *
 * A volume is a grid of dims[0] x dims[1] x dims[2] voxels cut into 8^3 bricks; only bricks
 * holding at least one non-empty voxel are stored. A voxel's value is its density: 0 is
 * empty, > 0 is smoke; negative and non-finite values never enter a volume. Voxels of an
 * edge brick that lie outside dims are 0. Within a brick, value index = x + 8 * (y + 8 * z).
 *
 * Placement follows OpenVDB: voxel (i,j,k) of the grid has index coordinate
 * index_min + (i,j,k), and its centre is at world = A * c + t, with index_to_world holding
 * the rows of [A | t] (row-major 3x4). The voxel's cell spans c - 0.5 .. c + 0.5.
 */
#ifndef SVO_VOLUME_H
#define SVO_VOLUME_H

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_volume {
    int32_t dims[3];
    int32_t index_min[3];
    double index_to_world[12];
    size_t brick_count;
    size_t brick_capacity;
    int32_t *brick_coords; /* 3 per brick: brick (bx,by,bz) holds voxels 8*bx .. 8*bx+7 */
    float *brick_values;   /* SVO_BRICK_VOXELS per brick */
} svo_volume;

typedef struct svo_volume_stats {
    uint64_t voxels;        /* dims[0] * dims[1] * dims[2] */
    uint64_t active_voxels; /* value > 0 */
    float min, max;         /* over active voxels; 0 when there are none */
    double mean;            /* over active voxels */
    double sum;
} svo_volume_stats;

/* Facts about the file a read came from, for reports (svo-info). */
typedef struct svo_file_info {
    uint16_t major, minor;
    uint32_t header_size;
    uint32_t encoding;      /* SVO_ENCODING_* */
    uint64_t payload_size;  /* bytes on disk after the header */
    uint64_t file_size;
} svo_file_info;

enum { SVO_ENCODING_RAW = 0, SVO_ENCODING_ZLIB = 1 };

typedef struct svo_write_options {
    int zlib_level;         /* 0: level 1 with zlib's Z_RLE strategy (on 512^3 thesis noise
                               2.2x faster than plain level 1 for a 0.8% smaller .svo, itself
                               2.5x faster than level 6 for a 5% larger file); 1..9 (zlib's
                               default strategy); -1: store raw. For .svo files 0 and
                               SVO_PACKED_ZLIB mean other things (svo_packed.h) */
    int threads;            /* compression threads; 0: online CPUs (at most 8). The bytes
                               written are the same for any count. */
    svo_progress_fn progress;
    void *user;
} svo_write_options;

typedef struct svo_read_options {
    svo_progress_fn progress;
    void *user;
} svo_read_options;

/* Makes *v an empty volume of the given dims (each 1..SVO_MAX_DIM), index_min 0 and voxel
 * size 1 with the grid's box starting at world 0. Any previous content is NOT freed. */
svo_status svo_volume_init(svo_volume *v, const int32_t dims[3], svo_error *err);

/* Sets a diagonal transform: voxel size vs (each > 0, finite) and the box's world minimum
 * corner at min_corner (NULL: the origin). */
svo_status svo_volume_set_voxel_size(svo_volume *v, const double vs[3], const double *min_corner,
                                     svo_error *err);

/* Appends a copy of one brick. Bricks must come in strictly ascending linear brick order
 * (bz, then by, then bx), lie inside dims, and hold only finite values >= 0 with 0 outside
 * dims. A brick of all zeros is skipped. */
svo_status svo_volume_add_brick(svo_volume *v, const int32_t coord[3], const float *values,
                                svo_error *err);

/* Reserves room for n bricks in total (optional: add_brick grows as needed). */
svo_status svo_volume_reserve(svo_volume *v, size_t n, svo_error *err);

/* Value of voxel (x,y,z) of the grid (0 outside dims or in an absent brick). O(log bricks). */
float svo_volume_get(const svo_volume *v, int32_t x, int32_t y, int32_t z);

/* Linear brick index used for ordering: (bz * nby + by) * nbx + bx. */
uint64_t svo_volume_brick_key(const svo_volume *v, const int32_t coord[3]);

void svo_volume_stats_compute(const svo_volume *v, svo_volume_stats *out);

/* Multiplies every voxel by scale (finite, > 0), in double, rounded once to float. Refused
 * (SVO_ERR_ARG, nothing changed) when the largest density would overflow float or the
 * smallest non-empty one would round to 0 or below float's normal range (FLT_MIN): scaling
 * never adds or drops a voxel. */
svo_status svo_volume_scale(svo_volume *v, double scale, svo_error *err);

/* Voxel size along each axis: the length of each column of A. */
void svo_volume_voxel_size(const svo_volume *v, double out[3]);

/* Frees the bricks and zeroes *v. Safe on a zeroed volume. */
void svo_volume_free(svo_volume *v);

/* Writes a .svol file atomically. opt may be NULL. */
svo_status svo_volume_write(const char *path, const svo_volume *v, const svo_write_options *opt,
                            svo_error *err);

/* Reads and fully validates a .svol file into *out (which must not hold bricks). info may be
 * NULL. On failure *out is left zeroed. */
svo_status svo_volume_read(const char *path, const svo_read_options *opt, svo_volume *out,
                           svo_file_info *info, svo_error *err);

/* The same, from a .svol image in memory (size bytes at data, as a file would hold them);
 * name stands for the file in messages. For what a sandboxed reader sends back. */
svo_status svo_volume_read_memory(const void *data, size_t size, const char *name,
                                  const svo_read_options *opt, svo_volume *out, svo_file_info *info,
                                  svo_error *err);

/* Writes v to fd in order, without seeking (a pipe): the records of a .svol file with a raw
 * payload, then its 192-byte header, which comes last because only then is it known. The
 * receiver moves those last 192 bytes in front to get the .svol image. name stands for the
 * output in messages; threads: encoding threads, 0: online CPUs (at most 8; counting them
 * may read /sys). No temp file, rename or fsync: for a sandboxed reader's result. */
svo_status svo_volume_write_stream(int fd, const char *name, const svo_volume *v, int threads,
                                   svo_error *err);

/* A .svol file's bricks as the file stores them (FORMAT.md's records: occupancy mask and
 * active values), checked exactly as svo_volume_read checks them but never expanded to
 * whole bricks: for sparse smoke about a sixth of the memory. svo-pack builds from it.
 *
 *   svo_volume_records r;
 *   if (svo_volume_read_records("a.svol", NULL, &r, NULL, &err) != SVO_OK) ...
 *   float vals[SVO_BRICK_VOXELS];
 *   svo_volume_records_brick(&r, 0, vals);           // brick 0 as svo_volume holds it
 *   svo_volume_records_free(&r);
 */
typedef struct svo_volume_records {
    svo_volume vol;         /* dims, placement, brick_count, brick_coords; brick_values NULL */
    unsigned char *data;    /* the decoded payload */
    uint64_t *offsets;      /* where brick b's record starts in data */
    uint64_t active;        /* active voxels in all bricks */
    float min, max;         /* over the active voxels; 0 when there are none */
} svo_volume_records;

/* On failure *out is left zeroed. */
svo_status svo_volume_read_records(const char *path, const svo_read_options *opt,
                                   svo_volume_records *out, svo_file_info *info, svo_error *err);
/* Brick b's SVO_BRICK_VOXELS values (0 = empty), thread-safe. */
void svo_volume_records_brick(const svo_volume_records *r, size_t b, float *vals);
/* Brick b's record as stored, thread-safe: mask gets its occupancy (value index i is
 * active when bit i % 64 of mask[i / 64] is set); returns its active values, in index
 * order, as little-endian IEEE-754 float32, 4 bytes each. */
const unsigned char *svo_volume_records_active(const svo_volume_records *r, size_t b, uint64_t mask[8]);
/* Frees and zeroes *r; safe on a zeroed one. */
void svo_volume_records_free(svo_volume_records *r);

#ifdef __cplusplus
}
#endif

#endif
