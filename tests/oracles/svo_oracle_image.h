/* svo_oracle_image.h - the images the references compare, read back independently of the
 * viewer's writers: PFM (1 or 3 channels) and 8-bit PNG. Shared by the tests and
 * svo-accuracy.
 *
 *   int w, h;
 *   float *tau = svo_oracle_read_pfm("tau.pfm", 1, &w, &h);      // w * h floats, top row first
 *   float *rgb = svo_oracle_read_pfm("radiance.pfm", 3, &w, &h);  // 3 w h floats
 *   float *own = svo_oracle_read_pfm_strict("tau.pfm", 1, &w, &h); // only as svo-view writes it
 *   unsigned char *px = svo_oracle_read_png("shot.png", &w, &h);  // 3 w h bytes, RGB
 *   unsigned char *pa = svo_oracle_read_png_channels("shot.png", 4, &w, &h); // RGBA
 *   free(tau); free(rgb); free(own); free(px); free(pa);
 */
#ifndef SVO_ORACLE_IMAGE_H
#define SVO_ORACLE_IMAGE_H

#ifdef __cplusplus
extern "C" {
#endif

/* A PFM of `channels` (1: "Pf", 3: "PF") channels in either byte order (the scale's sign),
 * rows top first; NULL when the file is missing, short or another kind. To free(). */
float *svo_oracle_read_pfm(const char *path, int channels, int *w, int *h);

/* The same, but only the form svo-view writes: scale -1 (little-endian) and nothing after
 * the data; NULL for anything else. */
float *svo_oracle_read_pfm_strict(const char *path, int channels, int *w, int *h);

/* An 8-bit PNG as RGB (3 bytes a pixel, top row first); NULL when it cannot be read. To
 * free(). Built with libpng, so only where the viewer is (SVO_WITH_VIEWER). */
unsigned char *svo_oracle_read_png(const char *path, int *w, int *h);

/* The same as RGB (channels 3) or RGBA (4, 4 bytes a pixel); NULL for other channels. */
unsigned char *svo_oracle_read_png_channels(const char *path, int channels, int *w, int *h);

#ifdef __cplusplus
}
#endif

#endif
