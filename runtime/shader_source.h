/* shader_source.h - the GLSL sources, embedded at build time, with #include resolved.
 *
 *   char *src;
 *   if (svo_shader_expand("svo_view.comp", &src, &err) != SVO_OK) ...
 *   glShaderSource(shader, 1, (const char *const *)&src, NULL);
 *   free(src);
 *
 * CMake copies every file of shaders/ into a generated table (runtime/embed_shaders.cmake),
 * so the installed binary does not read the source tree. GLSL has no #include of its own;
 * svo_shader_expand replaces each line  #include "NAME"  with the text of NAME from the
 * table (each file at most once: the headers are guarded anyway; a template, a file with
 * the line  // svo_shader_template, at every #include), blanks  #include <...>
 * lines (the C-only system headers of svo_shared.h), and marks every switch of file with
 * "#line N K" so compiler messages read "K:N", K the index that svo_shader_file_name names.
 */
#ifndef SVO_SHADER_SOURCE_H
#define SVO_SHADER_SOURCE_H

#include <stddef.h>

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_shader_file {
    const char *name;
    const char *text;   /* NUL-terminated */
    size_t size;
} svo_shader_file;

/* The embedded table (generated). */
extern const svo_shader_file svo_shader_files[];
extern const size_t svo_shader_file_count;

/* Expands the named file (allocates *out; free()). Fails on a missing file or an include
 * nested deeper than 16. files/count: the table to use (NULL: the embedded one). */
svo_status svo_shader_expand_from(const svo_shader_file *files, size_t count, const char *name,
                                  char **out, svo_error *err);
svo_status svo_shader_expand(const char *name, char **out, svo_error *err);

/* Name of the file with index k of the embedded table ("?" when out of range). */
const char *svo_shader_file_name(int k);

#ifdef __cplusplus
}
#endif

#endif
