#include "svo_atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

svo_status svo_atomic_begin(svo_atomic *a, const char *path, svo_error *err)
{
    memset(a, 0, sizeof *a);
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof a->path)
        return svo_error_set(err, SVO_ERR_ARG, "%s: output path is empty or too long", path);
    memcpy(a->path, path, n + 1);
    snprintf(a->tmp_path, sizeof a->tmp_path, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(a->tmp_path);
    if (fd < 0)
        return svo_error_set(err, SVO_ERR_IO, "%s: cannot create a temporary file beside it: %s",
                             path, strerror(errno));
    /* mkstemp makes the file 0600; outputs are ordinary files, readable like any other. */
    mode_t mask = umask(0);
    umask(mask);
    if (fchmod(fd, 0666 & ~mask) != 0) { /* not fatal: the file merely stays private */
    }
    a->stream = fdopen(fd, "wb");
    if (!a->stream) {
        int e = errno;
        close(fd);
        unlink(a->tmp_path);
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(e));
    }
    a->active = 1;
    return SVO_OK;
}

svo_status svo_atomic_write(svo_atomic *a, const void *data, size_t size, svo_error *err)
{
    if (!a->active || !a->stream)
        return svo_error_set(err, SVO_ERR_ARG, "%s: write after close", a->path);
    if (size && fwrite(data, 1, size, a->stream) != size)
        return svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", a->path, strerror(errno));
    return SVO_OK;
}

svo_status svo_atomic_write_at(svo_atomic *a, uint64_t offset, const void *data, size_t size,
                               svo_error *err)
{
    if (!a->active || !a->stream)
        return svo_error_set(err, SVO_ERR_ARG, "%s: write after close", a->path);
    off_t here = ftello(a->stream);
    if (here < 0 || fseeko(a->stream, (off_t)offset, SEEK_SET) != 0 ||
        (size && fwrite(data, 1, size, a->stream) != size) || fseeko(a->stream, here, SEEK_SET) != 0)
        return svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", a->path, strerror(errno));
    return SVO_OK;
}

svo_status svo_atomic_close_stream(svo_atomic *a, svo_error *err)
{
    if (!a->stream)
        return SVO_OK;
    FILE *f = a->stream;
    a->stream = NULL;
    if (fclose(f) != 0)
        return svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", a->path, strerror(errno));
    return SVO_OK;
}

static int fsync_path(const char *path, int flags)
{
    int fd = open(path, flags);
    if (fd < 0)
        return -1;
    int rc = fsync(fd);
    int e = errno;
    close(fd);
    errno = e;
    return rc;
}

svo_status svo_atomic_commit(svo_atomic *a, svo_error *err)
{
    if (!a->active)
        return svo_error_set(err, SVO_ERR_ARG, "%s: commit without begin", a->path);
    svo_status st = SVO_OK;
    if (a->stream) {
        /* fflush + fsync before close: a full disk surfaces here at the latest. */
        if (fflush(a->stream) != 0 || fsync(fileno(a->stream)) != 0)
            st = svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", a->path, strerror(errno));
        if (svo_atomic_close_stream(a, st == SVO_OK ? err : NULL) != SVO_OK && st == SVO_OK)
            st = SVO_ERR_IO;
    } else if (fsync_path(a->tmp_path, O_RDONLY) != 0) {
        st = svo_error_set(err, SVO_ERR_IO, "%s: fsync failed: %s", a->path, strerror(errno));
    }
    if (st == SVO_OK && rename(a->tmp_path, a->path) != 0)
        st = svo_error_set(err, SVO_ERR_IO, "%s: cannot rename the temporary file into place: %s",
                           a->path, strerror(errno));
    if (st != SVO_OK) {
        svo_atomic_abort(a);
        return st;
    }
    a->active = 0;
    /* Make the rename itself durable. */
    char dir[sizeof a->path];
    memcpy(dir, a->path, sizeof dir);
    char *slash = strrchr(dir, '/');
    if (slash == dir)
        dir[1] = 0;
    else if (slash)
        *slash = 0;
    else
        strcpy(dir, ".");
    fsync_path(dir, O_RDONLY | O_DIRECTORY);
    return SVO_OK;
}

void svo_atomic_abort(svo_atomic *a)
{
    if (a->stream) {
        fclose(a->stream);
        a->stream = NULL;
    }
    if (a->active) {
        unlink(a->tmp_path);
        a->active = 0;
    }
}
