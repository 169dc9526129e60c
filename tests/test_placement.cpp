/* test_placement.cpp - svo-view draws every grid by its full index-to-world transform
 * (issue 12's accuracy contract), checked from outside as a user would run the tools.
 *
 *   test_placement cpu [BIN_DIR]     svo-view --headless --cpu
 *   test_placement gl  [BIN_DIR]     svo-view --headless --gpu (fails without GL 4.3 unless
 *                                    SVO_TEST_ALLOW_NO_GL=1, which makes it a skip: exit 77)
 *   test_placement cpu BIN_DIR e h2  only those cases (ids as printed: a b c d d2 ... j2)
 *
 * BIN_DIR holds svo-pack, svo-view and svo-info (default $SVO_BINARY_DIR/bin). Each case
 * builds a float grid "density" with the OpenVDB API, writes it to a .vdb in a temp dir
 * (removed at exit; kept with SVO_TEST_KEEP=1), packs it with svo-pack, renders the optical
 * depth with svo-view --volume-only --no-ray-stop and compares every pixel with a reference
 * computed here in double: the README's camera ray, mapped by the inverse of the scene map
 * into index space (the direction not renormalized, so t stays the scene distance), and
 * intersected by slab tests with every active voxel's cell and every active tile's box.
 * Nothing of runtime/ or shaders/ is included or linked.
 *
 * The scene map (issue 12): scene = S(R world), world = A c + t the grid's transform, R the
 * --up rotation. With --world-units S is the identity; otherwise, B the box around R world
 * of svo-pack's index box [index_min - 0.5, index_min + dims - 0.5], E its extent and
 * s = V / max(E): scene = s (R world - centre(B)) + (0, V/8 + s E.y/2, 0).
 *
 * A pixel passes when |tau - ref| <= 1e-4 ref + 1e-6 sigma rho_max diag (diag: the longest
 * cell diagonal in scene units). The renderer's ray is float: its direction carries a
 * rounding of ~6e-8 that moves the ray sideways by 6e-8 of the distance, so a pixel that
 * misses the bound is also compared with the envelope of four rays whose eye is displaced
 * across the ray by 2^-23 of the farthest distance at which the ray passes within a voxel
 * of the data; those pixels are counted apart. A negative control runs the same check
 * against the volume displaced by 0.1 voxel on each index axis: it must fail, or the test
 * could not.
 */
extern "C" {
#include "testutil.h"
}

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <tuple>
#include <vector>

using openvdb::Coord;

namespace {

/* ---- Small double linear algebra ------------------------------------------------------ */

struct V3 {
    double x = 0, y = 0, z = 0;
    double operator[](int k) const { return k == 0 ? x : (k == 1 ? y : z); }
    double &operator[](int k) { return k == 0 ? x : (k == 1 ? y : z); }
};
V3 v3(double x, double y, double z) { V3 v; v.x = x; v.y = y; v.z = z; return v; }
V3 operator+(V3 a, V3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
V3 operator-(V3 a, V3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
V3 operator*(V3 a, double s) { return v3(a.x * s, a.y * s, a.z * s); }
double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 cross(V3 a, V3 b) { return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
double len(V3 a) { return std::sqrt(dot(a, a)); }
V3 unit(V3 a) { return a * (1.0 / len(a)); }

struct M3 {
    double m[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
};
M3 ident(double s = 1.0)
{
    M3 r;
    for (int i = 0; i < 3; i++)
        r.m[i][i] = s;
    return r;
}
M3 rows(V3 a, V3 b, V3 c)
{
    M3 r;
    for (int k = 0; k < 3; k++) {
        r.m[0][k] = a[k];
        r.m[1][k] = b[k];
        r.m[2][k] = c[k];
    }
    return r;
}
M3 operator*(const M3 &a, const M3 &b)
{
    M3 r;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                r.m[i][j] += a.m[i][k] * b.m[k][j];
    return r;
}
M3 operator*(const M3 &a, double s)
{
    M3 r = a;
    for (auto &row : r.m)
        for (double &x : row)
            x *= s;
    return r;
}
V3 operator*(const M3 &a, V3 v)
{
    return v3(a.m[0][0] * v.x + a.m[0][1] * v.y + a.m[0][2] * v.z,
              a.m[1][0] * v.x + a.m[1][1] * v.y + a.m[1][2] * v.z,
              a.m[2][0] * v.x + a.m[2][1] * v.y + a.m[2][2] * v.z);
}
M3 inverse(const M3 &a)
{
    const double(*m)[3] = a.m;
    double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                 m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                 m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    M3 r;
    r.m[0][0] = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) / det;
    r.m[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) / det;
    r.m[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) / det;
    r.m[1][0] = (m[1][2] * m[2][0] - m[1][0] * m[2][2]) / det;
    r.m[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) / det;
    r.m[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) / det;
    r.m[2][0] = (m[1][0] * m[2][1] - m[1][1] * m[2][0]) / det;
    r.m[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) / det;
    r.m[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) / det;
    return r;
}
/* Rotation by deg degrees about axis (right-handed, Rodrigues). */
M3 rotation(V3 axis, double deg)
{
    V3 u = unit(axis);
    double a = deg * M_PI / 180.0, c = std::cos(a), s = std::sin(a), C = 1.0 - c;
    return rows(v3(c + u.x * u.x * C, u.x * u.y * C - u.z * s, u.x * u.z * C + u.y * s),
                v3(u.y * u.x * C + u.z * s, c + u.y * u.y * C, u.y * u.z * C - u.x * s),
                v3(u.z * u.x * C - u.y * s, u.z * u.y * C + u.x * s, c + u.z * u.z * C));
}

/* The --up rotation: maps the volume's up axis to scene +y. */
M3 up_rotation(const std::string &up)
{
    if (up == "+z") return rows(v3(1, 0, 0), v3(0, 0, 1), v3(0, -1, 0));   /* (x, z, -y) */
    if (up == "-z") return rows(v3(1, 0, 0), v3(0, 0, -1), v3(0, 1, 0));   /* (x, -z, y) */
    if (up == "+x") return rows(v3(0, -1, 0), v3(1, 0, 0), v3(0, 0, 1));   /* (-y, x, z) */
    if (up == "-x") return rows(v3(0, 1, 0), v3(-1, 0, 0), v3(0, 0, 1));   /* (y, -x, z) */
    if (up == "-y") return rows(v3(1, 0, 0), v3(0, -1, 0), v3(0, 0, -1));  /* (x, -y, -z) */
    return ident();
}

/* ---- Grids through the OpenVDB API ---------------------------------------------------- */

/* A linear transform world = A c + t (OpenVDB's matrices act on row vectors). */
openvdb::math::Transform::Ptr make_transform(const M3 &a, V3 t)
{
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            m[j][i] = a.m[i][j];
        m[3][i] = t[i];
    }
    return openvdb::math::Transform::createLinearTransform(m);
}

openvdb::FloatGrid::Ptr new_grid(const M3 &a, V3 t)
{
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    g->setTransform(make_transform(a, t));
    return g;
}

/* An ellipsoidal Gaussian blob in index space: radii r, values 0.1 + 0.9 exp(-2 q^2)
 * (q = 1 on the surface: 0.22 there, 1 at the centre). */
void blob(openvdb::FloatGrid &g, V3 c, V3 r)
{
    auto acc = g.getAccessor();
    for (int z = (int)std::floor(c.z - r.z); z <= (int)std::ceil(c.z + r.z); z++)
        for (int y = (int)std::floor(c.y - r.y); y <= (int)std::ceil(c.y + r.y); y++)
            for (int x = (int)std::floor(c.x - r.x); x <= (int)std::ceil(c.x + r.x); x++) {
                double qx = (x - c.x) / r.x, qy = (y - c.y) / r.y, qz = (z - c.z) / r.z;
                double q2 = qx * qx + qy * qy + qz * qz;
                if (q2 <= 1.0)
                    acc.setValue(Coord(x, y, z), (float)(0.1 + 0.9 * std::exp(-2.0 * q2)));
            }
}
void blob(openvdb::FloatGrid &g, V3 c, double r) { blob(g, c, v3(r, r, r)); }

void voxel(openvdb::FloatGrid &g, int x, int y, int z, float v) { g.tree().setValue(Coord(x, y, z), v); }

/* ---- The scene and the reference ------------------------------------------------------ */

struct Block {                 /* an OpenVDB leaf's voxels, or one tile */
    double lo[3], hi[3];       /* index box */
    double xlo[3], xhi[3];     /* the same grown by a voxel: where the envelope is needed */
    std::vector<int64_t> c;    /* voxel coordinates, 3 per voxel (empty for a tile) */
    std::vector<double> v;     /* voxel values, or the tile's one value */
    bool tile = false;
};

struct Scene {
    M3 L, Linv;                /* scene = L c + b */
    V3 b;
    double data_lo[3], data_hi[3];  /* svo-pack's index box of the data's cells */
    int64_t imin[3], dims[3];
    double diag = 0;           /* the longest cell diagonal, scene units */
    double rho_max = 0;
    V3 act_lo, act_hi;         /* scene box of the active cells (for framing) */
    std::vector<Block> blocks;
    size_t voxels = 0, tiles = 0;
};

struct Case {
    std::string id, what;
    openvdb::FloatGrid::Ptr grid;
    bool world_units = false;
    double volume_size = 8;
    std::string up;            /* "" : no --up option (the default, +y) */
    V3 eye, target;
    double fov = 40;
    /* Sets eye, target, fov once the scene map is known. */
    std::function<void(Case &, const Scene &)> camera;
};

Scene make_scene(const Case &cs)
{
    const openvdb::FloatGrid &g = *cs.grid;
    Scene sc;
    openvdb::Mat4d m = g.transform().baseMap()->getAffineMap()->getMat4();
    M3 a;
    V3 t;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            a.m[i][j] = m[j][i];
        t[i] = m[3][i];
    }
    openvdb::CoordBBox bb = g.evalActiveVoxelBoundingBox();
    for (int k = 0; k < 3; k++) {
        sc.imin[k] = bb.min()[k];
        sc.dims[k] = (int64_t)bb.max()[k] - bb.min()[k] + 1;
        sc.data_lo[k] = (double)sc.imin[k] - 0.5;
        sc.data_hi[k] = (double)(sc.imin[k] + sc.dims[k]) - 0.5;
    }
    M3 r = up_rotation(cs.up);
    M3 ra = r * a;
    V3 rt = r * t;
    double s = 1.0;
    V3 off;
    if (!cs.world_units) {
        double blo[3] = {INFINITY, INFINITY, INFINITY}, bhi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (int corner = 0; corner < 8; corner++) {
            V3 c = v3(corner & 1 ? sc.data_hi[0] : sc.data_lo[0], corner & 2 ? sc.data_hi[1] : sc.data_lo[1],
                      corner & 4 ? sc.data_hi[2] : sc.data_lo[2]);
            V3 w = ra * c + rt;
            for (int k = 0; k < 3; k++) {
                blo[k] = std::min(blo[k], w[k]);
                bhi[k] = std::max(bhi[k], w[k]);
            }
        }
        double e[3] = {bhi[0] - blo[0], bhi[1] - blo[1], bhi[2] - blo[2]};
        s = cs.volume_size / std::max(e[0], std::max(e[1], e[2]));
        V3 centre = v3(0.5 * (blo[0] + bhi[0]), 0.5 * (blo[1] + bhi[1]), 0.5 * (blo[2] + bhi[2]));
        off = v3(0, cs.volume_size / 8.0 + s * e[1] / 2.0, 0) - centre * s;
    }
    sc.L = ra * s;
    sc.b = rt * s + off;
    sc.Linv = inverse(sc.L);
    for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2)
            sc.diag = std::max(sc.diag, len(sc.L * v3(1, sy, sz)));

    /* The active values, voxels grouped by leaf so that a ray tests a leaf's box first. */
    std::map<std::tuple<int, int, int>, size_t> leaf_of;
    V3 half;   /* half the scene extent of one cell */
    for (int k = 0; k < 3; k++)
        half[k] = 0.5 * (std::fabs(sc.L.m[k][0]) + std::fabs(sc.L.m[k][1]) + std::fabs(sc.L.m[k][2]));
    sc.act_lo = v3(INFINITY, INFINITY, INFINITY);
    sc.act_hi = v3(-INFINITY, -INFINITY, -INFINITY);
    auto grow = [&sc](V3 p) {
        for (int k = 0; k < 3; k++) {
            sc.act_lo[k] = std::min(sc.act_lo[k], p[k]);
            sc.act_hi[k] = std::max(sc.act_hi[k], p[k]);
        }
    };
    for (auto it = g.tree().cbeginValueOn(); it; ++it) {
        double value = (double)*it;
        sc.rho_max = std::max(sc.rho_max, value);
        if (it.isVoxelValue()) {
            Coord c = it.getCoord();
            auto key = std::make_tuple(c.x() & ~7, c.y() & ~7, c.z() & ~7);
            auto found = leaf_of.find(key);
            if (found == leaf_of.end()) {
                Block blk;
                int o[3] = {std::get<0>(key), std::get<1>(key), std::get<2>(key)};
                for (int k = 0; k < 3; k++) {
                    blk.lo[k] = o[k] - 0.5;
                    blk.hi[k] = o[k] + 7.5;
                    blk.xlo[k] = blk.lo[k] - 1.0;
                    blk.xhi[k] = blk.hi[k] + 1.0;
                }
                sc.blocks.push_back(blk);
                found = leaf_of.emplace(key, sc.blocks.size() - 1).first;
            }
            Block &blk = sc.blocks[found->second];
            for (int k = 0; k < 3; k++)
                blk.c.push_back(c[k]);
            blk.v.push_back(value);
            sc.voxels++;
            V3 p = sc.L * v3(c.x(), c.y(), c.z()) + sc.b;
            grow(p - half);
            grow(p + half);
        } else {
            openvdb::CoordBBox tb;
            it.getBoundingBox(tb);
            Block blk;
            blk.tile = true;
            for (int k = 0; k < 3; k++) {
                blk.lo[k] = tb.min()[k] - 0.5;
                blk.hi[k] = tb.max()[k] + 0.5;
                blk.xlo[k] = blk.lo[k] - 1.0;
                blk.xhi[k] = blk.hi[k] + 1.0;
            }
            blk.v.push_back(value);
            sc.blocks.push_back(blk);
            sc.tiles++;
            for (int corner = 0; corner < 8; corner++)
                grow(sc.L * v3(corner & 1 ? blk.hi[0] : blk.lo[0], corner & 2 ? blk.hi[1] : blk.lo[1],
                               corner & 4 ? blk.hi[2] : blk.lo[2]) + sc.b);
        }
    }
    return sc;
}

/* The t-span (t >= 0) of the ray o + t d inside [lo, hi]; false when empty. idx: 1 / d. */
inline bool slab(const double o[3], const double d[3], const double idx[3], const double lo[3],
                 const double hi[3], double *t0, double *t1)
{
    double a = 0.0, b = INFINITY;
    for (int k = 0; k < 3; k++) {
        if (d[k] == 0.0) {
            if (o[k] < lo[k] || o[k] > hi[k])
                return false;
            continue;
        }
        double ta = (lo[k] - o[k]) * idx[k], tb = (hi[k] - o[k]) * idx[k];
        if (ta > tb)
            std::swap(ta, tb);
        a = std::max(a, ta);
        b = std::min(b, tb);
    }
    *t0 = a;
    *t1 = b;
    return b > a;
}

/* The index-space ray of the scene ray eye + t dir, the volume shifted by shift. */
struct IRay {
    double o[3], d[3], idx[3];
};
IRay index_ray(const Scene &sc, V3 eye, V3 dir, V3 shift)
{
    V3 oi = sc.Linv * (eye - sc.b) - shift, di = sc.Linv * dir;
    IRay r;
    for (int k = 0; k < 3; k++) {
        r.o[k] = oi[k];
        r.d[k] = di[k];
        r.idx[k] = di[k] != 0.0 ? 1.0 / di[k] : 0.0;
    }
    return r;
}

/* sum(value * scene length) of the scene ray eye + t dir (|dir| = 1) through the volume
 * shifted by shift (index units). *reach (when not NULL): the farthest t at which the ray
 * is within a voxel of a block of data, -1 when it is nowhere near any. */
double ref_tau(const Scene &sc, V3 eye, V3 dir, V3 shift, double *reach)
{
    IRay r = index_ray(sc, eye, dir, shift);
    const double *o = r.o, *d = r.d, *idx = r.idx;
    double t0, t1, tau = 0.0, far = -1.0;
    for (const Block &blk : sc.blocks) {
        if (!slab(o, d, idx, blk.xlo, blk.xhi, &t0, &t1))
            continue;
        far = std::max(far, t1);
        if (blk.tile) {
            if (slab(o, d, idx, blk.lo, blk.hi, &t0, &t1))
                tau += blk.v[0] * (t1 - t0);
            continue;
        }
        for (size_t n = 0; n < blk.v.size(); n++) {
            double lo[3], hi[3];
            for (int k = 0; k < 3; k++) {
                lo[k] = (double)blk.c[3 * n + k] - 0.5;
                hi[k] = (double)blk.c[3 * n + k] + 0.5;
            }
            if (slab(o, d, idx, lo, hi, &t0, &t1))
                tau += blk.v[n] * (t1 - t0);
        }
    }
    if (reach)
        *reach = far;
    return tau;
}

/* The README's camera: pixel (i, j), j = 0 the top row. */
struct Camera {
    V3 eye, fwd, right, up;
    double tx, ty;
    int w, h;
};
Camera make_camera(V3 eye, V3 target, double fov_deg, int w, int h)
{
    Camera c;
    c.eye = eye;
    c.fwd = unit(target - eye);
    V3 r = cross(c.fwd, v3(0, 1, 0));
    c.right = len(r) > 1e-12 ? unit(r) : v3(1, 0, 0);
    c.up = cross(c.right, c.fwd);
    c.ty = std::tan(0.5 * fov_deg * M_PI / 180.0);
    c.tx = c.ty * w / h;
    c.w = w;
    c.h = h;
    return c;
}
V3 pixel_dir(const Camera &c, int i, int j)
{
    double sx = (2.0 * i + 1.0 - c.w) / c.w * c.tx, sy = (c.h - 2.0 * j - 1.0) / c.h * c.ty;
    return unit(c.fwd + c.right * sx + c.up * sy);
}

/* Frames the active data from direction view (target -> eye): the eye at 2.5 radii. */
void frame(Case &cs, const Scene &sc, V3 view)
{
    V3 centre = (sc.act_lo + sc.act_hi) * 0.5;
    double radius = 0.5 * len(sc.act_hi - sc.act_lo);
    cs.target = centre;
    cs.eye = centre + unit(view) * (2.5 * radius);
    cs.fov = 2.0 * std::atan(1.0 / 2.5) * 180.0 / M_PI;
}

/* ---- The comparison ------------------------------------------------------------------- */

struct Verdict {
    long checked = 0, nonempty = 0, bad = 0, displaced = 0;
    double worst = 0, worst_exact = 0, worst_rel = 0, median_rel = 0;
    int wi = -1, wj = -1;      /* the worst pixel */
    double wtau = 0, wref = 0;
    int fi[5], fj[5];
    double ftau[5], fref[5];
};

/* ref_tau (sigma 1) and its reach for every pixel, rows top to bottom. */
void reference_image(const Scene &sc, const Camera &cam, V3 shift, std::vector<double> *ref,
                     std::vector<double> *reach)
{
    ref->assign((size_t)cam.w * cam.h, 0.0);
    reach->assign(ref->size(), -1.0);
    for (int j = 0; j < cam.h; j++)
        for (int i = 0; i < cam.w; i++) {
            size_t p = (size_t)j * cam.w + i;
            (*ref)[p] = ref_tau(sc, cam.eye, pixel_dir(cam, i, j), shift, &(*reach)[p]);
        }
}

/* Checks a frame of tau against sigma * ref_tau of the volume shifted by shift, given that
 * reference's image ref1 (sigma 1) and reaches. */
Verdict compare(const Scene &sc, const Camera &cam, const std::vector<float> &tau, double sigma,
                V3 shift, const std::vector<double> &ref1, const std::vector<double> &reach)
{
    Verdict vd;
    double floor_abs = 1e-6 * sigma * sc.rho_max * sc.diag;
    double max_ref = 0;
    for (double r : ref1)
        max_ref = std::max(max_ref, sigma * r);
    std::vector<double> rels;
    for (int j = 0; j < cam.h; j++)
        for (int i = 0; i < cam.w; i++) {
            size_t p = (size_t)j * cam.w + i;
            double t = tau[p], ref = sigma * ref1[p];
            vd.checked++;
            if (ref > 0 || t != 0)
                vd.nonempty++;
            double bound = 1e-4 * ref + floor_abs;
            double err = std::isfinite(t) ? std::fabs(t - ref) : INFINITY;
            vd.worst_exact = std::max(vd.worst_exact, err / bound);
            if (ref > 1e-3 * max_ref && ref > 0) {
                vd.worst_rel = std::max(vd.worst_rel, err / ref);
                rels.push_back(err / ref);
            }
            double excess = err / bound;
            if (err > bound && std::isfinite(t) && reach[p] > 0) {
                /* The envelope of rays displaced across this one by the float rounding of
                 * its direction, at the farthest distance where that can matter. */
                V3 d = pixel_dir(cam, i, j);
                double delta = std::ldexp(reach[p], -23);
                int k = std::fabs(d.x) <= std::fabs(d.y) && std::fabs(d.x) <= std::fabs(d.z) ? 0
                            : (std::fabs(d.y) <= std::fabs(d.z) ? 1 : 2);
                V3 e = v3(k == 0, k == 1, k == 2);
                V3 u1 = unit(cross(d, e)), u2 = unit(cross(d, u1));
                double lo = ref, hi = ref;
                const V3 moves[4] = {u1 * delta, u1 * -delta, u2 * delta, u2 * -delta};
                for (const V3 &mv : moves) {
                    double r = sigma * ref_tau(sc, cam.eye + mv, d, shift, nullptr);
                    lo = std::min(lo, r);
                    hi = std::max(hi, r);
                }
                double b2 = 1e-4 * hi + floor_abs;
                double out = t < lo ? lo - t : (t > hi ? t - hi : 0.0);
                excess = out / b2;
                if (out <= b2)
                    vd.displaced++;
            }
            if (excess > vd.worst || vd.wi < 0) {
                vd.worst = excess;
                vd.wi = i;
                vd.wj = j;
                vd.wtau = t;
                vd.wref = ref;
            }
            if (excess > 1.0) {
                if (vd.bad < 5) {
                    vd.fi[vd.bad] = i;
                    vd.fj[vd.bad] = j;
                    vd.ftau[vd.bad] = t;
                    vd.fref[vd.bad] = ref;
                }
                vd.bad++;
            }
        }
    if (!rels.empty()) {
        std::nth_element(rels.begin(), rels.begin() + rels.size() / 2, rels.end());
        vd.median_rel = rels[rels.size() / 2];
    }
    return vd;
}

/* ---- Files and tools ------------------------------------------------------------------ */

std::string g_dir, g_bin;

std::string path_in(const std::string &name) { return g_dir + "/" + name; }

/* Reads a PFM "Pf" (one channel) into rows top to bottom; empty on failure. */
std::vector<float> read_pfm(const std::string &path, int want_w, int want_h, std::string *why)
{
    std::vector<float> img;
    FILE *f = fopen(path.c_str(), "rb");
    if (!f) {
        *why = path + ": cannot open";
        return img;
    }
    char magic[3] = {0};
    int w = 0, h = 0;
    double scale = 0;
    if (fscanf(f, "%2s %d %d %lf", magic, &w, &h, &scale) != 4 || strcmp(magic, "Pf") != 0 ||
        fgetc(f) != '\n' || w != want_w || h != want_h || scale == 0) {
        *why = path + ": not a " + std::to_string(want_w) + "x" + std::to_string(want_h) + " Pf file";
        fclose(f);
        return img;
    }
    std::vector<unsigned char> raw((size_t)w * h * 4);
    if (fread(raw.data(), 1, raw.size(), f) != raw.size()) {
        *why = path + ": short file";
        fclose(f);
        return img;
    }
    fclose(f);
    img.resize((size_t)w * h);
    for (int r = 0; r < h; r++)          /* file rows run bottom to top */
        for (int i = 0; i < w; i++) {
            const unsigned char *b = &raw[((size_t)r * w + i) * 4];
            uint32_t x = scale < 0 ? (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24
                                   : (uint32_t)b[3] | (uint32_t)b[2] << 8 | (uint32_t)b[1] << 16 | (uint32_t)b[0] << 24;
            float v;
            memcpy(&v, &x, 4);
            img[(size_t)(h - 1 - r) * w + i] = v;
        }
    return img;
}

/* The numbers after "key": [ in svo-info --json output. */
bool json_numbers(const char *text, const char *key, double *out, int n)
{
    std::string k = std::string("\"") + key + "\": [";
    const char *p = strstr(text, k.c_str());
    if (!p)
        return false;
    p += k.size();
    for (int i = 0; i < n; i++) {
        char *end;
        out[i] = strtod(p, &end);
        if (end == p)
            return false;
        p = end;
        while (*p == ',' || *p == ' ')
            p++;
    }
    return true;
}

std::string fmt3(V3 v)
{
    char b[96];
    snprintf(b, sizeof b, "%.17g,%.17g,%.17g", v.x, v.y, v.z);
    return b;
}

/* ---- The cases ------------------------------------------------------------------------ */

std::vector<Case> make_cases()
{
    std::vector<Case> cases;
    auto add = [&cases](const char *id, const char *what, openvdb::FloatGrid::Ptr g) -> Case & {
        Case c;
        c.id = id;
        c.what = what;
        c.grid = g;
        cases.push_back(c);
        return cases.back();
    };
    auto framed = [](V3 view) { return [view](Case &c, const Scene &s) { frame(c, s, view); }; };
    /* A blob of radius 8 at the index origin and three isolated voxels around it. */
    auto standard = [](openvdb::FloatGrid &g) {
        blob(g, v3(0.3, -0.2, 0.1), 8.0);
        voxel(g, 11, -9, 4, 0.9f);
        voxel(g, -10, 8, -6, 0.6f);
        voxel(g, 3, 12, -2, 1.0f);
    };

    {
        auto g = new_grid(rotation(v3(1, 2, 3), 37) * 0.05, v3(0.3, -0.2, 0.1));
        standard(*g);
        Case &c = add("a", "rotated 37 deg about (1,2,3), voxel 0.05, --volume-size 8", g);
        c.volume_size = 8;
        c.camera = framed(v3(0.6, 0.45, 0.8));
    }
    {
        auto g = new_grid(rows(v3(0.01, 0, 0), v3(0, 0.2, 0), v3(0, 0, 0.02)), v3(0.5, -1, 0.25));
        blob(*g, v3(0, 0, 0), v3(20, 3, 12));
        voxel(*g, 25, 0, 0, 0.8f);
        voxel(*g, 0, 5, 0, 1.0f);
        voxel(*g, 0, 0, -15, 0.5f);
        Case &c = add("b", "anisotropic voxels 0.01 x 0.2 x 0.02, --volume-size 8", g);
        c.volume_size = 8;
        c.camera = framed(v3(0.5, 0.3, 0.8));
    }
    {
        M3 shear = rows(v3(1, 0.4, 0), v3(0, 1, 0.2), v3(0, 0, 1)) * 0.05;
        auto g = new_grid(shear, v3(-0.1, 0.2, 0.3));
        standard(*g);
        Case &c = add("c", "sheared A = [[1,.4,0],[0,1,.2],[0,0,1]] * 0.05, --volume-size 6", g);
        c.volume_size = 6;
        c.camera = framed(v3(-0.5, 0.4, 0.75));
    }
    /* Tiles: three 8^3 tiles (level 1) beside voxel blobs in their own leaves. */
    auto tiles = [](openvdb::FloatGrid &g) {
        blob(g, v3(3, 3, 3), 3.4);
        blob(g, v3(-6, 4, 4), 4.0);
        g.tree().addTile(1, Coord(8, 0, 0), 0.3f, true);
        g.tree().addTile(1, Coord(8, 8, 0), 0.7f, true);
        g.tree().addTile(1, Coord(0, 8, 8), 0.5f, true);
        voxel(g, 17, 3, 12, 0.9f);
    };
    {
        auto g = new_grid(rows(v3(0.1, 0, 0), v3(0, 0.12, 0), v3(0, 0, 0.08)), v3(-1, 0.5, 2));
        tiles(*g);
        Case &c = add("d", "active tiles (8^3) next to voxels, axis-aligned 0.1 x 0.12 x 0.08, --volume-size 8", g);
        c.volume_size = 8;
        c.camera = framed(v3(0.55, 0.5, 0.7));
    }
    {
        M3 a = rotation(v3(0, 1, 0), 45) * rows(v3(0.01, 0, 0), v3(0, 0.02, 0), v3(0, 0, 0.01));
        auto g = new_grid(a, v3(0.2, 0, -0.1));
        tiles(*g);
        Case &c = add("d2", "active tiles, rotated 45 deg about y, voxels 0.01 x 0.02 x 0.01, --world-units", g);
        c.world_units = true;
        c.camera = framed(v3(0.4, 0.6, 0.7));
    }
    {
        auto g = new_grid(ident(1e-3), v3(1e6, -2.5e5, 77));
        standard(*g);
        Case &c = add("e", "blob at (1e6, -2.5e5, 77), voxel 1e-3, --world-units, eye 0.1 away", g);
        c.world_units = true;
        c.camera = [](Case &cam, const Scene &s) {
            frame(cam, s, v3(0.3, 0.5, 0.8));
            cam.eye = cam.target + unit(v3(0.3, 0.5, 0.8)) * 0.1;
            double radius = 0.5 * len(s.act_hi - s.act_lo);
            cam.fov = 2.0 * std::atan(radius / 0.1) * 180.0 / M_PI;
        };
    }
    {
        auto g = new_grid(ident(1e-4), v3(2e-3, -1e-3, 5e-4));
        standard(*g);
        Case &c = add("f", "voxel 1e-4, --world-units", g);
        c.world_units = true;
        c.camera = framed(v3(0.7, 0.4, 0.6));
    }
    {
        auto g = new_grid(ident(1e4), v3(-3e4, 5e4, 1e4));
        standard(*g);
        Case &c = add("g", "voxel 1e4, --world-units", g);
        c.world_units = true;
        c.camera = framed(v3(-0.6, 0.5, 0.6));
    }
    /* Depth 16: voxels at both ends of the 65536^3 box, blobs near a corner and the centre. */
    auto deep = [](openvdb::FloatGrid &g) {
        voxel(g, 0, 0, 0, 1.0f);
        voxel(g, 65535, 65535, 65535, 1.0f);
        blob(g, v3(60, 45, 50), 5.0);
        blob(g, v3(32790, 32800, 32780), 5.0);
        voxel(g, 32768, 32768, 32768, 0.8f);
        voxel(g, 66, 52, 41, 0.7f);
    };
    auto inside = [](V3 eye_index, V3 target_index, double fov) {
        return [=](Case &c, const Scene &s) {
            c.eye = s.L * eye_index + s.b;
            c.target = s.L * target_index + s.b;
            c.fov = fov;
        };
    };
    {
        auto g = new_grid(ident(0.01), v3(0, 0, 0));
        deep(*g);
        Case &c = add("h", "depth 16 (65536 voxels an axis), voxel 0.01, eye inside near the root's corner", g);
        c.world_units = true;
        c.camera = inside(v3(20.3, 12.7, 8.1), v3(60, 45, 50), 24);
    }
    {
        auto g = new_grid(ident(0.01), v3(0, 0, 0));
        deep(*g);
        Case &c = add("h2", "depth 16, eye inside at the tree's centre", g);
        c.world_units = true;
        c.camera = inside(v3(32768.37, 32771.61, 32760.23), v3(32790, 32800, 32780), 30);
    }
    {
        auto g = new_grid(rotation(v3(-0.3, 1, 0.5), 50) * 0.05, v3(0.2, 0.1, -0.3));
        blob(*g, v3(0, 0, 0), 10.0);
        voxel(*g, 14, 3, -2, 1.0f);
        Case &c = add("i", "eye inside a grid rotated 50 deg about (-0.3,1,0.5), voxel 0.05, --world-units", g);
        c.world_units = true;
        c.camera = inside(v3(2.3, -1.6, 0.7), v3(9, 4, -3), 70);
    }
    /* A plume along index z (an elongated blob, a puff above it, a voxel at the top). */
    auto plume = [](openvdb::FloatGrid &g) {
        blob(g, v3(0, 0, 0), v3(4, 4, 14));
        blob(g, v3(1, 0, 18), 3.0);
        voxel(g, 0, 0, 24, 1.0f);
    };
    {
        auto g = new_grid(ident(0.1), v3(0, 0, 0));
        plume(*g);
        Case &c = add("j", "axis-aligned plume along index z, --up +z, --volume-size 8", g);
        c.up = "+z";
        c.camera = framed(v3(0.7, 0.3, 0.65));
    }
    {
        auto g = new_grid(ident(0.1), v3(0, 0, 0));
        plume(*g);
        Case &c = add("j2", "the same plume, --up -x, --volume-size 8", g);
        c.up = "-x";
        c.camera = framed(v3(0.7, 0.3, 0.65));
    }
    return cases;
}

const int W = 96, H = 72;

/* Runs one case; returns 1 when it passed. */
int run_case(Case &cs, bool gl)
{
    auto start = std::chrono::steady_clock::now();
    Scene sc = make_scene(cs);
    cs.camera(cs, sc);
    std::string vdb = path_in(cs.id + ".vdb"), svo = path_in(cs.id + ".svo"),
                pfm = path_in(cs.id + (gl ? "-gl" : "-cpu") + ".pfm");
    {
        openvdb::GridPtrVec grids;
        grids.push_back(cs.grid);
        openvdb::io::File f(vdb);
        f.write(grids);
        f.close();
    }
    printf("case %s: %s\n  %zu voxels, %zu tiles, index min %lld,%lld,%lld dims %lld x %lld x %lld\n",
           cs.id.c_str(), cs.what.c_str(), sc.voxels, sc.tiles, (long long)sc.imin[0], (long long)sc.imin[1],
           (long long)sc.imin[2], (long long)sc.dims[0], (long long)sc.dims[1], (long long)sc.dims[2]);
    const char *log;
    std::string cmd = "'" + g_bin + "/svo-pack' '" + vdb + "' -o '" + svo + "'";
    int rc = svo_test_run(cmd.c_str(), &log);
    CHECKF(rc == 0, "case %s: svo-pack exit %d: %s", cs.id.c_str(), rc, log);
    if (rc != 0)
        return 0;

    /* svo-pack's index box and transform are the reference's. */
    cmd = "'" + g_bin + "/svo-info' --json '" + svo + "'";
    rc = svo_test_run(cmd.c_str(), &log);
    double dims[3], imin[3], m[12];
    bool parsed = rc == 0 && json_numbers(log, "dims", dims, 3) && json_numbers(log, "index_min", imin, 3) &&
                  json_numbers(log, "index_to_world", m, 12);
    CHECKF(parsed, "case %s: svo-info --json exit %d: %s", cs.id.c_str(), rc, log);
    if (!parsed)
        return 0;
    openvdb::Mat4d vm = cs.grid->transform().baseMap()->getAffineMap()->getMat4();
    double mdiff = 0;
    for (int r = 0; r < 3; r++)
        for (int a = 0; a < 4; a++) {
            double want = a < 3 ? vm[a][r] : vm[3][r];
            mdiff = std::max(mdiff, std::fabs(m[4 * r + a] - want) / std::max(std::fabs(want), 1e-300));
        }
    bool same = mdiff < 1e-15 || mdiff == 0;
    for (int k = 0; k < 3; k++)
        same = same && dims[k] == (double)sc.dims[k] && imin[k] == (double)sc.imin[k];
    CHECKF(same, "case %s: svo-info says dims %g,%g,%g index min %g,%g,%g, transform off by %g "
                 "(OpenVDB: %lld,%lld,%lld and %lld,%lld,%lld)",
           cs.id.c_str(), dims[0], dims[1], dims[2], imin[0], imin[1], imin[2], mdiff, (long long)sc.dims[0],
           (long long)sc.dims[1], (long long)sc.dims[2], (long long)sc.imin[0], (long long)sc.imin[1],
           (long long)sc.imin[2]);

    /* The reference's own --up table: the named axis is scene +y, and a z-up plume stands. */
    if (!cs.up.empty()) {
        int axis = cs.up[1] - 'x';
        V3 w;
        w[axis] = cs.up[0] == '-' ? -1.0 : 1.0;
        V3 sw = up_rotation(cs.up) * w;
        CHECKF(sw.x == 0 && sw.y == 1 && sw.z == 0, "case %s: --up %s maps to (%g, %g, %g), not +y",
               cs.id.c_str(), cs.up.c_str(), sw.x, sw.y, sw.z);
        V3 e = sc.act_hi - sc.act_lo;
        if (cs.up == "+z")
            CHECKF(e.y > e.x && e.y > e.z, "case %s: the plume is not along scene y (extent %g, %g, %g)",
                   cs.id.c_str(), e.x, e.y, e.z);
    }

    /* The reference at sigma 1; sigma then puts the largest tau at 1.5. */
    Camera cam = make_camera(cs.eye, cs.target, cs.fov, W, H);
    std::vector<double> ref1, reach;
    reference_image(sc, cam, V3(), &ref1, &reach);
    double max1 = *std::max_element(ref1.begin(), ref1.end());
    CHECKF(max1 > 0, "case %s: the camera sees no smoke (a bad case)", cs.id.c_str());
    if (!(max1 > 0))
        return 0;
    double sigma = 1.5 / max1;

    char num[256];
    snprintf(num, sizeof num, " --size %dx%d --fov %.17g --sigma-scale %.17g", W, H, cs.fov, sigma);
    cmd = "'" + g_bin + "/svo-view' --headless " + (gl ? "--gpu" : "--cpu") + " --volume-only --no-ray-stop" + num +
          " --eye " + fmt3(cs.eye) + " --target " + fmt3(cs.target);
    if (cs.world_units) {
        cmd += " --world-units";
    } else {
        snprintf(num, sizeof num, " --volume-size %.17g", cs.volume_size);
        cmd += num;
    }
    if (!cs.up.empty())
        cmd += " --up " + cs.up;
    cmd += " --optical-depth '" + pfm + "' '" + svo + "'";
    rc = svo_test_run(cmd.c_str(), &log);
    CHECKF(rc == 0, "case %s: svo-view exit %d:\n  %s\n  %s", cs.id.c_str(), rc, cmd.c_str(), log);
    if (rc != 0) {
        printf("  FAIL: svo-view did not render (exit %d)\n", rc);
        return 0;
    }
    std::string why;
    std::vector<float> tau = read_pfm(pfm, W, H, &why);
    CHECKF(!tau.empty(), "case %s: %s", cs.id.c_str(), why.c_str());
    if (tau.empty())
        return 0;

    Verdict vd = compare(sc, cam, tau, sigma, V3(), ref1, reach);
    V3 shift = v3(0.1, 0.1, 0.1);
    std::vector<double> nref, nreach;
    reference_image(sc, cam, shift, &nref, &nreach);
    Verdict neg = compare(sc, cam, tau, sigma, shift, nref, nreach);
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    printf("  %s: %ld pixels, %ld non-empty, worst |err|/bound %.3g (exact ray alone %.3g), "
           "worst rel %.3g (median %.3g; ref > 1e-3 max), %ld needed displaced rays, %ld failed; sigma %.6g, "
           "diag %.6g; %.1f s\n",
           vd.bad ? "FAIL" : "ok", vd.checked, vd.nonempty, vd.worst, vd.worst_exact, vd.worst_rel,
           vd.median_rel, vd.displaced, vd.bad, sigma, sc.diag, secs);
    printf("    worst pixel i %d j %d: tau %.9g ref %.9g\n", vd.wi, vd.wj, vd.wtau, vd.wref);
    for (int n = 0; n < std::min<long>(vd.bad, 5); n++)
        printf("    pixel i %d j %d: tau %.9g ref %.9g (err %.3g)\n", vd.fi[n], vd.fj[n], vd.ftau[n], vd.fref[n],
               vd.ftau[n] - vd.fref[n]);
    printf("  negative control (volume shifted 0.1 voxel): %ld pixels outside the bound, worst %.3g: %s\n",
           neg.bad, neg.worst, neg.bad > 0 ? "detected" : "NOT DETECTED");
    CHECKF(vd.bad == 0, "case %s: %ld of %ld pixels beyond the bound (worst %.3g x)", cs.id.c_str(), vd.bad,
           vd.checked, vd.worst);
    CHECKF(neg.bad > 0, "case %s: a 0.1-voxel shift of the reference passes: the check cannot fail",
           cs.id.c_str());
    return vd.bad == 0;
}

/* svo-view --gpu on a one-voxel file: 0 when no headless GL 4.3 context can be made. */
bool gl_available()
{
    auto g = new_grid(ident(1.0), v3(0, 0, 0));
    voxel(*g, 0, 0, 0, 1.0f);
    openvdb::GridPtrVec grids;
    grids.push_back(g);
    openvdb::io::File f(path_in("probe.vdb"));
    f.write(grids);
    f.close();
    const char *log;
    std::string cmd = "'" + g_bin + "/svo-pack' '" + path_in("probe.vdb") + "' -o '" + path_in("probe.svo") +
                      "' && '" + g_bin + "/svo-view' --headless --gpu --size 8x8 --optical-depth '" +
                      path_in("probe.pfm") + "' '" + path_in("probe.svo") + "'";
    if (svo_test_run(cmd.c_str(), &log) != 0) {
        fprintf(stderr, "no headless OpenGL 4.3: %s\n", log);
        return false;
    }
    return true;
}

}  // namespace

int main(int argc, char **argv)
{
    bool gl = argc >= 2 && strcmp(argv[1], "gl") == 0;
    if (argc < 2 || (!gl && strcmp(argv[1], "cpu") != 0)) {
        fprintf(stderr, "usage: test_placement cpu|gl [BIN_DIR] [CASE...]\n");
        return 2;
    }
    const char *bin = getenv("SVO_BINARY_DIR");
    if (argc >= 3)
        g_bin = argv[2];
    else if (bin && *bin)
        g_bin = std::string(bin) + "/bin";
    else {
        fprintf(stderr, "test_placement: give BIN_DIR or set SVO_BINARY_DIR\n");
        return 2;
    }
    const char *base = getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/svo-placement-XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back(0);
    if (!mkdtemp(buf.data())) {
        perror("mkdtemp");
        return 1;
    }
    g_dir = buf.data();
    openvdb::initialize();

    const char *name = gl ? "test_placement gl" : "test_placement cpu";
    int rc;
    const char *keep = getenv("SVO_TEST_KEEP");
    if (gl && !gl_available()) {
        const char *e = getenv("SVO_TEST_ALLOW_NO_GL");
        rc = e && *e == '1' ? svo_test_skip(name, "no headless GL") : 1;
    } else {
        std::vector<Case> cases = make_cases();
        int passed = 0, run = 0;
        std::string failed;
        for (Case &c : cases) {
            bool wanted = argc <= 3;
            for (int a = 3; a < argc; a++)
                wanted = wanted || c.id == argv[a];
            if (!wanted)
                continue;
            run++;
            if (run_case(c, gl))
                passed++;
            else
                failed += " " + c.id;
            fflush(stdout);
        }
        printf("%s: %d of %d cases within the bound%s%s\n", name, passed, run, failed.empty() ? "" : "; failed:",
               failed.c_str());
        rc = svo_test_finish(name);
    }
    if (keep && *keep == '1') {
        printf("kept %s\n", g_dir.c_str());
    } else {
        std::error_code ec;
        std::filesystem::remove_all(g_dir, ec);
    }
    return rc;
}
