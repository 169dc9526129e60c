/* svo_vdb_module.c - finds and loads the bridge's OpenVDB module (internal/svo_vdb_module.h).
 *
 * The one table is process-wide, as dlopen's own state is: loaded once, never unloaded
 * (OpenVDB registers its grid types and TBB keeps threads; neither survives a dlclose). A
 * failed load is not remembered, so a later call may succeed.
 */
#define _GNU_SOURCE
#include "svo_vdb_module.h"

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <link.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The build defines both (formats/vdb/CMakeLists.txt): the module's place relative to the
 * programs' folder, and its absolute place once installed. */
#ifndef SVO_VDB_MODULE_BESIDE
#define SVO_VDB_MODULE_BESIDE "../lib/svo"
#endif
#ifndef SVO_VDB_MODULE_INSTALLED
#define SVO_VDB_MODULE_INSTALLED "/usr/local/lib/svo"
#endif

static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;
static const svo_vdb_module *g_module;

/* The link map of the object this code was linked into (the program, or a shared library
 * that holds libsvo_vdb): where it lies, and the run path it searches. */
static struct link_map *own_object(void)
{
    Dl_info info;
    struct link_map *lm = NULL;
    if (!dladdr1((const void *)&svo_vdb_module_find, &info, (void **)&lm, RTLD_DL_LINKMAP))
        return NULL;
    return lm;
}

/* The folder of the object this code was linked into, into dir. */
static int own_folder(char *dir, size_t size)
{
    struct link_map *lm = own_object();
    char path[PATH_MAX];
    if (lm && lm->l_name && lm->l_name[0] == '/') {
        snprintf(path, sizeof path, "%s", lm->l_name);
    } else { /* the main program has no name in the map */
        ssize_t n = readlink("/proc/self/exe", path, sizeof path - 1);
        if (n <= 0)
            return 0;
        path[n] = 0;
    }
    char *slash = strrchr(path, '/');
    if (!slash)
        return 0;
    *slash = 0;
    return snprintf(dir, size, "%s", path) < (int)size;
}

static int readable(const char *path)
{
    return access(path, R_OK) == 0;
}

/* The module on the loader's search path for the object this code is in (its run path,
 * LD_LIBRARY_PATH, the system's folders), into path. Looked up here rather than left to
 * dlopen, whose search a sanitizer's interceptor makes its own (the run path is lost). */
static int on_search_path(char *path, size_t size)
{
    struct link_map *lm = own_object();
    if (!lm)
        return 0;
    Dl_serinfo head;
    if (dlinfo(lm, RTLD_DI_SERINFOSIZE, &head) != 0)
        return 0;
    Dl_serinfo *si = malloc(head.dls_size);
    int found = 0;
    if (si && dlinfo(lm, RTLD_DI_SERINFOSIZE, si) == 0 && dlinfo(lm, RTLD_DI_SERINFO, si) == 0)
        for (unsigned i = 0; i < si->dls_cnt && !found; i++)
            found = snprintf(path, size, "%s/%s", si->dls_serpath[i].dls_name, SVO_VDB_MODULE_FILE) < (int)size &&
                    readable(path);
    free(si);
    return found;
}

static svo_status copy_path(char *path, size_t size, const char *from, svo_error *err)
{
    if (snprintf(path, size, "%s", from) >= (int)size)
        return svo_error_set(err, SVO_ERR_ARG, "%s: the path is too long", from);
    return SVO_OK;
}

svo_status svo_vdb_module_find(char *path, size_t size, svo_error *err)
{
    const char *env = secure_getenv("SVO_VDB_MODULE");
    if (env && *env)
        return copy_path(path, size, env, err);
    char dir[PATH_MAX], beside[PATH_MAX + 64] = "";
    if (own_folder(dir, sizeof dir)) {
        snprintf(beside, sizeof beside, "%s/%s/%s", dir, SVO_VDB_MODULE_BESIDE, SVO_VDB_MODULE_FILE);
        if (readable(beside))
            return copy_path(path, size, beside, err);
    }
    const char *installed = SVO_VDB_MODULE_INSTALLED "/" SVO_VDB_MODULE_FILE;
    if (readable(installed))
        return copy_path(path, size, installed, err);
    char searched[PATH_MAX + 64];
    if (on_search_path(searched, sizeof searched))
        return copy_path(path, size, searched, err);
    /* Last, the bare name: dlopen's error then says it was found nowhere. */
    return copy_path(path, size, SVO_VDB_MODULE_FILE, err);
}

static svo_status load_locked(const char *file, svo_error *err)
{
    char found[PATH_MAX + 64];
    if (!file) {
        svo_status st = svo_vdb_module_find(found, sizeof found, err);
        if (st != SVO_OK)
            return st;
        file = found;
    }
    dlerror();
    /* RTLD_NOW: a module that does not fit the OpenVDB installed fails here, with its reason. */
    void *h = dlopen(file, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        const char *why = dlerror();
        /* dlerror names the file. */
        return svo_error_set(err, SVO_ERR_IO, "cannot load the OpenVDB module: %s; set SVO_VDB_MODULE to its path",
                             why ? why : file);
    }
    svo_vdb_module_entry_fn entry;
    *(void **)&entry = dlsym(h, SVO_VDB_MODULE_ENTRY);
    const svo_vdb_module *m = entry ? entry() : NULL;
    if (!m || m->abi != SVO_VDB_MODULE_ABI || m->table_size != sizeof *m) {
        dlclose(h);
        return svo_error_set(err, SVO_ERR_VERSION, "the OpenVDB module %s is not this build's (%s)", file,
                             m ? "another interface version" : "no " SVO_VDB_MODULE_ENTRY);
    }
    g_module = m;
    return SVO_OK;
}

svo_status svo_vdb_module_load(const char *file, const svo_vdb_module **out, svo_error *err)
{
    pthread_mutex_lock(&g_lock);
    svo_status st = g_module ? SVO_OK : load_locked(file, err);
    *out = g_module;
    pthread_mutex_unlock(&g_lock);
    return st;
}

svo_status svo_vdb_module_get(const svo_vdb_module **out, svo_error *err)
{
    return svo_vdb_module_load(NULL, out, err);
}

svo_status svo_vdb_module_for(const char *path, const svo_vdb_module **out, svo_error *err)
{
    svo_error e;
    if (svo_vdb_module_get(out, &e) != SVO_OK)
        return svo_error_set(err, e.status, "%s: %s", path, e.message);
    return SVO_OK;
}
