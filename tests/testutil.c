#include "testutil.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

long svo_test_checks;
long svo_test_failures;

static char tmpdir[512];

static void remove_tmpdir(void)
{
    if (tmpdir[0] && svo_test_failures == 0) {
        char cmd[600];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", tmpdir);
    }
}

const char *svo_test_tmpdir(void)
{
    if (!tmpdir[0]) {
        const char *base = getenv("TMPDIR");
        snprintf(tmpdir, sizeof tmpdir, "%s/svo-test-XXXXXX", base && *base ? base : "/tmp");
        if (!mkdtemp(tmpdir)) {
            perror("mkdtemp");
            exit(1);
        }
        atexit(remove_tmpdir);
    }
    return tmpdir;
}

const char *svo_test_path(const char *name)
{
    static char bufs[8][768];
    static int next;
    char *b = bufs[next++ & 7];
    snprintf(b, sizeof bufs[0], "%s/%s", svo_test_tmpdir(), name);
    return b;
}

int svo_test_finish(const char *name)
{
    printf("%s: %ld checks, %ld failed\n", name, svo_test_checks, svo_test_failures);
    if (svo_test_checks == 0) {
        printf("%s: no check ran\n", name);
        return 1;
    }
    return svo_test_failures ? 1 : 0;
}

int svo_test_skip(const char *name, const char *reason)
{
    printf("%s: skipped: %s\n", name, reason);
    return 77;
}

int svo_test_run(const char *command, const char **output)
{
    static char buf[65536];
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "%s 2>&1", command);
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    size_t n = fread(buf, 1, sizeof buf - 1, p);
    /* Drain the rest so the child never blocks on a full pipe. */
    char sink[4096];
    while (fread(sink, 1, sizeof sink, p) > 0) {
    }
    buf[n] = 0;
    int st = pclose(p);
    if (output)
        *output = buf;
    if (st == -1 || !WIFEXITED(st))
        return -1;
    return WEXITSTATUS(st);
}
