/* mmm_loc_fixture.h - synthetic textures and a tiny hand-made segment map with real ORB
 * descriptors, shared by test_vpc and test_localizer. */
#ifndef MMM_LOC_FIXTURE_H
#define MMM_LOC_FIXTURE_H

#include <stdlib.h>
#include <string.h>

#include "mmm_cv_orb.h"
#include "mmm_map.h"
#include "mmm_rng.h"

#define LF_W 320
#define LF_H 240
#define LF_NIMG 5   /* images 0..3 hold class 0..3; image 4 holds none */
#define LF_NCLS 4
#define LF_MAXD 300 /* descriptors per class at most */

/* a random texture: rectangles of random grey on a smooth random background */
static inline void lf_texture(uint8_t *img, uint64_t seed)
{
    mmm_rng_t r;
    mmm_rng_seed(&r, seed);
    double g[LF_H / 16 + 2][LF_W / 16 + 2];
    for (int y = 0; y < LF_H / 16 + 2; y++)
        for (int x = 0; x < LF_W / 16 + 2; x++)
            g[y][x] = 60 + 120 * mmm_rng_unit(&r);
    for (int y = 0; y < LF_H; y++)
        for (int x = 0; x < LF_W; x++) {
            int gx = x / 16, gy = y / 16;
            double fx = (x % 16) / 16.0, fy = (y % 16) / 16.0;
            double v = g[gy][gx] * (1 - fx) * (1 - fy) + g[gy][gx + 1] * fx * (1 - fy) +
                       g[gy + 1][gx] * (1 - fx) * fy + g[gy + 1][gx + 1] * fx * fy;
            img[y * LF_W + x] = (uint8_t)v;
        }
    for (int k = 0; k < 60; k++) {
        int w = 6 + (int)mmm_rng_below(&r, 40), h = 6 + (int)mmm_rng_below(&r, 40);
        int x0 = (int)mmm_rng_below(&r, LF_W - w), y0 = (int)mmm_rng_below(&r, LF_H - h);
        uint8_t c = (uint8_t)mmm_rng_below(&r, 256);
        for (int y = y0; y < y0 + h; y++)
            for (int x = x0; x < x0 + w; x++)
                img[y * LF_W + x] = c;
    }
}

typedef struct lf_map {
    uint8_t img[LF_NIMG][LF_W * LF_H];
    mmm_msg_map_t m;
    int64_t utime[LF_NIMG];
    double s[LF_NIMG], x[LF_NIMG], y[LF_NIMG];
    int32_t nent[LF_NIMG];
    uint32_t codes[LF_NCLS];
    uint8_t packed[4];
    int16_t boxes[LF_NCLS][4];
    int16_t *box_rows[LF_NCLS];
    int32_t cls_nimg[LF_NCLS], cls_ntraj[LF_NCLS], inv[LF_NCLS], cls_ndesc[LF_NCLS];
    uint8_t desc[LF_NCLS * LF_MAXD][32];
    uint8_t *desc_rows[LF_NCLS * LF_MAXD];
} lf_map_t;

/* Build the map in memory (ORB of each class box) and write it to path. Returns 0 on success. */
static inline int lf_make_map(lf_map_t *f, const char *path, double spacing_m)
{
    memset(&f->m, 0, sizeof f->m);
    mmm_cv_orb_t *orb = NULL;
    if (mmm_cv_orb_create(LF_MAXD, 20, &orb) != MMM_OK)
        return -1;
    int32_t nd = 0;
    for (int i = 0; i < LF_NIMG; i++) {
        lf_texture(f->img[i], 1000 + (uint64_t)i);
        f->utime[i] = 1000000 + i * 100000;
        f->s[i] = spacing_m * i;
        f->x[i] = spacing_m * i;
        f->y[i] = 0;
        f->nent[i] = i < LF_NCLS ? 1 : 0;
    }
    for (int c = 0; c < LF_NCLS; c++) {
        f->codes[c] = (uint32_t)c;
        int16_t b[4] = {20, 20, LF_W - 40, LF_H - 40};
        memcpy(f->boxes[c], b, sizeof b);
        f->box_rows[c] = f->boxes[c];
        f->cls_nimg[c] = 1;
        f->cls_ntraj[c] = 10;
        f->inv[c] = c;
        mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, f->img[c]};
        int32_t roi[4] = {b[0], b[1], b[2], b[3]};
        uint32_t n = 0;
        if (mmm_cv_orb_compute(orb, &v, roi, f->desc[nd], NULL, LF_MAXD, &n) != MMM_OK || n < 20) {
            mmm_cv_orb_destroy(orb);
            return -2;
        }
        f->cls_ndesc[c] = (int32_t)n;
        nd += (int32_t)n;
    }
    mmm_cv_orb_destroy(orb);
    for (int d = 0; d < nd; d++)
        f->desc_rows[d] = f->desc[d];
    mmm_map_pack(f->codes, LF_NCLS, 2, f->packed);
    mmm_msg_map_t *m = &f->m;
    m->utime_created = 1;
    m->format_version = MMM_MAP_FORMAT_VERSION;
    static char no_cnn_layer[1] = ""; /* LCM's encoder needs a string (mmm_map_write does not) */
    m->cnn_layer = no_cnn_layer;
    m->image_width_px = LF_W;
    m->image_height_px = LF_H;
    m->route_length_m = spacing_m * (LF_NIMG - 1);
    m->spacing_m = spacing_m;
    m->nimages = LF_NIMG;
    m->image_utime = f->utime;
    m->image_s_m = f->s;
    m->image_x_m = f->x;
    m->image_y_m = f->y;
    m->image_nentries = f->nent;
    m->nclasses = LF_NCLS;
    m->class_bits = 2;
    m->nentries = LF_NCLS;
    m->packed_bytes = (int32_t)mmm_map_packed_bytes(LF_NCLS, 2);
    m->packed_classes = f->packed;
    m->entry_box_px = f->box_rows;
    m->class_nimages = f->cls_nimg;
    m->class_ntrajectories = f->cls_ntraj;
    m->ninv = LF_NCLS;
    m->inv_images = f->inv;
    m->class_ndesc = f->cls_ndesc;
    m->ndesc = nd;
    m->desc = f->desc_rows;
    m->proto_dim = 0;
    m->nproto = 0;
    char err[512];
    return mmm_map_write(path, m, err, sizeof err) == MMM_OK ? 0 : -3;
}

#endif
