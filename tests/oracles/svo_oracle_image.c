/* svo_oracle_image.c - see svo_oracle_image.h. */
#include "svo_oracle_image.h"

#include <png.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* strict: svo-view's own form only (scale -1, nothing after the data). */
static float *read_pfm(const char *path, int channels, int strict, int *w, int *h)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return NULL;
    char magic[3] = {0};
    double scale = 0;
    float *img = NULL;
    const char *want = channels == 3 ? "PF" : "Pf";
    if ((channels == 1 || channels == 3) &&
        fscanf(fp, "%2s %d %d %lf", magic, w, h, &scale) == 4 && !strcmp(magic, want) &&
        fgetc(fp) == '\n' && *w > 0 && *h > 0 && *w <= 65536 && *h <= 65536 && scale != 0.0 &&
        (!strict || scale == -1.0)) {
        size_t row = (size_t)channels * (size_t)*w;
        img = malloc(row * (size_t)*h * sizeof(float));
        for (int j = *h - 1; img && j >= 0; j--)
            if (fread(img + (size_t)j * row, sizeof(float), row, fp) != row) {
                free(img);
                img = NULL;
            }
        /* A negative scale means little-endian values. */
        uint16_t probe = 1;
        int host_le = *(unsigned char *)&probe == 1;
        for (size_t k = 0; img && host_le != (scale < 0.0) && k < row * (size_t)*h; k++) {
            unsigned char *b = (unsigned char *)&img[k], t0 = b[0], t1 = b[1];
            b[0] = b[3];
            b[1] = b[2];
            b[2] = t1;
            b[3] = t0;
        }
        if (strict && img && fgetc(fp) != EOF) {
            free(img);
            img = NULL;
        }
    }
    fclose(fp);
    return img;
}

float *svo_oracle_read_pfm(const char *path, int channels, int *w, int *h)
{
    return read_pfm(path, channels, 0, w, h);
}

float *svo_oracle_read_pfm_strict(const char *path, int channels, int *w, int *h)
{
    return read_pfm(path, channels, 1, w, h);
}

unsigned char *svo_oracle_read_png(const char *path, int *w, int *h)
{
    return svo_oracle_read_png_channels(path, 3, w, h);
}

unsigned char *svo_oracle_read_png_channels(const char *path, int channels, int *w, int *h)
{
    if (channels != 3 && channels != 4)
        return NULL;
    png_image im;
    memset(&im, 0, sizeof im);
    im.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&im, path))
        return NULL;
    im.format = channels == 4 ? PNG_FORMAT_RGBA : PNG_FORMAT_RGB;
    unsigned char *buf = malloc(PNG_IMAGE_SIZE(im));
    if (!buf || !png_image_finish_read(&im, NULL, buf, 0, NULL)) {
        free(buf);
        png_image_free(&im);
        return NULL;
    }
    *w = (int)im.width;
    *h = (int)im.height;
    return buf;
}
