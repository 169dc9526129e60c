/* test_vdb_module.c - the bridge's OpenVDB module is loaded only where it pays: a program's
 * first sandboxed read leaves OpenVDB unmapped in it (its child loads it), later reads load
 * it once for their children to inherit, a read in process loads it, and a module that
 * cannot be loaded is a clear error. A C program
 * that links only svo_vdb, as the tools do.
 *
 * In order: a grid exported by a forked child; imported sandboxed (the voxels written,
 * OpenVDB not mapped here); a missing module (SVO_VDB_MODULE) named in the error of a
 * sandboxed and of an in-process import and in the version string; listed and imported
 * sandboxed again (the module now loaded here, for the children to inherit); imported in
 * process (the same voxels). */
#define _GNU_SOURCE
#include "svo_vdb.h"
#include "testutil.h"

#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

/* 1 when this process maps a file whose name contains what (/proc/self/maps). */
static int mapped(const char *what)
{
    FILE *f = fopen("/proc/self/maps", "r");
    if (!f)
        return -1;
    char line[4096];
    int found = 0;
    while (!found && fgets(line, sizeof line, f))
        found = strstr(line, what) != NULL;
    fclose(f);
    return found;
}

/* A 20 x 12 x 9 grid with a voxel of its own value at every third index, the rest empty. */
static float expected(int x, int y, int z)
{
    int i = x + 20 * (y + 12 * z);
    return i % 3 ? 0.0f : 0.25f + (float)i;
}

static int make_volume(svo_volume *v)
{
    const int32_t dims[3] = {20, 12, 9};
    svo_error e;
    if (svo_volume_init(v, dims, &e) != SVO_OK)
        return 0;
    for (int32_t bz = 0; bz < 2; bz++)
        for (int32_t by = 0; by < 2; by++)
            for (int32_t bx = 0; bx < 3; bx++) {
                float vals[SVO_BRICK_VOXELS];
                int any = 0;
                for (int k = 0; k < SVO_BRICK_VOXELS; k++) {
                    int x = 8 * bx + k % 8, y = 8 * by + k / 8 % 8, z = 8 * bz + k / 64;
                    vals[k] = x < 20 && y < 12 && z < 9 ? expected(x, y, z) : 0.0f;
                    any |= vals[k] != 0.0f;
                }
                const int32_t c[3] = {bx, by, bz};
                if (any && svo_volume_add_brick(v, c, vals, &e) != SVO_OK)
                    return 0;
            }
    return 1;
}

/* Every voxel of the imported volume against the grid written. */
static long wrong_voxels(const svo_volume *v)
{
    if (v->dims[0] != 20 || v->dims[1] != 12 || v->dims[2] != 9)
        return -1;
    long bad = 0;
    for (int z = 0; z < 9; z++)
        for (int y = 0; y < 12; y++)
            for (int x = 0; x < 20; x++)
                bad += svo_volume_get(v, x, y, z) != expected(x, y, z);
    return bad;
}

/* The export in a child of its own, so that this process loads nothing. */
static int export_in_child(const char *path)
{
    pid_t pid = fork();
    if (pid == 0) {
        svo_volume v = {0};
        svo_error e;
        int ok = make_volume(&v) && svo_vdb_export(path, &v, NULL, &e) == SVO_OK;
        if (!ok)
            fprintf(stderr, "export: %s\n", e.message);
        _exit(ok ? 0 : 1);
    }
    int status = 0;
    return pid > 0 && waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

int main(void)
{
    const char *path = svo_test_path("grid.vdb");
    svo_error err;
    svo_volume vol = {0};
    svo_vdb_import_options in_process = {0};
    in_process.no_sandbox = 1;

    CHECK(mapped("libopenvdb") == 0);
    CHECK(export_in_child(path));
    CHECK(mapped("libopenvdb") == 0);

    /* The first sandboxed read: the child loads OpenVDB, this process does not. */
    svo_vdb_import_report rep;
    CHECKF(svo_vdb_import(path, NULL, &vol, &rep, &err) == SVO_OK, "%s", err.message);
    CHECK(rep.sandboxed == 1);
    CHECKF(wrong_voxels(&vol) == 0, "%ld voxels differ", wrong_voxels(&vol));
    svo_volume_free(&vol);
    CHECK(mapped("libopenvdb") == 0);
    CHECK(mapped("libsvo_vdb_openvdb") == 0);

    /* A module that is not there: the file and the module are named, nothing is read. */
    setenv("SVO_VDB_MODULE", "/nonexistent/libsvo_vdb_openvdb.so", 1);
    CHECK(svo_vdb_import(path, NULL, &vol, NULL, &err) == SVO_ERR_IO);
    CHECKF(strncmp(err.message, path, strlen(path)) == 0 && strstr(err.message, "cannot load the OpenVDB module") &&
               strstr(err.message, "/nonexistent/libsvo_vdb_openvdb.so") && !strchr(err.message, '\n'),
           "%s", err.message);
    CHECK(vol.brick_count == 0);
    CHECK(svo_vdb_import(path, &in_process, &vol, NULL, &err) == SVO_ERR_IO);
    CHECKF(strstr(err.message, "cannot load the OpenVDB module") != NULL, "%s", err.message);
    const char *version = svo_vdb_library_version();
    CHECKF(strncmp(version, "unavailable: ", 13) == 0, "%s", version);
    CHECK(mapped("libopenvdb") == 0);
    unsetenv("SVO_VDB_MODULE");

    /* Later sandboxed reads: the module is loaded here once, and the children inherit it. */
    svo_vdb_grid_info *grids = NULL;
    size_t n = 0;
    CHECKF(svo_vdb_list(path, &grids, &n, &err) == SVO_OK, "%s", err.message);
    CHECK(n == 1 && grids && strcmp(grids[0].name, "density") == 0 && grids[0].active_voxels == 720);
    svo_vdb_list_free(grids);
    CHECK(mapped("libopenvdb") == 1);
    CHECK(mapped("libsvo_vdb_openvdb") == 1);
    CHECKF(svo_vdb_import(path, NULL, &vol, &rep, &err) == SVO_OK, "%s", err.message);
    CHECK(rep.sandboxed == 1);
    CHECKF(wrong_voxels(&vol) == 0, "%ld voxels differ", wrong_voxels(&vol));
    svo_volume_free(&vol);

    /* In process: the same voxels. */
    CHECKF(svo_vdb_import(path, &in_process, &vol, &rep, &err) == SVO_OK, "%s", err.message);
    CHECK(rep.sandboxed == 0);
    CHECKF(wrong_voxels(&vol) == 0, "%ld voxels differ", wrong_voxels(&vol));
    svo_volume_free(&vol);
    version = svo_vdb_library_version();
    CHECKF(version[0] >= '0' && version[0] <= '9', "%s", version);

    return svo_test_finish("test_vdb_module");
}
