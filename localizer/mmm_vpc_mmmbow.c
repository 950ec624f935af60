/* mmm_vpc_mmmbow.c - the MMM-BOW classifier: ORB of the live image against the segment
 * classes' ORB descriptors from the map (see mmm_vpc.h). */
#include <assert.h>
#include <math.h>
#include <string.h>

#include "mmm_vpc_internal.h"

size_t mmm_vpc_votes_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    size_t nd = (size_t)map->m.ndesc, nc = (size_t)map->m.nclasses;
    return mmm_arena_need(nd * MMM_VPC_DESC_BYTES + 1) + mmm_arena_need(nd * 4 + 4) +
           6 * mmm_arena_need(nc * sizeof(float) + 4) +
           3 * mmm_arena_need((size_t)cfg->max_query_desc * sizeof(uint32_t));
}

mmm_status_t mmm_vpc_votes_init(mmm_vpc_votes_t *vt, const mmm_map_t *map,
                                const mmm_vpc_config_t *cfg, mmm_arena_t *a)
{
    memset(vt, 0, sizeof *vt);
    vt->map = map;
    vt->cfg = *cfg;
    vt->nclasses = (uint32_t)map->m.nclasses;
    vt->ndesc = (uint32_t)map->m.ndesc;
    vt->desc = mmm_arena_alloc(a, (size_t)vt->ndesc * MMM_VPC_DESC_BYTES + 1);
    vt->desc_class = mmm_arena_alloc(a, (size_t)vt->ndesc * 4 + 4);
    vt->votes = mmm_arena_alloc(a, (size_t)vt->nclasses * sizeof(float) + 4);
    vt->norm = mmm_arena_alloc(a, (size_t)vt->nclasses * sizeof(float) + 4);
    vt->bg = mmm_arena_alloc(a, (size_t)vt->nclasses * sizeof(float) + 4);
    vt->gain = mmm_arena_alloc(a, (size_t)vt->nclasses * sizeof(float) + 4);
    vt->box_w = mmm_arena_alloc(a, (size_t)vt->nclasses * sizeof(float) + 4);
    vt->box_h = mmm_arena_alloc(a, (size_t)vt->nclasses * sizeof(float) + 4);
    vt->match = mmm_arena_alloc(a, (size_t)cfg->max_query_desc * sizeof(uint32_t));
    vt->mq = mmm_arena_alloc(a, (size_t)cfg->max_query_desc * sizeof(uint32_t));
    vt->gsel = mmm_arena_alloc(a, (size_t)cfg->max_query_desc * sizeof(uint32_t));
    if (!vt->desc || !vt->desc_class || !vt->votes || !vt->norm || !vt->bg || !vt->gain ||
        !vt->box_w || !vt->box_h || !vt->match || !vt->mq || !vt->gsel)
        return MMM_E_NOMEM;
    /* mean class box over the class's entries (box_w doubles as the entry count first) */
    memset(vt->box_w, 0, (size_t)vt->nclasses * sizeof(float));
    memset(vt->box_h, 0, (size_t)vt->nclasses * sizeof(float));
    memset(vt->bg, 0, (size_t)vt->nclasses * sizeof(float));
    for (int32_t e = 0; e < map->m.nentries; e++) {
        uint32_t c = map->entry_class[e];
        if (c >= vt->nclasses)
            continue;
        vt->box_w[c] += (float)map->m.entry_box_px[e][2];
        vt->box_h[c] += (float)map->m.entry_box_px[e][3];
        vt->bg[c] += 1.0f;
    }
    for (uint32_t c = 0; c < vt->nclasses; c++)
        if (vt->bg[c] > 0) {
            vt->box_w[c] /= vt->bg[c];
            vt->box_h[c] /= vt->bg[c];
        }
    memset(vt->bg, 0, (size_t)vt->nclasses * sizeof(float));
    for (uint32_t c = 0; c < vt->nclasses; c++)
        vt->gain[c] = 1.0f;
    vt->bg_n = 0;
    for (uint32_t c = 0; c < vt->nclasses; c++) {
        uint32_t n = map->desc_begin[c + 1] - map->desc_begin[c];
        vt->norm[c] = n > 0 ? (float)pow((double)n, -(double)cfg->class_norm_pow) : 0.0f;
    }
    for (uint32_t c = 0; c < vt->nclasses; c++)
        for (uint32_t d = map->desc_begin[c]; d < map->desc_begin[c + 1]; d++) {
            memcpy(vt->desc + (size_t)d * MMM_VPC_DESC_BYTES, map->m.desc[d], MMM_VPC_DESC_BYTES);
            vt->desc_class[d] = c;
        }
    return MMM_OK;
}

/* The geometric check (cfg.geo_box_scale): per class, keep the matches inside the window of
 * s x its mean box that holds the most of them (windows anchored at each match's keypoint as
 * the top-left, top-right, bottom-left or bottom-right corner, so the best window over the
 * matches is found exactly); drop the others; a class under geo_min_votes keeps none. Compacts
 * match[] / mq[] and recounts votes[]. O(sum over classes of k_c^2). */
static void votes_geometric(mmm_vpc_votes_t *vt, const float *xy)
{
    const float s = vt->cfg.geo_box_scale;
    uint32_t keep = 0;
    for (uint32_t c = 0; c < vt->nclasses; c++) {
        if (vt->votes[c] <= 0)
            continue;
        uint32_t k = 0;
        for (uint32_t j = 0; j < vt->nmatch; j++)
            if (vt->desc_class[vt->match[j]] == c)
                vt->gsel[k++] = j;
        const float w = s * vt->box_w[c], h = s * vt->box_h[c];
        uint32_t best = 0;
        float bx = 0, by = 0;
        for (uint32_t a = 0; a < k; a++) {
            const float ax = xy[2 * vt->mq[vt->gsel[a]]], ay = xy[2 * vt->mq[vt->gsel[a]] + 1];
            for (int corner = 0; corner < 4; corner++) {
                float x0 = corner & 1 ? ax - w : ax, y0 = corner & 2 ? ay - h : ay;
                uint32_t n = 0;
                for (uint32_t b = 0; b < k; b++) {
                    const float px = xy[2 * vt->mq[vt->gsel[b]]],
                                py = xy[2 * vt->mq[vt->gsel[b]] + 1];
                    n += px >= x0 && px <= x0 + w && py >= y0 && py <= y0 + h;
                }
                if (n > best) {
                    best = n;
                    bx = x0;
                    by = y0;
                }
            }
        }
        /* mark the kept matches of c (class code + nclasses, undone below) */
        float v = 0;
        if (best >= vt->cfg.geo_min_votes)
            for (uint32_t b = 0; b < k; b++) {
                const float px = xy[2 * vt->mq[vt->gsel[b]]], py = xy[2 * vt->mq[vt->gsel[b]] + 1];
                if (px >= bx && px <= bx + w && py >= by && py <= by + h) {
                    vt->gsel[b] |= 0x80000000u;
                    v += 1.0f;
                }
            }
        for (uint32_t b = 0; b < k; b++)
            if (vt->gsel[b] & 0x80000000u)
                vt->mq[vt->gsel[b] & 0x7fffffffu] |= 0x80000000u;
        vt->votes[c] = v;
    }
    for (uint32_t j = 0; j < vt->nmatch; j++)
        if (vt->mq[j] & 0x80000000u) {
            vt->mq[keep] = vt->mq[j] & 0x7fffffffu;
            vt->match[keep++] = vt->match[j];
        }
    vt->nmatch = keep;
}

void mmm_vpc_votes_compute(mmm_vpc_votes_t *vt, const mmm_vpc_query_t *q)
{
    memset(vt->votes, 0, (size_t)vt->nclasses * sizeof(float));
    vt->nmatch = 0;
    const uint32_t none = 1000;
    const uint32_t nq = q->norb < vt->cfg.max_query_desc ? q->norb : vt->cfg.max_query_desc;
    for (uint32_t i = 0; i < nq; i++) {
        const uint8_t *qd = q->orb_desc + (size_t)i * MMM_VPC_DESC_BYTES;
        uint32_t d1 = none, d2 = none, c1 = UINT32_MAX, best = 0;
        /* d1: best distance (class c1); d2: best distance of any class other than c1 */
        for (uint32_t d = 0; d < vt->ndesc; d++) {
            uint32_t h = mmm_vpc_hamming(qd, vt->desc + (size_t)d * MMM_VPC_DESC_BYTES);
            if (h >= d2 && h >= d1)
                continue;
            uint32_t c = vt->desc_class[d];
            if (h < d1) {
                if (c != c1)
                    d2 = d1;
                d1 = h;
                c1 = c;
                best = d;
            } else if (c != c1 && h < d2) {
                d2 = h;
            }
        }
        if (c1 == UINT32_MAX || d1 > vt->cfg.max_hamming)
            continue;
        if (d2 != none && (float)d1 >= vt->cfg.ratio * (float)d2)
            continue;
        vt->votes[c1] += 1.0f;
        vt->mq[vt->nmatch] = i;
        vt->match[vt->nmatch++] = best;
    }
    if (vt->cfg.geo_box_scale > 0 && q->orb_xy_px)
        votes_geometric(vt, q->orb_xy_px);
    if (vt->cfg.bg_frames == 0)
        return;
    /* class background: excess over the running mean, then fold this frame in */
    const uint32_t n = vt->bg_n < vt->cfg.bg_frames ? vt->bg_n + 1 : vt->cfg.bg_frames;
    const float a = 1.0f / (float)n;
    for (uint32_t c = 0; c < vt->nclasses; c++) {
        float raw = vt->votes[c], b = vt->bg[c];
        float ex = vt->bg_n > 0 ? raw - b - vt->cfg.bg_k * sqrtf(b) : raw;
        if (!(ex > 0))
            ex = 0;
        vt->gain[c] = raw > 0 ? ex / raw : 0.0f;
        vt->votes[c] = ex;
        vt->bg[c] = b + a * (raw - b);
    }
    vt->bg_n++;
}

typedef struct vpc_mmmbow {
    mmm_vpc_votes_t vt;
    float *dscale;   /**< ndesc, or NULL (spread evenly): a match on descriptor d adds
                          dscale[d] * exp(-ds^2 / 2 sigma^2) to each of its class's images, so
                          that the class's total stays norm_c * nimages_c; fixed per map */
    double inv2s2;   /**< 1 / (2 sigma^2) */
} vpc_mmmbow_t;

static int mmmbow_located(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    return cfg->src_sigma_m > 0 && map->m.ndesc_image == map->m.ndesc && map->m.ndesc > 0;
}

static size_t mmmbow_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    if (map->m.nclasses <= 0 || map->m.ndesc <= 0)
        return 0;
    return mmm_arena_need(sizeof(vpc_mmmbow_t)) + mmm_vpc_votes_mem_size(map, cfg) +
           (mmmbow_located(map, cfg) ? mmm_arena_need((size_t)map->m.ndesc * sizeof(float))
                                     : 0);
}

static mmm_status_t mmmbow_init(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                                mmm_arena_t *a)
{
    vpc_mmmbow_t *s = mmm_arena_alloc(a, sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    mmm_status_t st = mmm_vpc_votes_init(&s->vt, map, cfg, a);
    if (st != MMM_OK)
        return st;
    s->dscale = NULL;
    if (mmmbow_located(map, cfg)) {
        const mmm_msg_map_t *m = &map->m;
        s->dscale = mmm_arena_alloc(a, (size_t)m->ndesc * sizeof(float));
        if (!s->dscale)
            return MMM_E_NOMEM;
        s->inv2s2 = 1.0 / (2.0 * (double)cfg->src_sigma_m * (double)cfg->src_sigma_m);
        for (uint32_t d = 0; d < (uint32_t)m->ndesc; d++) {
            uint32_t c = s->vt.desc_class[d];
            double sum = mmm_vpc_spread_sum(map, c, m->image_s_m[m->desc_image[d]], s->inv2s2);
            s->dscale[d] = sum > 0 ? (float)((double)s->vt.norm[c] *
                                             (double)(map->inv_begin[c + 1] - map->inv_begin[c]) /
                                             sum)
                                   : 0.0f;
        }
    }
    *self = s;
    return MMM_OK;
}

static mmm_status_t mmmbow_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_mmmbow_t *s = self;
    const mmm_map_t *map = s->vt.map;
    mmm_vpc_votes_compute(&s->vt, q);
    memset(image_scores, 0, (size_t)map->m.nimages * sizeof(float));
    const mmm_msg_map_t *m = &map->m;
    if (s->dscale) {
        /* Each match spreads its class vote over the class's images by their route distance
         * to the image the matched descriptor came from; the class's total is unchanged. */
        for (uint32_t j = 0; j < s->vt.nmatch; j++) {
            uint32_t d = s->vt.match[j];
            uint32_t c = s->vt.desc_class[d];
            if (s->vt.gain[c] > 0)
                mmm_vpc_spread_add(map, c, m->image_s_m[m->desc_image[d]], s->inv2s2,
                                   (double)s->dscale[d] * (double)s->vt.gain[c], image_scores);
        }
        return MMM_OK;
    }
    for (uint32_t c = 0; c < s->vt.nclasses; c++) {
        float v = s->vt.votes[c] * s->vt.norm[c];
        if (v <= 0)
            continue;
        for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++)
            image_scores[map->m.inv_images[k]] += v;
    }
    return MMM_OK;
}

static size_t mmmbow_model_bytes(const void *self)
{
    const vpc_mmmbow_t *s = self;
    const mmm_msg_map_t *m = &s->vt.map->m;
    /* class descriptors + inverted file + per-class counts, and where the descriptors'
     * images are used, one image index per descriptor (ceil(log2 nimages) bits) */
    size_t img_bits = s->dscale ? mmm_map_packed_bytes((uint32_t)m->ndesc,
                                                 mmm_map_class_bits((uint32_t)m->nimages))
                          : 0;
    return (size_t)m->ndesc * MMM_VPC_DESC_BYTES + (size_t)m->ninv * 4 +
           (size_t)m->nclasses * 8 + img_bits;
}

const mmm_vpc_ops_t mmm_vpc_ops_mmmbow = {"mmm-bow", 1, mmmbow_mem_size, mmmbow_init,
                                          mmmbow_score, mmmbow_model_bytes};
