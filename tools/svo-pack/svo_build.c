/* Bottom-up octree build. Each 8^3 brick is reduced on its own (voxels -> 4^3 -> 2^3 -> 1
 * node), bricks are combined in Morton order above that, and every parent's group goes to a
 * pool in post-order. One pre-order pass then writes the array of svo_packed.h. Nothing is
 * inserted from the root, and empty space is never visited: absent bricks are empty nodes. */
#include "svo_build.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "svo_io.h"

enum { NODE_EMPTY = 0, NODE_LEAF = 1, NODE_PARENT = 2 };

/* What a finished subtree tells its parent. qmin/qmax/full describe the original voxels
 * it covers, so that repeated tolerance merges never drift further than the tolerance. */
typedef struct node {
    int kind;
    int32_t q;        /* leaf value */
    uint32_t group;   /* parent: pool group index */
    uint32_t groups;  /* parent: groups in its subtree, its own included */
    int32_t qmin, qmax;
    int full;         /* no empty voxel inside */
    double qsum;      /* sum of q over covered voxels, empty = 0 */
} node;

/* The pool of groups, shared by the build threads: fixed segments of SEG_GROUPS groups
 * (2 MiB), each handed whole to one thread, so a thread's groups never move and no thread
 * waits for another. Group g is at segs[g >> SEG_SHIFT], slot (g & SEG_MASK) * 8. */
enum { SEG_SHIFT = 16, SEG_GROUPS = 1 << SEG_SHIFT, SEG_MASK = SEG_GROUPS - 1 };

typedef struct pool {
    int32_t **segs;
    uint32_t **sizes;        /* per group, as segs: the groups in its subtree */
    size_t seg_capacity;     /* entries in segs: enough for the worst case */
    atomic_size_t segs_used;
    atomic_size_t bricks_done;
} pool;

typedef struct builder {
    const svo_build_options *opt;
    uint32_t depth;
    int max_depth;      /* levels deeper than this only summarise */
    double scale;
    double inv_scale;
    int64_t tol_q;
    pool *pool;
    size_t cur, end;    /* this thread's free groups [cur, end) in its current segment */
    size_t groups;      /* groups this thread made */
    const svo_volume *vol;
    const svo_volume_records *recs; /* non-NULL: bricks come from here, expanded one by one */
    size_t brick_count;
    uint64_t *codes;    /* Morton code per brick, sorted */
    size_t *order;      /* brick index per sorted position */
    int reports;        /* this thread calls opt->progress */
    svo_status st;
    svo_error *err;
} builder;

static inline int32_t *group_at(const pool *p, size_t g)
{
    return p->segs[g >> SEG_SHIFT] + ((g & SEG_MASK) << 3);
}

static inline uint32_t *size_at(const pool *p, size_t g)
{
    return p->sizes[g >> SEG_SHIFT] + (g & SEG_MASK);
}

/* A fresh group for this thread; returns its index (b->st says whether it worked). */
static size_t group_new(builder *b)
{
    if (b->cur == b->end) {
        size_t s = atomic_fetch_add(&b->pool->segs_used, 1);
        /* Aligned to a huge page, so that the hint below can take the segment whole. */
        void *mem = NULL;
        if (s < b->pool->seg_capacity && posix_memalign(&mem, (size_t)2 << 20, (size_t)SEG_GROUPS * 8 * sizeof(int32_t)) != 0)
            mem = NULL;
        int32_t *seg = mem;
        uint32_t *sz = seg ? malloc((size_t)SEG_GROUPS * sizeof *sz) : NULL;
        if (!sz) {
            free(seg);
            b->st = svo_error_set(b->err, SVO_ERR_NOMEM, "pack: out of memory for %zu groups",
                                  (s + 1) * (size_t)SEG_GROUPS);
            return 0;
        }
        svo_advise_huge(seg, (size_t)SEG_GROUPS * 8 * sizeof *seg);
        b->pool->segs[s] = seg;
        b->pool->sizes[s] = sz;
        b->cur = s * SEG_GROUPS;
        b->end = b->cur + SEG_GROUPS;
    }
    b->groups++;
    return b->cur++;
}

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static uint64_t spread3(uint32_t v)
{
    uint64_t x = v & 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffULL;
    x = (x | x << 16) & 0x1f0000ff0000ffULL;
    x = (x | x << 8) & 0x100f00f00f00f00fULL;
    x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
    x = (x | x << 2) & 0x1249249249249249ULL;
    return x;
}

/* x is the high bit of each octant triple, as in the child index. */
static uint64_t morton3(const int32_t c[3])
{
    return spread3((uint32_t)c[0]) << 2 | spread3((uint32_t)c[1]) << 1 | spread3((uint32_t)c[2]);
}

static uint32_t pool_add(builder *b, const node ch[8])
{
    size_t id = group_new(b);
    if (b->st != SVO_OK)
        return 0;
    int32_t *g = group_at(b->pool, id);
    uint32_t size = 1;
    for (int i = 0; i < 8; i++) {
        g[i] = ch[i].kind == NODE_PARENT ? (int32_t)ch[i].group + 1 : ch[i].kind == NODE_LEAF ? -ch[i].q : 0;
        size += ch[i].kind == NODE_PARENT ? ch[i].groups : 0;
    }
    *size_at(b->pool, id) = size;
    return (uint32_t)id;
}

/* Combines 8 children at level `level` + 1 into the node at `level`. */
static node combine(builder *b, const node ch[8], int level, int64_t child_voxels, int force_group)
{
    node n = {0};
    n.qmin = INT32_MAX;
    n.qmax = 0;
    n.full = 1;
    int empties = 0, leaves = 0;
    for (int i = 0; i < 8; i++) {
        n.qsum += ch[i].qsum;
        n.full &= ch[i].full;
        if (ch[i].kind == NODE_EMPTY) {
            empties++;
            continue;
        }
        leaves += ch[i].kind == NODE_LEAF;
        if (ch[i].qmin < n.qmin)
            n.qmin = ch[i].qmin;
        if (ch[i].qmax > n.qmax)
            n.qmax = ch[i].qmax;
    }
    if (level > b->max_depth) {
        /* Below the level of detail: only the summary matters. */
        n.kind = empties == 8 ? NODE_EMPTY : NODE_LEAF;
        return n;
    }
    if (level == b->max_depth && !force_group) {
        if (empties == 8)
            return n;
        double mean = n.qsum / (double)(8 * child_voxels);
        int64_t q = llround(mean);
        n.kind = NODE_LEAF;
        n.q = (int32_t)(q < 1 ? 1 : q);
        return n;
    }
    if (empties == 8 && !force_group) {
        n.kind = NODE_EMPTY;
        return n;
    }
    if (leaves == 8 && n.full && (int64_t)n.qmax - n.qmin <= b->tol_q && !force_group) {
        /* The mean of all covered voxels lies in [qmin, qmax], so no voxel moves by more than
         * qmax - qmin <= tolerance. */
        n.kind = NODE_LEAF;
        n.q = (int32_t)llround(n.qsum / (double)(8 * child_voxels));
        return n;
    }
    n.kind = NODE_PARENT;
    n.group = pool_add(b, ch);
    n.groups = b->st == SVO_OK ? *size_at(b->pool, n.group) : 0;
    return n;
}

static int32_t quantize(const builder *b, float d)
{
    if (!(d > 0.0f && d > b->opt->threshold))
        return 0;
    double qd = (double)d * b->inv_scale;
    return qd < 1.0 ? 1 : (int32_t)(qd + 0.5); /* qd <= 2^30: no overflow */
}

/* The first reduction at full depth: 8 voxel values (q, 0 = empty) into their parent. The
 * same rules as combine(), on plain ints, because this runs for every 2^3 cell of every
 * stored brick (six cells in seven of the work). */
static node combine_voxels(builder *b, const int32_t q[8])
{
    node n = {0};
    int empties = 0;
    int64_t sum = 0;
    int32_t mn = INT32_MAX, mx = 0;
    for (int c = 0; c < 8; c++) {
        int32_t v = q[c];
        empties += v == 0;
        sum += v;
        if (v && v < mn)
            mn = v;
        if (v > mx)
            mx = v;
    }
    n.qmin = mn;
    n.qmax = mx;
    n.full = empties == 0;
    n.qsum = (double)sum;
    if (empties == 8)
        return n;
    if (empties == 0 && (int64_t)mx - mn <= b->tol_q) {
        n.kind = NODE_LEAF;
        n.q = (int32_t)((sum + 4) / 8); /* round half up: the mean lies in [mn, mx] */
        return n;
    }
    n.kind = NODE_PARENT;
    size_t id = group_new(b);
    if (b->st != SVO_OK)
        return n;
    n.group = (uint32_t)id;
    n.groups = 1;
    *size_at(b->pool, id) = 1;
    int32_t *g = group_at(b->pool, id);
    for (int c = 0; c < 8; c++)
        g[c] = -q[c];
    return n;
}

/* Reduces one brick (8^3 values, or the top-left e^3 of it when the root is smaller) to the
 * node at `level`, the level whose nodes have edge e. */
static node reduce_brick(builder *b, const float *vals, int e, int level, int is_root)
{
    node buf[2][SVO_BRICK_VOXELS];
    node *cur = buf[0], *next = buf[1];
    int64_t child_voxels = 1;
    int edge = e;
    if (e == SVO_BRICK && !is_root && b->max_depth == (int)b->depth) {
        for (int z = 0; z < 4; z++)
            for (int y = 0; y < 4; y++)
                for (int x = 0; x < 4; x++) {
                    int32_t q[8];
                    for (int c = 0; c < 8; c++) {
                        int cx = 2 * x + (c >> 2 & 1), cy = 2 * y + (c >> 1 & 1), cz = 2 * z + (c & 1);
                        q[c] = quantize(b, vals[cx + SVO_BRICK * (cy + SVO_BRICK * cz)]);
                    }
                    cur[x + 4 * (y + 4 * z)] = combine_voxels(b, q);
                    if (b->st != SVO_OK)
                        return cur[0];
                }
        child_voxels = 8;
        edge = 4;
    } else {
        for (int z = 0; z < e; z++)
            for (int y = 0; y < e; y++)
                for (int x = 0; x < e; x++) {
                    node *n = &cur[x + e * (y + e * z)];
                    memset(n, 0, sizeof *n);
                    int32_t q = quantize(b, vals[x + SVO_BRICK * (y + SVO_BRICK * z)]);
                    if (q) {
                        n->kind = NODE_LEAF;
                        n->q = n->qmin = n->qmax = q;
                        n->full = 1;
                        n->qsum = q;
                    } else {
                        n->qmin = INT32_MAX;
                    }
                }
    }
    /* Nodes of edge h sit log2(h) levels below the cube's own level. */
    for (; edge > 1; edge /= 2) {
        int h = edge / 2, this_level = level;
        for (int k = h; k > 1; k /= 2)
            this_level++;
        for (int z = 0; z < h; z++)
            for (int y = 0; y < h; y++)
                for (int x = 0; x < h; x++) {
                    node ch[8];
                    for (int c = 0; c < 8; c++) {
                        int cx = 2 * x + (c >> 2 & 1), cy = 2 * y + (c >> 1 & 1), cz = 2 * z + (c & 1);
                        ch[c] = cur[cx + edge * (cy + edge * cz)];
                    }
                    next[x + h * (y + h * z)] =
                        combine(b, ch, this_level, child_voxels, is_root && h == 1);
                    if (b->st != SVO_OK)
                        return next[0];
                }
        child_voxels *= 8;
        node *t = cur;
        cur = next;
        next = t;
    }
    return cur[0];
}

/* Builds the node at `level` over the sorted bricks [lo, hi), all inside it. */
static node build_range(builder *b, int level, size_t lo, size_t hi)
{
    node n = {0};
    n.qmin = INT32_MAX;
    if ((lo == hi && level > 0) || b->st != SVO_OK)
        return n;
    int brick_level = (int)b->depth - 3;
    if (level == brick_level) {
        size_t i = b->order[lo];
        float tmp[SVO_BRICK_VOXELS];
        const float *vals = &tmp[0];
        if (b->recs)
            svo_volume_records_brick(b->recs, i, tmp);
        else
            vals = &b->vol->brick_values[i * SVO_BRICK_VOXELS];
        node r = reduce_brick(b, vals, SVO_BRICK, level, level == 0);
        size_t done = atomic_fetch_add_explicit(&b->pool->bricks_done, 1, memory_order_relaxed) + 1;
        if (b->reports && b->opt->progress && (done & 1023) == 0)
            b->opt->progress(0.9 * (double)done / (double)b->brick_count, b->opt->user);
        return r;
    }
    int shift = 3 * (brick_level - level - 1);
    node ch[8];
    size_t start = lo;
    for (int o = 0; o < 8; o++) {
        size_t end = start;
        while (end < hi && (int)((b->codes[end] >> shift) & 7) == o)
            end++;
        ch[o] = build_range(b, level + 1, start, end);
        start = end;
    }
    int64_t child_voxels = (int64_t)1 << (3 * ((int)b->depth - level - 1));
    return combine(b, ch, level, child_voxels, level == 0);
}

typedef struct coded { uint64_t code; size_t index; } coded;

static int compare_coded(const void *a, const void *b)
{
    uint64_t x = ((const coded *)a)->code, y = ((const coded *)b)->code;
    return x < y ? -1 : x > y;
}

/* The quantization pass: the largest kept density and the kept voxel count, over brick
 * ranges on threads. */
typedef struct scan_job {
    const svo_volume *vol;
    const svo_volume_records *recs;
    float floor_value;
    size_t n;
    int parts;
    float vmax[SVO_IO_MAX_THREADS];
    uint64_t active[SVO_IO_MAX_THREADS];
} scan_job;

static void scan_range(void *ctx, int t)
{
    scan_job *j = ctx;
    size_t lo = j->n * (size_t)t / (size_t)j->parts, hi = j->n * (size_t)(t + 1) / (size_t)j->parts;
    float vmax = 0.0f, floor_value = j->floor_value;
    uint64_t active = 0;
    if (j->recs) {
        for (size_t b = lo; b < hi; b++) {
            const unsigned char *rec = j->recs->data + j->recs->offsets[b];
            uint32_t count = svo_get_u32(rec + 12);
            for (uint32_t k = 0; k < count; k++) {
                float d = svo_get_f32(rec + 80 + 4 * (size_t)k);
                int on = d > floor_value;
                float kept = on ? d : 0.0f;
                active += (uint64_t)on;
                vmax = kept > vmax ? kept : vmax;
            }
        }
    } else {
        /* Branch-free so that it vectorises: this pass reads every stored voxel. */
        const float *v = j->vol->brick_values;
        for (size_t i = lo * SVO_BRICK_VOXELS; i < hi * SVO_BRICK_VOXELS; i++) {
            float d = v[i];
            int on = d > floor_value;
            float kept = on ? d : 0.0f;
            active += (uint64_t)on;
            vmax = kept > vmax ? kept : vmax;
        }
    }
    j->vmax[t] = vmax;
    j->active[t] = active;
}

/* The subtrees at one level, built on threads: each takes the next unbuilt subtree. */
typedef struct task_job {
    builder *b;          /* one per thread, b[0] the caller's */
    int level;
    size_t count;        /* subtrees: 8^level */
    size_t *lo;          /* count + 1 brick bounds */
    node *out;
    atomic_size_t next;
} task_job;

static void task_run(void *ctx, int t)
{
    task_job *j = ctx;
    builder *b = &j->b[t];
    for (;;) {
        size_t k = atomic_fetch_add(&j->next, 1);
        if (k >= j->count || b->st != SVO_OK)
            break;
        j->out[k] = build_range(b, j->level, j->lo[k], j->lo[k + 1]);
    }
}

/* The tree over all bricks: the subtrees of one level on threads, the levels above on the
 * caller's builder, exactly as build_range would combine them. */
static node build_parallel(builder *bs, int threads, svo_error *errs)
{
    builder *b = &bs[0];
    int brick_level = (int)b->depth - 3;
    int level = brick_level < 2 ? brick_level : 2;
    if (threads < 2 || level < 1)
        return build_range(b, 0, 0, b->brick_count);
    size_t count = (size_t)1 << (3 * level);
    size_t *lo = malloc((count + 1) * sizeof *lo);
    node *out = malloc(count * sizeof *out);
    node root = {0};
    if (!lo || !out) {
        free(lo);
        free(out);
        b->st = svo_error_set(b->err, SVO_ERR_NOMEM, "pack: out of memory");
        return root;
    }
    int shift = 3 * (brick_level - level);
    size_t at = 0;
    for (size_t k = 0; k < count; k++) {
        lo[k] = at;
        while (at < b->brick_count && (b->codes[at] >> shift) == k)
            at++;
    }
    lo[count] = at;
    task_job job;
    job.b = bs;
    job.level = level;
    job.count = count;
    job.lo = lo;
    job.out = out;
    atomic_init(&job.next, 0);
    for (int t = 1; t < threads; t++) {
        bs[t] = *b;
        bs[t].cur = bs[t].end = 0;
        bs[t].groups = 0;
        bs[t].reports = 0;
        bs[t].err = &errs[t];
    }
    svo_io_parallel(threads, task_run, &job);
    for (int t = 1; t < threads; t++)
        if (bs[t].st != SVO_OK && b->st == SVO_OK) {
            b->st = bs[t].st;
            if (b->err)
                *b->err = errs[t];
        }
    /* The levels above, as build_range does them. */
    for (int lv = level - 1; lv >= 0 && b->st == SVO_OK; lv--) {
        size_t nodes = (size_t)1 << (3 * lv);
        int64_t child_voxels = (int64_t)1 << (3 * ((int)b->depth - lv - 1));
        for (size_t k = 0; k < nodes && b->st == SVO_OK; k++)
            out[k] = combine(b, &out[8 * k], lv, child_voxels, lv == 0);
    }
    root = out[0];
    free(lo);
    free(out);
    return root;
}

/* A built tree, before it becomes an array. */
typedef struct tree {
    pool pl;
    size_t segs;         /* segments allocated */
    node root;
    size_t groups;       /* groups in the tree: the array holds 8 ints each */
    double scale;
    double t0, t1;
    uint64_t sort_bytes;
} tree;

static void tree_free(tree *t)
{
    for (size_t i = 0; i < t->segs; i++) {
        free(t->pl.segs[i]);
        free(t->pl.sizes[i]);
    }
    free(t->pl.segs);
    free(t->pl.sizes);
    memset(t, 0, sizeof *t);
}

static svo_status build_tree(const svo_volume *vol, const svo_volume_records *recs,
                             const svo_build_options *opt, uint32_t *depth_out, tree *tr,
                             svo_build_stats *s, svo_error *err)
{
    memset(tr, 0, sizeof *tr);
    if (!isfinite(opt->threshold) || !isfinite(opt->tolerance) || opt->tolerance < 0.0f)
        return svo_error_set(err, SVO_ERR_ARG, "pack: threshold and tolerance must be finite, tolerance >= 0");
    uint32_t depth = 1;
    int32_t maxdim = vol->dims[0];
    for (int a = 1; a < 3; a++)
        if (vol->dims[a] > maxdim)
            maxdim = vol->dims[a];
    while (((int64_t)1 << depth) < maxdim)
        depth++;
    if (depth > SVO_MAX_DEPTH)
        return svo_error_set(err, SVO_ERR_LIMIT, "pack: a %d voxel edge needs depth %u, beyond %d",
                             maxdim, depth, SVO_MAX_DEPTH);
    if (opt->max_depth < 0 || opt->max_depth > (int)depth)
        return svo_error_set(err, SVO_ERR_ARG, "pack: max depth %d is not in 1..%u (this volume's depth)",
                             opt->max_depth, depth);
    *depth_out = depth;
    tr->t0 = now_seconds();
    size_t n = vol->brick_count;
    int threads = opt->threads > 0 ? opt->threads : n >= 256 ? svo_io_threads() : 1;
    if (threads > SVO_IO_MAX_THREADS)
        threads = SVO_IO_MAX_THREADS;

    pool *pl = &tr->pl;
    atomic_init(&pl->segs_used, 0);
    atomic_init(&pl->bricks_done, 0);
    builder bs[SVO_IO_MAX_THREADS];
    svo_error errs[SVO_IO_MAX_THREADS];
    builder *bp = &bs[0];
    memset(bs, 0, sizeof bs);
    bp->opt = opt;
    bp->depth = depth;
    bp->max_depth = opt->max_depth ? opt->max_depth : (int)depth;
    bp->vol = vol;
    bp->recs = recs;
    bp->brick_count = n;
    bp->pool = pl;
    bp->reports = 1;
    bp->st = SVO_OK;
    bp->err = err;

    /* Quantization: a power-of-two scale with max / scale <= 2^30. */
    float vmax = 0.0f, floor_value = opt->threshold > 0.0f ? opt->threshold : 0.0f;
    uint64_t active = 0;
    if (recs && floor_value == 0.0f) {
        vmax = recs->max; /* every stored value is > 0: the reader counted them */
        active = recs->active;
    } else if (n) {
        scan_job sj;
        sj.vol = vol;
        sj.recs = recs;
        sj.floor_value = floor_value;
        sj.n = n;
        sj.parts = threads;
        svo_io_parallel(threads, scan_range, &sj);
        for (int t = 0; t < threads; t++) {
            vmax = sj.vmax[t] > vmax ? sj.vmax[t] : vmax;
            active += sj.active[t];
        }
    }
    s->voxels_active = active;
    int e2 = 0;
    if (vmax > 0.0f)
        frexp((double)vmax, &e2);
    bp->scale = vmax > 0.0f ? ldexp(1.0, e2 - 30) : 1.0;
    bp->inv_scale = 1.0 / bp->scale;
    double tq = floor((double)opt->tolerance * bp->inv_scale);
    bp->tol_q = tq > (double)INT32_MAX ? INT32_MAX : (int64_t)tq;
    tr->scale = bp->scale;

    /* Morton order of the bricks. */
    coded *cd = n ? malloc(n * sizeof *cd) : NULL;
    bp->codes = n ? malloc(n * sizeof *bp->codes) : NULL;
    bp->order = n ? malloc(n * sizeof *bp->order) : NULL;
    /* The worst case: 1 + 8 + 64 groups inside each brick and one per level above it, and
     * a partly used segment per thread. */
    size_t worst = n * (73 + (size_t)depth) + 1;
    pl->seg_capacity = worst / SEG_GROUPS + (size_t)threads + 1;
    pl->segs = calloc(pl->seg_capacity, sizeof *pl->segs);
    pl->sizes = calloc(pl->seg_capacity, sizeof *pl->sizes);
    if ((n && (!cd || !bp->codes || !bp->order)) || !pl->segs || !pl->sizes) {
        free(cd);
        free(bp->codes);
        free(bp->order);
        tree_free(tr);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu bricks", n);
    }
    for (size_t i = 0; i < n; i++) {
        cd[i].code = morton3(&vol->brick_coords[3 * i]);
        cd[i].index = i;
    }
    if (n)
        qsort(cd, n, sizeof *cd, compare_coded);
    for (size_t i = 0; i < n; i++) {
        bp->codes[i] = cd[i].code;
        bp->order[i] = cd[i].index;
    }
    free(cd);
    tr->sort_bytes = n * (sizeof(coded) + sizeof(uint64_t) + sizeof(size_t));

    node root;
    if (depth <= 3) {
        /* The root cube fits in the single brick (0,0,0). */
        float vals[SVO_BRICK_VOXELS] = {0};
        if (n && recs)
            svo_volume_records_brick(recs, 0, vals);
        else if (n)
            memcpy(vals, vol->brick_values, sizeof vals);
        root = reduce_brick(bp, vals, 1 << depth, 0, 1);
    } else {
        root = build_parallel(bs, threads, errs);
    }
    free(bp->codes);
    free(bp->order);
    tr->segs = atomic_load(&pl->segs_used);
    if (tr->segs > pl->seg_capacity)
        tr->segs = pl->seg_capacity;
    if (bp->st == SVO_OK && root.kind != NODE_PARENT)
        bp->st = svo_error_set(err, SVO_ERR_ARG, "pack: internal error: root is not a parent");
    if (bp->st == SVO_OK && root.groups > ((size_t)INT32_MAX - 7) / 8)
        bp->st = svo_error_set(err, SVO_ERR_LIMIT, "pack: %u groups do not fit the format's 2^31 ints", root.groups);
    if (bp->st != SVO_OK) {
        tree_free(tr);
        return bp->st;
    }
    tr->root = root;
    tr->groups = root.groups;
    tr->t1 = now_seconds();
    s->voxels = (uint64_t)vol->dims[0] * (uint64_t)vol->dims[1] * (uint64_t)vol->dims[2];
    s->voxels_skipped = s->voxels - s->voxels_active;
    s->build_seconds = tr->t1 - tr->t0;
    return SVO_OK;
}

static void describe(svo_packed *out, const svo_volume *vol, uint32_t depth, const tree *tr,
                     const svo_build_stats *s)
{
    out->depth = depth;
    memcpy(out->dims, vol->dims, sizeof out->dims);
    memcpy(out->index_min, vol->index_min, sizeof out->index_min);
    memcpy(out->index_to_world, vol->index_to_world, sizeof out->index_to_world);
    svo_packed_update_world_box(out);
    out->value_scale = tr->scale;
    out->int_count = tr->groups * 8;
    out->parent_count = s->parents;
    out->leaf_count = s->leaves;
    out->empty_count = s->empties;
}

/* The pre-order array made group by group, in order: when group k is written, its
 * children's indices follow from the subtree sizes of the children before them, so the
 * array never needs to be held whole. The k-th parent met is group k. */
typedef struct emitter {
    const pool *pl;
    const int32_t *root;
    size_t groups;       /* in the tree */
    struct { const int32_t *g; int slot; size_t next; } stack[SVO_MAX_DEPTH + 1];
    int sp;              /* frames on the stack; the top's group was written last */
    size_t written;      /* groups written */
    svo_build_stats *s;
    svo_packed *desc;    /* non-NULL: its counts are set once the last group is out */
} emitter;

/* Writes group g (index k, its slots at level `level`) to dst and pushes its frame. */
static void emit_group(emitter *e, const int32_t *g, size_t k, int level, int32_t *dst)
{
    size_t child = k + 1;
    svo_build_stats *s = e->s;
    for (int i = 0; i < 8; i++) {
        int32_t v = g[i];
        if (v > 0) {
            dst[i] = (int32_t)(8 * child);
            child += *size_at(e->pl, (size_t)(v - 1));
            s->parents++;
            s->parents_at_level[level]++;
        } else {
            dst[i] = v;
            if (v < 0) {
                s->leaves++;
                s->leaves_at_level[level]++;
            } else {
                s->empties++;
            }
        }
    }
    e->stack[e->sp].g = g;
    e->stack[e->sp].slot = 0;
    e->stack[e->sp].next = k + 1;
    e->sp++;
    e->written++;
}

/* svo_packed_fill_fn: the next count / 8 groups. */
static svo_status emit_fill(void *user, int32_t *dst, size_t first, size_t count, svo_error *err)
{
    emitter *e = user;
    if (first != 8 * e->written || count % 8 != 0 || count / 8 > e->groups - e->written)
        return svo_error_set(err, SVO_ERR_ARG, "pack: internal error: ints %zu..%zu asked out of order",
                             first, first + count);
    for (size_t at = 0; at < count; at += 8) {
        if (e->written == 0) {
            emit_group(e, e->root, 0, 1, dst);
            continue;
        }
        /* The next group in pre-order: the next parent slot of the deepest open group. */
        for (;;) {
            if (e->sp == 0)
                return svo_error_set(err, SVO_ERR_ARG, "pack: internal error: the tree ends early");
            int top = e->sp - 1;
            if (e->stack[top].slot == 8) {
                e->sp--;
                continue;
            }
            int32_t v = e->stack[top].g[e->stack[top].slot++];
            if (v > 0) {
                size_t k = e->stack[top].next;
                e->stack[top].next += *size_at(e->pl, (size_t)(v - 1));
                emit_group(e, group_at(e->pl, (size_t)(v - 1)), k, top + 2, dst + at);
                break;
            }
        }
    }
    if (e->written == e->groups && e->desc) {
        e->desc->parent_count = e->s->parents;
        e->desc->leaf_count = e->s->leaves;
        e->desc->empty_count = e->s->empties;
    }
    return SVO_OK;
}

static void emitter_init(emitter *e, const tree *tr, svo_build_stats *s, svo_packed *desc)
{
    memset(e, 0, sizeof *e);
    e->pl = &tr->pl;
    e->root = group_at(&tr->pl, tr->root.group);
    e->groups = tr->groups;
    e->s = s;
    e->desc = desc;
}

svo_status svo_build_write(const svo_volume *vol, const svo_volume_records *recs,
                           const svo_build_options *opt_in, const char *path,
                           const svo_write_options *wopt, svo_packed *out,
                           svo_build_stats *stats, svo_error *err)
{
    svo_build_options defaults = {0};
    const svo_build_options *opt = opt_in ? opt_in : &defaults;
    svo_build_stats s;
    memset(&s, 0, sizeof s);
    memset(out, 0, sizeof *out);
    if (recs)
        vol = &recs->vol;
    tree tr;
    uint32_t depth = 0;
    svo_status st = build_tree(vol, recs, opt, &depth, &tr, &s, err);
    if (st != SVO_OK)
        return st;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    svo_packed desc = {0};
    describe(&desc, vol, depth, &tr, &s); /* the counts follow from the last group out */
    if (opt->input_done)
        opt->input_done(opt->user);
    emitter e;
    emitter_init(&e, &tr, &s, &desc);
    st = svo_packed_write_fill(path, &desc, emit_fill, &e, wopt, err);
    s.flatten_seconds = 0.0; /* part of the write */
    s.work_bytes = tr.sort_bytes + (uint64_t)tr.segs * SEG_GROUPS * (8 * sizeof(int32_t) + sizeof(uint32_t));
    tree_free(&tr);
    if (st != SVO_OK)
        return st;
    *out = desc;
    if (stats)
        *stats = s;
    return SVO_OK;
}

static svo_status build(const svo_volume *vol, const svo_volume_records *recs,
                        const svo_build_options *opt_in, svo_packed *out, svo_build_stats *stats,
                        svo_error *err)
{
    svo_build_options defaults = {0};
    const svo_build_options *opt = opt_in ? opt_in : &defaults;
    svo_build_stats s;
    memset(&s, 0, sizeof s);
    memset(out, 0, sizeof *out);
    tree tr;
    uint32_t depth = 0;
    svo_status st = build_tree(vol, recs, opt, &depth, &tr, &s, err);
    if (st != SVO_OK)
        return st;
    size_t groups = tr.groups;
    int32_t *nodes = malloc(groups * 8 * sizeof *nodes);
    if (!nodes) {
        tree_free(&tr);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu ints", groups * 8);
    }
    svo_advise_huge(nodes, groups * 8 * sizeof *nodes);
    emitter e;
    emitter_init(&e, &tr, &s, NULL);
    st = emit_fill(&e, nodes, 0, groups * 8, err);
    uint64_t pool_bytes = (uint64_t)tr.segs * SEG_GROUPS * (8 * sizeof(int32_t) + sizeof(uint32_t));
    uint64_t sort_bytes = tr.sort_bytes;
    double t1 = tr.t1, t2 = now_seconds();
    describe(out, vol, depth, &tr, &s);
    tree_free(&tr);
    if (st != SVO_OK) {
        free(nodes);
        memset(out, 0, sizeof *out);
        return st;
    }
    out->nodes = nodes;
    s.flatten_seconds = t2 - t1;
    s.work_bytes = sort_bytes + pool_bytes + groups * 8 * sizeof(int32_t);
    if (stats)
        *stats = s;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}

svo_status svo_build(const svo_volume *vol, const svo_build_options *opt, svo_packed *out,
                     svo_build_stats *stats, svo_error *err)
{
    return build(vol, NULL, opt, out, stats, err);
}

svo_status svo_build_records(const svo_volume_records *recs, const svo_build_options *opt,
                             svo_packed *out, svo_build_stats *stats, svo_error *err)
{
    return build(&recs->vol, recs, opt, out, stats, err);
}
