/* svo_vdb_sandbox.c - svo_vdb_import and svo_vdb_list: every read of an untrusted .vdb file
 * runs in a child process, so that OpenVDB's own bugs on hostile input (heap overflows in
 * io::bloscFromStream, gigabyte allocations from forged lengths) hurt only the child.
 *
 * The parent opens the file, then forks (no exec: the child is this program). The child
 * keeps four descriptors: the input (3, read with pread only), the result pipe (4), stderr
 * and stdout (both a pipe the parent reads); it loads the OpenVDB module (svo_vdb_module.h:
 * the parent never maps OpenVDB, so its fork stays small), sets its limits (address space,
 * CPU time, no file size, few descriptors, no core file), loads a seccomp filter and
 * decodes. It sends the volume back in the .svol record layout through the pipe
 * and a fixed report through a shared page. The parent waits with a wall-clock limit, reads
 * both, and checks the volume with the .svol reader: a child that lies gets a format error,
 * never more. What the filter allows, and why, is in docs/sandbox.md.
 *
 * Linux only (fork, prctl, seccomp, memory limits per process). Built without libseccomp,
 * the child still runs with its limits and every read says so through the note callback.
 */
#define _GNU_SOURCE
#include "svo_vdb.h"
#include "svo_vdb_internal.h"
#include "svo_vdb_module.h"
#include "svo_io.h"     /* svo_advise_huge */
#include "svo_packed.h" /* SVO_VOLUME_HEADER_SIZE */

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <malloc.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#ifdef SVO_HAVE_SECCOMP
#include <linux/filter.h>
#include <linux/seccomp.h>
#include <seccomp.h>
#endif

/* The child's descriptors, and how many it may hold. */
enum { CHILD_IN = 3, CHILD_OUT = 4, CHILD_NOFILE = 8 };

/* Exit codes of a child that could not get ready (never reached by OpenVDB). */
enum { CHILD_EXIT_SETUP = 120, CHILD_EXIT_ORPHAN = 121, CHILD_EXIT_SIGSYS = 122 };

#define REPLY_MAGIC SVO_VDB_SANDBOX_MAGIC
#define MIB (1ull << 20)
#define GIB (1ull << 30)

typedef svo_vdb_sandbox_reply reply;

enum job_kind { JOB_IMPORT, JOB_LIST };

/* The caller's settings, from either options struct. */
typedef struct sandbox {
    uint64_t max_memory;
    double max_seconds;
    svo_vdb_note_fn note;
    void *user;
    svo_progress_fn progress;
} sandbox;

typedef struct job {
    enum job_kind kind;
    const char *path;
    const svo_vdb_import_options *iopt;
    int in_fd, out_w, err_w;
    pid_t parent;
    uint64_t max_memory;
    rlim_t cpu_seconds;
    int threads;                /* encoding threads: the online CPUs, which the parent counts */
    size_t heap_reserve;        /* bytes of heap the child advises huge (0: none) */
    int tbb;                    /* the child may use TBB: its set-up is done before the filter */
    char module[PATH_MAX + 64]; /* the OpenVDB module's file, which the child loads */
    int fault;
    reply *r;
} job;

/* ---- the child ---------------------------------------------------------------------- */

/* Bytes of address space this process holds now. */
static uint64_t address_space_now(void)
{
    unsigned long long pages = 0;
    int fd = open("/proc/self/statm", O_RDONLY | O_CLOEXEC);
    if (fd >= 0) {
        char text[64];
        ssize_t n = read(fd, text, sizeof text - 1);
        close(fd);
        if (n > 0) {
            text[n] = 0;
            pages = strtoull(text, NULL, 10);
        }
    }
    /* Without /proc, a generous guess: a limit below what the child inherits would refuse
     * its first allocation. */
    return pages ? pages * (uint64_t)sysconf(_SC_PAGESIZE) : 4 * GIB;
}


static reply *g_child_reply; /* the SIGSYS handler's only way to its page (child only) */

static void child_sigsys(int sig, siginfo_t *si, void *ctx)
{
    (void)sig;
    (void)ctx;
    if (g_child_reply)
        g_child_reply->bad_syscall = si->si_syscall;
    /* The filter's one rule that kills the process: nothing else makes this call. */
    syscall(SYS_reboot, 0, 0, 0, NULL);
    _exit(CHILD_EXIT_SIGSYS);
}

static void child_progress(double fraction, void *user)
{
    ((reply *)user)->progress = fraction;
}

static void child_setup_failed(reply *r, const char *what)
{
    snprintf(r->setup, sizeof r->setup, "%s: %s", what, strerror(errno));
    _exit(CHILD_EXIT_SETUP);
}

static void close_from(int lowest)
{
#ifdef SYS_close_range
    if (syscall(SYS_close_range, (unsigned)lowest, ~0u, 0) == 0)
        return;
#endif
    long max = sysconf(_SC_OPEN_MAX);
    if (max < 0 || max > 1 << 20)
        max = 1 << 20;
    for (int fd = lowest; fd < max; fd++)
        close(fd);
}

static int set_limit(int resource, rlim_t soft, rlim_t hard)
{
    struct rlimit l = {soft, hard};
    struct rlimit now;
    /* A limit already lower than ours (ulimit) stays. */
    if (getrlimit(resource, &now) == 0) {
        if (now.rlim_max != RLIM_INFINITY && hard > now.rlim_max)
            l.rlim_max = now.rlim_max;
        if (now.rlim_cur != RLIM_INFINITY && now.rlim_cur < l.rlim_cur)
            l.rlim_cur = now.rlim_cur;
        if (l.rlim_cur > l.rlim_max)
            l.rlim_cur = l.rlim_max;
    }
    return setrlimit(resource, &l);
}

#ifdef SVO_HAVE_SECCOMP
typedef struct rules {
    scmp_filter_ctx ctx;
    int rc;
} rules;

static void rule(rules *f, uint32_t action, int nr, unsigned n, const struct scmp_arg_cmp *a)
{
    if (f->rc == 0 && nr >= 0)
        f->rc = seccomp_rule_add_array(f->ctx, action, nr, n, a);
}

static void allow(rules *f, int nr)
{
    rule(f, SCMP_ACT_ALLOW, nr, 0, NULL);
}

static void allow_fd(rules *f, int nr, int fd)
{
    struct scmp_arg_cmp a = SCMP_A0(SCMP_CMP_EQ, (scmp_datum_t)fd, 0);
    rule(f, SCMP_ACT_ALLOW, nr, 1, &a);
}

/* The stand-in for the child's pid in the compiled filter (tgkill's first argument): pids
 * stay below 2^22, and no other constant of the filter is near it. */
#define PID_STANDIN 0x7ffffff1u

/* Everything not allowed here traps (SIGSYS, handled by child_sigsys, which records the
 * call and ends the process through the one SCMP_ACT_KILL_PROCESS rule). Returns 0 or a
 * negative errno. */
static int add_rules(scmp_filter_ctx ctx)
{
    rules f = {ctx, 0};
    f.rc = seccomp_attr_set(f.ctx, SCMP_FLTATR_ACT_BADARCH, SCMP_ACT_KILL_PROCESS);
    /* The input: pread and fstat on descriptor 3 only. fstat on 1, 2 and 4 too: stdio asks
     * before it buffers a stream. */
    allow_fd(&f, SCMP_SYS(pread64), CHILD_IN);
    for (int fd = 1; fd <= CHILD_OUT; fd++) {
        allow_fd(&f, SCMP_SYS(fstat), fd);
        allow_fd(&f, SCMP_SYS(newfstatat), fd);
    }
    /* The result pipe, and stdout/stderr (a pipe to the parent: glibc's and the sanitizers'
     * last words). */
    allow_fd(&f, SCMP_SYS(write), CHILD_OUT);
    allow_fd(&f, SCMP_SYS(write), 1);
    allow_fd(&f, SCMP_SYS(write), 2);
    allow_fd(&f, SCMP_SYS(writev), 2);
    allow(&f, SCMP_SYS(close));
#ifdef SVO_SANITIZE_BUILD
    /* Sanitizer builds only: UBSan's vptr check probes memory by writing it to a pipe of
     * its own (IsAccessibleMemoryRange), and a report asks whether stderr is a terminal.
     * (UBSan's reports read /proc before they say anything: the filter ends them.) */
    allow(&f, SCMP_SYS(pipe2));
    allow(&f, SCMP_SYS(write));
    allow_fd(&f, SCMP_SYS(ioctl), 2);
#endif
    /* Memory, never executable. */
    struct scmp_arg_cmp no_exec = SCMP_A2(SCMP_CMP_MASKED_EQ, PROT_EXEC, 0);
    rule(&f, SCMP_ACT_ALLOW, SCMP_SYS(mmap), 1, &no_exec);
    rule(&f, SCMP_ACT_ALLOW, SCMP_SYS(mprotect), 1, &no_exec);
    allow(&f, SCMP_SYS(munmap));
    allow(&f, SCMP_SYS(mremap));
    allow(&f, SCMP_SYS(brk));
    allow(&f, SCMP_SYS(madvise));
    /* Threads (TBB, our encoder): clone only with CLONE_THREAD, so no new process; clone3's
     * flags live in memory a filter cannot read, so it fails and glibc falls back to clone. */
    struct scmp_arg_cmp thread = SCMP_A0(SCMP_CMP_MASKED_EQ, CLONE_THREAD, CLONE_THREAD);
    rule(&f, SCMP_ACT_ALLOW, SCMP_SYS(clone), 1, &thread);
    rule(&f, SCMP_ACT_ERRNO(ENOSYS), SCMP_SYS(clone3), 0, NULL);
    allow(&f, SCMP_SYS(futex));
    allow(&f, SCMP_SYS(set_robust_list));
    allow(&f, SCMP_SYS(rseq));
    allow(&f, SCMP_SYS(sched_yield));
    allow(&f, SCMP_SYS(sched_getaffinity));
    allow(&f, SCMP_SYS(gettid));
    allow(&f, SCMP_SYS(getpid));
    allow(&f, SCMP_SYS(nanosleep));
    allow(&f, SCMP_SYS(clock_nanosleep));
    allow(&f, SCMP_SYS(clock_gettime));
    allow(&f, SCMP_SYS(gettimeofday));
    /* Reading a limit (glibc's thread stacks), never setting one. */
    struct scmp_arg_cmp read_only = SCMP_A2(SCMP_CMP_EQ, 0, 0);
    rule(&f, SCMP_ACT_ALLOW, SCMP_SYS(prlimit64), 1, &read_only);
    allow(&f, SCMP_SYS(getrlimit));
    /* Signals: abort() and its own handlers; a signal only to itself. */
    allow(&f, SCMP_SYS(rt_sigprocmask));
    allow(&f, SCMP_SYS(rt_sigaction));
    allow(&f, SCMP_SYS(rt_sigreturn));
    allow(&f, SCMP_SYS(sigaltstack));
    allow(&f, SCMP_SYS(restart_syscall));
    struct scmp_arg_cmp own = SCMP_A0(SCMP_CMP_EQ, (scmp_datum_t)PID_STANDIN, 0);
    rule(&f, SCMP_ACT_ALLOW, SCMP_SYS(tgkill), 1, &own);
    allow(&f, SCMP_SYS(exit));
    allow(&f, SCMP_SYS(exit_group));
    rule(&f, SCMP_ACT_KILL_PROCESS, SCMP_SYS(reboot), 0, NULL);
    return f.rc;
}

/* The filter, compiled once per process by libseccomp (a few milliseconds, which every read
 * would pay in its child otherwise) into classic BPF, with PID_STANDIN for the pid. */
static struct {
    pthread_once_t once;
    struct sock_filter *insns;
    unsigned short len;
    int err;            /* a positive errno when it could not be compiled */
} g_filter = {PTHREAD_ONCE_INIT, NULL, 0, 0};

static void compile_filter(void)
{
    scmp_filter_ctx ctx = seccomp_init(SCMP_ACT_TRAP);
    int rc = ctx ? add_rules(ctx) : -ENOMEM;
    int p[2] = {-1, -1};
    if (rc == 0 && pipe2(p, O_CLOEXEC) != 0)
        rc = -errno;
    if (rc == 0)
        rc = seccomp_export_bpf(ctx, p[1]);
    if (p[1] >= 0)
        close(p[1]);
    if (ctx)
        seccomp_release(ctx);
    size_t have = 0;
    unsigned char buf[65536]; /* BPF_MAXINSNS (4096) instructions of 8 bytes fit a pipe */
    while (rc == 0) {
        ssize_t n = read(p[0], buf + have, sizeof buf - have);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0)
            rc = -errno;
        if (n <= 0)
            break;
        have += (size_t)n;
        if (have == sizeof buf)
            rc = -E2BIG;
    }
    if (p[0] >= 0)
        close(p[0]);
    if (rc == 0 && (have == 0 || have % sizeof(struct sock_filter)))
        rc = -EINVAL;
    if (rc == 0 && !(g_filter.insns = malloc(have)))
        rc = -ENOMEM;
    if (rc != 0) {
        g_filter.err = -rc;
        return;
    }
    memcpy(g_filter.insns, buf, have);
    g_filter.len = (unsigned short)(have / sizeof(struct sock_filter));
}

/* In the child: the compiled filter with its pid, on every thread. 0 or a negative errno. */
static int load_filter(pid_t self)
{
    if (!g_filter.insns)
        return g_filter.err ? -g_filter.err : -EINVAL;
    for (unsigned i = 0; i < g_filter.len; i++)
        if (g_filter.insns[i].k == PID_STANDIN)
            g_filter.insns[i].k = (uint32_t)self; /* the child's own copy of the page */
    struct sock_fprog prog = {g_filter.len, g_filter.insns};
    if (prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0)
        return -errno;
    if (syscall(SYS_seccomp, SECCOMP_SET_MODE_FILTER, SECCOMP_FILTER_FLAG_TSYNC, &prog) == 0)
        return 0;
    /* Before Linux 3.17 (no seccomp(2)): this thread, which is the only one yet. */
    if (errno == ENOSYS && prctl(PR_SET_SECCOMP, SECCOMP_MODE_FILTER, &prog, 0, 0) == 0)
        return 0;
    return -errno;
}
#endif

/* What the test hooks do instead of, or before, the read: SVO_OK to go on reading. */
static svo_status child_fault(int fault)
{
    static volatile uintptr_t nowhere = 0;
    switch (fault) {
    case SVO_VDB_FAULT_SYSCALL:
        (void)socket(AF_INET, SOCK_STREAM, 0);
        break;
    case SVO_VDB_FAULT_OPEN:
        (void)open("/etc/hostname", O_RDONLY);
        break;
    case SVO_VDB_FAULT_CRASH:
        *(volatile int *)nowhere = 1;
        break;
    case SVO_VDB_FAULT_SPIN_NO_XCPU:
        signal(SIGXCPU, SIG_IGN);
        /* fall through */
    case SVO_VDB_FAULT_SPIN:
        for (volatile uint64_t i = 0;; i++) {
        }
    case SVO_VDB_FAULT_SLEEP:
        for (;;) {
            struct timespec t = {1, 0};
            nanosleep(&t, NULL);
        }
    case SVO_VDB_FAULT_ALLOC:
        /* As a read that allocates until refused: the limit, then "out of memory". */
        for (;;) {
            size_t n = 16 * MIB;
            char *p = malloc(n);
            if (!p)
                return SVO_ERR_NOMEM;
            memset(p, 1, n);
        }
    default:
        break;
    }
    return SVO_OK;
}

/* The lying child (SVO_VDB_FAULT_REPLY): the input file's bytes as the reply page's fields
 * from seccomp up to magic, the rest as the result (svo_vdb_internal.h). */
static void child_lie(const job *j, reply *r)
{
    unsigned char *dst = (unsigned char *)&r->seccomp;
    size_t room = (size_t)((unsigned char *)&r->magic - dst);
    ssize_t n = pread(CHILD_IN, dst, room, 0);
    off_t at = n > 0 ? n : 0;
    char buf[1 << 16];
    for (;;) {
        ssize_t k = pread(CHILD_IN, buf, sizeof buf, at);
        if (k <= 0)
            break;
        if (write(CHILD_OUT, buf, (size_t)k) != k)
            break;
        at += k;
    }
    (void)j;
    r->magic = REPLY_MAGIC;
    close(CHILD_OUT);
    _exit(0);
}

static void child_write_all(int fd, const void *data, size_t n)
{
    const char *p = data;
    while (n > 0) {
        ssize_t w = write(fd, p, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return;
        p += w;
        n -= (size_t)w;
    }
}

/* The child's heap grows into 2 MiB pages: a fresh process spends most of an import in page
 * faults on OpenVDB's leaves (13,700 for a 256^3 file, docs/sandbox.md), and one reserve at
 * the heap's top, advised huge, takes them 2 MiB at a time. One arena, so that TBB's workers
 * allocate there too; blocks up to 32 MiB come from it. Untouched, the reserve costs
 * address space only. */
static void child_heap(size_t reserve)
{
    const size_t huge = 2 * MIB, block = 31 * MIB;
    if (reserve < huge || reserve > INT_MAX)
        return;
    mallopt(M_ARENA_MAX, 1);
    mallopt(M_MMAP_THRESHOLD, 32 * MIB);
    mallopt(M_TRIM_THRESHOLD, INT_MAX);
    mallopt(M_TOP_PAD, (int)reserve);
    /* Larger than any free chunk the caller left: it extends the top by itself plus the pad. */
    unsigned char *p = malloc(block);
    mallopt(M_TOP_PAD, 128 << 10);
    if (!p)
        return;
    uintptr_t lo = ((uintptr_t)p + huge - 1) & ~(uintptr_t)(huge - 1);
    free(p);
    uintptr_t hi = (uintptr_t)sbrk(0) & ~(uintptr_t)(huge - 1);
    /* Only if the block came from the heap's top (a sanitizer's allocator maps its own). */
    if (hi > lo && hi - lo <= reserve + block)
        madvise((void *)lo, hi - lo, MADV_HUGEPAGE);
}

/* Limits. No core file (it would be a file), no file growth, few descriptors; the address
 * space: what the child holds now, OpenVDB loaded, plus max_memory. Then its heap. */
static void child_limits(const job *j, reply *r)
{
    if (set_limit(RLIMIT_CORE, 0, 0) || set_limit(RLIMIT_FSIZE, 0, 0) ||
        set_limit(RLIMIT_NOFILE, CHILD_NOFILE, CHILD_NOFILE))
        child_setup_failed(r, "limits");
    uint64_t base = address_space_now();
    rlim_t as = j->max_memory > UINT64_MAX - base ? RLIM_INFINITY : (rlim_t)(base + j->max_memory);
    if (set_limit(RLIMIT_AS, as, as))
        child_setup_failed(r, "memory limit");
    if (set_limit(RLIMIT_CPU, j->cpu_seconds, j->cpu_seconds + 5))
        child_setup_failed(r, "CPU limit");
    /* Each malloc arena reserves 64 MiB of address space: a few keep the limit for data. */
    mallopt(M_ARENA_MAX, 2);
    /* The caller's free heap, shared with it since fork: reused here, each page would be
     * copied on first write; returned, it comes back as fresh zero pages, which are cheaper. */
    malloc_trim(0);
    child_heap(j->heap_reserve);
}

/* The seccomp filter, and what the reply says of it. */
static void child_filter(const job *j, reply *r)
{
    r->seccomp = 0;
    r->seccomp_errno = 0;
#ifdef SVO_HAVE_SECCOMP
    if (j->fault == SVO_VDB_FAULT_NO_SECCOMP) {
        r->seccomp_errno = EPERM; /* as the kernel says it */
    } else {
        int rc = load_filter(getpid());
        r->seccomp = rc == 0;
        r->seccomp_errno = rc < 0 ? -rc : 0;
        /* With the filter on, a forbidden call traps here; this names it to the parent. */
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_sigaction = child_sigsys;
        sa.sa_flags = SA_SIGINFO;
        if (rc == 0)
            sigaction(SIGSYS, &sa, NULL);
    }
#else
    (void)j;
#endif
}

/* The child's last word: the read's status and message, then the end of its result. */
__attribute__((noreturn)) static void child_answer(reply *r, svo_status st, const svo_error *e)
{
    r->status = (int32_t)st;
    memcpy(r->message, e->message, sizeof r->message);
    __atomic_store_n(&r->magic, REPLY_MAGIC, __ATOMIC_RELEASE);
    close(CHILD_OUT); /* the parent may start on the result while this process winds down */
    /* _exit: the caller's stdio buffers, copied by fork, must not be flushed twice. */
    _exit(0);
}

__attribute__((noreturn)) static void child_main(const job *j)
{
    reply *r = j->r;
    g_child_reply = r;
    r->bad_syscall = -1;
    r->seccomp = -1; /* the filter not reached yet */
    /* The caller's signal handlers (temp-file clean-up, ...) are not the child's. */
    for (int s = 1; s < NSIG; s++)
        if (s != SIGKILL && s != SIGSTOP)
            signal(s, SIG_DFL);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, NULL);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != j->parent)
        _exit(CHILD_EXIT_ORPHAN);

    /* Descriptors: 3 the input, 4 the result, 1 and 2 the parent's stderr pipe; no others. */
    int in = fcntl(j->in_fd, F_DUPFD, 10), out = fcntl(j->out_w, F_DUPFD, 10);
    int er = fcntl(j->err_w, F_DUPFD, 10);
    if (in < 0 || out < 0 || er < 0 || dup2(er, 2) < 0 || dup2(er, 1) < 0 || dup2(in, CHILD_IN) < 0 ||
        dup2(out, CHILD_OUT) < 0)
        child_setup_failed(r, "descriptors");
    close(0);
    close_from(CHILD_OUT + 1);

    /* OpenVDB itself, loaded here (or inherited, from a process's second read on:
     * parent_prepare); then what it and TBB read from files the first time (prepare). */
    const svo_vdb_module *m = NULL;
    svo_error e;
    memset(&e, 0, sizeof e);
    svo_status st = svo_vdb_module_load(j->module, &m, &e);
    if (st != SVO_OK)
        child_answer(r, st, &e);
    m->prepare(j->tbb);

    child_limits(j, r);
    child_filter(j, r);

    if (j->fault == SVO_VDB_FAULT_REPLY)
        child_lie(j, r);
    st = child_fault(j->fault);
    if (st != SVO_OK) {
        svo_error_set(&e, st, "%s: out of memory", j->path);
    } else if (j->kind == JOB_IMPORT) {
        svo_vdb_import_options o = *j->iopt;
        o.progress = child_progress;
        o.user = r;
        svo_volume vol;
        memset(&vol, 0, sizeof vol);
        st = m->import_fd(j->path, CHILD_IN, &o, &vol, &r->report, &e);
        if (st == SVO_OK)
            st = svo_volume_write_stream(CHILD_OUT, j->path, &vol, j->threads, &e);
    } else {
        svo_vdb_grid_info *grids = NULL;
        size_t n = 0;
        st = m->list_fd(j->path, CHILD_IN, &grids, &n, &e);
        if (st == SVO_OK) {
            child_write_all(CHILD_OUT, grids, n * sizeof *grids);
            r->count = n;
        }
    }
    child_answer(r, st, &e);
}

/* ---- the parent --------------------------------------------------------------------- */

static double now_seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static uint64_t default_max_memory(uint64_t file_size)
{
    uint64_t m = 2 * GIB + (file_size > (UINT64_MAX - 2 * GIB) / 64 ? UINT64_MAX - 2 * GIB : 64 * file_size);
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
    if (pages > 0 && page > 0 && (uint64_t)pages * (uint64_t)page < m)
        m = (uint64_t)pages * (uint64_t)page;
    return m;
}

static double default_seconds(uint64_t file_size)
{
    return 60.0 + (double)(file_size / (4 * MIB));
}

static const char *signal_name(int sig, char *buf, size_t size)
{
    const char *abbrev = sigabbrev_np(sig);
    if (abbrev)
        snprintf(buf, size, "SIG%s", abbrev);
    else
        snprintf(buf, size, "signal %d", sig);
    return buf;
}

/* The first line of the child's stderr that says something, printable, for a message. */
static void stderr_hint(const char *text, size_t n, char *out, size_t size)
{
    out[0] = 0;
    size_t i = 0;
    while (i < n) {
        size_t e = i;
        while (e < n && text[e] != '\n')
            e++;
        int letters = 0;
        for (size_t k = i; k < e; k++)
            letters += (text[k] >= 'a' && text[k] <= 'z') || (text[k] >= 'A' && text[k] <= 'Z');
        if (letters >= 3) {
            size_t o = 0;
            for (size_t k = i; k < e && o + 1 < size && o < 120; k++)
                out[o++] = text[k] >= 32 && text[k] < 127 ? text[k] : '?';
            while (o > 0 && out[o - 1] == ' ')
                o--;
            out[o] = 0;
            return;
        }
        i = e + 1;
    }
}

/* Makes a fixed char array the child filled safe to print: terminated, control bytes '?'. */
static void clean_string(char *s, size_t size)
{
    s[size - 1] = 0;
    for (size_t i = 0; s[i]; i++)
        if ((unsigned char)s[i] < 32 || s[i] == 127)
            s[i] = '?';
}

static svo_status sandbox_failed(svo_error *err, const char *path, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static svo_status sandbox_failed(svo_error *err, const char *path, const char *fmt, ...)
{
    char what[200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(what, sizeof what, fmt, ap);
    va_end(ap);
    return svo_error_set(err, SVO_ERR_FORMAT, "%s: OpenVDB could not read it: %s", path, what);
}

/* A child at work, and what it has sent so far. */
typedef struct child {
    pid_t pid;
    int pidfd;                /* -1 without pidfd_open (Linux < 5.3): then waitpid polling */
    int out_r, err_r;         /* the pipes' read ends, non-blocking */
    reply *page;              /* shared with the child */
    double deadline;          /* CLOCK_MONOTONIC seconds */
    double seconds;
    int reaped, status, killed, too_much, out_eof, err_eof;
    unsigned char *data;      /* the result pipe's bytes, after head bytes left free (mmap) */
    size_t head, len, cap, max;
    char said[4096];          /* the start of its stderr */
    size_t said_len;
    reply r;                  /* the page, copied once the result is complete */
} child;

/* More room for the result: a mapping of its own, 64 KiB of small pages first (a listing, a
 * small volume: one huge page would cost more than the few small ones it holds), then whole
 * 2 MiB pages advised for huge pages (a fault per 2 MiB), grown by mremap without a copy.
 * 0 when it cannot grow. */
static int grow_result(child *c)
{
    const size_t small = (size_t)64 << 10, huge = (size_t)2 << 20;
    size_t want = c->cap < small ? small : c->cap < huge ? huge : 2 * c->cap;
    if (want > c->head + c->max)
        want = c->head + c->max;
    void *g;
    if (c->cap >= huge) {
        g = mremap(c->data, c->cap, want, MREMAP_MAYMOVE);
        if (g != MAP_FAILED)
            svo_advise_huge(g, want);
    } else {
        g = mmap(NULL, want, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (g != MAP_FAILED && want >= huge)
            svo_advise_huge(g, want);
        if (g != MAP_FAILED && c->data) {
            memcpy(g, c->data, c->head + c->len);
            munmap(c->data, c->cap);
        }
    }
    if (g == MAP_FAILED)
        return 0;
    c->data = g;
    c->cap = want;
    return 1;
}

/* Reads what is there: the result into c->data (at most c->max bytes, else too_much), the
 * stderr into c->said (the rest is dropped). */
static void drain(child *c, int result)
{
    int fd = result ? c->out_r : c->err_r;
    for (;;) {
        char tmp[1 << 16];
        unsigned char *dst = (unsigned char *)tmp;
        size_t room = sizeof tmp;
        if (result) {
            if (c->head + c->len >= c->cap) {
                if (c->len >= c->max || !grow_result(c)) {
                    c->too_much = 1;
                    return;
                }
            }
            dst = c->data + c->head + c->len;
            room = c->cap - c->head - c->len;
        }
        ssize_t n = read(fd, dst, room);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            if (n == 0)
                *(result ? &c->out_eof : &c->err_eof) = 1;
            return; /* the end, or EAGAIN: nothing more for now */
        }
        if (result) {
            c->len += (size_t)n;
        } else if (c->said_len < sizeof c->said) {
            size_t k = (size_t)n < sizeof c->said - c->said_len ? (size_t)n : sizeof c->said - c->said_len;
            memcpy(c->said + c->said_len, tmp, k);
            c->said_len += k;
        }
    }
}

static void child_kill(child *c)
{
    kill(c->pid, SIGKILL);
    while (waitpid(c->pid, &c->status, 0) < 0 && errno == EINTR) {
    }
    c->reaped = 1;
}

/* Waits for the child and its pipes until want_result (the result complete: the result
 * pipe closed and the page marked) or its exit, within the deadline (then kills it). */
static void child_wait(child *c, int want_result, const sandbox *sb, double *last_progress)
{
    while (!c->reaped) {
        if (want_result && c->out_eof && c->page->magic == REPLY_MAGIC)
            return;
        double left = c->deadline - now_seconds();
        if (left <= 0 || c->too_much) {
            c->killed = !c->too_much;
            child_kill(c);
            return;
        }
        int ms = left > 3600 ? 3600000 : (int)(left * 1000.0) + 1;
        if (sb && sb->progress && ms > 100)
            ms = 100;
        struct pollfd p[3];
        nfds_t n = 0;
        int i_out = -1, i_err = -1;
        if (!c->out_eof) {
            p[n] = (struct pollfd){c->out_r, POLLIN, 0};
            i_out = (int)n++;
        }
        if (!c->err_eof) {
            p[n] = (struct pollfd){c->err_r, POLLIN, 0};
            i_err = (int)n++;
        }
        if (c->pidfd >= 0)
            p[n++] = (struct pollfd){c->pidfd, POLLIN, 0};
        else if (c->out_eof && c->err_eof && ms > 2)
            ms = 2; /* no pidfd: look at the child every few milliseconds */
        if (poll(p, n, ms) < 0 && errno != EINTR) {
            child_kill(c);
            return;
        }
        if (i_out >= 0 && (p[i_out].revents & (POLLIN | POLLHUP | POLLERR)))
            drain(c, 1);
        if (i_err >= 0 && (p[i_err].revents & (POLLIN | POLLHUP | POLLERR)))
            drain(c, 0);
        pid_t w = waitpid(c->pid, &c->status, WNOHANG);
        if (w == c->pid) {
            c->reaped = 1;
        } else if (w < 0 && errno != EINTR) {
            /* SIGCHLD ignored reaps the child itself: no status to go by. */
            c->status = -1;
            c->reaped = 1;
        }
        if (sb && sb->progress) {
            double f = c->page->progress;
            if (f == f && f > *last_progress && f <= 1.0) {
                *last_progress = f;
                sb->progress(0.95 * f, sb->user);
            }
        }
    }
    /* Everything a dead child wrote is in the pipes now. */
    if (!c->out_eof && !c->too_much)
        drain(c, 1);
    if (!c->err_eof)
        drain(c, 0);
}

static void child_release(child *c)
{
    if (c->out_r >= 0)
        close(c->out_r);
    if (c->err_r >= 0)
        close(c->err_r);
    if (c->pidfd >= 0)
        close(c->pidfd);
    if (c->page)
        munmap(c->page, sizeof *c->page);
    if (c->data)
        munmap(c->data, c->cap);
    c->out_r = c->err_r = c->pidfd = -1;
    c->page = NULL;
    c->data = NULL;
}

/* Children whose answer was complete when their read returned, still winding down (the
 * kernel unmapping what they used), which the caller need not wait for: each was sent
 * SIGKILL (it has nothing left to do, and no wall-clock limit watches it any more) and is
 * reaped without blocking by the next read, or waited for when the list is full. Only
 * through a pidfd, which names the process itself, never a pid that someone else's
 * waitpid(-1) could have freed for reuse. */
enum { PENDING_MAX = 16 };
static struct {
    pthread_mutex_t lock;
    int n;
    int pidfd[PENDING_MAX];
} g_pending = {PTHREAD_MUTEX_INITIALIZER, 0, {0}};

#ifndef P_PIDFD
#define P_PIDFD 3
#endif

/* 1 once the process behind pidfd is reaped (here, or already by someone else), 0 while it
 * still runs (block: waits for it). */
static int reap_pidfd(int pidfd, int block)
{
    siginfo_t si;
    memset(&si, 0, sizeof si);
    int r;
    do
        r = waitid((idtype_t)P_PIDFD, (id_t)pidfd, &si, WEXITED | (block ? 0 : WNOHANG));
    while (r < 0 && errno == EINTR);
    return r < 0 || si.si_pid != 0;
}

/* Reaps the listed children that are done. */
static void reap_pending(void)
{
    pthread_mutex_lock(&g_pending.lock);
    for (int i = 0; i < g_pending.n;) {
        if (reap_pidfd(g_pending.pidfd[i], 0)) {
            close(g_pending.pidfd[i]);
            g_pending.pidfd[i] = g_pending.pidfd[--g_pending.n];
        } else {
            i++;
        }
    }
    pthread_mutex_unlock(&g_pending.lock);
}

void svo_vdb_reap_children(void)
{
    pthread_mutex_lock(&g_pending.lock);
    while (g_pending.n > 0) {
        reap_pidfd(g_pending.pidfd[g_pending.n - 1], 1);
        close(g_pending.pidfd[--g_pending.n]);
    }
    pthread_mutex_unlock(&g_pending.lock);
}

/* Ends a child that is still running after its complete answer and lists it for reaping;
 * 0 when that cannot be done (no pidfd: the caller waits, as before). */
static int defer_child(child *c)
{
#ifdef SYS_pidfd_send_signal
    if (c->pidfd < 0 || (syscall(SYS_pidfd_send_signal, c->pidfd, SIGKILL, NULL, 0) != 0 && errno != ESRCH))
        return 0;
    pthread_mutex_lock(&g_pending.lock);
    if (g_pending.n == PENDING_MAX) {
        reap_pidfd(g_pending.pidfd[0], 1);
        close(g_pending.pidfd[0]);
        g_pending.pidfd[0] = g_pending.pidfd[--g_pending.n];
    }
    g_pending.pidfd[g_pending.n++] = c->pidfd;
    pthread_mutex_unlock(&g_pending.lock);
    c->pidfd = -1;
    c->reaped = 1;
    return 1;
#else
    (void)c;
    return 0;
#endif
}

/* The child's end, as one message: how it died, or what it failed to send. SVO_OK when it
 * exited 0 with its result complete. */
static svo_status child_verdict(child *c, const job *j, svo_error *err)
{
    const char *path = j->path;
    char sig[32], hint[128], line[200];
    stderr_hint(c->said, c->said_len, hint, sizeof hint);
    line[0] = 0;
    if (hint[0])
        snprintf(line, sizeof line, " (it said: %s)", hint);
    int status = c->status;
    /* A sanitizer's allocator (the fuzzing and --sanitize builds) reports running out
     * instead of failing the allocation, and exits. */
    const int out_of_memory = strstr(hint, "out of memory") || strstr(hint, "allocation-size-too-big") ||
                              strstr(hint, "requested allocation size");
    if (c->too_much)
        return sandbox_failed(err, path, "the sandbox sent back more than %llu MiB",
                              (unsigned long long)(c->max >> 20));
    if (c->killed)
        return sandbox_failed(err, path, "no result within %.0f s (wall-clock limit; the sandbox was killed)",
                              c->seconds);
    if (status == -1)
        return sandbox_failed(err, path, "lost the sandbox's exit status (is SIGCHLD ignored?)");
    const int died = !(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    if (out_of_memory && died)
        return sandbox_failed(err, path, "exceeded the memory limit of %llu MiB (--max-memory)%s",
                              (unsigned long long)(j->max_memory >> 20), line);
    /* A sanitizer's report ends in the filter (it reads /proc for symbols) or in exit(1):
     * what it found is the news. */
    if (died && (strstr(hint, "Sanitizer") || strstr(hint, "runtime error:")))
        return sandbox_failed(err, path, "a sanitizer stopped the sandbox%s", line);
    if (WIFSIGNALED(status)) {
        int s = WTERMSIG(status);
        int32_t nr = c->r.bad_syscall;
        if (s == SIGSYS) {
            char *name = NULL;
#ifdef SVO_HAVE_SECCOMP
            if (nr >= 0)
                name = seccomp_syscall_resolve_num_arch(SCMP_ARCH_NATIVE, nr);
#endif
            svo_status st;
            if (name)
                st = sandbox_failed(err, path, "killed by the seccomp filter (system call %s)", name);
            else if (nr >= 0)
                st = sandbox_failed(err, path, "killed by the seccomp filter (system call %d)", (int)nr);
            else
                st = sandbox_failed(err, path, "killed by the seccomp filter (a forbidden system call)");
            free(name);
            return st;
        }
        if (s == SIGXCPU)
            return sandbox_failed(err, path, "exceeded the CPU time limit of %llu s",
                                  (unsigned long long)j->cpu_seconds);
        if (s == SIGKILL)
            return sandbox_failed(err, path, "killed by SIGKILL in the sandbox (out of memory, or the "
                                             "CPU time limit of %llu s)",
                                  (unsigned long long)j->cpu_seconds);
        return sandbox_failed(err, path, "killed by %s in the sandbox%s", signal_name(s, sig, sizeof sig), line);
    }
    if (WIFEXITED(status) && WEXITSTATUS(status) == CHILD_EXIT_SETUP) {
        clean_string(c->r.setup, sizeof c->r.setup);
        return svo_error_set(err, SVO_ERR_IO, "%s: could not start the OpenVDB sandbox: %s", path, c->r.setup);
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        return sandbox_failed(err, path, "the sandbox exited with status %d%s", WEXITSTATUS(status), line);
    if (c->r.magic != REPLY_MAGIC)
        return sandbox_failed(err, path, "the sandbox exited without a result%s", line);
    if (!c->out_eof)
        return sandbox_failed(err, path, "the sandbox's result did not end");
    return SVO_OK;
}

/* Starts the job in a child (head: bytes to keep free before its result). */
/* A process's first sandboxed read leaves OpenVDB to its child: a tool that reads one file
 * never maps it. From the second on, the module is loaded and set up here, once, and every
 * later child inherits it ready: a fork of a larger process costs less than a child's own
 * load (docs/sandbox.md, "Fifth round": 12 against 60 ms a read). Loading runs no code
 * that reads the untrusted file. */
static void parent_prepare(const job *j)
{
    static int reads;
    if (__atomic_fetch_add(&reads, 1, __ATOMIC_RELAXED) == 0)
        return;
    const svo_vdb_module *m;
    svo_error e;
    if (svo_vdb_module_load(j->module, &m, &e) == SVO_OK)
        m->prepare(j->tbb); /* the child reports any failure: it loads and prepares again */
}

static svo_status child_start(child *c, job *j, const sandbox *sb, uint64_t file_size, size_t head,
                              svo_error *err)
{
    const char *path = j->path;
    memset(c, 0, sizeof *c);
    c->pid = -1;
    c->out_r = c->err_r = c->pidfd = -1;
    c->head = head;
    svo_error e;
    if (svo_vdb_module_find(j->module, sizeof j->module, &e) != SVO_OK)
        return svo_error_set(err, e.status, "%s: %s", path, e.message);
    parent_prepare(j);
    reply *r = mmap(NULL, sizeof *r, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (r == MAP_FAILED)
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: could not start the OpenVDB sandbox: %s", path,
                             strerror(errno));
    memset(r, 0, sizeof *r);
    c->page = r;
    int out_pipe[2] = {-1, -1}, err_pipe[2] = {-1, -1};
    if (pipe2(out_pipe, O_CLOEXEC) != 0 || pipe2(err_pipe, O_CLOEXEC) != 0) {
        svo_status s = svo_error_set(err, SVO_ERR_IO, "%s: could not start the OpenVDB sandbox: %s",
                                     path, strerror(errno));
        for (int i = 0; i < 2; i++) {
            if (out_pipe[i] >= 0)
                close(out_pipe[i]);
            if (err_pipe[i] >= 0)
                close(err_pipe[i]);
        }
        child_release(c);
        return s;
    }
    c->out_r = out_pipe[0];
    c->err_r = err_pipe[0];
    (void)fcntl(c->out_r, F_SETPIPE_SZ, 1 << 20); /* fewer wake-ups; a hint */
    fcntl(c->out_r, F_SETFL, O_NONBLOCK);
    fcntl(c->err_r, F_SETFL, O_NONBLOCK);

    c->seconds = sb->max_seconds > 0 ? sb->max_seconds : default_seconds(file_size);
    /* glibc counts CPUs by reading /sys, which the child may not: counted here, for both. */
    long cpus = sysconf(_SC_NPROCESSORS_ONLN);
    double cpu = c->seconds * (double)(cpus > 0 ? cpus : 1);
    j->threads = cpus < 1 ? 1 : cpus > 8 ? 8 : (int)cpus;
    j->cpu_seconds = cpu > 1e7 ? (rlim_t)1e7 : (rlim_t)(cpu + 1.0);
    /* A stricter limit of the caller's stays in the child (set_limit): the messages name it. */
    struct rlimit caller;
    if (getrlimit(RLIMIT_CPU, &caller) == 0 && caller.rlim_cur != RLIM_INFINITY && caller.rlim_cur < j->cpu_seconds)
        j->cpu_seconds = caller.rlim_cur;
    j->max_memory = sb->max_memory ? sb->max_memory : default_max_memory(file_size);
    /* A quarter of the memory limit at most, which leaves the rest to OpenVDB's big blocks. */
    uint64_t reserve = 64 * MIB + (file_size > GIB ? GIB : file_size) * 16;
    reserve = reserve > j->max_memory / 4 ? j->max_memory / 4 : reserve;
    j->heap_reserve = j->kind == JOB_IMPORT ? (size_t)reserve : 0;
    j->out_w = out_pipe[1];
    j->err_w = err_pipe[1];
    j->parent = getpid();
    j->r = r;
    /* The result is bounded by the child's memory: it holds the whole volume first. */
    c->max = j->max_memory > (uint64_t)SIZE_MAX / 4 ? SIZE_MAX / 4 : (size_t)j->max_memory + 4096;

#ifdef SVO_HAVE_SECCOMP
    pthread_once(&g_filter.once, compile_filter);
#endif
    reap_pending();
    c->deadline = now_seconds() + c->seconds;
    c->pid = fork();
    if (c->pid == 0)
        child_main(j);
    close(out_pipe[1]);
    close(err_pipe[1]);
    if (c->pid < 0) {
        svo_status s = svo_error_set(err, SVO_ERR_IO, "%s: could not start the OpenVDB sandbox: fork: %s",
                                     path, strerror(errno));
        child_release(c);
        return s;
    }
#ifdef SYS_pidfd_open
    c->pidfd = (int)syscall(SYS_pidfd_open, c->pid, 0);
#endif
    return SVO_OK;
}

/* Runs the job until its result is complete (the child may still be exiting: its teardown
 * overlaps the caller's checks; child_finish waits for it). On SVO_OK, c->r is the page. */
static svo_status child_collect(child *c, const job *j, const sandbox *sb, svo_error *err)
{
    double last = 0.0;
    child_wait(c, 1, sb, &last);
    memcpy(&c->r, c->page, sizeof c->r);
    if (!c->reaped && !c->too_much)
        return SVO_OK; /* exited or not, its answer is complete */
    svo_status st = child_verdict(c, j, err);
    if (st != SVO_OK)
        child_release(c);
    return st;
}

/* The end of a child whose answer is complete: if it has exited, SVO_OK only if it exited
 * 0 (a signal after its answer is still reported); if it is still winding down, it is not
 * waited for (defer_child). Releases everything. */
static svo_status child_finish(child *c, const job *j, svo_error *err)
{
    svo_status st = SVO_OK;
    if (!c->reaped) {
        pid_t w = waitpid(c->pid, &c->status, WNOHANG);
        int deferred = 0;
        if (w == c->pid) {
            c->reaped = 1;
            if (!c->err_eof)
                drain(c, 0);
        } else if (w != 0 || !(deferred = defer_child(c))) {
            double last = 0.0;
            child_wait(c, 0, NULL, &last);
        }
        if (!deferred) {
            c->r.bad_syscall = c->page->bad_syscall; /* it may have died after its answer */
            st = child_verdict(c, j, err);
        }
    }
    child_release(c);
    reap_pending();
    return st;
}

/* What the child said about seccomp, as the note callback hears it. */
static void seccomp_note(const sandbox *sb, const reply *r)
{
    if (!sb->note || r->seccomp != 0) /* on, or a child that ended before it */
        return;
    char m[200];
    if (r->seccomp_errno)
        snprintf(m, sizeof m, "OpenVDB reads run in a child process with memory and CPU limits but "
                              "without the seccomp filter: the kernel refused it (%s)",
                 strerror((int)r->seccomp_errno));
    else
        snprintf(m, sizeof m, "OpenVDB reads run in a child process with memory and CPU limits but "
                              "without the seccomp filter: this build has no libseccomp");
    sb->note(m, sb->user);
}

/* The child's own status and message for a read that failed, checked. */
static svo_status child_error(const char *path, const job *j, const reply *r, svo_error *err)
{
    int32_t s = r->status;
    if (s == SVO_ERR_NOMEM)
        return sandbox_failed(err, path, "exceeded the memory limit of %llu MiB (--max-memory)",
                              (unsigned long long)(j->max_memory >> 20));
    if (s <= SVO_OK || s > SVO_ERR_LIMIT)
        return sandbox_failed(err, path, "the sandbox reported status %d", (int)s);
    char m[sizeof r->message];
    memcpy(m, r->message, sizeof m);
    clean_string(m, sizeof m);
    size_t n = strlen(path);
    if (strncmp(m, path, n) == 0 && m[n] == ':')
        return svo_error_set(err, (svo_status)s, "%s", m);
    return svo_error_set(err, (svo_status)s, "%s: %s", path, m);
}

/* Opens the input for a read: the one open of the file, before any fork. */
static svo_status open_input(const char *path, int *fd, uint64_t *size, svo_error *err)
{
    /* O_NONBLOCK: a FIFO must not hang the open (it is refused below; files ignore it). */
    *fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (*fd < 0)
        return svo_error_set(err, SVO_ERR_IO, "%s: %s", path, strerror(errno));
    struct stat st;
    const char *why = NULL;
    if (fstat(*fd, &st) != 0)
        why = strerror(errno);
    else if (S_ISDIR(st.st_mode))
        why = strerror(EISDIR);
    else if (!S_ISREG(st.st_mode))
        why = "not a regular file"; /* a FIFO or device: the reader seeks */
    if (why) {
        svo_status s = svo_error_set(err, SVO_ERR_IO, "%s: %s", path, why);
        close(*fd);
        *fd = -1;
        return s;
    }
    *size = (uint64_t)st.st_size;
    return SVO_OK;
}

/* Starts the job's child (closing the input: the child has its own), collects its answer
 * and turns a failed read into its error; on SVO_OK the child's result is in c. */
static svo_status child_run(child *c, job *j, const sandbox *sb, uint64_t size, size_t head,
                            svo_error *err)
{
    svo_status st = child_start(c, j, sb, size, head, err);
    close(j->in_fd);
    if (st == SVO_OK)
        st = child_collect(c, j, sb, err);
    if (st != SVO_OK)
        return st;
    seccomp_note(sb, &c->r);
    if (c->r.status != SVO_OK) {
        st = child_error(j->path, j, &c->r, err);
        child_finish(c, j, NULL);
    }
    return st;
}

svo_status svo_vdb_import_faulted(const char *path, const svo_vdb_import_options *opt, int fault,
                                  svo_volume *out, svo_vdb_import_report *report,
                                  svo_error *err)
{
    if (!path || !out)
        return svo_error_set(err, SVO_ERR_ARG, "svo_vdb_import: path and out are required");
    svo_vdb_import_options defaults;
    memset(&defaults, 0, sizeof defaults);
    if (!opt)
        opt = &defaults;
    svo_vdb_import_report local;
    svo_vdb_import_report *rep = report ? report : &local;
    memset(rep, 0, sizeof *rep);
    memset(out, 0, sizeof *out);
    int fd;
    uint64_t size;
    svo_status st = open_input(path, &fd, &size, err);
    if (st != SVO_OK)
        return st;
    const svo_vdb_module *m;
    if (opt->no_sandbox) {
        st = svo_vdb_module_for(path, &m, err);
        if (st == SVO_OK)
            st = m->import_fd(path, fd, opt, out, rep, err);
        close(fd);
        return st;
    }
    sandbox sb = {opt->max_memory, opt->max_seconds, opt->note, opt->user, opt->progress};
    job j;
    memset(&j, 0, sizeof j);
    j.kind = JOB_IMPORT;
    j.path = path;
    j.iopt = opt;
    j.in_fd = fd;
    j.tbb = 1;
    j.fault = fault;
    child c;
    st = child_run(&c, &j, &sb, size, SVO_VOLUME_HEADER_SIZE, err);
    if (st != SVO_OK)
        return st;
    /* The records came first, then the header: that goes in front, into the room left for
     * it, and the whole is read as a .svol file. */
    if (c.len < SVO_VOLUME_HEADER_SIZE) {
        st = sandbox_failed(err, path, "the sandbox's result is %zu bytes, shorter than a .svol header", c.len);
        child_finish(&c, &j, NULL);
        return st;
    }
    memcpy(c.data, c.data + c.len, SVO_VOLUME_HEADER_SIZE);
    char name[4200];
    snprintf(name, sizeof name, "%s (the sandbox's result)", path);
    svo_volume vol;
    st = svo_volume_read_memory(c.data, c.len, name, NULL, &vol, NULL, err);
    if (st != SVO_OK) {
        if (err && st != SVO_ERR_NOMEM)
            err->status = st = SVO_ERR_FORMAT;
        child_finish(&c, &j, NULL);
        return st;
    }
    st = child_finish(&c, &j, err);
    if (st != SVO_OK) {
        svo_volume_free(&vol);
        return st;
    }
    /* The report only describes the read; its strings and flags are made safe to print. */
    *rep = c.r.report;
    clean_string(rep->grid, sizeof rep->grid);
    clean_string(rep->value_type, sizeof rep->value_type);
    clean_string(rep->grid_class, sizeof rep->grid_class);
    rep->saved_as_half = !!rep->saved_as_half;
    rep->level_set_converted = !!rep->level_set_converted;
    rep->used_svo_bounds = !!rep->used_svo_bounds;
    rep->sandboxed = 1;
    rep->seccomp = c.r.seccomp == 1;
    *out = vol;
    if (opt->progress)
        opt->progress(1.0, opt->user);
    return SVO_OK;
}

/* A listing's child, without TBB first: most files list from their metadata alone. One
 * that needs TBB (a grid read whole: a file without voxel counts, such as io::Stream
 * writes) is killed by the filter when TBB's first use opens libtbbmalloc; it is listed
 * again in a child with TBB set up, whose answer is final. Closes fd. */
static svo_status list_child(child *c, job *j, const sandbox *sb, int fd, uint64_t size, svo_error *err)
{
    int again = fcntl(fd, F_DUPFD_CLOEXEC, 0);
    j->in_fd = fd;
    j->tbb = again < 0;
    svo_status st = child_run(c, j, sb, size, 0, err);
    if (st != SVO_OK && !j->tbb && c->reaped && c->status != -1 && WIFSIGNALED(c->status) &&
        WTERMSIG(c->status) == SIGSYS) {
        j->in_fd = again;
        j->tbb = 1;
        again = -1;
        st = child_run(c, j, sb, size, 0, err);
    }
    if (again >= 0)
        close(again);
    return st;
}

svo_status svo_vdb_list_faulted(const char *path, const svo_vdb_list_options *opt, int fault,
                                svo_vdb_grid_info **grids, size_t *count, svo_error *err)
{
    if (!path || !grids || !count)
        return svo_error_set(err, SVO_ERR_ARG, "svo_vdb_list: path, grids and count are required");
    *grids = NULL;
    *count = 0;
    svo_vdb_list_options defaults;
    memset(&defaults, 0, sizeof defaults);
    if (!opt)
        opt = &defaults;
    int fd;
    uint64_t size;
    svo_status st = open_input(path, &fd, &size, err);
    if (st != SVO_OK)
        return st;
    const svo_vdb_module *m;
    if (opt->no_sandbox) {
        st = svo_vdb_module_for(path, &m, err);
        if (st == SVO_OK)
            st = m->list_fd(path, fd, grids, count, err);
        close(fd);
        return st;
    }
    sandbox sb = {opt->max_memory, opt->max_seconds, opt->note, opt->user, NULL};
    job j;
    memset(&j, 0, sizeof j);
    j.kind = JOB_LIST;
    j.path = path;
    j.fault = fault;
    child c;
    st = list_child(&c, &j, &sb, fd, size, err);
    if (st != SVO_OK)
        return st;
    const size_t one = sizeof(svo_vdb_grid_info);
    if (c.r.count > c.len / one || c.r.count * one != c.len) {
        st = sandbox_failed(err, path, "the sandbox's listing of %llu grids came as %zu bytes",
                            (unsigned long long)c.r.count, c.len);
        child_finish(&c, &j, NULL);
        return st;
    }
    size_t n = (size_t)c.r.count;
    svo_vdb_grid_info *list = calloc(n ? n : 1, one);
    if (!list) {
        child_finish(&c, &j, NULL);
        return svo_error_set(err, SVO_ERR_NOMEM, "%s: out of memory", path);
    }
    if (n)
        memcpy(list, c.data, n * one);
    st = child_finish(&c, &j, err);
    if (st != SVO_OK) {
        free(list);
        return st;
    }
    for (size_t i = 0; i < n; i++) {
        svo_vdb_grid_info *g = &list[i];
        clean_string(g->name, sizeof g->name);
        clean_string(g->value_type, sizeof g->value_type);
        clean_string(g->tree_type, sizeof g->tree_type);
        clean_string(g->grid_class, sizeof g->grid_class);
        g->importable = !!g->importable;
        g->saved_as_half = !!g->saved_as_half;
        g->linear = !!g->linear;
        if (g->active_voxels == 0)
            for (int a = 0; a < 3; a++)
                g->bbox_min[a] = g->bbox_max[a] = 0;
    }
    *grids = list;
    *count = n;
    return SVO_OK;
}

svo_status svo_vdb_import(const char *path, const svo_vdb_import_options *opt, svo_volume *out,
                          svo_vdb_import_report *report, svo_error *err)
{
    return svo_vdb_import_faulted(path, opt, SVO_VDB_FAULT_NONE, out, report, err);
}

svo_status svo_vdb_list_ex(const char *path, const svo_vdb_list_options *opt,
                           svo_vdb_grid_info **grids, size_t *count, svo_error *err)
{
    return svo_vdb_list_faulted(path, opt, SVO_VDB_FAULT_NONE, grids, count, err);
}

svo_status svo_vdb_list(const char *path, svo_vdb_grid_info **grids, size_t *count, svo_error *err)
{
    return svo_vdb_list_ex(path, NULL, grids, count, err);
}
