/* mmm_mapper.h - the online mapper: CAMERA/POSE/BOXES in, one MMM_EDGES per processed frame
 * and MMM_STATUS at 1 Hz (by message utime) out, in fixed memory (DESIGN 3, 4.1-4.3, 6).
 *
 * Per frame: parse the queued CAMERA message in place (mmm_camview), decode/convert it into
 * buffers sized at init (gray, plus BGR for the detector), track KLT points (mmm_klt), get
 * the frame's boxes (mmm_box: tiny YOLO, BOXES matched by utime, or none), build the
 * trajectory-box edges (mmm_edges), attach the pose interpolated by utime (mmm_intake) and
 * encode + publish (mmm_pub) through the config's sink.
 *
 * Intake never processes: mmm_mapper_on_camera copies the message into a bounded queue
 * (EVICT_OLDEST, counted dropped_queue), on_pose/on_boxes decode into fixed rings.
 * mmm_mapper_step processes the oldest queued frame once it is ready: a pose at or after its
 * utime has arrived and, with the lcm detector, its BOXES (or newer ones); else when a newer
 * frame is queued (late or missing data; a stream without POSE runs one frame behind), or on
 * `flush`. The output thus depends on the order of the input messages, not on timing: a
 * file:// replay and a live run of the same stream give the same edges.
 *
 * Bad input policy (every case counted, first one logged, then rate-limited; the stream
 * goes on): a message that does not decode (bad_message); an unknown or unsupported pixel
 * format (bad_pixfmt); a corrupt JPEG/PNG (bad_decode); a frame larger than the capacity
 * (rejected_oversize, never reallocated); a size change within the capacity (size_change:
 * the tracker restarts at the new size, tracks end); a frame utime older than the previous
 * frame (utime_backwards: the stream restarts — tracker, pending boxes and poses cleared) or
 * equal to it (utime_backwards: the duplicate is dropped); a POSE with a NaN/inf field
 * (bad_pose, ignored) or an older utime (utime_backwards: the pose ring restarts); BOXES for a
 * frame that was never seen (boxes_unmatched).
 *
 * Call sequence: mmm_mapper_config_default -> [mmm_mapper_config_set ...] ->
 * mmm_mapper_mem_size -> mmm_mapper_init -> (on_camera | on_pose | on_boxes | step)... ->
 * mmm_mapper_finish -> mmm_mapper_fini.
 * Two threads (`threads = 2`, detector yolo): mmm_mapper_init starts one detector thread
 * (joined by mmm_mapper_fini) and sizes pipe_depth + 1 frame slots (gray, BGR, boxes). A
 * frame is decoded into a slot and its BGR image handed to the detector thread while the
 * calling thread runs KLT on it; when the next frames are already queued, up to pipe_depth
 * of them are decoded into the other slots and handed over too before this frame's boxes are
 * awaited, so the detector runs back to back. With pipe_share, the calling thread, instead of
 * waiting for a frame's boxes, detects the oldest frame not yet started on a second network
 * (both cores detect while KLT has nothing to do); every frame's boxes are the same whichever
 * network finds them. With pipe_split (default 2), the calling thread runs the network's first
 * layers of each frame into the slot's buffer before handing the frame over, and the detector
 * (either network) runs the rest: the same boxes bit for bit (mmm_cv_dnn_split).
 * Edges, pose and publishing stay on the calling thread, in frame order. The output (every
 * MMM_EDGES and MMM_STATUS byte but the stage timings) is the one-thread run's: a frame taken
 * ahead and then evicted from the queue is dropped with its counts, and frames that would
 * log or count anything are only decoded in their turn.
 * Thread-safety: one object per thread; calls must not overlap (the detector thread is
 * internal).
 * Allocates: never in this library (one caller block, divided by an arena at init). The
 * shims allocate inside OpenCV: the KLT pyramids and the network once at init, and OpenCV's
 * own per-call scratch (documented in mmm_cv_klt.h, mmm_cv_dnn.h). */
#ifndef MMM_MAPPER_H
#define MMM_MAPPER_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_box.h"
#include "mmm_edges.h"
#include "mmm_klt.h"
#include "mmm_log.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Most frames the two-thread pipeline takes ahead ([pipe_depth]). */
#define MMM_MAPPER_PIPE_DEPTH_MAX 8u
#define MMM_MAPPER_PIPE_SPLIT_MAX 16u /**< pipe_split at most (layers) */

/** Longest channel name / path in the config, bytes incl. NUL. */
#define MMM_MAPPER_NAME_MAX 64u
#define MMM_MAPPER_PATH_MAX 1024u

/** Sink for encoded messages (e.g. a wrapper around lcm_publish).
 *  @return 0 on success, anything else counts publish_fail. */
typedef int (*mmm_mapper_publish_fn)(void *user, const char *channel, const void *buf,
                                     size_t len);

/** Every limit and constant of the mapper; `key = value` names in brackets. */
typedef struct mmm_mapper_config {
    uint32_t max_width_px;      /**< [max_width_px] largest frame, px (1280) */
    uint32_t max_height_px;     /**< [max_height_px] px (720) */
    uint32_t max_msg_bytes;     /**< [max_msg_bytes] largest CAMERA message; 0 = w*h*4 + 64 KiB */
    uint32_t queue_len;         /**< [queue_len] queued raw frames, power of two (4) */
    uint32_t threads;           /**< [threads] 1 = one thread: KLT, then the detector; 2 = a
                                     two-stage pipeline with tiny YOLO on a second thread
                                     (detector yolo only; else as 1). Same output (1) */
    uint32_t pipe_depth;        /**< [pipe_depth] threads = 2: queued frames decoded and handed
                                     to the detector ahead, 1..MMM_MAPPER_PIPE_DEPTH_MAX, at
                                     most queue_len - 1 (more is taken as that) (3) */
    uint32_t pipe_share;        /**< [pipe_share] threads = 2: 1 = the calling thread detects
                                     too while it waits for a frame's boxes, on a second copy
                                     of the network loaded at init (best with OpenCV on one
                                     thread, mmm_cv_set_threads(1)); 0 = only the detector
                                     thread detects (1 since session 12; 0 before) */
    uint32_t pipe_split;        /**< [pipe_split] threads = 2: the calling thread runs the
                                     network's first pipe_split Darknet layers of each frame
                                     (before handing it over) and the detector thread the rest,
                                     the same boxes bit for bit, so the two threads' work per
                                     frame is closer to even; 0 = the detector thread runs the
                                     whole network; at most MMM_MAPPER_PIPE_SPLIT_MAX (2) */
    uint32_t pose_ring_len;     /**< [pose_ring_len] poses kept, power of two (64) */
    int64_t pose_max_gap_us;    /**< [pose_max_gap_us] hold the nearest pose this long (0.5 s) */
    mmm_klt_config_t klt;       /**< [max_tracks klt_max_corners klt_quality klt_min_distance_px
                                     klt_block_px klt_refill_min_free klt_win_px klt_levels
                                     klt_max_iters klt_eps_px klt_min_eig klt_fb_max_px
                                     klt_adaptive_levels klt_min_levels klt_level_margin klt_retry_ratio] */
    mmm_box_config_t box;       /**< [detector yolo_input_px yolo_obj_thresh yolo_nms_iou
                                     yolo_every_k yolo_max_candidates max_boxes boxes_ring_len
                                     box_match_tol_us]; paths from model_dir */
    char model_dir[MMM_MAPPER_PATH_MAX];    /**< [model_dir] folder of the YOLO files (models) */
    char yolo_cfg[MMM_MAPPER_PATH_MAX];     /**< [yolo_cfg] file name (yolov3-tiny.cfg) */
    char yolo_weights[MMM_MAPPER_PATH_MAX]; /**< [yolo_weights] (yolov3-tiny.weights) */
    mmm_edges_scheme_t scheme;  /**< [weight_scheme] score_centrality | uniform | score | centrality */
    float weight_floor;         /**< [weight_floor] smallest edge weight, (0, 1] (0.01) */
    uint32_t max_edges;         /**< [max_edges] edges per frame; 0 = max_tracks * max_boxes */
    int64_t status_period_us;   /**< [status_period_us] MMM_STATUS period by utime (1 s) */
    int64_t log_period_us;      /**< [log_period_us] one log line per kind per period (1 s) */
    char camera_channel[MMM_MAPPER_NAME_MAX]; /**< [camera_channel] CAMERA */
    char pose_channel[MMM_MAPPER_NAME_MAX];   /**< [pose_channel] POSE */
    char boxes_channel[MMM_MAPPER_NAME_MAX];  /**< [boxes_channel] BOXES */
    char edges_channel[MMM_MAPPER_NAME_MAX];  /**< [edges_channel] MMM_EDGES */
    char status_channel[MMM_MAPPER_NAME_MAX]; /**< [status_channel] MMM_STATUS */
    mmm_mapper_publish_fn publish; /**< sink; NULL = encode only */
    void *publish_user;            /**< passed to publish */
    mmm_log_fn log;                /**< optional; NULL = silent */
    void *log_user;                /**< passed to log */
} mmm_mapper_config_t;

/** Counters (published on MMM_STATUS under mmm_mapper_counter_name()). */
typedef enum mmm_mapper_counter {
    MMM_MC_FRAMES_IN = 0,      /**< CAMERA messages received */
    MMM_MC_FRAMES_PROCESSED,   /**< frames that produced an MMM_EDGES message */
    MMM_MC_DROPPED_QUEUE,      /**< evicted from the full frame queue (oldest first) */
    MMM_MC_REJECTED_OVERSIZE,  /**< frame larger than the capacity */
    MMM_MC_BAD_DECODE,         /**< corrupt JPEG/PNG or failed conversion */
    MMM_MC_BAD_PIXFMT,         /**< unknown or unsupported pixel format */
    MMM_MC_SIZE_CHANGE,        /**< frame size changed mid-stream (tracker restarted) */
    MMM_MC_BAD_MESSAGE,        /**< a message that does not decode */
    MMM_MC_UTIME_BACKWARDS,    /**< frame or pose utime not increasing */
    MMM_MC_BAD_POSE,           /**< NaN/inf pose */
    MMM_MC_BOXES_UNMATCHED,    /**< BOXES for no processed frame */
    MMM_MC_BOXES_DROPPED,      /**< boxes over max_boxes */
    MMM_MC_BOXES_INVALID,      /**< boxes with a bad rectangle */
    MMM_MC_EDGES_DROPPED,      /**< edges over max_edges */
    MMM_MC_POSES_IN,           /**< POSE messages received */
    MMM_MC_BOXES_IN,           /**< BOXES messages received */
    MMM_MC_POSE_MISSING,       /**< processed frames without a usable pose */
    MMM_MC_PUBLISH_FAIL,       /**< the sink refused a message */
    MMM_MC_BACKEND_ERROR,      /**< a shim call failed (frame skipped) */
    MMM_MC_TRACKS_LIVE,        /**< live tracks now (gauge) */
    MMM_MC_TRACKS_BORN,        /**< tracks started */
    MMM_MC_TRACKS_DIED,        /**< tracks ended */
    MMM_MC_BOXES_OUT,          /**< boxes published */
    MMM_MC_EDGES_OUT,          /**< edges published */
    MMM_MC_QUEUE_USED,         /**< frames queued now (gauge) */
    MMM_MC_QUEUE_CAP,          /**< queue capacity */
    MMM_MC_TRACKS_CAP,         /**< track capacity */
    MMM_MC_COUNT
} mmm_mapper_counter_t;

/** Pipeline stages timed per processed frame. */
typedef enum mmm_mapper_stage {
    MMM_MS_DECODE = 0, MMM_MS_KLT, MMM_MS_DETECT, MMM_MS_EDGES, MMM_MS_PUBLISH, MMM_MS_COUNT
} mmm_mapper_stage_t;

/** Counters and timing. */
typedef struct mmm_mapper_stats {
    uint64_t counter[MMM_MC_COUNT]; /**< see mmm_mapper_counter_t */
    double stage_ms_total[MMM_MS_COUNT]; /**< ms summed over every processed frame */
    uint64_t tracks_live_sum;       /**< sum over processed frames of live tracks */
    uint64_t status_sent;           /**< MMM_STATUS messages published */
    uint64_t pipe_jobs;             /**< frames detected on the detector thread (threads = 2) */
    uint64_t pipe_ahead;            /**< of them, decoded and submitted ahead (lookahead) */
    uint64_t pipe_discarded;        /**< frames taken ahead, then evicted or passed over */
    uint64_t pipe_ahead_peak;       /**< most frames held taken ahead at once (<= pipe_depth) */
    uint64_t pipe_shared;           /**< of pipe_jobs, detected on the calling thread
                                         (pipe_share) */
    double detect_thread_cpu_ms;    /**< CPU time of the detector thread in its jobs, ms */
} mmm_mapper_stats_t;

typedef struct mmm_mapper mmm_mapper_t;

/** Defaults of every field (DESIGN 4.1-4.3 constants; detector yolo; channels as DESIGN 3).
 *  Allocates: never. */
void mmm_mapper_config_default(mmm_mapper_config_t *cfg);

/** Set one field by its `key = value` name (see the brackets above).
 *  @param[in] key, value  NUL-terminated; borrowed (strings are copied)
 *  @return MMM_OK, MMM_E_INVAL (unknown key, value out of range or unparseable).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_config_set(mmm_mapper_config_t *cfg, const char *key,
                                                 const char *value);

/** Bytes of the caller block for cfg (0 when cfg is invalid). Allocates: never. */
size_t mmm_mapper_mem_size(const mmm_mapper_config_t *cfg);

/** Set up the mapper in the caller's block (the object itself lives at its start).
 *  @param[out] out  the mapper, inside mem
 *  @param[in]  cfg  copied
 *  @param[in]  mem, len  block of mmm_mapper_mem_size(cfg) bytes; kept until fini
 *  @return MMM_OK, MMM_E_INVAL (bad config), MMM_E_NOMEM (block too small), MMM_E_IO (a model
 *          file is missing: the log line names it), MMM_E_DECODE (OpenCV rejects the model),
 *          MMM_E_BACKEND.
 *  Allocates: the shims' KLT buffers and network (heap, once). */
MMM_NODISCARD mmm_status_t mmm_mapper_init(mmm_mapper_t **out, const mmm_mapper_config_t *cfg,
                                           void *mem, size_t len);

/** A CAMERA message: parsed in place, copied into the frame queue.
 *  @param[in] buf, len  encoded message; borrowed
 *  @return MMM_OK (also when the message was counted bad and dropped), MMM_E_INVAL (NULL).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_on_camera(mmm_mapper_t *m, const void *buf, size_t len);

/** A POSE message (mmm_msg_pose_t): decoded into the pose ring.
 *  @return MMM_OK (bad ones are counted), MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_on_pose(mmm_mapper_t *m, const void *buf, size_t len);

/** A BOXES message (mmm_msg_boxes_t, fixed array): decoded into the box ring (detector lcm;
 *  ignored otherwise). @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_on_boxes(mmm_mapper_t *m, const void *buf, size_t len);

/** Dispatch by channel name (camera/pose/boxes channel of the config; others ignored).
 *  @return as the handlers. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_on_message(mmm_mapper_t *m, const char *channel,
                                                 const void *buf, size_t len);

/** Process the oldest queued frame if it is ready (or if `flush`).
 *  @param[out] out_processed  1 when a frame was taken from the queue (processed or
 *                             counted bad), 0 when nothing was ready
 *  @return MMM_OK, MMM_E_INVAL. Frame-level failures are counted, not returned.
 *  Allocates: never in this library. */
MMM_NODISCARD mmm_status_t mmm_mapper_step(mmm_mapper_t *m, int flush, int *out_processed);

/** Frames waiting in the queue. Allocates: never. */
uint32_t mmm_mapper_queued(const mmm_mapper_t *m);

/** Frames the mapper can take ahead of the one it processes (the two-thread pipeline's depth;
 *  0 without the pipeline): a log replay that wants full speed queues this many frames
 *  beyond the next one before it steps (mmm-mapper on a file does). Allocates: never. */
uint32_t mmm_mapper_read_ahead(const mmm_mapper_t *m);

/** End of the stream: process every queued frame (when `flush`; else they are left queued)
 *  and publish a final MMM_STATUS.
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_finish(mmm_mapper_t *m, int flush);

/** Counters and timings. Allocates: never. */
const mmm_mapper_stats_t *mmm_mapper_stats(const mmm_mapper_t *m);

/** Name of a counter ("frames_in", ...) or stage ("decode", ...). Static strings. */
const char *mmm_mapper_counter_name(mmm_mapper_counter_t c);
const char *mmm_mapper_stage_name(mmm_mapper_stage_t s);

/** The tracker (for tests and tools: read-only). */
const mmm_klt_t *mmm_mapper_klt(const mmm_mapper_t *m);

/** One-line JSON summary (frames, edges, boxes, tracks mean, per-stage ms, counters, and
 *  frames/s over wall_s seconds of wall time when wall_s > 0) into buf.
 *  @return MMM_OK, MMM_E_FULL (truncated), MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mapper_summary_json(const mmm_mapper_t *m, double wall_s,
                                                   char *buf, size_t cap);

/** Release the shims' objects. The block may be reused afterwards. Allocates: never. */
void mmm_mapper_fini(mmm_mapper_t *m);

#ifdef __cplusplus
}
#endif
#endif
