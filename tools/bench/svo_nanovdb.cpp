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
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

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
                                  const svo_nanovdb_render_options *opt, svo_view_frame *out,
                                  svo_error *err)
{
    if (!g || !v || !out || !out->aux)
        return svo_error_set(err, SVO_ERR_ARG, "svo_nanovdb_render_tau: NULL argument");
    if (out->width != v->width || out->height != v->height)
        return svo_error_set(err, SVO_ERR_ARG, "svo_nanovdb_render_tau: a %dx%d frame for a "
                             "%dx%d view", out->width, out->height, v->width, v->height);
    float *tau = out->aux;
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
                tau[((size_t)j * (size_t)v->width + (size_t)i) * 4] = (float)(sigma * raw);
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

} // extern "C"
