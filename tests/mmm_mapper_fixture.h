/* mmm_mapper_fixture.h - synthetic inputs for the mapper tests (test code only: allocates
 * freely). A smooth random texture, crops of it that move by a known shift, and encoders for
 * CAMERA / POSE / BOXES messages and LCM logs. */
#ifndef MMM_MAPPER_FIXTURE_H
#define MMM_MAPPER_FIXTURE_H

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <lcm/eventlog.h>

#include "mmm_test_log.h"
#include "mmm_img.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_pose_t.h"

/* Box mean of radius r over src (w x h), using an integral image. */
static inline void fx_boxmean(const uint8_t *src, uint32_t w, uint32_t h, int r, double *dst)
{
    double *ii = calloc((size_t)(w + 1) * (h + 1), sizeof *ii);
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++)
            ii[(size_t)(y + 1) * (w + 1) + x + 1] = src[(size_t)y * w + x] +
                ii[(size_t)y * (w + 1) + x + 1] + ii[(size_t)(y + 1) * (w + 1) + x] -
                ii[(size_t)y * (w + 1) + x];
    for (int y = 0; y < (int)h; y++)
        for (int x = 0; x < (int)w; x++) {
            int x0 = x - r < 0 ? 0 : x - r, x1 = x + r + 1 > (int)w ? (int)w : x + r + 1;
            int y0 = y - r < 0 ? 0 : y - r, y1 = y + r + 1 > (int)h ? (int)h : y + r + 1;
            double s = ii[(size_t)y1 * (w + 1) + x1] - ii[(size_t)y0 * (w + 1) + x1] -
                       ii[(size_t)y1 * (w + 1) + x0] + ii[(size_t)y0 * (w + 1) + x0];
            dst[(size_t)y * w + x] = s / ((double)(x1 - x0) * (y1 - y0));
        }
    free(ii);
}

/* A w x h gray texture of random blobs at several scales (2, 6, 18 and 54 px; xorshift
 * seeded): corners everywhere and structure at every pyramid level, like a real scene. */
static inline uint8_t *fx_texture(uint32_t w, uint32_t h, uint32_t seed)
{
    size_t n = (size_t)w * h;
    uint8_t *raw = malloc(n), *out = malloc(n);
    double *acc = calloc(n, sizeof *acc), *tmp = malloc(n * sizeof *tmp);
    uint32_t s = seed * 2654435761u + 1u;
    static const int radius[4] = {2, 6, 18, 54};
    static const double gain[4] = {5.0, 9.0, 16.0, 28.0};
    for (int o = 0; o < 4; o++) {
        for (size_t i = 0; i < n; i++) {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            raw[i] = (uint8_t)(s >> 24);
        }
        fx_boxmean(raw, w, h, radius[o], tmp);
        for (size_t i = 0; i < n; i++)
            acc[i] += (tmp[i] - 127.5) * gain[o] / 1.0;
    }
    for (size_t i = 0; i < n; i++) {
        double v = 128.0 + acc[i] * 0.12;
        out[i] = (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
    }
    free(raw);
    free(acc);
    free(tmp);
    return out;
}

/* Copy the w x h window at (x0, y0) of a tw-wide texture into dst (stride w * ch; ch = 1 or
 * 3, colour = the gray value with a tint). */
static inline void fx_crop(const uint8_t *tex, uint32_t tw, uint32_t x0, uint32_t y0, uint32_t w,
                           uint32_t h, uint32_t ch, uint8_t *dst)
{
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            uint8_t v = tex[(size_t)(y0 + y) * tw + x0 + x];
            for (uint32_t c = 0; c < ch; c++)
                dst[((size_t)y * w + x) * ch + c] = (uint8_t)(c == 0 ? v : c == 1 ? v / 2 + 64 : 255 - v);
        }
}

/* Encode a CAMERA message into buf (cap bytes); returns its length or -1. */
static inline int fx_camera(int64_t utime, int32_t w, int32_t h, int32_t stride, int32_t pixfmt,
                            const uint8_t *data, int32_t size, uint8_t *buf, int cap)
{
    mmm_msg_image_t im;
    memset(&im, 0, sizeof im);
    im.utime = utime;
    im.width = w;
    im.height = h;
    im.row_stride = stride;
    im.pixelformat = pixfmt;
    im.size = size;
    im.data = (uint8_t *)data;
    im.nmetadata = 0;
    im.metadata = NULL;
    return mmm_msg_image_t_encode(buf, 0, cap, &im);
}

static inline int fx_pose(int64_t utime, int64_t seq, double s, double x, double y, double yaw,
                          uint8_t *buf, int cap)
{
    mmm_msg_pose_t p = {utime, seq, s, x, y, yaw};
    return mmm_msg_pose_t_encode(buf, 0, cap, &p);
}

/* One box (x, y, w, h) per frame, plus nextra more. */
static inline int fx_boxes(int64_t utime, int64_t seq, const float *xywhs, int n, uint8_t *buf,
                           int cap)
{
    mmm_msg_boxes_t b;
    memset(&b, 0, sizeof b);
    b.utime = utime;
    b.seq = seq;
    b.nboxes = n;
    for (int i = 0; i < n; i++) {
        b.boxes[i].x_px = xywhs[5 * i];
        b.boxes[i].y_px = xywhs[5 * i + 1];
        b.boxes[i].w_px = xywhs[5 * i + 2];
        b.boxes[i].h_px = xywhs[5 * i + 3];
        b.boxes[i].score = xywhs[5 * i + 4];
        b.boxes[i].class_id = i;
    }
    return mmm_msg_boxes_t_encode(buf, 0, cap, &b);
}

/* one event into a crafted log (tests/mmm_test_log.h) */
#define fx_log_write mmm_test_log_event

#endif
