/* mmm_intake.h - fixed-memory intake of the mapper: a bounded queue of raw CAMERA messages
 * and a ring of recent poses.
 *
 * Frame queue: queue_len slots (power of two) of slot_bytes each, filled by copying the
 * encoded message; policy EVICT_OLDEST when full (the caller counts the eviction), REJECT a
 * message larger than a slot. Pose ring: ring_len poses (power of two), EVICT_OLDEST; a
 * frame's pose is interpolated linearly by utime between the poses around it (yaw along
 * the shorter arc), or held from the nearest pose within max_gap_us.
 *
 * Call sequence: mmm_fqueue_mem_size -> mmm_fqueue_init -> push/front/pop ...;
 * mmm_posering_mem_size -> mmm_posering_init -> push/lookup ...
 * Thread-safety: one object per thread. Allocates: never. */
#ifndef MMM_INTAKE_H
#define MMM_INTAKE_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** One queued frame: a copy of the encoded CAMERA message. */
typedef struct mmm_fslot {
    uint8_t *bytes;      /**< slot storage (slot_bytes) */
    size_t len;          /**< bytes used */
    int64_t utime;       /**< the frame's utime, us */
    int64_t frame_index; /**< index in the camera stream (every CAMERA message counts) */
} mmm_fslot_t;

/** Bounded frame queue. Fields private to mmm_intake.c. */
typedef struct mmm_fqueue {
    mmm_fslot_t *slot;   /**< [cap] */
    uint32_t cap;        /**< slots, power of two */
    size_t slot_bytes;   /**< bytes per slot */
    uint32_t head, tail; /**< free-running */
} mmm_fqueue_t;

/** Bytes mmm_fqueue_init needs (0 when cap is not a power of two or slot_bytes is 0). */
size_t mmm_fqueue_mem_size(uint32_t cap, size_t slot_bytes);

/** @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM (block too small). mem is kept. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_fqueue_init(mmm_fqueue_t *q, uint32_t cap, size_t slot_bytes,
                                           void *mem, size_t len);

/** Copy a message into the queue.
 *  @param[in]  buf, len     encoded message; copied
 *  @param[out] out_evicted  1 when the oldest frame was dropped to make room
 *  @return MMM_OK, MMM_E_FULL (len > slot_bytes: rejected, queue unchanged), MMM_E_INVAL.
 *  Policy: EVICT_OLDEST when all slots are used. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_fqueue_push(mmm_fqueue_t *q, const void *buf, size_t len,
                                           int64_t utime, int64_t frame_index,
                                           int *out_evicted);

/** Frames queued. Allocates: never. */
uint32_t mmm_fqueue_count(const mmm_fqueue_t *q);

/** The oldest frame (NULL when empty); view valid until the next push or pop. */
const mmm_fslot_t *mmm_fqueue_front(const mmm_fqueue_t *q);

/** The newest frame (NULL when empty); view valid until the next push or pop. */
const mmm_fslot_t *mmm_fqueue_back(const mmm_fqueue_t *q);

/** The i-th oldest frame (0 = front; NULL when fewer than i + 1 are queued); view valid
 *  until the next push or pop. Allocates: never. */
const mmm_fslot_t *mmm_fqueue_at(const mmm_fqueue_t *q, uint32_t i);

/** Drop the oldest frame (no-op when empty). Allocates: never. */
void mmm_fqueue_pop(mmm_fqueue_t *q);

/** Drop every frame. Allocates: never. */
void mmm_fqueue_clear(mmm_fqueue_t *q);

/** A planar pose. */
typedef struct mmm_pose {
    int64_t utime;  /**< us */
    double s_m;     /**< route distance, m */
    double x_m;     /**< m */
    double y_m;     /**< m */
    double yaw_rad; /**< rad */
} mmm_pose_t;

/** Ring of recent poses. Fields private to mmm_intake.c. */
typedef struct mmm_posering {
    mmm_pose_t *p;       /**< [cap] */
    uint32_t cap;        /**< power of two */
    uint32_t head, tail; /**< free-running */
} mmm_posering_t;

/** Bytes mmm_posering_init needs (0 when cap is not a power of two). */
size_t mmm_posering_mem_size(uint32_t cap);

/** @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM. mem is kept. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_posering_init(mmm_posering_t *r, uint32_t cap, void *mem,
                                             size_t len);

/** Add a pose; utimes must not decrease.
 *  @return MMM_OK; MMM_E_INVAL (a field is NaN/inf: rejected); MMM_E_DECODE (utime older
 *          than the newest pose: the ring is cleared and restarted with this pose — a new
 *          time line). An equal utime replaces the newest pose.
 *  Policy: EVICT_OLDEST when full. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_posering_push(mmm_posering_t *r, const mmm_pose_t *pose);

/** Pose at `utime`: interpolated between the poses around it, else the nearest pose when it
 *  is within max_gap_us.
 *  @return 1 and *out set, or 0 (no usable pose). Allocates: never. */
int mmm_posering_lookup(const mmm_posering_t *r, int64_t utime, int64_t max_gap_us,
                        mmm_pose_t *out);

/** utime of the newest pose, or INT64_MIN when empty. Allocates: never. */
int64_t mmm_posering_newest_utime(const mmm_posering_t *r);

/** Drop every pose. Allocates: never. */
void mmm_posering_clear(mmm_posering_t *r);

#ifdef __cplusplus
}
#endif
#endif
