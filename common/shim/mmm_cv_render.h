/* mmm_cv_render.h - the OpenCV rendering shim for the synthetic route world (synth/):
 * homography warps, polygon fills, blur, text, JPEG encoding, corner counts. Its own
 * library, mmm_shim_render (mmm_cv_render.cpp), which the online code never links.
 *
 * Plain C over OpenCV: every entry point catches every C++ exception and returns
 * MMM_E_BACKEND; no OpenCV type or header leaks out. Images cross as mmm_img_u8 views that
 * the shim wraps without copying. Backend state (scratch images, encoder buffer) lives in an
 * opaque renderer built once at create and reused every frame.
 * Call sequence: mmm_cv_synth_create -> (mmm_cv_synth_warp / _blur / _encode_jpeg)... ->
 * mmm_cv_synth_destroy; the other functions are stateless.
 * Allocates: OpenCV allocates internally (warp, blur and encoder scratch). Buffers that the
 * caller receives are always caller-owned.
 * Thread-safety: stateless functions are reentrant; an object is single-threaded. */
#ifndef MMM_CV_RENDER_H
#define MMM_CV_RENDER_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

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

#ifdef __cplusplus
}
#endif
#endif
