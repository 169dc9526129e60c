/* svo-pack: builds the octree of a volume and writes the flattened int array (.svo). */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "progress.h"
#include "svo_build.h"
#include "tool_util.h"
#include "volume_io.h"

static const char *TOOL = "svo-pack";

static void usage(FILE *f)
{
    fprintf(f,
            "usage: svo-pack IN.svol|IN.vdb|IN.svo -o OUT.svo [options]\n"
            "Builds the sparse voxel octree of a volume and writes the packed int array.\n"
            "The input's kind is read from its content, not its name (NanoVDB files are not\n"
            "read: convert them to .vdb with nanovdb_convert first).\n"
            "A .vdb input (OpenVDB) is imported as svo-gen --import does:\n"
            "      --grid NAME       the grid to read (default: density, else the first float grid)\n"
            "      --level-set-to-fog  convert a level set with OpenVDB's sdfToFogVolume\n"
            "      --fix-nonfinite   zero NaN/Inf voxels (counted) instead of refusing the file\n"
            "      --max-memory SIZE  address space the sandboxed OpenVDB read may take (K, M,\n"
            "                        G suffixes, 64M..1024G; default 2G + 64 x the file's\n"
            "                        size, at most the physical memory)\n"
            "      --no-sandbox      read the .vdb in this process, not in a sandboxed child\n"
            "                        (for debugging: a hostile file can then corrupt or crash\n"
            "                        svo-pack; see docs/sandbox.md)\n"
            "  -o, --output FILE     the .svo to write (atomically; never an input; .svo in\n"
            "                        any case), or - (stdout), a device or a FIFO\n"
            "      --threshold T     density <= T becomes empty, 0..3.4e38 (default 0)\n"
            "      --tolerance E     merge 8 sibling leaves spanning <= E into their mean,\n"
            "                        0..3.4e38 (default 0: only identical values, lossless)\n"
            "      --max-depth D     coarser level of detail: leaves no deeper than D, 1..the\n"
            "                        volume's depth (at most %d), averaging the voxels below\n"
            "                        (default: full depth)\n"
            "      --raw             store the array uncompressed (default: the split encoding\n"
            "                        of .svo 1.1: the tree's shape and its leaf values apart,\n"
            "                        each deflated; pointers rebuilt when read)\n"
            "      --zlib            store the whole array deflated, as .svo 1.0 did (larger;\n"
            "                        for readers older than .svo 1.1)\n"
            "      --json            print the report as one JSON object\n"
            "  -q, --quiet           no progress bar, no report\n"
            "  -h, --help            this text\n"
            "      --version         the version (and OpenVDB's, when linked)\n"
            "\n" SVO_TOOL_EXIT_HELP,
            SVO_MAX_DEPTH);
}

/* The pack bar, then the write bar from the write's first report on; the input's bricks
 * are freed once the build reads them no more (its second pass makes the array as it is
 * written, so that is after the write). */
typedef struct two_bars {
    svo_tool_progress pack, write;
    int quiet, switched;
    svo_volume_records *recs;
    svo_volume *vol;
} two_bars;

static void pack_progress(double fraction, void *user)
{
    svo_tool_progress_cb(fraction, &((two_bars *)user)->pack);
}

static void free_bricks(void *user)
{
    two_bars *b = user;
    if (b->recs) {
        free(b->recs->data);
        free(b->recs->offsets);
        b->recs->data = NULL;
        b->recs->offsets = NULL;
    }
    free(b->vol->brick_values);
    free(b->vol->brick_coords);
    b->vol->brick_values = NULL;
    b->vol->brick_coords = NULL;
    b->vol->brick_count = b->vol->brick_capacity = 0;
}

static void write_progress(double fraction, void *user)
{
    two_bars *b = user;
    if (!b->switched) {
        svo_tool_progress_done(&b->pack);
        svo_tool_progress_init(&b->write, "write", b->quiet);
        b->switched = 1;
    }
    svo_tool_progress_cb(fraction, &b->write);
}

int main(int argc, char **argv)
{
    static const struct option longopts[] = {
        {"output", required_argument, 0, 'o'}, {"threshold", required_argument, 0, 't'},
        {"tolerance", required_argument, 0, 'e'}, {"max-depth", required_argument, 0, 'd'},
        {"raw", no_argument, 0, 'r'}, {"zlib", no_argument, 0, 'z'}, {"json", no_argument, 0, 'j'},
        {"quiet", no_argument, 0, 'q'}, {"help", no_argument, 0, 'h'},
        {"grid", required_argument, 0, 'g'}, {"level-set-to-fog", no_argument, 0, 'L'},
        {"fix-nonfinite", no_argument, 0, 'F'}, {"version", no_argument, 0, 'V'},
        {"no-sandbox", no_argument, 0, 'S'}, {"max-memory", required_argument, 0, 'M'},
        {0, 0, 0, 0}};
    const char *grid = NULL;
    int level_set_to_fog = 0, fix_nonfinite = 0, no_sandbox = 0;
    uint64_t max_memory = 0;
    const char *out_path = NULL;
    svo_build_options bopt = {0};
    svo_write_options wopt = {0};
    int json = 0, quiet = 0;
    double d;
    long l;
    opterr = 0;
    for (int c; (c = getopt_long(argc, argv, ":o:qh", longopts, NULL)) != -1;) {
        switch (c) {
        case 'o': out_path = optarg; break;
        case 't':
            if (!svo_tool_parse_double(TOOL, "--threshold", optarg, 0.0, 3.4e38, &d))
                return SVO_EXIT_USAGE;
            bopt.threshold = (float)d;
            break;
        case 'e':
            if (!svo_tool_parse_double(TOOL, "--tolerance", optarg, 0.0, 3.4e38, &d))
                return SVO_EXIT_USAGE;
            bopt.tolerance = (float)d;
            break;
        case 'd':
            if (!svo_tool_parse_long(TOOL, "--max-depth", optarg, 1, SVO_MAX_DEPTH, &l))
                return SVO_EXIT_USAGE;
            bopt.max_depth = (int)l;
            break;
        case 'r': wopt.zlib_level = -1; break;
        case 'z': wopt.zlib_level = SVO_PACKED_ZLIB; break;
        case 'j': json = 1; break;
        case 'q': quiet = 1; break;
        case 'g': grid = optarg; break;
        case 'L': level_set_to_fog = 1; break;
        case 'F': fix_nonfinite = 1; break;
        case 'S': no_sandbox = 1; break;
        case 'M':
            if (!svo_tool_parse_max_memory(TOOL, optarg, &max_memory))
                return SVO_EXIT_USAGE;
            break;
        case 'h': usage(stdout); return SVO_EXIT_OK;
        case 'V': svo_tool_print_version(TOOL, svo_tool_volume_vdb_version()); return SVO_EXIT_OK;
        default: return svo_tool_getopt_error(TOOL, optopt, argv[optind - 1]);
        }
    }
    if (optind != argc - 1)
        return svo_tool_usage_error(TOOL, optind >= argc ? "no input volume given" : "exactly one input volume expected");
    const char *in_path = argv[optind];
    if (!out_path)
        return svo_tool_usage_error(TOOL, "-o OUT.svo is required");
    if (svo_tool_same_file(in_path, out_path))
        return svo_tool_usage_error(TOOL, "-o %s: the output would overwrite the input", out_path);
    if (!svo_tool_has_extension(out_path, ".svo") && !svo_tool_output_unnamed(out_path, 1))
        return svo_tool_usage_error(TOOL, "-o %s: the output must end in .svo (or be -, stdout)",
                                    out_path);
    if (json && strcmp(out_path, "-") == 0)
        return svo_tool_usage_error(TOOL, "--json: not allowed with -o - (both write to standard "
                                          "output)");
    /* A missing input gets the system's reason; a NanoVDB file the commands that would work
     * (printed here: they can be longer than an svo_error holds). */
    {
        svo_error err = {0};
        svo_tool_file_kind kind;
        if (svo_tool_file_kind_of(in_path, &kind, &err) != SVO_OK) {
            fprintf(stderr, "%s: %s\n", TOOL, err.message);
            return SVO_EXIT_FAIL;
        }
        if (kind == SVO_TOOL_FILE_NANOVDB) {
            char vdb[1024], then[2200], m[4096];
            svo_tool_with_extension(in_path, ".vdb", vdb, sizeof vdb);
            snprintf(then, sizeof then, "svo-pack %s -o %s", vdb, out_path);
            fprintf(stderr, "%s: %s\n", TOOL, svo_tool_nanovdb_message(in_path, then, m, sizeof m));
            return SVO_EXIT_FAIL;
        }
    }

    svo_tool_progress bar;
    svo_error err = {0};
    double t0 = svo_tool_now();
    svo_volume vol = {0};
    svo_tool_input_options in = {0};
    in.grid = grid;
    in.level_set_to_fog = level_set_to_fog;
    in.fix_nonfinite = fix_nonfinite;
    in.no_sandbox = no_sandbox;
    in.max_memory = max_memory;
    in.tool = TOOL;
    in.progress = svo_tool_progress_cb;
    in.user = &bar;
    svo_tool_progress_init(&bar, "read", quiet);
    char import_line[512] = "";
    /* A .svol input stays as its records (a sixth of the memory of whole bricks for sparse
     * smoke); the build expands each brick when it gets there. Other inputs: a volume. */
    svo_volume_records recs = {0};
    svo_tool_input_report rep = {0}; /* a .svol read as records: nothing to correct */
    int use_records = 0;
    {
        static const unsigned char svol[8] = {'S', 'V', 'O', 'L', '\r', '\n', 0x1a, '\n'};
        unsigned char head[8] = {0};
        FILE *f = fopen(in_path, "rb");
        if (f) {
            use_records = fread(head, 1, 8, f) == 8 && memcmp(head, svol, 8) == 0 && !grid &&
                          !level_set_to_fog && !fix_nonfinite;
            fclose(f);
        }
    }
    svo_status st;
    if (use_records) {
        svo_read_options ropt = {0};
        ropt.progress = svo_tool_progress_cb;
        ropt.user = &bar;
        st = svo_volume_read_records(in_path, &ropt, &recs, NULL, &err);
        vol = recs.vol; /* dims and placement only: its bricks' values are in recs */
    } else {
        st = svo_tool_volume_read_report(in_path, &in, &vol, &rep, import_line, sizeof import_line,
                                         &err);
    }
    if (st == SVO_OK && strncmp(import_line, "vdb ", 4) != 0)
        import_line[0] = 0; /* the report's other lines say it all for .svol/.svo inputs */
    svo_tool_progress_done(&bar);
    if (st != SVO_OK) {
        fprintf(stderr, "%s: %s\n", TOOL, err.message);
        return st == SVO_ERR_ARG ? SVO_EXIT_USAGE : SVO_EXIT_FAIL;
    }
    double t1 = svo_tool_now();

    if (bopt.max_depth) {
        int32_t m = vol.dims[0] > vol.dims[1] ? vol.dims[0] : vol.dims[1];
        m = m > vol.dims[2] ? m : vol.dims[2];
        int depth = 1;
        while ((1 << depth) < m)
            depth++;
        if (bopt.max_depth > depth) {
            if (use_records)
                svo_volume_records_free(&recs);
            else
                svo_volume_free(&vol);
            return svo_tool_usage_error(TOOL, "--max-depth %d: this volume's tree is %d deep (allowed: 1..%d)",
                                        bopt.max_depth, depth, depth);
        }
    }
    /* Build and write in one go: the array is made as the compressor takes it. */
    svo_packed tree;
    svo_build_stats bs;
    two_bars bars = {{0}, {0}, quiet, 0, use_records ? &recs : NULL, use_records ? &recs.vol : &vol};
    svo_tool_progress_init(&bars.pack, "pack", quiet);
    bopt.progress = pack_progress;
    bopt.user = &bars;
    bopt.input_done = free_bricks;
    wopt.progress = write_progress;
    wopt.user = &bars;
    st = svo_build_write(use_records ? NULL : &vol, use_records ? &recs : NULL, &bopt, out_path, &wopt,
                         &tree, &bs, &err);
    svo_tool_progress_done(bars.switched ? &bars.write : &bars.pack);
    if (use_records)
        svo_volume_records_free(&recs);
    else
        svo_volume_free(&vol);
    double t3 = svo_tool_now();
    if (st != SVO_OK) {
        /* Write errors name the output; build errors get the input's name. */
        if (strncmp(err.message, out_path, strlen(out_path)) == 0)
            fprintf(stderr, "%s: %s\n", TOOL, err.message);
        else
            fprintf(stderr, "%s: %s: %s\n", TOOL, in_path, err.message);
        return SVO_EXIT_FAIL;
    }
    double t2 = t1 + bs.build_seconds;
    uint64_t rss = svo_tool_peak_rss();
    if (json) {
        svo_tool_json_begin(stdout, TOOL);
        printf(", \"input\": ");
        svo_tool_json_string(stdout, in_path);
        printf(", \"output\": ");
        svo_tool_json_string(stdout, out_path);
        svo_tool_input_report_json(stdout, &rep);
        svo_tool_json_placement(stdout, tree.dims, tree.index_min, tree.index_to_world);
        printf(", \"threshold\": %.9g, \"tolerance\": %.9g, \"max_depth\": %d, "
               "\"depth\": %u, \"resolution\": %u, \"voxels\": %llu, \"active_voxels\": %llu, "
               "\"empty_voxels\": %llu, \"empty_fraction\": %.9f, \"ints\": %zu, "
               "\"array_bytes\": %zu",
               (double)bopt.threshold, (double)bopt.tolerance,
               bopt.max_depth ? bopt.max_depth : (int)tree.depth,
               tree.depth, 1u << tree.depth, (unsigned long long)bs.voxels,
               (unsigned long long)bs.voxels_active, (unsigned long long)bs.voxels_skipped,
               bs.voxels ? (double)bs.voxels_skipped / (double)bs.voxels : 0.0, tree.int_count,
               tree.int_count * 4);
        struct stat sb; /* the file's size, when it is a file (not stdout, a FIFO, a device) */
        if (stat(out_path, &sb) == 0 && S_ISREG(sb.st_mode) && strcmp(out_path, "-") != 0)
            printf(", \"file_bytes\": %llu", (unsigned long long)sb.st_size);
        printf(", \"parents\": %llu, \"leaves\": %llu, \"empties\": %llu, \"leaves_at_level\": [",
               (unsigned long long)bs.parents, (unsigned long long)bs.leaves,
               (unsigned long long)bs.empties);
        for (uint32_t lv = 1; lv <= tree.depth; lv++)
            printf("%s%llu", lv > 1 ? ", " : "", (unsigned long long)bs.leaves_at_level[lv]);
        printf("], \"value_scale\": %.17g, \"read_seconds\": %.6f, \"build_seconds\": %.6f, "
               "\"write_seconds\": %.6f, \"peak_rss_bytes\": %llu}\n",
               tree.value_scale, t1 - t0, bs.build_seconds, t3 - t2, (unsigned long long)rss);
    } else if (!quiet) {
        /* With -o - the file is on stdout: the report goes to stderr. */
        FILE *r = strcmp(out_path, "-") == 0 ? stderr : stdout;
        fprintf(r, "%s -> %s\n", in_path, out_path);
        if (import_line[0])
            fprintf(r, "  import          %s\n", import_line);
        fprintf(r, "  grid            %d x %d x %d, root %u^3 (depth %u)\n", tree.dims[0], tree.dims[1],
               tree.dims[2], 1u << tree.depth, tree.depth);
        fprintf(r, "  build           %.3f s (bottom-up)\n", bs.build_seconds);
        fprintf(r, "  read / write    %.3f s / %.3f s (the array is flattened as it is written)\n", t1 - t0,
               t3 - t2);
        fprintf(r, "  array           %zu ints (%.2f MiB)\n", tree.int_count, tree.int_count * 4.0 / 1048576.0);
        fprintf(r, "  voxels          %llu, skipped (empty) %llu (%.1f%%)\n", (unsigned long long)bs.voxels,
               (unsigned long long)bs.voxels_skipped,
               bs.voxels ? 100.0 * (double)bs.voxels_skipped / (double)bs.voxels : 0.0);
        fprintf(r, "  slots           %llu parents, %llu leaves, %llu empty\n", (unsigned long long)bs.parents,
               (unsigned long long)bs.leaves, (unsigned long long)bs.empties);
        fprintf(r, "  leaves by level");
        for (uint32_t lv = 1; lv <= tree.depth; lv++)
            fprintf(r, " %u:%llu", lv, (unsigned long long)bs.leaves_at_level[lv]);
        fprintf(r, "\n  peak memory     %.1f MiB (process RSS)\n", (double)rss / 1048576.0);
    }
    svo_packed_free(&tree);
    return SVO_EXIT_OK;
}
