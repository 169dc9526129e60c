/* tool_util.h - what every tool's main.c shares: strict option parsing, timing, memory.
 *
 *   long res;
 *   if (!svo_tool_parse_long("svo-gen", "--res", optarg, 1, 65536, &res)) return SVO_EXIT_USAGE;
 *
 * Parsers print one line to stderr naming the tool, the option and what is allowed,
 * ("svo-gen: --res: 'abc' is not an integer (allowed: 1..65536)") and return 0 on failure.
 *
 *   svo_tool_file_kind kind;                 // by magic, with the OS's reason on failure
 *   if (svo_tool_file_kind_of(path, &kind, &err) != SVO_OK) ... // "x: Is a directory"
 */
#ifndef SVO_TOOL_UTIL_H
#define SVO_TOOL_UTIL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "svo_common.h"

/* The same three exit codes for every tool; each --help ends with SVO_TOOL_EXIT_HELP. */
enum { SVO_EXIT_OK = 0, SVO_EXIT_FAIL = 1, SVO_EXIT_USAGE = 2 };
#define SVO_TOOL_EXIT_HELP                                                                    \
    "Exit status: 0 ok, 1 a file or runtime error (missing, unreadable, invalid or\n"         \
    "unwritable file), 2 a usage error (a bad option or argument).\n"

/* The project's version ("0.1.0", CMake's project(VERSION)). */
const char *svo_tool_version(void);

/* --version: "TOOL 0.1.0" on stdout, then "OpenVDB 10.0.1 ..." when openvdb is not NULL
 * (the tool links the OpenVDB bridge: svo_vdb_library_version()). */
void svo_tool_print_version(const char *tool, const char *openvdb);

int svo_tool_parse_long(const char *tool, const char *opt, const char *s, long lo, long hi,
                        long *out);
/* Rejects NaN, Inf, trailing garbage and values outside [lo, hi]. */
int svo_tool_parse_double(const char *tool, const char *opt, const char *s, double lo, double hi,
                          double *out);
/* A size in bytes: an integer with an optional binary suffix K, M, G or T (KiB..TiB; "B"
 * or "iB" may follow, any case): "512M", "2GiB". Rejects values outside [lo, hi]. */
int svo_tool_parse_size(const char *tool, const char *opt, const char *s, uint64_t lo,
                        uint64_t hi, uint64_t *out);
/* An image size "WxH", each 1..16384; prints nothing (each tool words its own error). */
int svo_tool_parse_wxh(const char *s, int *w, int *h);
/* "X,Y,Z"; a single "N" means N,N,N when allow_single is set. */
int svo_tool_parse_long3(const char *tool, const char *opt, const char *s, long lo, long hi,
                         int allow_single, long out[3]);
int svo_tool_parse_double3(const char *tool, const char *opt, const char *s, double lo, double hi,
                           int allow_single, double out[3]);

/* Prints "TOOL: message" plus "Try 'TOOL --help'." for a usage error; returns SVO_EXIT_USAGE. */
int svo_tool_usage_error(const char *tool, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Handles getopt_long's '?' and ':' returns uniformly (unknown option, missing value, a
 * value given to a flag): pass optopt as it is and argv[optind - 1]. */
int svo_tool_getopt_error(const char *tool, int optopt_char, const char *arg);

/* Prints "TOOL: note: message" on stderr the first time it is called in this process and
 * nothing after: the VDB sandbox's note (the kernel refused seccomp) is said once, not once
 * per file. */
void svo_tool_note_once(const char *tool, const char *message);

/* --max-memory SIZE, the VDB sandbox's limit, as svo_tool_parse_size in 64M..1024G (below
 * 64 MiB OpenVDB cannot start; 1 TiB is beyond any machine). */
int svo_tool_parse_max_memory(const char *tool, const char *s, uint64_t *out);

/* Monotonic seconds. */
double svo_tool_now(void);

/* Peak resident set size of this process in bytes (getrusage). */
uint64_t svo_tool_peak_rss(void);

/* 1 when both paths name the same existing file (same device and inode) or the same
 * string; used to refuse writing over an input. */
int svo_tool_same_file(const char *a, const char *b);

/* File extension of path including the dot ("" when none). */
const char *svo_tool_extension(const char *path);

/* 1 when path's extension is ext (".svo"), in any case: "PYRO.SVO" is a .svo. */
int svo_tool_has_extension(const char *path, const char *ext);

/* path with its extension (if any) replaced by ext, in buf: "smoke.vdb" -> "smoke.svo". */
const char *svo_tool_with_extension(const char *path, const char *ext, char *buf, size_t size);

/* An output that is not named for its format: "-" (stdout, when allow_stdout), anything
 * under /dev/, or an existing file that is not a regular one (a FIFO, a device). The
 * extension checks let these through. */
int svo_tool_output_unnamed(const char *path, int allow_stdout);

/* The usage check of an output's name: SVO_EXIT_OK, or a usage error
 * "TOOL: OPT: 'o.jpg' must end in .png" (SVO_EXIT_USAGE). */
int svo_tool_check_output(const char *tool, const char *opt, const char *path, const char *ext,
                          int allow_stdout);

/* What a file holds, from its first bytes (never from its name). */
typedef enum svo_tool_file_kind {
    SVO_TOOL_FILE_UNKNOWN = 0,
    SVO_TOOL_FILE_SVOL,      /* "SVOL": a volume */
    SVO_TOOL_FILE_SVO,       /* "SVOP": a packed octree */
    SVO_TOOL_FILE_VDB,       /* OpenVDB's magic */
    SVO_TOOL_FILE_NANOVDB    /* "NanoVDB": a NanoVDB grid or file, which no tool reads */
} svo_tool_file_kind;

/* Reads path's magic into *kind. SVO_ERR_IO with the system's reason when it cannot be
 * read as a file: "a.svo: No such file or directory", "dir: Is a directory". */
svo_status svo_tool_file_kind_of(const char *path, svo_tool_file_kind *kind, svo_error *err);

/* What to do about a NanoVDB file, in buf: "a.nvdb: a NanoVDB file, which these tools do
 * not read; convert it to .vdb first (nanovdb_convert a.nvdb a.vdb, ...)", then ", then:
 * THEN" when then (the command after the conversion) is not NULL. Returns buf. */
const char *svo_tool_nanovdb_message(const char *path, const char *then, char *buf, size_t size);

/* The same message as SVO_ERR_FORMAT in err (whose 256 bytes may cut a long one short:
 * a tool's main prints svo_tool_nanovdb_message itself). */
svo_status svo_tool_nanovdb_error(const char *path, const char *then, svo_error *err);

/* Prints s as a JSON string literal (quoted, escaped). */
void svo_tool_json_string(FILE *f, const char *s);

/* The --json reports (docs/json.md): every tool's object opens with the same three keys,
 *
 *   svo_tool_json_begin(stdout, "svo-gen");   // {"tool": "svo-gen", "version": "0.1.0", "schema": 1
 *   printf(", \"voxels\": %llu}\n", n);
 *
 * and uses one vocabulary for the same figures. SVO_TOOL_JSON_SCHEMA changes when a key is
 * renamed or removed or changes its meaning, not when one is added. */
#define SVO_TOOL_JSON_SCHEMA 1
void svo_tool_json_begin(FILE *f, const char *tool);

/* ", \"dims\": [x, y, z], \"index_min\": [i, j, k], \"index_to_world\": [12 numbers]": a
 * volume's placement, as every report gives it. */
void svo_tool_json_placement(FILE *f, const int32_t dims[3], const int32_t index_min[3],
                             const double index_to_world[12]);

#endif
