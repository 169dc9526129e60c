/* bench_vdb.cpp - timings of the OpenVDB bridge against OpenVDB's own file I/O.
 *
 *   bench_vdb                     # a 256^3 analytic smoke volume built in memory
 *   bench_vdb --size 128 --reps 5 --json
 *   bench_vdb smoke.svol          # any .svol file instead
 *
 * Times svo_vdb_export and svo_vdb_import of the volume, and, as the anchor, OpenVDB's
 * io::File write and read of the same grid (what the bridge cannot beat: it adds the brick
 * conversion on top). Each figure is the best of --reps runs, in active voxels per second.
 * Temp files go to $TMPDIR (or /tmp) and are removed.
 */
#include "svo_vdb.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <unistd.h>
#include <vector>

namespace {

double now()
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

/* Smooth, deterministic "smoke": a few octaves of sines, thresholded so that about 16% of
 * the voxels are > 0. */
float smoke(int x, int y, int z, int n)
{
    double u = (double)x / n, v = (double)y / n, w = (double)z / n;
    double d = 0.0, amp = 1.0, f = 3.0;
    for (int o = 0; o < 4; o++) {
        d += amp * std::sin(f * u * 6.283 + 1.3 * o) * std::sin(f * v * 6.283 + 0.7 * o) *
             std::sin(f * w * 6.283 + 2.1 * o);
        amp *= 0.5;
        f *= 2.03;
    }
    d -= 0.4;
    return d > 0.0 ? (float)d : 0.0f;
}

bool build_volume(int n, svo_volume *vol, svo_error *err)
{
    int32_t dims[3] = {n, n, n};
    if (svo_volume_init(vol, dims, err) != SVO_OK) return false;
    double vs[3] = {1.0 / n, 1.0 / n, 1.0 / n};
    double lo[3] = {-0.5, -0.5, -0.5};
    if (svo_volume_set_voxel_size(vol, vs, lo, err) != SVO_OK) return false;
    int nb = (n + 7) / 8;
    std::vector<float> b(SVO_BRICK_VOXELS);
    for (int bz = 0; bz < nb; bz++)
        for (int by = 0; by < nb; by++)
            for (int bx = 0; bx < nb; bx++) {
                for (int z = 0; z < 8; z++)
                    for (int y = 0; y < 8; y++)
                        for (int x = 0; x < 8; x++) {
                            int gx = 8 * bx + x, gy = 8 * by + y, gz = 8 * bz + z;
                            b[x + 8 * (y + 8 * z)] =
                                (gx < n && gy < n && gz < n) ? smoke(gx, gy, gz, n) : 0.0f;
                        }
                int32_t c[3] = {bx, by, bz};
                if (svo_volume_add_brick(vol, c, b.data(), err) != SVO_OK) return false;
            }
    return true;
}

struct Row {
    const char *name;
    double seconds;
};

void usage(const char *argv0)
{
    fprintf(stderr, "usage: %s [--size N] [--reps R] [--json] [IN.svol]\n", argv0);
}

} // namespace

int main(int argc, char **argv)
{
    int n = 256, reps = 3;
    bool json = false;
    const char *in = nullptr;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--size") && i + 1 < argc) n = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--reps") && i + 1 < argc) reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--json")) json = true;
        else if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            usage(argv[0]);
            return 0;
        } else if (argv[i][0] != '-' && !in) in = argv[i];
        else {
            usage(argv[0]);
            return 2;
        }
    }
    if (n < 8 || n > 2048 || reps < 1) {
        usage(argv[0]);
        return 2;
    }

    svo_error err = {};
    svo_volume vol = {};
    double t0 = now();
    if (in ? svo_volume_read(in, nullptr, &vol, nullptr, &err) != SVO_OK
           : !build_volume(n, &vol, &err)) {
        fprintf(stderr, "bench_vdb: %s\n", err.message);
        return 1;
    }
    double t_build = now() - t0;
    svo_volume_stats st;
    svo_volume_stats_compute(&vol, &st);

    const char *tmp = getenv("TMPDIR");
    std::string base = std::string(tmp && *tmp ? tmp : "/tmp") + "/bench_vdb." +
                       std::to_string((long)getpid());
    std::string ours = base + ".svo.vdb", theirs = base + ".openvdb.vdb";

    double best_export = 1e30, best_import = 1e30, best_write = 1e30, best_read = 1e30;
    svo_vdb_import_report rep = {};
    for (int r = 0; r < reps; r++) {
        double a = now();
        if (svo_vdb_export(ours.c_str(), &vol, nullptr, &err) != SVO_OK) {
            fprintf(stderr, "bench_vdb: %s\n", err.message);
            return 1;
        }
        best_export = std::min(best_export, now() - a);

        svo_volume back = {};
        a = now();
        if (svo_vdb_import(ours.c_str(), nullptr, &back, &rep, &err) != SVO_OK) {
            fprintf(stderr, "bench_vdb: %s\n", err.message);
            return 1;
        }
        best_import = std::min(best_import, now() - a);
        svo_volume_free(&back);

        /* The anchor: OpenVDB alone reads the grid, then writes it. */
        try {
            a = now();
            openvdb::io::File f(ours);
            f.open(false);
            openvdb::GridBase::Ptr g = f.readGrid("density");
            f.close();
            best_read = std::min(best_read, now() - a);
            a = now();
            openvdb::io::File o(theirs);
            o.write({g});
            o.close();
            best_write = std::min(best_write, now() - a);
        } catch (const std::exception &e) {
            fprintf(stderr, "bench_vdb: OpenVDB: %s\n", e.what());
            return 1;
        }
    }
    long file_bytes = 0;
    if (FILE *f = fopen(ours.c_str(), "rb")) {
        fseek(f, 0, SEEK_END);
        file_bytes = ftell(f);
        fclose(f);
    }
    remove(ours.c_str());
    remove(theirs.c_str());

    const double voxels = (double)st.active_voxels;
    Row rows[] = {{"svo_vdb_export", best_export}, {"svo_vdb_import", best_import},
                  {"openvdb_write", best_write},    {"openvdb_read", best_read}};
    if (json) {
        printf("{\"bench\": \"vdb\", \"openvdb\": \"%s\", \"source\": \"%s\", \"dims\": [%d, %d, %d], "
               "\"active_voxels\": %llu, \"bricks\": %zu, \"file_bytes\": %ld, \"reps\": %d, "
               "\"results\": [",
               svo_vdb_library_version(), in ? in : "analytic", vol.dims[0], vol.dims[1],
               vol.dims[2], (unsigned long long)st.active_voxels, vol.brick_count, file_bytes,
               reps);
        for (size_t i = 0; i < sizeof rows / sizeof rows[0]; i++)
            printf("%s{\"name\": \"%s\", \"seconds\": %.6f, \"voxels_per_second\": %.0f}",
                   i ? ", " : "", rows[i].name, rows[i].seconds, voxels / rows[i].seconds);
        printf("]}\n");
    } else {
        printf("bench_vdb: OpenVDB %s; %s %dx%dx%d, %llu active voxels (%.1f%%), %zu bricks, "
               "file %.1f MiB, best of %d (built in %.2f s)\n",
               svo_vdb_library_version(), in ? in : "analytic", vol.dims[0], vol.dims[1],
               vol.dims[2], (unsigned long long)st.active_voxels,
               100.0 * voxels / (double)st.voxels, vol.brick_count, file_bytes / 1048576.0, reps,
               t_build);
        printf("%-16s %10s %14s\n", "step", "seconds", "Mvoxels/s");
        for (const Row &r : rows)
            printf("%-16s %10.4f %14.1f\n", r.name, r.seconds, voxels / r.seconds / 1e6);
    }
    svo_volume_free(&vol);
    return 0;
}
