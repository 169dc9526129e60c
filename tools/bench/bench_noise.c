/* bench_noise - octave-noise throughput per row kernel and thread count, FastNoise2-style
 * (G evaluations/s, one evaluation = one octave of 3D noise at one point), and the time
 * svo_gen_volume takes for the thesis volume. A benchmark, not a test: it checks nothing.
 *
 *   bench_noise [--res N] [--quick] [--threads N]
 *
 * "raw": every kernel over an N^3 grid (default 256; the scalar kernel over a quarter of
 * it), all octaves of every voxel, no threshold. "gen": svo_gen_volume at N^3 with the
 * thesis noise and threshold 230, with and without the early exit (same bytes). Wall and
 * CPU seconds (getrusage of the process); per-core figures are evaluations / CPU second.
 *
 * FastNoise2-style figures: G evaluations/s counts every octave of every voxel (1.07 G for
 * the thesis 512^3), the early exit's skipped octaves included, as the FastNoise2
 * figure (its own simplex FBm over the same grid: 0.8 s, 1.3 G/s on 2 threads with
 * AVX-512; quoted there, not measured here) does. cyc/eval is CPU seconds times the clock
 * measured by a chain of dependent integer adds (one per cycle), per evaluation: a figure
 * that survives a shared machine better than wall time. The early-exit line gives the
 * octaves a 16-voxel group really evaluates (sampled with the scalar exit rule).
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "svo_gen.h"
#include "svo_gen_internal.h"
#include "svo_noise_simd.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The 1-minute load average, for the record ("?" where /proc is missing). */
static const char *load_average(void)
{
    static char buf[32] = "?";
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) {
        if (fscanf(f, "%31s", buf) != 1)
            strcpy(buf, "?");
        fclose(f);
    }
    return buf;
}

static double cpu_now(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
           (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
}

/* Cycles per second of this core: 4e8 dependent adds take 4e8 cycles on any x86 core of
 * the last decade; timed on the thread's own CPU clock, so other load does not count. */
static double thread_cpu(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double clock_hz(void)
{
#if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__))
    double best = 0.0;
    for (int rep = 0; rep < 3; rep++) {
        unsigned long v = 0;
        double t0 = thread_cpu();
        for (long i = 0; i < 100000000L; i++)
            __asm__ volatile("add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0" : "+r"(v));
        double hz = 4e8 / (thread_cpu() - t0);
        best = hz > best ? hz : best;
    }
    return best;
#else
    return 0.0;
#endif
}

/* Octaves a 16-voxel group evaluates with the early exit, averaged over voxels of a sample
 * of the n^3 thesis grid (every 64th z, every 4th y), and what a per-voxel exit would. */
static void early_exit_work(int n, double *per_group, double *per_voxel)
{
    svo_noise noise;
    svo_noise_octaves oct;
    svo_noise_rows rows;
    svo_noise_init(&noise, 0);
    svo_noise_octaves_init(&oct, SVO_GEN_DEFAULT_OCTAVES, SVO_GEN_DEFAULT_PERSISTENCE,
                           SVO_GEN_DEFAULT_SCALE, SVO_GEN_DEFAULT_LOW, SVO_GEN_DEFAULT_HIGH);
    svo_noise_rows_init(&rows, &noise, &oct, SVO_NOISE_KERNEL_SCALAR, SVO_GEN_DEFAULT_THRESHOLD,
                        1, NULL);
    long voxels = 0, group = 0, single = 0;
    for (int z = 0; z < n; z += 64)
        for (int y = 0; y < n; y += 4)
            for (int x0 = 0; x0 < n; x0 += 16) {
                int most = 0, lanes = n - x0 < 16 ? n - x0 : 16;
                for (int l = 0; l < lanes; l++) {
                    float total = 0.0f;
                    int k = 0;
                    while (k < oct.count) {
                        double f = oct.frequency[k];
                        total += svo_noise3f(&noise, (x0 + l) * f, y * f, z * f) * oct.amplitude_f[k];
                        if (total <= rows.cut[k++])
                            break;
                    }
                    most = k > most ? k : most;
                    single += k;
                }
                group += (long)most * lanes;
                voxels += lanes;
            }
    *per_group = (double)group / (double)voxels;
    *per_voxel = (double)single / (double)voxels;
}

typedef struct job {
    const svo_noise_rows *rows;
    int n, z_begin, z_end;
    double checksum;
} job;

static void *run_job(void *arg)
{
    job *j = arg;
    float *line = malloc((size_t)j->n * sizeof *line);
    double sum = 0.0;
    if (!line)
        return NULL;
    for (int z = j->z_begin; z < j->z_end; z++)
        for (int y = 0; y < j->n; y++) {
            svo_noise_rows_eval(j->rows, 0, j->n, 0.0, (double)y, (double)z, line);
            sum += line[y % j->n];
        }
    j->checksum = sum;
    free(line);
    return NULL;
}

/* n x n x nz voxels on `threads` threads; returns wall seconds, *cpu gets CPU seconds. */
static double raw(const svo_noise_rows *rows, int n, int nz, int threads, double *cpu)
{
    pthread_t tid[64];
    job jobs[64];
    double c0 = cpu_now(), t0 = now();
    for (int t = 0; t < threads; t++) {
        jobs[t] = (job){rows, n, nz * t / threads, nz * (t + 1) / threads, 0.0};
        pthread_create(&tid[t], NULL, run_job, &jobs[t]);
    }
    for (int t = 0; t < threads; t++)
        pthread_join(tid[t], NULL);
    *cpu = cpu_now() - c0;
    return now() - t0;
}

int main(int argc, char **argv)
{
    int res = 256, gen_res = 512, quick = 0, max_threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--quick") == 0)
            quick = 1;
        else if (strcmp(argv[i], "--res") == 0 && i + 1 < argc)
            gen_res = atoi(argv[++i]);
        else if (strcmp(argv[i], "--threads") == 0 && i + 1 < argc)
            max_threads = atoi(argv[++i]);
        else {
            fprintf(stderr, "usage: bench_noise [--res N] [--quick] [--threads N]\n");
            return 2;
        }
    }
    if (quick) {
        res = 128;
        gen_res = gen_res > 256 ? 256 : gen_res;
    }
    if (max_threads < 1)
        max_threads = 1;
    if (max_threads > 64)
        max_threads = 64;

    svo_noise noise;
    svo_noise_octaves oct;
    svo_noise_init(&noise, 0);
    svo_noise_octaves_init(&oct, SVO_GEN_DEFAULT_OCTAVES, SVO_GEN_DEFAULT_PERSISTENCE,
                           SVO_GEN_DEFAULT_SCALE, SVO_GEN_DEFAULT_LOW, SVO_GEN_DEFAULT_HIGH);
    printf("bench_noise: thesis noise (8 octaves, persistence 1, scale 0.0015, -70..400); "
           "best kernel here: %s; %d threads max\n",
           svo_noise_kernel_name(svo_noise_kernel_best()), max_threads);
    double hz = clock_hz();
    printf("clock: %.2f GHz (dependent adds on this thread's CPU clock); load average %s\n",
           hz / 1e9, load_average());
    if (!quick) {
        double per_group, per_voxel;
        early_exit_work(gen_res, &per_group, &per_voxel);
        printf("early exit at %d^3, threshold %.0f: a 16-voxel group evaluates %.2f of %d "
               "octaves (a per-voxel exit would: %.2f)\n",
               gen_res, SVO_GEN_DEFAULT_THRESHOLD, per_group, oct.count, per_voxel);
    }
    printf("FastNoise2 (quoted in issue 7, not measured here): simplex FBm, 512^3 x 8 octaves, "
           "2 threads AVX-512: 0.8 s, 1.3 G_eval/s\n");
    printf("%-6s %-7s %7s %8s %8s %8s %10s %14s %9s %6s\n", "what", "kernel", "threads", "grid",
           "wall_s", "cpu_s", "G_eval/s", "M_eval/s/core", "cyc/eval", "load");

    static const svo_noise_kernel kernels[] = {SVO_NOISE_KERNEL_SCALAR, SVO_NOISE_KERNEL_AVX2,
                                               SVO_NOISE_KERNEL_AVX512};
    for (size_t k = 0; k < 3; k++) {
        if (!svo_noise_kernel_supported(kernels[k]))
            continue;
        svo_noise_rows rows;
        if (svo_noise_rows_init(&rows, &noise, &oct, kernels[k], -INFINITY, 0, NULL) != SVO_OK)
            continue;
        int nz = kernels[k] == SVO_NOISE_KERNEL_SCALAR ? res / 4 : res;
        for (int t = 1; t <= max_threads; t *= 2) {
            double cpu, wall = raw(&rows, res, nz, t, &cpu);
            double ev = (double)res * res * nz * oct.count;
            char grid[32];
            snprintf(grid, sizeof grid, "%dx%dx%d", res, res, nz);
            printf("%-6s %-7s %7d %8s %8.3f %8.3f %10.3f %14.1f %9.2f %6s\n", "raw",
                   svo_noise_kernel_name(kernels[k]), t, grid, wall, cpu, ev / wall / 1e9,
                   ev / cpu / 1e6, cpu * hz / ev, load_average());
            fflush(stdout);
        }
    }

    /* The generator: svo_gen_volume with the tool's defaults. */
    for (size_t k = 0; k < 3; k++) {
        if (!svo_noise_kernel_supported(kernels[k]) ||
            (kernels[k] == SVO_NOISE_KERNEL_SCALAR && gen_res > 256 && !quick))
            continue;
        for (int early = 1; early >= 0; early--)
            for (int t = 1; t <= max_threads; t *= 2) {
                svo_gen_options o = {0}; /* threshold 0: SVO_GEN_DEFAULT_THRESHOLD */
                o.dims[0] = o.dims[1] = o.dims[2] = gen_res;
                o.threads = t;
                svo_gen_knobs knobs = {0};
                knobs.kernel = (int)kernels[k];
                knobs.no_early_exit = !early;
                svo_volume v = {0};
                svo_gen_stats st;
                svo_error err = {0};
                double c0 = cpu_now(), t0 = now();
                if (svo_gen_volume_knobs(&o, &knobs, &v, &st, &err) != SVO_OK) {
                    printf("gen: %s\n", err.message);
                    continue;
                }
                double wall = now() - t0, cpu = cpu_now() - c0;
                char what[16], grid[32];
                snprintf(what, sizeof what, "gen%s", early ? "+ee" : "");
                snprintf(grid, sizeof grid, "%d^3", gen_res);
                printf("%-6s %-7s %7d %8s %8.3f %8.3f %10.3f %14.1f %9.2f %6s\n", what,
                       svo_noise_kernel_name(kernels[k]), t, grid, wall, cpu,
                       (double)st.evaluations / wall / 1e9, (double)st.evaluations / cpu / 1e6,
                       cpu * hz / (double)st.evaluations, load_average());
                fflush(stdout);
                svo_volume_free(&v);
            }
    }
    return 0;
}
