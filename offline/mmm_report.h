/* mmm_report.h - the report of an mmm-segment run: report.json, report.md and three PNGs
 * (paper Fig. 1-like trajectories, a montage of class crops, a segment-size histogram).
 *
 * Figures:
 *   fig1_trajectories.png  trajectories (their points inside boxes, joined frame to frame) on
 *                          the x-y image plane (left) and on the y-t plane (right, t = map
 *                          image), coloured by class; the unimportant portion light grey.
 *   class_montage.png      per class its largest box in a map image (needs the camera log:
 *                          feed frames through mmm_report_crops_add).
 *   segment_sizes.png      histogram of segment sizes (vertices, log2 bins, log count) of
 *                          every method that ran (multicut, equal, spectral).
 * Every file is written atomically (PATH.tmp.<pid>, then rename).
 *
 * Call sequence: [mmm_report_crops_create -> (wants/add per camera frame)] -> fill an
 *   mmm_report_t -> mmm_report_write_dir and/or mmm_report_json -> mmm_report_crops_destroy.
 * Thread-safety: reentrant. Allocates: image canvases and text buffers, freed before return. */
#ifndef MMM_REPORT_H
#define MMM_REPORT_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "mmm_bgraph.h"
#include "mmm_edgelog.h"
#include "mmm_img.h"
#include "mmm_log.h"
#include "mmm_mapwrite.h"
#include "mmm_segments.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Methods in a report. */
enum { MMM_REPORT_MULTICUT = 0, MMM_REPORT_EQUAL = 1, MMM_REPORT_SPECTRAL = 2,
       MMM_REPORT_NMETHODS = 3 };

/** Outcome of one method on the graph. */
typedef struct mmm_report_method {
    const char *name;             /**< "multicut", "equal", "spectral" */
    int ran;                      /**< 1 when labels/seg are valid */
    char note[160];               /**< why skipped / failed, or extra detail */
    const uint32_t *labels;       /**< [n_vertices]; borrowed */
    const mmm_segments_t *seg;    /**< classes; borrowed */
    double objective;             /**< multicut objective of the labels under the costs */
    double objective_gaec;        /**< multicut only: after GAEC */
    double solve_ms;              /**< wall time of the segmentation, ms */
    uint32_t k;                   /**< baselines: clusters asked */
} mmm_report_method_t;

/** One input log. */
typedef struct mmm_report_input {
    const char *path;             /**< borrowed */
    mmm_edgelog_stats_t st;       /**< copied */
    uint32_t run;                 /**< run number of its first message */
} mmm_report_input_t;

/** One row of a bias sweep (multicut at another quantile). */
typedef struct mmm_report_sweep {
    double q, bias;               /**< quantile and c_o */
    uint32_t segments;            /**< components */
    mmm_seg_stats_t st;           /**< figures of the classes */
    double objective, solve_ms;   /**< solver figures */
} mmm_report_sweep_t;

/** Everything a report shows (all borrowed). */
typedef struct mmm_report {
    const char *version;                     /**< program version */
    const mmm_bgraph_t *g;                   /**< the graph */
    const mmm_report_input_t *inputs;        /**< [n_inputs] */
    uint32_t n_inputs;                       /**< inputs */
    mmm_report_method_t methods[MMM_REPORT_NMETHODS]; /**< by MMM_REPORT_* */
    int primary;                             /**< method that made the map */
    const mmm_seg_config_t *segcfg;          /**< thresholds */
    const char *map_path;                    /**< map file written (NULL = none) */
    const mmm_mapwrite_stats_t *map;         /**< map figures (NULL = none) */
    const char *camera_path;                 /**< NULL = no camera log */
    mmm_campass_stats_t camera;              /**< camera pass figures */
    const mmm_report_sweep_t *sweep;         /**< [n_sweep] */
    uint32_t n_sweep;                        /**< rows */
    double total_ms;                         /**< wall time of the run, ms */
    const char *train_px_from;               /**< where segcfg->train_min_box_px came from
                                                  ("default", "scaled to the frame size",
                                                  "--train-min-px", "config"; NULL = unsaid) */
    int32_t frame_width_px, frame_height_px; /**< map images' size (largest), px */
    const char *no_class_reason;             /**< why the map has no class (NULL = it has) */
} mmm_report_t;

/** Class crops for the montage. */
typedef struct mmm_report_crops mmm_report_crops_t;

/** Pick each class's largest box and prepare tiles of tile_px x tile_px (BGR).
 *  @return the object or NULL when out of memory. Allocates: the tiles. */
mmm_report_crops_t *mmm_report_crops_create(const mmm_bgraph_t *g, const mmm_segments_t *s,
                                            uint32_t tile_px);

/** 1 when map image `frame` holds a box the montage needs. */
int mmm_report_crops_wants(const mmm_report_crops_t *c, uint32_t frame);

/** Cut the needed boxes out of map image `frame`.
 *  @param[in] img  BGR pixels of the map image; borrowed
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_report_crops_add(mmm_report_crops_t *c, uint32_t frame,
                                                const mmm_img_u8_t *img);

/** Free (NULL is fine). */
void mmm_report_crops_destroy(mmm_report_crops_t *c);

/** Write the summary (full = 0: one line, the figures of the primary method, map and solver)
 *  or the full report (full = 1) as JSON.
 *  @param[in] f  stream; borrowed @return MMM_OK, MMM_E_INVAL, MMM_E_IO. */
MMM_NODISCARD mmm_status_t mmm_report_json(const mmm_report_t *r, int full, FILE *f);

/** Write report.json, report.md, fig1_trajectories.png, segment_sizes.png and (crops not
 *  NULL) class_montage.png into dir (created if missing).
 *  @param[in] crops  may be NULL
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO (message names the file), MMM_E_NOMEM,
 *          MMM_E_BACKEND. Allocates: canvases, freed before return. */
MMM_NODISCARD mmm_status_t mmm_report_write_dir(const mmm_report_t *r, const char *dir,
                                                const mmm_report_crops_t *crops, mmm_log_fn log,
                                                void *log_user);

/** Write bytes to path atomically (path.tmp.<pid>, fsync, rename).
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_report_write_atomic(const char *path, const void *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif
