#include "mmm_invariance.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct inv_set {
    uint64_t *cell;
    uint32_t n;
} inv_set_t;

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static int planar(const mmm_map_t *m)
{
    const mmm_msg_map_t *g = &m->m;
    for (int32_t i = 1; i < g->nimages; i++)
        if (g->image_x_m[i] != g->image_x_m[0] || g->image_y_m[i] != g->image_y_m[0])
            return 1;
    return 0;
}

static uint64_t cell_key(double a, double b, double cell)
{
    int64_t i = (int64_t)floor(a / cell), j = (int64_t)floor(b / cell);
    return ((uint64_t)(uint32_t)(int32_t)i << 32) | (uint32_t)(int32_t)j;
}

static void free_sets(inv_set_t *s, uint32_t n)
{
    if (!s)
        return;
    for (uint32_t c = 0; c < n; c++)
        free(s[c].cell);
    free(s);
}

static inv_set_t *make_sets(const mmm_map_t *m, double cell, int by_route)
{
    const mmm_msg_map_t *g = &m->m;
    uint32_t C = (uint32_t)g->nclasses;
    inv_set_t *s = calloc((size_t)C + 1, sizeof *s);
    if (!s)
        return NULL;
    for (uint32_t c = 0; c < C; c++) {
        uint32_t b = m->inv_begin[c], e = m->inv_begin[c + 1];
        s[c].cell = malloc(((size_t)(e - b) + 1) * sizeof *s[c].cell);
        if (!s[c].cell) {
            free_sets(s, C);
            return NULL;
        }
        uint32_t n = 0;
        for (uint32_t k = b; k < e; k++) {
            int32_t i = g->inv_images[k];
            s[c].cell[n++] = by_route ? cell_key(g->image_s_m[i], 0.0, cell)
                                      : cell_key(g->image_x_m[i], g->image_y_m[i], cell);
        }
        qsort(s[c].cell, n, sizeof *s[c].cell, cmp_u64);
        uint32_t u = 0;
        for (uint32_t k = 0; k < n; k++)
            if (k == 0 || s[c].cell[k] != s[c].cell[k - 1])
                s[c].cell[u++] = s[c].cell[k];
        s[c].n = u;
    }
    return s;
}

static double jaccard(const inv_set_t *a, const inv_set_t *b)
{
    uint32_t i = 0, j = 0, inter = 0;
    while (i < a->n && j < b->n) {
        if (a->cell[i] == b->cell[j]) {
            inter++;
            i++;
            j++;
        } else if (a->cell[i] < b->cell[j]) {
            i++;
        } else {
            j++;
        }
    }
    uint32_t uni = a->n + b->n - inter;
    return uni ? (double)inter / uni : 0.0;
}

void mmm_invariance_destroy(mmm_inv_result_t *r)
{
    if (!r)
        return;
    free(r->best);
    free(r->match);
    free(r);
}

mmm_status_t mmm_invariance_compare(const mmm_map_t *a, const mmm_map_t *b, double cell_m,
                                    mmm_inv_result_t **out)
{
    if (!a || !b || !out || !(cell_m > 0) || !isfinite(cell_m))
        return MMM_E_INVAL;
    *out = NULL;
    mmm_inv_result_t *r = calloc(1, sizeof *r);
    if (!r)
        return MMM_E_NOMEM;
    r->n_a = (uint32_t)a->m.nclasses;
    r->n_b = (uint32_t)b->m.nclasses;
    r->cell_m = cell_m;
    r->by_route = !(planar(a) && planar(b));
    r->best = calloc((size_t)r->n_a + 1, sizeof *r->best);
    r->match = malloc(((size_t)r->n_a + 1) * sizeof *r->match);
    inv_set_t *sa = make_sets(a, cell_m, r->by_route);
    inv_set_t *sb = make_sets(b, cell_m, r->by_route);
    double *vals = malloc(((size_t)r->n_a + 1) * sizeof *vals);
    if (!r->best || !r->match || !sa || !sb || !vals) {
        free_sets(sa, r->n_a);
        free_sets(sb, r->n_b);
        free(vals);
        mmm_invariance_destroy(r);
        return MMM_E_NOMEM;
    }
    double sum = 0;
    for (uint32_t c = 0; c < r->n_a; c++) {
        r->match[c] = -1;
        if (sa[c].n == 0)
            continue;
        for (uint32_t d = 0; d < r->n_b; d++) {
            double j = jaccard(&sa[c], &sb[d]);
            if (j > r->best[c] || (r->match[c] < 0 && j > 0)) {
                r->best[c] = j;
                r->match[c] = (int32_t)d;
            }
        }
        vals[r->counted++] = r->best[c];
        sum += r->best[c];
        uint32_t bin = (uint32_t)floor(r->best[c] * MMM_INV_HIST_BINS);
        r->hist[bin >= MMM_INV_HIST_BINS ? MMM_INV_HIST_BINS - 1 : bin]++;
    }
    if (r->counted) {
        r->mean = sum / r->counted;
        qsort(vals, r->counted, sizeof *vals, cmp_double);
        r->median = (r->counted % 2) ? vals[r->counted / 2]
                                     : 0.5 * (vals[r->counted / 2 - 1] + vals[r->counted / 2]);
    }
    free(vals);
    free_sets(sa, r->n_a);
    free_sets(sb, r->n_b);
    *out = r;
    return MMM_OK;
}

mmm_status_t mmm_invariance_json(const mmm_inv_result_t *r, FILE *f)
{
    if (!r || !f)
        return MMM_E_INVAL;
    fprintf(f, "{\"classes_a\":%u,\"classes_b\":%u,\"counted\":%u,\"cell_m\":%.3f,"
               "\"cells\":\"%s\",\"jaccard_mean\":%.4f,\"jaccard_median\":%.4f,\"hist\":[",
            r->n_a, r->n_b, r->counted, r->cell_m, r->by_route ? "route_s" : "xy", r->mean,
            r->median);
    for (int k = 0; k < MMM_INV_HIST_BINS; k++)
        fprintf(f, "%s%u", k ? "," : "", r->hist[k]);
    fprintf(f, "],\"best\":[");
    for (uint32_t c = 0; c < r->n_a; c++)
        fprintf(f, "%s[%d,%.4f]", c ? "," : "", r->match[c], r->best[c]);
    fprintf(f, "]}\n");
    return ferror(f) ? MMM_E_IO : MMM_OK;
}
