/* svo_traverse_texture.h - the thesis's texture mode: fixed steps of step_len from tmin,
 * the last one shortened to end at tmax, one texture fetch at the middle of each (midpoint
 * rule, so with nearest filtering it converges to the exact integral as the step shrinks).
 * Included by svo_traverse.h (after its primitives); GLSL and C as the rest.
 *
 *   svo_march m = svo_march_texture_step(SVO_CTX o, d, tmin, tmax, tau_stop, step_len);
 *
 * A template (see "The traversals" in svo_traverse.h): the function is made at every
 * #include under the name SVO_TRAV_TEXTURE (each step a "leaf" of SVO_TRAV_LEAF, the first
 * one step SVO_TRAV_FIRST_STEP of the grid from tmin); included on its own, this file is
 * svo_traverse.h, which makes it.
 */
// svo_shader_template
#include "svo_traverse.h"

#ifdef SVO_TRAV_TEXTURE
SVO_INLINE SVO_TRAV_RESULT SVO_TRAV_TEXTURE(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmin,
                                            float tmax, float tau_stop,
                                            float step_len SVO_TRAV_PARAMS)
{
    SVO_TRAV_RESULT r;
    r.tau = 0.0f;
    r.nodes = 0;
    r.samples = 0;
    SVO_TRAV_INIT(r);
    svo_vec3 lo = svo_xyz(SVO_SCENE.data_min);
    svo_vec3 size = svo_sub(svo_xyz(SVO_SCENE.data_max), lo);
    float ix = 1.0f / size.x;
    float iy = 1.0f / size.y;
    float iz = 1.0f / size.z;
    float sigma = SVO_SCENE.params.x;
    for (int k = SVO_TRAV_FIRST_STEP; k < SVO_MAX_SAMPLES; k++) {
        float ta = tmin + svo_itof(k) * step_len;
        if (!(ta < tmax))
            break;
        float tb = svo_minf(tmin + svo_itof(k + 1) * step_len, tmax);
        svo_vec3 p = svo_madd(o, d, 0.5f * (ta + tb));
        float density = SVO_TEX3((p.x - lo.x) * ix, (p.y - lo.y) * iy, (p.z - lo.z) * iz);
        SVO_TRAV_LEAF(r, svo_minf(sigma * density, SVO_MAX_EXTINCTION), ta, tb, k);
        r.tau += svo_minf(sigma * density, SVO_MAX_EXTINCTION) * (tb - ta);
        r.samples++;
        if (r.tau > tau_stop || SVO_TRAV_PAUSE(r))
            break;
    }
    return r;
}

#endif
