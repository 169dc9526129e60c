/* svo_bytes.h - the little-endian fields every format stores (formats/FORMAT.md), for
 * code that reads a record as stored (svo_volume_records_active's values).
 *
 *   float d = svo_get_f32(values + 4 * k);
 *   svo_put_u32(header + 8, count);
 */
#ifndef SVO_BYTES_H
#define SVO_BYTES_H

#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

static inline void svo_put_u16(unsigned char *p, uint16_t v) { p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8); }
static inline void svo_put_u32(unsigned char *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static inline void svo_put_u64(unsigned char *p, uint64_t v) { for (int i = 0; i < 8; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static inline uint16_t svo_get_u16(const unsigned char *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t svo_get_u32(const unsigned char *p) { uint32_t v = 0; for (int i = 3; i >= 0; i--) v = (v << 8) | p[i]; return v; }
static inline uint64_t svo_get_u64(const unsigned char *p) { uint64_t v = 0; for (int i = 7; i >= 0; i--) v = (v << 8) | p[i]; return v; }
static inline void svo_put_i32(unsigned char *p, int32_t v) { svo_put_u32(p, (uint32_t)v); }
static inline int32_t svo_get_i32(const unsigned char *p) { return (int32_t)svo_get_u32(p); }
void svo_put_f64(unsigned char *p, double v);
double svo_get_f64(const unsigned char *p);
/* Inline: the .svol reader and svo-pack's builder call these once per stored voxel. */
static inline void svo_put_f32(unsigned char *p, float v) { uint32_t u; memcpy(&u, &v, 4); svo_put_u32(p, u); }
static inline float svo_get_f32(const unsigned char *p) { uint32_t u = svo_get_u32(p); float v; memcpy(&v, &u, 4); return v; }

#ifdef __cplusplus
}
#endif

#endif
