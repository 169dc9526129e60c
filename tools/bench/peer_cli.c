/* peer_cli.c - the benchmark peers' command line and output files (see svo_nanovdb.h): the
 * tools' option parsers (tools/common/tool_util.h) and svo-view's writers
 * (runtime/view_output.h), so that a peer reads and writes exactly what svo-view does. */
#include "svo_nanovdb.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tool_util.h"

static const char peer_usage[] =
    "Usage: %s FILE.vdb --eye X,Y,Z --target X,Y,Z [options]\n"
    "A benchmark peer of svo-view --volume-only: per-pixel optical depth of the primary\n"
    "rays through a float grid (NanoVDB, converted from OpenVDB), timed per frame.\n"
    "  --fov DEG              vertical field of view (default 45), svo-view's pinhole\n"
    "  --size WxH             image size (default 512x384)\n"
    "  --sigma-scale S        tau = S * sum(density * length) (default 1)\n"
    "  --tau-stop T           a ray stops once tau > T (default ln 1000, svo-view's)\n"
    "  --no-ray-stop          integrate every ray to its end (--tau-stop 0)\n"
    "  --threads N            CPU threads (default 2)\n"
    "  --frames N             timed frames after 1 warm-up (default 3)\n"
    "  --grid NAME            the grid (default: density, else the first float grid)\n"
    "  --optical-depth F.pfm  per-pixel tau as svo-view writes it\n"
    "  --stats F.json         frame ms median/min/max as svo-view --stats writes it\n"
    "%s";

/* The options that take a value; the only ones parse_value applies. */
static const char *const valued[] = {"--eye", "--target", "--fov", "--size", "--sigma-scale",
                                     "--tau-stop", "--threads", "--frames", "--grid",
                                     "--optical-depth", "--stats", "--pnanovdb"};

static int is_valued(const char *a)
{
    for (size_t k = 0; k < sizeof valued / sizeof *valued; k++)
        if (strcmp(a, valued[k]) == 0)
            return 1;
    return 0;
}

/* An int option through svo_tool_parse_long. */
static int parse_int(const char *tool, const char *opt, const char *val, long lo, long hi,
                     int *out)
{
    long l;
    if (!svo_tool_parse_long(tool, opt, val, lo, hi, &l))
        return 0;
    *out = (int)l;
    return 1;
}

/* "WxH", each 1..16384. */
static int parse_size(const char *tool, const char *val, svo_peer_camera *c)
{
    int w = 0, h = 0;
    if (!svo_tool_parse_wxh(val, &w, &h)) {
        fprintf(stderr, "%s: --size: '%s' is not allowed (see --help)\n", tool, val);
        return 0;
    }
    c->width = w;
    c->height = h;
    return 1;
}

/* Applies valued option a's value to o; 0 (the parser said why) when it is not allowed.
 * The ranges are the old peers' own: any finite eye, any positive sigma. */
static int parse_value(const char *tool, const char *a, const char *val, svo_peer_args *o)
{
    if (!strcmp(a, "--eye"))
        return svo_tool_parse_double3(tool, a, val, -DBL_MAX, DBL_MAX, 0, o->camera.eye);
    if (!strcmp(a, "--target"))
        return svo_tool_parse_double3(tool, a, val, -DBL_MAX, DBL_MAX, 0, o->camera.target);
    if (!strcmp(a, "--fov"))
        return svo_tool_parse_double(tool, a, val, 0.001, 179.0, &o->camera.fov_deg);
    if (!strcmp(a, "--size"))
        return parse_size(tool, val, &o->camera);
    if (!strcmp(a, "--sigma-scale"))
        return svo_tool_parse_double(tool, a, val, DBL_TRUE_MIN, DBL_MAX, &o->render.sigma_scale);
    if (!strcmp(a, "--tau-stop"))
        return svo_tool_parse_double(tool, a, val, 0.0, DBL_MAX, &o->render.tau_stop);
    if (!strcmp(a, "--threads"))
        return parse_int(tool, a, val, 1, 256, &o->render.threads);
    if (!strcmp(a, "--frames"))
        return parse_int(tool, a, val, 1, 100000, &o->frames);
    if (!strcmp(a, "--grid"))
        o->grid = val;
    else if (!strcmp(a, "--optical-depth"))
        o->optical_depth = val;
    else if (!strcmp(a, "--stats"))
        o->stats = val;
    else
        o->shader_header = val; /* --pnanovdb */
    return 1;
}

int svo_peer_parse_args(const char *tool, const char *usage_extra, int argc, char **argv,
                        svo_peer_args *o)
{
    memset(o, 0, sizeof *o);
    o->tool = tool;
    o->camera.fov_deg = 45.0;
    o->camera.width = 512;
    o->camera.height = 384;
    o->render.sigma_scale = 1.0;
    o->render.tau_stop = log(1000.0);
    o->render.threads = 2;
    o->frames = 3;
    int have_eye = 0, have_target = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (is_valued(a)) {
            if (i + 1 >= argc) {
                fprintf(stderr, "%s: %s needs a value\n", tool, a);
                return SVO_EXIT_USAGE;
            }
            if (!parse_value(tool, a, argv[++i], o))
                return SVO_EXIT_USAGE;
            have_eye |= !strcmp(a, "--eye");
            have_target |= !strcmp(a, "--target");
        } else if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            printf(peer_usage, tool, usage_extra ? usage_extra : "");
            return SVO_EXIT_OK;
        } else if (!strcmp(a, "--no-ray-stop")) {
            o->render.tau_stop = 0.0;
        } else if (a[0] == '-' || o->path) {
            fprintf(stderr, "%s: '%s' is not allowed here (see --help)\n", tool, a);
            return SVO_EXIT_USAGE;
        } else {
            o->path = a;
        }
    }
    if (!o->path || !have_eye || !have_target) {
        fprintf(stderr, "%s: FILE.vdb, --eye and --target are needed (see --help)\n", tool);
        return SVO_EXIT_USAGE;
    }
    return -1;
}

svo_status svo_peer_write_outputs(const svo_peer_args *a, const svo_nanovdb_info *info,
                                  const char *device, const svo_view_frame *f,
                                  const double *frame_ms, svo_error *err)
{
    if (a->optical_depth) {
        svo_status s = svo_view_write_pfm(a->optical_depth, f, err);
        if (s != SVO_OK)
            return s;
    }
    if (!a->stats)
        return SVO_OK;
    svo_view_stats st;
    memset(&st, 0, sizeof st);
    st.tool = a->tool;
    st.version = svo_tool_version();
    st.input = a->path;
    for (int k = 0; k < 3; k++) {
        st.dims[k] = info->bbox_max[k] - info->bbox_min[k] + 1;
        st.eye[k] = a->camera.eye[k];
        st.target[k] = a->camera.target[k];
    }
    st.device = device;
    st.sigma_scale = a->render.sigma_scale;
    st.volume_only = 1;
    st.ray_stop = a->render.tau_stop > 0.0;
    st.fov_degrees = a->camera.fov_deg;
    st.world_units = 1; /* the peers' rays are in the grid's world space */
    st.width = f->width;
    st.height = f->height;
    st.warmup_frames = 1;
    st.frames = a->frames;
    st.frame_ms = frame_ms;
    st.optical_depth = a->optical_depth;
    st.stats = a->stats;
    st.peak_rss_bytes = svo_tool_peak_rss();
    return svo_view_write_stats(a->stats, &st, f, err);
}
