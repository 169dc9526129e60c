/* tool_util.h - what every tool's main.c shares: strict option parsing, timing, memory.
 *
 *   long res;
 *   if (!svo_tool_parse_long("svo-gen", "--res", optarg, 1, 65536, &res)) return SVO_EXIT_USAGE;
 *
 * Parsers print one line to stderr naming the tool, the option and what is allowed,
 * ("svo-gen: --res: 'abc' is not an integer (allowed: 1..65536)") and return 0 on failure.
 */
#ifndef SVO_TOOL_UTIL_H
#define SVO_TOOL_UTIL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

enum { SVO_EXIT_OK = 0, SVO_EXIT_FAIL = 1, SVO_EXIT_USAGE = 2 };

int svo_tool_parse_long(const char *tool, const char *opt, const char *s, long lo, long hi,
                        long *out);
/* Rejects NaN, Inf, trailing garbage and values outside [lo, hi]. */
int svo_tool_parse_double(const char *tool, const char *opt, const char *s, double lo, double hi,
                          double *out);
/* "X,Y,Z"; a single "N" means N,N,N when allow_single is set. */
int svo_tool_parse_long3(const char *tool, const char *opt, const char *s, long lo, long hi,
                         int allow_single, long out[3]);
int svo_tool_parse_double3(const char *tool, const char *opt, const char *s, double lo, double hi,
                           int allow_single, double out[3]);

/* Prints "TOOL: message" plus "Try 'TOOL --help'." for a usage error; returns SVO_EXIT_USAGE. */
int svo_tool_usage_error(const char *tool, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Handles getopt_long's '?' and ':' returns uniformly (unknown option, missing value, a
 * value given to a flag): pass optopt as it is and argv[optind - 1]. */
int svo_tool_getopt_error(const char *tool, int optopt_char, const char *arg);

/* Monotonic seconds. */
double svo_tool_now(void);

/* Peak resident set size of this process in bytes (getrusage). */
uint64_t svo_tool_peak_rss(void);

/* 1 when both paths name the same existing file (same device and inode) or the same
 * string; used to refuse writing over an input. */
int svo_tool_same_file(const char *a, const char *b);

/* File extension of path including the dot ("" when none). */
const char *svo_tool_extension(const char *path);

/* Prints s as a JSON string literal (quoted, escaped). */
void svo_tool_json_string(FILE *f, const char *s);

#endif
