/* view_density.c - svo_view_density_stats: the mean and maximum density over a tree's
 * non-empty voxels, for the default --sigma-scale. The leaves' stored values are summed
 * per level in 64-bit integers (exact, so the same in any order and on any number of
 * threads) and scaled once at the end; the subtrees below level 3 are summed on all cores. */
#include "view_scene.h"

#include <math.h>
#include <string.h>

#include "svo_parallel.h"

/* Per level: the leaves' values (-v) summed, and the leaves counted. Exact: a validated
 * array holds fewer than 2^31 ints, each value is at most 2^31. */
typedef struct density_sums {
    uint64_t value[SVO_MAX_DEPTH + 1];
    uint64_t leaves[SVO_MAX_DEPTH + 1];
    uint32_t max;
} density_sums;

/* The groups at SEED_LEVEL, the parallel parts' work: at most 8^3 (the slots at level 3). */
enum { SEED_LEVEL = 4, SEED_MAX = 512 };

typedef struct density_seeds {
    size_t base[SEED_MAX];
    int count;
} density_seeds;

/* Sums the group at `group` (its slots at `level`) and everything below it; where
 * seeds is not NULL, a child group at SEED_LEVEL is listed there instead of entered. */
static void sum_walk(const svo_packed *p, size_t group, int level, density_sums *s,
                     density_seeds *seeds)
{
    size_t base[SVO_MAX_DEPTH + 1];
    int next[SVO_MAX_DEPTH + 1];
    int sp = 0;
    base[0] = group;
    next[0] = 0;
    while (sp >= 0) {
        if (next[sp] == 8) {
            sp--;
            continue;
        }
        int32_t v = p->nodes[base[sp] + (size_t)next[sp]++];
        int l = level + sp;
        if (v < 0) {
            uint32_t x = (uint32_t)(-(int64_t)v);
            s->value[l] += x;
            s->leaves[l]++;
            if (x > s->max)
                s->max = x;
        } else if (v > 0 && l < SVO_MAX_DEPTH && (size_t)v + 8 <= p->int_count) {
            if (seeds && l + 1 == SEED_LEVEL && seeds->count < SEED_MAX) {
                seeds->base[seeds->count++] = (size_t)v;
            } else {
                sp++;
                base[sp] = (size_t)v;
                next[sp] = 0;
            }
        }
    }
}

typedef struct density_job {
    const svo_packed *p;
    const density_seeds *seeds;
    int first[SVO_PARALLEL_MAX_THREADS + 1]; /* part i: seeds first[i] .. first[i + 1] - 1 */
    density_sums part[SVO_PARALLEL_MAX_THREADS];
} density_job;

static void sum_part(void *ctx, int i)
{
    density_job *j = ctx;
    for (int k = j->first[i]; k < j->first[i + 1]; k++)
        sum_walk(j->p, j->seeds->base[k], SEED_LEVEL, &j->part[i], NULL);
}

void svo_view_density_stats(const svo_packed *p, double *mean, double *max)
{
    density_job j;
    memset(&j, 0, sizeof j);
    density_seeds seeds;
    seeds.count = 0;
    density_sums *total = &j.part[0]; /* part 0 also holds the walk down to the seeds */
    if (p && p->nodes && p->int_count >= 8) {
        int big = p->depth >= SEED_LEVEL && p->int_count >= ((size_t)1 << 20);
        sum_walk(p, 0, 1, total, big ? &seeds : NULL);
        /* The seeds' subtrees in parts of about equal array spans (a subtree is a
         * contiguous range of the pre-order array). */
        int threads = seeds.count > 0 ? svo_parallel_threads() : 1;
        j.p = p;
        j.seeds = &seeds;
        int k = 0;
        for (int i = 0; i < threads; i++) {
            j.first[i] = k;
            size_t end = p->int_count / (size_t)threads * (size_t)(i + 1);
            while (k < seeds.count && (i + 1 == threads || seeds.base[k] < end))
                k++;
        }
        j.first[threads] = seeds.count;
        svo_parallel_for(threads, sum_part, &j);
        for (int i = 1; i < threads; i++) {
            for (int l = 0; l <= SVO_MAX_DEPTH; l++) {
                total->value[l] += j.part[i].value[l];
                total->leaves[l] += j.part[i].leaves[l];
            }
            if (j.part[i].max > total->max)
                total->max = j.part[i].max;
        }
    }
    /* A leaf at level l covers 8^(depth - l) voxels: exact powers of two. */
    double sum = 0.0, count = 0.0;
    for (int l = 0; p && l <= SVO_MAX_DEPTH; l++) {
        double cells = ldexp(1.0, 3 * ((int)p->depth - l));
        sum += (double)total->value[l] * cells;
        count += (double)total->leaves[l] * cells;
    }
    if (mean)
        *mean = count > 0.0 ? sum * p->value_scale / count : 0.0;
    if (max)
        *max = p ? (double)total->max * p->value_scale : 0.0;
}
