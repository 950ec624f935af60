/* fuzz_camview: the zero-copy CAMERA parser must never read outside the buffer and must only
 * accept geometry that fits the data it carries. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_camview.h"
#include "mmm_img.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* copy into an exact-size heap block so ASan catches any over-read */
    uint8_t *buf = malloc(size ? size : 1);
    if (!buf)
        return 0;
    memcpy(buf, data, size);
    /* half the inputs get the right fingerprint, so the fuzzer explores past it */
    if (size >= 8 && (buf[0] & 1)) {
        uint64_t fp = MMM_CAMVIEW_FINGERPRINT;
        for (int i = 7; i >= 0; i--, fp >>= 8)
            buf[i] = (uint8_t)fp;
    }
    mmm_camview_t v;
    if (mmm_camview_parse(buf, size, &v) == MMM_OK) {
        if (v.size < 0 || v.data < buf || v.data + v.size > buf + size)
            abort();
        uint32_t ch = mmm_pixfmt_channels(v.pixelformat);
        if (ch) {
            volatile uint8_t sink = 0;
            /* touch the last pixel byte of the last row: must be inside the data */
            sink ^= v.data[(size_t)v.row_stride * (size_t)(v.height - 1) + (size_t)v.width * ch - 1];
            (void)sink;
        }
    }
    free(buf);
    return 0;
}
