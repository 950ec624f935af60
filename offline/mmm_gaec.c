/* mmm_gaec.c - greedy additive edge contraction. See mmm_gaec.h. */
#include "mmm_gaec.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define GAEC_NIL UINT32_MAX
#define GAEC_EMPTY UINT64_MAX

struct mmm_gaec_ws {
    uint32_t max_v;   /* vertices the workspace holds */
    uint32_t max_e;   /* undirected edges the workspace holds */
    uint32_t hash_cap; /* slots of the pair hash (power of two) */
    /* per edge */
    uint32_t *ea, *eb; /* cluster endpoints; ea == GAEC_NIL: dead */
    double *ew;        /* summed cost */
    uint32_t *hnext;   /* [2*max_e] next half-edge in its cluster's list */
    uint32_t *hpos;    /* heap position, GAEC_NIL = not in the heap */
    uint32_t *heap;    /* edge ids, max-heap on (ew desc, id asc) */
    /* per vertex / cluster */
    uint32_t *head, *tail, *deg, *parent;
    uint32_t *lmap; /* root -> label, for the snapshots of mmm_gaec_run_stops */
    /* pair hash */
    uint64_t *hkey;
    uint32_t *hval;
};

/* ---- pair hash: linear probing, backward-shift deletion ---- */

static inline uint64_t gaec_key(uint32_t a, uint32_t b)
{
    return a < b ? ((uint64_t)a << 32) | b : ((uint64_t)b << 32) | a;
}

static inline uint32_t gaec_slot(uint64_t key, uint32_t mask)
{
    return (uint32_t)((key * 0x9E3779B97F4A7C15ull) >> 32) & mask;
}

static uint32_t gaec_hash_find(const mmm_gaec_ws_t *ws, uint32_t mask, uint64_t key)
{
    for (uint32_t i = gaec_slot(key, mask);; i = (i + 1) & mask) {
        if (ws->hkey[i] == key)
            return ws->hval[i];
        if (ws->hkey[i] == GAEC_EMPTY)
            return GAEC_NIL;
    }
}

static void gaec_hash_put(mmm_gaec_ws_t *ws, uint32_t mask, uint64_t key, uint32_t val)
{
    uint32_t i = gaec_slot(key, mask);
    while (ws->hkey[i] != GAEC_EMPTY && ws->hkey[i] != key)
        i = (i + 1) & mask;
    ws->hkey[i] = key;
    ws->hval[i] = val;
}

static void gaec_hash_del(mmm_gaec_ws_t *ws, uint32_t mask, uint64_t key)
{
    uint32_t i = gaec_slot(key, mask);
    while (ws->hkey[i] != key) {
        if (ws->hkey[i] == GAEC_EMPTY)
            return;
        i = (i + 1) & mask;
    }
    /* backward shift: pull later members of the probe run into the hole */
    uint32_t j = i;
    for (;;) {
        j = (j + 1) & mask;
        if (ws->hkey[j] == GAEC_EMPTY)
            break;
        uint32_t home = gaec_slot(ws->hkey[j], mask);
        /* move j to i if home is not cyclically in (i, j] */
        int in_range = (i <= j) ? (home > i && home <= j) : (home > i || home <= j);
        if (!in_range) {
            ws->hkey[i] = ws->hkey[j];
            ws->hval[i] = ws->hval[j];
            i = j;
        }
    }
    ws->hkey[i] = GAEC_EMPTY;
}

/* ---- indexed max-heap over edges ---- */

static inline int gaec_better(const mmm_gaec_ws_t *ws, uint32_t a, uint32_t b)
{
    return ws->ew[a] > ws->ew[b] || (ws->ew[a] == ws->ew[b] && a < b);
}

static void gaec_sift_up(mmm_gaec_ws_t *ws, uint32_t i)
{
    uint32_t e = ws->heap[i];
    while (i > 0) {
        uint32_t p = (i - 1) / 2;
        if (!gaec_better(ws, e, ws->heap[p]))
            break;
        ws->heap[i] = ws->heap[p];
        ws->hpos[ws->heap[i]] = i;
        i = p;
    }
    ws->heap[i] = e;
    ws->hpos[e] = i;
}

static void gaec_sift_down(mmm_gaec_ws_t *ws, uint32_t i, uint32_t size)
{
    uint32_t e = ws->heap[i];
    for (;;) {
        uint32_t c = 2 * i + 1;
        if (c >= size)
            break;
        if (c + 1 < size && gaec_better(ws, ws->heap[c + 1], ws->heap[c]))
            c++;
        if (!gaec_better(ws, ws->heap[c], e))
            break;
        ws->heap[i] = ws->heap[c];
        ws->hpos[ws->heap[i]] = i;
        i = c;
    }
    ws->heap[i] = e;
    ws->hpos[e] = i;
}

static void gaec_heap_remove(mmm_gaec_ws_t *ws, uint32_t e, uint32_t *size)
{
    uint32_t i = ws->hpos[e];
    ws->hpos[e] = GAEC_NIL;
    (*size)--;
    if (i == *size)
        return;
    uint32_t moved = ws->heap[*size];
    ws->heap[i] = moved;
    ws->hpos[moved] = i;
    gaec_sift_up(ws, i);
    gaec_sift_down(ws, ws->hpos[moved], *size);
}

/* ---- workspace ---- */

mmm_gaec_ws_t *mmm_gaec_ws_create(uint32_t max_vertices, size_t max_half_edges)
{
    if (max_half_edges >= (size_t)UINT32_MAX)
        return NULL;
    mmm_gaec_ws_t *ws = calloc(1, sizeof(*ws));
    if (!ws)
        return NULL;
    uint32_t me = (uint32_t)(max_half_edges / 2);
    uint32_t cap = 16;
    while (cap < 2u * me + 2u)
        cap *= 2;
    size_t ne = me ? me : 1, nv = max_vertices ? max_vertices : 1;
    ws->max_v = max_vertices;
    ws->max_e = me;
    ws->hash_cap = cap;
    ws->ea = malloc(ne * sizeof(uint32_t));
    ws->eb = malloc(ne * sizeof(uint32_t));
    ws->ew = malloc(ne * sizeof(double));
    ws->hnext = malloc(2 * ne * sizeof(uint32_t));
    ws->hpos = malloc(ne * sizeof(uint32_t));
    ws->heap = malloc(ne * sizeof(uint32_t));
    ws->head = malloc(nv * sizeof(uint32_t));
    ws->tail = malloc(nv * sizeof(uint32_t));
    ws->deg = malloc(nv * sizeof(uint32_t));
    ws->parent = malloc(nv * sizeof(uint32_t));
    ws->lmap = malloc(nv * sizeof(uint32_t));
    ws->hkey = malloc((size_t)cap * sizeof(uint64_t));
    ws->hval = malloc((size_t)cap * sizeof(uint32_t));
    if (!ws->ea || !ws->eb || !ws->ew || !ws->hnext || !ws->hpos || !ws->heap || !ws->head ||
        !ws->tail || !ws->deg || !ws->parent || !ws->lmap || !ws->hkey || !ws->hval) {
        mmm_gaec_ws_destroy(ws);
        return NULL;
    }
    return ws;
}

void mmm_gaec_ws_destroy(mmm_gaec_ws_t *ws)
{
    if (!ws)
        return;
    free(ws->ea);
    free(ws->eb);
    free(ws->ew);
    free(ws->hnext);
    free(ws->hpos);
    free(ws->heap);
    free(ws->head);
    free(ws->tail);
    free(ws->deg);
    free(ws->parent);
    free(ws->lmap);
    free(ws->hkey);
    free(ws->hval);
    free(ws);
}

/* Append half-edge h to cluster c's list. */
static inline void gaec_list_push(mmm_gaec_ws_t *ws, uint32_t c, uint32_t h)
{
    ws->hnext[h] = GAEC_NIL;
    if (ws->head[c] == GAEC_NIL)
        ws->head[c] = h;
    else
        ws->hnext[ws->tail[c]] = h;
    ws->tail[c] = h;
}

static uint32_t gaec_find(uint32_t *parent, uint32_t x)
{
    uint32_t r = x;
    while (parent[r] != r)
        r = parent[r];
    while (parent[x] != r) {
        uint32_t nx = parent[x];
        parent[x] = r;
        x = nx;
    }
    return r;
}

/* Labels of the current clusters, numbered by smallest vertex. */
static uint32_t gaec_labels(mmm_gaec_ws_t *ws, uint32_t n, uint32_t *labels)
{
    for (uint32_t i = 0; i < n; i++)
        ws->lmap[i] = GAEC_NIL;
    uint32_t k = 0;
    for (uint32_t i = 0; i < n; i++) {
        uint32_t r = gaec_find(ws->parent, i);
        if (ws->lmap[r] == GAEC_NIL)
            ws->lmap[r] = k++;
        labels[i] = ws->lmap[r];
    }
    return k;
}

mmm_status_t mmm_gaec_run(const mmm_mc_csr_t *g, mmm_gaec_ws_t *ws, uint32_t *labels,
                          uint32_t *out_k)
{
    return mmm_gaec_run_until(g, 0.0, ws, labels, out_k);
}

mmm_status_t mmm_gaec_run_until(const mmm_mc_csr_t *g, double min_cost, mmm_gaec_ws_t *ws,
                                uint32_t *labels, uint32_t *out_k)
{
    return mmm_gaec_run_stops(g, 1, &min_cost, ws, &labels, out_k);
}

mmm_status_t mmm_gaec_run_stops(const mmm_mc_csr_t *g, uint32_t nstops, const double *min_cost,
                                mmm_gaec_ws_t *ws, uint32_t *const *labels, uint32_t *out_k)
{
    if (!g || !ws || nstops == 0 || !min_cost || !labels || !out_k)
        return MMM_E_INVAL;
    for (uint32_t i = 0; i < nstops; i++) {
        if (!(min_cost[i] >= 0.0) || !isfinite(min_cost[i]) ||
            (i > 0 && min_cost[i] > min_cost[i - 1]) || (g->n && !labels[i]))
            return MMM_E_INVAL;
    }
    if (g->n && !g->off)
        return MMM_E_INVAL;
    const uint32_t n = g->n;
    if (n == 0) {
        for (uint32_t i = 0; i < nstops; i++)
            out_k[i] = 0;
        return MMM_OK;
    }
    const size_t h0 = g->off[0], nh = g->off[n] - h0;
    if (n > ws->max_v || nh / 2 > ws->max_e)
        return MMM_E_NOMEM;

    /* hash sized for this run only, so small runs stay cheap */
    uint32_t cap = 16;
    while (cap < nh + 2 && cap < ws->hash_cap)
        cap *= 2;
    const uint32_t mask = cap - 1;
    for (uint32_t i = 0; i < cap; i++)
        ws->hkey[i] = GAEC_EMPTY;
    for (uint32_t i = 0; i < n; i++) {
        ws->head[i] = GAEC_NIL;
        ws->deg[i] = 0;
        ws->parent[i] = i;
    }

    /* edges, one per vertex pair (parallel edges summed) */
    uint32_t ne = 0;
    for (uint32_t i = 0; i < n; i++) {
        for (size_t j = g->off[i]; j < g->off[i + 1]; j++) {
            uint32_t b = g->nbr[j];
            if (b <= i)
                continue;
            uint64_t key = gaec_key(i, b);
            uint32_t e = gaec_hash_find(ws, mask, key);
            if (e != GAEC_NIL) {
                ws->ew[e] += g->w[j];
                continue;
            }
            e = ne++;
            ws->ea[e] = i;
            ws->eb[e] = b;
            ws->ew[e] = g->w[j];
            ws->hpos[e] = GAEC_NIL;
            gaec_hash_put(ws, mask, key, e);
            gaec_list_push(ws, i, 2 * e);
            gaec_list_push(ws, b, 2 * e + 1);
            ws->deg[i]++;
            ws->deg[b]++;
        }
    }
    /* heap of positive edges */
    uint32_t hs = 0;
    for (uint32_t e = 0; e < ne; e++) {
        if (ws->ew[e] > 0.0) {
            ws->heap[hs] = e;
            ws->hpos[e] = hs;
            hs++;
        }
    }
    for (uint32_t i = hs / 2; i-- > 0;)
        gaec_sift_down(ws, i, hs);

    uint32_t si = 0; /* next stop */
    for (;;) {
        /* every stop whose threshold the best merge no longer exceeds gets the clusters now */
        while (si < nstops && (hs == 0 || !(ws->ew[ws->heap[0]] > min_cost[si]))) {
            out_k[si] = gaec_labels(ws, n, labels[si]);
            si++;
        }
        if (si == nstops)
            break;
        uint32_t e = ws->heap[0];
        gaec_heap_remove(ws, e, &hs);
        uint32_t u = ws->ea[e], v = ws->eb[e];
        if (ws->deg[u] < ws->deg[v] || (ws->deg[u] == ws->deg[v] && v < u)) {
            uint32_t t = u;
            u = v;
            v = t;
        }
        /* merge v into u */
        gaec_hash_del(ws, mask, gaec_key(u, v));
        ws->ea[e] = GAEC_NIL;
        ws->deg[u]--;
        uint32_t sh = GAEC_NIL, st = GAEC_NIL;
        for (uint32_t h = ws->head[v]; h != GAEC_NIL;) {
            uint32_t hn = ws->hnext[h];
            uint32_t e2 = h >> 1;
            if (ws->ea[e2] == GAEC_NIL) {
                h = hn;
                continue;
            }
            uint32_t other = (h & 1u) ? ws->ea[e2] : ws->eb[e2];
            gaec_hash_del(ws, mask, gaec_key(v, other));
            uint64_t ku = gaec_key(u, other);
            uint32_t f = gaec_hash_find(ws, mask, ku);
            if (f != GAEC_NIL) {
                /* u already touches other: fold e2 into f */
                if (ws->hpos[e2] != GAEC_NIL)
                    gaec_heap_remove(ws, e2, &hs);
                ws->ea[e2] = GAEC_NIL;
                ws->deg[other]--;
                ws->ew[f] += ws->ew[e2];
                if (ws->hpos[f] != GAEC_NIL) {
                    gaec_sift_up(ws, ws->hpos[f]);
                    gaec_sift_down(ws, ws->hpos[f], hs);
                } else if (ws->ew[f] > 0.0) {
                    ws->heap[hs] = f;
                    ws->hpos[f] = hs;
                    hs++;
                    gaec_sift_up(ws, hs - 1);
                }
            } else {
                if (h & 1u)
                    ws->eb[e2] = u;
                else
                    ws->ea[e2] = u;
                gaec_hash_put(ws, mask, ku, e2);
                ws->hnext[h] = GAEC_NIL;
                if (sh == GAEC_NIL)
                    sh = h;
                else
                    ws->hnext[st] = h;
                st = h;
                ws->deg[u]++;
            }
            h = hn;
        }
        if (sh != GAEC_NIL) {
            if (ws->head[u] == GAEC_NIL)
                ws->head[u] = sh;
            else
                ws->hnext[ws->tail[u]] = sh;
            ws->tail[u] = st;
        }
        ws->head[v] = GAEC_NIL;
        ws->deg[v] = 0;
        ws->parent[v] = u;
    }

    return MMM_OK;
}
