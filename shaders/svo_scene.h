/* svo_scene.h - one pixel of the thesis's scene, for GLSL and C (see svo_shared.h).
 *
 *   svo_pixel px = svo_render_pixel(SVO_CTX i, j);  // j = 0 is the top row
 *   // px.color (linear rgb), px.tau (primary ray's optical depth), px.nodes, px.samples
 *   // (scatter lighting on the GPU: svo_scatter_pass, a dispatch per pass: svo_view.comp)
 *
 * The scene: the volume, placed by its full lattice-to-scene map (any rotation, scale or
 * shear), above a platform (a flattened box, a signed distance function sphere traced with
 * the thesis's hit test sdf < EPSILON * t); a plain background where rays miss. Rays are
 * made in eye-relative scene space and integrated in the volume's lattice space (see
 * svo_scene in svo_shared.h). The platform gets Phong shading from the light (a point, or
 * a direction), attenuated by the smoke's transmittance along the shadow ray, integrated
 * the same way as the primary ray. The smoke (lighting.x): with SVO_LIGHTING_ABSORB, the
 * thesis's, unlit (a constant colour) and composited over what lies behind it; with
 * SVO_LIGHTING_SCATTER, lit by single scattering and shadowed by itself (svo_light.h) in
 * front of what lies behind times the camera ray's transmittance. With platform_c.w != 0
 * (svo-view --volume-only) what lies behind is the background.
 */
#ifndef SVO_SCENE_H
#define SVO_SCENE_H

#include "svo_light.h"

/* Sphere tracing gives up after this many steps (a miss). */
#define SVO_TRACE_STEPS 256
#define SVO_OBJECT_NONE 0
#define SVO_OBJECT_PLATFORM 1

SVO_STRUCT_BEGIN(svo_pixel)
    svo_vec3 color;
    float tau;
    int nodes;
    int samples;
SVO_STRUCT_END(svo_pixel)

SVO_STRUCT_BEGIN(svo_hit)
    float t;
    int object; /* SVO_OBJECT_* */
SVO_STRUCT_END(svo_hit)

/* Pinhole camera, world up +y: pixel (i, j) looks through
 * ((2(i + 0.5)/W - 1) tan(fov/2) W/H, (1 - 2(j + 0.5)/H) tan(fov/2)) on the image plane at
 * distance 1. Written as (2i + 1 - W)/W so the centre column and row of an odd-sized image
 * give exact zeros (axis-aligned rays) on every GPU. */
SVO_STRUCT_BEGIN(svo_camera)
    svo_vec3 d;   /* the unit scene direction */
    svo_vec3 ld;  /* the same in lattice space (not unit: t is the scene distance) */
SVO_STRUCT_END(svo_camera)

SVO_INLINE svo_camera svo_camera_ray(SVO_CTX_PARAM int i, int j)
{
    int w = SVO_SCENE.image.x;
    int h = SVO_SCENE.image.y;
    float sx = svo_itof(2 * i + 1 - w) / svo_itof(w) * SVO_SCENE.cam_right.w;
    float sy = svo_itof(h - 2 * j - 1) / svo_itof(h) * SVO_SCENE.cam_up.w;
    /* fwd, right and up are orthonormal: |fwd + sx right + sy up|^2 = 1 + sx^2 + sy^2. A
     * rounding of that length scales t, not the ray's path. */
    float inv_len = 1.0f / svo_sqrtf(1.0f + sx * sx + sy * sy);
    svo_vec3 dir = svo_add(svo_xyz(SVO_SCENE.cam_fwd),
                           svo_add(svo_scale(svo_xyz(SVO_SCENE.cam_right), sx),
                                   svo_scale(svo_xyz(SVO_SCENE.cam_up), sy)));
    svo_vec3 ldir = svo_add(svo_xyz(SVO_SCENE.lat_fwd),
                            svo_add(svo_scale(svo_xyz(SVO_SCENE.lat_right), sx),
                                    svo_scale(svo_xyz(SVO_SCENE.lat_up), sy)));
    svo_camera c;
    c.d = svo_scale(dir, inv_len);
    c.ld = svo_scale(ldir, inv_len);
    return c;
}

SVO_INLINE float svo_sdf_box(svo_vec3 p, svo_vec3 c, svo_vec3 h)
{
    float qx = svo_absf(p.x - c.x) - h.x;
    float qy = svo_absf(p.y - c.y) - h.y;
    float qz = svo_absf(p.z - c.z) - h.z;
    svo_vec3 outside = svo_v3(svo_maxf(qx, 0.0f), svo_maxf(qy, 0.0f), svo_maxf(qz, 0.0f));
    return svo_length(outside) + svo_minf(svo_max3(qx, qy, qz), 0.0f);
}

/* Outward normal of a box at a point on (or near) its surface: the axis nearest a face. */
SVO_INLINE svo_vec3 svo_box_normal(svo_vec3 p, svo_vec3 c, svo_vec3 h)
{
    float qx = svo_absf(p.x - c.x) - h.x;
    float qy = svo_absf(p.y - c.y) - h.y;
    float qz = svo_absf(p.z - c.z) - h.z;
    if (qx >= qy && qx >= qz)
        return svo_v3(p.x < c.x ? -1.0f : 1.0f, 0.0f, 0.0f);
    if (qy >= qz)
        return svo_v3(0.0f, p.y < c.y ? -1.0f : 1.0f, 0.0f);
    return svo_v3(0.0f, 0.0f, p.z < c.z ? -1.0f : 1.0f);
}

/* Sphere traces the platform from t (the volume is found by its own slab test, in lattice
 * space, where it is a box whatever its orientation in the scene). */
SVO_INLINE svo_hit svo_sphere_trace(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float t)
{
    svo_vec3 pc = svo_xyz(SVO_SCENE.platform_c);
    svo_vec3 ph = svo_xyz(SVO_SCENE.platform_h);
    float eps = SVO_SCENE.params.w;
    float far_t = SVO_SCENE.cam_fwd.w;
    svo_hit h;
    h.t = t;
    h.object = SVO_OBJECT_NONE;
    /* A hit lies within EPSILON far_t of the box (hits are tested up to far_t only): a ray
     * that misses the box grown by twice that, and by a float's rounding of where the box
     * is, is not traced (the sky's pixels: a trace to far_t took them ~20 steps). */
    float grow = 2.0f * eps * far_t +
                 1.0e-5f * (svo_absf(pc.x) + svo_absf(pc.y) + svo_absf(pc.z) + ph.x + ph.y + ph.z);
    svo_vec3 g = svo_v3(ph.x + grow, ph.y + grow, ph.z + grow);
    svo_span reach = svo_box_span(o, d, svo_sub(pc, g), svo_add(pc, g));
    if (reach.hit == 0 || reach.t1 < t)
        return h;
    for (int i = 0; i < SVO_TRACE_STEPS; i++) {
        float dist = svo_sdf_box(svo_madd(o, d, h.t), pc, ph);
        if (dist < eps * h.t) {
            h.object = SVO_OBJECT_PLATFORM;
            return h;
        }
        h.t += dist;
        if (h.t > far_t)
            break;
    }
    h.object = SVO_OBJECT_NONE;
    return h;
}

/* The lattice position of the eye-relative scene point p: the eye's own (relative to the
 * anchor, exact to a float's fraction of a voxel) plus the mapped offset. */
SVO_INLINE svo_vec3 svo_lattice_point(SVO_CTX_PARAM svo_vec3 p)
{
    svo_vec3 eye = svo_v3(SVO_SCENE.lat_x.w, SVO_SCENE.lat_y.w, SVO_SCENE.lat_z.w);
    return svo_add(eye, svo_to_lattice(SVO_CTX p));
}

/* Opacity of optical depth tau: Beer-Lambert 1 - exp(-tau), or the thesis's min(1, tau). */
SVO_INLINE float svo_opacity(SVO_CTX_PARAM float tau)
{
    if (SVO_SCENE.mode.z == SVO_COMPOSITE_THESIS)
        return svo_minf(1.0f, tau);
    /* Most pixels see no smoke: 0 without the exp (1 - exp(-0) is 0 too). */
    return tau > 0.0f ? 1.0f - svo_expf(-tau) : 0.0f;
}

/* Phong shading of the platform at p, seen along d, under transmittance t of the light. */
SVO_INLINE svo_vec3 svo_shade_platform(SVO_CTX_PARAM svo_vec3 p, svo_vec3 d, float t)
{
    svo_vec3 n = svo_box_normal(p, svo_xyz(SVO_SCENE.platform_c), svo_xyz(SVO_SCENE.platform_h));
    svo_vec3 l = svo_normalize(svo_sub(svo_xyz(SVO_SCENE.light), p));
    if (SVO_SCENE.lighting.y == SVO_LIGHT_DIRECTIONAL)
        l = svo_xyz(SVO_SCENE.light);
    float ndotl = svo_dot(n, l);
    float diffuse = svo_maxf(ndotl, 0.0f);
    /* Reflection of l about n, against the direction back to the eye. */
    svo_vec3 refl = svo_sub(svo_scale(n, 2.0f * ndotl), l);
    float spec = ndotl > 0.0f ? svo_powf(svo_maxf(svo_dot(refl, svo_scale(d, -1.0f)), 0.0f), 32.0f)
                              : 0.0f;
    float lit = 0.15f + 0.85f * diffuse * t;
    float specular = SVO_SCENE.albedo.w * spec * t;
    return svo_v3(SVO_SCENE.albedo.x * lit + specular, SVO_SCENE.albedo.y * lit + specular,
                  SVO_SCENE.albedo.z * lit + specular);
}

/* One segment of absorb's pixel, from o along d over [0, tmax]: exact, or with --lod
 * (SVO_SCENE.shadow.z, octree mode with the lattice traversal) at level of detail, a node
 * integrated whole where it is smaller than lod_a + lod_b t voxels (svo_integrate_segment_lod). */
SVO_INLINE svo_march svo_absorb_segment(SVO_CTX_PARAM svo_vec3 o, svo_vec3 d, float tmax,
                                        float tau_stop, float lod_a, float lod_b)
{
#if defined(SVO_LOD)
    return svo_integrate_segment_lod(SVO_CTX o, d, 0.0f, tmax, tau_stop, lod_a, lod_b);
#else
#ifndef SVO_GLSL
    if (SVO_SCENE.shadow.z > 0.0f && SVO_SCENE.mode.x == SVO_MODE_OCTREE &&
        SVO_SCENE.mode.y == SVO_TRAVERSAL_LATTICE)
        return svo_integrate_segment_lod(SVO_CTX o, d, 0.0f, tmax, tau_stop, lod_a, lod_b);
#endif
    return svo_integrate_segment(SVO_CTX o, d, 0.0f, tmax, tau_stop);
#endif
}

/* --lighting absorb, the thesis's look: the smoke's constant colour over what lies behind
 * at the opacity of the primary ray's optical depth. */
SVO_INLINE svo_pixel svo_render_pixel_absorb(SVO_CTX_PARAM int i, int j)
{
    svo_vec3 o = svo_v3(0.0f, 0.0f, 0.0f); /* the eye */
    svo_camera cam = svo_camera_ray(SVO_CTX i, j);
    svo_vec3 d = cam.d;
    svo_pixel px;
    px.tau = 0.0f;
    px.nodes = 0;
    px.samples = 0;
    svo_vec3 behind = svo_xyz(SVO_SCENE.background);
    float tau_stop = SVO_SCENE.params.z;
    /* --volume-only: the smoke over the background; no sphere tracing, no platform, no
     * shadow rays (the work of a plain volume renderer, for benchmarks against one). */
    int volume_only = SVO_SCENE.platform_c.w != 0.0f ? 1 : 0;

    /* The volume's interval comes from the slab test in lattice space; the platform's hit
     * from the sphere tracer, and whether it lies in front of the volume from the
     * platform's own slab test (the tracer's hit comes EPSILON * t early, 10 units at
     * t = 1e5). No smoke lies under the platform's top face (svo_view_place puts it at the
     * smoke's lowest point, inside the volume's box when the grid is empty below), so a
     * rising ray that hits the platform met no smoke before it: all it could see is
     * behind the platform. */
    svo_vec3 lo = svo_lattice_point(SVO_CTX o);
    svo_vec3 ld = cam.ld;
    svo_span s = svo_box_span(lo, ld, svo_xyz(SVO_SCENE.data_min), svo_xyz(SVO_SCENE.data_max));
    svo_hit h;
    h.t = 0.0f;
    h.object = SVO_OBJECT_NONE;
    int platform_first = 0;
    if (volume_only == 0) {
        h = svo_sphere_trace(SVO_CTX o, d, 0.0f);
        svo_vec3 pc = svo_xyz(SVO_SCENE.platform_c);
        svo_vec3 ph = svo_xyz(SVO_SCENE.platform_h);
        svo_span ps = svo_box_span(o, d, svo_sub(pc, ph), svo_add(pc, ph));
        platform_first =
            (h.object == SVO_OBJECT_PLATFORM && ps.hit != 0 && (ps.t0 < s.t0 || d.y > 0.0f)) ? 1 : 0;
    }
    int in_volume = (svo_span_maybe(s) != 0 && s.t1 > 0.0f && platform_first == 0) ? 1 : 0;

    /* The primary ray's segment, then the shadow ray's, through one call of the
     * integration: on a SIMD GPU each call site is a copy of the whole traversal, which
     * every invocation pays for (the bound is the scene's, not a constant, so the compiler
     * keeps one loop instead of two unrolled copies). */
    svo_vec3 ro = lo;
    svo_vec3 rd = ld;
    float rmax = SVO_BIG;
    int want = in_volume;
    int lit_platform = 0;
    svo_vec3 hit_p = o;
    float transmittance = 1.0f;
    int passes = 1 + SVO_SCENE.image.z;
    float lod_k = SVO_SCENE.shadow.z;
    for (int pass = 0; pass < passes && pass < 2; pass++) {
        svo_march m = svo_march_none();
        /* --lod: the camera ray's footprint grows with t; the platform's shadow ray keeps
         * that of its pixel at the platform, h.t from the eye. */
        if (want != 0)
            m = svo_absorb_segment(SVO_CTX ro, rd, rmax, tau_stop, pass == 0 ? 0.0f : lod_k * h.t,
                                   pass == 0 ? lod_k : 0.0f);
        px.nodes += m.nodes;
        px.samples += m.samples;
        if (pass != 0) {
            if (want != 0)
                transmittance = 1.0f - svo_opacity(SVO_CTX m.tau);
            break;
        }
        px.tau = m.tau;
        want = 0;
        if (volume_only == 0 && px.tau <= tau_stop && h.object == SVO_OBJECT_PLATFORM) {
            lit_platform = 1;
            hit_p = svo_madd(o, d, h.t);
            svo_vec3 n = svo_box_normal(hit_p, svo_xyz(SVO_SCENE.platform_c),
                                        svo_xyz(SVO_SCENE.platform_h));
            svo_vec3 to_light = svo_sub(svo_xyz(SVO_SCENE.light), hit_p);
            float dist = svo_length(to_light);
            svo_vec3 l = svo_scale(to_light, 1.0f / dist);
            if (SVO_SCENE.lighting.y == SVO_LIGHT_DIRECTIONAL) {
                l = svo_xyz(SVO_SCENE.light);
                dist = SVO_BIG;
            }
            ro = svo_lattice_point(SVO_CTX hit_p);
            rd = svo_to_lattice(SVO_CTX l);
            rmax = dist;
            want = svo_dot(n, l) > 0.0f ? 1 : 0;
        }
    }
    if (lit_platform != 0)
        behind = svo_shade_platform(SVO_CTX hit_p, d, transmittance);
    px.color = svo_mix3(behind, svo_xyz(SVO_SCENE.smoke), svo_opacity(SVO_CTX px.tau));
    return px;
}

#if !defined(SVO_ONLY_LIGHTING) || SVO_ONLY_LIGHTING == SVO_LIGHTING_SCATTER
/* The platform at its hit point p seen along d in scatter lighting: color is Phong under
 * the smoke's transmittance exp(-tau) toward the light, tau, nodes and samples its shadow
 * ray's (svo_shadow_march). */
SVO_INLINE svo_lit_march svo_platform_scatter(SVO_CTX_PARAM svo_vec3 p, svo_vec3 d)
{
    svo_vec3 n = svo_box_normal(p, svo_xyz(SVO_SCENE.platform_c), svo_xyz(SVO_SCENE.platform_h));
    svo_light_path lp = svo_light_from(SVO_CTX p);
    svo_march m = svo_march_none();
    if (SVO_SCENE.image.z != SVO_SHADOWS_OFF && svo_dot(n, lp.l) > 0.0f)
        m = svo_shadow_march(SVO_CTX svo_lattice_point(SVO_CTX p), svo_to_lattice(SVO_CTX lp.l),
                             lp.dist);
    svo_lit_march r;
    r.tau = m.tau;
    r.nodes = m.nodes;
    r.samples = m.samples;
    r.color = svo_shade_platform(SVO_CTX p, d, svo_expf(-m.tau));
    return r;
}

/* A scatter pixel between passes: the camera ray integrated up to t (svo_integrate_lit's
 * t_end; -SVO_BIG before the first pass), its optical depth and colour so far, the work
 * counts, and done (1: color is the pixel's, what lies behind included). */
SVO_STRUCT_BEGIN(svo_scatter_state)
    float t;
    float tau;
    svo_vec3 color;
    int nodes;
    int samples;
    int done;
SVO_STRUCT_END(svo_scatter_state)

SVO_INLINE svo_scatter_state svo_scatter_begin(void)
{
    svo_scatter_state st;
    st.t = -SVO_BIG;
    st.tau = 0.0f;
    st.color = svo_v3(0.0f, 0.0f, 0.0f);
    st.nodes = 0;
    st.samples = 0;
    st.done = 0;
    return st;
}

/* --lighting scatter (svo_light.h's model), one pass: the light the smoke scatters toward
 * the eye over the next stretch of the camera ray; once the ray is done, plus T_cam(end)
 * times what lies behind (the platform, or the background). The volume's and the
 * platform's order as in svo_render_pixel_absorb. The platform's shadow ray is a call of
 * the plain traversal of its own, with the cache too: cast through the lit instance's call
 * (as absorb shares one call for both rays), it took the lit leaf step's cost at each of
 * its steps, which llvmpipe pays whether a lane shades or not, and the frame was slower. */
SVO_INLINE svo_scatter_state svo_scatter_pass(SVO_CTX_PARAM int i, int j, svo_scatter_state st)
{
    if (st.done != 0)
        return st;
    svo_vec3 o = svo_v3(0.0f, 0.0f, 0.0f); /* the eye */
    svo_camera cam = svo_camera_ray(SVO_CTX i, j);
    svo_vec3 d = cam.d;
    float tau_stop = SVO_SCENE.params.z;
    int volume_only = SVO_SCENE.platform_c.w != 0.0f ? 1 : 0;
    svo_vec3 lo = svo_lattice_point(SVO_CTX o);
    svo_span s = svo_box_span(lo, cam.ld, svo_xyz(SVO_SCENE.data_min), svo_xyz(SVO_SCENE.data_max));
    svo_hit h;
    h.t = 0.0f;
    h.object = SVO_OBJECT_NONE;
    int platform_first = 0;
    if (volume_only == 0) {
        h = svo_sphere_trace(SVO_CTX o, d, 0.0f);
        svo_vec3 pc = svo_xyz(SVO_SCENE.platform_c);
        svo_vec3 ph = svo_xyz(SVO_SCENE.platform_h);
        svo_span ps = svo_box_span(o, d, svo_sub(pc, ph), svo_add(pc, ph));
        platform_first =
            (h.object == SVO_OBJECT_PLATFORM && ps.hit != 0 && (ps.t0 < s.t0 || d.y > 0.0f)) ? 1 : 0;
    }
    if (svo_span_maybe(s) != 0 && s.t1 > 0.0f && platform_first == 0) {
        svo_lit_march m = svo_integrate_lit(SVO_CTX lo, cam.ld, d, st.t, st.tau, tau_stop,
                                            SVO_SCATTER_BUDGET);
        st.tau += m.tau;
        st.color = svo_add(st.color, m.color);
        st.nodes += m.nodes;
        st.samples += m.samples;
        st.t = m.t_end;
        if (m.pause != 0 && st.tau <= tau_stop)
            return st;
    }
    svo_vec3 behind = svo_xyz(SVO_SCENE.background);
    if (volume_only == 0 && st.tau <= tau_stop && h.object == SVO_OBJECT_PLATFORM) {
        svo_lit_march pl = svo_platform_scatter(SVO_CTX svo_madd(o, d, h.t), d);
        behind = pl.color;
        st.nodes += pl.nodes;
        st.samples += pl.samples;
    }
    st.color = svo_madd(st.color, behind, svo_expf(-st.tau));
    st.done = 1;
    return st;
}

/* Every pass of a scatter pixel (the C build; the GPU's passes are dispatches). */
SVO_INLINE svo_pixel svo_render_pixel_scatter(SVO_CTX_PARAM int i, int j)
{
    svo_scatter_state st = svo_scatter_begin();
    for (int k = 0; k < SVO_SCATTER_PASSES && st.done == 0; k++)
        st = svo_scatter_pass(SVO_CTX i, j, st);
    svo_pixel px;
    px.color = st.color;
    px.tau = st.tau;
    px.nodes = st.nodes;
    px.samples = st.samples;
    return px;
}
#endif

/* A pixel whose ray meets neither the volume's box nor the platform's, in either lighting:
 * the background (absorb mixes in no smoke, scatter adds none), nothing read. svo-view
 * renders only the pixels that may see a box (runtime/view_scene.h, svo_view_pixel_rect)
 * and gives the others this. */
SVO_INLINE svo_pixel svo_miss_pixel(svo_vec3 background)
{
    svo_pixel px;
    px.color = background;
    px.tau = 0.0f;
    px.nodes = 0;
    px.samples = 0;
    return px;
}

/* One pixel by the scene's lighting; SVO_ONLY_LIGHTING, when defined (svo-view's programs,
 * as SVO_ONLY_MODE), fixes it at compile time. */
SVO_INLINE svo_pixel svo_render_pixel(SVO_CTX_PARAM int i, int j)
{
#if defined(SVO_ONLY_LIGHTING)
#if SVO_ONLY_LIGHTING == SVO_LIGHTING_SCATTER
    return svo_render_pixel_scatter(SVO_CTX i, j);
#else
    return svo_render_pixel_absorb(SVO_CTX i, j);
#endif
#else
    if (SVO_SCENE.lighting.x == SVO_LIGHTING_SCATTER)
        return svo_render_pixel_scatter(SVO_CTX i, j);
    return svo_render_pixel_absorb(SVO_CTX i, j);
#endif
}

#endif
