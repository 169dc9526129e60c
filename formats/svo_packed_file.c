/* .svo reading and writing; the layout is in formats/FORMAT.md. */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "svo_io.h"
#include "svo_packed.h"
#include "svo_transform.h"

static const unsigned char SVOP_MAGIC[8] = {'S', 'V', 'O', 'P', '\r', '\n', 0x1a, '\n'};
enum { MAX_HEADER = 4096, CHUNK_INTS = 1 << 18 };

/* One buffer's compression, on a thread of its own while the next buffer is filled. */
typedef struct compress_job {
    svo_payload_writer *pw;
    const void *data;
    size_t n;
    svo_status st;
    svo_error err;
} compress_job;

static void *compress_run(void *arg)
{
    compress_job *j = arg;
    j->st = svo_payload_writer_write(j->pw, j->data, j->n, &j->err);
    return NULL;
}

typedef struct array_fill {
    const int32_t *nodes;
} array_fill;

static svo_status fill_from_array(void *user, int32_t *dst, size_t first, size_t count, svo_error *err)
{
    (void)err;
    memcpy(dst, ((const array_fill *)user)->nodes + first, count * sizeof *dst);
    return SVO_OK;
}

/* ---- payload encoding 2, split (FORMAT.md "Payload encoding 2: split") ------------------- */

enum {
    SPLIT_CHUNK = SVO_PACKED_SPLIT_CHUNK,
    SPLIT_HEADER = 24,   /* a chunk's header: its leaf count, then its 5 streams' sizes */
    SPLIT_STREAMS = 5,   /* the structure, then byte 0 (lowest) .. 3 of every leaf value */
    SPLIT_MIN_STREAM = 8 /* the shortest zlib stream: header, empty final block, Adler-32 */
};
enum { CODE_EMPTY = 0, CODE_LEAF = 1, CODE_PARENT = 2 };

/* Level 1 with run-length matches only, for all 5 streams: files within 2% of what levels
 * 6 and 9 give (or smaller), in a fifth to a twentieth of the time (docs/compression.md). */
enum { SPLIT_LEVEL = 1, SPLIT_STRATEGY = Z_RLE };

const char *svo_packed_encoding_name(uint32_t encoding)
{
    static const char *names[] = {"raw", "zlib", "split"};
    return encoding <= SVO_ENCODING_SPLIT ? names[encoding] : "unknown";
}

/* CRC-32 of ints as the little-endian bytes the format's CRC covers. */
static uint32_t crc_ints(uint32_t crc, const int32_t *v, size_t n)
{
    if (svo_host_is_little_endian()) {
        for (size_t done = 0; done < n;) {
            size_t take = n - done < ((size_t)1 << 28) ? n - done : ((size_t)1 << 28);
            crc = (uint32_t)crc32(crc, (const unsigned char *)(v + done), (uInt)(4 * take));
            done += take;
        }
        return crc;
    }
    unsigned char b[4096];
    for (size_t done = 0; done < n;) {
        size_t take = n - done < sizeof b / 4 ? n - done : sizeof b / 4;
        for (size_t k = 0; k < take; k++)
            svo_put_i32(b + 4 * k, v[done + k]);
        crc = (uint32_t)crc32(crc, b, (uInt)(4 * take));
        done += take;
    }
    return crc;
}

/* The CRC-32 of an array in pieces, one a thread, joined by crc32_combine. */
typedef struct crc_job {
    const int32_t *v;
    size_t n, piece;
    uint32_t crc[SVO_PARALLEL_MAX_THREADS];
} crc_job;

static void crc_piece(void *ctx, int i)
{
    crc_job *j = ctx;
    size_t at = (size_t)i * j->piece, n = j->n - at < j->piece ? j->n - at : j->piece;
    j->crc[i] = crc_ints((uint32_t)crc32(0L, Z_NULL, 0), j->v + at, n);
}

static uint32_t crc_ints_parallel(const int32_t *v, size_t n)
{
    int threads = n < ((size_t)1 << 20) ? 1 : svo_parallel_threads(); /* below 4 MiB, one is enough */
    crc_job j = {v, n, (n + (size_t)threads - 1) / (size_t)threads, {0}};
    svo_parallel_for(threads, crc_piece, &j);
    uint32_t crc = j.crc[0];
    for (int i = 1; i < threads; i++) {
        size_t at = (size_t)i * j.piece, len = n - at < j.piece ? n - at : j.piece;
        crc = (uint32_t)crc32_combine(crc, j.crc[i], (z_off_t)(4 * len));
    }
    return crc;
}

/* The pre-order walk that gives the k-th parent met the pointer 8 k. It needs the groups in
 * array order, the order they come in, so it runs as they arrive, one stack entry a level. */
typedef struct split_walk {
    uint32_t depth;
    int sp;
    int waiting;           /* a parent was met: the next group is its children */
    uint64_t groups;       /* groups fed so far */
    uint64_t pending_slot; /* that parent's slot */
    int32_t pending_value; /* the writer's value in it, checked when the group comes */
    uint32_t pending_origin[3]; /* its cube's lowest voxel: the next group's origin */
    struct {
        uint64_t base;
        unsigned parents;  /* the group's parent slots not yet walked into, bit j = slot j */
        uint32_t origin[3];
        int32_t value[8];
    } stack[SVO_MAX_DEPTH];
} split_walk;

typedef enum walk_result { WALK_OK, WALK_UNREACHED, WALK_TOO_DEEP, WALK_POINTER } walk_result;

static void walk_init(split_walk *w, uint32_t depth)
{
    memset(w, 0, sizeof *w);
    w->depth = depth;
    w->waiting = 1; /* for the root's children */
}

/* Takes the next group (bit j of parents: slot j is a parent; value: the writer's ints, to
 * check, or NULL), then walks on to the parent whose children come next. */
static walk_result walk_feed(split_walk *w, unsigned parents, const int32_t *value)
{
    if (!w->waiting)
        return WALK_UNREACHED;
    if (value && w->groups > 0 && (uint64_t)(int64_t)w->pending_value != 8 * w->groups)
        return WALK_POINTER;
    if ((uint32_t)w->sp + 1 >= w->depth && parents)
        return WALK_TOO_DEEP; /* the group is at the voxel level */
    w->stack[w->sp].base = 8 * w->groups;
    w->stack[w->sp].parents = parents;
    memcpy(w->stack[w->sp].origin, w->pending_origin, sizeof w->pending_origin);
    if (value)
        memcpy(w->stack[w->sp].value, value, sizeof w->stack[w->sp].value);
    w->sp++;
    w->groups++;
    while (w->sp > 0) {
        unsigned *m = &w->stack[w->sp - 1].parents;
        if (*m) {
            int j = 0;
            while (!(*m >> j & 1u))
                j++;
            *m &= *m - 1;
            w->pending_slot = w->stack[w->sp - 1].base + (uint64_t)j;
            w->pending_value = w->stack[w->sp - 1].value[j];
            uint32_t size = (1u << w->depth) >> w->sp; /* the level's cube: validate_slot's layout */
            for (int a = 0; a < 3; a++)
                w->pending_origin[a] = w->stack[w->sp - 1].origin[a] + (uint32_t)(j >> (2 - a) & 1) * size;
            return WALK_OK;
        }
        w->sp--;
    }
    w->waiting = 0;
    return WALK_OK;
}

/* The slots of the group the walk takes next that lie outside [0, dims), bit j = slot j. */
static unsigned walk_outside(const split_walk *w, const int32_t dims[3])
{
    static const unsigned axis_slots[3] = {0xf0u, 0xccu, 0xaau}; /* slot j's offset bit per axis */
    uint32_t size = (1u << w->depth) >> (w->sp + 1);
    unsigned out = 0;
    for (int a = 0; a < 3; a++) {
        uint32_t o = w->pending_origin[a];
        out |= o >= (uint32_t)dims[a] ? 0xffu : o + size >= (uint32_t)dims[a] ? axis_slots[a] : 0u;
    }
    return out;
}

/* The walk's complaint about the group starting at slot `group_slot`, as "slot N: why". */
static void walk_message(const split_walk *w, walk_result r, uint64_t group_slot, unsigned parents,
                         char *out, size_t n)
{
    int j = 0;
    while (parents && !(parents >> j & 1u))
        j++;
    if (r == WALK_POINTER)
        snprintf(out, n, "slot %llu: pointer %d is not %llu, its place in the depth-first layout",
                 (unsigned long long)w->pending_slot, w->pending_value, (unsigned long long)(8 * w->groups));
    else if (r == WALK_TOO_DEEP)
        snprintf(out, n, "slot %llu: a parent at level %u, but the tree's depth is %u",
                 (unsigned long long)group_slot + (uint64_t)j, w->depth, w->depth);
    else
        snprintf(out, n, "slot %llu: group never reached (the tree ends before it)",
                 (unsigned long long)group_slot);
}

/* One chunk's encoding, on a thread of its own. */
typedef struct split_chunk {
    const int32_t *ints;
    size_t n;           /* slots, a multiple of 8 */
    unsigned char *out; /* the chunk's header and streams */
    size_t out_len;
    uint64_t leaves;
    uint32_t crc;       /* of the ints */
    int ok;
} split_chunk;

/* Deflates in[0..n) into one whole zlib stream at out; returns its length, 0 on failure. */
static size_t deflate_whole(int level, int strategy, const unsigned char *in, size_t n,
                            unsigned char *out, size_t cap)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    if (deflateInit2(&z, level, Z_DEFLATED, 15, 8, strategy) != Z_OK)
        return 0;
    z.next_in = (unsigned char *)(uintptr_t)in;
    z.avail_in = (uInt)n;
    z.next_out = out;
    z.avail_out = (uInt)cap;
    int zr = deflate(&z, Z_FINISH);
    size_t len = cap - z.avail_out;
    deflateEnd(&z);
    return zr == Z_STREAM_END ? len : 0;
}

/* Splits the chunk's slots into codes and value byte planes (stride n) in scratch; returns
 * the leaf count. */
static size_t split_slots(const int32_t *ints, size_t n, unsigned char *codes, unsigned char *planes)
{
    size_t leaves = 0;
    memset(codes, 0, n / 4);
    for (size_t i = 0; i < n; i++) {
        int32_t v = ints[i];
        if (v > 0) {
            codes[i >> 2] |= (unsigned char)(CODE_PARENT << (2 * (i & 3)));
        } else if (v < 0) {
            uint32_t q = 0u - (uint32_t)v;
            codes[i >> 2] |= (unsigned char)(CODE_LEAF << (2 * (i & 3)));
            for (int b = 0; b < 4; b++)
                planes[(size_t)b * n + leaves] = (unsigned char)(q >> (8 * b));
            leaves++;
        }
    }
    return leaves;
}

static void split_encode(void *ctx, int i)
{
    split_chunk *c = (split_chunk *)ctx + i;
    size_t n = c->n;
    c->ok = 0;
    unsigned char *scratch = malloc(n / 4 + 4 * n);
    if (!scratch)
        return;
    size_t leaves = split_slots(c->ints, n, scratch, scratch + n / 4);
    size_t cap = SPLIT_HEADER + compressBound((uLong)(n / 4)) + 4 * compressBound((uLong)leaves);
    c->out = malloc(cap);
    if (c->out) {
        size_t pos = SPLIT_HEADER, len = 1;
        svo_put_u32(c->out, (uint32_t)leaves);
        for (int s = 0; s < SPLIT_STREAMS && len; s++) {
            const unsigned char *in = s ? scratch + n / 4 + (size_t)(s - 1) * n : scratch;
            len = deflate_whole(SPLIT_LEVEL, SPLIT_STRATEGY, in, s ? leaves : n / 4, c->out + pos, cap - pos);
            svo_put_u32(c->out + 4 + 4 * s, (uint32_t)len);
            pos += len;
        }
        c->out_len = pos;
        c->ok = len > 0;
    }
    c->leaves = leaves;
    c->crc = crc_ints((uint32_t)crc32(0L, Z_NULL, 0), c->ints, n);
    free(scratch);
}

/* Up to SVO_PARALLEL_MAX_THREADS chunks encoded at once, then walked in order. */
typedef struct split_batch {
    split_chunk chunk[SVO_PARALLEL_MAX_THREADS];
    int count;
    uint64_t first;   /* the batch's first slot */
    split_walk *walk;
    const char *path;
    svo_status st;
    svo_error err;
} split_batch;

static void *split_batch_run(void *arg)
{
    split_batch *b = arg;
    svo_parallel_for(b->count, split_encode, b->chunk);
    b->st = SVO_OK;
    for (int c = 0; c < b->count && b->st == SVO_OK; c++) {
        const int32_t *ints = b->chunk[c].ints;
        if (!b->chunk[c].ok)
            b->st = svo_error_set(&b->err, SVO_ERR_NOMEM, "%s: out of memory for compression", b->path);
        for (size_t g = 0; g < b->chunk[c].n && b->st == SVO_OK; g += 8) {
            unsigned m = 0;
            for (int j = 0; j < 8; j++)
                m |= (unsigned)(ints[g + (size_t)j] > 0) << j;
            walk_result r = walk_feed(b->walk, m, ints + g);
            if (r != WALK_OK) {
                char why[160];
                walk_message(b->walk, r, b->first + (uint64_t)c * SPLIT_CHUNK + g, m, why, sizeof why);
                b->st = svo_error_set(&b->err, SVO_ERR_ARG, "%s: refusing to write an invalid tree: %s",
                                      b->path, why);
            }
        }
    }
    return NULL;
}

static void split_batch_free(split_batch *b)
{
    for (int c = 0; c < b->count; c++) {
        free(b->chunk[c].out);
        b->chunk[c].out = NULL;
    }
    b->count = 0;
}

/* What a split write tallies for the header and the final checks. */
typedef struct split_tally {
    uint64_t size, leaves;
    uint32_t crc;
} split_tally;

/* Writes batch b's chunks in order and adds them to the tally. */
static svo_status split_batch_write(svo_atomic *out, split_batch *b, split_tally *t, svo_error *err)
{
    svo_status st = b->st;
    if (st != SVO_OK && err)
        *err = b->err;
    for (int c = 0; c < b->count && st == SVO_OK; c++) {
        st = svo_atomic_write(out, b->chunk[c].out, b->chunk[c].out_len, err);
        t->size += b->chunk[c].out_len;
        t->leaves += b->chunk[c].leaves;
        t->crc = (uint32_t)crc32_combine(t->crc, b->chunk[c].crc, (z_off_t)(4 * b->chunk[c].n));
    }
    split_batch_free(b);
    return st;
}

static void split_batch_setup(split_batch *b, const int32_t *ints, uint64_t first, size_t n)
{
    b->count = 0;
    b->first = first;
    for (size_t i = 0; i < n; i += SPLIT_CHUNK) {
        split_chunk *c = &b->chunk[b->count++];
        memset(c, 0, sizeof *c);
        c->ints = ints + i;
        c->n = n - i < SPLIT_CHUNK ? n - i : SPLIT_CHUNK;
    }
}

/* The split payload of p's array (whole, or made by fill in batches of a chunk per thread,
 * one batch filled while the one before is encoded); checks the layout and the counts. */
static svo_status split_write(svo_atomic *out, svo_packed *p, svo_packed_fill_fn fill, void *user,
                              const int32_t *whole, const svo_write_options *opt, split_tally *t,
                              svo_error *err)
{
    int threads = opt->threads > 0 ? opt->threads : svo_parallel_threads();
    threads = threads > SVO_PARALLEL_MAX_THREADS ? SVO_PARALLEL_MAX_THREADS : threads;
    const size_t step = (size_t)threads * SPLIT_CHUNK, N = p->int_count;
    split_walk walk;
    walk_init(&walk, p->depth);
    split_batch *b = calloc(2, sizeof *b);
    int32_t *buf[2] = {NULL, NULL};
    svo_status st = SVO_OK;
    if (!whole && b) {
        buf[0] = malloc((N < step ? N : step) * sizeof(int32_t));
        buf[1] = N > step ? malloc(step * sizeof(int32_t)) : NULL;
    }
    if (!b || (!whole && (!buf[0] || (N > step && !buf[1]))))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", out->path);
    *t = (split_tally){0, 0, (uint32_t)crc32(0L, Z_NULL, 0)};
    if (st == SVO_OK && !whole)
        st = fill(user, buf[0], 0, N < step ? N : step, err);
    for (size_t first = 0, k = 0; st == SVO_OK && first < N; k ^= 1) {
        size_t n = N - first < step ? N - first : step, next = first + n;
        size_t m = N - next < step ? N - next : step;
        split_batch_setup(&b[k], whole ? whole + first : buf[k], first, n);
        b[k].walk = &walk;
        b[k].path = out->path;
        pthread_t tid;
        int threaded = !whole && next < N && pthread_create(&tid, NULL, split_batch_run, &b[k]) == 0;
        if (!threaded)
            split_batch_run(&b[k]);
        svo_status fst = !whole && next < N ? fill(user, buf[k ^ 1], next, m, err) : SVO_OK;
        if (threaded)
            pthread_join(tid, NULL);
        st = split_batch_write(out, &b[k], t, err);
        if (st == SVO_OK)
            st = fst;
        first = next;
        if (opt->progress)
            opt->progress((double)next / (double)N, opt->user);
    }
    if (b) {
        split_batch_free(&b[0]);
        split_batch_free(&b[1]);
    }
    free(b);
    free(buf[0]);
    free(buf[1]);
    if (st == SVO_OK && walk.waiting)
        st = svo_error_set(err, SVO_ERR_ARG, "%s: refusing to write an invalid tree: slot %llu: its group lies past the array's end",
                           out->path, (unsigned long long)walk.pending_slot);
    uint64_t parents = walk.groups - 1;
    if (st == SVO_OK && (p->parent_count != parents || p->leaf_count != t->leaves ||
                         p->empty_count != N - parents - t->leaves))
        st = svo_error_set(err, SVO_ERR_ARG,
                           "%s: refusing to write: the array has %llu parents, %llu leaves, %llu empty; its counts say %llu, %llu, %llu",
                           out->path, (unsigned long long)parents, (unsigned long long)t->leaves,
                           (unsigned long long)(N - parents - t->leaves), (unsigned long long)p->parent_count,
                           (unsigned long long)p->leaf_count, (unsigned long long)p->empty_count);
    return st;
}

/* Inflates one whole zlib stream to exactly out_len bytes; NULL when it does, else why. */
static const char *inflate_whole(z_stream *z, const unsigned char *in, size_t in_len, unsigned char *out,
                                 size_t out_len, char *why, size_t why_len)
{
    if (inflateReset(z) != Z_OK)
        return "zlib cannot be reset";
    z->next_in = (unsigned char *)(uintptr_t)in;
    z->avail_in = (uInt)in_len;
    z->next_out = out;
    z->avail_out = (uInt)out_len;
    int zr = inflate(z, Z_FINISH);
    if (zr == Z_STREAM_END && z->avail_out > 0)
        snprintf(why, why_len, "ends after %zu of %zu bytes", out_len - z->avail_out, out_len);
    else if (zr == Z_STREAM_END && z->avail_in > 0)
        snprintf(why, why_len, "%u bytes follow its end", z->avail_in);
    else if (zr == Z_STREAM_END)
        return NULL;
    else if (z->avail_out == 0)
        snprintf(why, why_len, "inflates beyond its %zu bytes", out_len);
    else if (zr == Z_BUF_ERROR && z->avail_in == 0)
        snprintf(why, why_len, "is truncated");
    else
        snprintf(why, why_len, "is corrupt (%s)", z->msg ? z->msg : "zlib error");
    return why;
}

/* One chunk on its way from the file to the walk: its streams, and once inflated its codes
 * and planes. split_read inflates a chunk while it builds the one before, on two threads;
 * a slot is reused every other chunk. */
typedef struct split_slot {
    z_stream z;
    int z_live;
    unsigned char *in;      /* the chunk's streams */
    unsigned char *codes;   /* SPLIT_CHUNK / 4 */
    unsigned char *planes;  /* 4 x SPLIT_CHUNK */
    size_t c, n, leaves;    /* the chunk, its slots, its header's leaf count */
    uint64_t first, at;     /* its first slot; its file offset */
    uint32_t len[SPLIT_STREAMS];
    svo_status st;          /* the inflating's; err says why */
    svo_error err;
} split_slot;

/* What a split read holds from chunk to chunk. */
typedef struct split_reader {
    svo_reader *r;
    svo_packed *p;
    split_walk walk;
    size_t capacity;       /* ints allocated at p->nodes */
    split_slot slot[2];
    uint64_t leaves;       /* leaves walked so far */
    int outside;           /* a non-empty slot lies outside the data bounds */
} split_reader;

static size_t split_in_cap(void)
{
    return compressBound(SPLIT_CHUNK / 4) + 4 * compressBound(SPLIT_CHUNK);
}

static int split_slot_init(split_slot *s)
{
    memset(s, 0, sizeof *s);
    s->in = malloc(split_in_cap());
    s->codes = malloc(SPLIT_CHUNK / 4);
    s->planes = calloc(4 * (size_t)SPLIT_CHUNK + 8, 1); /* split_group reads up to 7 past the last leaf */
    s->z_live = s->in && s->codes && s->planes && inflateInit(&s->z) == Z_OK;
    return s->z_live;
}

static void split_slot_free(split_slot *s)
{
    if (s->z_live)
        inflateEnd(&s->z);
    free(s->in);
    free(s->codes);
    free(s->planes);
}

/* Reads chunk c's header and streams (n slots from slot first) into s. */
static svo_status split_read_chunk(split_reader *sr, split_slot *s, size_t c, uint64_t first, size_t n,
                                   svo_error *err)
{
    const char *path = sr->r->path;
    uint64_t at = sr->r->pos;
    unsigned char h[SPLIT_HEADER];
    svo_status st = svo_reader_read(sr->r, h, sizeof h, err);
    if (st != SVO_OK)
        return st;
    uint32_t nl = svo_get_u32(h);
    if (nl > n)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: chunk %zu: %u leaves in %zu slots", path,
                             (unsigned long long)at, c, nl, n);
    size_t total = 0;
    for (int k = 0; k < SPLIT_STREAMS; k++) {
        s->len[k] = svo_get_u32(h + 4 + 4 * k);
        uLong bound = compressBound((uLong)(k ? nl : n / 4));
        if (s->len[k] < SPLIT_MIN_STREAM || s->len[k] > bound)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: chunk %zu: stream %d of %u bytes is not in %d..%lu",
                                 path, (unsigned long long)at + 4 + 4 * (unsigned)k, c, k, s->len[k], SPLIT_MIN_STREAM,
                                 (unsigned long)bound);
        total += s->len[k];
    }
    if ((st = svo_reader_read(sr->r, s->in, total, err)) != SVO_OK)
        return st;
    s->c = c;
    s->first = first;
    s->n = n;
    s->leaves = nl;
    s->at = at;
    return SVO_OK;
}

/* Decodes the group whose 16 code bits are w into dst[0..8), parents left 0, from leaf *k
 * on; returns its parent mask (*filled: its non-empty slots), or -1 when a slot is bad (code
 * 3, a leaf past the header's count, q out of range). Branch-free: codes defeat prediction. */
static int split_group(unsigned w, const unsigned char *pl, size_t *k, size_t leaves, int32_t *dst,
                       unsigned *filled)
{
    unsigned lo = w & 0x5555u, hi = w >> 1 & 0x5555u;
    if (lo & hi)
        return -1;
    unsigned parents = 0, bad = 0, used = 0;
    size_t at = *k;
    for (int j = 0; j < 8; j++) {
        unsigned leaf = lo >> (2 * j) & 1u;
        uint32_t q = (uint32_t)pl[at] | (uint32_t)pl[SPLIT_CHUNK + at] << 8 |
                     (uint32_t)pl[2 * SPLIT_CHUNK + at] << 16 | (uint32_t)pl[3 * SPLIT_CHUNK + at] << 24;
        bad |= leaf & (q - 1u > (uint32_t)INT32_MAX - 1u);
        dst[j] = (int32_t)(0u - (q & (0u - leaf)));
        at += leaf;
        parents |= (hi >> (2 * j) & 1u) << j;
        used |= ((lo | hi) >> (2 * j) & 1u) << j;
    }
    if (bad || at > leaves)
        return -1;
    *k = at;
    *filled = used;
    return (int)parents;
}

/* Inflates s's streams into its codes and planes; s->st tells how it went. */
static void split_inflate_chunk(split_slot *s, const char *path)
{
    char why[96];
    s->st = SVO_OK;
    for (int k = 0, pos = 0; k < SPLIT_STREAMS; pos += (int)s->len[k], k++) {
        unsigned char *out = k ? s->planes + (size_t)(k - 1) * SPLIT_CHUNK : s->codes;
        if (inflate_whole(&s->z, s->in + pos, s->len[k], out, k ? s->leaves : s->n / 4, why, sizeof why)) {
            s->st = svo_error_set(&s->err, SVO_ERR_FORMAT, "%s: byte %llu: chunk %zu: %s stream %s", path,
                                  (unsigned long long)(s->at + SPLIT_HEADER + (uint64_t)pos), s->c,
                                  k ? "value" : "structure", why);
            return;
        }
    }
}

/* The original slot-by-slot decoding of the group at slot g of the chunk in s, k leaves
 * into it: run only for a group the fast path found something wrong in, so the message
 * names the first bad slot. */
static svo_status split_group_error(const split_reader *sr, const split_slot *s, size_t g, size_t k,
                                    svo_error *err)
{
    const char *path = sr->r->path;
    const unsigned char *pl = s->planes;
    const uint64_t first = s->first;
    for (size_t j = 0; j < 8; j++) {
        unsigned code = s->codes[(g + j) >> 2] >> (2 * ((g + j) & 3)) & 3u;
        uint32_t q = 0;
        if (code == CODE_LEAF && k == s->leaves)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: chunk %zu: its structure has more leaves than its header's %zu",
                                 path, (unsigned long long)s->at, s->c, s->leaves);
        if (code == CODE_LEAF) {
            q = (uint32_t)pl[k] | (uint32_t)pl[SPLIT_CHUNK + k] << 8 | (uint32_t)pl[2 * SPLIT_CHUNK + k] << 16 |
                (uint32_t)pl[3 * SPLIT_CHUNK + k] << 24;
            k++;
        }
        if (code == CODE_LEAF && (q == 0 || q > (uint32_t)INT32_MAX))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: decoded array byte %llu: slot %llu: leaf value %u is out of range (1..%d)",
                                 path, 4 * (unsigned long long)(first + g + j), (unsigned long long)(first + g + j),
                                 q, INT32_MAX);
        if (code > CODE_PARENT)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: decoded array byte %llu: slot %llu: slot code 3 means nothing",
                                 path, 4 * (unsigned long long)(first + g + j), (unsigned long long)(first + g + j));
    }
    return SVO_OK; /* not reached: the fast path only comes here for a bad group */
}

/* Turns the chunk in s into ints (parents left 0) and walks its groups, which fills in the
 * pointers and notes any slot outside the data bounds. */
static svo_status split_build_chunk(split_reader *sr, const split_slot *s, svo_error *err)
{
    const char *path = sr->r->path;
    int32_t *dst = sr->p->nodes + s->first;
    const int32_t *dims = sr->p->dims;
    const size_t groups = sr->p->int_count / 8;
    size_t k = 0;
    for (size_t g = 0; g < s->n; g += 8) {
        unsigned w = (unsigned)s->codes[g >> 2] | (unsigned)s->codes[(g >> 2) + 1] << 8;
        unsigned filled = 0;
        int m = split_group(w, s->planes, &k, s->leaves, dst + g, &filled);
        if (m < 0)
            return split_group_error(sr, s, g, k, err);
        unsigned parents = (unsigned)m;
        if (sr->walk.waiting && (filled & walk_outside(&sr->walk, dims)))
            sr->outside = 1;
        walk_result r = walk_feed(&sr->walk, parents, NULL);
        if (r != WALK_OK) {
            char why[160];
            walk_message(&sr->walk, r, s->first + g, parents, why, sizeof why);
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: decoded array byte %llu: %s", path,
                                 4 * (unsigned long long)(s->first + g), why);
        }
        if (sr->walk.waiting && sr->walk.groups < groups)
            sr->p->nodes[sr->walk.pending_slot] = (int32_t)(8 * sr->walk.groups);
    }
    if (k != s->leaves)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: chunk %zu: its structure has %zu leaves, its header says %zu",
                             path, (unsigned long long)s->at, s->c, k, s->leaves);
    sr->leaves += s->leaves;
    return SVO_OK;
}

/* Makes room for ints [0, end) at p->nodes, doubling, so a forged count costs no more
 * memory than the data really holds. */
static svo_status split_grow(split_reader *sr, size_t end, svo_error *err)
{
    if (end <= sr->capacity)
        return SVO_OK;
    size_t want = sr->capacity ? 2 * sr->capacity : SPLIT_CHUNK;
    want = want < end ? end : want > sr->p->int_count ? sr->p->int_count : want;
    int32_t *grown = realloc(sr->p->nodes, want * sizeof *grown);
    if (!grown)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory for %zu ints", sr->r->path, want);
    /* Huge pages for the rest only once it is the last size: here mremap refuses a range so
     * advised, and realloc would copy instead. The block stays malloc's, for free(). */
    if (want == sr->p->int_count)
        svo_advise_huge(grown, want * sizeof *grown);
    sr->p->nodes = grown;
    sr->capacity = want;
    return SVO_OK;
}

/* One step of split_read: the build of one chunk (part 0, this thread) beside the
 * inflating of the next (part 1); either may be absent. */
typedef struct split_step {
    split_reader *sr;
    const split_slot *built;
    split_slot *inflated;
    svo_status st;
    svo_error *err;
} split_step;

static void split_step_run(void *ctx, int i)
{
    split_step *t = ctx;
    if (i == 0 && t->built)
        t->st = split_build_chunk(t->sr, t->built, t->err);
    if (t->inflated && (i == 1 || !t->built))
        split_inflate_chunk(t->inflated, t->sr->r->path);
}

/* Decodes a split payload, chunk by chunk, into p->nodes; *crc gets the array's CRC-32, and
 * *proved is 1 when the walk leaves nothing for svo_packed_validate_slot to find (pointers,
 * levels, reach and values follow from it; the data bounds and leaf count are checked).
 * Chunk c is inflated while chunk c - 1 is built; every error is still the one a reader
 * going chunk by chunk meets first. */
static svo_status split_read(svo_reader *r, svo_packed *p, const svo_read_options *opt, uint32_t *crc,
                             int *proved, svo_error *err)
{
    split_reader sr;
    memset(&sr, 0, sizeof sr);
    sr.r = r;
    sr.p = p;
    walk_init(&sr.walk, p->depth);
    svo_status st = SVO_OK;
    int ready = split_slot_init(&sr.slot[0]);
    ready = split_slot_init(&sr.slot[1]) && ready;
    if (!ready)
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", r->path);
    const size_t N = p->int_count;
    split_slot *prev = NULL; /* inflated, to build */
    svo_error read_err;
    svo_status read_st = SVO_OK;
    for (size_t c = 0, first = 0; st == SVO_OK; c++, first += SPLIT_CHUNK) {
        split_slot *cur = NULL; /* read, to inflate */
        if (first < N) {
            size_t n = N - first < SPLIT_CHUNK ? N - first : SPLIT_CHUNK;
            cur = &sr.slot[c & 1];
            read_st = split_read_chunk(&sr, cur, c, first, n, &read_err);
            if (read_st == SVO_OK)
                read_st = split_grow(&sr, first + n, &read_err);
            if (read_st != SVO_OK)
                cur = NULL;
        }
        if (!prev && !cur && read_st == SVO_OK)
            break; /* every chunk built */
        split_step step = {&sr, prev, cur, SVO_OK, err};
        svo_parallel_for(prev && cur ? 2 : 1, split_step_run, &step);
        if (prev && opt->progress)
            opt->progress((double)prev->first / (double)N, opt->user);
        if ((st = step.st) != SVO_OK)
            break;
        if (read_st != SVO_OK) {
            st = svo_error_set(err, read_st, "%s", read_err.message);
            break;
        }
        if (cur && cur->st != SVO_OK) {
            st = svo_error_set(err, cur->st, "%s", cur->err.message);
            break;
        }
        prev = cur;
    }
    if (st == SVO_OK && sr.walk.waiting)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: decoded array byte %llu: slot %llu: its group lies past the array's end",
                           r->path, 4 * (unsigned long long)sr.walk.pending_slot, (unsigned long long)sr.walk.pending_slot);
    if (st == SVO_OK && r->pos != r->size)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %llu: %llu bytes follow the last chunk", r->path,
                           (unsigned long long)r->pos, (unsigned long long)(r->size - r->pos));
    if (st == SVO_OK)
        *crc = crc_ints_parallel(p->nodes, N);
    *proved = st == SVO_OK && !sr.outside && sr.leaves == p->leaf_count;
    split_slot_free(&sr.slot[0]);
    split_slot_free(&sr.slot[1]);
    return st;
}

svo_status svo_packed_write(const char *path, const svo_packed *p, const svo_write_options *opt,
                            svo_error *err)
{
    svo_error verr;
    if (svo_packed_validate(p, &verr) != SVO_OK)
        return svo_error_set(err, verr.status, "%s: refusing to write an invalid tree: %s", path,
                             verr.message);
    array_fill af = {p->nodes};
    svo_packed copy = *p;
    return svo_packed_write_fill(path, &copy, fill_from_array, &af, opt, err);
}

/* An array in memory on a little-endian host: its ints are the payload's bytes, compressed
 * where they lie, 4 blocks at a time. */
static svo_status write_array(svo_payload_writer *pw, const svo_packed *p, const int32_t *whole,
                              const svo_write_options *opt, svo_error *err)
{
    svo_status st = SVO_OK;
    const size_t step = 4 * (size_t)SVO_DEFLATE_BLOCK / 4; /* ints: 4 blocks */
    for (size_t i = 0; st == SVO_OK && i < p->int_count; i += step) {
        size_t n = p->int_count - i < step ? p->int_count - i : step;
        st = svo_payload_writer_write(pw, whole + i, 4 * n, err);
        if (opt->progress)
            opt->progress((double)i / (double)p->int_count, opt->user);
    }
    return st;
}

/* A fill on a little-endian host: two buffers in turn, one filled while the other is
 * compressed, each of one block, or two from 4 compression threads on (a fill is on
 * threads of its own, and the buffers are the write's memory: with 2 threads, 8 MiB less
 * at the peak of svo-pack 512^3). */
static svo_status write_filled(svo_payload_writer *pw, const char *path, const svo_packed *p,
                               svo_packed_fill_fn fill, void *user, const svo_write_options *opt,
                               svo_error *err)
{
    svo_status st = SVO_OK;
    const size_t step = (size_t)(pw->threads >= 4 ? 2 : 1) * SVO_DEFLATE_BLOCK / 4;
    int32_t *buf[2] = {malloc(step * sizeof(int32_t)), malloc(step * sizeof(int32_t))};
    if (!buf[0] || !buf[1])
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    size_t n = p->int_count < step ? p->int_count : step;
    if (st == SVO_OK)
        st = fill(user, buf[0], 0, n, err);
    for (size_t i = 0, k = 0; st == SVO_OK && i < p->int_count; k ^= 1) {
        size_t next = i + n, m = p->int_count - next < step ? p->int_count - next : step;
        compress_job job = {pw, buf[k], 4 * n, SVO_OK, {0}};
        pthread_t tid;
        int threaded = next < p->int_count && pthread_create(&tid, NULL, compress_run, &job) == 0;
        if (!threaded)
            compress_run(&job);
        svo_status fst = next < p->int_count ? fill(user, buf[k ^ 1], next, m, err) : SVO_OK;
        if (threaded)
            pthread_join(tid, NULL);
        if (job.st != SVO_OK) {
            st = job.st;
            if (err)
                *err = job.err;
        } else {
            st = fst;
        }
        i = next;
        n = m;
        if (opt->progress)
            opt->progress((double)next / (double)p->int_count, opt->user);
    }
    free(buf[0]);
    free(buf[1]);
    return st;
}

/* Elsewhere (a big-endian host): the ints made, then converted to little-endian, a chunk
 * at a time. */
static svo_status write_converted(svo_payload_writer *pw, const char *path, const svo_packed *p,
                                  svo_packed_fill_fn fill, void *user, const svo_write_options *opt,
                                  svo_error *err)
{
    svo_status st = SVO_OK;
    const size_t step = CHUNK_INTS;
    int32_t *ints = malloc(step * sizeof *ints);
    unsigned char *chunk = malloc(step * 4);
    if (!ints || !chunk)
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    for (size_t i = 0; st == SVO_OK && i < p->int_count; i += step) {
        size_t n = p->int_count - i < step ? p->int_count - i : step;
        if ((st = fill(user, ints, i, n, err)) != SVO_OK)
            break;
        for (size_t k = 0; k < n; k++)
            svo_put_i32(chunk + 4 * k, ints[k]);
        st = svo_payload_writer_write(pw, chunk, 4 * n, err);
        if (opt->progress)
            opt->progress((double)i / (double)p->int_count, opt->user);
    }
    free(ints);
    free(chunk);
    return st;
}

/* The 256-byte header (FORMAT.md), its CRC included; split says version 1.1. */
static void put_header(unsigned char *h, const svo_packed *p, int split, uint32_t encoding,
                       uint64_t payload, uint32_t crc)
{
    memcpy(h, SVOP_MAGIC, 8);
    svo_put_u16(h + 8, SVO_PACKED_VERSION_MAJOR);
    svo_put_u16(h + 10, split ? SVO_PACKED_VERSION_MINOR : 0); /* 1.0 readers read raw and zlib */
    svo_put_u32(h + 12, SVO_PACKED_HEADER_SIZE);
    svo_put_u32(h + 16, p->depth);
    svo_put_u32(h + 20, 1u << p->depth);
    for (int a = 0; a < 3; a++) {
        svo_put_i32(h + 24 + 4 * a, p->dims[a]);
        svo_put_i32(h + 36 + 4 * a, p->index_min[a]);
        svo_put_f64(h + 144 + 8 * a, p->world_min[a]);
        svo_put_f64(h + 168 + 8 * a, p->world_max[a]);
    }
    for (int i = 0; i < 12; i++)
        svo_put_f64(h + 48 + 8 * i, p->index_to_world[i]);
    svo_put_f64(h + 192, p->value_scale);
    svo_put_u64(h + 200, p->int_count);
    svo_put_u64(h + 208, p->parent_count);
    svo_put_u64(h + 216, p->leaf_count);
    svo_put_u64(h + 224, p->empty_count);
    svo_put_u32(h + 232, encoding);
    svo_put_u64(h + 240, payload);
    svo_put_u32(h + 248, crc);
    svo_put_u32(h + 252, (uint32_t)crc32(0L, h, 252));
}

svo_status svo_packed_write_fill(const char *path, svo_packed *p, svo_packed_fill_fn fill,
                                 void *user, const svo_write_options *opt, svo_error *err)
{
    svo_write_options defaults = {0};
    if (!opt)
        opt = &defaults;
    if (p->int_count < 8 || p->int_count % 8 != 0 || p->int_count > (size_t)INT32_MAX - 7)
        return svo_error_set(err, SVO_ERR_ARG, "%s: int count %zu is not a multiple of 8 in 8..%d",
                             path, p->int_count, INT32_MAX - 7);
    svo_atomic out;
    svo_status st = svo_atomic_begin(&out, path, err);
    if (st != SVO_OK)
        return st;
    unsigned char h[SVO_PACKED_HEADER_SIZE] = {0};
    svo_payload_writer pw;
    memset(&pw, 0, sizeof pw); /* freed below even when begin is never reached */
    st = svo_atomic_write(&out, h, sizeof h, err);
    const int split = opt->zlib_level == 0; /* the default; SVO_PACKED_ZLIB is 1.0's default */
    split_tally tally = {0, 0, 0};
    if (st == SVO_OK && !split)
        st = svo_payload_writer_begin(&pw, &out, opt->zlib_level == SVO_PACKED_ZLIB ? 0 : opt->zlib_level,
                                      opt->threads, err);
    /* On a little-endian host the ints are the payload's bytes: an array is compressed
     * where it lies, a fill as it is made. Elsewhere they are converted first. */
    const int as_is = svo_host_is_little_endian();
    const int32_t *array = fill == fill_from_array ? ((const array_fill *)user)->nodes : NULL;
    if (st == SVO_OK && split)
        st = split_write(&out, p, fill, user, array, opt, &tally, err);
    else if (st == SVO_OK && as_is && array)
        st = write_array(&pw, p, array, opt, err);
    else if (st == SVO_OK && as_is)
        st = write_filled(&pw, path, p, fill, user, opt, err);
    else if (st == SVO_OK)
        st = write_converted(&pw, path, p, fill, user, opt, err);
    if (st == SVO_OK && !split)
        st = svo_payload_writer_end(&pw, err);
    if (st == SVO_OK) {
        put_header(h, p, split, split ? SVO_ENCODING_SPLIT : pw.encoding, split ? tally.size : pw.payload_size,
                   split ? tally.crc : pw.crc);
        st = svo_atomic_write_at(&out, 0, h, sizeof h, err);
    }
    svo_payload_writer_free(&pw);
    if (st == SVO_OK)
        st = svo_atomic_commit(&out, err);
    else
        svo_atomic_abort(&out);
    if (st == SVO_OK && opt->progress)
        opt->progress(1.0, opt->user);
    return st;
}

static svo_status parse_header(const char *path, const unsigned char *h, uint32_t header_size,
                               uint16_t minor, uint64_t file_size, svo_packed *p, uint32_t *encoding,
                               uint64_t *payload, uint32_t *crc, svo_error *err)
{
    uint32_t stored = svo_get_u32(h + header_size - 4), got = (uint32_t)crc32(0L, h, header_size - 4);
    if (stored != got)
        return svo_error_set(err, SVO_ERR_CHECKSUM,
                             "%s: byte %u: header CRC-32 is %08x, the header's bytes give %08x", path,
                             header_size - 4, stored, got);
    p->depth = svo_get_u32(h + 16);
    uint32_t res = svo_get_u32(h + 20);
    if (p->depth < 1 || p->depth > SVO_MAX_DEPTH)
        return svo_error_set(err, p->depth < 1 ? SVO_ERR_FORMAT : SVO_ERR_LIMIT, "%s: byte 16: depth %u is not in 1..%d (the deepest this format allows)",
                             path, p->depth, SVO_MAX_DEPTH);
    if (res != 1u << p->depth)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 20: resolution %u is not 2^%u", path, res, p->depth);
    for (int a = 0; a < 3; a++) {
        p->dims[a] = svo_get_i32(h + 24 + 4 * a);
        p->index_min[a] = svo_get_i32(h + 36 + 4 * a);
        if (p->dims[a] < 1 || (uint32_t)p->dims[a] > res)
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: data bound %d is not in 1..%u",
                                 path, 24 + 4 * a, p->dims[a], res);
        p->world_min[a] = svo_get_f64(h + 144 + 8 * a);
        p->world_max[a] = svo_get_f64(h + 168 + 8 * a);
        if (!isfinite(p->world_min[a]) || !isfinite(p->world_max[a]) || !(p->world_min[a] < p->world_max[a]))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: world box is empty or not finite",
                                 path, 144 + 8 * a);
    }
    for (int i = 0; i < 12; i++) {
        p->index_to_world[i] = svo_get_f64(h + 48 + 8 * i);
        if (!isfinite(p->index_to_world[i]))
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte %d: transform entry is not finite",
                                 path, 48 + 8 * i);
    }
    /* Near-singular is refused too (a relative test): world -> index would divide by almost
     * nothing. */
    svo_error why;
    if (svo_transform_check(p->index_to_world, &why) != SVO_OK)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 48: %s", path, why.message);
    p->value_scale = svo_get_f64(h + 192);
    int e2;
    if (!(p->value_scale > 0.0) || !isfinite(p->value_scale) || frexp(p->value_scale, &e2) != 0.5)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 192: value scale %g is not a finite power of two > 0", path,
                             p->value_scale);
    uint64_t ints = svo_get_u64(h + 200);
    p->parent_count = svo_get_u64(h + 208);
    p->leaf_count = svo_get_u64(h + 216);
    p->empty_count = svo_get_u64(h + 224);
    *encoding = svo_get_u32(h + 232);
    *payload = svo_get_u64(h + 240);
    *crc = svo_get_u32(h + 248);
    if (ints < 8 || ints % 8 != 0 || ints > (uint64_t)INT32_MAX - 7)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 200: int count %llu is not a multiple of 8 in 8..%d",
                             path, (unsigned long long)ints, INT32_MAX - 7);
    if (p->parent_count + p->leaf_count + p->empty_count != ints || p->parent_count > ints ||
        p->leaf_count > ints || p->empty_count > ints)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 208: %llu parents + %llu leaves + %llu empty is not %llu ints", path,
                             (unsigned long long)p->parent_count, (unsigned long long)p->leaf_count,
                             (unsigned long long)p->empty_count, (unsigned long long)ints);
    if (p->parent_count != ints / 8 - 1)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 208: %llu parents cannot own %llu groups (one parent per group but the root's)",
                             path, (unsigned long long)p->parent_count, (unsigned long long)(ints / 8));
    if (*encoding > SVO_ENCODING_SPLIT)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 232: unknown payload encoding %u", path, *encoding);
    if (*encoding == SVO_ENCODING_SPLIT && minor < 1)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 232: payload encoding 2 (split) needs version 1.1, the file says 1.%u",
                             path, minor);
    if (svo_get_u32(h + 236) != 0) /* FORMAT.md: reserved, 0; a newer minor appends instead */
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 236: reserved field is %u, not 0", path,
                             svo_get_u32(h + 236));
    if (*payload != file_size - header_size)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 240: payload size %llu does not match the file (%llu bytes after the header)",
                             path, (unsigned long long)*payload, (unsigned long long)(file_size - header_size));
    if (*encoding == SVO_ENCODING_RAW && *payload != ints * 4)
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 240: raw payload of %llu bytes cannot hold %llu ints",
                             path, (unsigned long long)*payload, (unsigned long long)ints);
    if (*encoding == SVO_ENCODING_ZLIB && ints * 4 / SVO_ZLIB_MAX_RATIO > *payload + 64)
        return svo_error_set(err, SVO_ERR_FORMAT,
                             "%s: byte 200: %llu ints cannot come from %llu compressed bytes", path,
                             (unsigned long long)ints, (unsigned long long)*payload);
    uint64_t chunks = (ints + SPLIT_CHUNK - 1) / SPLIT_CHUNK;
    if (*encoding == SVO_ENCODING_SPLIT && *payload < chunks * (SPLIT_HEADER + SPLIT_STREAMS * SPLIT_MIN_STREAM))
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 240: split payload of %llu bytes cannot hold the %llu chunks of %llu ints",
                             path, (unsigned long long)*payload, (unsigned long long)chunks, (unsigned long long)ints);
    p->int_count = (size_t)ints;
    return SVO_OK;
}

svo_status svo_packed_read(const char *path, const svo_read_options *opt, svo_packed *out,
                           svo_file_info *info, svo_error *err)
{
    svo_read_options defaults = {0};
    if (!opt)
        opt = &defaults;
    memset(out, 0, sizeof *out);
    svo_reader r;
    svo_status st = svo_reader_open(&r, path, err);
    if (st != SVO_OK)
        return st;
    svo_packed p = {0};
    unsigned char fixed[16] = {0}, *h = NULL, *chunk = NULL; /* fixed is read even after a short read */
    svo_payload_reader *pr = NULL;
    st = svo_reader_read(&r, fixed, sizeof fixed, err);
    if (st == SVO_OK && memcmp(fixed, SVOP_MAGIC, 8) != 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 0: not a packed .svo file (bad magic)", path);
    uint16_t major = svo_get_u16(fixed + 8), minor = svo_get_u16(fixed + 10);
    uint32_t header_size = svo_get_u32(fixed + 12);
    if (st == SVO_OK && major > SVO_PACKED_VERSION_MAJOR)
        st = svo_error_set(err, SVO_ERR_VERSION,
                           "%s: byte 8: file version %u.%u is newer than this build (supports up to %d.%d)",
                           path, major, minor, SVO_PACKED_VERSION_MAJOR, SVO_PACKED_VERSION_MINOR);
    if (st == SVO_OK && major == 0)
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 8: version %u.%u does not exist", path, major, minor);
    if (st == SVO_OK && (header_size < SVO_PACKED_HEADER_SIZE || header_size > MAX_HEADER))
        st = svo_error_set(err, SVO_ERR_FORMAT, "%s: byte 12: header size %u is not in %d..%d", path,
                           header_size, SVO_PACKED_HEADER_SIZE, MAX_HEADER);
    if (st == SVO_OK && !(h = malloc(header_size)))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK) {
        memcpy(h, fixed, sizeof fixed);
        st = svo_reader_read(&r, h + 16, header_size - 16, err);
    }
    uint32_t encoding = 0, crc = 0;
    uint64_t payload = 0;
    if (st == SVO_OK)
        st = parse_header(path, h, header_size, minor, r.size, &p, &encoding, &payload, &crc, err);
    uint32_t got = 0;
    const int split = encoding == SVO_ENCODING_SPLIT;
    int proved = 0;
    if (st == SVO_OK && split)
        st = split_read(&r, &p, opt, &got, &proved, err);
    if (st == SVO_OK && !split && !((pr = malloc(sizeof *pr)) && (chunk = malloc((size_t)CHUNK_INTS * 4))))
        st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    if (st == SVO_OK && !split)
        st = svo_payload_reader_begin(pr, &r, encoding, payload, (uint64_t)p.int_count * 4, err);
    /* Grow as data arrives, so a forged count costs no more memory than the data really holds. */
    size_t capacity = 0;
    for (size_t i = 0; st == SVO_OK && !split && i < p.int_count; i += CHUNK_INTS) {
        size_t n = p.int_count - i < CHUNK_INTS ? p.int_count - i : CHUNK_INTS;
        st = svo_payload_reader_read(pr, chunk, 4 * n, err);
        if (st != SVO_OK)
            break;
        if (i + n > capacity) {
            size_t want = capacity ? 2 * capacity : CHUNK_INTS;
            if (want > p.int_count)
                want = p.int_count;
            int32_t *grown = realloc(p.nodes, want * sizeof *grown);
            if (!grown) {
                st = svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory for %zu ints", path, want);
                break;
            }
            p.nodes = grown;
            capacity = want;
        }
        for (size_t k = 0; k < n; k++)
            p.nodes[i + k] = svo_get_i32(chunk + 4 * k);
        if (opt->progress)
            opt->progress((double)i / (double)p.int_count, opt->user);
    }
    if (st == SVO_OK && !split)
        st = svo_payload_reader_end(pr, &got, err);
    if (st == SVO_OK && got != crc)
        st = svo_error_set(err, SVO_ERR_CHECKSUM, "%s: byte 248: array CRC-32 is %08x, the data gives %08x",
                           path, crc, got);
    if (st == SVO_OK && !proved) {
        svo_error verr;
        size_t slot;
        if (svo_packed_validate_slot(&p, &slot, &verr) != SVO_OK) {
            if (slot == SIZE_MAX) /* parse_header checked the rest: only the counts remain */
                st = svo_error_set(err, verr.status, "%s: byte 208: %s", path, verr.message);
            else if (encoding == SVO_ENCODING_RAW)
                st = svo_error_set(err, verr.status, "%s: byte %llu: %s", path,
                                   (unsigned long long)header_size + 4ull * slot, verr.message);
            else
                st = svo_error_set(err, verr.status, "%s: decoded array byte %llu: %s", path,
                                   4ull * slot, verr.message);
        }
    }
    if (pr)
        svo_payload_reader_free(pr);
    free(pr);
    free(chunk);
    free(h);
    if (st == SVO_OK && info) {
        info->major = major;
        info->minor = minor;
        info->header_size = header_size;
        info->encoding = encoding;
        info->payload_size = payload;
        info->file_size = r.size;
    }
    svo_reader_close(&r);
    if (st != SVO_OK) {
        svo_packed_free(&p);
        return st;
    }
    *out = p;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}
