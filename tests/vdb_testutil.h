/* vdb_testutil.h - what the two C++ tests of the OpenVDB bridge (test_vdb.cpp,
 * test_vdb_sandbox.cpp) share, through the bridge's public API only.
 *
 *   write_grids(path, {grid});
 *   Import r = run_import(path, &opt);   // status, error, report and volume of one import
 *   CHECKF(r.status == SVO_OK, "%s", r.err.message);
 *   CHECK(contains(r.err.message, "limit"));
 *
 * Include it after testutil.h and the OpenVDB headers. Its helpers join the including
 * file's anonymous namespace, so that file may overload them (test_vdb_sandbox's
 * run_import with a fault hook).
 */
#ifndef SVO_VDB_TESTUTIL_H
#define SVO_VDB_TESTUTIL_H

#include "svo_vdb.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <cstring>
#include <string>

namespace {

inline bool contains(const char *s, const char *part)
{
    return s && part && strstr(s, part) != nullptr;
}

inline void write_grids(const std::string &path, const openvdb::GridPtrVec &grids)
{
    openvdb::io::File f(path);
    f.write(grids);
    f.close();
}

struct Import {
    svo_status status;
    svo_error err;
    svo_vdb_import_report rep;
    svo_volume vol;
};

/* An Import before the call: zeroed, but for the volume, which holds 0x5a bytes (a failed
 * import must hand it back zeroed). */
inline Import import_start()
{
    Import r;
    memset(&r, 0, sizeof r);
    memset(&r.vol, 0x5a, sizeof r.vol);
    return r;
}

inline Import run_import(const std::string &path, const svo_vdb_import_options *opt = nullptr)
{
    Import r = import_start();
    r.status = svo_vdb_import(path.c_str(), opt, &r.vol, &r.rep, &r.err);
    return r;
}

} // namespace

#endif
