/* svo_nanovdb.cpp - the NanoVDB benchmark peer (see svo_nanovdb.h). */
#include "svo_nanovdb.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/HDDA.h>
#include <nanovdb/util/OpenToNanoVDB.h>
#include <nanovdb/util/Ray.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "svo_atomic.h"

struct svo_nanovdb_grid {
    nanovdb::GridHandle<nanovdb::HostBuffer> handle;
    const nanovdb::FloatGrid *grid = nullptr;
    std::string name;
};

namespace {

std::once_flag g_init_once;

using RayT = nanovdb::Ray<double>;
using Vec3d = nanovdb::Vec3d;

/* The slab test of the index box [lo, hi) for o + t d, t >= 0: false when missed. A zero
 * direction component is tested by position (no division). */
bool clip_box(const Vec3d &o, const Vec3d &d, const Vec3d &lo, const Vec3d &hi, double &t0,
              double &t1)
{
    t0 = 0.0;
    t1 = 1e300;
    for (int a = 0; a < 3; a++) {
        if (d[a] == 0.0) {
            if (o[a] < lo[a] || o[a] >= hi[a])
                return false;
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        if (ta > tb)
            std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 < t1;
}

/* Optical depth (before sigma) of o + t d over [t0, t1] with nanovdb::HDDA. Each iteration
 * names the cell the HDDA is in at its current dim, asks the tree for the dim at a point
 * inside that cell's chord (its middle), re-levels the HDDA while they differ, then
 * integrates the cell's value (the voxel's, or the tile's) over the chord and steps.
 * hdda.next() is rounded to float by NanoVDB, so it only picks the point; the chord's ends
 * are hdda.time() before and after the step, in double. */
template<typename AccT>
double integrate(const AccT &acc, const RayT &ray, double t1, double stop_raw)
{
    nanovdb::HDDA<RayT, nanovdb::Coord> hdda{}; /* zeroed: init leaves mDelta unset on axes with d = 0 */
    double t0 = ray.t0();
    hdda.init(ray, t0, t1, (int)acc.getDim(nanovdb::RoundDown<nanovdb::Coord>(ray(t0)), ray));
    double tau = 0.0;
    bool raised = false;
    for (long guard = 0; guard < (1L << 24); guard++) {
        double ta = hdda.time();
        double tm = 0.5 * (ta + std::min((double)hdda.next(), t1));
        nanovdb::Coord ijk = nanovdb::RoundDown<nanovdb::Coord>(ray(tm));
        int dim = (int)acc.getDim(ijk, ray);
        /* Down as many levels as the tree asks (a 128 cell may hold a leaf: two levels);
         * up once per step at most, so a chord rounded onto a face cannot ping-pong. */
        if (dim < hdda.dim() || (dim > hdda.dim() && !raised)) {
            raised = raised || dim > hdda.dim();
            hdda.update(ray, dim);
            continue;
        }
        raised = false;
        float v = acc.isActive(ijk) ? acc.getValue(ijk) : 0.0f;
        bool more = hdda.step();
        double tb = std::min(hdda.time(), t1);
        if (v > 0.0f && tb > ta) {
            tau += (double)v * (tb - ta);
            if (tau > stop_raw)
                break;
        }
        if (!more)
            break;
    }
    return tau;
}

} // namespace

extern "C" {

svo_status svo_nanovdb_load(const char *path, const char *grid, svo_nanovdb_grid **out,
                            svo_error *err)
{
    *out = nullptr;
    try {
        std::call_once(g_init_once, [] { openvdb::initialize(); });
        openvdb::io::File file(path);
        file.open(false);
        std::string name;
        openvdb::GridPtrVecPtr metas = file.readAllGridMetadata();
        for (const auto &m : *metas) {
            bool is_float = m->isType<openvdb::FloatGrid>();
            if (grid ? m->getName() == grid : (is_float && (name.empty() || m->getName() == "density")))
                name = m->getName();
            if (grid && m->getName() == grid && !is_float)
                return svo_error_set(err, SVO_ERR_FORMAT, "%s: grid '%s' is %s, not float", path,
                                     grid, m->valueType().c_str());
        }
        if (name.empty())
            return svo_error_set(err, SVO_ERR_FORMAT, grid ? "%s: no grid '%s'" : "%s: no float grid%s",
                                 path, grid ? grid : "");
        openvdb::GridBase::Ptr base = file.readGrid(name);
        file.close();
        openvdb::FloatGrid::Ptr fg = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
        if (!fg->transform().isLinear())
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: grid '%s' has a non-linear transform",
                                 path, name.c_str());
        svo_nanovdb_grid *g = new svo_nanovdb_grid;
        g->handle = nanovdb::openToNanoVDB<nanovdb::HostBuffer>(*fg);
        g->grid = g->handle.grid<float>();
        g->name = name;
        if (!g->grid) {
            delete g;
            return svo_error_set(err, SVO_ERR_FORMAT, "%s: openToNanoVDB gave no float grid", path);
        }
        *out = g;
        return SVO_OK;
    } catch (const std::exception &e) {
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, e.what());
    }
}

void svo_nanovdb_free(svo_nanovdb_grid *g) { delete g; }

void svo_nanovdb_get_info(const svo_nanovdb_grid *g, svo_nanovdb_info *out)
{
    std::memset(out, 0, sizeof *out);
    std::snprintf(out->name, sizeof out->name, "%s", g->name.c_str());
    out->active_voxels = g->grid->activeVoxelCount();
    const nanovdb::CoordBBox &b = g->grid->indexBBox();
    for (int a = 0; a < 3; a++) {
        out->bbox_min[a] = b.min()[a];
        out->bbox_max[a] = b.max()[a];
        out->voxel_size[a] = g->grid->voxelSize()[a];
    }
    /* Column a of B is the image of the world axis a; u is the index of the world origin. */
    Vec3d u = g->grid->worldToIndex(Vec3d(0.0, 0.0, 0.0));
    for (int a = 0; a < 3; a++) {
        Vec3d e(0.0, 0.0, 0.0);
        e[a] = 1.0;
        Vec3d col = g->grid->worldToIndexDir(e);
        for (int r = 0; r < 3; r++)
            out->world_to_index[4 * r + a] = col[r];
    }
    for (int r = 0; r < 3; r++)
        out->world_to_index[4 * r + 3] = u[r];
    out->buffer_bytes = (size_t)g->handle.size();
}

const void *svo_nanovdb_buffer(const svo_nanovdb_grid *g, size_t *bytes)
{
    *bytes = (size_t)g->handle.size();
    return g->handle.data();
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double normalize3(double v[3])
{
    double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0.0)
        for (int a = 0; a < 3; a++)
            v[a] /= l;
    return l;
}

svo_status svo_peer_view_make(const svo_peer_camera *c, svo_peer_view *out, svo_error *err)
{
    if (c->width < 1 || c->height < 1)
        return svo_error_set(err, SVO_ERR_ARG, "image size %dx%d is empty", c->width, c->height);
    if (!(c->fov_deg > 0.0 && c->fov_deg < 180.0))
        return svo_error_set(err, SVO_ERR_ARG, "fov %g is not in (0, 180)", c->fov_deg);
    std::memset(out, 0, sizeof *out);
    for (int a = 0; a < 3; a++) {
        out->eye[a] = c->eye[a];
        out->fwd[a] = c->target[a] - c->eye[a];
    }
    if (!(normalize3(out->fwd) > 0.0))
        return svo_error_set(err, SVO_ERR_ARG, "eye and target are the same point");
    const double up_world[3] = {0.0, 1.0, 0.0};
    cross3(out->fwd, up_world, out->right);
    if (normalize3(out->right) < 1e-12) {
        out->right[0] = 1.0;
        out->right[1] = out->right[2] = 0.0;
    }
    cross3(out->right, out->fwd, out->up);
    normalize3(out->up);
    out->tan_y = std::tan(c->fov_deg * M_PI / 360.0);
    out->tan_x = out->tan_y * (double)c->width / (double)c->height;
    out->width = c->width;
    out->height = c->height;
    return SVO_OK;
}

void svo_peer_view_ray(const svo_peer_view *v, int i, int j, double dir[3])
{
    double sx = (double)(2 * i + 1 - v->width) / (double)v->width * v->tan_x;
    double sy = (double)(v->height - 2 * j - 1) / (double)v->height * v->tan_y;
    for (int a = 0; a < 3; a++)
        dir[a] = v->fwd[a] + v->right[a] * sx + v->up[a] * sy;
    normalize3(dir);
}

svo_status svo_nanovdb_render_tau(const svo_nanovdb_grid *g, const svo_peer_view *v,
                                  const svo_nanovdb_render_options *opt, float *tau,
                                  svo_error *err)
{
    if (!g || !v || !tau)
        return svo_error_set(err, SVO_ERR_ARG, "svo_nanovdb_render_tau: NULL argument");
    double sigma = opt && opt->sigma_scale > 0.0 ? opt->sigma_scale : 1.0;
    double stop_raw = opt && opt->tau_stop > 0.0 ? opt->tau_stop / sigma : 1e300;
    int threads = opt && opt->threads > 0 ? opt->threads : (int)std::thread::hardware_concurrency();
    threads = std::max(1, std::min(threads, std::min(v->height, 256)));
    const nanovdb::FloatGrid *grid = g->grid;
    const nanovdb::CoordBBox &b = grid->indexBBox();
    /* Index box of the active voxels in the +0.5-shifted space: voxel c is [c, c + 1). */
    const Vec3d lo(b.min()[0], b.min()[1], b.min()[2]);
    const Vec3d hi(b.max()[0] + 1.0, b.max()[1] + 1.0, b.max()[2] + 1.0);
    const Vec3d eye = grid->worldToIndex(Vec3d(v->eye[0], v->eye[1], v->eye[2])) + Vec3d(0.5);
    auto rows = [&](int first) {
        auto acc = grid->getAccessor();
        for (int j = first; j < v->height; j += threads) {
            for (int i = 0; i < v->width; i++) {
                double d[3];
                svo_peer_view_ray(v, i, j, d);
                Vec3d dir = grid->worldToIndexDir(Vec3d(d[0], d[1], d[2]));
                double t0, t1, raw = 0.0;
                if (clip_box(eye, dir, lo, hi, t0, t1))
                    raw = integrate(acc, RayT(eye, dir, t0, t1), t1, stop_raw);
                tau[(size_t)j * (size_t)v->width + (size_t)i] = (float)(sigma * raw);
            }
        }
    };
    try {
        std::vector<std::thread> pool;
        for (int t = 1; t < threads; t++)
            pool.emplace_back(rows, t);
        rows(0);
        for (auto &t : pool)
            t.join();
    } catch (const std::exception &e) {
        return svo_error_set(err, SVO_ERR_NOMEM, "svo_nanovdb_render_tau: %s", e.what());
    }
    return SVO_OK;
}

static svo_status write_all(const char *path, const std::string &bytes, svo_error *err)
{
    svo_atomic a;
    svo_status s = svo_atomic_begin(&a, path, err);
    if (s != SVO_OK)
        return s;
    s = svo_atomic_write(&a, bytes.data(), bytes.size(), err);
    if (s != SVO_OK) {
        svo_atomic_abort(&a);
        return s;
    }
    return svo_atomic_commit(&a, err);
}

svo_status svo_nanovdb_write_pfm(const char *path, const float *tau, int width, int height,
                                 svo_error *err)
{
    char head[64];
    int n = std::snprintf(head, sizeof head, "Pf\n%d %d\n-1.0\n", width, height);
    std::string bytes(head, (size_t)n);
    const uint16_t probe = 1;
    const bool little = *(const uint8_t *)&probe == 1;
    for (int j = height - 1; j >= 0; j--)
        for (int i = 0; i < width; i++) {
            float f = tau[(size_t)j * (size_t)width + (size_t)i];
            unsigned char c[4];
            std::memcpy(c, &f, 4);
            if (!little)
                std::swap(c[0], c[3]), std::swap(c[1], c[2]);
            bytes.append((const char *)c, 4);
        }
    return write_all(path, bytes, err);
}

double svo_nanovdb_median(const double *v, int n)
{
    if (n <= 0)
        return 0.0;
    std::vector<double> s(v, v + n);
    std::sort(s.begin(), s.end());
    return n % 2 ? s[(size_t)n / 2] : 0.5 * (s[(size_t)n / 2 - 1] + s[(size_t)n / 2]);
}

svo_status svo_nanovdb_write_stats(const char *path, const char *device, int width, int height,
                                   const double *frame_ms, int frames, svo_error *err)
{
    double mn = frames ? *std::min_element(frame_ms, frame_ms + frames) : 0.0;
    double mx = frames ? *std::max_element(frame_ms, frame_ms + frames) : 0.0;
    std::string dev;
    for (const char *p = device; p && *p; p++) {
        if (*p == '"' || *p == '\\')
            dev += '\\';
        if ((unsigned char)*p >= 0x20)
            dev += *p;
    }
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "{\n  \"device\": \"%s\",\n  \"width\": %d,\n  \"height\": %d,\n"
                  "  \"warmup_frames\": 1,\n  \"frames\": %d,\n"
                  "  \"frame_ms\": {\"median\": %.6f, \"min\": %.6f, \"max\": %.6f, \"all\": [",
                  dev.c_str(), width, height, frames, svo_nanovdb_median(frame_ms, frames), mn, mx);
    std::string s(buf);
    for (int i = 0; i < frames; i++) {
        std::snprintf(buf, sizeof buf, "%s%.6f", i ? ", " : "", frame_ms[i]);
        s += buf;
    }
    s += "]}\n}\n";
    return write_all(path, s, err);
}

} // extern "C"

namespace {

bool parse_doubles(const char *s, double *out, int n)
{
    for (int k = 0; k < n; k++) {
        char *end;
        out[k] = std::strtod(s, &end);
        if (end == s || !std::isfinite(out[k]))
            return false;
        if (k + 1 < n) {
            if (*end != ',')
                return false;
            s = end + 1;
        } else if (*end != 0) {
            return false;
        }
    }
    return true;
}

bool parse_int(const char *s, long lo, long hi, int *out)
{
    char *end;
    long v = std::strtol(s, &end, 10);
    if (end == s || *end != 0 || v < lo || v > hi)
        return false;
    *out = (int)v;
    return true;
}

} // namespace

extern "C" int svo_peer_parse_args(const char *tool, const char *usage_extra, int argc,
                                   char **argv, svo_peer_args *o)
{
    std::memset(o, 0, sizeof *o);
    o->camera.fov_deg = 45.0;
    o->camera.width = 512;
    o->camera.height = 384;
    o->render.sigma_scale = 1.0;
    o->render.tau_stop = std::log(1000.0);
    o->render.threads = 2;
    o->frames = 3;
    int have_eye = 0, have_target = 0;
    auto bad = [&](const char *opt, const char *val) {
        std::fprintf(stderr, "%s: %s: '%s' is not allowed (see --help)\n", tool, opt, val);
        return 2;
    };
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : nullptr;
        static const char *const valued[] = {"--eye", "--target", "--fov", "--size",
                                             "--sigma-scale", "--tau-stop", "--threads",
                                             "--frames", "--grid", "--optical-depth",
                                             "--stats", "--pnanovdb"};
        for (const char *name : valued)
            if (!val && std::strcmp(a, name) == 0) {
                std::fprintf(stderr, "%s: %s needs a value\n", tool, name);
                return 2;
            }
        auto takes = [&](const char *name) {
            if (std::strcmp(a, name) != 0)
                return false;
            i++;
            return true;
        };
        if (!std::strcmp(a, "-h") || !std::strcmp(a, "--help")) {
            std::printf(
                "Usage: %s FILE.vdb --eye X,Y,Z --target X,Y,Z [options]\n"
                "A benchmark peer of svo-view --volume-only: per-pixel optical depth of the primary\n"
                "rays through a float grid (NanoVDB, converted from OpenVDB), timed per frame.\n"
                "  --fov DEG              vertical field of view (default 45), svo-view's pinhole\n"
                "  --size WxH             image size (default 512x384)\n"
                "  --sigma-scale S        tau = S * sum(density * length) (default 1)\n"
                "  --tau-stop T           a ray stops once tau > T (default ln 1000, svo-view's)\n"
                "  --no-ray-stop          integrate every ray to its end (--tau-stop 0)\n"
                "  --threads N            CPU threads (default 2)\n"
                "  --frames N             timed frames after 1 warm-up (default 3)\n"
                "  --grid NAME            the grid (default: density, else the first float grid)\n"
                "  --optical-depth F.pfm  per-pixel tau as svo-view writes it\n"
                "  --stats F.json         frame ms median/min/max as svo-view --stats writes it\n"
                "%s",
                tool, usage_extra ? usage_extra : "");
            return 0;
        } else if (takes("--eye")) {
            if (!parse_doubles(val, o->camera.eye, 3)) return bad("--eye", val);
            have_eye = 1;
        } else if (takes("--target")) {
            if (!parse_doubles(val, o->camera.target, 3)) return bad("--target", val);
            have_target = 1;
        } else if (takes("--fov")) {
            if (!parse_doubles(val, &o->camera.fov_deg, 1) || !(o->camera.fov_deg >= 0.001) ||
                o->camera.fov_deg > 179.0)
                return bad("--fov", val);
        } else if (takes("--size")) {
            int w = 0, h = 0;
            if (std::sscanf(val, "%dx%d", &w, &h) != 2 || w < 1 || h < 1 || w > 16384 || h > 16384)
                return bad("--size", val);
            o->camera.width = w;
            o->camera.height = h;
        } else if (takes("--sigma-scale")) {
            if (!parse_doubles(val, &o->render.sigma_scale, 1) || !(o->render.sigma_scale > 0.0))
                return bad("--sigma-scale", val);
        } else if (takes("--tau-stop")) {
            if (!parse_doubles(val, &o->render.tau_stop, 1) || o->render.tau_stop < 0.0)
                return bad("--tau-stop", val);
        } else if (!std::strcmp(a, "--no-ray-stop")) {
            o->render.tau_stop = 0.0;
        } else if (takes("--threads")) {
            if (!parse_int(val, 1, 256, &o->render.threads)) return bad("--threads", val);
        } else if (takes("--frames")) {
            if (!parse_int(val, 1, 100000, &o->frames)) return bad("--frames", val);
        } else if (takes("--grid")) {
            o->grid = val;
        } else if (takes("--optical-depth")) {
            o->optical_depth = val;
        } else if (takes("--stats")) {
            o->stats = val;
        } else if (takes("--pnanovdb")) {
            o->shader_header = val;
        } else if (a[0] == '-' || o->path) {
            std::fprintf(stderr, "%s: '%s' is not allowed here (see --help)\n", tool, a);
            return 2;
        } else {
            o->path = a;
        }
    }
    if (!o->path || !have_eye || !have_target) {
        std::fprintf(stderr, "%s: FILE.vdb, --eye and --target are needed (see --help)\n", tool);
        return 2;
    }
    return -1;
}
