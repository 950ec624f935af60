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
 *  - a pass only reads the shared state (labels, own, member lists) and writes its tentative
 *    gains, heap positions and marks into the scratch of its thread; what it found (nothing,
 *    a join, or a prefix of its move log) is applied afterwards by one thread;
 *  - "changed" is tracked by a version per cluster id, bumped on every change of the cluster;
 *    a pair remembers the two versions of its last pass;
 *  - each vertex's adjacency is kept partitioned, same-cluster neighbours first (rebuilt with
 *    own[] every outer iteration), plus a list of neighbours that joined its cluster since; a
 *    moved vertex visits only those and the cross edges the smaller side's scan found, not
 *    its whole adjacency (vertices that moved twice, or whose neighbour did, fall back to the
 *    whole adjacency). Every gain gets the same updates in the same order as with the whole
 *    adjacency, so this changes no result;
 *  - heap keys are lowered lazily (refreshed when they reach the top);
 *  - heuristic, not exact: a cluster-singleton pair is not examined again when nothing changed
 *    at the vertex or its neighbours since its last pass (an event stamp per vertex), and such
 *    passes end after settings.singleton_patience moves without a new best.
 *
 * Threads (mmm_kl.h): the pairs of step 1 are taken in windows of consecutive pairs; the passes
 * a window needs, judged on the state at its start, are computed in parallel, then one thread
 * walks the window in pair order, decides again with the current state whether each pair
 * needs a pass, uses the computed outcome when the versions of both clusters are still those
 * it was computed on (a pass depends on its two clusters only) and recomputes it otherwise.
 * That is exactly the one-thread order of events, so the labels do not depend on the thread
 * count. Step 2's passes touch disjoint clusters: all computed in parallel, then applied in
 * cluster order with the free ids handed out as on one thread. */
#include "mmm_kl.h"

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_rng.h"

#define KL_NIL UINT32_MAX
#define KL_NEVER UINT32_MAX /* version: never examined */
#define KL_ARITY 4u         /* heap fan-out: shallower sift-ups, which dominate */
#define KL_WAVE_PER_THREAD 4u /* passes computed ahead per thread in a window */
#define KL_WAVE_MAX (KL_WAVE_PER_THREAD * MMM_MC_THREADS_MAX)
#define KL_NOTDONE 255u /* outcome: not computed (recompute when applying) */

/* Per-vertex pass scratch of one thread. */
typedef struct kl_pv {
    double gain;   /* objective decrease if moved to the other set (valid when seen) */
    uint32_t hpos; /* heap position or KL_NIL */
    uint32_t mark; /* 2*stamp: gain set in the current pass; 2*stamp+1: also moved */
    uint32_t xhead; /* first cross edge of this vertex in the pass (valid when xst == stamp) */
    uint32_t xst;   /* pass stamp of xhead */
} kl_pv_t;

typedef struct kl_he {
    double g;
    uint32_t v;
} kl_he_t;

/* Per-thread scratch. */
typedef struct kl_thr {
    kl_pv_t *pv;     /* per vertex */
    kl_he_t *heap;   /* max-heap of candidate vertices */
    uint32_t *mlog;  /* move log of the current pass */
    uint32_t *rbuf;  /* move prefixes of the outcomes computed in the current window */
    uint32_t *xnbr;  /* cross edges of the larger cluster's vertices found by the scan of the
                        smaller one: neighbour, */
    double *xw;      /* cost, */
    uint32_t *xnext; /* next cross edge of the same vertex (in adjacency order) */
    uint32_t *xtail; /* per vertex: last cross edge (valid when xst == stamp) */
    size_t rlen;     /* used part of rbuf (capacity: max_v) */
    uint32_t vstamp; /* pass stamp */
} kl_thr_t;

/* Outcome of one pass. */
typedef struct kl_out {
    uint32_t kind;   /* 0 nothing, 1 moves, 2 join, KL_NOTDONE */
    uint32_t va, vb; /* versions of the two clusters it was computed on */
    uint32_t len;    /* moves of the prefix (kind 1) */
    uint32_t nm;     /* tentative moves of the pass */
    double gain;     /* objective decrease of the move prefix or join (kind 1, 2) */
    uint32_t thr;    /* thread whose rbuf holds the prefix */
    size_t off;      /* offset of the prefix in that rbuf */
} kl_out_t;

struct mmm_kl_ws {
    uint32_t max_v;
    size_t max_pairs;
    uint32_t nthr;             /* threads the workspace has scratch for */
    double *own;               /* per vertex */
    /* each vertex's adjacency, same-cluster neighbours first (stable), as of the last
     * kl_own_all. Unless dirty[v] == iter (v moved, or a neighbour joined v's cluster since),
     * the front part holds all of v's same-cluster neighbours (and maybe some that left) */
    uint32_t *knbr;            /* per half-edge (index off[v] - off[0]) */
    double *kw;                /* per half-edge */
    uint32_t *kown;            /* per vertex: same-cluster neighbours at the front */
    uint32_t *dirty;           /* per vertex: iter when its front part went stale */
    uint32_t *gone;            /* per vertex: iter when a same-cluster neighbour left (so its
                                  front part and joined list may hold vertices of other
                                  clusters; otherwise every entry is still in its cluster) */
    uint32_t iter;             /* partition stamp */
    /* neighbours that joined a vertex's cluster since the partition (first move of the
     * joining vertex in this iteration; later moves make the neighbours dirty instead) */
    uint32_t *ehead, *etail, *est; /* per vertex: list, valid when est[v] == iter */
    uint32_t *enbr, *enext;    /* pool (max_h entries): neighbour, next in the list */
    double *ew;                /* pool: cost */
    size_t ne;                 /* used pool entries */
    size_t max_h;              /* half-edges the workspace holds */
    uint32_t *lab;             /* per vertex: cluster id */
    uint32_t *lab_save;        /* labels before the current outer iteration */
    uint32_t *cnext, *cprev;   /* cluster member lists (per vertex) */
    uint32_t *chead, *csize;   /* per cluster id */
    uint32_t *ver;             /* per cluster id: bumped on every change */
    uint32_t *newexam;         /* per cluster id: version at its last new-cluster pass */
    uint32_t *freeids;         /* stack of empty cluster ids, smallest on top */
    uint32_t *cst;             /* per cluster: stamp for neighbour enumeration */
    uint32_t *csplit;          /* per cluster: stamp, may have come apart (kl_split) */
    uint32_t *stack, *newlab;  /* component relabelling */
    uint32_t *pa[2], *pb[2];   /* neighbouring pairs (a < b, sorted) */
    uint32_t *pva[2], *pvb[2]; /* versions of a and b at the pair's last pass */
    uint32_t *pev[2];          /* event counter at the pair's last pass */
    uint32_t *touch;           /* per vertex: event of the last change of its label or own */
    uint32_t event;            /* counter of applied outcomes in this run */
    uint32_t ev_own;           /* event of the last kl_own_all */
    uint32_t *newc, *newb;     /* step 2: cluster and the empty id it is paired with */
    uint8_t *due;              /* per cluster: holds a focus vertex or changed in this run
                                  (with settings.focus, only their pairs are listed) */
    uint64_t *pkey;            /* focus: pair keys (a << 32 | b) to sort */
    uint8_t *pfocus;           /* mmm_kl_perturb: per vertex, the focus of a round's KL */
    uint32_t *ptrial;          /* mmm_kl_perturb: per vertex, a round's labels */
    uint32_t *psize;           /* mmm_kl_perturb: per label, cluster size */
    uint8_t *pwarm;            /* mmm_kl_perturb: per vertex, own sum to recompute */
    kl_out_t *newout;          /* step 2 outcomes, per entry */
    kl_out_t wout[KL_WAVE_MAX]; /* step 1 outcomes of the current window */
    uint32_t wpair[KL_WAVE_MAX]; /* pair of each of them */
    kl_thr_t thr[MMM_MC_THREADS_MAX];
    uint32_t cstamp;
    uint32_t nfree;
};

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
    ws->own = malloc(nv * sizeof(double));
    size_t nhh = max_half_edges ? max_half_edges : 1;
    ws->max_h = max_half_edges;
    ws->knbr = malloc(nhh * sizeof(uint32_t));
    ws->kw = malloc(nhh * sizeof(double));
    ws->kown = malloc(nv * sizeof(uint32_t));
    ws->dirty = calloc(nv, sizeof(uint32_t));
    ws->gone = calloc(nv, sizeof(uint32_t));
    ws->touch = calloc(nv, sizeof(uint32_t));
    ws->ehead = malloc(nv * sizeof(uint32_t));
    ws->etail = malloc(nv * sizeof(uint32_t));
    ws->est = calloc(nv, sizeof(uint32_t));
    ws->enbr = malloc(nhh * sizeof(uint32_t));
    ws->enext = malloc(nhh * sizeof(uint32_t));
    ws->ew = malloc(nhh * sizeof(double));
    ws->lab = malloc(nv * sizeof(uint32_t));
    ws->lab_save = malloc(nv * sizeof(uint32_t));
    ws->cnext = malloc(nv * sizeof(uint32_t));
    ws->cprev = malloc(nv * sizeof(uint32_t));
    ws->chead = malloc(nv * sizeof(uint32_t));
    ws->csize = malloc(nv * sizeof(uint32_t));
    ws->ver = malloc(nv * sizeof(uint32_t));
    ws->newexam = malloc(nv * sizeof(uint32_t));
    ws->freeids = malloc(nv * sizeof(uint32_t));
    ws->cst = calloc(nv, sizeof(uint32_t));
    ws->csplit = calloc(nv, sizeof(uint32_t));
    ws->stack = malloc(nv * sizeof(uint32_t));
    ws->newlab = malloc(nv * sizeof(uint32_t));
    ws->newc = malloc(nv * sizeof(uint32_t));
    ws->newb = malloc(nv * sizeof(uint32_t));
    ws->newout = malloc(nv * sizeof(kl_out_t));
    ws->due = calloc(nv, 1);
    ws->pkey = malloc(np * sizeof(uint64_t));
    ws->pfocus = calloc(nv, 1);
    ws->ptrial = malloc(nv * sizeof(uint32_t));
    ws->psize = malloc(nv * sizeof(uint32_t));
    ws->pwarm = calloc(nv, 1);
    int ok = ws->own && ws->knbr && ws->kw && ws->kown && ws->dirty && ws->gone && ws->touch && ws->ehead &&
             ws->etail && ws->est && ws->enbr && ws->enext && ws->ew && ws->lab &&
             ws->lab_save && ws->cnext && ws->cprev && ws->chead &&
             ws->csize && ws->ver && ws->newexam && ws->freeids && ws->cst && ws->csplit &&
             ws->stack &&
             ws->newlab && ws->newc && ws->newb && ws->newout &&
             ws->due && ws->pkey && ws->pfocus && ws->ptrial && ws->psize && ws->pwarm;
    for (uint32_t t = 0; t < threads && ok; t++) {
        kl_thr_t *th = &ws->thr[t];
        th->pv = calloc(nv, sizeof(kl_pv_t));
        th->heap = malloc(nv * sizeof(kl_he_t));
        th->mlog = malloc(nv * sizeof(uint32_t));
        th->rbuf = malloc(nv * sizeof(uint32_t));
        th->xnbr = malloc(nhh * sizeof(uint32_t));
        th->xw = malloc(nhh * sizeof(double));
        th->xnext = malloc(nhh * sizeof(uint32_t));
        th->xtail = malloc(nv * sizeof(uint32_t));
        ok = th->pv && th->heap && th->mlog && th->rbuf && th->xnbr && th->xw && th->xnext &&
             th->xtail;
        for (size_t i = 0; ok && i < nv; i++)
            th->pv[i].hpos = KL_NIL;
    }
    for (int b = 0; b < 2 && ok; b++) {
        ws->pa[b] = malloc(np * sizeof(uint32_t));
        ws->pb[b] = malloc(np * sizeof(uint32_t));
        ws->pva[b] = malloc(np * sizeof(uint32_t));
        ws->pvb[b] = malloc(np * sizeof(uint32_t));
        ws->pev[b] = malloc(np * sizeof(uint32_t));
        ok = ws->pa[b] && ws->pb[b] && ws->pva[b] && ws->pvb[b] && ws->pev[b];
    }
    if (!ok) {
        mmm_kl_ws_destroy(ws);
        return NULL;
    }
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
    free(ws->own);
    free(ws->knbr);
    free(ws->kw);
    free(ws->kown);
    free(ws->dirty);
    free(ws->gone);
    free(ws->touch);
    free(ws->ehead);
    free(ws->etail);
    free(ws->est);
    free(ws->enbr);
    free(ws->enext);
    free(ws->ew);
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
    free(ws->csplit);
    free(ws->stack);
    free(ws->newlab);
    free(ws->newc);
    free(ws->newb);
    free(ws->newout);
    free(ws->due);
    free(ws->pkey);
    free(ws->pfocus);
    free(ws->ptrial);
    free(ws->psize);
    free(ws->pwarm);
    for (uint32_t t = 0; t < MMM_MC_THREADS_MAX; t++) {
        free(ws->thr[t].pv);
        free(ws->thr[t].heap);
        free(ws->thr[t].mlog);
        free(ws->thr[t].rbuf);
        free(ws->thr[t].xnbr);
        free(ws->thr[t].xw);
        free(ws->thr[t].xnext);
        free(ws->thr[t].xtail);
    }
    for (int b = 0; b < 2; b++) {
        free(ws->pa[b]);
        free(ws->pb[b]);
        free(ws->pva[b]);
        free(ws->pvb[b]);
        free(ws->pev[b]);
    }
    free(ws);
}

/* ---- 4-ary max-heap of (gain, vertex) on (gain desc, vertex asc), per thread ---- */

static inline int kl_better(kl_he_t x, kl_he_t y)
{
    return x.g > y.g || (x.g == y.g && x.v < y.v);
}

static void kl_sift_up(kl_pv_t *pv, kl_he_t *h, uint32_t i)
{
    kl_he_t e = h[i];
    while (i > 0) {
        uint32_t p = (i - 1) / KL_ARITY;
        if (!kl_better(e, h[p]))
            break;
        h[i] = h[p];
        pv[h[i].v].hpos = i;
        i = p;
    }
    h[i] = e;
    pv[e.v].hpos = i;
}

static void kl_sift_down(kl_pv_t *pv, kl_he_t *h, uint32_t i, uint32_t size)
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
        pv[h[i].v].hpos = i;
        i = c;
    }
    h[i] = e;
    pv[e.v].hpos = i;
}

static uint32_t kl_pop(kl_pv_t *pv, kl_he_t *h, uint32_t *size)
{
    uint32_t v = h[0].v;
    pv[v].hpos = KL_NIL;
    (*size)--;
    if (*size > 0) {
        h[0] = h[*size];
        pv[h[0].v].hpos = 0;
        kl_sift_down(pv, h, 0, *size);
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
        memset(ws->csplit, 0, (size_t)n * sizeof(uint32_t));
        ws->cstamp = 0;
    }
    return ++ws->cstamp;
}

static uint32_t kl_next_vstamp(kl_thr_t *t, uint32_t n)
{
    if (t->vstamp >= (UINT32_MAX >> 1)) {
        for (uint32_t v = 0; v < n; v++) {
            t->pv[v].mark = 0;
            t->pv[v].xst = 0;
        }
        t->vstamp = 0;
    }
    return ++t->vstamp;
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
        kl_list_add(ws, ws->lab[v], v);
    kl_gather_free(n, ws);
}

/* own[v] from scratch, and the adjacency partitioned (same-cluster neighbours first), for
 * every vertex (all) or for those touched since the last call (the others' own sums and
 * same-cluster neighbours did not change, so theirs are still exact). */
static void kl_own_all_mask(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws, int all, const uint8_t *mask)
{
    const uint32_t ev0 = ws->ev_own;
    ws->ev_own = ws->event;
    const uint32_t *lab = ws->lab;
    const size_t h0 = g->off[0];
    if (ws->iter == UINT32_MAX) {
        memset(ws->dirty, 0, (size_t)g->n * sizeof(uint32_t));
        memset(ws->gone, 0, (size_t)g->n * sizeof(uint32_t));
        memset(ws->est, 0, (size_t)g->n * sizeof(uint32_t));
        ws->iter = 0;
    }
    ws->iter++;
    ws->ne = 0;
    for (uint32_t v = 0; v < g->n; v++) {
        if (mask ? !mask[v] : (!all && ws->touch[v] <= ev0))
            continue;
        double s = 0.0;
        const uint32_t l = lab[v];
        size_t p = g->off[v] - h0;
        for (size_t j = g->off[v]; j < g->off[v + 1]; j++) {
            if (lab[g->nbr[j]] == l) {
                s += g->w[j];
                ws->knbr[p] = g->nbr[j];
                ws->kw[p++] = g->w[j];
            }
        }
        ws->kown[v] = (uint32_t)(p - (g->off[v] - h0));
        for (size_t j = g->off[v]; j < g->off[v + 1]; j++) {
            if (lab[g->nbr[j]] != l) {
                ws->knbr[p] = g->nbr[j];
                ws->kw[p++] = g->w[j];
            }
        }
        ws->own[v] = s;
    }
}

static void kl_own_all(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws, int all)
{
    kl_own_all_mask(g, ws, all, NULL);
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
 * others get free ids; both versions are bumped. Rebuilds lists and the free stack. */
static void kl_split(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws, int all)
{
    const uint32_t n = g->n;
    uint32_t *lab = ws->lab;
    uint32_t *nl = ws->newlab;
    for (uint32_t v = 0; v < n; v++)
        nl[v] = KL_NIL;
    const uint32_t cs = kl_next_cstamp(ws, n);
    /* unless all: only clusters with a member touched since the last kl_own_all can have come
     * apart (a change of a cluster touches a remaining or a new member); the others stay
     * connected and keep their ids, as a full pass would leave them */
    if (!all)
        for (uint32_t v = 0; v < n; v++)
            if (ws->touch[v] > ws->ev_own)
                ws->csplit[lab[v]] = cs;
    for (uint32_t s = 0; s < n; s++) {
        if (nl[s] != KL_NIL)
            continue;
        if (!all && ws->csplit[lab[s]] != cs) {
            nl[s] = lab[s];
            continue;
        }
        uint32_t l = lab[s], c = l, sp = 0;
        if (ws->cst[l] != cs) {
            ws->cst[l] = cs;
        } else {
            /* a second component of l: a fresh id (csize is exact, so the stack is) */
            c = ws->freeids[--ws->nfree];
            ws->cst[c] = cs;
            ws->ver[c]++;
            ws->ver[l]++;
            ws->due[c] = ws->due[l] = 1;
            ws->newexam[c] = KL_NEVER;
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
    /* vertices that got a fresh id count as changed (kl_singleton_quiet) */
    const uint32_t ev = ++ws->event;
    for (uint32_t v = 0; v < n; v++)
        if (nl[v] != lab[v])
            ws->touch[v] = ev;
    memcpy(lab, nl, (size_t)n * sizeof(uint32_t));
    kl_rebuild_lists(n, ws);
}

static inline void kl_seen(kl_pv_t *x, double own, uint32_t stamp)
{
    if ((x->mark >> 1) != stamp) {
        x->mark = stamp << 1;
        x->gain = -own;
    }
}

/* A neighbour u (cost c) of the vertex just moved, in A u B: same = it is on the side the
 * vertex left. Updates u's gain and its heap entry (lazy on decreases). */
static inline void kl_touch(kl_pv_t *pv, kl_he_t *heap, uint32_t *hs, const double *own,
                            uint32_t u, int same, double c, uint32_t moved, uint32_t stamp)
{
    kl_pv_t *x = &pv[u];
    if (x->mark == moved)
        return;
    kl_seen(x, own[u], stamp);
    /* v left x's side: x gains 2c; v joined x's side: x loses 2c */
    x->gain += same ? 2.0 * c : -2.0 * c;
    if (x->hpos == KL_NIL) {
        if (same) { /* x is on the border now */
            heap[*hs].g = x->gain;
            heap[*hs].v = u;
            x->hpos = (*hs)++;
            kl_sift_up(pv, heap, *hs - 1);
        }
        return;
    }
    /* a key never lies below its gain: raise it on an increase, leave it on a decrease
     * (refreshed when it reaches the top) */
    if (x->gain > heap[x->hpos].g) {
        heap[x->hpos].g = x->gain;
        kl_sift_up(pv, heap, x->hpos);
    }
}

/* Two-set KL pass between clusters a and b (b_new: b is a fresh empty cluster) on thread
 * scratch t; reads the shared state only. Outcome: 2 when the join gains more than eps and
 * more than the best move prefix, 1 when the best prefix (t->mlog[0..*out_len)) gains more
 * than eps, else 0; *out_nm = tentative moves. */
static uint32_t kl_pass(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s,
                        const mmm_kl_ws_t *ws, kl_thr_t *t, uint32_t a, uint32_t b, int b_new,
                        uint32_t *out_len, uint32_t *out_nm, double *out_gain)
{
    const uint32_t stamp = kl_next_vstamp(t, g->n);
    kl_pv_t *pv = t->pv;
    kl_he_t *heap = t->heap;
    const double *own = ws->own;
    const uint32_t *lab = ws->lab;
    const size_t *off = g->off;
    const uint32_t *nbr = g->nbr;
    const double *w = g->w;
    const size_t h0 = off[0];
    uint32_t hs = 0, nx = 0;
    double join = 0.0;
    /* the smaller cluster of a pair (its vertices scan their whole adjacency when moved);
     * KL_NIL for a pass into a new cluster */
    uint32_t sa = KL_NIL;
    if (b_new) {
        for (uint32_t v = ws->chead[a]; v != KL_NIL; v = ws->cnext[v]) {
            kl_seen(&pv[v], own[v], stamp);
            heap[hs].g = pv[v].gain;
            heap[hs].v = v;
            pv[v].hpos = hs++;
        }
    } else {
        /* scan the smaller cluster: its border, the other side's border, all their gains */
        sa = (ws->csize[a] <= ws->csize[b]) ? a : b;
        const uint32_t so = (sa == a) ? b : a;
        for (uint32_t v = ws->chead[sa]; v != KL_NIL; v = ws->cnext[v]) {
            int border = 0;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                const uint32_t u = nbr[j];
                if (lab[u] != so)
                    continue;
                kl_pv_t *x = &pv[u];
                const double c = w[j];
                /* the cross edge, appended to u's list (so in u's adjacency order) */
                t->xnbr[nx] = v;
                t->xw[nx] = c;
                t->xnext[nx] = KL_NIL;
                if (x->xst != stamp) {
                    x->xst = stamp;
                    x->xhead = nx;
                } else {
                    t->xnext[t->xtail[u]] = nx;
                }
                t->xtail[u] = nx++;
                if (!border) {
                    kl_seen(&pv[v], own[v], stamp);
                    border = 1;
                }
                kl_seen(x, own[u], stamp);
                pv[v].gain += c;
                x->gain += c;
                join += c;
                if (x->hpos == KL_NIL) {
                    heap[hs].v = u;
                    x->hpos = hs++;
                }
            }
            if (border) {
                heap[hs].v = v;
                pv[v].hpos = hs++;
            }
        }
        for (uint32_t i = 0; i < hs; i++)
            heap[i].g = pv[heap[i].v].gain;
    }
    for (uint32_t i = hs / KL_ARITY + 1; i-- > 0;)
        if (i < hs)
            kl_sift_down(pv, heap, i, hs);

    uint32_t nm = 0, best_i = 0;
    double cum = 0.0, best = 0.0;
    const uint32_t inner_max = s->inner_max ? s->inner_max : UINT32_MAX;
    uint32_t patience = s->patience ? s->patience : UINT32_MAX;
    if (!b_new && s->singleton_patience && s->singleton_patience < patience &&
        (ws->csize[a] == 1 || ws->csize[b] == 1))
        patience = s->singleton_patience;
    const uint32_t moved = (stamp << 1) | 1u;
    while (hs > 0 && nm < inner_max && nm - best_i <= patience) {
        /* keys may be stale-high (decreases are lazy): refresh the top until it is exact;
         * then it is the true best (gain desc, vertex asc), as with an eager heap */
        while (heap[0].g != pv[heap[0].v].gain) {
            heap[0].g = pv[heap[0].v].gain;
            kl_sift_down(pv, heap, 0, hs);
        }
        const uint32_t v = kl_pop(pv, heap, &hs);
        const uint32_t from = lab[v]; /* v is unmoved: its label is its side */
        cum += pv[v].gain;
        pv[v].mark = moved;
        t->mlog[nm++] = v;
        if (cum > best) {
            best = cum;
            best_i = nm;
        }
        /* v's neighbours in A u B: its whole adjacency when v is on the smaller side or its
         * partition is stale; else the same-cluster front part, then its cross edges. Each
         * neighbour's gain gets the same updates in the same order either way. */
        if (lab[v] == sa || ws->dirty[v] == ws->iter) {
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                const uint32_t lw = lab[nbr[j]];
                if (lw == a || lw == b)
                    kl_touch(pv, heap, &hs, own, nbr[j], lw == from, w[j], moved, stamp);
            }
        } else {
            const size_t j0 = off[v] - h0, j1 = j0 + ws->kown[v];
            if (ws->gone[v] == ws->iter) {
                /* the front part may still hold neighbours that have left v's cluster since */
                for (size_t j = j0; j < j1; j++)
                    if (lab[ws->knbr[j]] == from)
                        kl_touch(pv, heap, &hs, own, ws->knbr[j], 1, ws->kw[j], moved, stamp);
                if (ws->est[v] == ws->iter)
                    for (uint32_t q = ws->ehead[v]; q != KL_NIL; q = ws->enext[q])
                        if (lab[ws->enbr[q]] == from)
                            kl_touch(pv, heap, &hs, own, ws->enbr[q], 1, ws->ew[q], moved,
                                     stamp);
            } else {
                /* no neighbour left v's cluster: every entry is in it */
                for (size_t j = j0; j < j1; j++)
                    kl_touch(pv, heap, &hs, own, ws->knbr[j], 1, ws->kw[j], moved, stamp);
                if (ws->est[v] == ws->iter)
                    for (uint32_t q = ws->ehead[v]; q != KL_NIL; q = ws->enext[q])
                        kl_touch(pv, heap, &hs, own, ws->enbr[q], 1, ws->ew[q], moved, stamp);
            }
            if (pv[v].xst == stamp)
                for (uint32_t q = pv[v].xhead; q != KL_NIL; q = t->xnext[q])
                    kl_touch(pv, heap, &hs, own, t->xnbr[q], 0, t->xw[q], moved, stamp);
        }
    }
    for (uint32_t i = 0; i < hs; i++)
        pv[heap[i].v].hpos = KL_NIL;
    *out_nm = nm;
    *out_len = 0;
    *out_gain = 0.0;
    const double eps = s->epsilon;
    if (!b_new && join > best && join > eps) {
        *out_gain = join;
        return 2;
    }
    if (best > eps) {
        *out_len = best_i;
        *out_gain = best;
        return 1;
    }
    return 0;
}

/* u gains same-cluster neighbour v (edge cost c): v goes on u's extra list when this is v's
 * first move since the partition (so v is not in u's front part); otherwise u is dirty. */
static inline void kl_gained(mmm_kl_ws_t *ws, uint32_t u, uint32_t v, double c, int first)
{
    if (!first || ws->dirty[u] == ws->iter || ws->ne >= ws->max_h) {
        ws->dirty[u] = ws->iter;
        return;
    }
    const uint32_t q = (uint32_t)ws->ne++;
    ws->enbr[q] = v;
    ws->ew[q] = c;
    ws->enext[q] = KL_NIL;
    if (ws->est[u] != ws->iter) {
        ws->est[u] = ws->iter;
        ws->ehead[u] = q;
    } else {
        ws->enext[ws->etail[u]] = q;
    }
    ws->etail[u] = q;
}

/* Apply an outcome of kl_pass to the shared state (one thread). */
static void kl_apply(const mmm_mc_csr_t *g, mmm_kl_ws_t *ws, uint32_t a, uint32_t b,
                     uint32_t kind, const uint32_t *list, uint32_t len, mmm_kl_stats_t *st)
{
    const size_t *off = g->off;
    const uint32_t *nbr = g->nbr;
    const double *w = g->w;
    uint32_t *lab = ws->lab;
    double *own = ws->own;
    const uint32_t ev = ++ws->event;
    if (kind == 2) {
        /* join the smaller cluster into the larger */
        uint32_t sm = (ws->csize[a] <= ws->csize[b]) ? a : b, bg = (sm == a) ? b : a;
        for (uint32_t v = ws->chead[sm]; v != KL_NIL; v = ws->cnext[v]) {
            const int first = ws->dirty[v] != ws->iter;
            ws->dirty[v] = ws->iter;
            ws->touch[v] = ev;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                if (lab[nbr[j]] == bg) {
                    kl_gained(ws, nbr[j], v, w[j], first);
                    ws->touch[nbr[j]] = ev;
                    own[v] += w[j];
                    own[nbr[j]] += w[j];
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
        st->joins_applied++;
    } else {
        for (uint32_t i = 0; i < len; i++) {
            const uint32_t v = list[i];
            const uint32_t from = lab[v], to = (from == a) ? b : a;
            double nown = 0.0;
            const int first = ws->dirty[v] != ws->iter;
            ws->dirty[v] = ws->iter;
            ws->touch[v] = ev;
            for (size_t j = off[v]; j < off[v + 1]; j++) {
                const uint32_t lw = lab[nbr[j]];
                if (lw == from) {
                    ws->touch[nbr[j]] = ev;
                    ws->gone[nbr[j]] = ws->iter;
                    own[nbr[j]] -= w[j];
                } else if (lw == to) {
                    ws->touch[nbr[j]] = ev;
                    kl_gained(ws, nbr[j], v, w[j], first);
                    own[nbr[j]] += w[j];
                    nown += w[j];
                }
            }
            own[v] = nown;
            lab[v] = to;
            kl_list_del(ws, from, v);
            kl_list_add(ws, to, v);
        }
        if (ws->csize[a] == 0)
            ws->freeids[ws->nfree++] = a;
        if (ws->csize[b] == 0)
            ws->freeids[ws->nfree++] = b;
        st->moves_applied++;
    }
    ws->ver[a]++;
    ws->ver[b]++;
    ws->due[a] = ws->due[b] = 1;
}

/* Compute a pass into an outcome record; the prefix goes into t->rbuf when it fits. */
static void kl_compute(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                       uint32_t ti, uint32_t a, uint32_t b, int b_new, kl_out_t *o)
{
    kl_thr_t *t = &ws->thr[ti];
    uint32_t len = 0, nm = 0;
    double gain = 0.0;
    uint32_t kind = kl_pass(g, s, ws, t, a, b, b_new, &len, &nm, &gain);
    o->gain = gain;
    o->va = ws->ver[a];
    o->vb = ws->ver[b];
    o->nm = nm;
    o->len = len;
    o->thr = ti;
    o->off = t->rlen;
    if (kind == 1) {
        if (t->rlen + len > ws->max_v) {
            o->kind = KL_NOTDONE;
            return;
        }
        memcpy(t->rbuf + t->rlen, t->mlog, (size_t)len * sizeof(uint32_t));
        t->rlen += len;
    }
    o->kind = kind;
}

static int kl_cmp_u32(const void *x, const void *y)
{
    uint32_t a = *(const uint32_t *)x, b = *(const uint32_t *)y;
    return (a > b) - (a < b);
}

static int kl_cmp_u64(const void *x, const void *y)
{
    uint64_t a = *(const uint64_t *)x, b = *(const uint64_t *)y;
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

/* A pair of a cluster and a single vertex x, examined before, where only the big cluster
 * changed since and nothing changed at x or its neighbours (no label, no own sum): the pass
 * would start from the same border with the same gains, so it is skipped (it finds its best
 * within the first moves in almost every case; a heuristic, not exact). */
static int kl_singleton_quiet(const mmm_mc_csr_t *g, const mmm_kl_ws_t *ws, uint32_t a,
                              uint32_t b, uint32_t va, uint32_t vb, uint32_t ev)
{
    if (ev == KL_NEVER)
        return 0;
    uint32_t xc;
    if (ws->csize[b] == 1 && vb == ws->ver[b])
        xc = b;
    else if (ws->csize[a] == 1 && va == ws->ver[a])
        xc = a;
    else
        return 0;
    const uint32_t x = ws->chead[xc];
    if (ws->touch[x] > ev)
        return 0;
    for (size_t j = g->off[x]; j < g->off[x + 1]; j++)
        if (ws->touch[g->nbr[j]] > ev)
            return 0;
    return 1;
}

/* ---- a team of threads computing the passes of a window (or of step 2) ---- */

typedef struct kl_team {
    const mmm_mc_csr_t *g;
    const mmm_kl_settings_t *s;
    mmm_kl_ws_t *ws;
    uint32_t nthreads;
    pthread_mutex_t mu;
    pthread_cond_t cv_job;  /* a new job for the helpers, or quit */
    pthread_cond_t cv_idle; /* a helper finished the job */
    uint32_t gen;           /* job counter */
    int quit;
    uint32_t busy; /* helpers inside the current job */
    int kind;      /* 1 = window of step 1, 2 = step 2 */
    const uint32_t *pa, *pb; /* step 1 pairs */
    uint32_t njobs;
    atomic_uint next;
} kl_team_t;

static void kl_team_work(kl_team_t *tm, uint32_t ti)
{
    mmm_kl_ws_t *ws = tm->ws;
    for (;;) {
        const uint32_t i = atomic_fetch_add(&tm->next, 1u);
        if (i >= tm->njobs)
            break;
        if (tm->kind == 1) {
            const uint32_t p = ws->wpair[i];
            kl_compute(tm->g, tm->s, ws, ti, tm->pa[p], tm->pb[p], 0, &ws->wout[i]);
        } else {
            kl_compute(tm->g, tm->s, ws, ti, ws->newc[i], ws->newb[i], 1, &ws->newout[i]);
        }
    }
}

typedef struct kl_helper {
    kl_team_t *tm;
    uint32_t ti;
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
        pthread_mutex_unlock(&tm->mu);
        kl_team_work(tm, h->ti);
        pthread_mutex_lock(&tm->mu);
        tm->busy--;
        if (tm->busy == 0)
            pthread_cond_signal(&tm->cv_idle);
    }
    pthread_mutex_unlock(&tm->mu);
    return NULL;
}

/* Compute njobs passes on all threads (the caller is thread 0); returns when all are done. */
static void kl_team_run(kl_team_t *tm, int kind, uint32_t njobs)
{
    for (uint32_t t = 0; t < tm->nthreads; t++)
        tm->ws->thr[t].rlen = 0;
    tm->kind = kind;
    tm->njobs = njobs;
    atomic_store(&tm->next, 0u);
    const int par = tm->nthreads > 1 && njobs > 1;
    if (par) {
        pthread_mutex_lock(&tm->mu);
        tm->busy = tm->nthreads - 1;
        tm->gen++;
        pthread_cond_broadcast(&tm->cv_job);
        pthread_mutex_unlock(&tm->mu);
    }
    kl_team_work(tm, 0);
    if (par) {
        pthread_mutex_lock(&tm->mu);
        while (tm->busy > 0)
            pthread_cond_wait(&tm->cv_idle, &tm->mu);
        pthread_mutex_unlock(&tm->mu);
    }
}

/* Use a computed outcome (or recompute it on thread 0 when it is stale or was not kept) and
 * apply it. Returns 1 if something was applied. */
static int kl_use(kl_team_t *tm, uint32_t a, uint32_t b, int b_new, const kl_out_t *o,
                  mmm_kl_stats_t *st, double *gained)
{
    mmm_kl_ws_t *ws = tm->ws;
    uint32_t kind, len, nm;
    double gain;
    const uint32_t *list;
    /* a pass into an empty cluster does not depend on that cluster's id */
    if (o && o->kind != KL_NOTDONE && o->va == ws->ver[a] && (b_new || o->vb == ws->ver[b])) {
        kind = o->kind;
        gain = o->gain;
        len = o->len;
        nm = o->nm;
        list = ws->thr[o->thr].rbuf + o->off;
    } else {
        /* the prefix stays in thread 0's move log, which no kept outcome points into */
        kind = kl_pass(tm->g, tm->s, ws, &ws->thr[0], a, b, b_new, &len, &nm, &gain);
        list = ws->thr[0].mlog;
    }
    st->pairs_tried++;
    st->moves_tried += nm;
    if (kind == 0)
        return 0;
    kl_apply(tm->g, ws, a, b, kind, list, len, st);
    *gained += gain;
    return 1;
}

/* mmm_kl_run; warm (mmm_kl_perturb's rounds, with a focus): the workspace's own sums and
 * partitioned adjacency are those of the input partition except at the vertices with
 * warm[v] != 0, which are recomputed; the label classes are connected (no split); and no
 * objective is summed: stats' objective_before is 0 and objective_after minus the gains
 * applied. */
static mmm_status_t kl_run(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                           uint32_t *labels, uint32_t *out_k, mmm_kl_stats_t *stats,
                           const uint8_t *warm)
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
    if (n && ((g->off[n] - g->off[0]) / 2 + 1 > ws->max_pairs ||
              g->off[n] - g->off[0] > ws->max_h))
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
    uint32_t *lab = ws->lab;
    for (uint32_t v = 0; v < n; v++) {
        lab[v] = labels[v];
        ws->ver[v] = 0;
        ws->touch[v] = 0;
        ws->newexam[v] = KL_NEVER;
    }
    for (uint32_t t = 0; t < nthreads; t++) {
        for (uint32_t v = 0; v < n; v++) {
            ws->thr[t].pv[v].hpos = KL_NIL;
            ws->thr[t].pv[v].mark = 0;
            ws->thr[t].pv[v].xst = 0;
        }
        ws->thr[t].vstamp = 0;
    }
    ws->event = 0;
    memset(ws->due, 0, (size_t)n);
    kl_rebuild_lists(n, ws);
    const uint8_t *focus = s->focus;
    if (!warm) {
        kl_split(g, ws, 1);
        kl_own_all(g, ws, 1);
        st.objective_before = kl_objective(g, ws);
    } else {
        kl_own_all_mask(g, ws, 0, warm);
    }
    double gained_all = 0.0;
    /* focus: the clusters holding a focus vertex are due; the others count as examined, and
     * their pairs are not listed until they change */
    if (focus) {
        for (uint32_t v = 0; v < n; v++)
            ws->due[lab[v]] |= focus[v] != 0;
        for (uint32_t c = 0; c < n; c++)
            if (!ws->due[c])
                ws->newexam[c] = ws->ver[c];
    }
    const uint32_t outer_max = s->outer_max ? s->outer_max : MMM_MC_KL_OUTER_DEFAULT;

    kl_team_t tm;
    memset(&tm, 0, sizeof(tm));
    tm.g = g;
    tm.s = s;
    tm.ws = ws;
    tm.nthreads = 1;
    atomic_init(&tm.next, 0u);
    kl_helper_t helpers[MMM_MC_THREADS_MAX];
    pthread_t th[MMM_MC_THREADS_MAX];
    uint32_t started = 0;
    mmm_status_t ret = MMM_OK;
    if (nthreads > 1) {
        pthread_mutex_init(&tm.mu, NULL);
        pthread_cond_init(&tm.cv_job, NULL);
        pthread_cond_init(&tm.cv_idle, NULL);
        for (uint32_t t = 1; t < nthreads; t++) {
            helpers[t].tm = &tm;
            helpers[t].ti = t;
            if (pthread_create(&th[t], NULL, kl_helper_main, &helpers[t]) != 0) {
                ret = MMM_E_BACKEND;
                break;
            }
            started++;
        }
        tm.nthreads = started + 1;
    }
    /* passes computed ahead per window: one at a time on one thread (nothing to gain) */
    const uint32_t wave = tm.nthreads > 1 ? KL_WAVE_PER_THREAD * tm.nthreads : 1;

    int cur = 0;
    size_t np_prev = 0;
    for (uint32_t it = 0; it < outer_max && ret == MMM_OK; it++) {
        if (s->stop && atomic_load_explicit(s->stop, memory_order_relaxed))
            break;
        st.outer_iterations++;
        memcpy(ws->lab_save, lab, (size_t)n * sizeof(uint32_t));

        /* neighbouring pairs (a < b) across attractive edges, sorted, with the versions of
         * their last examination carried over from the previous iteration's list */
        uint32_t *pa = ws->pa[cur], *pb = ws->pb[cur];
        uint32_t *pva = ws->pva[cur], *pvb = ws->pvb[cur], *pev = ws->pev[cur];
        const uint32_t *qa = ws->pa[cur ^ 1], *qb = ws->pb[cur ^ 1];
        const uint32_t *qva = ws->pva[cur ^ 1], *qvb = ws->pvb[cur ^ 1];
        const uint32_t *qev = ws->pev[cur ^ 1];
        size_t np = 0, q = 0;
        if (focus) {
            /* only pairs with a due cluster (the others were examined in this state) */
            for (uint32_t c = 0; c < n; c++) {
                if (ws->csize[c] == 0 || !ws->due[c])
                    continue;
                const uint32_t cs = kl_next_cstamp(ws, n);
                for (uint32_t v = ws->chead[c]; v != KL_NIL; v = ws->cnext[v]) {
                    for (size_t j = g->off[v]; j < g->off[v + 1]; j++) {
                        const uint32_t b = lab[g->nbr[j]];
                        if (b != c && ws->cst[b] != cs && g->w[j] > 0.0) {
                            ws->cst[b] = cs;
                            if (b > c || !ws->due[b])
                                ws->pkey[np++] = b > c ? ((uint64_t)c << 32) | b
                                                       : ((uint64_t)b << 32) | c;
                        }
                    }
                }
            }
            if (np > 1)
                qsort(ws->pkey, np, sizeof(uint64_t), kl_cmp_u64);
            for (size_t p = 0; p < np; p++) {
                const uint32_t a = (uint32_t)(ws->pkey[p] >> 32), b = (uint32_t)ws->pkey[p];
                pa[p] = a;
                pb[p] = b;
                while (q < np_prev && (qa[q] < a || (qa[q] == a && qb[q] < b)))
                    q++;
                const int had = q < np_prev && qa[q] == a && qb[q] == b;
                pva[p] = had ? qva[q] : KL_NEVER;
                pvb[p] = had ? qvb[q] : KL_NEVER;
                pev[p] = had ? qev[q] : KL_NEVER;
            }
        }
        for (uint32_t c = 0; c < n && !focus; c++) {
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
                const int had = q < np_prev && qa[q] == c && qb[q] == pb[p];
                pva[p] = had ? qva[q] : KL_NEVER;
                pvb[p] = had ? qvb[q] : KL_NEVER;
                pev[p] = had ? qev[q] : KL_NEVER;
            }
        }
        tm.pa = pa;
        tm.pb = pb;
        uint32_t applied = 0;
        double gained = 0.0; /* summed objective decrease of what was applied */
        /* step 1: windows of consecutive pairs */
        size_t p0 = 0;
        while (p0 < np) {
            uint32_t nw = 0;
            size_t p1 = p0;
            for (; p1 < np && nw < wave; p1++) {
                const uint32_t a = pa[p1], b = pb[p1];
                if (ws->csize[a] == 0 || ws->csize[b] == 0)
                    continue;
                if (pva[p1] == ws->ver[a] && pvb[p1] == ws->ver[b])
                    continue;
                if (kl_singleton_quiet(g, ws, a, b, pva[p1], pvb[p1], pev[p1]))
                    continue;
                ws->wpair[nw++] = (uint32_t)p1;
            }
            kl_team_run(&tm, 1, nw);
            uint32_t wi = 0;
            for (size_t p = p0; p < p1; p++) {
                const uint32_t a = pa[p], b = pb[p];
                kl_out_t *o = NULL;
                if (wi < nw && ws->wpair[wi] == p)
                    o = &ws->wout[wi++];
                if (ws->csize[a] == 0 || ws->csize[b] == 0)
                    continue;
                if (pva[p] == ws->ver[a] && pvb[p] == ws->ver[b])
                    continue; /* examined, and neither changed since */
                const int quiet = kl_singleton_quiet(g, ws, a, b, pva[p], pvb[p], pev[p]);
                pva[p] = ws->ver[a];
                pvb[p] = ws->ver[b];
                pev[p] = ws->event;
                if (quiet)
                    continue;
                applied += (uint32_t)kl_use(&tm, a, b, 0, o, &st, &gained);
            }
            p0 = p1;
        }
        /* step 2: moves into a new, empty cluster, for every cluster changed since. The
         * passes are computed against one empty id; which empty id a cluster then gets
         * (smallest free on top, handed back when the pass finds nothing) does not change
         * what its pass finds. */
        uint32_t nnew = 0;
        if (ws->nfree > 0) {
            const uint32_t b0 = ws->freeids[ws->nfree - 1];
            for (uint32_t c = 0; c < n; c++) {
                if (ws->csize[c] < 2 || ws->newexam[c] == ws->ver[c])
                    continue;
                ws->newc[nnew] = c;
                ws->newb[nnew] = b0;
                nnew++;
            }
        }
        kl_team_run(&tm, 2, nnew);
        for (uint32_t c = 0, i = 0; c < n; c++) {
            const kl_out_t *o = NULL;
            if (i < nnew && ws->newc[i] == c)
                o = &ws->newout[i++];
            if (ws->csize[c] < 2 || ws->nfree == 0)
                continue;
            if (ws->newexam[c] == ws->ver[c])
                continue;
            /* the version before the pass: a change by it makes the cluster due again */
            ws->newexam[c] = ws->ver[c];
            const uint32_t b = ws->freeids[--ws->nfree];
            ws->ver[b]++;
            ws->newexam[b] = KL_NEVER;
            const int r = kl_use(&tm, c, b, 1, o, &st, &gained);
            if (!r)
                ws->freeids[ws->nfree++] = b;
            applied += (uint32_t)r;
        }
        if (!applied)
            break;
        if (!(gained > s->epsilon)) {
            /* not an improvement (rounding): undo this iteration and stop */
            memcpy(lab, ws->lab_save, (size_t)n * sizeof(uint32_t));
            break;
        }
        gained_all += gained;
        kl_split(g, ws, 0);
        kl_own_all(g, ws, 0); /* drop rounding drift of the incremental sums */
        /* the objective is computed exactly once, at the end */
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
        pthread_mutex_destroy(&tm.mu);
    }
    if (ret != MMM_OK)
        return ret;
    if (warm)
        st.objective_after = -gained_all;
    else
        st.objective_after = kl_objective(g, ws);
    if (!warm && st.objective_after > st.objective_before) {
        /* rounding made the run worse than its input (never seen): give the input back */
        memcpy(lab, labels, (size_t)n * sizeof(uint32_t));
        kl_split(g, ws, 1);
        st.objective_after = st.objective_before;
    }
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

mmm_status_t mmm_kl_run(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                        uint32_t *labels, uint32_t *out_k, mmm_kl_stats_t *stats)
{
    return kl_run(g, s, ws, labels, out_k, stats, NULL);
}

/* ---- perturb and repair ---- */

/* Half-edge j of v leads to a cluster a round may join with v's (of sv vertices): attractive,
 * another cluster, of >= 2 vertices (a single vertex joined to a cluster is what a pass
 * tries anyway), the union at most cap vertices. */
static inline int kl_join_candidate(const mmm_mc_csr_t *g, const uint32_t *labels,
                                    const uint32_t *sz, uint32_t v, size_t j, uint32_t sv,
                                    uint32_t cap)
{
    const uint32_t lu = labels[g->nbr[j]];
    return g->w[j] > 0.0 && lu != labels[v] && sz[lu] >= 2 && sz[lu] <= cap - sv;
}

mmm_status_t mmm_kl_perturb(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s, mmm_kl_ws_t *ws,
                            uint32_t rounds, uint32_t max_join, uint64_t seed, uint32_t *labels,
                            uint32_t *out_k, mmm_kl_perturb_stats_t *stats)
{
    if (!g || !s || !ws || !out_k || (g->n && (!labels || !g->off)))
        return MMM_E_INVAL;
    const uint32_t n = g->n;
    if (n > ws->max_v)
        return MMM_E_NOMEM;
    mmm_kl_perturb_stats_t pst;
    memset(&pst, 0, sizeof(pst));
    mmm_kl_settings_t ks = *s;
    ks.focus = NULL;
    mmm_kl_stats_t kst;
    /* the input, split into connected classes and numbered (KL with no pass due) */
    memset(ws->pfocus, 0, (size_t)(n ? n : 1));
    ks.focus = ws->pfocus;
    mmm_status_t st = mmm_kl_run(g, &ks, ws, labels, out_k, &kst);
    if (st != MMM_OK)
        return st;
    double best = kst.objective_after;
    pst.objective_before = kst.objective_before;
    pst.moves_tried += kst.moves_tried;
    uint32_t k = *out_k;
    mmm_rng_t rng;
    mmm_rng_seed(&rng, seed);
    uint32_t *trial = ws->ptrial;
    uint8_t *warm = ws->pwarm;
    memset(warm, 0, (size_t)n); /* the first run left the input's partition in ws */
    uint32_t *sz = ws->psize;
    int sizes_ok = 0;
    const uint32_t cap = max_join ? max_join : UINT32_MAX;
    for (uint32_t r = 0; r < rounds && n > 1; r++) {
        if (!sizes_ok) {
            memset(sz, 0, (size_t)n * sizeof(uint32_t));
            for (uint32_t x = 0; x < n; x++)
                sz[labels[x]]++;
            sizes_ok = 1;
        }
        if (s->stop && atomic_load_explicit(s->stop, memory_order_relaxed))
            break;
        /* a vertex with an attractive neighbour in another cluster (a few draws) */
        uint32_t v = KL_NIL, u = KL_NIL;
        for (uint32_t tries = 0; tries < 16 && u == KL_NIL; tries++) {
            v = mmm_rng_below(&rng, n);
            uint32_t cnt = 0;
            const uint32_t sv = sz[labels[v]];
            if (sv < 2 || sv >= cap)
                continue;
            for (size_t j = g->off[v]; j < g->off[v + 1]; j++)
                cnt += (uint32_t)kl_join_candidate(g, labels, sz, v, j, sv, cap);
            if (cnt == 0)
                continue;
            uint32_t pick = mmm_rng_below(&rng, cnt);
            for (size_t j = g->off[v]; j < g->off[v + 1]; j++)
                if (kl_join_candidate(g, labels, sz, v, j, sv, cap) && pick-- == 0) {
                    u = g->nbr[j];
                    break;
                }
        }
        pst.rounds++;
        if (u == KL_NIL)
            continue;
        const uint32_t la = labels[v], lb = labels[u];
        double cross = 0.0; /* cost between the two clusters: uncut by the join */
        for (uint32_t x = 0; x < n; x++) {
            const uint32_t l = labels[x];
            trial[x] = l == lb ? la : l;
            ws->pfocus[x] = l == la || l == lb;
            if (l == la || l == lb) {
                /* the joined vertices get new own sums (their neighbours outside the union
                 * keep theirs) */
                warm[x] = 1;
                if (l == la)
                    for (size_t j = g->off[x]; j < g->off[x + 1]; j++)
                        if (labels[g->nbr[j]] == lb)
                            cross += g->w[j];
            }
        }
        uint32_t tk = 0;
        st = kl_run(g, &ks, ws, trial, &tk, &kst, warm);
        if (st != MMM_OK)
            return st;
        pst.moves_tried += kst.moves_tried;
        /* next round: the workspace holds this round's final partition; the next input is
         * the best partition plus a join, so the vertices this run changed and their
         * neighbours, and this round's union (which may have stayed joined), get new own
         * sums */
        for (uint32_t x = 0; x < n; x++)
            warm[x] = ws->pfocus[x];
        for (uint32_t x = 0; x < n; x++) {
            if (ws->touch[x] == 0)
                continue;
            warm[x] = 1;
            for (size_t j = g->off[x]; j < g->off[x + 1]; j++)
                warm[g->nbr[j]] = 1;
        }
        kst.objective_after += best - cross; /* the round's objective */
        if (kst.objective_after < best - s->epsilon) {
            best = kst.objective_after;
            memcpy(labels, trial, (size_t)n * sizeof(uint32_t));
            k = tk;
            pst.accepted++;
            sizes_ok = 0;
        }
    }
    /* the kept labels' objective, summed exactly (the rounds' are from gains) */
    pst.objective_after = rounds ? mmm_mc_csr_objective(g, labels) : best;
    *out_k = k;
    if (stats)
        *stats = pst;
    return MMM_OK;
}
