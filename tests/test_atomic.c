/* test_atomic.c - atomic output: replace, fail without touching the target, leave no
 * temporary file, abort. A write failure is made real with RLIMIT_FSIZE in a child. */
#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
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
    unsigned char *b = fx_read_file(path, &got);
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
    unsigned char *vbefore = fx_read_file(vpath, &vn), *pbefore = fx_read_file(ppath, &pn);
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

    /* A failed commit (the target became a directory) removes the temp file. */
    char sub[950];
    snprintf(sub, sizeof sub, "%s/d", dir);
    make_dir(sub);
    CHECK(svo_atomic_begin(&a, sub, &err) == SVO_OK);
    CHECK(svo_atomic_write(&a, "x", 1, &err) == SVO_OK);
    CHECK(svo_atomic_commit(&a, &err) == SVO_ERR_IO && fx_msg_ok(err.message, sub, 0));
    CHECKF(list_dir(dir, names, sizeof names) == 2, "after a failed commit: %s", names);
    svo_atomic_abort(&a);
}

int main(void)
{
    test_replace();
    test_missing_dir_and_dir_target();
    test_failing_write();
    test_atomic_api();
    return svo_test_finish("test_atomic");
}
