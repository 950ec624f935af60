/* mmm_map.h - the segment map file: write (offline) and read (localizer, eval).
 *
 * File layout: 24-byte header then one LCM-encoded mmm_msg_map_t (which begins with its LCM
 * fingerprint, so a foreign type is refused):
 *   bytes 0..7   magic "MMMMAP\0\1"
 *   bytes 8..15  payload length, uint64 big-endian
 *   bytes 16..19 CRC-32 of the payload, uint32 big-endian
 *   bytes 20..23 zero
 * The writer writes PATH.tmp.<pid> and renames it, so a reader never sees half a file.
 * The reader refuses a wrong magic, a truncated or overlong file, a bad checksum, a foreign
 * fingerprint and any inconsistent count or index, with a message naming the file and offset.
 * It reads this format and formats 5 and 6 (MMM_MAP_FORMAT_OLDEST_READ; format_version tells
 * which). Int8 prototypes (format 7, proto_qdim > 0) are expanded into the float proto /
 * bg_proto rows at load, so every user of a loaded map sees floats; proto_qdim stays set and
 * the int8 rows stay in the map (a write of the loaded map quantises again, to the same rows).
 *
 * Call sequence: mmm_map_read -> (mmm_map_entry_* / inverted file accessors) -> mmm_map_free.
 * Library: mmm_mapfile (not mmm_core: it allocates at load time, which happens once at start).
 * Thread-safety: a loaded map is read-only and may be shared between threads.
 * Allocates: mmm_map_read (the decoded map and its indexes); mmm_map_write (the encode buffer). */
#ifndef MMM_MAP_H
#define MMM_MAP_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "mmm_msg_map_t.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* 1: first; 2: desc_image (each class descriptor's map image); 3: proto_image (each
 * prototype's map image); 4: the ORB front end (orb_pre_mode .. orb_grid_step_px) and the CNN
 * descriptor of the prototypes (cnn_layer .. cnn_grid); 5: background descriptors (nbg_desc,
 * bg_desc); 6: background CNN prototypes (nbg_proto, bg_proto); 7: int8 prototypes
 * (proto_qdim .. proto_qscale). The reader also reads formats 5 and 6 (their encodings are
 * format 7's without the last counts: they read as nbg_proto = 0, proto_qdim = 0 and
 * nproto_qscale = 0); older formats are refused, named. */
#define MMM_MAP_FORMAT_VERSION 7
#define MMM_MAP_FORMAT_OLDEST_READ 5
#define MMM_MAP_FORMAT5_FINGERPRINT 0x697e60e9011896c9ull /* map_t's LCM fingerprint, format 5 */
#define MMM_MAP_FORMAT6_FINGERPRINT 0x00b49fd9e905c842ull /* map_t's LCM fingerprint, format 6 */
#define MMM_MAP_HEADER_BYTES 24
#define MMM_MAP_DESC_BYTES 32
#define MMM_MAP_CNN_LAYER_CHARS 64 /* longest cnn_layer + NUL (= MMM_CV_CNN_LAYER_CHARS) */
#define MMM_MAP_CNN_POOL_CONTEXT 2 /* cnn_pool flag: prototypes' crops pooled from one pass of
                                      the whole map image (mmm_cv_cnn_params_t.roi_context) */

/** A loaded map with derived offset tables. */
typedef struct mmm_map {
    mmm_msg_map_t m;          /**< decoded message; owned */
    uint32_t *entry_begin;    /**< nimages+1 offsets into entries (image i: [begin[i], begin[i+1])) */
    uint32_t *entry_class;    /**< nentries class codes, unpacked */
    uint32_t *inv_begin;      /**< nclasses+1 offsets into m.inv_images */
    uint32_t *desc_begin;     /**< nclasses+1 offsets into m.desc */
} mmm_map_t;

/** Bits per class code: ceil(log2 C), at least 1. */
uint32_t mmm_map_class_bits(uint32_t nclasses);

/** Bytes that `count` codes of `bits` bits take when packed. */
size_t mmm_map_packed_bytes(uint32_t count, uint32_t bits);

/** Pack codes[0..count) (each < 2^bits) LSB first into out (zeroed by the call).
 *  Allocates: never. */
void mmm_map_pack(const uint32_t *codes, uint32_t count, uint32_t bits, uint8_t *out);

/** Unpack code k. Allocates: never. */
uint32_t mmm_map_unpack(const uint8_t *packed, uint32_t k, uint32_t bits);

/** Check a map message for internal consistency (counts, indices, codes).
 *  @param[out] err  message, NUL-terminated (may be NULL)
 *  @return MMM_OK or MMM_E_DECODE. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_map_check(const mmm_msg_map_t *m, char *err, size_t errlen);

/** Write a map atomically (temp file + rename) after checking it.
 *  @param[in] path  output file; borrowed
 *  @param[in] m     map; borrowed; format_version is written as given
 *  @param[out] err  message naming the file on failure (may be NULL)
 *  @return MMM_OK, MMM_E_DECODE (inconsistent map), MMM_E_IO, MMM_E_NOMEM.
 *  Allocates: the encode buffer (freed before return). */
MMM_NODISCARD mmm_status_t mmm_map_write(const char *path, const mmm_msg_map_t *m, char *err,
                                         size_t errlen);

/** Read and fully validate a map file.
 *  @param[in]  path  file; borrowed
 *  @param[out] out   loaded map; release with mmm_map_free
 *  @param[out] err   message naming the file and the offending offset (may be NULL)
 *  @return MMM_OK, MMM_E_IO (cannot open/read), MMM_E_DECODE (bad magic, truncated, checksum,
 *          foreign type, inconsistent), MMM_E_NOMEM. Allocates: the map. */
MMM_NODISCARD mmm_status_t mmm_map_read(const char *path, mmm_map_t **out, char *err,
                                        size_t errlen);

/** Parse and fully validate a map file held in memory (header + payload), as mmm_map_read.
 *  @param[out] err  message naming the offending offset (may be NULL)
 *  @return as mmm_map_read, without MMM_E_IO. Allocates: the map. */
MMM_NODISCARD mmm_status_t mmm_map_parse(const uint8_t *file, size_t len, mmm_map_t **out,
                                         char *err, size_t errlen);

/** Read a whole file into a heap buffer (for the file codecs: map, vocabulary, caches).
 *  @param[in]  path     file; borrowed
 *  @param[in]  max_len  refuse files longer than this many bytes
 *  @param[out] out      malloc'ed bytes (free() them); NULL on failure
 *  @param[out] out_len  bytes read
 *  @param[out] err      message naming the file (may be NULL)
 *  @return MMM_OK, MMM_E_IO (cannot open or read), MMM_E_DECODE (longer than max_len),
 *          MMM_E_NOMEM. Allocates: the returned buffer. */
MMM_NODISCARD mmm_status_t mmm_file_read_all(const char *path, size_t max_len, uint8_t **out,
                                             size_t *out_len, char *err, size_t errlen);

/** Release a map from mmm_map_read (NULL is fine). */
void mmm_map_free(mmm_map_t *map);

/** Bytes the map takes on disk (header + payload). */
size_t mmm_map_file_bytes(const mmm_msg_map_t *m);

/** Hamming distance of two MMM_MAP_DESC_BYTES (32-byte) ORB descriptors. Allocates: never. */
static inline uint32_t mmm_map_desc_hamming(const uint8_t *a, const uint8_t *b)
{
    uint64_t x[4], y[4];
    memcpy(x, a, 32);
    memcpy(y, b, 32);
    return (uint32_t)(__builtin_popcountll(x[0] ^ y[0]) + __builtin_popcountll(x[1] ^ y[1]) +
                      __builtin_popcountll(x[2] ^ y[2]) + __builtin_popcountll(x[3] ^ y[3]));
}

#ifdef __cplusplus
}
#endif
#endif
