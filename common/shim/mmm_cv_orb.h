/* mmm_cv_orb.h - the OpenCV ORB shim (mmm_cv_orb.cpp): ORB on FAST corners, and ORB with
 * photometric preprocessing (gamma, equalize, CLAHE, patchnorm) or on a dense grid; the same
 * code on the map and query sides (offline/ and localizer/).
 *
 * Plain C over OpenCV: every entry point catches every C++ exception and returns
 * MMM_E_BACKEND; no OpenCV type or header leaks out. Images cross as mmm_img_u8 views that
 * the shim wraps without copying. Backend state (cv::ORB, CLAHE, image buffers) lives in
 * opaque objects built once at create and reused every frame.
 * Call sequence: mmm_cv_orb_create -> mmm_cv_orb_compute... -> mmm_cv_orb_destroy;
 * mmm_cv_orbpre_create -> mmm_cv_orbpre_apply / _compute... -> mmm_cv_orbpre_destroy.
 * Allocates: OpenCV allocates internally (ORB and preprocessing scratch); this is the one
 * documented exception to the no-heap rule of the online code. Buffers that the caller
 * receives are always caller-owned.
 * Thread-safety: stateless functions are reentrant; an object is single-threaded. */
#ifndef MMM_CV_ORB_H
#define MMM_CV_ORB_H

#include <stdint.h>

#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- orb: ORB features (shared by offline/ and localizer/) ------------------------------ */

/** Opaque ORB extractor (cv::ORB) built once and reused. */
typedef struct mmm_cv_orb mmm_cv_orb_t;

/** Create an ORB extractor.
 *  @param[in] max_features  cap on keypoints per call (cv::ORB nfeatures)
 *  @param[in] fast_threshold FAST threshold (OpenCV default 20)
 *  @param[out] out          new extractor; destroy with mmm_cv_orb_destroy
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: the extractor (at init only). */
MMM_NODISCARD mmm_status_t mmm_cv_orb_create(uint32_t max_features, int fast_threshold,
                                             mmm_cv_orb_t **out);

/** Destroy an extractor (NULL is fine). */
void mmm_cv_orb_destroy(mmm_cv_orb_t *orb);

/** Detect ORB keypoints and compute 32-byte descriptors in a gray (or BGR) image, optionally
 *  only inside the rectangle roi_xywh (px; NULL = whole image).
 *  @param[in]  img        view; borrowed
 *  @param[in]  roi_xywh   x, y, w, h in px or NULL; clipped to the image
 *  @param[out] desc       cap * 32 bytes, caller-owned; row k = descriptor k
 *  @param[out] xy_px      cap * 2 floats (keypoint x, y) or NULL
 *  @param[in]  cap        capacity of desc/xy in keypoints (extra keypoints are dropped,
 *                         strongest kept)
 *  @param[out] out_n      number written
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: OpenCV scratch inside the call. */
MMM_NODISCARD mmm_status_t mmm_cv_orb_compute(mmm_cv_orb_t *orb, const mmm_img_u8_t *img,
                                              const int32_t *roi_xywh, uint8_t *desc, float *xy_px,
                                              uint32_t cap, uint32_t *out_n);

/* ---- end orb -------------------------------------------------------------------------- */

/* ---- orbpre: ORB with photometric preprocessing, the same code on the map and query sides -- */

/** Photometric normalisation of the gray image before ORB (mmm_cv_orbpre_params_t.mode). */
enum {
    MMM_CV_ORBPRE_NONE = 0,     /**< as is: identical to mmm_cv_orb_compute */
    MMM_CV_ORBPRE_EQUALIZE = 1, /**< global histogram equalisation (cv::equalizeHist) */
    MMM_CV_ORBPRE_CLAHE = 2,    /**< contrast-limited adaptive equalisation (cv::CLAHE) */
    MMM_CV_ORBPRE_PATCHNORM = 3 /**< local normalisation: each pixel's offset from the Gaussian
                                     mean of a window 1/8 of the image width, over the local
                                     standard deviation (SeqSLAM-style patch normalisation) */
};

/** Settings of an ORB extractor with preprocessing. Order of operations on the gray image:
 *  gamma (when != 1) -> [dense: resize to grid_width] -> mode -> ORB.
 *  Keypoints: grid_width 0 = FAST corners on the image as is (cv::ORB detect, 8 levels);
 *  grid_width > 0 = dense: upright keypoints (angle 0, one level, patch 31) on a regular grid of
 *  grid_step px in the image resized to grid_width px wide, 16 px clear of its border; the
 *  same places in every image, so day and night images describe the same patches. */
typedef struct mmm_cv_orbpre_params {
    uint32_t max_features; /**< cv::ORB nfeatures (> 0) */
    int fast_threshold;    /**< FAST threshold (1..255; OpenCV default 20) */
    int mode;              /**< MMM_CV_ORBPRE_* */
    double clahe_clip;     /**< CLAHE clip limit (>= 0; 0 = no limit; default 2) */
    uint32_t clahe_tiles;  /**< CLAHE grid: tiles per image side (1..64; default 8) */
    double gamma;          /**< out = 255 (in / 255)^gamma; 1 = none (0.05..20; default 1) */
    uint32_t grid_width;   /**< 0 = FAST keypoints; else dense grid in an image this wide
                                (48..4096 px) */
    uint32_t grid_step;    /**< dense grid spacing in px of the resized image (1..64; default 4) */
} mmm_cv_orbpre_params_t;

/** Dense grid limits (mmm_cv_orbpre_params_t.grid_width / grid_step; the map file checks the
 *  same). */
#define MMM_CV_ORBPRE_GRID_MIN_PX 48u
#define MMM_CV_ORBPRE_GRID_MAX_PX 4096u
#define MMM_CV_ORBPRE_STEP_MAX_PX 64u

/** 1 when grid_width is 0 (FAST) or MMM_CV_ORBPRE_GRID_MIN_PX..MAX_PX and grid_step is
 *  1..MMM_CV_ORBPRE_STEP_MAX_PX. Allocates: never. */
int mmm_cv_orbpre_grid_ok(uint32_t grid_width, uint32_t grid_step);

/** Defaults: 1000 features, FAST 20, mode NONE, clip 2, 8 tiles, gamma 1, FAST keypoints
 *  (grid_width 0, grid_step 4). */
mmm_cv_orbpre_params_t mmm_cv_orbpre_params_default(void);

/** Params from the tools' config fields (orb features, FAST, orb_pre, orb_clahe_clip,
 *  orb_clahe_tiles, orb_gamma, orb_grid_width, orb_grid_step), where clahe_tiles 0, gamma 0
 *  and grid_step 0 mean the default. Not checked here (mmm_cv_orbpre_create does).
 *  Allocates: never. */
mmm_cv_orbpre_params_t mmm_cv_orbpre_params_make(uint32_t max_features, int fast_threshold,
                                                 int mode, double clahe_clip,
                                                 uint32_t clahe_tiles, double gamma,
                                                 uint32_t grid_width, uint32_t grid_step);

/** Parse a mode name: "none", "equalize", "clahe", "patchnorm".
 *  @return 1 and *mode set, or 0 for an unknown name. Allocates: never. */
int mmm_cv_orbpre_mode_parse(const char *name, int *mode);

/** Name of a mode ("none", "equalize", "clahe", "patchnorm", "?"). */
const char *mmm_cv_orbpre_mode_name(int mode);

/** Opaque extractor: an mmm_cv_orb_t, the CLAHE object, the gamma table, the dense-mode ORB
 *  and grid, and image buffers, all made once here (the grid and buffers are remade only when
 *  the image size changes). */
typedef struct mmm_cv_orbpre mmm_cv_orbpre_t;

/** Create an extractor.
 *  @param[in]  p    settings; copied
 *  @param[out] out  new extractor; destroy with mmm_cv_orbpre_destroy
 *  @return MMM_OK, MMM_E_INVAL (NULL or a setting out of range), MMM_E_BACKEND.
 *  Allocates: the extractor, its ORB and CLAHE objects (at init only). */
MMM_NODISCARD mmm_status_t mmm_cv_orbpre_create(const mmm_cv_orbpre_params_t *p,
                                                mmm_cv_orbpre_t **out);

/** Destroy an extractor (NULL is fine). */
void mmm_cv_orbpre_destroy(mmm_cv_orbpre_t *o);

/** The preprocessed gray image of img (BGR is converted to gray first; dense mode: resized to
 *  grid_width px wide, keeping the aspect, before the mode).
 *  @param[in]  img  gray or BGR view; borrowed
 *  @param[out] out  gray view into the extractor's buffer (or img itself for mode NONE with
 *                   gamma 1 and a gray input), valid until the next call on o
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: the buffer grows to the largest
 *          image seen (OpenCV). */
MMM_NODISCARD mmm_status_t mmm_cv_orbpre_apply(mmm_cv_orbpre_t *o, const mmm_img_u8_t *img,
                                               mmm_img_u8_t *out);

/** Preprocess the whole image (mmm_cv_orbpre_apply), then ORB as mmm_cv_orb_compute (same
 *  arguments and contract; the preprocessing never depends on roi_xywh). Dense mode: the grid
 *  points whose place in img falls inside roi_xywh; xy_px in img's pixels; beyond cap, an
 *  even subsample of the grid points in raster order is kept.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: OpenCV scratch inside the call. */
MMM_NODISCARD mmm_status_t mmm_cv_orbpre_compute(mmm_cv_orbpre_t *o, const mmm_img_u8_t *img,
                                                 const int32_t *roi_xywh, uint8_t *desc,
                                                 float *xy_px, uint32_t cap, uint32_t *out_n);

/* ---- end orbpre ---------------------------------------------------------------------- */

#ifdef __cplusplus
}
#endif
#endif
