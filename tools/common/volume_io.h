/* volume_io.h - a volume in and out of any file the tools know, chosen by content (input)
 * or by extension (output). Shared by svo-gen (--import, -o) and svo-pack (its input).
 *
 *   svo_tool_input_options in = {0};        // grid "density", else the first float grid
 *   in.grid = "smoke";                        // .vdb only
 *   svo_volume vol = {0};
 *   char line[512];
 *   if (svo_tool_volume_read("in.vdb", &in, &vol, line, sizeof line, &err) != SVO_OK) ...
 *   // line: "vdb grid 'smoke' (float, class fog volume): 6124 active voxels; ..."
 *   svo_tool_input_report rep;                // the same read, with its counts for --json:
 *   svo_tool_volume_read_report("in.vdb", &in, &vol, &rep, NULL, 0, &err);
 *   svo_tool_input_report_json(stdout, &rep); // , "input_format": "vdb", "grid": {...}, ...
 *   if (svo_tool_volume_write("out.vdb", &vol, NULL, &err) != SVO_OK) ...
 *
 * Inputs: .svol (by magic), .svo (a packed octree, decoded back into its voxels: what a
 * lossy svo-pack kept), and OpenVDB files (by OpenVDB's magic, when the bridge is built).
 * Outputs: .svol, and .vdb when the bridge is built (extensions in any case). Every output
 * is written atomically. A --grid the file lacks is SVO_ERR_FORMAT, as the file's content.
 */
#ifndef SVO_TOOL_VOLUME_IO_H
#define SVO_TOOL_VOLUME_IO_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "svo_volume.h"

typedef enum svo_tool_input_kind {
    SVO_TOOL_INPUT_SVOL = 0,
    SVO_TOOL_INPUT_SVO,
    SVO_TOOL_INPUT_VDB
} svo_tool_input_kind;

typedef struct svo_tool_input_options {
    const char *grid;          /* .vdb: the grid to read; NULL: "density", else the first float */
    int level_set_to_fog;      /* .vdb: convert a level set with OpenVDB's sdfToFogVolume */
    int fix_nonfinite;         /* .vdb: NaN/Inf voxels become 0 (counted) instead of an error */
    int no_sandbox;            /* .vdb: read in this process (--no-sandbox) */
    uint64_t max_memory;       /* .vdb: the sandbox's memory limit (--max-memory); 0: default */
    const char *tool;          /* names the sandbox's note ("TOOL: note: ..."), said once per
                                * process; NULL: no note */
    svo_progress_fn progress;  /* optional, called from the calling thread */
    void *user;
} svo_tool_input_options;

/* 1 when this build reads and writes OpenVDB files. */
int svo_tool_volume_has_vdb(void);

/* The linked OpenVDB's version for --version ("10.0.1 (file format 224)"), NULL without
 * the bridge. */
const char *svo_tool_volume_vdb_version(void);

/* The kind of an input file, from its first bytes; a file with none of the magics gets the
 * kind its extension names in any case (.svol when none), whose reader then reports what
 * is wrong. SVO_ERR_IO with the system's reason when it cannot be read (missing, a
 * directory); SVO_ERR_FORMAT for a NanoVDB file, saying to convert it to .vdb. */
svo_status svo_tool_input_kind_of(const char *path, svo_tool_input_kind *kind, svo_error *err);

/* Reads any input into *out (which must hold no bricks). VDB options on a non-VDB input are
 * SVO_ERR_ARG ("--grid ... apply to .vdb inputs only"). describe (size may be 0) gets one
 * line about what was read, for the tool's report. opt may be NULL. */
svo_status svo_tool_volume_read(const char *path, const svo_tool_input_options *opt,
                                svo_volume *out, char *describe, size_t describe_size,
                                svo_error *err);

/* What an input read changed and where it came from, for the --json reports. Counts are 0
 * for inputs that cannot need them (.svol, .svo); the grid fields are set for .vdb only. */
typedef struct svo_tool_input_report {
    svo_tool_input_kind kind;
    uint64_t clamped_negative;  /* .vdb: active voxels < 0, clamped to 0 */
    uint64_t fixed_nonfinite;   /* .vdb: NaN/Inf voxels zeroed (--fix-nonfinite) */
    char grid[128];             /* .vdb: the grid read, its value type and class */
    char value_type[32];
    char grid_class[32];
    int saved_as_half;          /* .vdb: stored as 16-bit half floats */
    int level_set_converted;    /* .vdb: a level set went through --level-set-to-fog */
    uint64_t active_voxels;     /* .vdb: the grid's active voxels, tiles expanded */
    uint64_t active_tiles;      /* .vdb: active tiles among them */
    uint64_t zero_voxels;       /* .vdb: active voxels exactly 0 (empty, not stored) */
    int32_t bbox_min[3];        /* .vdb: the grid's active-voxel box, inclusive */
    int32_t bbox_max[3];
} svo_tool_input_report;

/* svo_tool_volume_read that also fills *report (NULL: none; zeroed first). */
svo_status svo_tool_volume_read_report(const char *path, const svo_tool_input_options *opt,
                                       svo_volume *out, svo_tool_input_report *report,
                                       char *describe, size_t describe_size, svo_error *err);

/* "svol", "svo", "vdb". */
const char *svo_tool_input_kind_name(svo_tool_input_kind kind);

/* The report as JSON members, for a tool's --json object (docs/json.md):
 * ", \"input_format\": \"vdb\", \"grid\": {...}, \"corrections\": {\"clamped_negative\": N,
 * \"fixed_nonfinite\": N}" (the grid object for .vdb inputs only). */
void svo_tool_input_report_json(FILE *f, const svo_tool_input_report *r);

/* 1 when path's extension names an output this build can write. */
int svo_tool_volume_can_write(const char *path);

/* "'.svol, .vdb'": the extensions svo_tool_volume_write accepts, for usage errors. */
const char *svo_tool_volume_outputs(void);

typedef struct svo_tool_output_options {
    double density_scale;      /* != 0: what the values were multiplied by, recorded in a .vdb
                                * (metadata svo_density_scale); a .svol has no place for it */
} svo_tool_output_options;

/* Writes vol by path's extension (.svol; .vdb: FloatGrid "density", fog volume); "-"
 * (stdout), a device or a FIFO gets a .svol. opt may be NULL. */
svo_status svo_tool_volume_write(const char *path, const svo_volume *vol,
                                 const svo_tool_output_options *opt, svo_error *err);

#endif
