/* mmm_mcl.c - topometric MCL on the route (see mmm_mcl.h). */
#include "mmm_mcl.h"

#include <assert.h>
#include <math.h>
#include <string.h>

uint32_t mmm_mcl_count(const mmm_mcl_config_t *cfg)
{
    if (!cfg || !isfinite(cfg->route_length_m) || !isfinite(cfg->spacing_m) ||
        cfg->route_length_m < 0 || cfg->spacing_m <= 0)
        return 0;
    double n = floor(cfg->route_length_m / cfg->spacing_m + 1e-9) + 1.0;
    if (n > (double)MMM_MCL_MAX_HYPS)
        return 0;
    return (uint32_t)n;
}

size_t mmm_mcl_mem_size(const mmm_mcl_config_t *cfg)
{
    uint32_t n = mmm_mcl_count(cfg);
    if (n == 0)
        return 0;
    return 2 * mmm_arena_need((size_t)n * sizeof(double)) +
           mmm_arena_need((size_t)n * sizeof(uint32_t)) + mmm_arena_need(n);
}

mmm_status_t mmm_mcl_init(mmm_mcl_t *m, const mmm_mcl_config_t *cfg, void *mem, size_t len)
{
    if (!m || !cfg || !mem)
        return MMM_E_INVAL;
    memset(m, 0, sizeof *m);
    uint32_t n = mmm_mcl_count(cfg);
    if (n == 0)
        return MMM_E_INVAL;
    if (len < mmm_mcl_mem_size(cfg))
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    m->cfg = *cfg;
    m->n = n;
    m->L = mmm_arena_alloc(&a, (size_t)n * sizeof(double));
    m->tmp = mmm_arena_alloc(&a, (size_t)n * sizeof(double));
    m->order = mmm_arena_alloc(&a, (size_t)n * sizeof(uint32_t));
    m->suppressed = mmm_arena_alloc(&a, n);
    if (!m->L || !m->tmp || !m->order || !m->suppressed)
        return MMM_E_NOMEM;
    mmm_mcl_reset(m);
    return MMM_OK;
}

void mmm_mcl_reset(mmm_mcl_t *m)
{
    assert(m && m->L);
    for (uint32_t p = 0; p < m->n; p++)
        m->L[p] = 1.0 / (double)m->n;
    m->carry_m = 0;
}

void mmm_mcl_fini(mmm_mcl_t *m)
{
    if (m)
        memset(m, 0, sizeof *m);
}

uint32_t mmm_mcl_size(const mmm_mcl_t *m) { return m->n; }

double mmm_mcl_position_m(const mmm_mcl_t *m, uint32_t p) { return (double)p * m->cfg.spacing_m; }

uint32_t mmm_mcl_index_of(const mmm_mcl_t *m, double s_m)
{
    if (!(s_m > 0))
        return 0;
    double p = floor(s_m / m->cfg.spacing_m + 0.5);
    if (p >= (double)m->n)
        return m->n - 1;
    return (uint32_t)p;
}

const double *mmm_mcl_likelihood(const mmm_mcl_t *m) { return m->L; }

const mmm_mcl_stats_t *mmm_mcl_stats(const mmm_mcl_t *m) { return &m->stats; }

mmm_status_t mmm_mcl_move(mmm_mcl_t *m, double ds_m)
{
    assert(m && m->L);
    if (!isfinite(ds_m))
        return MMM_E_INVAL;
    m->stats.moves++;
    double total = m->carry_m + ds_m;
    double bins = (total >= 0) ? floor(total / m->cfg.spacing_m + 0.5)
                               : -floor(-total / m->cfg.spacing_m + 0.5);
    m->carry_m = total - bins * m->cfg.spacing_m;
    if (bins == 0)
        return MMM_OK;
    int64_t k = (fabs(bins) > (double)m->n) ? (bins > 0 ? (int64_t)m->n : -(int64_t)m->n)
                                            : (int64_t)bins;
    /* before: L = [a b c d], k = +1 -> after: [0 a b c], d dropped */
    for (int64_t p = 0; p < (int64_t)m->n; p++) {
        int64_t q = p + k;
        if (q < 0 || q >= (int64_t)m->n)
            m->stats.mass_dropped += m->L[p];
    }
    for (int64_t q = 0; q < (int64_t)m->n; q++) {
        int64_t p = q - k;
        m->tmp[q] = (p >= 0 && p < (int64_t)m->n) ? m->L[p] : 0.0;
    }
    memcpy(m->L, m->tmp, (size_t)m->n * sizeof(double));
    return MMM_OK;
}

mmm_status_t mmm_mcl_perceive(mmm_mcl_t *m, const float *v, double *out_dL)
{
    assert(m && m->L);
    if (!v)
        return MMM_E_INVAL;
    double sum = 0;
    for (uint32_t p = 0; p < m->n; p++) {
        double x = (double)v[p];
        if (!isfinite(x) || x < 0) {
            m->stats.bad_scores++;
            return MMM_E_INVAL;
        }
        sum += x;
    }
    m->stats.perceptions++;
    if (!(sum > 0))
        m->stats.flat_perceptions++;
    for (uint32_t p = 0; p < m->n; p++) {
        double d = (sum > 0) ? (double)v[p] / sum : 1.0 / (double)m->n;
        m->L[p] += d;
        if (out_dL)
            out_dL[p] = d;
    }
    return MMM_OK;
}

/* a ranks before b: larger value first, lower index on ties */
static int mcl_before(const double *v, uint32_t a, uint32_t b)
{
    return v[a] > v[b] || (v[a] == v[b] && a < b);
}

/* heap sort of order[0..n) so that order is "best first"; iterative, no recursion */
static void mcl_sift(const double *v, uint32_t *order, uint32_t root, uint32_t n)
{
    for (;;) {
        uint32_t child = 2 * root + 1;
        if (child >= n)
            return;
        /* a min-heap on "before" puts the worst at the top, so popping yields best-first
         * from the end backwards */
        if (child + 1 < n && mcl_before(v, order[child], order[child + 1]))
            child++;
        if (!mcl_before(v, order[root], order[child]))
            return;
        uint32_t t = order[root];
        order[root] = order[child];
        order[child] = t;
        root = child;
    }
}

mmm_status_t mmm_mcl_rank_array(const double *v, uint32_t n, double spacing_m, double nms_m,
                                uint32_t *order, uint8_t *supp, uint32_t *out_idx, uint32_t cap,
                                uint32_t *out_n)
{
    if (!v || !order || !supp || !out_n || !(nms_m >= 0) || !isfinite(nms_m) ||
        !(spacing_m > 0) || (cap > 0 && !out_idx))
        return MMM_E_INVAL;
    *out_n = 0;
    for (uint32_t p = 0; p < n; p++)
        order[p] = p;
    /* heap whose top is the element that ranks LAST; extracting to the end gives best-first */
    for (uint32_t i = n / 2; i-- > 0;)
        mcl_sift(v, order, i, n);
    for (uint32_t end = n; end > 1; end--) {
        uint32_t t = order[0];
        order[0] = order[end - 1];
        order[end - 1] = t;
        mcl_sift(v, order, 0, end - 1);
    }
    /* the top always held the worst remaining element and was moved to the end: order is
     * now best-first */
    memset(supp, 0, n);
    uint32_t r = (uint32_t)floor(nms_m / spacing_m + 1e-9);
    uint32_t k = 0;
    for (uint32_t i = 0; i < n && k < cap; i++) {
        uint32_t p = order[i];
        if (supp[p])
            continue;
        out_idx[k++] = p;
        if (r > 0) {
            uint32_t lo = (p >= r) ? p - r : 0;
            uint32_t hi = (p + r < n) ? p + r : n - 1;
            for (uint32_t q = lo; q <= hi; q++)
                supp[q] = 1;
        }
    }
    *out_n = k;
    return MMM_OK;
}

mmm_status_t mmm_mcl_ranked(mmm_mcl_t *m, double nms_m, uint32_t *out_idx, double *out_s_m,
                            double *out_L, uint32_t cap, uint32_t *out_n)
{
    assert(m && m->L);
    if (!out_n)
        return MMM_E_INVAL;
    uint32_t *idx = out_idx;
    if (!idx) { /* caller wants no indices: rank into the tmp scratch (N doubles >= N u32) */
        idx = (uint32_t *)(void *)m->tmp;
        if (cap > m->n)
            cap = m->n;
    }
    mmm_status_t st = mmm_mcl_rank_array(m->L, m->n, m->cfg.spacing_m, nms_m, m->order,
                                         m->suppressed, idx, cap, out_n);
    if (st != MMM_OK)
        return st;
    for (uint32_t k = 0; k < *out_n; k++) {
        if (out_s_m)
            out_s_m[k] = mmm_mcl_position_m(m, idx[k]);
        if (out_L)
            out_L[k] = m->L[idx[k]];
    }
    return MMM_OK;
}
