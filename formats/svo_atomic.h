/* svo_atomic.h - atomic file output: a temp file beside the target, fsync, rename.
 *
 *   svo_atomic out;
 *   if (svo_atomic_begin(&out, "a.svo", &err) != SVO_OK) return err.status;
 *   if (svo_atomic_write(&out, buf, n, &err) != SVO_OK) { svo_atomic_abort(&out); ... }
 *   return svo_atomic_commit(&out, &err);     // on failure the temp file is removed
 *
 * Until commit succeeds, an existing file at the target path is untouched; a process killed
 * mid-write leaves at most a "NAME.tmp.XXXXXX" file beside it, never a partial target.
 * A writer that must hand a path to another library (OpenVDB) may call
 * svo_atomic_close_stream() and write to out.tmp_path itself before committing.
 */
#ifndef SVO_ATOMIC_H
#define SVO_ATOMIC_H

#include <stdio.h>

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_atomic {
    char path[4096];
    char tmp_path[4096 + 16];
    FILE *stream;   /* NULL after svo_atomic_close_stream */
    int active;
} svo_atomic;

svo_status svo_atomic_begin(svo_atomic *a, const char *path, svo_error *err);
svo_status svo_atomic_write(svo_atomic *a, const void *data, size_t size, svo_error *err);
/* Writes at an absolute offset (to fill in a header last), then returns to the end. */
svo_status svo_atomic_write_at(svo_atomic *a, uint64_t offset, const void *data, size_t size,
                               svo_error *err);
/* Closes the stream (flushing it), keeping the temp file for another writer. */
svo_status svo_atomic_close_stream(svo_atomic *a, svo_error *err);
/* fsyncs the temp file, renames it over path, fsyncs the directory. */
svo_status svo_atomic_commit(svo_atomic *a, svo_error *err);
/* Removes the temp file; safe to call after a failed commit or twice. */
void svo_atomic_abort(svo_atomic *a);

#ifdef __cplusplus
}
#endif

#endif
