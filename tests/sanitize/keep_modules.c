/* keep_modules.c - an LD_PRELOAD for sanitized window tests: dlclose does nothing, so every
 * module stays mapped until the process ends.
 *
 * Why: Mesa 22.3's swrast_dri.so (Debian 12) keeps a list of two 56-byte calloc'd nodes in
 * its own static storage after the first glBlitFramebuffer to a GLX window; glfwTerminate
 * unloads the driver, the list's only reference goes with it, and LeakSanitizer reports
 * "112 byte(s) leaked" from an <unknown module> that no suppression can name. With the
 * driver left mapped the list is reachable again and nothing is reported. Proof: a 40-line
 * GLFW program (window, FBO, one glBlitFramebuffer, destroy, terminate) built with
 * -fsanitize=address under xvfb-run reports the same 112 bytes with the blit and none without
 * it, and none with the blit when this file is preloaded. */
int dlclose(void *handle);

int dlclose(void *handle)
{
    (void)handle;
    return 0;
}
