/* lit.h - svo-accuracy's reference of the lit image (issue 15) and its comparison.
 *
 *   if (argc > 1 && (!strcmp(argv[1], "lit") || !strcmp(argv[1], "lit-compare")))
 *       return svo_lit_command(argc, argv);   // the exit code: 0 ok, 1 files, 2 usage
 *
 * svo-accuracy lit renders the radiance of a --volume-only scene under issue 15's
 * single-scattering model (the one shaders/svo_scene.h renders), in double, with its own
 * camera rays, lattice walks and shadow walks; lit-compare measures a render against it.
 * The options are listed by `svo-accuracy lit --help` and in lit.c's opening comment.
 */
#ifndef SVO_ACCURACY_LIT_H
#define SVO_ACCURACY_LIT_H

/* argv[1] is "lit" or "lit-compare"; returns the process's exit code. */
int svo_lit_command(int argc, char **argv);

#endif
