/* svo_vdb_fd.cpp - OpenVDB files through a descriptor (svo_vdb_fd.h), and the module's
 * set-up (svo_vdb_module.h's prepare). */
#include "svo_vdb_fd.h"

#include <openvdb/io/io.h>
#include <tbb/task_arena.h>

#include <cerrno>
#include <cstring>
#include <mutex>
#include <sys/stat.h>
#include <unistd.h>

namespace svo_vdb_fd {

namespace {

uint64_t size_of(int fd, const std::string &name)
{
    struct stat st;
    if (fstat(fd, &st) != 0)
        OPENVDB_THROW(openvdb::IoError, "could not read " << name << " (" << strerror(errno) << ")");
    return st.st_size > 0 ? (uint64_t)st.st_size : 0;
}

/* pread until n bytes, the end of the file or an error (then what was read, or -1). */
ssize_t pread_full(int fd, char *dst, size_t n, uint64_t at)
{
    size_t got = 0;
    while (got < n) {
        ssize_t r = pread(fd, dst + got, n - got, (off_t)(at + got));
        if (r < 0 && errno == EINTR) continue;
        if (r < 0) return got ? (ssize_t)got : -1;
        if (r == 0) break;
        got += (size_t)r;
    }
    return (ssize_t)got;
}

} // namespace

PreadBuf::PreadBuf(int fd, uint64_t size) : fd_(fd), size_(size)
{
    setg(buf_, buf_, buf_);
}

PreadBuf::int_type PreadBuf::underflow()
{
    if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
    if (next_ >= size_) return traits_type::eof();
    size_t want = sizeof buf_;
    if (size_ - next_ < want) want = (size_t)(size_ - next_);
    ssize_t n = pread_full(fd_, buf_, want, next_);
    if (n <= 0) return traits_type::eof();
    next_ += (uint64_t)n;
    setg(buf_, buf_, buf_ + n);
    return traits_type::to_int_type(*gptr());
}

std::streamsize PreadBuf::xsgetn(char *s, std::streamsize n)
{
    std::streamsize done = 0;
    /* What the buffer holds first, then large reads straight into the caller's memory
     * (OpenVDB's compressed blocks), small ones through the buffer. */
    while (done < n) {
        std::streamsize avail = egptr() - gptr();
        if (avail > 0) {
            std::streamsize k = std::min(avail, n - done);
            memcpy(s + done, gptr(), (size_t)k);
            gbump((int)k);
            done += k;
            continue;
        }
        if (n - done >= (std::streamsize)sizeof buf_) {
            const size_t want = (size_t)(n - done);
            ssize_t r = pread_full(fd_, s + done, want, next_);
            if (r <= 0) break;
            next_ += (uint64_t)r;
            done += r;
            setg(buf_, buf_, buf_);
            if ((size_t)r < want) break; /* the end of the file */
            continue;
        }
        if (traits_type::eq_int_type(underflow(), traits_type::eof())) break;
    }
    return done;
}

PreadBuf::pos_type PreadBuf::seekoff(off_type off, std::ios_base::seekdir dir,
                                     std::ios_base::openmode)
{
    int64_t base = dir == std::ios_base::beg ? 0
                   : dir == std::ios_base::cur ? (int64_t)tell()
                                               : (int64_t)size_;
    int64_t to = base + (int64_t)off;
    if (to < 0) return pos_type(off_type(-1));
    /* Inside the buffer: move within it; elsewhere: drop it. */
    const uint64_t start = next_ - (uint64_t)(egptr() - eback());
    if ((uint64_t)to >= start && (uint64_t)to <= next_)
        setg(eback(), eback() + (to - (int64_t)start), egptr());
    else {
        next_ = (uint64_t)to;
        setg(buf_, buf_, buf_);
    }
    return pos_type(off_type(to));
}

PreadBuf::pos_type PreadBuf::seekpos(pos_type pos, std::ios_base::openmode mode)
{
    return seekoff(off_type(pos), std::ios_base::beg, mode);
}

std::streamsize PreadBuf::showmanyc()
{
    uint64_t at = tell();
    return at < size_ ? (std::streamsize)(size_ - at) : -1;
}

FdFile::FdFile(int fd, const std::string &name)
    : name_(name), buf_(fd, size_of(fd, name)), is_(&buf_)
{
    /* io::File::open */
    try {
        readHeader(is_);
    } catch (openvdb::IoError &e) {
        if (e.what() && std::string("not a VDB file") == e.what())
            OPENVDB_THROW(openvdb::IoError, name_ << " is not a VDB file");
        throw;
    }
    meta_.reset(new openvdb::io::StreamMetadata);
    meta_->setSeekable(true);
    openvdb::io::setStreamMetadataPtr(is_, meta_, /*transfer=*/false);
    setFormatVersion(is_);
    setLibraryVersion(is_);
    setDataCompression(is_);
    openvdb::MetaMap file_meta;
    file_meta.readMeta(is_);

    if (!inputHasGridOffsets()) {
        grids_.reset(new openvdb::GridPtrVec);
        const int32_t count = readGridCount(is_);
        for (int32_t i = 0; i < count; ++i) {
            openvdb::io::GridDescriptor gd;
            gd.read(is_);
            openvdb::GridBase::Ptr grid = createGrid(gd);
            Archive::readGrid(grid, gd, is_);
            descriptors_.insert(std::make_pair(gd.gridName(), gd));
            grids_->push_back(grid);
            named_[gd.uniqueName()] = grid;
        }
        for (const auto &d : descriptors_) connectInstance(d.second, named_);
    } else {
        /* io::File::readGridDescriptors */
        for (int32_t i = 0, n = readGridCount(is_); i < n; ++i) {
            openvdb::io::GridDescriptor gd;
            gd.read(is_);
            descriptors_.insert(std::make_pair(gd.gridName(), gd));
            gd.seekToEnd(is_);
        }
    }
}

openvdb::GridBase::Ptr FdFile::createGrid(const openvdb::io::GridDescriptor &gd) const
{
    if (!openvdb::GridBase::isRegistered(gd.gridType()))
        OPENVDB_THROW(openvdb::KeyError, "Cannot read grid "
                                             << openvdb::io::GridDescriptor::nameAsString(gd.uniqueName())
                                             << " from " << name_ << ": grid type "
                                             << gd.gridType() << " is not registered");
    openvdb::GridBase::Ptr grid = openvdb::GridBase::createGrid(gd.gridType());
    if (grid) grid->setSaveFloatAsHalf(gd.saveFloatAsHalf());
    return grid;
}

openvdb::GridPtrVecPtr FdFile::readAllGridMetadata()
{
    if (fileVersion() < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION)
        OPENVDB_THROW(openvdb::IoError,
                      "VDB file version < 222 (NODE_MASK_COMPRESSION) is no longer supported.");
    openvdb::GridPtrVecPtr ret(new openvdb::GridPtrVec);
    if (!inputHasGridOffsets()) {
        for (const auto &g : *grids_) ret->push_back(g->copyGridWithNewTree());
        return ret;
    }
    for (const auto &d : descriptors_) {
        const openvdb::io::GridDescriptor &gd = d.second;
        openvdb::GridBase::Ptr grid = createGrid(gd);
        gd.seekToGrid(is_);
        /* io::File::readGridPartial(grid, is, isInstance, readTopology = false) */
        readGridCompression(is_);
        grid->readMeta(is_);
        if ((*grid)[openvdb::GridBase::META_FILE_DELAYED_LOAD])
            grid->removeMeta(openvdb::GridBase::META_FILE_DELAYED_LOAD);
        if (openvdb::io::getFormatVersion(is_) >= openvdb::OPENVDB_FILE_VERSION_GRID_INSTANCING)
            grid->readTransform(is_);
        ret->push_back(grid->copyGridWithNewTree());
    }
    return ret;
}

FdFile::NameMap::const_iterator FdFile::findDescriptor(const std::string &name) const
{
    /* io::File::findDescriptor: a name, or a unique name "name[N]". */
    using openvdb::io::GridDescriptor;
    const std::string unique = GridDescriptor::stringAsUniqueName(name);
    auto range = descriptors_.equal_range(name);
    if (range.first == range.second)
        range = descriptors_.equal_range(GridDescriptor::stripSuffix(unique));
    if (range.first == range.second) return descriptors_.end();
    if (name == unique) return range.first;
    for (auto it = range.first; it != range.second; ++it)
        if (it->second.uniqueName() == unique || it->second.uniqueName() == name) return it;
    return descriptors_.end();
}

openvdb::GridBase::Ptr FdFile::readGrid(const openvdb::io::GridDescriptor &gd)
{
    openvdb::GridBase::Ptr grid = createGrid(gd);
    gd.seekToGrid(is_);
    Archive::readGrid(grid, gd, is_);
    return grid;
}

openvdb::GridBase::Ptr FdFile::readGrid(const std::string &name)
{
    using openvdb::io::GridDescriptor;
    if (!inputHasGridOffsets()) {
        auto it = named_.find(GridDescriptor::stringAsUniqueName(name));
        if (it == named_.end()) it = named_.find(name);
        if (it == named_.end())
            OPENVDB_THROW(openvdb::KeyError, name_ << " has no grid named \"" << name << "\"");
        return it->second;
    }
    auto it = findDescriptor(name);
    if (it == descriptors_.end())
        OPENVDB_THROW(openvdb::KeyError, name_ << " has no grid named \"" << name << "\"");
    const GridDescriptor &gd = it->second;
    openvdb::GridBase::Ptr grid = readGrid(gd);
    if (gd.isInstance()) {
        auto parent = findDescriptor(GridDescriptor::nameAsString(gd.instanceParentName()));
        if (parent == descriptors_.end())
            OPENVDB_THROW(openvdb::KeyError,
                          "missing instance parent \""
                              << GridDescriptor::nameAsString(gd.instanceParentName())
                              << "\" for grid " << GridDescriptor::nameAsString(gd.uniqueName())
                              << " in file " << name_);
        /* A parent that is itself an instance would recurse in io::File; one level here. */
        if (openvdb::GridBase::Ptr p = readGrid(parent->second)) grid->setTree(p->baseTreePtr());
    }
    return grid;
}

namespace {

struct Cookie {
    int fd;
    uint64_t size;
    uint64_t pos;
};

ssize_t cookie_read(void *c, char *buf, size_t n)
{
    Cookie *k = static_cast<Cookie *>(c);
    ssize_t r = pread_full(k->fd, buf, n, k->pos);
    if (r > 0) k->pos += (uint64_t)r;
    return r;
}

int cookie_seek(void *c, off64_t *off, int whence)
{
    Cookie *k = static_cast<Cookie *>(c);
    int64_t base = whence == SEEK_SET ? 0 : whence == SEEK_CUR ? (int64_t)k->pos : (int64_t)k->size;
    int64_t to = base + (int64_t)*off;
    if (to < 0) return -1;
    k->pos = (uint64_t)to;
    *off = to;
    return 0;
}

int cookie_close(void *c)
{
    delete static_cast<Cookie *>(c);
    return 0;
}

} // namespace

FILE *fopen_fd(int fd)
{
    struct stat st;
    if (fstat(fd, &st) != 0) return nullptr;
    Cookie *k = new (std::nothrow) Cookie{fd, st.st_size > 0 ? (uint64_t)st.st_size : 0, 0};
    if (!k) return nullptr;
    cookie_io_functions_t io = {cookie_read, nullptr, cookie_seek, cookie_close};
    FILE *f = fopencookie(k, "rb", io);
    if (!f) delete k;
    return f;
}

} // namespace svo_vdb_fd

namespace {

/* TBB's first arena loads libtbbmalloc and reads /proc and /sys; one of a single thread
 * starts no worker, so a child forked after it still gets workers of its own. */
void first_arena()
{
    tbb::task_arena arena(1);
    arena.initialize();
    arena.execute([] {});
}

} // namespace

int svo_vdb_fd::prepare(int tbb)
{
    static std::once_flag init_once, arena_once;
    static bool init_ready = false, arena_ready = false;
    try {
        std::call_once(init_once, [] {
            openvdb::initialize();
            init_ready = true;
        });
        if (tbb)
            std::call_once(arena_once, [] {
                first_arena();
                arena_ready = true;
            });
    } catch (...) {
        /* The read that follows reports whatever is wrong. */
    }
    return init_ready && (arena_ready || !tbb) ? 1 : 0;
}
