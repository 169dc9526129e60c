/* svo-info: header, statistics and validation of .svol and .svo files. */
#include <getopt.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "svo_packed.h"
#include "svo_transform.h"
#include "svo_volume.h"
#include "tool_util.h"
#ifdef SVO_HAVE_VDB
#include "svo_vdb.h"
#endif

static const char *TOOL = "svo-info";

/* The reader for path: by content, else by name (in any case) so that the reader's own
 * message says what is wrong; 0 with the system's reason in err when it cannot be read. */
static int sniff(const char *path, svo_tool_file_kind *kind, svo_error *err)
{
    if (svo_tool_file_kind_of(path, kind, err) != SVO_OK)
        return 0;
    if (*kind == SVO_TOOL_FILE_UNKNOWN) {
        if (svo_tool_has_extension(path, ".svol"))
            *kind = SVO_TOOL_FILE_SVOL;
        else if (svo_tool_has_extension(path, ".svo"))
            *kind = SVO_TOOL_FILE_SVO;
    }
    return 1;
}

/* What the index->world matrix says in words: voxel size, rotation, translation, and why
 * the linear part is not a scaled rotation when it is not. */
static void print_decomposition(int json, const double m[12])
{
    svo_transform_parts tp;
    svo_error err = {0};
    char note[160];
    /* The readers refuse a transform that cannot be decomposed; say so rather than trust it. */
    if (svo_transform_decompose(m, &tp, &err) != SVO_OK) {
        if (json) {
            printf(", \"scaled_rotation\": false, \"linear_note\": ");
            svo_tool_json_string(stdout, err.message);
        } else {
            printf("  linear part     %s\n", err.message);
        }
        return;
    }
    svo_transform_note(&tp, note, sizeof note);
    const double *vs = tp.voxel_size, *ax = tp.axis, *t = tp.translation;
    if (json) {
        printf(", \"voxel_size\": [%.17g, %.17g, %.17g], \"rotation\": ", vs[0], vs[1], vs[2]);
        if (tp.scaled_rotation)
            printf("{\"axis\": [%.17g, %.17g, %.17g], \"degrees\": %.17g}", ax[0], ax[1], ax[2], tp.degrees);
        else
            printf("null");
        printf(", \"translation\": [%.17g, %.17g, %.17g], \"scaled_rotation\": %s", t[0], t[1], t[2],
               tp.scaled_rotation ? "true" : "false");
        if (!tp.scaled_rotation) {
            printf(", \"linear_note\": ");
            svo_tool_json_string(stdout, note);
        }
        return;
    }
    printf("  voxel size      %g x %g x %g\n", vs[0], vs[1], vs[2]);
    if (!tp.scaled_rotation)
        printf("  rotation        undefined (see linear part)\n");
    else if (tp.degrees == 0.0)
        printf("  rotation        none\n");
    else
        printf("  rotation        %g deg about (%g, %g, %g)\n", tp.degrees, ax[0], ax[1], ax[2]);
    printf("  translation     %g, %g, %g\n", t[0], t[1], t[2]);
    if (!tp.scaled_rotation)
        printf("  linear part     not a scaled rotation: %s\n", note);
}

static void print_placement(int json, const int32_t dims[3], const int32_t imin[3], const double m[12])
{
    if (json) {
        svo_tool_json_placement(stdout, dims, imin, m);
    } else {
        printf("  dims            %d x %d x %d\n", dims[0], dims[1], dims[2]);
        printf("  index min       %d, %d, %d\n", imin[0], imin[1], imin[2]);
        printf("  index->world    [%g %g %g | %g] [%g %g %g | %g] [%g %g %g | %g]\n", m[0], m[1], m[2],
               m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10], m[11]);
    }
    print_decomposition(json, m);
}

static void print_file_info(int json, const svo_file_info *fi)
{
    if (json)
        printf(", \"format_version\": \"%u.%u\", \"header_bytes\": %u, \"encoding\": \"%s\", \"payload_bytes\": %llu, \"file_bytes\": %llu",
               fi->major, fi->minor, fi->header_size, svo_packed_encoding_name(fi->encoding),
               (unsigned long long)fi->payload_size, (unsigned long long)fi->file_size);
    else
        printf("  version         %u.%u, header %u bytes, payload %s %llu bytes, file %llu bytes\n",
               fi->major, fi->minor, fi->header_size, svo_packed_encoding_name(fi->encoding),
               (unsigned long long)fi->payload_size, (unsigned long long)fi->file_size);
}

static int info_svol(const char *path, int json, svo_error *err)
{
    svo_volume v;
    svo_file_info fi;
    if (svo_volume_read(path, NULL, &v, &fi, err) != SVO_OK)
        return 0;
    svo_volume_stats s;
    svo_volume_stats_compute(&v, &s);
    if (json) {
        printf("{\"file\": ");
        svo_tool_json_string(stdout, path);
        printf(", \"format\": \"svol\", \"valid\": true");
        print_file_info(1, &fi);
        print_placement(1, v.dims, v.index_min, v.index_to_world);
        printf(", \"bricks\": %zu, \"voxels\": %llu, \"active_voxels\": %llu, \"empty_voxels\": %llu, "
               "\"empty_fraction\": %.9f, \"min\": %.9g, \"max\": %.9g, \"mean\": %.17g}",
               v.brick_count, (unsigned long long)s.voxels, (unsigned long long)s.active_voxels,
               (unsigned long long)(s.voxels - s.active_voxels),
               s.voxels ? (double)(s.voxels - s.active_voxels) / (double)s.voxels : 0.0, (double)s.min,
               (double)s.max, s.mean);
    } else {
        printf("%s: volume (.svol), valid\n", path);
        print_file_info(0, &fi);
        print_placement(0, v.dims, v.index_min, v.index_to_world);
        printf("  bricks          %zu of 8^3\n", v.brick_count);
        printf("  voxels          %llu, active %llu (%.2f%%), empty %.2f%%\n", (unsigned long long)s.voxels,
               (unsigned long long)s.active_voxels,
               s.voxels ? 100.0 * (double)s.active_voxels / (double)s.voxels : 0.0,
               s.voxels ? 100.0 - 100.0 * (double)s.active_voxels / (double)s.voxels : 0.0);
        printf("  values          min %g, max %g, mean %g (active voxels)\n", (double)s.min, (double)s.max, s.mean);
    }
    svo_volume_free(&v);
    return 1;
}

static int info_svo(const char *path, int json, svo_error *err)
{
    svo_packed p;
    svo_file_info fi;
    if (svo_packed_read(path, NULL, &p, &fi, err) != SVO_OK)
        return 0;
    svo_packed_stats s;
    svo_packed_stats_compute(&p, &s);
    if (json) {
        printf("{\"file\": ");
        svo_tool_json_string(stdout, path);
        printf(", \"format\": \"svo\", \"valid\": true");
        print_file_info(1, &fi);
        printf(", \"depth\": %u, \"resolution\": %u", p.depth, 1u << p.depth);
        print_placement(1, p.dims, p.index_min, p.index_to_world);
        printf(", \"world_min\": [%.17g, %.17g, %.17g], \"world_max\": [%.17g, %.17g, %.17g], "
               "\"value_scale\": %.17g, \"ints\": %zu, \"array_bytes\": %zu, \"parents\": %llu, \"leaves\": %llu, "
               "\"empties\": %llu, \"leaves_at_level\": [",
               p.world_min[0], p.world_min[1], p.world_min[2], p.world_max[0], p.world_max[1], p.world_max[2],
               p.value_scale, p.int_count, p.int_count * 4, (unsigned long long)p.parent_count,
               (unsigned long long)p.leaf_count, (unsigned long long)p.empty_count);
        for (uint32_t l = 1; l <= p.depth; l++)
            printf("%s%llu", l > 1 ? ", " : "", (unsigned long long)s.leaves[l]);
        printf("]}");
    } else {
        printf("%s: packed octree (.svo), valid\n", path);
        print_file_info(0, &fi);
        printf("  depth           %u (root %u^3)\n", p.depth, 1u << p.depth);
        print_placement(0, p.dims, p.index_min, p.index_to_world);
        printf("  world box       (%g, %g, %g) .. (%g, %g, %g)\n", p.world_min[0], p.world_min[1],
               p.world_min[2], p.world_max[0], p.world_max[1], p.world_max[2]);
        printf("  value scale     %g per stored unit\n", p.value_scale);
        printf("  array           %zu ints (%.2f MiB): %llu parents, %llu leaves, %llu empty\n", p.int_count,
               p.int_count * 4.0 / 1048576.0, (unsigned long long)p.parent_count,
               (unsigned long long)p.leaf_count, (unsigned long long)p.empty_count);
        printf("  level  parents    leaves     empty\n");
        for (uint32_t l = 1; l <= p.depth; l++)
            printf("  %5u %8llu %9llu %9llu\n", l, (unsigned long long)s.parents[l],
                   (unsigned long long)s.leaves[l], (unsigned long long)s.empties[l]);
    }
    svo_packed_free(&p);
    return 1;
}

#ifdef SVO_HAVE_VDB
static void sandbox_note(const char *message, void *user)
{
    (void)user;
    svo_tool_note_once(TOOL, message);
}

static int info_vdb(const char *path, const svo_vdb_list_options *lopt, int json, svo_error *err)
{
    svo_vdb_grid_info *g;
    size_t n;
    if (svo_vdb_list_ex(path, lopt, &g, &n, err) != SVO_OK)
        return 0;
    if (json) {
        printf("{\"file\": ");
        svo_tool_json_string(stdout, path);
        printf(", \"format\": \"vdb\", \"valid\": true");
        struct stat sb;
        if (stat(path, &sb) == 0)
            printf(", \"file_bytes\": %llu", (unsigned long long)sb.st_size);
        printf(", \"grids\": [");
        for (size_t i = 0; i < n; i++) {
            printf("%s{\"name\": ", i ? ", " : "");
            svo_tool_json_string(stdout, g[i].name);
            printf(", \"value_type\": \"%s\", \"grid_class\": \"%s\", \"importable\": %s, \"active_voxels\": %llu, "
                   "\"bbox_min\": [%d, %d, %d], \"bbox_max\": [%d, %d, %d], \"voxel_size\": [%.17g, %.17g, %.17g]}",
                   g[i].value_type, g[i].grid_class, g[i].importable ? "true" : "false",
                   (unsigned long long)g[i].active_voxels, g[i].bbox_min[0], g[i].bbox_min[1], g[i].bbox_min[2],
                   g[i].bbox_max[0], g[i].bbox_max[1], g[i].bbox_max[2], g[i].voxel_size[0], g[i].voxel_size[1],
                   g[i].voxel_size[2]);
        }
        printf("]}");
    } else {
        printf("%s: OpenVDB file, %zu grid%s\n", path, n, n == 1 ? "" : "s");
        for (size_t i = 0; i < n; i++)
            printf("  %-16s %-7s %-11s %10llu active  bbox (%d,%d,%d)..(%d,%d,%d)  voxel %g x %g x %g%s\n",
                   g[i].name, g[i].value_type, g[i].grid_class, (unsigned long long)g[i].active_voxels,
                   g[i].bbox_min[0], g[i].bbox_min[1], g[i].bbox_min[2], g[i].bbox_max[0], g[i].bbox_max[1],
                   g[i].bbox_max[2], g[i].voxel_size[0], g[i].voxel_size[1], g[i].voxel_size[2],
                   g[i].importable ? "" : "  (not importable)");
    }
    svo_vdb_list_free(g);
    return 1;
}
#endif

static void usage(void)
{
    printf("usage: svo-info [--json] FILE...\n"
           "Prints the header and statistics of .svol volumes and .svo packed octrees after\n"
           "validating them fully (the index-to-world transform also as voxel size,\n"
           "rotation and translation, or why it is not a scaled rotation), and lists the\n"
           "grids of OpenVDB .vdb files (name, type, class, active voxels, bounds, voxel\n"
           "size). Files are told apart by their content, not their names.\n"
           "\n"
           "      --json       one JSON object (docs/json.md): the tool, its version and an\n"
           "                   object per file under \"files\"\n"
           "      --max-memory SIZE  address space the sandboxed OpenVDB listing may take (K,\n"
           "                   M, G suffixes, 64M..1024G; default 2G + 64 x the file's size)\n"
           "      --no-sandbox list .vdb grids in this process, not in a sandboxed child (for\n"
           "                   debugging: a hostile file can then corrupt or crash svo-info;\n"
           "                   see docs/sandbox.md)\n"
           "  -h, --help       this text\n"
           "      --version    the version (and OpenVDB's, when linked)\n"
           "\n"
           "Exit status: 0 every file is valid, 1 a file is missing, unreadable or invalid\n"
           "(the others are still reported), 2 a usage error (a bad option, or no FILE).\n");
}

int main(int argc, char **argv)
{
    static const struct option longopts[] = {{"json", no_argument, 0, 'j'},
                                             {"help", no_argument, 0, 'h'},
                                             {"version", no_argument, 0, 'V'},
                                             {"no-sandbox", no_argument, 0, 'S'},
                                             {"max-memory", required_argument, 0, 'M'},
                                             {0, 0, 0, 0}};
    int json = 0;
    uint64_t max_memory = 0;
    int no_sandbox = 0;
    opterr = 0;
    for (int c; (c = getopt_long(argc, argv, ":h", longopts, NULL)) != -1;) {
        switch (c) {
        case 'j': json = 1; break;
        case 'S': no_sandbox = 1; break;
        case 'M':
            if (!svo_tool_parse_max_memory(TOOL, optarg, &max_memory))
                return SVO_EXIT_USAGE;
            break;
        case 'h': usage(); return SVO_EXIT_OK;
        case 'V':
#ifdef SVO_HAVE_VDB
            svo_tool_print_version(TOOL, svo_vdb_library_version());
#else
            svo_tool_print_version(TOOL, NULL);
#endif
            return SVO_EXIT_OK;
        default: return svo_tool_getopt_error(TOOL, optopt, argv[optind - 1]);
        }
    }
    if (optind >= argc)
        return svo_tool_usage_error(TOOL, "no FILE given (at least one is required)");
#ifndef SVO_HAVE_VDB
    (void)no_sandbox;
    (void)max_memory;
#endif
    int bad = 0;
    if (json) {
        svo_tool_json_begin(stdout, TOOL);
        printf(", \"files\": [");
    }
    for (int i = optind; i < argc; i++) {
        const char *path = argv[i];
        svo_error err = {0};
        if (json && i > optind)
            printf(",\n ");
        int ok = 0;
        svo_tool_file_kind kind = SVO_TOOL_FILE_UNKNOWN;
        /* The NanoVDB advice is printed from here: it can be longer than err holds. */
        char nano[4096] = "";
        if (!sniff(path, &kind, &err))
            kind = SVO_TOOL_FILE_UNKNOWN;
        else if (kind == SVO_TOOL_FILE_SVOL)
            ok = info_svol(path, json, &err);
        else if (kind == SVO_TOOL_FILE_SVO)
            ok = info_svo(path, json, &err);
        else if (kind == SVO_TOOL_FILE_VDB) {
#ifdef SVO_HAVE_VDB
            svo_vdb_list_options lopt = {0};
            lopt.no_sandbox = no_sandbox;
            lopt.max_memory = max_memory;
            lopt.note = sandbox_note;
            ok = info_vdb(path, &lopt, json, &err);
#else
            svo_error_set(&err, SVO_ERR_FORMAT,
                          "%s: an OpenVDB file, but this build has no OpenVDB bridge "
                          "(configure with -DSVO_WITH_VDB=ON)", path);
#endif
        } else if (kind == SVO_TOOL_FILE_NANOVDB) {
            char vdb[1024], then[1100];
            svo_tool_with_extension(path, ".vdb", vdb, sizeof vdb);
            snprintf(then, sizeof then, "svo-info %s", vdb);
            svo_tool_nanovdb_message(path, then, nano, sizeof nano);
            svo_error_set(&err, SVO_ERR_FORMAT, "%s", nano);
        } else {
            svo_error_set(&err, SVO_ERR_FORMAT, "%s: not a .svol, .svo or .vdb file (unknown magic)", path);
        }
        if (!ok) {
            bad++;
            fprintf(stderr, "%s: %s\n", TOOL, nano[0] ? nano : err.message);
            if (json) {
                printf("{\"file\": ");
                svo_tool_json_string(stdout, path);
                printf(", \"valid\": false, \"error\": ");
                svo_tool_json_string(stdout, err.message);
                printf("}");
            }
        }
        if (!json && i + 1 < argc)
            printf("\n");
    }
    if (json)
        printf("]}\n");
    return bad ? SVO_EXIT_FAIL : SVO_EXIT_OK;
}
