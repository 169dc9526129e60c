/* bench_vdb_import.c - one svo_vdb_import, for bench_vdb's process-per-import timings:
 *
 *   bench_vdb_import IN.vdb sandbox|in      # exit 0 when the import succeeded
 *
 * A C program linking only libsvo_vdb, as svo-gen, svo-pack and svo-info are: OpenVDB is
 * loaded by the sandboxed child, or here for "in" (bench_vdb itself links OpenVDB, which
 * would put it in every child's parent). */
#include "svo_vdb.h"

#include <string.h>

int main(int argc, char **argv)
{
    if (argc != 3 || (strcmp(argv[2], "sandbox") && strcmp(argv[2], "in")))
        return 2;
    svo_vdb_import_options opt = {0};
    opt.no_sandbox = strcmp(argv[2], "sandbox") != 0;
    svo_volume v = {0};
    svo_error err;
    svo_status st = svo_vdb_import(argv[1], &opt, &v, NULL, &err);
    svo_volume_free(&v);
    return st == SVO_OK ? 0 : 1;
}
