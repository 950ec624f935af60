/* mmm_vpc_bow.c - the full-map BOW baseline: ORB words in a vocabulary trained on all map
 * images, TF-IDF, inverted file, L1 score (see mmm_vpc.h, mmm_vocab.h). */
#include <string.h>

#include "mmm_vpc_internal.h"

typedef struct vpc_bow {
    const mmm_vocab_t *voc;
    uint32_t nimages;
    float *qw;          /**< nwords query weights (zero between calls) */
    uint32_t *touched;  /**< max_query_desc words touched by the query */
} vpc_bow_t;

static size_t bow_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    const mmm_vocab_t *v = cfg->vocab;
    if (!v || v->nwords == 0 || !mmm_vocab_matches_map(v, &map->m))
        return 0;
    return mmm_arena_need(sizeof(vpc_bow_t)) + mmm_arena_need((size_t)v->nwords * sizeof(float)) +
           mmm_arena_need((size_t)cfg->max_query_desc * 4);
}

static mmm_status_t bow_init(void **self, const mmm_map_t *map, const mmm_vpc_config_t *cfg,
                             mmm_arena_t *a)
{
    vpc_bow_t *s = mmm_arena_alloc(a, sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    s->voc = cfg->vocab;
    s->nimages = (uint32_t)map->m.nimages;
    s->qw = mmm_arena_alloc(a, (size_t)s->voc->nwords * sizeof(float));
    s->touched = mmm_arena_alloc(a, (size_t)cfg->max_query_desc * 4);
    if (!s->qw || !s->touched)
        return MMM_E_NOMEM;
    *self = s;
    return MMM_OK;
}

static mmm_status_t bow_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_bow_t *s = self;
    const mmm_vocab_t *v = s->voc;
    memset(image_scores, 0, (size_t)s->nimages * sizeof(float));
    uint32_t nt = 0;
    for (uint32_t i = 0; i < q->norb; i++) {
        uint32_t w = mmm_vocab_word(v, q->orb_desc + (size_t)i * MMM_VPC_DESC_BYTES);
        if (w >= v->nwords || v->word_idf[w] <= 0)
            continue;
        if (s->qw[w] == 0)
            s->touched[nt++] = w;
        s->qw[w] += v->word_idf[w];
    }
    double sum = 0;
    for (uint32_t t = 0; t < nt; t++)
        sum += s->qw[s->touched[t]];
    for (uint32_t t = 0; t < nt; t++) {
        uint32_t w = s->touched[t];
        float qv = (float)(s->qw[w] / sum);
        for (uint32_t k = v->post_begin[w]; k < v->post_begin[w + 1]; k++) {
            float dv = v->post_weight[k];
            image_scores[v->post_image[k]] += (qv < dv) ? qv : dv;
        }
        s->qw[w] = 0;
    }
    return MMM_OK;
}

static size_t bow_model_bytes(const void *self)
{
    const vpc_bow_t *s = self;
    return mmm_vocab_file_bytes(s->voc);
}

const mmm_vpc_ops_t mmm_vpc_ops_bow = {"bow", 1, bow_mem_size, bow_init, bow_score,
                                       bow_model_bytes};
