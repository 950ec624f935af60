/* mmm_kl.c - Kernighan-Lin with joins. See mmm_kl.h.
 *
 * Bookkeeping that keeps the passes cheap:
 *  - cluster ids are stable across outer iterations (a split keeps the id for one part);
 *  - a logical clock ticks on every accepted change; lc[c] is the tick of cluster c's last
 *    change; every neighbouring pair carries the tick at which it was last examined, so a pair
 *    is examined again only when one of its clusters changed after that (a pass depends on
 *    the two clusters only, so this skips nothing that could succeed);
 *  - pairs are only formed across attractive edges: with none between A and B, any exchange
 *    gains less than splitting the moved sets off on their own (covered by the passes against
 *    a new, empty cluster) and a join loses;
 *  - own[v] (sum of costs from v into its own cluster) is kept up to date on every accepted
 *    change, so a pass scans only the smaller cluster to find the border and its gains;
 *    vertices first reached during the move sequence get their gain lazily;
 *  - per-vertex pass data sits in one 32-byte record, the heap holds (gain, vertex) pairs. */
#include "mmm_kl.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define KL_NIL UINT32_MAX
#define KL_ARITY 4u /* heap fan-out: shallower sift-ups, which dominate */

typedef struct kl_vx {
    double own;    /* sum of costs into its own cluster */
    double gain;   /* objective decrease if moved to the other set (valid when seen) */
    uint32_t hpos; /* heap position or KL_NIL */
    uint32_t mark; /* 2*vstamp: gain set in the current pass; 2*vstamp+1: also moved */
} kl_vx_t;

typedef struct kl_he {
    double g;
    uint32_t v;
} kl_he_t;

struct mmm_kl_ws {
    uint32_t max_v;
    size_t max_pairs;
    kl_vx_t *vx;              /* per vertex */
    uint32_t *lab;            /* per vertex: cluster id (dense, for the neighbour scans) */
    uint32_t *lab_save;       /* labels before the current outer iteration */
    uint32_t *cnext, *cprev;  /* cluster member lists (per vertex) */
    uint32_t *chead, *csize;  /* per cluster id */
    uint32_t *lc;             /* per cluster id: tick of the last change */
    uint32_t *newexam;        /* per cluster id: tick+1 of the last new-cluster pass, 0 never */
    uint32_t *freeids;        /* stack of empty cluster ids */
    kl_he_t *heap;            /* max-heap of candidate vertices */
    uint32_t *mlog;           /* move log of the current pass */
    uint32_t *cst;            /* per cluster: stamp for neighbour enumeration and claims */
    uint32_t *stack, *newlab; /* component relabelling */
    uint32_t *pa[2], *pb[2], *pt[2]; /* neighbouring pairs (sorted) and their exam tick+1 */
    uint32_t vstamp, cstamp, clock;
    uint32_t nfree;
};

mmm_kl_ws_t *mmm_kl_ws_create(uint32_t max_vertices, size_t max_half_edges)
{
    mmm_kl_ws_t *ws = calloc(1, sizeof(*ws));
    if (!ws)
        return NULL;
    size_t nv = max_vertices ? max_vertices : 1;
    size_t np = max_half_edges / 2 + 1;
    ws->max_v = max_vertices;
    ws->max_pairs = np;
    ws->vx = calloc(nv, sizeof(kl_vx_t));
    ws->lab = malloc(nv * sizeof(uint32_t));
    ws->lab_save = malloc(nv * sizeof(uint32_t));
    ws->cnext = malloc(nv * sizeof(uint32_t));
    ws->cprev = malloc(nv * sizeof(uint32_t));
    ws->chead = malloc(nv * sizeof(uint32_t));
    ws->csize = malloc(nv * sizeof(uint32_t));
    ws->lc = malloc(nv * sizeof(uint32_t));
    ws->newexam = malloc(nv * sizeof(uint32_t));
    ws->freeids = malloc(nv * sizeof(uint32_t));
    ws->heap = malloc(nv * sizeof(kl_he_t));
    ws->mlog = malloc(nv * sizeof(uint32_t));
    ws->cst = calloc(nv, sizeof(uint32_t));
    ws->stack = malloc(nv * sizeof(uint32_t));
    ws->newlab = malloc(nv * sizeof(uint32_t));
    int ok = ws->vx && ws->lab && ws->lab_save && ws->cnext && ws->cprev && ws->chead &&
             ws->csize && ws->lc && ws->newexam && ws->freeids && ws->heap && ws->mlog && ws->cst &&
             ws->stack && ws->newlab;
    for (int b = 0; b < 2 && ok; b++) {
        ws->pa[b] = malloc(np * sizeof(uint32_t));
        ws->pb[b] = malloc(np * sizeof(uint32_t));
        ws->pt[b] = malloc(np * sizeof(uint32_t));
        ok = ws->pa[b] && ws->pb[b] && ws->pt[b];
    }
    if (!ok) {
        mmm_kl_ws_destroy(ws);
        return NULL;
    }
    for (size_t i = 0; i < nv; i++)
        ws->vx[i].hpos = KL_NIL;
    return ws;
}

void mmm_kl_ws_destroy(mmm_kl_ws_t *ws)
{
    if (!ws)
        return;
    free(ws->vx);
    free(ws->lab);
    free(ws->lab_save);
    free(ws->cnext);
    free(ws->cprev);
    free(ws->chead);
    free(ws->csize);
    free(ws->lc);
    free(ws->newexam);
    free(ws->freeids);
    free(ws->heap);
    free(ws->mlog);
    free(ws->cst);
    free(ws->stack);
    free(ws->newlab);
    for (int b = 0; b < 2; b++) {
        free(ws->pa[b]);
        free(ws->pb[b]);
        free(ws->pt[b]);
    }
    free(ws);
}

/* ---- 4-ary max-heap of (gain, vertex) on (gain desc, vertex asc) ---- */

static inline int kl_better(kl_he_t x, kl_he_t y)
{
    return x.g > y.g || (x.g == y.g && x.v < y.v);
}

static void kl_sift_up(mmm_kl_ws_t *ws, uint32_t i)
{
    kl_he_t *h = ws->heap;
    kl_he_t e = h[i];
    while (i > 0) {
        uint32_t p = (i - 1) / KL_ARITY;
        if (!kl_better(e, h[p]))
            break;
        h[i] = h[p];
        ws->vx[h[i].v].hpos = i;
        i = p;
    }
    h[i] = e;
    ws->vx[e.v].hpos = i;
}

static void kl_sift_down(mmm_kl_ws_t *ws, uint32_t i, uint32_t size)
{
    kl_he_t *h = ws->heap;
    kl_he_t e = h[i];
    for (;;) {
        uint32_t c0 = KL_ARITY * i + 1, c = c0;
        if (c0 >= size)
            break;
        uint32_t ce = c0 + KL_ARITY < size ? c0 + KL_ARITY : size;
        for (uint32_t k = c0 + 1; k < ce; k++)
            if (kl_better(h[k], h[c]))
                c = k;
        if (!kl_better(h[c], e))
            break;
        h[i] = h[c];
        ws->vx[h[i].v].hpos = i;
        i = c;
    }
    h[i] = e;
    ws->vx[e.v].hpos = i;
}

static uint32_t kl_pop(mmm_kl_ws_t *ws, uint32_t *size)
{
    uint32_t v = ws->heap[0].v;
    ws->vx[v].hpos = KL_NIL;
    (*size)--;
    if (*size > 0) {
        ws->heap[0] = ws->heap[*size];
        ws->vx[ws->heap[0].v].hpos = 0;
        kl_sift_down(ws, 0, *size);
    }
    return v;
}

/* Append without ordering (heapify later). */
static inline void kl_append(mmm_kl_ws_t *ws, uint32_t v, uint32_t *size)
{
    ws->heap[*size].g = ws->vx[v].gain;
    ws->heap[*size].v = v;
    ws->vx[v].hpos = *size;
    (*size)++;
}

/* ---- cluster member lists ---- */

static inline void kl_list_add(mmm_kl_ws_t *ws, uint32_t c, uint32_t v)
{
    ws->cprev[v] = KL_NIL;
    ws->cnext[v] = ws->chead[c];
    if (ws->chead[c] != KL_NIL)
        ws->cprev[ws->chead[c]] = v;
    ws->chead[c] = v;
    ws->csize[c]++;
}

static inline void kl_list_del(mmm_kl_ws_t *ws, uint32_t c, uint32_t v)
{
    if (ws->cprev[v] != KL_NIL)
        ws->cnext[ws->cprev[v]] = ws->cnext[v];
    else
        ws->chead[c] = ws->cnext[v];
    if (ws->cnext[v] != KL_NIL)
        ws->cprev[ws->cnext[v]] = ws->cprev[v];
    ws->csize[c]--;
}

static uint32_t kl_next_vstamp(mmm_kl_ws_t *ws, uint32_t n)
{
    if (ws->vstamp >= (UINT32_MAX >> 1)) {
        for (uint32_t v = 0; v < n; v++)
            ws->vx[v].mark = 0;
        ws->vstamp = 0;
    }
    return ++ws->vstamp;
}

static uint32_t kl_next_cstamp(mmm_kl_ws_t *ws, uint32_t n)
{
    if (ws->cstamp == UINT32_MAX) {
        memset(ws->cst, 0, (size_t)n * sizeof(uint32_t));
        ws->cstamp = 0;
    }
    return ++ws->cstamp;
}

/* Rebuild member lists and the free-id stack (smallest free id on top) from the labels. */
static void kl_rebuild_lists(uint32_t n, mmm_kl_ws_t *ws)
{
    for (uint32_t c = 0; c < n; c++) {
        ws->chead[c] = KL_NIL;
        ws->csize[c] = 0;
    }
    for (uint32_t v = n; v-- > 0;)
        kl_list_add(ws, ws->lab[v], v);
    ws->nfree = 0;
    for (uint32_t c = n; c-- > 0;)
        if (ws->csize[c] == 0)
            ws->freeids[ws->nfree++] = c;
}

/* own[v] from scratch. */
static void kl_own_all(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws)
{
    kl_vx_t *vx = ws->vx;
    const uint32_t *lab = ws->lab;
    for (uint32_t v = 0; v < g->n; v++) {
        double s = 0.0;
        const uint32_t l = lab[v];
        for (size_t j = g->off[v]; j < g->off[v + 1]; j++)
            if (lab[g->nbr[j]] == l)
                s += g->w[j];
        vx[v].own = s;
    }
}

/* Objective of the working labels (same order and summation as mmm_mc_csr_objective). */
static double kl_objective(const mmm_mc_csr_t *g, const mmm_kl_ws_t *ws)
{
    double sum = 0.0, comp = 0.0;
    const uint32_t *lab = ws->lab;
    for (uint32_t i = 0; i < g->n; i++) {
        const uint32_t li = lab[i];
        for (size_t j = g->off[i]; j < g->off[i + 1]; j++) {
            uint32_t b = g->nbr[j];
            if (b > i && lab[b] != li) {
                double y = g->w[j] - comp;
                double t = sum + y;
                comp = (t - sum) - y;
                sum = t;
            }
        }
    }
    return sum;
}

/* Split every label class into its connected components. One component keeps the id; the
 * others get free ids and the change is ticked. Rebuilds lists and the free stack. */
static void kl_split(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws)
{
    const uint32_t n = g->n;
    uint32_t *lab = ws->lab;
    uint32_t *nl = ws->newlab;
    for (uint32_t v = 0; v < n; v++)
        nl[v] = KL_NIL;
    const uint32_t cs = kl_next_cstamp(ws, n);
    for (uint32_t s = 0; s < n; s++) {
        if (nl[s] != KL_NIL)
            continue;
        uint32_t l = lab[s], c = l, sp = 0;
        if (ws->cst[l] != cs) {
            ws->cst[l] = cs;
        } else {
            /* a second component of l: a fresh id (csize is exact, so the stack is) */
            c = ws->freeids[--ws->nfree];
            ws->cst[c] = cs;
            ws->clock++;
            ws->lc[c] = ws->clock;
            ws->lc[l] = ws->clock;
            ws->newexam[c] = 0;
        }
        nl[s] = c;
        ws->stack[sp++] = s;
        while (sp > 0) {
            uint32_t x = ws->stack[--sp];
            for (size_t j = g->off[x]; j < g->off[x + 1]; j++) {
                uint32_t y = g->nbr[j];
                if (nl[y] == KL_NIL && lab[y] == l) {
                    nl[y] = c;
                    ws->stack[sp++] = y;
                }
            }
        }
    }
    memcpy(lab, nl, (size_t)n * sizeof(uint32_t));
    kl_rebuild_lists(n, ws);
}

static inline void kl_seen(kl_vx_t *x, uint32_t stamp)
{
    if ((x->mark >> 1) != stamp) {
        x->mark = stamp << 1;
        x->gain = -x->own;
    }
}

/* Two-set KL pass between clusters a and b (b_new: b is a fresh empty cluster). Applies the
 * better of the best move prefix and the join when it gains more than eps.
 * Returns 0 nothing applied, 1 moves applied, 2 joined. */
static int kl_pair(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                   uint32_t a, uint32_t b, int b_new, mmm_kl_stats_t *kst)
{
    const uint32_t stamp = kl_next_vstamp(ws, g->n);
    kl_vx_t *vx = ws->vx;
    uint32_t *lab = ws->lab;
    const size_t *off = g->off;
    const uint32_t *nbr = g->nbr;
    const double *w = g->w;
    uint32_t hs = 0;
    double join = 0.0;
    if (b_new) {
        for (uint32_t v = ws->chead[a]; v != KL_NIL; v = ws->cnext[v]) {
            kl_seen(&vx[v], stamp);
            kl_append(ws, v, &hs);
        }
    } else {
        /* scan the smaller cluster: its border, the other side's border, all their gains */
        uint32_t sa = (ws->csize[a] <= ws->csize[b]) ? a : b, so = (sa == a) ? b : a;
        for (uint32_t v = ws->chead[sa]; v != KL_NIL; v = ws->cnext[v]) {
            int border = 0;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                if (lab[nbr[j]] != so)
                    continue;
                kl_vx_t *x = &vx[nbr[j]];
                const double c = w[j];
                if (!border) {
                    kl_seen(&vx[v], stamp);
                    border = 1;
                }
                kl_seen(x, stamp);
                vx[v].gain += c;
                x->gain += c;
                join += c;
                if (x->hpos == KL_NIL) {
                    ws->heap[hs].v = nbr[j];
                    x->hpos = hs++;
                }
            }
            if (border) {
                ws->heap[hs].v = v;
                vx[v].hpos = hs++;
            }
        }
        for (uint32_t i = 0; i < hs; i++)
            ws->heap[i].g = vx[ws->heap[i].v].gain;
    }
    for (uint32_t i = hs / KL_ARITY + 1; i-- > 0;)
        if (i < hs)
            kl_sift_down(ws, i, hs);

    uint32_t nm = 0, best_i = 0;
    double cum = 0.0, best = 0.0;
    const uint32_t inner_max = s->inner_max ? s->inner_max : UINT32_MAX;
    const uint32_t patience = s->patience ? s->patience : UINT32_MAX;
    while (hs > 0 && nm < inner_max && nm - best_i <= patience) {
        uint32_t v = kl_pop(ws, &hs);
        uint32_t from = lab[v], to = (from == a) ? b : a;
        cum += vx[v].gain;
        lab[v] = to;
        vx[v].mark = (stamp << 1) | 1u;
        ws->mlog[nm++] = v;
        if (cum > best) {
            best = cum;
            best_i = nm;
        }
        for (size_t j = off[v]; j < off[v + 1]; j++) {
            const uint32_t u = nbr[j];
            const uint32_t lw = lab[u];
            if (lw != a && lw != b)
                continue;
            kl_vx_t *x = &vx[u];
            if (x->mark == ((stamp << 1) | 1u))
                continue;
            kl_seen(x, stamp);
            /* v left x's side: x gains 2c; v joined x's side: x loses 2c */
            const double d = (lw == from) ? 2.0 * w[j] : -2.0 * w[j];
            x->gain += d;
            if (x->hpos == KL_NIL) {
                if (lw == from) { /* x is on the border now */
                    ws->heap[hs].g = x->gain;
                    ws->heap[hs].v = u;
                    x->hpos = hs++;
                    kl_sift_up(ws, hs - 1);
                }
                continue;
            }
            ws->heap[x->hpos].g = x->gain;
            if (d > 0.0)
                kl_sift_up(ws, x->hpos);
            else if (d < 0.0)
                kl_sift_down(ws, x->hpos, hs);
        }
    }
    for (uint32_t i = 0; i < hs; i++)
        vx[ws->heap[i].v].hpos = KL_NIL;
    kst->pairs_tried++;
    kst->moves_tried += nm;
    /* back to the labels before the pass */
    for (uint32_t i = 0; i < nm; i++) {
        uint32_t v = ws->mlog[i];
        lab[v] = (lab[v] == a) ? b : a;
    }

    const double eps = s->epsilon;
    if (!b_new && join > best && join > eps) {
        /* join the smaller cluster into the larger */
        uint32_t sm = (ws->csize[a] <= ws->csize[b]) ? a : b, bg = (sm == a) ? b : a;
        for (uint32_t v = ws->chead[sm]; v != KL_NIL; v = ws->cnext[v]) {
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                if (lab[nbr[j]] == bg) {
                    vx[v].own += w[j];
                    vx[nbr[j]].own += w[j];
                }
            }
        }
        uint32_t v = ws->chead[sm];
        while (v != KL_NIL) {
            uint32_t nx = ws->cnext[v];
            lab[v] = bg;
            kl_list_add(ws, bg, v);
            v = nx;
        }
        ws->chead[sm] = KL_NIL;
        ws->csize[sm] = 0;
        ws->freeids[ws->nfree++] = sm;
        ws->clock++;
        ws->lc[bg] = ws->clock;
        ws->lc[sm] = ws->clock;
        kst->joins_applied++;
        return 2;
    }
    if (best > eps) {
        for (uint32_t i = 0; i < best_i; i++) {
            uint32_t v = ws->mlog[i];
            uint32_t from = lab[v], to = (from == a) ? b : a;
            double nown = 0.0;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                const uint32_t lw = lab[nbr[j]];
                if (lw == from) {
                    vx[nbr[j]].own -= w[j];
                } else if (lw == to) {
                    vx[nbr[j]].own += w[j];
                    nown += w[j];
                }
            }
            vx[v].own = nown;
            lab[v] = to;
            kl_list_del(ws, from, v);
            kl_list_add(ws, to, v);
        }
        ws->clock++;
        ws->lc[a] = ws->clock;
        ws->lc[b] = ws->clock;
        if (ws->csize[a] == 0)
            ws->freeids[ws->nfree++] = a;
        if (ws->csize[b] == 0)
            ws->freeids[ws->nfree++] = b;
        kst->moves_applied++;
        return 1;
    }
    return 0;
}

static int kl_cmp_u32(const void *x, const void *y)
{
    uint32_t a = *(const uint32_t *)x, b = *(const uint32_t *)y;
    return (a > b) - (a < b);
}

static void kl_sort_u32(uint32_t *v, size_t n)
{
    if (n > 24) {
        qsort(v, n, sizeof(uint32_t), kl_cmp_u32);
        return;
    }
    for (size_t i = 1; i < n; i++) {
        uint32_t x = v[i];
        size_t j = i;
        while (j > 0 && v[j - 1] > x) {
            v[j] = v[j - 1];
            j--;
        }
        v[j] = x;
    }
}

mmm_status_t mmm_kl_run(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                        uint32_t *labels, uint32_t *out_k, mmm_kl_stats_t *stats)
{
    if (!g || !s || !ws || !out_k || (g->n && (!labels || !g->off)))
        return MMM_E_INVAL;
    if (!(s->epsilon >= 0.0) || !isfinite(s->epsilon))
        return MMM_E_INVAL;
    const uint32_t n = g->n;
    if (n > ws->max_v)
        return MMM_E_NOMEM;
    if (n && (g->off[n] - g->off[0]) / 2 + 1 > ws->max_pairs)
        return MMM_E_NOMEM;
    for (uint32_t v = 0; v < n; v++)
        if (labels[v] >= n)
            return MMM_E_INVAL;
    mmm_kl_stats_t st;
    memset(&st, 0, sizeof(st));
    if (n == 0) {
        *out_k = 0;
        if (stats)
            *stats = st;
        return MMM_OK;
    }
    kl_vx_t *vx = ws->vx;
    uint32_t *lab = ws->lab;
    ws->clock = 0;
    for (uint32_t v = 0; v < n; v++) {
        lab[v] = labels[v];
        vx[v].hpos = KL_NIL;
        ws->lc[v] = 0;
        ws->newexam[v] = 0;
    }
    kl_rebuild_lists(n, ws);
    kl_split(g, ws);
    kl_own_all(g, ws);
    double obj = kl_objective(g, ws);
    st.objective_before = obj;
    const uint32_t outer_max = s->outer_max ? s->outer_max : MMM_MC_KL_OUTER_DEFAULT;
    int cur = 0;
    size_t np_prev = 0;

    for (uint32_t it = 0; it < outer_max; it++) {
        if (s->stop && atomic_load_explicit(s->stop, memory_order_relaxed))
            break;
        if (ws->clock > UINT32_MAX - 4u * n - 4u)
            break; /* tick space exhausted (never in practice) */
        st.outer_iterations++;
        memcpy(ws->lab_save, lab, (size_t)n * sizeof(uint32_t));

        /* neighbouring pairs (a < b) across attractive edges, sorted, with the tick of
         * their last examination carried over from the previous iteration's list */
        uint32_t *pa = ws->pa[cur], *pb = ws->pb[cur], *pt = ws->pt[cur];
        const uint32_t *qa = ws->pa[cur ^ 1], *qb = ws->pb[cur ^ 1], *qt = ws->pt[cur ^ 1];
        size_t np = 0, q = 0;
        for (uint32_t c = 0; c < n; c++) {
            if (ws->csize[c] == 0)
                continue;
            const uint32_t cs = kl_next_cstamp(ws, n);
            size_t p0 = np;
            for (uint32_t v = ws->chead[c]; v != KL_NIL; v = ws->cnext[v]) {
                for (size_t j = g->off[v]; j < g->off[v + 1]; j++) {
                    uint32_t b = lab[g->nbr[j]];
                    if (b > c && ws->cst[b] != cs && g->w[j] > 0.0) {
                        ws->cst[b] = cs;
                        pb[np++] = b;
                    }
                }
            }
            kl_sort_u32(pb + p0, np - p0);
            for (size_t p = p0; p < np; p++) {
                pa[p] = c;
                while (q < np_prev && (qa[q] < c || (qa[q] == c && qb[q] < pb[p])))
                    q++;
                pt[p] = (q < np_prev && qa[q] == c && qb[q] == pb[p]) ? qt[q] : 0;
            }
        }
        uint32_t applied = 0;
        for (size_t p = 0; p < np; p++) {
            uint32_t a = pa[p], b = pb[p];
            if (ws->csize[a] == 0 || ws->csize[b] == 0)
                continue;
            if (pt[p] != 0 && ws->lc[a] < pt[p] && ws->lc[b] < pt[p])
                continue; /* examined, and neither changed since */
            pt[p] = ws->clock + 1;
            applied += kl_pair(g, s, ws, a, b, 0, &st) != 0;
        }
        /* moves into a new, empty cluster */
        for (uint32_t c = 0; c < n; c++) {
            if (ws->csize[c] < 2 || ws->nfree == 0)
                continue;
            if (ws->newexam[c] != 0 && ws->lc[c] < ws->newexam[c])
                continue;
            ws->newexam[c] = ws->clock + 1;
            uint32_t b = ws->freeids[--ws->nfree];
            ws->newexam[b] = 0;
            int r = kl_pair(g, s, ws, c, b, 1, &st);
            if (r == 0)
                ws->freeids[ws->nfree++] = b;
            applied += r != 0;
        }
        if (!applied)
            break;
        kl_split(g, ws);
        kl_own_all(g, ws); /* drop rounding drift of the incremental sums */
        double obj_new = kl_objective(g, ws);
        if (!(obj_new < obj - s->epsilon)) {
            /* not an improvement (rounding): undo this iteration and stop */
            memcpy(lab, ws->lab_save, (size_t)n * sizeof(uint32_t));
            break;
        }
        obj = obj_new;
        np_prev = np;
        cur ^= 1;
    }
    st.objective_after = obj;
    /* labels 0..k-1 in order of each cluster's smallest vertex */
    uint32_t *map = ws->newlab, k = 0;
    for (uint32_t c = 0; c < n; c++)
        map[c] = KL_NIL;
    for (uint32_t v = 0; v < n; v++) {
        uint32_t l = lab[v];
        if (map[l] == KL_NIL)
            map[l] = k++;
        labels[v] = map[l];
    }
    *out_k = k;
    if (stats)
        *stats = st;
    return MMM_OK;
}
