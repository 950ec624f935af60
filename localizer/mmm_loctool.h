/* mmm_loctool.h - helpers shared by mmm-localize, mmm-eval and mmm-vocab (workstation side, not on the robot):
 * a key = value config file for the localizer, LCM log scanning, frame decoding for the
 * offline tools, and the map-maintenance figures R_i / R_p.
 * Allocates: yes (tools). Thread-safety: reentrant. */
#ifndef MMM_LOCTOOL_H
#define MMM_LOCTOOL_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_camview.h"
#include "mmm_localizer.h"
#include "mmm_map.h"
#include "mmm_status.h"
#include "mmm_vocab.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Apply a config file ("key = value" lines, '#' comments) to a localizer config. Keys:
 *  max_width_px max_height_px work_width_px orb_max_features orb_fast_threshold top_k nms_m
 *  hyp_spacing_m max_hamming ratio match_index index_bucket_cap index_bucket_cap_k
 *  index_bucket_sample index_top_k index_min_votes class_norm_pow
 *  src_sigma_m bg_frames bg_k geo_box_scale geo_min_votes none_desc none_k vote_margin equalize
 *  (match_index: 0 exact class-descriptor matching, 1 multi-index hashing, the default;
 *  index_bucket_cap*: the bounded buckets of that hash, off by default; mmm_vpc.h)
 *  (The ORB front end keys orb_pre, orb_clahe_*, orb_gamma,
 *  orb_grid_* belong to mmm-segment: the map records them; here they are an error that says so.)
 *  @param[out] err  "FILE:LINE: reason" on failure
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (unknown key / bad value). */
MMM_NODISCARD mmm_status_t mmm_lt_config_file(const char *path, mmm_localizer_config_t *cfg,
                                              char *err, size_t errlen);

/** One pose sample. */
typedef struct mmm_lt_pose {
    int64_t utime;
    double s_m, x_m, y_m;
} mmm_lt_pose_t;

/** Poses of one channel read from a log, sorted by utime. */
typedef struct mmm_lt_poses {
    mmm_lt_pose_t *p;
    size_t n, cap;
    uint64_t bad; /**< undecodable messages */
} mmm_lt_poses_t;

/** Read every message of pose_ch (and gt_ch, may be NULL) from an LCM log.
 *  @param[out] ncamera  CAMERA (cam_ch) events seen
 *  @return MMM_OK, MMM_E_IO (cannot open), MMM_E_NOMEM. */
MMM_NODISCARD mmm_status_t mmm_lt_read_poses(const char *path, const char *cam_ch,
                                             const char *pose_ch, const char *gt_ch,
                                             mmm_lt_poses_t *pose, mmm_lt_poses_t *gt,
                                             size_t *ncamera, char *err, size_t errlen);

/** Figures of a whole-log check (mmm_lt_scan_log). Offsets are bytes from the file start. */
typedef struct mmm_lt_logscan {
    uint64_t events;            /**< complete events LCM reads */
    uint64_t camera;            /**< events on the camera channel */
    uint64_t camera_bad;        /**< of them not a valid CAMERA image (foreign type, malformed) */
    int64_t first_camera_bad;   /**< offset of the first such event; -1 = none */
    uint64_t pose;              /**< events on the pose channel */
    uint64_t pose_bad;          /**< of them not a pose_t */
    uint64_t skipped_bytes;     /**< bytes between events that LCM skipped over */
    int truncated;              /**< 1: the log ends inside an event (or LCM stops at a corrupt
                                     one): events after end_offset are not used */
    int64_t end_offset;         /**< offset just after the last complete event */
    int64_t file_bytes;         /**< size of the file */
} mmm_lt_logscan_t;

/** Check a whole LCM log before an offline tool uses it: what LCM will read (it stops at the
 *  first event that is cut or corrupt), what lies on the camera and pose channels.
 *  Warnings (through log): a cut tail (used up to its last complete event; names the offset),
 *  bytes skipped between events, CAMERA/POSE events that do not decode (first offset).
 *  @param[in]  cam_ch, pose_ch  channels (pose_ch may be NULL)
 *  @param[out] out      figures (may be NULL)
 *  @param[out] err      "FILE: reason (offset N)" on failure
 *  @return MMM_OK (usable); MMM_E_IO (cannot open); MMM_E_DECODE (no complete LCM event at
 *          all, or events on cam_ch but none of them a valid CAMERA image).
 *  Allocates: LCM's event buffers (freed). */
MMM_NODISCARD mmm_status_t mmm_lt_scan_log(const char *path, const char *cam_ch,
                                           const char *pose_ch, mmm_log_fn log, void *log_user,
                                           mmm_lt_logscan_t *out, char *err, size_t errlen);

/** Pose with exactly this utime, else the latest before it, else the first; NULL if empty. */
const mmm_lt_pose_t *mmm_lt_pose_at(const mmm_lt_poses_t *p, int64_t utime);

void mmm_lt_poses_free(mmm_lt_poses_t *p);

/** Decode a camera view into a heap gray image (tools).
 *  @param[in,out] buf, cap  grown as needed
 *  @return MMM_OK, MMM_E_DECODE, MMM_E_NOMEM, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_lt_gray(const mmm_camview_t *cam, uint8_t **buf, size_t *cap,
                                       mmm_img_u8_t *out);

/** R_i (share of map images holding a class) and R_p (share of map pixels inside class
 *  boxes, boxes clipped to the image, per-image sum capped at the image area). */
void mmm_lt_map_costs(const mmm_map_t *map, double *r_i, double *r_p);

/** Vocabulary build settings. */
typedef struct mmm_lt_vocab_opts {
    uint32_t k, levels, iters;   /**< tree shape (10, 0 = auto: the deepest tree (<= 6) with
                                      >= 2 training descriptors per word, 10 iterations) */
    uint32_t orb_max_features;   /**< per map image (1000) */
    int orb_fast_threshold;      /**< 20 */
    uint32_t max_train_desc;     /**< descriptors used to train the tree (subsampled; 400000) */
    uint64_t seed;               /**< 1 */
    int equalize;                /**< histogram-equalise frames before ORB (as the localizer) */
    const char *cam_ch;          /**< "CAMERA" */
    mmm_log_fn log;              /**< progress / warnings */
    void *log_user;
} mmm_lt_vocab_opts_t;

/** Defaults of mmm_lt_vocab_opts_t. */
mmm_lt_vocab_opts_t mmm_lt_vocab_opts_default(void);

/** Build the BOW baseline's vocabulary + database from the map run's camera log: ORB of every
 *  CAMERA frame whose utime is a map image's utime, tree trained on all of them.
 *  @param[out] images_found  map images matched in the log
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (no frame matched), MMM_E_NOMEM, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_lt_build_vocab(const mmm_map_t *map, const char *map_log,
                                              const mmm_lt_vocab_opts_t *o, mmm_vocab_t **out,
                                              uint32_t *images_found, char *err, size_t errlen);

/** The MCL hypothesis spacing D_o for a map when the config leaves it unset
 *  (*spacing_m <= 0; the tools set 0 before reading --config): the median distance between
 *  consecutive map images (image_s_m steps > 0), capped to the paper's
 *  MMM_MCL_DEFAULT_SPACING_M (1 m); the cap when the map has no such step. A set value is
 *  kept.
 *  @param[in,out] spacing_m  D_o, m
 *  @param[out]    desc       where it came from, with the figures ("from the map: median
 *                            image spacing 0.2 m" / "set in the config"); may be NULL
 *  Allocates: scratch for the steps (freed; out of memory gives the cap). */
void mmm_lt_hyp_spacing(const mmm_map_t *map, double *spacing_m, char *desc, size_t desclen);

/** Warn (through log, MMM_LOG_WARN) where the protocol's scales cannot meet: D_o wider than
 *  correct_m (a goal between two hypotheses may be farther than correct_m from both) or than
 *  nms_m (> 0: NMS suppresses no neighbour), and a route too short for the largest Top-X
 *  after NMS (greedy NMS keeps at most floor((N - 1) / (r + 1)) + 1 hypotheses, r =
 *  floor(nms_m / D_o) bins, N the hypotheses of the route).
 *  @param[in] correct_m  correctness radius, m (< 0: not checked)
 *  @param[in] max_topx   the largest X (0: not checked)
 *  @return warnings given. Allocates: never. */
uint32_t mmm_lt_scale_warnings(double spacing_m, double route_length_m, double correct_m,
                               double nms_m, uint32_t max_topx, mmm_log_fn log, void *log_user);

/** Bytes of a file (0 if unreadable). */
size_t mmm_lt_file_bytes(const char *path);

#ifdef __cplusplus
}
#endif
#endif
