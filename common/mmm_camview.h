/* mmm_camview.h - zero-copy parse of a CAMERA message (libbot2 bot_core.image_t layout).
 *
 * The generated mmm_msg_image_t_decode allocates for data[] and metadata, so the online code
 * parses the wire bytes in place instead: check the fingerprint, read the fixed header,
 * validate every length against the received buffer, and view the pixel bytes where LCM
 * delivered them. Metadata is skipped (validated, never copied). Thread-safety: stateless.
 * Allocates: never. */
#ifndef MMM_CAMVIEW_H
#define MMM_CAMVIEW_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** LCM fingerprint of bot_core.image_t (equal to mmm_msg.image_t's). */
#define MMM_CAMVIEW_FINGERPRINT 0x14739ffe13d5f5f0ull

/** A parsed camera frame; `data` points into the buffer given to mmm_camview_parse. */
typedef struct mmm_camview {
    int64_t utime;       /**< capture time, us since epoch */
    int32_t width;       /**< px */
    int32_t height;      /**< px */
    int32_t row_stride;  /**< bytes (raw formats) */
    int32_t pixelformat; /**< MMM_PIXFMT_* */
    int32_t size;        /**< bytes of data */
    const uint8_t *data; /**< view into the message buffer, valid while it lives */
    int32_t nmetadata;   /**< metadata entries present (skipped) */
} mmm_camview_t;

/** Parse an encoded CAMERA message in place.
 *  @param[in]  buf  encoded message (with its 8-byte fingerprint); borrowed, then viewed
 *  @param[in]  len  bytes in buf
 *  @param[out] out  header and a view of the pixel bytes (valid as long as buf)
 *  @return MMM_OK; MMM_E_DECODE on a foreign fingerprint, a negative or overlong length,
 *          or a buffer that ends early; MMM_E_INVAL on NULL arguments. Raw formats also have
 *          their geometry checked (width, height > 0, stride >= width*channels,
 *          stride*height <= size, no 32-bit overflow). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_camview_parse(const void *buf, size_t len, mmm_camview_t *out);

#ifdef __cplusplus
}
#endif
#endif
