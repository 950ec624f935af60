/* mmm_localizer.h - the on-robot localizer: live CAMERA frames and POSE odometry in, ranked
 * route hypotheses out (DESIGN §4.6-4.7).
 *
 * Per frame: decode (JPEG/PNG/raw) into a gray buffer sized at init -> optional resize to a
 * working width -> optional histogram equalisation -> ORB (shim orbpre, with the front end the
 * map records: mmm_localizer_orbpre_params) -> place classifier (mmm_vpc.h): a score per map image ->
 * per hypothesis v(p) = max score of the map images whose route position is nearest to s_p
 * -> MCL perception (mmm_mcl.h). Each POSE moves every hypothesis by the route distance
 * travelled since the previous POSE (s_m difference; drift-free).
 *
 * Call sequence: mmm_localizer_config_default -> mmm_localizer_mem_size -> mmm_localizer_init
 *                -> (mmm_localizer_pose | mmm_localizer_step | mmm_localizer_ranked)...
 *                -> mmm_localizer_reset ... -> mmm_localizer_fini.
 * Memory: every buffer comes from the caller's block at init (sized from the config and the
 * map); no heap allocation per frame in this library. The ORB extractor is a shim object
 * created at init (OpenCV allocates inside the shim: the documented exception, mmm_cv_orb.h).
 * Full-buffer policy: a frame larger than max_width_px x max_height_px is REJECTED
 * (stats.frames_oversize++); a frame that fails to decode is rejected (stats.frames_bad++);
 * ORB keypoints beyond orb_max_features are dropped by the extractor (weakest first).
 * Thread-safety: single-threaded object; the map and vocabulary it keeps are read-only.
 * Allocates: mmm_localizer_init creates the shim's ORB extractor; nothing else, ever. */
#ifndef MMM_LOCALIZER_H
#define MMM_LOCALIZER_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_camview.h"
#include "mmm_cv_orb.h"
#include "mmm_log.h"
#include "mmm_map.h"
#include "mmm_mcl.h"
#include "mmm_msg_hypothesis_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_status.h"
#include "mmm_vpc.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Configuration (every capacity), checked by _init. */
typedef struct mmm_localizer_config {
    uint32_t max_width_px;     /**< widest frame accepted (REJECT above) */
    uint32_t max_height_px;    /**< tallest frame accepted (REJECT above) */
    uint32_t work_width_px;    /**< 0 = ORB on the frame as is; else resize to this width
                                    (aspect kept; must be <= 2 * max_width_px) */
    uint32_t orb_max_features; /**< ORB keypoints per frame (= vpc.max_query_desc cap) */
    int equalize;              /**< 1 = histogram-equalise the gray frame before ORB */
    int orb_fast_threshold;    /**< FAST threshold */
    const mmm_vpc_ops_t *vpc;  /**< classifier (mmm_vpc_find); kept */
    mmm_vpc_config_t vpc_cfg;  /**< classifier settings; copied */
    double hyp_spacing_m;      /**< MCL hypothesis spacing D_o, m */
    uint32_t top_k;            /**< hypotheses reported by _ranked at most */
    double nms_m;              /**< NMS radius for _ranked, m (0 = none) */
    mmm_log_fn log;            /**< optional; NULL = silent */
    void *log_user;            /**< passed to log */
} mmm_localizer_config_t;

/** Counters (cumulative since init). */
typedef struct mmm_localizer_stats {
    uint64_t frames_in;        /**< _step/_score calls */
    uint64_t frames_processed; /**< frames scored */
    uint64_t frames_bad;       /**< undecodable / unsupported pixel format */
    uint64_t frames_oversize;  /**< larger than the configured maximum (rejected) */
    uint64_t poses_in;         /**< _pose calls */
    uint64_t poses_bad;        /**< pose with a NaN / infinite field (ignored) */
    uint64_t orb_last;         /**< ORB descriptors in the last frame */
    double ms_decode, ms_orb, ms_vpc, ms_mcl; /**< last frame's stage times, ms */
} mmm_localizer_stats_t;

/** The localizer. Fields are private; exposed for static storage only. */
typedef struct mmm_localizer {
    mmm_localizer_config_t cfg;
    const mmm_map_t *map;
    mmm_mcl_t mcl;
    mmm_vpc_t vpc;
    void *orb;                 /**< mmm_cv_orb_t */
    uint8_t *gray;             /**< max_w * max_h */
    uint8_t *work;             /**< work buffer (resize), or NULL */
    size_t work_cap;
    uint8_t *desc;             /**< orb_max_features * 32 */
    float *xy;                 /**< orb_max_features * 2: keypoints in map-image pixels */
    float *image_scores;       /**< nimages */
    float *hyp_scores;         /**< N */
    uint32_t *image_hyp;       /**< nimages: hypothesis nearest to each map image */
    uint32_t *rank_idx;        /**< top_k */
    int have_pose;
    double last_s_m;
    mmm_localizer_stats_t stats;
} mmm_localizer_t;

/** Defaults: 1920 x 1080 max, work width 0, 1000 ORB features, FAST 20, vpc "mmm-bow",
 *  D_o 1 m, top_k 200, nms 0. (The ORB front end is the map's.) */
mmm_localizer_config_t mmm_localizer_config_default(void);

/** The ORB extractor settings for a map: its recorded front end (mode, CLAHE, gamma, grid)
 *  with the given feature cap and FAST threshold. The localizer uses it for query frames and
 *  mmm-vocab / mmm-eval for the BOW vocabulary, so every side describes images alike.
 *  @return the params (checked by mmm_cv_orbpre_create). Allocates: never. */
mmm_cv_orbpre_params_t mmm_localizer_orbpre_params(const mmm_map_t *map, uint32_t max_features,
                                                   int fast_threshold);

/** "mode clahe clip 2 tiles 8 gamma 1 grid 200/4" (or "... grid off") for a map's front end,
 *  into buf (NUL-terminated, truncated to len). @return buf. Allocates: never. */
const char *mmm_localizer_orbpre_describe(const mmm_map_t *map, char *buf, size_t len);

/** Bytes of the block for this config and map (0 when invalid). Allocates: never. */
size_t mmm_localizer_mem_size(const mmm_localizer_config_t *cfg, const mmm_map_t *map);

/** Build the localizer in a caller block; MCL starts uniform.
 *  @param[out] loc  object
 *  @param[in]  cfg  copied
 *  @param[in]  map  loaded map; kept (must outlive loc)
 *  @param[in]  mem, len  block of >= mmm_localizer_mem_size bytes; kept
 *  @return MMM_OK, MMM_E_INVAL (bad config, classifier cannot serve this map),
 *          MMM_E_NOMEM (block too small), MMM_E_BACKEND (ORB creation failed).
 *  Allocates: the shim's ORB extractor (OpenCV). */
MMM_NODISCARD mmm_status_t mmm_localizer_init(mmm_localizer_t *loc,
                                              const mmm_localizer_config_t *cfg,
                                              const mmm_map_t *map, void *mem, size_t len);

/** Release the ORB extractor (the block belongs to the caller). NULL is fine. */
void mmm_localizer_fini(mmm_localizer_t *loc);

/** MCL back to uniform, odometry reference forgotten; counters kept. Allocates: never. */
void mmm_localizer_reset(mmm_localizer_t *loc);

/** Odometry: moves the hypotheses by pose->s_m minus the previous pose's s_m.
 *  @param[in] pose  borrowed
 *  @return MMM_OK, MMM_E_INVAL (NaN/infinite s_m, x_m, y_m or yaw_rad: the whole pose is
 *          ignored, stats.poses_bad++).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_localizer_pose(mmm_localizer_t *loc, const mmm_msg_pose_t *pose);

/** Score a frame without touching the MCL: decode, ORB, classifier, per-hypothesis scores.
 *  @param[in]  cam         parsed CAMERA message; borrowed
 *  @param[out] out_scores  view of N per-hypothesis scores v(p) >= 0, valid until the next
 *                          _score/_step (may be NULL)
 *  @return MMM_OK, MMM_E_FULL (frame larger than the config: rejected), MMM_E_DECODE
 *          (undecodable, unsupported format), MMM_E_BACKEND. Allocates: never (OpenCV may
 *          inside the shim). */
MMM_NODISCARD mmm_status_t mmm_localizer_score(mmm_localizer_t *loc, const mmm_camview_t *cam,
                                               const float **out_scores);

/** _score, then the MCL perception update L += dL.
 *  @return as _score. Allocates: never (OpenCV may inside the shim). */
MMM_NODISCARD mmm_status_t mmm_localizer_step(mmm_localizer_t *loc, const mmm_camview_t *cam);

/** Ranked hypotheses, best first, NMS at cfg.nms_m.
 *  @param[out] out    cap hypotheses {s_m, score = L}
 *  @param[in]  cap    capacity (at most cfg.top_k are written)
 *  @param[out] out_n  written
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_localizer_ranked(mmm_localizer_t *loc, mmm_msg_hypothesis_t *out,
                                                uint32_t cap, uint32_t *out_n);

/** Histogram-equalise a gray view into dst (dst->width/height = src's; may alias src's data
 *  when the strides agree). Allocates: never. */
void mmm_localizer_equalize(const mmm_img_u8_t *src, uint8_t *dst, uint32_t dst_stride);

/** Counters. */
const mmm_localizer_stats_t *mmm_localizer_stats(const mmm_localizer_t *loc);

/** The MCL state (read-only view). */
const mmm_mcl_t *mmm_localizer_mcl(const mmm_localizer_t *loc);

/** The per-map-image scores of the last successful mmm_localizer_score / _step (nimages
 *  values >= 0, the classifier's output before the per-hypothesis maximum); view valid until
 *  the next _score / _step. Allocates: never. */
const float *mmm_localizer_image_scores(const mmm_localizer_t *loc);

/** The classifier (read-only view). */
const mmm_vpc_t *mmm_localizer_vpc(const mmm_localizer_t *loc);

#ifdef __cplusplus
}
#endif
#endif
