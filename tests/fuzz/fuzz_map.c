/* fuzz_map: the map file parser. An input that does not begin with 'M' (the magic's first
 * byte) is taken as a payload and gets a valid header (magic, length, CRC), so the fuzzer
 * reaches the LCM decoder and the consistency checks behind them; an input that begins with
 * 'M' is a whole file (header included). (Until map format 3 the choice was bit 0 of the
 * first byte, which the v1/v2 fingerprints had set; the v3 fingerprint begins 0xac.) */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_crc32.h"
#include "mmm_map.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    uint8_t *buf = malloc(size + MMM_MAP_HEADER_BYTES);
    if (!buf)
        return 0;
    size_t len = size;
    if (size > 0 && data[0] != 'M') {
        /* treat the input as a payload: add a valid header */
        static const uint8_t magic[8] = {'M', 'M', 'M', 'M', 'A', 'P', 0, 1};
        memcpy(buf, magic, 8);
        uint64_t n = size;
        for (int i = 15; i >= 8; i--, n >>= 8)
            buf[i] = (uint8_t)n;
        uint32_t crc = mmm_crc32(0, data, size);
        for (int i = 19; i >= 16; i--, crc >>= 8)
            buf[i] = (uint8_t)crc;
        memset(buf + 20, 0, 4);
        memcpy(buf + MMM_MAP_HEADER_BYTES, data, size);
        len = size + MMM_MAP_HEADER_BYTES;
    } else {
        memcpy(buf, data, size);
    }
    mmm_map_t *map = NULL;
    char err[256];
    if (mmm_map_parse(buf, len, &map, err, sizeof err) == MMM_OK) {
        /* every index the accessors hand out must be in range */
        for (int32_t i = 0; i < map->m.nimages; i++)
            for (uint32_t k = map->entry_begin[i]; k < map->entry_begin[i + 1]; k++)
                if (map->entry_class[k] >= (uint32_t)map->m.nclasses)
                    abort();
        mmm_map_free(map);
    }
    free(buf);
    return 0;
}
