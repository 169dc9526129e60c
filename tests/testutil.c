#include "testutil.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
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

const char *svo_test_bin(const char *name)
{
    static char bufs[8][1024];
    static int next;
    char *b = bufs[next++ & 7];
    const char *dir = getenv("SVO_BINARY_DIR");
    snprintf(b, sizeof bufs[0], "%s/bin/%s", dir ? dir : ".", name);
    return b;
}

int svo_test_allow_no_gl(void)
{
    const char *e = getenv("SVO_TEST_ALLOW_NO_GL");
    return e && *e == '1';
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

unsigned char *svo_test_read_file(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc(n > 0 ? (size_t)n : 1);
    if (b && n > 0 && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    *size = (size_t)n;
    return b;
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

static uint64_t rnd_state = 0x2545f4914f6cdd1dull;

void svo_test_rnd_seed(uint64_t seed)
{
    rnd_state = seed;
}

double svo_test_rnd(void)
{
    rnd_state ^= rnd_state << 13;
    rnd_state ^= rnd_state >> 7;
    rnd_state ^= rnd_state << 17;
    return (double)(rnd_state >> 11) / 9007199254740992.0;
}
