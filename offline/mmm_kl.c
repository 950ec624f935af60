/* mmm_kl.c - Kernighan-Lin with joins. See mmm_kl.h.
 *
 * Bookkeeping that keeps the passes cheap:
 *  - cluster ids are stable across outer iterations (a split keeps the id for one part);
 *  - a pair is examined again only when one of its clusters changed since its last pass (a
 *    pass depends on the two clusters only, so this skips nothing that could succeed);
 *  - pairs are only formed across attractive edges: with none between A and B, any exchange
 *    gains less than splitting the moved sets off on their own (covered by the passes against
 *    a new, empty cluster) and a join loses;
 *  - own[v] (sum of costs from v into its own cluster) is kept up to date on every accepted
 *    change, so a pass scans only the smaller cluster to find the border and its gains;
 *    vertices first reached during the move sequence get their gain lazily;
 *  - per-vertex pass data sits in one 32-byte record, the heap holds (gain, vertex) pairs;
 *  - "changed" is tracked by a version per cluster id, bumped on every change of the cluster
 *    (and when a freed id is reused); a pair remembers the two versions of its last pass. So
 *    whether a pass runs, and what it does, depends on its two clusters only: passes on
 *    disjoint clusters can run on different threads (mmm_kl.h);
 *  - labels are relaxed atomics: a pass reads a neighbour's label only to test membership in
 *    its own two clusters, which a pass on other clusters never changes;
 *  - free cluster ids are gathered (smallest on top) between steps, never during one. */
#include "mmm_kl.h"

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#define KL_NIL UINT32_MAX
#define KL_NEVER UINT32_MAX /* version: never examined */
#define KL_ARITY 4u /* heap fan-out: shallower sift-ups, which dominate */

typedef struct kl_vx {
    double own;    /* sum of costs into its own cluster */
    double gain;   /* objective decrease if moved to the other set (valid when seen) */
    uint32_t hpos; /* heap position or KL_NIL */
    uint32_t mark; /* 2*stamp: gain set in the current pass; 2*stamp+1: also moved */
} kl_vx_t;

typedef struct kl_he {
    double g;
    uint32_t v;
} kl_he_t;

/* Per-thread pass scratch and figures. */
typedef struct kl_thr {
    kl_he_t *heap;  /* max-heap of candidate vertices */
    uint32_t *mlog; /* move log of the current pass */
    mmm_kl_stats_t st;
    uint32_t applied;
} kl_thr_t;

struct mmm_kl_ws {
    uint32_t max_v;
    size_t max_pairs;
    uint32_t nthr;             /* threads the workspace has scratch for */
    kl_vx_t *vx;               /* per vertex */
    _Atomic uint32_t *lab;     /* per vertex: cluster id */
    uint32_t *lab_save;        /* labels before the current outer iteration */
    uint32_t *cnext, *cprev;   /* cluster member lists (per vertex) */
    uint32_t *chead, *csize;   /* per cluster id */
    uint32_t *ver;             /* per cluster id: bumped on every change */
    uint32_t *newexam;         /* per cluster id: version at its last new-cluster pass */
    uint32_t *freeids;         /* stack of empty cluster ids, smallest on top */
    uint32_t *cst;             /* per cluster: stamp for neighbour enumeration */
    uint32_t *stack, *newlab;  /* component relabelling */
    uint32_t *pa[2], *pb[2];   /* neighbouring pairs (a < b, sorted) */
    uint32_t *pva[2], *pvb[2]; /* versions of a and b at the pair's last pass */
    uint32_t *opoff;           /* [max_v+1] per cluster: offsets of its pairs in oplist */
    uint32_t *oplist;          /* [2*max_pairs] pairs of each cluster, in pair order */
    uint32_t *opcur;           /* per cluster: how many of its pairs are done */
    uint32_t *ready;           /* [max_pairs] queue of runnable pairs */
    uint32_t *newc, *newb;     /* step 2: cluster and the empty id it is paired with */
    kl_thr_t thr[MMM_MC_THREADS_MAX];
    uint32_t vstamp, cstamp;
    uint32_t nfree;
};

static inline uint32_t kl_lab(const mmm_kl_ws_t *ws, uint32_t v)
{
    return atomic_load_explicit(&ws->lab[v], memory_order_relaxed);
}

static inline void kl_setlab(mmm_kl_ws_t *ws, uint32_t v, uint32_t l)
{
    atomic_store_explicit(&ws->lab[v], l, memory_order_relaxed);
}

mmm_kl_ws_t *mmm_kl_ws_create_threads(uint32_t max_vertices, size_t max_half_edges,
                                      uint32_t threads)
{
    if (threads == 0 || threads > MMM_MC_THREADS_MAX)
        return NULL;
    mmm_kl_ws_t *ws = calloc(1, sizeof(*ws));
    if (!ws)
        return NULL;
    size_t nv = max_vertices ? max_vertices : 1;
    size_t np = max_half_edges / 2 + 1;
    ws->max_v = max_vertices;
    ws->max_pairs = np;
    ws->nthr = threads;
    ws->vx = calloc(nv, sizeof(kl_vx_t));
    ws->lab = malloc(nv * sizeof(*ws->lab));
    ws->lab_save = malloc(nv * sizeof(uint32_t));
    ws->cnext = malloc(nv * sizeof(uint32_t));
    ws->cprev = malloc(nv * sizeof(uint32_t));
    ws->chead = malloc(nv * sizeof(uint32_t));
    ws->csize = malloc(nv * sizeof(uint32_t));
    ws->ver = malloc(nv * sizeof(uint32_t));
    ws->newexam = malloc(nv * sizeof(uint32_t));
    ws->freeids = malloc(nv * sizeof(uint32_t));
    ws->cst = calloc(nv, sizeof(uint32_t));
    ws->stack = malloc(nv * sizeof(uint32_t));
    ws->newlab = malloc(nv * sizeof(uint32_t));
    ws->opoff = malloc((nv + 1) * sizeof(uint32_t));
    ws->oplist = malloc(2 * np * sizeof(uint32_t));
    ws->opcur = malloc(nv * sizeof(uint32_t));
    ws->ready = malloc(np * sizeof(uint32_t));
    ws->newc = malloc(nv * sizeof(uint32_t));
    ws->newb = malloc(nv * sizeof(uint32_t));
    int ok = ws->vx && ws->lab && ws->lab_save && ws->cnext && ws->cprev && ws->chead &&
             ws->csize && ws->ver && ws->newexam && ws->freeids && ws->cst && ws->stack &&
             ws->newlab && ws->opoff && ws->oplist && ws->opcur && ws->ready && ws->newc &&
             ws->newb;
    for (uint32_t t = 0; t < threads && ok; t++) {
        ws->thr[t].heap = malloc(nv * sizeof(kl_he_t));
        ws->thr[t].mlog = malloc(nv * sizeof(uint32_t));
        ok = ws->thr[t].heap && ws->thr[t].mlog;
    }
    for (int b = 0; b < 2 && ok; b++) {
        ws->pa[b] = malloc(np * sizeof(uint32_t));
        ws->pb[b] = malloc(np * sizeof(uint32_t));
        ws->pva[b] = malloc(np * sizeof(uint32_t));
        ws->pvb[b] = malloc(np * sizeof(uint32_t));
        ok = ws->pa[b] && ws->pb[b] && ws->pva[b] && ws->pvb[b];
    }
    if (!ok) {
        mmm_kl_ws_destroy(ws);
        return NULL;
    }
    for (size_t i = 0; i < nv; i++)
        ws->vx[i].hpos = KL_NIL;
    return ws;
}

mmm_kl_ws_t *mmm_kl_ws_create(uint32_t max_vertices, size_t max_half_edges)
{
    return mmm_kl_ws_create_threads(max_vertices, max_half_edges, 1);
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
    free(ws->ver);
    free(ws->newexam);
    free(ws->freeids);
    free(ws->cst);
    free(ws->stack);
    free(ws->newlab);
    free(ws->opoff);
    free(ws->oplist);
    free(ws->opcur);
    free(ws->ready);
    free(ws->newc);
    free(ws->newb);
    for (uint32_t t = 0; t < MMM_MC_THREADS_MAX; t++) {
        free(ws->thr[t].heap);
        free(ws->thr[t].mlog);
    }
    for (int b = 0; b < 2; b++) {
        free(ws->pa[b]);
        free(ws->pb[b]);
        free(ws->pva[b]);
        free(ws->pvb[b]);
    }
    free(ws);
}

/* ---- 4-ary max-heap of (gain, vertex) on (gain desc, vertex asc), per thread ---- */

static inline int kl_better(kl_he_t x, kl_he_t y)
{
    return x.g > y.g || (x.g == y.g && x.v < y.v);
}

static void kl_sift_up(kl_vx_t *vx, kl_he_t *h, uint32_t i)
{
    kl_he_t e = h[i];
    while (i > 0) {
        uint32_t p = (i - 1) / KL_ARITY;
        if (!kl_better(e, h[p]))
            break;
        h[i] = h[p];
        vx[h[i].v].hpos = i;
        i = p;
    }
    h[i] = e;
    vx[e.v].hpos = i;
}

static void kl_sift_down(kl_vx_t *vx, kl_he_t *h, uint32_t i, uint32_t size)
{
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
        vx[h[i].v].hpos = i;
        i = c;
    }
    h[i] = e;
    vx[e.v].hpos = i;
}

static uint32_t kl_pop(kl_vx_t *vx, kl_he_t *h, uint32_t *size)
{
    uint32_t v = h[0].v;
    vx[v].hpos = KL_NIL;
    (*size)--;
    if (*size > 0) {
        h[0] = h[*size];
        vx[h[0].v].hpos = 0;
        kl_sift_down(vx, h, 0, *size);
    }
    return v;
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

static uint32_t kl_next_cstamp(mmm_kl_ws_t *ws, uint32_t n)
{
    if (ws->cstamp == UINT32_MAX) {
        memset(ws->cst, 0, (size_t)n * sizeof(uint32_t));
        ws->cstamp = 0;
    }
    return ++ws->cstamp;
}

/* Gather the free-id stack (smallest free id on top) from the cluster sizes. */
static void kl_gather_free(uint32_t n, mmm_kl_ws_t *ws)
{
    ws->nfree = 0;
    for (uint32_t c = n; c-- > 0;)
        if (ws->csize[c] == 0)
            ws->freeids[ws->nfree++] = c;
}

/* Rebuild member lists and the free-id stack from the labels. */
static void kl_rebuild_lists(uint32_t n, mmm_kl_ws_t *ws)
{
    for (uint32_t c = 0; c < n; c++) {
        ws->chead[c] = KL_NIL;
        ws->csize[c] = 0;
    }
    for (uint32_t v = n; v-- > 0;)
        kl_list_add(ws, kl_lab(ws, v), v);
    kl_gather_free(n, ws);
}

/* own[v] from scratch. */
static void kl_own_all(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws)
{
    kl_vx_t *vx = ws->vx;
    for (uint32_t v = 0; v < g->n; v++) {
        double s = 0.0;
        const uint32_t l = kl_lab(ws, v);
        for (size_t j = g->off[v]; j < g->off[v + 1]; j++)
            if (kl_lab(ws, g->nbr[j]) == l)
                s += g->w[j];
        vx[v].own = s;
    }
}

/* Objective of the working labels (same order and summation as mmm_mc_csr_objective). */
static double kl_objective(const mmm_mc_csr_t *g, const mmm_kl_ws_t *ws)
{
    double sum = 0.0, comp = 0.0;
    for (uint32_t i = 0; i < g->n; i++) {
        const uint32_t li = kl_lab(ws, i);
        for (size_t j = g->off[i]; j < g->off[i + 1]; j++) {
            uint32_t b = g->nbr[j];
            if (b > i && kl_lab(ws, b) != li) {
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
 * others get free ids; both versions are bumped. Rebuilds lists and the free stack. */
static void kl_split(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws)
{
    const uint32_t n = g->n;
    uint32_t *nl = ws->newlab;
    for (uint32_t v = 0; v < n; v++)
        nl[v] = KL_NIL;
    const uint32_t cs = kl_next_cstamp(ws, n);
    for (uint32_t s = 0; s < n; s++) {
        if (nl[s] != KL_NIL)
            continue;
        uint32_t l = kl_lab(ws, s), c = l, sp = 0;
        if (ws->cst[l] != cs) {
            ws->cst[l] = cs;
        } else {
            /* a second component of l: a fresh id (csize is exact, so the stack is) */
            c = ws->freeids[--ws->nfree];
            ws->cst[c] = cs;
            ws->ver[c]++;
            ws->ver[l]++;
            ws->newexam[c] = KL_NEVER;
        }
        nl[s] = c;
        ws->stack[sp++] = s;
        while (sp > 0) {
            uint32_t x = ws->stack[--sp];
            for (size_t j = g->off[x]; j < g->off[x + 1]; j++) {
                uint32_t y = g->nbr[j];
                if (nl[y] == KL_NIL && kl_lab(ws, y) == l) {
                    nl[y] = c;
                    ws->stack[sp++] = y;
                }
            }
        }
    }
    for (uint32_t v = 0; v < n; v++)
        kl_setlab(ws, v, nl[v]);
    kl_rebuild_lists(n, ws);
}

static inline void kl_seen(kl_vx_t *x, uint32_t stamp)
{
    if ((x->mark >> 1) != stamp) {
        x->mark = stamp << 1;
        x->gain = -x->own;
    }
}

/* Two-set KL pass between clusters a and b (b_new: b is a fresh empty cluster), on thread
 * scratch t with a stamp no other pass of this outer iteration uses. Applies the better of
 * the best move prefix and the join when it gains more than eps. Reads and writes only the
 * vertices of a and b (and tests other vertices' labels against a and b).
 * Returns 0 nothing applied, 1 moves applied, 2 joined. */
static int kl_pair(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                   kl_thr_t *t, uint32_t stamp, uint32_t a, uint32_t b, int b_new)
{
    kl_vx_t *vx = ws->vx;
    kl_he_t *heap = t->heap;
    const size_t *off = g->off;
    const uint32_t *nbr = g->nbr;
    const double *w = g->w;
    uint32_t hs = 0;
    double join = 0.0;
    if (b_new) {
        for (uint32_t v = ws->chead[a]; v != KL_NIL; v = ws->cnext[v]) {
            kl_seen(&vx[v], stamp);
            heap[hs].g = vx[v].gain;
            heap[hs].v = v;
            vx[v].hpos = hs++;
        }
    } else {
        /* scan the smaller cluster: its border, the other side's border, all their gains */
        uint32_t sa = (ws->csize[a] <= ws->csize[b]) ? a : b, so = (sa == a) ? b : a;
        for (uint32_t v = ws->chead[sa]; v != KL_NIL; v = ws->cnext[v]) {
            int border = 0;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                if (kl_lab(ws, nbr[j]) != so)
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
                    heap[hs].v = nbr[j];
                    x->hpos = hs++;
                }
            }
            if (border) {
                heap[hs].v = v;
                vx[v].hpos = hs++;
            }
        }
        for (uint32_t i = 0; i < hs; i++)
            heap[i].g = vx[heap[i].v].gain;
    }
    for (uint32_t i = hs / KL_ARITY + 1; i-- > 0;)
        if (i < hs)
            kl_sift_down(vx, heap, i, hs);

    uint32_t nm = 0, best_i = 0;
    double cum = 0.0, best = 0.0;
    const uint32_t inner_max = s->inner_max ? s->inner_max : UINT32_MAX;
    const uint32_t patience = s->patience ? s->patience : UINT32_MAX;
    const uint32_t moved = (stamp << 1) | 1u;
    while (hs > 0 && nm < inner_max && nm - best_i <= patience) {
        uint32_t v = kl_pop(vx, heap, &hs);
        uint32_t from = kl_lab(ws, v), to = (from == a) ? b : a;
        cum += vx[v].gain;
        kl_setlab(ws, v, to);
        vx[v].mark = moved;
        t->mlog[nm++] = v;
        if (cum > best) {
            best = cum;
            best_i = nm;
        }
        for (size_t j = off[v]; j < off[v + 1]; j++) {
            const uint32_t u = nbr[j];
            const uint32_t lw = kl_lab(ws, u);
            if (lw != a && lw != b)
                continue;
            kl_vx_t *x = &vx[u];
            if (x->mark == moved)
                continue;
            kl_seen(x, stamp);
            /* v left x's side: x gains 2c; v joined x's side: x loses 2c */
            const double d = (lw == from) ? 2.0 * w[j] : -2.0 * w[j];
            x->gain += d;
            if (x->hpos == KL_NIL) {
                if (lw == from) { /* x is on the border now */
                    heap[hs].g = x->gain;
                    heap[hs].v = u;
                    x->hpos = hs++;
                    kl_sift_up(vx, heap, hs - 1);
                }
                continue;
            }
            heap[x->hpos].g = x->gain;
            if (d > 0.0)
                kl_sift_up(vx, heap, x->hpos);
            else if (d < 0.0)
                kl_sift_down(vx, heap, x->hpos, hs);
        }
    }
    for (uint32_t i = 0; i < hs; i++)
        vx[heap[i].v].hpos = KL_NIL;
    t->st.pairs_tried++;
    t->st.moves_tried += nm;
    /* back to the labels before the pass */
    for (uint32_t i = 0; i < nm; i++) {
        uint32_t v = t->mlog[i];
        kl_setlab(ws, v, kl_lab(ws, v) == a ? b : a);
    }

    const double eps = s->epsilon;
    if (!b_new && join > best && join > eps) {
        /* join the smaller cluster into the larger */
        uint32_t sm = (ws->csize[a] <= ws->csize[b]) ? a : b, bg = (sm == a) ? b : a;
        for (uint32_t v = ws->chead[sm]; v != KL_NIL; v = ws->cnext[v]) {
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                if (kl_lab(ws, nbr[j]) == bg) {
                    vx[v].own += w[j];
                    vx[nbr[j]].own += w[j];
                }
            }
        }
        uint32_t v = ws->chead[sm];
        while (v != KL_NIL) {
            uint32_t nx = ws->cnext[v];
            kl_setlab(ws, v, bg);
            kl_list_add(ws, bg, v);
            v = nx;
        }
        ws->chead[sm] = KL_NIL;
        ws->csize[sm] = 0;
        ws->ver[bg]++;
        ws->ver[sm]++;
        t->st.joins_applied++;
        return 2;
    }
    if (best > eps) {
        for (uint32_t i = 0; i < best_i; i++) {
            uint32_t v = t->mlog[i];
            uint32_t from = kl_lab(ws, v), to = (from == a) ? b : a;
            double nown = 0.0;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                const uint32_t lw = kl_lab(ws, nbr[j]);
                if (lw == from) {
                    vx[nbr[j]].own -= w[j];
                } else if (lw == to) {
                    vx[nbr[j]].own += w[j];
                    nown += w[j];
                }
            }
            vx[v].own = nown;
            kl_setlab(ws, v, to);
            kl_list_del(ws, from, v);
            kl_list_add(ws, to, v);
        }
        ws->ver[a]++;
        ws->ver[b]++;
        t->st.moves_applied++;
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

/* ---- the passes of one outer iteration, on a team of threads ---- */

typedef struct kl_team {
    const mmm_mc_csr_t *g;
    const mmm_kl_settings_t *s;
    mmm_kl_ws_t *ws;
    uint32_t nthreads;
    pthread_mutex_t mu;
    pthread_cond_t cv_job;   /* a new step for the helpers, or quit */
    pthread_cond_t cv_ready; /* a pair became runnable, or the step ended */
    pthread_cond_t cv_idle;  /* a helper left the step */
    uint32_t gen;            /* step counter */
    int quit;
    int kind;                /* 1 = pairs (step 1), 2 = new clusters (step 2) */
    uint32_t busy;           /* helpers inside the current step */
    /* step 1 */
    const uint32_t *pa, *pb;
    uint32_t *pva, *pvb;
    size_t np, qhead, qtail, ndone;
    /* step 1 and 2 */
    uint32_t stamp0;         /* pass i uses stamp stamp0 + i */
    /* step 2 */
    uint32_t nnew;
    atomic_uint nextnew;
} kl_team_t;

/* Step 1, pair p on thread scratch t: skip or pass. */
static void kl_do_pair(kl_team_t *tm, kl_thr_t *t, size_t p)
{
    mmm_kl_ws_t *ws = tm->ws;
    const uint32_t a = tm->pa[p], b = tm->pb[p];
    if (ws->csize[a] == 0 || ws->csize[b] == 0)
        return;
    if (tm->pva[p] == ws->ver[a] && tm->pvb[p] == ws->ver[b])
        return; /* examined, and neither changed since */
    tm->pva[p] = ws->ver[a];
    tm->pvb[p] = ws->ver[b];
    t->applied += kl_pair(tm->g, tm->s, ws, t, tm->stamp0 + (uint32_t)p, a, b, 0) != 0;
}

/* Called with mu held: pair p is done; queue the pairs it was holding back. */
static void kl_pair_done(kl_team_t *tm, size_t p)
{
    mmm_kl_ws_t *ws = tm->ws;
    const uint32_t cl[2] = {tm->pa[p], tm->pb[p]};
    int woke = 0;
    for (int i = 0; i < 2; i++) {
        const uint32_t c = cl[i];
        const uint32_t k = ++ws->opcur[c];
        if (ws->opoff[c] + k >= ws->opoff[c + 1])
            continue;
        const uint32_t q = ws->oplist[ws->opoff[c] + k];
        const uint32_t o = (tm->pa[q] == c) ? tm->pb[q] : tm->pa[q];
        if (ws->oplist[ws->opoff[o] + ws->opcur[o]] == q) {
            ws->ready[tm->qtail++] = q;
            woke = 1;
        }
    }
    tm->ndone++;
    if (woke || tm->ndone == tm->np)
        pthread_cond_broadcast(&tm->cv_ready);
}

static void kl_step_pairs(kl_team_t *tm, kl_thr_t *t)
{
    pthread_mutex_lock(&tm->mu);
    for (;;) {
        while (tm->qhead == tm->qtail && tm->ndone < tm->np)
            pthread_cond_wait(&tm->cv_ready, &tm->mu);
        if (tm->qhead == tm->qtail)
            break;
        size_t p = tm->ws->ready[tm->qhead++];
        pthread_mutex_unlock(&tm->mu);
        kl_do_pair(tm, t, p);
        pthread_mutex_lock(&tm->mu);
        kl_pair_done(tm, p);
    }
    pthread_mutex_unlock(&tm->mu);
}

static void kl_step_new(kl_team_t *tm, kl_thr_t *t)
{
    mmm_kl_ws_t *ws = tm->ws;
    for (;;) {
        uint32_t i = atomic_fetch_add(&tm->nextnew, 1u);
        if (i >= tm->nnew)
            break;
        t->applied +=
            kl_pair(tm->g, tm->s, ws, t, tm->stamp0 + i, ws->newc[i], ws->newb[i], 1) != 0;
    }
}

typedef struct kl_helper {
    kl_team_t *tm;
    kl_thr_t *t;
} kl_helper_t;

static void *kl_helper_main(void *arg)
{
    kl_helper_t *h = arg;
    kl_team_t *tm = h->tm;
    uint32_t seen = 0;
    pthread_mutex_lock(&tm->mu);
    for (;;) {
        while (!tm->quit && tm->gen == seen)
            pthread_cond_wait(&tm->cv_job, &tm->mu);
        if (tm->quit)
            break;
        seen = tm->gen;
        int kind = tm->kind;
        pthread_mutex_unlock(&tm->mu);
        if (kind == 1)
            kl_step_pairs(tm, h->t);
        else
            kl_step_new(tm, h->t);
        pthread_mutex_lock(&tm->mu);
        tm->busy--;
        pthread_cond_broadcast(&tm->cv_idle);
    }
    pthread_mutex_unlock(&tm->mu);
    return NULL;
}

/* Run a step on all threads (the caller is thread 0) and wait for its end. */
static void kl_team_step(kl_team_t *tm, int kind)
{
    if (tm->nthreads > 1) {
        pthread_mutex_lock(&tm->mu);
        tm->kind = kind;
        tm->busy = tm->nthreads - 1;
        tm->gen++;
        pthread_cond_broadcast(&tm->cv_job);
        pthread_mutex_unlock(&tm->mu);
    }
    if (kind == 1)
        kl_step_pairs(tm, &tm->ws->thr[0]);
    else
        kl_step_new(tm, &tm->ws->thr[0]);
    if (tm->nthreads > 1) {
        pthread_mutex_lock(&tm->mu);
        while (tm->busy > 0)
            pthread_cond_wait(&tm->cv_idle, &tm->mu);
        pthread_mutex_unlock(&tm->mu);
    }
}

/* Step 1: the per-cluster pair lists and the initially runnable pairs. */
static void kl_prepare_pairs(kl_team_t *tm, uint32_t n)
{
    mmm_kl_ws_t *ws = tm->ws;
    uint32_t *opoff = ws->opoff;
    memset(opoff, 0, ((size_t)n + 1) * sizeof(uint32_t));
    for (size_t p = 0; p < tm->np; p++) {
        opoff[tm->pa[p] + 1]++;
        opoff[tm->pb[p] + 1]++;
    }
    for (uint32_t c = 0; c < n; c++) {
        opoff[c + 1] += opoff[c];
        ws->opcur[c] = 0;
    }
    for (size_t p = 0; p < tm->np; p++) { /* opcur as fill cursor, then reset */
        ws->oplist[opoff[tm->pa[p]] + ws->opcur[tm->pa[p]]++] = (uint32_t)p;
        ws->oplist[opoff[tm->pb[p]] + ws->opcur[tm->pb[p]]++] = (uint32_t)p;
    }
    for (uint32_t c = 0; c < n; c++)
        ws->opcur[c] = 0;
    tm->qhead = tm->qtail = tm->ndone = 0;
    for (size_t p = 0; p < tm->np; p++) {
        const uint32_t a = tm->pa[p], b = tm->pb[p];
        if (ws->oplist[opoff[a]] == p && ws->oplist[opoff[b]] == p)
            ws->ready[tm->qtail++] = (uint32_t)p;
    }
}

mmm_status_t mmm_kl_run(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                        uint32_t *labels, uint32_t *out_k, mmm_kl_stats_t *stats)
{
    if (!g || !s || !ws || !out_k || (g->n && (!labels || !g->off)))
        return MMM_E_INVAL;
    if (!(s->epsilon >= 0.0) || !isfinite(s->epsilon))
        return MMM_E_INVAL;
    const uint32_t nthreads = s->threads > 1 ? s->threads : 1;
    if (nthreads > ws->nthr)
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
    for (uint32_t v = 0; v < n; v++) {
        kl_setlab(ws, v, labels[v]);
        vx[v].hpos = KL_NIL;
        vx[v].mark = 0;
        ws->ver[v] = 0;
        ws->newexam[v] = KL_NEVER;
    }
    for (uint32_t t = 0; t < nthreads; t++)
        memset(&ws->thr[t].st, 0, sizeof(ws->thr[t].st));
    ws->vstamp = 0;
    kl_rebuild_lists(n, ws);
    kl_split(g, ws);
    kl_own_all(g, ws);
    double obj = kl_objective(g, ws);
    st.objective_before = obj;
    const uint32_t outer_max = s->outer_max ? s->outer_max : MMM_MC_KL_OUTER_DEFAULT;

    kl_team_t tm;
    memset(&tm, 0, sizeof(tm));
    tm.g = g;
    tm.s = s;
    tm.ws = ws;
    tm.nthreads = nthreads;
    atomic_init(&tm.nextnew, 0u);
    kl_helper_t helpers[MMM_MC_THREADS_MAX];
    pthread_t th[MMM_MC_THREADS_MAX];
    uint32_t started = 0;
    mmm_status_t ret = MMM_OK;
    if (nthreads > 1) {
        pthread_mutex_init(&tm.mu, NULL);
        pthread_cond_init(&tm.cv_job, NULL);
        pthread_cond_init(&tm.cv_ready, NULL);
        pthread_cond_init(&tm.cv_idle, NULL);
        for (uint32_t t = 1; t < nthreads; t++) {
            helpers[t].tm = &tm;
            helpers[t].t = &ws->thr[t];
            if (pthread_create(&th[t], NULL, kl_helper_main, &helpers[t]) != 0) {
                ret = MMM_E_BACKEND;
                break;
            }
            started++;
        }
        tm.nthreads = started + 1;
    } else {
        pthread_mutex_init(&tm.mu, NULL);
        pthread_cond_init(&tm.cv_ready, NULL);
    }

    int cur = 0;
    size_t np_prev = 0;
    for (uint32_t it = 0; it < outer_max && ret == MMM_OK; it++) {
        if (s->stop && atomic_load_explicit(s->stop, memory_order_relaxed))
            break;
        st.outer_iterations++;
        for (uint32_t v = 0; v < n; v++)
            ws->lab_save[v] = kl_lab(ws, v);

        /* neighbouring pairs (a < b) across attractive edges, sorted, with the versions of
         * their last examination carried over from the previous iteration's list */
        uint32_t *pa = ws->pa[cur], *pb = ws->pb[cur];
        uint32_t *pva = ws->pva[cur], *pvb = ws->pvb[cur];
        const uint32_t *qa = ws->pa[cur ^ 1], *qb = ws->pb[cur ^ 1];
        const uint32_t *qva = ws->pva[cur ^ 1], *qvb = ws->pvb[cur ^ 1];
        size_t np = 0, q = 0;
        for (uint32_t c = 0; c < n; c++) {
            if (ws->csize[c] == 0)
                continue;
            const uint32_t cs = kl_next_cstamp(ws, n);
            size_t p0 = np;
            for (uint32_t v = ws->chead[c]; v != KL_NIL; v = ws->cnext[v]) {
                for (size_t j = g->off[v]; j < g->off[v + 1]; j++) {
                    uint32_t b = kl_lab(ws, g->nbr[j]);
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
                const int had = q < np_prev && qa[q] == c && qb[q] == pb[p];
                pva[p] = had ? qva[q] : KL_NEVER;
                pvb[p] = had ? qvb[q] : KL_NEVER;
            }
        }
        /* unique stamps for this iteration's passes (np pairs + at most n new-cluster ones) */
        if ((uint64_t)ws->vstamp + np + n + 2 >= (UINT32_MAX >> 1)) {
            for (uint32_t v = 0; v < n; v++)
                vx[v].mark = 0;
            ws->vstamp = 0;
        }
        for (uint32_t t = 0; t < tm.nthreads; t++)
            ws->thr[t].applied = 0;
        /* step 1: pairs */
        tm.pa = pa;
        tm.pb = pb;
        tm.pva = pva;
        tm.pvb = pvb;
        tm.np = np;
        tm.stamp0 = ws->vstamp + 1;
        ws->vstamp += (uint32_t)np;
        kl_prepare_pairs(&tm, n);
        if (np > 0)
            kl_team_step(&tm, 1);
        /* step 2: moves into a new, empty cluster, for every cluster changed since */
        kl_gather_free(n, ws);
        tm.nnew = 0;
        for (uint32_t c = 0; c < n; c++) {
            if (ws->csize[c] < 2 || ws->nfree == 0)
                continue;
            if (ws->newexam[c] == ws->ver[c])
                continue;
            ws->newexam[c] = ws->ver[c];
            uint32_t b = ws->freeids[--ws->nfree];
            ws->ver[b]++;
            ws->newexam[b] = KL_NEVER;
            ws->newc[tm.nnew] = c;
            ws->newb[tm.nnew] = b;
            tm.nnew++;
        }
        tm.stamp0 = ws->vstamp + 1;
        ws->vstamp += tm.nnew;
        atomic_store(&tm.nextnew, 0u);
        if (tm.nnew > 0)
            kl_team_step(&tm, 2);
        uint32_t applied = 0;
        for (uint32_t t = 0; t < tm.nthreads; t++)
            applied += ws->thr[t].applied;
        if (!applied)
            break;
        kl_gather_free(n, ws);
        kl_split(g, ws);
        kl_own_all(g, ws); /* drop rounding drift of the incremental sums */
        double obj_new = kl_objective(g, ws);
        if (!(obj_new < obj - s->epsilon)) {
            /* not an improvement (rounding): undo this iteration and stop */
            for (uint32_t v = 0; v < n; v++)
                kl_setlab(ws, v, ws->lab_save[v]);
            break;
        }
        obj = obj_new;
        np_prev = np;
        cur ^= 1;
    }
    if (nthreads > 1) {
        pthread_mutex_lock(&tm.mu);
        tm.quit = 1;
        pthread_cond_broadcast(&tm.cv_job);
        pthread_mutex_unlock(&tm.mu);
        for (uint32_t t = 1; t <= started; t++)
            pthread_join(th[t], NULL);
        pthread_cond_destroy(&tm.cv_job);
        pthread_cond_destroy(&tm.cv_idle);
    }
    pthread_cond_destroy(&tm.cv_ready);
    pthread_mutex_destroy(&tm.mu);
    if (ret != MMM_OK)
        return ret;
    for (uint32_t t = 0; t < nthreads; t++) {
        st.pairs_tried += ws->thr[t].st.pairs_tried;
        st.moves_tried += ws->thr[t].st.moves_tried;
        st.moves_applied += ws->thr[t].st.moves_applied;
        st.joins_applied += ws->thr[t].st.joins_applied;
    }
    st.objective_after = obj;
    /* labels 0..k-1 in order of each cluster's smallest vertex */
    uint32_t *map = ws->newlab, k = 0;
    for (uint32_t c = 0; c < n; c++)
        map[c] = KL_NIL;
    for (uint32_t v = 0; v < n; v++) {
        uint32_t l = kl_lab(ws, v);
        if (map[l] == KL_NIL)
            map[l] = k++;
        labels[v] = map[l];
    }
    *out_k = k;
    if (stats)
        *stats = st;
    return MMM_OK;
}
