/* svo_vdb_fd.h - OpenVDB files read through a descriptor the caller opened (C++, inside the
 * bridge). io::File opens its file by name, which the sandboxed child may not do, so this
 * is io::File's reading side rebuilt on io::Archive's protected API over a stream that only
 * ever calls pread(2) and fstat(2) on the descriptor:
 *
 *   svo_vdb_fd::FdFile file(fd, "in.vdb");               // header, metadata, descriptors
 *   openvdb::GridPtrVecPtr metas = file.readAllGridMetadata();
 *   openvdb::GridBase::Ptr grid = file.readGrid("density");
 *
 * Like io::File (and unlike io::Stream, which decodes every grid) it seeks to the one grid
 * asked for. The order of operations follows io::File of OpenVDB 10.0 (File.cc: open,
 * readGridDescriptors, readGridPartial, readGridByName), so both read a file alike.
 */
#ifndef SVO_VDB_FD_H
#define SVO_VDB_FD_H

#include <openvdb/openvdb.h>
#include <openvdb/io/Archive.h>
#include <openvdb/io/GridDescriptor.h>

#include <cstdio>
#include <istream>
#include <map>
#include <streambuf>
#include <string>

namespace svo_vdb_fd {

/* A read-only, seekable stream buffer over pread(2): no file offset is shared or moved. */
class PreadBuf : public std::streambuf {
public:
    PreadBuf(int fd, uint64_t size);

protected:
    int_type underflow() override;
    std::streamsize xsgetn(char *s, std::streamsize n) override;
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override;
    pos_type seekpos(pos_type pos, std::ios_base::openmode mode) override;
    std::streamsize showmanyc() override;

private:
    uint64_t tell() const { return next_ - (uint64_t)(egptr() - gptr()); }
    int fd_;
    uint64_t size_;
    uint64_t next_ = 0;   /* file offset of egptr() */
    char buf_[1 << 16];
};

class FdFile : public openvdb::io::Archive {
public:
    /* Reads the header, the file metadata and the grid descriptors; throws what io::File
     * throws (openvdb::IoError "... is not a VDB file", ...). fd stays the caller's. */
    FdFile(int fd, const std::string &name);
    FdFile(const FdFile &) = delete;
    FdFile &operator=(const FdFile &) = delete;

    /* The grids' metadata and transforms, empty trees, sorted by name (io::File's order). */
    openvdb::GridPtrVecPtr readAllGridMetadata();
    /* One grid in full; an instance gets its parent's tree. */
    openvdb::GridBase::Ptr readGrid(const std::string &name);
    void close() {}

private:
    using NameMap = std::multimap<std::string, openvdb::io::GridDescriptor>;

    openvdb::GridBase::Ptr createGrid(const openvdb::io::GridDescriptor &gd) const;
    openvdb::GridBase::Ptr readGrid(const openvdb::io::GridDescriptor &gd);
    NameMap::const_iterator findDescriptor(const std::string &name) const;

    std::string name_;
    PreadBuf buf_;
    std::istream is_;
    openvdb::io::StreamMetadata::Ptr meta_;
    NameMap descriptors_;
    /* Files without grid offsets are read whole when opened, as io::File does. */
    openvdb::GridPtrVecPtr grids_;
    NamedGridMap named_;
};

/* A stdio stream over pread(2) on fd (fopencookie): for code written for FILE *. fclose
 * frees it and leaves fd open. NULL when fd cannot be stat'ed. */
FILE *fopen_fd(int fd);

/* The module's prepare (svo_vdb_module.h): OpenVDB's set-up, and TBB's with tbb. */
int prepare(int tbb);

} // namespace svo_vdb_fd

#endif
