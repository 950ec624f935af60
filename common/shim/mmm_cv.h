/* mmm_cv.h - the OpenCV shim: plain C over one C++ file (mmm_cv.cpp).
 *
 * Every entry point catches every C++ exception and returns MMM_E_BACKEND; no OpenCV type or
 * header leaks out. Images cross as mmm_img_u8 views that the shim wraps without copying.
 * Backend state that must persist (pyramids, networks, ...) lives in opaque shim objects
 * built once at init and reused every frame.
 * Allocates: OpenCV allocates internally (decoder scratch, pyramids, DNN blobs); this is the
 * one documented exception to the no-heap rule of the online code. Buffers that the caller
 * receives are always caller-owned.
 * Thread-safety: stateless functions are reentrant; an object is single-threaded.
 *
 * Sections are owned by the modules that need them (core, synth, klt, dnn, orb, draw); keep
 * each inside its marked block. */
#ifndef MMM_CV_H
#define MMM_CV_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- core: decode, encode, resize, colour ------------------------------------------- */

/** Read the size of a compressed JPEG or PNG without decoding its pixels.
 *  @param[in]  buf, len   encoded bytes; borrowed
 *  @param[out] w, h       px
 *  @return MMM_OK, MMM_E_DECODE (not a JPEG/PNG we can read), MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_cv_probe(const uint8_t *buf, size_t len, uint32_t *w, uint32_t *h);

/** Decode JPEG/PNG bytes into caller-owned pixels (1 channel gray or 3 channels BGR).
 *  @param[in]  buf, len   encoded bytes; borrowed
 *  @param[in,out] dst     caller buffer; dst->channels selects gray (1) or BGR (3); on
 *                         success width/height are set; capacity is dst->stride * cap_rows
 *  @param[in]  cap_bytes  bytes available at dst->data
 *  @return MMM_OK, MMM_E_DECODE (corrupt or unknown data), MMM_E_FULL (image larger than the
 *          buffer: rejected, nothing written), MMM_E_INVAL, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_cv_decode(const uint8_t *buf, size_t len, mmm_img_u8_mut_t *dst,
                                         size_t cap_bytes);

/** Read an image file (any format OpenCV reads) into a heap buffer for tools/offline use.
 *  @param[in]  path       file path; borrowed
 *  @param[in]  channels   1 = gray, 3 = BGR
 *  @param[out] out        width/height/stride/channels set; data is malloc'ed, release with
 *                         free()
 *  @return MMM_OK, MMM_E_IO (cannot read/decode), MMM_E_INVAL, MMM_E_BACKEND.
 *  Allocates: the returned pixels (offline/tools only). */
MMM_NODISCARD mmm_status_t mmm_cv_imread(const char *path, uint32_t channels, mmm_img_u8_mut_t *out);

/** Encode pixels as PNG or JPEG into a heap buffer (tools/offline).
 *  @param[in]  img       view; borrowed
 *  @param[in]  ext       ".png" or ".jpg"
 *  @param[in]  quality   JPEG quality 0..100 (ignored for PNG)
 *  @param[out] out, out_len  malloc'ed bytes; free() them
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_cv_encode(const mmm_img_u8_t *img, const char *ext, int quality,
                                         uint8_t **out, size_t *out_len);

/** Write pixels to an image file (extension picks the format).
 *  @return MMM_OK, MMM_E_IO, MMM_E_INVAL, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_cv_imwrite(const char *path, const mmm_img_u8_t *img);

/** Resize src into dst (dst->width/height chosen by the caller; same channels), bilinear.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never (writes into dst). */
MMM_NODISCARD mmm_status_t mmm_cv_resize(const mmm_img_u8_t *src, mmm_img_u8_mut_t *dst);

/** Colour conversions between the CAMERA formats.
 *  @param[in] src_pixfmt  MMM_PIXFMT_GRAY/RGB/BGR/BGRA of src; dst gets dst->channels (1 or 3,
 *                         3 = BGR); same width and height.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_convert(const mmm_img_u8_t *src, int32_t src_pixfmt,
                                          mmm_img_u8_mut_t *dst);

/** Rotate by a multiple of 90 degrees clockwise (k = 1, 2, 3) into dst (sizes must match).
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_rotate90(const mmm_img_u8_t *src, int k, mmm_img_u8_mut_t *dst);

/* ---- end core ------------------------------------------------------------------------ */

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

/* ---- import ------------------------------------------------------------------------- */

/** Read an image file keeping its colour layout, for the importers (tools only).
 *  1-channel sources (PGM, gray TIFF/PNG ...) come back gray (channels = 1), everything else
 *  as BGR (channels = 3; alpha dropped). Deeper samples (16 bit) are scaled to 8 bit.
 *  @param[in]  path  file path; borrowed
 *  @param[out] out   width/height/stride (tight: width * channels)/channels set; data is
 *                    malloc'ed, release with free()
 *  @return MMM_OK, MMM_E_IO (cannot read or decode), MMM_E_NOMEM, MMM_E_INVAL, MMM_E_BACKEND.
 *  Allocates: the returned pixels (and OpenCV's decoder scratch). */
MMM_NODISCARD mmm_status_t mmm_cv_imread_native(const char *path, mmm_img_u8_mut_t *out);

/* ---- end import --------------------------------------------------------------------- */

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

/* ---- dnn: tiny YOLOv3 through OpenCV DNN, class-agnostic --------------------------- */

/** Opaque network state: the net, its input blob and output tensors, NMS scratch. */
typedef struct mmm_cv_dnn mmm_cv_dnn_t;

/** One detection in the pixels of the input image (x, y = top-left corner). */
typedef struct mmm_cv_det {
    float x_px;   /**< left, px */
    float y_px;   /**< top, px */
    float w_px;   /**< px */
    float h_px;   /**< px */
    float score;  /**< objectness, [0, 1] */
    int32_t class_id; /**< best class (argmax of the class columns), informative */
} mmm_cv_det_t;

/** Load a Darknet network (cfg + weights) once, and run it once on a blank image.
 *  @param[in]  cfg_path, weights_path  files; borrowed
 *  @param[in]  input_px   square network input side, px (multiple of 32)
 *  @param[in]  max_dets   capacity of the candidate lists (before NMS)
 *  @param[out] out        new object; release with mmm_cv_dnn_destroy
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO (a file cannot be read), MMM_E_DECODE (OpenCV
 *          refused the model: corrupt cfg or weights), MMM_E_BACKEND.
 *  Allocates: the network and its buffers (heap, inside the shim), once. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_create(const char *cfg_path, const char *weights_path,
                                             uint32_t input_px, uint32_t max_dets,
                                             mmm_cv_dnn_t **out);

/** Release the network (NULL is a no-op). Allocates: never. */
void mmm_cv_dnn_destroy(mmm_cv_dnn_t *d);

/** Network input shape for later mmm_cv_dnn_detect calls: keep = 0 (as created): a square of
 *  input_px (the frame is stretched); keep = 1: input_px on the frame's longer side and the
 *  shorter side scaled alike, rounded up to a multiple of 32 (a 4:3 frame at 256 gives
 *  256 x 192: less work, no stretching). The network reshapes when the shape changes (OpenCV
 *  scratch, once per frame size). Allocates: never in our code. */
void mmm_cv_dnn_keep_aspect(mmm_cv_dnn_t *d, int keep);

/** The network input size mmm_cv_dnn_detect uses for a w x h frame (see
 *  mmm_cv_dnn_keep_aspect); input_px a multiple of 32. Allocates: never. */
void mmm_cv_dnn_input_size(uint32_t input_px, int keep_aspect, uint32_t w, uint32_t h,
                           uint32_t *out_w, uint32_t *out_h);

/** Detect class-agnostic boxes: score = objectness (YOLO column 4) >= obj_thresh, then NMS
 *  at nms_iou, strongest first, at most cap kept.
 *  @param[in]  bgr        3-channel BGR view; borrowed
 *  @param[out] out        cap entries
 *  @param[out] out_n      boxes written
 *  @param[out] out_over   boxes that survived NMS but did not fit in cap (or the candidate
 *                         list), dropped
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_detect(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr,
                                             float obj_thresh, float nms_iou, mmm_cv_det_t *out,
                                             uint32_t cap, uint32_t *out_n, uint32_t *out_over);

/* ---- end dnn ------------------------------------------------------------------------- */

/* ---- synth: rendering helpers for the synthetic route world (tools/mmm_synth) -------- */

/** Opaque renderer state (scratch images and encoder buffer reused every frame). */
typedef struct mmm_cv_synth mmm_cv_synth_t;

/** Create the renderer's scratch for frames of at most width x height px.
 *  @param[in]  width, height  frame size, px (1..8192)
 *  @param[out] out            new object; destroy with mmm_cv_synth_destroy
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: the object and its scratch (once). */
MMM_NODISCARD mmm_status_t mmm_cv_synth_create(uint32_t width, uint32_t height,
                                               mmm_cv_synth_t **out);

/** Destroy the renderer (NULL is fine). */
void mmm_cv_synth_destroy(mmm_cv_synth_t *s);

/** Paint a planar texture into a frame through a homography (painter's order: the caller
 *  draws far to near). Only frame pixels inside roi whose inverse image falls inside the
 *  texture (and inside the mask, when given) are written; the rest stay as they are.
 *  @param[in]     s      renderer; its scratch is reused
 *  @param[in]     tex    BGR texture (3 channels); borrowed
 *  @param[in]     mask   NULL, or 1-channel mask of tex's size (nonzero = opaque); borrowed
 *  @param[in]     H      row-major 3x3 homography, texture px -> frame px (pixel centres)
 *  @param[in]     roi    x, y, w, h in frame px; must lie inside the frame
 *  @param[in,out] frame  BGR frame; written inside roi
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never after the first frames
 *          (scratch grows to the largest roi once). */
MMM_NODISCARD mmm_status_t mmm_cv_synth_warp(mmm_cv_synth_t *s, const mmm_img_u8_t *tex,
                                             const mmm_img_u8_t *mask, const double H[9],
                                             const int32_t roi[4], mmm_img_u8_mut_t *frame);

/** Fill a convex polygon with a 16-bit value in an id map (used for visibility counts).
 *  @param[in,out] map        width*height uint16 values, rows stride_px values apart
 *  @param[in]     xy_px      n (x, y) vertices in px; borrowed
 *  @param[in]     n          3..16 vertices
 *  @param[in]     value      id written
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_synth_fill_poly_u16(uint16_t *map, uint32_t width,
                                                      uint32_t height, uint32_t stride_px,
                                                      const float *xy_px, uint32_t n,
                                                      uint16_t value);

/** Gaussian blur in place (uses the renderer's scratch).
 *  @param[in,out] img       1- or 3-channel view, at most the renderer's size
 *  @param[in]     sigma_px  > 0
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never after the first call. */
MMM_NODISCARD mmm_status_t mmm_cv_synth_blur(mmm_cv_synth_t *s, mmm_img_u8_mut_t *img,
                                             double sigma_px);

/** Draw text-like marks (Hershey simplex glyphs) into an image.
 *  @param[in,out] img        1- or 3-channel view
 *  @param[in]     text       NUL-terminated ASCII; borrowed
 *  @param[in]     x, y       baseline start, px
 *  @param[in]     height_px  cap height of the glyphs, px
 *  @param[in]     colour     img->channels bytes (B, G, R order for 3 channels)
 *  @param[in]     thickness  stroke width, px (>= 1)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_synth_text(mmm_img_u8_mut_t *img, const char *text, int32_t x,
                                             int32_t y, double height_px, const uint8_t *colour,
                                             int32_t thickness);

/** Encode an image as JPEG into a caller buffer (the encoder's vector lives in s).
 *  @param[in]  img      1- or 3-channel view (BGR); borrowed
 *  @param[in]  quality  1..100
 *  @param[out] buf      caller buffer of cap bytes
 *  @param[out] out_len  bytes written
 *  @return MMM_OK, MMM_E_FULL (does not fit: nothing written), MMM_E_INVAL, MMM_E_BACKEND.
 *  Allocates: OpenCV's encoder scratch; the output vector is reused. */
MMM_NODISCARD mmm_status_t mmm_cv_synth_encode_jpeg(mmm_cv_synth_t *s, const mmm_img_u8_t *img,
                                                    int quality, uint8_t *buf, size_t cap,
                                                    size_t *out_len);

/** Count Shi-Tomasi corners (goodFeaturesToTrack) in an image (gray or BGR), for tests and
 *  benchmarks of texture richness.
 *  @param[in]  max_corners   cap (> 0)
 *  @param[in]  quality       qualityLevel (e.g. 0.05)
 *  @param[in]  min_dist_px   minDistance (e.g. 5)
 *  @param[out] out_n         corners found
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: OpenCV scratch inside the call. */
MMM_NODISCARD mmm_status_t mmm_cv_count_corners(const mmm_img_u8_t *img, uint32_t max_corners,
                                                double quality, double min_dist_px,
                                                uint32_t *out_n);

/* ---- end synth ---------------------------------------------------------------------- */

/* ---- draw: figures for offline reports (offline/mmm_report) ----------------------------- */

/** Line from (x0, y0) to (x1, y1) px, anti-aliased, into a BGR (or gray: b used) image.
 *  @param[in,out] img  caller pixels; borrowed
 *  @param[in] bgr      colour (3 bytes); borrowed
 *  @param[in] thickness px (>= 1)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_draw_line(mmm_img_u8_mut_t *img, float x0, float y0, float x1,
                                            float y1, const uint8_t *bgr, int thickness);

/** Circle at (x, y) px of radius r px; thickness < 0 fills.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_draw_circle(mmm_img_u8_mut_t *img, float x, float y, float r,
                                              const uint8_t *bgr, int thickness);

/** Axis-aligned rectangle, top-left (x, y), size (w, h) px; thickness < 0 fills.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_draw_rect(mmm_img_u8_mut_t *img, float x, float y, float w,
                                            float h, const uint8_t *bgr, int thickness);

/** Text (Hershey simplex) with its baseline-left corner at (x, y) px.
 *  @param[in] text   NUL-terminated ASCII; borrowed
 *  @param[in] scale  font scale (1.0 is about 22 px high)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. Allocates: never (OpenCV scratch only). */
MMM_NODISCARD mmm_status_t mmm_cv_draw_text(mmm_img_u8_mut_t *img, float x, float y,
                                            const char *text, double scale, const uint8_t *bgr,
                                            int thickness);

/* ---- end draw ------------------------------------------------------------------------- */

/* ---- cnn: pooled tiny-YOLO activations as a place descriptor (issue 8) ----------------- */

/** Opaque descriptor network: the Darknet net (own, or borrowed from an mmm_cv_dnn_t), the
 *  chosen layer, input blob, output tensor and crop scratch, all built once at create. */
typedef struct mmm_cv_cnn mmm_cv_cnn_t;

#define MMM_CV_CNN_POOL_SUM 0u   /**< per channel and cell: sum of the activations */
#define MMM_CV_CNN_POOL_MAX 1u   /**< per channel and cell: max of the activations */
#define MMM_CV_CNN_MAX_GRID 4u   /**< largest spatial grid side */
#define MMM_CV_CNN_LAYER_CHARS 64u /**< longest layer name + NUL */

/** What the descriptor is. Measured on gardens_point day_left -> night_right (see the
 *  report of issue 8): leaky_11 with 2 x 2 max pooling is the default. */
typedef struct mmm_cv_cnn_params {
    char layer[MMM_CV_CNN_LAYER_CHARS]; /**< layer whose output is pooled, a name of
                                             mmm_cv_cnn_layer_name (e.g. "leaky_11") */
    uint32_t input_px; /**< square network input side, px (multiple of 32, 32..1024) */
    uint32_t pool;     /**< MMM_CV_CNN_POOL_SUM or MMM_CV_CNN_POOL_MAX */
    uint32_t grid;     /**< spatial grid side g, 1..MMM_CV_CNN_MAX_GRID: the layer output
                            is cut into g x g cells, each pooled, concatenated */
} mmm_cv_cnn_params_t;

/** Defaults: "leaky_11", 256 px, max pooling, grid 2 (dim 512 * 4 = 2048). */
mmm_cv_cnn_params_t mmm_cv_cnn_params_default(void);

/** Load a Darknet network (cfg + weights) once and run it once on a blank image to size the
 *  chosen layer's output.
 *  @param[in]  cfg_path, weights_path  files; borrowed
 *  @param[in]  p     descriptor params; copied
 *  @param[out] out   new object; release with mmm_cv_cnn_destroy
 *  @return MMM_OK, MMM_E_INVAL (bad params, unknown layer name, layer output smaller than
 *          the grid), MMM_E_IO (a file is missing or unreadable), MMM_E_DECODE (OpenCV
 *          refused the model, or the weights file does not fit the cfg), MMM_E_NOMEM,
 *          MMM_E_BACKEND.
 *  Allocates: the network and its buffers (heap, inside the shim), once. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_create(const char *cfg_path, const char *weights_path,
                                             const mmm_cv_cnn_params_t *p, mmm_cv_cnn_t **out);

/** Same, on the network of a detector already loaded (one network instance per process
 *  where the detector and the descriptor both run). The detector's forward pass and this
 *  one ask the net for different outputs (and maybe another input size), so OpenCV
 *  re-plans the net when calls alternate: correct, but slower than two instances.
 *  @param[in]  dnn   detector; kept (must outlive the descriptor; not used concurrently)
 *  @return as mmm_cv_cnn_create without MMM_E_IO. Allocates: the object and its buffers. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_create_shared(mmm_cv_dnn_t *dnn,
                                                    const mmm_cv_cnn_params_t *p,
                                                    mmm_cv_cnn_t **out);

/** Release the object (a shared detector is not touched; NULL is a no-op). */
void mmm_cv_cnn_destroy(mmm_cv_cnn_t *c);

/** Floats in one descriptor: channels of the layer * grid * grid. */
uint32_t mmm_cv_cnn_dim(const mmm_cv_cnn_t *c);

/** The params the object was built with. */
const mmm_cv_cnn_params_t *mmm_cv_cnn_get_params(const mmm_cv_cnn_t *c);

/** Layers of the network, in order (candidates for params.layer).
 *  @return layer count; name k (k < count) copied into buf (truncated to n - 1 chars);
 *  0 on a NULL object. Allocates: never in our code. */
uint32_t mmm_cv_cnn_layer_name(const mmm_cv_cnn_t *c, uint32_t k, char *buf, size_t n);

/** Describe an image, or a crop of it: resize to input_px x input_px, forward up to the
 *  layer, pool per grid cell, L2-normalise (an all-zero pooling stays all zero).
 *  @param[in]  img       1-channel gray (replicated to 3 channels) or 3-channel BGR view;
 *                        borrowed
 *  @param[in]  roi_xywh  x, y, w, h px of a crop, clipped to the image; NULL = whole image
 *  @param[out] out       cap floats; the first mmm_cv_cnn_dim are written
 *  @return MMM_OK, MMM_E_INVAL (NULL, bad view, cap < dim, crop empty after clipping),
 *          MMM_E_BACKEND. Deterministic for equal input. Allocates: never in our code;
 *          OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_describe(mmm_cv_cnn_t *c, const mmm_img_u8_t *img,
                                               const int32_t *roi_xywh, float *out,
                                               uint32_t cap);

/* ---- end cnn ------------------------------------------------------------------------- */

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
