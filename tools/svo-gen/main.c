/* svo-gen - writes a sparse volume of thresholded simplex-noise smoke (svo_gen.h), or
 * converts one (--import: .vdb, .svol, .svo) to .svol or .vdb. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "progress.h"
#include "svo_gen.h"
#include "svo_gen_internal.h"
#include "tool_util.h"
#include "volume_io.h"

#define TOOL "svo-gen"

enum {
    OPT_RES = 256, OPT_DIMS, OPT_OCTAVES, OPT_PERSISTENCE, OPT_SCALE, OPT_LOW, OPT_HIGH,
    OPT_THRESHOLD, OPT_OFFSET, OPT_SEED, OPT_VOXEL_SIZE, OPT_THREADS, OPT_REFERENCE, OPT_JSON,
    OPT_KERNEL, OPT_NO_EARLY_EXIT, OPT_IMPORT, OPT_GRID, OPT_LEVEL_SET_TO_FOG, OPT_FIX_NONFINITE,
    OPT_VERSION, OPT_NO_SANDBOX, OPT_MAX_MEMORY, OPT_EXPORT_SCALE, OPT_NORMALIZE
};

/* --export-scale / --normalize: what the written densities are multiplied by. */
typedef struct export_scale {
    double scale;  /* 0: none given */
    int normalize; /* 1: 1 / the volume's largest density */
} export_scale;

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " TOOL " (--res N | --dims X,Y,Z) -o OUT.svol|OUT.vdb [options]\n"
            "       " TOOL " --import IN.vdb|IN.svol|IN.svo -o OUT.svol|OUT.vdb [import options]\n"
            "\n"
            "Fills a volume with simplex-noise smoke: voxel (i,j,k) holds\n"
            "scaled_octave(octaves, persistence, scale, low, high, (i,j,k) + offset) when that\n"
            "is above the threshold, else it is empty. Defaults are the thesis's\n"
            "scaled_octave_noise_3d(8, 1, 0.0015, -70, 400, x, y, z).\n"
            "\n"
            "  --res N              N x N x N voxels, 1..%d (more is refused with the memory\n"
            "                       it would need)\n"
            "  --dims X,Y,Z         any dims, each 1..%d\n"
            "  -o, --output PATH    output file, written atomically: .svol, or .vdb (OpenVDB\n"
            "                       FloatGrid 'density', fog volume, empty voxels inactive);\n"
            "                       the extension in any case; - (stdout), a device or a FIFO\n"
            "                       get a .svol, written directly (the report goes to stderr)\n"
            "  --octaves N          octaves, 1..%d (default %d)\n"
            "  --persistence P      amplitude ratio between octaves, 1e-6..1e6 (default %g)\n"
            "  --scale S            frequency of the first octave, 1e-12..1e6 (default %g)\n"
            "  --low L, --high H    range the noise is mapped to, each -1e30..1e30, L < H\n"
            "                       (default %g, %g)\n"
            "  --threshold T        values <= T are empty; 0..1e30 (default %g)\n"
            "  --offset X,Y,Z       noise-space offset of voxel (0,0,0), each -1e9..1e9\n"
            "                       (default 0,0,0)\n"
            "  --seed S             0: Ken Perlin's permutation; 1..2147483647: shuffled\n"
            "                       (default 0)\n"
            "  --voxel-size V|X,Y,Z world size of a voxel, 1e-30..1e30 (default 1)\n"
            "  --normalize          divide the densities by their maximum (max -> 1), for\n"
            "                       Houdini, Blender and vdb_render (a .vdb records the factor\n"
            "                       as metadata svo_density_scale); also with --import\n"
            "  --export-scale S     multiply the densities by S, 1e-30..1e30 (the same; not\n"
            "                       with --normalize)\n"
            "  --threads N          worker threads, 1..1024 (default: online CPUs)\n"
            "  --reference          use the double-precision reference noise (slower)\n"
            "  --kernel K           auto, avx512, avx2 or scalar (default auto: the best this\n"
            "                       CPU has; all give the same bytes)\n"
            "  --no-early-exit      evaluate every octave of every voxel (same bytes, slower)\n"
            "  --json               print the report as one JSON object on stdout\n"
            "  -q, --quiet          no progress bar, no text report\n"
            "  -h, --help           this help\n"
            "  --version            the version (and OpenVDB's, when linked)\n"
            "\n"
            "Import (instead of noise; the volume keeps its placement and transform):\n"
            "  --import PATH        an OpenVDB file, a .svol, or a packed .svo (decoded: what a\n"
            "                       lossy svo-pack --tolerance kept)\n"
            "  --grid NAME          .vdb grid to read (default: density, else the first float grid)\n"
            "  --level-set-to-fog   convert a level set with OpenVDB's sdfToFogVolume\n"
            "  --fix-nonfinite      zero NaN/Inf voxels (counted) instead of refusing the file\n"
            "  --max-memory SIZE    address space the sandboxed OpenVDB read may take (K, M, G\n"
            "                       suffixes, 64M..1024G; default 2G + 64 x the file's size, at\n"
            "                       most the physical memory)\n"
            "  --no-sandbox         read the .vdb in this process, not in a sandboxed child (for\n"
            "                       debugging: a hostile file can then corrupt or crash svo-gen;\n"
            "                       see docs/sandbox.md)\n"
            "\n"
            "Examples:\n"
            "  " TOOL " --res 256 -o smoke.svol\n"
            "  " TOOL " --dims 512,256,128 --seed 7 --threshold 150 --voxel-size 0.01 -o s.svol\n"
            "  " TOOL " --import smoke.vdb --grid density -o smoke.svol\n"
            "  " TOOL " --import smoke.svo -o kept.vdb\n"
            "\n" SVO_TOOL_EXIT_HELP,
            SVO_MAX_DIM, SVO_MAX_DIM, SVO_NOISE_MAX_OCTAVES, SVO_GEN_DEFAULT_OCTAVES, SVO_GEN_DEFAULT_PERSISTENCE,
            SVO_GEN_DEFAULT_SCALE, SVO_GEN_DEFAULT_LOW, SVO_GEN_DEFAULT_HIGH,
            SVO_GEN_DEFAULT_THRESHOLD);
}

/* The --json report (docs/json.md). */
static void report_json(const svo_gen_options *o, const svo_gen_knobs *k, const svo_gen_stats *st,
                        const svo_volume *vol, const char *out, double density_scale,
                        double write_seconds)
{
    svo_tool_json_begin(stdout, TOOL);
    printf(", \"output\": ");
    svo_tool_json_string(stdout, out);
    svo_tool_json_placement(stdout, vol->dims, vol->index_min, vol->index_to_world);
    printf(", \"octaves\": %d, \"persistence\": %.17g, \"scale\": %.17g, \"low\": %.17g, "
           "\"high\": %.17g, \"threshold\": %.17g, \"offset\": [%.17g, %.17g, %.17g], "
           "\"seed\": %llu, \"voxel_size\": [%.17g, %.17g, %.17g], \"reference\": %s, "
           "\"kernel\": \"%s\", \"early_exit\": %s, \"threads\": %d, "
           "\"voxels\": %llu, \"active_voxels\": %llu, \"empty_voxels\": %llu, "
           "\"empty_fraction\": %.9f, \"min\": %.9g, \"max\": %.9g, \"mean\": %.17g, "
           "\"density_scale\": %.17g, \"bricks\": %llu, \"bricks_total\": %llu, \"evaluations\": %llu, "
           "\"gen_seconds\": %.6f, \"write_seconds\": %.6f, \"peak_rss_bytes\": %llu}\n",
           o->octaves, o->persistence, o->scale, o->low, o->high, o->threshold, o->offset[0],
           o->offset[1], o->offset[2], (unsigned long long)o->seed, o->voxel_size[0],
           o->voxel_size[1], o->voxel_size[2], k->reference ? "true" : "false",
           k->reference ? "reference" : svo_noise_kernel_name((svo_noise_kernel)st->kernel),
           k->no_early_exit || k->reference ? "false" : "true", st->threads,
           (unsigned long long)st->voxels, (unsigned long long)st->active_voxels,
           (unsigned long long)st->empty_voxels,
           st->voxels ? (double)st->empty_voxels / (double)st->voxels : 0.0, st->min, st->max,
           st->mean, density_scale, (unsigned long long)st->bricks, (unsigned long long)st->bricks_total,
           (unsigned long long)st->evaluations, st->seconds, write_seconds,
           (unsigned long long)svo_tool_peak_rss());
}

static void report_text(const svo_gen_options *o, const svo_gen_knobs *k, const svo_gen_stats *st,
                        const char *out, double density_scale, double write_seconds)
{
    FILE *r = strcmp(out, "-") == 0 ? stderr : stdout; /* -o -: stdout holds the file */
    double v = st->voxels ? (double)st->voxels : 1.0;
    fprintf(r, "%s: %dx%dx%d, octaves %d, persistence %g, scale %g, range %g..%g, threshold %g, "
           "seed %llu%s\n",
           out, (int)o->dims[0], (int)o->dims[1], (int)o->dims[2], o->octaves, o->persistence,
           o->scale, o->low, o->high, o->threshold, (unsigned long long)o->seed,
           k->reference ? ", reference path" : "");
    fprintf(r, "  voxels   %llu\n", (unsigned long long)st->voxels);
    fprintf(r, "  empty    %llu (%.2f%%, skipped)\n", (unsigned long long)st->empty_voxels,
           100.0 * (double)st->empty_voxels / v);
    fprintf(r, "  active   %llu (%.2f%%)\n", (unsigned long long)st->active_voxels,
           100.0 * (double)st->active_voxels / v);
    fprintf(r, "  values   min %g, max %g, mean %g\n", st->min, st->max, st->mean);
    if (density_scale != 1.0)
        fprintf(r, "  scaled   densities x %.9g (--normalize, --export-scale)\n", density_scale);
    fprintf(r, "  bricks   %llu of %llu stored\n", (unsigned long long)st->bricks,
           (unsigned long long)st->bricks_total);
    fprintf(r, "  gen      %.3f s, %d threads, %.1f M evaluations/s, kernel %s%s\n", st->seconds,
           st->threads, st->seconds > 0 ? (double)st->evaluations / st->seconds / 1e6 : 0.0,
           k->reference ? "reference" : svo_noise_kernel_name((svo_noise_kernel)st->kernel),
           k->reference || k->no_early_exit ? "" : " (early exit)");
    fprintf(r, "  write    %.3f s\n", write_seconds);
}

/* A grid past the format's axis limit: refused up front, with what it could need (every
 * voxel stored as a float, the worst case of a volume with no empty space). */
static int too_big(const char *opt, long x, long y, long z)
{
    double bytes = (double)x * (double)y * (double)z * 4.0;
    return svo_tool_usage_error(TOOL,
                                "%s: %ld x %ld x %ld: at most %d voxels are allowed along an "
                                "axis (the formats' limit); such a grid could need %.3g bytes "
                                "(%.3g GiB)",
                                opt, x, y, z, SVO_MAX_DIM, bytes, bytes / 1073741824.0);
}

/* n lengths "X[,Y,Z]" that are all integers >= 1 with one past the axis limit: these get
 * too_big's message (what such a grid would need); any other bad value gets the parser's,
 * which quotes the range 1..SVO_MAX_DIM. */
static int past_axis_limit(const char *s, int n, long v[3])
{
    int over = 0;
    for (int a = 0; a < n; a++) {
        char *end = NULL;
        errno = 0;
        v[a] = strtol(s, &end, 10);
        if (end == s || errno == ERANGE || v[a] < 1)
            return 0;
        over |= v[a] > SVO_MAX_DIM;
        if (*end != (a + 1 < n ? ',' : 0))
            return 0;
        s = end + 1;
    }
    return over;
}

/* Applies --export-scale/--normalize to vol; *applied gets the factor (1 when none). A
 * factor the densities cannot take (overflow, underflow) is a usage error naming the
 * option: SVO_EXIT_USAGE, the volume unchanged. */
static int apply_export_scale(const export_scale *ex, svo_volume *vol, double *applied)
{
    *applied = 1.0;
    if (!ex->normalize && ex->scale == 0.0)
        return SVO_EXIT_OK;
    svo_volume_stats st;
    svo_volume_stats_compute(vol, &st);
    if (!st.active_voxels)
        return SVO_EXIT_OK;
    double f = ex->normalize ? 1.0 / (double)st.max : ex->scale;
    svo_error err = {0};
    if (svo_volume_scale(vol, f, &err) != SVO_OK) {
        if (ex->normalize)
            return svo_tool_usage_error(TOOL, "--normalize: %s", err.message);
        return svo_tool_usage_error(TOOL, "--export-scale: %s", err.message);
    }
    *applied = f;
    return SVO_EXIT_OK;
}

/* Writes vol to out, recording the density scale in a .vdb; on failure prints the error
 * naming out and frees vol. */
static int write_output(const char *out, svo_volume *vol, double density_scale, double *seconds)
{
    svo_tool_output_options oopt = {0};
    oopt.density_scale = density_scale != 1.0 ? density_scale : 0.0;
    svo_error err = {0};
    double t = svo_tool_now();
    svo_status s = svo_tool_volume_write(out, vol, &oopt, &err);
    *seconds = svo_tool_now() - t;
    if (s == SVO_OK)
        return SVO_EXIT_OK;
    svo_volume_free(vol);
    if (strstr(err.message, out))
        fprintf(stderr, TOOL ": %s\n", err.message);
    else
        fprintf(stderr, TOOL ": %s: %s\n", out, err.message);
    return SVO_EXIT_FAIL;
}

/* --export-scale/--normalize, then the write; vol is freed on failure. */
static int scale_and_write(const char *out, const export_scale *ex, svo_volume *vol,
                           double *density_scale, double *write_seconds)
{
    int rc = apply_export_scale(ex, vol, density_scale);
    if (rc != SVO_EXIT_OK) {
        svo_volume_free(vol);
        return rc;
    }
    return write_output(out, vol, *density_scale, write_seconds);
}

/* The report of an import: JSON (docs/json.md) or text. */
static void report_import(const char *in_path, const char *out, const svo_tool_input_report *rep,
                          const char *line, const svo_volume *vol, double read_seconds,
                          double write_seconds, double density_scale, int json)
{
    svo_volume_stats st;
    svo_volume_stats_compute(vol, &st);
    const double *m = vol->index_to_world;
    if (json) {
        svo_tool_json_begin(stdout, TOOL);
        printf(", \"input\": ");
        svo_tool_json_string(stdout, in_path);
        printf(", \"output\": ");
        svo_tool_json_string(stdout, out);
        svo_tool_input_report_json(stdout, rep);
        svo_tool_json_placement(stdout, vol->dims, vol->index_min, vol->index_to_world);
        printf(", \"bricks\": %zu, \"voxels\": %llu, \"active_voxels\": %llu, "
               "\"empty_voxels\": %llu, \"empty_fraction\": %.9f, \"min\": %.9g, \"max\": %.9g, "
               "\"mean\": %.17g, \"density_scale\": %.17g, \"read_seconds\": %.6f, "
               "\"write_seconds\": %.6f, \"peak_rss_bytes\": %llu}\n",
               vol->brick_count, (unsigned long long)st.voxels,
               (unsigned long long)st.active_voxels, (unsigned long long)(st.voxels - st.active_voxels),
               st.voxels ? (double)(st.voxels - st.active_voxels) / (double)st.voxels : 0.0, st.min,
               st.max, st.mean, density_scale, read_seconds, write_seconds,
               (unsigned long long)svo_tool_peak_rss());
    } else {
        FILE *r = strcmp(out, "-") == 0 ? stderr : stdout; /* -o -: stdout holds the file */
        fprintf(r, "%s -> %s\n", in_path, out);
        fprintf(r, "  import   %s\n", line);
        fprintf(r, "  grid     %d x %d x %d from index (%d, %d, %d)\n", vol->dims[0], vol->dims[1],
               vol->dims[2], vol->index_min[0], vol->index_min[1], vol->index_min[2]);
        fprintf(r, "  voxel    %g x %g x %g (transform rows [%g %g %g %g] [%g %g %g %g] [%g %g %g %g])\n",
               sqrt(m[0] * m[0] + m[4] * m[4] + m[8] * m[8]),
               sqrt(m[1] * m[1] + m[5] * m[5] + m[9] * m[9]),
               sqrt(m[2] * m[2] + m[6] * m[6] + m[10] * m[10]), m[0], m[1], m[2], m[3], m[4],
               m[5], m[6], m[7], m[8], m[9], m[10], m[11]);
        fprintf(r, "  active   %llu voxels in %zu bricks\n", (unsigned long long)st.active_voxels,
               vol->brick_count);
        fprintf(r, "  values   min %g, max %g, mean %g\n", st.min, st.max, st.mean);
        if (density_scale != 1.0)
            fprintf(r, "  scaled   densities x %.9g (--normalize, --export-scale)\n", density_scale);
        fprintf(r, "  read / write  %.3f s / %.3f s\n", read_seconds, write_seconds);
    }
}

/* --import: any volume file in, .svol or .vdb out; nothing is generated. */
static int convert(const char *in_path, svo_tool_input_options *in, const char *out,
                   const export_scale *ex, int json, int quiet)
{
    if (svo_tool_same_file(in_path, out))
        return svo_tool_usage_error(TOOL, "-o %s: the output would overwrite the input", out);
    /* A missing file gets the system's reason; a NanoVDB file the commands that would work
     * (printed here: they can be longer than an svo_error holds). */
    svo_error err = {0};
    svo_tool_file_kind kind;
    if (svo_tool_file_kind_of(in_path, &kind, &err) != SVO_OK) {
        fprintf(stderr, TOOL ": %s\n", err.message);
        return SVO_EXIT_FAIL;
    }
    if (kind == SVO_TOOL_FILE_NANOVDB) {
        char vdb[1024], then[2200], m[4096];
        svo_tool_with_extension(in_path, ".vdb", vdb, sizeof vdb);
        snprintf(then, sizeof then, TOOL " --import %s -o %s", vdb, out);
        fprintf(stderr, TOOL ": %s\n", svo_tool_nanovdb_message(in_path, then, m, sizeof m));
        return SVO_EXIT_FAIL;
    }
    svo_tool_progress bar;
    svo_tool_progress_init(&bar, "import", quiet || json);
    in->progress = svo_tool_progress_cb;
    in->user = &bar;
    svo_volume vol = {0};
    char line[512];
    double t0 = svo_tool_now();
    svo_tool_input_report rep;
    svo_status s = svo_tool_volume_read_report(in_path, in, &vol, &rep, line, sizeof line, &err);
    svo_tool_progress_done(&bar);
    if (s != SVO_OK) {
        fprintf(stderr, TOOL ": %s\n", err.message);
        return s == SVO_ERR_ARG ? SVO_EXIT_USAGE : SVO_EXIT_FAIL;
    }
    double t1 = svo_tool_now(), density_scale, write_seconds;
    int rc = scale_and_write(out, ex, &vol, &density_scale, &write_seconds);
    if (rc != SVO_EXIT_OK)
        return rc;
    if (json || !quiet)
        report_import(in_path, out, &rep, line, &vol, t1 - t0, write_seconds, density_scale, json);
    svo_volume_free(&vol);
    return SVO_EXIT_OK;
}

/* What the command line asked for. */
typedef struct gen_args {
    svo_gen_options opt;
    svo_gen_knobs knobs;        /* --reference, --kernel, --no-early-exit */
    const char *out;
    const char *import;
    svo_tool_input_options in;  /* the --import options */
    export_scale ex;
    int json, quiet, have_res, have_dims;
    const char *noise_opt;      /* the first noise option given: not allowed with --import */
} gen_args;

/* parse_*: PARSE_NEXT to go on, else the exit status. */
#define PARSE_NEXT (-1)
#define PARSE_NOT_NOISE (-2)

static int parse_threshold(const char *arg, svo_gen_options *opt)
{
    /* A negative number gets its own message: why it is refused. */
    char *end = NULL;
    double neg = strtod(arg, &end);
    if (end != arg && *end == 0 && neg < 0.0)
        return svo_tool_usage_error(TOOL,
                                    "--threshold: %g is negative; volumes hold densities "
                                    ">= 0, so the threshold must be >= 0",
                                    neg);
    if (!svo_tool_parse_double(TOOL, "--threshold", arg, 0.0, 1e30, &opt->threshold))
        return SVO_EXIT_USAGE;
    opt->threshold_set = 1; /* --threshold 0 is 0, not the default */
    return PARSE_NEXT;
}

static int parse_kernel(const char *arg, svo_gen_knobs *knobs)
{
    svo_noise_kernel k;
    if (!svo_noise_kernel_parse(arg, &k))
        return svo_tool_usage_error(TOOL,
                                    "--kernel: '%s' is unknown (allowed: auto, avx512, "
                                    "avx2, scalar)",
                                    arg);
    knobs->kernel = (int)k;
    return PARSE_NEXT;
}

/* The noise options and --threads; PARSE_NOT_NOISE for any other. */
static int parse_noise(int c, const char *arg, gen_args *a)
{
    svo_gen_options *opt = &a->opt;
    long l, l3[3];
    double d, d3[3];
    switch (c) {
    case OPT_RES:
        if (past_axis_limit(arg, 1, l3))
            return too_big("--res", l3[0], l3[0], l3[0]);
        if (!svo_tool_parse_long(TOOL, "--res", arg, 1, SVO_MAX_DIM, &l))
            return SVO_EXIT_USAGE;
        opt->dims[0] = opt->dims[1] = opt->dims[2] = (int32_t)l;
        a->have_res = 1;
        return PARSE_NEXT;
    case OPT_DIMS:
        if (past_axis_limit(arg, 3, l3))
            return too_big("--dims", l3[0], l3[1], l3[2]);
        if (!svo_tool_parse_long3(TOOL, "--dims", arg, 1, SVO_MAX_DIM, 0, l3))
            return SVO_EXIT_USAGE;
        for (int i = 0; i < 3; i++)
            opt->dims[i] = (int32_t)l3[i];
        a->have_dims = 1;
        return PARSE_NEXT;
    case OPT_OCTAVES:
        if (!svo_tool_parse_long(TOOL, "--octaves", arg, 1, SVO_NOISE_MAX_OCTAVES, &l))
            return SVO_EXIT_USAGE;
        opt->octaves = (int)l;
        return PARSE_NEXT;
    case OPT_PERSISTENCE:
        if (!svo_tool_parse_double(TOOL, "--persistence", arg, 1e-6, 1e6, &d))
            return SVO_EXIT_USAGE;
        opt->persistence = d;
        return PARSE_NEXT;
    case OPT_SCALE:
        if (!svo_tool_parse_double(TOOL, "--scale", arg, 1e-12, 1e6, &d))
            return SVO_EXIT_USAGE;
        opt->scale = d;
        return PARSE_NEXT;
    case OPT_LOW:
        if (!svo_tool_parse_double(TOOL, "--low", arg, -1e30, 1e30, &opt->low))
            return SVO_EXIT_USAGE;
        return PARSE_NEXT;
    case OPT_HIGH:
        if (!svo_tool_parse_double(TOOL, "--high", arg, -1e30, 1e30, &opt->high))
            return SVO_EXIT_USAGE;
        return PARSE_NEXT;
    case OPT_THRESHOLD:
        return parse_threshold(arg, opt);
    case OPT_OFFSET:
        if (!svo_tool_parse_double3(TOOL, "--offset", arg, -1e9, 1e9, 0, opt->offset))
            return SVO_EXIT_USAGE;
        return PARSE_NEXT;
    case OPT_SEED:
        if (!svo_tool_parse_long(TOOL, "--seed", arg, 0, 0x7fffffffL, &l))
            return SVO_EXIT_USAGE;
        opt->seed = (uint64_t)l;
        return PARSE_NEXT;
    case OPT_VOXEL_SIZE:
        if (!svo_tool_parse_double3(TOOL, "--voxel-size", arg, 1e-30, 1e30, 1, d3))
            return SVO_EXIT_USAGE;
        memcpy(opt->voxel_size, d3, sizeof d3);
        return PARSE_NEXT;
    case OPT_THREADS:
        if (!svo_tool_parse_long(TOOL, "--threads", arg, 1, 1024, &l))
            return SVO_EXIT_USAGE;
        opt->threads = (int)l;
        return PARSE_NEXT;
    case OPT_REFERENCE:
        a->knobs.reference = 1;
        return PARSE_NEXT;
    case OPT_KERNEL:
        return parse_kernel(arg, &a->knobs);
    case OPT_NO_EARLY_EXIT:
        a->knobs.no_early_exit = 1;
        return PARSE_NEXT;
    default:
        return PARSE_NOT_NOISE;
    }
}

/* Every option that is not a noise option (parse_noise). */
static int parse_other(int c, const char *arg, char **argv, gen_args *a)
{
    switch (c) {
    case 'o':
        a->out = arg;
        return PARSE_NEXT;
    case OPT_JSON:
        a->json = 1;
        return PARSE_NEXT;
    case OPT_IMPORT:
        a->import = arg;
        return PARSE_NEXT;
    case OPT_GRID:
        a->in.grid = arg;
        return PARSE_NEXT;
    case OPT_LEVEL_SET_TO_FOG:
        a->in.level_set_to_fog = 1;
        return PARSE_NEXT;
    case OPT_FIX_NONFINITE:
        a->in.fix_nonfinite = 1;
        return PARSE_NEXT;
    case OPT_NO_SANDBOX:
        a->in.no_sandbox = 1;
        return PARSE_NEXT;
    case OPT_EXPORT_SCALE:
        if (!svo_tool_parse_double(TOOL, "--export-scale", arg, 1e-30, 1e30, &a->ex.scale))
            return SVO_EXIT_USAGE;
        return PARSE_NEXT;
    case OPT_NORMALIZE:
        a->ex.normalize = 1;
        return PARSE_NEXT;
    case OPT_MAX_MEMORY:
        if (!svo_tool_parse_max_memory(TOOL, arg, &a->in.max_memory))
            return SVO_EXIT_USAGE;
        return PARSE_NEXT;
    case 'q':
        a->quiet = 1;
        return PARSE_NEXT;
    case 'h':
        usage(stdout);
        return SVO_EXIT_OK;
    case OPT_VERSION:
        svo_tool_print_version(TOOL, svo_tool_volume_vdb_version());
        return SVO_EXIT_OK;
    case ':':
        if (optopt > 0 && optopt < 256)
            return svo_tool_usage_error(TOOL, "option -%c needs a value", optopt);
        return svo_tool_usage_error(TOOL, "option '%s' needs a value", argv[optind - 1]);
    default:
        if (optopt > 0 && optopt < 256)
            return svo_tool_usage_error(TOOL, "option -%c is unknown", optopt);
        return svo_tool_usage_error(TOOL, "option '%s' is unknown", argv[optind - 1]);
    }
}

/* The command line into *a, with the checks that need all of it but not the mode. */
static int parse_args(int argc, char **argv, gen_args *a)
{
    static const struct option longopts[] = {
        {"res", required_argument, NULL, OPT_RES},
        {"dims", required_argument, NULL, OPT_DIMS},
        {"octaves", required_argument, NULL, OPT_OCTAVES},
        {"persistence", required_argument, NULL, OPT_PERSISTENCE},
        {"scale", required_argument, NULL, OPT_SCALE},
        {"low", required_argument, NULL, OPT_LOW},
        {"high", required_argument, NULL, OPT_HIGH},
        {"threshold", required_argument, NULL, OPT_THRESHOLD},
        {"offset", required_argument, NULL, OPT_OFFSET},
        {"seed", required_argument, NULL, OPT_SEED},
        {"voxel-size", required_argument, NULL, OPT_VOXEL_SIZE},
        {"threads", required_argument, NULL, OPT_THREADS},
        {"output", required_argument, NULL, 'o'},
        {"reference", no_argument, NULL, OPT_REFERENCE},
        {"json", no_argument, NULL, OPT_JSON},
        {"kernel", required_argument, NULL, OPT_KERNEL},
        {"no-early-exit", no_argument, NULL, OPT_NO_EARLY_EXIT},
        {"import", required_argument, NULL, OPT_IMPORT},
        {"grid", required_argument, NULL, OPT_GRID},
        {"level-set-to-fog", no_argument, NULL, OPT_LEVEL_SET_TO_FOG},
        {"fix-nonfinite", no_argument, NULL, OPT_FIX_NONFINITE},
        {"no-sandbox", no_argument, NULL, OPT_NO_SANDBOX},
        {"export-scale", required_argument, NULL, OPT_EXPORT_SCALE},
        {"normalize", no_argument, NULL, OPT_NORMALIZE},
        {"max-memory", required_argument, NULL, OPT_MAX_MEMORY},
        {"quiet", no_argument, NULL, 'q'},
        {"help", no_argument, NULL, 'h'},
        {"version", no_argument, NULL, OPT_VERSION},
        {NULL, 0, NULL, 0}};

    memset(a, 0, sizeof *a);
    /* Zero is the library's default for the rest; --low or --high alone keeps the other's. */
    a->opt.low = SVO_GEN_DEFAULT_LOW;
    a->opt.high = SVO_GEN_DEFAULT_HIGH;
    opterr = 0;
    int c;
    int li = -1;
    while ((c = getopt_long(argc, argv, ":o:qh", longopts, &li)) != -1) {
        if (li >= 0 && !a->noise_opt && c >= OPT_RES && c <= OPT_NO_EARLY_EXIT &&
            c != OPT_THREADS && c != OPT_JSON)
            a->noise_opt = longopts[li].name;
        li = -1;
        int rc = parse_noise(c, optarg, a);
        if (rc == PARSE_NOT_NOISE)
            rc = parse_other(c, optarg, argv, a);
        if (rc != PARSE_NEXT)
            return rc;
    }
    if (optind < argc)
        return svo_tool_usage_error(TOOL, "unexpected argument '%s'", argv[optind]);
    /* Checked here: the library reads low = high = 0 as "the defaults". */
    if (!(a->opt.low < a->opt.high))
        return svo_tool_usage_error(TOOL, "--low %g must be below --high %g", a->opt.low,
                                    a->opt.high);
    if (a->json && a->out && strcmp(a->out, "-") == 0)
        return svo_tool_usage_error(TOOL, "--json: not allowed with -o - (both write to standard "
                                          "output)");
    if (a->ex.normalize && a->ex.scale != 0.0)
        return svo_tool_usage_error(TOOL, "--normalize and --export-scale: give only one");
    if (!a->out)
        return svo_tool_usage_error(TOOL, "-o OUT is required");
    if (!svo_tool_volume_can_write(a->out))
        return svo_tool_usage_error(TOOL, "-o: '%s' has an unsupported extension (supported: %s)",
                                    a->out, svo_tool_volume_outputs());
    return PARSE_NEXT;
}

/* The noise path: generate, scale, write, report. */
static int generate(gen_args *a)
{
    const char *out = a->out;
    if (a->in.grid || a->in.level_set_to_fog || a->in.fix_nonfinite)
        return svo_tool_usage_error(TOOL, "--grid, --level-set-to-fog and --fix-nonfinite need "
                                          "--import");
    if (a->in.no_sandbox || a->in.max_memory)
        return svo_tool_usage_error(TOOL, "--no-sandbox and --max-memory need --import");
    if (a->have_res && a->have_dims)
        return svo_tool_usage_error(TOOL, "--res and --dims: give only one");
    if (!a->have_res && !a->have_dims)
        return svo_tool_usage_error(TOOL, "--res N or --dims X,Y,Z (or --import FILE) is required");

    /* Options the parsers cannot check alone (low < high, the lattice's reach). */
    svo_error err = {0};
    svo_gen_options resolved;
    svo_gen_knobs knobs;
    if (svo_gen_options_resolve_knobs(&a->opt, &a->knobs, &resolved, &knobs, &err) != SVO_OK)
        return svo_tool_usage_error(TOOL, "%s", err.message);

    svo_tool_progress bar;
    svo_tool_progress_init(&bar, "gen", a->quiet || a->json);
    resolved.progress = svo_tool_progress_cb;
    resolved.user = &bar;
    svo_volume vol = {0};
    svo_gen_stats st;
    svo_status s = svo_gen_volume_knobs(&resolved, &knobs, &vol, &st, &err);
    svo_tool_progress_done(&bar);
    if (s != SVO_OK) {
        fprintf(stderr, TOOL ": %s: %s\n", out, err.message);
        return s == SVO_ERR_LIMIT || s == SVO_ERR_ARG ? SVO_EXIT_USAGE : SVO_EXIT_FAIL;
    }

    double density_scale, write_seconds;
    int rc = scale_and_write(out, &a->ex, &vol, &density_scale, &write_seconds);
    if (rc != SVO_EXIT_OK)
        return rc;
    /* The report gives the densities as written. */
    st.min = (float)((double)st.min * density_scale);
    st.max = (float)((double)st.max * density_scale);
    st.mean *= density_scale;
    if (a->json)
        report_json(&resolved, &knobs, &st, &vol, out, density_scale, write_seconds);
    else if (!a->quiet)
        report_text(&resolved, &knobs, &st, out, density_scale, write_seconds);
    svo_volume_free(&vol);
    return SVO_EXIT_OK;
}

int main(int argc, char **argv)
{
    gen_args a;
    int rc = parse_args(argc, argv, &a);
    if (rc != PARSE_NEXT)
        return rc;
    if (a.import) {
        if (a.noise_opt)
            return svo_tool_usage_error(TOOL, "--%s: a noise option, not allowed with --import",
                                        a.noise_opt);
        a.in.tool = TOOL;
        return convert(a.import, &a.in, a.out, &a.ex, a.json, a.quiet);
    }
    return generate(&a);
}
