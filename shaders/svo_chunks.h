/* svo_chunks.h - the node buffer and the cache buffer (svo_shared.h's layouts) bound as
 * several shader storage blocks, for a buffer larger than GL_MAX_SHADER_STORAGE_BLOCK_SIZE.
 * GLSL only; a compute shader includes it in place of its own svo_nodes[] and svo_tlight[]:
 *
 *   #define SVO_CHUNK_SHIFT 25          // a chunk holds 2^25 ints (the host's choice)
 *   #define SVO_NODE_CHUNKS 4           // 1 .. SVO_MAX_CHUNKS
 *   #define SVO_TLIGHT_CHUNKS 4         // 0 .. SVO_MAX_CHUNKS (0: no cache buffer)
 *   #define SVO_TLIGHT_WRITE 1          // optional: the shadow cache writes the cache buffer
 *   #include "svo_chunks.h"
 *
 * Int i of a buffer is int i & (2^SVO_CHUNK_SHIFT - 1) of its chunk i >> SVO_CHUNK_SHIFT,
 * bound at SVO_NODE_CHUNK_BINDING(chunk) or SVO_TLIGHT_CHUNK_BINDING(chunk) (svo_shared.h;
 * the literals below are those); every chunk but the last holds 2^SVO_CHUNK_SHIFT ints. A
 * buffer of 1 chunk is one block, read by its index as without chunks.
 * The accessors replace SVO_NODE, SVO_NODE_LENGTH, SVO_TLIGHT, SVO_TLIGHT_LENGTH and
 * SVO_TLIGHT_STORE (svo_shared.h), so the traversals read the same ints either way. GLSL 4.30 allows an
 * array of blocks to be indexed only by a dynamically uniform index, which a ray's node is
 * not: hence one block per chunk and a switch. */
#ifndef SVO_CHUNKS_H
#define SVO_CHUNKS_H
#ifdef SVO_GLSL /* C reads one array (svo_cpu_ctx): nothing here for it */

#define SVO_CHUNK_MASK ((1 << SVO_CHUNK_SHIFT) - 1)

layout(std430, binding = 0) readonly buffer svo_nodes_block0 { int svo_nodes0[]; };
#if SVO_NODE_CHUNKS > 1
layout(std430, binding = 5) readonly buffer svo_nodes_block1 { int svo_nodes1[]; };
#endif
#if SVO_NODE_CHUNKS > 2
layout(std430, binding = 6) readonly buffer svo_nodes_block2 { int svo_nodes2[]; };
#endif
#if SVO_NODE_CHUNKS > 3
layout(std430, binding = 7) readonly buffer svo_nodes_block3 { int svo_nodes3[]; };
#endif
#if SVO_NODE_CHUNKS > 4
layout(std430, binding = 8) readonly buffer svo_nodes_block4 { int svo_nodes4[]; };
#endif
#if SVO_NODE_CHUNKS > 5
layout(std430, binding = 9) readonly buffer svo_nodes_block5 { int svo_nodes5[]; };
#endif
#if SVO_NODE_CHUNKS > 6
layout(std430, binding = 10) readonly buffer svo_nodes_block6 { int svo_nodes6[]; };
#endif

/* Ints bound in all. */
int svo_node_length()
{
#if SVO_NODE_CHUNKS == 1
    return svo_nodes0.length();
#else
    int n = (SVO_NODE_CHUNKS - 1) << SVO_CHUNK_SHIFT; /* the full chunks, then the last one's */
#if SVO_NODE_CHUNKS == 2
    n += svo_nodes1.length();
#elif SVO_NODE_CHUNKS == 3
    n += svo_nodes2.length();
#elif SVO_NODE_CHUNKS == 4
    n += svo_nodes3.length();
#elif SVO_NODE_CHUNKS == 5
    n += svo_nodes4.length();
#elif SVO_NODE_CHUNKS == 6
    n += svo_nodes5.length();
#elif SVO_NODE_CHUNKS == 7
    n += svo_nodes6.length();
#endif
    return n;
#endif
}

/* Int i of the node buffer; 0 outside it. */
int svo_node_at(int i)
{
#if SVO_NODE_CHUNKS == 1
    /* One block (the cache buffer is the chunked one), which may hold more than a chunk. */
    return i >= 0 && i < svo_nodes0.length() ? svo_nodes0[i] : 0;
#else
    int j = i & SVO_CHUNK_MASK;
    switch (i >> SVO_CHUNK_SHIFT) {
    case 0: return j < svo_nodes0.length() ? svo_nodes0[j] : 0;
#if SVO_NODE_CHUNKS > 1
    case 1: return j < svo_nodes1.length() ? svo_nodes1[j] : 0;
#endif
#if SVO_NODE_CHUNKS > 2
    case 2: return j < svo_nodes2.length() ? svo_nodes2[j] : 0;
#endif
#if SVO_NODE_CHUNKS > 3
    case 3: return j < svo_nodes3.length() ? svo_nodes3[j] : 0;
#endif
#if SVO_NODE_CHUNKS > 4
    case 4: return j < svo_nodes4.length() ? svo_nodes4[j] : 0;
#endif
#if SVO_NODE_CHUNKS > 5
    case 5: return j < svo_nodes5.length() ? svo_nodes5[j] : 0;
#endif
#if SVO_NODE_CHUNKS > 6
    case 6: return j < svo_nodes6.length() ? svo_nodes6[j] : 0;
#endif
    }
    return 0;
#endif
}

#undef SVO_NODE
#undef SVO_NODE_LENGTH
#define SVO_NODE(i) svo_node_at(i)
#define SVO_NODE_LENGTH svo_node_length()

#ifdef SVO_TLIGHT_WRITE
#define SVO_TLIGHT_ACCESS
#else
#define SVO_TLIGHT_ACCESS readonly
#endif
#if SVO_TLIGHT_CHUNKS > 0
layout(std430, binding = 2) SVO_TLIGHT_ACCESS buffer svo_tlight_block0 { float svo_tlight0[]; };
#endif
#if SVO_TLIGHT_CHUNKS > 1
layout(std430, binding = 11) SVO_TLIGHT_ACCESS buffer svo_tlight_block1 { float svo_tlight1[]; };
#endif
#if SVO_TLIGHT_CHUNKS > 2
layout(std430, binding = 12) SVO_TLIGHT_ACCESS buffer svo_tlight_block2 { float svo_tlight2[]; };
#endif
#if SVO_TLIGHT_CHUNKS > 3
layout(std430, binding = 13) SVO_TLIGHT_ACCESS buffer svo_tlight_block3 { float svo_tlight3[]; };
#endif
#if SVO_TLIGHT_CHUNKS > 4
layout(std430, binding = 14) SVO_TLIGHT_ACCESS buffer svo_tlight_block4 { float svo_tlight4[]; };
#endif
#if SVO_TLIGHT_CHUNKS > 5
layout(std430, binding = 15) SVO_TLIGHT_ACCESS buffer svo_tlight_block5 { float svo_tlight5[]; };
#endif
#if SVO_TLIGHT_CHUNKS > 6
layout(std430, binding = 16) SVO_TLIGHT_ACCESS buffer svo_tlight_block6 { float svo_tlight6[]; };
#endif

#if SVO_TLIGHT_CHUNKS > 0
/* Floats bound in all. */
int svo_tlight_length()
{
#if SVO_TLIGHT_CHUNKS == 1
    return svo_tlight0.length();
#else
    int n = (SVO_TLIGHT_CHUNKS - 1) << SVO_CHUNK_SHIFT; /* the full chunks, then the last one's */
#if SVO_TLIGHT_CHUNKS == 2
    n += svo_tlight1.length();
#elif SVO_TLIGHT_CHUNKS == 3
    n += svo_tlight2.length();
#elif SVO_TLIGHT_CHUNKS == 4
    n += svo_tlight3.length();
#elif SVO_TLIGHT_CHUNKS == 5
    n += svo_tlight4.length();
#elif SVO_TLIGHT_CHUNKS == 6
    n += svo_tlight5.length();
#elif SVO_TLIGHT_CHUNKS == 7
    n += svo_tlight6.length();
#endif
    return n;
#endif
}

/* Float i of the cache buffer; 1 outside it (no shadow), as SVO_TLIGHT reads. */
float svo_tlight_at(int i)
{
#if SVO_TLIGHT_CHUNKS == 1
    return i >= 0 && i < svo_tlight0.length() ? svo_tlight0[i] : 1.0;
#else
    int j = i & SVO_CHUNK_MASK;
    switch (i < 0 ? -1 : i >> SVO_CHUNK_SHIFT) {
    case 0: return j < svo_tlight0.length() ? svo_tlight0[j] : 1.0;
#if SVO_TLIGHT_CHUNKS > 1
    case 1: return j < svo_tlight1.length() ? svo_tlight1[j] : 1.0;
#endif
#if SVO_TLIGHT_CHUNKS > 2
    case 2: return j < svo_tlight2.length() ? svo_tlight2[j] : 1.0;
#endif
#if SVO_TLIGHT_CHUNKS > 3
    case 3: return j < svo_tlight3.length() ? svo_tlight3[j] : 1.0;
#endif
#if SVO_TLIGHT_CHUNKS > 4
    case 4: return j < svo_tlight4.length() ? svo_tlight4[j] : 1.0;
#endif
#if SVO_TLIGHT_CHUNKS > 5
    case 5: return j < svo_tlight5.length() ? svo_tlight5[j] : 1.0;
#endif
#if SVO_TLIGHT_CHUNKS > 6
    case 6: return j < svo_tlight6.length() ? svo_tlight6[j] : 1.0;
#endif
    }
    return 1.0;
#endif
}

#undef SVO_TLIGHT
#undef SVO_TLIGHT_LENGTH
#define SVO_TLIGHT(i) svo_tlight_at(i)
#define SVO_TLIGHT_LENGTH svo_tlight_length()

#ifdef SVO_TLIGHT_WRITE
/* Writes float i of the cache buffer (0 <= i < SVO_TLIGHT_LENGTH). */
void svo_tlight_store(int i, float v)
{
#if SVO_TLIGHT_CHUNKS == 1
    svo_tlight0[i] = v;
#else
    int j = i & SVO_CHUNK_MASK;
    switch (i >> SVO_CHUNK_SHIFT) {
    case 0: svo_tlight0[j] = v; break;
#if SVO_TLIGHT_CHUNKS > 1
    case 1: svo_tlight1[j] = v; break;
#endif
#if SVO_TLIGHT_CHUNKS > 2
    case 2: svo_tlight2[j] = v; break;
#endif
#if SVO_TLIGHT_CHUNKS > 3
    case 3: svo_tlight3[j] = v; break;
#endif
#if SVO_TLIGHT_CHUNKS > 4
    case 4: svo_tlight4[j] = v; break;
#endif
#if SVO_TLIGHT_CHUNKS > 5
    case 5: svo_tlight5[j] = v; break;
#endif
#if SVO_TLIGHT_CHUNKS > 6
    case 6: svo_tlight6[j] = v; break;
#endif
    }
#endif
}
#undef SVO_TLIGHT_STORE
#define SVO_TLIGHT_STORE(i, v) svo_tlight_store((i), (v))
#endif
#endif

#endif /* SVO_GLSL */
#endif
