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
 *
 * Then the sandbox's cost (issue 17): svo_vdb_import of the exported volume and of every
 * .vdb in the shared test files (--shared DIR; default ../shared/testdata/vdb beside the
 * source tree, skipped when absent) in process (no_sandbox) and sandboxed, alternated
 * (AB, BA, ...) --sandbox-reps times; median and best wall-clock seconds of each, the CPU
 * seconds (this process and its children), the ratio of the medians and the median of the
 * pairs' differences (each sandboxed import against the in-process one beside it). Twice: in
 * this process, whose in-process imports reuse a warm heap while every sandboxed one starts a
 * fresh child (the cost as a loop over files in one process sees it), and in a new process
 * per import (bench_vdb_import beside this program, spawned: a C program linking only
 * libsvo_vdb, the cost as svo-pack IN.vdb and svo-gen --import see it, each a fresh process
 * whose own import starts cold too).
 */
#include "svo_vdb.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <dirent.h>
#include <spawn.h>
#include <string>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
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
    fprintf(stderr, "usage: %s [--size N] [--reps R] [--sandbox-reps R] [--shared DIR] [--json] [IN.svol]\n",
            argv0);
}

double cpu_seconds()
{
    struct rusage a, b;
    getrusage(RUSAGE_SELF, &a);
    getrusage(RUSAGE_CHILDREN, &b);
    auto s = [](const timeval &t) { return (double)t.tv_sec + 1e-6 * (double)t.tv_usec; };
    return s(a.ru_utime) + s(a.ru_stime) + s(b.ru_utime) + s(b.ru_stime);
}

struct SandboxRow {
    std::string file;
    long bytes = 0;
    int ok = 0;                         /* every import succeeded (else: an error's cost) */
    std::string error;
    /* [0] in process, [1] sandboxed, both here; [2], [3] the same, a process per import */
    std::vector<double> wall[4], cpu[4];
};

extern "C" char **environ;

/* Waits for every child left: a sandboxed import does not wait for its child to wind down
 * (the next read reaps it), and a spawned import's child comes back to this process (a
 * subreaper, main) when that process ends first. Returns their CPU seconds. */
double reap_leftovers()
{
    double sum = 0.0;
    int status;
    struct rusage u;
    while (wait4(-1, &status, 0, &u) > 0)
        sum += (double)u.ru_utime.tv_sec + 1e-6 * (double)u.ru_utime.tv_usec + (double)u.ru_stime.tv_sec +
               1e-6 * (double)u.ru_stime.tv_usec;
    return sum;
}

/* One import in a new process (bench_vdb_import, beside this program), timed with its
 * children. */
bool spawned_import(const std::string &path, int sandboxed, double *wall, double *cpu)
{
    char self[4096];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0)
        return false;
    self[n] = 0;
    std::string helper = std::string(self, strrchr(self, '/') - self) + "/bench_vdb_import";
    const char *argv[] = {"bench_vdb_import", path.c_str(), sandboxed ? "sandbox" : "in", nullptr};
    pid_t pid;
    double t0 = now();
    if (posix_spawn(&pid, helper.c_str(), nullptr, nullptr, const_cast<char **>(argv), environ) != 0)
        return false;
    int status = 0;
    struct rusage u;
    while (wait4(pid, &status, 0, &u) < 0) {
    }
    *wall = now() - t0;
    auto sec = [](const timeval &t) { return (double)t.tv_sec + 1e-6 * (double)t.tv_usec; };
    *cpu = sec(u.ru_utime) + sec(u.ru_stime) + reap_leftovers();
    return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

double median(std::vector<double> v)
{
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

double best(const std::vector<double> &v)
{
    return v.empty() ? 0.0 : *std::min_element(v.begin(), v.end());
}

/* The median of b[i] - a[i]: each rep's sandboxed import against the in-process one beside it. */
double median_difference(const std::vector<double> &a, const std::vector<double> &b)
{
    std::vector<double> d;
    for (size_t i = 0; i < a.size() && i < b.size(); i++) d.push_back(b[i] - a[i]);
    return median(d);
}

/* One import, timed; false (with the message) when it fails. */
bool timed_import(const std::string &path, int sandboxed, double *wall, double *cpu, std::string *error)
{
    svo_vdb_import_options opt = {};
    opt.no_sandbox = !sandboxed;
    svo_volume v = {};
    svo_vdb_import_report rep;
    svo_error err = {};
    double c0 = cpu_seconds(), t0 = now();
    svo_status st = svo_vdb_import(path.c_str(), &opt, &v, &rep, &err);
    *wall = now() - t0;
    reap_leftovers(); /* its child, now in RUSAGE_CHILDREN */
    *cpu = cpu_seconds() - c0;
    svo_volume_free(&v);
    if (st != SVO_OK) *error = err.message;
    return st == SVO_OK;
}

SandboxRow sandbox_compare(const std::string &path, const std::string &label, int reps)
{
    SandboxRow row;
    row.file = label;
    if (FILE *f = fopen(path.c_str(), "rb")) {
        fseek(f, 0, SEEK_END);
        row.bytes = ftell(f);
        fclose(f);
    }
    row.ok = 1;
    for (int r = 0; r < reps; r++)
        for (int k = 0; k < 2; k++) {
            int sandboxed = (r + k) % 2; /* AB, BA, AB, ... */
            double w, c;
            if (!timed_import(path, sandboxed, &w, &c, &row.error)) row.ok = 0; /* timed all the same */
            row.wall[sandboxed].push_back(w);
            row.cpu[sandboxed].push_back(c);
            if (spawned_import(path, sandboxed, &w, &c) != (bool)row.ok) row.ok = 0;
            row.wall[2 + sandboxed].push_back(w);
            row.cpu[2 + sandboxed].push_back(c);
        }
    return row;
}

std::vector<std::string> shared_files(const std::string &dir)
{
    std::vector<std::string> files;
    DIR *d = opendir(dir.c_str());
    if (!d) return files;
    while (dirent *e = readdir(d)) {
        std::string n = e->d_name;
        if (n.size() > 4 && n.compare(n.size() - 4, 4, ".vdb") == 0) files.push_back(n);
    }
    closedir(d);
    std::sort(files.begin(), files.end());
    return files;
}

struct Args {
    int n = 256, reps = 3, sandbox_reps = 5;
    bool json = false;
    const char *in = nullptr;
    std::string shared;
};

/* Returns -1 to go on, else the exit status. */
int parse_args(int argc, char **argv, Args *a)
{
    const char *src = getenv("SVO_SOURCE_DIR");
    a->shared = std::string(src && *src ? src : SVO_BENCH_SOURCE_DIR) + "/../shared/testdata/vdb";
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--size") && i + 1 < argc) a->n = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--reps") && i + 1 < argc) a->reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--sandbox-reps") && i + 1 < argc) a->sandbox_reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--shared") && i + 1 < argc) a->shared = argv[++i];
        else if (!strcmp(argv[i], "--json")) a->json = true;
        else if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            usage(argv[0]);
            return 0;
        } else if (argv[i][0] != '-' && !a->in) a->in = argv[i];
        else {
            usage(argv[0]);
            return 2;
        }
    }
    if (a->n < 8 || a->n > 2048 || a->reps < 1 || a->sandbox_reps < 0) {
        usage(argv[0]);
        return 2;
    }
    return -1;
}

/* The best of reps round trips: ours (export, import) and OpenVDB's alone (read, write). */
bool time_round_trips(const svo_volume &vol, const std::string &ours, const std::string &theirs,
                      int reps, Row rows[4], svo_error *err)
{
    double best_export = 1e30, best_import = 1e30, best_write = 1e30, best_read = 1e30;
    svo_vdb_import_report rep = {};
    for (int r = 0; r < reps; r++) {
        double a = now();
        if (svo_vdb_export(ours.c_str(), &vol, nullptr, err) != SVO_OK)
            return false;
        best_export = std::min(best_export, now() - a);

        svo_volume back = {};
        a = now();
        if (svo_vdb_import(ours.c_str(), nullptr, &back, &rep, err) != SVO_OK)
            return false;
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
            svo_error_set(err, SVO_ERR_IO, "OpenVDB: %s", e.what());
            return false;
        }
    }
    rows[0] = {"svo_vdb_export", best_export};
    rows[1] = {"svo_vdb_import", best_import};
    rows[2] = {"openvdb_write", best_write};
    rows[3] = {"openvdb_read", best_read};
    return true;
}

struct Result {
    const Args *args;
    const svo_volume *vol;
    svo_volume_stats st;
    long file_bytes;
    double t_build;
    Row rows[4];
    std::vector<SandboxRow> sandbox;
};

void print_json(const Result &r)
{
    const Args &a = *r.args;
    const double voxels = (double)r.st.active_voxels;
    printf("{\"bench\": \"vdb\", \"openvdb\": \"%s\", \"source\": \"%s\", \"dims\": [%d, %d, %d], "
           "\"active_voxels\": %llu, \"bricks\": %zu, \"file_bytes\": %ld, \"reps\": %d, "
           "\"results\": [",
           svo_vdb_library_version(), a.in ? a.in : "analytic", r.vol->dims[0], r.vol->dims[1],
           r.vol->dims[2], (unsigned long long)r.st.active_voxels, r.vol->brick_count, r.file_bytes,
           a.reps);
    for (size_t i = 0; i < 4; i++)
        printf("%s{\"name\": \"%s\", \"seconds\": %.6f, \"voxels_per_second\": %.0f}",
               i ? ", " : "", r.rows[i].name, r.rows[i].seconds, voxels / r.rows[i].seconds);
    printf("], \"sandbox\": [");
    for (size_t i = 0; i < r.sandbox.size(); i++) {
        const SandboxRow &s = r.sandbox[i];
        printf("%s{\"file\": \"%s\", \"bytes\": %ld, \"ok\": %s, \"reps\": %d, "
               "\"in_process_median_s\": %.6f, \"sandboxed_median_s\": %.6f, "
               "\"in_process_best_s\": %.6f, \"sandboxed_best_s\": %.6f, "
               "\"in_process_cpu_s\": %.6f, \"sandboxed_cpu_s\": %.6f, \"ratio\": %.4f, "
               "\"per_process_in_process_median_s\": %.6f, \"per_process_sandboxed_median_s\": %.6f, "
               "\"per_process_ratio\": %.4f, \"paired_difference_s\": %.6f, "
               "\"per_process_paired_difference_s\": %.6f}",
               i ? ", " : "", s.file.c_str(), s.bytes, s.ok ? "true" : "false", (int)s.wall[1].size(),
               median(s.wall[0]), median(s.wall[1]), best(s.wall[0]), best(s.wall[1]),
               median(s.cpu[0]), median(s.cpu[1]),
               median(s.wall[0]) > 0 ? median(s.wall[1]) / median(s.wall[0]) : 0.0,
               median(s.wall[2]), median(s.wall[3]),
               median(s.wall[2]) > 0 ? median(s.wall[3]) / median(s.wall[2]) : 0.0,
               median_difference(s.wall[0], s.wall[1]), median_difference(s.wall[2], s.wall[3]));
    }
    printf("]}\n");
}

void print_text(const Result &r)
{
    const Args &a = *r.args;
    const double voxels = (double)r.st.active_voxels;
    printf("bench_vdb: OpenVDB %s; %s %dx%dx%d, %llu active voxels (%.1f%%), %zu bricks, "
           "file %.1f MiB, best of %d (built in %.2f s)\n",
           svo_vdb_library_version(), a.in ? a.in : "analytic", r.vol->dims[0], r.vol->dims[1],
           r.vol->dims[2], (unsigned long long)r.st.active_voxels,
           100.0 * voxels / (double)r.st.voxels, r.vol->brick_count, r.file_bytes / 1048576.0,
           a.reps, r.t_build);
    printf("%-16s %10s %14s\n", "step", "seconds", "Mvoxels/s");
    for (const Row &row : r.rows)
        printf("%-16s %10.4f %14.1f\n", row.name, row.seconds, voxels / row.seconds / 1e6);
    if (r.sandbox.empty())
        return;
    for (int k = 0; k < 2; k++) {
        printf("\nsvo_vdb_import in process vs sandboxed, alternated, %d each, %s (seconds: "
               "median, best; cpu: median, with children)%s\n",
               a.sandbox_reps, k ? "a new process per import, as the tools" : "all in this process",
               k ? "; goal: ratio <= 1.10"
                 : "; the in-process side reuses a warm heap and OpenVDB loaded here: what a program "
                   "reading many files pays per file");
        printf("%-26s %9s %17s %17s %12s %12s %6s %8s %8s\n", "file", "bytes", "in process",
               "sandboxed", "cpu in proc", "cpu sandbox", "ratio", "+ms", "pair+ms");
        for (const SandboxRow &s : r.sandbox) {
            const int i = 2 * k, j = 2 * k + 1;
            double x = median(s.wall[i]), y = median(s.wall[j]);
            printf("%-26s %9ld %8.4f %8.4f %8.4f %8.4f %12.4f %12.4f %6.2f %8.1f %8.1f%s\n",
                   s.file.c_str(), s.bytes, x, best(s.wall[i]), y, best(s.wall[j]), median(s.cpu[i]),
                   median(s.cpu[j]), x > 0 ? y / x : 0.0, 1e3 * (y - x),
                   1e3 * median_difference(s.wall[i], s.wall[j]), s.ok ? "" : "  (fails: its error's cost)");
        }
    }
}

long file_size(const std::string &path)
{
    long bytes = 0;
    if (FILE *f = fopen(path.c_str(), "rb")) {
        fseek(f, 0, SEEK_END);
        bytes = ftell(f);
        fclose(f);
    }
    return bytes;
}

} // namespace

int main(int argc, char **argv)
{
    Args args;
    int rc = parse_args(argc, argv, &args);
    if (rc >= 0)
        return rc;
    /* A spawned import's sandbox child outlives it when it is not waited for: it comes back
     * here then, and its CPU time is counted (reap_leftovers). */
    prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0);

    svo_error err = {};
    svo_volume vol = {};
    Result res;
    res.args = &args;
    res.vol = &vol;
    double t0 = now();
    if (args.in ? svo_volume_read(args.in, nullptr, &vol, nullptr, &err) != SVO_OK
                : !build_volume(args.n, &vol, &err)) {
        fprintf(stderr, "bench_vdb: %s\n", err.message);
        return 1;
    }
    res.t_build = now() - t0;
    svo_volume_stats_compute(&vol, &res.st);

    const char *tmp = getenv("TMPDIR");
    std::string base = std::string(tmp && *tmp ? tmp : "/tmp") + "/bench_vdb." +
                       std::to_string((long)getpid());
    std::string ours = base + ".svo.vdb", theirs = base + ".openvdb.vdb";
    if (!time_round_trips(vol, ours, theirs, args.reps, res.rows, &err)) {
        fprintf(stderr, "bench_vdb: %s\n", err.message);
        return 1;
    }
    /* The sandbox's cost: the export, then the shared files. */
    if (args.sandbox_reps > 0) {
        char label[64];
        snprintf(label, sizeof label, "%s %dx%dx%d export", args.in ? "input" : "analytic",
                 vol.dims[0], vol.dims[1], vol.dims[2]);
        res.sandbox.push_back(sandbox_compare(ours, label, args.sandbox_reps));
        for (const std::string &f : shared_files(args.shared))
            res.sandbox.push_back(sandbox_compare(args.shared + "/" + f, f, args.sandbox_reps));
    }
    res.file_bytes = file_size(ours);
    remove(ours.c_str());
    remove(theirs.c_str());
    if (args.json)
        print_json(res);
    else
        print_text(res);
    svo_volume_free(&vol);
    return 0;
}
