/* mmm_cv_img.h - the OpenCV image shim (mmm_cv_img.cpp): decode, encode, resize, colour
 * conversion, rotation, and the importers' native-layout reader.
 *
 * Plain C over OpenCV: every entry point catches every C++ exception and returns
 * MMM_E_BACKEND; no OpenCV type or header leaks out. Images cross as mmm_img_u8 views that
 * the shim wraps without copying.
 * Call sequence: none; every function is stateless.
 * Allocates: OpenCV allocates internally (decoder and encoder scratch); this is the one
 * documented exception to the no-heap rule of the online code. Buffers that the caller
 * receives are always caller-owned (mmm_cv_imread, mmm_cv_imread_native and mmm_cv_encode
 * return malloc'ed ones: tools/offline only).
 * Thread-safety: every function is reentrant. */
#ifndef MMM_CV_IMG_H
#define MMM_CV_IMG_H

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

/** Encode pixels as JPEG or PNG into a caller buffer (the video importer's fixed buffer).
 *  @param[in]  img       view; borrowed (3 channels = BGR, 1 = gray)
 *  @param[in]  ext       ".jpg" or ".png"
 *  @param[in]  quality   JPEG quality 0..100 (ignored for PNG)
 *  @param[out] buf       caller storage of cap bytes
 *  @param[out] out_len   bytes written
 *  @return MMM_OK, MMM_E_FULL (encoded data larger than cap: nothing usable written),
 *          MMM_E_INVAL, MMM_E_BACKEND.
 *  Allocates: OpenCV's encoder scratch only. */
MMM_NODISCARD mmm_status_t mmm_cv_encode_to(const mmm_img_u8_t *img, const char *ext,
                                            int quality, uint8_t *buf, size_t cap,
                                            size_t *out_len);

/* ---- end import --------------------------------------------------------------------- */

#ifdef __cplusplus
}
#endif
#endif
