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
           2 * mmm_arena_need(nc * sizeof(float) + 4) +
           mmm_arena_need((size_t)cfg->max_query_desc * sizeof(uint32_t));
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
    vt->match = mmm_arena_alloc(a, (size_t)cfg->max_query_desc * sizeof(uint32_t));
    if (!vt->desc || !vt->desc_class || !vt->votes || !vt->norm || !vt->match)
        return MMM_E_NOMEM;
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
        vt->match[vt->nmatch++] = best;
    }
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
            mmm_vpc_spread_add(map, s->vt.desc_class[d], m->image_s_m[m->desc_image[d]],
                               s->inv2s2, s->dscale[d], image_scores);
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
