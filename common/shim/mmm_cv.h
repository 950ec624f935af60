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

#ifdef __cplusplus
}
#endif
#endif
