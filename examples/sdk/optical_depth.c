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

    /* The tree's own lattice: voxel (i, j, k) is the unit cube at (i, j, k); sigma 1. */
    svo_cpu_ctx ctx = {0};
    ctx.nodes = p.nodes;
    svo_cpu_lattice_scene(&ctx.scene, p.dims, (int)p.depth, p.int_count, 1.0, p.value_scale);

    svo_vec3 o = svo_v3(x, y, -1.0f), d = svo_v3(0.0f, 0.0f, 1.0f);
    svo_march m = svo_integrate_segment(&ctx, o, d, 0.0f, SVO_BIG, SVO_BIG);
    printf("tau %.9g leaves %d\n", m.tau, m.samples);
    svo_packed_free(&p);
    return 0;
}
