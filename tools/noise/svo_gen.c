#include "svo_gen.h"
#include "svo_gen_internal.h"

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "svo_common.h"

/* Bytes one stored brick costs in an svo_volume: its values and its coordinate. */
#define BRICK_BYTES ((uint64_t)SVO_BRICK_VOXELS * sizeof(float) + 3 * sizeof(int32_t))
#define MAX_THREADS 1024
/* Bricks the up-front estimate evaluates when the worst case is over the limit; about
 * 0.3 s of work on one core, against hours for such a request. */
#define ESTIMATE_SAMPLES 2048

static int finite_pos(double v) { return isfinite(v) && v > 0.0; }

svo_status svo_gen_options_resolve_knobs(const svo_gen_options *in, const svo_gen_knobs *knobs,
                                         svo_gen_options *out, svo_gen_knobs *knobs_out,
                                         svo_error *err)
{
    svo_gen_options o = *in;
    svo_gen_knobs k = {0};
    if (knobs)
        k = *knobs;
    for (int a = 0; a < 3; a++)
        if (o.dims[a] < 1 || o.dims[a] > SVO_MAX_DIM)
            return svo_error_set(err, SVO_ERR_ARG, "dims: %ld is out of range (allowed: 1..%d)",
                                 (long)o.dims[a], SVO_MAX_DIM);
    if (o.octaves == 0)
        o.octaves = SVO_GEN_DEFAULT_OCTAVES;
    if (o.octaves < 1 || o.octaves > SVO_NOISE_MAX_OCTAVES)
        return svo_error_set(err, SVO_ERR_ARG, "octaves: %d is out of range (allowed: 1..%d)",
                             o.octaves, SVO_NOISE_MAX_OCTAVES);
    if (o.persistence == 0.0)
        o.persistence = SVO_GEN_DEFAULT_PERSISTENCE;
    if (!finite_pos(o.persistence))
        return svo_error_set(err, SVO_ERR_ARG, "persistence: %g is not a finite number > 0",
                             o.persistence);
    if (o.scale == 0.0)
        o.scale = SVO_GEN_DEFAULT_SCALE;
    if (!finite_pos(o.scale))
        return svo_error_set(err, SVO_ERR_ARG, "scale: %g is not a finite number > 0", o.scale);
    if (o.low == 0.0 && o.high == 0.0) {
        o.low = SVO_GEN_DEFAULT_LOW;
        o.high = SVO_GEN_DEFAULT_HIGH;
    }
    /* Values are stored as float: keep the range well inside it. */
    if (!isfinite(o.low) || !isfinite(o.high) || fabs(o.low) > 1e30 || fabs(o.high) > 1e30)
        return svo_error_set(err, SVO_ERR_ARG,
                             "low/high: %g, %g must be finite, within -1e30..1e30", o.low, o.high);
    if (!(o.low < o.high))
        return svo_error_set(err, SVO_ERR_ARG, "--low %g must be below --high %g", o.low,
                             o.high);
    /* Set in *out: its threshold is final, a 0 there included. */
    if (o.threshold == 0.0 && !o.threshold_set)
        o.threshold = SVO_GEN_DEFAULT_THRESHOLD;
    o.threshold_set = 1;
    if (!isfinite(o.threshold) || o.threshold < 0.0)
        return svo_error_set(err, SVO_ERR_ARG,
                             "threshold: %g is not allowed: volumes hold densities >= 0, so the "
                             "threshold must be a finite number >= 0",
                             o.threshold);
    if (o.voxel_size[0] == 0.0 && o.voxel_size[1] == 0.0 && o.voxel_size[2] == 0.0)
        o.voxel_size[0] = o.voxel_size[1] = o.voxel_size[2] = 1.0;
    for (int a = 0; a < 3; a++)
        if (!finite_pos(o.voxel_size[a]))
            return svo_error_set(err, SVO_ERR_ARG, "voxel-size: %g is not a finite number > 0",
                                 o.voxel_size[a]);
    if (o.threads == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        o.threads = n < 1 ? 1 : n > MAX_THREADS ? MAX_THREADS : (int)n;
    }
    if (o.threads < 1 || o.threads > MAX_THREADS)
        return svo_error_set(err, SVO_ERR_ARG, "threads: %d is out of range (allowed: 1..%d)",
                             o.threads, MAX_THREADS);
    if (o.max_bytes == 0)
        o.max_bytes = SVO_GEN_DEFAULT_MAX_BYTES;
    if (k.kernel < SVO_NOISE_KERNEL_AUTO || k.kernel > SVO_NOISE_KERNEL_AVX512)
        return svo_error_set(err, SVO_ERR_ARG, "kernel: %d is not a kernel", k.kernel);
    if (k.kernel == SVO_NOISE_KERNEL_AUTO)
        k.kernel = (int)svo_noise_kernel_best();
    if (!svo_noise_kernel_supported((svo_noise_kernel)k.kernel))
        return svo_error_set(err, SVO_ERR_ARG, "kernel: %s is not supported on this CPU (best: %s)",
                             svo_noise_kernel_name((svo_noise_kernel)k.kernel),
                             svo_noise_kernel_name(svo_noise_kernel_best()));
    /* The finest octave samples at 2^(octaves-1) * scale * (voxel + offset); the lattice
     * (int32 cells) has to hold it. */
    double reach = 0.0;
    for (int a = 0; a < 3; a++) {
        if (!isfinite(o.offset[a]))
            return svo_error_set(err, SVO_ERR_ARG, "offset: %g is not a finite number",
                                 o.offset[a]);
        double lo = fabs(o.offset[a]), hi = fabs(o.offset[a] + (double)(o.dims[a] - 1));
        reach = fmax(reach, fmax(lo, hi));
    }
    double coord = reach * o.scale * ldexp(1.0, o.octaves - 1);
    if (!(coord <= SVO_NOISE_MAX_COORD))
        return svo_error_set(err, SVO_ERR_ARG,
                             "offset/scale/octaves: the finest octave reaches noise coordinate "
                             "%.3g, beyond the lattice's %.3g",
                             coord, SVO_NOISE_MAX_COORD);
    *out = o;
    if (knobs_out)
        *knobs_out = k;
    return SVO_OK;
}

svo_status svo_gen_options_resolve(const svo_gen_options *in, svo_gen_options *out,
                                   svo_error *err)
{
    return svo_gen_options_resolve_knobs(in, NULL, out, NULL, err);
}

/* Everything the threads share. Rows are claimed in order; row r lives in slot
 * r % window until the calling thread has appended it to the volume. */
typedef struct row_slot {
    int done;
    size_t count, capacity;   /* non-empty bricks held */
    int32_t *coords;          /* 3 per brick */
    uint64_t active;
    double sum;
    float min, max;
    /* All of the row's bricks, by x index, kept across rows; the non-empty ones (coords)
     * are copied from here straight into the volume, so no second copy is made. */
    float *scratch;
} row_slot;

typedef struct gen_shared {
    svo_gen_options opt;      /* resolved */
    svo_gen_knobs knobs;      /* resolved */
    double t0;                /* when generation started (seconds, monotonic) */
    svo_noise noise;
    svo_noise_octaves oct;
    svo_noise_rows kern;      /* the fast path's row kernel, with the threshold folded in */
    int32_t nb[3];            /* bricks per axis */
    uint64_t total;           /* bricks covering dims */
    uint64_t rows;            /* nb[1] * nb[2] */
    int threads;              /* workers: at most one per row */
    uint64_t window;
    row_slot *slots;

    pthread_mutex_t mutex;
    pthread_cond_t row_free;  /* workers wait for committed to advance */
    pthread_cond_t row_done;  /* the collector waits for its next row */
    uint64_t next_row;        /* the next row a worker will claim */
    uint64_t committed;       /* rows appended to the volume */
    int stop;
    svo_status status;        /* a worker's failure */
} gen_shared;

/* One line of voxels (x0 .. x0 + n - 1, y, z), values <= threshold as 0. */
static void eval_line(const gen_shared *g, int32_t x0, int n, int32_t y, int32_t z, float *line)
{
    const svo_gen_options *o = &g->opt;
    double py = (double)y + o->offset[1], pz = (double)z + o->offset[2];
    if (!g->knobs.reference) {
        svo_noise_rows_eval(&g->kern, x0, n, o->offset[0], py, pz, line);
        return;
    }
    for (int x = 0; x < n; x++) {
        double px = (double)(x0 + x) + o->offset[0];
        float val = (float)svo_noise_octaves_eval(&g->noise, &g->oct, px, py, pz);
        /* Compare what is stored, so every stored voxel is > threshold. */
        line[x] = (double)val > o->threshold ? val : 0.0f;
    }
}

/* Statistics of one filled brick (values <= threshold already 0); returns its active
 * voxel count. Brick order, then z, y, x: the sums are the same for any thread count. */
static uint64_t brick_stats(const float *v, double *sum, float *mn, float *mx)
{
    /* Most bricks are empty: a branch-free test that all their bits are 0 skips the
     * per-voxel loop below, whose branch mispredicts at every run of stored voxels. */
    uint32_t any = 0;
    for (int i = 0; i < SVO_BRICK_VOXELS; i++) {
        uint32_t bits;
        memcpy(&bits, v + i, sizeof bits);
        any |= bits;
    }
    if (!any)
        return 0;
    uint64_t active = 0;
    for (int i = 0; i < SVO_BRICK_VOXELS; i++) {
        float val = v[i];
        if (val != 0.0f) {
            active++;
            *sum += val;
            if (val < *mn)
                *mn = val;
            if (val > *mx)
                *mx = val;
        }
    }
    return active;
}

/* Fills one brick; returns its active voxel count and adds to the statistics. */
static uint64_t fill_brick(const gen_shared *g, const int32_t b[3], float *v, double *sum,
                           float *mn, float *mx)
{
    const svo_gen_options *o = &g->opt;
    memset(v, 0, SVO_BRICK_VOXELS * sizeof(float));
    int32_t x0 = b[0] * SVO_BRICK, y0 = b[1] * SVO_BRICK, z0 = b[2] * SVO_BRICK;
    int nx = o->dims[0] - x0 < SVO_BRICK ? o->dims[0] - x0 : SVO_BRICK;
    int ny = o->dims[1] - y0 < SVO_BRICK ? o->dims[1] - y0 : SVO_BRICK;
    int nz = o->dims[2] - z0 < SVO_BRICK ? o->dims[2] - z0 : SVO_BRICK;
    for (int z = 0; z < nz; z++)
        for (int y = 0; y < ny; y++)
            eval_line(g, x0, nx, y0 + y, z0 + z, v + SVO_BRICK * (y + SVO_BRICK * z));
    return brick_stats(v, sum, mn, mx);
}

static int slot_push(row_slot *s, const int32_t b[3])
{
    if (s->count == s->capacity) {
        size_t cap = s->capacity ? 2 * s->capacity : 16;
        int32_t *c = realloc(s->coords, cap * 3 * sizeof *c);
        if (!c)
            return 0;
        s->coords = c;
        s->capacity = cap;
    }
    memcpy(s->coords + 3 * s->count, b, 3 * sizeof *b);
    s->count++;
    return 1;
}

/* A brick row: whole lines of voxels along x through the row kernel (16 voxels a step on
 * AVX-512, across brick boundaries), spread into the row's bricks, the empty ones dropped. */
static int compute_row(const gen_shared *g, uint64_t r, row_slot *s)
{
    const svo_gen_options *o = &g->opt;
    s->count = 0;
    s->active = 0;
    s->sum = 0.0;
    s->min = INFINITY;
    s->max = -INFINITY;
    int32_t b[3] = {0, (int32_t)(r % (uint64_t)g->nb[1]), (int32_t)(r / (uint64_t)g->nb[1])};
    size_t nbx = (size_t)g->nb[0];
    /* Reused: a fresh allocation of this size is an mmap, and its page faults cost about
     * a tenth of the generator's time at 512^3. */
    if (!s->scratch) {
        s->scratch = malloc((nbx * SVO_BRICK_VOXELS + (size_t)o->dims[0]) * sizeof(float));
        if (!s->scratch)
            return 0;
    }
    float *bricks = s->scratch;
    float *line = bricks + nbx * SVO_BRICK_VOXELS;
    int32_t y0 = b[1] * SVO_BRICK, z0 = b[2] * SVO_BRICK;
    int ny = o->dims[1] - y0 < SVO_BRICK ? o->dims[1] - y0 : SVO_BRICK;
    int nz = o->dims[2] - z0 < SVO_BRICK ? o->dims[2] - z0 : SVO_BRICK;
    size_t full = (size_t)o->dims[0] / SVO_BRICK; /* bricks whole along x */
    /* Only a row with partial bricks leaves voxels unwritten. */
    if (full < nbx || ny < SVO_BRICK || nz < SVO_BRICK)
        memset(bricks, 0, nbx * SVO_BRICK_VOXELS * sizeof(float));
    for (int z = 0; z < nz; z++)
        for (int y = 0; y < ny; y++) {
            eval_line(g, 0, o->dims[0], y0 + y, z0 + z, line);
            float *dst = bricks + SVO_BRICK * (y + SVO_BRICK * z);
            /* A constant size, so the copy of a brick line is two moves, not a call. */
            for (size_t bx = 0; bx < full; bx++)
                memcpy(dst + bx * SVO_BRICK_VOXELS, line + bx * SVO_BRICK,
                       SVO_BRICK * sizeof(float));
            if (full < nbx)
                memcpy(dst + full * SVO_BRICK_VOXELS, line + full * SVO_BRICK,
                       (size_t)(o->dims[0] % SVO_BRICK) * sizeof(float));
        }
    int ok = 1;
    for (b[0] = 0; b[0] < g->nb[0] && ok; b[0]++) {
        const float *v = bricks + (size_t)b[0] * SVO_BRICK_VOXELS;
        uint64_t a = brick_stats(v, &s->sum, &s->min, &s->max);
        if (a) {
            s->active += a;
            ok = slot_push(s, b);
        }
    }
    return ok;
}

/* Bytes of the volume's brick values prefaulted ahead of the collector's copy. */
#define PREFAULT_AHEAD ((size_t)8 << 20)

/* Makes sure bytes [0, need) of the volume's brick values are backed by pages, prefaulting
 * up to PREFAULT_AHEAD past it (within the capacity) in one call. The collector's copy
 * into the freshly grown array otherwise takes a page fault per 4 KiB, and on the 2-core
 * dev VM (a PVM guest) those are dear: perf record of svo-gen --res 512 --threads 1 put
 * 20% of the process in svo_gen_volume's memcpy of the 107k bricks (220 MB), nearly all of
 * it in exc_page_fault. MADV_POPULATE_WRITE (Linux 5.14) maps the pages in one call: a
 * 220 MB memcpy into fresh memory took 0.37-0.46 s of CPU after it against 0.87-0.88 s
 * without (a second pass over the same memory: 0.03-0.05 s; what is left is the host
 * backing each new page, which the guest cannot avoid). Transparent huge pages, alone or
 * with it, were slower in svo-gen (direct compaction: more system time), so none here.
 * Advice only: where it fails or is missing, the copy faults the pages in as before. */
static void prefault(const svo_volume *vol, size_t *done, size_t need)
{
#if defined(__linux__) && defined(MADV_POPULATE_WRITE)
    size_t cap = vol->brick_capacity * SVO_BRICK_VOXELS * sizeof(float);
    if (need <= *done || !vol->brick_values)
        return;
    const uintptr_t page = 4096;
    uintptr_t base = (uintptr_t)vol->brick_values;
    uintptr_t b = (base + *done + page - 1) & ~(page - 1);
    size_t want = need + PREFAULT_AHEAD < cap ? need + PREFAULT_AHEAD : cap;
    uintptr_t e = (base + want) & ~(page - 1);
    if (e > b)
        (void)madvise((void *)b, (size_t)(e - b), MADV_POPULATE_WRITE);
    *done = want;
#else
    (void)vol;
    (void)done;
    (void)need;
#endif
}

static void *worker(void *arg)
{
    gen_shared *g = arg;
    pthread_mutex_lock(&g->mutex);
    for (;;) {
        while (!g->stop && g->next_row < g->rows && g->next_row >= g->committed + g->window)
            pthread_cond_wait(&g->row_free, &g->mutex);
        if (g->stop || g->next_row >= g->rows)
            break;
        uint64_t r = g->next_row++;
        row_slot *s = &g->slots[r % g->window];
        pthread_mutex_unlock(&g->mutex);
        int ok = compute_row(g, r, s);
        pthread_mutex_lock(&g->mutex);
        if (!ok) {
            g->stop = 1;
            g->status = SVO_ERR_NOMEM;
            pthread_cond_broadcast(&g->row_free);
        }
        s->done = 1;
        pthread_cond_broadcast(&g->row_done);
    }
    pthread_mutex_unlock(&g->mutex);
    return NULL;
}

/* Estimated bytes of stored bricks, from whole bricks sampled evenly over the brick
 * order. Used only when the worst case is over the limit. */
static uint64_t estimate_bytes(const gen_shared *g, uint64_t total, uint64_t *sampled)
{
    float brick[SVO_BRICK_VOXELS];
    uint64_t n = total < ESTIMATE_SAMPLES ? total : ESTIMATE_SAMPLES, hits = 0;
    uint64_t nbx = (uint64_t)g->nb[0], nby = (uint64_t)g->nb[1];
    for (uint64_t s = 0; s < n; s++) {
        /* total <= 2^39 and s < 2^11: the product fits. Offset by half a stride so the
         * samples are not all on the volume's faces. */
        uint64_t key = (2 * s + 1) * total / (2 * n);
        int32_t b[3] = {(int32_t)(key % nbx), (int32_t)(key / nbx % nby),
                        (int32_t)(key / nbx / nby)};
        double sum = 0.0;
        float mn = INFINITY, mx = -INFINITY;
        hits += fill_brick(g, b, brick, &sum, &mn, &mx) > 0;
    }
    *sampled = n;
    /* A margin of 25% plus 1% of the worst case for what the sample missed. */
    double frac = (double)hits / (double)n * 1.25 + 0.01;
    if (frac > 1.0)
        frac = 1.0;
    return (uint64_t)(frac * (double)total * (double)BRICK_BYTES);
}

static void free_slots(row_slot *slots, uint64_t n)
{
    if (!slots)
        return;
    for (uint64_t i = 0; i < n; i++) {
        free(slots[i].coords);
        free(slots[i].scratch);
    }
    free(slots);
}

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void gen_free(gen_shared *g)
{
    free_slots(g->slots, g->window);
    free(g);
}

/* Resolves the options and knobs, seeds the noise, picks the row kernel and sizes the work
 * into *out (allocated; gen_free). */
static svo_status gen_new(const svo_gen_options *opt, const svo_gen_knobs *knobs,
                          gen_shared **out, svo_error *err)
{
    gen_shared *g = calloc(1, sizeof *g);
    if (!g)
        return svo_error_set(err, SVO_ERR_NOMEM, "out of memory");
    svo_status st = svo_gen_options_resolve_knobs(opt, knobs, &g->opt, &g->knobs, err);
    if (st != SVO_OK) {
        free(g);
        return st;
    }
    const svo_gen_options *o = &g->opt;
    g->t0 = now_seconds();
    svo_noise_init(&g->noise, o->seed);
    svo_noise_octaves_init(&g->oct, o->octaves, o->persistence, o->scale, o->low, o->high);
    st = svo_noise_rows_init(&g->kern, &g->noise, &g->oct, (svo_noise_kernel)g->knobs.kernel,
                             o->threshold, !g->knobs.no_early_exit, err);
    if (st != SVO_OK) {
        free(g);
        return st;
    }
    for (int a = 0; a < 3; a++)
        g->nb[a] = (o->dims[a] + SVO_BRICK - 1) / SVO_BRICK;
    g->total = (uint64_t)g->nb[0] * (uint64_t)g->nb[1] * (uint64_t)g->nb[2];
    g->rows = (uint64_t)g->nb[1] * (uint64_t)g->nb[2];
    g->threads = o->threads;
    if ((uint64_t)g->threads > g->rows)
        g->threads = (int)g->rows;
    g->window = 2 * (uint64_t)g->threads;
    if (g->window > g->rows)
        g->window = g->rows;
    *out = g;
    return SVO_OK;
}

/* Refuses (SVO_ERR_LIMIT) a request whose stored bricks would exceed max_bytes, estimated
 * from a sample only when the worst case is over it. */
static svo_status check_size(const gen_shared *g, svo_error *err)
{
    const svo_gen_options *o = &g->opt;
    uint64_t worst = g->total * BRICK_BYTES;
    if (worst <= o->max_bytes)
        return SVO_OK;
    uint64_t sampled = 0, est = estimate_bytes(g, g->total, &sampled);
    if (est <= o->max_bytes)
        return SVO_OK;
    return svo_error_set(err, SVO_ERR_LIMIT,
                         "dims %dx%dx%d: the stored bricks would need about %llu bytes "
                         "(estimated from %llu sampled bricks; worst case %llu), over the "
                         "limit of %llu bytes",
                         (int)o->dims[0], (int)o->dims[1], (int)o->dims[2],
                         (unsigned long long)est, (unsigned long long)sampled,
                         (unsigned long long)worst, (unsigned long long)o->max_bytes);
}

/* Statistics of the rows appended so far, combined in row order. */
typedef struct row_totals {
    uint64_t active;
    double sum;
    float min, max;
} row_totals;

/* Appends a finished row's bricks to vol. The workers' bricks are valid by construction
 * (ascending, non-empty, values finite and > threshold >= 0, zero outside dims), so they
 * are copied directly: svo_volume_add_brick's per-voxel checks were a tenth of the time,
 * serial here. */
static svo_status append_row(svo_volume *vol, const row_slot *s, size_t *prefaulted,
                             svo_error *err)
{
    if (!s->count)
        return SVO_OK;
    if (vol->brick_count + s->count > vol->brick_capacity) {
        size_t want = vol->brick_capacity ? 2 * vol->brick_capacity : 1024;
        if (want < vol->brick_count + s->count)
            want = vol->brick_count + s->count;
        svo_status st = svo_volume_reserve(vol, want, err);
        if (st != SVO_OK)
            return st;
    }
    prefault(vol, prefaulted, (vol->brick_count + s->count) * SVO_BRICK_VOXELS * sizeof(float));
    memcpy(vol->brick_coords + 3 * vol->brick_count, s->coords, s->count * 3 * sizeof(int32_t));
    float *dst = vol->brick_values + (size_t)SVO_BRICK_VOXELS * vol->brick_count;
    for (size_t i = 0; i < s->count; i++)
        memcpy(dst + (size_t)SVO_BRICK_VOXELS * i,
               s->scratch + (size_t)SVO_BRICK_VOXELS * (size_t)s->coords[3 * i],
               SVO_BRICK_VOXELS * sizeof(float));
    vol->brick_count += s->count;
    return SVO_OK;
}

/* The calling thread's part: takes the rows in order as the workers finish them, appends
 * them to vol and frees their slots; stops the workers on the first failure. */
static svo_status collect_rows(gen_shared *g, svo_volume *vol, row_totals *tot, svo_error *err)
{
    const svo_gen_options *o = &g->opt;
    uint64_t bricks_limit = o->max_bytes / BRICK_BYTES;
    size_t prefaulted = 0;
    for (uint64_t r = 0; r < g->rows; r++) {
        row_slot *s = &g->slots[r % g->window];
        pthread_mutex_lock(&g->mutex);
        while (!s->done && !g->stop)
            pthread_cond_wait(&g->row_done, &g->mutex);
        int stopped = g->stop;
        svo_status wst = g->status;
        pthread_mutex_unlock(&g->mutex);
        if (stopped)
            return svo_error_set(err, wst ? wst : SVO_ERR_NOMEM, "out of memory in a worker");
        svo_status st = append_row(vol, s, &prefaulted, err);
        if (st == SVO_OK && vol->brick_count > bricks_limit)
            st = svo_error_set(err, SVO_ERR_LIMIT,
                               "dims %dx%dx%d: the stored bricks outgrew the limit of %llu bytes "
                               "at row %llu of %llu",
                               (int)o->dims[0], (int)o->dims[1], (int)o->dims[2],
                               (unsigned long long)o->max_bytes, (unsigned long long)r,
                               (unsigned long long)g->rows);
        /* Row order, so the floating-point sums are the same for any thread count. */
        tot->active += s->active;
        tot->sum += s->sum;
        if (s->min < tot->min)
            tot->min = s->min;
        if (s->max > tot->max)
            tot->max = s->max;
        pthread_mutex_lock(&g->mutex);
        s->done = 0;
        g->committed = r + 1;
        if (st != SVO_OK)
            g->stop = 1;
        pthread_cond_broadcast(&g->row_free);
        pthread_mutex_unlock(&g->mutex);
        if (st != SVO_OK)
            return st;
        if (o->progress)
            o->progress((double)(r + 1) / (double)g->rows, o->user);
    }
    return SVO_OK;
}

/* Starts the workers, collects their rows into vol and joins them. */
static svo_status run_workers(gen_shared *g, svo_volume *vol, row_totals *tot, svo_error *err)
{
    pthread_t *tid = calloc((size_t)g->threads, sizeof *tid);
    if (!tid)
        return svo_error_set(err, SVO_ERR_NOMEM, "out of memory");
    pthread_mutex_init(&g->mutex, NULL);
    pthread_cond_init(&g->row_free, NULL);
    pthread_cond_init(&g->row_done, NULL);
    int started = 0;
    for (; started < g->threads; started++)
        if (pthread_create(&tid[started], NULL, worker, g) != 0)
            break;
    svo_status st;
    if (started == 0)
        st = svo_error_set(err, SVO_ERR_NOMEM, "could not start a worker thread");
    else
        st = collect_rows(g, vol, tot, err);
    for (int i = 0; i < started; i++)
        pthread_join(tid[i], NULL);
    pthread_cond_destroy(&g->row_done);
    pthread_cond_destroy(&g->row_free);
    pthread_mutex_destroy(&g->mutex);
    free(tid);
    return st;
}

static void fill_stats(const gen_shared *g, const row_totals *tot, const svo_volume *vol,
                       svo_gen_stats *stats)
{
    const svo_gen_options *o = &g->opt;
    memset(stats, 0, sizeof *stats);
    stats->voxels = (uint64_t)o->dims[0] * (uint64_t)o->dims[1] * (uint64_t)o->dims[2];
    stats->active_voxels = tot->active;
    stats->empty_voxels = stats->voxels - tot->active;
    stats->min = tot->active ? tot->min : 0.0f;
    stats->max = tot->active ? tot->max : 0.0f;
    stats->sum = tot->sum;
    stats->mean = tot->active ? tot->sum / (double)tot->active : 0.0;
    stats->bricks = vol->brick_count;
    stats->bricks_total = g->total;
    stats->evaluations = stats->voxels * (uint64_t)o->octaves;
    stats->threads = g->threads;
    stats->kernel = (int)g->kern.kernel;
    stats->seconds = now_seconds() - g->t0;
}

svo_status svo_gen_volume_knobs(const svo_gen_options *opt, const svo_gen_knobs *knobs,
                                svo_volume *out, svo_gen_stats *stats, svo_error *err)
{
    if (!opt || !out)
        return svo_error_set(err, SVO_ERR_ARG, "svo_gen_volume: NULL argument");
    gen_shared *g = NULL;
    svo_status st = gen_new(opt, knobs, &g, err);
    if (st != SVO_OK)
        return st;
    if ((st = check_size(g, err)) != SVO_OK) {
        gen_free(g);
        return st;
    }
    svo_volume vol = {0};
    row_totals tot = {0, 0.0, INFINITY, -INFINITY};
    g->slots = calloc(g->window, sizeof *g->slots);
    if (!g->slots)
        st = svo_error_set(err, SVO_ERR_NOMEM, "out of memory");
    else if ((st = svo_volume_init(&vol, g->opt.dims, err)) == SVO_OK &&
             (st = svo_volume_set_voxel_size(&vol, g->opt.voxel_size, NULL, err)) == SVO_OK)
        st = run_workers(g, &vol, &tot, err);
    if (st == SVO_OK && stats)
        fill_stats(g, &tot, &vol, stats);
    gen_free(g);
    if (st != SVO_OK) {
        svo_volume_free(&vol);
        memset(out, 0, sizeof *out);
        return st;
    }
    *out = vol;
    return SVO_OK;
}

svo_status svo_gen_volume(const svo_gen_options *opt, svo_volume *out, svo_gen_stats *stats,
                          svo_error *err)
{
    return svo_gen_volume_knobs(opt, NULL, out, stats, err);
}
