/* fuzz_options.c - libFuzzer harness: the option parsers every tool's main.c uses
 * (tools/common/tool_util.c). The first byte picks a parser and its range; the rest is
 * the option's text. A parser that accepts must give a value inside the allowed range
 * (finite for doubles); one that refuses must leave the output untouched. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_util.h"
#include "tool_util.h"

static const long long_lo[4] = {1, 0, -1000000000L, 1};
static const long long_hi[4] = {65536, 256, 1000000000L, 16};
static const double dbl_lo[4] = {0.0, 1e-6, -1e9, 1};
static const double dbl_hi[4] = {3.4e38, 1e9, 1e9, 179};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static int quiet;
    if (!quiet) {
        fuzz_quiet_stderr();
        quiet = 1;
    }
    if (size < 1 || size > 4096)
        return 0;
    char *s = malloc(size);
    if (!s)
        return 0;
    memcpy(s, data + 1, size - 1);
    s[size - 1] = 0; /* argv strings end at the first NUL */
    int which = data[0] & 7, range = (data[0] >> 3) & 3, single = (data[0] >> 5) & 1;
    long l = 12345, l3[3] = {7, 7, 7};
    double d = 12345.0, d3[3] = {7, 7, 7};
    switch (which) {
    case 0:
        if (svo_tool_parse_long("fuzz", "--n", s, long_lo[range], long_hi[range], &l)) {
            if (l < long_lo[range] || l > long_hi[range])
                abort();
        } else if (l != 12345) {
            abort();
        }
        break;
    case 1:
        if (svo_tool_parse_double("fuzz", "--x", s, dbl_lo[range], dbl_hi[range], &d)) {
            if (!isfinite(d) || d < dbl_lo[range] || d > dbl_hi[range])
                abort();
        } else if (d != 12345.0) {
            abort();
        }
        break;
    case 2:
        if (svo_tool_parse_long3("fuzz", "--dims", s, long_lo[range], long_hi[range], single, l3)) {
            for (int a = 0; a < 3; a++)
                if (l3[a] < long_lo[range] || l3[a] > long_hi[range])
                    abort();
        }
        break;
    case 3:
        if (svo_tool_parse_double3("fuzz", "--eye", s, dbl_lo[range], dbl_hi[range], single, d3)) {
            for (int a = 0; a < 3; a++)
                if (!isfinite(d3[a]) || d3[a] < dbl_lo[range] || d3[a] > dbl_hi[range])
                    abort();
        }
        break;
    case 4: {
        const char *e = svo_tool_extension(s);
        size_t n = strlen(s), k = strlen(e);
        if (k > n || strcmp(s + n - k, e) != 0 || (k && e[0] != '.') || strchr(e, '/'))
            abort();
        break;
    }
    case 5: {
        /* The JSON string: quoted, no raw control characters, every quote escaped. */
        char *out = NULL;
        size_t n = 0;
        FILE *f = open_memstream(&out, &n);
        if (!f)
            break;
        svo_tool_json_string(f, s);
        fclose(f);
        if (n < 2 || out[0] != '"' || out[n - 1] != '"')
            abort();
        for (size_t i = 1; i + 1 < n; i++) {
            if ((unsigned char)out[i] < 0x20)
                abort();
            if (out[i] == '\\')
                i++;
            else if (out[i] == '"')
                abort();
        }
        free(out);
        break;
    }
    case 6:
        if (svo_tool_usage_error("fuzz", "--opt: '%s' is not allowed", s) != SVO_EXIT_USAGE)
            abort();
        break;
    default:
        if (svo_tool_getopt_error("fuzz", (unsigned char)s[0], s) != SVO_EXIT_USAGE)
            abort();
        break;
    }
    free(s);
    return 0;
}
