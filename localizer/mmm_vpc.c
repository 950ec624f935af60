/* mmm_vpc.c - classifier registry and the generic wrapper (see mmm_vpc.h). */
#include "mmm_vpc.h"

#include <assert.h>
#include <math.h>
#include <string.h>

#include "mmm_vpc_internal.h"

static const mmm_vpc_ops_t *const vpc_builtin[] = {&mmm_vpc_ops_mmmbow, &mmm_vpc_ops_index,
                                                    &mmm_vpc_ops_bow, &mmm_vpc_ops_cnn,
                                                    &mmm_vpc_ops_mmmcnn, &mmm_vpc_ops_ocd};

mmm_vpc_config_t mmm_vpc_config_default(void)
{
    mmm_vpc_config_t c;
    memset(&c, 0, sizeof c);
    c.max_query_desc = 1000;
    c.max_hamming = 64;
    c.ratio = 0.8f;
    c.index_top_k = 0;
    c.index_min_votes = 3;
    c.class_norm_pow = 0.5f;
    c.src_sigma_m = 2.0f;
    c.bg_frames = 0;
    c.bg_k = 2.0f;
    c.geo_box_scale = 0.0f;
    c.geo_min_votes = 2;
    c.none_desc = 1;
    c.none_k = 0.0f;
    c.vote_margin = 0;
    c.match_index = 1; /* indexed: as accurate as exact on the benchmark routes, flat in the map */
    c.index_bucket_cap = 0; /* every probed bucket whole */
    c.index_bucket_cap_k = 0.0f;
    c.index_bucket_sample = 0;
    return c;
}

const mmm_vpc_ops_t *mmm_vpc_find(const char *name)
{
    if (!name)
        return NULL;
    for (size_t i = 0; i < sizeof vpc_builtin / sizeof vpc_builtin[0]; i++)
        if (strcmp(vpc_builtin[i]->name, name) == 0)
            return vpc_builtin[i];
    return NULL;
}

const char *mmm_vpc_names(void) { return "mmm-bow,index,bow,cnn,mmm-cnn,ocd"; }

static int vpc_cfg_ok(const mmm_vpc_config_t *cfg)
{
    return cfg && cfg->max_query_desc > 0 && cfg->max_hamming <= 256 && cfg->ratio > 0 &&
           cfg->ratio <= 1.0f && cfg->class_norm_pow >= 0 && cfg->class_norm_pow <= 2 &&
           cfg->src_sigma_m >= 0 && isfinite(cfg->src_sigma_m) && cfg->match_index <= 1 &&
           cfg->vote_margin <= 1 && cfg->index_bucket_cap_k >= 0 &&
           cfg->index_bucket_cap_k <= 1e6f && cfg->index_bucket_sample <= 1;
}

size_t mmm_vpc_mem_size(const mmm_vpc_ops_t *ops, const mmm_map_t *map,
                        const mmm_vpc_config_t *cfg)
{
    if (!ops || !map || !vpc_cfg_ok(cfg) || map->m.nimages <= 0)
        return 0;
    if (cfg->match_index == 1 && map->m.ndesc > (int64_t)MMM_VPC_MIH_MAX_DESC)
        return 0; /* the tables' 32-bit offsets cannot address it */
    size_t n = ops->mem_size(map, cfg);
    return n ? n + MMM_ARENA_ALIGN : 0;
}

mmm_status_t mmm_vpc_init(mmm_vpc_t *v, const mmm_vpc_ops_t *ops, const mmm_map_t *map,
                          const mmm_vpc_config_t *cfg, void *mem, size_t len)
{
    if (!v || !ops || !map || !mem)
        return MMM_E_INVAL;
    memset(v, 0, sizeof *v);
    size_t need = mmm_vpc_mem_size(ops, map, cfg);
    if (need == 0)
        return MMM_E_INVAL;
    if (len < need)
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    mmm_status_t st = ops->init(&v->self, map, cfg, &a);
    if (st != MMM_OK)
        return st;
    v->ops = ops;
    v->map = map;
    v->cfg = *cfg;
    return MMM_OK;
}

mmm_status_t mmm_vpc_score(mmm_vpc_t *v, const mmm_vpc_query_t *q, float *image_scores)
{
    assert(v && v->ops);
    if (!q || !image_scores || q->norb > v->cfg.max_query_desc ||
        (q->norb > 0 && !q->orb_desc))
        return MMM_E_INVAL;
    mmm_status_t st = v->ops->score(v->self, q, image_scores);
    if (st == MMM_OK)
        v->scored++;
    return st;
}

size_t mmm_vpc_model_bytes(const mmm_vpc_t *v)
{
    return (v && v->ops && v->ops->model_bytes) ? v->ops->model_bytes(v->self) : 0;
}

void mmm_vpc_fini(mmm_vpc_t *v)
{
    if (v)
        memset(v, 0, sizeof *v);
}

double mmm_vpc_spread_sum(const mmm_map_t *map, uint32_t c, double s0_m, double inv2s2)
{
    const mmm_msg_map_t *m = &map->m;
    double sum = 0;
    for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++) {
        double ds = m->image_s_m[m->inv_images[k]] - s0_m;
        sum += exp(-ds * ds * inv2s2);
    }
    return sum;
}

void mmm_vpc_spread_add(const mmm_map_t *map, uint32_t c, double s0_m, double inv2s2, double v,
                        float *image_scores)
{
    const mmm_msg_map_t *m = &map->m;
    for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++) {
        double ds = m->image_s_m[m->inv_images[k]] - s0_m;
        image_scores[m->inv_images[k]] += (float)(v * exp(-ds * ds * inv2s2));
    }
}
