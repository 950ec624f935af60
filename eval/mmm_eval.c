/* mmm_eval.c - evaluation protocol (see mmm_eval.h). */
#include "mmm_eval.h"

#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_mcl.h"
#include "mmm_rng.h"

mmm_eval_params_t mmm_eval_params_default(void)
{
    mmm_eval_params_t p;
    memset(&p, 0, sizeof p);
    p.start_every_m = 100;
    p.run_length_m = 10;
    p.nms_m = 10;
    p.correct_m = 10;
    p.overlap_m = 10;
    p.min_seen_share = 0.8;
    p.min_segment_share = 0.1;
    p.ntopx = 5;
    p.topx[0] = 10;
    p.topx[1] = 20;
    p.topx[2] = 50;
    p.topx[3] = 100;
    p.topx[4] = 200;
    p.chance_trials = 200;
    p.seed = 1;
    return p;
}

uint32_t mmm_eval_frames_needed(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                                uint8_t *need)
{
    if (!prm || !q || !need || q->nframes == 0 || !q->s_gt_m || !(prm->start_every_m > 0))
        return 0;
    memset(need, 0, q->nframes);
    uint32_t n = 0, j0 = 0, last_j0 = UINT32_MAX;
    const double s_first = q->s_gt_m[0];
    for (uint32_t k = 0;; k++) { /* the run loop of mmm_eval_run */
        double target = s_first + (double)k * prm->start_every_m;
        while (j0 < q->nframes && q->s_gt_m[j0] < target - 1e-9)
            j0++;
        if (j0 >= q->nframes)
            break;
        if (j0 == last_j0)
            continue;
        last_j0 = j0;
        uint32_t jg = j0;
        while (jg < q->nframes && q->s_gt_m[jg] - q->s_gt_m[j0] < prm->run_length_m - 1e-9)
            jg++;
        if (jg >= q->nframes)
            break;
        for (uint32_t j = j0; j <= jg; j++)
            if (!need[j]) {
                need[j] = 1;
                n++;
            }
    }
    return n;
}

int mmm_eval_parse_topx(const char *list, mmm_eval_params_t *prm)
{
    if (!list || !prm)
        return 0;
    uint32_t x[MMM_EVAL_MAX_TOPX], n = 0;
    const char *p = list;
    while (*p) {
        char *e;
        errno = 0;
        unsigned long v = strtoul(p, &e, 10);
        if (errno || e == p || v < 1 || v > UINT32_MAX || n == MMM_EVAL_MAX_TOPX ||
            (n > 0 && v <= x[n - 1]) || (*e != ',' && *e != 0) || *p == '-' || *p == '+' ||
            *p == ' ')
            return 0;
        x[n++] = (uint32_t)v;
        p = *e == ',' ? e + 1 : e;
        if (*e == ',' && !*p)
            return 0;
    }
    if (n == 0)
        return 0;
    memcpy(prm->topx, x, n * sizeof x[0]);
    prm->ntopx = n;
    return 1;
}

void mmm_eval_result_free(mmm_eval_result_t *r)
{
    if (r) {
        free(r->runs);
        r->runs = NULL;
    }
}

void mmm_eval_wilson(uint32_t hits, uint32_t n, double z, double *lo, double *hi)
{
    assert(lo && hi);
    if (n == 0 || hits > n || !(z >= 0) || !isfinite(z)) {
        *lo = *hi = NAN;
        return;
    }
    double dn = (double)n, p = (double)hits / dn, z2 = z * z;
    double den = 1 + z2 / dn, mid = p + z2 / (2 * dn);
    double half = z * sqrt(p * (1 - p) / dn + z2 / (4 * dn * dn));
    double l = hits == 0 ? 0 : (mid - half) / den, h = hits == n ? 1 : (mid + half) / den;
    *lo = l < 0 ? 0 : l;
    *hi = h > 1 ? 1 : h;
}

typedef struct eval_sidx {
    double s;
    uint32_t i;
} eval_sidx_t;

static int eval_cmp_s(const void *a, const void *b)
{
    double x = ((const eval_sidx_t *)a)->s, y = ((const eval_sidx_t *)b)->s;
    return (x > y) - (x < y);
}

/* flags of the map images within tol of s: bit 0 = any image, bit 1 = an image with a class */
static int eval_near(const eval_sidx_t *sorted, const uint8_t *has_class, uint32_t n, double s,
                     double tol)
{
    uint32_t lo = 0, hi = n; /* first index with sorted[].s >= s - tol */
    while (lo < hi) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (sorted[mid].s < s - tol)
            lo = mid + 1;
        else
            hi = mid;
    }
    int f = 0;
    for (uint32_t k = lo; k < n && sorted[k].s <= s + tol; k++) {
        f |= 1;
        if (has_class[sorted[k].i])
            f |= 2;
        if (f == 3)
            break;
    }
    return f;
}

/* 1-based rank of the first hypothesis within correct_m of s_gt among idx[0..n), or -1 */
static int32_t eval_rank(const uint32_t *idx, uint32_t n, double spacing, double s_gt,
                         double correct_m)
{
    for (uint32_t k = 0; k < n; k++)
        if (fabs((double)idx[k] * spacing - s_gt) <= correct_m + 1e-9)
            return (int32_t)k + 1;
    return -1;
}

mmm_status_t mmm_eval_run(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                          const mmm_eval_map_t *map, const float *scores, uint32_t nhyps,
                          mmm_eval_result_t *out)
{
    if (!prm || !q || !map || !out || !scores || q->nframes == 0 || !q->s_odo_m || !q->s_gt_m ||
        map->nimages == 0 || !map->image_s_m || !map->image_has_class || prm->ntopx == 0 ||
        prm->ntopx > MMM_EVAL_MAX_TOPX || !(prm->start_every_m > 0) || !(prm->run_length_m >= 0) ||
        !(prm->nms_m >= 0) || !(prm->correct_m >= 0) || !(prm->overlap_m >= 0))
        return MMM_E_INVAL;
    for (uint32_t x = 0; x < prm->ntopx; x++)
        if (prm->topx[x] == 0 || (x > 0 && prm->topx[x] <= prm->topx[x - 1]))
            return MMM_E_INVAL;
    memset(out, 0, sizeof *out);
    mmm_mcl_config_t mc = {map->route_length_m, map->hyp_spacing_m};
    if (mmm_mcl_count(&mc) != nhyps)
        return MMM_E_INVAL;
    uint32_t xmax = prm->topx[prm->ntopx - 1];
    mmm_status_t st = MMM_E_NOMEM;
    size_t mlen = mmm_mcl_mem_size(&mc);
    void *mmem = malloc(mlen);
    eval_sidx_t *sorted = malloc((size_t)map->nimages * sizeof *sorted);
    uint32_t *idx = malloc((size_t)(xmax < nhyps ? xmax : nhyps) * 4 + 4);
    double *rnd = malloc((size_t)nhyps * sizeof(double));
    uint32_t *order = malloc((size_t)nhyps * 4);
    uint8_t *supp = malloc(nhyps);
    size_t rcap = 64;
    mmm_eval_run_info_t *runs = malloc(rcap * sizeof *runs);
    mmm_mcl_t mcl;
    int mcl_ok = 0;
    if (!mmem || !sorted || !idx || !rnd || !order || !supp || !runs)
        goto fail;
    if (mmm_mcl_init(&mcl, &mc, mmem, mlen) != MMM_OK) {
        st = MMM_E_INVAL;
        goto fail;
    }
    mcl_ok = 1;
    for (uint32_t i = 0; i < map->nimages; i++)
        sorted[i] = (eval_sidx_t){map->image_s_m[i], i};
    qsort(sorted, map->nimages, sizeof *sorted, eval_cmp_s);
    out->nhyps = nhyps;
    mmm_rng_t rng;
    mmm_rng_seed(&rng, prm->seed);
    double chance_hits[MMM_EVAL_MAX_TOPX] = {0};
    double s_first = q->s_gt_m[0];
    uint32_t j0 = 0, last_j0 = UINT32_MAX;
    for (uint32_t k = 0;; k++) {
        double target = s_first + (double)k * prm->start_every_m;
        while (j0 < q->nframes && q->s_gt_m[j0] < target - 1e-9)
            j0++;
        if (j0 >= q->nframes)
            break;
        if (j0 == last_j0)
            continue; /* start spacing below the frame spacing: one run per frame */
        last_j0 = j0;
        uint32_t jg = j0;
        while (jg < q->nframes && q->s_gt_m[jg] - q->s_gt_m[j0] < prm->run_length_m - 1e-9)
            jg++;
        if (jg >= q->nframes)
            break;
        if (out->runs_total == rcap) {
            rcap *= 2;
            mmm_eval_run_info_t *nr = realloc(runs, rcap * sizeof *runs);
            if (!nr)
                goto fail;
            runs = nr;
        }
        mmm_eval_run_info_t *ri = &runs[out->runs_total++];
        memset(ri, 0, sizeof *ri);
        ri->start_frame = j0;
        ri->goal_frame = jg;
        ri->start_s_m = q->s_gt_m[j0];
        ri->goal_s_m = q->s_gt_m[jg];
        ri->rank = -1;
        uint32_t nseen = 0, nseg = 0;
        for (uint32_t j = j0; j <= jg; j++) {
            int f = eval_near(sorted, map->image_has_class, map->nimages, q->s_gt_m[j],
                              prm->overlap_m);
            nseen += (f & 1) != 0;
            nseg += (f & 2) != 0;
        }
        double nf = (double)(jg - j0 + 1);
        ri->seen_share = nseen / nf;
        ri->segment_share = nseg / nf;
        if (ri->seen_share < prm->min_seen_share) {
            out->left_out_seen++;
            continue;
        }
        if (ri->segment_share < prm->min_segment_share) {
            out->left_out_segment++;
            continue;
        }
        ri->used = 1;
        out->runs_used++;
        /* the MCL over the run */
        mmm_mcl_reset(&mcl);
        for (uint32_t j = j0; j <= jg; j++) {
            if (j > j0 && mmm_mcl_move(&mcl, q->s_odo_m[j] - q->s_odo_m[j - 1]) != MMM_OK) {
                st = MMM_E_INVAL; /* NaN odometry */
                goto fail;
            }
            if (q->scored && !q->scored[j])
                continue;
            if (mmm_mcl_perceive(&mcl, scores + (size_t)j * nhyps, NULL) != MMM_OK) {
                st = MMM_E_INVAL;
                goto fail;
            }
        }
        uint32_t n = 0;
        st = mmm_mcl_ranked(&mcl, prm->nms_m, idx, NULL, NULL, xmax, &n);
        if (st != MMM_OK)
            goto fail;
        ri->best_s_m = n ? mmm_mcl_position_m(&mcl, idx[0]) : NAN;
        ri->rank = eval_rank(idx, n, map->hyp_spacing_m, ri->goal_s_m, prm->correct_m);
        for (uint32_t x = 0; x < prm->ntopx; x++)
            if (ri->rank > 0 && (uint32_t)ri->rank <= prm->topx[x])
                out->hits[x]++;
        /* chance: random values, same NMS and correctness */
        for (uint32_t t = 0; t < prm->chance_trials; t++) {
            for (uint32_t p = 0; p < nhyps; p++)
                rnd[p] = mmm_rng_unit(&rng);
            st = mmm_mcl_rank_array(rnd, nhyps, map->hyp_spacing_m, prm->nms_m, order, supp, idx,
                                    xmax, &n);
            if (st != MMM_OK)
                goto fail;
            int32_t r = eval_rank(idx, n, map->hyp_spacing_m, ri->goal_s_m, prm->correct_m);
            for (uint32_t x = 0; x < prm->ntopx; x++)
                if (r > 0 && (uint32_t)r <= prm->topx[x])
                    chance_hits[x] += 1.0;
        }
    }
    for (uint32_t x = 0; x < prm->ntopx; x++) {
        out->acc[x] = out->runs_used ? (double)out->hits[x] / out->runs_used : 0;
        out->chance[x] = (out->runs_used && prm->chance_trials)
                             ? chance_hits[x] / ((double)out->runs_used * prm->chance_trials)
                             : 0;
        mmm_eval_wilson(out->hits[x], out->runs_used, MMM_EVAL_WILSON_Z95, &out->ci_lo[x],
                        &out->ci_hi[x]);
    }
    out->runs = runs;
    runs = NULL;
    st = MMM_OK;
fail:
    if (mcl_ok)
        mmm_mcl_fini(&mcl);
    free(runs);
    free(supp);
    free(order);
    free(rnd);
    free(idx);
    free(sorted);
    free(mmem);
    return st;
}
