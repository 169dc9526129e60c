/* svo_gen_internal.h - svo_gen_volume with knobs, for tests, benchmarks and svo-gen's
 * diagnostic options (--kernel, --reference, --no-early-exit); not installed.
 *
 *   svo_gen_knobs k = {0};               // all zero: exactly svo_gen_volume
 *   k.kernel = SVO_NOISE_KERNEL_SCALAR;
 *   k.no_early_exit = 1;
 *   if (svo_gen_volume_knobs(&opt, &k, &vol, &st, &err) != SVO_OK) ...
 *
 * Every kernel, with or without the early exit, gives the bytes svo_gen_volume gives; the
 * reference path gives those of the double-precision noise (within 2e-7 of the range).
 */
#ifndef SVO_GEN_INTERNAL_H
#define SVO_GEN_INTERNAL_H

#include "svo_gen.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_gen_knobs {
    int reference;     /* non-zero: the double-precision reference path (slower) */
    int kernel;        /* svo_noise_kernel; 0: the best this CPU has */
    int no_early_exit; /* non-zero: every octave of every voxel (same bytes, slower) */
} svo_gen_knobs;

/* svo_gen_options_resolve, and the knobs (NULL: all zero) to *knobs_out with the kernel
 * resolved and checked ("kernel: avx512 is not supported on this CPU (best: avx2)"). */
svo_status svo_gen_options_resolve_knobs(const svo_gen_options *in, const svo_gen_knobs *knobs,
                                         svo_gen_options *out, svo_gen_knobs *knobs_out,
                                         svo_error *err);

/* svo_gen_volume with knobs (NULL: all zero). stats->kernel is not meaningful with
 * reference. */
svo_status svo_gen_volume_knobs(const svo_gen_options *opt, const svo_gen_knobs *knobs,
                                svo_volume *out, svo_gen_stats *stats, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
