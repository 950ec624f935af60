/* mmm_box.h - the box source of the mapper (DESIGN 4.2): class-agnostic object boxes per
 * frame, from the built-in tiny YOLOv3 (OpenCV DNN through the mmm_cv_dnn shim), from an
 * external detector on the BOXES channel matched to frames by utime, or none.
 *
 * YOLO: score = objectness alone, kept at >= obj_thresh, then NMS at nms_iou, strongest
 * first, at most max_boxes (extra boxes dropped and counted); run on every every_k-th frame
 * (by frame index), other frames get no boxes.
 * LCM: decoded BOXES messages wait in a ring of ring_len entries (power of two; policy
 * EVICT_OLDEST, counted as unmatched when never used). A frame takes the entry whose utime is
 * within match_tol_us of its own; entries older than a processed frame that were never taken
 * belong to no frame and are counted unmatched.
 *
 * Call sequence: mmm_box_mem_size -> mmm_box_init -> (mmm_box_offer ... mmm_box_detect /
 * mmm_box_take) ... -> mmm_box_fini.
 * Thread-safety: one object per thread. The mapper's two-thread pipeline hands the network to
 * its detector thread through mmm_box_detect_counted (or, split, mmm_box_detect_mid_counted),
 * which touches only the network (its back), the candidate scratch and the caller's counters
 * (never b->stats), while the mapper thread keeps to the other calls (mmm_box_due,
 * mmm_box_reset, and mmm_box_front on another buffer: fields the detector does not read);
 * with pipe_share the mapper thread detects on a second object of its own (same config).
 * Allocates: mmm_box_init loads the network in the shim (heap, once); our code never
 * allocates. OpenCV DNN uses internal scratch inside the shim calls. */
#ifndef MMM_BOX_H
#define MMM_BOX_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_cv_dnn.h"
#include "mmm_img.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Most boxes per frame the mapper can carry (BOXES' fixed array size). */
#define MMM_BOX_MAX_PER_FRAME 64u

/** Where the boxes come from. */
typedef enum mmm_box_kind {
    MMM_BOX_NONE = 0, /**< no boxes: tracks only */
    MMM_BOX_YOLO = 1, /**< built-in tiny YOLOv3 */
    MMM_BOX_LCM = 2   /**< the BOXES channel, matched by utime */
} mmm_box_kind_t;

/** A box of one frame, px (x, y = top-left corner; origin = centre of the top-left pixel). */
typedef struct mmm_box_det {
    float x_px;       /**< left, px */
    float y_px;       /**< top, px */
    float w_px;       /**< width, px, > 0 */
    float h_px;       /**< height, px, > 0 */
    float score;      /**< detector score in [0, 1] (YOLO: objectness) */
    int32_t class_id; /**< detector class, -1 when unknown */
} mmm_box_det_t;

/** Box-source config; checked by mmm_box_init. */
typedef struct mmm_box_config {
    mmm_box_kind_t kind;      /**< source */
    const char *cfg_path;     /**< YOLO: Darknet cfg file; borrowed during init */
    const char *weights_path; /**< YOLO: Darknet weights file; borrowed during init */
    uint32_t input_px;        /**< YOLO input side, px (paper: 256), multiple of 32 */
    uint32_t keep_aspect;     /**< YOLO: 1 = input_px on the frame's longer side, the other
                                   scaled alike (up to a multiple of 32); 0 = square input */
    float obj_thresh;         /**< YOLO objectness threshold, [0, 1] */
    float nms_iou;            /**< YOLO NMS IoU, (0, 1] */
    uint32_t every_k;         /**< YOLO runs on frames with index % every_k == 0 (>= 1) */
    uint32_t max_candidates;  /**< YOLO rows over the threshold kept before NMS */
    uint32_t max_boxes;       /**< boxes per frame, 1..MMM_BOX_MAX_PER_FRAME */
    uint32_t ring_len;        /**< LCM: pending BOXES messages, power of two */
    int64_t match_tol_us;     /**< LCM: |frame utime - boxes utime| allowed, us (>= 0) */
    uint32_t split_layers;    /**< YOLO: 0 = the network whole; k = also load it as a front
                                   of its first k layers and a back (mmm_box_front,
                                   mmm_box_detect_mid_counted; mmm_cv_dnn_split) */
    uint32_t split_bufs;      /**< YOLO with split_layers: front outputs kept (pipeline slots; 0 for
                                   an object that runs only backs) */
} mmm_box_config_t;

/** Counters. */
typedef struct mmm_box_stats {
    uint64_t frames_detected;  /**< frames the detector ran on (or boxes were taken for) */
    uint64_t boxes;            /**< boxes handed out */
    uint64_t boxes_dropped;    /**< boxes over max_boxes (or candidate capacity), dropped */
    uint64_t boxes_unmatched;  /**< BOXES messages that matched no processed frame */
    uint64_t boxes_invalid;    /**< boxes with a NaN, negative or empty rectangle, skipped */
    uint64_t frames_no_boxes;  /**< LCM: frames processed with no BOXES entry */
} mmm_box_stats_t;

/** One pending BOXES message. */
typedef struct mmm_box_entry {
    int64_t utime;                            /**< frame utime the boxes belong to, us */
    uint32_t n;                               /**< valid boxes */
    mmm_box_det_t det[MMM_BOX_MAX_PER_FRAME]; /**< boxes */
} mmm_box_entry_t;

/** The box source. Fields are private to mmm_box.c (public for embedding only). */
typedef struct mmm_box {
    mmm_box_config_t cfg;      /**< copy (paths cleared after init) */
    mmm_cv_dnn_t *dnn;         /**< YOLO network (owned) */
    mmm_cv_det_t *cvdet;       /**< [max_boxes] scratch */
    mmm_box_entry_t *ring;     /**< [ring_len] LCM pending entries */
    uint32_t head, tail;       /**< free-running ring indices */
    int64_t last_frame_utime;  /**< utime of the last frame boxes were asked for, us */
    int have_last;             /**< last_frame_utime is set */
    mmm_box_stats_t stats;     /**< counters */
} mmm_box_t;

/** Defaults: YOLO, input 256, objectness >= 0.01, NMS 0.45, every frame, 64 boxes, ring 16.
 *  Paths stay NULL. Allocates: never. */
void mmm_box_config_default(mmm_box_config_t *cfg);

/** Bytes of caller block mmm_box_init needs (0 when cfg is invalid). Allocates: never. */
size_t mmm_box_mem_size(const mmm_box_config_t *cfg);

/** Set up the box source; YOLO loads the network once and runs it on a blank frame.
 *  @param[in] mem, len  block of mmm_box_mem_size(cfg) bytes; kept until mmm_box_fini
 *  @return MMM_OK, MMM_E_INVAL (bad config), MMM_E_NOMEM, MMM_E_IO (model file missing or
 *          unreadable), MMM_E_DECODE (OpenCV rejects the model), MMM_E_BACKEND.
 *  Allocates: the network (heap, inside the shim, once). */
MMM_NODISCARD mmm_status_t mmm_box_init(mmm_box_t *b, const mmm_box_config_t *cfg, void *mem,
                                        size_t len);

/** 1 when the detector is due on frame `frame_index` (YOLO: every_k-th frame; LCM: always;
 *  NONE: never). Allocates: never. */
int mmm_box_due(const mmm_box_t *b, int64_t frame_index);

/** Run the built-in detector on a BGR frame.
 *  @param[in]  bgr    3-channel view; borrowed
 *  @param[out] out    at least max_boxes entries
 *  @param[out] out_n  boxes written
 *  @return MMM_OK, MMM_E_INVAL (not YOLO, bad view), MMM_E_BACKEND.
 *  Policy: boxes over max_boxes are dropped (stats.boxes_dropped). Allocates: never in our
 *  code (OpenCV DNN scratch inside the shim). */
MMM_NODISCARD mmm_status_t mmm_box_detect(mmm_box_t *b, const mmm_img_u8_t *bgr,
                                          mmm_box_det_t *out, uint32_t *out_n);

/** mmm_box_detect, counting into *stats (added to, never cleared) instead of b->stats; for a
 *  caller that runs the detector on another thread and adds the counts later
 *  (mmm_box_add_stats). Same results and policy as mmm_box_detect. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_box_detect_counted(mmm_box_t *b, const mmm_img_u8_t *bgr,
                                                  mmm_box_det_t *out, uint32_t *out_n,
                                                  mmm_box_stats_t *stats);

/** Run the front of a split network (split_layers > 0) on a frame into buffer `buf`
 *  (0 .. split_bufs - 1). Thread-safety: touches only the front and that buffer, so the
 *  mapper thread runs it while its detector thread runs mmm_box_detect_mid_counted on this
 *  object's other buffers.
 *  @return MMM_OK, MMM_E_INVAL (not split, buf out of range, bad view), MMM_E_BACKEND.
 *  Allocates: never in our code (OpenCV DNN scratch inside the shim). */
MMM_NODISCARD mmm_status_t mmm_box_front(mmm_box_t *b, const mmm_img_u8_t *bgr, uint32_t buf);

/** The back of b's split network on buffer `buf` of `src` (b itself, or another object split
 *  alike), counted into *stats as mmm_box_detect_counted counts: the same boxes, bit for bit,
 *  as mmm_box_detect on the frame given to mmm_box_front. Allocates: never in our code. */
MMM_NODISCARD mmm_status_t mmm_box_detect_mid_counted(mmm_box_t *b, const mmm_box_t *src,
                                                      uint32_t buf, mmm_box_det_t *out,
                                                      uint32_t *out_n, mmm_box_stats_t *stats);

/** Add counters gathered by mmm_box_detect_counted to b->stats. Allocates: never. */
void mmm_box_add_stats(mmm_box_t *b, const mmm_box_stats_t *add);

/** Queue a decoded BOXES message (LCM source).
 *  @param[in] msg  decoded message; copied
 *  @return MMM_OK, MMM_E_INVAL (not LCM, NULL), MMM_E_DECODE (nboxes outside 0..64: message
 *          ignored). Messages older than the last processed frame are counted unmatched at
 *          once. Policy: EVICT_OLDEST when the ring is full (stats.boxes_unmatched++).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_box_offer(mmm_box_t *b, const mmm_msg_boxes_t *msg);

/** 1 when the ring holds an entry for `utime`, or an entry newer than it (so none will
 *  come). Allocates: never. */
int mmm_box_ready(const mmm_box_t *b, int64_t utime);

/** Take the boxes of the frame at `utime` (LCM source); older entries that were never taken
 *  are discarded and counted unmatched.
 *  @param[out] out    at least max_boxes entries
 *  @param[out] out_n  boxes written (0 when no entry matches: stats.frames_no_boxes++)
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_box_take(mmm_box_t *b, int64_t utime, mmm_box_det_t *out,
                                        uint32_t *out_n);

/** Forget pending LCM entries (stream restart); they are counted unmatched.
 *  Allocates: never. */
void mmm_box_reset(mmm_box_t *b);

/** Release the network. Allocates: never. */
void mmm_box_fini(mmm_box_t *b);

/** Counters. Allocates: never. */
const mmm_box_stats_t *mmm_box_stats(const mmm_box_t *b);

#ifdef __cplusplus
}
#endif
#endif
