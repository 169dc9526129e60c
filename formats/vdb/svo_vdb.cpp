/* svo_vdb.cpp - the OpenVDB bridge behind svo_vdb.h (the project's only C++).
 *
 * Every entry point runs its body inside guarded(), which turns any exception (our own
 * Failure, std::bad_alloc, openvdb::Exception, anything else) into an svo_status and a
 * message that starts with the file name. Nothing allocated with new outlives a call except
 * the malloc'd listing and the volume's bricks, which are plain C memory.
 *
 * Import is sparse: it walks the leaf nodes and the active tiles of the tree and fills only
 * the 8^3 volume bricks that receive a voxel > 0. Volume bricks are aligned to the grid's
 * index_min (the active bounding box minimum), OpenVDB leaves to multiples of 8, so one leaf
 * touches at most 2x2x2 volume bricks; each leaf looks those up once.
 */
#include "svo_vdb.h"

#include "svo_atomic.h"
#include "svo_parallel.h" /* svo_advise_huge */
#include "svo_transform.h"
#include "svo_vdb_fd.h"
#include "svo_vdb_internal.h"
#include "svo_vdb_module.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <unordered_map>
#include <vector>

#ifndef SVO_VERSION
#define SVO_VERSION "unknown" /* the top-level CMakeLists.txt defines it */
#endif

namespace {

/* Our own error, thrown inside and caught at the C boundary. */
struct Failure {
    svo_status status;
    std::string message;
};

[[noreturn]] void fail(svo_status status, const std::string &message)
{
    throw Failure{status, message};
}

std::string format(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

std::string format(const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    return buf;
}

std::once_flag g_init_once;

void ensure_initialized()
{
    std::call_once(g_init_once, [] { openvdb::initialize(); });
}

/* Maps an OpenVDB message to our status: OpenVDB reports a newer file as an IoError that
 * mentions the version. */
svo_status status_for_openvdb(const std::string &what)
{
    if (what.find("newer") != std::string::npos || what.find("version") != std::string::npos)
        return SVO_ERR_VERSION;
    return SVO_ERR_FORMAT;
}

/* Something that can be added to an OpenVDB message about a file we could not read. */
std::string content_hint(const char *path, int fd = -1)
{
    FILE *f = fd >= 0 ? svo_vdb_fd::fopen_fd(fd) : fopen(path, "rb");
    if (!f) return "";
    char magic[8] = {0};
    size_t n = fread(magic, 1, sizeof magic, f);
    fclose(f);
    if (n >= 7 && memcmp(magic, "NanoVDB", 7) == 0)
        return " (this is a NanoVDB file; only OpenVDB .vdb files are read)";
    return "";
}

template <typename Fn>
svo_status guarded(const char *path, svo_error *err, Fn &&body, int fd = -1)
{
    const char *name = path ? path : "(null)";
    try {
        body();
        return SVO_OK;
    } catch (const Failure &f) {
        return svo_error_set(err, f.status, "%s", f.message.c_str());
    } catch (const std::bad_alloc &) {
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", name);
    } catch (const openvdb::Exception &e) {
        std::string what = e.what();
        return svo_error_set(err, status_for_openvdb(what), "%s: %s%s", name, what.c_str(),
                             path ? content_hint(path, fd).c_str() : "");
    } catch (const std::exception &e) {
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: %s%s", name, e.what(),
                             path ? content_hint(path, fd).c_str() : "");
    } catch (...) {
        return svo_error_set(err, SVO_ERR_FORMAT, "%s: unknown C++ exception", name);
    }
}

void copy_string(char *dst, size_t size, const std::string &src)
{
    snprintf(dst, size, "%s", src.c_str());
}

/* Walks the header and grid descriptors of a seekable VDB file (format 222 and later: every
 * file OpenVDB 3 or newer writes) and checks that every length and offset lies inside the
 * file. OpenVDB 10 reads a truncated file's garbage lengths without checking its stream and
 * can spend minutes allocating and zeroing gigabytes before it fails (measured: 95 s for a
 * 27 KB file cut at byte 200), so this runs first. Layout, from io::Archive::readHeader,
 * MetaMap::readMeta and GridDescriptor::read: magic (8), format version (4), library
 * version (4+4), has-grid-offsets (1), UUID (36), file metadata (count, then name, type
 * and value, each a uint32 length and bytes), grid count (4), then per grid: name, type and
 * instance-parent strings and three int64 offsets (grid, block, end); the next descriptor
 * starts at the end offset. Older or unknown layouts are left to OpenVDB. */
class HeaderCheck {
public:
    HeaderCheck(const char *path, FILE *f, int64_t size) : path_(path), f_(f), size_(size) {}

    void run()
    {
        static const unsigned char magic[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
        unsigned char head[21] = {0};
        size_t got = fread(head, 1, sizeof head, f_);
        /* OpenVDB does not notice a file shorter than its magic number. */
        if (got < 8 && memcmp(head, magic, got) != 0)
            fail(SVO_ERR_FORMAT, format("%s: not a VDB file (%lld bytes)", path_, (long long)size_));
        if (memcmp(head, magic, got < 8 ? got : 8) != 0) return; /* OpenVDB says why */
        if (got < sizeof head) truncated("the header");
        uint32_t version;
        memcpy(&version, head + 8, 4);
        if (version < 222 || version > openvdb::OPENVDB_FILE_VERSION) return;
        if (head[20] == 0) return; /* no grid offsets: a stream, io::File refuses it itself */
        skip(36, "the header");
        uint32_t meta_count = u32("the file metadata");
        for (uint32_t i = 0; i < meta_count; i++) {
            skip(u32("the file metadata"), "the file metadata");
            skip(u32("the file metadata"), "the file metadata");
            skip(u32("the file metadata"), "the file metadata");
        }
        int32_t grids = (int32_t)u32("the grid count");
        if (grids < 0) corrupt(format("grid count %d", grids));
        for (int32_t g = 0; g < grids; g++) {
            std::string what = format("grid descriptor %d", g + 1);
            skip(u32(what.c_str()), what.c_str());
            skip(u32(what.c_str()), what.c_str());
            skip(u32(what.c_str()), what.c_str());
            int64_t pos[3];
            if (!read(pos, sizeof pos)) truncated(what.c_str());
            const int64_t here = ftello(f_);
            if (pos[0] < here || pos[1] < pos[0] || pos[2] < pos[1])
                corrupt(format("%s: offsets %lld, %lld, %lld out of order", what.c_str(),
                               (long long)pos[0], (long long)pos[1], (long long)pos[2]));
            if (pos[2] > size_)
                fail(SVO_ERR_FORMAT,
                     format("%s: truncated file: grid %d ends at byte %lld, the file has %lld",
                            path_, g + 1, (long long)pos[2], (long long)size_));
            if (fseeko(f_, pos[2], SEEK_SET) != 0) truncated(what.c_str());
        }
    }

private:
    bool read(void *dst, size_t n) { return fread(dst, 1, n, f_) == n; }

    uint32_t u32(const char *what)
    {
        uint32_t v;
        if (!read(&v, 4)) truncated(what);
        return v;
    }

    void skip(uint64_t n, const char *what)
    {
        const int64_t here = ftello(f_);
        if (here < 0 || (uint64_t)(size_ - here) < n) truncated(what);
        if (fseeko(f_, (off_t)n, SEEK_CUR) != 0) truncated(what);
    }

    [[noreturn]] void truncated(const char *what)
    {
        fail(SVO_ERR_FORMAT,
             format("%s: truncated file: %s runs past the end (%lld bytes)", path_, what,
                    (long long)size_));
    }

    [[noreturn]] void corrupt(const std::string &what)
    {
        fail(SVO_ERR_FORMAT, format("%s: corrupt file: %s", path_, what.c_str()));
    }

    const char *path_;
    FILE *f_;
    int64_t size_;
};

/* io::File::write reports no failed write: a full disk (or RLIMIT_FSIZE) leaves a short
 * file and no error, which svo_vdb_export would then rename over the old one. So the file
 * must walk back: every grid descriptor and offset inside the file, which a short file
 * fails (the offsets are written last, by seeking back). Measured: svo-gen --res 96 -o
 * x.vdb under ulimit -f 32 came out 16 KiB instead of 2.9 MB, with exit status 0. */
void check_written(const char *tmp_path, const char *path)
{
    FILE *f = fopen(tmp_path, "rb");
    if (!f) fail(SVO_ERR_IO, format("%s: write failed: %s", path, strerror(errno)));
    struct Closer {
        FILE *f;
        ~Closer() { fclose(f); }
    } closer{f};
    int64_t size = -1;
    if (fseeko(f, 0, SEEK_END) == 0) size = ftello(f);
    rewind(f);
    try {
        if (size < 0) fail(SVO_ERR_IO, "no size");
        HeaderCheck(path, f, size).run();
    } catch (const Failure &) {
        fail(SVO_ERR_IO, format("%s: write failed: OpenVDB's output is %lld bytes and does not "
                                "read back (disk full or file too large?)",
                                path, (long long)size));
    }
}

/* Reads through fd, which the caller opened (the sandbox's child may not open files), without
 * delayed loading: a delay-loaded (memory-mapped) truncated file would fault later, when a
 * leaf buffer is touched, instead of failing the read. */
std::unique_ptr<svo_vdb_fd::FdFile> open_vdb(const char *path, int fd)
{
    ensure_initialized();
    {
        FILE *f = svo_vdb_fd::fopen_fd(fd);
        if (!f) fail(SVO_ERR_IO, format("%s: %s", path, strerror(errno)));
        struct Closer {
            FILE *f;
            ~Closer() { fclose(f); }
        } closer{f};
        if (fseeko(f, 0, SEEK_END) != 0) fail(SVO_ERR_IO, format("%s: %s", path, strerror(errno)));
        int64_t size = ftello(f);
        rewind(f);
        HeaderCheck(path, f, size).run();
    }
    return std::make_unique<svo_vdb_fd::FdFile>(fd, path);
}

bool value_type_importable(const std::string &t)
{
    return t == "float" || t == "double";
}

std::string grid_list(const openvdb::GridPtrVec &grids, bool usable_only)
{
    std::string s;
    for (const auto &g : grids) {
        if (usable_only && !value_type_importable(g->valueType())) continue;
        if (!s.empty()) s += ", ";
        s += "'" + g->getName() + "' (" + g->valueType() + ")";
    }
    return s;
}

int64_t floor_div8(int64_t v)
{
    return v >= 0 ? v / 8 : -((-v + 7) / 8);
}

/* The volume bricks of an import, found by linear brick key and created zeroed on first
 * touch, all in one block that becomes the volume's brick_values once sorted in place: the
 * bricks are never copied into a second volume, in process or in the sandbox's child. */
class BrickStore {
public:
    explicit BrickStore(const int32_t dims[3])
    {
        for (int a = 0; a < 3; a++) nb_[a] = (dims[a] + SVO_BRICK - 1) / SVO_BRICK;
    }
    ~BrickStore() { free(data_); }
    BrickStore(const BrickStore &) = delete;
    BrickStore &operator=(const BrickStore &) = delete;

    /* Room for n bricks (optional: slot grows as needed). */
    void reserve(size_t n)
    {
        slot_.reserve(n);
        keys_.reserve(n);
        if (n > cap_) grow(n);
    }

    /* The index of brick (bx, by, bz), made on first touch; at() finds its values (the
     * block may move when a brick is made, indices stay). */
    size_t slot(int64_t bx, int64_t by, int64_t bz)
    {
        uint64_t key = ((uint64_t)bz * (uint64_t)nb_[1] + (uint64_t)by) * (uint64_t)nb_[0] +
                       (uint64_t)bx;
        auto found = slot_.find(key);
        if (found != slot_.end()) return found->second;
        const size_t i = keys_.size();
        if (i == cap_) grow(2 * cap_);
        memset(at(i), 0, BRICK_BYTES); /* the block may be reused heap */
        slot_.emplace(key, i);
        keys_.push_back(key);
        return i;
    }

    float *at(size_t i) { return data_ + i * (size_t)SVO_BRICK_VOXELS; }

    size_t size() const { return keys_.size(); }

    /* Moves the bricks into ascending key order and gives them to v, which owns the block
     * afterwards. Every brick holds a voxel > 0 inside v's dims and only finite values >= 0
     * (the walk stores nothing else), what svo_volume_add_brick would check. */
    void emit(svo_volume *v)
    {
        const size_t n = keys_.size();
        std::vector<size_t> order(n);
        for (size_t i = 0; i < n; i++) order[i] = i;
        std::sort(order.begin(), order.end(),
                  [this](size_t a, size_t b) { return keys_[a] < keys_[b]; });
        int32_t *coords = static_cast<int32_t *>(malloc((n ? n : 1) * 3 * sizeof(int32_t)));
        if (!coords) throw std::bad_alloc();
        const uint64_t plane = (uint64_t)nb_[0] * (uint64_t)nb_[1];
        for (size_t i = 0; i < n; i++) {
            const uint64_t k = keys_[order[i]];
            coords[3 * i] = (int32_t)(k % (uint64_t)nb_[0]);
            coords[3 * i + 1] = (int32_t)((k / (uint64_t)nb_[0]) % (uint64_t)nb_[1]);
            coords[3 * i + 2] = (int32_t)(k / plane);
        }
        /* Position i takes brick order[i], one cycle at a time through a spare brick: each
         * brick moves once, and no second block is needed. */
        std::vector<float> spare(SVO_BRICK_VOXELS);
        std::vector<bool> placed(n, false);
        for (size_t i = 0; i < n; i++) {
            if (placed[i]) continue;
            placed[i] = true;
            if (order[i] == i) continue;
            memcpy(spare.data(), at(i), BRICK_BYTES);
            size_t j = i;
            while (order[j] != i) {
                memcpy(at(j), at(order[j]), BRICK_BYTES);
                j = order[j];
                placed[j] = true;
            }
            memcpy(at(j), spare.data(), BRICK_BYTES);
        }
        v->brick_coords = coords;
        v->brick_values = data_;
        v->brick_count = n;
        v->brick_capacity = n;
        data_ = nullptr;
        cap_ = 0;
    }

private:
    static constexpr size_t BRICK_BYTES = SVO_BRICK_VOXELS * sizeof(float);
    static constexpr size_t HUGE_PAGE = (size_t)2 << 20;

    /* A block for want bricks, the old one copied in. From 256 KiB on it is whole aligned
     * 2 MiB pages, which the kernel can back with huge pages: 512 times fewer page faults,
     * each of which costs far more than zeroing the page. */
    void grow(size_t want)
    {
        if (want < 64) want = 64;
        if (want > SIZE_MAX / BRICK_BYTES / 2) throw std::bad_alloc();
        size_t bytes = want * BRICK_BYTES;
        void *p = nullptr;
        if (bytes >= ((size_t)256 << 10)) {
            bytes = (bytes + HUGE_PAGE - 1) & ~(HUGE_PAGE - 1);
            if (posix_memalign(&p, HUGE_PAGE, bytes) != 0) p = nullptr;
        } else {
            p = malloc(bytes);
        }
        if (!p) throw std::bad_alloc();
        svo_advise_huge(p, bytes);
        if (data_) memcpy(p, data_, keys_.size() * BRICK_BYTES);
        free(data_);
        data_ = static_cast<float *>(p);
        cap_ = bytes / BRICK_BYTES;
    }

    int64_t nb_[3];
    std::unordered_map<uint64_t, size_t> slot_;
    std::vector<uint64_t> keys_;
    float *data_ = nullptr;
    size_t cap_ = 0;
};

struct ImportContext {
    const char *path;
    std::string grid;
    svo_vdb_import_options opt;
    svo_vdb_import_report *rep;
};

enum class Kind { STORE, ZERO, NEGATIVE, NONFINITE };

inline Kind classify(float f)
{
    if (!std::isfinite(f)) return Kind::NONFINITE;
    if (f > 0.0f) return Kind::STORE;
    return f < 0.0f ? Kind::NEGATIVE : Kind::ZERO;
}

/* What the walk over a grid's active values found, for the report. */
struct Counts {
    uint64_t stored = 0, zero = 0, negative = 0, nonfinite = 0, tiles = 0;
};

[[noreturn]] void bad_voxel(const ImportContext &cx, const openvdb::Coord &c, double v,
                            const char *what)
{
    fail(SVO_ERR_FORMAT, format("%s: grid '%s' %s [%d,%d,%d] is %g (use --fix-nonfinite to zero "
                                "such voxels)",
                                cx.path, cx.grid.c_str(), what, c.x(), c.y(), c.z(), v));
}

/* Makes the grid a density grid or refuses it: a level set converted (when asked), a
 * linear, invertible transform (into index_to_world), background 0. */
template <typename GridT>
void check_grid(ImportContext &cx, GridT &grid, double index_to_world[12])
{
    using ValueT = typename GridT::ValueType;
    const char *path = cx.path;
    const char *gname = cx.grid.c_str();
    if (grid.getGridClass() == openvdb::GRID_LEVEL_SET) {
        if (!cx.opt.level_set_to_fog)
            fail(SVO_ERR_FORMAT,
                 format("%s: grid '%s' is a level set (signed distances, not densities); "
                        "convert it with --level-set-to-fog",
                        path, gname));
        openvdb::tools::sdfToFogVolume(grid);
        cx.rep->level_set_converted = 1;
    }

    const openvdb::math::Transform &xf = grid.transform();
    if (!xf.isLinear())
        fail(SVO_ERR_FORMAT,
             format("%s: grid '%s' has a non-linear transform (%s); only linear (affine) "
                    "transforms are supported",
                    path, gname, xf.mapType().c_str()));
    /* OpenVDB multiplies row vectors: world = [c 1] * m, so A(i,j) = m(j,i), t(i) = m(3,i). */
    const openvdb::math::Mat4d m = xf.baseMap()->getAffineMap()->getMat4();
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) index_to_world[i * 4 + j] = m(j, i);
        index_to_world[i * 4 + 3] = m(3, i);
    }
    svo_error te = {};
    if (svo_transform_check(index_to_world, &te) != SVO_OK)
        fail(SVO_ERR_FORMAT, format("%s: grid '%s': %s", path, gname, te.message));

    ValueT background = grid.tree().background();
    if (background != ValueT(0))
        fail(SVO_ERR_FORMAT,
             format("%s: grid '%s' has background %g, not 0: its inactive voxels would be "
                    "smoke everywhere (a density grid needs background 0)",
                    path, gname, (double)background));
}

/* The volume's box: the active voxels' (or our export's recorded bounds, when they hold
 * every active voxel), within the import's limits. */
template <typename GridT>
void volume_bounds(ImportContext &cx, const GridT &grid, int32_t dims[3], int32_t index_min[3])
{
    const char *path = cx.path;
    const char *gname = cx.grid.c_str();
    svo_vdb_import_report *rep = cx.rep;
    const auto &tree = grid.tree();
    uint64_t active = tree.activeVoxelCount();
    rep->active_voxels = active;
    if (active == 0)
        fail(SVO_ERR_FORMAT, format("%s: grid '%s' has no active voxels", path, gname));
    uint64_t max_voxels = cx.opt.max_voxels ? cx.opt.max_voxels : (uint64_t)1 << 30;
    if (active > max_voxels)
        fail(SVO_ERR_LIMIT,
             format("%s: grid '%s' has %llu active voxels, more than the import limit %llu",
                    path, gname, (unsigned long long)active, (unsigned long long)max_voxels));

    openvdb::CoordBBox bb;
    tree.evalActiveVoxelBoundingBox(bb);
    for (int a = 0; a < 3; a++) {
        rep->bbox_min[a] = bb.min()[a];
        rep->bbox_max[a] = bb.max()[a];
    }
    /* Our own export records the volume's bounds, which may exceed the active box when edge
     * voxels are empty; use them only when they contain every active voxel. */
    openvdb::Coord lo = bb.min(), hi = bb.max();
    auto mlo = grid.template getMetadata<openvdb::Vec3IMetadata>("svo_index_min");
    auto mhi = grid.template getMetadata<openvdb::Vec3IMetadata>("svo_index_max");
    if (mlo && mhi) {
        openvdb::Coord clo(mlo->value()), chi(mhi->value());
        if (openvdb::CoordBBox(clo, chi).isInside(bb)) {
            lo = clo;
            hi = chi;
            rep->used_svo_bounds = 1;
        }
    }
    for (int a = 0; a < 3; a++) {
        int64_t d = (int64_t)hi[a] - (int64_t)lo[a] + 1;
        if (d > SVO_MAX_DIM)
            fail(SVO_ERR_LIMIT,
                 format("%s: grid '%s' spans %lld voxels along %c, more than %d", path, gname,
                        (long long)d, "xyz"[a], SVO_MAX_DIM));
        dims[a] = (int32_t)d;
        index_min[a] = lo[a];
    }
}

/* The leaf nodes' active voxels > 0 into their bricks; the others counted. A leaf touches
 * at most 2x2x2 bricks (ours are aligned to index_min, OpenVDB's to multiples of 8), each
 * looked up once per leaf. */
template <typename TreeT>
void add_leaves(const ImportContext &cx, const TreeT &tree, const int32_t index_min[3],
                size_t leaf_total, BrickStore &store, Counts &n)
{
    using ValueT = typename TreeT::ValueType;
    const bool fix = cx.opt.fix_nonfinite != 0;
    size_t leaf_done = 0;
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
        const openvdb::Coord o = leaf->origin();
        int64_t rel[3], b0[3], split[3];
        for (int a = 0; a < 3; a++) {
            rel[a] = (int64_t)o[a] - index_min[a];
            b0[a] = floor_div8(rel[a]);
            split[a] = 8 * (b0[a] + 1) - rel[a]; /* local offsets >= split go to b0 + 1 */
        }
        size_t cache[8];
        for (size_t &c : cache) c = SIZE_MAX;
        for (auto it = leaf->cbeginValueOn(); it; ++it) {
            const ValueT raw = *it;
            const float f = (float)raw;
            switch (classify(f)) {
            case Kind::ZERO: n.zero++; continue;
            case Kind::NEGATIVE: n.negative++; continue;
            case Kind::NONFINITE:
                if (!fix) bad_voxel(cx, it.getCoord(), (double)raw, "voxel");
                n.nonfinite++;
                continue;
            case Kind::STORE: break;
            }
            const openvdb::Index off = it.pos();
            const int64_t d[3] = {(int64_t)(off >> 6), (int64_t)((off >> 3) & 7),
                                  (int64_t)(off & 7)};
            int s = (d[0] >= split[0]) | (d[1] >= split[1]) << 1 | (d[2] >= split[2]) << 2;
            int64_t b[3] = {b0[0] + (s & 1), b0[1] + ((s >> 1) & 1), b0[2] + ((s >> 2) & 1)};
            if (cache[s] == SIZE_MAX) cache[s] = store.slot(b[0], b[1], b[2]);
            float *brick = store.at(cache[s]);
            int64_t l[3];
            for (int a = 0; a < 3; a++) l[a] = rel[a] + d[a] - 8 * b[a];
            brick[l[0] + 8 * (l[1] + 8 * l[2])] = f;
            n.stored++;
        }
        if (cx.opt.progress && (++leaf_done & 1023) == 0)
            cx.opt.progress(0.9 * (double)leaf_done / (double)leaf_total, cx.opt.user);
    }
}

/* The active tiles above the leaves, expanded into voxels of the bricks they cover. */
template <typename TreeT>
void add_tiles(const ImportContext &cx, const TreeT &tree, const int32_t index_min[3],
               BrickStore &store, Counts &n)
{
    using ValueT = typename TreeT::ValueType;
    const bool fix = cx.opt.fix_nonfinite != 0;
    typename TreeT::ValueOnCIter tile = tree.cbeginValueOn();
    tile.setMaxDepth(TreeT::ValueOnCIter::LEAF_DEPTH - 1);
    for (; tile; ++tile) {
        if (tile.isVoxelValue()) continue;
        openvdb::CoordBBox tb;
        tile.getBoundingBox(tb);
        n.tiles++;
        const ValueT raw = *tile;
        const float f = (float)raw;
        const uint64_t count = tb.volume();
        switch (classify(f)) {
        case Kind::ZERO: n.zero += count; continue;
        case Kind::NEGATIVE: n.negative += count; continue;
        case Kind::NONFINITE:
            if (!fix) bad_voxel(cx, tb.min(), (double)raw, "tile at");
            n.nonfinite += count;
            continue;
        case Kind::STORE: break;
        }
        int64_t r0[3], r1[3];
        for (int a = 0; a < 3; a++) {
            r0[a] = (int64_t)tb.min()[a] - index_min[a];
            r1[a] = (int64_t)tb.max()[a] - index_min[a];
        }
        for (int64_t bz = floor_div8(r0[2]); bz <= floor_div8(r1[2]); bz++)
            for (int64_t by = floor_div8(r0[1]); by <= floor_div8(r1[1]); by++)
                for (int64_t bx = floor_div8(r0[0]); bx <= floor_div8(r1[0]); bx++) {
                    float *brick = store.at(store.slot(bx, by, bz));
                    int64_t z0 = std::max<int64_t>(r0[2] - 8 * bz, 0);
                    int64_t z1 = std::min<int64_t>(r1[2] - 8 * bz, 7);
                    int64_t y0 = std::max<int64_t>(r0[1] - 8 * by, 0);
                    int64_t y1 = std::min<int64_t>(r1[1] - 8 * by, 7);
                    int64_t x0 = std::max<int64_t>(r0[0] - 8 * bx, 0);
                    int64_t x1 = std::min<int64_t>(r1[0] - 8 * bx, 7);
                    for (int64_t z = z0; z <= z1; z++)
                        for (int64_t y = y0; y <= y1; y++)
                            for (int64_t x = x0; x <= x1; x++) brick[x + 8 * (y + 8 * z)] = f;
                }
        n.stored += count;
    }
}

/* One float or double grid into *vol: checked, bounded, walked into bricks, reported. */
template <typename GridT>
void import_grid(ImportContext &cx, GridT &grid, svo_volume *vol)
{
    const char *path = cx.path;
    const char *gname = cx.grid.c_str();
    svo_vdb_import_report *rep = cx.rep;
    double index_to_world[12];
    check_grid(cx, grid, index_to_world);
    int32_t dims[3], index_min[3];
    volume_bounds(cx, grid, dims, index_min);

    const auto &tree = grid.tree();
    const size_t leaves = tree.leafCount();
    BrickStore store(dims);
    /* A leaf's voxels mostly share bricks with its neighbours': about a brick per leaf. */
    store.reserve(leaves + leaves / 4 + 64);
    Counts n;
    add_leaves(cx, tree, index_min, leaves, store, n);
    add_tiles(cx, tree, index_min, store, n);

    rep->active_tiles = n.tiles;
    rep->stored_voxels = n.stored;
    rep->zero_voxels = n.zero;
    rep->clamped_negative = n.negative;
    rep->fixed_nonfinite = n.nonfinite;
    if (n.stored == 0)
        fail(SVO_ERR_FORMAT,
             format("%s: grid '%s' has no voxels > 0 (%llu active: %llu zero, %llu negative, "
                    "%llu non-finite)",
                    path, gname, (unsigned long long)rep->active_voxels,
                    (unsigned long long)n.zero, (unsigned long long)n.negative,
                    (unsigned long long)n.nonfinite));

    svo_error e = {};
    if (svo_volume_init(vol, dims, &e) != SVO_OK)
        fail(e.status, format("%s: grid '%s': %s", path, gname, e.message));
    for (int a = 0; a < 3; a++) vol->index_min[a] = index_min[a];
    for (int i = 0; i < 12; i++) vol->index_to_world[i] = index_to_world[i];
    store.emit(vol);
    if (cx.opt.progress) cx.opt.progress(1.0, cx.opt.user);
}

/* ---- the module's table (internal/svo_vdb_module.h) ---- */

svo_status import_fd(const char *path, int fd, const svo_vdb_import_options *opt,
                             svo_volume *out, svo_vdb_import_report *report, svo_error *err)
{
    if (!path || !out)
        return svo_error_set(err, SVO_ERR_ARG, "svo_vdb_import: path and out are required");
    svo_vdb_import_report local_report;
    svo_vdb_import_report *rep = report ? report : &local_report;
    memset(rep, 0, sizeof *rep);
    svo_volume vol;
    memset(&vol, 0, sizeof vol);

    svo_status st = guarded(path, err, [&] {
        ImportContext cx{path, std::string(), {}, rep};
        if (opt) cx.opt = *opt;
        auto file = open_vdb(path, fd);
        openvdb::GridPtrVecPtr metas = file->readAllGridMetadata();
        rep->grid_count = metas->size();
        if (metas->empty())
            fail(SVO_ERR_FORMAT, format("%s: the file holds no grids", path));

        openvdb::GridBase::Ptr chosen;
        if (cx.opt.grid) {
            for (const auto &g : *metas)
                if (g->getName() == cx.opt.grid) {
                    chosen = g;
                    break;
                }
            if (!chosen)
                fail(SVO_ERR_ARG, format("%s: no grid named '%s'; grids: %s", path, cx.opt.grid,
                                         grid_list(*metas, false).c_str()));
        } else {
            for (const auto &g : *metas)
                if (g->getName() == "density") {
                    chosen = g;
                    break;
                }
            if (!chosen)
                for (const auto &g : *metas)
                    if (value_type_importable(g->valueType())) {
                        chosen = g;
                        break;
                    }
            if (!chosen)
                fail(SVO_ERR_FORMAT, format("%s: no float or double grid; grids: %s", path,
                                            grid_list(*metas, false).c_str()));
        }
        cx.grid = chosen->getName();
        copy_string(rep->grid, sizeof rep->grid, cx.grid);
        copy_string(rep->value_type, sizeof rep->value_type, chosen->valueType());
        copy_string(rep->grid_class, sizeof rep->grid_class,
                    openvdb::GridBase::gridClassToString(chosen->getGridClass()));
        rep->saved_as_half = chosen->saveFloatAsHalf() ? 1 : 0;
        if (!value_type_importable(chosen->valueType())) {
            std::string usable = grid_list(*metas, true);
            fail(SVO_ERR_FORMAT,
                 format("%s: grid '%s' is %s (%s), not a scalar density; usable grids: %s",
                        path, cx.grid.c_str(), chosen->valueType().c_str(),
                        chosen->type().c_str(), usable.empty() ? "none" : usable.c_str()));
        }

        openvdb::GridBase::Ptr grid = file->readGrid(cx.grid);
        file->close();
        if (auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(grid))
            import_grid(cx, *fg, &vol);
        else if (auto dg = openvdb::gridPtrCast<openvdb::DoubleGrid>(grid))
            import_grid(cx, *dg, &vol);
        else
            fail(SVO_ERR_FORMAT, format("%s: grid '%s' has unexpected type %s", path,
                                        cx.grid.c_str(), grid->type().c_str()));
    }, fd);
    if (st != SVO_OK) {
        svo_volume_free(&vol);
        memset(out, 0, sizeof *out);
        return st;
    }
    *out = vol;
    return SVO_OK;
}

svo_status export_volume(const char *path, const svo_volume *vol,
                         const svo_vdb_export_options *opt, svo_error *err)
{
    if (!path || !vol)
        return svo_error_set(err, SVO_ERR_ARG, "svo_vdb_export: path and vol are required");
    svo_atomic out;
    memset(&out, 0, sizeof out);
    bool began = false;
    svo_status st = guarded(path, err, [&] {
        ensure_initialized();
        const char *gname = (opt && opt->grid) ? opt->grid : "density";
        openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
        grid->setName(gname);
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        grid->setSaveFloatAsHalf(opt && opt->save_as_half);

        openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) m(j, i) = vol->index_to_world[i * 4 + j];
            m(3, i) = vol->index_to_world[i * 4 + 3];
        }
        grid->setTransform(openvdb::math::Transform::createLinearTransform(m));

        const int32_t *mn = vol->index_min;
        grid->insertMeta("svo_index_min", openvdb::Vec3IMetadata(openvdb::Vec3i(mn[0], mn[1], mn[2])));
        grid->insertMeta("svo_index_max",
                         openvdb::Vec3IMetadata(openvdb::Vec3i(mn[0] + vol->dims[0] - 1,
                                                               mn[1] + vol->dims[1] - 1,
                                                               mn[2] + vol->dims[2] - 1)));
        if (opt && opt->density_scale != 0.0)
            grid->insertMeta("svo_density_scale", openvdb::DoubleMetadata(opt->density_scale));

        openvdb::FloatGrid::Accessor acc = grid->getAccessor();
        for (size_t b = 0; b < vol->brick_count; b++) {
            const int32_t *c = vol->brick_coords + 3 * b;
            const float *v = vol->brick_values + (size_t)SVO_BRICK_VOXELS * b;
            const int32_t base[3] = {mn[0] + 8 * c[0], mn[1] + 8 * c[1], mn[2] + 8 * c[2]};
            for (int z = 0; z < 8; z++)
                for (int y = 0; y < 8; y++)
                    for (int x = 0; x < 8; x++) {
                        float f = v[x + 8 * (y + 8 * z)];
                        if (f == 0.0f) continue;
                        if (!(f > 0.0f) || !std::isfinite(f))
                            fail(SVO_ERR_ARG,
                                 format("%s: volume voxel (%d,%d,%d) holds %g; volumes hold "
                                        "finite values >= 0 only",
                                        path, 8 * c[0] + x, 8 * c[1] + y, 8 * c[2] + z,
                                        (double)f));
                        acc.setValue(openvdb::Coord(base[0] + x, base[1] + y, base[2] + z), f);
                    }
        }

        svo_error e = {};
        if (svo_atomic_begin(&out, path, &e) != SVO_OK) fail(e.status, e.message);
        began = true;
        if (svo_atomic_close_stream(&out, &e) != SVO_OK) fail(e.status, e.message);
        openvdb::MetaMap file_meta;
        /* svo-gen is the tool that writes .vdb files (-o OUT.vdb). */
        file_meta.insertMeta("creator", openvdb::StringMetadata("svo-gen " SVO_VERSION " (OpenVDB "
                                                                OPENVDB_LIBRARY_VERSION_STRING ")"));
        openvdb::GridPtrVec grids{grid};
        openvdb::io::File file(out.tmp_path);
        file.write(grids, file_meta);
        file.close();
        check_written(out.tmp_path, path);
        began = false;
        if (svo_atomic_commit(&out, &e) != SVO_OK) fail(e.status, e.message);
    });
    if (st != SVO_OK && began) svo_atomic_abort(&out);
    return st;
}

svo_status list_fd(const char *path, int fd, svo_vdb_grid_info **grids, size_t *count,
                   svo_error *err)
{
    if (!path || !grids || !count)
        return svo_error_set(err, SVO_ERR_ARG, "svo_vdb_list: path, grids and count are required");
    *grids = nullptr;
    *count = 0;
    svo_vdb_grid_info *list = nullptr;
    size_t n = 0;
    svo_status st = guarded(path, err, [&] {
        auto file = open_vdb(path, fd);
        openvdb::GridPtrVecPtr metas = file->readAllGridMetadata();
        n = metas->size();
        list = (svo_vdb_grid_info *)calloc(n ? n : 1, sizeof *list);
        if (!list) throw std::bad_alloc();
        for (size_t i = 0; i < n; i++) {
            const openvdb::GridBase::Ptr &g = (*metas)[i];
            svo_vdb_grid_info *gi = &list[i];
            copy_string(gi->name, sizeof gi->name, g->getName());
            copy_string(gi->value_type, sizeof gi->value_type, g->valueType());
            copy_string(gi->tree_type, sizeof gi->tree_type, g->type());
            copy_string(gi->grid_class, sizeof gi->grid_class,
                        openvdb::GridBase::gridClassToString(g->getGridClass()));
            gi->importable = value_type_importable(g->valueType());
            gi->saved_as_half = g->saveFloatAsHalf();
            gi->linear = g->transform().isLinear();
            openvdb::Vec3d vs = g->voxelSize();
            for (int a = 0; a < 3; a++) gi->voxel_size[a] = vs[a];

            auto cnt = g->getMetadata<openvdb::Int64Metadata>(openvdb::GridBase::META_FILE_VOXEL_COUNT);
            auto bmin = g->getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MIN);
            auto bmax = g->getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MAX);
            uint64_t active;
            openvdb::Coord lo, hi;
            if (cnt && bmin && bmax) {
                active = (uint64_t)cnt->value();
                lo = openvdb::Coord(bmin->value());
                hi = openvdb::Coord(bmax->value());
            } else {
                openvdb::GridBase::Ptr full = file->readGrid(g->getName());
                active = full->activeVoxelCount();
                openvdb::CoordBBox bb = full->evalActiveVoxelBoundingBox();
                lo = bb.min();
                hi = bb.max();
            }
            gi->active_voxels = active;
            if (active > 0)
                for (int a = 0; a < 3; a++) {
                    gi->bbox_min[a] = lo[a];
                    gi->bbox_max[a] = hi[a];
                }
        }
        file->close();
    }, fd);
    if (st != SVO_OK) {
        free(list);
        return st;
    }
    *grids = list;
    *count = n;
    return SVO_OK;
}

const char *library_version(void)
{
    static char buf[64];
    static std::once_flag once;
    std::call_once(once, [] {
        snprintf(buf, sizeof buf, "%s (file format %u)", OPENVDB_LIBRARY_VERSION_STRING,
                 (unsigned)openvdb::OPENVDB_FILE_VERSION);
    });
    return buf;
}

const svo_vdb_module g_table = {SVO_VDB_MODULE_ABI, sizeof(svo_vdb_module), import_fd, list_fd,
                                export_volume, svo_vdb_fd::prepare, library_version};

} // namespace

/* The module's entry, the one symbol the loader looks up. */
extern "C" __attribute__((visibility("default"))) const svo_vdb_module *svo_vdb_module_entry(void)
{
    return &g_table;
}
