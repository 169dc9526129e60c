/* svo_build.h - builds a packed octree (svo_packed.h) from a sparse volume, bottom-up.
 *
 *   svo_build_options opt = {0};          // lossless, full depth
 *   svo_packed tree = {0};
 *   svo_build_stats stats;
 *   if (svo_build(&vol, &opt, &tree, &stats, &err) != SVO_OK) ...
 *   svo_packed_write("a.svo", &tree, NULL, &err);
 *   svo_packed_free(&tree);
 *
 * The root is the smallest power-of-two cube (at least 2^1) holding dims. Bricks are
 * visited in Morton order and each 8^3 brick is reduced on its own, so the build is linear
 * in the stored voxels plus a sort of the brick list. It takes two passes over the bricks:
 * the first keeps of each brick only its node and its subtree's group count (and the few
 * groups above the bricks), which lays the pre-order array out; the second reduces each
 * brick again as its part of the array is made. So the tree's groups are never held, only
 * the array (svo_build) or not even that (svo_build_write). The 64 subtrees two levels
 * below the root are built on threads (each takes the next), the levels above by the
 * caller; the array is made on threads too, in ranges. Densities are quantized with
 * value_scale = 2^(e - 30) where max = m 2^e, 0.5 <= m < 1 (frexp), a power of two, so
 * q <= 2^30 and the error is at most 2^(e-31), 2^-30 of the maximum (formats/FORMAT.md).
 */
#ifndef SVO_BUILD_H
#define SVO_BUILD_H

#include "svo_packed.h"
#include "svo_volume.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_build_options {
    float threshold;   /* density <= threshold is empty; 0 (default): only 0 is empty */
    float tolerance;   /* merge 8 non-empty sibling leaves whose voxels span <= tolerance
                          into one leaf of their mean; 0: only identical values (lossless) */
    int max_depth;     /* 1..depth: leaves no deeper, averaging voxels (empty = 0); 0: full */
    int threads;       /* build threads; 0: online CPUs (at most 8; 1 under 256 bricks).
                          The tree is the same for any count */
    svo_progress_fn progress;
    void *user;
    /* svo_build_write: called with user once the bricks are read no more, which is after
     * the array's last int is made (the second pass reads them as it makes the array);
     * the volume's dims and placement must stay. NULL: none. */
    void (*input_done)(void *user);
} svo_build_options;

typedef struct svo_build_stats {
    double build_seconds;    /* volume -> tree (the first pass) and its layout */
    double flatten_seconds;  /* layout -> pre-order int array (the second pass); 0 from
                                svo_build_write, where it is part of the write */
    uint64_t voxels;         /* dims product */
    uint64_t voxels_skipped; /* empty voxels (after threshold): never stored */
    uint64_t voxels_active;
    uint64_t parents, leaves, empties;
    uint64_t leaves_at_level[SVO_MAX_DEPTH + 1];  /* level 1 = the root's children */
    uint64_t parents_at_level[SVO_MAX_DEPTH + 1];
    uint64_t work_bytes;     /* peak bytes the builder itself allocated */
} svo_build_stats;

/* Builds *out (allocated; free with svo_packed_free). stats may be NULL. */
svo_status svo_build(const svo_volume *vol, const svo_build_options *opt, svo_packed *out,
                     svo_build_stats *stats, svo_error *err);

/* The same tree (the same bytes) from a volume read with svo_volume_read_records, whose
 * bricks are expanded one at a time as the build reaches them. */
svo_status svo_build_records(const svo_volume_records *recs, const svo_build_options *opt,
                             svo_packed *out, svo_build_stats *stats, svo_error *err);

/* Builds and writes the .svo in one go (svo_packed_write's file, the same bytes), the
 * array made range by range as the compressor takes it, so it is never held whole: the
 * peak is the input, the layout (about 2% of the input at 512^3) and the compressor's
 * buffers. vol or recs (then vol is ignored) gives the volume; *out gets the header's
 * fields (nodes NULL). */
svo_status svo_build_write(const svo_volume *vol, const svo_volume_records *recs,
                           const svo_build_options *opt, const char *path,
                           const svo_write_options *wopt, svo_packed *out,
                           svo_build_stats *stats, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
