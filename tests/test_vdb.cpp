/* test_vdb.cpp - the OpenVDB bridge (formats/vdb/svo_vdb.h).
 *
 * Fixture grids are built with the OpenVDB C++ API and written to temp files; expectations
 * come from OpenVDB itself (its accessors, counts, bounding boxes and transforms) or from
 * vdb_print, never from the code under test. The C API is what is tested.
 */
#include "svo_vdb.h"

extern "C" {
#include "testutil.h"
}

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/LevelSetUtil.h>

#include "vdb_testutil.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <tuple>
#include <string>
#include <vector>

using openvdb::Coord;

namespace {

openvdb::FloatGrid::Ptr float_grid(const char *name)
{
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName(name);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    return g;
}

/* Every active voxel of an OpenVDB float grid (tiles expanded) must be in the volume with
 * the value max(v, 0); the volume must hold nothing else. Returns mismatches. */
template <typename GridT>
long compare_grid_volume(const GridT &grid, const svo_volume &vol)
{
    long bad = 0;
    uint64_t positive = 0;
    for (auto it = grid.tree().cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox bb;
        it.getBoundingBox(bb);
        float want = (float)*it;
        if (!(want > 0.0f)) want = 0.0f;
        for (auto c = bb.begin(); c; ++c) {
            const Coord &p = *c;
            float got = svo_volume_get(&vol, p.x() - vol.index_min[0], p.y() - vol.index_min[1],
                                       p.z() - vol.index_min[2]);
            if (memcmp(&got, &want, sizeof got) != 0 && !(got == 0.0f && want == 0.0f)) {
                if (bad < 5)
                    fprintf(stderr, "  voxel [%d,%d,%d]: volume %.9g, grid %.9g\n", p.x(), p.y(),
                            p.z(), (double)got, (double)want);
                bad++;
            }
            if (want > 0.0f) positive++;
        }
    }
    svo_volume_stats st;
    svo_volume_stats_compute(&vol, &st);
    if (st.active_voxels != positive) {
        fprintf(stderr, "  volume has %llu voxels > 0, grid %llu\n",
                (unsigned long long)st.active_voxels, (unsigned long long)positive);
        bad++;
    }
    return bad;
}

/* index_to_world of the volume against OpenVDB's transform at a few index coordinates. */
long compare_transform(const openvdb::math::Transform &xf, const svo_volume &vol)
{
    long bad = 0;
    const Coord probes[] = {Coord(0, 0, 0), Coord(1, 0, 0), Coord(0, 1, 0), Coord(0, 0, 1),
                            Coord(-17, 33, 1000)};
    for (const Coord &c : probes) {
        openvdb::Vec3d w = xf.indexToWorld(c);
        for (int i = 0; i < 3; i++) {
            const double *r = vol.index_to_world + 4 * i;
            double ours = r[0] * c.x() + r[1] * c.y() + r[2] * c.z() + r[3];
            if (std::fabs(ours - w[i]) > 1e-9 * (1.0 + std::fabs(w[i]))) bad++;
        }
    }
    return bad;
}

/* --- round trip ----------------------------------------------------------------------- */

float analytic_density(int x, int y, int z)
{
    double fx = x / 37.0, fy = y / 20.0, fz = z / 29.0;
    double v = std::sin(7.1 * fx) * std::cos(5.3 * fy) + std::sin(4.7 * fz + 3 * fx) - 0.4;
    return v > 0 ? (float)(v * 0.731) : 0.0f;
}

void make_volume(svo_volume *vol, const int32_t dims[3], const int32_t index_min[3],
                 const double m[12])
{
    svo_error err = {};
    memset(vol, 0, sizeof *vol);
    CHECK(svo_volume_init(vol, dims, &err) == SVO_OK);
    for (int a = 0; a < 3; a++) vol->index_min[a] = index_min[a];
    for (int i = 0; i < 12; i++) vol->index_to_world[i] = m[i];
    int nb[3];
    for (int a = 0; a < 3; a++) nb[a] = (dims[a] + 7) / 8;
    std::vector<float> brick(SVO_BRICK_VOXELS);
    for (int bz = 0; bz < nb[2]; bz++)
        for (int by = 0; by < nb[1]; by++)
            for (int bx = 0; bx < nb[0]; bx++) {
                for (int z = 0; z < 8; z++)
                    for (int y = 0; y < 8; y++)
                        for (int x = 0; x < 8; x++) {
                            int gx = 8 * bx + x, gy = 8 * by + y, gz = 8 * bz + z;
                            bool in = gx < dims[0] && gy < dims[1] && gz < dims[2];
                            brick[x + 8 * (y + 8 * z)] = in ? analytic_density(gx, gy, gz) : 0.0f;
                        }
                int32_t c[3] = {bx, by, bz};
                CHECK(svo_volume_add_brick(vol, c, brick.data(), &err) == SVO_OK);
            }
}

void test_round_trip()
{
    const int32_t dims[3] = {37, 20, 29};
    const int32_t imin[3] = {-13, 5, 100};
    /* Non-uniform voxel size, a rotation about z and a translation. */
    const double c = std::cos(0.3), s = std::sin(0.3);
    const double m[12] = {0.5 * c, -0.25 * s, 0, 1.5,
                          0.5 * s, 0.25 * c,  0, -2.0,
                          0,       0,         2, 3.25};
    svo_volume vol;
    make_volume(&vol, dims, imin, m);
    CHECK(vol.brick_count > 0);

    std::string path = svo_test_path("round_trip.vdb");
    svo_error err = {};
    svo_status st = svo_vdb_export(path.c_str(), &vol, nullptr, &err);
    CHECKF(st == SVO_OK, "%s", err.message);
    CHECK(svo_vdb_is_vdb(path.c_str()) == 1);

    /* Independently: what OpenVDB reads from the file. */
    {
        openvdb::io::File f(path);
        f.open(false);
        openvdb::GridBase::Ptr base = f.readGrid("density");
        f.close();
        auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
        CHECK(g != nullptr);
        if (g) {
            CHECK(g->getGridClass() == openvdb::GRID_FOG_VOLUME);
            CHECK(g->background() == 0.0f);
            CHECK(g->transform().isLinear());
            CHECKF(compare_transform(g->transform(), vol) == 0, "transform");
            CHECKF(compare_grid_volume(*g, vol) == 0, "voxels in the written file");
            svo_volume_stats vs;
            svo_volume_stats_compute(&vol, &vs);
            CHECK(g->activeVoxelCount() == vs.active_voxels);
        }
    }

    Import r = run_import(path);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    if (r.status == SVO_OK) {
        for (int a = 0; a < 3; a++) {
            CHECK(r.vol.dims[a] == dims[a]);
            CHECK(r.vol.index_min[a] == imin[a]);
        }
        CHECK(memcmp(r.vol.index_to_world, m, sizeof m) == 0);
        CHECK(r.rep.used_svo_bounds == 1);
        CHECK(r.vol.brick_count == vol.brick_count);
        long bad = 0;
        for (int z = 0; z < dims[2]; z++)
            for (int y = 0; y < dims[1]; y++)
                for (int x = 0; x < dims[0]; x++) {
                    float a = svo_volume_get(&vol, x, y, z), b = svo_volume_get(&r.vol, x, y, z);
                    if (memcmp(&a, &b, sizeof a) != 0) bad++;
                }
        CHECKF(bad == 0, "%ld voxels differ after the round trip", bad);
    }
    svo_volume_free(&r.vol);

    /* Half-float export is lossy but still a valid, importable grid. */
    svo_vdb_export_options eo = {};
    eo.save_as_half = 1;
    eo.grid = "smoke";
    std::string hpath = svo_test_path("round_trip_half.vdb");
    CHECK(svo_vdb_export(hpath.c_str(), &vol, &eo, &err) == SVO_OK);
    Import h = run_import(hpath);
    CHECKF(h.status == SVO_OK, "%s", h.err.message);
    CHECK(h.rep.saved_as_half == 1);
    CHECK(strcmp(h.rep.grid, "smoke") == 0);
    svo_volume_free(&h.vol);

    /* Overwriting keeps the target valid and leaves no temp file behind. */
    CHECK(svo_vdb_export(path.c_str(), &vol, nullptr, &err) == SVO_OK);
    const char *out = nullptr;
    std::string cmd = std::string("ls ") + svo_test_tmpdir() + " | grep -c tmp";
    svo_test_run(cmd.c_str(), &out);
    CHECKF(out && atoi(out) == 0, "temp files left: %s", out ? out : "");

    /* Export refuses an unwritable destination with an error, not a crash. */
    st = svo_vdb_export("/nonexistent-dir/x.vdb", &vol, nullptr, &err);
    CHECK(st != SVO_OK);
    CHECKF(contains(err.message, "/nonexistent-dir/x.vdb"), "%s", err.message);

    /* vdb_print agrees on count, bounding box and voxel size. */
    const char *vp = getenv("SVO_VDB_PRINT");
    std::string tool = vp ? vp : "";
    if (tool.empty() && svo_test_run("command -v vdb_print >/dev/null 2>&1", nullptr) == 0)
        tool = "vdb_print";
    if (tool.empty()) {
        printf("vdb_print not found: skipping the vdb_print cross-check\n");
    } else {
        /* A diagonal transform, so that vdb_print's voxel dimensions are the voxel size. */
        const double md[12] = {0.5, 0, 0, 1.5, 0, 0.25, 0, -2.0, 0, 0, 2, 3.25};
        svo_volume dv;
        make_volume(&dv, dims, imin, md);
        std::string dpath = svo_test_path("diag.vdb");
        CHECK(svo_vdb_export(dpath.c_str(), &dv, nullptr, &err) == SVO_OK);
        svo_volume_stats vs;
        svo_volume_stats_compute(&dv, &vs);
        /* Expected bbox: of the voxels > 0, computed from the volume's own values. */
        int lo[3] = {1 << 30, 1 << 30, 1 << 30}, hi[3] = {-(1 << 30), -(1 << 30), -(1 << 30)};
        for (int z = 0; z < dims[2]; z++)
            for (int y = 0; y < dims[1]; y++)
                for (int x = 0; x < dims[0]; x++)
                    if (analytic_density(x, y, z) > 0) {
                        int p[3] = {x + imin[0], y + imin[1], z + imin[2]};
                        for (int a = 0; a < 3; a++) {
                            lo[a] = std::min(lo[a], p[a]);
                            hi[a] = std::max(hi[a], p[a]);
                        }
                    }
        std::string c1 = tool + " -l " + dpath + " 2>&1";
        const char *o1 = nullptr;
        CHECK(svo_test_run(c1.c_str(), &o1) == 0);
        std::string t1 = o1 ? o1 : "";
        unsigned long long count = 0;
        size_t at = t1.find("Number of active voxels:");
        if (at != std::string::npos) {
            std::string digits;
            for (size_t i = at + 24; i < t1.size() && t1[i] != '\n'; i++)
                if (t1[i] >= '0' && t1[i] <= '9') digits += t1[i];
            count = strtoull(digits.c_str(), nullptr, 10);
        }
        CHECKF(count == vs.active_voxels, "vdb_print count %llu, volume %llu", count,
               (unsigned long long)vs.active_voxels);
        int b[6] = {0};
        at = t1.find("Bounding box of active voxels:");
        CHECK(at != std::string::npos &&
              sscanf(t1.c_str() + at, "Bounding box of active voxels: [%d, %d, %d] -> [%d, %d, %d]",
                     &b[0], &b[1], &b[2], &b[3], &b[4], &b[5]) == 6);
        for (int a = 0; a < 3; a++) {
            CHECKF(b[a] == lo[a] && b[3 + a] == hi[a], "axis %d: vdb_print %d..%d, want %d..%d",
                   a, b[a], b[3 + a], lo[a], hi[a]);
        }
        std::string c2 = tool + " -m " + dpath + " 2>&1";
        const char *o2 = nullptr;
        CHECK(svo_test_run(c2.c_str(), &o2) == 0);
        std::string t2 = o2 ? o2 : "";
        double v[3] = {0, 0, 0};
        at = t2.find("voxel dimensions:");
        CHECK(at != std::string::npos &&
              sscanf(t2.c_str() + at, "voxel dimensions: [%lf, %lf, %lf]", &v[0], &v[1], &v[2]) == 3);
        double want[3];
        svo_volume_voxel_size(&dv, want);
        for (int a = 0; a < 3; a++)
            CHECKF(std::fabs(v[a] - want[a]) < 1e-3 * want[a], "voxel size %d: %g vs %g", a, v[a],
                   want[a]);
        CHECKF(contains(t2.c_str(), "class: fog volume"), "%s", t2.c_str());
        svo_volume_free(&dv);
    }
    svo_volume_free(&vol);
}

/* --- fixtures built with OpenVDB ---------------------------------------------------- */

void test_tiles_negative_nonuniform()
{
    openvdb::FloatGrid::Ptr g = float_grid("density");
    auto xf = openvdb::math::Transform::createLinearTransform(1.0);
    xf->preScale(openvdb::Vec3d(0.5, 1.25, 3.0));
    xf->postTranslate(openvdb::Vec3d(-7.0, 0.125, 42.0));
    g->setTransform(xf);
    auto acc = g->getAccessor();
    std::set<std::tuple<int, int, int>> distinct;
    for (int i = 0; i < 300; i++) {
        Coord c(-100 + (i * 7) % 61, -5 - (i * 13) % 29, -37 + (i * 3) % 17);
        acc.setValue(c, 0.01f + 0.001f * (float)i);
        distinct.insert(std::make_tuple(c.x(), c.y(), c.z()));
    }
    /* A level-1 tile (one leaf's 8^3) and a level-2 tile (128^3), both active. */
    g->tree().addTile(1, Coord(-200, 8, 16), 0.5f, true);
    g->tree().addTile(2, Coord(128, -128, 0), 0.25f, true);
    /* An inactive tile must stay empty. */
    g->tree().addTile(1, Coord(-208, 8, 16), 0.75f, false);
    std::string path = svo_test_path("tiles.vdb");
    write_grids(path, {g});

    Import r = run_import(path);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    if (r.status == SVO_OK) {
        CHECK(r.rep.active_voxels == g->activeVoxelCount());
        CHECK(r.rep.active_tiles == g->tree().activeTileCount());
        CHECK(r.rep.active_tiles == 2);
        CHECK(r.rep.active_voxels == distinct.size() + 512u + 128u * 128u * 128u);
        openvdb::CoordBBox bb = g->evalActiveVoxelBoundingBox();
        for (int a = 0; a < 3; a++) {
            CHECK(r.vol.index_min[a] == bb.min()[a]);
            CHECK(r.vol.dims[a] == bb.dim()[a]);
            CHECK(r.rep.bbox_min[a] == bb.min()[a] && r.rep.bbox_max[a] == bb.max()[a]);
        }
        CHECK(r.rep.used_svo_bounds == 0);
        CHECK(compare_transform(g->transform(), r.vol) == 0);
        CHECKF(compare_grid_volume(*g, r.vol) == 0, "tile/voxel contents");
        CHECK(svo_volume_get(&r.vol, -208 - r.vol.index_min[0], 8 - r.vol.index_min[1],
                             16 - r.vol.index_min[2]) == 0.0f);
        double vs[3];
        svo_volume_voxel_size(&r.vol, vs);
        CHECK(std::fabs(vs[0] - 0.5) < 1e-12 && std::fabs(vs[1] - 1.25) < 1e-12 &&
              std::fabs(vs[2] - 3.0) < 1e-12);
        char line[512];
        svo_vdb_report_describe(&r.rep, line, sizeof line);
        CHECKF(contains(line, "density") && contains(line, "tiles"), "%s", line);
    }
    svo_volume_free(&r.vol);

    /* The voxel limit refuses before allocating. */
    svo_vdb_import_options opt = {};
    opt.max_voxels = 1000;
    Import lim = run_import(path, &opt);
    CHECK(lim.status == SVO_ERR_LIMIT);
    CHECKF(contains(lim.err.message, "limit"), "%s", lim.err.message);
    CHECK(lim.vol.brick_count == 0 && lim.vol.brick_values == nullptr);
}

void test_half()
{
    openvdb::FloatGrid::Ptr g = float_grid("density");
    auto acc = g->getAccessor();
    for (int i = 0; i < 500; i++) acc.setValue(Coord(i % 10, (i / 10) % 10, i / 100), 0.1f + 0.0137f * i);
    g->setSaveFloatAsHalf(true);
    std::string path = svo_test_path("half.vdb");
    write_grids(path, {g});

    /* What OpenVDB itself reads back (half-rounded values in a FloatGrid). */
    openvdb::io::File f(path);
    f.open(false);
    auto back = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("density"));
    f.close();
    CHECK(back != nullptr);
    if (!back) return;
    CHECK(back->saveFloatAsHalf());
    CHECK(back->tree().getValue(Coord(0, 0, 0)) != 0.1f); /* really stored as half */

    Import r = run_import(path);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(r.rep.saved_as_half == 1);
    CHECK(strcmp(r.rep.value_type, "float") == 0);
    if (r.status == SVO_OK) CHECKF(compare_grid_volume(*back, r.vol) == 0, "half values");
    svo_volume_free(&r.vol);
}

void test_nonfinite_negative()
{
    openvdb::FloatGrid::Ptr nan = float_grid("nan");
    openvdb::FloatGrid::Ptr inf = float_grid("inf");
    for (int i = 0; i < 50; i++) {
        nan->tree().setValue(Coord(i, 0, 0), 0.5f);
        inf->tree().setValue(Coord(i, 0, 0), 0.5f);
    }
    nan->tree().setValue(Coord(3, -4, 5), std::numeric_limits<float>::quiet_NaN());
    inf->tree().setValue(Coord(-9, 2, 7), std::numeric_limits<float>::infinity());
    inf->tree().setValue(Coord(-9, 2, 8), -std::numeric_limits<float>::infinity());

    openvdb::FloatGrid::Ptr neg = float_grid("neg");
    for (int i = 0; i < 20; i++) neg->tree().setValue(Coord(i, 1, 1), 0.25f);
    for (int i = 0; i < 10; i++) neg->tree().setValue(Coord(i, 2, 1), -0.5f);
    for (int i = 0; i < 5; i++) neg->tree().setValue(Coord(i, 3, 1), 0.0f);
    CHECK(neg->activeVoxelCount() == 35);

    openvdb::FloatGrid::Ptr allneg = float_grid("allneg");
    for (int i = 0; i < 7; i++) allneg->tree().setValue(Coord(i, 2, 1), -0.5f);

    /* A fog grid whose background is not 0. */
    openvdb::FloatGrid::Ptr bg = openvdb::FloatGrid::create(0.5f);
    bg->setName("bg");
    bg->tree().setValue(Coord(1, 1, 1), 0.75f);

    std::string path = svo_test_path("values.vdb");
    write_grids(path, {nan, inf, neg, allneg, bg});

    svo_vdb_import_options opt = {};
    opt.grid = "nan";
    Import r = run_import(path, &opt);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "[3,-4,5]") && contains(r.err.message, "'nan'") &&
               contains(r.err.message, path.c_str()),
           "%s", r.err.message);
    opt.fix_nonfinite = 1;
    r = run_import(path, &opt);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(r.rep.fixed_nonfinite == 1 && r.rep.stored_voxels == 50);
    svo_volume_free(&r.vol);

    opt.grid = "inf";
    opt.fix_nonfinite = 0;
    r = run_import(path, &opt);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "[-9,2,7]") || contains(r.err.message, "[-9,2,8]"), "%s",
           r.err.message);
    opt.fix_nonfinite = 1;
    r = run_import(path, &opt);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(r.rep.fixed_nonfinite == 2);
    svo_volume_free(&r.vol);

    opt.grid = "neg";
    opt.fix_nonfinite = 0;
    r = run_import(path, &opt);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(r.rep.clamped_negative == 10);
    CHECK(r.rep.zero_voxels == 5);
    CHECK(r.rep.stored_voxels == 20);
    CHECK(r.rep.active_voxels == 35);
    if (r.status == SVO_OK) {
        /* Bounds are the active box, negatives and zeros included. */
        CHECK(r.vol.dims[0] == 20 && r.vol.dims[1] == 3 && r.vol.dims[2] == 1);
        CHECK(compare_grid_volume(*neg, r.vol) == 0);
    }
    svo_volume_free(&r.vol);

    opt.grid = "allneg";
    r = run_import(path, &opt);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "no voxels > 0") && contains(r.err.message, "7 negative"), "%s",
           r.err.message);
    CHECK(r.vol.brick_count == 0);

    opt.grid = "bg";
    r = run_import(path, &opt);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "background 0.5"), "%s", r.err.message);
}

void test_grid_choice()
{
    openvdb::FloatGrid::Ptr heat = float_grid("heat");
    heat->tree().setValue(Coord(1, 2, 3), 7.0f);
    openvdb::FloatGrid::Ptr density = float_grid("density");
    density->tree().setValue(Coord(4, 5, 6), 0.5f);
    density->tree().setValue(Coord(5, 5, 6), 0.25f);
    openvdb::Vec3SGrid::Ptr vel = openvdb::Vec3SGrid::create();
    vel->setName("velocity");
    vel->tree().setValue(Coord(0, 0, 0), openvdb::Vec3s(1, 2, 3));
    openvdb::Int32Grid::Ptr obst = openvdb::Int32Grid::create(0);
    obst->setName("obstacles");
    obst->tree().setValue(Coord(0, 0, 0), 1);
    openvdb::BoolGrid::Ptr mask = openvdb::BoolGrid::create(false);
    mask->setName("mask");
    mask->tree().setValue(Coord(0, 0, 0), true);
    openvdb::DoubleGrid::Ptr dbl = openvdb::DoubleGrid::create(0.0);
    dbl->setName("dbl");
    for (int i = 0; i < 40; i++) dbl->tree().setValue(Coord(i, -i, 2 * i), 0.1 + 1e-9 * i);
    dbl->tree().setValue(Coord(0, 0, 1), 1e300); /* beyond float: non-finite after the cast */

    std::string path = svo_test_path("grids.vdb");
    write_grids(path, {vel, heat, obst, density, mask, dbl});

    Import r = run_import(path);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(strcmp(r.rep.grid, "density") == 0 && r.rep.grid_count == 6);
    CHECK(r.rep.stored_voxels == 2);
    if (r.status == SVO_OK) CHECK(compare_grid_volume(*density, r.vol) == 0);
    svo_volume_free(&r.vol);

    svo_vdb_import_options opt = {};
    opt.grid = "heat";
    r = run_import(path, &opt);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    if (r.status == SVO_OK) CHECK(svo_volume_get(&r.vol, 0, 0, 0) == 7.0f);
    svo_volume_free(&r.vol);

    const char *wrong[] = {"velocity", "obstacles", "mask"};
    const char *types[] = {"vec3s", "int32", "bool"};
    for (int i = 0; i < 3; i++) {
        opt.grid = wrong[i];
        r = run_import(path, &opt);
        CHECK(r.status == SVO_ERR_FORMAT);
        CHECKF(contains(r.err.message, wrong[i]) && contains(r.err.message, types[i]) &&
                   contains(r.err.message, "'density'") && contains(r.err.message, "'heat'") &&
                   contains(r.err.message, "'dbl'"),
               "%s", r.err.message);
    }
    opt.grid = "nope";
    r = run_import(path, &opt);
    CHECK(r.status == SVO_ERR_ARG);
    CHECKF(contains(r.err.message, "nope") && contains(r.err.message, "velocity"), "%s",
           r.err.message);

    opt.grid = "dbl";
    r = run_import(path, &opt);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "[0,0,1]"), "%s", r.err.message);
    opt.fix_nonfinite = 1;
    r = run_import(path, &opt);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(strcmp(r.rep.value_type, "double") == 0);
    CHECK(r.rep.fixed_nonfinite == 1 && r.rep.stored_voxels == 40);
    if (r.status == SVO_OK) {
        long bad = 0;
        for (int i = 0; i < 40; i++) {
            float want = (float)dbl->tree().getValue(Coord(i, -i, 2 * i));
            float got = svo_volume_get(&r.vol, i - r.vol.index_min[0], -i - r.vol.index_min[1],
                                       2 * i - r.vol.index_min[2]);
            if (got != want) bad++;
        }
        CHECK(bad == 0);
    }
    svo_volume_free(&r.vol);

    /* No density: the first float grid. Only non-float grids: an error listing them. */
    std::string p2 = svo_test_path("nodensity.vdb");
    write_grids(p2, {vel, heat});
    r = run_import(p2);
    CHECKF(r.status == SVO_OK && strcmp(r.rep.grid, "heat") == 0, "%s", r.err.message);
    svo_volume_free(&r.vol);
    std::string p3 = svo_test_path("nofloat.vdb");
    write_grids(p3, {vel, obst});
    r = run_import(p3);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "no float") && contains(r.err.message, "'velocity' (vec3s)"),
           "%s", r.err.message);

    /* Listing, against OpenVDB's own counts and boxes. */
    svo_vdb_grid_info *gi = nullptr;
    size_t n = 0;
    svo_error err = {};
    CHECKF(svo_vdb_list(path.c_str(), &gi, &n, &err) == SVO_OK, "%s", err.message);
    CHECK(n == 6);
    openvdb::GridBase::Ptr all[] = {vel, heat, obst, density, mask, dbl};
    /* OpenVDB lists grids by name (as vdb_print does), not in file order. */
    for (size_t i = 0; i + 1 < n; i++) CHECK(strcmp(gi[i].name, gi[i + 1].name) < 0);
    std::sort(std::begin(all), std::end(all),
              [](const openvdb::GridBase::Ptr &a, const openvdb::GridBase::Ptr &b) {
                  return a->getName() < b->getName();
              });
    for (size_t i = 0; i < n && i < 6; i++) {
        CHECK(gi[i].name == all[i]->getName());
        CHECK(gi[i].value_type == all[i]->valueType());
        CHECK(gi[i].tree_type == all[i]->type());
        CHECK(gi[i].active_voxels == all[i]->activeVoxelCount());
        openvdb::CoordBBox bb = all[i]->evalActiveVoxelBoundingBox();
        for (int a = 0; a < 3; a++)
            CHECK(gi[i].bbox_min[a] == bb.min()[a] && gi[i].bbox_max[a] == bb.max()[a]);
        CHECK(gi[i].importable == (all[i]->valueType() == "float" || all[i]->valueType() == "double"));
        CHECK(gi[i].voxel_size[0] == 1.0 && gi[i].linear == 1);
    }
    CHECK(strcmp(gi[1].name, "density") == 0 && strcmp(gi[1].grid_class, "fog volume") == 0);
    svo_vdb_list_free(gi);
}

void test_empty_levelset_frustum()
{
    openvdb::FloatGrid::Ptr empty = float_grid("density");
    std::string path = svo_test_path("empty.vdb");
    write_grids(path, {empty});
    Import r = run_import(path);
    CHECK(r.status == SVO_ERR_FORMAT);
    std::string want = path + ": grid 'density' has no active voxels";
    CHECKF(strcmp(r.err.message, want.c_str()) == 0, "%s", r.err.message);

    openvdb::FloatGrid::Ptr ls =
        openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(10.0f, openvdb::Vec3f(1, 2, 3), 0.5f);
    ls->setName("density");
    CHECK(ls->getGridClass() == openvdb::GRID_LEVEL_SET);
    std::string lpath = svo_test_path("levelset.vdb");
    write_grids(lpath, {ls});
    r = run_import(lpath);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "level set"), "%s", r.err.message);
    svo_vdb_import_options opt = {};
    opt.level_set_to_fog = 1;
    r = run_import(lpath, &opt);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(r.rep.level_set_converted == 1);
    if (r.status == SVO_OK) {
        openvdb::FloatGrid::Ptr fog = ls->deepCopy();
        openvdb::tools::sdfToFogVolume(*fog);
        CHECKF(compare_grid_volume(*fog, r.vol) == 0, "fog from the level set");
        /* The sphere's centre is inside: density 1 there. */
        openvdb::Coord c = ls->transform().worldToIndexNodeCentered(openvdb::Vec3d(1, 2, 3));
        CHECK(svo_volume_get(&r.vol, c.x() - r.vol.index_min[0], c.y() - r.vol.index_min[1],
                             c.z() - r.vol.index_min[2]) == 1.0f);
        CHECK(r.rep.active_tiles > 0 || r.rep.stored_voxels > 20000);
    }
    svo_volume_free(&r.vol);

    openvdb::FloatGrid::Ptr fr = float_grid("density");
    fr->tree().setValue(Coord(1, 1, 1), 1.0f);
    fr->setTransform(openvdb::math::Transform::createFrustumTransform(
        openvdb::BBoxd(openvdb::Vec3d(0, 0, 0), openvdb::Vec3d(10, 10, 10)), 0.5, 5.0, 1.0));
    std::string fpath = svo_test_path("frustum.vdb");
    write_grids(fpath, {fr});
    r = run_import(fpath);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, "non-linear") && contains(r.err.message, "Frustum"), "%s",
           r.err.message);
    svo_vdb_grid_info *gi = nullptr;
    size_t n = 0;
    svo_error err = {};
    CHECK(svo_vdb_list(fpath.c_str(), &gi, &n, &err) == SVO_OK && n == 1 && gi[0].linear == 0);
    svo_vdb_list_free(gi);
}

void test_bad_files()
{
    /* Not a VDB file. */
    std::string path = svo_test_path("text.vdb");
    FILE *f = fopen(path.c_str(), "wb");
    fputs("hello, this is not a volume\n", f);
    fclose(f);
    CHECK(svo_vdb_is_vdb(path.c_str()) == 0);
    Import r = run_import(path);
    CHECK(r.status == SVO_ERR_FORMAT);
    CHECKF(contains(r.err.message, path.c_str()) && contains(r.err.message, "not a VDB file"), "%s",
           r.err.message);
    svo_vdb_grid_info *gi = nullptr;
    size_t n = 7;
    svo_error err = {};
    CHECK(svo_vdb_list(path.c_str(), &gi, &n, &err) == SVO_ERR_FORMAT && gi == nullptr && n == 0);

    /* Missing file: an I/O error with errno's text. */
    std::string missing = svo_test_path("missing.vdb");
    r = run_import(missing);
    CHECK(r.status == SVO_ERR_IO);
    CHECKF(contains(r.err.message, "No such file"), "%s", r.err.message);

    /* A truncated file, cut at many places: an error naming the file, never a crash. */
    openvdb::FloatGrid::Ptr g = float_grid("density");
    for (int i = 0; i < 4000; i++)
        g->tree().setValue(Coord(i % 40, (i / 40) % 40, i / 1600), 0.001f * (float)(i % 997) + 0.01f);
    std::string full = svo_test_path("full.vdb");
    write_grids(full, {g});
    FILE *in = fopen(full.c_str(), "rb");
    std::vector<char> bytes;
    int ch;
    while ((ch = fgetc(in)) != EOF) bytes.push_back((char)ch);
    fclose(in);
    CHECK(bytes.size() > 1000);
    const size_t cuts[] = {4, 12, 60, 200, bytes.size() / 3, bytes.size() / 2, bytes.size() - 40,
                           bytes.size() - 1};
    std::string tpath = svo_test_path("truncated.vdb");
    int failed = 0;
    for (size_t cut : cuts) {
        FILE *o = fopen(tpath.c_str(), "wb");
        fwrite(bytes.data(), 1, cut, o);
        fclose(o);
        r = run_import(tpath);
        if (r.status != SVO_OK) {
            failed++;
            CHECKF(contains(r.err.message, tpath.c_str()), "cut %zu: %s", cut, r.err.message);
        } else {
            /* OpenVDB may not notice a cut in the last bytes; then the data must be right. */
            CHECKF(cut >= bytes.size() - 40, "cut %zu imported", cut);
            svo_volume_free(&r.vol);
        }
        gi = nullptr;
        if (svo_vdb_list(tpath.c_str(), &gi, &n, &err) == SVO_OK) svo_vdb_list_free(gi);
    }
    CHECK(failed >= 6);

    /* A near-singular transform (two index axes 1e-13 apart in angle) is refused at import,
     * by the rule the .svo and .svol readers apply, naming the file and the grid. */
    openvdb::math::Mat4d flat = openvdb::math::Mat4d::identity();
    flat(1, 0) = 1.0;   /* index y steps to world (1, 1e-13, 0): row vectors in OpenVDB */
    flat(1, 1) = 1e-13;
    openvdb::FloatGrid::Ptr fg = float_grid("density");
    fg->tree().setValue(Coord(1, 2, 3), 0.5f);
    bool made = true;
    try {
        fg->setTransform(openvdb::math::Transform::createLinearTransform(flat));
    } catch (const std::exception &) {
        made = false; /* OpenVDB refusing it itself is as good */
        printf("  (OpenVDB refuses the near-singular transform itself)\n");
    }
    if (made) {
        std::string fpath = svo_test_path("flat.vdb");
        write_grids(fpath, {fg});
        r = run_import(fpath);
        CHECKF(r.status == SVO_ERR_FORMAT && contains(r.err.message, fpath.c_str()) &&
                   contains(r.err.message, "singular"),
               "%s", r.err.message);
        if (r.status == SVO_OK) svo_volume_free(&r.vol);
    }

    CHECK(svo_vdb_has_extension("a/b.VDB") == 1 && svo_vdb_has_extension("x.svol") == 0 &&
          svo_vdb_has_extension("vdb") == 0);
    CHECK(contains(svo_vdb_library_version(), OPENVDB_LIBRARY_VERSION_STRING));
}

void test_sparse_big_box()
{
    openvdb::FloatGrid::Ptr g = float_grid("density");
    uint64_t s = 12345;
    auto next = [&s] {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        return (int)((s >> 33) % 4096);
    };
    g->tree().setValue(Coord(0, 0, 0), 1.0f);
    g->tree().setValue(Coord(4095, 4095, 4095), 1.0f);
    for (int i = 0; i < 3000; i++) {
        int x = next(), y = next(), z = next();
        g->tree().setValue(Coord(x, y, z), 0.5f);
    }
    std::string path = svo_test_path("sparse.vdb");
    write_grids(path, {g});
    /* Anchor: OpenVDB alone reading the same file first (its thousands of internal nodes
     * take ~100 MB; the first touch of that memory is what a cold read costs). */
    auto t0 = std::chrono::steady_clock::now();
    {
        openvdb::io::File f(path);
        f.open(false);
        openvdb::GridBase::Ptr back = f.readGrid("density");
        f.close();
        CHECK(back->activeVoxelCount() == g->activeVoxelCount());
    }
    double anchor = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    t0 = std::chrono::steady_clock::now();
    Import r = run_import(path);
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    printf("sparse 4096^3 box, %llu active voxels: import %.3f s, %zu bricks (OpenVDB's own "
           "readGrid before it: %.3f s)\n",
           (unsigned long long)g->activeVoxelCount(), secs, r.vol.brick_count, anchor);
    /* Not a speed target (that is bench_vdb's): a walk over the dense box's 6.9e10 voxels
     * would take hours, so 30 s tells it apart on any machine, however loaded. */
    const double limit = 30.0;
    CHECKF(secs < limit, "import took %.3f s (limit %.1f s): a dense walk?", secs, limit);
    CHECK(r.vol.dims[0] == 4096 && r.vol.dims[1] == 4096 && r.vol.dims[2] == 4096);
    CHECK(r.vol.brick_count <= g->activeVoxelCount());
    CHECK(r.rep.stored_voxels == g->activeVoxelCount());
    if (r.status == SVO_OK) CHECK(compare_grid_volume(*g, r.vol) == 0);
    svo_volume_free(&r.vol);
}

/* --- the real files in ../shared/testdata/vdb ------------------------------------- */

struct PrintCounts {
    std::map<std::string, unsigned long long> active;
};

/* Parses "Name: X" ... "Number of active voxels: 1,234" sections of vdb_print -l. */
PrintCounts vdb_print_counts(const std::string &tool, const std::string &file)
{
    PrintCounts pc;
    if (tool.empty()) return pc;
    std::string cmd = tool + " -l '" + file + "' 2>&1";
    const char *out = nullptr;
    if (svo_test_run(cmd.c_str(), &out) != 0 || !out) return pc;
    std::string text = out, name;
    size_t pos = 0;
    while (pos < text.size()) {
        size_t eol = text.find('\n', pos);
        if (eol == std::string::npos) eol = text.size();
        std::string line = text.substr(pos, eol - pos);
        if (line.rfind("Name: ", 0) == 0) name = line.substr(6);
        size_t at = line.find("Number of active voxels:");
        if (at != std::string::npos) {
            std::string digits;
            for (char c : line.substr(at + 24))
                if (c >= '0' && c <= '9') digits += c;
            pc.active[name] = strtoull(digits.c_str(), nullptr, 10);
        }
        pos = eol + 1;
    }
    return pc;
}

int test_real_files()
{
    const char *src = getenv("SVO_SOURCE_DIR");
    std::string dir = std::string(src ? src : "..") + "/../shared/testdata/vdb";
    std::string readme = dir + "/README.md";
    FILE *probe = fopen(readme.c_str(), "rb");
    if (!probe) {
        printf("%s absent: skipping the real-file checks\n", dir.c_str());
        return 0;
    }
    fclose(probe);
    std::string tool;
    if (svo_test_run("command -v vdb_print >/dev/null 2>&1", nullptr) == 0) tool = "vdb_print";
    else printf("vdb_print not found: real files checked against the OpenVDB API only\n");

    const char *files[] = {"densityAndHeat.vdb", "smoke_000001.vdb", "smoke_000002.vdb",
                           "grid0.vdb"};
    int seen = 0;
    for (const char *name : files) {
        std::string path = dir + "/" + name;
        FILE *ff = fopen(path.c_str(), "rb");
        if (!ff) {
            printf("%s absent, skipped\n", path.c_str());
            continue;
        }
        fclose(ff);
        seen++;
        CHECK(svo_vdb_is_vdb(path.c_str()) == 1);

        /* The independent reference: OpenVDB's API picks the same grid by the documented
         * rule and counts voxels by sign. */
        openvdb::io::File f(path);
        f.open(false);
        openvdb::GridPtrVecPtr grids = f.getGrids();
        f.close();
        openvdb::FloatGrid::Ptr ref;
        for (auto &g : *grids)
            if (g->getName() == "density") ref = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (!ref)
            for (auto &g : *grids)
                if ((ref = openvdb::gridPtrCast<openvdb::FloatGrid>(g))) break;
        CHECK(ref != nullptr);
        if (!ref) continue;
        uint64_t pos = 0, neg = 0, zero = 0, bad = 0;
        Coord first_bad;
        for (auto it = ref->cbeginValueOn(); it; ++it) {
            openvdb::CoordBBox bb;
            it.getBoundingBox(bb);
            float v = *it;
            if (!std::isfinite(v)) {
                if (bad == 0) first_bad = bb.min();
                bad += bb.volume();
            } else {
                (v > 0 ? pos : v < 0 ? neg : zero) += bb.volume();
            }
        }
        PrintCounts pc = vdb_print_counts(tool, path);

        Import r = run_import(path);
        if (bad > 0) {
            /* grid0.vdb has a NaN at its centre: refused, naming the voxel, unless fixed. */
            char where[64];
            snprintf(where, sizeof where, "[%d,%d,%d]", first_bad.x(), first_bad.y(), first_bad.z());
            CHECK(r.status == SVO_ERR_FORMAT);
            CHECKF(contains(r.err.message, name) && (bad > 1 || contains(r.err.message, where)),
                   "%s", r.err.message);
            printf("%s: %llu non-finite voxel(s), refused: %s\n", name, (unsigned long long)bad,
                   r.err.message);
            svo_vdb_import_options fix = {};
            fix.fix_nonfinite = 1;
            r = run_import(path, &fix);
            CHECK(r.rep.fixed_nonfinite == bad);
        }
        char line[512] = "";
        svo_vdb_report_describe(&r.rep, line, sizeof line);
        if (ref->activeVoxelCount() == 0) {
            CHECK(r.status == SVO_ERR_FORMAT);
            CHECKF(contains(r.err.message, "no active voxels") && contains(r.err.message, name),
                   "%s", r.err.message);
            printf("%s: refused as expected: %s\n", name, r.err.message);
        } else {
            CHECKF(r.status == SVO_OK, "%s", r.err.message);
            CHECK(r.rep.grid == ref->getName());
            CHECK(r.rep.active_voxels == ref->activeVoxelCount());
            if (!tool.empty())
                CHECKF(pc.active.count(ref->getName()) && pc.active[ref->getName()] == r.rep.active_voxels,
                       "%s: vdb_print says %llu", name, pc.active[ref->getName()]);
            CHECK(r.rep.stored_voxels == pos);
            CHECK(r.rep.clamped_negative == neg);
            CHECK(r.rep.zero_voxels == zero);
            openvdb::CoordBBox bb = ref->evalActiveVoxelBoundingBox();
            for (int a = 0; a < 3; a++) {
                CHECK(r.vol.index_min[a] == bb.min()[a]);
                CHECK(r.vol.dims[a] == bb.dim()[a]);
            }
            CHECK(compare_transform(ref->transform(), r.vol) == 0);
            if (r.status == SVO_OK) CHECKF(compare_grid_volume(*ref, r.vol) == 0, "%s voxels", name);
            printf("%s: %s\n", name, line);
        }
        svo_volume_free(&r.vol);

        svo_vdb_grid_info *gi = nullptr;
        size_t n = 0;
        svo_error err = {};
        CHECKF(svo_vdb_list(path.c_str(), &gi, &n, &err) == SVO_OK, "%s", err.message);
        CHECK(n == grids->size());
        for (size_t i = 0; i < n && i < grids->size(); i++) {
            CHECK(gi[i].name == (*grids)[i]->getName());
            CHECK(gi[i].active_voxels == (*grids)[i]->activeVoxelCount());
            if (!tool.empty() && pc.active.count(gi[i].name))
                CHECK(pc.active[gi[i].name] == gi[i].active_voxels);
        }
        svo_vdb_list_free(gi);
    }

    std::string nvdb = dir + "/teapot_cloud-RENDER-0.85.nvdb";
    FILE *fn = fopen(nvdb.c_str(), "rb");
    if (fn) {
        fclose(fn);
        seen++;
        CHECK(svo_vdb_is_vdb(nvdb.c_str()) == 0);
        Import r = run_import(nvdb);
        CHECK(r.status == SVO_ERR_FORMAT);
        CHECKF(contains(r.err.message, "not a VDB file") && contains(r.err.message, "NanoVDB") &&
                   contains(r.err.message, "teapot_cloud"),
               "%s", r.err.message);
        printf("teapot_cloud-RENDER-0.85.nvdb: refused as expected: %s\n", r.err.message);
    }
    return seen;
}

} // namespace

int main(int argc, char **argv)
{
    openvdb::initialize();
    if (argc > 1 && strcmp(argv[1], "--real") == 0) {
        if (test_real_files() == 0)
            return svo_test_skip("test_vdb_real", "../shared/testdata/vdb is absent");
        return svo_test_finish("test_vdb_real");
    }
    struct {
        const char *name;
        void (*fn)();
    } tests[] = {{"round_trip", test_round_trip},
                 {"tiles_negative_nonuniform", test_tiles_negative_nonuniform},
                 {"half", test_half},
                 {"nonfinite_negative", test_nonfinite_negative},
                 {"grid_choice", test_grid_choice},
                 {"empty_levelset_frustum", test_empty_levelset_frustum},
                 {"bad_files", test_bad_files},
                 {"sparse_big_box", test_sparse_big_box}};
    for (const auto &t : tests) {
        auto t0 = std::chrono::steady_clock::now();
        long before = svo_test_failures;
        t.fn();
        double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        printf("  %-28s %6.2f s  %s\n", t.name, s, svo_test_failures == before ? "ok" : "FAILED");
    }
    if (getenv("SVO_KEEP")) printf("%s\n", svo_test_tmpdir());
    return svo_test_finish("test_vdb");
}
