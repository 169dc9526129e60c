#include "svo_packed.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

svo_status svo_packed_validate(const svo_packed *p, svo_error *err)
{
    size_t slot;
    return svo_packed_validate_slot(p, &slot, err);
}

#define FAIL_AT(i, ...) (*bad_slot = (i), svo_error_set(err, SVO_ERR_FORMAT, __VA_ARGS__))

svo_status svo_packed_validate_slot(const svo_packed *p, size_t *bad_slot, svo_error *err)
{
    *bad_slot = SIZE_MAX;
    if (p->depth < 1 || p->depth > SVO_MAX_DEPTH)
        return svo_error_set(err, p->depth < 1 ? SVO_ERR_FORMAT : SVO_ERR_LIMIT,
                             "depth %u is not in 1..%d", p->depth, SVO_MAX_DEPTH);
    int64_t res = (int64_t)1 << p->depth;
    for (int a = 0; a < 3; a++)
        if (p->dims[a] < 1 || p->dims[a] > res)
            return svo_error_set(err, SVO_ERR_FORMAT, "data bounds %d,%d,%d do not fit the %lld^3 root",
                                 p->dims[0], p->dims[1], p->dims[2], (long long)res);
    int e2;
    if (!(p->value_scale > 0.0) || !isfinite(p->value_scale) || frexp(p->value_scale, &e2) != 0.5)
        return svo_error_set(err, SVO_ERR_FORMAT, "value scale %g is not a finite power of two > 0",
                             p->value_scale);
    if (p->int_count < 8 || p->int_count % 8 != 0 || p->int_count > (size_t)INT32_MAX - 7)
        return svo_error_set(err, SVO_ERR_FORMAT, "int count %zu is not a multiple of 8 in 8..%d",
                             p->int_count, INT32_MAX - 7);
    if (!p->nodes)
        return svo_error_set(err, SVO_ERR_ARG, "no node array");

    /* A pre-order walk: the k-th parent met must point at group k, so every group is reached
     * once, pointers run forward, and nothing is left over. The stack is one entry a level. */
    struct { size_t base; int slot; int64_t origin[3]; } stack[SVO_MAX_DEPTH + 1];
    int sp = 0;
    stack[sp].base = 0;
    stack[sp].slot = 0;
    memset(stack[sp].origin, 0, sizeof stack[sp].origin);
    sp = 1;
    size_t next_group = 1;
    uint64_t parents = 0, leaves = 0, empties = 0;
    while (sp > 0) {
        if (stack[sp - 1].slot == 8) {
            sp--;
            continue;
        }
        int child = stack[sp - 1].slot++;
        size_t i = stack[sp - 1].base + (size_t)child;
        int32_t v = p->nodes[i];
        /* Everything outside [0, dims) is empty: a renderer may trust that the data box
         * bounds every non-empty node. */
        int64_t size = res >> sp;
        int64_t o[3] = {stack[sp - 1].origin[0] + ((child >> 2) & 1) * size,
                        stack[sp - 1].origin[1] + ((child >> 1) & 1) * size,
                        stack[sp - 1].origin[2] + (child & 1) * size};
        if (v != 0 && (o[0] >= p->dims[0] || o[1] >= p->dims[1] || o[2] >= p->dims[2]))
            return FAIL_AT(i, "slot %zu: a %s at voxel %lld,%lld,%lld lies outside the data bounds %d,%d,%d",
                           i, v > 0 ? "parent" : "leaf", (long long)o[0], (long long)o[1],
                           (long long)o[2], p->dims[0], p->dims[1], p->dims[2]);
        if (v > 0) {
            size_t want = next_group * 8;
            if ((uint32_t)sp >= p->depth)
                return FAIL_AT(i, "slot %zu: a parent at level %d, but the tree's depth is %u", i, sp,
                                     p->depth);
            if ((size_t)v >= p->int_count)
                return FAIL_AT(i, "slot %zu: pointer %d lies past the array's %zu ints",
                                     i, v, p->int_count);
            if (v % 8 != 0)
                return FAIL_AT(i, "slot %zu: pointer %d is not a multiple of 8", i, v);
            if ((size_t)v <= i)
                return FAIL_AT(i, "slot %zu: pointer %d goes backwards", i, v);
            if ((size_t)v != want)
                return FAIL_AT(i, "slot %zu: pointer %d breaks depth-first order (expected %zu)", i, v, want);
            next_group++;
            parents++;
            stack[sp].base = (size_t)v;
            stack[sp].slot = 0;
            memcpy(stack[sp].origin, o, sizeof o);
            sp++;
        } else if (v < 0) {
            if (v == INT32_MIN)
                return FAIL_AT(i, "slot %zu: leaf value %d is out of range", i, v);
            leaves++;
        } else {
            empties++;
        }
    }
    if (next_group * 8 != p->int_count)
        return FAIL_AT(next_group * 8, "slot %zu: %zu ints after the last reachable group are never reached",
                             next_group * 8, p->int_count - next_group * 8);
    if (parents != p->parent_count || leaves != p->leaf_count || empties != p->empty_count)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "counts say %llu parents, %llu leaves, %llu empty; the array holds %llu, %llu, %llu",
                             (unsigned long long)p->parent_count, (unsigned long long)p->leaf_count,
                             (unsigned long long)p->empty_count, (unsigned long long)parents,
                             (unsigned long long)leaves, (unsigned long long)empties);
    return SVO_OK;
}

/* Counts one group's slots at level `level`; returns its parent mask, bit j = slot j. */
static unsigned stats_group(const int32_t *g, uint32_t level, svo_packed_stats *s)
{
    unsigned parents = 0;
    int np = 0, nl = 0;
    for (int j = 0; j < 8; j++) {
        parents |= (unsigned)(g[j] > 0) << j;
        np += g[j] > 0;
        nl += g[j] < 0;
    }
    s->parents[level] += (uint64_t)np;
    s->leaves[level] += (uint64_t)nl;
    s->empties[level] += (uint64_t)(8 - np - nl);
    if (nl && level > s->deepest_leaf)
        s->deepest_leaf = level;
    return parents;
}

/* A pre-order walk a group at a time (the slots' kinds are counted with masks, not branches,
 * which a smoke volume's mix of kinds would mispredict). */
void svo_packed_stats_compute(const svo_packed *p, svo_packed_stats *s)
{
    memset(s, 0, sizeof *s);
    struct { size_t base; unsigned parents; } stack[SVO_MAX_DEPTH + 1];
    stack[0].base = 0;
    stack[0].parents = stats_group(p->nodes, 1, s);
    int sp = 1;
    while (sp > 0) {
        unsigned *m = &stack[sp - 1].parents;
        if (!*m) {
            sp--;
            continue;
        }
        int j = __builtin_ctz(*m);
        *m &= *m - 1;
        size_t base = (size_t)p->nodes[stack[sp - 1].base + (size_t)j];
        stack[sp].base = base;
        stack[sp].parents = stats_group(p->nodes + base, (uint32_t)sp + 1, s);
        sp++;
    }
}

void svo_packed_update_world_box(svo_packed *p)
{
    const double *m = p->index_to_world;
    for (int r = 0; r < 3; r++) {
        double lo = m[4 * r + 3], hi = m[4 * r + 3];
        for (int a = 0; a < 3; a++) {
            double c0 = ((double)p->index_min[a] - 0.5) * m[4 * r + a];
            double c1 = ((double)p->index_min[a] + (double)p->dims[a] - 0.5) * m[4 * r + a];
            lo += c0 < c1 ? c0 : c1;
            hi += c0 < c1 ? c1 : c0;
        }
        p->world_min[r] = lo;
        p->world_max[r] = hi;
    }
}

/* Calls fill(region) for every leaf, in pre-order. Regions are clipped by the caller. */
typedef void (*leaf_fn)(const int64_t lo[3], int64_t size, float value, void *user);

static void walk_leaves(const svo_packed *p, leaf_fn fn, void *user)
{
    struct { size_t base; int slot; int64_t origin[3]; } stack[SVO_MAX_DEPTH + 1];
    int sp = 1;
    stack[0].base = 0;
    stack[0].slot = 0;
    memset(stack[0].origin, 0, sizeof stack[0].origin);
    while (sp > 0) {
        if (stack[sp - 1].slot == 8) {
            sp--;
            continue;
        }
        int child = stack[sp - 1].slot++;
        int32_t v = p->nodes[stack[sp - 1].base + (size_t)child];
        if (v == 0)
            continue;
        int64_t size = (int64_t)1 << (p->depth - (uint32_t)sp);
        int64_t o[3] = {stack[sp - 1].origin[0] + ((child >> 2) & 1) * size,
                        stack[sp - 1].origin[1] + ((child >> 1) & 1) * size,
                        stack[sp - 1].origin[2] + (child & 1) * size};
        if (v > 0) {
            stack[sp].base = (size_t)v;
            stack[sp].slot = 0;
            memcpy(stack[sp].origin, o, sizeof o);
            sp++;
        } else {
            fn(o, size, (float)((double)-(int64_t)v * p->value_scale), user);
        }
    }
}

typedef struct dense_fill {
    const int32_t *dims;
    float *voxels;
} dense_fill;

static void fill_dense(const int64_t lo[3], int64_t size, float value, void *user)
{
    dense_fill *d = user;
    int64_t hi[3];
    for (int a = 0; a < 3; a++)
        hi[a] = lo[a] + size < d->dims[a] ? lo[a] + size : d->dims[a];
    for (int64_t z = lo[2]; z < hi[2]; z++)
        for (int64_t y = lo[1]; y < hi[1]; y++)
            for (int64_t x = lo[0]; x < hi[0]; x++)
                d->voxels[(size_t)(x + d->dims[0] * (y + (int64_t)d->dims[1] * z))] = value;
}

svo_status svo_packed_decode(const svo_packed *p, float *voxels, size_t voxel_count, svo_error *err)
{
    size_t want = (size_t)p->dims[0] * (size_t)p->dims[1] * (size_t)p->dims[2];
    if (voxel_count != want)
        return svo_error_set(err, SVO_ERR_ARG, "decode: buffer holds %zu voxels, the grid has %zu",
                             voxel_count, want);
    memset(voxels, 0, want * sizeof *voxels);
    dense_fill d = {p->dims, voxels};
    walk_leaves(p, fill_dense, &d);
    return SVO_OK;
}

/* Sparse decode: leaves are cut into bricks gathered in walk (Morton) order, then sorted
 * into the volume's ascending linear order. */
typedef struct brick_fill {
    svo_volume staging;   /* bricks in arrival order; coords/values only */
    const int32_t *dims;
    int64_t last_brick[3];
    int have_last;
    svo_status st;
    svo_error *err;
} brick_fill;

static float *staging_brick(brick_fill *b, const int64_t c[3])
{
    svo_volume *s = &b->staging;
    if (b->have_last && b->last_brick[0] == c[0] && b->last_brick[1] == c[1] && b->last_brick[2] == c[2])
        return &s->brick_values[(s->brick_count - 1) * SVO_BRICK_VOXELS];
    if (s->brick_count == s->brick_capacity) {
        svo_status st = svo_volume_reserve(s, s->brick_capacity ? 2 * s->brick_capacity : 64, b->err);
        if (st != SVO_OK) {
            b->st = st;
            return NULL;
        }
    }
    size_t i = s->brick_count++;
    for (int a = 0; a < 3; a++)
        s->brick_coords[3 * i + a] = (int32_t)c[a];
    memset(&s->brick_values[i * SVO_BRICK_VOXELS], 0, SVO_BRICK_VOXELS * sizeof(float));
    memcpy(b->last_brick, c, sizeof b->last_brick);
    b->have_last = 1;
    return &s->brick_values[i * SVO_BRICK_VOXELS];
}

static void fill_bricks(const int64_t lo[3], int64_t size, float value, void *user)
{
    brick_fill *b = user;
    if (b->st != SVO_OK)
        return;
    int64_t hi[3];
    for (int a = 0; a < 3; a++) {
        hi[a] = lo[a] + size < b->dims[a] ? lo[a] + size : b->dims[a];
        if (hi[a] <= lo[a])
            return;
    }
    /* A leaf is either inside one brick or covers whole bricks (both are aligned cubes). */
    int64_t c0[3], c1[3];
    for (int a = 0; a < 3; a++) {
        c0[a] = lo[a] / SVO_BRICK;
        c1[a] = (hi[a] - 1) / SVO_BRICK;
    }
    for (int64_t cz = c0[2]; cz <= c1[2]; cz++)
        for (int64_t cy = c0[1]; cy <= c1[1]; cy++)
            for (int64_t cx = c0[0]; cx <= c1[0]; cx++) {
                int64_t c[3] = {cx, cy, cz};
                float *vals = staging_brick(b, c);
                if (!vals)
                    return;
                for (int64_t z = cz * SVO_BRICK; z < (cz + 1) * SVO_BRICK; z++)
                    for (int64_t y = cy * SVO_BRICK; y < (cy + 1) * SVO_BRICK; y++)
                        for (int64_t x = cx * SVO_BRICK; x < (cx + 1) * SVO_BRICK; x++)
                            if (x >= lo[0] && x < hi[0] && y >= lo[1] && y < hi[1] && z >= lo[2] && z < hi[2])
                                vals[(x - cx * SVO_BRICK) + SVO_BRICK * ((y - cy * SVO_BRICK) + SVO_BRICK * (z - cz * SVO_BRICK))] = value;
            }
}

typedef struct keyed { uint64_t key; size_t index; } keyed;

static int compare_keyed(const void *a, const void *b)
{
    uint64_t x = ((const keyed *)a)->key, y = ((const keyed *)b)->key;
    return x < y ? -1 : x > y;
}

svo_status svo_packed_to_volume(const svo_packed *p, svo_volume *out, svo_error *err)
{
    svo_volume v;
    svo_status st = svo_volume_init(&v, p->dims, err);
    if (st != SVO_OK)
        return st;
    memcpy(v.index_min, p->index_min, sizeof v.index_min);
    memcpy(v.index_to_world, p->index_to_world, sizeof v.index_to_world);
    brick_fill b = {0};
    b.dims = p->dims;
    b.st = SVO_OK;
    b.err = err;
    memcpy(b.staging.dims, p->dims, sizeof b.staging.dims);
    walk_leaves(p, fill_bricks, &b);
    st = b.st;
    keyed *order = NULL;
    size_t n = b.staging.brick_count;
    if (st == SVO_OK && n && !(order = malloc(n * sizeof *order)))
        st = svo_error_set(err, SVO_ERR_NOMEM, "decode: out of memory for %zu bricks", n);
    if (st == SVO_OK) {
        for (size_t i = 0; i < n; i++) {
            order[i].key = svo_volume_brick_key(&v, &b.staging.brick_coords[3 * i]);
            order[i].index = i;
        }
        if (n) /* qsort's base must not be NULL, even for no elements */
            qsort(order, n, sizeof *order, compare_keyed);
        st = svo_volume_reserve(&v, n, err);
        for (size_t i = 0; st == SVO_OK && i < n; i++)
            st = svo_volume_add_brick(&v, &b.staging.brick_coords[3 * order[i].index],
                                      &b.staging.brick_values[order[i].index * SVO_BRICK_VOXELS], err);
    }
    free(order);
    svo_volume_free(&b.staging);
    if (st != SVO_OK) {
        svo_volume_free(&v);
        return st;
    }
    *out = v;
    return SVO_OK;
}

void svo_packed_free(svo_packed *p)
{
    free(p->nodes);
    memset(p, 0, sizeof *p);
}
