/* mmm_vpc_mmmcnn.c - the PartCNN-style classifier "mmm-cnn": live image crops against the
 * segment classes' CNN prototypes (see mmm_vpc_cnn.h). */
#include <math.h>
#include <string.h>

#include "mmm_vpc_cnn.h"
#include "mmm_vpc_cnn_internal.h"
#include "mmm_vpc_internal.h"

#define MMMCNN_MAX_CROPS (1u + MMM_VPC_CNN_MAX_CROP_GRID * MMM_VPC_CNN_MAX_CROP_GRID)

typedef struct vpc_mmmcnn {
    const mmm_vpc_cnn_extra_t *e;
    const mmm_map_t *map;
    uint32_t dim, nproto, nclasses;
    float *proto;          /**< nproto * dim, contiguous */
    uint32_t *proto_class; /**< nproto */
    float *class_sim;      /**< nclasses */
    float *qdesc;          /**< MMMCNN_MAX_CROPS * dim */
    int32_t crops[4 * MMMCNN_MAX_CROPS];
} vpc_mmmcnn_t;

/* prototypes: the extra's override, else the map's; 0 when there are none that fit */
static uint32_t mmmcnn_nproto(const mmm_map_t *map, const mmm_vpc_cnn_extra_t *e)
{
    if (e->proto)
        return e->proto_class ? e->nproto : 0;
    if (map->m.nproto <= 0 || map->m.proto_dim != (int32_t)e->dim)
        return 0;
    return (uint32_t)map->m.nproto;
}

static int32_t mmmcnn_class_of(const mmm_map_t *map, const mmm_vpc_cnn_extra_t *e, uint32_t p)
{
    return e->proto ? e->proto_class[p] : map->m.proto_class[p];
}

static size_t mmmcnn_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    const mmm_vpc_cnn_extra_t *e = cfg->extra;
    if (!mmm_vpc_cnn_extra_ok(e) || map->m.nclasses <= 0)
        return 0;
    uint32_t np = mmmcnn_nproto(map, e);
    if (np == 0)
        return 0;
    for (uint32_t p = 0; p < np; p++) {
        int32_t c = mmmcnn_class_of(map, e, p);
        if (c < 0 || c >= map->m.nclasses)
            return 0;
    }
    return mmm_arena_need(sizeof(vpc_mmmcnn_t)) +
           mmm_arena_need((size_t)np * e->dim * sizeof(float)) +
           mmm_arena_need((size_t)np * sizeof(uint32_t)) +
           mmm_arena_need((size_t)map->m.nclasses * sizeof(float)) +
           mmm_arena_need((size_t)MMMCNN_MAX_CROPS * e->dim * sizeof(float));
}

static mmm_status_t mmmcnn_init(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                                mmm_arena_t *a)
{
    const mmm_vpc_cnn_extra_t *e = cfg->extra;
    vpc_mmmcnn_t *s = mmm_arena_alloc(a, sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    memset(s, 0, sizeof *s);
    s->e = e;
    s->map = map;
    s->dim = e->dim;
    s->nproto = mmmcnn_nproto(map, e);
    s->nclasses = (uint32_t)map->m.nclasses;
    s->proto = mmm_arena_alloc(a, (size_t)s->nproto * s->dim * sizeof(float));
    s->proto_class = mmm_arena_alloc(a, (size_t)s->nproto * sizeof(uint32_t));
    s->class_sim = mmm_arena_alloc(a, (size_t)s->nclasses * sizeof(float));
    s->qdesc = mmm_arena_alloc(a, (size_t)MMMCNN_MAX_CROPS * s->dim * sizeof(float));
    if (!s->proto || !s->proto_class || !s->class_sim || !s->qdesc)
        return MMM_E_NOMEM;
    for (uint32_t p = 0; p < s->nproto; p++) {
        const float *src = e->proto ? e->proto + (size_t)p * s->dim : map->m.proto[p];
        memcpy(s->proto + (size_t)p * s->dim, src, (size_t)s->dim * sizeof(float));
        s->proto_class[p] = (uint32_t)mmmcnn_class_of(map, e, p);
    }
    *self = s;
    return MMM_OK;
}

static mmm_status_t mmmcnn_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_mmmcnn_t *s = self;
    const mmm_vpc_cnn_extra_t *e = s->e;
    const mmm_map_t *map = s->map;
    uint32_t nc = mmm_vpc_cnn_crops(q->gray.width, q->gray.height, e->crop_grid, s->crops);
    for (uint32_t k = 0; k < nc; k++) {
        mmm_status_t st = mmm_cv_cnn_describe(e->net, &q->gray, s->crops + 4 * k,
                                              s->qdesc + (size_t)k * s->dim, s->dim);
        if (st != MMM_OK)
            return st;
    }
    for (uint32_t c = 0; c < s->nclasses; c++)
        s->class_sim[c] = -2.0f;
    float best = -2.0f;
    for (uint32_t p = 0; p < s->nproto; p++) {
        const float *pd = s->proto + (size_t)p * s->dim;
        uint32_t c = s->proto_class[p];
        for (uint32_t k = 0; k < nc; k++) {
            float v = mmm_vpc_cnn_dot(pd, s->qdesc + (size_t)k * s->dim, s->dim);
            if (v > s->class_sim[c])
                s->class_sim[c] = v;
        }
        if (s->class_sim[c] > best)
            best = s->class_sim[c];
    }
    const float inv_t = 1.0f / e->temperature;
    memset(image_scores, 0, (size_t)map->m.nimages * sizeof(float));
    for (uint32_t c = 0; c < s->nclasses; c++) {
        if (s->class_sim[c] < -1.5f)
            continue; /* a class without prototypes */
        float w = expf((s->class_sim[c] - best) * inv_t);
        for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++)
            image_scores[map->m.inv_images[k]] += w;
    }
    return MMM_OK;
}

static size_t mmmcnn_model_bytes(const void *self)
{
    const vpc_mmmcnn_t *s = self;
    const mmm_msg_map_t *m = &s->map->m;
    /* prototypes + their class codes + inverted file + per-class counts */
    return (size_t)s->nproto * s->dim * sizeof(float) + (size_t)s->nproto * 4 +
           (size_t)m->ninv * 4 + (size_t)m->nclasses * 4;
}

const mmm_vpc_ops_t mmm_vpc_ops_mmmcnn = {"mmm-cnn", 0, mmmcnn_mem_size, mmmcnn_init,
                                          mmmcnn_score, mmmcnn_model_bytes};
