/* svo_reference.h - the reference pack: the thesis's naive octree build, plain and single
 * threaded, kept to check svo_build against (tests/test_pack.c) and to time it against
 * (svo-pack-reference, tools/bench/bench.sh core).
 *
 *   svo_reference_options opt = {0};            // only 0 is empty
 *   svo_packed p;
 *   svo_reference_stats st;
 *   if (svo_reference_build(&vol, &opt, &p, &st, &err) != SVO_OK) ...
 *   svo_packed_write("ref.svo", &p, NULL, &err); // svo-pack's bytes for the same volume
 *   svo_packed_free(&p);
 *
 * Algorithm 1 of the thesis: every non-empty voxel is inserted from the root into a
 * pointer tree (8 child pointers per node, one allocation per node). Then the one rule
 * svo_build adds to the thesis, so that both make the same array: bottom-up, a parent
 * whose 8 children are leaves of one value becomes that leaf (never the root).
 * Algorithm 2: the tree flattened depth first into the array of svo_packed.h (the k-th
 * parent met points at 8k). Values are quantized as FORMAT.md says: value_scale =
 * 2^(e - 30) for max = m * 2^e (0.5 <= m < 1), q = max(1, round(d / value_scale)).
 * Only the lossless, full-depth build (svo_build with tolerance 0 and max_depth 0).
 */
#ifndef SVO_REFERENCE_H
#define SVO_REFERENCE_H

#include "svo_packed.h"
#include "svo_volume.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_reference_options {
    float threshold;       /* density <= threshold is empty (svo_build's); 0: only 0 is empty */
} svo_reference_options;

typedef struct svo_reference_stats {
    double build_seconds;   /* voxel insertion and the merge of equal leaves */
    double flatten_seconds; /* pointer tree -> array */
    uint64_t nodes;         /* pointer-tree nodes allocated (before the merge) */
    uint64_t node_bytes;    /* their size, without the allocator's own overhead */
} svo_reference_stats;

/* Builds *out (nodes allocated; free with svo_packed_free). stats may be NULL. On failure
 * *out is zeroed. */
svo_status svo_reference_build(const svo_volume *vol, const svo_reference_options *opt,
                               svo_packed *out, svo_reference_stats *stats, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
