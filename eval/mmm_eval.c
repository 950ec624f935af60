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

/* the test runs, in start order: run k starts at the first frame whose ground truth reaches
 * s_first + k * start_every_m (one run per start frame) and ends at its goal, the first frame
 * run_length_m beyond; the first start without a goal on the traversal ends the list */
typedef struct eval_runiter {
    uint32_t k, j0, last_j0;
} eval_runiter_t;

static int eval_next_run(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                         eval_runiter_t *it, uint32_t *out_j0, uint32_t *out_jg)
{
    const double s_first = q->s_gt_m[0];
    for (;; it->k++) {
        double target = s_first + (double)it->k * prm->start_every_m;
        while (it->j0 < q->nframes && q->s_gt_m[it->j0] < target - 1e-9)
            it->j0++;
        if (it->j0 >= q->nframes)
            return 0;
        if (it->j0 == it->last_j0)
            continue; /* start spacing below the frame spacing: one run per frame */
        it->last_j0 = it->j0;
        uint32_t jg = it->j0;
        while (jg < q->nframes && q->s_gt_m[jg] - q->s_gt_m[it->j0] < prm->run_length_m - 1e-9)
            jg++;
        if (jg >= q->nframes)
            return 0;
        it->k++;
        *out_j0 = it->j0;
        *out_jg = jg;
        return 1;
    }
}

uint32_t mmm_eval_frames_needed(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                                uint8_t *need)
{
    if (!prm || !q || !need || q->nframes == 0 || !q->s_gt_m || !(prm->start_every_m > 0))
        return 0;
    memset(need, 0, q->nframes);
    uint32_t n = 0, j0, jg;
    eval_runiter_t it = {0, 0, UINT32_MAX};
    while (eval_next_run(prm, q, &it, &j0, &jg))
        for (uint32_t j = j0; j <= jg; j++)
            if (!need[j]) {
                need[j] = 1;
                n++;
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

struct mmm_eval_stream {
    mmm_eval_params_t prm;
    mmm_mcl_config_t mc;
    double hyp_spacing_m;
    uint32_t nhyps, nframes, xmax;
    uint32_t nruns;             /* runs on the traversal */
    mmm_eval_run_info_t *runs;  /* nruns, in start order */
    uint32_t runs_used, left_out_seen, left_out_segment;
    uint32_t hits[MMM_EVAL_MAX_TOPX];
    uint32_t next_run;          /* first run not yet started */
    uint32_t frame;             /* frames fed */
    double prev_s_odo_m;        /* odometry of the previous frame */
    int failed;                 /* a call failed: every later one is refused */
    uint32_t nslots;            /* MCL states: the most used runs active at once */
    mmm_mcl_t *mcl;             /* nslots */
    uint32_t *slot_run;         /* nslots: the run an MCL serves, UINT32_MAX = free */
    unsigned char *mcl_mem;     /* nslots blocks of mcl_len bytes */
    size_t mcl_len;
    uint32_t nmcl_init;         /* MCLs initialised (for destroy) */
    uint32_t *idx;              /* min(xmax, N) + 1 ranked indices */
    double *rnd;                /* N chance values */
    uint32_t *order;            /* N chance ranking scratch */
    uint8_t *supp;              /* N chance NMS scratch */
};

void mmm_eval_stream_destroy(mmm_eval_stream_t *es)
{
    if (!es)
        return;
    for (uint32_t i = 0; i < es->nmcl_init; i++)
        mmm_mcl_fini(&es->mcl[i]);
    free(es->supp);
    free(es->order);
    free(es->rnd);
    free(es->idx);
    free(es->mcl_mem);
    free(es->slot_run);
    free(es->mcl);
    free(es->runs);
    free(es);
}

uint32_t mmm_eval_stream_mcl_slots(const mmm_eval_stream_t *es)
{
    return es ? es->nslots : 0;
}

mmm_status_t mmm_eval_stream_create(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                                    const mmm_eval_map_t *map, uint32_t nhyps,
                                    mmm_eval_stream_t **out)
{
    if (!out)
        return MMM_E_INVAL;
    *out = NULL;
    if (!prm || !q || !map || q->nframes == 0 || !q->s_gt_m || map->nimages == 0 ||
        !map->image_s_m || !map->image_has_class || prm->ntopx == 0 ||
        prm->ntopx > MMM_EVAL_MAX_TOPX || !(prm->start_every_m > 0) || !(prm->run_length_m >= 0) ||
        !(prm->nms_m >= 0) || !(prm->correct_m >= 0) || !(prm->overlap_m >= 0))
        return MMM_E_INVAL;
    for (uint32_t x = 0; x < prm->ntopx; x++)
        if (prm->topx[x] == 0 || (x > 0 && prm->topx[x] <= prm->topx[x - 1]))
            return MMM_E_INVAL;
    mmm_mcl_config_t mc = {map->route_length_m, map->hyp_spacing_m};
    if (nhyps == 0 || mmm_mcl_count(&mc) != nhyps)
        return MMM_E_INVAL;
    mmm_status_t st = MMM_E_NOMEM;
    int32_t *active = NULL; /* per frame: used runs starting there minus those ended before */
    eval_sidx_t *sorted = NULL;
    mmm_eval_stream_t *es = calloc(1, sizeof *es);
    if (!es)
        return MMM_E_NOMEM;
    es->prm = *prm;
    es->mc = mc;
    es->hyp_spacing_m = map->hyp_spacing_m;
    es->nhyps = nhyps;
    es->nframes = q->nframes;
    es->xmax = prm->topx[prm->ntopx - 1];
    es->mcl_len = mmm_mcl_mem_size(&mc);
    es->mcl_len = (es->mcl_len + 15) & ~(size_t)15; /* each block as malloc aligns */
    if (es->mcl_len == 0) {
        st = MMM_E_INVAL;
        goto fail;
    }
    sorted = malloc((size_t)map->nimages * sizeof *sorted);
    active = calloc((size_t)q->nframes + 1, sizeof *active);
    es->idx = malloc((size_t)(es->xmax < nhyps ? es->xmax : nhyps) * 4 + 4);
    es->rnd = malloc((size_t)nhyps * sizeof(double));
    es->order = malloc((size_t)nhyps * 4);
    es->supp = malloc(nhyps);
    if (!sorted || !active || !es->idx || !es->rnd || !es->order || !es->supp)
        goto fail;
    for (uint32_t i = 0; i < map->nimages; i++)
        sorted[i] = (eval_sidx_t){map->image_s_m[i], i};
    qsort(sorted, map->nimages, sizeof *sorted, eval_cmp_s);
    /* the runs and their overlap filters */
    size_t rcap = 0;
    uint32_t j0, jg;
    eval_runiter_t it = {0, 0, UINT32_MAX};
    while (eval_next_run(prm, q, &it, &j0, &jg)) {
        if (es->nruns == rcap) {
            rcap = rcap ? 2 * rcap : 64;
            mmm_eval_run_info_t *nr = realloc(es->runs, rcap * sizeof *nr);
            if (!nr)
                goto fail;
            es->runs = nr;
        }
        mmm_eval_run_info_t *ri = &es->runs[es->nruns++];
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
            es->left_out_seen++;
            continue;
        }
        if (ri->segment_share < prm->min_segment_share) {
            es->left_out_segment++;
            continue;
        }
        ri->used = 1;
        es->runs_used++;
        active[j0]++;
        active[jg + 1]--;
    }
    /* one MCL per used run active at once */
    int32_t now = 0, most = 0;
    for (uint32_t j = 0; j < q->nframes; j++) {
        now += active[j];
        if (now > most)
            most = now;
    }
    es->nslots = (uint32_t)most;
    if (es->nslots > 0) {
        es->mcl = calloc(es->nslots, sizeof *es->mcl);
        es->slot_run = malloc((size_t)es->nslots * sizeof *es->slot_run);
        es->mcl_mem = malloc((size_t)es->nslots * es->mcl_len);
        if (!es->mcl || !es->slot_run || !es->mcl_mem)
            goto fail;
        for (uint32_t i = 0; i < es->nslots; i++) {
            if (mmm_mcl_init(&es->mcl[i], &mc, es->mcl_mem + (size_t)i * es->mcl_len,
                             es->mcl_len) != MMM_OK) {
                st = MMM_E_INVAL;
                goto fail;
            }
            es->nmcl_init++;
            es->slot_run[i] = UINT32_MAX;
        }
    }
    free(active);
    free(sorted);
    *out = es;
    return MMM_OK;
fail:
    free(active);
    free(sorted);
    mmm_eval_stream_destroy(es);
    return st;
}

mmm_status_t mmm_eval_stream_frame(mmm_eval_stream_t *es, double s_odo_m, const float *scores)
{
    if (!es || es->failed || es->frame >= es->nframes) {
        if (es)
            es->failed = 1;
        return MMM_E_INVAL;
    }
    const uint32_t j = es->frame;
    /* the used runs starting here get an MCL, uniform (at most one run starts per frame) */
    for (; es->next_run < es->nruns && es->runs[es->next_run].start_frame <= j; es->next_run++) {
        if (!es->runs[es->next_run].used)
            continue;
        uint32_t i = 0;
        while (i < es->nslots && es->slot_run[i] != UINT32_MAX)
            i++;
        assert(i < es->nslots); /* sized at create for the most runs active at once */
        es->slot_run[i] = es->next_run;
        mmm_mcl_reset(&es->mcl[i]);
    }
    /* motion and perception; the runs whose goal this is are scored */
    mmm_status_t st = MMM_OK;
    for (uint32_t i = 0; i < es->nslots; i++) {
        uint32_t r = es->slot_run[i];
        if (r == UINT32_MAX)
            continue;
        mmm_eval_run_info_t *ri = &es->runs[r];
        mmm_mcl_t *m = &es->mcl[i];
        if (j > ri->start_frame && mmm_mcl_move(m, s_odo_m - es->prev_s_odo_m) != MMM_OK) {
            st = MMM_E_INVAL; /* NaN odometry */
            goto fail;
        }
        if (scores && mmm_mcl_perceive(m, scores, NULL) != MMM_OK) {
            st = MMM_E_INVAL;
            goto fail;
        }
        if (j < ri->goal_frame)
            continue;
        uint32_t n = 0;
        st = mmm_mcl_ranked(m, es->prm.nms_m, es->idx, NULL, NULL, es->xmax, &n);
        if (st != MMM_OK)
            goto fail;
        ri->best_s_m = n ? mmm_mcl_position_m(m, es->idx[0]) : NAN;
        ri->rank = eval_rank(es->idx, n, es->hyp_spacing_m, ri->goal_s_m, es->prm.correct_m);
        for (uint32_t x = 0; x < es->prm.ntopx; x++)
            if (ri->rank > 0 && (uint32_t)ri->rank <= es->prm.topx[x])
                es->hits[x]++;
        es->slot_run[i] = UINT32_MAX;
    }
    es->prev_s_odo_m = s_odo_m;
    es->frame++;
    return MMM_OK;
fail:
    es->failed = 1;
    return st;
}

mmm_status_t mmm_eval_stream_finish(mmm_eval_stream_t *es, mmm_eval_result_t *out)
{
    if (!es || !out || es->failed || es->frame != es->nframes)
        return MMM_E_INVAL;
    const mmm_eval_params_t *prm = &es->prm;
    memset(out, 0, sizeof *out);
    out->runs = malloc((es->nruns ? es->nruns : 1) * sizeof *out->runs);
    if (!out->runs)
        return MMM_E_NOMEM;
    if (es->nruns)
        memcpy(out->runs, es->runs, es->nruns * sizeof *out->runs);
    out->runs_total = es->nruns;
    out->runs_used = es->runs_used;
    out->left_out_seen = es->left_out_seen;
    out->left_out_segment = es->left_out_segment;
    out->nhyps = es->nhyps;
    memcpy(out->hits, es->hits, sizeof out->hits);
    /* chance: random values, same NMS and correctness, run by run in start order */
    mmm_rng_t rng;
    mmm_rng_seed(&rng, prm->seed);
    double chance_hits[MMM_EVAL_MAX_TOPX] = {0};
    for (uint32_t k = 0; k < es->nruns; k++) {
        const mmm_eval_run_info_t *ri = &es->runs[k];
        if (!ri->used)
            continue;
        for (uint32_t t = 0; t < prm->chance_trials; t++) {
            uint32_t n = 0;
            for (uint32_t p = 0; p < es->nhyps; p++)
                es->rnd[p] = mmm_rng_unit(&rng);
            mmm_status_t st = mmm_mcl_rank_array(es->rnd, es->nhyps, es->hyp_spacing_m,
                                                 prm->nms_m, es->order, es->supp, es->idx,
                                                 es->xmax, &n);
            if (st != MMM_OK) {
                mmm_eval_result_free(out);
                return st;
            }
            int32_t r = eval_rank(es->idx, n, es->hyp_spacing_m, ri->goal_s_m, prm->correct_m);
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
    return MMM_OK;
}

mmm_status_t mmm_eval_run(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                          const mmm_eval_map_t *map, const float *scores, uint32_t nhyps,
                          mmm_eval_result_t *out)
{
    if (!out || !scores || !q || !q->s_odo_m)
        return MMM_E_INVAL;
    mmm_eval_stream_t *es;
    mmm_status_t st = mmm_eval_stream_create(prm, q, map, nhyps, &es);
    if (st != MMM_OK)
        return st;
    for (uint32_t j = 0; j < q->nframes && st == MMM_OK; j++)
        st = mmm_eval_stream_frame(es, q->s_odo_m[j],
                                   q->scored && !q->scored[j] ? NULL
                                                              : scores + (size_t)j * nhyps);
    if (st == MMM_OK)
        st = mmm_eval_stream_finish(es, out);
    mmm_eval_stream_destroy(es);
    return st;
}
