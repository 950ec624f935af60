/* mmm_vpc_index.c - the segment-class index: the bag of predicted classes alone, looked up in
 * the map's ceil(log2 C)-bit inverted file (see mmm_vpc.h). */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "mmm_vpc_internal.h"

typedef struct vpc_index {
    mmm_vpc_votes_t vt; /* first: mmm_vpc_index_counts reads it through self */
    float *idf;       /**< nclasses */
    uint8_t *in_bag;  /**< nclasses */
} vpc_index_t;
_Static_assert(offsetof(vpc_index_t, vt) == 0, "mmm_vpc_index_counts reads vt at self");

static size_t index_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    if (map->m.nclasses <= 0 || map->m.ndesc <= 0)
        return 0;
    size_t nc = (size_t)map->m.nclasses;
    return mmm_arena_need(sizeof(vpc_index_t)) + mmm_vpc_votes_mem_size(map, cfg) +
           mmm_arena_need(nc * sizeof(float)) + mmm_arena_need(nc);
}

static mmm_status_t index_init(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                               mmm_arena_t *a)
{
    vpc_index_t *s = mmm_arena_alloc(a, sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    mmm_status_t st = mmm_vpc_votes_init(&s->vt, map, cfg, a);
    if (st != MMM_OK)
        return st;
    size_t nc = (size_t)map->m.nclasses;
    s->idf = mmm_arena_alloc(a, nc * sizeof(float));
    s->in_bag = mmm_arena_alloc(a, nc);
    if (!s->idf || !s->in_bag)
        return MMM_E_NOMEM;
    for (size_t c = 0; c < nc; c++) {
        int32_t ni = map->m.class_nimages[c];
        s->idf[c] = (float)log(1.0 + (double)map->m.nimages / (double)(ni > 0 ? ni : 1));
    }
    *self = s;
    return MMM_OK;
}

static mmm_status_t index_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_index_t *s = self;
    const mmm_map_t *map = s->vt.map;
    uint32_t nc = s->vt.nclasses;
    mmm_vpc_votes_compute(&s->vt, q);
    memset(s->in_bag, 0, nc);
    if (s->vt.cfg.index_top_k > 0) {
        /* top-k by votes (k small: repeated selection, ties to the lower class) */
        for (uint32_t r = 0; r < s->vt.cfg.index_top_k && r < nc; r++) {
            uint32_t best = UINT32_MAX;
            for (uint32_t c = 0; c < nc; c++)
                if (!s->in_bag[c] && s->vt.votes[c] > 0 &&
                    (best == UINT32_MAX ||
                     s->vt.votes[c] * s->vt.norm[c] > s->vt.votes[best] * s->vt.norm[best]))
                    best = c;
            if (best == UINT32_MAX)
                break;
            s->in_bag[best] = 1;
        }
    } else {
        for (uint32_t c = 0; c < nc; c++)
            s->in_bag[c] = s->vt.votes[c] >= (float)s->vt.cfg.index_min_votes &&
                           s->vt.votes[c] > 0;
    }
    memset(image_scores, 0, (size_t)map->m.nimages * sizeof(float));
    for (uint32_t c = 0; c < nc; c++) {
        if (!s->in_bag[c])
            continue;
        for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++)
            image_scores[map->m.inv_images[k]] += s->idf[c];
    }
    mmm_vpc_votes_confidence(&s->vt, image_scores, (uint32_t)map->m.nimages);
    return MMM_OK;
}

static size_t index_model_bytes(const void *self)
{
    const vpc_index_t *s = self;
    const mmm_msg_map_t *m = &s->vt.map->m;
    /* what the robot ships for the lookup: packed per-image class bags + inverted file
     * (log2 C bits per entry) + per-class image counts; the class predictor's descriptors
     * are counted too, since the bag is predicted from them */
    return (size_t)m->packed_bytes + mmm_map_packed_bytes((uint32_t)m->ninv, (uint32_t)
           (m->nimages > 1 ? mmm_map_class_bits((uint32_t)m->nimages) : 1)) +
           (size_t)m->nclasses * 4 + (size_t)s->vt.ndesc * MMM_VPC_DESC_BYTES;
}

const mmm_vpc_ops_t mmm_vpc_ops_index = {"index", 1, index_mem_size, index_init, index_score,
                                         index_model_bytes};
