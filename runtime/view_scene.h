/* view_scene.h - where svo-view puts the volume, the platform, the camera and the light.
 *
 *   svo_view_placement pl;
 *   svo_view_place(&packed, 8.0, 0, &pl, &err);        // --volume-size 8
 *   svo_view_state st;
 *   svo_view_state_defaults(&st, &pl, &packed, 640, 480);
 *   svo_scene sc;
 *   svo_view_scene_fill(&pl, &st, &packed, &sc, &err); // what the shader and --cpu read
 *
 * Scene placement (documented in docs/viewer.md, tested against an independent reference):
 * lattice point u (voxel (i, j, k) of the data is the cube [i, i+1) x [j, j+1) x [k, k+1))
 * is index c = index_min + u - 1/2, world w = A c + t by the file's index_to_world, and
 * turned by the up rotation R (the volume's --up axis onto scene +y). With B the
 * axis-aligned box around R w over the data's corners, E = B.max - B.min, V = --volume-size
 * and s = V / max(E):  scene = s * (R w - centre(B)) + (0, V/8 + s*E.y/2, 0): the box
 * around the volume has its longest edge V, is centred on the y axis and its bottom is at
 * y = V/8. With --world-units, scene = R w (V is max(E)). The smoke box S is the box of the
 * non-empty leaves' cubes after that map (exact per leaf, rotations included); the platform
 * (half extents (V, V/32, V)) is centred under B with its top face at S's bottom, the
 * lowest corner of any non-empty leaf, so smoke stands on it (y = V/8 when the data's
 * lowest cells hold smoke; at B's bottom when the tree is empty). The composed map
 * scene = M u + b and its inverse are kept in double; the shader gets the inverse's linear
 * part and the eye's lattice position relative to an integer anchor (svo_view_scene_fill).
 */
#ifndef SVO_VIEW_SCENE_H
#define SVO_VIEW_SCENE_H

#include "svo_packed.h"
#include "svo_shared.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The volume's axis that points up in the scene (--up); 0 is +y. */
typedef enum svo_view_up {
    SVO_VIEW_UP_PY = 0, SVO_VIEW_UP_PZ, SVO_VIEW_UP_PX, SVO_VIEW_UP_NY, SVO_VIEW_UP_NZ,
    SVO_VIEW_UP_NX, SVO_VIEW_UP_COUNT
} svo_view_up;

/* Zero means defaults. */
typedef struct svo_view_place_options {
    double volume_size;    /* V; 0: 8 */
    int world_units;       /* 1: scene = R world */
    int up;                /* svo_view_up */
} svo_view_place_options;

typedef struct svo_view_placement {
    double to_scene[12];   /* rows of [M | b]: scene = M u + b for lattice point u */
    double to_lattice[12]; /* rows of the inverse: u = M^-1 (scene - b) */
    double box_min[3];     /* B in scene units: the box around the volume (its data's cells) */
    double box_max[3];
    double cell[3];        /* voxel edge along index axis a, in scene units (|M e_a|) */
    double centre[3];      /* of the box */
    double extent;         /* V: the box's longest edge */
    double smoke_min[3];   /* S in scene units: the box of the non-empty leaves' cubes (B */
    double smoke_max[3];   /* when the tree has none) */
    int has_smoke;         /* 0: no non-empty leaf */
    double platform_c[3];  /* top face at y = smoke_min[1] */
    double platform_h[3];
} svo_view_placement;

/* Live settings: what the options set and the window's keys change. */
typedef struct svo_view_state {
    int width, height;
    double eye[3], target[3];
    double fov_deg;        /* vertical */
    double light[3];
    double sigma_scale;
    double step;           /* texture mode's march step, scene units */
    int mode;              /* SVO_MODE_* */
    int traversal;         /* SVO_TRAVERSAL_* */
    int composite;         /* SVO_COMPOSITE_* (absorb lighting) */
    int shadows;           /* SVO_SHADOWS_*: 0 none, 1 shadow rays, 2 the shadow cache */
    int volume_only;       /* 1: only the smoke over the background (no platform) */
    int no_ray_stop;       /* 1: rays integrate the whole volume (no stop at opacity 0.999) */
    int lighting;          /* SVO_LIGHTING_* */
    int directional;       /* 1: the light is at infinity toward light_dir, not at light */
    double light_dir[3];   /* toward the light (any length but 0: normalised at fill) */
    double light_color[3]; /* scatter: the light's colour, each >= 0 */
    double albedo;         /* scatter: 0..1 */
    double phase_g;        /* scatter: Henyey-Greenstein's g, -0.99..0.99 */
    double ambient[3];     /* scatter: the unshadowed sky term, each >= 0 */
    double background[3];  /* what rays that miss everything see */
    double shadow_step;    /* texture mode's shadow-ray step, scene units; 0: twice step */
    int shadow_depth;      /* the octree's shadow cache's level (shadow_cache.h); 0: per leaf */
    double lod;            /* --lod F: a node under F pixels' footprint is integrated whole
                              at its mean (octree mode, lattice traversal); 0: off */
} svo_view_state;

#define SVO_VIEW_DEFAULT_VOLUME_SIZE 8.0
#define SVO_VIEW_DEFAULT_STEP 0.1
#define SVO_VIEW_DEFAULT_FOV 45.0
/* Issue 15's defaults for the lit smoke (docs/lighting.md). */
#define SVO_VIEW_DEFAULT_ALBEDO 0.9
#define SVO_VIEW_DEFAULT_AMBIENT 0.15
/* The thesis's hit test: a surface is hit when sdf < EPSILON * t. */
#define SVO_VIEW_EPSILON 1e-4
/* --lod's largest F: a node a million pixels across is integrated whole. */
#define SVO_VIEW_MAX_LOD 1e6

/* Fails (SVO_ERR_FORMAT) when the file's transform is singular or the placement does not
 * fit in doubles, (SVO_ERR_ARG) on a bad option. opt may be NULL. */
svo_status svo_view_place(const svo_packed *p, const svo_view_place_options *opt,
                          svo_view_placement *out, svo_error *err);

/* "+y", "+z", ... for an svo_view_up; NULL for another value. svo_view_up_parse: -1 for
 * an unknown name. */
const char *svo_view_up_name(int up);
int svo_view_up_parse(const char *name);

/* The pixels of the scene's image whose rays may meet the volume's box or the platform's
 * (unless volume-only): rect = i0, j0, i1, j1, inclusive (i0 > i1 or j0 > j1: none). The
 * boxes' corners are projected, each grown by 1e-3 of its distance (the sphere tracer's
 * hit threshold and the slab tests' rounding), then two pixels more; the whole image
 * where a box reaches behind the eye or the lattice map is singular. Every pixel outside
 * is svo_miss_pixel (svo_scene.h). */
void svo_view_pixel_rect(const svo_scene *sc, int rect[4]);

/* Mean and maximum density over the non-empty voxels of a valid tree (0 when empty). */
void svo_view_density_stats(const svo_packed *p, double *mean, double *max);

/* The default --sigma-scale: 2 / (mean non-empty density * V), so a ray crossing the whole
 * box through smoke of average density gets tau = 2 (86% opaque with Beer-Lambert),
 * whatever the file's density range and --volume-size. 1 / V for an empty tree. */
double svo_view_default_sigma(const svo_packed *p, const svo_view_placement *pl);

/* The box, under the affine map m (rows of [M | b] taking lattice points to scene points),
 * of every non-empty leaf's cube clipped to the data's cells: per leaf the exact extremes
 * of its corners, so a rotated grid's box is that of its turned cells, not of a turned box.
 * One walk of the array (subtrees that cannot widen the box are skipped). Returns 0 and
 * leaves lo, hi untouched when no leaf is non-empty. */
int svo_view_active_box(const svo_packed *p, const double m[12], double lo[3], double hi[3]);

#define SVO_VIEW_FRAME_FILL 0.8

/* Default camera: the three-quarter view (eye - target along (1.45, 0.65, 2.6)), fov 45,
 * aimed and distanced so the smoke box S's corners project inside the middle
 * SVO_VIEW_FRAME_FILL of the image's height or width, whichever binds, centred; a point
 * light above S, offset so the shadow falls on the platform in view; scatter lighting with
 * shadow rays, albedo 0.9, a white light, g = 0, ambient 0.15, the background
 * (0.18, 0.22, 0.30); and the rest. */
void svo_view_state_defaults(svo_view_state *st, const svo_view_placement *pl,
                             const svo_packed *p, int width, int height);

/* Fills the uniform block. Fails (SVO_ERR_ARG) when eye == target, a value is not finite or
 * a lighting value or lod is out of its range (see svo_view_state). lod's K (shadow.z) is
 * F 2 tan(fov / 2) / height / the voxel's longest edge: a pixel's footprint at distance t
 * is t 2 tan(fov / 2) / height, and a node's edge in voxels times that edge is its size. Looking straight up or down,
 * the camera's right vector is +x. */
svo_status svo_view_scene_fill(const svo_view_placement *pl, const svo_view_state *st,
                               const svo_packed *p, svo_scene *out, svo_error *err);

/* Opacity beyond which rays stop (0.999) as an optical depth for the compositing rule.
 * With no_ray_stop the scene gets SVO_VIEW_NO_RAY_STOP instead (beyond any float tau). */
#define SVO_VIEW_NO_RAY_STOP 3.0e38
double svo_view_tau_stop(int composite);

/* Dense density grid for texture mode (allocates dims product floats; free with free()).
 * half: round every value to the nearest IEEE half, as the R16F texture holds it. */
svo_status svo_view_make_texels(const svo_packed *p, int half, float **out, svo_error *err);

/* --lod's node means (svo_node_means_fill): *out gets *count = svo_node_mean_count(int_count)
 * floats, to free(). */
svo_status svo_view_node_means(const svo_packed *p, float **out, size_t *count, svo_error *err);
/* The array's occupancy block (the node buffer's layout: shaders/svo_shared.h), which the
 * lattice traversal reads to skip empty children without reading them: *out gets *bytes =
 * svo_node_mask_bytes(int_count) bytes from svo_node_mask_fill, to free(). */
svo_status svo_view_node_masks(const svo_packed *p, uint8_t **out, size_t *bytes, svo_error *err);

uint16_t svo_view_float_to_half(float f);
float svo_view_half_to_float(uint16_t h);

/* Orbit helpers for the window: rotate the eye about the target (radians), scale its
 * distance. */
void svo_view_orbit(svo_view_state *st, double yaw, double pitch);
void svo_view_zoom(svo_view_state *st, double factor);

#ifdef __cplusplus
}
#endif

#endif
