/* view_internal.h - svo_view_run's test hooks, outside the viewer's API (svo-view's main
 * and the tests use them).
 *
 *   svo_view_hooks h = {0};
 *   h.limit_ssbo_bytes = 4096;             // as if the GL allowed SSBOs of 4 KiB only
 *   svo_status s = svo_view_run_hooked(&o, &h, &err);
 *
 * The hooks lower (never raise) the GL's limits, so the "too large for this GL" refusals
 * are reached with small files on any GL.
 */
#ifndef SVO_VIEW_INTERNAL_H
#define SVO_VIEW_INTERNAL_H

#include "view_app.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Zero means none. */
typedef struct svo_view_hooks {
    int64_t limit_ssbo_bytes;   /* > 0: GL_MAX_SHADER_STORAGE_BLOCK_SIZE at most this */
    int limit_3d_texture;       /* > 0: GL_MAX_3D_TEXTURE_SIZE at most this */
    /* The window: keys pressed, one each time a frame is finished, comma-separated GLFW
     * names without "GLFW_KEY_" (A..Z, 0..9, RIGHT, LEFT, UP, DOWN, PAGE_UP, PAGE_DOWN,
     * ESCAPE, MINUS, EQUAL, COMMA, PERIOD), or SIZE=WxH to resize the window, so a test
     * can drive it without a user. */
    const char *keys;
} svo_view_hooks;

/* svo_view_run with hooks; hooks may be NULL. */
svo_status svo_view_run_hooked(const svo_view_options *o, const svo_view_hooks *hooks,
                               svo_error *err);

#ifdef __cplusplus
}
#endif

#endif
