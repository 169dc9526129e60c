#include "shadow_cache.h"

#include <stdlib.h>
#include <string.h>

#include "svo_parallel.h"
#include "svo_shadow_cache.h"

/* A level of the walk: the group being listed, its next octant, the corner of its parent's
 * cube (voxels, from the root's corner) and the slot of the ancestor at the cache's level
 * (-1 above it). */
typedef struct walk_frame {
    int32_t base;
    int next;
    int32_t corner[3];
    int32_t anc;
} walk_frame;

/* The work lists' sizes, written as well where the arrays are given (pre-order, so that
 * neighbouring points lie near each other and take similar shadow rays); table: the side
 * table's floats so far. */
typedef struct walk_out {
    int32_t *points, *copies, *splits;
    size_t point_count, copy_count, split_count, table;
} walk_out;

static void emit_point(const svo_packed *p, const int32_t c[3], int32_t size, int32_t slot,
                       walk_out *w)
{
    if (w->points) {
        int32_t *q = w->points + 4 * w->point_count;
        for (int a = 0; a < 3; a++) {
            int32_t hi = c[a] + size < p->dims[a] ? c[a] + size : p->dims[a];
            q[a] = c[a] + (hi > c[a] ? hi : c[a] + size); /* twice the clipped centre */
        }
        q[3] = slot;
    }
    w->point_count++;
}

/* A leaf of edge size above the cache's grain g (voxels): split into n^3 sub-cubes, n =
 * min(size / g, SVO_SHADOW_CACHE_SPLIT), each a point writing the side table, while the
 * table's offsets stay exact in a float; else one point. */
static void emit_leaf(const svo_packed *p, const int32_t c[3], int32_t size, int32_t g, int32_t slot,
                      walk_out *w)
{
    int32_t n = size / g < SVO_SHADOW_CACHE_SPLIT ? size / g : SVO_SHADOW_CACHE_SPLIT;
    size_t need = 2 + (size_t)n * (size_t)n * (size_t)n;
    if (n <= 1 || w->table + need > SVO_SHADOW_CACHE_TABLE_MAX) {
        emit_point(p, c, size, slot, w);
        return;
    }
    int ls = 0, ln = 0;
    while ((1 << ls) < size)
        ls++;
    while ((1 << ln) < n)
        ln++;
    if (w->splits) {
        int32_t *s = w->splits + 3 * w->split_count;
        s[0] = slot;
        s[1] = (int32_t)w->table;
        s[2] = ls << 8 | ln;
    }
    w->split_count++;
    int32_t e = size / n;
    for (int32_t k = 0; k < n * n * n; k++) {
        int32_t q[3] = {c[0] + (k / (n * n)) * e, c[1] + (k / n % n) * e, c[2] + (k % n) * e};
        emit_point(p, q, e, (int32_t)(p->int_count + w->table + 2 + (size_t)k), w);
    }
    w->table += need;
}

/* parents 1: every parent slot gets a value as well (--lod reads a node's): a point of its
 * own down to the cache's level, a copy of its ancestor's there below it. */
static void walk_tree(const svo_packed *p, int depth, int parents, walk_out *w)
{
    walk_frame st[SVO_MAX_DEPTH + 1];
    int sp = 0;
    memset(&st[0], 0, sizeof st[0]);
    st[0].anc = -1;
    while (sp >= 0) {
        walk_frame *f = &st[sp];
        if (f->next == 8) {
            sp--;
            continue;
        }
        int oct = f->next++, level = sp + 1;
        int32_t size = (int32_t)1 << ((int)p->depth - level);
        int32_t c[3] = {f->corner[0] + ((oct >> 2) & 1) * size, f->corner[1] + ((oct >> 1) & 1) * size,
                        f->corner[2] + (oct & 1) * size};
        int32_t slot = f->base + oct, v = p->nodes[slot];
        if (v == 0)
            continue;
        if (level > depth && (v < 0 || parents)) {
            if (w->copies) {
                w->copies[2 * w->copy_count] = slot;
                w->copies[2 * w->copy_count + 1] = f->anc;
            }
            w->copy_count++;
            if (v < 0)
                continue;
        }
        if (v < 0)
            emit_leaf(p, c, size, (int32_t)1 << ((int)p->depth - depth), slot, w);
        else if (level == depth || (parents && level < depth))
            emit_point(p, c, size, slot, w);
        if (v > 0 && level < (int)p->depth && sp + 1 <= SVO_MAX_DEPTH) {
            walk_frame *g = &st[++sp];
            g->base = v;
            g->next = 0;
            memcpy(g->corner, c, sizeof c);
            g->anc = level == depth ? slot : f->anc;
        }
    }
}

svo_status svo_shadow_cache_lists_make(const svo_packed *p, int depth, int parents,
                                       svo_shadow_cache_lists *out, svo_error *err)
{
    memset(out, 0, sizeof *out);
    if (depth == 0)
        depth = (int)p->depth;
    if (depth < 1 || depth > (int)p->depth)
        return svo_error_set(err, SVO_ERR_ARG,
                             "--shadow-depth: %d is not allowed (allowed: 1..%u, the tree's depth)",
                             depth, (unsigned)p->depth);
    walk_out w = {0};
    if (p->int_count >= 8)
        walk_tree(p, depth, parents, &w);
    out->depth = depth;
    out->points = malloc((w.point_count ? w.point_count : 1) * 4 * sizeof(int32_t));
    out->copies = malloc((w.copy_count ? w.copy_count : 1) * 2 * sizeof(int32_t));
    out->splits = malloc((w.split_count ? w.split_count : 1) * 3 * sizeof(int32_t));
    if (!out->points || !out->copies || !out->splits) {
        svo_shadow_cache_lists_free(out);
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for the shadow cache's lists "
                             "(%zu points, %zu copies)", w.point_count, w.copy_count);
    }
    walk_out fill = {out->points, out->copies, out->splits, 0, 0, 0, 0};
    if (p->int_count >= 8)
        walk_tree(p, depth, parents, &fill);
    out->point_count = fill.point_count;
    out->copy_count = fill.copy_count;
    out->split_count = fill.split_count;
    out->count = p->int_count + fill.table;
    return SVO_OK;
}

size_t svo_shadow_cache_point_budget(int width, int height)
{
    double n = SVO_SHADOW_CACHE_POINTS_PER_PIXEL * (double)(width > 0 ? width : 0) * (double)(height > 0 ? height : 0);
    return n > (double)SVO_SHADOW_CACHE_POINTS_MIN ? (size_t)n : SVO_SHADOW_CACHE_POINTS_MIN;
}

/* counts[D]: the points of the lists at level D (walk_tree's point_count), for every D of
 * 1..the tree's depth, in one walk: a parent at level L is a point of level L, a leaf at
 * level L a point, or 2^(3 (D - L)) split points (at most SVO_SHADOW_CACHE_SPLIT^3), of
 * each level D >= L, the side table of each D growing as walk_tree's does, in the same
 * pre-order. */
static void count_levels(const svo_packed *p, size_t counts[SVO_MAX_DEPTH + 1])
{
    size_t table[SVO_MAX_DEPTH + 1];
    memset(table, 0, sizeof table);
    memset(counts, 0, (SVO_MAX_DEPTH + 1) * sizeof *counts);
    int32_t base[SVO_MAX_DEPTH + 1];
    int next[SVO_MAX_DEPTH + 1], depth = (int)p->depth, sp = 0;
    base[0] = 0;
    next[0] = 0;
    while (sp >= 0) {
        if (next[sp] == 8) {
            sp--;
            continue;
        }
        int level = sp + 1;
        int32_t v = p->nodes[base[sp] + next[sp]++];
        if (v > 0) {
            counts[level]++;
            if (level < depth && sp + 1 <= SVO_MAX_DEPTH) {
                base[++sp] = v;
                next[sp] = 0;
            }
        }
        for (int d = level; v < 0 && d <= depth; d++) {
            size_t n = d - level < 8 ? (size_t)1 << (d - level) : SVO_SHADOW_CACHE_SPLIT;
            n = n < SVO_SHADOW_CACHE_SPLIT ? n : SVO_SHADOW_CACHE_SPLIT;
            size_t need = 2 + n * n * n;
            if (n <= 1 || table[d] + need > SVO_SHADOW_CACHE_TABLE_MAX) {
                counts[d]++;
            } else {
                counts[d] += n * n * n;
                table[d] += need;
            }
        }
    }
}

svo_status svo_shadow_cache_default_depth(const svo_packed *p, size_t budget, int *depth, svo_error *err)
{
    if (p->depth < 1)
        return svo_error_set(err, SVO_ERR_ARG, "the shadow cache of a tree of depth %u", (unsigned)p->depth);
    int d = (int)p->depth;
    size_t counts[SVO_MAX_DEPTH + 1];
    if (p->int_count >= 8) {
        count_levels(p, counts);
        while (d > 1 && counts[d] > budget)
            d--;
    }
    *depth = d;
    return SVO_OK;
}

void svo_shadow_cache_lists_free(svo_shadow_cache_lists *l)
{
    free(l->points);
    free(l->copies);
    free(l->splits);
    memset(l, 0, sizeof *l);
}

svo_status svo_shadow_cache_alloc(size_t count, float **out, svo_error *err)
{
    float *c = malloc((count ? count : 1) * sizeof *c);
    if (!c)
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for the shadow cache (%zu floats)", count);
    for (size_t i = 0; i < count; i++)
        c[i] = 1.0f;
    *out = c;
    return SVO_OK;
}

svo_status svo_shadow_cache_octree_alloc(const svo_shadow_cache_lists *l, size_t int_count, float **out,
                                         svo_error *err)
{
    svo_status s = svo_shadow_cache_alloc(l->count, out, err);
    if (s != SVO_OK)
        return s;
    /* A split leaf's slot: -(its table offset + 1); the table's header: the leaf's and the
     * split's log2 edges (svo_shadow_cache.h). */
    for (size_t k = 0; k < l->split_count; k++) {
        const int32_t *sp = l->splits + 3 * k;
        (*out)[sp[0]] = -(float)(sp[1] + 1);
        (*out)[int_count + (size_t)sp[1]] = (float)(sp[2] >> 8);
        (*out)[int_count + (size_t)sp[1] + 1] = (float)(sp[2] & 255);
    }
    return SVO_OK;
}

/* Items are dealt to the threads in chunks, round robin: the cost of a shadow ray depends
 * on where its point is, and neighbouring points cost alike. */
#define CACHE_CHUNK 1024

typedef struct cache_job {
    const svo_cpu_ctx *ctx;
    const svo_shadow_cache_lists *l;
    float *cache;
    const int32_t *dims; /* texture mode: the T_light texture's */
    size_t count;
    int threads;
    int stage;           /* 0: points, 1: copies, 2: texels */
} cache_job;

static void cache_item(const cache_job *j, size_t k)
{
    const svo_cpu_ctx *ctx = j->ctx;
    if (j->stage == 0) {
        const int32_t *q = j->l->points + 4 * k;
        svo_ivec4 v = {q[0], q[1], q[2], q[3]};
        if (v.w >= 0 && (size_t)v.w < j->l->count)
            j->cache[v.w] = svo_cache_point_value(ctx, v.w, svo_cache_tau_at(ctx, svo_cache_point_centre(ctx, v)));
    } else if (j->stage == 1) {
        int32_t to = j->l->copies[2 * k], from = j->l->copies[2 * k + 1];
        if (to >= 0 && (size_t)to < j->l->count && from >= 0 && (size_t)from < j->l->count)
            j->cache[to] = j->cache[from];
    } else {
        size_t nx = (size_t)j->dims[0], ny = (size_t)j->dims[1];
        svo_vec3 c = svo_cache_texel_centre(ctx, (int)(k % nx), (int)(k / nx % ny), (int)(k / (nx * ny)));
        j->cache[k] = svo_expf(-svo_cache_tau_at(ctx, c));
    }
}

static void cache_work(void *arg, int t)
{
    const cache_job *j = arg;
    for (size_t c = (size_t)t * CACHE_CHUNK; c < j->count; c += (size_t)j->threads * CACHE_CHUNK) {
        size_t end = c + CACHE_CHUNK < j->count ? c + CACHE_CHUNK : j->count;
        for (size_t k = c; k < end; k++)
            cache_item(j, k);
    }
}

static void cache_run(cache_job *j, int threads)
{
    int n = threads > 0 ? threads : svo_parallel_threads();
    n = n > SVO_PARALLEL_MAX_THREADS ? SVO_PARALLEL_MAX_THREADS : (n < 1 ? 1 : n);
    j->threads = n;
    svo_parallel_for(n, cache_work, j);
}

svo_status svo_shadow_cache_cpu_rebuild(const svo_cpu_ctx *ctx, const svo_shadow_cache_lists *l,
                                        float *cache, int threads, svo_error *err)
{
    if (ctx->scene.mode.x != SVO_MODE_OCTREE || !ctx->nodes)
        return svo_error_set(err, SVO_ERR_ARG, "the octree's shadow cache needs octree mode and nodes");
    cache_job j = {ctx, l, cache, NULL, l->point_count, 1, 0};
    cache_run(&j, threads);
    /* Every copy reads a point's value: after all of them. */
    j.stage = 1;
    j.count = l->copy_count;
    cache_run(&j, threads);
    return SVO_OK;
}

svo_status svo_shadow_cache_texture_size(const int32_t dims[3], int32_t out[3], int *edge,
                                         svo_error *err)
{
    if (dims[0] < 1 || dims[1] < 1 || dims[2] < 1)
        return svo_error_set(err, SVO_ERR_ARG, "a T_light texture for %dx%dx%d voxels", dims[0],
                             dims[1], dims[2]);
    uint64_t n = (uint64_t)dims[0] * (uint64_t)dims[1] * (uint64_t)dims[2];
    int e = n <= SVO_SHADOW_CACHE_FULL_VOXELS ? 1 : 2;
    for (int a = 0; a < 3; a++)
        out[a] = (dims[a] + e - 1) / e;
    *edge = e;
    return SVO_OK;
}

svo_status svo_shadow_cache_cpu_texture(const svo_cpu_ctx *ctx, const int32_t dims[3], float *texels,
                                        int threads, svo_error *err)
{
    if (ctx->scene.mode.x != SVO_MODE_TEXTURE || !ctx->texels)
        return svo_error_set(err, SVO_ERR_ARG, "the T_light texture needs texture mode and texels");
    cache_job j = {ctx, NULL, texels, dims, (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2], 1, 2};
    cache_run(&j, threads);
    return SVO_OK;
}
