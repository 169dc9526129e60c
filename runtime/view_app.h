/* view_app.h - svo-view's two ways to run, over the loader, the scene and both renderers.
 *
 *   svo_view_options o = {0};            // zero means defaults
 *   o.path = "smoke.svo"; o.headless = 1; o.screenshot = "shot.png";
 *   svo_status s = svo_view_run(&o, &err);   // main.c turns a failure into exit 1
 *
 * Headless renders (1 warm-up frame when --stats or --json is asked for) plus o.frames frames and
 * writes the requested files; the window renders continuously in tiles until closed.
 * The GPU path is used unless o.cpu; when no OpenGL 4.3 context can be made it falls back
 * to the CPU path with a note, unless o.gpu_only.
 */
#ifndef SVO_VIEW_APP_H
#define SVO_VIEW_APP_H

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_view_options {
    const char *path;
    int headless;
    int cpu;              /* --cpu */
    int gpu_only;         /* --gpu: no fallback to the CPU */
    int width, height;    /* 0: 1024x768 in a window, 640x480 headless */
    double volume_size;   /* 0: 8 */
    int world_units;
    int up;               /* svo_view_up (view_scene.h): the volume's axis that points up; 0: +y */
    int mode;             /* SVO_MODE_*; 0: octree */
    int traversal;        /* 1 + SVO_TRAVERSAL_*; 0: SVO_TRAVERSAL_DEFAULT (svo_shared.h) */
    int composite;        /* SVO_COMPOSITE_*; 0: Beer-Lambert */
    double sigma_scale;   /* 0: svo_view_default_sigma */
    double step;          /* 0: 0.1 */
    int filter_linear;
    int half;
    int has_eye, has_target, has_light;
    double eye[3], target[3], light[3];
    double fov;           /* 0: 45 */
    int frames;           /* 0: 1 */
    int threads;          /* CPU path; 0: one per core */
    int no_shadows;       /* --no-shadows: as shadows = 1 + SVO_SHADOWS_OFF */
    int shadows;          /* 1 + SVO_SHADOWS_*; 0: the cache with scatter lighting, else
                             shadow rays */
    int lighting;         /* 1 + SVO_LIGHTING_*; 0: SVO_LIGHTING_DEFAULT (svo_shared.h) */
    int has_light_dir;    /* a directional light toward light_dir instead of the point light */
    double light_dir[3];
    int has_light_color, has_albedo, has_ambient, has_background;
    double light_color[3]; /* else 1, 1, 1 */
    double albedo;        /* else 0.9 */
    double phase_g;       /* 0: isotropic */
    double ambient[3];    /* else 0.15 each */
    double background[3]; /* else 0.18, 0.22, 0.30 */
    double shadow_step;   /* texture mode's shadow-ray step; 0: twice the step */
    int shadow_depth;     /* --shadow-depth: the octree's shadow cache's level, 1..the tree's
                             depth (more: SVO_ERR_ARG, "--shadow-depth: ..."); 0: the depth */
    double lod;           /* --lod F: nodes under F pixels' footprint integrated whole at
                             their mean (octree mode, lattice traversal; else SVO_ERR_ARG); 0: exact */
    int volume_only;      /* --volume-only: the smoke over the background, no platform */
    int no_ray_stop;      /* --no-ray-stop: integrate whole rays (no stop at opacity 0.999) */
    int tile;             /* GPU tile edge in pixels; 0: 128 */
    const char *egl_platform; /* headless: svo_gl_context_options.egl_platform; NULL: any */
    const char *screenshot;
    const char *optical_depth;
    const char *radiance; /* --radiance FILE.pfm: each pixel's linear colour */
    const char *stats;
    int json;             /* --json: the report --stats writes, on standard output */
    const char *version;  /* the "version" of that report (svo_tool_version()); NULL: none */
    /* Notes for the user (a fallback, a file written); NULL: none. */
    void (*note)(const char *message, void *user);
    void *user;
} svo_view_options;

svo_status svo_view_run(const svo_view_options *o, svo_error *err);

/* Names for options and reports; NULL for an unknown value. */
const char *svo_view_mode_name(int mode);
const char *svo_view_traversal_name(int traversal);
const char *svo_view_composite_name(int composite);
const char *svo_view_lighting_name(int lighting);
const char *svo_view_shadows_name(int shadows);

#ifdef __cplusplus
}
#endif

#endif
