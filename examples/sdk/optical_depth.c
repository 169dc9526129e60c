/* optical_depth.c - the SDK's example: open a .svo with libsvo and integrate a ray's optical
 * depth through its octree with the viewer's own traversal (svo_traverse.h, C and GLSL).
 *
 *   cc optical_depth.c $(pkg-config --cflags --libs svo) -o optical_depth
 *   ./optical_depth smoke.svo 12.5 40.5    # tau along +z through lattice point (x, y)
 *
 * Lattice space: voxel (i, j, k) of the data is the unit cube [i, i+1) x [j, j+1) x
 * [k, k+1), so tau is sum(density * length in voxels) with sigma 1.
 */
#include <stdio.h>
#include <stdlib.h>

#include <svo/svo_packed.h>
#include <svo/svo_traverse.h>

int main(int argc, char **argv)
{
    if (argc != 2 && argc != 4) {
        fprintf(stderr, "usage: optical_depth FILE.svo [X Y]\n");
        return 2;
    }
    svo_packed p = {0};
    svo_error err;
    if (svo_packed_read(argv[1], NULL, &p, NULL, &err) != SVO_OK) {
        fprintf(stderr, "optical_depth: %s\n", err.message);
        return 1;
    }
    float x = argc == 4 ? strtof(argv[2], NULL) : 0.5f * (float)p.dims[0];
    float y = argc == 4 ? strtof(argv[3], NULL) : 0.5f * (float)p.dims[1];
    float side = (float)(1u << p.depth);

    /* The scene in lattice space: the root's near corner at the origin, one unit per voxel. */
    svo_cpu_ctx ctx = {0};
    ctx.nodes = p.nodes;
    ctx.scene.data_max = (svo_vec4){(float)p.dims[0], (float)p.dims[1], (float)p.dims[2], 0.0f};
    ctx.scene.root_max = (svo_vec4){side, side, side, 0.0f};
    ctx.scene.cell = (svo_vec4){1.0f, 1.0f, 1.0f, (float)p.value_scale}; /* w: sigma * scale */
    ctx.scene.params.x = 1.0f;                                           /* sigma */
    ctx.scene.mode = (svo_ivec4){SVO_MODE_OCTREE, SVO_TRAVERSAL_DEFAULT, 0, (int32_t)p.depth};
    ctx.scene.image.w = (int32_t)p.int_count;

    svo_vec3 o = svo_v3(x, y, -1.0f), d = svo_v3(0.0f, 0.0f, 1.0f);
    svo_span s = svo_box_span(o, d, svo_xyz(ctx.scene.data_min), svo_xyz(ctx.scene.data_max));
    svo_march m = {0.0f, 0, 0};
    if (s.hit)
        m = svo_integrate_octree(&ctx, o, d, s.t0, s.t1, SVO_BIG);
    printf("tau %.9g leaves %d\n", m.tau, m.samples);
    svo_packed_free(&p);
    return 0;
}
