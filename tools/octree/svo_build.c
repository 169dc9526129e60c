/* Bottom-up octree build in two passes over the bricks, so that the tree's groups are never
 * held: only the groups above the bricks and one count per brick are.
 *
 * Pass 1 (build_tree) reduces each 8^3 brick on its own (voxels -> 4^3 -> 2^3 -> 1 node),
 * keeping of it only the node it becomes and how many groups its subtree holds; bricks are
 * combined in Morton order above that, and those parents' groups (a few per thousand of the
 * tree at 512^3) go to a pool. A walk of the pool (plan) then lays the array out in
 * pre-order: runs of one group above the bricks (final ints) or of one brick's subtree
 * (its first group's index). Pass 2 (fill) makes any range of the array from the runs,
 * reducing each brick a second time into a small local pool and writing its groups in
 * pre-order; ranges go to threads. Nothing is inserted from the root, and empty space is
 * never visited: absent bricks are empty nodes. */
#include "svo_build.h"

#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "svo_bytes.h"
#include "svo_parallel.h"

enum { NODE_EMPTY = 0, NODE_LEAF = 1, NODE_PARENT = 2 };

/* What a finished subtree tells its parent. qmin/qmax/full describe the original voxels
 * it covers, so that repeated tolerance merges never drift further than the tolerance. */
typedef struct node {
    int kind;
    int32_t q;        /* leaf value */
    uint32_t group;   /* parent: its group (pool or local index; for a brick's own node in
                         pass 1, the brick's sorted position) */
    uint32_t groups;  /* parent: groups in its subtree, its own included */
    int32_t qmin, qmax;
    int full;         /* no empty voxel inside */
    double qsum;      /* sum of q over covered voxels, empty = 0 */
} node;

/* The pool of the groups above the bricks, shared by the build threads: fixed segments of
 * SEG_GROUPS groups (128 KiB), each handed whole to one thread, so a thread's groups never
 * move and no thread waits for another. Group g is at segs[g >> SEG_SHIFT], slot
 * (g & SEG_MASK) * 8. A slot > 0 holds the child's group + 1: a pool group, or, in the
 * groups whose children are bricks, the brick's sorted position + 1. */
enum { SEG_SHIFT = 12, SEG_GROUPS = 1 << SEG_SHIFT, SEG_MASK = SEG_GROUPS - 1 };

typedef struct pool {
    int32_t **segs;
    uint32_t **sizes;        /* per group, as segs: the groups in its subtree */
    size_t seg_capacity;     /* entries in segs: enough for the worst case */
    atomic_size_t segs_used;
    atomic_size_t bricks_done;
} pool;

/* One brick's groups, made again in pass 2: at most 1 + 8 + 64 (the root cube, when it
 * fits in one brick, has as many). A slot > 0 holds the child's local index + 1. */
enum { LOCAL_GROUPS = 73 };
typedef struct local_pool {
    int32_t g[LOCAL_GROUPS * 8];
    uint32_t size[LOCAL_GROUPS];
    size_t n;
} local_pool;

/* Where a new group goes: the pool (above the bricks, pass 1), nowhere but the counts
 * (inside a brick, pass 1), or the local pool (inside a brick, pass 2). */
enum { SINK_POOL, SINK_COUNT, SINK_LOCAL };

/* The slot counts of the groups made, per level of the slots. */
typedef struct counts {
    uint64_t parents, leaves, empties;
    uint64_t parents_at_level[SVO_MAX_DEPTH + 1];
    uint64_t leaves_at_level[SVO_MAX_DEPTH + 1];
} counts;

typedef struct builder {
    const svo_build_options *opt;
    uint32_t depth;
    int max_depth;      /* levels deeper than this only summarise */
    double scale;
    double inv_scale;
    int64_t tol_q;
    int sink;
    pool *pool;
    local_pool *local;  /* SINK_LOCAL */
    size_t cur, end;    /* this thread's free groups [cur, end) in its current segment */
    size_t groups;      /* pool groups this thread made */
    size_t parent_bricks; /* bricks whose node is a parent */
    counts c;
    const svo_volume *vol;
    const svo_volume_records *recs; /* non-NULL: bricks come from here, expanded one by one */
    size_t brick_count;
    uint64_t *codes;    /* Morton code per brick, sorted */
    size_t *order;      /* brick index per sorted position */
    uint32_t *brick_groups; /* groups in each brick's subtree, per sorted position */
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

/* A fresh pool group for this thread; returns its index (b->st says whether it worked). */
static size_t group_new(builder *b)
{
    if (b->cur == b->end) {
        size_t s = atomic_fetch_add(&b->pool->segs_used, 1);
        int32_t *seg = s < b->pool->seg_capacity ? malloc((size_t)SEG_GROUPS * 8 * sizeof *seg) : NULL;
        uint32_t *sz = seg ? malloc((size_t)SEG_GROUPS * sizeof *sz) : NULL;
        if (!sz) {
            free(seg);
            b->st = svo_error_set(b->err, SVO_ERR_NOMEM, "pack: out of memory for %zu groups",
                                  (s + 1) * (size_t)SEG_GROUPS);
            return 0;
        }
        b->pool->segs[s] = seg;
        b->pool->sizes[s] = sz;
        b->cur = s * SEG_GROUPS;
        b->end = b->cur + SEG_GROUPS;
    }
    b->groups++;
    return b->cur++;
}

/* Adds the group of the node at `level` (its slots lie at level + 1) where b->sink says;
 * returns its index (0 for SINK_COUNT). Pass 1 counts the slots of every group once. */
static uint32_t group_add(builder *b, const int32_t slots[8], uint32_t size, int level)
{
    if (b->sink == SINK_LOCAL) {
        local_pool *l = b->local;
        if (l->n == LOCAL_GROUPS) { /* cannot happen: a brick holds at most 73 */
            b->st = svo_error_set(b->err, SVO_ERR_ARG, "pack: internal error: a brick makes over %d groups",
                                  LOCAL_GROUPS);
            return 0;
        }
        memcpy(&l->g[8 * l->n], slots, 8 * sizeof *slots);
        l->size[l->n] = size;
        return (uint32_t)l->n++;
    }
    counts *c = &b->c;
    for (int i = 0; i < 8; i++) {
        if (slots[i] > 0) {
            c->parents++;
            c->parents_at_level[level + 1]++;
        } else if (slots[i] < 0) {
            c->leaves++;
            c->leaves_at_level[level + 1]++;
        } else {
            c->empties++;
        }
    }
    if (b->sink == SINK_COUNT)
        return 0;
    size_t id = group_new(b);
    if (b->st != SVO_OK)
        return 0;
    memcpy(group_at(b->pool, id), slots, 8 * sizeof *slots);
    *size_at(b->pool, id) = size;
    return (uint32_t)id;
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
    int32_t slots[8];
    uint32_t size = 1;
    for (int i = 0; i < 8; i++) {
        slots[i] = ch[i].kind == NODE_PARENT ? (int32_t)ch[i].group + 1 : ch[i].kind == NODE_LEAF ? -ch[i].q : 0;
        size += ch[i].kind == NODE_PARENT ? ch[i].groups : 0;
    }
    n.kind = NODE_PARENT;
    n.group = group_add(b, slots, size, level);
    n.groups = size;
    return n;
}

static int32_t quantize(const builder *b, float d)
{
    if (!(d > 0.0f && d > b->opt->threshold))
        return 0;
    double qd = (double)d * b->inv_scale;
    return qd < 1.0 ? 1 : (int32_t)(qd + 0.5); /* qd <= 2^30: no overflow */
}

/* The first reduction at full depth: 8 voxel values (q, 0 = empty) into their parent, the
 * node at `level`. The same rules as combine(), on plain ints, because this runs for every
 * 2^3 cell of every stored brick (six cells in seven of the work), in both passes. */
static node combine_voxels(builder *b, const int32_t q[8], int level)
{
    node n = {0};
    if ((q[0] | q[1] | q[2] | q[3] | q[4] | q[5] | q[6] | q[7]) == 0) {
        n.qmin = INT32_MAX; /* what the loop below gives for 8 empties: most cells of smoke */
        return n;
    }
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
    int32_t slots[8];
    for (int c = 0; c < 8; c++)
        slots[c] = -q[c];
    n.kind = NODE_PARENT;
    n.group = group_add(b, slots, 1, level);
    n.groups = 1;
    return n;
}

/* Reduces one brick (8^3 quantized values, 0 = empty, or the top-left e^3 of them when the
 * root is smaller) to the node at `level`, the level whose nodes have edge e. */
static node reduce_brick(builder *b, const int32_t *qv, int e, int level, int is_root)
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
                        q[c] = qv[cx + SVO_BRICK * (cy + SVO_BRICK * cz)];
                    }
                    cur[x + 4 * (y + 4 * z)] = combine_voxels(b, q, level + 2);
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
                    int32_t q = qv[x + SVO_BRICK * (y + SVO_BRICK * z)];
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

/* The brick at sorted position pos, reduced to its node (the root's, when the root cube
 * fits in one brick); its groups go where b->sink says. From records only the active
 * voxels are quantized (an eighth of a brick's at 512^3). */
static node reduce_at(builder *b, size_t pos)
{
    int32_t q[SVO_BRICK_VOXELS];
    size_t i = b->order ? b->order[pos] : 0;
    if (b->brick_count == 0) {
        memset(q, 0, sizeof q);
    } else if (b->recs) {
        memset(q, 0, sizeof q);
        uint64_t mask[8];
        const unsigned char *src = svo_volume_records_active(b->recs, i, mask);
        for (int w = 0; w < 8; w++)
            for (uint64_t m = mask[w]; m; m &= m - 1) {
                q[64 * w + __builtin_ctzll(m)] = quantize(b, svo_get_f32(src));
                src += 4;
            }
    } else {
        const float *vals = &b->vol->brick_values[i * SVO_BRICK_VOXELS];
        for (int k = 0; k < SVO_BRICK_VOXELS; k++)
            q[k] = quantize(b, vals[k]);
    }
    if (b->depth <= 3) /* the root cube fits in the single brick (0,0,0) */
        return reduce_brick(b, q, 1 << b->depth, 0, 1);
    return reduce_brick(b, q, SVO_BRICK, (int)b->depth - 3, 0);
}

/* Builds the node at `level` over the sorted bricks [lo, hi), all inside it (pass 1). */
static node build_range(builder *b, int level, size_t lo, size_t hi)
{
    node n = {0};
    n.qmin = INT32_MAX;
    if ((lo == hi && level > 0) || b->st != SVO_OK)
        return n;
    int brick_level = (int)b->depth - 3;
    if (level == brick_level) {
        b->sink = SINK_COUNT;
        node r = reduce_at(b, lo);
        b->sink = SINK_POOL;
        if (r.kind == NODE_PARENT) {
            r.group = (uint32_t)lo;
            b->brick_groups[lo] = r.groups;
            b->parent_bricks++;
        }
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
    float vmax[SVO_PARALLEL_MAX_THREADS];
    uint64_t active[SVO_PARALLEL_MAX_THREADS];
} scan_job;

static void scan_range(void *ctx, int t)
{
    scan_job *j = ctx;
    size_t lo = j->n * (size_t)t / (size_t)j->parts, hi = j->n * (size_t)(t + 1) / (size_t)j->parts;
    float vmax = 0.0f, floor_value = j->floor_value;
    uint64_t active = 0;
    if (j->recs) {
        for (size_t b = lo; b < hi; b++) {
            uint64_t mask[8];
            const unsigned char *values = svo_volume_records_active(j->recs, b, mask);
            unsigned count = 0;
            for (int w = 0; w < 8; w++)
                count += (unsigned)__builtin_popcountll(mask[w]);
            for (unsigned k = 0; k < count; k++) {
                float d = svo_get_f32(values + 4 * (size_t)k);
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
 * caller's builder, exactly as build_range would combine them. bs[1..threads) start as
 * copies of bs[0] with nothing made. */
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
        bs[t].parent_bricks = 0;
        memset(&bs[t].c, 0, sizeof bs[t].c);
        bs[t].reports = 0;
        bs[t].err = &errs[t];
    }
    svo_parallel_for(threads, task_run, &job);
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

/* A run of the array in pre-order: one group above the bricks (its final ints in upper) or
 * the groups of one brick's subtree. */
#define RUN_BRICK ((size_t)1 << (sizeof(size_t) * 8 - 1))

/* A built tree (pass 1) and its layout, from which any range of the array is made. */
typedef struct tree {
    pool pl;
    size_t segs;         /* segments allocated */
    size_t pool_groups;  /* groups in the pool */
    size_t parent_bricks;
    node root;
    size_t groups;       /* groups in the tree: the array holds 8 ints each */
    double scale;
    double t0, t1;
    int threads;
    builder proto;       /* what pass 2 reduces bricks with */
    size_t *order;       /* brick index per sorted position */
    uint32_t *brick_groups;
    counts c;
    size_t runs;         /* the layout: runs[r] starts at group run_group[r] */
    uint32_t *run_group;
    size_t *run_ref;     /* RUN_BRICK | sorted position, or the run's index in upper */
    int32_t *upper;      /* 8 final ints per group above the bricks, in pre-order */
    size_t upper_n;
    uint64_t peak_bytes; /* the most the build held at once */
} tree;

static void pool_free(tree *t)
{
    for (size_t i = 0; i < t->segs; i++) {
        free(t->pl.segs[i]);
        free(t->pl.sizes[i]);
    }
    free(t->pl.segs);
    free(t->pl.sizes);
    memset(&t->pl, 0, sizeof t->pl);
    t->segs = 0;
}

static void tree_free(tree *t)
{
    pool_free(t);
    free(t->order);
    free(t->brick_groups);
    free(t->run_group);
    free(t->run_ref);
    free(t->upper);
    memset(t, 0, sizeof *t);
}

/* The options and the volume's size checked; *depth gets the root's depth. */
static svo_status check_build(const svo_volume *vol, const svo_build_options *opt, uint32_t *depth_out,
                              svo_error *err)
{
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
    size_t n = vol->brick_count;
    /* A brick's sorted position + 1 is a pool slot. */
    if (n >= (size_t)INT32_MAX)
        return svo_error_set(err, SVO_ERR_LIMIT, "pack: %zu bricks are more than the builder indexes (2^31 - 1)", n);
    *depth_out = depth;
    return SVO_OK;
}

/* Quantization: a power-of-two scale with max / scale <= 2^30, from the largest kept
 * density (on threads); the tolerance in quantized steps. s gets the kept voxel count. */
static void set_scale(builder *bp, int threads, svo_build_stats *s)
{
    const svo_build_options *opt = bp->opt;
    const svo_volume_records *recs = bp->recs;
    size_t n = bp->brick_count;
    float vmax = 0.0f, floor_value = opt->threshold > 0.0f ? opt->threshold : 0.0f;
    uint64_t active = 0;
    if (recs && floor_value == 0.0f) {
        vmax = recs->max; /* every stored value is > 0: the reader counted them */
        active = recs->active;
    } else if (n) {
        scan_job sj;
        sj.vol = bp->vol;
        sj.recs = recs;
        sj.floor_value = floor_value;
        sj.n = n;
        sj.parts = threads;
        svo_parallel_for(threads, scan_range, &sj);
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
}

/* The bricks in Morton order (bp->codes, bp->order), their group counts and the pool's
 * segment table, sized for the worst case; *sort_bytes gets what the sort held. On failure
 * everything is freed. */
static svo_status sort_bricks(builder *bp, tree *tr, int threads, uint64_t *sort_bytes, svo_error *err)
{
    size_t n = bp->brick_count;
    pool *pl = &tr->pl;
    coded *cd = n ? malloc(n * sizeof *cd) : NULL;
    bp->codes = n ? malloc(n * sizeof *bp->codes) : NULL;
    bp->order = n ? malloc(n * sizeof *bp->order) : NULL;
    bp->brick_groups = n ? calloc(n, sizeof *bp->brick_groups) : NULL;
    tr->order = bp->order;
    tr->brick_groups = bp->brick_groups;
    /* The worst case above the bricks: one group per level above each brick, and a partly
     * used segment per thread. */
    size_t worst = n * ((size_t)bp->depth + 1) + 1;
    pl->seg_capacity = worst / SEG_GROUPS + (size_t)threads + 1;
    pl->segs = calloc(pl->seg_capacity, sizeof *pl->segs);
    pl->sizes = calloc(pl->seg_capacity, sizeof *pl->sizes);
    if ((n && (!cd || !bp->codes || !bp->order || !bp->brick_groups)) || !pl->segs || !pl->sizes) {
        free(cd);
        free(bp->codes);
        tree_free(tr);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu bricks", n);
    }
    for (size_t i = 0; i < n; i++) {
        cd[i].code = morton3(&bp->vol->brick_coords[3 * i]);
        cd[i].index = i;
    }
    if (n)
        qsort(cd, n, sizeof *cd, compare_coded);
    for (size_t i = 0; i < n; i++) {
        bp->codes[i] = cd[i].code;
        bp->order[i] = cd[i].index;
    }
    free(cd);
    *sort_bytes = n * (sizeof(coded) + sizeof(uint64_t) + sizeof(size_t) + sizeof(uint32_t));
    return SVO_OK;
}

/* The threads' slot counts and groups, summed into tr. */
static void sum_counts(tree *tr, const builder *bs, int threads)
{
    for (int t = 0; t < threads; t++) {
        const counts *c = &bs[t].c;
        tr->c.parents += c->parents;
        tr->c.leaves += c->leaves;
        tr->c.empties += c->empties;
        for (int lv = 0; lv <= SVO_MAX_DEPTH; lv++) {
            tr->c.parents_at_level[lv] += c->parents_at_level[lv];
            tr->c.leaves_at_level[lv] += c->leaves_at_level[lv];
        }
        tr->pool_groups += bs[t].groups;
        tr->parent_bricks += bs[t].parent_bricks;
    }
}

/* Pass 1: the node of every brick and the groups above them. */
static svo_status build_tree(const svo_volume *vol, const svo_volume_records *recs,
                             const svo_build_options *opt, uint32_t *depth_out, tree *tr,
                             svo_build_stats *s, svo_error *err)
{
    memset(tr, 0, sizeof *tr);
    uint32_t depth = 0;
    svo_status st = check_build(vol, opt, &depth, err);
    if (st != SVO_OK)
        return st;
    size_t n = vol->brick_count;
    *depth_out = depth;
    tr->t0 = now_seconds();
    int threads = opt->threads > 0 ? opt->threads : n >= 256 ? svo_parallel_threads() : 1;
    if (threads > SVO_PARALLEL_MAX_THREADS)
        threads = SVO_PARALLEL_MAX_THREADS;
    tr->threads = threads;

    pool *pl = &tr->pl;
    atomic_init(&pl->segs_used, 0);
    atomic_init(&pl->bricks_done, 0);
    builder bs[SVO_PARALLEL_MAX_THREADS];
    svo_error errs[SVO_PARALLEL_MAX_THREADS];
    builder *bp = &bs[0];
    memset(bs, 0, sizeof bs);
    bp->opt = opt;
    bp->depth = depth;
    bp->max_depth = opt->max_depth ? opt->max_depth : (int)depth;
    bp->sink = SINK_POOL;
    bp->vol = vol;
    bp->recs = recs;
    bp->brick_count = n;
    bp->pool = pl;
    bp->reports = 1;
    bp->st = SVO_OK;
    bp->err = err;
    set_scale(bp, threads, s);
    tr->scale = bp->scale;
    uint64_t sort_bytes = 0;
    if ((st = sort_bricks(bp, tr, threads, &sort_bytes, err)) != SVO_OK)
        return st;

    node root;
    if (depth <= 3) {
        bp->sink = SINK_COUNT; /* made again in pass 2, as the brick runs are */
        root = reduce_at(bp, 0);
        bp->sink = SINK_POOL;
    } else {
        root = build_parallel(bs, threads, errs);
    }
    free(bp->codes);
    bp->codes = NULL;
    tr->segs = atomic_load(&pl->segs_used);
    if (tr->segs > pl->seg_capacity)
        tr->segs = pl->seg_capacity;
    sum_counts(tr, bs, threads);
    if (bp->st == SVO_OK && root.kind != NODE_PARENT)
        bp->st = svo_error_set(err, SVO_ERR_ARG, "pack: internal error: root is not a parent");
    if (bp->st == SVO_OK && root.groups > ((size_t)INT32_MAX - 7) / 8)
        bp->st = svo_error_set(err, SVO_ERR_LIMIT, "pack: %u groups do not fit the format's 2^31 ints", root.groups);
    if (bp->st != SVO_OK) {
        tree_free(tr);
        return bp->st;
    }
    tr->proto = *bp;
    tr->proto.err = NULL;
    tr->root = root;
    tr->groups = root.groups;
    tr->peak_bytes = sort_bytes + (uint64_t)tr->segs * SEG_GROUPS * (8 * sizeof(int32_t) + sizeof(uint32_t));
    s->voxels = (uint64_t)vol->dims[0] * (uint64_t)vol->dims[1] * (uint64_t)vol->dims[2];
    s->voxels_skipped = s->voxels - s->voxels_active;
    return SVO_OK;
}

/* The layout below pool group g, the node at `level`, whose group is the array's k-th. */
static void plan_walk(tree *t, size_t g, size_t k, int level)
{
    const int32_t *src = group_at(&t->pl, g);
    size_t u = t->upper_n++;
    int32_t *dst = &t->upper[8 * u];
    t->run_group[t->runs] = (uint32_t)k;
    t->run_ref[t->runs++] = u;
    size_t child = k + 1;
    for (int i = 0; i < 8; i++) {
        int32_t v = src[i];
        if (v <= 0) {
            dst[i] = v;
            continue;
        }
        size_t c = (size_t)(v - 1);
        dst[i] = (int32_t)(8 * child);
        if (level + 1 == (int)t->proto.depth - 3) {
            t->run_group[t->runs] = (uint32_t)child;
            t->run_ref[t->runs++] = RUN_BRICK | c;
            child += t->brick_groups[c];
        } else {
            plan_walk(t, c, child, level + 1);
            child += *size_at(&t->pl, c);
        }
    }
}

/* Lays the array out in runs and frees the pool. */
static svo_status plan(tree *t, svo_error *err)
{
    size_t cap = t->pool_groups + t->parent_bricks + 1;
    t->run_group = malloc(cap * sizeof *t->run_group);
    t->run_ref = malloc(cap * sizeof *t->run_ref);
    t->upper = t->pool_groups ? malloc(t->pool_groups * 8 * sizeof *t->upper) : NULL;
    if (!t->run_group || !t->run_ref || (t->pool_groups && !t->upper))
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu runs", cap);
    if (t->proto.depth <= 3) {
        t->run_group[0] = 0;
        t->run_ref[0] = RUN_BRICK | 0;
        t->runs = 1;
    } else {
        plan_walk(t, t->root.group, 0, 0);
    }
    uint64_t bytes = t->peak_bytes - t->proto.brick_count * (sizeof(coded) + sizeof(uint64_t)) +
                     cap * (sizeof *t->run_group + sizeof *t->run_ref) + t->pool_groups * 8 * sizeof *t->upper;
    t->peak_bytes = bytes > t->peak_bytes ? bytes : t->peak_bytes;
    pool_free(t);
    free(t->brick_groups);
    t->brick_groups = NULL;
    t->proto.brick_groups = NULL;
    t->proto.pool = NULL;
    if (t->upper_n != t->pool_groups)
        return svo_error_set(err, SVO_ERR_ARG, "pack: internal error: %zu of %zu groups above the bricks laid out",
                             t->upper_n, t->pool_groups);
    t->t1 = now_seconds();
    return SVO_OK;
}

/* Writes local group g, the array's k-th, and its subtree, in pre-order: group j of the
 * subtree at out[8 * (j - base)]. */
static void local_emit(const local_pool *l, size_t g, size_t k, size_t base, int32_t *out)
{
    const int32_t *src = &l->g[8 * g];
    int32_t *dst = &out[8 * (k - base)];
    size_t child = k + 1;
    for (int i = 0; i < 8; i++) {
        int32_t v = src[i];
        if (v <= 0) {
            dst[i] = v;
            continue;
        }
        dst[i] = (int32_t)(8 * child);
        local_emit(l, (size_t)(v - 1), child, base, out);
        child += l->size[v - 1];
    }
}

/* Pass 2: groups [g0, g0 + gn) of the array into dst, the range cut in parts on threads. */
typedef struct fill_job {
    const tree *t;
    int32_t *dst;
    size_t g0, gn;
    int parts;
    svo_status st[SVO_PARALLEL_MAX_THREADS];
    svo_error err[SVO_PARALLEL_MAX_THREADS];
} fill_job;

static void fill_part(void *ctx, int p)
{
    fill_job *j = ctx;
    const tree *t = j->t;
    size_t lo = j->g0 + j->gn * (size_t)p / (size_t)j->parts;
    size_t hi = j->g0 + j->gn * (size_t)(p + 1) / (size_t)j->parts;
    j->st[p] = SVO_OK;
    if (lo == hi)
        return;
    /* The last run that starts at or before lo. */
    size_t a = 0, z = t->runs;
    while (z - a > 1) {
        size_t m = a + (z - a) / 2;
        if (t->run_group[m] <= lo)
            a = m;
        else
            z = m;
    }
    builder b = t->proto;
    local_pool lp;
    b.sink = SINK_LOCAL;
    b.local = &lp;
    b.st = SVO_OK;
    b.err = &j->err[p];
    int32_t scratch[LOCAL_GROUPS * 8];
    for (size_t r = a; r < t->runs && t->run_group[r] < hi; r++) {
        size_t first = t->run_group[r], end = r + 1 < t->runs ? t->run_group[r + 1] : t->groups;
        const int32_t *src;
        if (t->run_ref[r] & RUN_BRICK) {
            lp.n = 0;
            node nd = reduce_at(&b, t->run_ref[r] & ~RUN_BRICK);
            if (b.st == SVO_OK && (nd.kind != NODE_PARENT || nd.groups != end - first))
                b.st = svo_error_set(b.err, SVO_ERR_ARG, "pack: internal error: a brick makes %u groups, not %zu",
                                     nd.groups, end - first);
            if (b.st != SVO_OK) {
                j->st[p] = b.st;
                return;
            }
            local_emit(&lp, nd.group, first, first, scratch);
            src = scratch;
        } else {
            src = &t->upper[8 * t->run_ref[r]];
        }
        size_t from = first > lo ? first : lo, to = end < hi ? end : hi;
        memcpy(j->dst + 8 * (from - j->g0), src + 8 * (from - first), 8 * (to - from) * sizeof *src);
    }
}

/* svo_packed_fill_fn: ints [first, first + count) of the array, from the layout. */
static svo_status tree_fill(void *user, int32_t *dst, size_t first, size_t count, svo_error *err)
{
    const tree *t = user;
    if (first % 8 != 0 || count % 8 != 0 || first / 8 > t->groups || count / 8 > t->groups - first / 8)
        return svo_error_set(err, SVO_ERR_ARG, "pack: internal error: ints %zu..%zu asked of %zu", first,
                             first + count, 8 * t->groups);
    fill_job *j = malloc(sizeof *j);
    if (!j)
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory");
    j->t = t;
    j->dst = dst;
    j->g0 = first / 8;
    j->gn = count / 8;
    /* A part is at least 64 Ki groups (2 MiB of ints): below that a thread costs more than
     * it saves. */
    size_t most = j->gn / 65536 + 1;
    j->parts = (size_t)t->threads < most ? t->threads : (int)most;
    svo_parallel_for(j->parts, fill_part, j);
    svo_status st = SVO_OK;
    for (int p = 0; p < j->parts && st == SVO_OK; p++)
        if (j->st[p] != SVO_OK) {
            st = j->st[p];
            if (err)
                *err = j->err[p];
        }
    free(j);
    return st;
}

static void describe(svo_packed *out, const svo_volume *vol, uint32_t depth, const tree *tr)
{
    out->depth = depth;
    memcpy(out->dims, vol->dims, sizeof out->dims);
    memcpy(out->index_min, vol->index_min, sizeof out->index_min);
    memcpy(out->index_to_world, vol->index_to_world, sizeof out->index_to_world);
    svo_packed_update_world_box(out);
    out->value_scale = tr->scale;
    out->int_count = tr->groups * 8;
    out->parent_count = tr->c.parents;
    out->leaf_count = tr->c.leaves;
    out->empty_count = tr->c.empties;
}

static void fill_stats(svo_build_stats *s, const tree *tr)
{
    s->parents = tr->c.parents;
    s->leaves = tr->c.leaves;
    s->empties = tr->c.empties;
    memcpy(s->parents_at_level, tr->c.parents_at_level, sizeof s->parents_at_level);
    memcpy(s->leaves_at_level, tr->c.leaves_at_level, sizeof s->leaves_at_level);
    s->build_seconds = tr->t1 - tr->t0;
}

/* Both passes' memory after pass 1: the layout and the brick order. */
static uint64_t layout_bytes(const tree *tr)
{
    return (uint64_t)tr->proto.brick_count * sizeof(size_t) +
           (uint64_t)(tr->pool_groups + tr->parent_bricks + 1) * (sizeof(uint32_t) + sizeof(size_t)) +
           (uint64_t)tr->pool_groups * 8 * sizeof(int32_t);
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
    if (st == SVO_OK)
        st = plan(&tr, err);
    if (st != SVO_OK) {
        tree_free(&tr);
        return st;
    }
    if (opt->progress)
        opt->progress(1.0, opt->user);
    svo_packed desc = {0};
    describe(&desc, vol, depth, &tr);
    fill_stats(&s, &tr);
    st = svo_packed_write_fill(path, &desc, tree_fill, &tr, wopt, err);
    if (opt->input_done)
        opt->input_done(opt->user);
    s.flatten_seconds = 0.0; /* part of the write */
    s.work_bytes = tr.peak_bytes;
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
    if (st == SVO_OK)
        st = plan(&tr, err);
    if (st != SVO_OK) {
        tree_free(&tr);
        return st;
    }
    size_t groups = tr.groups;
    int32_t *nodes = malloc(groups * 8 * sizeof *nodes);
    if (!nodes) {
        tree_free(&tr);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu ints", groups * 8);
    }
    svo_advise_huge(nodes, groups * 8 * sizeof *nodes);
    st = tree_fill(&tr, nodes, 0, groups * 8, err);
    double t2 = now_seconds();
    describe(out, vol, depth, &tr);
    fill_stats(&s, &tr);
    s.flatten_seconds = t2 - tr.t1;
    uint64_t both = layout_bytes(&tr) + groups * 8 * sizeof(int32_t);
    s.work_bytes = both > tr.peak_bytes ? both : tr.peak_bytes;
    tree_free(&tr);
    if (st != SVO_OK) {
        free(nodes);
        memset(out, 0, sizeof *out);
        return st;
    }
    out->nodes = nodes;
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
