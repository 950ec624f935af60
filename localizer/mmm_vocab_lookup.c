/* mmm_vocab_lookup.c - the non-allocating part of mmm_vocab.h (word lookup, map checks),
 * linked into mmm_localizer. */
#include <string.h>

#include "mmm_crc32.h"
#include "mmm_vocab.h"
#include "mmm_vpc_internal.h"

uint32_t mmm_vocab_word(const mmm_vocab_t *v, const uint8_t *desc32)
{
    uint32_t node = 0;
    /* children always have larger indices than their parent (checked at load), so the descent
     * ends after at most nnodes steps */
    while (v->node_nchild[node] > 0) {
        uint32_t f = v->node_first[node], best = f, bd = 1000;
        for (uint32_t c = f; c < f + v->node_nchild[node]; c++) {
            uint32_t h = mmm_vpc_hamming(desc32, v->node_desc + (size_t)c * MMM_VOCAB_DESC_BYTES);
            if (h < bd) {
                bd = h;
                best = c;
            }
        }
        node = best;
    }
    return v->node_word[node];
}

uint32_t mmm_vocab_map_crc(const mmm_msg_map_t *map)
{
    uint32_t crc = 0;
    for (int32_t i = 0; i < map->nimages; i++) {
        uint8_t b[8];
        uint64_t u = (uint64_t)map->image_utime[i];
        for (int k = 0; k < 8; k++)
            b[k] = (uint8_t)(u >> (8 * k));
        crc = mmm_crc32(crc, b, 8);
    }
    return crc;
}

int mmm_vocab_matches_map(const mmm_vocab_t *v, const mmm_msg_map_t *map)
{
    return v && map && map->nimages >= 0 && v->nimages == (uint32_t)map->nimages &&
           v->map_utime_crc == mmm_vocab_map_crc(map);
}

size_t mmm_vocab_file_bytes(const mmm_vocab_t *v)
{
    if (!v)
        return 0;
    return MMM_VOCAB_HEADER_BYTES + 8 * 4 + (size_t)v->nnodes * (12 + MMM_VOCAB_DESC_BYTES) +
           (size_t)v->nwords * 4 + ((size_t)v->nwords + 1) * 4 + (size_t)v->npost * 8;
}
