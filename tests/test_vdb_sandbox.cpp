/* test_vdb_sandbox.cpp - every OpenVDB read runs in a sandboxed child (issue 17).
 *
 * The test process is the parent. Forged files are made here from a real VDB that the
 * OpenVDB API writes (a blosc block length made negative or huge, a metadata string size,
 * a truncated leaf, a bool byte); each must end in one clear error naming the file, with
 * nothing imported and this process unharmed. The test hooks make the child call a
 * forbidden system call, crash, spin, sleep or run out of memory; a lying child's replies
 * are forged byte by byte. A good file must import and list identically with and without
 * the sandbox (also the shared real files, when ../shared/testdata/vdb is there).
 */
#include "svo_vdb.h"
#include "svo_vdb_internal.h"
#include "svo_packed.h" /* SVO_VOLUME_HEADER_SIZE */

extern "C" {
#include "testutil.h"
}

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>

#include "vdb_testutil.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <dirent.h>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

using openvdb::Coord;

namespace {

using Bytes = std::vector<unsigned char>;

Bytes read_bytes(const std::string &path)
{
    std::ifstream f(path, std::ios::binary);
    return Bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void write_bytes(const std::string &path, const Bytes &b)
{
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char *>(b.data()), (std::streamsize)b.size());
}

/* run_import (vdb_testutil.h) through the bridge's fault hook. */
Import run_import(const std::string &path, const svo_vdb_import_options *opt, int fault)
{
    Import r = import_start();
    r.status = svo_vdb_import_faulted(path.c_str(), opt, fault, &r.vol, &r.rep, &r.err);
    return r;
}

svo_vdb_import_options options(uint64_t max_memory = 0, double seconds = 0)
{
    svo_vdb_import_options o;
    memset(&o, 0, sizeof o);
    o.max_memory = max_memory;
    o.max_seconds = seconds;
    return o;
}

bool volume_is_zeroed(const svo_volume &v)
{
    static const svo_volume zero = {};
    return memcmp(&v, &zero, sizeof v) == 0;
}

/* A failed import: the status, a message that starts with the file name and holds want
 * (when given), nothing imported. */
void expect_failure(const Import &r, const std::string &path, const char *want, const char *what)
{
    CHECKF(r.status != SVO_OK, "%s: imported", what);
    CHECKF(strncmp(r.err.message, path.c_str(), path.size()) == 0, "%s: message '%s' does not name %s",
           what, r.err.message, path.c_str());
    if (want) CHECKF(contains(r.err.message, want), "%s: '%s' lacks '%s'", what, r.err.message, want);
    CHECKF(strchr(r.err.message, '\n') == nullptr, "%s: message spans lines", what);
    CHECKF(volume_is_zeroed(r.vol), "%s: volume not zeroed", what);
}

long max_rss_kib(int who)
{
    struct rusage u;
    getrusage(who, &u);
    return u.ru_maxrss;
}

/* 64 leaves of random values, all active (blosc cannot shrink them much), and an inactive
 * root tile far away whose active flag is one byte of the file. */
openvdb::FloatGrid::Ptr fixture_grid()
{
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    std::mt19937 rng(17);
    std::uniform_real_distribution<float> u(0.1f, 1.0f);
    auto acc = g->getAccessor();
    for (int l = 0; l < 64; l++)
        for (int i = 0; i < 512; i++)
            acc.setValue(Coord((l % 4) * 8 + (i & 7), ((l / 4) % 4) * 8 + ((i >> 3) & 7),
                               (l / 16) * 8 + (i >> 6)),
                         u(rng));
    g->tree().addTile(3, Coord(8192, 0, 0), 5.0f, false);
    return g;
}

std::string write_fixture(const char *name, const openvdb::GridPtrVec &grids)
{
    std::string path = svo_test_path(name);
    write_grids(path, grids);
    return path;
}

/* The first blosc (or zlib) block of leaf values: its int64 compressed length. */
size_t find_block_length(const Bytes &b)
{
    for (size_t o = 0; o + 24 < b.size(); o++) {
        int64_t len;
        uint32_t nbytes, cbytes;
        memcpy(&len, &b[o], 8);
        memcpy(&nbytes, &b[o + 12], 4);
        memcpy(&cbytes, &b[o + 20], 4);
        /* blosc's header: version 2, ..., nbytes (the leaf's 2048), ..., cbytes (= len) */
        if (len > 0 && len < 8192 && b[o + 8] == 2 && nbytes == 2048 && cbytes == (uint32_t)len) return o;
    }
    return 0;
}

/* The uint32 value size of the grid metadata "class" (a string). */
size_t find_class_size(const Bytes &b)
{
    static const char pat[] = "\x05\0\0\0class\x06\0\0\0string";
    const size_t n = sizeof pat - 1;
    for (size_t o = 0; o + n + 4 < b.size(); o++)
        if (memcmp(&b[o], pat, n) == 0) return o + n;
    return 0;
}

/* The active flag of the root tile at (8192, 0, 0) holding 5.0. */
size_t find_tile_flag(const Bytes &b)
{
    for (size_t o = 0; o + 17 < b.size(); o++) {
        int32_t v[3];
        float f;
        memcpy(v, &b[o], 12);
        memcpy(&f, &b[o + 12], 4);
        if (v[0] == 8192 && v[1] == 0 && v[2] == 0 && f == 5.0f) return o + 16;
    }
    return 0;
}

/* Cuts the file at cut and moves the grid descriptor's end (and block) offsets with it,
 * so that the header checks pass and OpenVDB itself meets the end inside a leaf. */
Bytes truncate_grid(const Bytes &b, size_t cut)
{
    Bytes c(b.begin(), b.begin() + (long)cut);
    for (size_t o = 0; o + 24 <= c.size(); o++) {
        int64_t p[3];
        memcpy(p, &c[o], 24);
        if (p[2] == (int64_t)b.size() && p[1] > p[0] && p[0] > 0) {
            p[2] = (int64_t)cut;
            if (p[1] > (int64_t)cut) p[1] = (int64_t)cut;
            memcpy(&c[o], p, 24);
            break;
        }
    }
    return c;
}

/* --- forged files ------------------------------------------------------------------- */

/* Runs a built tool with stdout to /dev/null and stderr to err_path; its exit status, or
 * -1 when it did not exit normally (a crash of the parent tool). */
int run_tool(const std::vector<std::string> &args, const std::string &err_path)
{
    std::vector<char *> argv;
    for (const std::string &a : args) argv.push_back(const_cast<char *>(a.c_str()));
    argv.push_back(nullptr);
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0) {
        int out = open("/dev/null", O_WRONLY), err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (out < 0 || err < 0 || dup2(out, 1) < 0 || dup2(err, 2) < 0) _exit(126);
        execv(argv[0], argv.data());
        _exit(127);
    }
    int status = 0;
    if (pid < 0 || waitpid(pid, &status, 0) != pid) return -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* svo-pack and svo-gen --import on a forged file: exit 1, one stderr line naming the tool
 * and the file, no output file; svo-info: 0 (its listing reads only metadata) or 1 with one
 * line. Skipped when the tools are not built. */
void check_tools(const std::string &path, const char *what)
{
    const char *dir = getenv("SVO_BINARY_DIR");
    std::string bin = dir ? std::string(dir) + "/bin/" : std::string();
    if (!dir || access((bin + "svo-pack").c_str(), X_OK) != 0) return;
    const std::string out = svo_test_path("forged-out.svo"), vol = svo_test_path("forged-out.svol");
    const std::string err = svo_test_path("forged-err.txt");
    struct Run {
        const char *tool;
        std::vector<std::string> args;
        bool may_succeed;
        std::string output;
    } runs[] = {{"svo-pack", {bin + "svo-pack", path, "-o", out, "--max-memory", "512M"}, false, out},
                {"svo-gen", {bin + "svo-gen", "--import", path, "-o", vol, "--max-memory", "512M"}, false, vol},
                {"svo-info", {bin + "svo-info", "--max-memory", "512M", path}, true, ""}};
    for (const Run &r : runs) {
        unlink(out.c_str());
        unlink(vol.c_str());
        int rc = run_tool(r.args, err);
        Bytes e = read_bytes(err);
        std::string text(e.begin(), e.end());
        size_t lines = (size_t)std::count(text.begin(), text.end(), '\n');
        std::string head = std::string(r.tool) + ": " + path + ":";
        if (rc == 0 && r.may_succeed) continue;
        CHECKF(rc == 1, "%s %s: exit %d (wanted 1): %s", r.tool, what, rc, text.c_str());
        CHECKF(lines == 1 && text.compare(0, head.size(), head) == 0, "%s %s: stderr '%s'", r.tool, what,
               text.c_str());
        struct stat st;
        if (!r.output.empty())
            CHECKF(stat(r.output.c_str(), &st) != 0, "%s %s: wrote %s", r.tool, what, r.output.c_str());
    }
}

void test_forged_files()
{
    std::string base = write_fixture("base.vdb", {fixture_grid()});
    Bytes b = read_bytes(base);
    Import good = run_import(base);
    CHECKF(good.status == SVO_OK, "%s", good.err.message);
    CHECK(good.rep.sandboxed == 1);
    svo_volume_free(&good.vol);

    const size_t block = find_block_length(b), meta = find_class_size(b), flag = find_tile_flag(b);
    CHECKF(block && meta && flag, "fixture layout: block %zu, class %zu, tile flag %zu", block, meta, flag);
    if (!block || !meta || !flag) return;
    struct Case {
        const char *name;
        Bytes bytes;
        const char *want;
    };
    std::vector<Case> cases;
    /* The Blender file of the issue: a block length negative and larger than the leaf makes
     * OpenVDB read 5120 bytes into a 2048-byte buffer. */
    Bytes neg = b;
    int64_t len = -5120;
    memcpy(&neg[block], &len, 8);
    cases.push_back({"blosc-negative.vdb", neg, "OpenVDB could not read it: "});
    Bytes huge = b;
    len = (int64_t)1 << 57;
    memcpy(&huge[block], &len, 8);
    cases.push_back({"blosc-huge.vdb", huge, "exceeded the memory limit of 512 MiB"});
    Bytes str = b;
    uint32_t size = 0x40000000u; /* a 1 GiB "class" string */
    memcpy(&str[meta], &size, 4);
    cases.push_back({"metadata-size.vdb", str, "exceeded the memory limit of 512 MiB"});
    Bytes flagged = b;
    flagged[flag] = 2; /* an invalid bool: the inactive tile of 4096^3 voxels turns active */
    cases.push_back({"bool-byte.vdb", flagged, nullptr});
    cases.push_back({"truncated-leaf.vdb", truncate_grid(b, block + 40), nullptr});
    cases.push_back({"truncated-end.vdb", truncate_grid(b, b.size() - 100), nullptr});

    const svo_vdb_import_options opt = options(512ull << 20);
    for (const Case &c : cases) {
        std::string path = svo_test_path(c.name);
        write_bytes(path, c.bytes);
        Import r = run_import(path, &opt);
        expect_failure(r, path, c.want, c.name);
        printf("  %-22s %s\n", c.name, r.err.message + path.size() + 2);
        check_tools(path, c.name);
        svo_vdb_grid_info *grids = nullptr;
        size_t n = 0;
        svo_vdb_list_options lo = {};
        lo.max_memory = 512ull << 20;
        svo_error e = {};
        svo_status st = svo_vdb_list_ex(path.c_str(), &lo, &grids, &n, &e);
        if (st == SVO_OK)
            svo_vdb_list_free(grids);
        else
            CHECKF(strncmp(e.message, path.c_str(), path.size()) == 0, "list %s: '%s'", c.name, e.message);
    }
}

/* --- the memory limit ---------------------------------------------------------------- */

/* A 3 KB file whose grid metadata asks for a 1 GiB string: the child stops at its limit and
 * this process does not grow. */
void test_memory_limit()
{
    /* No voxels: an empty tree keeps the file small (a tree's internal nodes alone write
     * 8 KiB of masks); the metadata comes before the tree anyway. */
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    std::string clean = write_fixture("small.vdb", {g});
    Bytes b = read_bytes(clean);
    CHECKF(b.size() < 4096, "fixture is %zu bytes", b.size());
    size_t meta = find_class_size(b);
    CHECK(meta != 0);
    if (!meta) return;
    uint32_t size = 0x40000000u;
    memcpy(&b[meta], &size, 4);
    std::string path = svo_test_path("metadata-1gib.vdb");
    write_bytes(path, b);

    const long self_before = max_rss_kib(RUSAGE_SELF);
    const svo_vdb_import_options opt = options(256ull << 20);
    Import r = run_import(path, &opt);
    expect_failure(r, path, "exceeded the memory limit of 256 MiB (--max-memory)", "1 GiB string");
    svo_vdb_reap_children(); /* its usage counts once it is reaped */
    const long child = max_rss_kib(RUSAGE_CHILDREN), self_after = max_rss_kib(RUSAGE_SELF);
    printf("  3 KB file asking for 1 GiB, limit 256 MiB: %s; the child's peak RSS %ld MiB, this "
           "process %ld -> %ld MiB\n",
           r.err.message + path.size() + 2, child >> 10, self_before >> 10, self_after >> 10);
    /* The child starts with this process's pages (fork shares them): its own on top stay
     * under the limit. */
    CHECKF(child < self_after + (256 << 10), "child peak RSS %ld KiB", child);
    CHECKF(self_after - self_before < (32 << 10), "this process grew by %ld KiB", self_after - self_before);

    /* The hook that allocates until refused. */
    std::string ok = svo_test_path("fixture.vdb");
    write_bytes(ok, read_bytes(write_fixture("fixture-source.vdb", {fixture_grid()})));
    const svo_vdb_import_options alloc = options(128ull << 20);
    r = run_import(ok, &alloc, SVO_VDB_FAULT_ALLOC);
    expect_failure(r, ok, "exceeded the memory limit of 128 MiB", "allocating child");
}

/* --- the test hooks --------------------------------------------------------------- */

int g_notes = 0;
char g_note[256];

void count_note(const char *message, void *user)
{
    (void)user;
    g_notes++;
    snprintf(g_note, sizeof g_note, "%s", message);
}

void test_hooks()
{
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    g->tree().setValue(Coord(0, 0, 0), 1.0f);
    std::string path = write_fixture("hooks.vdb", {g});
    struct Hook {
        int fault;
        double seconds;
        const char *want;
        const char *also; /* another acceptable ending, or NULL */
    } hooks[] = {
        {SVO_VDB_FAULT_SYSCALL, 0, "killed by the seccomp filter (system call socket)", nullptr},
        {SVO_VDB_FAULT_OPEN, 0, "killed by the seccomp filter (system call open", nullptr},
#ifdef SVO_SANITIZE_BUILD
        /* UBSan's null check reports the store first, and its report, reading /proc, meets
         * the filter. */
        {SVO_VDB_FAULT_CRASH, 0, "killed by SIGSEGV in the sandbox", "killed by the seccomp filter"},
#else
        {SVO_VDB_FAULT_CRASH, 0, "killed by SIGSEGV in the sandbox", nullptr},
#endif
        {SVO_VDB_FAULT_SLEEP, 1.0, "no result within 1 s (wall-clock limit; the sandbox was killed)", nullptr},
        /* One spinning thread reaches the wall-clock limit before the CPU-time limit (the
         * wall-clock limit times the online CPUs) on a machine with more than one CPU. */
        {SVO_VDB_FAULT_SPIN, 1.0, "no result within 1 s", "exceeded the CPU time limit"},
    };
    for (const Hook &h : hooks) {
        svo_vdb_import_options opt = options(0, h.seconds);
        Import r = run_import(path, &opt, h.fault);
        if (h.also && contains(r.err.message, h.also))
            expect_failure(r, path, h.also, "hook");
        else
            expect_failure(r, path, h.want, "hook");
        CHECKF(r.status == SVO_ERR_FORMAT, "hook %d: status %d", h.fault, r.status);
        printf("  hook %d: %s\n", h.fault, r.err.message + path.size() + 2);
        svo_vdb_list_options lo = {};
        lo.max_seconds = h.seconds;
        svo_vdb_grid_info *grids = nullptr;
        size_t n = 0;
        svo_error e = {};
        CHECK(svo_vdb_list_faulted(path.c_str(), &lo, h.fault, &grids, &n, &e) == SVO_ERR_FORMAT);
        CHECKF(contains(e.message, h.want) || (h.also && contains(e.message, h.also)), "list: %s", e.message);
        CHECK(grids == nullptr && n == 0);
    }

    /* The kernel refusing the filter: the read goes on, the note says so once. */
    svo_vdb_import_options opt = options();
    opt.note = count_note;
    g_notes = 0;
    Import r = run_import(path, &opt, SVO_VDB_FAULT_NO_SECCOMP);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    CHECK(g_notes == 1 && contains(g_note, "without the seccomp filter"));
    CHECK(r.rep.sandboxed == 1 && r.rep.seccomp == 0);
    printf("  note: %s\n", g_note);
    svo_volume_free(&r.vol);
    opt = options();
    opt.note = count_note;
    g_notes = 0;
    r = run_import(path, &opt);
    CHECK(r.status == SVO_OK && g_notes == 0 && r.rep.seccomp == 1);
    svo_volume_free(&r.vol);

    /* A missing file and a directory fail in this process, before any child. */
    r = run_import(svo_test_path("missing.vdb"));
    CHECK(r.status == SVO_ERR_IO && contains(r.err.message, "No such file"));
    r = run_import(svo_test_tmpdir());
    CHECK(r.status == SVO_ERR_IO && contains(r.err.message, "directory"));
}

/* --- the CPU-time limit ------------------------------------------------------------- */

/* The spinning hook's import in a process of its own whose RLIMIT_CPU is {soft, hard}: the
 * sandbox's own limit (the wall-clock limit times the online CPUs, plus a second) lets a
 * spinning child meet the wall-clock limit first (test_hooks), but a caller's stricter limit
 * stays in the child, so there the CPU limit fires first. "STATUS MESSAGE", through a pipe. */
std::string spin_under_cpu_limit(const std::string &path, rlim_t soft, rlim_t hard, int fault)
{
    int p[2];
    if (pipe(p) != 0) return "pipe failed";
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0) {
        close(p[0]);
        char msg[512] = "setrlimit failed";
        struct rlimit l = {soft, hard};
        if (setrlimit(RLIMIT_CPU, &l) == 0) {
            const svo_vdb_import_options opt = options(0, 30.0);
            Import r = run_import(path, &opt, fault);
            snprintf(msg, sizeof msg, "%d %s", (int)r.status, r.err.message);
            svo_volume_free(&r.vol);
        }
        ssize_t n = write(p[1], msg, strlen(msg));
        _exit(n > 0 ? 0 : 1);
    }
    close(p[1]);
    std::string got;
    char buf[512];
    for (ssize_t n; (n = read(p[0], buf, sizeof buf)) > 0;) got.append(buf, (size_t)n);
    close(p[0]);
    int status = 0;
    if (pid < 0 || waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return "the test's process died";
    return got;
}

void test_cpu_limit()
{
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    g->tree().setValue(Coord(0, 0, 0), 1.0f);
    std::string path = write_fixture("cpu.vdb", {g});
    struct rlimit now;
    CHECK(getrlimit(RLIMIT_CPU, &now) == 0);
    const std::string failed = std::to_string((int)SVO_ERR_FORMAT) + " " + path + ": OpenVDB could not read it: ";
    /* SIGXCPU at the soft limit; the message names the limit that held. */
    std::string m = spin_under_cpu_limit(path, 1, now.rlim_max, SVO_VDB_FAULT_SPIN);
    CHECKF(m == failed + "exceeded the CPU time limit of 1 s", "SIGXCPU: '%s'", m.c_str());
    printf("  soft limit: %s\n", m.c_str() + std::min(m.size(), failed.size()));
    /* A child that ignores SIGXCPU: SIGKILL at the hard limit. */
    if (now.rlim_max == RLIM_INFINITY || now.rlim_max >= 2) {
        m = spin_under_cpu_limit(path, 1, 2, SVO_VDB_FAULT_SPIN_NO_XCPU);
        CHECKF(m == failed + "killed by SIGKILL in the sandbox (out of memory, or the CPU time limit of 1 s)",
               "SIGKILL: '%s'", m.c_str());
        printf("  hard limit: %s\n", m.c_str() + std::min(m.size(), failed.size()));
    }
}

/* --- a lying child ------------------------------------------------------------------ */

/* A reply as SVO_VDB_FAULT_REPLY sends it: the page's fields from seccomp up to magic, then
 * the result bytes. */
Bytes reply_bytes(const svo_vdb_sandbox_reply &page, const Bytes &result)
{
    const size_t from = offsetof(svo_vdb_sandbox_reply, seccomp), to = offsetof(svo_vdb_sandbox_reply, magic);
    Bytes b(to - from + result.size());
    memcpy(b.data(), reinterpret_cast<const unsigned char *>(&page) + from, to - from);
    if (!result.empty()) memcpy(b.data() + (to - from), result.data(), result.size());
    return b;
}

/* A .svol file's bytes as the child sends them: the records, then the header. */
Bytes svol_stream(const svo_volume &v)
{
    std::string path = svo_test_path("lie.svol");
    svo_write_options wo = {};
    wo.zlib_level = -1;
    svo_error e = {};
    CHECK(svo_volume_write(path.c_str(), &v, &wo, &e) == SVO_OK);
    Bytes f = read_bytes(path);
    Bytes s(f.begin() + SVO_VOLUME_HEADER_SIZE, f.end());
    s.insert(s.end(), f.begin(), f.begin() + SVO_VOLUME_HEADER_SIZE);
    return s;
}

void test_lying_child()
{
    int32_t dims[3] = {9, 8, 8};
    svo_volume v = {};
    svo_error e = {};
    CHECK(svo_volume_init(&v, dims, &e) == SVO_OK);
    float vals[SVO_BRICK_VOXELS] = {0}, edge[SVO_BRICK_VOXELS] = {0};
    vals[3] = 2.5f;
    edge[0] = 2.5f; /* voxel (8,0,0) */
    int32_t c0[3] = {0, 0, 0}, c1[3] = {1, 0, 0};
    CHECK(svo_volume_add_brick(&v, c0, vals, &e) == SVO_OK);
    CHECK(svo_volume_add_brick(&v, c1, edge, &e) == SVO_OK);
    const Bytes stream = svol_stream(v);

    svo_vdb_sandbox_reply page;
    memset(&page, 0, sizeof page);
    page.seccomp = 1;
    page.status = SVO_OK;
    memset(page.report.grid, 'A', sizeof page.report.grid); /* no NUL anywhere */
    memset(page.report.value_type, '\n', sizeof page.report.value_type);
    page.report.saved_as_half = 7;

    const svo_vdb_import_options lie = options(64ull << 20);
    /* A lie that holds: a valid volume is a valid volume; the report is made printable. */
    std::string path = svo_test_path("lie-valid");
    write_bytes(path, reply_bytes(page, stream));
    Import r = run_import(path, &lie, SVO_VDB_FAULT_REPLY);
    CHECKF(r.status == SVO_OK, "%s", r.err.message);
    if (r.status == SVO_OK) {
        CHECK(r.vol.brick_count == 2 && svo_volume_get(&r.vol, 8, 0, 0) == 2.5f);
        CHECK(strlen(r.rep.grid) == sizeof r.rep.grid - 1 && r.rep.saved_as_half == 1);
        CHECK(strchr(r.rep.value_type, '\n') == nullptr);
    }
    svo_volume_free(&r.vol);

    struct Lie {
        const char *name;
        Bytes bytes;
        const char *want;
    };
    std::vector<Lie> lies;
    Bytes bad_crc = stream;
    bad_crc[80] ^= 1; /* the first record's value: 2.5 becomes 2.5000002 */
    lies.push_back({"lie-crc", reply_bytes(page, bad_crc), "(the sandbox's result): byte 184: payload CRC-32"});
    Bytes cut(stream.begin(), stream.begin() + 100);
    lies.push_back({"lie-short", reply_bytes(page, cut), "shorter than a .svol header"});
    Bytes no_header(stream.begin(), stream.end() - 8);
    lies.push_back({"lie-header", reply_bytes(page, no_header), "(the sandbox's result)"});
    svo_vdb_sandbox_reply odd = page;
    odd.status = 99;
    lies.push_back({"lie-status", reply_bytes(odd, {}), "the sandbox reported status 99"});
    svo_vdb_sandbox_reply told = page;
    told.status = SVO_ERR_FORMAT;
    memset(told.message, 'x', sizeof told.message); /* no NUL, no file name */
    lies.push_back({"lie-message", reply_bytes(told, {}), "xxxx"});
    std::mt19937 rng(3);
    Bytes noise(3000);
    for (auto &x : noise) x = (unsigned char)rng();
    lies.push_back({"lie-noise", noise, nullptr});
    for (const Lie &l : lies) {
        std::string p = svo_test_path(l.name);
        write_bytes(p, l.bytes);
        Import x = run_import(p, &lie, SVO_VDB_FAULT_REPLY);
        expect_failure(x, p, l.want, l.name);
        CHECKF(strlen(x.err.message) < sizeof x.err.message, "%s", l.name);
    }

    /* Listings: a count the bytes do not hold, strings without an end. */
    svo_vdb_list_options lo = {};
    svo_vdb_sandbox_reply list = page;
    list.count = 1000;
    path = svo_test_path("lie-list-count");
    write_bytes(path, reply_bytes(list, {}));
    svo_vdb_grid_info *grids = nullptr;
    size_t n = 0;
    CHECK(svo_vdb_list_faulted(path.c_str(), &lo, SVO_VDB_FAULT_REPLY, &grids, &n, &e) == SVO_ERR_FORMAT);
    CHECKF(contains(e.message, "listing of 1000 grids came as 0 bytes"), "%s", e.message);
    svo_vdb_grid_info info[2];
    memset(info, 'B', sizeof info);
    Bytes infos(reinterpret_cast<unsigned char *>(info), reinterpret_cast<unsigned char *>(info + 2));
    list.count = 2;
    path = svo_test_path("lie-list-strings");
    write_bytes(path, reply_bytes(list, infos));
    CHECK(svo_vdb_list_faulted(path.c_str(), &lo, SVO_VDB_FAULT_REPLY, &grids, &n, &e) == SVO_OK);
    if (grids) {
        CHECK(n == 2 && strlen(grids[1].name) == sizeof grids[1].name - 1 && grids[1].importable == 1);
        svo_vdb_list_free(grids);
    }
    svo_volume_free(&v);
}

/* The reader of the child's answer is the .svol file reader: for every corruption of an
 * image both must say the same (only the name differs). */
void test_memory_reader()
{
    int32_t dims[3] = {20, 17, 9};
    svo_volume v = {};
    svo_error e = {};
    CHECK(svo_volume_init(&v, dims, &e) == SVO_OK);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.5f, 2.0f);
    for (int32_t bz = 0; bz < 2; bz++)
        for (int32_t by = 0; by < 3; by++)
            for (int32_t bx = 0; bx < 3; bx++) {
                float vals[SVO_BRICK_VOXELS] = {0};
                for (int i = 0; i < 40; i++) {
                    int x = (int)(rng() % 8), y = (int)(rng() % 8), z = (int)(rng() % 8);
                    if (8 * bx + x < dims[0] && 8 * by + y < dims[1] && 8 * bz + z < dims[2])
                        vals[x + 8 * (y + 8 * z)] = u(rng);
                }
                int32_t c[3] = {bx, by, bz};
                CHECK(svo_volume_add_brick(&v, c, vals, &e) == SVO_OK);
            }
    Bytes stream = svol_stream(v);
    Bytes image(stream.end() - SVO_VOLUME_HEADER_SIZE, stream.end());
    image.insert(image.end(), stream.begin(), stream.end() - SVO_VOLUME_HEADER_SIZE);
    std::string path = svo_test_path("mem.svol");
    int same = 0, runs = 0;
    for (int k = 0; k < 300; k++) {
        Bytes c = image;
        if (k > 0) {
            size_t at = rng() % c.size();
            c[at] ^= (unsigned char)(1u << (rng() % 8));
            if (k % 7 == 0) c.resize(rng() % c.size()); /* cut short too */
        }
        write_bytes(path, c);
        svo_volume a = {}, b = {};
        svo_error ea = {}, eb = {};
        svo_status sa = svo_volume_read(path.c_str(), nullptr, &a, nullptr, &ea);
        svo_status sb = svo_volume_read_memory(c.data(), c.size(), path.c_str(), nullptr, &b, nullptr, &eb);
        runs++;
        bool ok = sa == sb && (sa != SVO_OK ? strcmp(ea.message, eb.message) == 0
                                            : a.brick_count == b.brick_count &&
                                                  memcmp(a.brick_values, b.brick_values,
                                                         a.brick_count * SVO_BRICK_VOXELS * sizeof(float)) == 0);
        same += ok;
        if (!ok) CHECKF(ok, "corruption %d: '%s' / '%s'", k, ea.message, eb.message);
        svo_volume_free(&a);
        svo_volume_free(&b);
    }
    CHECK(same == runs);
    svo_volume_free(&v);
}

/* --- the same with and without the sandbox ------------------------------------------ */

bool same_volume(const svo_volume &a, const svo_volume &b)
{
    if (memcmp(a.dims, b.dims, sizeof a.dims) || memcmp(a.index_min, b.index_min, sizeof a.index_min) ||
        memcmp(a.index_to_world, b.index_to_world, sizeof a.index_to_world) || a.brick_count != b.brick_count)
        return false;
    return a.brick_count == 0 ||
           (memcmp(a.brick_coords, b.brick_coords, 3 * sizeof(int32_t) * a.brick_count) == 0 &&
            memcmp(a.brick_values, b.brick_values, SVO_BRICK_VOXELS * sizeof(float) * a.brick_count) == 0);
}

/* The import builds its volume without svo_volume_add_brick (its bricks are sorted in place
 * and handed over): the volume must hold exactly what that would accept, brick by brick. */
bool valid_volume(const svo_volume &v)
{
    svo_volume c = {};
    svo_error e = {};
    bool ok = svo_volume_init(&c, v.dims, &e) == SVO_OK && v.brick_capacity >= v.brick_count;
    for (size_t b = 0; ok && b < v.brick_count; b++)
        ok = svo_volume_add_brick(&c, &v.brick_coords[3 * b],
                                  &v.brick_values[(size_t)SVO_BRICK_VOXELS * b], &e) == SVO_OK;
    ok = ok && c.brick_count == v.brick_count; /* an empty brick would have been skipped */
    if (!ok) fprintf(stderr, "  %s\n", e.message);
    svo_volume_free(&c);
    return ok;
}

bool same_report(svo_vdb_import_report a, svo_vdb_import_report b)
{
    a.sandboxed = b.sandboxed = 0;
    a.seccomp = b.seccomp = 0;
    return memcmp(&a, &b, sizeof a) == 0;
}

/* Imports and lists path both ways; returns 1 when the sandboxed read succeeded. */
int compare_both_ways(const std::string &path, const svo_vdb_import_options *base)
{
    svo_vdb_import_options in = base ? *base : options(), sb = in;
    in.no_sandbox = 1;
    std::vector<double> fractions;
    sb.progress = [](double f, void *user) { static_cast<std::vector<double> *>(user)->push_back(f); };
    sb.user = &fractions;
    Import a = run_import(path, &in), b = run_import(path, &sb);
    CHECKF(a.status == b.status, "%s: status %d in process, %d sandboxed (%s / %s)", path.c_str(), a.status,
           b.status, a.err.message, b.err.message);
    if (a.status != SVO_OK) {
        CHECKF(strcmp(a.err.message, b.err.message) == 0, "'%s' vs '%s'", a.err.message, b.err.message);
    } else {
        CHECKF(same_volume(a.vol, b.vol), "%s: the volumes differ", path.c_str());
        CHECKF(valid_volume(a.vol), "%s: the in-process volume breaks svo_volume_add_brick's rules",
               path.c_str());
        CHECKF(same_report(a.rep, b.rep), "%s: the reports differ", path.c_str());
        CHECK(a.rep.sandboxed == 0 && b.rep.sandboxed == 1);
        CHECKF(!fractions.empty() && fractions.back() == 1.0, "%s: progress", path.c_str());
        for (size_t i = 1; i < fractions.size(); i++) CHECK(fractions[i] >= fractions[i - 1]);
    }
    svo_volume_free(&a.vol);
    svo_volume_free(&b.vol);

    svo_vdb_list_options lin = {}, lsb = {};
    lin.no_sandbox = 1;
    svo_vdb_grid_info *ga = nullptr, *gb = nullptr;
    size_t na = 0, nb = 0;
    svo_error ea = {}, eb = {};
    svo_status sa = svo_vdb_list_ex(path.c_str(), &lin, &ga, &na, &ea);
    svo_status sbs = svo_vdb_list_ex(path.c_str(), &lsb, &gb, &nb, &eb);
    CHECKF(sa == sbs, "%s: list %d / %d (%s / %s)", path.c_str(), sa, sbs, ea.message, eb.message);
    if (sa == SVO_OK && sbs == SVO_OK)
        CHECKF(na == nb && (na == 0 || memcmp(ga, gb, na * sizeof *ga) == 0), "%s: listings differ", path.c_str());
    svo_vdb_list_free(ga);
    svo_vdb_list_free(gb);
    return b.status == SVO_OK;
}

void test_same_both_ways()
{
    openvdb::FloatGrid::Ptr a = fixture_grid();
    openvdb::FloatGrid::Ptr h = fixture_grid();
    h->setName("heat");
    h->setSaveFloatAsHalf(true);
    openvdb::DoubleGrid::Ptr d = openvdb::DoubleGrid::create(0.0);
    d->setName("temperature");
    d->tree().setValue(Coord(-3, 4, 5), 2.0);
    d->tree().addTile(1, Coord(64, 64, 64), 0.5, true);
    std::string path = write_fixture("three.vdb", {a, h, d});
    compare_both_ways(path, nullptr);
    svo_vdb_import_options pick = options();
    pick.grid = "heat";
    compare_both_ways(path, &pick);
    pick.grid = "temperature";
    compare_both_ways(path, &pick);
    pick.grid = "nothing";
    compare_both_ways(path, &pick);

    const char *root = getenv("SVO_SOURCE_DIR");
    std::string dir = std::string(root ? root : "..") + "/../shared/testdata/vdb";
    DIR *dd = opendir(dir.c_str());
    if (!dd) {
        printf("  (no %s: the shared files are skipped)\n", dir.c_str());
        return;
    }
    std::vector<std::string> files;
    while (dirent *e = readdir(dd)) {
        std::string n = e->d_name;
        if (n.size() > 4 && n.compare(n.size() - 4, 4, ".vdb") == 0) files.push_back(dir + "/" + n);
    }
    closedir(dd);
    int ok = 0;
    for (const std::string &f : files) ok += compare_both_ways(f, nullptr);
    printf("  %zu shared files, %d imported, identical with and without the sandbox\n", files.size(), ok);
}

/* Runs fn in a child of this process (which has not run TBB yet while this test is first)
 * and returns its exit status: 0 when fn returned true. */
int in_fresh_process(bool (*fn)(const std::string &), const std::string &path)
{
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0)
        _exit(fn(path) ? 0 : 1);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0) {
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

bool write_stream_file(const std::string &path)
{
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    openvdb::io::Stream(f).write(openvdb::GridPtrVec{fixture_grid()});
    return f.good();
}

bool list_sandboxed(const std::string &path)
{
    svo_vdb_list_options lo = {};
    svo_vdb_grid_info *g = nullptr;
    size_t n = 0;
    svo_error e = {};
    svo_status st = svo_vdb_list_ex(path.c_str(), &lo, &g, &n, &e);
    if (st != SVO_OK)
        printf("  %s\n", e.message);
    fflush(stdout); /* the child leaves by _exit */
    svo_vdb_list_free(g);
    return st == SVO_OK && n == 1;
}

/* A listing in a process that has not run TBB: a file written by io::Stream is read whole,
 * and freeing its tree runs TBB, whose first use in a listing's child (which goes without
 * TBB) opens libtbbmalloc under the filter and is killed; the listing must then retry in a
 * child with TBB set up (docs/sandbox.md). Each step in a fresh child of this process, so
 * the test must run first. */
void test_stream_listing()
{
    std::string path = svo_test_path("stream.vdb");
    CHECK(in_fresh_process(write_stream_file, path) == 0);
    int rc = in_fresh_process(list_sandboxed, path);
    CHECKF(rc == 0, "%s: a first, sandboxed listing failed (child status %d)", path.c_str(), rc);
}

} // namespace

int main()
{
    openvdb::initialize();
    /* First: a listing before any import; then the memory test, which reads this process's
     * children's peak RSS (a listing's child is small). */
    struct {
        const char *name;
        void (*fn)();
    } tests[] = {{"stream_listing", test_stream_listing},
                 {"memory_limit", test_memory_limit},
                 {"forged_files", test_forged_files},
                 {"hooks", test_hooks},
                 {"cpu_limit", test_cpu_limit},
                 {"lying_child", test_lying_child},
                 {"memory_reader", test_memory_reader},
                 {"same_both_ways", test_same_both_ways}};
    for (const auto &t : tests) {
        long before = svo_test_failures;
        printf("%s\n", t.name);
        t.fn();
        printf("  %s\n", svo_test_failures == before ? "ok" : "FAILED");
    }
    return svo_test_finish("test_vdb_sandbox");
}
