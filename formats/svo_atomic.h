/* svo_atomic.h - tool output that respects what is at the path: a regular file is replaced
 * atomically (a temp file beside it, fsync, rename), a device, FIFO or "-" is written
 * directly, anything else is refused.
 *
 *   svo_atomic out;
 *   if (svo_atomic_begin(&out, "a.svo", &err) != SVO_OK) return err.status;
 *   if (svo_atomic_write(&out, buf, n, &err) != SVO_OK) { svo_atomic_abort(&out); ... }
 *   return svo_atomic_commit(&out, &err);     // on failure the temp file is removed
 *
 * What the path names decides how it is written:
 *   - a regular file, or nothing: until commit succeeds, an existing file is untouched; a
 *     process killed mid-write leaves at most a "NAME.tmp.XXXXXX" file beside it, never a
 *     partial target. The new file's mode comes from the umask, as for any new file.
 *   - a symbolic link (also one whose target does not exist yet): its target is written as
 *     above, with the temp file beside the target, so the link stays a link. A dangling
 *     link whose target's directory is missing is refused.
 *   - a character device or FIFO, or "-" (standard output): written directly at commit,
 *     with no temp file, rename or fsync. /dev/stdout, /dev/fd/N and /proc/self/fd/N mean
 *     this process's descriptor, as in the shell: written at its position, even when it is
 *     a redirection to a regular file (">> log" grows, it is not replaced). The bytes are
 *     held in memory until commit (the formats fill in their header last), so a failed
 *     write sends nothing. svo_atomic_begin refuses a terminal (binary output);
 *     svo_atomic_begin_text accepts one.
 *   - anything else (a directory, socket, block device): refused with SVO_ERR_IO and a
 *     message naming the path and what it is; nothing is written.
 *
 * A writer that must hand a path to another library (OpenVDB) may call
 * svo_atomic_close_stream() and write to out.tmp_path itself before committing; for a
 * direct output tmp_path names the in-memory buffer ("/proc/self/fd/N").
 */
#ifndef SVO_ATOMIC_H
#define SVO_ATOMIC_H

#include <stdio.h>

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_atomic {
    char path[4096];          /* as the caller named it (messages use it) */
    char target[4096];        /* what is written: path with its symbolic links followed */
    char tmp_path[4096 + 32]; /* the temp file beside target, or the direct output's buffer */
    FILE *stream;             /* NULL after svo_atomic_close_stream */
    int active;
    int direct;               /* 1: a device, FIFO or stdout, copied from the buffer at commit */
    int out_fd;               /* direct: the opened target, or a copy of from_fd */
    int from_fd;              /* direct: the descriptor named by "-", /dev/stdout..., or -1 */
    int buf_fd;               /* direct: the anonymous file holding the bytes until commit */
} svo_atomic;

/* For binary output: a terminal is refused. */
svo_status svo_atomic_begin(svo_atomic *a, const char *path, svo_error *err);
/* For text output (JSON): a terminal, including "-" on one, is written like any device. */
svo_status svo_atomic_begin_text(svo_atomic *a, const char *path, svo_error *err);
svo_status svo_atomic_write(svo_atomic *a, const void *data, size_t size, svo_error *err);
/* Writes at an absolute offset (to fill in a header last), then returns to the end. */
svo_status svo_atomic_write_at(svo_atomic *a, uint64_t offset, const void *data, size_t size,
                               svo_error *err);
/* Closes the stream (flushing it), keeping the temp file for another writer. */
svo_status svo_atomic_close_stream(svo_atomic *a, svo_error *err);
/* Regular target: fsyncs the temp file, renames it over target, fsyncs the directory.
 * Direct target: copies the buffered bytes to it. */
svo_status svo_atomic_commit(svo_atomic *a, svo_error *err);
/* Removes the temp file (a direct target gets nothing); safe after a failed commit or twice. */
void svo_atomic_abort(svo_atomic *a);

#ifdef __cplusplus
}
#endif

#endif
