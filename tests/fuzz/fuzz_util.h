/* fuzz_util.h - what the libFuzzer harnesses of tests/fuzz share.
 *
 *   const char *path = fuzz_file(data, size);      // the bytes as a readable file
 *   svo_packed_read(path, NULL, &p, NULL, &err);
 *   fuzz_repair_svo(copy, size);                   // fix both CRC-32s so mutations reach
 *                                                  // the structure checks
 *   return fuzz_read_repaired(data, size, read_one, repairs, 1); // as given, then repaired
 *
 * The readers take paths, so the input goes into one memfd per process, reached through
 * /proc/self/fd/N: no disk traffic, no temp file left behind however the process ends.
 * Every harness defines LLVMFuzzerTestOneInput; fuzz_main.c (for builds without libFuzzer)
 * replays files given on the command line through it, which is how tests/fuzz/regressions
 * runs in the ordinary test suite.
 */
#ifndef SVO_FUZZ_UTIL_H
#define SVO_FUZZ_UTIL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Replaces the process's fuzz file with data; returns its path (static), NULL on failure. */
const char *fuzz_file(const uint8_t *data, size_t size);

/* .svo / .svol images in place: when the fixed header is long enough, recompute the payload
 * CRC-32 (raw bytes, or what the zlib stream inflates to, at most 64 MiB) and the header
 * CRC-32. Returns 1 when something was rewritten. */
int fuzz_repair_svo(uint8_t *b, size_t n);
int fuzz_repair_svol(uint8_t *b, size_t n);

/* One harness's reader (aborts on a broken promise) and a repair of the bytes in place
 * (returns 1 when it rewrote something). */
typedef void fuzz_reader(const uint8_t *data, size_t size);
typedef int fuzz_repair(uint8_t *b, size_t n);

/* The body of a file harness: read(data) as given, then, on a copy, each of the count
 * repairs in turn followed by read(copy) while the repair rewrites something. Inputs over
 * 4 MiB are passed over. Returns 0, LLVMFuzzerTestOneInput's value. */
int fuzz_read_repaired(const uint8_t *data, size_t size, fuzz_reader *read,
                       fuzz_repair *const *repairs, int count);

/* Points the stdio stream stderr at /dev/null (the parsers under test print their one-line
 * errors there); file descriptor 2, where libFuzzer and the sanitizers report, stays. */
void fuzz_quiet_stderr(void);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#ifdef __cplusplus
}
#endif

#endif
