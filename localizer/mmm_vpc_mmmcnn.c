/* mmm_vpc_mmmcnn.c - the PartCNN-style classifier "mmm-cnn": live image crops against the
 * segment classes' CNN prototypes (see mmm_vpc_cnn.h); where the prototypes record their map
 * image, a class's weight is spread around the image of its best-matching prototype; where
 * the map has background prototypes, a frame more like one of them than like any class
 * scores no class. */
#include <math.h>
#include <string.h>

#include "mmm_vpc_cnn.h"
#include "mmm_vpc_cnn_internal.h"
#include "mmm_vpc_internal.h"

#define MMMCNN_MAX_CROPS MMM_VPC_CNN_MAX_CROPS
_Static_assert(MMM_VPC_CNN_MAX_CROPS == 1 + 4 + 9 + 16, "the multi-scale crops");

typedef struct vpc_mmmcnn {
    const mmm_vpc_cnn_extra_t *e;
    const mmm_map_t *map;
    uint32_t dim, nproto, nclasses;
    float *proto;          /**< nproto * dim, contiguous */
    uint32_t *proto_class; /**< nproto */
    float *class_sim;      /**< nclasses */
    float *class_mean;     /**< nclasses * dim normalised prototype means (class_sim MEAN), or
                                NULL */
    float *proto_sim;      /**< nclasses: best single-prototype similarity (picks the image) */
    uint32_t *class_best;  /**< nclasses: prototype of the best similarity */
    uint32_t *proto_image; /**< nproto map images of the prototypes, or NULL (spread evenly) */
    float *pscale;         /**< nproto, with proto_image: a class whose best prototype is p adds
                                weight * pscale[p] * exp(-ds^2 / 2 sigma^2) to each of its
                                images, so that its total stays weight * class_nimages
                                (-1: spread evenly) */
    double inv2s2;         /**< 1 / (2 src_sigma_m^2) */
    float *qdesc;          /**< MMMCNN_MAX_CROPS * dim */
    float *bg;             /**< nbg * dim background prototypes, contiguous, or NULL */
    uint32_t nbg;          /**< background prototypes in use (0: none off or none given) */
    uint64_t none_frames;  /**< frames whose best background similarity >= best class's */
    float *mu_map;         /**< dim: the mean of the map's prototypes (extra.center), or NULL */
    float *mu_live;        /**< dim: running mean of the live crops (extra.center), or NULL */
    float *mu_next;        /**< dim: scratch, this frame's crop mean (extra.center) */
    uint64_t live_frames;  /**< frames folded into mu_live */
    uint32_t center_w;     /**< extra.center as given at init (W > 0 with mu_live) */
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

/* background prototypes in use (extra's with the extra's prototypes, else the map's when
 * they have the descriptor's length): 0 when none is off or there are none that fit */
static uint32_t mmmcnn_nbg(const mmm_map_t *map, const mmm_vpc_cnn_extra_t *e)
{
    if (e->none == MMM_VPC_CNN_NONE_OFF)
        return 0;
    if (e->proto)
        return e->bg_proto ? e->nbg_proto : 0;
    if (map->m.nbg_proto <= 0 || map->m.proto_dim != (int32_t)e->dim)
        return 0;
    return (uint32_t)map->m.nbg_proto;
}

static const float *mmmcnn_bg_row(const mmm_map_t *map, const mmm_vpc_cnn_extra_t *e,
                                  uint32_t b)
{
    return e->proto ? e->bg_proto + (size_t)b * e->dim : map->m.bg_proto[b];
}

/* the prototypes' map images (extra's or map's), or NULL when not recorded */
static const int32_t *mmmcnn_images(const mmm_map_t *map, const mmm_vpc_cnn_extra_t *e)
{
    if (e->proto)
        return e->proto_image;
    return map->m.nproto_image == map->m.nproto ? map->m.proto_image : NULL;
}

/* 1 when a class's weight is spread around its best prototype's image */
static int mmmcnn_located(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    return cfg->src_sigma_m > 0 && mmmcnn_images(map, cfg->extra) != NULL;
}

static size_t mmmcnn_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    const mmm_vpc_cnn_extra_t *e = cfg->extra;
    if (!mmm_vpc_cnn_extra_ok(e) || map->m.nclasses <= 0)
        return 0;
    uint32_t np = mmmcnn_nproto(map, e);
    if (np == 0)
        return 0;
    const int32_t *pimg = mmmcnn_images(map, e);
    for (uint32_t p = 0; p < np; p++) {
        int32_t c = mmmcnn_class_of(map, e, p);
        if (c < 0 || c >= map->m.nclasses)
            return 0;
        if (pimg && (pimg[p] < 0 || pimg[p] >= map->m.nimages))
            return 0; /* the extra's images are not checked by the map parser */
    }
    const int located = mmmcnn_located(map, cfg);
    const size_t nc = (size_t)map->m.nclasses;
    return mmm_arena_need(sizeof(vpc_mmmcnn_t)) +
           (e->class_sim == MMM_VPC_CNN_CLASS_MEAN ? mmm_arena_need(nc * e->dim * sizeof(float))
                                                   : 0) +
           mmm_arena_need(nc * sizeof(float)) +
           mmm_arena_need((size_t)np * e->dim * sizeof(float)) +
           mmm_arena_need((size_t)np * sizeof(uint32_t)) +
           mmm_arena_need((size_t)map->m.nclasses * sizeof(float)) +
           mmm_arena_need((size_t)map->m.nclasses * sizeof(uint32_t)) +
           (located ? mmm_arena_need((size_t)np * sizeof(uint32_t)) +
                          mmm_arena_need((size_t)np * sizeof(float))
                    : 0) +
           mmm_arena_need((size_t)MMMCNN_MAX_CROPS * e->dim * sizeof(float)) +
           mmm_arena_need((size_t)mmmcnn_nbg(map, e) * e->dim * sizeof(float)) +
           (e->center ? 3 * mmm_arena_need((size_t)e->dim * sizeof(float)) : 0);
}

/* v := (v - mu) / |v - mu| (left as v - mu when that is zero) */
static void mmmcnn_center_row(float *v, const float *mu, uint32_t dim)
{
    double n2 = 0;
    for (uint32_t j = 0; j < dim; j++) {
        v[j] -= mu[j];
        n2 += (double)v[j] * v[j];
    }
    if (n2 > 0) {
        float inv = (float)(1.0 / sqrt(n2));
        for (uint32_t j = 0; j < dim; j++)
            v[j] *= inv;
    }
}

/* extra.center: the map's prototypes (class and background) centred on their mean, and the
 * live mean started at it */
static mmm_status_t mmmcnn_center_init(vpc_mmmcnn_t *s, mmm_arena_t *a)
{
    s->mu_map = mmm_arena_alloc(a, (size_t)s->dim * sizeof(float));
    s->mu_live = mmm_arena_alloc(a, (size_t)s->dim * sizeof(float));
    s->mu_next = mmm_arena_alloc(a, (size_t)s->dim * sizeof(float));
    if (!s->mu_map || !s->mu_live || !s->mu_next)
        return MMM_E_NOMEM;
    const uint32_t n = s->nproto + s->nbg;
    for (uint32_t j = 0; j < s->dim; j++) {
        double sum = 0;
        for (uint32_t p = 0; p < s->nproto; p++)
            sum += s->proto[(size_t)p * s->dim + j];
        for (uint32_t b = 0; b < s->nbg; b++)
            sum += s->bg[(size_t)b * s->dim + j];
        s->mu_map[j] = n ? (float)(sum / n) : 0.0f;
    }
    for (uint32_t p = 0; p < s->nproto; p++)
        mmmcnn_center_row(s->proto + (size_t)p * s->dim, s->mu_map, s->dim);
    for (uint32_t b = 0; b < s->nbg; b++)
        mmmcnn_center_row(s->bg + (size_t)b * s->dim, s->mu_map, s->dim);
    memcpy(s->mu_live, s->mu_map, (size_t)s->dim * sizeof(float));
    s->live_frames = 0;
    s->center_w = s->e->center;
    return MMM_OK;
}

/* extra.center: the frame's crops centred on the live mean of the frames before it; then the
 * mean moves towards this frame's crop mean by max(1 / (n + 1 + W / 4), 1 / W) */
static void mmmcnn_center_live(vpc_mmmcnn_t *s, float *qdesc, uint32_t nq)
{
    const double w = (double)s->center_w;
    double alpha = 1.0 / ((double)s->live_frames + 1.0 + w / 4.0);
    if (alpha < 1.0 / w)
        alpha = 1.0 / w;
    for (uint32_t j = 0; j < s->dim; j++) {
        double m = 0;
        for (uint32_t k = 0; k < nq; k++)
            m += qdesc[(size_t)k * s->dim + j];
        s->mu_next[j] = (float)(m / nq);
    }
    for (uint32_t k = 0; k < nq; k++)
        mmmcnn_center_row(qdesc + (size_t)k * s->dim, s->mu_live, s->dim);
    for (uint32_t j = 0; j < s->dim; j++)
        s->mu_live[j] += (float)(alpha * ((double)s->mu_next[j] - (double)s->mu_live[j]));
    s->live_frames++;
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
    s->class_best = mmm_arena_alloc(a, (size_t)s->nclasses * sizeof(uint32_t));
    s->proto_sim = mmm_arena_alloc(a, (size_t)s->nclasses * sizeof(float));
    s->qdesc = mmm_arena_alloc(a, (size_t)MMMCNN_MAX_CROPS * s->dim * sizeof(float));
    if (!s->proto || !s->proto_class || !s->class_sim || !s->class_best || !s->proto_sim ||
        !s->qdesc)
        return MMM_E_NOMEM;
    for (uint32_t p = 0; p < s->nproto; p++) {
        const float *src = e->proto ? e->proto + (size_t)p * s->dim : map->m.proto[p];
        memcpy(s->proto + (size_t)p * s->dim, src, (size_t)s->dim * sizeof(float));
        s->proto_class[p] = (uint32_t)mmmcnn_class_of(map, e, p);
    }
    s->nbg = mmmcnn_nbg(map, e);
    s->bg = NULL;
    s->none_frames = 0;
    if (s->nbg > 0) {
        s->bg = mmm_arena_alloc(a, (size_t)s->nbg * s->dim * sizeof(float));
        if (!s->bg)
            return MMM_E_NOMEM;
        for (uint32_t b = 0; b < s->nbg; b++)
            memcpy(s->bg + (size_t)b * s->dim, mmmcnn_bg_row(map, e, b),
                   (size_t)s->dim * sizeof(float));
    }
    s->mu_map = s->mu_live = s->mu_next = NULL;
    if (e->center) {
        mmm_status_t st = mmmcnn_center_init(s, a);
        if (st != MMM_OK)
            return st;
    }
    s->class_mean = NULL;
    if (e->class_sim == MMM_VPC_CNN_CLASS_MEAN) {
        s->class_mean = mmm_arena_alloc(a, (size_t)s->nclasses * s->dim * sizeof(float));
        if (!s->class_mean)
            return MMM_E_NOMEM;
        memset(s->class_mean, 0, (size_t)s->nclasses * s->dim * sizeof(float));
        for (uint32_t p = 0; p < s->nproto; p++) {
            float *d = s->class_mean + (size_t)s->proto_class[p] * s->dim;
            const float *src = s->proto + (size_t)p * s->dim;
            for (uint32_t j = 0; j < s->dim; j++)
                d[j] += src[j];
        }
        for (uint32_t c = 0; c < s->nclasses; c++) {
            float *d = s->class_mean + (size_t)c * s->dim;
            double n2 = 0;
            for (uint32_t j = 0; j < s->dim; j++)
                n2 += (double)d[j] * d[j];
            if (n2 > 0) {
                float inv = (float)(1.0 / sqrt(n2));
                for (uint32_t j = 0; j < s->dim; j++)
                    d[j] *= inv;
            }
        }
    }
    s->proto_image = NULL;
    s->pscale = NULL;
    if (mmmcnn_located(map, cfg)) {
        const mmm_msg_map_t *m = &map->m;
        const int32_t *pimg = mmmcnn_images(map, e);
        s->proto_image = mmm_arena_alloc(a, (size_t)s->nproto * sizeof(uint32_t));
        s->pscale = mmm_arena_alloc(a, (size_t)s->nproto * sizeof(float));
        if (!s->proto_image || !s->pscale)
            return MMM_E_NOMEM;
        s->inv2s2 = 1.0 / (2.0 * (double)cfg->src_sigma_m * (double)cfg->src_sigma_m);
        for (uint32_t p = 0; p < s->nproto; p++) {
            uint32_t c = s->proto_class[p];
            s->proto_image[p] = (uint32_t)pimg[p];
            double sum = mmm_vpc_spread_sum(map, c, m->image_s_m[pimg[p]], s->inv2s2);
            /* sum == 0 (a prototype far from every image of its class: not one that
             * mmm-cnnproto writes) falls back to spreading evenly (-1) */
            const double nimg = (double)(map->inv_begin[c + 1] - map->inv_begin[c]);
            if (!(sum > 0))
                s->pscale[p] = -1.0f;
            else if (e->spread == MMM_VPC_CNN_SPREAD_PEAK)
                s->pscale[p] = 1.0f; /* w at the best image, the Gaussian around it */
            else
                s->pscale[p] = (float)(nimg / sum); /* the class's total stays w x nimg */
        }
    }
    *self = s;
    return MMM_OK;
}

static mmm_status_t mmmcnn_score(void *self, const mmm_vpc_query_t *q, float *image_scores)
{
    vpc_mmmcnn_t *s = self;
    const mmm_vpc_cnn_extra_t *e = s->e;
    uint32_t nc = mmm_vpc_cnn_crops(q->gray.width, q->gray.height, e->crop_grid, s->crops);
    if (e->one_pass) {
        mmm_status_t st = mmm_cv_cnn_describe_regions(e->net, &q->gray, s->crops, nc, s->qdesc,
                                                      s->dim);
        if (st != MMM_OK)
            return st;
        return mmm_vpc_mmmcnn_score_desc(s, s->qdesc, nc, image_scores);
    }
    for (uint32_t k = 0; k < nc; k++) {
        mmm_status_t st = mmm_cv_cnn_describe(e->net, &q->gray, s->crops + 4 * k,
                                              s->qdesc + (size_t)k * s->dim, s->dim);
        if (st != MMM_OK)
            return st;
    }
    return mmm_vpc_mmmcnn_score_desc(s, s->qdesc, nc, image_scores);
}

/* none = soft: the share alpha of one unit on the class scores (rescaled to sum alpha), the
 * rest flat; scores that are all zero (no class scored) become flat */
static void mmmcnn_soft_none(float *image_scores, uint32_t nimages, double alpha)
{
    double sum = 0;
    for (uint32_t i = 0; i < nimages; i++)
        sum += image_scores[i];
    if (!(sum > 0))
        alpha = 0;
    const double scale = alpha > 0 ? alpha / sum : 0, flat = (1.0 - alpha) / (double)nimages;
    for (uint32_t i = 0; i < nimages; i++)
        image_scores[i] = (float)((double)image_scores[i] * scale + flat);
}

mmm_status_t mmm_vpc_mmmcnn_score_desc(void *self, const float *qdesc, uint32_t nq,
                                       float *image_scores)
{
    vpc_mmmcnn_t *s = self;
    if (!s || !qdesc || !image_scores || nq == 0 || nq > MMMCNN_MAX_CROPS)
        return MMM_E_INVAL;
    if (s->mu_live) { /* extra.center: centred copies in the scratch rows */
        if (qdesc != s->qdesc)
            memmove(s->qdesc, qdesc, (size_t)nq * s->dim * sizeof(float));
        mmmcnn_center_live(s, s->qdesc, nq);
        qdesc = s->qdesc;
    }
    const mmm_map_t *map = s->map;
    const mmm_msg_map_t *m = &map->m;
    for (uint32_t c = 0; c < s->nclasses; c++) {
        s->proto_sim[c] = -2.0f;
        s->class_best[c] = 0;
    }
    /* the best single prototype per class (its image locates the class's score) */
    for (uint32_t p = 0; p < s->nproto; p++) {
        const float *pd = s->proto + (size_t)p * s->dim;
        uint32_t c = s->proto_class[p];
        for (uint32_t k = 0; k < nq; k++) {
            float v = mmm_vpc_cnn_dot(pd, qdesc + (size_t)k * s->dim, s->dim);
            if (v > s->proto_sim[c]) {
                s->proto_sim[c] = v;
                s->class_best[c] = p;
            }
        }
    }
    /* the class similarity: that prototype's, or the class mean's (classes without
     * prototypes stay at -2) */
    float best = -2.0f;
    for (uint32_t c = 0; c < s->nclasses; c++) {
        s->class_sim[c] = s->proto_sim[c];
        if (s->class_mean && s->proto_sim[c] > -1.5f) {
            s->class_sim[c] = -2.0f;
            for (uint32_t k = 0; k < nq; k++) {
                float v = mmm_vpc_cnn_dot(s->class_mean + (size_t)c * s->dim,
                                          qdesc + (size_t)k * s->dim, s->dim);
                if (v > s->class_sim[c])
                    s->class_sim[c] = v;
            }
        }
        if (s->class_sim[c] > best)
            best = s->class_sim[c];
    }
    const float inv_t = 1.0f / s->e->temperature;
    memset(image_scores, 0, (size_t)m->nimages * sizeof(float));
    /* "none of the classes": the best background similarity over the crops */
    float bsim = -2.0f;
    for (uint32_t b = 0; b < s->nbg; b++)
        for (uint32_t k = 0; k < nq; k++) {
            float v = mmm_vpc_cnn_dot(s->bg + (size_t)b * s->dim, qdesc + (size_t)k * s->dim,
                                      s->dim);
            if (v > bsim)
                bsim = v;
        }
    if (s->nbg > 0 && bsim >= best) {
        s->none_frames++;
        if (s->e->none == MMM_VPC_CNN_NONE_HARD)
            return MMM_OK; /* all zero: the MCL's flat update */
    }
    for (uint32_t c = 0; c < s->nclasses; c++) {
        if (s->class_sim[c] < -1.5f)
            continue; /* a class without prototypes */
        float w = expf((s->class_sim[c] - best) * inv_t);
        if (s->proto_image && s->pscale[s->class_best[c]] >= 0) {
            /* around the image of the best-matching prototype; the class total is unchanged */
            uint32_t p = s->class_best[c];
            mmm_vpc_spread_add(map, c, m->image_s_m[s->proto_image[p]], s->inv2s2,
                               (double)w * s->pscale[p], image_scores);
            continue;
        }
        for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++)
            image_scores[m->inv_images[k]] += w;
    }
    if (s->nbg > 0 && s->e->none == MMM_VPC_CNN_NONE_SOFT)
        mmmcnn_soft_none(image_scores, (uint32_t)m->nimages,
                         1.0 / (1.0 + exp((double)(bsim - best) * (double)inv_t)));
    return MMM_OK;
}

uint64_t mmm_vpc_mmmcnn_none_frames(const void *self)
{
    const vpc_mmmcnn_t *s = self;
    return s ? s->none_frames : 0;
}

static size_t mmmcnn_model_bytes(const void *self)
{
    const vpc_mmmcnn_t *s = self;
    const mmm_msg_map_t *m = &s->map->m;
    /* prototypes + their class codes + inverted file + per-class counts, and where the
     * prototypes' images are used, one image index per prototype (ceil(log2 nimages) bits) */
    size_t img_bytes = s->proto_image ? mmm_map_packed_bytes(s->nproto,
                                                             mmm_map_class_bits((uint32_t)m->nimages))
                                      : 0;
    /* plus the background prototypes in use; a prototype is dim floats, or (the map's int8
     * prototypes, format 7) dim bytes and its scale */
    const size_t row = (!s->e->proto && m->proto_qdim > 0) ? (size_t)s->dim + sizeof(float)
                                                           : (size_t)s->dim * sizeof(float);
    return (size_t)s->nproto * row + (size_t)s->nproto * 4 + (size_t)m->ninv * 4 +
           (size_t)m->nclasses * 4 + img_bytes + (size_t)s->nbg * row;
}

const mmm_vpc_ops_t mmm_vpc_ops_mmmcnn = {"mmm-cnn", 0, mmmcnn_mem_size, mmmcnn_init,
                                          mmmcnn_score, mmmcnn_model_bytes};
