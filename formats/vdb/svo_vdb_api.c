/* svo_vdb_api.c - svo_vdb.h's calls that need no OpenVDB (the report line, the listing's
 * free, the file checks) and those that go to the OpenVDB module in this process (export,
 * the library's version). Reads are svo_vdb_sandbox.c's. */
#define _GNU_SOURCE
#include "svo_vdb.h"
#include "svo_vdb_module.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void svo_vdb_report_describe(const svo_vdb_import_report *r, char *buf, size_t size)
{
    if (!buf || size == 0)
        return;
    buf[0] = 0;
    if (!r)
        return;
    char tiles[64] = "";
    if (r->active_tiles)
        snprintf(tiles, sizeof tiles, " (%llu active tiles expanded)", (unsigned long long)r->active_tiles);
    snprintf(buf, size,
             "grid '%s' (%s%s, %s%s): %llu active voxels%s; %llu stored, %llu zero, %llu "
             "negative clamped to 0, %llu non-finite zeroed",
             r->grid, r->value_type, r->saved_as_half ? " saved as half" : "",
             r->level_set_converted ? "level set converted to fog" : "class ",
             r->level_set_converted ? "" : r->grid_class, (unsigned long long)r->active_voxels, tiles,
             (unsigned long long)r->stored_voxels, (unsigned long long)r->zero_voxels,
             (unsigned long long)r->clamped_negative, (unsigned long long)r->fixed_nonfinite);
}

svo_status svo_vdb_export(const char *path, const svo_volume *vol, const svo_vdb_export_options *opt,
                          svo_error *err)
{
    if (!path || !vol)
        return svo_error_set(err, SVO_ERR_ARG, "svo_vdb_export: path and vol are required");
    const svo_vdb_module *m;
    svo_status st = svo_vdb_module_for(path, &m, err);
    return st == SVO_OK ? m->export_volume(path, vol, opt, err) : st;
}

void svo_vdb_list_free(svo_vdb_grid_info *grids)
{
    free(grids);
}

int svo_vdb_is_vdb(const char *path)
{
    if (!path)
        return 0;
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0;
    unsigned char magic[8];
    size_t n = fread(magic, 1, sizeof magic, f);
    fclose(f);
    /* OpenVDB's header starts with the int64 0x56444220 (" BDV") in little-endian order. */
    static const unsigned char want[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
    return n == 8 && memcmp(magic, want, 8) == 0;
}

int svo_vdb_has_extension(const char *path)
{
    if (!path)
        return 0;
    size_t n = strlen(path);
    if (n < 4)
        return 0;
    const char *e = path + n - 4;
    return e[0] == '.' && (e[1] | 0x20) == 'v' && (e[2] | 0x20) == 'd' && (e[3] | 0x20) == 'b';
}

static pthread_mutex_t g_version_lock = PTHREAD_MUTEX_INITIALIZER;
static char g_version[320];

const char *svo_vdb_library_version(void)
{
    const svo_vdb_module *m;
    svo_error e;
    if (svo_vdb_module_get(&m, &e) == SVO_OK)
        return m->library_version();
    pthread_mutex_lock(&g_version_lock);
    snprintf(g_version, sizeof g_version, "unavailable: %s", e.message);
    pthread_mutex_unlock(&g_version_lock);
    return g_version;
}
