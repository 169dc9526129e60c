/* svo_vdb_module.h - inside the OpenVDB bridge: its C++ half is a module of its own
 * (libsvo_vdb_openvdb.so), loaded with dlopen the first time a .vdb file is read or written,
 * so that a program pays OpenVDB's start-up (tens of ms of symbol binding) only then, and a
 * process's first sandboxed read pays it in its child, which loads the module after fork
 * (svo_vdb_sandbox.c's parent_prepare: later reads load it in the parent, once).
 *
 *   const svo_vdb_module *m;
 *   if (svo_vdb_module_get(&m, &err) == SVO_OK)       // loads it once per process
 *       m->import_fd("in.vdb", fd, &opt, &vol, &rep, &err);
 *
 * Where it is looked for, first found wins: $SVO_VDB_MODULE (a path); beside the program,
 * at the install's own layout (bin/ -> <libdir>/svo/, which the build tree repeats); the
 * install's library folder; the dynamic loader's search path of the program (its run path,
 * which the SDK's link lines set, LD_LIBRARY_PATH, the system's folders). */
#ifndef SVO_VDB_MODULE_H
#define SVO_VDB_MODULE_H

#include "svo_vdb.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Changes whenever the table below does: a module of another build is refused. */
#define SVO_VDB_MODULE_ABI 1u
#define SVO_VDB_MODULE_ENTRY "svo_vdb_module_entry"
#define SVO_VDB_MODULE_FILE "libsvo_vdb_openvdb.so"

typedef struct svo_vdb_module {
    uint32_t abi;            /* SVO_VDB_MODULE_ABI */
    uint32_t table_size;     /* sizeof(svo_vdb_module) */
    /* The readers take a descriptor the caller opened; path only names the file in
     * messages, nothing reopens it (svo_vdb_import and svo_vdb_list_ex in process). */
    svo_status (*import_fd)(const char *path, int fd, const svo_vdb_import_options *opt,
                            svo_volume *out, svo_vdb_import_report *report, svo_error *err);
    svo_status (*list_fd)(const char *path, int fd, svo_vdb_grid_info **grids, size_t *count,
                          svo_error *err);
    svo_status (*export_volume)(const char *path, const svo_volume *vol,
                                const svo_vdb_export_options *opt, svo_error *err);
    /* What OpenVDB and TBB read from files the first time they run (log4cplus's set-up;
     * TBB loads libtbbmalloc and reads /proc and /sys for its first arena), done in a
     * sandboxed child before its filter goes on: openvdb::initialize, and with tbb an arena
     * of one thread, which starts no worker. A listing goes without TBB first (3-5 ms):
     * svo_vdb_list retries with it where the child needed it. 1 once done, 0 on failure. */
    int (*prepare)(int tbb);
    /* "10.0.1 (file format 224)" */
    const char *(*library_version)(void);
} svo_vdb_module;

typedef const svo_vdb_module *(*svo_vdb_module_entry_fn)(void);

/* The file the module would be loaded from, into path (size bytes), without loading it:
 * the parent names it before fork. Errors list the places looked in. */
svo_status svo_vdb_module_find(char *path, size_t size, svo_error *err);

/* Loads the module (the first call; later ones return the same table) from the file
 * svo_vdb_module_find names, or from file when it is not NULL. Thread-safe. */
svo_status svo_vdb_module_load(const char *file, const svo_vdb_module **out, svo_error *err);

/* svo_vdb_module_load(NULL, ...). */
svo_status svo_vdb_module_get(const svo_vdb_module **out, svo_error *err);

/* svo_vdb_module_get for a call on the file path: its error starts with path. */
svo_status svo_vdb_module_for(const char *path, const svo_vdb_module **out, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
