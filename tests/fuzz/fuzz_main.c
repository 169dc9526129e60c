/* fuzz_main.c - a main() for harnesses built without libFuzzer: runs every file named on
 * the command line (or every file of a named directory) through LLVMFuzzerTestOneInput
 * once. The ordinary test suite replays tests/fuzz/regressions and the seed corpora this
 * way, under the sanitizers when the build has them. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fuzz_util.h"

static int run_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "%s: cannot open\n", path);
        return 0;
    }
    size_t cap = 1 << 16, n = 0;
    unsigned char *buf = malloc(cap);
    for (size_t got; buf && (got = fread(buf + n, 1, cap - n, f)) > 0;) {
        n += got;
        if (n == cap)
            buf = realloc(buf, cap *= 2);
    }
    fclose(f);
    if (!buf)
        return 0;
    LLVMFuzzerTestOneInput(buf, n);
    free(buf);
    return 1;
}

int main(int argc, char **argv)
{
    int runs = 0, bad = 0;
    for (int i = 1; i < argc; i++) {
        struct stat st;
        if (stat(argv[i], &st) == 0 && S_ISDIR(st.st_mode)) {
            DIR *d = opendir(argv[i]);
            for (struct dirent *e; d && (e = readdir(d));) {
                if (e->d_name[0] == '.')
                    continue;
                char p[4096];
                snprintf(p, sizeof p, "%s/%s", argv[i], e->d_name);
                if (run_file(p)) runs++; else bad++;
            }
            if (d)
                closedir(d);
        } else if (run_file(argv[i])) {
            runs++;
        } else {
            bad++;
        }
    }
    printf("%s: %d inputs ran, %d unreadable\n", argv[0], runs, bad);
    return bad || runs == 0 ? 1 : 0; /* no input at all is a broken test, not a pass */
}
