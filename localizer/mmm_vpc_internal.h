/* mmm_vpc_internal.h - classifier implementations' shared pieces (not installed). */
#ifndef MMM_VPC_INTERNAL_H
#define MMM_VPC_INTERNAL_H

#include <string.h>

#include "mmm_vpc.h"

extern const mmm_vpc_ops_t mmm_vpc_ops_mmmbow;
extern const mmm_vpc_ops_t mmm_vpc_ops_index;
extern const mmm_vpc_ops_t mmm_vpc_ops_bow;
extern const mmm_vpc_ops_t mmm_vpc_ops_cnn;    /* mmm_vpc_cnn.h (issue 8) */
extern const mmm_vpc_ops_t mmm_vpc_ops_mmmcnn; /* mmm_vpc_cnn.h (issue 8) */
extern const mmm_vpc_ops_t mmm_vpc_ops_ocd;    /* mmm_vpc_ocd.h (issue 19) */

/** Hamming distance of two 32-byte descriptors (the map's, common/mmm_map.h). */
static inline uint32_t mmm_vpc_hamming(const uint8_t *a, const uint8_t *b)
{
    return mmm_map_desc_hamming(a, b);
}

/** Within-class localisation shared by mmm-bow and mmm-cnn: a score located at route position
 *  s0_m is spread over class c's map images with weights exp(-(s_k - s0_m)^2 * inv2s2).
 *  mmm_vpc_spread_sum is the weights' sum (computed at init, to keep each class's total
 *  fixed); mmm_vpc_spread_add adds v times the weights to image_scores. Allocates: never. */
double mmm_vpc_spread_sum(const mmm_map_t *map, uint32_t c, double s0_m, double inv2s2);
void mmm_vpc_spread_add(const mmm_map_t *map, uint32_t c, double s0_m, double inv2s2, double v,
                        float *image_scores);

/** The class-vote core shared by mmm-bow and index. */
typedef struct mmm_vpc_votes {
    const mmm_map_t *map;
    mmm_vpc_config_t cfg;
    uint32_t nclasses;
    uint32_t ndesc;      /**< class descriptors, then (cfg.none_desc) the map's background */
    uint32_t nclass_desc;/**< class descriptors: desc[0 .. nclass_desc) */
    uint8_t *desc;       /**< ndesc * 32, contiguous copy of the map's class descriptors and
                              background descriptors */
    uint32_t *desc_class;/**< ndesc: class code, nclasses for a background descriptor */
    uint64_t none_votes; /**< query descriptors whose nearest was background, since init */
    float *votes;        /**< nclasses: votes (the excess over the background with
                              cfg.bg_frames > 0, else raw) */
    float *bg;           /**< nclasses: running mean of the raw votes (bg_frames > 0) */
    float *gain;         /**< nclasses: votes / raw votes of the last compute (1 when off) */
    uint32_t bg_n;       /**< live images folded into bg so far */
    float *box_w, *box_h;/**< nclasses: mean class box in the map images, px */
    uint32_t *mq;        /**< max_query_desc: query keypoint of each accepted match */
    uint32_t *gsel;      /**< max_query_desc: scratch, one class's matches */
    float *norm;         /**< nclasses: 1 / ndesc_c^class_norm_pow */
    uint32_t *match;     /**< max_query_desc: class descriptor each accepted match hit */
    float *mw;           /**< max_query_desc: each accepted match's margin weight (1, or
                              1 - d1 / (ratio d2) with cfg.vote_margin; votes[] stays a count,
                              mmm-bow applies the weights) */
    uint32_t nmatch;     /**< accepted matches of the last compute */
    /* cfg.match_index == 1: the multi-index hash (mmm_vpc.h, MMM_VPC_MIH_*); NULL when 0 */
    uint32_t mih_bits;   /**< bucket bits t of each table */
    uint32_t mih_key_bits;/**< key bits w = max(16, t) of each table */
    uint32_t *mih_begin; /**< MMM_VPC_MIH_TABLES * (2^t + 1): table j's bucket b holds
                              mih_ids[j * ndesc + mih_begin[j * (2^t + 1) + b] ..
                              mih_begin[j * (2^t + 1) + b + 1]) */
    uint32_t *mih_ids;   /**< MMM_VPC_MIH_TABLES * ndesc: descriptor ids by bucket, ascending
                              within a bucket */
    uint32_t *mih_seen;  /**< ndesc: the query descriptor (epoch) that last examined each
                              descriptor, so a candidate is measured once */
    uint32_t mih_epoch;  /**< current epoch (0 = never; wraps by clearing mih_seen) */
    uint32_t *mih_probe; /**< 16 (MMM_VPC_MIH_MAX_BITS + 1) scratch: one query descriptor's
                              probed buckets, then their sizes */
    uint32_t *mih_start; /**< as many: the probed buckets' starts in mih_ids */
    uint32_t *mih_cand;  /**< scratch: candidates gathered before they are measured */
    uint64_t mih_cand_total; /**< candidates measured since init (distinct per query
                                  descriptor) */
    uint64_t mih_queries;/**< query descriptors looked up since init */
    uint32_t mih_cap;    /**< bucket cap B in force (cfg.index_bucket_cap / _k; 0 = off) */
    uint64_t mih_capped; /**< probes since init that met a bucket of more than mih_cap */
} mmm_vpc_votes_t;

/** Bytes of the vote core for this map and config (MMM_VPC_MIH_* tables included when
 *  cfg->match_index == 1). Allocates: never. */
size_t mmm_vpc_votes_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg);
/** Bytes the match_index 1 tables add for ndesc class descriptors (arena padding included),
 *  the figure mmm_vpc.h documents. Allocates: never. */
size_t mmm_vpc_votes_index_mem_size(uint32_t ndesc);
/** Bucket bits t of the hash tables for ndesc class descriptors (mmm_vpc.h). */
uint32_t mmm_vpc_votes_index_bits(uint32_t ndesc);
mmm_status_t mmm_vpc_votes_init(mmm_vpc_votes_t *vt, const mmm_map_t *map,
                                const mmm_vpc_config_t *cfg, mmm_arena_t *a);
/** Fill vt->votes from the query's ORB descriptors (exact or indexed, cfg.match_index). */
void mmm_vpc_votes_compute(mmm_vpc_votes_t *vt, const mmm_vpc_query_t *q);
/** cfg.none_k > 0: rescale image_scores[0..nimages) (from vt's last compute) to sum 1, the
 *  share V / (V + none_k) as they were and the rest flat (V: the votes of every class); all
 *  zero stays all zero (the MCL's flat update). No-op when none_k is 0. */
void mmm_vpc_votes_confidence(const mmm_vpc_votes_t *vt, float *image_scores,
                              uint32_t nimages);

#endif
