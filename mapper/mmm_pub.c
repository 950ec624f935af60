#include "mmm_pub.h"

#include <string.h>

#include "mmm_arena.h"

static int pub_config_ok(const mmm_pub_config_t *c)
{
    return c && c->max_boxes > 0 && c->max_boxes <= (1u << 16) && c->max_edges > 0 &&
           c->max_edges <= (1u << 26) && c->node && c->counter_names && c->ncounters > 0 &&
           c->ncounters <= 256 && c->stage_names && c->nstages > 0 && c->nstages <= 64;
}

/* Worst-case encoded sizes (the generated _encoded_size of a full message, without needing
 * the arrays filled): fingerprint + fields, see lcmtypes/edges_t.lcm and status_t.lcm. */
static size_t edges_worst(const mmm_pub_config_t *c)
{
    const size_t box = 8 + 5 * 4 + 4, edge = 8 + 4 + 4 + 4 + 4;
    return 8 + 3 * 8 + 2 * 4 + 4 * 8 + 1 + 4 + 4 + (size_t)c->max_boxes * box + 4 +
           (size_t)c->max_edges * edge;
}

static size_t lcm_str(const char *s)
{
    return 4 + strlen(s) + 1;
}

static size_t status_worst(const mmm_pub_config_t *c)
{
    size_t n = 8 + 8 + 8 + lcm_str(c->node) + 4 + 4;
    for (uint32_t i = 0; i < c->ncounters; i++)
        n += lcm_str(c->counter_names[i]) + 8;
    for (uint32_t i = 0; i < c->nstages; i++)
        n += lcm_str(c->stage_names[i]) + 4;
    return n;
}

size_t mmm_pub_mem_size(const mmm_pub_config_t *cfg)
{
    if (!pub_config_ok(cfg))
        return 0;
    return mmm_arena_need(cfg->max_boxes * sizeof(mmm_msg_frame_box_t)) +
           mmm_arena_need((size_t)cfg->max_edges * sizeof(mmm_msg_edge_t)) +
           mmm_arena_need(edges_worst(cfg)) + mmm_arena_need(status_worst(cfg)) +
           mmm_arena_need(cfg->ncounters * sizeof(int64_t)) +
           mmm_arena_need(cfg->nstages * sizeof(float));
}

mmm_status_t mmm_pub_init(mmm_pub_t *p, const mmm_pub_config_t *cfg, void *mem, size_t len)
{
    if (!p || !pub_config_ok(cfg) || !mem)
        return MMM_E_INVAL;
    if (len < mmm_pub_mem_size(cfg))
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    memset(p, 0, sizeof *p);
    p->cfg = *cfg;
    p->fbox = mmm_arena_alloc(&a, cfg->max_boxes * sizeof(mmm_msg_frame_box_t));
    p->medge = mmm_arena_alloc(&a, (size_t)cfg->max_edges * sizeof(mmm_msg_edge_t));
    p->ebuf_cap = edges_worst(cfg);
    p->ebuf = mmm_arena_alloc(&a, p->ebuf_cap);
    p->sbuf_cap = status_worst(cfg);
    p->sbuf = mmm_arena_alloc(&a, p->sbuf_cap);
    p->cval = mmm_arena_alloc(&a, cfg->ncounters * sizeof(int64_t));
    p->sms = mmm_arena_alloc(&a, cfg->nstages * sizeof(float));
    if (!p->fbox || !p->medge || !p->ebuf || !p->sbuf || !p->cval || !p->sms)
        return MMM_E_NOMEM;
    return MMM_OK;
}

mmm_status_t mmm_pub_edges(mmm_pub_t *p, const mmm_pub_frame_t *f, const mmm_box_det_t *boxes,
                           uint32_t nboxes, const mmm_edge_t *edges, uint32_t nedges,
                           const void **out, size_t *out_len)
{
    if (!p || !f || !out || !out_len || nboxes > p->cfg.max_boxes ||
        nedges > p->cfg.max_edges || (nboxes && !boxes) || (nedges && !edges))
        return MMM_E_INVAL;
    for (uint32_t i = 0; i < nboxes; i++) {
        mmm_msg_frame_box_t *b = &p->fbox[i];
        b->box_id = f->first_box_id + (int64_t)i;
        b->x_px = boxes[i].x_px;
        b->y_px = boxes[i].y_px;
        b->w_px = boxes[i].w_px;
        b->h_px = boxes[i].h_px;
        b->score = boxes[i].score;
        b->class_id = boxes[i].class_id;
    }
    for (uint32_t i = 0; i < nedges; i++) {
        mmm_msg_edge_t *e = &p->medge[i];
        e->track_id = (int64_t)edges[i].track_id;
        e->box_index = (int32_t)edges[i].box_index;
        e->weight = edges[i].weight;
        e->x_px = edges[i].x_px;
        e->y_px = edges[i].y_px;
    }
    mmm_msg_edges_t m;
    memset(&m, 0, sizeof m);
    m.utime = f->utime;
    m.seq = p->seq_edges;
    m.frame_index = f->frame_index;
    m.width_px = f->width_px;
    m.height_px = f->height_px;
    m.pose_valid = f->pose_valid ? 1 : 0;
    m.s_m = f->pose_valid ? f->s_m : 0.0;
    m.x_m = f->pose_valid ? f->x_m : 0.0;
    m.y_m = f->pose_valid ? f->y_m : 0.0;
    m.yaw_rad = f->pose_valid ? f->yaw_rad : 0.0;
    m.ntracks_live = f->ntracks_live;
    m.nboxes = (int32_t)nboxes;
    m.boxes = p->fbox;
    m.nedges = (int32_t)nedges;
    m.edges = p->medge;
    int n = mmm_msg_edges_t_encode(p->ebuf, 0, (int)p->ebuf_cap, &m);
    if (n < 0)
        return MMM_E_INVAL;
    p->seq_edges++;
    *out = p->ebuf;
    *out_len = (size_t)n;
    return MMM_OK;
}

mmm_status_t mmm_pub_status(mmm_pub_t *p, int64_t utime, const uint64_t *counters,
                            const float *stage_ms, const void **out, size_t *out_len)
{
    if (!p || !counters || !stage_ms || !out || !out_len)
        return MMM_E_INVAL;
    for (uint32_t i = 0; i < p->cfg.ncounters; i++)
        p->cval[i] = (int64_t)counters[i];
    for (uint32_t i = 0; i < p->cfg.nstages; i++)
        p->sms[i] = stage_ms[i];
    mmm_msg_status_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime;
    m.seq = p->seq_status;
    m.node = (char *)p->cfg.node;
    m.ncounters = (int32_t)p->cfg.ncounters;
    m.counter_name = (char **)p->cfg.counter_names;
    m.counter_value = p->cval;
    m.nstages = (int32_t)p->cfg.nstages;
    m.stage_name = (char **)p->cfg.stage_names;
    m.stage_ms = p->sms;
    int n = mmm_msg_status_t_encode(p->sbuf, 0, (int)p->sbuf_cap, &m);
    if (n < 0)
        return MMM_E_INVAL;
    p->seq_status++;
    *out = p->sbuf;
    *out_len = (size_t)n;
    return MMM_OK;
}
