/* mmm_cv_draw.h - the OpenCV drawing shim (mmm_cv_draw.cpp): lines, circles, rectangles and
 * text for the offline report figures.
 *
 * Plain C over OpenCV: every entry point catches every C++ exception and returns
 * MMM_E_BACKEND; no OpenCV type or header leaks out. Images cross as mmm_img_u8 views that
 * the shim wraps without copying.
 * Call sequence: none; every function is stateless and draws into caller pixels.
 * Allocates: OpenCV allocates internally (drawing scratch) only.
 * Thread-safety: every function is reentrant. */
#ifndef MMM_CV_DRAW_H
#define MMM_CV_DRAW_H

#include <stdint.h>

#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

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

#ifdef __cplusplus
}
#endif
#endif
