/* svo-view: renders a .svo file's smoke over a platform, lit (docs/lighting.md) or as the
 * thesis drew it, in a window or headless.
 * Options and the environment are read here; everything else lives in the runtime library
 * (view_app.h, and view_internal.h for the test hooks). */
#include <getopt.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "svo_shared.h"
#include "tool_util.h"
#include "view_internal.h"
#include "view_output.h"
#include "view_scene.h"

_Static_assert(SVO_VIEW_JSON_SCHEMA == SVO_TOOL_JSON_SCHEMA, "svo-view's --json schema is the tools' one");

static const char *const tool = "svo-view";

/* Largest image --size accepts: 8192x8192 pixels, a 1.25 GiB frame. */
#define MAX_PIXELS (8192ull * 8192ull)

static void usage(FILE *f)
{
    fprintf(f,
"Usage: svo-view [OPTIONS] FILE.svo\n"
"Renders the smoke of a packed octree, lit by a light and shadowed by itself, over a lit\n"
"platform: in a window (OpenGL 4.3), or with --headless through EGL without a display,\n"
"writing images and statistics.\n"
"\n"
"Rendering:\n"
"  --mode octree|texture    traverse the packed octree (default) or march a 3D texture\n"
"  --traversal lattice|revelles|hdda  octree traversal: Revelles's ray order with t-values\n"
"                           from the voxel lattice and empty children skipped by occupancy\n"
"                           masks (default, the fastest); Revelles et al. 2000 as published;\n"
"                           or a hierarchical DDA with ancestor pops (shaders/svo_traverse_*.h)\n"
"  --composite beer|thesis  absorb's opacity: 1-exp(-tau) (default) or the thesis's\n"
"                           min(1, tau)\n"
"  --sigma-scale S          tau = S * sum(density * length); default 2 / (mean non-empty\n"
"                           density * V): tau 2 across the box in average smoke\n"
"  --step S                 texture mode's march step in scene units (default 0.1)\n"
"  --filter nearest|linear  texture filtering (default nearest)\n"
"  --half                   R16F texture instead of R32F\n"
"  --shadows cache|ray|off  T_light from a cache computed per leaf of the octree (or per\n"
"                           texel of a second 3D texture) when the light or sigma changes\n"
"                           (the default with scatter), by a shadow ray from each\n"
"                           segment (absorb's default; the accuracy anchor: one\n"
"                           per optical depth 1/32 of a thick segment, up to 64), or\n"
"                           1 (no shadows: the platform and the smoke lit as if no smoke)\n"
"  --no-shadows             the same as --shadows off\n"
"  --shadow-depth D         the octree's cache at level D, 1..the tree's depth: every leaf\n"
"                           below a node of level D takes the node's value (cheaper to\n"
"                           rebuild, coarser); default: the deepest level with at most\n"
"                           2.5 points a pixel of the image (at least 2^18; a shadow ray a\n"
"                           point), the tree's depth for small trees\n"
"  --shadow-step S          texture mode's shadow-ray step in scene units (default 2 x\n"
"                           --step)\n"
"  --volume-only            only the smoke over the background: no platform, no sphere\n"
"                           tracing (absorb: no shadow rays either, a plain volume\n"
"                           renderer's work; scatter keeps the smoke's own shadows)\n"
"  --lod F                  level of detail: a node smaller than F pixels' footprint is\n"
"                           integrated whole at its mean density (octree mode, lattice\n"
"                           traversal; default 0: exact; docs/accuracy.md)\n"
"  --no-ray-stop            rays integrate the whole volume instead of stopping at\n"
"                           opacity 0.999 (exact optical depth everywhere; benchmarks)\n"
"  --cpu                    render on the CPU (the same shader code compiled as C)\n"
"  --gpu                    fail instead of falling back to --cpu when OpenGL is missing\n"
"  --threads N              CPU threads, 0..256 (default 0: one per core)\n"
"\n"
"Scene (the volume's box, longest edge V, centred at (0, V/8 + height/2, 0), over a\n"
"platform whose top is the smoke's lowest point; see docs/viewer.md):\n"
"  --up AXIS                the volume's axis that points up: +y (default), +z (Blender\n"
"                           caches), +x, -y, -z or -x\n"
"  --volume-size V          the box's longest edge in scene units (default 8)\n"
"  --world-units            keep the file's own world box (scene = world)\n"
"  --eye X,Y,Z              camera position (default: a three-quarter view framing the\n"
"                           smoke's non-empty voxels)\n"
"  --target X,Y,Z           look-at point (default: the smoke's middle); the camera's up\n"
"                           is the scene's +y\n"
"  --fov DEG                vertical field of view, 0.001..179 (default 45)\n"
"  --light X,Y,Z            point light position\n"
"  --light-dir X,Y,Z        a directional light instead: the direction from the scene\n"
"                           toward it (not with --light)\n"
"  --background R,G,B       what lies behind everything, each 0..1e30 (default\n"
"                           0.18,0.22,0.30)\n"
"\n"
"Lighting (docs/lighting.md: single scattering, no emission, per channel):\n"
"  --lighting scatter|absorb  scatter (default): each segment of a ray (a leaf, or a\n"
"                           texture step) adds T_cam (1 - exp(-sigma_t l)) A (p light\n"
"                           T_light + ambient); absorb: the thesis's constant-colour smoke\n"
"  --albedo A               scatter: sigma_s / sigma_t, 0..1 (default 0.9)\n"
"  --light-color R,G,B      scatter: the light, each 0..1e30 (default 1,1,1)\n"
"  --phase-g G              scatter: the Henyey-Greenstein phase's g, -0.99..0.99\n"
"                           (default 0: isotropic, p = 1; > 0: forward, a glow toward\n"
"                           the light)\n"
"  --ambient R,G,B          scatter: an unshadowed sky term, each 0..1e30 (default\n"
"                           0.15,0.15,0.15)\n"
"\n"
"Output:\n"
"  --headless               no window: render and write the files below (at least one\n"
"                           of --screenshot, --optical-depth, --radiance, --stats, --json\n"
"                           is required)\n"
"  --size WxH               image size (default 640x480 headless, 1024x768 window)\n"
"  --frames N               frames to render (default 1; after 1 warm-up with --stats\n"
"                           or --json)\n"
"  --screenshot FILE.png    the image (in a window: where the P key saves)\n"
"  --optical-depth FILE.pfm per-pixel tau of the primary ray (PFM \"Pf\", little-endian,\n"
"                           rows bottom to top as the PFM standard has them)\n"
"  --radiance FILE.pfm      per-pixel linear RGB before the PNG's encoding (PFM \"PF\",\n"
"                           laid out the same; the PNG is each channel clamped to 0..1,\n"
"                           times 255, + 0.5, truncated)\n"
"  --stats FILE.json        the report (docs/json.md): what was rendered, how (mode,\n"
"                           camera, placement), frame ms median/min/max, nodes visited\n"
"                           and samples per pixel, the files written\n"
"  --json                   the same report on standard output\n"
"  --tile N                 GPU dispatch tile edge in pixels (default 128)\n"
"  -h, --help               this text\n"
"  --version                the version\n"
"Output names end in their format's extension, in any case (--screenshot o.jpg is\n"
"refused); - (stdout; not a terminal for the binary ones), a device or a FIFO\n"
"(/dev/..., an existing file that is not a regular one) is written as it is.\n"
"\n"
"Window keys: drag orbit, wheel zoom, arrows/PageUp/PageDown light, M mode, T traversal,\n"
"F filter, C composite, L lighting, H shadows (ray, cache, off), D level of detail (--lod\n"
"on and off; F from --lod, else 1), -/= step, ,/. sigma, U up axis, R reset, P screenshot,\n"
"Q quit.\n"
"\n"
"Environment:\n"
"  SVO_VIEW_EGL=device|surfaceless|default\n"
"                           --headless: try only that EGL platform (default: each in turn)\n"
"  SVO_VIEW_LIMIT_SSBO=BYTES, SVO_VIEW_LIMIT_3D_TEXTURE=N\n"
"                           act as if the GL's SSBO size and 3D texture edge limits were\n"
"                           that low (tests reach the \"too large for this GL\" refusals)\n"
"  SVO_VIEW_KEYS=P,RIGHT,P,Q  the window: these keys (GLFW names, or SIZE=WxH to resize it),\n"
"                           one per finished frame, then quit (tests drive the window with it)\n"
"\n"
"FILE must be a packed octree: pack a volume (.svol) or an OpenVDB file (.vdb) first\n"
"with svo-pack IN -o FILE.svo.\n"
"\n" SVO_TOOL_EXIT_HELP);
}

static void print_note(const char *message, void *user)
{
    (void)user;
    fprintf(stderr, "%s: %s\n", tool, message);
}

enum {
    OPT_HEADLESS = 256, OPT_CPU, OPT_GPU, OPT_SIZE, OPT_VOLUME_SIZE, OPT_WORLD_UNITS, OPT_UP, OPT_MODE,
    OPT_TRAVERSAL, OPT_COMPOSITE, OPT_SIGMA, OPT_STEP, OPT_FILTER, OPT_HALF, OPT_EYE,
    OPT_TARGET, OPT_LIGHT, OPT_FOV, OPT_FRAMES, OPT_THREADS, OPT_NO_SHADOWS, OPT_VOLUME_ONLY, OPT_NO_RAY_STOP, OPT_TILE,
    OPT_SCREENSHOT, OPT_OPTICAL_DEPTH, OPT_STATS, OPT_JSON, OPT_HELP, OPT_VERSION,
    OPT_LIGHTING, OPT_ALBEDO, OPT_LIGHT_DIR, OPT_LIGHT_COLOR, OPT_PHASE_G, OPT_AMBIENT,
    OPT_BACKGROUND, OPT_RADIANCE, OPT_SHADOWS, OPT_SHADOW_STEP, OPT_SHADOW_DEPTH, OPT_LOD
};

static const struct option longopts[] = {
    {"headless", no_argument, 0, OPT_HEADLESS},
    {"cpu", no_argument, 0, OPT_CPU},
    {"gpu", no_argument, 0, OPT_GPU},
    {"size", required_argument, 0, OPT_SIZE},
    {"volume-size", required_argument, 0, OPT_VOLUME_SIZE},
    {"world-units", no_argument, 0, OPT_WORLD_UNITS},
    {"up", required_argument, 0, OPT_UP},
    {"mode", required_argument, 0, OPT_MODE},
    {"traversal", required_argument, 0, OPT_TRAVERSAL},
    {"composite", required_argument, 0, OPT_COMPOSITE},
    {"sigma-scale", required_argument, 0, OPT_SIGMA},
    {"step", required_argument, 0, OPT_STEP},
    {"filter", required_argument, 0, OPT_FILTER},
    {"half", no_argument, 0, OPT_HALF},
    {"eye", required_argument, 0, OPT_EYE},
    {"target", required_argument, 0, OPT_TARGET},
    {"light", required_argument, 0, OPT_LIGHT},
    {"fov", required_argument, 0, OPT_FOV},
    {"frames", required_argument, 0, OPT_FRAMES},
    {"threads", required_argument, 0, OPT_THREADS},
    {"no-shadows", no_argument, 0, OPT_NO_SHADOWS},
    {"volume-only", no_argument, 0, OPT_VOLUME_ONLY},
    {"no-ray-stop", no_argument, 0, OPT_NO_RAY_STOP},
    {"tile", required_argument, 0, OPT_TILE},
    {"screenshot", required_argument, 0, OPT_SCREENSHOT},
    {"optical-depth", required_argument, 0, OPT_OPTICAL_DEPTH},
    {"stats", required_argument, 0, OPT_STATS},
    {"json", no_argument, 0, OPT_JSON},
    {"help", no_argument, 0, OPT_HELP},
    {"version", no_argument, 0, OPT_VERSION},
    {"lighting", required_argument, 0, OPT_LIGHTING},
    {"albedo", required_argument, 0, OPT_ALBEDO},
    {"light-dir", required_argument, 0, OPT_LIGHT_DIR},
    {"light-color", required_argument, 0, OPT_LIGHT_COLOR},
    {"phase-g", required_argument, 0, OPT_PHASE_G},
    {"ambient", required_argument, 0, OPT_AMBIENT},
    {"background", required_argument, 0, OPT_BACKGROUND},
    {"radiance", required_argument, 0, OPT_RADIANCE},
    {"shadows", required_argument, 0, OPT_SHADOWS},
    {"shadow-step", required_argument, 0, OPT_SHADOW_STEP},
    {"shadow-depth", required_argument, 0, OPT_SHADOW_DEPTH},
    {"lod", required_argument, 0, OPT_LOD},
    {0, 0, 0, 0}};

/* What the parse_* functions return besides an exit code: the option was taken, or it is
 * not one of theirs. */
enum { ARG_TAKEN = -1, ARG_OTHER = -2 };

/* The scene's options: placement and camera. */
static int parse_scene_option(int c, const char *arg, svo_view_options *o, int *volume_size_set)
{
    switch (c) {
    case OPT_VOLUME_SIZE:
        if (!svo_tool_parse_double(tool, "--volume-size", arg, 1e-6, 1e9, &o->volume_size))
            return SVO_EXIT_USAGE;
        *volume_size_set = 1;
        return ARG_TAKEN;
    case OPT_WORLD_UNITS: o->world_units = 1; return ARG_TAKEN;
    case OPT_UP:
        o->up = svo_view_up_parse(arg);
        if (o->up < 0)
            return svo_tool_usage_error(tool, "--up: '%s' is not allowed (allowed: +x, -x, +y, -y, +z, -z)",
                                        arg);
        return ARG_TAKEN;
    case OPT_EYE:
        if (!svo_tool_parse_double3(tool, "--eye", arg, -1e9, 1e9, 0, o->eye))
            return SVO_EXIT_USAGE;
        o->has_eye = 1;
        return ARG_TAKEN;
    case OPT_TARGET:
        if (!svo_tool_parse_double3(tool, "--target", arg, -1e9, 1e9, 0, o->target))
            return SVO_EXIT_USAGE;
        o->has_target = 1;
        return ARG_TAKEN;
    case OPT_LIGHT:
        if (!svo_tool_parse_double3(tool, "--light", arg, -1e9, 1e9, 0, o->light))
            return SVO_EXIT_USAGE;
        o->has_light = 1;
        return ARG_TAKEN;
    case OPT_FOV:
        if (!svo_tool_parse_double(tool, "--fov", arg, 0.001, 179, &o->fov))
            return SVO_EXIT_USAGE;
        return ARG_TAKEN;
    default: return ARG_OTHER;
    }
}

/* The rendering options: mode, traversal, smoke and device. */
static int parse_render_option(int c, const char *arg, svo_view_options *o)
{
    long l;
    switch (c) {
    case OPT_CPU: o->cpu = 1; return ARG_TAKEN;
    case OPT_GPU: o->gpu_only = 1; return ARG_TAKEN;
    case OPT_MODE:
        if (strcmp(arg, "octree") == 0) o->mode = SVO_MODE_OCTREE;
        else if (strcmp(arg, "texture") == 0) o->mode = SVO_MODE_TEXTURE;
        else return svo_tool_usage_error(tool, "--mode: '%s' is not allowed (allowed: octree, texture)", arg);
        return ARG_TAKEN;
    case OPT_TRAVERSAL:
        o->traversal = 0;
        for (int t = 0; t < SVO_TRAVERSAL_COUNT; t++)
            if (strcmp(arg, svo_view_traversal_name(t)) == 0)
                o->traversal = 1 + t; /* 0 is the default */
        if (o->traversal == 0)
            return svo_tool_usage_error(tool, "--traversal: '%s' is not allowed (allowed: revelles, hdda, lattice)", arg);
        return ARG_TAKEN;
    case OPT_COMPOSITE:
        if (strcmp(arg, "beer") == 0) o->composite = SVO_COMPOSITE_BEER;
        else if (strcmp(arg, "thesis") == 0) o->composite = SVO_COMPOSITE_THESIS;
        else return svo_tool_usage_error(tool, "--composite: '%s' is not allowed (allowed: beer, thesis)", arg);
        return ARG_TAKEN;
    case OPT_SIGMA:
        if (!svo_tool_parse_double(tool, "--sigma-scale", arg, 1e-30, 1e30, &o->sigma_scale))
            return SVO_EXIT_USAGE;
        return ARG_TAKEN;
    case OPT_STEP:
        if (!svo_tool_parse_double(tool, "--step", arg, 1e-6, 1e6, &o->step))
            return SVO_EXIT_USAGE;
        return ARG_TAKEN;
    case OPT_LOD:
        if (!svo_tool_parse_double(tool, "--lod", arg, 0.0, SVO_VIEW_MAX_LOD, &o->lod))
            return SVO_EXIT_USAGE;
        return ARG_TAKEN;
    case OPT_FILTER:
        if (strcmp(arg, "nearest") == 0) o->filter_linear = 0;
        else if (strcmp(arg, "linear") == 0) o->filter_linear = 1;
        else return svo_tool_usage_error(tool, "--filter: '%s' is not allowed (allowed: nearest, linear)", arg);
        return ARG_TAKEN;
    case OPT_HALF: o->half = 1; return ARG_TAKEN;
    case OPT_THREADS:
        if (!svo_tool_parse_long(tool, "--threads", arg, 0, 256, &l))
            return SVO_EXIT_USAGE;
        o->threads = (int)l;
        return ARG_TAKEN;
    case OPT_NO_SHADOWS: o->no_shadows = 1; return ARG_TAKEN;
    case OPT_VOLUME_ONLY: o->volume_only = 1; return ARG_TAKEN;
    case OPT_NO_RAY_STOP: o->no_ray_stop = 1; return ARG_TAKEN;
    default: return ARG_OTHER;
    }
}

/* The lighting's options (docs/lighting.md). */
static int parse_lighting_option(int c, const char *arg, svo_view_options *o)
{
    switch (c) {
    case OPT_LIGHTING:
        if (strcmp(arg, "absorb") == 0) o->lighting = 1 + SVO_LIGHTING_ABSORB;
        else if (strcmp(arg, "scatter") == 0) o->lighting = 1 + SVO_LIGHTING_SCATTER;
        else return svo_tool_usage_error(tool, "--lighting: '%s' is not allowed (allowed: absorb, scatter)", arg);
        return ARG_TAKEN;
    case OPT_SHADOWS:
        if (strcmp(arg, "ray") == 0) o->shadows = 1 + SVO_SHADOWS_RAY;
        else if (strcmp(arg, "cache") == 0) o->shadows = 1 + SVO_SHADOWS_CACHE;
        else if (strcmp(arg, "off") == 0) o->shadows = 1 + SVO_SHADOWS_OFF;
        else return svo_tool_usage_error(tool, "--shadows: '%s' is not allowed (allowed: cache, ray, off)", arg);
        return ARG_TAKEN;
    case OPT_SHADOW_DEPTH: {
        long d;
        if (!svo_tool_parse_long(tool, "--shadow-depth", arg, 1, SVO_STACK_DEPTH, &d))
            return SVO_EXIT_USAGE;
        o->shadow_depth = (int)d;
        return ARG_TAKEN;
    }
    case OPT_ALBEDO:
        o->has_albedo = 1;
        return svo_tool_parse_double(tool, "--albedo", arg, 0.0, 1.0, &o->albedo) ? ARG_TAKEN : SVO_EXIT_USAGE;
    case OPT_PHASE_G:
        return svo_tool_parse_double(tool, "--phase-g", arg, -0.99, 0.99, &o->phase_g) ? ARG_TAKEN
                                                                                       : SVO_EXIT_USAGE;
    case OPT_SHADOW_STEP:
        return svo_tool_parse_double(tool, "--shadow-step", arg, 1e-6, 1e6, &o->shadow_step) ? ARG_TAKEN
                                                                                            : SVO_EXIT_USAGE;
    case OPT_LIGHT_DIR:
        if (!svo_tool_parse_double3(tool, "--light-dir", arg, -1e9, 1e9, 0, o->light_dir))
            return SVO_EXIT_USAGE;
        if (o->light_dir[0] == 0.0 && o->light_dir[1] == 0.0 && o->light_dir[2] == 0.0)
            return svo_tool_usage_error(tool, "--light-dir: '%s' is not allowed (allowed: a direction, "
                                        "X,Y,Z each -1e9..1e9, not all 0)", arg);
        o->has_light_dir = 1;
        return ARG_TAKEN;
    case OPT_LIGHT_COLOR:
        o->has_light_color = 1;
        return svo_tool_parse_double3(tool, "--light-color", arg, 0.0, 1e30, 0, o->light_color) ? ARG_TAKEN
                                                                                               : SVO_EXIT_USAGE;
    case OPT_AMBIENT:
        o->has_ambient = 1;
        return svo_tool_parse_double3(tool, "--ambient", arg, 0.0, 1e30, 0, o->ambient) ? ARG_TAKEN
                                                                                       : SVO_EXIT_USAGE;
    case OPT_BACKGROUND:
        o->has_background = 1;
        return svo_tool_parse_double3(tool, "--background", arg, 0.0, 1e30, 0, o->background) ? ARG_TAKEN
                                                                                             : SVO_EXIT_USAGE;
    case OPT_RADIANCE: o->radiance = arg; return ARG_TAKEN;
    default: return ARG_OTHER;
    }
}

/* The command line into o; ARG_TAKEN when the run goes on, else the exit code. */
static int parse_args(int argc, char **argv, svo_view_options *o, int *volume_size_set)
{
    long l;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "h", longopts, NULL)) != -1) {
        int rc = parse_scene_option(c, optarg, o, volume_size_set);
        if (rc == ARG_OTHER)
            rc = parse_render_option(c, optarg, o);
        if (rc == ARG_OTHER)
            rc = parse_lighting_option(c, optarg, o);
        if (rc != ARG_OTHER) {
            if (rc != ARG_TAKEN)
                return rc;
            continue;
        }
        switch (c) {
        case OPT_HEADLESS: o->headless = 1; break;
        case OPT_SIZE:
            if (!svo_tool_parse_wxh(optarg, &o->width, &o->height))
                return svo_tool_usage_error(tool, "--size: '%s' is not WxH (allowed: 1..16384 each)",
                                            optarg);
            break;
        case OPT_FRAMES:
            if (!svo_tool_parse_long(tool, "--frames", optarg, 1, 100000, &l))
                return SVO_EXIT_USAGE;
            o->frames = (int)l;
            break;
        case OPT_TILE:
            if (!svo_tool_parse_long(tool, "--tile", optarg, 8, 16384, &l))
                return SVO_EXIT_USAGE;
            o->tile = (int)l;
            break;
        case OPT_SCREENSHOT: o->screenshot = optarg; break;
        case OPT_OPTICAL_DEPTH: o->optical_depth = optarg; break;
        case OPT_STATS: o->stats = optarg; break;
        case OPT_JSON: o->json = 1; break;
        case 'h':
        case OPT_HELP: usage(stdout); return SVO_EXIT_OK;
        case OPT_VERSION: svo_tool_print_version(tool, NULL); return SVO_EXIT_OK;
        default: return svo_tool_getopt_error(tool, optopt, argv[optind - 1]);
        }
    }
    if (optind + 1 != argc)
        return svo_tool_usage_error(tool, optind >= argc ? "no FILE.svo given"
                                                         : "exactly one FILE.svo is allowed");
    o->path = argv[optind];
    return ARG_TAKEN;
}

/* The options together: conflicts, the image size, the outputs' names. ARG_TAKEN when they
 * hold, else the exit code. */
static int check_options(const svo_view_options *o, int volume_size_set)
{
    if (o->world_units && volume_size_set)
        return svo_tool_usage_error(tool, "--volume-size: not allowed with --world-units");
    if (!o->headless && (o->optical_depth || o->radiance || o->stats || o->json))
        return svo_tool_usage_error(tool, "%s: only with --headless",
                                    o->optical_depth ? "--optical-depth"
                                    : o->radiance    ? "--radiance"
                                    : o->stats       ? "--stats"
                                                     : "--json");
    if (o->cpu && o->gpu_only)
        return svo_tool_usage_error(tool, "--gpu: not allowed with --cpu");
    if (o->has_light && o->has_light_dir)
        return svo_tool_usage_error(tool, "--light-dir: not allowed with --light (one light only)");
    if (o->no_shadows && o->shadows > 0 && o->shadows != 1 + SVO_SHADOWS_OFF)
        return svo_tool_usage_error(tool, "--shadows %s: not allowed with --no-shadows",
                                    svo_view_shadows_name(o->shadows - 1));
    if (o->lod > 0.0 && o->mode == SVO_MODE_TEXTURE)
        return svo_tool_usage_error(tool, "--lod: only with --mode octree");
    if (o->lod > 0.0 && o->traversal != 0 && o->traversal != 1 + SVO_TRAVERSAL_LATTICE)
        return svo_tool_usage_error(tool, "--lod: only with --traversal lattice");
    if (o->shadow_depth > 0 && ((o->shadows > 0 && o->shadows != 1 + SVO_SHADOWS_CACHE) ||
                                o->no_shadows))
        return svo_tool_usage_error(tool, "--shadow-depth: only with --shadows cache");
    /* An absurd image is refused before anything is allocated: the frame holds 8-bit RGBA
     * and 4 floats a pixel (20 bytes; 4 more floats with --radiance), and the GPU as much
     * again. */
    uint64_t pixels = (uint64_t)(o->width > 0 ? o->width : 1) * (uint64_t)(o->height > 0 ? o->height : 1);
    unsigned per_pixel = o->radiance ? 36u : 20u;
    if (pixels > MAX_PIXELS)
        return svo_tool_usage_error(tool, "--size %dx%d: %llu pixels would need %llu bytes (%.1f GiB) "
                                    "for the frame; at most %llu pixels are allowed (8192x8192)",
                                    o->width, o->height, (unsigned long long)pixels,
                                    (unsigned long long)(pixels * per_pixel),
                                    (double)pixels * per_pixel / 1073741824.0, (unsigned long long)MAX_PIXELS);
    /* Outputs never overwrite the input, nor each other. */
    const char *outs[4] = {o->screenshot, o->optical_depth, o->stats, o->radiance};
    static const char *const out_names[4] = {"--screenshot", "--optical-depth", "--stats", "--radiance"};
    for (int i = 0; i < 4; i++) {
        if (!outs[i])
            continue;
        if (svo_tool_same_file(outs[i], o->path))
            return svo_tool_usage_error(tool, "%s %s: the output would overwrite the input (not allowed)",
                                        out_names[i], outs[i]);
        for (int j = 0; j < i; j++)
            if (outs[j] && svo_tool_same_file(outs[i], outs[j]))
                return svo_tool_usage_error(tool, "%s %s: the same file as %s (not allowed)",
                                            out_names[i], outs[i], out_names[j]);
    }
    /* Each output's name says its format: nothing is written in another one. */
    static const char *const out_exts[4] = {".png", ".pfm", ".json", ".pfm"};
    for (int i = 0; i < 4; i++)
        if (outs[i] && svo_tool_check_output(tool, out_names[i], outs[i], out_exts[i], 1))
            return SVO_EXIT_USAGE;
    /* --json owns standard output. */
    for (int i = 0; i < 4 && o->json; i++)
        if (outs[i] && strcmp(outs[i], "-") == 0)
            return svo_tool_usage_error(tool, "%s -: not allowed with --json (both write to "
                                        "standard output)", out_names[i]);
    if (o->headless && !o->screenshot && !o->optical_depth && !o->radiance && !o->stats && !o->json)
        return svo_tool_usage_error(tool, "--headless needs an output: --screenshot FILE.png, "
                                          "--optical-depth FILE.pfm, --stats FILE.json or --json "
                                          "(or --radiance FILE.pfm)");
    return ARG_TAKEN;
}

/* The input: the system's reason when it cannot be read, the command that makes a .svo of
 * anything else the tools know; a file of no known kind gets the reader's message later.
 * ARG_TAKEN when it may be a .svo, else the exit code. */
static int check_input(const char *path)
{
    svo_error err = {0};
    svo_tool_file_kind kind;
    if (svo_tool_file_kind_of(path, &kind, &err) != SVO_OK) {
        fprintf(stderr, "%s: %s\n", tool, err.message);
        return SVO_EXIT_FAIL;
    }
    if (kind == SVO_TOOL_FILE_SVOL || kind == SVO_TOOL_FILE_VDB || kind == SVO_TOOL_FILE_NANOVDB) {
        char svo[1024], vdb[1024], pack[2100], m[4096];
        svo_tool_with_extension(path, ".svo", svo, sizeof svo);
        svo_tool_with_extension(path, ".vdb", vdb, sizeof vdb);
        snprintf(pack, sizeof pack, "svo-pack %s -o %s", kind == SVO_TOOL_FILE_NANOVDB ? vdb : path,
                 svo);
        if (kind == SVO_TOOL_FILE_NANOVDB)
            svo_tool_nanovdb_message(path, pack, m, sizeof m);
        else
            snprintf(m, sizeof m, "%s: %s; pack it first: %s", path,
                     kind == SVO_TOOL_FILE_SVOL ? "a volume (.svol)" : "an OpenVDB file", pack);
        fprintf(stderr, "%s: %s\n", tool, m);
        return SVO_EXIT_FAIL;
    }
    return ARG_TAKEN;
}

/* The environment --help lists: the headless EGL platform and the library's test hooks,
 * passed as the variables hold them (the library ignores a limit that is not positive). */
static void read_environment(svo_view_options *o, svo_view_hooks *hooks)
{
    o->egl_platform = getenv("SVO_VIEW_EGL");
    const char *lim = getenv("SVO_VIEW_LIMIT_SSBO");
    hooks->limit_ssbo_bytes = lim ? strtoll(lim, NULL, 10) : 0;
    lim = getenv("SVO_VIEW_LIMIT_3D_TEXTURE");
    hooks->limit_3d_texture = lim ? atoi(lim) : 0;
    hooks->keys = getenv("SVO_VIEW_KEYS");
}

int main(int argc, char **argv)
{
    svo_view_options o = {0};
    o.note = print_note;
    int volume_size_set = 0;
    int rc = parse_args(argc, argv, &o, &volume_size_set);
    if (rc == ARG_TAKEN)
        rc = check_options(&o, volume_size_set);
    if (rc == ARG_TAKEN) {
        o.version = svo_tool_version();
        rc = check_input(o.path);
    }
    if (rc != ARG_TAKEN)
        return rc;
    svo_view_hooks hooks = {0};
    read_environment(&o, &hooks);
    svo_error err = {0};
    if (svo_view_run_hooked(&o, &hooks, &err) != SVO_OK) {
        /* The one option checked against the file: the tree's depth bounds --shadow-depth. */
        if (err.status == SVO_ERR_ARG && strncmp(err.message, "--shadow-depth", 14) == 0)
            return svo_tool_usage_error(tool, "%s", err.message);
        fprintf(stderr, "%s: %s\n", tool, err.message);
        return SVO_EXIT_FAIL;
    }
    return SVO_EXIT_OK;
}
