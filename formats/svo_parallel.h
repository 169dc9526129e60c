/* svo_parallel.h - the threads the formats and the builder share: how many, a parallel
 * for over at most SVO_PARALLEL_MAX_THREADS parts, and a huge-page hint for big buffers.
 *
 *   int n = svo_parallel_threads();             // online CPUs, capped
 *   svo_parallel_for(n, work, &job);            // work(&job, 0) .. work(&job, n - 1)
 */
#ifndef SVO_PARALLEL_H
#define SVO_PARALLEL_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Asks the kernel to back [p, p + n) with transparent huge pages where it can (Linux,
 * THP in "madvise" mode): a large buffer then takes 512x fewer page faults. A hint only. */
void svo_advise_huge(void *p, size_t n);

/* Threads for parallel work: online CPUs, at most SVO_PARALLEL_MAX_THREADS. */
enum { SVO_PARALLEL_MAX_THREADS = 8 };
int svo_parallel_threads(void);

/* Runs fn(ctx, i) for i = 0..count-1 (count <= SVO_PARALLEL_MAX_THREADS), i = 0 on the calling
 * thread and the others on threads of their own (or on the calling thread, in turn, where
 * a thread cannot be had). Returns when all are done. */
void svo_parallel_for(int count, void (*fn)(void *ctx, int i), void *ctx);

#ifdef __cplusplus
}
#endif

#endif
