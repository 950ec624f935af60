/* mmm_vpc_ocd.c - the MMM-OCD classifier "ocd": the fine-tuned detector's bag of classes
 * through the map's inverted file (see mmm_vpc_ocd.h). */
#include "mmm_vpc_ocd.h"

#include <math.h>
#include <string.h>

#include "mmm_vpc_internal.h"

typedef struct vpc_ocd {
    const mmm_vpc_ocd_extra_t *e;
    const mmm_map_t *map;
    uint32_t nclasses;
    float *idf;        /**< nclasses */
    float *class_max;  /**< nclasses: the last query's best detection score per class */
} vpc_ocd_t;

static int ocd_extra_ok(const mmm_vpc_ocd_extra_t *e, const mmm_map_t *map)
{
    return e && e->net && e->thresh > 0 && e->thresh <= 1 && map->m.nclasses > 0 &&
           mmm_cv_dnn_classes(e->net) == (uint32_t)map->m.nclasses;
}

static size_t ocd_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    if (!ocd_extra_ok(cfg->extra, map))
        return 0;
    const size_t nc = (size_t)map->m.nclasses;
    return mmm_arena_need(sizeof(vpc_ocd_t)) + 2 * mmm_arena_need(nc * sizeof(float));
}

static mmm_status_t ocd_init(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                             mmm_arena_t *a)
{
    vpc_ocd_t *s = mmm_arena_alloc(a, sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    memset(s, 0, sizeof *s);
    s->e = cfg->extra;
    s->map = map;
    s->nclasses = (uint32_t)map->m.nclasses;
    s->idf = mmm_arena_alloc(a, (size_t)s->nclasses * sizeof(float));
    s->class_max = mmm_arena_alloc(a, (size_t)s->nclasses * sizeof(float));
    if (!s->idf || !s->class_max)
        return MMM_E_NOMEM;
    for (uint32_t c = 0; c < s->nclasses; c++) {
        int32_t ni = map->m.class_nimages[c];
        s->idf[c] = (float)log(1.0 + (double)map->m.nimages / (double)(ni > 0 ? ni : 1));
        s->class_max[c] = 0.0f;
    }
    *self = s;
    return MMM_OK;
}

static mmm_status_t ocd_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_ocd_t *s = self;
    const mmm_map_t *map = s->map;
    mmm_status_t st = mmm_cv_dnn_class_scores(s->e->net, &q->gray, s->class_max, s->nclasses);
    if (st != MMM_OK)
        return st;
    memset(image_scores, 0, (size_t)map->m.nimages * sizeof(float));
    for (uint32_t c = 0; c < s->nclasses; c++) {
        if (!(s->class_max[c] >= s->e->thresh))
            continue;
        for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++)
            image_scores[map->m.inv_images[k]] += s->idf[c];
    }
    return MMM_OK;
}

static size_t ocd_model_bytes(const void *self)
{
    const vpc_ocd_t *s = self;
    const mmm_msg_map_t *m = &s->map->m;
    /* the trained heads, plus the lookup: packed per-image class bags, the inverted file
     * and the per-class image counts (as "index") */
    return s->e->model_bytes + (size_t)m->packed_bytes +
           mmm_map_packed_bytes((uint32_t)m->ninv,
                                m->nimages > 1 ? mmm_map_class_bits((uint32_t)m->nimages) : 1) +
           (size_t)m->nclasses * 4;
}

const float *mmm_vpc_ocd_class_scores(const mmm_vpc_t *v)
{
    if (!v || v->ops != &mmm_vpc_ops_ocd || !v->self)
        return NULL;
    return ((const vpc_ocd_t *)v->self)->class_max;
}

const mmm_vpc_ops_t mmm_vpc_ops_ocd = {"ocd", 0, ocd_mem_size, ocd_init, ocd_score,
                                       ocd_model_bytes};
