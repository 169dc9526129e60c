#include "view_scene.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "shadow_cache.h"
#include "svo_parallel.h"

static int finite3(const double v[3])
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

/* Rows of R, the up rotation (scene = R world), per svo_view_up: each a proper rotation
 * taking the named axis onto +y. */
static const double up_rotation[SVO_VIEW_UP_COUNT][9] = {
    {1, 0, 0, 0, 1, 0, 0, 0, 1},  /* +y */
    {1, 0, 0, 0, 0, 1, 0, -1, 0}, /* +z: (x, z, -y) */
    {0, -1, 0, 1, 0, 0, 0, 0, 1}, /* +x: (-y, x, z) */
    {1, 0, 0, 0, -1, 0, 0, 0, -1}, /* -y: (x, -y, -z) */
    {1, 0, 0, 0, 0, -1, 0, 1, 0}, /* -z: (x, -z, y) */
    {0, 1, 0, -1, 0, 0, 0, 0, 1}, /* -x: (y, -x, z) */
};
static const char *const up_names[SVO_VIEW_UP_COUNT] = {"+y", "+z", "+x", "-y", "-z", "-x"};

const char *svo_view_up_name(int up)
{
    return up >= 0 && up < SVO_VIEW_UP_COUNT ? up_names[up] : NULL;
}

int svo_view_up_parse(const char *name)
{
    for (int u = 0; name && u < SVO_VIEW_UP_COUNT; u++)
        if (strcmp(name, up_names[u]) == 0)
            return u;
    return -1;
}

/* Inverse of the affine map [m | m(9..11)] given as rows of 3x4; 0 when singular. */
static int invert_affine(const double m[12], double out[12])
{
    double a = m[0], b = m[1], c = m[2], d = m[4], e = m[5], f = m[6], g = m[8], h = m[9],
           i = m[10];
    double co[9] = {e * i - f * h, c * h - b * i, b * f - c * e,
                    f * g - d * i, a * i - c * g, c * d - a * f,
                    d * h - e * g, b * g - a * h, a * e - b * d};
    double det = a * co[0] + b * co[3] + c * co[6];
    if (!(fabs(det) > 0.0) || !isfinite(det))
        return 0;
    for (int r = 0; r < 3; r++) {
        for (int k = 0; k < 3; k++)
            out[4 * r + k] = co[3 * r + k] / det;
        out[4 * r + 3] = -(out[4 * r] * m[3] + out[4 * r + 1] * m[7] + out[4 * r + 2] * m[11]);
    }
    return 1;
}

svo_status svo_view_place(const svo_packed *p, const svo_view_place_options *opt,
                          svo_view_placement *out, svo_error *err)
{
    if (!p || !out)
        return svo_error_set(err, SVO_ERR_ARG, "svo_view_place: NULL argument");
    svo_view_place_options o = {0};
    if (opt)
        o = *opt;
    if (o.up < 0 || o.up >= SVO_VIEW_UP_COUNT)
        return svo_error_set(err, SVO_ERR_ARG, "up axis %d is not one of +-x, +-y, +-z", o.up);
    double volume_size = o.volume_size > 0.0 ? o.volume_size : SVO_VIEW_DEFAULT_VOLUME_SIZE;
    if (!isfinite(volume_size))
        return svo_error_set(err, SVO_ERR_ARG, "volume size is not finite");

    /* The turned world map R A, R t; the box as svo_packed_update_world_box makes it, so an
     * unturned volume's box is the file's world box to the bit. */
    const double *r = up_rotation[o.up], *g = p->index_to_world;
    double w[12], bmin[3], bmax[3], e[3];
    for (int row = 0; row < 3; row++) {
        for (int k = 0; k < 4; k++)
            w[4 * row + k] = r[3 * row] * g[k] + r[3 * row + 1] * g[4 + k] + r[3 * row + 2] * g[8 + k];
        bmin[row] = bmax[row] = w[4 * row + 3];
        for (int a = 0; a < 3; a++) {
            if (p->dims[a] < 1)
                return svo_error_set(err, SVO_ERR_FORMAT, "data axis %d is empty", a);
            double c0 = ((double)p->index_min[a] - 0.5) * w[4 * row + a];
            double c1 = ((double)p->index_min[a] + (double)p->dims[a] - 0.5) * w[4 * row + a];
            bmin[row] += c0 < c1 ? c0 : c1;
            bmax[row] += c0 < c1 ? c1 : c0;
        }
        e[row] = bmax[row] - bmin[row];
        if (!(e[row] > 0.0) || !isfinite(e[row]))
            return svo_error_set(err, SVO_ERR_FORMAT, "world box axis %d is empty or not finite",
                                 row);
        /* Lattice point u is index index_min + u - 1/2. */
        for (int a = 0; a < 3; a++)
            w[4 * row + 3] += w[4 * row + a] * ((double)p->index_min[a] - 0.5);
    }
    double longest = fmax(e[0], fmax(e[1], e[2]));

    memset(out, 0, sizeof *out);
    double scale = 1.0, offset[3] = {0.0, 0.0, 0.0};
    out->extent = longest;
    if (!o.world_units) {
        scale = volume_size / longest;
        out->extent = volume_size;
        for (int a = 0; a < 3; a++)
            offset[a] = -scale * 0.5 * (bmin[a] + bmax[a]);
        offset[1] += volume_size / 8.0 + scale * e[1] / 2.0;
    }
    for (int row = 0; row < 3; row++) {
        for (int k = 0; k < 4; k++)
            out->to_scene[4 * row + k] = scale * w[4 * row + k];
        out->to_scene[4 * row + 3] += offset[row];
        out->box_min[row] = scale * bmin[row] + offset[row];
        out->box_max[row] = scale * bmax[row] + offset[row];
        out->centre[row] = 0.5 * (out->box_min[row] + out->box_max[row]);
    }
    for (int a = 0; a < 3; a++)
        out->cell[a] = sqrt(out->to_scene[a] * out->to_scene[a] +
                            out->to_scene[4 + a] * out->to_scene[4 + a] +
                            out->to_scene[8 + a] * out->to_scene[8 + a]);
    if (!invert_affine(out->to_scene, out->to_lattice))
        return svo_error_set(err, SVO_ERR_FORMAT, "the volume's transform is singular");
    memcpy(out->smoke_min, out->box_min, sizeof out->smoke_min);
    memcpy(out->smoke_max, out->box_max, sizeof out->smoke_max);
    out->has_smoke = svo_view_active_box(p, out->to_scene, out->smoke_min, out->smoke_max);
    double v = out->extent;
    out->platform_h[0] = v;
    out->platform_h[1] = v / 32.0;
    out->platform_h[2] = v;
    out->platform_c[0] = out->centre[0];
    out->platform_c[2] = out->centre[2];
    /* The platform's top face is the smoke's lowest point, so smoke stands on it however
     * much empty space its grid has below (svo_render_pixel relies on no smoke lying under
     * that face). */
    out->platform_c[1] = out->smoke_min[1] - v / 32.0;
    for (int k = 0; k < 12; k++)
        if (!isfinite(out->to_scene[k]) || !isfinite(out->to_lattice[k]))
            return svo_error_set(err, SVO_ERR_FORMAT, "the volume's placement does not fit in doubles");
    if (!finite3(out->box_min) || !finite3(out->box_max))
        return svo_error_set(err, SVO_ERR_FORMAT, "world box does not fit in doubles");
    return SVO_OK;
}

/* The extremes over the lattice box [lo, hi] of row r of the affine map m. */
static void affine_range(const double m[12], int r, const double lo[3], const double hi[3],
                         double *out_min, double *out_max)
{
    double a = m[4 * r + 3], b = m[4 * r + 3];
    for (int k = 0; k < 3; k++) {
        double c = m[4 * r + k];
        a += c * (c >= 0.0 ? lo[k] : hi[k]);
        b += c * (c >= 0.0 ? hi[k] : lo[k]);
    }
    *out_min = a;
    *out_max = b;
}

int svo_view_active_box(const svo_packed *p, const double m[12], double lo[3], double hi[3])
{
    /* Each stack frame is one group of 8 at level sp + 1, whose parent's cube has its
     * lattice corner at org[sp]; its children have edge 2^(depth - level). */
    size_t base[SVO_MAX_DEPTH + 1];
    int next[SVO_MAX_DEPTH + 1];
    double org[SVO_MAX_DEPTH + 1][3];
    double blo[3] = {INFINITY, INFINITY, INFINITY}, bhi[3] = {-INFINITY, -INFINITY, -INFINITY};
    int found = 0, sp = 0, depth = p ? (int)p->depth : 0;
    base[0] = 0;
    next[0] = 0;
    org[0][0] = org[0][1] = org[0][2] = 0.0;
    while (p && p->nodes && depth >= 1 && depth <= SVO_MAX_DEPTH && sp >= 0) {
        if (next[sp] == 8) {
            sp--;
            continue;
        }
        int k = next[sp]++;
        int32_t v = p->nodes[base[sp] + (size_t)k];
        if (v == 0)
            continue;
        double edge = ldexp(1.0, depth - (sp + 1)), c0[3], c1[3];
        int outside = 0;
        for (int a = 0; a < 3; a++) {
            c0[a] = org[sp][a] + ((k >> (2 - a)) & 1) * edge;
            c1[a] = fmin(c0[a] + edge, (double)p->dims[a]); /* clipped to the data's cells */
            outside |= !(c0[a] < c1[a]);
        }
        if (outside)
            continue;
        double mn[3], mx[3];
        int widens = 0;
        for (int r = 0; r < 3; r++) {
            affine_range(m, r, c0, c1, &mn[r], &mx[r]);
            widens |= mn[r] < blo[r] || mx[r] > bhi[r];
        }
        if (!widens)
            continue; /* nothing inside this cube can widen the box */
        if (v < 0) {
            found = 1;
            for (int r = 0; r < 3; r++) {
                blo[r] = fmin(blo[r], mn[r]);
                bhi[r] = fmax(bhi[r], mx[r]);
            }
        } else if (sp + 1 < depth && (size_t)v + 8 <= p->int_count) {
            sp++;
            base[sp] = (size_t)v;
            next[sp] = 0;
            memcpy(org[sp], c0, sizeof c0);
        }
    }
    if (!found)
        return 0;
    memcpy(lo, blo, sizeof blo);
    memcpy(hi, bhi, sizeof bhi);
    return 1;
}

/* Widens [lo, hi] (pixel coordinates, i or j) by the projection of the eye-relative scene
 * point q; 0 when q is not in front of the eye (no bound then). */
static int rect_add(const svo_scene *sc, const double q[3], double lo[2], double hi[2])
{
    double z = q[0] * sc->cam_fwd.x + q[1] * sc->cam_fwd.y + q[2] * sc->cam_fwd.z;
    double r = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    if (!(z > 1e-3 * r) || !isfinite(r))
        return 0;
    double sx = (q[0] * sc->cam_right.x + q[1] * sc->cam_right.y + q[2] * sc->cam_right.z) / z;
    double sy = (q[0] * sc->cam_up.x + q[1] * sc->cam_up.y + q[2] * sc->cam_up.z) / z;
    /* svo_camera_ray's sx = (2 i + 1 - W) / W * cam_right.w, sy = (H - 2 j - 1) / H * cam_up.w */
    double w = sc->image.x, h = sc->image.y;
    double pi = (sx / sc->cam_right.w * w + w - 1.0) / 2.0;
    double pj = (h - 1.0 - sy / sc->cam_up.w * h) / 2.0;
    lo[0] = fmin(lo[0], pi);
    hi[0] = fmax(hi[0], pi);
    lo[1] = fmin(lo[1], pj);
    hi[1] = fmax(hi[1], pj);
    return isfinite(pi) && isfinite(pj);
}

/* Widens the bounds by the 8 corners of the eye-relative scene box c +- e, each grown by
 * a margin: the box's projection lies in their corners' (it is convex and in front). */
static int rect_add_box(const svo_scene *sc, const double c[3], const double e[3],
                        double lo[2], double hi[2])
{
    double far = 0.0;
    for (int a = 0; a < 3; a++)
        far += (fabs(c[a]) + fabs(e[a])) * (fabs(c[a]) + fabs(e[a]));
    /* The sphere tracer's hit is sdf < EPSILON t (params.w), the slab tests round by
     * 1e-6 of t or so: 1e-3 of the farthest corner's distance covers both. */
    double grow = (1e-3 + 4.0 * fabs(sc->params.w)) * sqrt(far);
    for (int k = 0; k < 8; k++) {
        double q[3];
        for (int a = 0; a < 3; a++)
            q[a] = c[a] + ((k >> a) & 1 ? 1.0 : -1.0) * (e[a] + grow);
        if (!rect_add(sc, q, lo, hi))
            return 0;
    }
    return 1;
}

void svo_view_pixel_rect(const svo_scene *sc, int rect[4])
{
    int w = sc->image.x, h = sc->image.y;
    rect[0] = 0;
    rect[1] = 0;
    rect[2] = w - 1;
    rect[3] = h - 1;
    double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    /* The volume's lattice box in the scene: its corners by the inverse of lat_x/y/z (the
     * scene's own floats, so a scene changed after svo_view_scene_fill is bounded as it
     * is), from the eye's lattice point. */
    double m[12] = {sc->lat_x.x, sc->lat_x.y, sc->lat_x.z, 0.0, sc->lat_y.x, sc->lat_y.y,
                    sc->lat_y.z, 0.0, sc->lat_z.x, sc->lat_z.y, sc->lat_z.z, 0.0};
    double inv[12];
    if (!invert_affine(m, inv))
        return;
    double eye[3] = {sc->lat_x.w, sc->lat_y.w, sc->lat_z.w};
    double dmin[3] = {sc->data_min.x, sc->data_min.y, sc->data_min.z};
    double dmax[3] = {sc->data_max.x, sc->data_max.y, sc->data_max.z};
    for (int k = 0; k < 8; k++) {
        double p[3], q[3];
        for (int a = 0; a < 3; a++)
            p[a] = ((k >> a) & 1 ? dmax[a] : dmin[a]) - eye[a];
        for (int a = 0; a < 3; a++)
            q[a] = inv[4 * a] * p[0] + inv[4 * a + 1] * p[1] + inv[4 * a + 2] * p[2];
        /* Each corner as a box of its own, so the margin grows it as it grows the platform. */
        double zero[3] = {0.0, 0.0, 0.0};
        if (!rect_add_box(sc, q, zero, lo, hi))
            return;
    }
    if (sc->platform_c.w == 0.0f) {
        double c[3] = {sc->platform_c.x, sc->platform_c.y, sc->platform_c.z};
        double e[3] = {sc->platform_h.x, sc->platform_h.y, sc->platform_h.z};
        if (!rect_add_box(sc, c, e, lo, hi))
            return;
    }
    /* Two pixels more on each side for the rounding of the rays' own directions. */
    double i0 = floor(lo[0]) - 2.0, i1 = ceil(hi[0]) + 2.0;
    double j0 = floor(lo[1]) - 2.0, j1 = ceil(hi[1]) + 2.0;
    rect[0] = i0 > 0.0 ? (i0 < w ? (int)i0 : w) : 0;
    rect[1] = j0 > 0.0 ? (j0 < h ? (int)j0 : h) : 0;
    rect[2] = i1 < w - 1.0 ? (i1 >= -1.0 ? (int)i1 : -1) : w - 1;
    rect[3] = j1 < h - 1.0 ? (j1 >= -1.0 ? (int)j1 : -1) : h - 1;
}

double svo_view_default_sigma(const svo_packed *p, const svo_view_placement *pl)
{
    double mean;
    svo_view_density_stats(p, &mean, NULL);
    if (!(mean > 0.0))
        return 1.0 / pl->extent;
    return 2.0 / (mean * pl->extent);
}

double svo_view_tau_stop(int composite)
{
    /* opacity > 0.999: 1 - exp(-tau) > 0.999 <=> tau > ln(1000); min(1, tau) > 0.999. */
    return composite == SVO_COMPOSITE_THESIS ? 0.999 : log(1000.0);
}

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double norm(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0.0) {
        v[0] /= l;
        v[1] /= l;
        v[2] /= l;
    }
    return l;
}

/* Aims the camera of st (its image size and fov set) along the three-quarter view so the
 * corners of the box [lo, hi] project into the middle SVO_VIEW_FRAME_FILL of the image
 * (whichever of height and width binds), centred. A corner at camera coordinates (x, y, z)
 * relative to the target, seen from distance D, lands at x / ((z + D) tan_x): the least D
 * that keeps every corner inside is a maximum over corners; moving the target across the
 * view centres the projected box, a few rounds because perspective moves it again. */
static void frame_box(const double lo[3], const double hi[3], svo_view_state *st)
{
    const double away[3] = {1.45, 0.65, 2.6}; /* eye - target, the three-quarter view */
    double len = sqrt(away[0] * away[0] + away[1] * away[1] + away[2] * away[2]);
    double fwd[3] = {-away[0] / len, -away[1] / len, -away[2] / len};
    const double up_world[3] = {0.0, 1.0, 0.0};
    double right[3], up[3];
    cross(fwd, up_world, right);
    norm(right);
    cross(right, fwd, up);
    norm(up);
    double ty = tan(st->fov_deg * M_PI / 360.0) * SVO_VIEW_FRAME_FILL;
    double tx = st->width > 0 && st->height > 0 ? ty * (double)st->width / (double)st->height : ty;
    double target[3], diag = 0.0, dist = 0.0;
    for (int a = 0; a < 3; a++) {
        target[a] = 0.5 * (lo[a] + hi[a]);
        diag += (hi[a] - lo[a]) * (hi[a] - lo[a]);
    }
    diag = sqrt(diag);
    for (int round = 0; round < 4; round++) {
        double cam[8][3];
        dist = 1e-3 * diag;
        for (int c = 0; c < 8; c++) {
            double rel[3];
            for (int a = 0; a < 3; a++)
                rel[a] = ((c >> a) & 1 ? hi[a] : lo[a]) - target[a];
            cam[c][0] = rel[0] * right[0] + rel[1] * right[1] + rel[2] * right[2];
            cam[c][1] = rel[0] * up[0] + rel[1] * up[1] + rel[2] * up[2];
            cam[c][2] = rel[0] * fwd[0] + rel[1] * fwd[1] + rel[2] * fwd[2];
            /* In front of the eye, and inside the view across and up. */
            dist = fmax(dist, 1e-3 * diag - cam[c][2]);
            dist = fmax(dist, fabs(cam[c][0]) / tx - cam[c][2]);
            dist = fmax(dist, fabs(cam[c][1]) / ty - cam[c][2]);
        }
        if (round == 3)
            break;
        /* The projected box's middle, moved to the image's centre. */
        double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
        for (int c = 0; c < 8; c++) {
            double z = cam[c][2] + dist;
            xmin = fmin(xmin, cam[c][0] / z);
            xmax = fmax(xmax, cam[c][0] / z);
            ymin = fmin(ymin, cam[c][1] / z);
            ymax = fmax(ymax, cam[c][1] / z);
        }
        double sx = 0.5 * (xmin + xmax) * dist, sy = 0.5 * (ymin + ymax) * dist;
        for (int a = 0; a < 3; a++)
            target[a] += sx * right[a] + sy * up[a];
    }
    for (int a = 0; a < 3; a++) {
        st->target[a] = target[a];
        st->eye[a] = target[a] - dist * fwd[a];
    }
}

void svo_view_state_defaults(svo_view_state *st, const svo_view_placement *pl,
                             const svo_packed *p, int width, int height)
{
    memset(st, 0, sizeof *st);
    st->width = width;
    st->height = height;
    st->fov_deg = SVO_VIEW_DEFAULT_FOV;
    /* The light above S, to the camera's left and a little behind, so the shadow falls to
     * the right of the smoke's foot and a little forward (the offsets scale with S). */
    const double *lo = pl->smoke_min, *hi = pl->smoke_max;
    double size = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
    st->light[0] = 0.5 * (lo[0] + hi[0]) - 0.62 * size;
    st->light[1] = hi[1] + 1.6 * size;
    st->light[2] = 0.5 * (lo[2] + hi[2]) + 0.12 * size;
    frame_box(lo, hi, st);
    st->sigma_scale = svo_view_default_sigma(p, pl);
    st->step = SVO_VIEW_DEFAULT_STEP;
    st->mode = SVO_MODE_OCTREE;
    st->traversal = SVO_TRAVERSAL_REVELLES;
    st->composite = SVO_COMPOSITE_BEER;
    st->shadows = SVO_SHADOWS_RAY;
    st->lighting = SVO_LIGHTING_DEFAULT;
    st->light_dir[1] = 1.0;
    st->albedo = SVO_VIEW_DEFAULT_ALBEDO;
    for (int a = 0; a < 3; a++) {
        st->light_color[a] = 1.0;
        st->ambient[a] = SVO_VIEW_DEFAULT_AMBIENT;
    }
    st->background[0] = 0.18;
    st->background[1] = 0.22;
    st->background[2] = 0.30;
}

static svo_vec4 v4(double x, double y, double z, double w)
{
    svo_vec4 r;
    r.x = (float)x;
    r.y = (float)y;
    r.z = (float)z;
    r.w = (float)w;
    return r;
}

static svo_vec4 v4a(const double a[3], double w) { return v4(a[0], a[1], a[2], w); }

/* An extinction factor as a finite float: the shader caps sigma * density at
 * SVO_MAX_EXTINCTION anyway, so anything past 1e38 renders the same. */
static double finite_float(double x) { return x < 1e38 ? x : 1e38; }

/* 1 when v's components are finite, >= 0 and fit in a float. */
static int colour_ok(const double v[3])
{
    for (int a = 0; a < 3; a++)
        if (!(v[a] >= 0.0 && v[a] <= 1e38))
            return 0;
    return 1;
}

/* The lighting settings' ranges (svo_view_state); NULL when they hold, else what is wrong. */
static const char *lighting_problem(const svo_view_state *st)
{
    if (st->lighting != SVO_LIGHTING_ABSORB && st->lighting != SVO_LIGHTING_SCATTER)
        return "the lighting is not absorb or scatter";
    if (st->shadows != SVO_SHADOWS_OFF && st->shadows != SVO_SHADOWS_RAY &&
        st->shadows != SVO_SHADOWS_CACHE)
        return "the shadow method is not off, ray or cache";
    if (!(st->albedo >= 0.0 && st->albedo <= 1.0))
        return "the albedo is not in 0..1";
    if (!(st->phase_g >= -0.99 && st->phase_g <= 0.99))
        return "the phase's g is not in -0.99..0.99";
    if (!colour_ok(st->light_color) || !colour_ok(st->ambient) || !colour_ok(st->background))
        return "a light, ambient or background colour is not finite and >= 0";
    double l2 = st->light_dir[0] * st->light_dir[0] + st->light_dir[1] * st->light_dir[1] +
                st->light_dir[2] * st->light_dir[2];
    if (st->directional && !(l2 > 0.0 && isfinite(l2)))
        return "the light's direction is zero or not finite";
    if (!(st->shadow_step >= 0.0) || !isfinite(st->shadow_step))
        return "the shadow step is not finite and >= 0";
    return NULL;
}

/* What the shadow cache's rebuild reads (svo_shadow_cache.h): the lattice-to-scene map,
 * the point light in lattice space relative to the anchor (in double, as the eye's), and
 * texture mode's T_light texture's box. */
static void fill_cache(const svo_view_placement *pl, const svo_view_state *st, const svo_packed *p,
                       const double anchor[3], svo_scene *out)
{
    const double *m = pl->to_scene, *u = pl->to_lattice;
    out->to_scene_x = v4(m[0], m[1], m[2], 0.0);
    out->to_scene_y = v4(m[4], m[5], m[6], 0.0);
    out->to_scene_z = v4(m[8], m[9], m[10], 0.0);
    double ll[3];
    for (int a = 0; a < 3; a++)
        ll[a] = u[4 * a] * st->light[0] + u[4 * a + 1] * st->light[1] + u[4 * a + 2] * st->light[2] +
                u[4 * a + 3] - anchor[a];
    out->lat_light = v4(ll[0], ll[1], ll[2], 0.0);
    int32_t td[3] = {1, 1, 1};
    int edge = 1;
    svo_shadow_cache_texture_size(p->dims, td, &edge, NULL); /* a valid tree's dims are >= 1 */
    out->tlight_box = v4(1.0 / ((double)edge * td[0]), 1.0 / ((double)edge * td[1]),
                         1.0 / ((double)edge * td[2]), edge);
}

/* The lighting half of the uniform block (light, lighting, light_color, ambient, shadow,
 * background and the shadow switch); lt is the point light relative to the eye. */
static void fill_lighting(const svo_view_state *st, const double lt[3], svo_scene *out)
{
    double dir[3] = {st->light_dir[0], st->light_dir[1], st->light_dir[2]};
    norm(dir);
    out->light = st->directional ? v4a(dir, 0.0) : v4a(lt, 0.0);
    out->background = v4a(st->background, 1.0);
    out->lighting.x = st->lighting;
    out->lighting.y = st->directional ? SVO_LIGHT_DIRECTIONAL : SVO_LIGHT_POINT;
    out->light_color = v4a(st->light_color, st->phase_g);
    out->ambient = v4a(st->ambient, st->albedo);
    double shadow_step = st->shadow_step > 0.0 ? st->shadow_step : 2.0 * st->step;
    out->shadow = v4(shadow_step, st->no_ray_stop ? SVO_VIEW_NO_RAY_STOP : SVO_SHADOW_TAU_STOP,
                     0.0, 0.0);
    out->image.z = st->shadows;
}

svo_status svo_view_scene_fill(const svo_view_placement *pl, const svo_view_state *st,
                               const svo_packed *p, svo_scene *out, svo_error *err)
{
    if (!finite3(st->eye) || !finite3(st->target) || !finite3(st->light))
        return svo_error_set(err, SVO_ERR_ARG, "camera or light position is not finite");
    const char *problem = lighting_problem(st);
    if (problem)
        return svo_error_set(err, SVO_ERR_ARG, "%s", problem);
    if (st->width < 1 || st->height < 1)
        return svo_error_set(err, SVO_ERR_ARG, "image size %dx%d is empty", st->width,
                             st->height);
    double fwd[3] = {st->target[0] - st->eye[0], st->target[1] - st->eye[1],
                     st->target[2] - st->eye[2]};
    double dist = norm(fwd);
    if (!(dist > 0.0))
        return svo_error_set(err, SVO_ERR_ARG, "eye and target are the same point");
    const double up_world[3] = {0.0, 1.0, 0.0};
    double right[3], up[3];
    cross(fwd, up_world, right);
    if (norm(right) < 1e-12) {
        right[0] = 1.0;
        right[1] = 0.0;
        right[2] = 0.0;
    }
    cross(right, fwd, up);
    norm(up);
    double th = tan(st->fov_deg * M_PI / 360.0);
    double aspect = (double)st->width / (double)st->height;

    memset(out, 0, sizeof *out);
    /* Far enough to reach the platform's far corner from anywhere near the scene. */
    double far_t = dist + 20.0 * pl->extent;
    out->cam_right = v4a(right, th * aspect);
    out->cam_up = v4a(up, th);
    out->cam_fwd = v4a(fwd, far_t);

    /* The eye in lattice space, in double, and the anchor: its voxel, clamped to the root
     * so that the box's corners relative to it are small integers, exact in float. */
    double n = ldexp(1.0, (int)p->depth), eye_lat[3], anchor[3];
    const double *m = pl->to_lattice;
    for (int a = 0; a < 3; a++) {
        eye_lat[a] = m[4 * a] * st->eye[0] + m[4 * a + 1] * st->eye[1] + m[4 * a + 2] * st->eye[2] +
                     m[4 * a + 3];
        anchor[a] = fmin(fmax(floor(eye_lat[a]), 0.0), n);
    }
    out->lat_x = v4(m[0], m[1], m[2], eye_lat[0] - anchor[0]);
    out->lat_y = v4(m[4], m[5], m[6], eye_lat[1] - anchor[1]);
    out->lat_z = v4(m[8], m[9], m[10], eye_lat[2] - anchor[2]);
    double lf[3], lr[3], lu[3];
    for (int a = 0; a < 3; a++) {
        lf[a] = m[4 * a] * fwd[0] + m[4 * a + 1] * fwd[1] + m[4 * a + 2] * fwd[2];
        lr[a] = m[4 * a] * right[0] + m[4 * a + 1] * right[1] + m[4 * a + 2] * right[2];
        lu[a] = m[4 * a] * up[0] + m[4 * a + 1] * up[1] + m[4 * a + 2] * up[2];
    }
    out->lat_fwd = v4a(lf, 0.0);
    out->lat_right = v4a(lr, 0.0);
    out->lat_up = v4a(lu, 0.0);
    out->data_min = v4(-anchor[0], -anchor[1], -anchor[2], 0.0);
    out->data_max = v4(p->dims[0] - anchor[0], p->dims[1] - anchor[1], p->dims[2] - anchor[2], 0.0);
    out->root_max = v4(n - anchor[0], n - anchor[1], n - anchor[2], 0.0);
    out->cell = v4(1.0, 1.0, 1.0, finite_float(st->sigma_scale * p->value_scale));
    double pc[3], lt[3];
    for (int a = 0; a < 3; a++) {
        pc[a] = pl->platform_c[a] - st->eye[a];
        lt[a] = st->light[a] - st->eye[a];
    }
    out->platform_c = v4a(pc, st->volume_only ? 1.0 : 0.0);
    out->platform_h = v4a(pl->platform_h, 0.0);
    /* Scatter lighting is Beer-Lambert by construction: its rays stop at opacity 0.999. */
    int composite = st->lighting == SVO_LIGHTING_SCATTER ? SVO_COMPOSITE_BEER : st->composite;
    out->params = v4(finite_float(st->sigma_scale), st->step,
                     st->no_ray_stop ? SVO_VIEW_NO_RAY_STOP : svo_view_tau_stop(composite),
                     SVO_VIEW_EPSILON);
    out->smoke = v4(0.92, 0.92, 0.94, 1.0);
    out->albedo = v4(0.80, 0.72, 0.58, 0.25);
    out->mode.x = st->mode;
    out->mode.y = st->traversal;
    out->mode.z = st->composite;
    out->mode.w = (int32_t)p->depth;
    out->image.x = st->width;
    out->image.y = st->height;
    out->image.w = p->int_count <= (size_t)INT32_MAX ? (int32_t)p->int_count : INT32_MAX;
    fill_lighting(st, lt, out);
    fill_cache(pl, st, p, anchor, out);
    if (!(st->lod >= 0.0 && st->lod <= SVO_VIEW_MAX_LOD))
        return svo_error_set(err, SVO_ERR_ARG, "--lod: %g is not allowed (allowed: 0..%g)", st->lod,
                             SVO_VIEW_MAX_LOD);
    double cell = fmax(pl->cell[0], fmax(pl->cell[1], pl->cell[2]));
    if (st->lod > 0.0 && st->mode == SVO_MODE_OCTREE && st->traversal == SVO_TRAVERSAL_LATTICE)
        out->shadow.z = finite_float(st->lod * 2.0 * th / (double)st->height / cell);
    return SVO_OK;
}

svo_status svo_view_node_means(const svo_packed *p, float **out, size_t *count, svo_error *err)
{
    size_t n = svo_node_mean_count(p->int_count);
    float *m = malloc((n ? n : 1) * sizeof *m);
    if (!m)
        return svo_error_set(err, SVO_ERR_NOMEM, "--lod: out of memory for %zu node means", n);
    svo_node_means_fill(p->nodes, p->int_count, m);
    *out = m;
    *count = n;
    return SVO_OK;
}

svo_status svo_view_make_texels(const svo_packed *p, int half, float **out, svo_error *err)
{
    *out = NULL;
    uint64_t n = (uint64_t)p->dims[0] * (uint64_t)p->dims[1] * (uint64_t)p->dims[2];
    if (n == 0 || n > SIZE_MAX / sizeof(float))
        return svo_error_set(err, SVO_ERR_LIMIT, "texture mode: %dx%dx%d voxels do not fit in memory",
                             p->dims[0], p->dims[1], p->dims[2]);
    /* A small file can hold a huge sparse grid: refuse before allocating, with the bytes. */
    const uint64_t max_bytes = (uint64_t)8 << 30;
    if (n * sizeof(float) > max_bytes)
        return svo_error_set(err, SVO_ERR_LIMIT,
                             "texture mode: %dx%dx%d voxels would need %llu bytes of texels, "
                             "over the limit of %llu; use --mode octree",
                             p->dims[0], p->dims[1], p->dims[2],
                             (unsigned long long)(n * sizeof(float)), (unsigned long long)max_bytes);
    float *t = malloc((size_t)n * sizeof(float));
    if (!t)
        return svo_error_set(err, SVO_ERR_NOMEM,
                             "texture mode: no memory for %dx%dx%d floats (%.1f MiB)",
                             p->dims[0], p->dims[1], p->dims[2],
                             (double)n * 4.0 / 1048576.0);
    svo_status s = svo_packed_decode(p, t, (size_t)n, err);
    if (s != SVO_OK) {
        free(t);
        return s;
    }
    if (half)
        for (uint64_t i = 0; i < n; i++)
            t[i] = svo_view_half_to_float(svo_view_float_to_half(t[i]));
    *out = t;
    return SVO_OK;
}

uint16_t svo_view_float_to_half(float f)
{
    uint32_t x;
    memcpy(&x, &f, sizeof x);
    uint16_t sign = (uint16_t)((x >> 16) & 0x8000u);
    uint32_t exp = (x >> 23) & 0xffu;
    uint32_t mant = x & 0x7fffffu;
    if (exp == 255)
        return (uint16_t)(sign | 0x7c00u | (mant ? 0x200u : 0u));
    int e = (int)exp - 127 + 15;
    /* Densities beyond the largest half (65504) clamp to it rather than become infinite. */
    if (e >= 31)
        return (uint16_t)(sign | 0x7bffu);
    if (e <= 0) {
        if (e < -10)
            return sign;
        mant |= 0x800000u;
        int shift = 14 - e;
        uint32_t h = mant >> shift;
        uint32_t rem = mant & ((1u << shift) - 1u);
        uint32_t halfway = 1u << (shift - 1);
        if (rem > halfway || (rem == halfway && (h & 1u)))
            h++;
        return (uint16_t)(sign | h);
    }
    uint32_t h = ((uint32_t)e << 10) | (mant >> 13);
    uint32_t rem = mant & 0x1fffu;
    if (rem > 0x1000u || (rem == 0x1000u && (h & 1u)))
        h++;
    if (h >= 0x7c00u)
        h = 0x7bffu;
    return (uint16_t)(sign | h);
}

float svo_view_half_to_float(uint16_t h)
{
    uint32_t sign = (uint32_t)(h & 0x8000u) << 16;
    uint32_t exp = (h >> 10) & 0x1fu;
    uint32_t mant = h & 0x3ffu;
    uint32_t x;
    if (exp == 0) {
        if (mant == 0) {
            x = sign;
        } else {
            /* Subnormal: normalize. */
            int e = -1;
            do {
                e++;
                mant <<= 1;
            } while (!(mant & 0x400u));
            mant &= 0x3ffu;
            x = sign | ((uint32_t)(127 - 15 - e) << 23) | (mant << 13);
        }
    } else if (exp == 31) {
        x = sign | 0x7f800000u | (mant << 13);
    } else {
        x = sign | ((exp - 15 + 127) << 23) | (mant << 13);
    }
    float f;
    memcpy(&f, &x, sizeof f);
    return f;
}

void svo_view_orbit(svo_view_state *st, double yaw, double pitch)
{
    double v[3] = {st->eye[0] - st->target[0], st->eye[1] - st->target[1],
                   st->eye[2] - st->target[2]};
    double r = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(r > 0.0))
        return;
    double az = atan2(v[0], v[2]) + yaw;
    double el = asin(fmax(-1.0, fmin(1.0, v[1] / r))) + pitch;
    const double lim = 89.0 * M_PI / 180.0;
    el = fmax(-lim, fmin(lim, el));
    st->eye[0] = st->target[0] + r * cos(el) * sin(az);
    st->eye[1] = st->target[1] + r * sin(el);
    st->eye[2] = st->target[2] + r * cos(el) * cos(az);
}

void svo_view_zoom(svo_view_state *st, double factor)
{
    for (int a = 0; a < 3; a++)
        st->eye[a] = st->target[a] + (st->eye[a] - st->target[a]) * factor;
}

/* The occupancy block in parts of whole words of bytes (so no part writes another's
 * padding), one a thread. */
typedef struct mask_job {
    const int32_t *nodes;
    size_t groups, piece;
    uint8_t *masks;
} mask_job;

static void mask_part(void *ctx, int i)
{
    mask_job *j = ctx;
    size_t g0 = (size_t)i * j->piece;
    if (g0 < j->groups) {
        size_t n = j->groups - g0 < j->piece ? j->groups - g0 : j->piece;
        svo_node_mask_fill(j->nodes + 8 * g0, 8 * n, j->masks + g0);
    }
}

svo_status svo_view_node_masks(const svo_packed *p, uint8_t **out, size_t *bytes, svo_error *err)
{
    size_t n = svo_node_mask_bytes(p->int_count);
    uint8_t *m = calloc(n ? n : 4, 1);
    if (!m)
        return svo_error_set(err, SVO_ERR_NOMEM, "out of memory for %zu occupancy bytes", n);
    size_t groups = p->int_count / 8;
    int threads = groups < ((size_t)1 << 17) ? 1 : svo_parallel_threads();
    mask_job j = {p->nodes, groups, (groups / (size_t)threads + 4) / 4 * 4, m};
    svo_parallel_for(threads, mask_part, &j);
    *out = m;
    *bytes = n;
    return SVO_OK;
}
