/* The reference pack (svo_reference.h): insert every voxel from the root, merge equal leaf
 * siblings, flatten depth first. Written for being obviously right, not for speed or
 * memory: no part of svo_build is used. */
#include "svo_reference.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct ref_node {
    struct ref_node *child[8];  /* NULL: empty */
    int leaf;
    int32_t q;                  /* leaf: the quantized value */
} ref_node;

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void ref_free(ref_node *n)
{
    if (!n)
        return;
    for (int c = 0; c < 8; c++)
        ref_free(n->child[c]);
    free(n);
}

/* Algorithm 1: walks from the root to voxel (x, y, z), making the nodes on the way. */
static int ref_insert(ref_node *root, int depth, int x, int y, int z, int32_t q, uint64_t *nodes)
{
    ref_node *n = root;
    int half = 1 << (depth - 1), ox = 0, oy = 0, oz = 0;
    for (int level = 1; level <= depth; level++) {
        int cx = x >= ox + half, cy = y >= oy + half, cz = z >= oz + half;
        int c = cx << 2 | cy << 1 | cz;
        if (!n->child[c]) {
            if (!(n->child[c] = calloc(1, sizeof(ref_node))))
                return 0;
            (*nodes)++;
        }
        n = n->child[c];
        ox += cx * half;
        oy += cy * half;
        oz += cz * half;
        half /= 2;
    }
    n->leaf = 1;
    n->q = q;
    return 1;
}

/* Bottom-up: a node whose 8 children are leaves of one value becomes that leaf. */
static void ref_merge(ref_node *n, int is_root)
{
    for (int c = 0; c < 8; c++)
        if (n->child[c] && !n->child[c]->leaf)
            ref_merge(n->child[c], 0);
    if (is_root)
        return;
    for (int c = 0; c < 8; c++)
        if (!n->child[c] || !n->child[c]->leaf || n->child[c]->q != n->child[0]->q)
            return;
    n->leaf = 1;
    n->q = n->child[0]->q;
    for (int c = 0; c < 8; c++) {
        free(n->child[c]);
        n->child[c] = NULL;
    }
}

static size_t ref_groups(const ref_node *n)
{
    size_t groups = 1;
    for (int c = 0; c < 8; c++)
        if (n->child[c] && !n->child[c]->leaf)
            groups += ref_groups(n->child[c]);
    return groups;
}

/* Algorithm 2: n's children into group `base` / 8; a parent child takes the next group and
 * is written before its later siblings' subtrees, which makes the numbering pre-order. */
static void ref_flatten(const ref_node *n, int32_t *out, size_t base, size_t *next, svo_packed *p)
{
    for (int c = 0; c < 8; c++) {
        const ref_node *ch = n->child[c];
        if (!ch) {
            out[base + (size_t)c] = 0;
            p->empty_count++;
        } else if (ch->leaf) {
            out[base + (size_t)c] = -ch->q;
            p->leaf_count++;
        } else {
            size_t g = (*next)++;
            out[base + (size_t)c] = (int32_t)(8 * g);
            p->parent_count++;
            ref_flatten(ch, out, 8 * g, next, p);
        }
    }
}

svo_status svo_reference_build(const svo_volume *vol, const svo_reference_options *opt_in,
                               svo_packed *out, svo_reference_stats *stats, svo_error *err)
{
    svo_reference_options defaults = {0};
    const svo_reference_options *opt = opt_in ? opt_in : &defaults;
    memset(out, 0, sizeof *out);
    if (!isfinite(opt->threshold))
        return svo_error_set(err, SVO_ERR_ARG, "reference: the threshold must be finite");
    double t0 = now_seconds();
    int32_t maxdim = vol->dims[0];
    for (int a = 1; a < 3; a++)
        maxdim = vol->dims[a] > maxdim ? vol->dims[a] : maxdim;
    int depth = 1;
    while (((int64_t)1 << depth) < maxdim)
        depth++;
    if (depth > SVO_MAX_DEPTH)
        return svo_error_set(err, SVO_ERR_LIMIT, "reference: a %d voxel edge needs depth %d, beyond %d",
                             maxdim, depth, SVO_MAX_DEPTH);

    /* The scale: from the largest kept density. */
    float vmax = 0.0f;
    for (size_t i = 0; i < vol->brick_count * SVO_BRICK_VOXELS; i++) {
        float d = vol->brick_values[i];
        if (d > 0.0f && d > opt->threshold && d > vmax)
            vmax = d;
    }
    double scale = 1.0;
    if (vmax > 0.0f) {
        int e;
        frexp((double)vmax, &e);
        scale = ldexp(1.0, e - 30);
    }

    ref_node *root = calloc(1, sizeof *root);
    uint64_t nodes = 1;
    int ok = root != NULL;
    for (size_t b = 0; ok && b < vol->brick_count; b++) {
        const int32_t *c = &vol->brick_coords[3 * b];
        const float *v = &vol->brick_values[b * SVO_BRICK_VOXELS];
        for (int k = 0; ok && k < SVO_BRICK_VOXELS; k++) {
            float d = v[k];
            if (!(d > 0.0f && d > opt->threshold))
                continue;
            long long q = llround((double)d / scale);
            int x = 8 * c[0] + k % 8, y = 8 * c[1] + k / 8 % 8, z = 8 * c[2] + k / 64;
            ok = ref_insert(root, depth, x, y, z, (int32_t)(q < 1 ? 1 : q), &nodes);
        }
    }
    if (!ok) {
        ref_free(root);
        return svo_error_set(err, SVO_ERR_NOMEM, "reference: out of memory after %llu nodes",
                             (unsigned long long)nodes);
    }
    ref_merge(root, 1);
    double t1 = now_seconds();

    size_t groups = ref_groups(root);
    if (groups > ((size_t)INT32_MAX - 7) / 8) {
        ref_free(root);
        return svo_error_set(err, SVO_ERR_LIMIT, "reference: %zu groups do not fit the format's 2^31 ints", groups);
    }
    int32_t *arr = malloc(groups * 8 * sizeof *arr);
    if (!arr) {
        ref_free(root);
        return svo_error_set(err, SVO_ERR_NOMEM, "reference: out of memory for %zu ints", groups * 8);
    }
    size_t next = 1;
    ref_flatten(root, arr, 0, &next, out);
    ref_free(root);
    double t2 = now_seconds();

    out->depth = (uint32_t)depth;
    memcpy(out->dims, vol->dims, sizeof out->dims);
    memcpy(out->index_min, vol->index_min, sizeof out->index_min);
    memcpy(out->index_to_world, vol->index_to_world, sizeof out->index_to_world);
    svo_packed_update_world_box(out);
    out->value_scale = scale;
    out->int_count = groups * 8;
    out->nodes = arr;
    if (stats) {
        stats->build_seconds = t1 - t0;
        stats->flatten_seconds = t2 - t1;
        stats->nodes = nodes;
        stats->node_bytes = nodes * sizeof(ref_node);
    }
    return SVO_OK;
}
