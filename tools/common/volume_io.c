/* volume_io.c - see volume_io.h. */
#include "volume_io.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

#include "svo_packed.h"
#include "tool_util.h"
#ifdef SVO_HAVE_VDB
#include "svo_vdb.h"
#endif

int svo_tool_volume_has_vdb(void)
{
#ifdef SVO_HAVE_VDB
    return 1;
#else
    return 0;
#endif
}

const char *svo_tool_volume_vdb_version(void)
{
#ifdef SVO_HAVE_VDB
    return svo_vdb_library_version();
#else
    return NULL;
#endif
}

svo_status svo_tool_input_kind_of(const char *path, svo_tool_input_kind *kind, svo_error *err)
{
    svo_tool_file_kind k;
    svo_status st = svo_tool_file_kind_of(path, &k, err);
    if (st != SVO_OK)
        return st;
    switch (k) {
    case SVO_TOOL_FILE_SVOL: *kind = SVO_TOOL_INPUT_SVOL; break;
    case SVO_TOOL_FILE_SVO: *kind = SVO_TOOL_INPUT_SVO; break;
    case SVO_TOOL_FILE_VDB:
        if (!svo_tool_volume_has_vdb())
            return svo_error_set(err, SVO_ERR_FORMAT,
                                 "%s: an OpenVDB file, but this build has no OpenVDB bridge "
                                 "(configure with -DSVO_WITH_VDB=ON)",
                                 path);
        *kind = SVO_TOOL_INPUT_VDB;
        break;
    case SVO_TOOL_FILE_NANOVDB: return svo_tool_nanovdb_error(path, NULL, err);
    default:
        /* No known magic: the reader the extension names says what is wrong ("bad magic",
         * a truncated header, OpenVDB's own reason), and .svol's reader does for the rest. */
        if (svo_tool_has_extension(path, ".svo"))
            *kind = SVO_TOOL_INPUT_SVO;
        else if (svo_tool_has_extension(path, ".vdb") && svo_tool_volume_has_vdb())
            *kind = SVO_TOOL_INPUT_VDB;
        else
            *kind = SVO_TOOL_INPUT_SVOL;
        break;
    }
    return SVO_OK;
}

#ifdef SVO_HAVE_VDB
/* The bridge has one user pointer for progress and note: both get the tool's options. */
static void vdb_progress(double fraction, void *opt)
{
    const svo_tool_input_options *o = opt;
    o->progress(fraction, o->user);
}

static void vdb_note(const char *message, void *opt)
{
    svo_tool_note_once(((const svo_tool_input_options *)opt)->tool, message);
}
#endif

/* Cheap on purpose (no pass over the values): svo-pack reads 512^3 volumes through here. */
static void describe_volume(const char *what, const svo_volume *v, char *buf, size_t size)
{
    snprintf(buf, size, "%s: %d x %d x %d, %zu bricks", what, v->dims[0], v->dims[1],
             v->dims[2], v->brick_count);
}

svo_status svo_tool_volume_read(const char *path, const svo_tool_input_options *opt,
                                svo_volume *out, char *describe, size_t describe_size,
                                svo_error *err)
{
    return svo_tool_volume_read_report(path, opt, out, NULL, describe, describe_size, err);
}

const char *svo_tool_input_kind_name(svo_tool_input_kind kind)
{
    switch (kind) {
    case SVO_TOOL_INPUT_SVO: return "svo";
    case SVO_TOOL_INPUT_VDB: return "vdb";
    default: return "svol";
    }
}

void svo_tool_input_report_json(FILE *f, const svo_tool_input_report *r)
{
    fprintf(f, ", \"input_format\": \"%s\"", svo_tool_input_kind_name(r->kind));
    if (r->kind == SVO_TOOL_INPUT_VDB) {
        fprintf(f, ", \"grid\": {\"name\": ");
        svo_tool_json_string(f, r->grid);
        fprintf(f, ", \"value_type\": ");
        svo_tool_json_string(f, r->value_type);
        fprintf(f, ", \"grid_class\": ");
        svo_tool_json_string(f, r->grid_class);
        fprintf(f,
                ", \"saved_as_half\": %s, \"level_set_converted\": %s, \"active_voxels\": %llu, "
                "\"active_tiles\": %llu, \"zero_voxels\": %llu, \"bbox_min\": [%d, %d, %d], "
                "\"bbox_max\": [%d, %d, %d]}",
                r->saved_as_half ? "true" : "false", r->level_set_converted ? "true" : "false",
                (unsigned long long)r->active_voxels, (unsigned long long)r->active_tiles,
                (unsigned long long)r->zero_voxels, (int)r->bbox_min[0], (int)r->bbox_min[1],
                (int)r->bbox_min[2], (int)r->bbox_max[0], (int)r->bbox_max[1], (int)r->bbox_max[2]);
    }
    fprintf(f, ", \"corrections\": {\"clamped_negative\": %llu, \"fixed_nonfinite\": %llu}",
            (unsigned long long)r->clamped_negative, (unsigned long long)r->fixed_nonfinite);
}

svo_status svo_tool_volume_read_report(const char *path, const svo_tool_input_options *opt,
                                       svo_volume *out, svo_tool_input_report *report,
                                       char *describe, size_t describe_size, svo_error *err)
{
    svo_tool_input_options none = {0};
    if (!opt)
        opt = &none;
    if (describe && describe_size)
        describe[0] = 0;
    if (report)
        memset(report, 0, sizeof *report);
    svo_tool_input_kind kind = SVO_TOOL_INPUT_SVOL;
    svo_status st = svo_tool_input_kind_of(path, &kind, err);
    if (st != SVO_OK)
        return st;
    if (report)
        report->kind = kind;
    if (kind != SVO_TOOL_INPUT_VDB && (opt->grid || opt->level_set_to_fog || opt->fix_nonfinite))
        return svo_error_set(err, SVO_ERR_ARG,
                             "%s: --grid, --level-set-to-fog and --fix-nonfinite apply to .vdb "
                             "inputs only",
                             path);
    svo_read_options ropt = {0};
    ropt.progress = opt->progress;
    ropt.user = opt->user;
    if (kind == SVO_TOOL_INPUT_SVOL) {
        st = svo_volume_read(path, &ropt, out, NULL, err);
        if (st == SVO_OK && describe && describe_size)
            describe_volume("svol", out, describe, describe_size);
        return st;
    }
    if (kind == SVO_TOOL_INPUT_SVO) {
        svo_packed p = {0};
        st = svo_packed_read(path, &ropt, &p, NULL, err);
        if (st != SVO_OK)
            return st;
        st = svo_packed_to_volume(&p, out, err);
        if (st == SVO_OK && describe && describe_size) {
            char what[96];
            snprintf(what, sizeof what, "svo (depth %u, %zu ints) decoded", p.depth, p.int_count);
            describe_volume(what, out, describe, describe_size);
        } else if (st != SVO_OK && err && !strstr(err->message, path)) {
            char m[sizeof err->message];
            memcpy(m, err->message, sizeof m);
            svo_error_set(err, st, "%s: %s", path, m);
        }
        svo_packed_free(&p);
        return st;
    }
#ifdef SVO_HAVE_VDB
    svo_vdb_import_options vopt = {0};
    vopt.grid = opt->grid;
    vopt.level_set_to_fog = opt->level_set_to_fog;
    vopt.fix_nonfinite = opt->fix_nonfinite;
    vopt.no_sandbox = opt->no_sandbox;
    vopt.max_memory = opt->max_memory;
    vopt.note = opt->tool ? vdb_note : NULL;
    vopt.progress = opt->progress ? vdb_progress : NULL;
    vopt.user = (void *)opt;
    svo_vdb_import_report rep;
    st = svo_vdb_import(path, &vopt, out, &rep, err);
    /* The bridge's SVO_ERR_ARG here is a --grid the file lacks ("no grid named 'densty';
     * grids: ..."): the file's content, like a grid of the wrong type, not a bad option. */
    if (st == SVO_ERR_ARG)
        st = SVO_ERR_FORMAT;
    if (err && st != SVO_OK)
        err->status = st;
    if (st == SVO_OK && describe && describe_size > 4) {
        memcpy(describe, "vdb ", 4);
        svo_vdb_report_describe(&rep, describe + 4, describe_size - 4);
    }
    if (st == SVO_OK && report) {
        report->clamped_negative = rep.clamped_negative;
        report->fixed_nonfinite = rep.fixed_nonfinite;
        snprintf(report->grid, sizeof report->grid, "%s", rep.grid);
        snprintf(report->value_type, sizeof report->value_type, "%s", rep.value_type);
        snprintf(report->grid_class, sizeof report->grid_class, "%s", rep.grid_class);
        report->saved_as_half = rep.saved_as_half;
        report->level_set_converted = rep.level_set_converted;
        report->active_voxels = rep.active_voxels;
        report->active_tiles = rep.active_tiles;
        report->zero_voxels = rep.zero_voxels;
        memcpy(report->bbox_min, rep.bbox_min, sizeof report->bbox_min);
        memcpy(report->bbox_max, rep.bbox_max, sizeof report->bbox_max);
    }
    return st;
#else
    return svo_error_set(err, SVO_ERR_FORMAT, "%s: no OpenVDB bridge in this build", path);
#endif
}

static svo_status write_svol(const char *path, const svo_volume *v,
                             const svo_tool_output_options *opt, svo_error *err)
{
    (void)opt;
    return svo_volume_write(path, v, NULL, err);
}

#ifdef SVO_HAVE_VDB
static svo_status write_vdb(const char *path, const svo_volume *v,
                            const svo_tool_output_options *opt, svo_error *err)
{
    svo_vdb_export_options vopt = {0};
    vopt.density_scale = opt->density_scale;
    return svo_vdb_export(path, v, &vopt, err);
}
#endif

/* One row per output format. */
static const struct {
    const char *extension;
    svo_status (*write)(const char *path, const svo_volume *v, const svo_tool_output_options *opt,
                        svo_error *err);
} writers[] = {
    {".svol", write_svol},
#ifdef SVO_HAVE_VDB
    {".vdb", write_vdb},
#endif
};

static int writer_index(const char *path)
{
    const char *ext = svo_tool_extension(path);
    for (size_t i = 0; i < sizeof writers / sizeof writers[0]; i++)
        if (strcasecmp(ext, writers[i].extension) == 0)
            return (int)i;
    /* An output not named for a format (-, a device, a FIFO) gets a .svol stream. */
    return svo_tool_output_unnamed(path, 1) ? 0 : -1;
}

int svo_tool_volume_can_write(const char *path) { return writer_index(path) >= 0; }

const char *svo_tool_volume_outputs(void)
{
#ifdef SVO_HAVE_VDB
    return ".svol, .vdb; or -, a device or a FIFO for a .svol";
#else
    return ".svol (.vdb needs the OpenVDB bridge: -DSVO_WITH_VDB=ON)";
#endif
}

svo_status svo_tool_volume_write(const char *path, const svo_volume *vol,
                                 const svo_tool_output_options *opt, svo_error *err)
{
    static const svo_tool_output_options none = {0};
    int i = writer_index(path);
    if (i < 0)
        return svo_error_set(err, SVO_ERR_ARG, "%s: unsupported extension (supported: %s)", path,
                             svo_tool_volume_outputs());
    return writers[i].write(path, vol, opt ? opt : &none, err);
}
