/* test_atomic.c - atomic output: replace, fail without touching the target, leave no
 * temporary file, abort. A write failure is made real with RLIMIT_FSIZE in a child.
 * What is at the path decides how it is written: a symbolic link's target is replaced
 * (the temp file beside the target), a FIFO, character device, terminal, "-" or
 * /dev/stdout written directly, a directory, socket or block device refused. */
#define _XOPEN_SOURCE 600 /* posix_openpt, grantpt, unlockpt, ptsname */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include "formats_fixture.h"
#include "svo_atomic.h"
#include "svo_build.h"
#include "svo_packed.h"
#include "svo_volume.h"
#include "testutil.h"

/* Names in dir other than "." and ".."; fills `names` (joined by spaces) for messages. */
static int list_dir(const char *dir, char *names, size_t cap)
{
    DIR *d = opendir(dir);
    int n = 0;
    names[0] = 0;
    if (!d)
        return -1;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        n++;
        size_t used = strlen(names);
        snprintf(names + used, cap - used, "%s%s", used ? " " : "", e->d_name);
    }
    closedir(d);
    return n;
}

static void make_dir(const char *path)
{
    CHECKF(mkdir(path, 0777) == 0 || errno == EEXIST, "mkdir %s: %s", path, strerror(errno));
}

/* A volume of `bricks` full bricks along x, each filled with `value`. */
static void make_volume(svo_volume *v, int bricks, float value)
{
    int32_t dims[3] = {8 * bricks, 8, 8};
    svo_error err = {0};
    CHECK(svo_volume_init(v, dims, &err) == SVO_OK);
    float vals[512];
    for (int i = 0; i < 512; i++)
        vals[i] = value + (float)(i % 7);
    for (int b = 0; b < bricks; b++) {
        int32_t c[3] = {b, 0, 0};
        CHECK(svo_volume_add_brick(v, c, vals, &err) == SVO_OK);
    }
}

static int same_file(const char *path, const unsigned char *bytes, size_t n)
{
    size_t got;
    unsigned char *b = svo_test_read_file(path, &got);
    int same = b && got == n && memcmp(b, bytes, n) == 0;
    free(b);
    return same;
}

static void test_replace(void)
{
    char dir[800], names[4096];
    snprintf(dir, sizeof dir, "%s/replace", svo_test_tmpdir());
    make_dir(dir);
    char path[900];
    snprintf(path, sizeof path, "%s/a.svol", dir);
    svo_volume a = {0}, b = {0}, back = {0};
    make_volume(&a, 2, 1.0f);
    make_volume(&b, 3, 5.0f);
    svo_error err = {0};
    CHECK(svo_volume_write(path, &a, NULL, &err) == SVO_OK);
    CHECK(svo_volume_write(path, &b, NULL, &err) == SVO_OK);
    CHECKF(svo_volume_read(path, NULL, &back, NULL, &err) == SVO_OK, "%s", err.message);
    CHECK(back.brick_count == 3 && back.brick_values[0] == 5.0f);
    CHECKF(list_dir(dir, names, sizeof names) == 1, "left in %s: %s", dir, names);
    /* Outputs are ordinary files: the umask decides, not mkstemp's 0600. */
    mode_t old = umask(022);
    CHECK(svo_volume_write(path, &a, NULL, &err) == SVO_OK);
    umask(old);
    struct stat st;
    CHECK(stat(path, &st) == 0 && (st.st_mode & 0777) == 0644);
    svo_volume_free(&a);
    svo_volume_free(&b);
    svo_volume_free(&back);
}

static void test_missing_dir_and_dir_target(void)
{
    char path[900], names[4096];
    svo_volume v = {0};
    make_volume(&v, 1, 1.0f);
    svo_error err = {0};
    snprintf(path, sizeof path, "%s/no-such-dir/a.svol", svo_test_tmpdir());
    svo_status st = svo_volume_write(path, &v, NULL, &err);
    CHECKF(st == SVO_ERR_IO && err.status == SVO_ERR_IO && fx_msg_ok(err.message, path, 0),
           "write into a missing dir: %d \"%s\"", (int)st, err.message);
    char missing[900];
    snprintf(missing, sizeof missing, "%s/no-such-dir", svo_test_tmpdir());
    CHECK(!fx_exists(missing));

    /* A directory at the target path: the rename fails, the directory and its parent stay
     * as they were. */
    char dir[800];
    snprintf(dir, sizeof dir, "%s/dirtarget", svo_test_tmpdir());
    make_dir(dir);
    snprintf(path, sizeof path, "%s/out.svo", dir);
    make_dir(path);
    svo_packed p = {0};
    CHECK(svo_build(&v, NULL, &p, NULL, &err) == SVO_OK);
    st = svo_packed_write(path, &p, NULL, &err);
    CHECKF(st == SVO_ERR_IO && fx_msg_ok(err.message, path, 0), "write over a directory: %d \"%s\"", (int)st,
           err.message);
    struct stat sb;
    CHECK(stat(path, &sb) == 0 && S_ISDIR(sb.st_mode));
    CHECKF(list_dir(dir, names, sizeof names) == 1, "left in %s: %s", dir, names);
    CHECK(svo_volume_write("", &v, NULL, &err) == SVO_ERR_ARG);
    svo_packed_free(&p);
    svo_volume_free(&v);
}

/* In a child limited to 64 KiB files with SIGXFSZ ignored, writes of a few hundred KiB fail
 * with EFBIG; the parent then finds both targets exactly as they were. */
static void test_failing_write(void)
{
    char dir[800], vpath[900], ppath[900], names[4096];
    snprintf(dir, sizeof dir, "%s/efbig", svo_test_tmpdir());
    make_dir(dir);
    snprintf(vpath, sizeof vpath, "%s/target.svol", dir);
    snprintf(ppath, sizeof ppath, "%s/target.svo", dir);
    svo_volume small = {0}, big = {0};
    make_volume(&small, 1, 2.0f);
    make_volume(&big, 200, 3.0f); /* 200 * 2060 bytes raw */
    svo_packed psmall = {0}, pbig = {0};
    svo_error err = {0};
    CHECK(svo_build(&small, NULL, &psmall, NULL, &err) == SVO_OK);
    CHECK(svo_build(&big, NULL, &pbig, NULL, &err) == SVO_OK);
    /* Make pbig's array big on disk: 200 distinct bricks of varying voxels. */
    CHECK(svo_volume_write(vpath, &small, NULL, &err) == SVO_OK);
    CHECK(svo_packed_write(ppath, &psmall, NULL, &err) == SVO_OK);
    size_t vn, pn;
    unsigned char *vbefore = svo_test_read_file(vpath, &vn), *pbefore = svo_test_read_file(ppath, &pn);
    CHECKF(4 * pbig.int_count > 64 * 1024, "the big tree is only %zu ints", pbig.int_count);

    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        long failed_before = svo_test_failures;
        signal(SIGXFSZ, SIG_IGN);
        struct rlimit rl = {64 * 1024, 64 * 1024};
        if (setrlimit(RLIMIT_FSIZE, &rl) != 0)
            _exit(3);
        svo_write_options raw = {0};
        raw.zlib_level = -1;
        svo_error e = {0};
        svo_status st = svo_volume_write(vpath, &big, &raw, &e);
        CHECKF(st == SVO_ERR_IO && fx_msg_ok(e.message, vpath, 0) && strstr(e.message, strerror(EFBIG)),
               "volume over the limit: %d \"%s\"", (int)st, e.message);
        st = svo_packed_write(ppath, &pbig, &raw, &e);
        CHECKF(st == SVO_ERR_IO && fx_msg_ok(e.message, ppath, 0) && strstr(e.message, strerror(EFBIG)),
               "tree over the limit: %d \"%s\"", (int)st, e.message);
        fflush(NULL);
        _exit(svo_test_failures != failed_before ? 1 : 0);
    }
    int status = 0;
    CHECK(pid > 0 && waitpid(pid, &status, 0) == pid);
    CHECKF(WIFEXITED(status) && WEXITSTATUS(status) == 0, "child status %d", status);
    CHECK(same_file(vpath, vbefore, vn));
    CHECK(same_file(ppath, pbefore, pn));
    CHECKF(list_dir(dir, names, sizeof names) == 2, "left in %s: %s", dir, names);
    /* Without the limit the same writes go through. */
    CHECK(svo_volume_write(vpath, &big, NULL, &err) == SVO_OK);
    CHECK(svo_packed_write(ppath, &pbig, NULL, &err) == SVO_OK);
    CHECKF(list_dir(dir, names, sizeof names) == 2, "left in %s: %s", dir, names);
    free(vbefore);
    free(pbefore);
    svo_packed_free(&psmall);
    svo_packed_free(&pbig);
    svo_volume_free(&small);
    svo_volume_free(&big);
}

static void test_atomic_api(void)
{
    char dir[800], path[900], names[4096];
    snprintf(dir, sizeof dir, "%s/api", svo_test_tmpdir());
    make_dir(dir);
    snprintf(path, sizeof path, "%s/t.bin", dir);
    CHECK(fx_write_file(path, "original", 8) == 0);
    svo_error err = {0};

    /* Abort: the temp file exists while writing, is gone after, the target is untouched. */
    svo_atomic a;
    CHECK(svo_atomic_begin(&a, path, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "replacement", 11, &err) == SVO_OK);
    CHECK(strncmp(a.tmp_path, path, strlen(path)) == 0 && strstr(a.tmp_path, ".tmp.") && fx_exists(a.tmp_path));
    CHECKF(list_dir(dir, names, sizeof names) == 2, "during a write: %s", names);
    svo_atomic_abort(&a);
    CHECK(!fx_exists(a.tmp_path));
    CHECK(same_file(path, (const unsigned char *)"original", 8));
    svo_atomic_abort(&a); /* twice is safe */
    CHECK(svo_atomic_commit(&a, &err) == SVO_ERR_ARG);
    CHECK(svo_atomic_write(&a, "x", 1, &err) == SVO_ERR_ARG);
    CHECK(same_file(path, (const unsigned char *)"original", 8));
    CHECKF(list_dir(dir, names, sizeof names) == 1, "after abort: %s", names);

    /* write_at fills in a header last. */
    CHECK(svo_atomic_begin(&a, path, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "hello world", 11, &err) == SVO_OK);
    CHECK(svo_atomic_write_at(&a, 0, "J", 1, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "!", 1, &err) == SVO_OK);
    CHECK(svo_atomic_commit(&a, &err) == SVO_OK);
    CHECK(same_file(path, (const unsigned char *)"Jello world!", 12));
    svo_atomic_abort(&a); /* after a commit: a no-op, the target stays */
    CHECK(same_file(path, (const unsigned char *)"Jello world!", 12));

    /* Another writer fills the temp file by path (the OpenVDB route). */
    CHECK(svo_atomic_begin(&a, path, &err) == SVO_OK);
    CHECK(svo_atomic_close_stream(&a, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "x", 1, &err) == SVO_ERR_ARG);
    CHECK(fx_write_file(a.tmp_path, "by path", 7) == 0);
    CHECK(same_file(path, (const unsigned char *)"Jello world!", 12));
    CHECK(svo_atomic_commit(&a, &err) == SVO_OK);
    CHECK(same_file(path, (const unsigned char *)"by path", 7));
    CHECKF(list_dir(dir, names, sizeof names) == 1, "after commit: %s", names);

    /* Closed stream, then abort: the temp file still goes. */
    CHECK(svo_atomic_begin(&a, path, &err) == SVO_OK);
    CHECK(svo_atomic_close_stream(&a, &err) == SVO_OK);
    svo_atomic_abort(&a);
    CHECKF(list_dir(dir, names, sizeof names) == 1, "after abort of a closed stream: %s", names);

    /* A failed commit (the target became a directory while it was written) removes the
     * temp file and leaves the directory. */
    char sub[950];
    snprintf(sub, sizeof sub, "%s/d", dir);
    CHECK(svo_atomic_begin(&a, sub, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "x", 1, &err) == SVO_OK);
    make_dir(sub);
    CHECK(svo_atomic_commit(&a, &err) == SVO_ERR_IO && fx_msg_ok(err.message, sub, 0));
    CHECKF(list_dir(dir, names, sizeof names) == 2, "after a failed commit: %s", names);
    struct stat sb;
    CHECK(lstat(sub, &sb) == 0 && S_ISDIR(sb.st_mode));
    svo_atomic_abort(&a);

    /* Nor is a symbolic link put there meanwhile replaced: it stays, pointing where it did. */
    char lnk[950];
    snprintf(lnk, sizeof lnk, "%s/l", dir);
    CHECK(svo_atomic_begin(&a, lnk, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "x", 1, &err) == SVO_OK);
    CHECK(symlink("t.bin", lnk) == 0);
    CHECKF(svo_atomic_commit(&a, &err) == SVO_ERR_IO && fx_msg_ok(err.message, lnk, 0),
           "\"%s\"", err.message);
    CHECK(lstat(lnk, &sb) == 0 && S_ISLNK(sb.st_mode));
    CHECK(same_file(path, (const unsigned char *)"by path", 7));
    CHECKF(list_dir(dir, names, sizeof names) == 3, "after a failed commit: %s", names);
}

/* ---- What is at the path. */

/* path is a symbolic link whose readlink is `to`. */
static int is_link_to(const char *path, const char *to)
{
    char got[4096];
    ssize_t n = readlink(path, got, sizeof got - 1);
    if (n < 0)
        return 0;
    got[n] = 0;
    return strcmp(got, to) == 0;
}

/* Writes "header body" (the header filled in last, as the formats do) and commits. */
static svo_status write_sample(const char *path, int text, svo_error *err)
{
    svo_atomic a;
    svo_status s = text ? svo_atomic_begin_text(&a, path, err) : svo_atomic_begin(&a, path, err);
    if (s != SVO_OK)
        return s;
    if ((s = svo_atomic_write(&a, "XXXXXX body\n", 12, err)) != SVO_OK ||
        (s = svo_atomic_write_at(&a, 0, "header", 6, err)) != SVO_OK) {
        svo_atomic_abort(&a);
        return s;
    }
    return svo_atomic_commit(&a, err);
}
#define SAMPLE "header body\n"
#define SAMPLE_N 12

static void test_symlinks(void)
{
    char base[800], real[850], lnk[900], tgt[900], names[4096];
    snprintf(base, sizeof base, "%s/links", svo_test_tmpdir());
    snprintf(real, sizeof real, "%s/real", base);
    make_dir(base);
    make_dir(real);
    svo_error err = {0};

    /* An existing target in another directory: the temp file is made beside it, the link
     * stays a link, the target gets the bytes. */
    snprintf(tgt, sizeof tgt, "%s/t.bin", real);
    snprintf(lnk, sizeof lnk, "%s/link.bin", base);
    CHECK(fx_write_file(tgt, "old", 3) == 0);
    CHECK(symlink("real/t.bin", lnk) == 0);
    svo_atomic a;
    CHECK(svo_atomic_begin(&a, lnk, &err) == SVO_OK);
    CHECKF(strcmp(a.target, lnk) != 0 && strncmp(a.tmp_path, a.target, strlen(a.target)) == 0,
           "target %s, temp %s", a.target, a.tmp_path);
    CHECKF(list_dir(real, names, sizeof names) == 2, "beside the target while writing: %s", names);
    CHECKF(list_dir(base, names, sizeof names) == 2, "beside the link while writing: %s", names);
    CHECK(svo_atomic_write(&a, SAMPLE, SAMPLE_N, &err) == SVO_OK);
    CHECK(svo_atomic_commit(&a, &err) == SVO_OK);
    CHECK(is_link_to(lnk, "real/t.bin"));
    CHECK(same_file(tgt, (const unsigned char *)SAMPLE, SAMPLE_N));
    CHECKF(list_dir(real, names, sizeof names) == 1, "left beside the target: %s", names);

    /* A chain of links, absolute and relative. */
    char lnk2[900];
    snprintf(lnk2, sizeof lnk2, "%s/chain.bin", base);
    CHECK(symlink(lnk, lnk2) == 0);
    CHECK(fx_write_file(tgt, "old", 3) == 0);
    CHECKF(write_sample(lnk2, 0, &err) == SVO_OK, "%s", err.message);
    CHECK(is_link_to(lnk2, lnk) && is_link_to(lnk, "real/t.bin"));
    CHECK(same_file(tgt, (const unsigned char *)SAMPLE, SAMPLE_N));

    /* A dangling link: the target is created, the link now leads to it. */
    char dang[900], dtgt[900];
    snprintf(dang, sizeof dang, "%s/dangling.bin", base);
    snprintf(dtgt, sizeof dtgt, "%s/new.bin", real);
    CHECK(symlink("real/new.bin", dang) == 0);
    CHECKF(write_sample(dang, 0, &err) == SVO_OK, "%s", err.message);
    CHECK(is_link_to(dang, "real/new.bin"));
    CHECK(same_file(dtgt, (const unsigned char *)SAMPLE, SAMPLE_N));

    /* A dangling link into a missing directory: refused, naming the link and the
     * directory; nothing is created. */
    char nodir[900];
    snprintf(nodir, sizeof nodir, "%s/nodir.bin", base);
    CHECK(symlink("missing/x.bin", nodir) == 0);
    CHECKF(write_sample(nodir, 0, &err) == SVO_ERR_IO && fx_msg_ok(err.message, nodir, 0) &&
               strstr(err.message, "missing"),
           "\"%s\"", err.message);
    CHECK(is_link_to(nodir, "missing/x.bin"));

    /* A loop of links is an error, not a hang. */
    char loop1[900], loop2[900];
    snprintf(loop1, sizeof loop1, "%s/loop1", base);
    snprintf(loop2, sizeof loop2, "%s/loop2", base);
    CHECK(symlink("loop2", loop1) == 0 && symlink("loop1", loop2) == 0);
    CHECKF(write_sample(loop1, 0, &err) == SVO_ERR_IO && fx_msg_ok(err.message, loop1, 0),
           "\"%s\"", err.message);
    CHECK(is_link_to(loop1, "loop2"));

    /* A link to a directory is refused; the directory stays empty. */
    char dl[900];
    snprintf(dl, sizeof dl, "%s/dir.bin", base);
    CHECK(symlink("real", dl) == 0);
    CHECKF(write_sample(dl, 0, &err) == SVO_ERR_IO && fx_msg_ok(err.message, dl, 0) &&
               strstr(err.message, "directory"),
           "\"%s\"", err.message);
    CHECK(is_link_to(dl, "real"));
    CHECKF(list_dir(real, names, sizeof names) == 2, "in %s: %s", real, names);
    CHECKF(list_dir(base, names, sizeof names) == 8, "in %s: %s", base, names);
}

/* A child that reads `fifo` to EOF into `out`; returns its pid. */
static pid_t fifo_reader(const char *fifo, const char *out)
{
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        alarm(30);
        int in = open(fifo, O_RDONLY);
        int o = open(out, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        char b[4096];
        ssize_t n;
        while (in >= 0 && o >= 0 && (n = read(in, b, sizeof b)) > 0)
            if (write(o, b, (size_t)n) != n)
                _exit(2);
        _exit(in >= 0 && o >= 0 ? 0 : 1);
    }
    return pid;
}

static int reaped_ok(pid_t pid)
{
    int status = 0;
    return pid > 0 && waitpid(pid, &status, 0) == pid && WIFEXITED(status) &&
           WEXITSTATUS(status) == 0;
}

static void test_fifo_and_devices(void)
{
    char base[800], fifo[900], got[900], lnk[900], names[4096];
    snprintf(base, sizeof base, "%s/direct", svo_test_tmpdir());
    make_dir(base);
    snprintf(fifo, sizeof fifo, "%s/pipe.bin", base);
    snprintf(got, sizeof got, "%s/got", base);
    CHECK(mkfifo(fifo, 0600) == 0);
    svo_error err = {0};

    /* A FIFO: the reader gets the bytes, header filled in last included; no temp file. */
    alarm(60);
    pid_t pid = fifo_reader(fifo, got);
    svo_atomic a;
    CHECKF(svo_atomic_begin(&a, fifo, &err) == SVO_OK, "%s", err.message);
    CHECK(a.direct);
    list_dir(base, names, sizeof names);
    CHECKF(!strstr(names, ".tmp."), "while writing a FIFO: %s", names);
    CHECK(svo_atomic_write(&a, "XXXXXX body\n", 12, &err) == SVO_OK);
    CHECK(svo_atomic_write_at(&a, 0, "header", 6, &err) == SVO_OK);
    CHECKF(svo_atomic_commit(&a, &err) == SVO_OK, "%s", err.message);
    CHECK(reaped_ok(pid));
    CHECK(same_file(got, (const unsigned char *)SAMPLE, SAMPLE_N));
    struct stat sb;
    CHECK(lstat(fifo, &sb) == 0 && S_ISFIFO(sb.st_mode));

    /* Through a link, and by path (the OpenVDB route) */
    snprintf(lnk, sizeof lnk, "%s/link.bin", base);
    CHECK(symlink("pipe.bin", lnk) == 0);
    pid = fifo_reader(fifo, got);
    CHECKF(svo_atomic_begin(&a, lnk, &err) == SVO_OK, "%s", err.message);
    CHECK(svo_atomic_close_stream(&a, &err) == SVO_OK);
    CHECK(fx_write_file(a.tmp_path, "by path", 7) == 0);
    CHECKF(svo_atomic_commit(&a, &err) == SVO_OK, "%s", err.message);
    CHECK(reaped_ok(pid));
    CHECK(same_file(got, (const unsigned char *)"by path", 7));
    CHECK(is_link_to(lnk, "pipe.bin"));
    CHECK(lstat(fifo, &sb) == 0 && S_ISFIFO(sb.st_mode));

    /* Abort: the reader gets nothing, not a partial file. */
    pid = fifo_reader(fifo, got);
    CHECK(svo_atomic_begin(&a, fifo, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "partial", 7, &err) == SVO_OK);
    svo_atomic_abort(&a);
    CHECK(reaped_ok(pid));
    CHECK(same_file(got, (const unsigned char *)"", 0));
    CHECKF(list_dir(base, names, sizeof names) == 3, "after the FIFO writes: %s", names);
    alarm(0);

    /* A character device through a link made here: written, the link and the device stay.
     * As root the device is a null node made here: a mistake must not replace /dev/null. */
    char null_link[900], dev[900];
    snprintf(null_link, sizeof null_link, "%s/null.bin", base);
    snprintf(dev, sizeof dev, "%s/null", base);
    int have_dev = 1;
    if (geteuid() != 0) {
        snprintf(dev, sizeof dev, "/dev/null");
    } else if (mknod(dev, S_IFCHR | 0666, makedev(1, 3)) != 0 ||
               fx_write_file(dev, "x", 1) != 0) {
        printf("test_atomic: character device case skipped (a null node here: %s)\n",
               strerror(errno));
        have_dev = 0;
    }
    if (have_dev) {
        CHECK(symlink(dev, null_link) == 0);
        CHECKF(write_sample(null_link, 0, &err) == SVO_OK, "%s", err.message);
        CHECKF(write_sample(dev, 0, &err) == SVO_OK, "%s", err.message);
        CHECK(is_link_to(null_link, dev));
        CHECK(stat(dev, &sb) == 0 && S_ISCHR(sb.st_mode));
        list_dir(base, names, sizeof names);
        CHECKF(!strstr(names, ".tmp."), "after %s: %s", dev, names);
    }

    /* A socket and a block device are never replaced. */
    char sock[900];
    snprintf(sock, sizeof sock, "%s/sock.bin", base);
    int sfd = socket(AF_UNIX, SOCK_STREAM, 0);
    struct sockaddr_un sa = {0};
    sa.sun_family = AF_UNIX;
    if (sfd >= 0 && strlen(sock) < sizeof sa.sun_path) {
        memcpy(sa.sun_path, sock, strlen(sock) + 1);
        CHECK(bind(sfd, (struct sockaddr *)&sa, sizeof sa) == 0);
        CHECKF(write_sample(sock, 0, &err) == SVO_ERR_IO && fx_msg_ok(err.message, sock, 0) &&
                   strstr(err.message, "socket"),
               "\"%s\"", err.message);
        CHECK(lstat(sock, &sb) == 0 && S_ISSOCK(sb.st_mode));
        close(sfd);
    } else {
        printf("test_atomic: socket case skipped (%s too long or no socket)\n", sock);
    }
    char blk[900];
    snprintf(blk, sizeof blk, "%s/blk.bin", base);
    if (mknod(blk, S_IFBLK | 0600, makedev(7, 200)) == 0) {
        CHECKF(write_sample(blk, 0, &err) == SVO_ERR_IO && fx_msg_ok(err.message, blk, 0) &&
                   strstr(err.message, "block device"),
               "\"%s\"", err.message);
        CHECK(lstat(blk, &sb) == 0 && S_ISBLK(sb.st_mode));
    } else {
        printf("test_atomic: block device case skipped (mknod: %s)\n", strerror(errno));
    }
    list_dir(base, names, sizeof names);
    CHECKF(!strstr(names, ".tmp."), "after the refusals: %s", names);
}

/* Reads what is waiting on fd within a second into buf (NUL-terminated). */
static size_t read_waiting(int fd, char *buf, size_t cap)
{
    size_t got = 0;
    struct pollfd p = {fd, POLLIN, 0};
    while (got + 1 < cap && poll(&p, 1, 1000) > 0 && (p.revents & POLLIN)) {
        ssize_t n = read(fd, buf + got, cap - 1 - got);
        if (n <= 0)
            break;
        got += (size_t)n;
    }
    buf[got] = 0;
    return got;
}

static void test_terminal(void)
{
    int m = posix_openpt(O_RDWR | O_NOCTTY);
    const char *slave = m >= 0 && grantpt(m) == 0 && unlockpt(m) == 0 ? ptsname(m) : NULL;
    if (!slave) {
        printf("test_atomic: terminal case skipped (no pseudo-terminal: %s)\n", strerror(errno));
        if (m >= 0)
            close(m);
        return;
    }
    char path[300];
    snprintf(path, sizeof path, "%s", slave);
    /* The slave stays open here so that closing the writer's copy hangs nothing up. */
    int keep = open(path, O_RDWR | O_NOCTTY);
    svo_error err = {0};
    CHECKF(write_sample(path, 0, &err) == SVO_ERR_IO && fx_msg_ok(err.message, path, 0) &&
               strstr(err.message, "terminal"),
           "binary to a terminal: \"%s\"", err.message);
    char buf[256];
    CHECKF(read_waiting(m, buf, sizeof buf) == 0, "the terminal got \"%s\"", buf);
    CHECKF(write_sample(path, 1, &err) == SVO_OK, "text to a terminal: %s", err.message);
    read_waiting(m, buf, sizeof buf);
    CHECKF(strncmp(buf, "header body", 11) == 0, "the terminal got \"%s\"", buf);
    if (keep >= 0)
        close(keep);
    close(m);
}

/* "-", /dev/fd/1 and a link to /proc/self/fd/1 write this process's standard output,
 * whatever it is: a pipe, or a regular file it appends to (the shell's ">>"), which keeps
 * its inode. (Not /dev/stdout by name: a mistake would replace the system's link.) */
static void test_stdout(void)
{
    char out[900], lnk[900];
    snprintf(out, sizeof out, "%s/stdout.txt", svo_test_tmpdir());
    snprintf(lnk, sizeof lnk, "%s/stdout-link.bin", svo_test_tmpdir());
    CHECK(symlink("/proc/self/fd/1", lnk) == 0);
    CHECK(fx_write_file(out, "before\n", 7) == 0);
    struct stat before, after;
    CHECK(stat(out, &before) == 0);
    const char *names[3] = {"-", "/dev/fd/1", lnk};
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        int fd = open(out, O_WRONLY | O_APPEND);
        if (fd < 0 || dup2(fd, STDOUT_FILENO) < 0)
            _exit(3);
        long failed_before = svo_test_failures;
        svo_error e = {0};
        for (int i = 0; i < 3; i++)
            CHECKF(write_sample(names[i], 0, &e) == SVO_OK, "%s: %s", names[i], e.message);
        _exit(svo_test_failures != failed_before ? 1 : 0);
    }
    CHECK(reaped_ok(pid));
    CHECK(same_file(out, (const unsigned char *)"before\n" SAMPLE SAMPLE SAMPLE, 7 + 3 * SAMPLE_N));
    CHECK(stat(out, &after) == 0 && after.st_ino == before.st_ino);
    CHECK(is_link_to(lnk, "/proc/self/fd/1"));

    /* A pipe. */
    int p[2];
    CHECK(pipe(p) == 0);
    fflush(NULL);
    pid = fork();
    if (pid == 0) {
        close(p[0]);
        if (dup2(p[1], STDOUT_FILENO) < 0)
            _exit(3);
        svo_error e = {0};
        _exit(write_sample("-", 0, &e) == SVO_OK && write_sample(lnk, 0, &e) == SVO_OK ? 0 : 1);
    }
    close(p[1]);
    char buf[256];
    size_t got = 0;
    ssize_t n;
    while ((n = read(p[0], buf + got, sizeof buf - 1 - got)) > 0)
        got += (size_t)n;
    close(p[0]);
    buf[got] = 0;
    CHECK(reaped_ok(pid));
    CHECKF(got == 2 * SAMPLE_N && strcmp(buf, SAMPLE SAMPLE) == 0, "the pipe got \"%s\"", buf);
}

int main(void)
{
    test_replace();
    test_missing_dir_and_dir_target();
    test_failing_write();
    test_atomic_api();
    test_symlinks();
    test_fifo_and_devices();
    test_terminal();
    test_stdout();
    return svo_test_finish("test_atomic");
}
