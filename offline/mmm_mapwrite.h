/* mmm_mapwrite.h - build the segment map (mmm_msg_map_t, lcmtypes/map_t.lcm) from the
 * selected classes and write it with common/mmm_map.h (atomic, checksummed).
 *
 * Map images are the frames of the edge stream, in stream order. Per image: utime, route
 * position s (the pose's s when valid, else index * spacing_m), x, y, and its (class, box)
 * entries; class codes are packed in ceil(log2 C) bits. The inverted file lists each class's
 * images (ascending). Each class's appearance model is up to orb_per_class ORB descriptors
 * from its training boxes in the map images, which come from the map run's CAMERA log
 * (frames matched by utime, within camera_tol_us): feed decoded images with
 * mmm_mapwrite_add_image (mmm_mapwrite_camera_pass does the log reading).
 *
 * Call sequence: mmm_mapwrite_config_default -> mmm_mapwrite_create ->
 *   [mmm_mapwrite_camera_pass(..., mmm_mapwrite_add_image via callback)] ->
 *   mmm_mapwrite_finish -> mmm_mapwrite_write -> mmm_mapwrite_destroy.
 * Thread-safety: single-threaded object. Allocates: the object, the map arrays, ORB state. */
#ifndef MMM_MAPWRITE_H
#define MMM_MAPWRITE_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_bgraph.h"
#include "mmm_img.h"
#include "mmm_log.h"
#include "mmm_msg_map_t.h"
#include "mmm_segments.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Defaults of the appearance model and image matching. */
#define MMM_MAPWRITE_ORB_PER_CLASS_DEFAULT 500u
#define MMM_MAPWRITE_ORB_PER_BOX_DEFAULT 100u
#define MMM_MAPWRITE_ORB_FEATURES_DEFAULT 500u
#define MMM_MAPWRITE_ORB_FAST_DEFAULT 20
#define MMM_MAPWRITE_CAMERA_TOL_US_DEFAULT 1000
#define MMM_MAPWRITE_SPACING_M_DEFAULT 1.0

/** Settings. */
typedef struct mmm_mapwrite_config {
    uint32_t orb_per_class;   /**< descriptor cap per class (>= 1) */
    uint32_t orb_per_box;     /**< descriptor cap per training box (>= 1) */
    double orb_box_scale;     /**< the class appearance is described in each training box
                                   grown by this factor about its centre, clipped to the
                                   image (1 = the box itself, the paper's; > 1 adds the
                                   object's surroundings); the entries keep the box itself */
    uint32_t orb_features;    /**< ORB keypoints per box detection (cv::ORB nfeatures) */
    int orb_fast_threshold;   /**< FAST threshold */
    int orb_pre;              /**< photometric normalisation of the map image before ORB
                                   (mmm_cv_orb.h orbpre: 0 none, 1 equalize, 2 clahe,
                                   3 patchnorm); the map records it (format 4): the
                                   localizer, mmm-vocab and
                                   mmm-eval take it from there */
    double orb_clahe_clip;    /**< CLAHE clip limit (orb_pre 2; 0 = no limit) */
    uint32_t orb_clahe_tiles; /**< CLAHE tiles per side (0 = 8) */
    double orb_gamma;         /**< gamma before ORB (0 or 1 = none) */
    uint32_t orb_grid_width;  /**< 0 = FAST keypoints; else dense ORB on a grid of the image
                                   resized to this width (mmm_cv_orb.h orbpre) */
    uint32_t orb_grid_step;   /**< dense grid spacing, px of the resized image (0 = 4) */
    uint32_t bg_desc;         /**< background descriptors to sample (0 = none, the paper's):
                                   ORB of map images outside every class box grown by
                                   bg_margin, at most bg_desc in all, evenly over the route;
                                   the class matchers' "none of the classes" outcome */
    double bg_margin;         /**< class boxes grow by this factor about their centre before
                                   background keypoints are taken outside them (>= 1) */
    uint32_t bg_min_hamming;  /**< a background descriptor nearer than this (bits) to a class
                                   descriptor is dropped: the same feature, not background */
    int64_t camera_tol_us;    /**< camera frame matches a map image within this, us */
    double spacing_m;         /**< route spacing of images without a valid pose, m (> 0) */
    mmm_log_fn log;           /**< optional */
    void *log_user;           /**< borrowed */
} mmm_mapwrite_config_t;

/** Figures of the map. */
typedef struct mmm_mapwrite_stats {
    uint32_t images;          /**< map images */
    uint32_t images_decoded;  /**< images whose pixels were seen (add_image) */
    uint32_t train_boxes;     /**< training boxes (entries with train = 1) */
    uint32_t boxes_described; /**< training boxes that gave descriptors */
    uint32_t ndesc;           /**< descriptors kept */
    uint32_t classes_without_desc; /**< classes that got none */
    uint32_t bg_sampled;      /**< background descriptors sampled outside the class boxes */
    uint32_t bg_dropped;      /**< of those, dropped as too near a class descriptor */
    uint32_t nbg_desc;        /**< background descriptors kept in the map */
    size_t file_bytes;        /**< header + payload */
    double bytes_per_image;   /**< per-image part of the payload / images */
    double bytes_per_class;   /**< per-class part (counts, inverted file, descriptors) / C */
    double index_bits_per_entry; /**< class code bits */
    int orb_pre;              /**< the ORB front end recorded in the map: mode (mmm_cv_orb.h) */
    uint32_t orb_grid_width;  /**< 0 = FAST keypoints, else the dense grid's image width */
    uint32_t orb_grid_step;   /**< dense grid spacing */
} mmm_mapwrite_stats_t;

/** Figures of a camera pass. */
typedef struct mmm_campass_stats {
    uint64_t events;          /**< events read */
    uint64_t camera_events;   /**< on the camera channel */
    uint64_t matched;         /**< matched to a map image and handed on */
    uint64_t unmatched;       /**< camera frames with no map image */
    uint64_t bad;             /**< frames that did not parse or decode (skipped) */
    int truncated;            /**< the log ends inside an event */
    int64_t end_offset;       /**< offset after the last complete event */
} mmm_campass_stats_t;

/** Called for each matched camera frame: map image `frame`, pixels BGR (view valid for the
 *  call only). Return nonzero to stop the pass. */
typedef int (*mmm_campass_fn)(void *user, uint32_t frame, const mmm_img_u8_t *bgr);

/** Opaque builder. */
typedef struct mmm_mapwrite mmm_mapwrite_t;

/** Defaults (500 descriptors a class, 100 a box, 500 ORB features, FAST 20, orb_pre 0 with
 *  clip 2, 8 tiles, gamma 1, 1 ms, 1 m). */
void mmm_mapwrite_config_default(mmm_mapwrite_config_t *c);

/** Create a builder over a graph and its classes (both kept: the caller keeps them alive).
 *  @param[out] out new builder
 *  @return MMM_OK, MMM_E_INVAL (bad config, NULL, more than 2^31 entries or boxes off int16),
 *          MMM_E_NOMEM, MMM_E_BACKEND (ORB). Allocates: the builder and the ORB extractor. */
MMM_NODISCARD mmm_status_t mmm_mapwrite_create(const mmm_bgraph_t *g, const mmm_segments_t *s,
                                               const mmm_mapwrite_config_t *cfg,
                                               mmm_mapwrite_t **out);

/** 1 when map image `frame` has training boxes of classes still short of descriptors. */
int mmm_mapwrite_wants(const mmm_mapwrite_t *w, uint32_t frame);

/** Describe the training boxes of map image `frame` with ORB.
 *  @param[in] img  the image (gray or BGR; its size should be the map image's); borrowed
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM, MMM_E_BACKEND. Allocates: descriptor storage. */
MMM_NODISCARD mmm_status_t mmm_mapwrite_add_image(mmm_mapwrite_t *w, uint32_t frame,
                                                  const mmm_img_u8_t *img);

/** Assemble the map message.
 *  @param[out] out_map  view of the message, valid until destroy
 *  @return MMM_OK, MMM_E_NOMEM, MMM_E_DECODE (inconsistent; a bug). Allocates: the arrays. */
MMM_NODISCARD mmm_status_t mmm_mapwrite_finish(mmm_mapwrite_t *w, const mmm_msg_map_t **out_map);

/** Write the finished map atomically (mmm_map_write).
 *  @return MMM_OK, MMM_E_INVAL (not finished), MMM_E_IO, MMM_E_NOMEM, MMM_E_DECODE. */
MMM_NODISCARD mmm_status_t mmm_mapwrite_write(const mmm_mapwrite_t *w, const char *path, char *err,
                                              size_t errlen);

/** Figures (after finish). */
const mmm_mapwrite_stats_t *mmm_mapwrite_stats(const mmm_mapwrite_t *w);

/** Free (NULL is fine). */
void mmm_mapwrite_destroy(mmm_mapwrite_t *w);

/** Read a CAMERA log and hand every frame matching a map image of g (utime within tol_us)
 *  to fn as BGR pixels. Frames for which want(user, frame) is 0 are not decoded (want may
 *  be NULL = all). A frame that does not parse or decode is counted and skipped; a cut tail
 *  is reported (stats.truncated, warning with the offset).
 *  @param[in] path, channel  log and channel (NULL = "CAMERA"); borrowed
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO (cannot open), MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: one decode buffer (the largest frame) and LCM's event buffers. */
MMM_NODISCARD mmm_status_t mmm_mapwrite_camera_pass(const char *path, const char *channel,
                                                    const mmm_bgraph_t *g, int64_t tol_us,
                                                    int (*want)(void *user, uint32_t frame),
                                                    mmm_campass_fn fn, void *user,
                                                    mmm_log_fn log, void *log_user,
                                                    mmm_campass_stats_t *stats);

#ifdef __cplusplus
}
#endif
#endif
