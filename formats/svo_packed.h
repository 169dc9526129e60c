/* svo_packed.h - packed sparse voxel octrees in memory and in .svo files.
 *
 *   svo_packed p = {0};
 *   if (svo_packed_read("smoke.svo", NULL, &p, NULL, &err) != SVO_OK) { ...err.message... }
 *   // p.nodes[0..p.int_count) is validated: safe to hand to a GPU or svo_traverse.h
 *   svo_packed_free(&p);
 *
 * The array (the thesis's section 2.3.1): the root is not stored; nodes[0..7] are its
 * children. Every slot is one of
 *   > 0  a parent: the absolute index of the first of its 8 children (a multiple of 8),
 *   < 0  a leaf: -q, density = q * value_scale, 1 <= q <= INT32_MAX,
 *     0  empty space.
 * Child octant = (x >= mid) << 2 | (y >= mid) << 1 | (z >= mid). Groups of 8 are laid out
 * depth first: a parent's group comes right after the groups of every earlier parent met
 * in a pre-order walk, so the k-th parent met (k = 1, 2, ...) points at 8 * k.
 *
 * The root cube spans voxels [0, 2^depth)^3 of the grid; the data occupies [0, dims) of
 * it and everything else is empty. Placement (index_min, index_to_world) is that of the
 * svo_volume it was built from (see svo_volume.h).
 */
#ifndef SVO_PACKED_H
#define SVO_PACKED_H

#include "svo_common.h"
#include "svo_volume.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_packed {
    uint32_t depth;            /* 1..SVO_MAX_DEPTH; resolution = 2^depth */
    int32_t dims[3];           /* data bounds in voxels, each 1..2^depth */
    int32_t index_min[3];
    double index_to_world[12];
    double world_min[3];       /* axis-aligned world box of the data's cells */
    double world_max[3];
    double value_scale;        /* a power of two */
    size_t int_count;          /* a multiple of 8, >= 8 */
    uint64_t parent_count, leaf_count, empty_count;
    int32_t *nodes;
} svo_packed;

/* Per-level counts of a packed tree (level 1 = the root's children). */
typedef struct svo_packed_stats {
    uint64_t parents[SVO_MAX_DEPTH + 1];
    uint64_t leaves[SVO_MAX_DEPTH + 1];
    uint64_t empties[SVO_MAX_DEPTH + 1];
    uint32_t deepest_leaf;
} svo_packed_stats;

/* Checks the array's structure against the header fields of *p: counts, pointers (in
 * range, multiples of 8, depth-first order so every group is reached exactly once),
 * depth, leaf values. Messages name the slot: "slot 132: ...". */
svo_status svo_packed_validate(const svo_packed *p, svo_error *err);

/* The same, also giving the index of the offending slot (SIZE_MAX for header fields). */
svo_status svo_packed_validate_slot(const svo_packed *p, size_t *bad_slot, svo_error *err);

/* Walks a valid tree and fills per-level counts. */
void svo_packed_stats_compute(const svo_packed *p, svo_packed_stats *out);

/* Computes world_min/world_max from dims, index_min and index_to_world. */
void svo_packed_update_world_box(svo_packed *p);

/* Writes a .svo file atomically (validates *p first). opt may be NULL. */
svo_status svo_packed_write(const char *path, const svo_packed *p, const svo_write_options *opt,
                            svo_error *err);

/* Produces ints [first, first + count) of the array, in host order; called with
 * consecutive ranges from the start, count a multiple of 8. */
typedef svo_status (*svo_packed_fill_fn)(void *user, int32_t *dst, size_t first, size_t count,
                                        svo_error *err);
/* As svo_packed_write, for an array that is never held whole: p's fields describe it
 * (p->nodes is not read), fill makes it in order. The parent, leaf and empty counts are
 * read after the last fill, so fill may set them. Nothing is validated: for producers
 * whose trees are valid by construction (svo_build_write). */
svo_status svo_packed_write_fill(const char *path, svo_packed *p, svo_packed_fill_fn fill,
                                 void *user, const svo_write_options *opt, svo_error *err);

/* Reads and fully validates a .svo file. Messages: "FILE: byte N: reason". info may be NULL.
 * On failure *out is left zeroed. */
svo_status svo_packed_read(const char *path, const svo_read_options *opt, svo_packed *out,
                           svo_file_info *info, svo_error *err);

/* Decodes into a dense grid of dims[0]*dims[1]*dims[2] floats, x fastest. voxel_count must
 * equal that product. */
svo_status svo_packed_decode(const svo_packed *p, float *voxels, size_t voxel_count,
                             svo_error *err);

/* Decodes into a sparse volume (allocates; free with svo_volume_free). */
svo_status svo_packed_to_volume(const svo_packed *p, svo_volume *out, svo_error *err);

void svo_packed_free(svo_packed *p);

/* The newest .svo version this build writes (1.1: the split encoding; raw and zlib files
 * are written as 1.0, which every 1.x reader knows) and the newest major it reads. */
#define SVO_PACKED_VERSION_MAJOR 1
#define SVO_PACKED_VERSION_MINOR 1

/* The third payload encoding (after SVO_ENCODING_RAW and SVO_ENCODING_ZLIB, svo_volume.h),
 * version 1.1 on: per chunk of SVO_PACKED_SPLIT_CHUNK slots, each slot's kind in 2 bits and
 * the leaf values as 4 byte planes, each deflated; the pointers are left out and rebuilt
 * (FORMAT.md, "Payload encoding 2: split"). */
enum { SVO_ENCODING_SPLIT = 2, SVO_PACKED_SPLIT_CHUNK = 1 << 18 };

/* svo_write_options.zlib_level for .svo files: 0 (the default) writes the split encoding,
 * -1 raw, 1..9 zlib at that level, SVO_PACKED_ZLIB zlib as 1.0 wrote it by default (level 1,
 * Z_RLE strategy). */
#define SVO_PACKED_ZLIB (-2)

/* "raw", "zlib", "split", or "unknown": a payload encoding's name, for reports. */
const char *svo_packed_encoding_name(uint32_t encoding);
#define SVO_PACKED_HEADER_SIZE 256

#define SVO_VOLUME_VERSION_MAJOR 1
#define SVO_VOLUME_VERSION_MINOR 0
#define SVO_VOLUME_HEADER_SIZE 192

#ifdef __cplusplus
}
#endif

#endif
