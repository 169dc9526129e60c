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

/* What the command line asks for. */
typedef struct pack_args {
    const char *in_path, *out_path;
    svo_build_options bopt;
    svo_write_options wopt;
    svo_tool_input_options in; /* the .vdb import's options */
    int json, quiet;
} pack_args;

/* The options and the checks on them alone: -1 to go on, else the exit status. */
static int parse_args(int argc, char **argv, pack_args *a)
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
    double d;
    long l;
    opterr = 0;
    for (int c; (c = getopt_long(argc, argv, ":o:qh", longopts, NULL)) != -1;) {
        switch (c) {
        case 'o': a->out_path = optarg; break;
        case 't':
            if (!svo_tool_parse_double(TOOL, "--threshold", optarg, 0.0, 3.4e38, &d))
                return SVO_EXIT_USAGE;
            a->bopt.threshold = (float)d;
            break;
        case 'e':
            if (!svo_tool_parse_double(TOOL, "--tolerance", optarg, 0.0, 3.4e38, &d))
                return SVO_EXIT_USAGE;
            a->bopt.tolerance = (float)d;
            break;
        case 'd':
            if (!svo_tool_parse_long(TOOL, "--max-depth", optarg, 1, SVO_MAX_DEPTH, &l))
                return SVO_EXIT_USAGE;
            a->bopt.max_depth = (int)l;
            break;
        case 'r': a->wopt.zlib_level = -1; break;
        case 'z': a->wopt.zlib_level = SVO_PACKED_ZLIB; break;
        case 'j': a->json = 1; break;
        case 'q': a->quiet = 1; break;
        case 'g': a->in.grid = optarg; break;
        case 'L': a->in.level_set_to_fog = 1; break;
        case 'F': a->in.fix_nonfinite = 1; break;
        case 'S': a->in.no_sandbox = 1; break;
        case 'M':
            if (!svo_tool_parse_max_memory(TOOL, optarg, &a->in.max_memory))
                return SVO_EXIT_USAGE;
            break;
        case 'h': usage(stdout); return SVO_EXIT_OK;
        case 'V': svo_tool_print_version(TOOL, svo_tool_volume_vdb_version()); return SVO_EXIT_OK;
        default: return svo_tool_getopt_error(TOOL, optopt, argv[optind - 1]);
        }
    }
    if (optind != argc - 1)
        return svo_tool_usage_error(TOOL, optind >= argc ? "no input volume given" : "exactly one input volume expected");
    a->in_path = argv[optind];
    const char *out_path = a->out_path;
    if (!out_path)
        return svo_tool_usage_error(TOOL, "-o OUT.svo is required");
    if (svo_tool_same_file(a->in_path, out_path))
        return svo_tool_usage_error(TOOL, "-o %s: the output would overwrite the input", out_path);
    if (!svo_tool_has_extension(out_path, ".svo") && !svo_tool_output_unnamed(out_path, 1))
        return svo_tool_usage_error(TOOL, "-o %s: the output must end in .svo (or be -, stdout)",
                                    out_path);
    if (a->json && strcmp(out_path, "-") == 0)
        return svo_tool_usage_error(TOOL, "--json: not allowed with -o - (both write to standard "
                                          "output)");
    return -1;
}

/* What the input holds, by its magic: -1 to go on (*kind set), else the exit status. A
 * missing input gets the system's reason; a NanoVDB file the commands that would work
 * (printed here: they can be longer than an svo_error holds). */
static int check_input(const pack_args *a, svo_tool_file_kind *kind)
{
    svo_error err = {0};
    if (svo_tool_file_kind_of(a->in_path, kind, &err) != SVO_OK) {
        fprintf(stderr, "%s: %s\n", TOOL, err.message);
        return SVO_EXIT_FAIL;
    }
    if (*kind == SVO_TOOL_FILE_NANOVDB) {
        char vdb[1024], then[2200], m[4096];
        svo_tool_with_extension(a->in_path, ".vdb", vdb, sizeof vdb);
        snprintf(then, sizeof then, "svo-pack %s -o %s", vdb, a->out_path);
        fprintf(stderr, "%s: %s\n", TOOL, svo_tool_nanovdb_message(a->in_path, then, m, sizeof m));
        return SVO_EXIT_FAIL;
    }
    return -1;
}

/* The input: a .svol as its records (a sixth of the memory of whole bricks for sparse
 * smoke; the build expands each brick when it gets there) into *recs, with recs->vol's
 * dims and placement in *vol, any other input as a volume into *vol, the import's line
 * for the report (only a .vdb's) in import_line. */
static svo_status read_input(pack_args *a, int use_records, svo_tool_progress *bar, svo_volume *vol,
                             svo_volume_records *recs, svo_tool_input_report *rep, char *import_line,
                             size_t import_size, svo_error *err)
{
    svo_status st;
    if (use_records) {
        svo_read_options ropt = {0};
        ropt.progress = svo_tool_progress_cb;
        ropt.user = bar;
        st = svo_volume_read_records(a->in_path, &ropt, recs, NULL, err);
        *vol = recs->vol; /* dims and placement only: its bricks' values are in recs */
    } else {
        a->in.tool = TOOL;
        a->in.progress = svo_tool_progress_cb;
        a->in.user = bar;
        st = svo_tool_volume_read_report(a->in_path, &a->in, vol, rep, import_line, import_size, err);
    }
    if (st == SVO_OK && strncmp(import_line, "vdb ", 4) != 0)
        import_line[0] = 0; /* the report's other lines say it all for .svol/.svo inputs */
    return st;
}

/* --max-depth against the volume's own depth: -1 when it fits, else the usage error's
 * exit status. */
static int check_max_depth(int max_depth, const svo_volume *vol)
{
    if (!max_depth)
        return -1;
    int32_t m = vol->dims[0] > vol->dims[1] ? vol->dims[0] : vol->dims[1];
    m = m > vol->dims[2] ? m : vol->dims[2];
    int depth = 1;
    while ((1 << depth) < m)
        depth++;
    if (max_depth > depth)
        return svo_tool_usage_error(TOOL, "--max-depth %d: this volume's tree is %d deep (allowed: 1..%d)",
                                    max_depth, depth, depth);
    return -1;
}

/* What the report says: the tree written, the build's figures, the times. */
typedef struct pack_report {
    const pack_args *a;
    const svo_tool_input_report *rep;
    const char *import_line;
    const svo_packed *tree;
    const svo_build_stats *bs;
    double read_seconds, write_seconds;
    uint64_t rss;
} pack_report;

static void print_json(const pack_report *r)
{
    const pack_args *a = r->a;
    const svo_packed *tree = r->tree;
    const svo_build_stats *bs = r->bs;
    svo_tool_json_begin(stdout, TOOL);
    printf(", \"input\": ");
    svo_tool_json_string(stdout, a->in_path);
    printf(", \"output\": ");
    svo_tool_json_string(stdout, a->out_path);
    svo_tool_input_report_json(stdout, r->rep);
    svo_tool_json_placement(stdout, tree->dims, tree->index_min, tree->index_to_world);
    printf(", \"threshold\": %.9g, \"tolerance\": %.9g, \"max_depth\": %d, "
           "\"depth\": %u, \"resolution\": %u, \"voxels\": %llu, \"active_voxels\": %llu, "
           "\"empty_voxels\": %llu, \"empty_fraction\": %.9f, \"ints\": %zu, "
           "\"array_bytes\": %zu",
           (double)a->bopt.threshold, (double)a->bopt.tolerance,
           a->bopt.max_depth ? a->bopt.max_depth : (int)tree->depth,
           tree->depth, 1u << tree->depth, (unsigned long long)bs->voxels,
           (unsigned long long)bs->voxels_active, (unsigned long long)bs->voxels_skipped,
           bs->voxels ? (double)bs->voxels_skipped / (double)bs->voxels : 0.0, tree->int_count,
           tree->int_count * 4);
    struct stat sb; /* the file's size, when it is a file (not stdout, a FIFO, a device) */
    if (stat(a->out_path, &sb) == 0 && S_ISREG(sb.st_mode) && strcmp(a->out_path, "-") != 0)
        printf(", \"file_bytes\": %llu", (unsigned long long)sb.st_size);
    printf(", \"parents\": %llu, \"leaves\": %llu, \"empties\": %llu, \"leaves_at_level\": [",
           (unsigned long long)bs->parents, (unsigned long long)bs->leaves,
           (unsigned long long)bs->empties);
    for (uint32_t lv = 1; lv <= tree->depth; lv++)
        printf("%s%llu", lv > 1 ? ", " : "", (unsigned long long)bs->leaves_at_level[lv]);
    printf("], \"value_scale\": %.17g, \"read_seconds\": %.6f, \"build_seconds\": %.6f, "
           "\"write_seconds\": %.6f, \"peak_rss_bytes\": %llu}\n",
           tree->value_scale, r->read_seconds, bs->build_seconds, r->write_seconds,
           (unsigned long long)r->rss);
}

static void print_text(const pack_report *rp)
{
    const pack_args *a = rp->a;
    const svo_packed *tree = rp->tree;
    const svo_build_stats *bs = rp->bs;
    /* With -o - the file is on stdout: the report goes to stderr. */
    FILE *r = strcmp(a->out_path, "-") == 0 ? stderr : stdout;
    fprintf(r, "%s -> %s\n", a->in_path, a->out_path);
    if (rp->import_line[0])
        fprintf(r, "  import          %s\n", rp->import_line);
    fprintf(r, "  grid            %d x %d x %d, root %u^3 (depth %u)\n", tree->dims[0], tree->dims[1],
           tree->dims[2], 1u << tree->depth, tree->depth);
    fprintf(r, "  build           %.3f s (bottom-up)\n", bs->build_seconds);
    fprintf(r, "  read / write    %.3f s / %.3f s (the array is flattened as it is written)\n",
            rp->read_seconds, rp->write_seconds);
    fprintf(r, "  array           %zu ints (%.2f MiB)\n", tree->int_count, tree->int_count * 4.0 / 1048576.0);
    fprintf(r, "  voxels          %llu, skipped (empty) %llu (%.1f%%)\n", (unsigned long long)bs->voxels,
           (unsigned long long)bs->voxels_skipped,
           bs->voxels ? 100.0 * (double)bs->voxels_skipped / (double)bs->voxels : 0.0);
    fprintf(r, "  slots           %llu parents, %llu leaves, %llu empty\n", (unsigned long long)bs->parents,
           (unsigned long long)bs->leaves, (unsigned long long)bs->empties);
    fprintf(r, "  leaves by level");
    for (uint32_t lv = 1; lv <= tree->depth; lv++)
        fprintf(r, " %u:%llu", lv, (unsigned long long)bs->leaves_at_level[lv]);
    fprintf(r, "\n  peak memory     %.1f MiB (process RSS)\n", (double)rp->rss / 1048576.0);
}

int main(int argc, char **argv)
{
    pack_args a;
    memset(&a, 0, sizeof a);
    int code = parse_args(argc, argv, &a);
    svo_tool_file_kind kind = SVO_TOOL_FILE_UNKNOWN;
    if (code < 0)
        code = check_input(&a, &kind);
    if (code >= 0)
        return code;
    const int quiet = a.quiet;
    svo_tool_progress bar;
    svo_error err = {0};
    double t0 = svo_tool_now();
    svo_tool_progress_init(&bar, "read", quiet);
    svo_volume vol = {0};
    svo_volume_records recs = {0};
    svo_tool_input_report rep = {0}; /* a .svol read as records: nothing to correct */
    char import_line[512] = "";
    const int use_records = kind == SVO_TOOL_FILE_SVOL && !a.in.grid && !a.in.level_set_to_fog &&
                            !a.in.fix_nonfinite;
    svo_status st = read_input(&a, use_records, &bar, &vol, &recs, &rep, import_line, sizeof import_line,
                               &err);
    svo_tool_progress_done(&bar);
    if (st != SVO_OK) {
        fprintf(stderr, "%s: %s\n", TOOL, err.message);
        return st == SVO_ERR_ARG ? SVO_EXIT_USAGE : SVO_EXIT_FAIL;
    }
    double t1 = svo_tool_now();
    if ((code = check_max_depth(a.bopt.max_depth, &vol)) >= 0) {
        if (use_records)
            svo_volume_records_free(&recs);
        else
            svo_volume_free(&vol);
        return code;
    }
    /* Build and write in one go: the array is made as the compressor takes it. */
    svo_packed tree;
    svo_build_stats bs;
    two_bars bars = {{0}, {0}, quiet, 0, use_records ? &recs : NULL, use_records ? &recs.vol : &vol};
    svo_tool_progress_init(&bars.pack, "pack", quiet);
    a.bopt.progress = pack_progress;
    a.bopt.user = &bars;
    a.bopt.input_done = free_bricks;
    a.wopt.progress = write_progress;
    a.wopt.user = &bars;
    st = svo_build_write(use_records ? NULL : &vol, use_records ? &recs : NULL, &a.bopt, a.out_path,
                         &a.wopt, &tree, &bs, &err);
    svo_tool_progress_done(bars.switched ? &bars.write : &bars.pack);
    if (use_records)
        svo_volume_records_free(&recs);
    else
        svo_volume_free(&vol);
    double t3 = svo_tool_now();
    if (st != SVO_OK) {
        /* Write errors name the output; build errors get the input's name. */
        if (strncmp(err.message, a.out_path, strlen(a.out_path)) == 0)
            fprintf(stderr, "%s: %s\n", TOOL, err.message);
        else
            fprintf(stderr, "%s: %s: %s\n", TOOL, a.in_path, err.message);
        return SVO_EXIT_FAIL;
    }
    double t2 = t1 + bs.build_seconds;
    pack_report r = {&a, &rep, import_line, &tree, &bs, t1 - t0, t3 - t2, svo_tool_peak_rss()};
    if (a.json)
        print_json(&r);
    else if (!quiet)
        print_text(&r);
    svo_packed_free(&tree);
    return SVO_EXIT_OK;
}
