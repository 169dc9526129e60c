#include "gl_context.h"

#include <stdio.h>
#include <string.h>

#include <epoxy/egl.h>
#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

static int has_word(const char *list, const char *word)
{
    size_t n = strlen(word);
    for (const char *p = list; p && (p = strstr(p, word)) != NULL; p += n)
        if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == 0))
            return 1;
    return 0;
}

/* Initializes dpy and makes a 4.3 core context current on it; 1 on success. */
static int try_display(svo_gl_context *gc, EGLDisplay dpy, const char *name, char *why,
                       size_t why_cap)
{
    if (dpy == EGL_NO_DISPLAY)
        return 0;
    EGLint major, minor;
    if (!eglInitialize(dpy, &major, &minor)) {
        snprintf(why, why_cap, "%s: eglInitialize failed (0x%x)", name, eglGetError());
        return 0;
    }
    if (!eglBindAPI(EGL_OPENGL_API)) {
        snprintf(why, why_cap, "%s: no desktop OpenGL", name);
        eglTerminate(dpy);
        return 0;
    }
    const EGLint cfg_attr[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE,
                               EGL_PBUFFER_BIT, EGL_NONE};
    EGLConfig cfg = NULL;
    EGLint ncfg = 0;
    if (!eglChooseConfig(dpy, cfg_attr, &cfg, 1, &ncfg) || ncfg < 1) {
        const EGLint any_attr[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
        if (!eglChooseConfig(dpy, any_attr, &cfg, 1, &ncfg) || ncfg < 1)
            cfg = NULL; /* EGL_KHR_no_config_context */
    }
    const EGLint ctx_attr[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 3,
                               EGL_CONTEXT_OPENGL_PROFILE_MASK,
                               EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    EGLContext ctx = eglCreateContext(dpy, cfg, EGL_NO_CONTEXT, ctx_attr);
    if (ctx == EGL_NO_CONTEXT) {
        snprintf(why, why_cap, "%s: no OpenGL 4.3 core context (0x%x)", name, eglGetError());
        eglTerminate(dpy);
        return 0;
    }
    if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
        snprintf(why, why_cap, "%s: eglMakeCurrent without a surface failed (0x%x)", name,
                 eglGetError());
        eglDestroyContext(dpy, ctx);
        eglTerminate(dpy);
        return 0;
    }
    gc->egl_display = dpy;
    gc->egl_context = ctx;
    snprintf(gc->platform, sizeof gc->platform, "%s", name);
    return 1;
}

static int try_devices(svo_gl_context *gc, int software, int can_query, char *why,
                       size_t why_cap)
{
    EGLDeviceEXT devs[16];
    EGLint n = 0;
    if (!eglQueryDevicesEXT(16, devs, &n))
        return 0;
    for (EGLint i = 0; i < n; i++) {
        const char *ext = can_query ? eglQueryDeviceStringEXT(devs[i], EGL_EXTENSIONS) : NULL;
        int is_sw = has_word(ext, "EGL_MESA_device_software");
        if (is_sw != software)
            continue;
        EGLDisplay dpy = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devs[i], NULL);
        if (try_display(gc, dpy, software ? "EGL software device" : "EGL device", why, why_cap))
            return 1;
    }
    return 0;
}

svo_status svo_gl_context_headless(svo_gl_context *gc, const svo_gl_context_options *opt,
                                   svo_error *err)
{
    memset(gc, 0, sizeof *gc);
    char why[200] = "no EGL platform found";
    const char *force = opt ? opt->egl_platform : NULL;
    const char *client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    /* epoxy aborts on a call whose extension is missing: check each one first. */
    int base = has_word(client, "EGL_EXT_platform_base");
    int query = has_word(client, "EGL_EXT_device_query") || has_word(client, "EGL_EXT_device_base");
    int dev = base && has_word(client, "EGL_EXT_platform_device") &&
              (has_word(client, "EGL_EXT_device_enumeration") ||
               has_word(client, "EGL_EXT_device_base"));
    int sless = base && has_word(client, "EGL_MESA_platform_surfaceless");
    int want_dev = !force || strcmp(force, "device") == 0;
    int want_sless = !force || strcmp(force, "surfaceless") == 0;
    int want_default = !force || strcmp(force, "default") == 0;
    if (dev && want_dev && try_devices(gc, 0, query, why, sizeof why))
        return SVO_OK;
    if (sless && want_sless &&
        try_display(gc, eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA,
                                                 EGL_DEFAULT_DISPLAY, NULL),
                    "EGL surfaceless", why, sizeof why))
        return SVO_OK;
    if (dev && want_dev && try_devices(gc, 1, query, why, sizeof why))
        return SVO_OK;
    if (want_default && try_display(gc, eglGetDisplay(EGL_DEFAULT_DISPLAY), "EGL default", why,
                                    sizeof why))
        return SVO_OK;
    return svo_error_set(err, SVO_ERR_ARG, "headless OpenGL 4.3: %s", why);
}

static char glfw_message[200];

static void glfw_error(int code, const char *msg)
{
    snprintf(glfw_message, sizeof glfw_message, "%s (0x%x)", msg, code);
}

svo_status svo_gl_context_window(svo_gl_context *gc, int width, int height, const char *title,
                                 svo_error *err)
{
    memset(gc, 0, sizeof *gc);
    glfwSetErrorCallback(glfw_error);
    if (!glfwInit())
        return svo_error_set(err, SVO_ERR_ARG, "cannot open a window: %s (try --headless)",
                             glfw_message);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 4);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    GLFWwindow *w = glfwCreateWindow(width, height, title, NULL, NULL);
    if (!w) {
        glfwTerminate();
        return svo_error_set(err, SVO_ERR_ARG, "cannot open an OpenGL 4.3 window: %s",
                             glfw_message);
    }
    glfwMakeContextCurrent(w);
    glfwSwapInterval(0);
    gc->window = w;
    snprintf(gc->platform, sizeof gc->platform, "GLFW");
    return SVO_OK;
}

void svo_gl_context_destroy(svo_gl_context *gc)
{
    if (gc->window) {
        glfwDestroyWindow(gc->window);
        glfwTerminate();
    }
    if (gc->egl_display) {
        eglMakeCurrent(gc->egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        if (gc->egl_context)
            eglDestroyContext(gc->egl_display, gc->egl_context);
        eglTerminate(gc->egl_display);
    }
    memset(gc, 0, sizeof *gc);
}

svo_status svo_gl_compute_program(const char *const *sources, const int *lengths, int count,
                                  const char *what, char *log, size_t log_size,
                                  unsigned int *out, svo_error *err)
{
    char own[512]; /* enough for the message when the caller keeps no log */
    if (!log || log_size == 0) {
        log = own;
        log_size = sizeof own;
    }
    GLuint sh = glCreateShader(GL_COMPUTE_SHADER);
    glShaderSource(sh, count, sources, lengths);
    glCompileShader(sh);
    GLint ok = 0;
    glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        glGetShaderInfoLog(sh, (GLsizei)log_size, NULL, log);
        glDeleteShader(sh);
        return svo_error_set(err, SVO_ERR_FORMAT, "%s does not compile: %.160s", what, log);
    }
    GLuint prog = glCreateProgram();
    glAttachShader(prog, sh);
    glLinkProgram(prog);
    glDeleteShader(sh);
    glGetProgramiv(prog, GL_LINK_STATUS, &ok);
    if (!ok) {
        glGetProgramInfoLog(prog, (GLsizei)log_size, NULL, log);
        glDeleteProgram(prog);
        return svo_error_set(err, SVO_ERR_FORMAT, "%s does not link: %.160s", what, log);
    }
    *out = prog;
    return SVO_OK;
}
