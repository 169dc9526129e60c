/* bench_nanovdb.cpp - the C++ peer of tools/bench/bench.sh peers: NanoVDB's own HDDA, in double
 * precision, renders the optical depth of svo-view --volume-only's primary rays.
 *
 *   bench_nanovdb smoke.vdb --eye 60,40,90 --target 0,0,0 --size 512x384 --threads 2 \
 *       --sigma-scale 0.01 --frames 3 --optical-depth tau.pfm --stats s.json
 *
 * Prints one line: the grid, the image and the median/min/max ms per frame over --frames
 * frames after one warm-up (wall clock of the whole frame on --threads threads). The work is
 * in svo_nanovdb.cpp; this file is options and timing.
 */
#include "svo_nanovdb.h"

#include <chrono>
#include <cstdio>
#include <vector>

int main(int argc, char **argv)
{
    const char *tool = "bench_nanovdb";
    svo_peer_args a;
    int rc = svo_peer_parse_args(tool, nullptr, argc, argv, &a);
    if (rc >= 0)
        return rc;
    svo_error err = {};
    svo_nanovdb_grid *g = nullptr;
    svo_peer_view view;
    if (svo_peer_view_make(&a.camera, &view, &err) != SVO_OK ||
        svo_nanovdb_load(a.path, a.grid, &g, &err) != SVO_OK) {
        std::fprintf(stderr, "%s: %s\n", tool, err.message);
        return 1;
    }
    svo_nanovdb_info info;
    svo_nanovdb_get_info(g, &info);
    svo_view_frame frame;
    if (svo_view_frame_alloc(&frame, view.width, view.height, &err) != SVO_OK) {
        std::fprintf(stderr, "%s: %s\n", tool, err.message);
        return 1;
    }
    std::vector<double> ms;
    for (int k = 0; k < 1 + a.frames; k++) {
        auto t0 = std::chrono::steady_clock::now();
        if (svo_nanovdb_render_tau(g, &view, &a.render, &frame, &err) != SVO_OK) {
            std::fprintf(stderr, "%s: %s\n", tool, err.message);
            return 1;
        }
        auto t1 = std::chrono::steady_clock::now();
        if (k > 0)
            ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    double mn = ms[0], mx = ms[0];
    for (double v : ms) mn = v < mn ? v : mn, mx = v > mx ? v : mx;
    std::printf("%s: %s grid '%s' (%llu active voxels, NanoVDB %zu bytes), %dx%d, %d threads, "
                "tau stop %g: %.3f ms per frame (median of %d after 1 warm-up; min %.3f, max %.3f)\n",
                tool, a.path, info.name, (unsigned long long)info.active_voxels, info.buffer_bytes,
                view.width, view.height, a.render.threads, a.render.tau_stop,
                svo_view_median(ms.data(), (int)ms.size()), a.frames, mn, mx);
    char device[64];
    std::snprintf(device, sizeof device, "nanovdb::HDDA, double, %d threads", a.render.threads);
    int status = 0;
    if (svo_peer_write_outputs(&a, &info, device, &frame, ms.data(), &err) != SVO_OK) {
        std::fprintf(stderr, "%s: %s\n", tool, err.message);
        status = 1;
    }
    svo_view_frame_free(&frame);
    svo_nanovdb_free(g);
    return status;
}
