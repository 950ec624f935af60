/* mmm_vpc.h - one C interface for visual place classifiers (DESIGN §4.6).
 *
 * A classifier turns one live image into a non-negative score per MAP IMAGE (higher = more
 * likely the robot sees that image's place). Classifiers that score classes (segment
 * classes of the minimal map) spread each class's score over the map images that hold the
 * class through the map's inverted file. The localizer turns image scores into the MCL's
 * perception update.
 *
 * Built-in classifiers (mmm_vpc_find):
 *   "mmm-bow"  ORB of the live image vs the classes' ORB descriptors stored in the map;
 *              Hamming nearest neighbour with a ratio test against the best descriptor of any
 *              OTHER class; one vote per surviving match to its class; class score =
 *              votes / ndesc_c^class_norm_pow;
 *              image score = sum of the scores of the classes it holds.
 *              The nearest neighbours come from a brute-force scan of every class descriptor
 *              (match_index 0, exact, O(ndesc) per query descriptor) or from a multi-index
 *              hash of the class descriptors built at init (match_index 1, approximate,
 *              about flat in ndesc; see mmm_vpc_config_t.match_index).
 *   "index"    the bag of predicted classes alone (classes whose mmm-bow votes reach
 *              index_min_votes, or the index_top_k best), looked up in the ceil(log2 C)-bit
 *              inverted file; image score = sum over predicted classes it holds of
 *              idf(c) = log(1 + nimages / class_nimages[c]).
 *   "bow"      full-map baseline: the live image's ORB words in a vocabulary trained on all
 *              map images (mmm_vocab.h, cfg.vocab); TF-IDF L1 score sum_w min(q_w, d_w)
 *              through the inverted file, per map image.
 *   "cnn", "mmm-cnn"  tiny-YOLO descriptors (mmm_vpc_cnn.h, issue 8); "ocd" the fine-tuned
 *              detector's bag of classes (MMM-OCD, mmm_vpc_ocd.h, issue 19).
 * More classifiers (e.g. CNN descriptors, issue 8) plug in by providing an mmm_vpc_ops_t
 * and passing it to mmm_vpc_init; they receive the gray image and may ignore the ORB.
 *
 * Call sequence: ops = mmm_vpc_find(name) -> mmm_vpc_mem_size -> mmm_vpc_init ->
 *                mmm_vpc_score ... -> mmm_vpc_fini.
 * Thread-safety: an object is single-threaded; the map (and vocabulary) it keeps are read-only
 * and may be shared. Allocates: never (one caller block sized by _mem_size from the map and
 * the config). */
#ifndef MMM_VPC_H
#define MMM_VPC_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_arena.h"
#include "mmm_img.h"
#include "mmm_map.h"
#include "mmm_status.h"
#include "mmm_vocab.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MMM_VPC_DESC_BYTES 32

/* match_index 1: the multi-index hash of the class descriptors. MMM_VPC_MIH_TABLES tables;
 * table j keys each class descriptor by its bits 16j .. 16j + w - 1 (cyclic over the 256:
 * the 16-bit substring j, plus the first w - 16 bits of substring j + 1 when w > 16) and
 * files it in one of 2^t buckets (the key itself when t = w, else a multiplicative hash of
 * it to t bits). t follows the map, so that a bucket holds at most one descriptor on
 * average: t = ceil(log2 ndesc) clamped to [MMM_VPC_MIH_MIN_BITS, MMM_VPC_MIH_MAX_BITS]
 * (0.5..1 descriptor a bucket), w = max(16, t): disjoint substrings up to 65536 descriptors,
 * overlapping keys beyond. So a query descriptor costs 16 (w + 1) probes and, for uniformly
 * random descriptors, at most as many candidates: O(log ndesc) work. Beyond 2^20
 * descriptors the buckets fill up and the cost grows linearly again, 16 (w + 1) / 2^w of
 * the exact scan's. */
#define MMM_VPC_MIH_TABLES 16
#define MMM_VPC_MIH_SUB_BITS 16
#define MMM_VPC_MIH_MIN_BITS 10
#define MMM_VPC_MIH_MAX_BITS 20
#define MMM_VPC_MIH_SCRATCH_BYTES 6784 /* 2 x 16 x 21 probes + 1024 candidates, 4 bytes each */
#define MMM_VPC_MIH_MAX_DESC (UINT32_MAX / MMM_VPC_MIH_TABLES) /* larger maps: mem_size 0 */

/** Classifier settings (one struct for every classifier; each reads its own fields). */
typedef struct mmm_vpc_config {
    uint32_t max_query_desc;  /**< ORB descriptors per live image the classifier accepts */
    uint32_t max_hamming;     /**< mmm-bow/index: a match needs distance <= this (bits) */
    float ratio;              /**< mmm-bow/index: best < ratio * best-of-other-class */
    uint32_t index_top_k;     /**< index: predicted bag = top-k classes by votes (0 = use
                                   index_min_votes) */
    uint32_t index_min_votes; /**< index: a class is predicted with at least this many votes */
    float class_norm_pow;     /**< mmm-bow/index: class score = votes / ndesc_c^pow (0 = raw
                                   votes; 0.5 damps classes with many descriptors) */
    float src_sigma_m;        /**< mmm-bow: a matched class descriptor spreads its vote over
                                   the class's map images with a Gaussian of this sd (m, or the
                                   map's spacing unit) around the image it was computed in,
                                   where the map records it; 0 = evenly over the class's images;
                                   mmm-cnn: the same around the image of a class's
                                   best-matching prototype (map proto_image) */
    uint32_t bg_frames;       /**< mmm-bow/index: class background, in frames (0 = off, the
                                   paper's raw votes): each class keeps a running mean b_c of
                                   its raw votes over the last ~bg_frames live images (an
                                   exponential mean; 1/n while n < bg_frames) and a frame's
                                   class score uses only the excess votes
                                   max(0, v_c - b_c - bg_k sqrt(b_c)), b_c taken before the
                                   frame updates it. A class that draws votes everywhere (a
                                   hub) then scores only where it draws more than usual, and a
                                   frame where no class stands out scores all zero, which the
                                   MCL takes as a flat ("none of the classes") update */
    float bg_k;               /**< mmm-bow/index: margin of the excess in Poisson sds (2) */
    float geo_box_scale;      /**< mmm-bow/index: geometric check (0 = off, the paper's
                                   votes). s > 0: a class's votes count only its matches whose
                                   query keypoints fall in the one window of s times the
                                   class's mean box (w x h, from the map's entries) that holds
                                   the most of them; scattered matches (spurious, the class
                                   drawing votes from everywhere) count once per window, an
                                   object seen in the frame keeps its cluster */
    uint32_t geo_min_votes;   /**< with the check: a class needs at least this many matches in
                                   its window to score (2) */
    uint32_t none_desc;       /**< mmm-bow/index: 1 (default) = the map's background
                                   descriptors (map format 5, mmm-segment --bg-desc) join the
                                   nearest-neighbour search as a "none of the classes" class:
                                   a query descriptor nearest to one votes for no class, and
                                   one that is about as near to background as to its class
                                   fails the ratio test; 0 = class descriptors only (the
                                   paper's). No effect on a map without them */
    float none_k;             /**< mmm-bow/index: confidence of a frame's class evidence
                                   (0 = off, the paper's: every frame with a vote moves one
                                   unit of MCL mass). k > 0: with V the frame's class votes,
                                   the share V / (V + k) of the unit follows the class scores
                                   and the rest is flat over the map images, so a frame with
                                   a stray vote or two barely moves the belief and one that
                                   sees a class moves it nearly fully */
    uint32_t vote_margin;     /**< mmm-bow: 0 (default, the paper's) = every match that
                                   passes the ratio test adds one vote; 1 = it adds
                                   1 - d1 / (ratio d2), its margin below the test (1 when no
                                   other class has a candidate), so that distinctive matches
                                   outweigh the ones that barely pass. index keeps whole
                                   votes (its index_min_votes counts matches) */
    uint32_t match_index;     /**< mmm-bow/index: how each query descriptor finds its nearest
                                   class descriptors. 0 = exact: every class
                                   descriptor of the map, O(ndesc) Hamming distances.
                                   1 (default) = multi-index hashing (MMM_VPC_MIH_*): the candidates
                                   are the class descriptors whose key j (w bits) equals the
                                   query's key j or differs from it in one bit, for any of
                                   the 16 tables: 16 (w + 1) bucket probes and, for
                                   uniformly random descriptors, at most about 340
                                   candidates whatever the map's size up to 2^20 descriptors
                                   (skewed bits fill some buckets more). d1/c1 (nearest) and
                                   d2 (nearest of any other class) are exact Hamming
                                   distances over the candidates only.
                                   An APPROXIMATION: with w = 16 every class descriptor
                                   within 31 bits of the query is a candidate (one of the 16
                                   disjoint substrings differs in at most one bit), so a
                                   nearest one that close is always found; with w > 16 that
                                   is sure only within 15 bits (16 flips, one in each
                                   overlap, can defeat every key), but bits flipped at
                                   random still leave a candidate with p >= 0.999 up to 31
                                   bits. Farther ones are found with a probability that
                                   falls with the distance and with w (bits flipped at
                                   random; at 40, 45, 50, 60 bits: w = 16: 0.999, 0.99,
                                   0.96, 0.76; w = 18: 0.99, 0.95, 0.86, 0.57; w = 20: 0.95,
                                   0.86, 0.71, 0.39). So a far match may be missed, and a
                                   d2 that is missed leaves the ratio test to the
                                   candidates: a match whose other-class rival is not a
                                   candidate is accepted (no candidate of another class at
                                   all counts as no rival, as in a one-class map); the mode
                                   errs towards accepting. Ties at d1 go to the lower
                                   descriptor index, as in the exact scan. Deterministic.
                                   Memory: the block grows by 16 ((2^t + 1) + ndesc) 4 +
                                   ndesc 4 bytes plus MMM_VPC_MIH_SCRATCH_BYTES of per-query
                                   scratch (plus arena padding), t as at MMM_VPC_MIH_TABLES:
                                   68 + 64 2^t / ndesc bytes per class descriptor, at most
                                   196 beyond 1024 of them (2^t < 2 ndesc); built at init
                                   in O(16 ndesc).
                                   A map of more than MMM_VPC_MIH_MAX_DESC class
                                   descriptors cannot be served (mem_size 0).
                                   Other values: MMM_E_INVAL */
    uint32_t index_bucket_cap;/**< mmm-bow/index, match_index 1: bounded buckets (issue 16).
                                   0 (default) = off: every probed bucket is scanned whole
                                   (the lookup above, exact within 31 bits). B > 0: a probed
                                   bucket of more than B entries is a frequent, uninformative
                                   key (real ORB substrings are skewed: a few keys hold many
                                   descriptors, like stop words) and is skipped
                                   (index_bucket_sample 0) or only B of its entries, evenly
                                   spread over it, are measured (index_bucket_sample 1). So a
                                   query descriptor costs at most 16 (w + 1) B candidates,
                                   O(log ndesc) whatever the skew; the guarantee within 31 bits
                                   then holds only for matches that share a key with the query
                                   in a bucket of at most B entries */
    float index_bucket_cap_k; /**< with index_bucket_cap 0: B = ceil(k t), t the bucket bits
                                   (ceil(log2 ndesc), MMM_VPC_MIH_*); 0 (default) = off.
                                   0 <= k <= 1e6, else MMM_E_INVAL */
    uint32_t index_bucket_sample; /**< 0 (default) = skip an over-full bucket; 1 = measure B
                                   of its entries (positions floor(i n / B), i < B, of its n);
                                   other values: MMM_E_INVAL */
    const mmm_vocab_t *vocab; /**< bow: vocabulary + database for this map; kept */
    const void *extra;        /**< plug-in data (other classifiers); kept */
} mmm_vpc_config_t;

/** One live image as the classifiers see it. */
typedef struct mmm_vpc_query {
    mmm_img_u8_t gray;        /**< live image, 1 channel; borrowed for the call */
    const uint8_t *orb_desc;  /**< norb * 32 bytes of ORB descriptors of gray; borrowed */
    uint32_t norb;            /**< descriptors (<= max_query_desc) */
    const float *orb_xy_px;   /**< norb (x, y) keypoints in the map images' pixel frame;
                                   borrowed; NULL = unknown (no geometric check) */
} mmm_vpc_query_t;

/** A classifier implementation. */
typedef struct mmm_vpc_ops {
    const char *name;     /**< "mmm-bow", "index", "bow", ... */
    int needs_orb;        /**< 1 when score() reads orb_desc */
    /** Bytes of the block init needs (0 = this map/config cannot be served). */
    size_t (*mem_size)(const mmm_map_t *map, const mmm_vpc_config_t *cfg);
    /** Build the state from the arena (which holds mem_size bytes). */
    mmm_status_t (*init)(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                         mmm_arena_t *a);
    /** Score: write map->m.nimages scores >= 0. */
    mmm_status_t (*score)(void *self, const mmm_vpc_query_t *q, float *image_scores);
    /** Bytes of model data the classifier needs on the robot (map part / vocabulary). */
    size_t (*model_bytes)(const void *self);
} mmm_vpc_ops_t;

/** A classifier instance. Fields are private. */
typedef struct mmm_vpc {
    const mmm_vpc_ops_t *ops;
    void *self;
    const mmm_map_t *map;
    mmm_vpc_config_t cfg;
    uint64_t scored; /**< score calls that succeeded */
} mmm_vpc_t;

/** Defaults: max_query_desc 1000, max_hamming 64, ratio 0.8, index_top_k 0,
 *  index_min_votes 3, class_norm_pow 0.5, src_sigma_m 2, bg_frames 0, bg_k 2,
 *  geo_box_scale 0, geo_min_votes 2, match_index 1 (indexed), index_bucket_cap 0,
 *  index_bucket_cap_k 0, index_bucket_sample 0 (every bucket whole), vocab NULL. */
mmm_vpc_config_t mmm_vpc_config_default(void);

/** A built-in classifier by name ("mmm-bow", "index", "bow"), or NULL. */
const mmm_vpc_ops_t *mmm_vpc_find(const char *name);

/** Comma-separated names of the built-in classifiers (static string). */
const char *mmm_vpc_names(void);

/** Bytes of the block for this classifier, map and config (0 when they cannot work
 *  together, e.g. "bow" without a vocabulary for this map, or an invalid config). For
 *  mmm-bow/index it grows linearly with the map's class descriptors (a copy of them, 36
 *  bytes each with the class code) and, with match_index 1, by the hash tables documented
 *  at mmm_vpc_config_t.match_index. Allocates: never. */
size_t mmm_vpc_mem_size(const mmm_vpc_ops_t *ops, const mmm_map_t *map,
                        const mmm_vpc_config_t *cfg);

/** Build a classifier in a caller block.
 *  @param[out] v     instance
 *  @param[in]  ops   implementation; kept
 *  @param[in]  map   loaded map; kept (must outlive v)
 *  @param[in]  cfg   copied (its vocab/extra pointers are kept)
 *  @param[in]  mem, len  block of >= mmm_vpc_mem_size bytes; kept
 *  @return MMM_OK, MMM_E_INVAL (bad config, NULL, a vocabulary of another map),
 *          MMM_E_NOMEM (block too small). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_vpc_init(mmm_vpc_t *v, const mmm_vpc_ops_t *ops,
                                        const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                                        void *mem, size_t len);

/** Score one live image.
 *  @param[in]  q             query; borrowed
 *  @param[out] image_scores  map->m.nimages scores >= 0
 *  @return MMM_OK, MMM_E_INVAL (NULL, norb > max_query_desc). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_vpc_score(mmm_vpc_t *v, const mmm_vpc_query_t *q,
                                         float *image_scores);

/** Model bytes the classifier needs on the robot. */
size_t mmm_vpc_model_bytes(const mmm_vpc_t *v);

/** The multi-index hash's work so far (mmm-bow and index with match_index 1): query
 *  descriptors looked up, and the distinct class descriptors measured for them (candidates);
 *  both 0 for other classifiers or the exact scan. Allocates: never. */
void mmm_vpc_index_counts(const mmm_vpc_t *v, uint64_t *queries, uint64_t *candidates);

/** The bounded buckets of the multi-index hash (cfg.index_bucket_cap / _k): the cap B in
 *  force (0 = off, or not an indexed mmm-bow/index) and the probes so far that met a bucket
 *  of more than B entries (skipped or sampled). Allocates: never. */
void mmm_vpc_index_cap(const mmm_vpc_t *v, uint32_t *cap, uint64_t *capped_probes);

/** Release (the block belongs to the caller). */
void mmm_vpc_fini(mmm_vpc_t *v);

#ifdef __cplusplus
}
#endif
#endif
