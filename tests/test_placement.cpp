/* test_placement.cpp - svo-view draws every grid by its full index-to-world transform
 * (issue 12's accuracy contract), checked from outside as a user would run the tools.
 *
 *   test_placement cpu [BIN_DIR]     svo-view --headless --cpu
 *   test_placement gl  [BIN_DIR]     svo-view --headless --gpu (fails without GL 4.3 unless
 *                                    SVO_TEST_ALLOW_NO_GL=1, which makes it a skip: exit 77)
 *   test_placement cpu BIN_DIR e h2  only those cases (ids as printed: a b c ... s)
 *   test_placement cpu --traversal hdda [BIN_DIR] [CASE...]
 *                                    the same cases with svo-view --traversal NAME (also
 *                                    SVO_PLACEMENT_TRAVERSAL=NAME; ctest runs the default)
 *
 * BIN_DIR holds svo-pack, svo-view and svo-info (default $SVO_BINARY_DIR/bin). Each case
 * builds a float grid "density" with the OpenVDB API, writes it to a .vdb in a temp dir
 * (removed at exit; kept with SVO_TEST_KEEP=1), packs it with svo-pack, renders the optical
 * depth with svo-view --volume-only --no-ray-stop and compares every pixel with a reference
 * computed here in double: docs/viewer.md's camera ray, mapped by the inverse of the scene map
 * into index space (the direction not renormalized, so t stays the scene distance), and
 * intersected by slab tests with every active voxel's cell and every active tile's box.
 * Nothing of runtime/ or shaders/ is included or linked.
 *
 * The scene map (issue 12): scene = S(R world), world = A c + t the grid's transform, R the
 * --up rotation. With --world-units S is the identity; otherwise, B the box around R world
 * of svo-pack's index box [index_min - 0.5, index_min + dims - 0.5], E its extent and
 * s = V / max(E): scene = s (R world - centre(B)) + (0, V/8 + s E.y/2, 0). The platform
 * (half extents (V, V/32, V), V = max(E) with --world-units) is centred under the scene's
 * B with its top face at the lowest scene corner of any active voxel's cell or active
 * tile's box (computed here from the grid's active values).
 *
 * A pixel passes when |tau - ref| <= 1e-4 ref + 1e-6 sigma rho_max diag (diag: the longest
 * cell diagonal in scene units). The renderer's ray is float: its direction carries a
 * rounding of ~6e-8 that moves the ray sideways by 6e-8 of the distance, so a pixel that
 * misses the bound is also compared with the envelope of four rays whose eye is displaced
 * across the ray by 2^-23 of the farthest distance at which the ray passes within a voxel
 * of the data; those pixels are counted apart. A negative control runs the same check
 * against the volume displaced by 0.1 voxel on each index axis: it must fail, or the test
 * could not.
 *
 * Case t renders texture mode (--filter nearest, --step S a tenth of the shortest cell
 * edge): the bound grows by sigma rho_max S (voxel faces the ray crosses + 2), and its
 * negative control moves the volume by 0.5 voxel. Case s renders the full scene and checks
 * the screenshot's colour of the lit platform under the smoke's shadow (check_shadow).
 */
extern "C" {
#include "testutil.h"
}
#include "svo_oracle_image.h"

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
    double cell_min = 0;       /* the shortest cell edge |L e_a|, scene units */
    V3 box_lo, box_hi;         /* B, the scene box around the data's cells */
    V3 platform_c, platform_h; /* the platform: centred under B, (V, V/32, V), its top face
                                  at act_lo.y, the active cells' lowest corner */
    double rho_max = 0;
    V3 act_lo, act_hi;         /* scene box of the active cells (for framing) */
    std::vector<Block> blocks;
    size_t voxels = 0, tiles = 0;
};

/* What a case checks: every pixel's tau (--optical-depth, --volume-only), or the colour
 * of the lit platform under the smoke's shadow (--screenshot, the full scene). */
enum class Check { TAU, SHADOW };

struct Case {
    std::string id, what;
    openvdb::FloatGrid::Ptr grid;
    bool world_units = false;
    double volume_size = 8;
    std::string up;            /* "" : no --up option (the default, +y) */
    V3 eye, target;
    double fov = 40;
    Check check = Check::TAU;
    bool texture = false;      /* --mode texture --filter nearest --step cell_min / 10 */
    V3 light;                  /* SHADOW: --light */
    double sigma = 0;          /* SHADOW: --sigma-scale (TAU: chosen to put the largest tau at 1.5) */
    /* Sets eye, target, fov (and light) once the scene map is known. */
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
    V3 blo = v3(INFINITY, INFINITY, INFINITY), bhi = v3(-INFINITY, -INFINITY, -INFINITY);
    for (int corner = 0; corner < 8; corner++) {
        V3 c = v3(corner & 1 ? sc.data_hi[0] : sc.data_lo[0], corner & 2 ? sc.data_hi[1] : sc.data_lo[1],
                  corner & 4 ? sc.data_hi[2] : sc.data_lo[2]);
        V3 w = ra * c + rt;
        for (int k = 0; k < 3; k++) {
            blo[k] = std::min(blo[k], w[k]);
            bhi[k] = std::max(bhi[k], w[k]);
        }
    }
    V3 e = bhi - blo;
    double longest = std::max(e[0], std::max(e[1], e[2]));
    if (!cs.world_units) {
        s = cs.volume_size / longest;
        V3 centre = (blo + bhi) * 0.5;
        off = v3(0, cs.volume_size / 8.0 + s * e[1] / 2.0, 0) - centre * s;
    }
    sc.L = ra * s;
    sc.b = rt * s + off;
    sc.Linv = inverse(sc.L);
    for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2)
            sc.diag = std::max(sc.diag, len(sc.L * v3(1, sy, sz)));
    sc.cell_min = INFINITY;
    for (int a = 0; a < 3; a++)
        sc.cell_min = std::min(sc.cell_min, len(sc.L * v3(a == 0, a == 1, a == 2)));
    sc.box_lo = blo * s + off;
    sc.box_hi = bhi * s + off;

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
    double v = cs.world_units ? longest : cs.volume_size;
    sc.platform_h = v3(v, v / 32.0, v);
    sc.platform_c = v3(0.5 * (sc.box_lo.x + sc.box_hi.x), sc.act_lo.y - v / 32.0,
                       0.5 * (sc.box_lo.z + sc.box_hi.z));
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

/* sum(value * scene length) of the scene ray eye + t dir (|dir| = 1), t in [0, tmax],
 * through the volume shifted by shift (index units). *reach (when not NULL): the farthest t
 * at which the ray is within a voxel of a block of data, -1 when it is nowhere near any. */
double ref_tau(const Scene &sc, V3 eye, V3 dir, V3 shift, double *reach, double tmax = INFINITY)
{
    IRay r = index_ray(sc, eye, dir, shift);
    const double *o = r.o, *d = r.d, *idx = r.idx;
    double t0, t1, tau = 0.0, far = -1.0;
    for (const Block &blk : sc.blocks) {
        if (!slab(o, d, idx, blk.xlo, blk.xhi, &t0, &t1))
            continue;
        far = std::max(far, t1);
        if (blk.tile) {
            if (slab(o, d, idx, blk.lo, blk.hi, &t0, &t1) && t0 < tmax)
                tau += blk.v[0] * (std::min(t1, tmax) - t0);
            continue;
        }
        for (size_t n = 0; n < blk.v.size(); n++) {
            double lo[3], hi[3];
            for (int k = 0; k < 3; k++) {
                lo[k] = (double)blk.c[3 * n + k] - 0.5;
                hi[k] = (double)blk.c[3 * n + k] + 0.5;
            }
            if (slab(o, d, idx, lo, hi, &t0, &t1) && t0 < tmax)
                tau += blk.v[n] * (std::min(t1, tmax) - t0);
        }
    }
    if (reach)
        *reach = far;
    return tau;
}

/* docs/viewer.md's camera: pixel (i, j), j = 0 the top row. */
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
 * reference's image ref1 (sigma 1) and reaches. extra (when not NULL): a further allowance
 * per pixel, added to the bound (texture mode's sampling). */
Verdict compare(const Scene &sc, const Camera &cam, const std::vector<float> &tau, double sigma,
                V3 shift, const std::vector<double> &ref1, const std::vector<double> &reach,
                const std::vector<double> *extra = nullptr)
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
            double more = extra ? (*extra)[p] : 0.0;
            double bound = 1e-4 * ref + floor_abs + more;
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
                double b2 = 1e-4 * hi + floor_abs + more;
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

/* The voxel faces inside the data box that the scene ray eye + t dir (t >= 0) crosses:
 * lattice planes between the box's entry and exit, counted per index axis (the box's own
 * faces may count too: the count is an allowance). */
long faces_crossed(const Scene &sc, V3 eye, V3 dir)
{
    IRay r = index_ray(sc, eye, dir, V3());
    double t0, t1;
    if (!slab(r.o, r.d, r.idx, sc.data_lo, sc.data_hi, &t0, &t1))
        return 0;
    long n = 0;
    for (int k = 0; k < 3; k++) {
        double u0 = r.o[k] + t0 * r.d[k] - sc.data_lo[k], u1 = r.o[k] + t1 * r.d[k] - sc.data_lo[k];
        n += std::labs((long)std::floor(u1) - (long)std::floor(u0));
    }
    return n;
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
    /* Far smoke seen from inside a depth-16 tree, where float t-values from the eye hurt
     * most: a blob of radius 12 and four voxels beside it, dist voxels from the eye along
     * view, filling most of a narrow view (16 voxels from the centre to the top row). The
     * voxels at both ends of the 65536^3 box set the depth. */
    auto far_smoke = [](V3 eye_index, V3 view, double dist) {
        auto g = new_grid(ident(0.01), v3(0, 0, 0));
        voxel(*g, 0, 0, 0, 1.0f);
        voxel(*g, 65535, 65535, 65535, 1.0f);
        V3 fwd = unit(view), right = unit(cross(fwd, v3(0, 1, 0))), up = cross(right, fwd);
        V3 c = eye_index + fwd * dist;
        blob(*g, c, 12.0);
        const double beside[4][3] = {{17, 2, 0.4}, {-18, -6, 1.0}, {-5, 14, 0.7}, {9, -13, 0.9}};
        for (const auto &b : beside) {
            V3 q = c + right * b[0] + up * b[1];
            voxel(*g, (int)std::lround(q.x), (int)std::lround(q.y), (int)std::lround(q.z), (float)b[2]);
        }
        return std::make_pair(g, c);
    };
    {
        V3 eye = v3(20.3, 12.7, 8.1);
        auto gc = far_smoke(eye, v3(0.62, 0.5, 0.6), 3000.0);
        Case &c = add("h3", "depth 16, eye inside near the root's corner, smoke 3000 voxels away, narrow view",
                      gc.first);
        c.world_units = true;
        c.camera = inside(eye, gc.second, 2.0 * std::atan(16.0 / 3000.0) * 180.0 / M_PI);
    }
    {
        V3 eye = v3(32768.37, 32771.61, 32760.23);
        auto gc = far_smoke(eye, v3(0.6, 0.57, 0.56), 30000.0);
        Case &c = add("h4", "depth 16, eye at the tree's centre, smoke 30000 voxels away toward a far corner",
                      gc.first);
        c.world_units = true;
        c.camera = inside(eye, gc.second, 2.0 * std::atan(16.0 / 30000.0) * 180.0 / M_PI);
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
    {
        M3 a = rotation(v3(2, -1, 1), 33) * rows(v3(0.05, 0, 0), v3(0, 0.035, 0), v3(0, 0, 0.06));
        auto g = new_grid(a, v3(-0.2, 0.1, 0.4));
        standard(*g);
        Case &c = add("t", "texture mode, --filter nearest, --step a tenth of the shortest voxel edge; rotated 33 deg "
                           "about (2,-1,1), voxels 0.05 x 0.035 x 0.06, --volume-size 8", g);
        c.texture = true;
        c.camera = framed(v3(0.5, 0.6, -0.7));
    }
    {
        auto g = new_grid(rotation(v3(1, 0, 1), 40) * 0.1, v3(0.2, 0.5, -0.3));
        blob(*g, v3(0, 0, 0), v3(10, 7, 9));
        blob(*g, v3(9, 5, -4), 4.0);
        voxel(*g, -12, 2, 3, 1.0f);
        Case &c = add("s", "shadow rays: rotated 40 deg about (1,0,1), voxel 0.1, --volume-size 8, the full scene", g);
        c.check = Check::SHADOW;
        c.sigma = 1.0;
        c.camera = [](Case &cam, const Scene &s) {
            V3 ctr = (s.box_lo + s.box_hi) * 0.5;
            double v = s.platform_h.x;
            cam.light = ctr + v3(-1.2 * v, 2.0 * v, -0.3 * v);
            cam.target = v3(ctr.x + 0.35 * v, s.platform_c.y + s.platform_h.y, ctr.z + 0.1 * v);
            cam.eye = cam.target + v3(1.1 * v, 1.6 * v, 0.7 * v);
            cam.fov = 40;
        };
    }
    return cases;
}

const int W = 96, H = 72;

std::string g_traversal;     /* --traversal NAME for svo-view; "" its default */

/* svo-view's options common to both checks: device, image, camera, placement. */
std::string view_command(const Case &cs, bool gl, double sigma)
{
    char num[256];
    snprintf(num, sizeof num, " --size %dx%d --fov %.17g --sigma-scale %.17g", W, H, cs.fov, sigma);
    std::string cmd = "'" + g_bin + "/svo-view' --headless " + (gl ? "--gpu" : "--cpu") + " --no-ray-stop" + num +
                      " --eye " + fmt3(cs.eye) + " --target " + fmt3(cs.target);
    if (cs.world_units) {
        cmd += " --world-units";
    } else {
        snprintf(num, sizeof num, " --volume-size %.17g", cs.volume_size);
        cmd += num;
    }
    if (!cs.up.empty())
        cmd += " --up " + cs.up;
    if (!g_traversal.empty())
        cmd += " --traversal " + g_traversal;
    return cmd;
}

/* Writes the case's grid, packs it and checks svo-pack's index box and transform against
 * OpenVDB's (and the reference's --up table); false when the case cannot go on. */
bool prepare(Case &cs, const Scene &sc, const std::string &svo)
{
    std::string vdb = path_in(cs.id + ".vdb");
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
        return false;

    /* svo-pack's index box and transform are the reference's. */
    cmd = "'" + g_bin + "/svo-info' --json '" + svo + "'";
    rc = svo_test_run(cmd.c_str(), &log);
    double dims[3], imin[3], m[12];
    bool parsed = rc == 0 && json_numbers(log, "dims", dims, 3) && json_numbers(log, "index_min", imin, 3) &&
                  json_numbers(log, "index_to_world", m, 12);
    CHECKF(parsed, "case %s: svo-info --json exit %d: %s", cs.id.c_str(), rc, log);
    if (!parsed)
        return false;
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
    return true;
}

/* Every pixel's tau (--volume-only --optical-depth) against the reference; 1 when it passed.
 * Texture mode (--filter nearest) adds per pixel sigma rho_max S (faces crossed + 2): a
 * step of S whose midpoint sample sits on one side of a voxel face misses at most rho_max
 * S; the box's two ends take one more each. */
int check_tau(Case &cs, const Scene &sc, const std::string &svo, bool gl)
{
    std::string pfm = path_in(cs.id + (gl ? "-gl" : "-cpu") + ".pfm");
    /* The reference at sigma 1; sigma then puts the largest tau at 1.5. */
    Camera cam = make_camera(cs.eye, cs.target, cs.fov, W, H);
    std::vector<double> ref1, reach;
    reference_image(sc, cam, V3(), &ref1, &reach);
    double max1 = *std::max_element(ref1.begin(), ref1.end());
    CHECKF(max1 > 0, "case %s: the camera sees no smoke (a bad case)", cs.id.c_str());
    if (!(max1 > 0))
        return 0;
    double sigma = 1.5 / max1;

    std::string cmd = view_command(cs, gl, sigma) + " --volume-only";
    std::vector<double> extra;
    double step = 0;
    if (cs.texture) {
        step = 0.1 * sc.cell_min;
        char num[128];
        snprintf(num, sizeof num, " --mode texture --filter nearest --step %.17g", step);
        cmd += num;
        extra.resize(ref1.size());
        for (int j = 0; j < H; j++)
            for (int i = 0; i < W; i++)
                extra[(size_t)j * W + i] =
                    sigma * sc.rho_max * step * (double)(faces_crossed(sc, cam.eye, pixel_dir(cam, i, j)) + 2);
    }
    cmd += " --optical-depth '" + pfm + "' '" + svo + "'";
    const char *log;
    int rc = svo_test_run(cmd.c_str(), &log);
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

    const std::vector<double> *more = cs.texture ? &extra : nullptr;
    Verdict vd = compare(sc, cam, tau, sigma, V3(), ref1, reach, more);
    /* Texture mode's allowance is wide (a step per face crossed): a shift of 0.5 voxel. */
    double ns = cs.texture ? 0.5 : 0.1;
    V3 shift = v3(ns, ns, ns);
    std::vector<double> nref, nreach;
    reference_image(sc, cam, shift, &nref, &nreach);
    Verdict neg = compare(sc, cam, tau, sigma, shift, nref, nreach, more);
    if (cs.texture) {
        double lo = INFINITY, hi = 0;
        for (size_t p = 0; p < extra.size(); p++)
            if (ref1[p] > 0) {
                lo = std::min(lo, extra[p]);
                hi = std::max(hi, extra[p]);
            }
        printf("  texture step %.6g (a tenth of the shortest cell edge %.6g); sampling allowance %.3g .. %.3g "
               "on non-empty pixels\n", step, sc.cell_min, lo, hi);
    }
    printf("  %s: %ld pixels, %ld non-empty, worst |err|/bound %.3g (exact ray alone %.3g), "
           "worst rel %.3g (median %.3g; ref > 1e-3 max), %ld needed displaced rays, %ld failed; sigma %.6g, "
           "diag %.6g",
           vd.bad ? "FAIL" : "ok", vd.checked, vd.nonempty, vd.worst, vd.worst_exact, vd.worst_rel,
           vd.median_rel, vd.displaced, vd.bad, sigma, sc.diag);
    printf("\n    worst pixel i %d j %d: tau %.9g ref %.9g\n", vd.wi, vd.wj, vd.wtau, vd.wref);
    for (int n = 0; n < std::min<long>(vd.bad, 5); n++)
        printf("    pixel i %d j %d: tau %.9g ref %.9g (err %.3g)\n", vd.fi[n], vd.fj[n], vd.ftau[n], vd.fref[n],
               vd.ftau[n] - vd.fref[n]);
    printf("  negative control (volume shifted %g voxel): %ld pixels outside the bound, worst %.3g: %s\n", ns,
           neg.bad, neg.worst, neg.bad > 0 ? "detected" : "NOT DETECTED");
    CHECKF(vd.bad == 0, "case %s: %ld of %ld pixels beyond the bound (worst %.3g x)", cs.id.c_str(), vd.bad,
           vd.checked, vd.worst);
    CHECKF(neg.bad > 0, "case %s: a %g-voxel shift of the reference passes: the check cannot fail",
           cs.id.c_str(), ns);
    return vd.bad == 0;
}

/* Reads a PNG as 8-bit RGBA rows top to bottom (svo_oracle_read_png_channels); empty on
 * failure or when it is not want_w x want_h. */
std::vector<unsigned char> read_png(const std::string &path, int want_w, int want_h, std::string *why)
{
    std::vector<unsigned char> img;
    int w = 0, h = 0;
    unsigned char *px = svo_oracle_read_png_channels(path.c_str(), 4, &w, &h);
    if (!px)
        *why = path + ": not a readable PNG";
    else if (w != want_w || h != want_h)
        *why = path + ": not " + std::to_string(want_w) + "x" + std::to_string(want_h);
    else
        img.assign(px, px + (size_t)w * (size_t)h * 4);
    free(px);
    return img;
}

/* Where the ray o + t d (t > 0) enters the box [lo, hi], and by which axis's face; false
 * when it misses or starts inside. */
bool box_entry(V3 o, V3 d, V3 lo, V3 hi, double *t, int *axis)
{
    double a = -INFINITY, b = INFINITY;
    int ax = -1;
    for (int k = 0; k < 3; k++) {
        if (d[k] == 0.0) {
            if (o[k] < lo[k] || o[k] > hi[k])
                return false;
            continue;
        }
        double ta = (lo[k] - o[k]) / d[k], tb = (hi[k] - o[k]) / d[k];
        if (ta > tb)
            std::swap(ta, tb);
        if (ta > a) {
            a = ta;
            ax = k;
        }
        b = std::min(b, tb);
    }
    if (!(b > a) || !(a > 0.0))
        return false;
    *t = a;
    *axis = ax;
    return true;
}

const double ALBEDO[3] = {0.80, 0.72, 0.58};
const double SPECULAR = 0.25;
const double TRACE_EPSILON = 1e-4;   /* the thesis's hit test: sdf < EPSILON * t */

/* The platform's top face at p, seen along d, lit from light through the reference volume
 * shifted by shift: shaders/svo_scene.h's svo_shade_platform in double, as the 8-bit levels
 * (unrounded) that the PNG holds rounded, round(255 clamp(c)). *transmittance: the shadow
 * ray's exp(-sigma tau) over p -> light. */
void platform_levels(const Scene &sc, V3 p, V3 d, V3 light, double sigma, V3 shift, double out[3],
                     double *transmittance)
{
    V3 n = v3(0, 1, 0);
    double dist = len(light - p);
    V3 l = (light - p) * (1.0 / dist);
    double ndotl = dot(n, l), diffuse = std::max(ndotl, 0.0);
    V3 refl = n * (2.0 * ndotl) - l;
    double spec = ndotl > 0 ? std::pow(std::max(dot(refl, d * -1.0), 0.0), 32.0) : 0.0;
    double t = ndotl > 0 ? std::exp(-sigma * ref_tau(sc, p, l, shift, nullptr, dist)) : 1.0;
    for (int c = 0; c < 3; c++) {
        double v = ALBEDO[c] * (0.15 + 0.85 * diffuse * t) + SPECULAR * spec * t;
        out[c] = 255.0 * std::min(1.0, std::max(0.0, v));
    }
    if (transmittance)
        *transmittance = t;
}

/* The lit platform under the smoke's shadow (the full scene, --no-ray-stop, --screenshot):
 * pixels whose primary ray misses the volume's box (grown by a voxel) and hits the
 * platform's top face (exact slab test) away from its edges, each within 2 levels of 255
 * per channel of the platform's shading with transmittance exp(-sigma tau) along
 * p -> light by the reference. The sphere tracer stops up to EPSILON * t above the face,
 * and where the shadow has a voxel's sharp edge that moves the shadow ray enough to show:
 * a pixel that misses the exact point's colour is also compared with the range of colours
 * over that stretch of its ray, and counted apart. A negative control moves the reference
 * volume by 2 voxels. 1 when it passed. */
int check_shadow(Case &cs, const Scene &sc, const std::string &svo, bool gl)
{
    std::string png = path_in(cs.id + (gl ? "-gl" : "-cpu") + ".png");
    Camera cam = make_camera(cs.eye, cs.target, cs.fov, W, H);
    double sigma = cs.sigma;
    V3 plo = sc.platform_c - sc.platform_h, phi = sc.platform_c + sc.platform_h;
    double margin = 0.02 * sc.platform_h.x;
    double grown_lo[3], grown_hi[3];
    for (int k = 0; k < 3; k++) {
        grown_lo[k] = sc.data_lo[k] - 1.0;
        grown_hi[k] = sc.data_hi[k] + 1.0;
    }
    std::vector<double> hit_t((size_t)W * H, -1.0), trans(hit_t.size(), 1.0);
    long platform = 0, used = 0, dark = 0, bright = 0;
    double tmin = 1, tmax = 0;
    for (int j = 0; j < H; j++)
        for (int i = 0; i < W; i++) {
            V3 d = pixel_dir(cam, i, j);
            double t, t0, t1;
            int axis;
            if (!box_entry(cam.eye, d, plo, phi, &t, &axis))
                continue;
            platform++;
            IRay r = index_ray(sc, cam.eye, d, V3());
            if (slab(r.o, r.d, r.idx, grown_lo, grown_hi, &t0, &t1))
                continue;
            V3 p = cam.eye + d * t;
            if (axis != 1 || d.y >= 0 || std::fabs(p.x - sc.platform_c.x) > sc.platform_h.x - margin ||
                std::fabs(p.z - sc.platform_c.z) > sc.platform_h.z - margin)
                continue;
            size_t k = (size_t)j * W + i;
            hit_t[k] = t;
            double lv[3], tr;
            platform_levels(sc, p, d, cs.light, sigma, V3(), lv, &tr);
            trans[k] = tr;
            used++;
            dark += tr < 0.5;
            bright += tr > 0.95;
            tmin = std::min(tmin, tr);
            tmax = std::max(tmax, tr);
        }
    printf("  %ld pixels see the platform, %ld of them its top face past the volume's box and away from "
           "the edges; shadow transmittance there %.3g .. %.3g, %ld below 0.5, %ld above 0.95\n",
           platform, used, tmin, tmax, dark, bright);
    CHECKF(used >= 500 && dark >= 50 && bright >= 50,
           "case %s: a bad case: %ld platform pixels checked, %ld in deep shadow, %ld lit", cs.id.c_str(), used,
           dark, bright);

    std::string cmd = view_command(cs, gl, sigma) + " --light " + fmt3(cs.light) + " --screenshot '" + png +
                      "' '" + svo + "'";
    const char *log;
    int rc = svo_test_run(cmd.c_str(), &log);
    CHECKF(rc == 0, "case %s: svo-view exit %d:\n  %s\n  %s", cs.id.c_str(), rc, cmd.c_str(), log);
    if (rc != 0) {
        printf("  FAIL: svo-view did not render (exit %d)\n", rc);
        return 0;
    }
    std::string why;
    std::vector<unsigned char> img = read_png(png, W, H, &why);
    CHECKF(!img.empty(), "case %s: %s", cs.id.c_str(), why.c_str());
    if (img.empty())
        return 0;

    /* Levels out of 255 beyond the expected colour (the worst channel), at the exact hit
     * point and against the range over the tracer's stretch (9 points). */
    struct Tally {
        long bad = 0, tolerance = 0;
        double worst = 0, worst_exact = 0;
        int wi = -1, wj = -1;
    };
    auto tally = [&](V3 shift) {
        Tally ty;
        for (int j = 0; j < H; j++)
            for (int i = 0; i < W; i++) {
                size_t k = (size_t)j * W + i;
                if (hit_t[k] < 0)
                    continue;
                V3 d = pixel_dir(cam, i, j), p = cam.eye + d * hit_t[k];
                const unsigned char *got = &img[4 * k];
                double want[3], err = 0;
                platform_levels(sc, p, d, cs.light, sigma, shift, want, nullptr);
                for (int c = 0; c < 3; c++)
                    err = std::max(err, std::fabs((double)got[c] - want[c]));
                ty.worst_exact = std::max(ty.worst_exact, err);
                if (err > 2.0) {
                    double lo[3] = {want[0], want[1], want[2]}, hi[3] = {want[0], want[1], want[2]};
                    double rise = TRACE_EPSILON * hit_t[k] / -d.y;   /* along the ray */
                    for (int q = 1; q <= 8; q++) {
                        double lv[3];
                        platform_levels(sc, p - d * (rise * q / 8.0), d, cs.light, sigma, shift, lv, nullptr);
                        for (int c = 0; c < 3; c++) {
                            lo[c] = std::min(lo[c], lv[c]);
                            hi[c] = std::max(hi[c], lv[c]);
                        }
                    }
                    err = 0;
                    for (int c = 0; c < 3; c++)
                        err = std::max(err, std::max(lo[c] - got[c], got[c] - hi[c]));
                    err = std::max(err, 0.0);
                    ty.tolerance += err <= 2.0;
                }
                if (err > ty.worst || ty.wi < 0) {
                    ty.worst = err;
                    ty.wi = i;
                    ty.wj = j;
                }
                ty.bad += err > 2.0;
            }
        return ty;
    };
    Tally ok = tally(V3());
    double ns = 2.0;
    Tally neg = tally(v3(ns, ns, ns));
    printf("  %s: %ld platform pixels checked, worst %.3g levels of 255 (bound 2: |err|/bound %.3g; exact hit "
           "point alone %.3g levels), %ld needed the tracer's stretch, %ld failed; sigma %.6g\n",
           ok.bad ? "FAIL" : "ok", used, ok.worst, ok.worst / 2.0, ok.worst_exact, ok.tolerance, ok.bad, sigma);
    if (ok.wi >= 0) {
        size_t k = (size_t)ok.wj * W + ok.wi;
        V3 d = pixel_dir(cam, ok.wi, ok.wj);
        double want[3];
        platform_levels(sc, cam.eye + d * hit_t[k], d, cs.light, sigma, V3(), want, nullptr);
        printf("    worst pixel i %d j %d: rgb %d,%d,%d, exact hit point's %.2f,%.2f,%.2f (shadow transmittance "
               "%.4g)\n", ok.wi, ok.wj, img[4 * k], img[4 * k + 1], img[4 * k + 2], want[0], want[1], want[2],
               trans[k]);
    }
    printf("  negative control (volume shifted %g voxels): %ld pixels beyond 2 levels, worst %.3g: %s\n", ns,
           neg.bad, neg.worst, neg.bad > 0 ? "detected" : "NOT DETECTED");
    CHECKF(ok.bad == 0, "case %s: %ld of %ld platform pixels beyond 2 levels (worst %.3g)", cs.id.c_str(), ok.bad,
           used, ok.worst);
    CHECKF(neg.bad > 0, "case %s: a %g-voxel shift of the reference passes: the check cannot fail",
           cs.id.c_str(), ns);
    return ok.bad == 0;
}

/* Runs one case; returns 1 when it passed. */
int run_case(Case &cs, bool gl)
{
    auto start = std::chrono::steady_clock::now();
    Scene sc = make_scene(cs);
    cs.camera(cs, sc);
    std::string svo = path_in(cs.id + ".svo");
    int ok = 0;
    if (prepare(cs, sc, svo))
        ok = cs.check == Check::SHADOW ? check_shadow(cs, sc, svo, gl) : check_tau(cs, sc, svo, gl);
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    printf("  %.1f s\n", secs);
    return ok;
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
    const char *usage = "usage: test_placement cpu|gl [--traversal NAME] [BIN_DIR] [CASE...]\n";
    if (argc < 2 || (!gl && strcmp(argv[1], "cpu") != 0)) {
        fputs(usage, stderr);
        return 2;
    }
    const char *trav = getenv("SVO_PLACEMENT_TRAVERSAL");
    if (trav)
        g_traversal = trav;
    std::vector<std::string> args;   /* BIN_DIR, then case ids */
    for (int a = 2; a < argc; a++) {
        if (strcmp(argv[a], "--traversal") == 0 && a + 1 < argc)
            g_traversal = argv[++a];
        else if (strncmp(argv[a], "--traversal=", 12) == 0)
            g_traversal = argv[a] + 12;
        else if (argv[a][0] == '-') {
            fputs(usage, stderr);
            return 2;
        } else
            args.push_back(argv[a]);
    }
    const char *bin = getenv("SVO_BINARY_DIR");
    if (!args.empty())
        g_bin = args[0];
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

    std::string label = std::string("test_placement ") + (gl ? "gl" : "cpu");
    if (!g_traversal.empty())
        label += " --traversal " + g_traversal;
    const char *name = label.c_str();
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
            bool wanted = args.size() <= 1;
            for (size_t a = 1; a < args.size(); a++)
                wanted = wanted || c.id == args[a];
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
