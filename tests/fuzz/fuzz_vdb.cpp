/* fuzz_vdb.cpp - libFuzzer harness: bytes as a .vdb file through the OpenVDB bridge's
 * import (svo_vdb_import, which svo-pack and svo-gen --import use) and listing
 * (svo_vdb_list, svo-info). The bridge must turn every failure into a status and a
 * message; an imported volume must hold what svo_volume promises. A cap on active voxels
 * keeps a tiny file from legitimately asking for gigabytes. */
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>

#include "fuzz_util.h"
#include "svo_vdb.h"

/* OpenVDB 10 allocates buffers whose sizes it reads from the file before it reads them
 * (io::bloscFromStream: new char[compressed size], with the size a forged 2^57 in the
 * first input the fuzzer made). In an ordinary build that new[] throws std::bad_alloc,
 * which svo_vdb_import turns into "out of memory"; under AddressSanitizer operator new
 * never throws, it aborts the process ("allocator is out of memory"). So this harness
 * gives new/new[] the ordinary semantics back for requests no 4 MiB input could need
 * (imports are capped at 4M voxels, 16 MiB of values): over 256 MiB they throw, as the system allocator does for what it cannot provide; the
 * rest go to malloc, which ASan checks as usual. */
static const size_t fuzz_new_limit = size_t(256) << 20;

static void *fuzz_new(size_t n)
{
    if (n > fuzz_new_limit)
        throw std::bad_alloc();
    void *p = malloc(n ? n : 1);
    if (!p)
        throw std::bad_alloc();
    return p;
}
void *operator new(size_t n) { return fuzz_new(n); }
void *operator new[](size_t n) { return fuzz_new(n); }
void *operator new(size_t n, const std::nothrow_t &) noexcept { return n > fuzz_new_limit ? nullptr : malloc(n ? n : 1); }
void *operator new[](size_t n, const std::nothrow_t &) noexcept { return n > fuzz_new_limit ? nullptr : malloc(n ? n : 1); }
void operator delete(void *p) noexcept { free(p); }
void operator delete[](void *p) noexcept { free(p); }
void operator delete(void *p, size_t) noexcept { free(p); }
void operator delete[](void *p, size_t) noexcept { free(p); }
void operator delete(void *p, const std::nothrow_t &) noexcept { free(p); }
void operator delete[](void *p, const std::nothrow_t &) noexcept { free(p); }

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > (4u << 20))
        return 0;
    const char *path = fuzz_file(data, size);
    if (!path)
        abort();
    svo_error err = {};
    svo_vdb_grid_info *grids = nullptr;
    size_t count = 0;
    if (svo_vdb_list(path, &grids, &count, &err) == SVO_OK)
        svo_vdb_list_free(grids);
    else if (err.message[0] == 0)
        abort();

    for (int fog = 0; fog < 2; fog++) {
        svo_vdb_import_options opt = {};
        opt.level_set_to_fog = fog;
        opt.fix_nonfinite = 1 - fog;
        opt.max_voxels = 1u << 22;
        svo_volume v = {};
        svo_vdb_import_report rep;
        memset(&err, 0, sizeof err);
        if (svo_vdb_import(path, &opt, &v, &rep, &err) != SVO_OK) {
            if (v.brick_count || err.message[0] == 0)
                abort();
            continue;
        }
        for (size_t i = 0; i < v.brick_count * SVO_BRICK_VOXELS; i++)
            if (!(v.brick_values[i] >= 0.0f) || !std::isfinite(v.brick_values[i]))
                abort();
        char line[512];
        svo_vdb_report_describe(&rep, line, sizeof line);
        svo_volume_free(&v);
    }
    return 0;
}
