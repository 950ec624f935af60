/* mmm_img.h - non-owning image views and pixel-format codes.
 * A view never owns its pixels; the shim wraps it without copying. Allocates: never. */
#ifndef MMM_IMG_H
#define MMM_IMG_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* libbot2 bot_core.image_t pixel-format codes (the CAMERA channel), plus mmm's PNG code. */
#define MMM_PIXFMT_GRAY 1497715271
#define MMM_PIXFMT_RGB 859981650
#define MMM_PIXFMT_BGR 861030210
#define MMM_PIXFMT_BGRA 877807426
#define MMM_PIXFMT_MJPEG 1196444237
#define MMM_PIXFMT_BE_GRAY16 357
#define MMM_PIXFMT_PNG 541544016

/** Read-only 8-bit view: `channels` interleaved bytes per pixel, rows `stride` bytes apart. */
typedef struct mmm_img_u8 {
    uint32_t width;    /**< px */
    uint32_t height;   /**< px */
    uint32_t stride;   /**< bytes between row starts, >= width * channels */
    uint32_t channels; /**< 1 (gray) or 3 (BGR/RGB) */
    const uint8_t *data; /**< borrowed */
} mmm_img_u8_t;

/** Writable 8-bit view over caller storage. */
typedef struct mmm_img_u8_mut {
    uint32_t width;    /**< px */
    uint32_t height;   /**< px */
    uint32_t stride;   /**< bytes */
    uint32_t channels; /**< 1 or 3 */
    uint8_t *data;     /**< borrowed */
} mmm_img_u8_mut_t;

/** Bytes per pixel of a raw pixel format; 0 for compressed or unknown formats. */
uint32_t mmm_pixfmt_channels(int32_t pixelformat);

/** Short name of a pixel format ("GRAY", "MJPEG", ...; "unknown" otherwise). */
const char *mmm_pixfmt_name(int32_t pixelformat);

#ifdef __cplusplus
}
#endif
#endif
