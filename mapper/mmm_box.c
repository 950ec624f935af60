#include "mmm_box.h"

#include <assert.h>
#include <math.h>
#include <string.h>

#include "mmm_arena.h"

/* |a - b| of two utimes without overflow (saturates at INT64_MAX) */
static int64_t utime_dist(int64_t a, int64_t b)
{
    uint64_t d = a > b ? (uint64_t)a - (uint64_t)b : (uint64_t)b - (uint64_t)a;
    return d > (uint64_t)INT64_MAX ? INT64_MAX : (int64_t)d;
}

/* x < y - tol (tol >= 0), without overflow for any utimes */
static int utime_older(int64_t x, int64_t y, int64_t tol)
{
    return x < y && utime_dist(x, y) > tol;
}

void mmm_box_config_default(mmm_box_config_t *cfg)
{
    assert(cfg);
    memset(cfg, 0, sizeof *cfg);
    cfg->kind = MMM_BOX_YOLO;
    cfg->input_px = 256;
    cfg->keep_aspect = 1;
    cfg->obj_thresh = 0.01f;
    cfg->nms_iou = 0.45f;
    cfg->every_k = 1;
    cfg->max_candidates = 4096;
    cfg->max_boxes = MMM_BOX_MAX_PER_FRAME;
    cfg->ring_len = 16;
    cfg->match_tol_us = 0;
}

static int is_pow2(uint32_t v)
{
    return v && (v & (v - 1)) == 0;
}

static int box_config_ok(const mmm_box_config_t *c)
{
    if (!c || c->max_boxes == 0 || c->max_boxes > MMM_BOX_MAX_PER_FRAME)
        return 0;
    switch (c->kind) {
    case MMM_BOX_NONE:
        return 1;
    case MMM_BOX_YOLO:
        return c->cfg_path && c->weights_path && c->input_px >= 32 && c->input_px <= 4096 &&
               c->input_px % 32 == 0 && c->obj_thresh >= 0.0f && c->obj_thresh <= 1.0f &&
               c->nms_iou > 0.0f && c->nms_iou <= 1.0f && c->every_k >= 1 &&
               c->max_candidates >= 1 && c->keep_aspect <= 1;
    case MMM_BOX_LCM:
        return is_pow2(c->ring_len) && c->ring_len <= 4096 && c->match_tol_us >= 0;
    }
    return 0;
}

size_t mmm_box_mem_size(const mmm_box_config_t *cfg)
{
    if (!box_config_ok(cfg))
        return 0;
    size_t n = mmm_arena_need(cfg->max_boxes * sizeof(mmm_cv_det_t));
    if (cfg->kind == MMM_BOX_LCM)
        n += mmm_arena_need(cfg->ring_len * sizeof(mmm_box_entry_t));
    return n;
}

mmm_status_t mmm_box_init(mmm_box_t *b, const mmm_box_config_t *cfg, void *mem, size_t len)
{
    if (!b || !box_config_ok(cfg) || !mem)
        return MMM_E_INVAL;
    if (len < mmm_box_mem_size(cfg))
        return MMM_E_NOMEM;
    memset(b, 0, sizeof *b);
    b->cfg = *cfg;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    b->cvdet = mmm_arena_alloc(&a, cfg->max_boxes * sizeof(mmm_cv_det_t));
    if (!b->cvdet)
        return MMM_E_NOMEM;
    if (cfg->kind == MMM_BOX_LCM) {
        b->ring = mmm_arena_alloc(&a, cfg->ring_len * sizeof(mmm_box_entry_t));
        if (!b->ring)
            return MMM_E_NOMEM;
    }
    if (cfg->kind == MMM_BOX_YOLO) {
        mmm_status_t st = mmm_cv_dnn_create(cfg->cfg_path, cfg->weights_path, cfg->input_px,
                                            cfg->max_candidates, &b->dnn);
        if (st != MMM_OK) {
            b->dnn = NULL;
            return st;
        }
        mmm_cv_dnn_keep_aspect(b->dnn, (int)cfg->keep_aspect);
        if (cfg->split_layers) {
            st = mmm_cv_dnn_split(b->dnn, cfg->cfg_path, cfg->weights_path, cfg->split_layers,
                                  cfg->split_bufs);
            if (st != MMM_OK) {
                mmm_cv_dnn_destroy(b->dnn);
                b->dnn = NULL;
                return st;
            }
        }
    }
    b->cfg.cfg_path = b->cfg.weights_path = NULL; /* borrowed during init only */
    return MMM_OK;
}

int mmm_box_due(const mmm_box_t *b, int64_t frame_index)
{
    switch (b->cfg.kind) {
    case MMM_BOX_YOLO:
        return frame_index >= 0 && frame_index % (int64_t)b->cfg.every_k == 0;
    case MMM_BOX_LCM:
        return 1;
    default:
        return 0;
    }
}

static int det_valid(float x, float y, float w, float h, float score)
{
    return isfinite(x) && isfinite(y) && isfinite(w) && isfinite(h) && isfinite(score) &&
           w > 0.0f && h > 0.0f && score >= 0.0f && score <= 1.0f;
}

mmm_status_t mmm_box_detect(mmm_box_t *b, const mmm_img_u8_t *bgr, mmm_box_det_t *out,
                            uint32_t *out_n)
{
    if (!b)
        return MMM_E_INVAL;
    return mmm_box_detect_counted(b, bgr, out, out_n, &b->stats);
}

void mmm_box_add_stats(mmm_box_t *b, const mmm_box_stats_t *add)
{
    assert(b && add);
    b->stats.frames_detected += add->frames_detected;
    b->stats.boxes += add->boxes;
    b->stats.boxes_dropped += add->boxes_dropped;
    b->stats.boxes_unmatched += add->boxes_unmatched;
    b->stats.boxes_invalid += add->boxes_invalid;
    b->stats.frames_no_boxes += add->frames_no_boxes;
}

/* The shim's detections, checked, into out[], counted into *stats. */
static void take_dets(const mmm_box_t *b, uint32_t n, uint32_t over, mmm_box_det_t *out,
                      uint32_t *out_n, mmm_box_stats_t *stats)
{
    uint32_t k = 0;
    for (uint32_t i = 0; i < n; i++) {
        const mmm_cv_det_t *d = &b->cvdet[i];
        if (!det_valid(d->x_px, d->y_px, d->w_px, d->h_px, d->score)) {
            stats->boxes_invalid++;
            continue;
        }
        out[k].x_px = d->x_px;
        out[k].y_px = d->y_px;
        out[k].w_px = d->w_px;
        out[k].h_px = d->h_px;
        out[k].score = d->score;
        out[k].class_id = d->class_id;
        k++;
    }
    *out_n = k;
    stats->frames_detected++;
    stats->boxes += k;
    stats->boxes_dropped += over;
}

mmm_status_t mmm_box_detect_counted(mmm_box_t *b, const mmm_img_u8_t *bgr, mmm_box_det_t *out,
                                    uint32_t *out_n, mmm_box_stats_t *stats)
{
    if (!b || b->cfg.kind != MMM_BOX_YOLO || !b->dnn || !bgr || !out || !out_n || !stats)
        return MMM_E_INVAL;
    *out_n = 0;
    uint32_t n = 0, over = 0;
    mmm_status_t st = mmm_cv_dnn_detect(b->dnn, bgr, b->cfg.obj_thresh, b->cfg.nms_iou, b->cvdet,
                                        b->cfg.max_boxes, &n, &over);
    if (st != MMM_OK)
        return st;
    take_dets(b, n, over, out, out_n, stats);
    return MMM_OK;
}

mmm_status_t mmm_box_front(mmm_box_t *b, const mmm_img_u8_t *bgr, uint32_t buf)
{
    if (!b || b->cfg.kind != MMM_BOX_YOLO || !b->dnn || !bgr || !b->cfg.split_layers)
        return MMM_E_INVAL;
    return mmm_cv_dnn_front(b->dnn, bgr, buf);
}

mmm_status_t mmm_box_detect_mid_counted(mmm_box_t *b, const mmm_box_t *src, uint32_t buf,
                                        mmm_box_det_t *out, uint32_t *out_n,
                                        mmm_box_stats_t *stats)
{
    if (!b || !src || b->cfg.kind != MMM_BOX_YOLO || !b->dnn || !src->dnn || !out || !out_n ||
        !stats)
        return MMM_E_INVAL;
    *out_n = 0;
    uint32_t n = 0, over = 0;
    mmm_status_t st = mmm_cv_dnn_detect_mid(b->dnn, src->dnn, buf, b->cfg.obj_thresh,
                                            b->cfg.nms_iou, b->cvdet, b->cfg.max_boxes, &n, &over);
    if (st != MMM_OK)
        return st;
    take_dets(b, n, over, out, out_n, stats);
    return MMM_OK;
}

static uint32_t ring_count(const mmm_box_t *b)
{
    return b->head - b->tail;
}

static mmm_box_entry_t *ring_at(const mmm_box_t *b, uint32_t i)
{
    return &b->ring[i & (b->cfg.ring_len - 1)];
}

mmm_status_t mmm_box_offer(mmm_box_t *b, const mmm_msg_boxes_t *msg)
{
    if (!b || !msg || b->cfg.kind != MMM_BOX_LCM)
        return MMM_E_INVAL;
    if (msg->nboxes < 0 || msg->nboxes > (int32_t)MMM_BOX_MAX_PER_FRAME)
        return MMM_E_DECODE;
    if (b->have_last && utime_older(msg->utime, b->last_frame_utime, b->cfg.match_tol_us)) {
        b->stats.boxes_unmatched++; /* its frame is already past */
        return MMM_OK;
    }
    if (ring_count(b) == b->cfg.ring_len) {
        b->tail++; /* EVICT_OLDEST */
        b->stats.boxes_unmatched++;
    }
    mmm_box_entry_t *e = ring_at(b, b->head);
    e->utime = msg->utime;
    e->n = 0;
    for (int32_t i = 0; i < msg->nboxes; i++) {
        const mmm_msg_box_t *s = &msg->boxes[i];
        if (!det_valid(s->x_px, s->y_px, s->w_px, s->h_px, s->score)) {
            b->stats.boxes_invalid++;
            continue;
        }
        mmm_box_det_t *d = &e->det[e->n++];
        d->x_px = s->x_px;
        d->y_px = s->y_px;
        d->w_px = s->w_px;
        d->h_px = s->h_px;
        d->score = s->score;
        d->class_id = s->class_id;
    }
    b->head++;
    return MMM_OK;
}

int mmm_box_ready(const mmm_box_t *b, int64_t utime)
{
    if (b->cfg.kind != MMM_BOX_LCM)
        return 1;
    for (uint32_t i = b->tail; i != b->head; i++) {
        const mmm_box_entry_t *e = ring_at(b, i);
        if (!utime_older(e->utime, utime, b->cfg.match_tol_us))
            return 1;
    }
    return 0;
}

mmm_status_t mmm_box_take(mmm_box_t *b, int64_t utime, mmm_box_det_t *out, uint32_t *out_n)
{
    if (!b || !out || !out_n || b->cfg.kind != MMM_BOX_LCM)
        return MMM_E_INVAL;
    *out_n = 0;
    b->last_frame_utime = utime;
    b->have_last = 1;
    /* Entries older than this frame (beyond the tolerance) belong to no frame. */
    while (ring_count(b) && utime_older(ring_at(b, b->tail)->utime, utime, b->cfg.match_tol_us)) {
        b->tail++;
        b->stats.boxes_unmatched++;
    }
    /* Best match within the tolerance: the closest utime. */
    uint32_t best = b->head;
    int64_t bestd = 0;
    for (uint32_t i = b->tail; i != b->head; i++) {
        const mmm_box_entry_t *e = ring_at(b, i);
        int64_t d = utime_dist(e->utime, utime);
        if (d <= b->cfg.match_tol_us && (best == b->head || d < bestd)) {
            best = i;
            bestd = d;
        }
    }
    if (best == b->head) {
        b->stats.frames_no_boxes++;
        return MMM_OK;
    }
    const mmm_box_entry_t *e = ring_at(b, best);
    uint32_t n = e->n < b->cfg.max_boxes ? e->n : b->cfg.max_boxes;
    memcpy(out, e->det, n * sizeof *out);
    b->stats.boxes_dropped += e->n - n;
    b->stats.boxes += n;
    b->stats.frames_detected++;
    *out_n = n;
    /* Drop the taken entry and everything before it (the ones before were counted above
     * only when older than the tolerance; entries within it but not chosen are unmatched). */
    while (b->tail != best) {
        b->tail++;
        b->stats.boxes_unmatched++;
    }
    b->tail++;
    return MMM_OK;
}

void mmm_box_reset(mmm_box_t *b)
{
    assert(b);
    if (b->cfg.kind == MMM_BOX_LCM) {
        b->stats.boxes_unmatched += ring_count(b);
        b->tail = b->head;
    }
    b->have_last = 0;
}

void mmm_box_fini(mmm_box_t *b)
{
    if (!b)
        return;
    mmm_cv_dnn_destroy(b->dnn);
    b->dnn = NULL;
}

const mmm_box_stats_t *mmm_box_stats(const mmm_box_t *b)
{
    return &b->stats;
}
