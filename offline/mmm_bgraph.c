#include "mmm_bgraph.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define BG_VERTEX_MAX 0xfffffffeu

/* Open-addressing table (run, track id) -> trajectory index; capacity a power of two. */
typedef struct bg_slot {
    int64_t id;
    uint32_t run;
    uint32_t idx_plus1; /* 0 = empty */
} bg_slot_t;

typedef struct bg_edge {
    uint32_t traj, box;
    float w, x, y;
} bg_edge_t;

struct mmm_bgraph_builder {
    mmm_log_fn log;
    void *log_user;
    mmm_bgraph_frame_t *frames;
    size_t n_frames, cap_frames;
    mmm_bgraph_box_t *boxes;
    size_t n_boxes, cap_boxes;
    int64_t *traj_id;
    uint32_t *traj_run;
    size_t n_traj, cap_traj, cap_traj_run;
    bg_edge_t *e;
    size_t n_edges, cap_edges;
    bg_slot_t *tab;
    size_t tab_cap;
    uint64_t *pairs; /* scratch for duplicate detection in one message */
    size_t cap_pairs;
    mmm_bgraph_stats_t stats;
    int64_t last_run_seen;
};

static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return 0;
    size_t nc = *cap ? *cap : 64;
    while (nc < need)
        nc *= 2;
    void *q = realloc(*p, nc * elem);
    if (!q)
        return -1;
    *p = q;
    *cap = nc;
    return 0;
}

mmm_bgraph_builder_t *mmm_bgraph_builder_create(mmm_log_fn log, void *log_user)
{
    mmm_bgraph_builder_t *b = calloc(1, sizeof *b);
    if (!b)
        return NULL;
    b->log = log;
    b->log_user = log_user;
    b->tab_cap = 1024;
    b->tab = calloc(b->tab_cap, sizeof *b->tab);
    b->last_run_seen = -1;
    if (!b->tab) {
        free(b);
        return NULL;
    }
    return b;
}

void mmm_bgraph_builder_destroy(mmm_bgraph_builder_t *b)
{
    if (!b)
        return;
    free(b->frames);
    free(b->boxes);
    free(b->traj_id);
    free(b->traj_run);
    free(b->e);
    free(b->tab);
    free(b->pairs);
    free(b);
}

static uint64_t bg_hash(int64_t id, uint32_t run)
{
    uint64_t x = (uint64_t)id ^ ((uint64_t)run * 0x9e3779b97f4a7c15ull);
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdull;
    x ^= x >> 33;
    x *= 0xc4ceb3fe1a85ec53ull;
    x ^= x >> 33;
    return x;
}

static int tab_rehash(mmm_bgraph_builder_t *b)
{
    size_t nc = b->tab_cap * 2;
    bg_slot_t *t = calloc(nc, sizeof *t);
    if (!t)
        return -1;
    for (size_t i = 0; i < b->tab_cap; i++) {
        if (!b->tab[i].idx_plus1)
            continue;
        size_t h = (size_t)bg_hash(b->tab[i].id, b->tab[i].run) & (nc - 1);
        while (t[h].idx_plus1)
            h = (h + 1) & (nc - 1);
        t[h] = b->tab[i];
    }
    free(b->tab);
    b->tab = t;
    b->tab_cap = nc;
    return 0;
}

/* Trajectory index of (run, id), creating it; returns -1 on out of memory, -2 when full. */
static int64_t traj_lookup(mmm_bgraph_builder_t *b, int64_t id, uint32_t run)
{
    size_t h = (size_t)bg_hash(id, run) & (b->tab_cap - 1);
    while (b->tab[h].idx_plus1) {
        if (b->tab[h].id == id && b->tab[h].run == run)
            return (int64_t)b->tab[h].idx_plus1 - 1;
        h = (h + 1) & (b->tab_cap - 1);
    }
    if (b->n_traj + b->n_boxes >= BG_VERTEX_MAX)
        return -2;
    if (grow((void **)&b->traj_id, &b->cap_traj, b->n_traj + 1, sizeof *b->traj_id) ||
        grow((void **)&b->traj_run, &b->cap_traj_run, b->n_traj + 1, sizeof *b->traj_run))
        return -1;
    uint32_t idx = (uint32_t)b->n_traj++;
    b->traj_id[idx] = id;
    b->traj_run[idx] = run;
    b->tab[h].id = id;
    b->tab[h].run = run;
    b->tab[h].idx_plus1 = idx + 1;
    if (b->n_traj * 2 > b->tab_cap && tab_rehash(b))
        return -1;
    return idx;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

mmm_status_t mmm_bgraph_builder_add(mmm_bgraph_builder_t *b, const mmm_msg_edges_t *m,
                                    uint32_t run)
{
    if (!b || !m || m->nboxes < 0 || m->nedges < 0 || (m->nboxes > 0 && !m->boxes) ||
        (m->nedges > 0 && !m->edges))
        return MMM_E_INVAL;
    if (b->n_frames >= BG_VERTEX_MAX ||
        b->n_traj + b->n_boxes + (size_t)m->nboxes >= BG_VERTEX_MAX ||
        b->n_edges + (size_t)m->nedges >= BG_VERTEX_MAX / 2)
        return MMM_E_FULL;
    if ((int64_t)run != b->last_run_seen) {
        b->stats.runs++;
        b->last_run_seen = run;
    }
    if (grow((void **)&b->frames, &b->cap_frames, b->n_frames + 1, sizeof *b->frames) ||
        grow((void **)&b->boxes, &b->cap_boxes, b->n_boxes + (size_t)m->nboxes, sizeof *b->boxes))
        return MMM_E_NOMEM;
    mmm_bgraph_frame_t *f = &b->frames[b->n_frames];
    memset(f, 0, sizeof *f);
    f->utime = m->utime;
    f->seq = m->seq;
    f->frame_index = m->frame_index;
    f->s_m = m->s_m;
    f->x_m = m->x_m;
    f->y_m = m->y_m;
    f->yaw_rad = m->yaw_rad;
    f->width_px = m->width_px;
    f->height_px = m->height_px;
    f->pose_valid = (int8_t)(m->pose_valid && isfinite(m->s_m) && isfinite(m->x_m) &&
                             isfinite(m->y_m));
    f->run = run;
    f->box_begin = (uint32_t)b->n_boxes;
    f->nboxes = (uint32_t)m->nboxes;
    uint32_t frame = (uint32_t)b->n_frames;
    for (int32_t i = 0; i < m->nboxes; i++) {
        const mmm_msg_frame_box_t *s = &m->boxes[i];
        mmm_bgraph_box_t *d = &b->boxes[b->n_boxes + (size_t)i];
        d->box_id = s->box_id;
        d->x_px = s->x_px;
        d->y_px = s->y_px;
        d->w_px = s->w_px;
        d->h_px = s->h_px;
        d->score = s->score;
        d->frame = frame;
        if (!(isfinite(s->x_px) && isfinite(s->y_px) && isfinite(s->w_px) && isfinite(s->h_px)) ||
            s->w_px < 0 || s->h_px < 0)
            b->stats.bad_boxes++;
    }
    if (grow((void **)&b->e, &b->cap_edges, b->n_edges + (size_t)m->nedges, sizeof *b->e))
        return MMM_E_NOMEM;
    if (grow((void **)&b->pairs, &b->cap_pairs, (size_t)m->nedges + 1, sizeof *b->pairs))
        return MMM_E_NOMEM;
    size_t np = 0;
    for (int32_t k = 0; k < m->nedges; k++) {
        const mmm_msg_edge_t *e = &m->edges[k];
        if (e->box_index < 0 || e->box_index >= m->nboxes || !(e->weight > 0.0f) ||
            !(e->weight <= 1.0f) || !isfinite(e->x_px) || !isfinite(e->y_px)) {
            b->stats.bad_edges++;
            continue;
        }
        int64_t t = traj_lookup(b, e->track_id, run);
        if (t == -1)
            return MMM_E_NOMEM;
        if (t == -2)
            return MMM_E_FULL;
        uint64_t key = ((uint64_t)(uint32_t)t << 32) | (uint32_t)e->box_index;
        b->pairs[np++] = key;
        bg_edge_t *d = &b->e[b->n_edges++];
        d->traj = (uint32_t)t;
        d->box = f->box_begin + (uint32_t)e->box_index;
        d->w = e->weight;
        d->x = e->x_px;
        d->y = e->y_px;
    }
    if (np > 1) {
        /* Duplicates: keep the first occurrence of each (trajectory, box) pair. */
        qsort(b->pairs, np, sizeof *b->pairs, cmp_u64);
        size_t ndup = 0;
        for (size_t i = 1; i < np; i++)
            if (b->pairs[i] == b->pairs[i - 1])
                ndup++;
        if (ndup) {
            size_t first = b->n_edges - np, w = first;
            for (size_t i = first; i < b->n_edges; i++) {
                int seen = 0;
                for (size_t k2 = first; k2 < w; k2++)
                    if (b->e[k2].traj == b->e[i].traj && b->e[k2].box == b->e[i].box) {
                        seen = 1;
                        break;
                    }
                if (seen)
                    continue;
                b->e[w++] = b->e[i];
            }
            b->stats.dup_edges += b->n_edges - w;
            b->n_edges = w;
        }
    }
    b->n_boxes += (size_t)m->nboxes;
    b->n_frames++;
    return MMM_OK;
}

static int cmp_float(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return x < y ? -1 : x > y;
}

mmm_status_t mmm_bgraph_quantile(const float *w, uint32_t n, double q, double *out)
{
    if (!out || !(q >= 0.0 && q <= 1.0) || (n > 0 && !w))
        return MMM_E_INVAL;
    if (n == 0) {
        *out = 0.0;
        return MMM_OK;
    }
    float *s = malloc((size_t)n * sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    memcpy(s, w, (size_t)n * sizeof *s);
    qsort(s, n, sizeof *s, cmp_float);
    double pos = q * (double)(n - 1);
    uint32_t lo = (uint32_t)floor(pos);
    uint32_t hi = lo + 1 < n ? lo + 1 : lo;
    double fr = pos - (double)lo;
    *out = (double)s[lo] + fr * ((double)s[hi] - (double)s[lo]);
    free(s);
    return MMM_OK;
}

mmm_status_t mmm_bgraph_set_bias(mmm_bgraph_t *g, double q)
{
    if (!g)
        return MMM_E_INVAL;
    double bias;
    mmm_status_t st = mmm_bgraph_quantile(g->weight, g->n_edges, q, &bias);
    if (st != MMM_OK)
        return st;
    g->quantile = q;
    g->bias = bias;
    for (uint32_t e = 0; e < g->n_edges; e++)
        g->cost[e] = (double)g->weight[e] - bias;
    return MMM_OK;
}

uint32_t mmm_bgraph_vertex_frame(const mmm_bgraph_t *g, uint32_t v)
{
    return g->boxes[v - g->n_traj].frame;
}

void mmm_bgraph_destroy(mmm_bgraph_t *g)
{
    if (!g)
        return;
    free(g->frames);
    free(g->boxes);
    free(g->traj_id);
    free(g->traj_run);
    free(g->edge_u);
    free(g->edge_v);
    free(g->weight);
    free(g->pt_x_px);
    free(g->pt_y_px);
    free(g->cost);
    free(g->off);
    free(g->nbr);
    free(g->eid);
    free(g);
}

mmm_status_t mmm_bgraph_builder_finish(mmm_bgraph_builder_t *b, double q, mmm_bgraph_t **out)
{
    if (!b || !out) {
        mmm_bgraph_builder_destroy(b);
        return MMM_E_INVAL;
    }
    *out = NULL;
    if (!(q >= 0.0 && q <= 1.0)) {
        mmm_bgraph_builder_destroy(b);
        return MMM_E_INVAL;
    }
    mmm_bgraph_t *g = calloc(1, sizeof *g);
    if (!g) {
        mmm_bgraph_builder_destroy(b);
        return MMM_E_NOMEM;
    }
    g->n_frames = (uint32_t)b->n_frames;
    g->n_traj = (uint32_t)b->n_traj;
    g->n_boxes = (uint32_t)b->n_boxes;
    g->n_vertices = g->n_traj + g->n_boxes;
    g->n_edges = (uint32_t)b->n_edges;
    g->stats = b->stats;
    /* Take over the builder's arrays (shrunk to size where it matters). */
    g->frames = b->frames;
    b->frames = NULL;
    g->boxes = b->boxes;
    b->boxes = NULL;
    g->traj_id = b->traj_id;
    b->traj_id = NULL;
    g->traj_run = b->traj_run;
    b->traj_run = NULL;
    size_t m = g->n_edges, n = g->n_vertices;
    g->edge_u = malloc((m ? m : 1) * sizeof *g->edge_u);
    g->edge_v = malloc((m ? m : 1) * sizeof *g->edge_v);
    g->weight = malloc((m ? m : 1) * sizeof *g->weight);
    g->pt_x_px = malloc((m ? m : 1) * sizeof *g->pt_x_px);
    g->pt_y_px = malloc((m ? m : 1) * sizeof *g->pt_y_px);
    if (!g->edge_u || !g->edge_v || !g->weight || !g->pt_x_px || !g->pt_y_px) {
        mmm_bgraph_builder_destroy(b);
        mmm_bgraph_destroy(g);
        return MMM_E_NOMEM;
    }
    for (size_t e = 0; e < m; e++) {
        g->edge_u[e] = b->e[e].traj;
        g->edge_v[e] = b->e[e].box + g->n_traj; /* box index -> box vertex */
        g->weight[e] = b->e[e].w;
        g->pt_x_px[e] = b->e[e].x;
        g->pt_y_px[e] = b->e[e].y;
    }
    mmm_bgraph_builder_destroy(b);
    g->cost = malloc((m ? m : 1) * sizeof *g->cost);
    g->off = calloc(n + 1, sizeof *g->off);
    g->nbr = malloc((m ? 2 * m : 1) * sizeof *g->nbr);
    g->eid = malloc((m ? 2 * m : 1) * sizeof *g->eid);
    if (!g->cost || !g->off || !g->nbr || !g->eid) {
        mmm_bgraph_destroy(g);
        return MMM_E_NOMEM;
    }
    for (size_t e = 0; e < m; e++) {
        g->off[g->edge_u[e] + 1]++;
        g->off[g->edge_v[e] + 1]++;
    }
    for (size_t i = 0; i < n; i++)
        g->off[i + 1] += g->off[i];
    uint32_t *pos = malloc((n ? n : 1) * sizeof *pos);
    if (!pos) {
        mmm_bgraph_destroy(g);
        return MMM_E_NOMEM;
    }
    memcpy(pos, g->off, n * sizeof *pos);
    for (size_t e = 0; e < m; e++) {
        uint32_t u = g->edge_u[e], v = g->edge_v[e];
        g->nbr[pos[u]] = v;
        g->eid[pos[u]++] = (uint32_t)e;
        g->nbr[pos[v]] = u;
        g->eid[pos[v]++] = (uint32_t)e;
    }
    free(pos);
    mmm_status_t st = mmm_bgraph_set_bias(g, q);
    if (st != MMM_OK) {
        mmm_bgraph_destroy(g);
        return st;
    }
    *out = g;
    return MMM_OK;
}
