/* svo_vdb_internal.h - inside the OpenVDB bridge, not a public API: the sandbox's reply page
 * and its hooks for the tests and fuzz_vdb (svo_vdb_sandbox.c). The readers it runs, in its
 * child or in process with no_sandbox, are the OpenVDB module's (svo_vdb_module.h).
 *
 *   svo_vdb_import_faulted("in.vdb", &opt, SVO_VDB_FAULT_CRASH, &vol, &rep, &err);
 */
#ifndef SVO_VDB_INTERNAL_H
#define SVO_VDB_INTERNAL_H

#include "svo_vdb.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The page a sandboxed child answers through (MAP_SHARED, anonymous, mapped by the parent
 * before fork): the parent copies it once the child is done and trusts none of it. Next to
 * it the child sends its result through a pipe: for an import the .svol records and then
 * the 192-byte header (svo_volume_write_stream), for a listing count svo_vdb_grid_info.
 * A child with the fault SVO_VDB_FAULT_REPLY copies its input file's first
 * offsetof(magic) - offsetof(seccomp) bytes over the fields from seccomp on, sends the rest
 * of the file as its result and sets magic: the tests and fuzz_vdb forge replies that way. */
#define SVO_VDB_SANDBOX_MAGIC 0x56444253u /* "SBDV" */
typedef struct svo_vdb_sandbox_reply {
    volatile double progress;     /* the child's progress, read while it runs */
    volatile int32_t bad_syscall; /* set by the child's SIGSYS handler; -1: none */
    int32_t seccomp;              /* 1: the filter is on */
    int32_t seccomp_errno;        /* why not (0: this build has no libseccomp) */
    int32_t status;               /* svo_status of the read */
    char message[256];
    char setup[64];               /* what failed before the read began */
    svo_vdb_import_report report;
    uint64_t count;               /* listing: grids sent */
    volatile uint32_t magic;      /* SVO_VDB_SANDBOX_MAGIC, written last */
} svo_vdb_sandbox_reply;

/* What a test makes the sandboxed child do instead of reading (svo_vdb_import_faulted). */
enum {
    SVO_VDB_FAULT_NONE = 0,
    SVO_VDB_FAULT_SYSCALL,     /* call socket(): the filter kills it */
    SVO_VDB_FAULT_OPEN,        /* open a file by name: the filter kills it */
    SVO_VDB_FAULT_CRASH,       /* write through a null pointer: SIGSEGV */
    SVO_VDB_FAULT_SPIN,        /* loop on the CPU until a limit stops it */
    SVO_VDB_FAULT_SLEEP,       /* sleep until the wall-clock limit kills it */
    SVO_VDB_FAULT_ALLOC,       /* allocate and touch memory until the limit refuses it */
    SVO_VDB_FAULT_NO_SECCOMP,  /* behave as if the kernel refused the filter, then read */
    SVO_VDB_FAULT_REPLY,       /* send the input file's bytes back as its reply (a lying child) */
    SVO_VDB_FAULT_SPIN_NO_XCPU /* ignore SIGXCPU, then spin: the CPU limit's SIGKILL stops it */
};

/* svo_vdb_import and svo_vdb_list_ex with the child told to misbehave (fault:
 * SVO_VDB_FAULT_*; SVO_VDB_FAULT_NONE is the public call): the tests' and fuzz_vdb's hook. */
svo_status svo_vdb_import_faulted(const char *path, const svo_vdb_import_options *opt, int fault,
                                  svo_volume *out, svo_vdb_import_report *report,
                                  svo_error *err);
svo_status svo_vdb_list_faulted(const char *path, const svo_vdb_list_options *opt, int fault,
                                svo_vdb_grid_info **grids, size_t *count, svo_error *err);

/* A child whose answer was complete is not waited for: it winds down while the caller goes
 * on, and the next read reaps it. This waits for every such child (the tests read the
 * children's resource usage, which counts only reaped ones). */
void svo_vdb_reap_children(void);

#ifdef __cplusplus
}
#endif

#endif
