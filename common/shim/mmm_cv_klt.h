/* mmm_cv_klt.h - the OpenCV KLT shim (mmm_cv_klt.cpp): pyramidal Lucas-Kanade and
 * Shi-Tomasi corners with every buffer built once (mapper/mmm_klt), and the bare-OpenCV
 * benchmark reference of the tracker.
 *
 * Plain C over OpenCV: every entry point catches every C++ exception and returns
 * MMM_E_BACKEND; no OpenCV type or header leaks out. Images cross as mmm_img_u8 views that
 * the shim wraps without copying. Backend state (pyramids, detection mask, point vectors)
 * lives in an opaque object built once at create and reused every frame.
 * Call sequence: mmm_cv_klt_create -> (mmm_cv_klt_push -> mmm_cv_klt_track /
 * mmm_cv_klt_detect)... [-> mmm_cv_klt_reset] -> mmm_cv_klt_destroy.
 * Allocates: OpenCV allocates internally (LK and Shi-Tomasi scratch); this is the one
 * documented exception to the no-heap rule of the online code. Buffers that the caller
 * receives are always caller-owned.
 * Thread-safety: stateless functions are reentrant; an object is single-threaded;
 * mmm_cv_set_threads is a process-wide setting. */
#ifndef MMM_CV_KLT_H
#define MMM_CV_KLT_H

#include <stdint.h>

#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- klt: pyramidal Lucas-Kanade + Shi-Tomasi, buffers built once ------------------- */

/** Opaque KLT backend state: two bordered image pyramids (previous and current frame), the
 *  detection mask and the point scratch vectors, all sized at mmm_cv_klt_create. */
typedef struct mmm_cv_klt mmm_cv_klt_t;

/** Constants of the KLT backend (DESIGN 4.1). */
typedef struct mmm_cv_klt_params {
    uint32_t max_width_px;   /**< largest frame the pyramids hold, px */
    uint32_t max_height_px;  /**< px */
    uint32_t win_px;         /**< LK window side, px (odd, >= 5) */
    uint32_t levels;         /**< pyramid levels above the base (OpenCV maxLevel), 0..8 */
    uint32_t max_iters;      /**< LK iterations per level */
    float eps;               /**< LK convergence, px */
    float min_eig;           /**< LK minimum eigenvalue threshold (OpenCV minEigThreshold) */
    uint32_t max_points;     /**< most points one mmm_cv_klt_track call takes */
    uint32_t max_corners;    /**< most corners one mmm_cv_klt_detect call returns */
    float quality;           /**< Shi-Tomasi qualityLevel, (0, 1) */
    float min_distance_px;   /**< Shi-Tomasi minDistance and mask radius around live points, px */
    uint32_t block_px;       /**< Shi-Tomasi block size, px (>= 3) */
    int32_t fb_levels;       /**< backward LK pass: -1 = from the forward result with the
                                  forward depth (independent of it); 0..8 = started at the
                                  original point with at most this many levels (cheap: a
                                  correct track needs only a small correction) */
} mmm_cv_klt_params_t;

/** Build the KLT backend with every buffer sized for the params.
 *  @param[in]  p    params; copied
 *  @param[out] out  new object; release with mmm_cv_klt_destroy
 *  @return MMM_OK, MMM_E_INVAL (bad params), MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: the object and its buffers (heap, inside the shim), once. */
MMM_NODISCARD mmm_status_t mmm_cv_klt_create(const mmm_cv_klt_params_t *p, mmm_cv_klt_t **out);

/** Release the object (NULL is a no-op). Allocates: never. */
void mmm_cv_klt_destroy(mmm_cv_klt_t *k);

/** Forget the previous frame (the next push starts a new sequence). Allocates: never. */
void mmm_cv_klt_reset(mmm_cv_klt_t *k);

/** Make `gray` the current frame: the old current pyramid becomes the previous one and the
 *  new pyramid is built into the preallocated storage. A frame of another size than the
 *  previous one forgets the previous frame.
 *  @param[in] gray  1-channel view; borrowed; width/height <= the max of the params
 *  @return MMM_OK, MMM_E_INVAL (NULL, not gray), MMM_E_FULL (larger than the capacity:
 *          rejected, state unchanged), MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV may use internal scratch. */
MMM_NODISCARD mmm_status_t mmm_cv_klt_push(mmm_cv_klt_t *k, const mmm_img_u8_t *gray);

/** 1 when a previous and a current frame of equal size are held (tracking is possible). */
int mmm_cv_klt_can_track(const mmm_cv_klt_t *k);

/** Track n points from the previous to the current frame (pyramidal LK), then back again
 *  (the backward pass as params.fb_levels says).
 *  @param[in]  levels   pyramid levels above the base to use (clipped to the built ones;
 *                       fewer levels = less work per point, shorter reach)
 *  @param[in]  prev_xy  2n floats (x, y) in the previous frame, px; borrowed
 *  @param[in]  guess_xy 2n floats, predicted points in the current frame where the forward
 *                       pass starts, px; borrowed; NULL = start at prev_xy
 *  @param[in]  n        points, <= max_points
 *  @param[out] next_xy  2n floats, the points in the current frame, px
 *  @param[out] fb_px    n floats, forward-backward error, px (inf where LK failed)
 *  @param[out] ok       n bytes, 1 where both LK passes succeeded
 *  @return MMM_OK, MMM_E_INVAL (n > max_points, no frame pair, NULL), MMM_E_BACKEND.
 *  Allocates: never in our code (point vectors reserved at create); OpenCV scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_klt_track(mmm_cv_klt_t *k, uint32_t levels,
                                            const float *prev_xy, const float *guess_xy,
                                            uint32_t n, float *next_xy, float *fb_px,
                                            uint8_t *ok);

/** Pyramid depth for a motion: the fewest levels L in [min_levels, max_levels] whose LK reach,
 *  (win_px / 2) * (2^(L+1) - 1) px, is at least margin * motion_px (max_levels when none is,
 *  or when motion_px is not finite). Allocates: never. */
uint32_t mmm_cv_klt_levels_for(uint32_t win_px, uint32_t max_levels, uint32_t min_levels,
                               float margin, float motion_px);

/** Shi-Tomasi corners in the current frame, away from the given points (a disc of radius
 *  min_distance_px around each is masked out), strongest first.
 *  @param[in]  avoid_xy  2*navoid floats, px; borrowed (may be NULL when navoid == 0)
 *  @param[in]  max_new   most corners wanted, <= max_corners
 *  @param[out] out_xy    2*max_new floats, px
 *  @param[out] out_n     corners written
 *  @return MMM_OK, MMM_E_INVAL (no current frame, max_new > max_corners), MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_klt_detect(mmm_cv_klt_t *k, const float *avoid_xy,
                                             uint32_t navoid, uint32_t max_new, float *out_xy,
                                             uint32_t *out_n);

/** Number of OpenCV worker threads (cv::setNumThreads; 0 = sequential, <0 = OpenCV default).
 *  Process-wide OpenCV setting: tools call it once at start. Allocates: never. */
void mmm_cv_set_threads(int n);

/** The tracker's scheme around the LK calls (fields as in mmm_klt_config_t). */
typedef struct mmm_cv_klt_scheme {
    uint32_t max_tracks;
    uint32_t refill_min_free;
    float fb_max_px;
    uint32_t adaptive;   /**< motion-adaptive pyramid depth with a full-depth retry */
    uint32_t min_levels;
    float level_margin;
    float retry_ratio;
    uint32_t predict;    /**< forward pass starts at point + its last displacement */
} mmm_cv_klt_scheme_t;

/** Benchmark reference: the mapper's KLT work (pyramid, forward + backward LK, FB check,
 *  border check, masked Shi-Tomasi refill up to max_tracks, and the same motion prediction,
 *  adaptive depth and full-depth retry of failed points as the scheme says) done with bare
 *  OpenCV calls and std::vector, no ids or slots, on n gray frames.
 *  @param[in]  frames       n 1-channel views; borrowed
 *  @param[in]  p            the same params as the mapper's tracker
 *  @param[in]  sc           the same scheme as the mapper's tracker
 *  @param[out] out_ms       total wall time, ms
 *  @param[out] out_tracks_mean  live tracks per frame (mean)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: freely (benchmarks only). */
MMM_NODISCARD mmm_status_t mmm_cv_klt_bench_bare(const mmm_img_u8_t *frames, uint32_t n,
                                                 const mmm_cv_klt_params_t *p,
                                                 const mmm_cv_klt_scheme_t *sc, double *out_ms,
                                                 double *out_tracks_mean);

/* ---- end klt ------------------------------------------------------------------------- */

#ifdef __cplusplus
}
#endif
#endif
