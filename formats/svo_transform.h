/* svo_transform.h - the index-to-world transform of .svol and .svo files, taken apart.
 *
 *   svo_transform_parts tp;
 *   if (svo_transform_decompose(vol.index_to_world, &tp, &err) != SVO_OK)
 *       fprintf(stderr, "%s\n", err.message);   // "transform is singular (...)"
 *   else if (tp.scaled_rotation)
 *       printf("%g deg about (%g, %g, %g)\n", tp.degrees, tp.axis[0], tp.axis[1], tp.axis[2]);
 *   else
 *       svo_transform_note(&tp, note, sizeof note);   // "sheared (columns 0,1 at 78.7 deg)"
 *
 * index_to_world holds the rows of [A | t] (row-major 3x4): the voxel centre at index
 * coordinate c lies at world A c + t (FORMAT.md, "Placement"). Column i of A is the world
 * step of one index step along axis i, so its length is the voxel size along that axis, and
 * A = R diag(voxel size) exactly when the grid is only rotated and scaled.
 */
#ifndef SVO_TRANSFORM_H
#define SVO_TRANSFORM_H

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* |det A| at most this times |A e0| |A e1| |A e2| is singular: the voxels' cells then have
 * (almost) no volume and world -> index cannot be trusted. */
#define SVO_TRANSFORM_SINGULAR 1e-12
/* Unit columns whose dot product exceeds this in magnitude are not orthogonal (sheared). */
#define SVO_TRANSFORM_ORTHOGONAL 1e-9

typedef struct svo_transform_parts {
    double voxel_size[3];   /* |A e_i|: world length of one index step along axis i */
    double translation[3];  /* t: the world position of index (0,0,0) */
    int scaled_rotation;    /* 1 when A = R diag(voxel_size) with R a proper rotation */
    double axis[3];         /* unit rotation axis; (1, 0, 0) when degrees is 0 */
    double degrees;         /* rotation angle, 0..180; axis and degrees are 0 unless scaled_rotation */
    int mirrored;           /* det A < 0 */
    int sheared;            /* some pair of columns is not orthogonal */
    int shear_columns[2];   /* the pair furthest from 90 degrees (when sheared) */
    double shear_degrees;   /* the angle between that pair (when sheared) */
} svo_transform_parts;

/* det A / (|A e0| |A e1| |A e2|), from unit columns so that huge or tiny voxel sizes neither
 * overflow nor underflow: +-1 for a scaled rotation, 0 when a column is zero, NaN when an
 * entry of A is not finite. */
double svo_transform_relative_det(const double index_to_world[12]);

/* SVO_OK when every entry is finite and A is not singular (relative det above
 * SVO_TRANSFORM_SINGULAR in magnitude); else SVO_ERR_ARG with a message without a path:
 * "transform entry 5 is not finite", "transform is singular (...)". */
svo_status svo_transform_check(const double index_to_world[12], svo_error *err);

/* Voxel size, translation, and either the rotation (when A is a scaled rotation) or what
 * it is instead (mirrored, sheared). Fails as svo_transform_check does; on failure *out is
 * untouched. At exactly 180 degrees the axis's largest component is positive. */
svo_status svo_transform_decompose(const double index_to_world[12], svo_transform_parts *out,
                                   svo_error *err);

/* Writes why A is not a scaled rotation ("mirrored", "sheared (columns 0,1 at 78.7 deg)",
 * "mirrored, sheared (...)") into buf, NUL-terminated; "" when it is one. */
void svo_transform_note(const svo_transform_parts *tp, char *buf, size_t size);

#ifdef __cplusplus
}
#endif

#endif
