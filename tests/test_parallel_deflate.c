/* The block-parallel zlib writer: the same bytes for any thread count, a stream plain zlib
 * inflates (checked with zlib's uncompress, not our reader), and our reader agrees. */
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "formats_fixture.h"
#include "svo_packed.h"
#include "testutil.h"

int main(void)
{
    /* A pre-order tree whose groups have 3 parents and 5 pseudo-random leaves (poorly
     * compressible), up to 2^19 groups: 16 MiB of ints, four 4 MiB blocks and a bit. */
    svo_packed p = {0};
    p.depth = SVO_MAX_DEPTH;
    p.dims[0] = p.dims[1] = p.dims[2] = 1 << SVO_MAX_DEPTH;
    p.index_to_world[0] = p.index_to_world[5] = p.index_to_world[10] = 1.0;
    svo_packed_update_world_box(&p);
    p.value_scale = 1.0 / 1024.0;
    size_t n = 0, cap = 1u << 22;
    int32_t *nodes = calloc(cap, sizeof *nodes);
    size_t budget = cap / 8 - 1000, next = 1; /* ends inside the fourth block */
    struct { size_t base; int slot; } stack[SVO_MAX_DEPTH + 1];
    int sp = 1;
    stack[0].base = 0;
    stack[0].slot = 0;
    n = 8;
    while (sp > 0) {
        if (stack[sp - 1].slot == 8) {
            sp--;
            continue;
        }
        size_t i = stack[sp - 1].base + (size_t)stack[sp - 1].slot++;
        if (stack[sp - 1].slot <= 3 && sp < SVO_MAX_DEPTH && next < budget) {
            nodes[i] = (int32_t)(8 * next);
            stack[sp].base = 8 * next;
            stack[sp].slot = 0;
            next++;
            n += 8;
            sp++;
        } else {
            nodes[i] = -(int32_t)(1 + (int32_t)(svo_test_rnd() * 1000000.0));
        }
    }
    p.nodes = nodes;
    p.int_count = n;
    p.parent_count = next - 1;
    p.leaf_count = n - (next - 1);
    p.empty_count = 0;
    svo_error err;
    CHECKF(svo_packed_validate(&p, &err) == SVO_OK, "fixture: %s", err.message);
    CHECKF(n * 4 > 3 * (4u << 20), "fixture spans only %zu bytes", n * 4);

    unsigned char *first = NULL;
    size_t first_len = 0;
    int counts[] = {1, 2, 3, 8};
    for (int t = 0; t < 4; t++) {
        svo_write_options opt = {0};
        opt.zlib_level = SVO_PACKED_ZLIB; /* the zlib encoding (the default is split) */
        opt.threads = counts[t];
        const char *path = svo_test_path("par.svo");
        CHECK(svo_packed_write(path, &p, &opt, &err) == SVO_OK);
        size_t len;
        unsigned char *b = svo_test_read_file(path, &len);
        CHECK(b != NULL);
        if (!first) {
            first = b;
            first_len = len;
            /* zlib itself inflates the payload to exactly the array. */
            uLongf out_len = (uLongf)(n * 4);
            unsigned char *out = malloc(out_len);
            CHECK(uncompress(out, &out_len, b + 256, (uLong)(len - 256)) == Z_OK);
            CHECK(out_len == n * 4);
            int same = 1;
            for (size_t k = 0; k < n && same; k++) {
                int32_t v = (int32_t)((uint32_t)out[4 * k] | (uint32_t)out[4 * k + 1] << 8 |
                                      (uint32_t)out[4 * k + 2] << 16 | (uint32_t)out[4 * k + 3] << 24);
                same = v == nodes[k];
            }
            CHECK(same);
            free(out);
            svo_packed back;
            CHECKF(svo_packed_read(path, NULL, &back, NULL, &err) == SVO_OK, "%s", err.message);
            CHECK(back.int_count == n && memcmp(back.nodes, nodes, n * 4) == 0);
            svo_packed_free(&back);
        } else {
            CHECKF(len == first_len && memcmp(b, first, len) == 0, "threads %d: different bytes", counts[t]);
            free(b);
        }
        /* The array made piece by piece as the writer asks (svo_build_write's way, filled
         * while the previous piece is compressed): the same bytes. */
        svo_packed q = p;
        q.nodes = NULL;
        q.parent_count = q.leaf_count = q.empty_count = 0; /* set by the last fill */
        fx_piece_fill fs = {&p, &q, 0, 0};
        const char *fpath = svo_test_path("par-fill.svo");
        CHECKF(svo_packed_write_fill(fpath, &q, fx_fill_pieces, &fs, &opt, &err) == SVO_OK, "%s", err.message);
        CHECKF(fs.next == n && fs.calls >= 2, "fill: %zu of %zu ints in %d calls", fs.next, n, fs.calls);
        size_t flen;
        unsigned char *fb = svo_test_read_file(fpath, &flen);
        CHECKF(fb && first && flen == first_len && memcmp(fb, first, flen) == 0, "threads %d: fill gives other bytes",
               counts[t]);
        free(fb);
    }
    free(first);
    free(nodes);
    return svo_test_finish("test_parallel_deflate");
}
