/* mmm_vocab.h - the full-map BOW baseline's binary vocabulary and image database.
 *
 * A hierarchical k-majority tree over 32-byte ORB descriptors (k branches, L levels; the
 * leaves are the words), TF-IDF weights, and an inverted file word -> (map image, weight)
 * over ALL map images (DBoW2 style). Built offline by mmm-vocab from the map run's camera log
 * and stored beside the map in its own file:
 *   bytes 0..7   magic "MMMVOC\0\1"
 *   bytes 8..15  payload length, uint64 big-endian
 *   bytes 16..19 CRC-32 of the payload, uint32 big-endian
 *   bytes 20..23 zero
 *   payload      little-endian u32/f32 fields (see mmm_vocab.c), written to PATH.tmp.<pid> and
 *                renamed (atomic).
 * The database is tied to one map: it stores the map's image count and a CRC of its image
 * utimes, checked by mmm_vocab_matches_map.
 *
 * Call sequence (offline/tools): mmm_vocab_train -> mmm_vocab_add_image... -> mmm_vocab_finish
 * -> mmm_vocab_write; (robot, at start) mmm_vocab_read -> [bow VPC] -> mmm_vocab_free.
 * Library: mmm_vocabfile (allocates at build/load time, never per frame; the per-frame lookup
 * lives in the bow VPC of mmm_localizer). Thread-safety: a loaded vocabulary is read-only.
 * Allocates: train, add_image, finish, read (heap). */
#ifndef MMM_VOCAB_H
#define MMM_VOCAB_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_map.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MMM_VOCAB_DESC_BYTES 32
#define MMM_VOCAB_HEADER_BYTES 24
#define MMM_VOCAB_VERSION 1u

/** A vocabulary tree with its image database. All arrays are owned by the object. */
typedef struct mmm_vocab {
    uint32_t k;            /**< branching factor */
    uint32_t levels;       /**< depth L */
    uint32_t nnodes;       /**< tree nodes; node 0 is the root (no descriptor) */
    uint32_t *node_first;  /**< nnodes: index of the first child (children are contiguous) */
    uint32_t *node_nchild; /**< nnodes: children (0 = leaf) */
    uint32_t *node_word;   /**< nnodes: word id of a leaf (UINT32_MAX for inner nodes) */
    uint8_t *node_desc;    /**< nnodes * 32: centroid descriptor */
    uint32_t nwords;       /**< leaves */
    float *word_idf;       /**< nwords: log(N / n_w) (0 for words in no image) */
    uint32_t nimages;      /**< database images (= map images) */
    uint32_t map_utime_crc;/**< CRC-32 of the map's image_utime[] (little-endian int64) */
    uint32_t *post_begin;  /**< nwords + 1 offsets into post_* */
    uint32_t *post_image;  /**< map image index */
    float *post_weight;    /**< L1-normalised TF-IDF weight of the word in that image */
    uint32_t npost;        /**< postings */
    /* build state (offline only) */
    float *build_w;        /**< scratch while adding images (nwords) */
    uint32_t *build_word;  /**< word of each posting while building (npost) */
    uint32_t post_cap;     /**< capacity of post_* while building */
} mmm_vocab_t;

/** Train the tree on descriptors (k-majority clustering level by level, k-means++ seeding).
 *  @param[in]  desc, n  n * 32 bytes; borrowed
 *  @param[in]  k, levels  branching (2..32) and depth (1..8)
 *  @param[in]  iters     k-majority iterations per node (e.g. 10)
 *  @param[in]  seed      RNG seed (same seed, same tree)
 *  @param[in]  nimages   database size to prepare (map images)
 *  @param[out] out       new vocabulary (no database yet); mmm_vocab_free
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM. Allocates: the tree. */
MMM_NODISCARD mmm_status_t mmm_vocab_train(const uint8_t *desc, uint32_t n, uint32_t k,
                                           uint32_t levels, uint32_t iters, uint64_t seed,
                                           uint32_t nimages, mmm_vocab_t **out);

/** Word of one descriptor (greedy descent). Allocates: never. */
uint32_t mmm_vocab_word(const mmm_vocab_t *v, const uint8_t *desc32);

/** Count, for IDF, that words occur in an image (call for every image before adding).
 *  @param[in,out] image_count  nwords counters (caller-owned, zeroed once) */
void mmm_vocab_count_image(const mmm_vocab_t *v, const uint8_t *desc, uint32_t n,
                           uint32_t *image_count);

/** Set IDF from the per-word image counts over nimages images. */
void mmm_vocab_set_idf(mmm_vocab_t *v, const uint32_t *image_count);

/** Add map image `image` (ascending order, each once) to the database.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM. Allocates: grows the postings. */
MMM_NODISCARD mmm_status_t mmm_vocab_add_image(mmm_vocab_t *v, uint32_t image,
                                               const uint8_t *desc, uint32_t n);

/** Freeze the database (after the last image) and record the map it belongs to.
 *  @return MMM_OK, MMM_E_INVAL. */
MMM_NODISCARD mmm_status_t mmm_vocab_finish(mmm_vocab_t *v, const mmm_msg_map_t *map);

/** CRC-32 of a map's image utimes (what the database records). */
uint32_t mmm_vocab_map_crc(const mmm_msg_map_t *map);

/** 1 when the database was built for this map (image count and utime CRC agree). */
int mmm_vocab_matches_map(const mmm_vocab_t *v, const mmm_msg_map_t *map);

/** Write atomically (temp + rename).
 *  @param[out] err  message naming the file (may be NULL)
 *  @return MMM_OK, MMM_E_IO, MMM_E_INVAL, MMM_E_NOMEM. */
MMM_NODISCARD mmm_status_t mmm_vocab_write(const char *path, const mmm_vocab_t *v, char *err,
                                           size_t errlen);

/** Read and validate (magic, length, checksum, every count and index).
 *  @param[out] err  message naming the file and offset (may be NULL)
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE, MMM_E_NOMEM. Allocates: the vocabulary. */
MMM_NODISCARD mmm_status_t mmm_vocab_read(const char *path, mmm_vocab_t **out, char *err,
                                          size_t errlen);

/** Bytes of the file for v. */
size_t mmm_vocab_file_bytes(const mmm_vocab_t *v);

/** Release (NULL is fine). */
void mmm_vocab_free(mmm_vocab_t *v);

#ifdef __cplusplus
}
#endif
#endif
