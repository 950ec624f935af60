/* mmm_vpc_mmmbow.c - the MMM-BOW classifier: ORB of the live image against the segment
 * classes' ORB descriptors from the map (see mmm_vpc.h). */
#include <assert.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "mmm_vpc_internal.h"

/* match_index 1 scratch: probes of one query descriptor, candidates per fold, prefetch
 * distance (candidates) */
#define MIH_PROBES (MMM_VPC_MIH_TABLES * (MMM_VPC_MIH_MAX_BITS + 1))
#define MIH_CHUNK 1024u
#define MIH_AHEAD 8u
_Static_assert((2 * MIH_PROBES + MIH_CHUNK) * sizeof(uint32_t) == MMM_VPC_MIH_SCRATCH_BYTES,
               "mmm_vpc.h documents the scratch");

uint32_t mmm_vpc_votes_index_bits(uint32_t ndesc)
{
    uint32_t t = MMM_VPC_MIH_MIN_BITS; /* ceil(log2 ndesc): 0.5..1 descriptor a bucket */
    while (t < MMM_VPC_MIH_MAX_BITS && ((uint64_t)1 << t) < ndesc)
        t++;
    return t;
}

size_t mmm_vpc_votes_index_mem_size(uint32_t ndesc)
{
    const size_t nb = (size_t)1 << mmm_vpc_votes_index_bits(ndesc);
    return mmm_arena_need(MMM_VPC_MIH_TABLES * (nb + 1) * sizeof(uint32_t)) +
           mmm_arena_need(MMM_VPC_MIH_TABLES * (size_t)ndesc * sizeof(uint32_t) + 4) +
           mmm_arena_need((size_t)ndesc * sizeof(uint32_t) + 4) +
           2 * mmm_arena_need(MIH_PROBES * sizeof(uint32_t)) +
           mmm_arena_need(MIH_CHUNK * sizeof(uint32_t));
}

size_t mmm_vpc_votes_mem_size(const mmm_map_t *map, const mmm_vpc_config_t *cfg)
{
    size_t nd = (size_t)map->m.ndesc + (cfg->none_desc ? (size_t)map->m.nbg_desc : 0),
           nc = (size_t)map->m.nclasses;
    return mmm_arena_need(nd * MMM_VPC_DESC_BYTES + 1) + mmm_arena_need(nd * 4 + 4) +
           6 * mmm_arena_need(nc * sizeof(float) + 4) +
           3 * mmm_arena_need((size_t)cfg->max_query_desc * sizeof(uint32_t)) +
           mmm_arena_need((size_t)cfg->max_query_desc * sizeof(float)) +
           (cfg->match_index == 1 ? mmm_vpc_votes_index_mem_size((uint32_t)nd) : 0);
}

/* Key j of a descriptor: bits 16j .. 16j + w - 1 (cyclic over the 256), w = max(16, t), i.e.
 * the 16-bit substring j (bytes 2j, 2j+1) plus the low w - 16 bits of substring j + 1. */
static inline uint32_t mih_key(const uint8_t *d, uint32_t j, uint32_t w)
{
    const uint32_t j2 = (j + 1) % MMM_VPC_MIH_TABLES;
    const uint32_t lo = (uint32_t)d[2 * j] | (uint32_t)d[2 * j + 1] << 8;
    const uint32_t hi = (uint32_t)d[2 * j2] | (uint32_t)d[2 * j2 + 1] << 8;
    return lo | (hi & ((1u << (w - MMM_VPC_MIH_SUB_BITS)) - 1u)) << MMM_VPC_MIH_SUB_BITS;
}

/* Bucket of a key of w bits: the key itself when t = w, else its Fibonacci hash to t bits. */
static inline uint32_t mih_bucket(uint32_t key, uint32_t w, uint32_t t)
{
    return t >= w ? key : (uint32_t)(key * 0x9E3779B1u) >> (32u - t);
}

/* File every class descriptor in the MMM_VPC_MIH_TABLES tables: per table a counting sort
 * by bucket (counts, inclusive prefix sums = bucket ends, then a backward fill that leaves
 * the bucket starts and ascending ids within each bucket). */
static void mih_build(mmm_vpc_votes_t *vt)
{
    const uint32_t t = vt->mih_bits, w = vt->mih_key_bits, nb = 1u << t, nd = vt->ndesc;
    for (uint32_t j = 0; j < MMM_VPC_MIH_TABLES; j++) {
        uint32_t *beg = vt->mih_begin + (size_t)j * (nb + 1);
        uint32_t *ids = vt->mih_ids + (size_t)j * nd;
        memset(beg, 0, (size_t)(nb + 1) * sizeof(uint32_t));
        for (uint32_t d = 0; d < nd; d++)
            beg[mih_bucket(mih_key(vt->desc + (size_t)d * MMM_VPC_DESC_BYTES, j, w), w, t)]++;
        for (uint32_t b = 1; b < nb; b++)
            beg[b] += beg[b - 1];
        beg[nb] = nd;
        for (uint32_t d = nd; d-- > 0;)
            ids[--beg[mih_bucket(mih_key(vt->desc + (size_t)d * MMM_VPC_DESC_BYTES, j, w), w,
                                 t)]] = d;
    }
}

mmm_status_t mmm_vpc_votes_init(mmm_vpc_votes_t *vt, const mmm_map_t *map,
                                const mmm_vpc_config_t *cfg, mmm_arena_t *a)
{
    memset(vt, 0, sizeof *vt);
    vt->map = map;
    vt->cfg = *cfg;
    vt->nclasses = (uint32_t)map->m.nclasses;
    vt->nclass_desc = (uint32_t)map->m.ndesc;
    vt->ndesc = vt->nclass_desc + (cfg->none_desc ? (uint32_t)map->m.nbg_desc : 0u);
    vt->none_votes = 0;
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
    vt->mw = mmm_arena_alloc(a, (size_t)cfg->max_query_desc * sizeof(float));
    if (!vt->desc || !vt->desc_class || !vt->votes || !vt->norm || !vt->bg || !vt->gain ||
        !vt->box_w || !vt->box_h || !vt->match || !vt->mq || !vt->gsel || !vt->mw)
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
    for (uint32_t b = 0, d = vt->nclass_desc; d < vt->ndesc; b++, d++) {
        memcpy(vt->desc + (size_t)d * MMM_VPC_DESC_BYTES, map->m.bg_desc[b], MMM_VPC_DESC_BYTES);
        vt->desc_class[d] = vt->nclasses; /* "none of the classes" */
    }
    if (cfg->match_index == 1) {
        const size_t nb = (size_t)1 << mmm_vpc_votes_index_bits(vt->ndesc);
        vt->mih_bits = mmm_vpc_votes_index_bits(vt->ndesc);
        vt->mih_key_bits =
            vt->mih_bits > MMM_VPC_MIH_SUB_BITS ? vt->mih_bits : MMM_VPC_MIH_SUB_BITS;
        vt->mih_begin = mmm_arena_alloc(a, MMM_VPC_MIH_TABLES * (nb + 1) * sizeof(uint32_t));
        vt->mih_ids =
            mmm_arena_alloc(a, MMM_VPC_MIH_TABLES * (size_t)vt->ndesc * sizeof(uint32_t) + 4);
        vt->mih_seen = mmm_arena_alloc(a, (size_t)vt->ndesc * sizeof(uint32_t) + 4);
        vt->mih_probe = mmm_arena_alloc(a, MIH_PROBES * sizeof(uint32_t));
        vt->mih_start = mmm_arena_alloc(a, MIH_PROBES * sizeof(uint32_t));
        vt->mih_cand = mmm_arena_alloc(a, MIH_CHUNK * sizeof(uint32_t));
        if (!vt->mih_begin || !vt->mih_ids || !vt->mih_seen || !vt->mih_probe ||
            !vt->mih_start || !vt->mih_cand)
            return MMM_E_NOMEM;
        mih_build(vt);
        vt->mih_epoch = 0; /* mih_seen is zero-filled by the arena: nothing seen */
        vt->mih_cap = cfg->index_bucket_cap;
        if (vt->mih_cap == 0 && cfg->index_bucket_cap_k > 0) /* B = ceil(k t), at least 1 */
            vt->mih_cap = (uint32_t)ceil((double)cfg->index_bucket_cap_k * vt->mih_bits);
        vt->mih_capped = 0;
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
            vt->mw[keep] = vt->mw[j];
            vt->match[keep++] = vt->match[j];
        }
    vt->nmatch = keep;
}

#define VOTES_NONE 1000u /* "no distance yet": above any Hamming distance */

/* The running nearest (d1, class c1, descriptor best) and nearest of another class (d2) of
 * one query descriptor. */
typedef struct votes_nn {
    uint32_t d1, d2, c1, best;
} votes_nn_t;

/* Fold candidate cand[0..n) into nn (each measured once: epoch stamps). The update does not
 * depend on the order the candidates come in: the nearest is the lowest (distance, id), as
 * the exact scan's first minimum. Prefetches MIH_AHEAD candidates ahead: the lookups are
 * random reads of the stamps and descriptors. */
static void mih_fold(mmm_vpc_votes_t *vt, const uint8_t *qd, const uint32_t *cand, uint32_t n,
                     votes_nn_t *nn, uint64_t *ncand)
{
    const uint32_t ep = vt->mih_epoch;
    for (uint32_t i = 0; i < n; i++) {
        if (i + MIH_AHEAD < n) {
            __builtin_prefetch(vt->mih_seen + cand[i + MIH_AHEAD]);
            __builtin_prefetch(vt->desc + (size_t)cand[i + MIH_AHEAD] * MMM_VPC_DESC_BYTES);
        }
        const uint32_t d = cand[i];
        if (vt->mih_seen[d] == ep)
            continue;
        vt->mih_seen[d] = ep;
        (*ncand)++;
        const uint32_t h = mmm_vpc_hamming(qd, vt->desc + (size_t)d * MMM_VPC_DESC_BYTES);
        if (h >= nn->d2 && h > nn->d1)
            continue;
        const uint32_t c = vt->desc_class[d];
        if (h < nn->d1 || (h == nn->d1 && d < nn->best)) {
            if (c != nn->c1)
                nn->d2 = nn->d1; /* the old nearest is of another class than c */
            nn->d1 = h;
            nn->c1 = c;
            nn->best = d;
        } else if (c != nn->c1 && h < nn->d2) {
            nn->d2 = h;
        }
    }
}

/* match_index 1: d1/c1/best and d2 over the candidates of the multi-index hash (the class
 * descriptors whose key j equals qd's key j or differs from it in one bit, for some j).
 * Staged so that the random reads overlap: every probe's bucket first (mih_probe), then the
 * buckets' ranges, then the candidates in chunks of MIH_CHUNK (mih_cand). With a bucket cap
 * B (mih_cap > 0) a bucket of n > B entries gives none of them (skip) or the B at positions
 * floor(i n / B) (cfg.index_bucket_sample). */
static void votes_nearest_indexed(mmm_vpc_votes_t *vt, const uint8_t *qd, uint32_t *out_d1,
                                  uint32_t *out_d2, uint32_t *out_c1, uint32_t *out_best)
{
    const uint32_t t = vt->mih_bits, w = vt->mih_key_bits, nb = 1u << t, nd = vt->ndesc;
    if (++vt->mih_epoch == 0) { /* wrapped after 2^32 query descriptors: forget the stamps */
        memset(vt->mih_seen, 0, (size_t)nd * sizeof(uint32_t));
        vt->mih_epoch = 1;
    }
    /* 1: the buckets probed, as offsets into mih_begin */
    uint32_t np = 0;
    for (uint32_t j = 0; j < MMM_VPC_MIH_TABLES; j++) {
        const uint32_t key = mih_key(qd, j, w);
        for (uint32_t p = 0; p <= w; p++) { /* p = 0: the key; p > 0: key with bit p-1 flipped */
            const uint32_t o =
                j * (nb + 1) + mih_bucket(p == 0 ? key : key ^ (1u << (p - 1)), w, t);
            vt->mih_probe[np++] = o;
            __builtin_prefetch(vt->mih_begin + o);
        }
    }
    /* 2: their ranges, as offsets into mih_ids (start; the count in mih_probe) */
    const uint32_t cap = vt->mih_cap;
    const int sample = vt->cfg.index_bucket_sample != 0;
    for (uint32_t k = 0; k < np; k++) {
        const uint32_t o = vt->mih_probe[k], j = o / (nb + 1);
        const uint32_t s = vt->mih_begin[o], e = vt->mih_begin[o + 1];
        vt->mih_start[k] = j * nd + s;
        vt->mih_probe[k] = e - s;
        if (cap && e - s > cap) {
            vt->mih_capped++;
            if (!sample)
                continue; /* a stop-word bucket: none of its entries is read */
        }
        __builtin_prefetch(vt->mih_ids + vt->mih_start[k]);
    }
    /* 3: the candidates, a chunk at a time */
    votes_nn_t nn = {VOTES_NONE, VOTES_NONE, UINT32_MAX, 0};
    uint64_t ncand = 0;
    uint32_t nc = 0;
    for (uint32_t k = 0; k < np; k++) {
        const uint32_t *ids = vt->mih_ids + vt->mih_start[k];
        const uint32_t n = vt->mih_probe[k];
        const uint32_t take = cap && n > cap ? (sample ? cap : 0) : n;
        for (uint32_t e = 0; e < take; e++) {
            vt->mih_cand[nc++] = ids[take == n ? e : (uint32_t)((uint64_t)e * n / cap)];
            if (nc == MIH_CHUNK) {
                mih_fold(vt, qd, vt->mih_cand, nc, &nn, &ncand);
                nc = 0;
            }
        }
    }
    mih_fold(vt, qd, vt->mih_cand, nc, &nn, &ncand);
    vt->mih_cand_total += ncand;
    vt->mih_queries++;
    *out_d1 = nn.d1;
    *out_d2 = nn.d2;
    *out_c1 = nn.c1;
    *out_best = nn.best;
}

/* match_index 0: d1/c1/best and d2 over every class descriptor (exact). */
static void votes_nearest_exact(const mmm_vpc_votes_t *vt, const uint8_t *qd, uint32_t *out_d1,
                                uint32_t *out_d2, uint32_t *out_c1, uint32_t *out_best)
{
    uint32_t d1 = VOTES_NONE, d2 = VOTES_NONE, c1 = UINT32_MAX, best = 0;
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
    *out_d1 = d1;
    *out_d2 = d2;
    *out_c1 = c1;
    *out_best = best;
}

void mmm_vpc_votes_compute(mmm_vpc_votes_t *vt, const mmm_vpc_query_t *q)
{
    memset(vt->votes, 0, (size_t)vt->nclasses * sizeof(float));
    vt->nmatch = 0;
    const uint32_t none = VOTES_NONE;
    const uint32_t nq = q->norb < vt->cfg.max_query_desc ? q->norb : vt->cfg.max_query_desc;
    for (uint32_t i = 0; i < nq; i++) {
        const uint8_t *qd = q->orb_desc + (size_t)i * MMM_VPC_DESC_BYTES;
        /* d1: best distance (class c1, descriptor best); d2: best distance of any class
         * other than c1 (none: no other class) */
        uint32_t d1, d2, c1, best;
        if (vt->mih_begin)
            votes_nearest_indexed(vt, qd, &d1, &d2, &c1, &best);
        else
            votes_nearest_exact(vt, qd, &d1, &d2, &c1, &best);
        if (c1 == UINT32_MAX || d1 > vt->cfg.max_hamming)
            continue;
        if (d2 != none && (float)d1 >= vt->cfg.ratio * (float)d2)
            continue;
        if (c1 >= vt->nclasses) { /* background is nearest: none of the classes */
            vt->none_votes++;
            continue;
        }
        const float w = vt->cfg.vote_margin && d2 != none
                            ? 1.0f - (float)d1 / (vt->cfg.ratio * (float)d2)
                            : 1.0f;
        vt->votes[c1] += 1.0f;
        vt->mw[vt->nmatch] = w;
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

void mmm_vpc_votes_confidence(const mmm_vpc_votes_t *vt, float *image_scores, uint32_t nimages)
{
    if (!(vt->cfg.none_k > 0) || nimages == 0)
        return;
    double v = 0, sum = 0;
    for (uint32_t c = 0; c < vt->nclasses; c++)
        v += vt->votes[c];
    for (uint32_t i = 0; i < nimages; i++)
        sum += image_scores[i];
    if (!(sum > 0) || !(v > 0))
        return;
    const double alpha = v / (v + (double)vt->cfg.none_k);
    const double scale = alpha / sum, flat = (1.0 - alpha) / (double)nimages;
    for (uint32_t i = 0; i < nimages; i++)
        image_scores[i] = (float)((double)image_scores[i] * scale + flat);
}

typedef struct vpc_mmmbow {
    mmm_vpc_votes_t vt; /* first: mmm_vpc_index_counts reads it through self */
    float *dscale;   /**< ndesc, or NULL (spread evenly): a match on descriptor d adds
                          dscale[d] * exp(-ds^2 / 2 sigma^2) to each of its class's images, so
                          that the class's total stays norm_c * nimages_c; fixed per map */
    double inv2s2;   /**< 1 / (2 sigma^2) */
    float *cw, *cn;  /**< nclasses scratch (cfg.vote_margin, no dscale; else NULL): each
                          class's sum of match margins and its match count in the last frame */
} vpc_mmmbow_t;

_Static_assert(offsetof(vpc_mmmbow_t, vt) == 0, "mmm_vpc_index_counts reads vt at self");

void mmm_vpc_index_counts(const mmm_vpc_t *v, uint64_t *queries, uint64_t *candidates)
{
    *queries = *candidates = 0;
    if (!v || !v->self || (v->ops != &mmm_vpc_ops_mmmbow && v->ops != &mmm_vpc_ops_index))
        return;
    const mmm_vpc_votes_t *vt = v->self; /* the first member of both classifiers' state */
    *queries = vt->mih_queries;
    *candidates = vt->mih_cand_total;
}

void mmm_vpc_index_cap(const mmm_vpc_t *v, uint32_t *cap, uint64_t *capped_probes)
{
    *cap = 0;
    *capped_probes = 0;
    if (!v || !v->self || (v->ops != &mmm_vpc_ops_mmmbow && v->ops != &mmm_vpc_ops_index))
        return;
    const mmm_vpc_votes_t *vt = v->self; /* as mmm_vpc_index_counts */
    if (!vt->mih_begin)
        return;
    *cap = vt->mih_cap;
    *capped_probes = vt->mih_capped;
}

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
                                     : 0) +
           (cfg->vote_margin && !mmmbow_located(map, cfg)
                ? 2 * mmm_arena_need((size_t)map->m.nclasses * sizeof(float))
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
    s->cw = s->cn = NULL;
    if (cfg->vote_margin && !mmmbow_located(map, cfg)) {
        s->cw = mmm_arena_alloc(a, (size_t)map->m.nclasses * sizeof(float));
        s->cn = mmm_arena_alloc(a, (size_t)map->m.nclasses * sizeof(float));
        if (!s->cw || !s->cn)
            return MMM_E_NOMEM;
    }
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
                                   (double)s->dscale[d] * (double)s->vt.gain[c] *
                                       (double)s->vt.mw[j],
                                   image_scores);
        }
        mmm_vpc_votes_confidence(&s->vt, image_scores, (uint32_t)m->nimages);
        return MMM_OK;
    }
    if (s->vt.cfg.vote_margin) { /* each class's votes times its matches' mean margin */
        for (uint32_t c = 0; c < s->vt.nclasses; c++)
            s->cw[c] = s->cn[c] = 0.0f;
        for (uint32_t j = 0; j < s->vt.nmatch; j++) {
            const uint32_t c = s->vt.desc_class[s->vt.match[j]];
            s->cw[c] += s->vt.mw[j];
            s->cn[c] += 1.0f;
        }
    }
    for (uint32_t c = 0; c < s->vt.nclasses; c++) {
        float v = s->vt.votes[c] * s->vt.norm[c];
        if (s->vt.cfg.vote_margin)
            v = s->cn[c] > 0 ? v * s->cw[c] / s->cn[c] : 0.0f;
        if (v <= 0)
            continue;
        for (uint32_t k = map->inv_begin[c]; k < map->inv_begin[c + 1]; k++)
            image_scores[map->m.inv_images[k]] += v;
    }
    mmm_vpc_votes_confidence(&s->vt, image_scores, (uint32_t)m->nimages);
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
    return (size_t)s->vt.ndesc * MMM_VPC_DESC_BYTES + (size_t)m->ninv * 4 +
           (size_t)m->nclasses * 8 + img_bits;
}

const mmm_vpc_ops_t mmm_vpc_ops_mmmbow = {"mmm-bow", 1, mmmbow_mem_size, mmmbow_init,
                                          mmmbow_score, mmmbow_model_bytes};
