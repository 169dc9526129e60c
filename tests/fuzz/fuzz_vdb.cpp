/* fuzz_vdb.cpp - libFuzzer harness: bytes as a .vdb file through the OpenVDB bridge, as
 * svo-info, svo-pack and svo-gen --import read one: svo_vdb_list and svo_vdb_import, each in
 * its sandboxed child (issue 17). This process is the parent, and only its crashes count:
 * OpenVDB's own, in the child, come back as errors, which must name the file; an imported
 * volume must hold what svo_volume promises.
 *
 * Inputs that are not VDB files go through the parent's side directly: a child with the
 * test hook SVO_VDB_FAULT_REPLY sends them back as its reply (page fields, then the result
 * stream), so the checks of a lying child's answer are fuzzed with this process's coverage
 * (the child's coverage never reaches libFuzzer).
 *
 * Limits keep a tiny file from legitimately asking for gigabytes: 4M voxels per import, and
 * the child's own limits (address space, 10 s), which AddressSanitizer's reserved shadow
 * makes loose, so this harness also caps single allocations (below). */
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>

#include "fuzz_util.h"
#include "svo_vdb_internal.h"
#include "svo_vdb_module.h"

/* OpenVDB 10 allocates buffers whose sizes it reads from the file before it reads them
 * (io::bloscFromStream: new char[compressed size]). In an ordinary build that new[] throws
 * std::bad_alloc in the child (its address-space limit), which the parent reports as the
 * memory limit; under AddressSanitizer operator new never throws, it aborts, and the
 * child's address-space limit does not hold (the shadow is reserved up front). So new and
 * new[] get the ordinary semantics back for requests no 4 MiB input could need (imports
 * are capped at 4M voxels, 16 MiB of values): over 256 MiB they throw; the rest go to
 * malloc, which ASan checks as usual. The child inherits this, being this program. */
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

static const uint64_t child_memory = uint64_t(768) << 20;
static const double child_seconds = 8.0; /* two reads: within libFuzzer's -timeout=25 */

/* An error must be one line that starts with the file name. */
static void check_error(const svo_error &err, const char *path)
{
    size_t n = strlen(path);
    if (strncmp(err.message, path, n) != 0 || strchr(err.message, '\n'))
        abort();
}

static void check_volume(const svo_volume &v)
{
    for (size_t i = 0; i < v.brick_count * SVO_BRICK_VOXELS; i++)
        if (!(v.brick_values[i] >= 0.0f) || !std::isfinite(v.brick_values[i]))
            abort();
}

static void list(const char *path, int fault)
{
    svo_vdb_list_options opt = {};
    opt.max_memory = child_memory;
    opt.max_seconds = child_seconds;
    svo_error err = {};
    svo_vdb_grid_info *grids = nullptr;
    size_t count = 0;
    if (svo_vdb_list_faulted(path, &opt, fault, &grids, &count, &err) != SVO_OK) {
        if (grids || count)
            abort();
        check_error(err, path);
        return;
    }
    for (size_t i = 0; i < count; i++)
        if (strnlen(grids[i].name, sizeof grids[i].name) == sizeof grids[i].name)
            abort();
    svo_vdb_list_free(grids);
}

static void import(const char *path, int fault, int fog)
{
    svo_vdb_import_options opt = {};
    opt.level_set_to_fog = fog;
    opt.fix_nonfinite = 1 - fog;
    opt.max_voxels = 1u << 22;
    opt.max_memory = child_memory;
    opt.max_seconds = child_seconds;
    svo_volume v = {};
    svo_vdb_import_report rep;
    svo_error err = {};
    if (svo_vdb_import_faulted(path, &opt, fault, &v, &rep, &err) != SVO_OK) {
        if (v.brick_count || v.brick_values || v.brick_coords)
            abort();
        check_error(err, path);
        return;
    }
    check_volume(v);
    char line[512];
    svo_vdb_report_describe(&rep, line, sizeof line);
    svo_volume_free(&v);
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > (4u << 20))
        return 0;
    const char *path = fuzz_file(data, size);
    if (!path)
        abort();
    /* The OpenVDB module and its set-up, once in this process: every child inherits them
     * instead of loading OpenVDB itself (tens of ms a fork, the rate down by as much). */
    static const int prepared = [] {
        const svo_vdb_module *m;
        svo_error e;
        return svo_vdb_module_get(&m, &e) == SVO_OK && m->prepare(1);
    }();
    if (!prepared)
        abort();
    /* A VDB file (its magic) goes through OpenVDB in the child: the listing and one import
     * (level sets converted or not, by the size, so that both are reached). Anything else
     * is a child's reply. Each read is a fork: one kind per input keeps the rate up. */
    static const uint8_t magic[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
    const int fault = size >= 8 && memcmp(data, magic, 8) == 0 ? SVO_VDB_FAULT_NONE : SVO_VDB_FAULT_REPLY;
    list(path, fault);
    import(path, fault, (int)(size & 1));
    return 0;
}
