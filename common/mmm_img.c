#include "mmm_img.h"

uint32_t mmm_pixfmt_channels(int32_t pixelformat)
{
    switch (pixelformat) {
    case MMM_PIXFMT_GRAY: return 1;
    case MMM_PIXFMT_RGB:
    case MMM_PIXFMT_BGR: return 3;
    case MMM_PIXFMT_BGRA: return 4;
    default: return 0;
    }
}

const char *mmm_pixfmt_name(int32_t pixelformat)
{
    switch (pixelformat) {
    case MMM_PIXFMT_GRAY: return "GRAY";
    case MMM_PIXFMT_RGB: return "RGB";
    case MMM_PIXFMT_BGR: return "BGR";
    case MMM_PIXFMT_BGRA: return "BGRA";
    case MMM_PIXFMT_MJPEG: return "MJPEG";
    case MMM_PIXFMT_BE_GRAY16: return "BE_GRAY16";
    case MMM_PIXFMT_PNG: return "PNG";
    default: return "unknown";
    }
}
