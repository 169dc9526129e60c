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

/* Runs a shell command, returns its exit status (or -1); stdout+stderr of it go to
 * *output (static buffer, NUL-terminated, truncated at 64 KiB) when output is not NULL. */
int svo_test_run(const char *command, const char **output);

#endif
