/* mmm_vpc_cnn.c - the CNN full-map baseline classifier "cnn" (see mmm_vpc_cnn.h). */
#include "mmm_vpc_cnn.h"

#include <math.h>
#include <string.h>

#include "mmm_vpc_cnn_internal.h"
#include "mmm_vpc_internal.h"

mmm_vpc_cnn_extra_t mmm_vpc_cnn_extra_default(void)
{
    mmm_vpc_cnn_extra_t e;
    memset(&e, 0, sizeof e);
    e.temperature = 0.02f;
    e.none = MMM_VPC_CNN_NONE_HARD;
    return e;
}

uint32_t mmm_vpc_cnn_crops(uint32_t w, uint32_t h, uint32_t g, int32_t *xywh)
{
    xywh[0] = 0;
    xywh[1] = 0;
    xywh[2] = (int32_t)w;
    xywh[3] = (int32_t)h;
    if (g < 2 || g > MMM_VPC_CNN_CROPS_MULTI)
        return 1;
    const uint32_t g0 = g == MMM_VPC_CNN_CROPS_MULTI ? 2 : g,
                   g1 = g == MMM_VPC_CNN_CROPS_MULTI ? MMM_VPC_CNN_MAX_CROP_GRID : g;
    uint32_t n = 1;
    for (uint32_t k = g0; k <= g1; k++) {
        const uint64_t cw = 2ull * w / (k + 1), ch = 2ull * h / (k + 1);
        for (uint32_t j = 0; j < k; j++)
            for (uint32_t i = 0; i < k; i++, n++) {
                xywh[4 * n + 0] = (int32_t)((uint64_t)i * w / (k + 1));
                xywh[4 * n + 1] = (int32_t)((uint64_t)j * h / (k + 1));
                xywh[4 * n + 2] = (int32_t)(cw > 0 ? cw : 1);
                xywh[4 * n + 3] = (int32_t)(ch > 0 ? ch : 1);
            }
    }
    return n;
}

/* the extra is usable by either classifier */
int mmm_vpc_cnn_extra_ok(const mmm_vpc_cnn_extra_t *e)
{
    return e && e->net && e->dim > 0 && e->dim == mmm_cv_cnn_dim(e->net) &&
           e->temperature > 0 && isfinite(e->temperature) &&
           e->crop_grid <= MMM_VPC_CNN_CROPS_MULTI && e->class_sim <= MMM_VPC_CNN_CLASS_MEAN &&
           e->none <= MMM_VPC_CNN_NONE_SOFT && (e->nbg_proto == 0 || e->bg_proto) &&
           e->spread <= MMM_VPC_CNN_SPREAD_PEAK;
}

/* four floats in one SIMD register (GCC / Clang vector extension: SSE on x86-64, NEON on
 * ARM); the scalar form with four accumulators compiled to scalar multiplies at -O2, and
 * mmm-cnn's prototype loop (prototypes x crops x dim, 60 M multiply-adds a frame on a 2 km map
 * at grid 2) is where its time goes */
typedef float mmm_v4f __attribute__((vector_size(16)));

float mmm_vpc_cnn_dot(const float *a, const float *b, uint32_t n)
{
    mmm_v4f s0 = {0, 0, 0, 0}, s1 = {0, 0, 0, 0};
    uint32_t k = 0;
    for (; k + 8 <= n; k += 8) {
        mmm_v4f a0, a1, b0, b1; /* unaligned loads */
        memcpy(&a0, a + k, sizeof a0);
        memcpy(&a1, a + k + 4, sizeof a1);
        memcpy(&b0, b + k, sizeof b0);
        memcpy(&b1, b + k + 4, sizeof b1);
        s0 += a0 * b0;
        s1 += a1 * b1;
    }
    const mmm_v4f t = s0 + s1;
    float r = (t[0] + t[1]) + (t[2] + t[3]);
    for (; k < n; k++)
        r += a[k] * b[k];
    return r;
}

typedef struct vpc_cnn {
    const mmm_vpc_cnn_extra_t *e;
    uint32_t nimages;
    float *qdesc; /**< dim */
} vpc_cnn_t;

static size_t cnn_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    const mmm_vpc_cnn_extra_t *e = cfg->extra;
    if (!mmm_vpc_cnn_extra_ok(e) || !e->image_desc || map->m.nimages <= 0 ||
        e->nimages != (uint32_t)map->m.nimages)
        return 0;
    return mmm_arena_need(sizeof(vpc_cnn_t)) + mmm_arena_need((size_t)e->dim * sizeof(float));
}

static mmm_status_t cnn_init(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                             mmm_arena_t *a)
{
    vpc_cnn_t *s = mmm_arena_alloc(a, sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    s->e = cfg->extra;
    s->nimages = (uint32_t)map->m.nimages;
    s->qdesc = mmm_arena_alloc(a, (size_t)s->e->dim * sizeof(float));
    if (!s->qdesc)
        return MMM_E_NOMEM;
    *self = s;
    return MMM_OK;
}

static mmm_status_t cnn_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_cnn_t *s = self;
    const mmm_vpc_cnn_extra_t *e = s->e;
    mmm_status_t st = mmm_cv_cnn_describe(e->net, &q->gray, NULL, s->qdesc, e->dim);
    if (st != MMM_OK)
        return st;
    float best = -2.0f;
    for (uint32_t i = 0; i < s->nimages; i++) {
        image_scores[i] = mmm_vpc_cnn_dot(e->image_desc + (size_t)i * e->dim, s->qdesc, e->dim);
        if (image_scores[i] > best)
            best = image_scores[i];
    }
    const float inv_t = 1.0f / e->temperature;
    for (uint32_t i = 0; i < s->nimages; i++)
        image_scores[i] = expf((image_scores[i] - best) * inv_t);
    return MMM_OK;
}

static size_t cnn_model_bytes(const void *self)
{
    const vpc_cnn_t *s = self;
    /* one float descriptor per map image (the network itself is shared with the mapper) */
    return (size_t)s->nimages * s->e->dim * sizeof(float);
}

const mmm_vpc_ops_t mmm_vpc_ops_cnn = {"cnn", 0, cnn_mem_size, cnn_init, cnn_score,
                                       cnn_model_bytes};
