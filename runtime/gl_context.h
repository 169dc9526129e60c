/* gl_context.h - an OpenGL 4.3 core context: headless through EGL, or a GLFW window.
 *
 *   svo_gl_context gc;
 *   if (svo_gl_context_headless(&gc, NULL, &err) != SVO_OK) ...   // no X server needed
 *   ...GL calls (libepoxy resolves them for whichever context is current)...
 *   svo_gl_context_destroy(&gc);
 *
 * Headless tries, in order: a hardware EGL device (EGL_EXT_platform_device: NVIDIA and
 * Mesa drivers without a display), Mesa's surfaceless platform (EGL_MESA_platform_surfaceless,
 * llvmpipe here), a software EGL device, then eglGetDisplay(EGL_DEFAULT_DISPLAY). The
 * context is made current with no surface (EGL_KHR_surfaceless_context); svo-view draws
 * into its own textures. svo_gl_context_options.egl_platform tries one platform only.
 */
#ifndef SVO_GL_CONTEXT_H
#define SVO_GL_CONTEXT_H

#include "svo_common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct svo_gl_context {
    void *egl_display;   /* EGLDisplay, headless */
    void *egl_context;   /* EGLContext, headless */
    void *window;        /* GLFWwindow *, windowed */
    char platform[64];   /* "EGL device", "EGL surfaceless", "GLFW" ... */
} svo_gl_context;

/* Zero means defaults. */
typedef struct svo_gl_context_options {
    const char *egl_platform; /* "device", "surfaceless" or "default": only that one (any
                                 other name: none); NULL: each in the order above */
} svo_gl_context_options;

/* opt may be NULL. */
svo_status svo_gl_context_headless(svo_gl_context *gc, const svo_gl_context_options *opt,
                                   svo_error *err);

/* Opens a window of width x height (resizable) with vsync off. */
svo_status svo_gl_context_window(svo_gl_context *gc, int width, int height, const char *title,
                                 svo_error *err);

void svo_gl_context_destroy(svo_gl_context *gc);

/* Compiles count GLSL sources (lengths as glShaderSource takes them: NULL, or -1 for a
 * NUL-terminated one) as one compute shader in the current context and links it into
 * *out. On failure *out is untouched, the compiler's log goes into log (log_size bytes;
 * log may be NULL) and err reads "WHAT does not compile: LOG" or "WHAT does not link: LOG"
 * (SVO_ERR_FORMAT, the log cut at 160 characters). */
svo_status svo_gl_compute_program(const char *const *sources, const int *lengths, int count,
                                  const char *what, char *log, size_t log_size,
                                  unsigned int *out, svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
