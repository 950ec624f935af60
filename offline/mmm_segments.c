#include "mmm_segments.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void mmm_seg_config_default(mmm_seg_config_t *c)
{
    c->min_traj = MMM_SEG_MIN_TRAJ_DEFAULT;
    c->min_boxes = MMM_SEG_MIN_BOXES_DEFAULT;
    c->min_frames = MMM_SEG_MIN_FRAMES_DEFAULT;
    c->train_min_box_px = MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT;
    c->min_train = 0;
    c->max_span_frames = 0;
    c->train_only = MMM_SEG_TRAIN_ONLY_DEFAULT;
    c->max_ri = MMM_SEG_MAX_RI_DEFAULT;
    c->spread_frames = 0;
}

uint32_t mmm_seg_train_px_for_frame(uint32_t width_px, uint32_t height_px)
{
    if (width_px == 0 || height_px == 0)
        return MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT;
    double f = fmin((double)width_px / MMM_SEG_TRAIN_REF_WIDTH_PX,
                    (double)height_px / MMM_SEG_TRAIN_REF_HEIGHT_PX);
    if (f >= 1.0)
        return MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT;
    double px = floor(f * MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT + 0.5);
    return px < 1.0 ? 1u : (uint32_t)px;
}

mmm_status_t mmm_seg_config_check(const mmm_seg_config_t *c)
{
    if (!c || c->min_traj == 0 || c->min_frames == 0 || c->train_only > 1 ||
        !(c->max_ri >= 0.0 && c->max_ri <= 1.0))
        return MMM_E_INVAL;
    return MMM_OK;
}

void mmm_segments_destroy(mmm_segments_t *s)
{
    if (!s)
        return;
    free(s->classes);
    free(s->entries);
    free(s->vertex_class);
    free(s->label_size);
    free(s);
}

typedef struct seg_pt {
    uint32_t frame, lab;
    float x, y;
} seg_pt_t;

static int cmp_pt(const void *a, const void *b)
{
    const seg_pt_t *p = a, *q = b;
    if (p->frame != q->frame)
        return p->frame < q->frame ? -1 : 1;
    if (p->lab != q->lab)
        return p->lab < q->lab ? -1 : 1;
    return 0;
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return x < y ? -1 : x > y;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

static int cmp_entry(const void *a, const void *b)
{
    const mmm_seg_entry_t *p = a, *q = b;
    if (p->frame != q->frame)
        return p->frame < q->frame ? -1 : 1;
    return p->cls < q->cls ? -1 : p->cls > q->cls;
}

typedef struct seg_lab {
    uint32_t n_traj, n_boxes, n_frames, n_train, first_frame, last_frame;
    uint32_t first_train, last_train;
    int32_t cls;
} seg_lab_t;

/* Images that hold label l under the config (all its images, or its training-size ones). */
static uint32_t lab_held(const seg_lab_t *q, const mmm_seg_config_t *cfg)
{
    return cfg->train_only ? q->n_train : q->n_frames;
}

static uint32_t lab_span(const seg_lab_t *q, const mmm_seg_config_t *cfg)
{
    if (cfg->train_only)
        return q->n_train ? q->last_train - q->first_train + 1 : 0;
    return q->last_frame - q->first_frame + 1;
}

typedef struct seg_rank {
    double strength;
    uint32_t held, lab;
} seg_rank_t;

static int cmp_rank(const void *a, const void *b)
{
    const seg_rank_t *p = a, *q = b;
    if (p->strength != q->strength)
        return p->strength > q->strength ? -1 : 1;
    if (p->held != q->held)
        return p->held < q->held ? -1 : 1;
    return p->lab < q->lab ? -1 : p->lab > q->lab;
}

/* Keep the strongest of the C candidates in order[] within the R_i budget; compacts order[]
 * and returns the new count, or UINT32_MAX when out of memory. pts are grouped by (frame,
 * label). */
static uint32_t seg_budget(const seg_pt_t *pts, uint32_t npts, const seg_lab_t *L, uint32_t nl,
                           uint32_t n_frames, const mmm_seg_config_t *cfg, uint32_t *order,
                           uint32_t C)
{
    uint32_t limit = (uint32_t)floor(cfg->max_ri * (double)n_frames + 1e-9);
    seg_rank_t *rk = malloc(((size_t)C + 1) * sizeof *rk);
    uint32_t *beg = calloc((size_t)nl + 2, sizeof *beg);
    uint32_t *frames = NULL;
    uint8_t *used = calloc((size_t)n_frames + 1, 1);
    int32_t *tmp_cls = malloc(((size_t)nl + 1) * sizeof *tmp_cls); /* candidate rank per label */
    if (!rk || !beg || !used || !tmp_cls) {
        free(rk);
        free(beg);
        free(used);
        free(tmp_cls);
        return UINT32_MAX;
    }
    for (uint32_t l = 0; l < nl; l++)
        tmp_cls[l] = -1;
    for (uint32_t c = 0; c < C; c++) {
        const seg_lab_t *q = &L[order[c]];
        uint32_t held = lab_held(q, cfg);
        /* strong: the detector finds the object again in the images that hold it */
        rk[c].strength = held ? (double)q->n_boxes / (double)held : 0.0;
        rk[c].held = held;
        rk[c].lab = order[c];
        tmp_cls[order[c]] = (int32_t)c;
        beg[order[c] + 1] = held;
    }
    for (uint32_t l = 0; l < nl; l++)
        beg[l + 1] += beg[l];
    uint32_t kept = 0;
    frames = malloc(((size_t)beg[nl] + 1) * sizeof *frames);
    uint32_t *fill = calloc((size_t)nl + 1, sizeof *fill);
    if (!frames || !fill) {
        kept = UINT32_MAX;
        goto out;
    }
    for (uint32_t i = 0; i < npts;) {
        uint32_t j = i, l = pts[i].lab;
        float x0 = pts[i].x, x1 = pts[i].x, y0 = pts[i].y, y1 = pts[i].y;
        while (j < npts && pts[j].frame == pts[i].frame && pts[j].lab == l) {
            x0 = fminf(x0, pts[j].x);
            x1 = fmaxf(x1, pts[j].x);
            y0 = fminf(y0, pts[j].y);
            y1 = fmaxf(y1, pts[j].y);
            j++;
        }
        int train = x1 - x0 >= (float)cfg->train_min_box_px &&
                    y1 - y0 >= (float)cfg->train_min_box_px;
        if (tmp_cls[l] >= 0 && (train || !cfg->train_only) && fill[l] < beg[l + 1] - beg[l])
            frames[beg[l] + fill[l]++] = pts[i].frame;
        i = j;
    }
    qsort(rk, C, sizeof *rk, cmp_rank);
    uint32_t nused = 0;
    /* spread: per stretch of spread_frames images, its strongest held class first
     * (rk[r].held = UINT32_MAX marks a taken rank) */
    const uint32_t S = cfg->spread_frames;
    for (uint32_t b0 = 0; S > 0 && b0 < n_frames; b0 += S) {
        for (uint32_t r = 0; r < C; r++) {
            uint32_t l = rk[r].lab, add = 0, in = 0;
            if (rk[r].held == UINT32_MAX)
                continue;
            for (uint32_t k = beg[l]; k < beg[l] + fill[l]; k++) {
                add += !used[frames[k]];
                in |= frames[k] >= b0 && frames[k] - b0 < S;
            }
            if (!in || nused + add > limit)
                continue;
            for (uint32_t k = beg[l]; k < beg[l] + fill[l]; k++)
                if (!used[frames[k]]) {
                    used[frames[k]] = 1;
                    nused++;
                }
            rk[r].held = UINT32_MAX;
            order[kept++] = l;
            break;
        }
    }
    for (uint32_t r = 0; r < C; r++) {
        uint32_t l = rk[r].lab, add = 0;
        if (rk[r].held == UINT32_MAX)
            continue;
        for (uint32_t k = beg[l]; k < beg[l] + fill[l]; k++)
            add += !used[frames[k]];
        if (nused + add > limit)
            continue;
        for (uint32_t k = beg[l]; k < beg[l] + fill[l]; k++)
            if (!used[frames[k]]) {
                used[frames[k]] = 1;
                nused++;
            }
        order[kept++] = l;
    }
out:
    free(rk);
    free(beg);
    free(used);
    free(frames);
    free(fill);
    free(tmp_cls);
    return kept;
}


/* Integer pixel range of a box clipped to [0, lim). */
static void px_range(float a, float len, int32_t lim, int32_t *lo, int32_t *hi)
{
    double l = floor((double)a), h = ceil((double)a + (double)len);
    if (l < 0)
        l = 0;
    if (h > lim)
        h = lim;
    if (h < l)
        h = l;
    *lo = (int32_t)l;
    *hi = (int32_t)h;
}

/* Union area (px) of the entries [b, e) that pass `train_only`, on a w x h image. */
static double union_area(const mmm_seg_entry_t *en, uint32_t b, uint32_t e, int train_only,
                         int32_t w, int32_t h, uint8_t **mask, size_t *mask_cap)
{
    int32_t bx0 = INT32_MAX, by0 = INT32_MAX, bx1 = 0, by1 = 0;
    uint32_t cnt = 0;
    double single = 0.0;
    for (uint32_t k = b; k < e; k++) {
        if (train_only && !en[k].train)
            continue;
        int32_t x0, x1, y0, y1;
        px_range(en[k].x_px, en[k].w_px, w, &x0, &x1);
        px_range(en[k].y_px, en[k].h_px, h, &y0, &y1);
        if (x1 <= x0 || y1 <= y0)
            continue;
        cnt++;
        single = (double)(x1 - x0) * (double)(y1 - y0);
        if (x0 < bx0) bx0 = x0;
        if (y0 < by0) by0 = y0;
        if (x1 > bx1) bx1 = x1;
        if (y1 > by1) by1 = y1;
    }
    if (cnt == 0)
        return 0.0;
    if (cnt == 1)
        return single;
    size_t bw = (size_t)(bx1 - bx0), bh = (size_t)(by1 - by0), need = bw * bh;
    if (need > *mask_cap) {
        uint8_t *m = realloc(*mask, need);
        if (!m)
            return -1.0;
        *mask = m;
        *mask_cap = need;
    }
    memset(*mask, 0, need);
    for (uint32_t k = b; k < e; k++) {
        if (train_only && !en[k].train)
            continue;
        int32_t x0, x1, y0, y1;
        px_range(en[k].x_px, en[k].w_px, w, &x0, &x1);
        px_range(en[k].y_px, en[k].h_px, h, &y0, &y1);
        for (int32_t y = y0; y < y1; y++)
            memset(*mask + (size_t)(y - by0) * bw + (size_t)(x0 - bx0), 1, (size_t)(x1 - x0));
    }
    size_t area = 0;
    for (size_t i = 0; i < need; i++)
        area += (*mask)[i];
    return (double)area;
}

mmm_status_t mmm_segments_build(const mmm_bgraph_t *g, const uint32_t *labels,
                                const mmm_seg_config_t *cfg, mmm_segments_t **out)
{
    if (!g || !out || (g->n_vertices && !labels))
        return MMM_E_INVAL;
    *out = NULL;
    mmm_status_t st = mmm_seg_config_check(cfg);
    if (st != MMM_OK)
        return st;
    uint32_t n = g->n_vertices;
    mmm_segments_t *s = calloc(1, sizeof *s);
    uint32_t *uniq = malloc(((size_t)n + 1) * sizeof *uniq);
    uint32_t *lab = malloc(((size_t)n + 1) * sizeof *lab);
    seg_pt_t *pts = malloc(((size_t)g->n_edges + 1) * sizeof *pts);
    seg_lab_t *L = NULL;
    uint32_t *order = NULL;
    uint8_t *mask = NULL, *stage = NULL;
    size_t mask_cap = 0;
    st = MMM_E_NOMEM;
    if (!s || !uniq || !lab || !pts)
        goto fail;
    /* Compact the labels: lab[v] in 0..nl-1, in ascending order of the input label. */
    memcpy(uniq, labels, (size_t)n * sizeof *uniq);
    qsort(uniq, n, sizeof *uniq, cmp_u32);
    uint32_t nl = 0;
    for (uint32_t i = 0; i < n; i++)
        if (i == 0 || uniq[i] != uniq[i - 1])
            uniq[nl++] = uniq[i];
    for (uint32_t v = 0; v < n; v++) {
        uint32_t lo = 0, hi = nl;
        while (hi - lo > 1) {
            uint32_t mid = (lo + hi) / 2;
            if (uniq[mid] <= labels[v])
                lo = mid;
            else
                hi = mid;
        }
        lab[v] = lo;
    }
    s->n_labels = nl;
    s->label_size = calloc((size_t)nl + 1, sizeof *s->label_size);
    L = calloc((size_t)nl + 1, sizeof *L);
    s->vertex_class = malloc(((size_t)n + 1) * sizeof *s->vertex_class);
    if (!s->label_size || !L || !s->vertex_class)
        goto fail;
    for (uint32_t v = 0; v < n; v++) {
        s->label_size[lab[v]]++;
        if (v < g->n_traj)
            L[lab[v]].n_traj++;
        else
            L[lab[v]].n_boxes++;
    }
    for (uint32_t l = 0; l < nl; l++)
        L[l].cls = -1;
    /* Points of each label's trajectories, grouped by (frame, label). stage[] marks the
     * images reached by each coverage stage (1: a training-size point group, 2: a candidate
     * class holds it). */
    stage = calloc((size_t)g->n_frames + 1, 1);
    if (!stage)
        goto fail;
    uint32_t n_stage1 = 0, n_stage2 = 0;
    for (uint32_t e = 0; e < g->n_edges; e++) {
        pts[e].frame = mmm_bgraph_vertex_frame(g, g->edge_v[e]);
        pts[e].lab = lab[g->edge_u[e]];
        pts[e].x = g->pt_x_px[e];
        pts[e].y = g->pt_y_px[e];
    }
    qsort(pts, g->n_edges, sizeof *pts, cmp_pt);
    for (uint32_t i = 0; i < g->n_edges;) {
        uint32_t j = i;
        while (j < g->n_edges && pts[j].frame == pts[i].frame && pts[j].lab == pts[i].lab)
            j++;
        seg_lab_t *q = &L[pts[i].lab];
        if (q->n_frames == 0)
            q->first_frame = pts[i].frame;
        q->last_frame = pts[i].frame;
        q->n_frames++;
        float x0 = pts[i].x, x1 = pts[i].x, y0 = pts[i].y, y1 = pts[i].y;
        for (uint32_t k = i; k < j; k++) {
            x0 = fminf(x0, pts[k].x);
            x1 = fmaxf(x1, pts[k].x);
            y0 = fminf(y0, pts[k].y);
            y1 = fmaxf(y1, pts[k].y);
        }
        s->stats.n_groups++;
        if (fminf(x1 - x0, y1 - y0) > s->stats.group_side_max_px)
            s->stats.group_side_max_px = fminf(x1 - x0, y1 - y0);
        if (x1 - x0 >= (float)cfg->train_min_box_px && y1 - y0 >= (float)cfg->train_min_box_px) {
            s->stats.n_groups_train++;
            if (!stage[pts[i].frame]) {
                stage[pts[i].frame] = 1;
                n_stage1++;
            }
            if (q->n_train == 0)
                q->first_train = pts[i].frame;
            q->last_train = pts[i].frame;
            q->n_train++;
        }
        i = j;
    }
    /* Select and order by first frame, then label. */
    order = malloc(((size_t)nl + 1) * sizeof *order);
    if (!order)
        goto fail;
    uint32_t C = 0;
    for (uint32_t l = 0; l < nl; l++) {
        if (L[l].n_traj > s->stats.traj_max)
            s->stats.traj_max = L[l].n_traj;
        s->stats.fail_traj += L[l].n_traj < cfg->min_traj;
        s->stats.fail_boxes += L[l].n_boxes < cfg->min_boxes;
        s->stats.fail_frames += lab_held(&L[l], cfg) < cfg->min_frames;
        s->stats.fail_train += L[l].n_train < cfg->min_train;
        s->stats.fail_span += cfg->max_span_frames != 0 && lab_span(&L[l], cfg) > cfg->max_span_frames;
    }
    for (uint32_t l = 0; l < nl; l++)
        if (L[l].n_traj >= cfg->min_traj && L[l].n_boxes >= cfg->min_boxes &&
            lab_held(&L[l], cfg) >= cfg->min_frames && L[l].n_train >= cfg->min_train &&
            (cfg->max_span_frames == 0 || lab_span(&L[l], cfg) <= cfg->max_span_frames))
            order[C++] = l;
    {
        /* stage 2: the images the candidates hold (under the presence rule) */
        uint8_t *cand = calloc((size_t)nl + 1, 1);
        if (!cand)
            goto fail;
        for (uint32_t c = 0; c < C; c++)
            cand[order[c]] = 1;
        for (uint32_t i = 0; i < g->n_edges;) {
            uint32_t j = i;
            float x0 = pts[i].x, x1 = pts[i].x, y0 = pts[i].y, y1 = pts[i].y;
            while (j < g->n_edges && pts[j].frame == pts[i].frame && pts[j].lab == pts[i].lab) {
                x0 = fminf(x0, pts[j].x);
                x1 = fmaxf(x1, pts[j].x);
                y0 = fminf(y0, pts[j].y);
                y1 = fmaxf(y1, pts[j].y);
                j++;
            }
            int train = x1 - x0 >= (float)cfg->train_min_box_px &&
                        y1 - y0 >= (float)cfg->train_min_box_px;
            if (cand[pts[i].lab] && (train || !cfg->train_only) && stage[pts[i].frame] < 2) {
                stage[pts[i].frame] = 2;
                n_stage2++;
            }
            i = j;
        }
        free(cand);
        s->stats.n_candidates = C;
        s->stats.r_i_trainsize = g->n_frames ? (double)n_stage1 / g->n_frames : 0.0;
        s->stats.r_i_candidates = g->n_frames ? (double)n_stage2 / g->n_frames : 0.0;
    }
    if (cfg->max_ri > 0.0) {
        uint32_t kept = seg_budget(pts, g->n_edges, L, nl, g->n_frames, cfg, order, C);
        if (kept == UINT32_MAX)
            goto fail;
        C = kept;
    }
    {
        uint64_t *key = malloc(((size_t)C + 1) * sizeof *key);
        if (!key)
            goto fail;
        for (uint32_t c = 0; c < C; c++)
            key[c] = ((uint64_t)L[order[c]].first_frame << 32) | order[c];
        qsort(key, C, sizeof *key, cmp_u64);
        for (uint32_t c = 0; c < C; c++)
            order[c] = (uint32_t)key[c];
        free(key);
    }
    s->n_classes = C;
    s->classes = calloc((size_t)C + 1, sizeof *s->classes);
    if (!s->classes)
        goto fail;
    for (uint32_t c = 0; c < C; c++) {
        L[order[c]].cls = (int32_t)c;
        mmm_seg_class_t *k = &s->classes[c];
        k->label = uniq[order[c]];
        k->n_traj = L[order[c]].n_traj;
        k->n_boxes = L[order[c]].n_boxes;
        k->n_frames = lab_held(&L[order[c]], cfg);
        k->first_frame = cfg->train_only ? L[order[c]].first_train : L[order[c]].first_frame;
        k->last_frame = cfg->train_only ? L[order[c]].last_train : L[order[c]].last_frame;
        if (c == 0 || k->first_frame < s->stats.first_class_frame)
            s->stats.first_class_frame = k->first_frame;
        if (k->last_frame > s->stats.last_class_frame)
            s->stats.last_class_frame = k->last_frame;
    }
    for (uint32_t v = 0; v < n; v++)
        s->vertex_class[v] = L[lab[v]].cls;
    /* Entries of the kept classes. */
    uint32_t ne = 0;
    for (uint32_t i = 0; i < g->n_edges;) {
        uint32_t j = i;
        while (j < g->n_edges && pts[j].frame == pts[i].frame && pts[j].lab == pts[i].lab)
            j++;
        if (L[pts[i].lab].cls >= 0)
            ne++; /* an upper bound with train_only */
        i = j;
    }
    s->entries = calloc((size_t)ne + 1, sizeof *s->entries);
    if (!s->entries)
        goto fail;
    ne = 0;
    for (uint32_t i = 0; i < g->n_edges;) {
        uint32_t j = i;
        float x0 = pts[i].x, x1 = pts[i].x, y0 = pts[i].y, y1 = pts[i].y;
        while (j < g->n_edges && pts[j].frame == pts[i].frame && pts[j].lab == pts[i].lab) {
            if (pts[j].x < x0) x0 = pts[j].x;
            if (pts[j].x > x1) x1 = pts[j].x;
            if (pts[j].y < y0) y0 = pts[j].y;
            if (pts[j].y > y1) y1 = pts[j].y;
            j++;
        }
        int32_t c = L[pts[i].lab].cls;
        int train = x1 - x0 >= (float)cfg->train_min_box_px &&
                    y1 - y0 >= (float)cfg->train_min_box_px;
        if (c >= 0 && (train || !cfg->train_only)) {
            mmm_seg_entry_t *en = &s->entries[ne++];
            en->frame = pts[i].frame;
            en->cls = (uint32_t)c;
            en->x_px = x0;
            en->y_px = y0;
            en->w_px = x1 - x0;
            en->h_px = y1 - y0;
            en->npts = j - i;
            en->train = en->w_px >= (float)cfg->train_min_box_px &&
                        en->h_px >= (float)cfg->train_min_box_px;
            if (en->train)
                s->classes[c].n_train++;
        }
        i = j;
    }
    s->n_entries = ne;
    qsort(s->entries, ne, sizeof *s->entries, cmp_entry);
    /* Figures. */
    mmm_seg_stats_t *S = &s->stats;
    S->n_labels = nl;
    S->n_classes = C;
    S->n_entries = ne;
    double sum = 0, sum2 = 0, sb = 0, sf = 0;
    for (uint32_t c = 0; c < C; c++) {
        sum += s->classes[c].n_traj;
        sum2 += (double)s->classes[c].n_traj * s->classes[c].n_traj;
        sb += s->classes[c].n_boxes;
        sf += s->classes[c].n_frames;
        S->traj_kept += s->classes[c].n_traj;
        S->boxes_kept += s->classes[c].n_boxes;
    }
    if (C > 0) {
        S->traj_mean = sum / C;
        S->boxes_mean = sb / C;
        S->frames_mean = sf / C;
        S->traj_sd = C > 1 ? sqrt(fmax(0.0, (sum2 - sum * sum / C) / (C - 1))) : 0.0;
    }
    double tot_px = 0, cls_px = 0, cls_px_train = 0, ps = 0, ps2 = 0;
    uint32_t img_with = 0, img_with_train = 0;
    uint32_t k = 0;
    for (uint32_t f = 0; f < g->n_frames; f++) {
        int32_t w = g->frames[f].width_px, h = g->frames[f].height_px;
        if (w > 0 && h > 0)
            tot_px += (double)w * h;
        uint32_t b = k;
        while (k < ne && s->entries[k].frame == f)
            k++;
        if (k == b)
            continue;
        img_with++;
        uint32_t ntr = 0;
        for (uint32_t q = b; q < k; q++)
            ntr += (uint32_t)s->entries[q].train;
        S->n_train += ntr;
        if (ntr)
            img_with_train++;
        if (w <= 0 || h <= 0)
            continue;
        double a = union_area(s->entries, b, k, 0, w, h, &mask, &mask_cap);
        double at = ntr ? union_area(s->entries, b, k, 1, w, h, &mask, &mask_cap) : 0.0;
        if (a < 0 || at < 0)
            goto fail;
        cls_px += a;
        cls_px_train += at;
        ps += a;
        ps2 += a * a;
    }
    if (g->n_frames) {
        S->r_i = (double)img_with / g->n_frames;
        S->r_i_train = (double)img_with_train / g->n_frames;
    }
    if (tot_px > 0) {
        S->r_p = cls_px / tot_px;
        S->r_p_train = cls_px_train / tot_px;
    }
    if (img_with) {
        S->px_mean = ps / img_with;
        S->px_sd = img_with > 1
                       ? sqrt(fmax(0.0, (ps2 - ps * ps / img_with) / (img_with - 1)))
                       : 0.0;
    }
    free(stage);
    free(mask);
    free(order);
    free(L);
    free(pts);
    free(lab);
    free(uniq);
    *out = s;
    return MMM_OK;
fail:
    free(stage);
    free(mask);
    free(order);
    free(L);
    free(pts);
    free(lab);
    free(uniq);
    mmm_segments_destroy(s);
    return st;
}
