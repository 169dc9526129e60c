#include "tool_util.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>

int svo_tool_parse_long(const char *tool, const char *opt, const char *s, long lo, long hi,
                        long *out)
{
    char *end = NULL;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end != 0 || errno == ERANGE) {
        fprintf(stderr, "%s: %s: '%s' is not an integer (allowed: %ld..%ld)\n", tool, opt, s, lo,
                hi);
        return 0;
    }
    if (v < lo || v > hi) {
        fprintf(stderr, "%s: %s: %ld is out of range (allowed: %ld..%ld)\n", tool, opt, v, lo, hi);
        return 0;
    }
    *out = v;
    return 1;
}

int svo_tool_parse_double(const char *tool, const char *opt, const char *s, double lo, double hi,
                          double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end != 0 || errno == ERANGE || !isfinite(v)) {
        fprintf(stderr, "%s: %s: '%s' is not a finite number (allowed: %g..%g)\n", tool, opt, s,
                lo, hi);
        return 0;
    }
    if (v < lo || v > hi) {
        fprintf(stderr, "%s: %s: %g is out of range (allowed: %g..%g)\n", tool, opt, v, lo, hi);
        return 0;
    }
    *out = v;
    return 1;
}

/* Splits "a,b,c" into three NUL-terminated parts in buf; returns the part count (1 or 3),
 * or 0 when malformed. */
static int split3(const char *s, char *buf, size_t size, char *parts[3])
{
    size_t n = strlen(s);
    if (n + 1 > size)
        return 0;
    memcpy(buf, s, n + 1);
    parts[0] = buf;
    int count = 1;
    for (char *p = buf; *p; p++) {
        if (*p == ',') {
            if (count == 3)
                return 0;
            *p = 0;
            parts[count++] = p + 1;
        }
    }
    return count == 2 ? 0 : count;
}

int svo_tool_parse_long3(const char *tool, const char *opt, const char *s, long lo, long hi,
                         int allow_single, long out[3])
{
    char buf[256], *parts[3];
    int n = split3(s, buf, sizeof buf, parts);
    if (n == 0 || (n == 1 && !allow_single)) {
        fprintf(stderr, "%s: %s: '%s' is not of the form X,Y,Z\n", tool, opt, s);
        return 0;
    }
    for (int i = 0; i < 3; i++)
        if (!svo_tool_parse_long(tool, opt, parts[n == 1 ? 0 : i], lo, hi, &out[i]))
            return 0;
    return 1;
}

int svo_tool_parse_double3(const char *tool, const char *opt, const char *s, double lo, double hi,
                           int allow_single, double out[3])
{
    char buf[256], *parts[3];
    int n = split3(s, buf, sizeof buf, parts);
    if (n == 0 || (n == 1 && !allow_single)) {
        fprintf(stderr, "%s: %s: '%s' is not of the form X,Y,Z\n", tool, opt, s);
        return 0;
    }
    for (int i = 0; i < 3; i++)
        if (!svo_tool_parse_double(tool, opt, parts[n == 1 ? 0 : i], lo, hi, &out[i]))
            return 0;
    return 1;
}

int svo_tool_usage_error(const char *tool, const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "%s: ", tool);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fprintf(stderr, " (try '%s --help')\n", tool);
    return SVO_EXIT_USAGE;
}

int svo_tool_getopt_error(const char *tool, int optopt_char, const char *arg)
{
    /* getopt_long sets optopt to a long option's value when it knows the option (a missing
     * value, or a value given to an option that takes none) and to 0 when it does not. */
    if (arg && strncmp(arg, "--", 2) == 0) {
        const char *eq = strchr(arg, '=');
        int n = eq ? (int)(eq - arg) : (int)strlen(arg);
        if (optopt_char == 0)
            return svo_tool_usage_error(tool, "option '%.*s' is unknown or ambiguous", n, arg);
        if (eq)
            return svo_tool_usage_error(tool, "option '%.*s' takes no value (allowed: '%.*s' alone)",
                                        n, arg, n, arg);
        return svo_tool_usage_error(tool, "option '%.*s' needs a value", n, arg);
    }
    if (optopt_char > 0 && optopt_char < 256)
        return svo_tool_usage_error(tool, "option -%c is unknown or needs a value", optopt_char);
    return svo_tool_usage_error(tool, "option '%s' is unknown or needs a value", arg ? arg : "?");
}

double svo_tool_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

uint64_t svo_tool_peak_rss(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return 0;
    return (uint64_t)ru.ru_maxrss * 1024u; /* Linux reports KiB */
}

int svo_tool_same_file(const char *a, const char *b)
{
    if (strcmp(a, b) == 0)
        return 1;
    struct stat sa, sb;
    if (stat(a, &sa) != 0 || stat(b, &sb) != 0)
        return 0;
    return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

const char *svo_tool_extension(const char *path)
{
    const char *slash = strrchr(path, '/');
    const char *dot = strrchr(path, '.');
    if (!dot || (slash && dot < slash))
        return "";
    return dot;
}

void svo_tool_json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p == '"' || *p == '\\')
            fprintf(f, "\\%c", *p);
        else if (*p < 0x20)
            fprintf(f, "\\u%04x", *p);
        else
            fputc(*p, f);
    }
    fputc('"', f);
}
