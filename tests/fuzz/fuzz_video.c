/* fuzz_video: the video importer's reader (mmm_av_open + _set_output + _next + _convert +
 * _drain_packets, the FFmpeg shim's demuxer and decoder entry) on arbitrary bytes. It must
 * never crash or leak, and every frame it returns must carry a strictly increasing time.
 * Byte 0 picks the output layout and whether to drain after a few frames; the rest is the
 * file. FFmpeg itself is not instrumented: coverage guides through the shim's own paths. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mmm_av.h"
#include "mmm_fuzz_file.h"

/** Output frame (small: the fuzzer checks control flow, not pixels). */
#define FZ_W 24
#define FZ_H 16
/** Frames decoded per input at most, and the largest coded picture tried. */
#define FZ_MAX_FRAMES 48
#define FZ_MAX_PIXELS (1u << 22)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    mmm_av_backend_verbosity(0); /* FFmpeg's messages off (process-wide, cheap) */
    if (size < 1)
        return 0;
    const mmm_av_pix_t pix[3] = {MMM_AV_PIX_GRAY, MMM_AV_PIX_RGB, MMM_AV_PIX_BGR};
    mmm_av_pix_t p = pix[data[0] % 3];
    uint32_t drain_after = (data[0] >> 2) & 7; /* 0 = decode to the end */
    char path[64];
    int fd = mmm_fuzz_memfile(data + 1, size - 1, path, sizeof path);
    if (fd < 0)
        return 0;
    mmm_av_reader_t *r = NULL;
    mmm_av_info_t info;
    if (mmm_av_open(path, 1, NULL, NULL, &r, &info) == MMM_OK) {
        if ((uint64_t)info.width_px * info.height_px <= FZ_MAX_PIXELS &&
            mmm_av_set_output(r, FZ_W, FZ_H, p) == MMM_OK) {
            static uint8_t px[FZ_W * FZ_H * 3];
            uint32_t ch = p == MMM_AV_PIX_GRAY ? 1 : 3;
            mmm_img_u8_mut_t dst = {FZ_W, FZ_H, FZ_W * ch, ch, px};
            int64_t last = -1;
            for (uint32_t n = 0; n < FZ_MAX_FRAMES; n++) {
                mmm_av_frame_t f;
                if (mmm_av_next(r, &f) != MMM_OK)
                    break;
                if (f.index != n || (n > 0 && f.t_us <= last))
                    abort();
                last = f.t_us;
                if (mmm_av_convert(r, &dst) != MMM_OK)
                    break;
                if (drain_after && n + 1 == drain_after) {
                    uint64_t rest = 0;
                    if (mmm_av_drain_packets(r, &rest) == MMM_OK && mmm_av_next(r, &f) != MMM_E_EOF)
                        abort();
                    break;
                }
            }
            const mmm_av_counts_t *c = mmm_av_counts(r);
            if (c->packets_empty > c->packets || c->packets_discard > c->packets)
                abort();
        }
        mmm_av_close(r);
    }
    close(fd);
    return 0;
}
