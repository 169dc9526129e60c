#include "tool_util.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>

#ifndef SVO_VERSION
#define SVO_VERSION "unknown" /* the top-level CMakeLists.txt defines it */
#endif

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

/* The power of 1024 a size suffix names (0 for none), -1 when it is not one. */
static int size_suffix_shift(const char *s)
{
    static const char units[] = "KMGT";
    int shift = 0;
    if (*s) {
        const char *u = strchr(units, toupper((unsigned char)*s));
        if (!u)
            return -1;
        shift = 10 * (int)(u - units + 1);
        s++;
        if (tolower((unsigned char)*s) == 'i')
            s++;
        if (tolower((unsigned char)*s) == 'b')
            s++;
    }
    return *s ? -1 : shift;
}

int svo_tool_parse_size(const char *tool, const char *opt, const char *s, uint64_t lo,
                        uint64_t hi, uint64_t *out)
{
    char *end = NULL;
    errno = 0;
    unsigned long long v = isdigit((unsigned char)s[0]) ? strtoull(s, &end, 10) : 0;
    int shift = end ? size_suffix_shift(end) : -1;
    if (!end || shift < 0 || errno == ERANGE || (shift && v > (UINT64_MAX >> shift))) {
        fprintf(stderr, "%s: %s: '%s' is not a size (an integer with an optional K, M, G or T; "
                        "allowed: %lluM..%lluG)\n",
                tool, opt, s, (unsigned long long)(lo >> 20), (unsigned long long)(hi >> 30));
        return 0;
    }
    uint64_t bytes = (uint64_t)v << shift;
    if (bytes < lo || bytes > hi) {
        fprintf(stderr, "%s: %s: %s is out of range (allowed: %lluM..%lluG)\n", tool, opt, s,
                (unsigned long long)(lo >> 20), (unsigned long long)(hi >> 30));
        return 0;
    }
    *out = bytes;
    return 1;
}

int svo_tool_parse_wxh(const char *s, int *w, int *h)
{
    char *end;
    long a = strtol(s, &end, 10);
    if (end == s || *end != 'x')
        return 0;
    const char *t = end + 1;
    long b = strtol(t, &end, 10);
    if (end == t || *end != 0 || a < 1 || b < 1 || a > 16384 || b > 16384)
        return 0;
    *w = (int)a;
    *h = (int)b;
    return 1;
}

int svo_tool_parse_max_memory(const char *tool, const char *s, uint64_t *out)
{
    return svo_tool_parse_size(tool, "--max-memory", s, (uint64_t)64 << 20, (uint64_t)1 << 40, out);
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

void svo_tool_note_once(const char *tool, const char *message)
{
    static int said;
    if (said)
        return;
    said = 1;
    fprintf(stderr, "%s: note: %s\n", tool, message);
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

int svo_tool_has_extension(const char *path, const char *ext)
{
    return strcasecmp(svo_tool_extension(path), ext) == 0;
}

const char *svo_tool_with_extension(const char *path, const char *ext, char *buf, size_t size)
{
    const char *old = svo_tool_extension(path);
    int stem = (int)(strlen(path) - strlen(old));
    snprintf(buf, size, "%.*s%s", stem, path, ext);
    return buf;
}

int svo_tool_output_unnamed(const char *path, int allow_stdout)
{
    if (strcmp(path, "-") == 0)
        return allow_stdout;
    if (strncmp(path, "/dev/", 5) == 0)
        return 1;
    struct stat st;
    return stat(path, &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode);
}

int svo_tool_check_output(const char *tool, const char *opt, const char *path, const char *ext,
                          int allow_stdout)
{
    if (svo_tool_has_extension(path, ext) || svo_tool_output_unnamed(path, allow_stdout))
        return SVO_EXIT_OK;
    return svo_tool_usage_error(tool, "%s: '%s' must end in %s%s", opt, path, ext,
                                allow_stdout ? " (or be -, stdout)" : "");
}

svo_status svo_tool_file_kind_of(const char *path, svo_tool_file_kind *kind, svo_error *err)
{
    /* fopen succeeds on a directory; reading it fails later with a less clear message. */
    struct stat st;
    if (stat(path, &st) != 0)
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(errno));
    if (S_ISDIR(st.st_mode))
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(EISDIR));
    FILE *f = fopen(path, "rb");
    if (!f)
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(errno));
    unsigned char head[8] = {0};
    size_t n = fread(head, 1, sizeof head, f);
    int failed = ferror(f);
    int e = errno;
    fclose(f);
    if (failed)
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(e));
    /* Four bytes are enough to know what was meant; each reader checks the rest itself
     * and says what is wrong. OpenVDB: the int64 0x56444220 (" BDV") little-endian. */
    static const unsigned char vdb[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
    if (n >= 4 && memcmp(head, "SVOL", 4) == 0)
        *kind = SVO_TOOL_FILE_SVOL;
    else if (n >= 4 && memcmp(head, "SVOP", 4) == 0)
        *kind = SVO_TOOL_FILE_SVO;
    else if (n == 8 && memcmp(head, vdb, 8) == 0)
        *kind = SVO_TOOL_FILE_VDB;
    else if (n >= 7 && memcmp(head, "NanoVDB", 7) == 0) /* "NanoVDB0", "NanoVDB1", "NanoVDB2" */
        *kind = SVO_TOOL_FILE_NANOVDB;
    else
        *kind = SVO_TOOL_FILE_UNKNOWN;
    return SVO_OK;
}

const char *svo_tool_nanovdb_message(const char *path, const char *then, char *buf, size_t size)
{
    char vdb[1024];
    svo_tool_with_extension(path, ".vdb", vdb, sizeof vdb);
    /* nanovdb_convert is OpenVDB's converter (both ways); Debian's libnanovdb-dev has
     * only the headers, so the hint names the tool without promising a package. */
    snprintf(buf, size,
             "%s: a NanoVDB file, which these tools do not read; convert it to .vdb first "
             "(nanovdb_convert %s %s, from OpenVDB's NanoVDB tools)%s%s",
             path, path, vdb, then ? ", then: " : "", then ? then : "");
    return buf;
}

svo_status svo_tool_nanovdb_error(const char *path, const char *then, svo_error *err)
{
    char m[2048];
    return svo_error_set(err, SVO_ERR_FORMAT, "%s", svo_tool_nanovdb_message(path, then, m, sizeof m));
}

const char *svo_tool_version(void) { return SVO_VERSION; }

void svo_tool_print_version(const char *tool, const char *openvdb)
{
    printf("%s %s\n", tool, SVO_VERSION);
    if (openvdb)
        printf("OpenVDB %s\n", openvdb);
}

void svo_tool_json_begin(FILE *f, const char *tool)
{
    fprintf(f, "{\"tool\": ");
    svo_tool_json_string(f, tool);
    fprintf(f, ", \"version\": ");
    svo_tool_json_string(f, SVO_VERSION);
    fprintf(f, ", \"schema\": %d", SVO_TOOL_JSON_SCHEMA);
}

void svo_tool_json_placement(FILE *f, const int32_t dims[3], const int32_t index_min[3],
                             const double index_to_world[12])
{
    fprintf(f, ", \"dims\": [%d, %d, %d], \"index_min\": [%d, %d, %d], \"index_to_world\": [",
            (int)dims[0], (int)dims[1], (int)dims[2], (int)index_min[0], (int)index_min[1],
            (int)index_min[2]);
    for (int i = 0; i < 12; i++)
        fprintf(f, "%s%.17g", i ? ", " : "", index_to_world[i]);
    fprintf(f, "]");
}
