/* svo_vdb.h - the OpenVDB bridge: .vdb files to and from svo_volume, and grid listings.
 *
 *   svo_volume vol = {0};
 *   svo_vdb_import_options opt = {0};            // grid "density", else the first float grid
 *   opt.grid = "smoke";                          // optional: pick a grid by name
 *   svo_vdb_import_report rep;
 *   if (svo_vdb_import("in.vdb", &opt, &vol, &rep, &err) != SVO_OK)
 *       fprintf(stderr, "%s\n", err.message);    // "in.vdb: grid 'vel' is vec3s, ..."
 *   char line[512];
 *   svo_vdb_report_describe(&rep, line, sizeof line);  // one line for the tool's report
 *   svo_vdb_export("out.vdb", &vol, NULL, &err);  // FloatGrid "density", atomic
 *
 *   svo_vdb_grid_info *grids; size_t n;
 *   svo_vdb_list("in.vdb", &grids, &n, &err);     // for svo-info (svo_vdb_list_ex: options)
 *   svo_vdb_list_free(grids);
 *
 * Untrusted files: every read (import, listing) runs in a child process by default, the
 * sandbox of svo_vdb_sandbox.c: forked with the file already open, under limits on address
 * space (max_memory), CPU time and wall-clock time (max_seconds), no file creation and few
 * descriptors, and a seccomp filter that lets it read that file, manage memory, run threads,
 * write its result and exit; any other system call kills it. It sends the volume back in
 * the .svol layout, which this process checks as it checks a .svol file from disk. A crash,
 * limit or timeout in the child is one SVO_ERR_FORMAT error naming the file
 * ("x.vdb: OpenVDB could not read it: killed by SIGSEGV in the sandbox"). no_sandbox = 1
 * reads in the calling process, as before (for debugging: a hostile file can then corrupt
 * it). Export (our own data) always runs in process. Being a fork, a read needs SIGCHLD
 * not ignored (the child's exit status tells a crash) and may stall, until its wall-clock
 * limit, when another thread of the caller holds an OpenVDB lock at that moment.
 *
 * The library is C. OpenVDB (C++, version 10) lives in a module of its own,
 * libsvo_vdb_openvdb.so in <libdir>/svo, loaded with dlopen the first time a .vdb is read
 * or written: a process's first sandboxed read loads it in its child only (a tool that
 * reads one file never maps OpenVDB); from the second on it is loaded once in the caller,
 * whose children then inherit it. It is found beside the program (bin/ -> <libdir>/svo), at the install's path, or
 * through the program's run path (which svo-vdb.pc and svo::svo_vdb set);
 * SVO_VDB_MODULE=PATH names another. Where it cannot be loaded, each call that needs it
 * fails with "in.vdb: cannot load the OpenVDB module: ...". No exception ever leaves it.
 *
 * Placement: a grid's voxel with index coordinate c has its centre at world = A*c + t,
 * exactly OpenVDB's convention, so the imported volume gets index_min = the minimum of the
 * grid's active-voxel bounding box, dims = that box's size, and index_to_world = the rows
 * of [A|t] from the grid's linear transform. Export writes the same back. Volume bricks
 * are aligned to index_min, not to OpenVDB's multiples of 8.
 *
 * Values: inactive voxels are empty (the background must be 0); active voxels <= 0 are
 * empty (negative ones are clamped to 0 and counted); NaN/Inf is an error naming the
 * voxel, or zeroed and counted with fix_nonfinite. Float grids (also those saved as half)
 * and double grids are read; other value types are refused by name.
 */
#ifndef SVO_VDB_H
#define SVO_VDB_H

#include "svo_common.h"
#include "svo_volume.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Told about a read that ran with less isolation than asked for (the kernel refused the
 * seccomp filter: the child and its limits still apply), once per call; the message is one
 * line without the file name. */
typedef void (*svo_vdb_note_fn)(const char *message, void *user);

typedef struct svo_vdb_import_options {
    const char *grid;          /* NULL: "density" if present, else the first float/double grid
                                * in OpenVDB's (and vdb_print's) order: sorted by name */
    int level_set_to_fog;      /* 1: convert a level set with openvdb::tools::sdfToFogVolume */
    int fix_nonfinite;         /* 1: NaN/Inf voxels become 0 (counted) instead of an error */
    uint64_t max_voxels;       /* 0: 1<<30; refuse grids with more active voxels (tiles count
                                * expanded) than this, before allocating anything */
    svo_progress_fn progress;  /* optional; called from the calling thread */
    void *user;                /* for progress and note */
    int no_sandbox;            /* 1: read in this process (debugging; gives up the protection) */
    uint64_t max_memory;       /* bytes of address space (RLIMIT_AS) the child may take
                                * beyond what it inherits; 0: 2 GiB + 64 x the file's size,
                                * at most the physical memory */
    double max_seconds;        /* wall-clock limit on the child; 0: 60 s + 1 s per 4 MiB of
                                * file. Its CPU-time limit is this times the online CPUs. */
    svo_vdb_note_fn note;      /* optional, see svo_vdb_note_fn */
} svo_vdb_import_options;

typedef struct svo_vdb_import_report {
    char grid[128];            /* name of the grid imported */
    char value_type[32];       /* "float" or "double" */
    char grid_class[32];       /* "fog volume", "level set", "unknown", ... (as in the file) */
    int saved_as_half;         /* the file stores this float grid as 16-bit half floats */
    int level_set_converted;   /* a level set went through sdfToFogVolume */
    int used_svo_bounds;       /* bounds came from svo_index_min/max metadata (our export) */
    size_t grid_count;         /* grids in the file */
    uint64_t active_voxels;    /* active voxels of the grid, tiles expanded */
    uint64_t active_tiles;     /* active tiles among them (each expanded into voxels) */
    uint64_t stored_voxels;    /* voxels > 0 in the volume */
    uint64_t zero_voxels;      /* active voxels that are exactly 0 (empty) */
    uint64_t clamped_negative; /* active voxels < 0, clamped to 0 */
    uint64_t fixed_nonfinite;  /* NaN/Inf voxels zeroed (fix_nonfinite) */
    int32_t bbox_min[3];       /* active-voxel bounding box of the grid, inclusive */
    int32_t bbox_max[3];
    int sandboxed;             /* 1: read in the sandboxed child */
    int seccomp;               /* 1: ... under its seccomp filter (0: the kernel refused it) */
} svo_vdb_import_report;

/* Reads one grid of a .vdb file into *out (which must not hold bricks; on failure it is left
 * zeroed). opt and report may be NULL. Errors start with the file name and name the grid:
 * "a.vdb: grid 'vel' is vec3s; usable grids: density (float), heat (float)". */
svo_status svo_vdb_import(const char *path, const svo_vdb_import_options *opt, svo_volume *out,
                          svo_vdb_import_report *report, svo_error *err);

/* One line about an import for a tool's report, e.g.
 * "grid 'density' (float, class fog volume): 6124 active voxels; 6124 stored, 0 zero, ...". */
void svo_vdb_report_describe(const svo_vdb_import_report *r, char *buf, size_t size);

typedef struct svo_vdb_export_options {
    const char *grid;          /* NULL: "density" */
    int save_as_half;          /* 1: store values as 16-bit half floats (lossy) */
    double density_scale;      /* != 0: recorded as the grid's double metadata
                                * svo_density_scale, what the values were multiplied by
                                * (svo-gen --export-scale, --normalize) */
} svo_vdb_export_options;

/* Writes vol as a FloatGrid (class fog volume, background 0, empty voxels inactive) with the
 * volume's transform, OpenVDB's default compression, atomically (temp file + rename). The
 * grid also carries Vec3i metadata svo_index_min/svo_index_max (the volume's bounds), which
 * import uses so that dims survive a round trip even when edge voxels are empty. opt may be
 * NULL. */
svo_status svo_vdb_export(const char *path, const svo_volume *vol,
                          const svo_vdb_export_options *opt, svo_error *err);

typedef struct svo_vdb_grid_info {
    char name[128];
    char value_type[32];       /* "float", "double", "vec3s", "int32", "bool", ... */
    char tree_type[64];        /* "Tree_float_5_4_3" */
    char grid_class[32];       /* "fog volume", "level set", "staggered", "unknown" */
    int importable;            /* float or double value type */
    int saved_as_half;
    int linear;                /* the transform is linear (a frustum is not) */
    uint64_t active_voxels;    /* tiles expanded */
    int32_t bbox_min[3];       /* inclusive; all 0 when active_voxels is 0 */
    int32_t bbox_max[3];
    double voxel_size[3];
} svo_vdb_grid_info;

/* The sandbox's settings for a listing, as in svo_vdb_import_options; zero: defaults. */
typedef struct svo_vdb_list_options {
    int no_sandbox;
    uint64_t max_memory;
    double max_seconds;
    svo_vdb_note_fn note;
    void *user;
} svo_vdb_list_options;

/* Lists the grids of a .vdb file (sorted by name, as OpenVDB and vdb_print list them) from
 * the metadata OpenVDB writes (file_voxel_count, file_bbox_min/max), loading a grid only
 * when a file lacks it. Allocates *grids (free with svo_vdb_list_free); *count may be 0.
 * svo_vdb_list is svo_vdb_list_ex with the default options (sandboxed). */
svo_status svo_vdb_list_ex(const char *path, const svo_vdb_list_options *opt,
                           svo_vdb_grid_info **grids, size_t *count, svo_error *err);
svo_status svo_vdb_list(const char *path, svo_vdb_grid_info **grids, size_t *count,
                        svo_error *err);
void svo_vdb_list_free(svo_vdb_grid_info *grids);

/* 1 when the file starts with OpenVDB's magic number, 0 otherwise (also when unreadable). */
int svo_vdb_is_vdb(const char *path);

/* 1 when path ends in ".vdb" (any case): for choosing the output format by name. */
int svo_vdb_has_extension(const char *path);

/* "10.0.1 (file format 224)": the module's OpenVDB, for --version and reports (loading the
 * module); "unavailable: why" when it cannot be loaded. */
const char *svo_vdb_library_version(void);

#ifdef __cplusplus
}
#endif

#endif
