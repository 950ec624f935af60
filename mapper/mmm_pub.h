/* mmm_pub.h - encode the mapper's outgoing messages into buffers sized at init.
 *
 * MMM_EDGES (mmm_msg_edges_t): one per processed frame; the buffer is sized for the worst
 * case (max_boxes boxes, max_edges edges). MMM_STATUS (mmm_msg_status_t): counters and
 * per-stage milliseconds under fixed names. The caller hands the bytes to lcm_publish (or
 * any sink). Never calls the generated _publish (which allocates).
 *
 * Call sequence: mmm_pub_mem_size -> mmm_pub_init -> mmm_pub_edges / mmm_pub_status ...
 * Thread-safety: one object per thread. Allocates: never. */
#ifndef MMM_PUB_H
#define MMM_PUB_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_box.h"
#include "mmm_edges.h"
#include "mmm_msg_edges_t.h"
#include "mmm_msg_status_t.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Capacities and names of the publisher. */
typedef struct mmm_pub_config {
    uint32_t max_boxes;               /**< boxes per MMM_EDGES */
    uint32_t max_edges;               /**< edges per MMM_EDGES */
    const char *node;                 /**< status node name; kept (static string) */
    const char *const *counter_names; /**< ncounters names; kept (static strings) */
    uint32_t ncounters;               /**< counters per status message */
    const char *const *stage_names;   /**< nstages names; kept (static strings) */
    uint32_t nstages;                 /**< stages per status message */
} mmm_pub_config_t;

/** Frame header of one MMM_EDGES message. */
typedef struct mmm_pub_frame {
    int64_t utime;        /**< camera frame utime, us */
    int64_t frame_index;  /**< index in the camera stream */
    int32_t width_px;     /**< px */
    int32_t height_px;    /**< px */
    int pose_valid;       /**< 1 when the pose fields are meaningful */
    double s_m, x_m, y_m, yaw_rad; /**< frame pose (m, rad) */
    int32_t ntracks_live; /**< live tracks after this frame */
    int64_t first_box_id; /**< id of boxes[0]; box i gets first_box_id + i */
} mmm_pub_frame_t;

/** Publisher state. Fields private to mmm_pub.c. */
typedef struct mmm_pub {
    mmm_pub_config_t cfg;        /**< copy */
    mmm_msg_frame_box_t *fbox;   /**< [max_boxes] */
    mmm_msg_edge_t *medge;       /**< [max_edges] */
    uint8_t *ebuf;               /**< edges encode buffer */
    size_t ebuf_cap;             /**< bytes */
    uint8_t *sbuf;               /**< status encode buffer */
    size_t sbuf_cap;             /**< bytes */
    int64_t *cval;               /**< [ncounters] */
    float *sms;                  /**< [nstages] */
    int64_t seq_edges;           /**< next MMM_EDGES seq */
    int64_t seq_status;          /**< next MMM_STATUS seq */
} mmm_pub_t;

/** Bytes mmm_pub_init needs (0 when cfg is invalid). Allocates: never. */
size_t mmm_pub_mem_size(const mmm_pub_config_t *cfg);

/** @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM. mem is kept. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_pub_init(mmm_pub_t *p, const mmm_pub_config_t *cfg, void *mem,
                                        size_t len);

/** Encode one MMM_EDGES message (seq = the count of earlier MMM_EDGES messages).
 *  @param[in]  f       frame header; borrowed
 *  @param[in]  boxes   nboxes boxes (<= max_boxes); borrowed
 *  @param[in]  edges   nedges edges (<= max_edges); borrowed
 *  @param[out] out, out_len  view of the encoded bytes, valid until the next mmm_pub_edges
 *  @return MMM_OK, MMM_E_INVAL (counts over capacity, NULL). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_pub_edges(mmm_pub_t *p, const mmm_pub_frame_t *f,
                                         const mmm_box_det_t *boxes, uint32_t nboxes,
                                         const mmm_edge_t *edges, uint32_t nedges,
                                         const void **out, size_t *out_len);

/** Encode one MMM_STATUS message.
 *  @param[in] counters  ncounters values; borrowed
 *  @param[in] stage_ms  nstages values (mean ms per frame over the period); borrowed
 *  @param[out] out, out_len  view valid until the next mmm_pub_status
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_pub_status(mmm_pub_t *p, int64_t utime, const uint64_t *counters,
                                          const float *stage_ms, const void **out,
                                          size_t *out_len);

#ifdef __cplusplus
}
#endif
#endif
