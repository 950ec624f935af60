/* mmm_crc32.h - CRC-32 (IEEE 802.3, reflected, as zlib's crc32) for file checksums.
 * Stateless; table is static const. Allocates: never. */
#ifndef MMM_CRC32_H
#define MMM_CRC32_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Continue a CRC-32 over len bytes; start with crc = 0. */
uint32_t mmm_crc32(uint32_t crc, const void *data, size_t len);

#ifdef __cplusplus
}
#endif
#endif
