#include "shader_source.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct sbuf {
    char *data;
    size_t len, cap;
    int failed;
} sbuf;

static void sb_put(sbuf *b, const char *s, size_t n)
{
    if (b->failed)
        return;
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->len + n + 1)
            cap *= 2;
        char *d = realloc(b->data, cap);
        if (!d) {
            b->failed = 1;
            return;
        }
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->len, s, n);
    b->len += n;
    b->data[b->len] = 0;
}

static void sb_line(sbuf *b, int line, int file)
{
    char tmp[48];
    int n = snprintf(tmp, sizeof tmp, "#line %d %d\n", line, file);
    sb_put(b, tmp, (size_t)n);
}

static int find_file(const svo_shader_file *files, size_t count, const char *name, size_t len)
{
    for (size_t k = 0; k < count; k++)
        if (strlen(files[k].name) == len && memcmp(files[k].name, name, len) == 0)
            return (int)k;
    return -1;
}

/* Parses a line "  #  include  "NAME"" or "<NAME>": returns '"' or '<' (0: not an include)
 * and the name's span. */
static int parse_include(const char *s, const char *end, const char **name, size_t *len)
{
    while (s < end && (*s == ' ' || *s == '\t'))
        s++;
    if (s >= end || *s != '#')
        return 0;
    s++;
    while (s < end && (*s == ' ' || *s == '\t'))
        s++;
    if (end - s < 7 || memcmp(s, "include", 7) != 0)
        return 0;
    s += 7;
    while (s < end && (*s == ' ' || *s == '\t'))
        s++;
    if (s >= end || (*s != '"' && *s != '<'))
        return 0;
    char close = *s == '"' ? '"' : '>';
    int kind = *s;
    const char *n0 = ++s;
    while (s < end && *s != close)
        s++;
    if (s >= end)
        return 0;
    *name = n0;
    *len = (size_t)(s - n0);
    return kind;
}

/* 1 when the file holds the line "// svo_shader_template": a template, expanded at every
 * #include (shaders/svo_traverse.h makes its traversals twice from one source). */
static int is_template(const svo_shader_file *f)
{
    static const char mark[] = "// svo_shader_template\n";
    size_t n = sizeof mark - 1;
    for (const char *s = f->text, *end = f->text + f->size; s + n <= end; s++)
        if ((s == f->text || s[-1] == '\n') && memcmp(s, mark, n) == 0)
            return 1;
    return 0;
}

static svo_status expand(const svo_shader_file *files, size_t count, int k, int depth,
                         unsigned char *seen, sbuf *b, svo_error *err)
{
    if (depth > 16)
        return svo_error_set(err, SVO_ERR_LIMIT, "%s: #include nested deeper than 16",
                             files[k].name);
    seen[k] = 1;
    const char *s = files[k].text, *end = files[k].text + files[k].size;
    int line = 1;
    while (s < end) {
        const char *eol = memchr(s, '\n', (size_t)(end - s));
        const char *next = eol ? eol + 1 : end;
        const char *lend = eol ? eol : end;
        const char *name;
        size_t len;
        int kind = parse_include(s, lend, &name, &len);
        if (kind == '"') {
            int inc = find_file(files, count, name, len);
            if (inc < 0)
                return svo_error_set(err, SVO_ERR_ARG, "%s:%d: #include \"%.*s\": no such shader file",
                                     files[k].name, line, (int)len, name);
            if (!seen[inc] || is_template(&files[inc])) {
                sb_line(b, 1, inc);
                svo_status st = expand(files, count, inc, depth + 1, seen, b, err);
                if (st != SVO_OK)
                    return st;
            }
            sb_line(b, line + 1, k);
        } else if (kind == '<') {
            sb_put(b, "\n", 1); /* a C-only system header: keep the line count */
        } else {
            sb_put(b, s, (size_t)(lend - s));
            sb_put(b, "\n", 1);
        }
        s = next;
        line++;
    }
    return SVO_OK;
}

svo_status svo_shader_expand_from(const svo_shader_file *files, size_t count, const char *name,
                                  char **out, svo_error *err)
{
    *out = NULL;
    if (!files) {
        files = svo_shader_files;
        count = svo_shader_file_count;
    }
    int k = find_file(files, count, name, strlen(name));
    if (k < 0)
        return svo_error_set(err, SVO_ERR_ARG, "no shader file named %s", name);
    unsigned char *seen = calloc(count ? count : 1, 1);
    sbuf b = {0};
    if (!seen)
        return svo_error_set(err, SVO_ERR_NOMEM, "no memory for shader source");
    svo_status st = expand(files, count, k, 0, seen, &b, err);
    free(seen);
    if (st == SVO_OK && b.failed)
        st = svo_error_set(err, SVO_ERR_NOMEM, "no memory for shader source");
    if (st != SVO_OK) {
        free(b.data);
        return st;
    }
    *out = b.data;
    return SVO_OK;
}

svo_status svo_shader_expand(const char *name, char **out, svo_error *err)
{
    return svo_shader_expand_from(NULL, 0, name, out, err);
}

const char *svo_shader_file_name(int k)
{
    if (k < 0 || (size_t)k >= svo_shader_file_count)
        return "?";
    return svo_shader_files[k].name;
}
