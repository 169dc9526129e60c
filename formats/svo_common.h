/* svo_common.h - result codes, errors and limits shared by every module.
 *
 *   svo_error err = {0};
 *   if (svo_volume_read("smoke.svol", NULL, &vol, &err) != SVO_OK)
 *       fprintf(stderr, "%s\n", err.message);   // "smoke.svol: byte 12: ..."
 *
 * Every public function that can fail returns an svo_status and, when its svo_error*
 * argument is not NULL, fills it with the same status and a one-line message. There is
 * no global error state.
 */
#ifndef SVO_COMMON_H
#define SVO_COMMON_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum svo_status {
    SVO_OK = 0,
    SVO_ERR_ARG,      /* a caller's argument is invalid */
    SVO_ERR_IO,       /* open/read/write/rename failed (errno's text is in the message) */
    SVO_ERR_FORMAT,   /* a file is malformed */
    SVO_ERR_VERSION,  /* a file is newer than this build */
    SVO_ERR_CHECKSUM, /* a CRC-32 does not match */
    SVO_ERR_NOMEM,    /* an allocation failed */
    SVO_ERR_LIMIT     /* a size or count beyond what this build supports */
} svo_status;

typedef struct svo_error {
    svo_status status;
    char message[256];
} svo_error;

/* Deepest octree the .svo format allows: a 65536^3 root cube. Float32 positions still
 * resolve 1/65536 of the unit cube with 8 bits to spare, and brick Morton codes fit in
 * 64 bits. */
#define SVO_MAX_DEPTH 16
#define SVO_MAX_DIM (1 << SVO_MAX_DEPTH)

/* Edge of a volume brick in voxels. */
#define SVO_BRICK 8
#define SVO_BRICK_VOXELS (SVO_BRICK * SVO_BRICK * SVO_BRICK)

/* Fills err (if not NULL) with status and a printf-formatted message; returns status. */
svo_status svo_error_set(svo_error *err, svo_status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Short name of a status ("format error"), for reports. */
const char *svo_status_name(svo_status status);

/* Progress callback: fraction in [0,1], called from the calling thread only. */
typedef void (*svo_progress_fn)(double fraction, void *user);

#ifdef __cplusplus
}
#endif

#endif
