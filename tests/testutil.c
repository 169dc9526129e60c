#include "testutil.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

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

void svo_test_camera_ray(const double eye[3], const double target[3], double fov_degrees, int w,
                         int h, int i, int j, double d[3])
{
    double f[3], r[3] = {0.0, 0.0, 0.0}, u[3];
    for (int a = 0; a < 3; a++)
        f[a] = target[a] - eye[a];
    double l = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    for (int a = 0; a < 3; a++)
        f[a] /= l;
    l = sqrt(f[2] * f[2] + f[0] * f[0]);
    if (l < 1e-12) {
        r[0] = 1.0;
    } else {
        r[0] = -f[2] / l;
        r[2] = f[0] / l;
    }
    u[0] = r[1] * f[2] - r[2] * f[1];
    u[1] = r[2] * f[0] - r[0] * f[2];
    u[2] = r[0] * f[1] - r[1] * f[0];
    double th = tan(fov_degrees * M_PI / 360.0);
    double sx = (2.0 * (i + 0.5) / w - 1.0) * th * w / h;
    double sy = (1.0 - 2.0 * (j + 0.5) / h) * th;
    for (int a = 0; a < 3; a++)
        d[a] = f[a] + r[a] * sx + u[a] * sy;
}

float *svo_test_read_pfm(const char *path, int *w, int *h)
{
    return svo_test_read_pfm_channels(path, 1, w, h);
}

float *svo_test_read_pfm_channels(const char *path, int channels, int *w, int *h)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return NULL;
    char magic[3] = {0};
    double scale = 0;
    float *img = NULL;
    if (fscanf(fp, "%2s %d %d %lf", magic, w, h, &scale) == 4 &&
        strcmp(magic, channels == 3 ? "PF" : "Pf") == 0 && (channels == 1 || channels == 3) &&
        scale == -1.0 && fgetc(fp) == '\n' && *w > 0 && *h > 0) {
        size_t row = (size_t)*w * (size_t)channels;
        img = malloc(row * (size_t)*h * sizeof(float));
        for (int j = *h - 1; img && j >= 0; j--)
            if (fread(img + (size_t)j * row, sizeof(float), row, fp) != row) {
                free(img);
                img = NULL;
            }
        if (img && fgetc(fp) != EOF) {
            free(img);
            img = NULL;
        }
    }
    fclose(fp);
    return img;
}

static uint64_t rnd_state = 0x2545f4914f6cdd1dull;

double svo_test_rnd(void)
{
    rnd_state ^= rnd_state << 13;
    rnd_state ^= rnd_state >> 7;
    rnd_state ^= rnd_state << 17;
    return (double)(rnd_state >> 11) / 9007199254740992.0;
}
