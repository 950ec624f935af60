/* mmm_segments.h - minimal map segments: select place classes from a partition of the
 * trajectory-box graph and measure the map-maintenance cost (DESIGN §4.5).
 *
 * Input: any labelling of the graph's vertices (the multicut's components, or a baseline's
 * clusters). A label is kept as a place class when it has at least min_traj trajectories,
 * min_boxes boxes and appears in at least min_frames map images; the rest is the unimportant
 * portion. Classes are numbered 0..C-1 in route order (first map image, then label).
 * A class's box in a map image is the bounding box of its trajectories' points in that image
 * (the points carried by the edges); a box narrower or lower than train_min_box_px does not
 * train (entry.train = 0) but still marks the class as present in the image. With
 * min_train > 0 a class also needs that many training boxes (an appearance model).
 * With train_only, only training-size boxes mark presence; with max_ri, the strongest classes
 * are kept within a budget on R_i ("small strong components": a map that needs few images).
 *
 * Figures: C; trajectories per class (mean, sample sd); R_i = share of map images holding any
 * class; R_p = share of map pixels inside class boxes (union per image); class-box pixels per
 * image (mean, sd over the images that hold a class); the same two shares for training boxes.
 *
 * Call sequence: mmm_seg_config_default -> mmm_segments_build -> ... -> mmm_segments_destroy.
 * Thread-safety: reentrant; a result is read-only. Allocates: the result and scratch. */
#ifndef MMM_SEGMENTS_H
#define MMM_SEGMENTS_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_bgraph.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default class thresholds (trajectories, boxes, map images) and training box side, px. */
#define MMM_SEG_MIN_TRAJ_DEFAULT 5u
#define MMM_SEG_MIN_BOXES_DEFAULT 2u
#define MMM_SEG_MIN_FRAMES_DEFAULT 2u
#define MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT 100u
/** The frame size the 100 px training side is meant for; smaller frames scale it down
 *  (mmm_seg_train_px_for_frame). */
#define MMM_SEG_TRAIN_REF_WIDTH_PX 640u
#define MMM_SEG_TRAIN_REF_HEIGHT_PX 480u
/** Default presence rule (1: training-size boxes only) and R_i budget (the paper's minimal
 *  maps hold classes in 21-29 % of the images). */
#define MMM_SEG_TRAIN_ONLY_DEFAULT 1u
#define MMM_SEG_MAX_RI_DEFAULT 0.3

/** Selection thresholds. */
typedef struct mmm_seg_config {
    uint32_t min_traj;         /**< minimum trajectories of a class (>= 1) */
    uint32_t min_boxes;        /**< minimum box vertices of a class */
    uint32_t min_frames;       /**< minimum map images the class appears in (>= 1) */
    uint32_t max_span_frames;  /**< maximum map images from the class's first to its last
                                    (0 = no limit): a longer component is no place-specific
                                    landmark and joins the unimportant portion */
    uint32_t train_min_box_px; /**< boxes below this width or height do not train, px */
    uint32_t min_train;        /**< minimum training-size boxes of a class (0 = any) */
    uint32_t train_only;       /**< 1: a class is held only by the map images where its box has
                                    training size (a far glimpse is no landmark); min_frames
                                    and max_span_frames then count those images */
    double max_ri;             /**< budget on R_i, (0, 1]; 0 = none. The classes that pass the
                                    thresholds are taken strongest first (boxes per held image,
                                    then fewer images, then label) while the share of map
                                    images holding any class stays within the budget; a class
                                    that would exceed it is skipped */
    uint32_t spread_frames;    /**< 0 = the budget takes the strongest classes first (the
                                    paper's "small strong components"). N > 0: first, for each
                                    stretch of N map images in route order, the strongest class
                                    held in that stretch is taken if the budget allows (so no
                                    long stretch of the route is left without a class), then
                                    the rest of the budget goes strongest first */
} mmm_seg_config_t;

/** One place class. */
typedef struct mmm_seg_class {
    uint32_t label;        /**< label in the input labelling */
    uint32_t n_traj;       /**< trajectories */
    uint32_t n_boxes;      /**< box vertices */
    uint32_t n_frames;     /**< map images holding it (entries) */
    uint32_t n_train;      /**< of those, with a training-size box */
    uint32_t first_frame;  /**< first map image */
    uint32_t last_frame;   /**< last map image */
} mmm_seg_class_t;

/** One (map image, class) pair with its box. Entries are sorted by frame, then class. */
typedef struct mmm_seg_entry {
    uint32_t frame;        /**< map image */
    uint32_t cls;          /**< class code 0..C-1 */
    float x_px, y_px;      /**< top-left of the bounding box of the points, px */
    float w_px, h_px;      /**< size, px (0 for a single point) */
    uint32_t npts;         /**< points inside */
    int train;             /**< 1 when w and h >= train_min_box_px */
} mmm_seg_entry_t;

/** Map-maintenance figures. */
typedef struct mmm_seg_stats {
    uint32_t n_labels;        /**< distinct labels in the input (segments) */
    uint32_t n_classes;       /**< C */
    double traj_mean, traj_sd;/**< trajectories per class */
    double boxes_mean;        /**< boxes per class */
    double frames_mean;       /**< map images per class */
    double r_i;               /**< share of map images holding a class, 0..1 */
    double r_p;               /**< share of map pixels inside class boxes, 0..1 */
    double px_mean, px_sd;    /**< class-box pixels per image holding a class */
    double r_i_train, r_p_train; /**< the same shares for training boxes only */
    uint32_t n_entries;       /**< (image, class) pairs */
    uint32_t n_train;         /**< of those, training boxes */
    uint32_t traj_kept;       /**< trajectories in classes */
    uint32_t boxes_kept;      /**< boxes in classes */
    /* coverage by stage (where place information can be lost before the map is written) */
    double r_i_trainsize;     /**< share of map images where any segment's points reach the
                                   training box size (before any class threshold) */
    uint32_t n_candidates;    /**< labels passing the class thresholds (before the budget) */
    double r_i_candidates;    /**< share of map images the candidates hold (before the
                                   budget); r_i is the share after it */
    /* why segments are not classes (the figures an empty or small map is explained with) */
    uint32_t n_groups;        /**< (map image, segment) point groups: a segment's box in an
                                   image */
    uint32_t n_groups_train;  /**< of them at least train_min_box_px wide and high */
    float group_side_max_px;  /**< largest min(width, height) of a group, px */
    uint32_t traj_max;        /**< trajectories of the largest segment */
    uint32_t fail_traj;       /**< segments under min_traj trajectories */
    uint32_t fail_boxes;      /**< segments under min_boxes boxes */
    uint32_t fail_frames;     /**< segments held by fewer than min_frames images (with
                                   train_only: training-size images) */
    uint32_t fail_train;      /**< segments under min_train training boxes */
    uint32_t fail_span;       /**< segments spanning more than max_span_frames images */
    uint32_t first_class_frame, last_class_frame; /**< map images from the first class's
                                   first image to the last one's last (0, 0 when C = 0) */
} mmm_seg_stats_t;

/** A selection. */
typedef struct mmm_segments {
    uint32_t n_classes;       /**< C */
    mmm_seg_class_t *classes; /**< [C] */
    uint32_t n_entries;       /**< entries */
    mmm_seg_entry_t *entries; /**< [n_entries], by frame then class */
    int32_t *vertex_class;    /**< [n_vertices] class code or -1 (unimportant) */
    uint32_t n_labels;        /**< labels of the input */
    uint32_t *label_size;     /**< [n_labels] vertices per input label (compacted ids) */
    mmm_seg_stats_t stats;    /**< figures */
} mmm_segments_t;

/** Defaults: 5 trajectories, 2 boxes, 2 images, 100 px training boxes, min_train 0,
 *  presence from training-size boxes only, R_i budget 0.3.
 *  Allocates: never. */
void mmm_seg_config_default(mmm_seg_config_t *c);

/** The training box side for frames of width_px x height_px: the default 100 px for frames of
 *  at least 640 x 480, else 100 px times the smaller of width / 640 and height / 480, rounded,
 *  at least 1 px (64 x 32 frames: 7 px). The default when a size is 0 (unknown).
 *  Allocates: never. */
uint32_t mmm_seg_train_px_for_frame(uint32_t width_px, uint32_t height_px);

/** Check a config. @return MMM_OK or MMM_E_INVAL (min_traj or min_frames 0). */
MMM_NODISCARD mmm_status_t mmm_seg_config_check(const mmm_seg_config_t *c);

/** Select the classes of a labelling and measure them.
 *  @param[in] g       graph; borrowed
 *  @param[in] labels  [g->n_vertices] any uint32 labels; borrowed
 *  @param[in] cfg     thresholds; borrowed
 *  @param[out] out    new result (mmm_segments_destroy)
 *  @return MMM_OK, MMM_E_INVAL (NULL, bad config), MMM_E_NOMEM.
 *  Allocates: the result, scratch of about 24 bytes per edge and one mask of a map image. */
MMM_NODISCARD mmm_status_t mmm_segments_build(const mmm_bgraph_t *g, const uint32_t *labels,
                                              const mmm_seg_config_t *cfg, mmm_segments_t **out);

/** Free a result (NULL is fine). */
void mmm_segments_destroy(mmm_segments_t *s);

#ifdef __cplusplus
}
#endif
#endif
