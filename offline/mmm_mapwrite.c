#include "mmm_mapwrite.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>

#include <lcm/eventlog.h>

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"
#include "mmm_map.h"

#define MW_CAMERA_CHANNEL_DEFAULT "CAMERA"
#define MW_EVENT_HEADER_BYTES 28
#define MW_BG_SCAN 2048u    /* keypoints of one map image scanned for background */
#define MW_BG_PER_IMAGE 16u /* least background descriptors taken from a sampled image */

typedef struct mw_desc {
    uint8_t *d;     /* n * 32 */
    int32_t *img;   /* n: map image of each descriptor */
    uint32_t n, cap;
} mw_desc_t;

struct mmm_mapwrite {
    const mmm_bgraph_t *g;
    const mmm_segments_t *s;
    mmm_mapwrite_config_t cfg;
    mmm_cv_orbpre_t *orb;
    uint32_t *frame_entry; /* [n_frames+1] offsets into s->entries */
    mw_desc_t *desc;       /* [C] */
    uint32_t *class_train; /* [C] training boxes of each class */
    uint32_t *class_done;  /* [C] training boxes already described */
    uint8_t *tmp;          /* orb_per_box * 32 */
    int finished;
    mmm_msg_map_t m;
    /* storage behind m */
    int16_t *box_store;
    int16_t **box_rows;
    uint8_t *desc_store;
    uint8_t **desc_rows;
    int32_t *desc_img;
    uint32_t *codes;
    /* background: sampled every bg_stride frames, bg_per_image a frame, bg_n of bg_desc */
    uint32_t bg_stride, bg_per_image, bg_n;
    uint8_t *bg;           /* bg_desc * 32 */
    uint8_t **bg_rows;
    uint8_t *bg_scan;      /* MW_BG_SCAN * 32 */
    float *bg_xy;          /* MW_BG_SCAN * 2 */
    uint32_t *bg_pick;     /* MW_BG_SCAN */
    mmm_mapwrite_stats_t st;
};

void mmm_mapwrite_config_default(mmm_mapwrite_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->orb_per_class = MMM_MAPWRITE_ORB_PER_CLASS_DEFAULT;
    c->orb_per_box = MMM_MAPWRITE_ORB_PER_BOX_DEFAULT;
    c->orb_box_scale = 1.0;
    c->orb_features = MMM_MAPWRITE_ORB_FEATURES_DEFAULT;
    c->orb_fast_threshold = MMM_MAPWRITE_ORB_FAST_DEFAULT;
    c->orb_pre = MMM_CV_ORBPRE_NONE;
    c->orb_clahe_clip = 2.0;
    c->orb_clahe_tiles = 8;
    c->orb_gamma = 1.0;
    c->orb_grid_width = 0;
    c->orb_grid_step = 4;
    c->camera_tol_us = MMM_MAPWRITE_CAMERA_TOL_US_DEFAULT;
    c->bg_margin = 1.5;
    c->bg_min_hamming = 24;
    c->spacing_m = MMM_MAPWRITE_SPACING_M_DEFAULT;
}

void mmm_mapwrite_destroy(mmm_mapwrite_t *w)
{
    if (!w)
        return;
    if (w->desc)
        for (uint32_t c = 0; c < w->s->n_classes; c++) {
            free(w->desc[c].d);
            free(w->desc[c].img);
        }
    free(w->desc);
    mmm_cv_orbpre_destroy(w->orb);
    free(w->frame_entry);
    free(w->class_train);
    free(w->class_done);
    free(w->tmp);
    free(w->m.image_utime);
    free(w->m.image_s_m);
    free(w->m.image_x_m);
    free(w->m.image_y_m);
    free(w->m.image_nentries);
    free(w->m.packed_classes);
    free(w->m.class_nimages);
    free(w->m.class_ntrajectories);
    free(w->m.inv_images);
    free(w->m.class_ndesc);
    free(w->box_store);
    free(w->box_rows);
    free(w->desc_store);
    free(w->desc_img);
    free(w->desc_rows);
    free(w->codes);
    free(w->bg);
    free(w->bg_rows);
    free(w->bg_scan);
    free(w->bg_xy);
    free(w->bg_pick);
    free(w);
}

mmm_status_t mmm_mapwrite_create(const mmm_bgraph_t *g, const mmm_segments_t *s,
                                 const mmm_mapwrite_config_t *cfg, mmm_mapwrite_t **out)
{
    if (!g || !s || !cfg || !out || cfg->orb_per_class == 0 || cfg->orb_per_box == 0 ||
        !(cfg->orb_box_scale >= 1.0 && cfg->orb_box_scale <= 8.0) ||
        cfg->orb_features == 0 || !(cfg->spacing_m > 0) || cfg->camera_tol_us < 0 ||
        !(cfg->bg_margin >= 1.0 && cfg->bg_margin <= 8.0) || cfg->bg_desc > (1u << 24) ||
        s->n_entries > INT32_MAX / 2 || g->n_frames > INT32_MAX / 2)
        return MMM_E_INVAL;
    *out = NULL;
    mmm_mapwrite_t *w = calloc(1, sizeof *w);
    if (!w)
        return MMM_E_NOMEM;
    w->g = g;
    w->s = s;
    w->cfg = *cfg;
    uint32_t C = s->n_classes;
    w->frame_entry = calloc((size_t)g->n_frames + 1, sizeof *w->frame_entry);
    w->desc = calloc((size_t)C + 1, sizeof *w->desc);
    w->class_train = calloc((size_t)C + 1, sizeof *w->class_train);
    w->class_done = calloc((size_t)C + 1, sizeof *w->class_done);
    w->tmp = malloc((size_t)cfg->orb_per_box * MMM_MAP_DESC_BYTES);
    if (!w->frame_entry || !w->desc || !w->class_train || !w->class_done || !w->tmp) {
        mmm_mapwrite_destroy(w);
        return MMM_E_NOMEM;
    }
    if (cfg->bg_desc > 0 && g->n_frames > 0) {
        uint32_t per = (cfg->bg_desc + g->n_frames - 1) / g->n_frames;
        w->bg_per_image = per < MW_BG_PER_IMAGE ? MW_BG_PER_IMAGE : per;
        uint64_t stride = (uint64_t)g->n_frames * w->bg_per_image / cfg->bg_desc;
        w->bg_stride = stride < 1 ? 1u : (uint32_t)stride;
        w->bg = malloc((size_t)cfg->bg_desc * MMM_MAP_DESC_BYTES);
        w->bg_rows = malloc((size_t)cfg->bg_desc * sizeof *w->bg_rows);
        w->bg_scan = malloc((size_t)MW_BG_SCAN * MMM_MAP_DESC_BYTES);
        w->bg_xy = malloc((size_t)MW_BG_SCAN * 2 * sizeof *w->bg_xy);
        w->bg_pick = malloc((size_t)MW_BG_SCAN * sizeof *w->bg_pick);
        if (!w->bg || !w->bg_rows || !w->bg_scan || !w->bg_xy || !w->bg_pick) {
            mmm_mapwrite_destroy(w);
            return MMM_E_NOMEM;
        }
    }
    for (uint32_t k = 0; k < s->n_entries; k++) {
        const mmm_seg_entry_t *e = &s->entries[k];
        if (e->frame >= g->n_frames || e->cls >= C) {
            mmm_mapwrite_destroy(w);
            return MMM_E_INVAL;
        }
        w->frame_entry[e->frame + 1]++;
        if (e->train)
            w->class_train[e->cls]++;
    }
    for (uint32_t f = 0; f < g->n_frames; f++)
        w->frame_entry[f + 1] += w->frame_entry[f];
    mmm_cv_orbpre_params_t op =
        mmm_cv_orbpre_params_make(cfg->orb_features, cfg->orb_fast_threshold, cfg->orb_pre,
                                  cfg->orb_clahe_clip, cfg->orb_clahe_tiles, cfg->orb_gamma,
                                  cfg->orb_grid_width, cfg->orb_grid_step);
    mmm_status_t st = mmm_cv_orbpre_create(&op, &w->orb);
    if (st != MMM_OK) {
        mmm_mapwrite_destroy(w);
        return st;
    }
    *out = w;
    return MMM_OK;
}

int mmm_mapwrite_wants(const mmm_mapwrite_t *w, uint32_t frame)
{
    if (!w || frame >= w->g->n_frames)
        return 0;
    if (w->bg_stride && frame % w->bg_stride == 0 && w->bg_n < w->cfg.bg_desc)
        return 1;
    for (uint32_t k = w->frame_entry[frame]; k < w->frame_entry[frame + 1]; k++) {
        const mmm_seg_entry_t *e = &w->s->entries[k];
        if (e->train && w->desc[e->cls].n < w->cfg.orb_per_class)
            return 1;
    }
    return 0;
}

/* Background of map image `frame`: its ORB keypoints outside every class box of the frame
 * (grown by bg_margin about the centre), bg_per_image of them evenly by keypoint order. */
static mmm_status_t mw_background(mmm_mapwrite_t *w, uint32_t frame, const mmm_img_u8_t *img)
{
    int32_t roi[4] = {0, 0, (int32_t)img->width, (int32_t)img->height};
    uint32_t got = 0;
    mmm_status_t st = mmm_cv_orbpre_compute(w->orb, img, roi, w->bg_scan, w->bg_xy, MW_BG_SCAN,
                                            &got);
    if (st != MMM_OK)
        return st;
    const float g = (float)w->cfg.bg_margin;
    uint32_t ok = 0;
    for (uint32_t j = 0; j < got; j++) {
        const float x = w->bg_xy[2 * j], y = w->bg_xy[2 * j + 1];
        int inside = 0;
        for (uint32_t k = w->frame_entry[frame]; k < w->frame_entry[frame + 1] && !inside; k++) {
            const mmm_seg_entry_t *e = &w->s->entries[k];
            const float cx = e->x_px + 0.5f * e->w_px, cy = e->y_px + 0.5f * e->h_px;
            inside = fabsf(x - cx) <= 0.5f * g * e->w_px && fabsf(y - cy) <= 0.5f * g * e->h_px;
        }
        if (!inside)
            w->bg_pick[ok++] = j;
    }
    uint32_t want = w->bg_per_image, room = w->cfg.bg_desc - w->bg_n;
    if (want > room)
        want = room;
    if (want > ok)
        want = ok;
    for (uint32_t i = 0; i < want; i++) {
        const uint32_t j = w->bg_pick[(uint32_t)(((uint64_t)i * ok) / want)];
        memcpy(w->bg + (size_t)w->bg_n++ * MMM_MAP_DESC_BYTES,
               w->bg_scan + (size_t)j * MMM_MAP_DESC_BYTES, MMM_MAP_DESC_BYTES);
    }
    w->st.bg_sampled += want;
    return MMM_OK;
}

mmm_status_t mmm_mapwrite_add_image(mmm_mapwrite_t *w, uint32_t frame, const mmm_img_u8_t *img)
{
    if (!w || !img || frame >= w->g->n_frames || w->finished)
        return MMM_E_INVAL;
    w->st.images_decoded++;
    if (w->bg_stride && frame % w->bg_stride == 0 && w->bg_n < w->cfg.bg_desc) {
        mmm_status_t st = mw_background(w, frame, img);
        if (st != MMM_OK)
            return st;
    }
    for (uint32_t k = w->frame_entry[frame]; k < w->frame_entry[frame + 1]; k++) {
        const mmm_seg_entry_t *e = &w->s->entries[k];
        if (!e->train)
            continue;
        mw_desc_t *D = &w->desc[e->cls];
        if (D->n >= w->cfg.orb_per_class)
            continue;
        /* Spread the class's budget over its training boxes. */
        uint32_t left_boxes = w->class_train[e->cls] - w->class_done[e->cls];
        w->class_done[e->cls]++;
        uint32_t room = w->cfg.orb_per_class - D->n;
        uint32_t cap = left_boxes ? (room + left_boxes - 1) / left_boxes : room;
        if (cap < 16)
            cap = 16;
        if (cap > room)
            cap = room;
        if (cap > w->cfg.orb_per_box)
            cap = w->cfg.orb_per_box;
        const float bs = (float)w->cfg.orb_box_scale, bw = e->w_px * bs, bh = e->h_px * bs;
        const float bx = e->x_px - 0.5f * (bw - e->w_px), by = e->y_px - 0.5f * (bh - e->h_px);
        int32_t roi[4] = {(int32_t)floorf(bx), (int32_t)floorf(by), (int32_t)ceilf(bw) + 1,
                          (int32_t)ceilf(bh) + 1};
        if (roi[0] < 0) { /* clip to the image (the shim clips too; keep the rect valid) */
            roi[2] += roi[0];
            roi[0] = 0;
        }
        if (roi[1] < 0) {
            roi[3] += roi[1];
            roi[1] = 0;
        }
        uint32_t got = 0;
        mmm_status_t st = mmm_cv_orbpre_compute(w->orb, img, roi, w->tmp, NULL, cap, &got);
        if (st != MMM_OK)
            return st;
        if (got == 0)
            continue;
        if (D->n + got > D->cap) {
            uint32_t nc = D->cap ? D->cap : 64;
            while (nc < D->n + got)
                nc *= 2;
            uint8_t *p = realloc(D->d, (size_t)nc * MMM_MAP_DESC_BYTES);
            if (!p)
                return MMM_E_NOMEM;
            D->d = p;
            int32_t *q = realloc(D->img, (size_t)nc * sizeof *D->img);
            if (!q)
                return MMM_E_NOMEM;
            D->img = q;
            D->cap = nc;
        }
        memcpy(D->d + (size_t)D->n * MMM_MAP_DESC_BYTES, w->tmp, (size_t)got * MMM_MAP_DESC_BYTES);
        for (uint32_t j = 0; j < got; j++)
            D->img[D->n + j] = (int32_t)frame;
        D->n += got;
        w->st.boxes_described++;
    }
    return MMM_OK;
}

static int16_t clamp16(double v)
{
    if (!(v > -32768.0))
        return -32768;
    if (v > 32767.0)
        return 32767;
    return (int16_t)lround(v);
}

mmm_status_t mmm_mapwrite_finish(mmm_mapwrite_t *w, const mmm_msg_map_t **out_map)
{
    if (!w || !out_map)
        return MMM_E_INVAL;
    const mmm_bgraph_t *g = w->g;
    const mmm_segments_t *s = w->s;
    uint32_t n = g->n_frames, C = s->n_classes, ne = s->n_entries;
    mmm_msg_map_t *m = &w->m;
    if (w->finished) {
        *out_map = m;
        return MMM_OK;
    }
    struct timeval tv;
    gettimeofday(&tv, NULL);
    m->utime_created = (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
    m->format_version = MMM_MAP_FORMAT_VERSION;
    m->orb_pre_mode = w->cfg.orb_pre;
    m->orb_clahe_clip = w->cfg.orb_clahe_clip;
    m->orb_clahe_tiles = (int32_t)w->cfg.orb_clahe_tiles;
    m->orb_gamma = w->cfg.orb_gamma;
    m->orb_grid_width_px = (int32_t)w->cfg.orb_grid_width;
    m->orb_grid_step_px = (int32_t)w->cfg.orb_grid_step;
    int32_t wmax = 0, hmax = 0;
    int all_pose = n > 0;
    for (uint32_t f = 0; f < n; f++) {
        if (g->frames[f].width_px > wmax)
            wmax = g->frames[f].width_px;
        if (g->frames[f].height_px > hmax)
            hmax = g->frames[f].height_px;
        if (!g->frames[f].pose_valid)
            all_pose = 0;
    }
    m->image_width_px = wmax;
    m->image_height_px = hmax;
    m->spacing_m = w->cfg.spacing_m;
    m->nimages = (int32_t)n;
    size_t nn = n ? n : 1, cc = C ? C : 1, ee = ne ? ne : 1;
    m->image_utime = malloc(nn * sizeof *m->image_utime);
    m->image_s_m = malloc(nn * sizeof *m->image_s_m);
    m->image_x_m = malloc(nn * sizeof *m->image_x_m);
    m->image_y_m = malloc(nn * sizeof *m->image_y_m);
    m->image_nentries = calloc(nn, sizeof *m->image_nentries);
    m->class_nimages = calloc(cc, sizeof *m->class_nimages);
    m->class_ntrajectories = calloc(cc, sizeof *m->class_ntrajectories);
    m->class_ndesc = calloc(cc, sizeof *m->class_ndesc);
    m->inv_images = malloc(ee * sizeof *m->inv_images);
    w->codes = malloc(ee * sizeof *w->codes);
    w->box_store = malloc(ee * 4 * sizeof *w->box_store);
    w->box_rows = malloc(ee * sizeof *w->box_rows);
    if (!m->image_utime || !m->image_s_m || !m->image_x_m || !m->image_y_m ||
        !m->image_nentries || !m->class_nimages || !m->class_ntrajectories || !m->class_ndesc ||
        !m->inv_images || !w->codes || !w->box_store || !w->box_rows)
        return MMM_E_NOMEM;
    double smin = 0, smax = 0;
    for (uint32_t f = 0; f < n; f++) {
        const mmm_bgraph_frame_t *fr = &g->frames[f];
        m->image_utime[f] = fr->utime;
        if (all_pose) {
            m->image_s_m[f] = fr->s_m;
            m->image_x_m[f] = fr->x_m;
            m->image_y_m[f] = fr->y_m;
        } else {
            m->image_s_m[f] = (double)f * w->cfg.spacing_m;
            m->image_x_m[f] = fr->pose_valid ? fr->x_m : 0.0;
            m->image_y_m[f] = fr->pose_valid ? fr->y_m : 0.0;
        }
        if (f == 0 || m->image_s_m[f] < smin)
            smin = m->image_s_m[f];
        if (f == 0 || m->image_s_m[f] > smax)
            smax = m->image_s_m[f];
        m->image_nentries[f] = (int32_t)(w->frame_entry[f + 1] - w->frame_entry[f]);
    }
    m->route_length_m = smax - smin;
    m->nclasses = (int32_t)C;
    m->class_bits = (int32_t)mmm_map_class_bits(C);
    m->nentries = (int32_t)ne;
    for (uint32_t k = 0; k < ne; k++) {
        const mmm_seg_entry_t *e = &s->entries[k];
        w->codes[k] = e->cls;
        int16_t *b = w->box_store + (size_t)k * 4;
        b[0] = clamp16(floor(e->x_px));
        b[1] = clamp16(floor(e->y_px));
        b[2] = clamp16(ceil(e->x_px + e->w_px) - floor(e->x_px));
        b[3] = clamp16(ceil(e->y_px + e->h_px) - floor(e->y_px));
        w->box_rows[k] = b;
        m->class_nimages[e->cls]++;
        if (e->train)
            w->st.train_boxes++;
    }
    m->entry_box_px = w->box_rows;
    m->packed_bytes = (int32_t)mmm_map_packed_bytes(ne, (uint32_t)m->class_bits);
    m->packed_classes = calloc((size_t)m->packed_bytes + 1, 1);
    if (!m->packed_classes)
        return MMM_E_NOMEM;
    mmm_map_pack(w->codes, ne, (uint32_t)m->class_bits, m->packed_classes);
    /* Inverted file: entries are by frame, so each class's images come out ascending. */
    uint32_t *pos = calloc(cc + 1, sizeof *pos);
    if (!pos)
        return MMM_E_NOMEM;
    for (uint32_t c = 0; c < C; c++)
        pos[c + 1] = pos[c] + (uint32_t)m->class_nimages[c];
    for (uint32_t k = 0; k < ne; k++)
        m->inv_images[pos[s->entries[k].cls]++] = (int32_t)s->entries[k].frame;
    free(pos);
    m->ninv = (int32_t)ne;
    uint32_t nd = 0;
    for (uint32_t c = 0; c < C; c++) {
        m->class_ntrajectories[c] = (int32_t)s->classes[c].n_traj;
        m->class_ndesc[c] = (int32_t)w->desc[c].n;
        nd += w->desc[c].n;
        if (w->desc[c].n == 0)
            w->st.classes_without_desc++;
    }
    m->ndesc = (int32_t)nd;
    w->desc_store = malloc(((size_t)nd + 1) * MMM_MAP_DESC_BYTES);
    w->desc_rows = malloc(((size_t)nd + 1) * sizeof *w->desc_rows);
    w->desc_img = malloc(((size_t)nd + 1) * sizeof *w->desc_img);
    if (!w->desc_store || !w->desc_rows || !w->desc_img)
        return MMM_E_NOMEM;
    uint32_t at = 0;
    for (uint32_t c = 0; c < C; c++) {
        memcpy(w->desc_store + (size_t)at * MMM_MAP_DESC_BYTES, w->desc[c].d ? w->desc[c].d : w->desc_store,
               (size_t)w->desc[c].n * MMM_MAP_DESC_BYTES);
        for (uint32_t j = 0; j < w->desc[c].n; j++)
            w->desc_img[at + j] = w->desc[c].img[j];
        at += w->desc[c].n;
    }
    m->ndesc_image = (int32_t)nd;
    m->desc_image = w->desc_img;
    for (uint32_t k = 0; k < nd; k++)
        w->desc_rows[k] = w->desc_store + (size_t)k * MMM_MAP_DESC_BYTES;
    m->desc = w->desc_rows;
    m->proto_dim = 0;
    m->nproto = 0;
    m->proto_class = NULL;
    m->proto = NULL;
    /* background: drop what lies near a class descriptor (the same feature seen outside the
     * class's boxes), keep the rest in sampling order */
    uint32_t nbg = 0;
    for (uint32_t b = 0; b < w->bg_n; b++) {
        const uint8_t *bd = w->bg + (size_t)b * MMM_MAP_DESC_BYTES;
        uint32_t near = UINT32_MAX;
        for (uint32_t k = 0; k < nd && near >= w->cfg.bg_min_hamming; k++) {
            uint32_t h = mmm_map_desc_hamming(bd, w->desc_store + (size_t)k * MMM_MAP_DESC_BYTES);
            if (h < near)
                near = h;
        }
        if (near < w->cfg.bg_min_hamming) {
            w->st.bg_dropped++;
            continue;
        }
        if (nbg != b)
            memmove(w->bg + (size_t)nbg * MMM_MAP_DESC_BYTES, bd, MMM_MAP_DESC_BYTES);
        w->bg_rows[nbg] = w->bg + (size_t)nbg * MMM_MAP_DESC_BYTES;
        nbg++;
    }
    m->nbg_desc = (int32_t)nbg;
    m->bg_desc = nbg ? w->bg_rows : NULL;
    w->st.nbg_desc = nbg;
    char err[256];
    if (mmm_map_check(m, err, sizeof err) != MMM_OK) {
        mmm_logf(w->cfg.log, w->cfg.log_user, MMM_LOG_ERROR, "map inconsistent: %s", err);
        return MMM_E_DECODE;
    }
    w->finished = 1;
    mmm_mapwrite_stats_t *S = &w->st;
    S->images = n;
    S->ndesc = nd;
    S->orb_pre = w->cfg.orb_pre;
    S->orb_grid_width = w->cfg.orb_grid_width;
    S->orb_grid_step = w->cfg.orb_grid_step;
    S->file_bytes = mmm_map_file_bytes(m);
    /* per image: utime, s, x, y (8 each), nentries (4), a box (8) and a code per entry */
    double img_part = (double)n * (8 * 4 + 4) + (double)ne * 8 + (double)m->packed_bytes;
    double cls_part = (double)C * 4 * 3 + (double)ne * 4 + (double)nd * MMM_MAP_DESC_BYTES +
                      (double)nbg * MMM_MAP_DESC_BYTES;
    S->bytes_per_image = n ? img_part / n : 0.0;
    S->bytes_per_class = C ? cls_part / C : 0.0;
    S->index_bits_per_entry = m->class_bits;
    *out_map = m;
    return MMM_OK;
}

mmm_status_t mmm_mapwrite_write(const mmm_mapwrite_t *w, const char *path, char *err,
                                size_t errlen)
{
    if (!w || !path || !w->finished)
        return MMM_E_INVAL;
    return mmm_map_write(path, &w->m, err, errlen);
}

const mmm_mapwrite_stats_t *mmm_mapwrite_stats(const mmm_mapwrite_t *w)
{
    return &w->st;
}

/* ---- camera pass --------------------------------------------------------------------- */

typedef struct mw_key {
    int64_t utime;
    uint32_t frame;
} mw_key_t;

static int cmp_key(const void *a, const void *b)
{
    const mw_key_t *p = a, *q = b;
    if (p->utime != q->utime)
        return p->utime < q->utime ? -1 : 1;
    return p->frame < q->frame ? -1 : p->frame > q->frame;
}

/* Map image with the nearest utime within tol; -1 if none. */
static int64_t find_frame(const mw_key_t *k, uint32_t n, int64_t utime, int64_t tol)
{
    uint32_t lo = 0, hi = n;
    while (lo < hi) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (k[mid].utime < utime)
            lo = mid + 1;
        else
            hi = mid;
    }
    int64_t best = -1, bd = tol + 1;
    if (lo < n && k[lo].utime - utime < bd) {
        best = k[lo].frame;
        bd = k[lo].utime - utime;
    }
    if (lo > 0 && utime - k[lo - 1].utime < bd)
        best = k[lo - 1].frame;
    return best;
}

mmm_status_t mmm_mapwrite_camera_pass(const char *path, const char *channel,
                                      const mmm_bgraph_t *g, int64_t tol_us,
                                      int (*want)(void *user, uint32_t frame), mmm_campass_fn fn,
                                      void *user, mmm_log_fn log, void *log_user,
                                      mmm_campass_stats_t *stats)
{
    if (!path || !g || !fn || tol_us < 0)
        return MMM_E_INVAL;
    if (!channel)
        channel = MW_CAMERA_CHANNEL_DEFAULT;
    mmm_campass_stats_t S;
    memset(&S, 0, sizeof S);
    mw_key_t *keys = malloc(((size_t)g->n_frames + 1) * sizeof *keys);
    if (!keys)
        return MMM_E_NOMEM;
    for (uint32_t f = 0; f < g->n_frames; f++) {
        keys[f].utime = g->frames[f].utime;
        keys[f].frame = f;
    }
    qsort(keys, g->n_frames, sizeof *keys, cmp_key);
    FILE *probe = fopen(path, "rb");
    int64_t file_bytes = -1;
    if (probe) {
        if (fseek(probe, 0, SEEK_END) == 0)
            file_bytes = ftell(probe);
        fclose(probe);
    }
    lcm_eventlog_t *ev = probe ? lcm_eventlog_create(path, "r") : NULL;
    if (!ev) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open camera log (offset 0)", path);
        free(keys);
        return MMM_E_IO;
    }
    uint8_t *buf = NULL, *conv = NULL;
    size_t buf_cap = 0, conv_cap = 0;
    mmm_status_t st = MMM_OK;
    int at_eof = 0;
    for (;;) {
        lcm_eventlog_event_t *e = lcm_eventlog_read_next_event(ev);
        if (!e) {
            at_eof = 1;
            break;
        }
        long p = ftell(ev->f);
        int64_t end = p >= 0 ? p : S.end_offset;
        int64_t start = end - MW_EVENT_HEADER_BYTES - e->channellen - e->datalen;
        S.end_offset = end;
        S.events++;
        if (!e->channel || strcmp(e->channel, channel) != 0) {
            lcm_eventlog_free_event(e);
            continue;
        }
        S.camera_events++;
        mmm_camview_t cv;
        if (mmm_camview_parse(e->data, (size_t)e->datalen, &cv) != MMM_OK) {
            if (S.bad++ < 5)
                mmm_logf(log, log_user, MMM_LOG_WARN,
                         "%s: camera event at offset %lld does not parse (skipped)", path,
                         (long long)start);
            lcm_eventlog_free_event(e);
            continue;
        }
        int64_t f = find_frame(keys, g->n_frames, cv.utime, tol_us);
        if (f < 0) {
            S.unmatched++;
            lcm_eventlog_free_event(e);
            continue;
        }
        if (want && !want(user, (uint32_t)f)) {
            S.matched++;
            lcm_eventlog_free_event(e);
            continue;
        }
        mmm_img_u8_mut_t img = {0, 0, 0, 3, NULL};
        mmm_status_t ds = MMM_OK;
        if (cv.pixelformat == MMM_PIXFMT_MJPEG || cv.pixelformat == MMM_PIXFMT_PNG) {
            uint32_t w = 0, h = 0;
            ds = mmm_cv_probe(cv.data, (size_t)cv.size, &w, &h);
            if (ds == MMM_OK) {
                size_t need = (size_t)w * h * 3;
                if (need > buf_cap) {
                    uint8_t *q = realloc(buf, need);
                    if (!q) {
                        st = MMM_E_NOMEM;
                        lcm_eventlog_free_event(e);
                        break;
                    }
                    buf = q;
                    buf_cap = need;
                }
                img.data = buf;
                img.stride = w * 3;
                ds = mmm_cv_decode(cv.data, (size_t)cv.size, &img, buf_cap);
            }
        } else if (mmm_pixfmt_channels(cv.pixelformat) > 0 && cv.width > 0 && cv.height > 0) {
            size_t need = (size_t)cv.width * cv.height * 3;
            if (need > conv_cap) {
                uint8_t *q = realloc(conv, need);
                if (!q) {
                    st = MMM_E_NOMEM;
                    lcm_eventlog_free_event(e);
                    break;
                }
                conv = q;
                conv_cap = need;
            }
            mmm_img_u8_t src = {(uint32_t)cv.width, (uint32_t)cv.height, (uint32_t)cv.row_stride,
                                mmm_pixfmt_channels(cv.pixelformat), cv.data};
            img.width = (uint32_t)cv.width;
            img.height = (uint32_t)cv.height;
            img.stride = (uint32_t)cv.width * 3;
            img.data = conv;
            ds = mmm_cv_convert(&src, cv.pixelformat, &img);
        } else {
            ds = MMM_E_DECODE;
        }
        if (ds != MMM_OK) {
            if (S.bad++ < 5)
                mmm_logf(log, log_user, MMM_LOG_WARN,
                         "%s: camera frame at offset %lld does not decode (%s; skipped)", path,
                         (long long)start, mmm_status_str(ds));
            lcm_eventlog_free_event(e);
            continue;
        }
        S.matched++;
        mmm_img_u8_t view = {img.width, img.height, img.stride, 3, img.data};
        int stop = fn(user, (uint32_t)f, &view);
        lcm_eventlog_free_event(e);
        if (stop)
            break;
    }
    if (at_eof && file_bytes >= 0 && S.end_offset < file_bytes) {
        S.truncated = 1;
        mmm_logf(log, log_user, MMM_LOG_WARN,
                 "%s: camera log cut at offset %lld (%lld trailing bytes ignored)", path,
                 (long long)S.end_offset, (long long)(file_bytes - S.end_offset));
    }
    lcm_eventlog_destroy(ev);
    free(buf);
    free(conv);
    free(keys);
    if (stats)
        *stats = S;
    return st;
}
