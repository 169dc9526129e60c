#define _GNU_SOURCE 1 /* memfd_create */
#include "svo_atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/mman.h>
#endif

/* Symbolic links followed before giving up, as the kernel does (MAXSYMLINKS). */
#define SVO_ATOMIC_MAX_LINKS 40

/* The directory part of path ("." when it has none) into dir. */
static void dir_of(const char *path, char *dir, size_t cap)
{
    snprintf(dir, cap, "%s", path);
    char *slash = strrchr(dir, '/');
    if (slash == dir)
        dir[1] = 0;
    else if (slash)
        *slash = 0;
    else
        snprintf(dir, cap, ".");
}

static const char *kind_name(mode_t m)
{
    if (S_ISLNK(m)) return "a symbolic link";
    if (S_ISDIR(m)) return "a directory";
    if (S_ISSOCK(m)) return "a socket";
    if (S_ISBLK(m)) return "a block device";
    return "not a regular file";
}

/* The descriptor a name stands for: /dev/stdout, /dev/fd/N, /proc/self/fd/N and the like
 * mean this process's own descriptor, as the shell treats them (-1: not such a name).
 * Their links cannot be followed by name: /proc's point at "pipe:[N]" or at a file that
 * an append redirection expects to grow, not to be replaced. */
static int fd_named(const char *path)
{
    static const char *const std_names[3] = {"/dev/stdin", "/dev/stdout", "/dev/stderr"};
    for (int i = 0; i < 3; i++)
        if (strcmp(path, std_names[i]) == 0)
            return i;
    char self[64];
    snprintf(self, sizeof self, "/proc/%ld/fd/", (long)getpid());
    const char *const dirs[4] = {"/dev/fd/", "/proc/self/fd/", "/proc/thread-self/fd/", self};
    for (int i = 0; i < 4; i++) {
        size_t n = strlen(dirs[i]);
        if (strncmp(path, dirs[i], n) != 0 || !path[n])
            continue;
        long fd = 0;
        for (const char *c = path + n; *c; c++) {
            if (*c < '0' || *c > '9' || fd > 1000000)
                return -1;
            fd = fd * 10 + (*c - '0');
        }
        return (int)fd;
    }
    return -1;
}

/* Follows path's symbolic links to the file they end at (a->target); *st is that file's
 * lstat, *exists 0 when nothing is there yet; *fd >= 0 when they end at a name for one of
 * this process's descriptors. */
static svo_status resolve_target(svo_atomic *a, struct stat *st, int *exists, int *fd,
                                 svo_error *err)
{
    char cur[sizeof a->target], link[sizeof a->target], dir[sizeof a->target];
    snprintf(cur, sizeof cur, "%s", a->path);
    *fd = -1;
    for (int hops = 0;; hops++) {
        if ((*fd = fd_named(cur)) >= 0)
            break;
        if (lstat(cur, st) != 0) {
            if (errno != ENOENT)
                return svo_error_set(err, SVO_ERR_IO, "%s: %s", a->path, strerror(errno));
            /* Nothing there: the plain path's missing directory is reported by mkstemp
             * as before; a dangling link's is said here, naming where the link points. */
            dir_of(cur, dir, sizeof dir);
            struct stat ds;
            if (hops > 0 && (stat(dir, &ds) != 0 || !S_ISDIR(ds.st_mode)))
                return svo_error_set(err, SVO_ERR_IO,
                                     "%s: is a symbolic link to %s, whose directory %s does not "
                                     "exist", a->path, cur, dir);
            *exists = 0;
            break;
        }
        if (!S_ISLNK(st->st_mode)) {
            *exists = 1;
            break;
        }
        if (hops == SVO_ATOMIC_MAX_LINKS)
            return svo_error_set(err, SVO_ERR_IO, "%s: %s", a->path, strerror(ELOOP));
        ssize_t n = readlink(cur, link, sizeof link - 1);
        if (n < 0)
            return svo_error_set(err, SVO_ERR_IO, "%s: %s", a->path, strerror(errno));
        link[n] = 0;
        /* A relative link is relative to the directory that holds it. */
        int len;
        if (link[0] == '/' || !strchr(cur, '/')) {
            len = snprintf(cur, sizeof cur, "%s", link);
        } else {
            dir_of(cur, dir, sizeof dir);
            len = snprintf(cur, sizeof cur, "%s/%s", dir, link);
        }
        if (len < 0 || (size_t)len >= sizeof cur)
            return svo_error_set(err, SVO_ERR_IO, "%s: %s", a->path, strerror(ENAMETOOLONG));
    }
    memcpy(a->target, cur, sizeof a->target);
    return SVO_OK;
}

/* An anonymous file for a direct output's bytes: seekable, and reachable by path for a
 * writer that opens one (/proc/self/fd/N). */
static int open_buffer(void)
{
#ifdef __linux__
    int fd = memfd_create("svo-output", MFD_CLOEXEC);
    if (fd >= 0 || errno != ENOSYS)
        return fd;
#endif
    FILE *f = tmpfile();
    if (!f)
        return -1;
    int fd2 = dup(fileno(f));
    fclose(f);
    return fd2;
}

/* A character device or FIFO (fd < 0), or one of this process's descriptors: opened now
 * (a FIFO waits here for its reader), the bytes buffered until commit. A descriptor is
 * written where it stands, whatever it is (a redirection to a regular file included). */
static svo_status begin_direct(svo_atomic *a, int fd, int text, svo_error *err)
{
    struct stat st;
    a->from_fd = fd;
    if (fd >= 0) {
        a->out_fd = fcntl(fd, F_DUPFD_CLOEXEC, 3);
        if (a->out_fd < 0 || fstat(a->out_fd, &st) != 0 || S_ISDIR(st.st_mode)) {
            int e = a->out_fd < 0 ? errno : S_ISDIR(st.st_mode) ? EISDIR : errno;
            if (a->out_fd >= 0) close(a->out_fd);
            return svo_error_set(err, SVO_ERR_IO, "%s: descriptor %d: %s", a->path, fd,
                                 strerror(e));
        }
    } else {
        a->out_fd = open(a->target, O_WRONLY | O_NOCTTY | O_CLOEXEC);
        if (a->out_fd < 0)
            return svo_error_set(err, SVO_ERR_IO, "%s: %s", a->path, strerror(errno));
        /* Whatever was swapped in since the lstat is judged again on what was opened. */
        if (fstat(a->out_fd, &st) != 0 || !(S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode))) {
            close(a->out_fd);
            return svo_error_set(err, SVO_ERR_IO, "%s: changed while it was opened; not written",
                                 a->path);
        }
    }
    if (!text && isatty(a->out_fd)) {
        close(a->out_fd);
        return svo_error_set(err, SVO_ERR_IO,
                             "%s: is a terminal; binary output is not written to one (redirect "
                             "it to a file or a pipe)", a->path);
    }
    a->buf_fd = open_buffer();
    int sfd = a->buf_fd >= 0 ? dup(a->buf_fd) : -1;
    a->stream = sfd >= 0 ? fdopen(sfd, "w+b") : NULL;
    if (!a->stream) {
        int e = errno;
        if (sfd >= 0) close(sfd);
        if (a->buf_fd >= 0) close(a->buf_fd);
        close(a->out_fd);
        return svo_error_set(err, SVO_ERR_IO, "%s: cannot buffer the output: %s", a->path,
                             strerror(e));
    }
    snprintf(a->tmp_path, sizeof a->tmp_path, "/proc/self/fd/%d", a->buf_fd);
    a->direct = 1;
    a->active = 1;
    return SVO_OK;
}

static svo_status begin(svo_atomic *a, const char *path, int text, svo_error *err)
{
    memset(a, 0, sizeof *a);
    a->out_fd = a->buf_fd = a->from_fd = -1;
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof a->path)
        return svo_error_set(err, SVO_ERR_ARG, "%s: output path is empty or too long", path);
    memcpy(a->path, path, n + 1);
    if (strcmp(path, "-") == 0)
        return begin_direct(a, STDOUT_FILENO, text, err);

    struct stat st;
    int exists = 0, named_fd = -1;
    svo_status s = resolve_target(a, &st, &exists, &named_fd, err);
    if (s != SVO_OK)
        return s;
    if (named_fd >= 0 || (exists && (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode))))
        return begin_direct(a, named_fd, text, err);
    int linked = strcmp(a->path, a->target) != 0;
    if (exists && !S_ISREG(st.st_mode)) {
        if (linked)
            return svo_error_set(err, SVO_ERR_IO, "%s: its target %s is %s; not replaced",
                                 a->path, a->target, kind_name(st.st_mode));
        return svo_error_set(err, SVO_ERR_IO, "%s: is %s; not replaced", a->path,
                             kind_name(st.st_mode));
    }

    if ((size_t)snprintf(a->tmp_path, sizeof a->tmp_path, "%s.tmp.XXXXXX", a->target) >=
        sizeof a->tmp_path)
        return svo_error_set(err, SVO_ERR_ARG, "%s: output path is too long", path);
    int fd = mkstemp(a->tmp_path);
    if (fd < 0) {
        if (linked)
            return svo_error_set(err, SVO_ERR_IO,
                                 "%s: cannot create a temporary file beside its target %s: %s",
                                 path, a->target, strerror(errno));
        return svo_error_set(err, SVO_ERR_IO, "%s: cannot create a temporary file beside it: %s",
                             path, strerror(errno));
    }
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

svo_status svo_atomic_begin(svo_atomic *a, const char *path, svo_error *err)
{
    return begin(a, path, 0, err);
}

svo_status svo_atomic_begin_text(svo_atomic *a, const char *path, svo_error *err)
{
    return begin(a, path, 1, err);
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

/* Copies the buffer to the device, FIFO or stdout. No fsync: they have nothing to sync. */
static svo_status commit_direct(svo_atomic *a, svo_error *err)
{
    svo_status st = svo_atomic_close_stream(a, err);
    if (a->from_fd == STDOUT_FILENO)
        fflush(stdout); /* whatever the program printed comes first */
    char buf[1 << 16];
    off_t at = 0;
    while (st == SVO_OK) {
        ssize_t n = pread(a->buf_fd, buf, sizeof buf, at);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0)
            st = svo_error_set(err, SVO_ERR_IO, "%s: cannot read the buffered output: %s",
                               a->path, strerror(errno));
        if (n <= 0)
            break;
        at += n;
        for (ssize_t done = 0; done < n && st == SVO_OK;) {
            ssize_t w = write(a->out_fd, buf + done, (size_t)(n - done));
            if (w < 0 && errno == EINTR)
                continue;
            if (w < 0)
                st = svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", a->path,
                                   strerror(errno));
            else
                done += w;
        }
    }
    close(a->buf_fd);
    if (close(a->out_fd) != 0 && st == SVO_OK)
        st = svo_error_set(err, SVO_ERR_IO, "%s: write failed: %s", a->path, strerror(errno));
    a->buf_fd = a->out_fd = -1;
    a->active = 0;
    return st;
}

svo_status svo_atomic_commit(svo_atomic *a, svo_error *err)
{
    if (!a->active)
        return svo_error_set(err, SVO_ERR_ARG, "%s: commit without begin", a->path);
    if (a->direct)
        return commit_direct(a, err);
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
    /* rename replaces a symbolic link or an empty directory put there since begin: what
     * is there now is judged again. */
    struct stat now;
    if (st == SVO_OK && lstat(a->target, &now) == 0 && !S_ISREG(now.st_mode))
        st = svo_error_set(err, SVO_ERR_IO, "%s: became %s while it was written; not replaced",
                           a->path, kind_name(now.st_mode));
    if (st == SVO_OK && rename(a->tmp_path, a->target) != 0)
        st = svo_error_set(err, SVO_ERR_IO, "%s: cannot rename the temporary file into place: %s",
                           a->path, strerror(errno));
    if (st != SVO_OK) {
        svo_atomic_abort(a);
        return st;
    }
    a->active = 0;
    /* Make the rename itself durable. */
    char dir[sizeof a->target];
    dir_of(a->target, dir, sizeof dir);
    fsync_path(dir, O_RDONLY | O_DIRECTORY);
    return SVO_OK;
}

void svo_atomic_abort(svo_atomic *a)
{
    if (a->stream) {
        fclose(a->stream);
        a->stream = NULL;
    }
    if (!a->active)
        return;
    a->active = 0;
    if (!a->direct) {
        unlink(a->tmp_path);
        return;
    }
    close(a->buf_fd);
    close(a->out_fd);
    a->buf_fd = a->out_fd = -1;
}
