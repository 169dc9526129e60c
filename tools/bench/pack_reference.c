/* svo-pack-reference: the reference pack (svo_reference.h) as a tool, for tools/bench/bench.sh
 * core to time and measure beside svo-pack in the same run. It reads what svo-pack reads
 * (the same reader table, so the same libraries are mapped) and writes the same .svo bytes
 * as svo-pack for a lossless, full-depth pack; the build and the flattening run on one
 * thread, the compression on one. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "progress.h"
#include "svo_reference.h"
#include "tool_util.h"
#include "volume_io.h"

static const char *TOOL = "svo-pack-reference";

static void usage(FILE *f)
{
    fprintf(f,
            "usage: svo-pack-reference IN.svol|IN.vdb|IN.svo -o OUT.svo [options]\n"
            "The reference pack: the thesis's naive octree build (every voxel inserted from\n"
            "the root, equal leaf siblings merged, flattened depth first), single-threaded.\n"
            "Its .svo is svo-pack's, byte for byte, for the same input and threshold.\n"
            "  -o, --output FILE     the .svo to write (atomically; never an input)\n"
            "      --threshold T     density <= T becomes empty (default 0)\n"
            "      --json            print the report as one JSON object\n"
            "  -q, --quiet           no progress bar, no report\n"
            "  -h, --help            this text\n");
}

int main(int argc, char **argv)
{
    static const struct option longopts[] = {
        {"output", required_argument, 0, 'o'}, {"threshold", required_argument, 0, 't'},
        {"json", no_argument, 0, 'j'},         {"quiet", no_argument, 0, 'q'},
        {"help", no_argument, 0, 'h'},         {0, 0, 0, 0}};
    const char *out_path = NULL;
    svo_reference_options ropt = {0};
    int json = 0, quiet = 0;
    double d;
    opterr = 0;
    for (int c; (c = getopt_long(argc, argv, ":o:qh", longopts, NULL)) != -1;) {
        switch (c) {
        case 'o': out_path = optarg; break;
        case 't':
            if (!svo_tool_parse_double(TOOL, "--threshold", optarg, 0.0, 3.4e38, &d))
                return SVO_EXIT_USAGE;
            ropt.threshold = (float)d;
            break;
        case 'j': json = 1; break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return SVO_EXIT_OK;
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
    if (!svo_tool_has_extension(out_path, ".svo"))
        return svo_tool_usage_error(TOOL, "-o %s: the output must end in .svo", out_path);

    svo_tool_progress bar;
    svo_tool_progress_init(&bar, "read", quiet);
    svo_tool_input_options in = {0};
    in.progress = svo_tool_progress_cb;
    in.user = &bar;
    svo_volume vol = {0};
    svo_error err = {0};
    double t0 = svo_tool_now();
    svo_status st = svo_tool_volume_read(in_path, &in, &vol, NULL, 0, &err);
    svo_tool_progress_done(&bar);
    if (st != SVO_OK) {
        fprintf(stderr, "%s: %s\n", TOOL, err.message);
        return st == SVO_ERR_ARG ? SVO_EXIT_USAGE : SVO_EXIT_FAIL;
    }
    double t1 = svo_tool_now();
    svo_packed p;
    svo_reference_stats rs = {0};
    st = svo_reference_build(&vol, &ropt, &p, &rs, &err);
    svo_volume_free(&vol);
    if (st != SVO_OK) {
        fprintf(stderr, "%s: %s: %s\n", TOOL, in_path, err.message);
        return SVO_EXIT_FAIL;
    }
    double t2 = svo_tool_now();
    svo_write_options wopt = {0};
    wopt.threads = 1;
    st = svo_packed_write(out_path, &p, &wopt, &err);
    double t3 = svo_tool_now();
    if (st != SVO_OK) {
        fprintf(stderr, "%s: %s\n", TOOL, err.message);
        svo_packed_free(&p);
        return SVO_EXIT_FAIL;
    }
    uint64_t rss = svo_tool_peak_rss();
    if (json) {
        printf("{\"input\": ");
        svo_tool_json_string(stdout, in_path);
        printf(", \"output\": ");
        svo_tool_json_string(stdout, out_path);
        printf(", \"depth\": %u, \"read_seconds\": %.6f, \"build_seconds\": %.6f, \"flatten_seconds\": %.6f, "
               "\"write_seconds\": %.6f, \"ints\": %zu, \"nodes\": %llu, \"node_bytes\": %llu, "
               "\"peak_rss_bytes\": %llu}\n",
               p.depth, t1 - t0, rs.build_seconds, rs.flatten_seconds, t3 - t2, p.int_count,
               (unsigned long long)rs.nodes, (unsigned long long)rs.node_bytes, (unsigned long long)rss);
    } else if (!quiet) {
        printf("%s -> %s (reference pack)\n", in_path, out_path);
        printf("  read / build / flatten / write  %.3f / %.3f / %.3f / %.3f s\n", t1 - t0, rs.build_seconds,
               rs.flatten_seconds, t3 - t2);
        printf("  pointer tree    %llu nodes (%.1f MiB)\n", (unsigned long long)rs.nodes,
               (double)rs.node_bytes / 1048576.0);
        printf("  array           %zu ints (%.2f MiB)\n", p.int_count, p.int_count * 4.0 / 1048576.0);
        printf("  peak memory     %.1f MiB (process RSS)\n", (double)rss / 1048576.0);
    }
    svo_packed_free(&p);
    return SVO_EXIT_OK;
}
