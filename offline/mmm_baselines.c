#include "mmm_baselines.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_eig.h"
#include "mmm_rng.h"

#define SPECTRAL_KMEANS_ITER_MAX 100u
#define SPECTRAL_LANCZOS_ITER_MAX 3000u
#define SPECTRAL_TOL 1e-7

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

mmm_status_t mmm_baseline_equal(const mmm_bgraph_t *g, uint32_t k, uint32_t *labels)
{
    if (!g || k == 0 || (g->n_vertices && !labels))
        return MMM_E_INVAL;
    if (g->n_frames == 0) {
        for (uint32_t v = 0; v < g->n_vertices; v++)
            labels[v] = 0;
        return MMM_OK;
    }
    int by_s = 1;
    double s0 = g->frames[0].s_m, s1 = g->frames[0].s_m;
    for (uint32_t f = 0; f < g->n_frames; f++) {
        if (!g->frames[f].pose_valid)
            by_s = 0;
        if (g->frames[f].s_m < s0) s0 = g->frames[f].s_m;
        if (g->frames[f].s_m > s1) s1 = g->frames[f].s_m;
    }
    if (!(s1 - s0 > 0))
        by_s = 0;
    /* Segment of each frame, stored temporarily through the box labels. */
    for (uint32_t v = g->n_traj; v < g->n_vertices; v++) {
        uint32_t f = mmm_bgraph_vertex_frame(g, v);
        double t = by_s ? (g->frames[f].s_m - s0) / (s1 - s0)
                        : (double)f / (double)g->n_frames;
        uint32_t seg = (uint32_t)floor(t * k);
        labels[v] = seg >= k ? k - 1 : seg;
    }
    for (uint32_t t = 0; t < g->n_traj; t++)
        labels[t] = UINT32_MAX;
    /* Edges are in stream order: a trajectory's first edge is its first point. */
    for (uint32_t e = 0; e < g->n_edges; e++)
        if (labels[g->edge_u[e]] == UINT32_MAX)
            labels[g->edge_u[e]] = labels[g->edge_v[e]];
    for (uint32_t t = 0; t < g->n_traj; t++)
        if (labels[t] == UINT32_MAX)
            labels[t] = 0;
    return MMM_OK;
}

static double dist2(const double *a, const double *b, uint32_t d)
{
    /* four partial sums: lets the compiler keep the loop in vector registers */
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    uint32_t j = 0;
    for (; j + 4 <= d; j += 4) {
        double t0 = a[j] - b[j], t1 = a[j + 1] - b[j + 1];
        double t2 = a[j + 2] - b[j + 2], t3 = a[j + 3] - b[j + 3];
        s0 += t0 * t0;
        s1 += t1 * t1;
        s2 += t2 * t2;
        s3 += t3 * t3;
    }
    for (; j < d; j++) {
        double t = a[j] - b[j];
        s0 += t * t;
    }
    return (s0 + s1) + (s2 + s3);
}

/* k-means (k-means++ seeding, Lloyd) of n points of dimension d; labels out. */
static mmm_status_t kmeans(const double *x, uint32_t n, uint32_t d, uint32_t k, uint64_t seed,
                           uint32_t *labels, uint32_t *out_iter)
{
    double *cen = calloc((size_t)k * d, sizeof *cen);
    double *dmin = malloc((size_t)n * sizeof *dmin);
    uint32_t *cnt = calloc(k, sizeof *cnt);
    if (!cen || !dmin || !cnt) {
        free(cen);
        free(dmin);
        free(cnt);
        return MMM_E_NOMEM;
    }
    mmm_rng_t rng;
    mmm_rng_seed(&rng, seed);
    uint32_t first = mmm_rng_below(&rng, n);
    memcpy(cen, x + (size_t)first * d, d * sizeof *cen);
    for (uint32_t i = 0; i < n; i++)
        dmin[i] = dist2(x + (size_t)i * d, cen, d);
    for (uint32_t c = 1; c < k; c++) {
        double tot = 0;
        for (uint32_t i = 0; i < n; i++)
            tot += dmin[i];
        uint32_t pick = 0;
        if (tot > 0) {
            double r = mmm_rng_unit(&rng) * tot, acc = 0;
            pick = n - 1;
            for (uint32_t i = 0; i < n; i++) {
                acc += dmin[i];
                if (acc >= r && dmin[i] > 0) {
                    pick = i;
                    break;
                }
            }
        } else {
            pick = mmm_rng_below(&rng, n);
        }
        memcpy(cen + (size_t)c * d, x + (size_t)pick * d, d * sizeof *cen);
        for (uint32_t i = 0; i < n; i++) {
            double t = dist2(x + (size_t)i * d, cen + (size_t)c * d, d);
            if (t < dmin[i])
                dmin[i] = t;
        }
    }
    for (uint32_t i = 0; i < n; i++)
        labels[i] = UINT32_MAX;
    uint32_t it;
    for (it = 0; it < SPECTRAL_KMEANS_ITER_MAX; it++) {
        uint32_t changed = 0;
        for (uint32_t i = 0; i < n; i++) {
            uint32_t best = 0;
            double bd = DBL_MAX;
            for (uint32_t c = 0; c < k; c++) {
                double t = dist2(x + (size_t)i * d, cen + (size_t)c * d, d);
                if (t < bd) {
                    bd = t;
                    best = c;
                }
            }
            if (labels[i] != best) {
                labels[i] = best;
                changed++;
            }
        }
        if (changed == 0)
            break;
        memset(cen, 0, (size_t)k * d * sizeof *cen);
        memset(cnt, 0, k * sizeof *cnt);
        for (uint32_t i = 0; i < n; i++) {
            cnt[labels[i]]++;
            for (uint32_t j = 0; j < d; j++)
                cen[(size_t)labels[i] * d + j] += x[(size_t)i * d + j];
        }
        for (uint32_t c = 0; c < k; c++) {
            if (cnt[c] == 0) /* empty cluster: re-seed at a deterministic point */
                memcpy(cen + (size_t)c * d, x + (size_t)((uint64_t)c * 2654435761u % n) * d,
                       d * sizeof *cen);
            else
                for (uint32_t j = 0; j < d; j++)
                    cen[(size_t)c * d + j] /= cnt[c];
        }
    }
    *out_iter = it;
    free(cen);
    free(dmin);
    free(cnt);
    return MMM_OK;
}

mmm_status_t mmm_baseline_spectral(const mmm_bgraph_t *g, uint32_t k, uint64_t seed,
                                   uint32_t *labels, mmm_spectral_info_t *info)
{
    if (!g || !labels || k < 2 || k > MMM_BASELINE_SPECTRAL_K_MAX || k >= g->n_vertices)
        return MMM_E_INVAL;
    double t0 = now_ms();
    uint32_t n = g->n_vertices;
    size_t nadj = g->off[n];
    double *w = malloc((nadj ? nadj : 1) * sizeof *w);
    double *vec = malloc((size_t)n * k * sizeof *vec);
    double *ev = malloc((size_t)k * sizeof *ev);
    mmm_status_t st = MMM_E_NOMEM;
    if (!w || !vec || !ev)
        goto done;
    double wsum = 0;
    for (size_t a = 0; a < nadj; a++) {
        w[a] = g->weight[g->eid[a]];
        wsum += w[a];
    }
    double tau = n ? wsum / n : 0.0; /* mean degree */
    if (!(tau > 0))
        tau = 1.0;
    uint32_t nconv = 0;
    st = mmm_eig_spectral_embed(n, g->off, g->nbr, w, k, tau, SPECTRAL_LANCZOS_ITER_MAX,
                                SPECTRAL_TOL, vec, ev, &nconv);
    double t_eig = now_ms() - t0;
    if (st != MMM_OK)
        goto done;
    if (nconv * 2 < k) {
        st = MMM_E_BACKEND;
        goto done;
    }
    /* Row-normalise (Ng, Jordan, Weiss) the converged columns. */
    uint32_t d = nconv;
    if (d < k) {
        for (uint32_t i = 0; i < n; i++)
            memmove(vec + (size_t)i * d, vec + (size_t)i * k, d * sizeof *vec);
    }
    for (uint32_t i = 0; i < n; i++) {
        double *r = vec + (size_t)i * d, s = 0;
        for (uint32_t j = 0; j < d; j++)
            s += r[j] * r[j];
        s = sqrt(s);
        if (s > 0)
            for (uint32_t j = 0; j < d; j++)
                r[j] /= s;
    }
    uint32_t iters = 0;
    st = kmeans(vec, n, d, k, seed, labels, &iters);
    if (st == MMM_OK && info) {
        info->k = k;
        info->nconv = nconv;
        info->kmeans_iter = iters;
        info->lambda_min = ev[nconv - 1];
        info->time_ms = now_ms() - t0;
        info->eig_ms = t_eig;
    }
done:
    free(w);
    free(vec);
    free(ev);
    return st;
}
