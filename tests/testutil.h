/* testutil.h - the few helpers every test shares.
 *
 *   CHECK(x == 3);                     // counts, prints file:line and the expression on failure
 *   CHECKF(err < 1e-6, "err %g", err); // with a formatted detail
 *   return svo_test_finish("test_noise");
 *
 * Exit code 77 tells ctest a test was skipped (svo_test_skip).
 */
#ifndef SVO_TESTUTIL_H
#define SVO_TESTUTIL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

extern long svo_test_checks;
extern long svo_test_failures;

#define CHECK(cond) CHECKF(cond, "%s", "")
#define CHECKF(cond, ...)                                                                   \
    do {                                                                                    \
        svo_test_checks++;                                                                  \
        if (!(cond)) {                                                                      \
            svo_test_failures++;                                                            \
            if (svo_test_failures <= 50) {                                                  \
                fprintf(stderr, "%s:%d: CHECK failed: %s: ", __FILE__, __LINE__, #cond);    \
                fprintf(stderr, __VA_ARGS__);                                               \
                fprintf(stderr, "\n");                                                      \
            }                                                                               \
        }                                                                                   \
    } while (0)

/* Prints "NAME: N checks, M failed" and returns the exit code (0 only when at least one
 * check ran and none failed). */
int svo_test_finish(const char *name);

/* Prints the reason and returns 77. */
int svo_test_skip(const char *name, const char *reason);

/* A fresh directory under $TMPDIR (or /tmp) for this process; removed at exit when the
 * test passed. Returns its path (static storage). */
const char *svo_test_tmpdir(void);

/* Joins the temp dir and a file name into a static rotating buffer. */
const char *svo_test_path(const char *name);

/* $SVO_BINARY_DIR/bin/NAME ("./bin/NAME" when unset): a tool under test. Static rotating
 * buffer, as svo_test_path. */
const char *svo_test_bin(const char *name);

/* 1 when SVO_TEST_ALLOW_NO_GL=1: a test that finds no headless OpenGL skips, not fails. */
int svo_test_allow_no_gl(void);

/* The whole file (malloc'd, at least 1 byte), its size in *size; NULL when it cannot be
 * opened (*size untouched) or read. */
unsigned char *svo_test_read_file(const char *path, size_t *size);

/* Runs a shell command, returns its exit status (or -1); stdout+stderr of it go to
 * *output (static buffer, NUL-terminated, truncated at 64 KiB) when output is not NULL. */
int svo_test_run(const char *command, const char **output);

/* The next three are the oracles' (tests/oracles/) under the names tests call them by, so
 * they exist only where the oracles are built (SVO_WITH_VIEWER). */

/* svo_oracle_camera_ray of svo_oracle_camera_init(eye, target, fov, w, h): pixel (i, j)'s
 * ray through the image plane at distance 1 (svo_oracle_ray.h). */
void svo_test_camera_ray(const double eye[3], const double target[3], double fov_degrees, int w,
                         int h, int i, int j, double d[3]);

/* svo_oracle_read_pfm_strict of 1 channel, and of 1 ("Pf") or 3 ("PF") channels: a PFM as
 * svo-view writes it, top row first (svo_oracle_image.h). */
float *svo_test_read_pfm(const char *path, int *w, int *h);
float *svo_test_read_pfm_channels(const char *path, int channels, int *w, int *h);

/* A uniform double in [0, 1): xorshift64 (shifts 13, 7, 17; the top 53 bits) from a fixed
 * seed, the same sequence in every run of a test. */
double svo_test_rnd(void);

/* Restarts svo_test_rnd's sequence from seed (not 0), for a test whose cases were drawn
 * from another seed. */
void svo_test_rnd_seed(uint64_t seed);

/* PNG files are read with svo_oracle_read_png (tests/oracles/svo_oracle_image.h). */

#endif
