/* Bottom-up octree build. Each 8^3 brick is reduced on its own (voxels -> 4^3 -> 2^3 -> 1
 * node), bricks are combined in Morton order above that, and every parent's group goes to a
 * pool in post-order. One pre-order pass then writes the array of svo_packed.h. Nothing is
 * inserted from the root, and empty space is never visited: absent bricks are empty nodes. */
#include "svo_build.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum { NODE_EMPTY = 0, NODE_LEAF = 1, NODE_PARENT = 2 };

/* What a finished subtree tells its parent. qmin/qmax/full describe the original voxels
 * it covers, so that repeated tolerance merges never drift further than the tolerance. */
typedef struct node {
    int kind;
    int32_t q;        /* leaf value */
    uint32_t group;   /* parent: pool group index */
    int32_t qmin, qmax;
    int full;         /* no empty voxel inside */
    double qsum;      /* sum of q over covered voxels, empty = 0 */
} node;

typedef struct builder {
    const svo_build_options *opt;
    uint32_t depth;
    int max_depth;      /* levels deeper than this only summarise */
    double scale;
    double inv_scale;
    int64_t tol_q;
    int32_t *pool;      /* 8 slots per group; parent slot = pool group + 1 */
    size_t pool_groups, pool_capacity;
    const svo_volume *vol;
    uint64_t *codes;    /* Morton code per brick, sorted; brick index in the low bits' twin */
    size_t *order;
    size_t bricks_done;
    svo_status st;
    svo_error *err;
} builder;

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
    if (b->pool_groups == b->pool_capacity) {
        size_t want = b->pool_capacity ? 2 * b->pool_capacity : 1024;
        int32_t *p = realloc(b->pool, want * 8 * sizeof *p);
        if (!p) {
            b->st = svo_error_set(b->err, SVO_ERR_NOMEM, "pack: out of memory for %zu groups", want);
            return 0;
        }
        b->pool = p;
        b->pool_capacity = want;
    }
    int32_t *g = &b->pool[8 * b->pool_groups];
    for (int i = 0; i < 8; i++)
        g[i] = ch[i].kind == NODE_PARENT ? (int32_t)ch[i].group + 1 : ch[i].kind == NODE_LEAF ? -ch[i].q : 0;
    return (uint32_t)b->pool_groups++;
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
    if (b->pool_groups == b->pool_capacity) {
        node ch[8];
        memset(ch, 0, sizeof ch);
        n.group = pool_add(b, ch); /* grows the pool; the slots are set below */
        if (b->st != SVO_OK)
            return n;
    } else {
        n.group = (uint32_t)b->pool_groups++;
    }
    int32_t *g = &b->pool[8 * (size_t)n.group];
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
        node r = reduce_brick(b, &b->vol->brick_values[i * SVO_BRICK_VOXELS], SVO_BRICK, level, level == 0);
        b->bricks_done++;
        if (b->opt->progress && (b->bricks_done & 1023) == 0)
            b->opt->progress(0.9 * (double)b->bricks_done / (double)b->vol->brick_count, b->opt->user);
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

svo_status svo_build(const svo_volume *vol, const svo_build_options *opt_in, svo_packed *out,
                     svo_build_stats *stats, svo_error *err)
{
    svo_build_options defaults = {0};
    const svo_build_options *opt = opt_in ? opt_in : &defaults;
    svo_build_stats s;
    memset(&s, 0, sizeof s);
    memset(out, 0, sizeof *out);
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
    double t0 = now_seconds();

    builder b = {0};
    b.opt = opt;
    b.depth = depth;
    b.max_depth = opt->max_depth ? opt->max_depth : (int)depth;
    b.vol = vol;
    b.st = SVO_OK;
    b.err = err;

    /* Quantization: a power-of-two scale with max / scale <= 2^30. */
    /* Branch-free so that it vectorises: this pass reads every stored voxel. */
    float vmax = 0.0f, floor_value = opt->threshold > 0.0f ? opt->threshold : 0.0f;
    uint64_t active = 0;
    for (size_t i = 0; i < vol->brick_count * SVO_BRICK_VOXELS; i++) {
        float d = vol->brick_values[i];
        int on = d > floor_value;
        float kept = on ? d : 0.0f;
        active += (uint64_t)on;
        vmax = kept > vmax ? kept : vmax;
    }
    s.voxels_active = active;
    int e2 = 0;
    if (vmax > 0.0f)
        frexp((double)vmax, &e2);
    b.scale = vmax > 0.0f ? ldexp(1.0, e2 - 30) : 1.0;
    b.inv_scale = 1.0 / b.scale;
    double tq = floor((double)opt->tolerance * b.inv_scale);
    b.tol_q = tq > (double)INT32_MAX ? INT32_MAX : (int64_t)tq;

    /* Morton order of the bricks. */
    size_t n = vol->brick_count;
    coded *cd = n ? malloc(n * sizeof *cd) : NULL;
    b.codes = n ? malloc(n * sizeof *b.codes) : NULL;
    b.order = n ? malloc(n * sizeof *b.order) : NULL;
    if (n && (!cd || !b.codes || !b.order)) {
        free(cd);
        free(b.codes);
        free(b.order);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu bricks", n);
    }
    for (size_t i = 0; i < n; i++) {
        cd[i].code = morton3(&vol->brick_coords[3 * i]);
        cd[i].index = i;
    }
    if (n)
        qsort(cd, n, sizeof *cd, compare_coded);
    for (size_t i = 0; i < n; i++) {
        b.codes[i] = cd[i].code;
        b.order[i] = cd[i].index;
    }
    free(cd);
    uint64_t sort_bytes = n * (sizeof(coded) + sizeof(uint64_t) + sizeof(size_t));

    /* Thesis noise needs ~21 groups per stored brick at 512^3; sizing the pool once avoids
     * copying it while it doubles. */
    b.pool_capacity = n ? n * 24 : 16;
    b.pool = malloc(b.pool_capacity * 8 * sizeof *b.pool);
    if (!b.pool) {
        free(b.codes);
        free(b.order);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu groups", b.pool_capacity);
    }
    node root;
    if (depth <= 3) {
        /* The root cube fits in the single brick (0,0,0). */
        float zeros[SVO_BRICK_VOXELS] = {0};
        const float *vals = n ? vol->brick_values : zeros;
        root = reduce_brick(&b, vals, 1 << depth, 0, 1);
    } else {
        root = build_range(&b, 0, 0, n);
    }
    free(b.codes);
    free(b.order);
    if (b.st == SVO_OK && root.kind != NODE_PARENT)
        b.st = svo_error_set(err, SVO_ERR_ARG, "pack: internal error: root is not a parent");
    if (b.st != SVO_OK) {
        free(b.pool);
        return b.st;
    }
    double t1 = now_seconds();

    /* Pre-order flatten: the k-th parent met gets group k. */
    size_t groups = b.pool_groups;
    int32_t *nodes = malloc(groups * 8 * sizeof *nodes);
    if (!nodes) {
        free(b.pool);
        return svo_error_set(err, SVO_ERR_NOMEM, "pack: out of memory for %zu ints", groups * 8);
    }
    struct { uint32_t pool; size_t base; int slot; } stack[SVO_MAX_DEPTH + 1];
    int sp = 1;
    stack[0].pool = root.group;
    stack[0].base = 0;
    stack[0].slot = 0;
    size_t next = 1;
    while (sp > 0) {
        if (stack[sp - 1].slot == 8) {
            sp--;
            continue;
        }
        int slot = stack[sp - 1].slot++;
        int32_t v = b.pool[8 * (size_t)stack[sp - 1].pool + (size_t)slot];
        size_t at = stack[sp - 1].base + (size_t)slot;
        if (v > 0) {
            nodes[at] = (int32_t)(8 * next);
            s.parents++;
            s.parents_at_level[sp]++;
            stack[sp].pool = (uint32_t)(v - 1);
            stack[sp].base = 8 * next;
            stack[sp].slot = 0;
            next++;
            sp++;
        } else {
            nodes[at] = v;
            if (v < 0) {
                s.leaves++;
                s.leaves_at_level[sp]++;
            } else {
                s.empties++;
            }
        }
    }
    uint64_t pool_bytes = b.pool_capacity * 8 * sizeof(int32_t);
    free(b.pool);
    double t2 = now_seconds();

    out->depth = depth;
    memcpy(out->dims, vol->dims, sizeof out->dims);
    memcpy(out->index_min, vol->index_min, sizeof out->index_min);
    memcpy(out->index_to_world, vol->index_to_world, sizeof out->index_to_world);
    svo_packed_update_world_box(out);
    out->value_scale = b.scale;
    out->int_count = groups * 8;
    out->parent_count = s.parents;
    out->leaf_count = s.leaves;
    out->empty_count = s.empties;
    out->nodes = nodes;

    s.build_seconds = t1 - t0;
    s.flatten_seconds = t2 - t1;
    s.voxels = (uint64_t)vol->dims[0] * (uint64_t)vol->dims[1] * (uint64_t)vol->dims[2];
    s.voxels_skipped = s.voxels - s.voxels_active;
    s.work_bytes = sort_bytes + pool_bytes + groups * 8 * sizeof(int32_t);
    if (stats)
        *stats = s;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}
