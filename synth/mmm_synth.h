/* mmm_synth.h - synthetic multi-season route world with exact ground truth (tools/).
 *
 * A camera drives a 2-D route (straights joined by circular arcs, x always increasing) through
 * a world of textured vertical planes: building facades, signs, poles and lamps, boxes of
 * several sizes (kiosks, boards, bins, crates) and trees as billboards, over a textured
 * ground and a sky. The world is generated lazily in 20 m segments along the route, each one
 * deterministic from (seed, segment index); segments behind the camera are recycled, so
 * memory does not depend on the number of frames. Each frame is rendered with a pinhole
 * camera by planar homographies (through the mmm_cv_render shim), painter's order far to near.
 *
 * Seasons change appearance, never the places: 0 reference (sunny), 1 overcast (flat sky,
 * low contrast, blue shift, sensor noise, denser foliage), 2 autumn (orange sparse foliage,
 * leaves on the ground, some small objects removed or moved, blur, warm shift), 3 night
 * (dark, headlight falloff, lit windows, street lamps, gain noise). The same seed gives the
 * same route and the same POSE_GT sequence in every season.
 *
 * Call sequence: mmm_synth_config_default -> (edit) -> mmm_synth_create -> mmm_synth_step ...
 * -> mmm_synth_destroy; or mmm_synth_write_log, which does all of it and writes an LCM log.
 * Thread-safety: one object per thread. Allocates: mmm_synth_create allocates every buffer
 * once (textures, frame, encoder); step allocates nothing in this code (OpenCV's internal
 * scratch inside the shim excepted). */
#ifndef MMM_SYNTH_H
#define MMM_SYNTH_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_img.h"
#include "mmm_log.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Number of seasons (0 reference, 1 overcast, 2 autumn, 3 night). */
#define MMM_SYNTH_SEASONS 4u
/** Most boxes per frame (equals mmm_msg_boxes_t MAX_BOXES). */
#define MMM_SYNTH_MAX_BOXES 64u
/** Default first frame utime: 2024-01-01T00:00:00Z in us. */
#define MMM_SYNTH_DEFAULT_START_UTIME 1704067200000000LL

/** Everything that decides the generated stream. */
typedef struct mmm_synth_config {
    uint32_t frames;       /**< frames to generate (write_log), >= 1 */
    uint32_t season;       /**< 0..MMM_SYNTH_SEASONS-1 */
    uint64_t seed;         /**< world seed; same seed = same places */
    uint32_t width_px;     /**< image width, 16..4096 (default 640) */
    uint32_t height_px;    /**< image height, 16..4096 (default 480) */
    double fx_px, fy_px;   /**< focal lengths, px (default 500 at 640 px width) */
    double cx_px, cy_px;   /**< principal point, px (default (w-1)/2, (h-1)/2) */
    double fps;            /**< frame rate, Hz (default 10) */
    double speed_mps;      /**< camera speed along the route, m/s (default 1) */
    double cam_height_m;   /**< camera height above ground, m (default 1.5) */
    double view_dist_m;    /**< objects farther than this are not drawn, m (default 100) */
    double odom_noise;     /**< odometry noise: relative sd of each step length; the heading
                                increment gets sd 0.1 * odom_noise rad per step (default 0) */
    int jpeg_quality;      /**< 0 = raw BGR CAMERA frames (default); 1..100 = MJPEG */
    int64_t start_utime;   /**< utime of frame 0, us since epoch */
    mmm_log_fn log;        /**< optional sink; NULL = silent */
    void *log_user;        /**< passed to log */
} mmm_synth_config_t;

/** Channel names of the log (LCM channel names, at most 63 bytes). */
typedef struct mmm_synth_channels {
    const char *camera; /**< default "CAMERA" */
    const char *pose;   /**< default "POSE" (odometry) */
    const char *gt;     /**< default "POSE_GT" */
    const char *boxes;  /**< default "BOXES_GT" */
} mmm_synth_channels_t;

/** A planar pose on the route. */
typedef struct mmm_synth_pose {
    double s_m;     /**< distance along the route (odometry: integrated), m */
    double x_m;     /**< world x, m */
    double y_m;     /**< world y, m */
    double yaw_rad; /**< heading, rad, counter-clockwise from +x */
} mmm_synth_pose_t;

/** A ground-truth box: projected extent of one visible world object, clipped to the image. */
typedef struct mmm_synth_box {
    float x_px, y_px, w_px, h_px; /**< top-left and size, px (origin: centre of pixel 0,0) */
    uint32_t object_id;           /**< world object id (stable across seasons) */
    float dist_m;                 /**< horizontal distance camera -> object centre, m */
} mmm_synth_box_t;

/** One rendered frame; views valid until the next step or destroy. */
typedef struct mmm_synth_frame {
    uint32_t index;         /**< frame number from 0 */
    int64_t utime;          /**< start_utime + round(index * 1e6 / fps) */
    mmm_img_u8_t image;     /**< BGR pixels, width_px x height_px */
    mmm_synth_pose_t gt;    /**< exact camera pose */
    mmm_synth_pose_t odom;  /**< odometry (gt when odom_noise == 0) */
    uint32_t nboxes;        /**< boxes, nearest first, <= MMM_SYNTH_MAX_BOXES */
    mmm_synth_box_t boxes[MMM_SYNTH_MAX_BOXES]; /**< visible objects */
} mmm_synth_frame_t;

/** Opaque generator. */
typedef struct mmm_synth mmm_synth_t;

/** Fill a config with the defaults (frames 100, season 0, seed 1, 640x480, fx = fy = 500,
 *  10 fps, 1 m/s, raw BGR). Allocates: never. */
void mmm_synth_config_default(mmm_synth_config_t *cfg);

/** Fill channel names with the defaults. Allocates: never. */
void mmm_synth_channels_default(mmm_synth_channels_t *ch);

/** Check a config.
 *  @return MMM_OK, MMM_E_INVAL (a field out of range; the reason goes to cfg->log).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_synth_config_check(const mmm_synth_config_t *cfg);

/** Create a generator positioned before frame 0.
 *  @param[in]  cfg  copied
 *  @param[out] out  new generator; release with mmm_synth_destroy
 *  @return MMM_OK, MMM_E_INVAL (bad config), MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: every buffer of the generator, once, and touches it (about 30 MB at 640x480:
 *  8 segment texture arenas of 3 MB, the frame, id map, ground mip chain, noise table). */
MMM_NODISCARD mmm_status_t mmm_synth_create(const mmm_synth_config_t *cfg, mmm_synth_t **out);

/** Release a generator (NULL is fine). */
void mmm_synth_destroy(mmm_synth_t *s);

/** Render the next frame (frame 0 first) with its poses and boxes.
 *  @param[out] out  frame; its image view is valid until the next step/destroy
 *  @return MMM_OK, MMM_E_BACKEND (shim failure). Allocates: never (OpenCV scratch aside). */
MMM_NODISCARD mmm_status_t mmm_synth_step(mmm_synth_t *s, mmm_synth_frame_t *out);

/** Progress callback of mmm_synth_write_log: called after every frame. */
typedef void (*mmm_synth_progress_fn)(void *user, uint32_t done, uint32_t total);

/** Generate cfg->frames frames and write them as an LCM event log: per frame CAMERA
 *  (mmm_msg_image_t, BGR or MJPEG), POSE (odometry), POSE_GT (exact), BOXES_GT
 *  (mmm_msg_boxes_t, class_id = object id, score 1), event timestamps = message utime.
 *  The file is written under "<path>.tmp" and renamed to path at the end (removed on error).
 *  @param[in] cfg       copied
 *  @param[in] ch        channel names; NULL = defaults; borrowed
 *  @param[in] path      output file; borrowed
 *  @param[in] progress  NULL or a callback; user passed through
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO (cannot create/write/rename; reason to cfg->log),
 *          MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: the generator and one message buffer, once. */
MMM_NODISCARD mmm_status_t mmm_synth_write_log(const mmm_synth_config_t *cfg,
                                               const mmm_synth_channels_t *ch, const char *path,
                                               mmm_synth_progress_fn progress, void *user);

/** Name of a season ("reference", "overcast", "autumn", "night"; "unknown" otherwise). */
const char *mmm_synth_season_name(uint32_t season);

#ifdef __cplusplus
}
#endif
#endif
