/* mmm_klt.h - KLT point trajectories in fixed memory (DESIGN 4.1).
 *
 * Shi-Tomasi corners are tracked frame to frame by pyramidal Lucas-Kanade (OpenCV, through
 * the mmm_cv_klt shim) with a forward-backward check. Tracks live in a slot array of
 * max_tracks entries with an index free list; a lost track frees its slot, and when at least
 * refill_min_free slots are free, up to max_corners new corners, detected away from the live
 * points (mask), take free slots. Every new track gets a fresh 64-bit id; ids never repeat
 * during the object's life (also across mmm_klt_reset).
 *
 * Motion-adaptive depth (adaptive_levels): per-point LK work grows with the number of pyramid
 * levels, and a slow camera needs few of them. Each frame is tracked with the fewest levels
 * whose reach covers level_margin x the previous frame's 90th-percentile displacement (all
 * levels on the first frame, after a reset, or when fewer than 8 tracks survived). When more
 * points fail at that depth (LK status or forward-backward error) than the previous frame's
 * failure share predicts (retry_ratio), the failed ones are tracked again at full depth, so a
 * sudden fast motion costs one retry instead of the tracks, while a stream whose tracks die
 * often anyway (large viewpoint steps) is not charged a retry every frame.
 *
 * Call sequence: mmm_klt_mem_size -> mmm_klt_init -> mmm_klt_step ... [mmm_klt_reset] ->
 * mmm_klt_fini.
 * Thread-safety: one object per thread.
 * Allocates: mmm_klt_init creates the shim's KLT object (OpenCV buffers, heap, once); our code
 * never allocates (slots and scratch live in the caller's block). OpenCV may use internal
 * scratch inside the shim calls. */
#ifndef MMM_KLT_H
#define MMM_KLT_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_cv_klt.h"
#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** KLT limits and constants; every field is checked by mmm_klt_init. */
typedef struct mmm_klt_config {
    uint32_t max_width_px;     /**< largest frame, px */
    uint32_t max_height_px;    /**< px */
    uint32_t max_tracks;       /**< live track slots (DESIGN: 1500); REJECT new corners when full */
    uint32_t max_corners;      /**< corners detected per refill (DESIGN: 200) */
    float quality;             /**< Shi-Tomasi qualityLevel (DESIGN: 0.05) */
    float min_distance_px;     /**< Shi-Tomasi minDistance and live-point mask radius (5) */
    uint32_t block_px;         /**< Shi-Tomasi block size, px */
    uint32_t refill_min_free;  /**< refill when at least this many slots are free (>= 1) */
    uint32_t win_px;           /**< LK window side, px, odd */
    uint32_t levels;           /**< LK pyramid levels above the base */
    uint32_t lk_max_iters;     /**< LK iterations per level */
    float lk_eps_px;           /**< LK convergence, px */
    float lk_min_eig;          /**< LK minimum eigenvalue */
    float fb_max_px;           /**< forward-backward error above which a track dies, px */
    uint32_t adaptive_levels;  /**< 1: pyramid depth from the last frame's motion (below) */
    uint32_t min_levels;       /**< adaptive: fewest levels used (<= levels) */
    float level_margin;        /**< adaptive: LK reach must be >= margin x the last frame's
                                    90th-percentile track displacement (> 0) */
    float retry_ratio;         /**< adaptive: the failed points are tracked again at full depth
                                    when there are more than retry_ratio x the previous frame's
                                    final failure share x n + 8 of them (>= 0) */
    int32_t fb_levels;         /**< backward LK pass: -1 = independent (from the forward result,
                                    forward depth); 0..8 = started at the original point
                                    with at most this many levels (VINS-style, cheaper) */
    uint32_t predict;          /**< 1: the forward pass starts at point + the track's last
                                    displacement (new tracks: the last frame's median one);
                                    adaptive depth then covers the prediction's error */
} mmm_klt_config_t;

/** Cumulative counters (since init or the last reset of the counters). */
typedef struct mmm_klt_stats {
    uint64_t born;        /**< tracks started */
    uint64_t died_lk;     /**< lost: LK failed (either pass) */
    uint64_t died_fb;     /**< lost: forward-backward error above fb_max_px */
    uint64_t died_border; /**< lost: point left the image */
    uint64_t died_reset;  /**< ended by mmm_klt_reset (size change, stream restart) */
    uint64_t refills;     /**< corner detections run */
    uint64_t tracked_frames; /**< frames on which tracking ran */
    uint64_t levels_sum;  /**< pyramid levels used, summed over tracked frames */
    uint64_t retried;     /**< points that failed at a shallow depth and were tracked again at
                               full depth (adaptive) */
    uint64_t rescued;     /**< of those, points the full-depth pass kept */
} mmm_klt_stats_t;

/** The tracker. Fields are private to mmm_klt.c (public for embedding only). */
typedef struct mmm_klt {
    mmm_klt_config_t cfg;  /**< copy of the config */
    mmm_cv_klt_t *cv;      /**< shim backend (owned) */
    uint64_t next_id;      /**< next fresh track id (ids start at 1) */
    uint32_t nlive;        /**< live tracks */
    uint32_t nfree;        /**< entries on the free list */
    uint32_t width_px;     /**< size of the current frame, px (0 = none yet) */
    uint32_t height_px;    /**< px */
    uint64_t *id;          /**< [max_tracks] track id per slot (0 = free) */
    float *x_px;           /**< [max_tracks] current point, px */
    float *y_px;           /**< [max_tracks] */
    uint32_t *age;         /**< [max_tracks] frames seen (1 at birth) */
    uint32_t *free_list;   /**< [max_tracks] free slot indices (stack) */
    uint32_t *gather;      /**< [max_tracks] scratch: slot of each tracked point */
    float *pxy;            /**< [2*max_tracks] scratch: points in the previous frame */
    float *nxy;            /**< [2*max_tracks] scratch: points in the current frame */
    float *fb;             /**< [max_tracks] scratch: forward-backward error */
    uint8_t *ok;           /**< [max_tracks] scratch: LK status */
    float *cxy;            /**< [2*max_corners] scratch: new corners */
    uint32_t *ridx;        /**< [max_tracks] scratch: index of each retried point */
    float *rpxy;           /**< [2*max_tracks] scratch: retried points, previous frame */
    float *rnxy;           /**< [2*max_tracks] scratch: retried points, current frame */
    float *rfb;            /**< [max_tracks] scratch: retried points' forward-backward error */
    uint8_t *rok;          /**< [max_tracks] scratch: retried points' LK status */
    float *mot;            /**< [max_tracks] scratch: displacement of each surviving track
                                (from its prediction when predicting) */
    float *vx_px;          /**< [max_tracks] last displacement per slot, px (predict, age >= 2) */
    float *vy_px;          /**< [max_tracks] */
    float *gxy;            /**< [2*max_tracks] scratch: predicted points in the current frame */
    float *mvx;            /**< [max_tracks] scratch: displacements for the median */
    float *mvy;            /**< [max_tracks] */
    float vmed_x_px;       /**< last frame's median displacement (prediction for new tracks) */
    float vmed_y_px;       /**< px */
    float motion_px;       /**< last frame's 90th-percentile displacement (inf: unknown) */
    float fail_share;      /**< last frame's final share of tracked points lost (0..1) */
    mmm_klt_stats_t stats; /**< counters */
} mmm_klt_t;

/** Fill cfg with the DESIGN 4.1 defaults for frames up to w x h px.
 *  Allocates: never. */
void mmm_klt_config_default(mmm_klt_config_t *cfg, uint32_t max_width_px, uint32_t max_height_px);

/** Bytes of caller block mmm_klt_init needs for cfg (0 when cfg is invalid).
 *  Allocates: never. */
size_t mmm_klt_mem_size(const mmm_klt_config_t *cfg);

/** Set up a tracker in the caller's block.
 *  @param[out] k    tracker
 *  @param[in]  cfg  config; copied
 *  @param[in]  mem  block of mmm_klt_mem_size(cfg) bytes; kept until mmm_klt_fini
 *  @param[in]  len  bytes at mem
 *  @return MMM_OK, MMM_E_INVAL (bad config or NULL), MMM_E_NOMEM (block too small),
 *          MMM_E_BACKEND / MMM_E_NOMEM from the shim.
 *  Allocates: the shim's KLT object (heap, once). */
MMM_NODISCARD mmm_status_t mmm_klt_init(mmm_klt_t *k, const mmm_klt_config_t *cfg, void *mem,
                                        size_t len);

/** Track every live point into `gray`, kill lost ones, then refill free slots.
 *  The first frame (or the first after a reset or a size change) only detects corners.
 *  @param[in] gray  1-channel frame; borrowed; at most max_width_px x max_height_px
 *  @return MMM_OK, MMM_E_INVAL (NULL, not gray), MMM_E_FULL (frame larger than the
 *          capacity: rejected, tracks unchanged), MMM_E_BACKEND.
 *  A frame of a new size ends every track first (stats.died_reset).
 *  Allocates: never in our code (OpenCV scratch inside the shim). */
MMM_NODISCARD mmm_status_t mmm_klt_step(mmm_klt_t *k, const mmm_img_u8_t *gray);

/** End every track and forget the previous frame; ids keep increasing. Counters are kept.
 *  Allocates: never. */
void mmm_klt_reset(mmm_klt_t *k);

/** Release the shim object. The caller's block may be reused afterwards. Allocates: never. */
void mmm_klt_fini(mmm_klt_t *k);

/** Live tracks. Allocates: never. */
uint32_t mmm_klt_track_count(const mmm_klt_t *k);

/** Slot capacity (max_tracks); slots are indexed 0..capacity-1. Allocates: never. */
uint32_t mmm_klt_capacity(const mmm_klt_t *k);

/** Id of the track in `slot` (0 when the slot is free). Allocates: never. */
uint64_t mmm_klt_track_id(const mmm_klt_t *k, uint32_t slot);

/** Counters. Allocates: never. */
const mmm_klt_stats_t *mmm_klt_stats(const mmm_klt_t *k);

#ifdef __cplusplus
}
#endif
#endif
