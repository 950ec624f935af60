/* mmm_mc_solve.c - the multicut driver: decomposition into the connected components of the
 * positive-edge graph, GAEC + KLj per component on worker threads, deterministic assembly,
 * validation. See mmm_mc.h. */
#include "mmm_mc.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_gaec.h"
#include "mmm_kl.h"
#include "mmm_mc_internal.h"

#define MC_NIL UINT32_MAX
#define MC_TEAM_MIN_V 1000u /* smallest sub-problem whose KL passes use all threads */

/* GAEC stop of start i, in units of the sub-problem's mean positive edge cost (start 0 =
 * plain GAEC). Chosen on gen_tracks seeds 1-8 (bench_solver.sh): different stops end in
 * different local optima, and the best of three beats each alone on most instances. */
static const double mc_start_tau[MMM_MC_STARTS_MAX] = {0.0, 0.7, 0.07, 0.14,
                                                       0.35, 0.5, 0.25, 0.1};

/* CPU time of the calling thread, ms (the per-job log). */
static double mc_thread_cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static double mc_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

typedef struct mc_job {
    const size_t *off;     /* [npos+1] CSR over positions */
    const uint32_t *nbr;   /* local neighbour ids */
    const double *w;       /* half-edge costs */
    const uint32_t *vbeg;  /* [nsub+1] first position of each sub-problem */
    const uint32_t *jk;    /* [njobs] sub-problem of each job, largest first */
    const uint8_t *jv;     /* [njobs] start of each job (0 = plain GAEC) */
    const size_t *joff;    /* [njobs] label slot of a job with start > 0 in xlab */
    uint32_t njobs;
    uint32_t *loclab;      /* [npos] local labels (fixed slots per sub-problem; start 0) */
    uint32_t *xlab;        /* labels of the starts > 0 */
    uint32_t *jkc;         /* [njobs] clusters found by each job */
    double *jobj;          /* [njobs] objective (internal edges) found by each job */
    double *jms;           /* [njobs] CPU time of each job, ms (log only) */
    double *jgms;          /* [njobs] of which GAEC, ms (log only) */
    uint32_t *jpairs;      /* [njobs] KL passes of each job (log only) */
    double *obj_g;         /* [nsub] GAEC objective (internal edges) */
    uint8_t *jdone;        /* [njobs] */
    atomic_int *jready;    /* [njobs] of a start-0 job: GAEC labels of all its starts written */
    atomic_uint *sdone;    /* [nsub] finished starts of each sub-problem */
    const uint32_t *jorder; /* [njobs] order in which the workers take the jobs */
    const mmm_mc_settings_t *s;
    atomic_uint next;
    atomic_int stop;
    atomic_int err;        /* first failing status, 0 = none */
    atomic_ullong done_h;  /* half-edges of finished sub-problems */
    atomic_uint done;      /* finished sub-problems */
    atomic_ullong kl_pairs, kl_moves;
    atomic_uint kl_outer_most;
} mc_job_t;

typedef struct mc_worker {
    mc_job_t *job;
    mmm_gaec_ws_t *gws;
    mmm_kl_ws_t *kws;
    uint32_t *save;  /* GAEC labels, to fall back on */
    pthread_t th;
    int started;
} mc_worker_t;

/* Run job j (one start of one sub-problem) into its slots, KL on kl_threads threads
 * (wk->kws must have them); returns MMM_OK or the failing status. */
static mmm_status_t mc_solve_one(mc_worker_t *wk, uint32_t j, uint32_t kl_threads)
{
    mc_job_t *job = wk->job;
    const mmm_mc_settings_t *s = job->s;
    const uint32_t k = job->jk[j], start = job->jv[j];
    const uint32_t b = job->vbeg[k];
    mmm_mc_csr_t g = {job->vbeg[k + 1] - b, job->off + b, job->nbr, job->w};
    uint32_t *lab = start ? job->xlab + job->joff[j] : job->loclab + b;
    const double tj0 = mc_thread_cpu_ms();
    uint32_t kc = 0;
    mmm_status_t st = MMM_OK;
    if (start) {
        /* the job of start 0 (j - start) ran GAEC for every start of this sub-problem */
        while (!atomic_load(&job->jready[j - start])) {
            if (atomic_load(&job->stop))
                return MMM_OK; /* left undone */
            struct timespec ts = {0, 200 * 1000};
            nanosleep(&ts, NULL);
        }
        kc = job->jkc[j];
    } else {
        /* one GAEC for all starts: start i > 0 stops once the best merge gains <= tau_i x
         * the mean positive cost (scale-free, summed in CSR order), a prefix of start 0's
         * contraction sequence; the stops are taken in decreasing order */
        uint32_t ns = 1;
        while (j + ns < job->njobs && job->jk[j + ns] == k)
            ns++;
        double sp = 0.0;
        size_t np = 0;
        if (ns > 1) {
            for (size_t h = g.off[0]; h < g.off[g.n]; h++) {
                if (g.w[h] > 0.0) {
                    sp += g.w[h];
                    np++;
                }
            }
        }
        const double mean = np ? sp / (double)np : 0.0;
        double stop[MMM_MC_STARTS_MAX];
        uint32_t *slab[MMM_MC_STARTS_MAX], sk[MMM_MC_STARTS_MAX], sid[MMM_MC_STARTS_MAX];
        for (uint32_t i = 0; i < ns; i++) {
            /* insertion by decreasing stop (ties: lower start first); start 0 (stop 0) last */
            const double t = mc_start_tau[i] * mean;
            uint32_t q = i;
            while (q > 0 && stop[q - 1] < t) {
                stop[q] = stop[q - 1];
                sid[q] = sid[q - 1];
                q--;
            }
            stop[q] = t;
            sid[q] = i;
        }
        for (uint32_t q = 0; q < ns; q++)
            slab[q] = sid[q] ? job->xlab + job->joff[j + sid[q]] : lab;
        st = mmm_gaec_run_stops(&g, ns, stop, wk->gws, slab, sk);
        if (st != MMM_OK)
            return st;
        for (uint32_t q = 0; q < ns; q++) {
            if (sid[q])
                job->jkc[j + sid[q]] = sk[q];
            else
                kc = sk[q];
        }
        atomic_store(&job->jready[j], 1);
    }
    job->jgms[j] = mc_thread_cpu_ms() - tj0;
    double og = mmm_mc_csr_objective(&g, lab), ofin = og;
    if (s->run_kl && kc < g.n) {
        memcpy(wk->save, lab, (size_t)g.n * sizeof(uint32_t));
        mmm_kl_settings_t ks = {s->kl_outer_max, s->kl_inner_max,  s->kl_patience,
                                s->epsilon,      &job->stop,       kl_threads,
                                start ? s->start_singleton_patience
                                      : s->kl_singleton_patience,
                                NULL};
        if (start && !ks.singleton_patience)
            ks.singleton_patience = s->kl_singleton_patience;
        /* start 0: passes against a single vertex get more patience on large sub-problems */
        if (!start && ks.singleton_patience && s->kl_singleton_scale &&
            g.n / s->kl_singleton_scale > ks.singleton_patience)
            ks.singleton_patience = g.n / s->kl_singleton_scale;
        uint32_t kk = 0;
        mmm_kl_stats_t kst;
        st = mmm_kl_run(&g, &ks, wk->kws, lab, &kk, &kst);
        if (st != MMM_OK)
            return st;
        job->jpairs[j] = (uint32_t)kst.pairs_tried;
        atomic_fetch_add(&job->kl_pairs, (unsigned long long)kst.pairs_tried);
        atomic_fetch_add(&job->kl_moves, (unsigned long long)kst.moves_tried);
        unsigned most = atomic_load(&job->kl_outer_most);
        while (kst.outer_iterations > most &&
               !atomic_compare_exchange_weak(&job->kl_outer_most, &most, kst.outer_iterations)) {
        }
        if (kst.objective_after > og) {
            memcpy(lab, wk->save, (size_t)g.n * sizeof(uint32_t)); /* never worse than GAEC */
        } else {
            kc = kk;
            ofin = kst.objective_after;
        }
    }
    job->jkc[j] = kc;
    job->jobj[j] = ofin;
    job->jms[j] = mc_thread_cpu_ms() - tj0;
    if (start == 0)
        job->obj_g[k] = og;
    job->jdone[j] = 1;
    /* the job that finishes the last start of a large sub-problem perturbs and repairs the best
     * start's labels (mmm_kl_perturb); the input and seed are fixed, so the labels do not
     * depend on which thread gets there */
    if (s->run_kl && s->kl_perturb && g.n >= s->kl_perturb_min_v) {
        const uint32_t j0 = j - start;
        uint32_t ns = 1;
        while (j0 + ns < job->njobs && job->jk[j0 + ns] == k)
            ns++;
        if (atomic_fetch_add(&job->sdone[k], 1u) + 1u == ns && !atomic_load(&job->stop)) {
            const double tp0 = mc_thread_cpu_ms();
            uint32_t best = j0;
            for (uint32_t i = j0 + 1; i < j0 + ns; i++)
                if (job->jobj[i] < job->jobj[best])
                    best = i;
            uint32_t *bl = job->jv[best] ? job->xlab + job->joff[best] : job->loclab + b;
            const uint32_t rounds = (uint32_t)((uint64_t)s->kl_perturb * g.n / 1000u);
            mmm_kl_settings_t ps = {s->kl_outer_max, s->kl_inner_max,
                                    MMM_MC_PERTURB_PATIENCE, s->epsilon, &job->stop, 1,
                                    MMM_MC_PERTURB_SINGLETON_PATIENCE, NULL};
            uint32_t pk = 0;
            mmm_kl_perturb_stats_t pst;
            st = mmm_kl_perturb(&g, &ps, wk->kws, rounds, MMM_MC_PERTURB_MAX_JOIN,
                                0x5EEDull ^ g.n ^ (s->seed * 0x9E3779B97F4A7C15ull), bl, &pk,
                                &pst);
            if (st != MMM_OK)
                return st;
            atomic_fetch_add(&job->kl_moves, (unsigned long long)pst.moves_tried);
            mmm_logf(s->log, s->log_user, MMM_LOG_DEBUG,
                     "multicut: sub-problem of %u vertices: perturbed start %u, %u rounds, %u "
                     "kept, objective %.6f -> %.6f, %.1f CPU ms",
                     g.n, (unsigned)job->jv[best], pst.rounds, pst.accepted,
                     pst.objective_before, pst.objective_after, mc_thread_cpu_ms() - tp0);
            if (pst.objective_after < job->jobj[best]) {
                job->jobj[best] = pst.objective_after;
                job->jkc[best] = pk;
            }
        }
    }
    return MMM_OK;
}

static void mc_work(mc_worker_t *wk)
{
    mc_job_t *job = wk->job;
    for (;;) {
        if (atomic_load(&job->stop))
            break;
        unsigned i = atomic_fetch_add(&job->next, 1u);
        if (i >= job->njobs)
            break;
        i = job->jorder[i];
        uint32_t k = job->jk[i];
        mmm_status_t st = mc_solve_one(wk, i, 1);
        if (st != MMM_OK) {
            int zero = 0;
            atomic_compare_exchange_strong(&job->err, &zero, (int)st);
            atomic_store(&job->stop, 1);
            break;
        }
        atomic_fetch_add(&job->done_h,
                         (unsigned long long)(job->off[job->vbeg[k + 1]] - job->off[job->vbeg[k]]));
        atomic_fetch_add(&job->done, 1u);
    }
}

static void *mc_thread(void *arg)
{
    mc_work((mc_worker_t *)arg);
    return NULL;
}

static uint32_t mc_find_min(uint32_t *p, uint32_t x)
{
    while (p[x] != x) {
        p[x] = p[p[x]];
        x = p[x];
    }
    return x;
}

typedef struct mc_sortkey {
    size_t h;
    uint32_t k;
} mc_sortkey_t;

static int mc_cmp_size_desc(const void *a, const void *b)
{
    const mc_sortkey_t *x = a, *y = b;
    if (x->h != y->h)
        return x->h > y->h ? -1 : 1;
    return x->k < y->k ? -1 : (x->k > y->k);
}

mmm_status_t mmm_mc_solve(uint32_t n_vertices, uint32_t n_edges, const uint32_t *edge_u,
                          const uint32_t *edge_v, const double *cost,
                          const mmm_mc_settings_t *settings, uint32_t *labels,
                          mmm_mc_result_t *res)
{
    mmm_mc_settings_t sdef;
    if (!settings) {
        mmm_mc_settings_default(&sdef);
        settings = &sdef;
    }
    const mmm_mc_settings_t *s = settings;
    if (mmm_mc_settings_check(s) != MMM_OK)
        return MMM_E_INVAL;
    if ((n_vertices && !labels) || (n_edges && (!edge_u || !edge_v || !cost)))
        return MMM_E_INVAL;
    if (n_edges >= (1u << 31))
        return MMM_E_INVAL;
    for (uint32_t e = 0; e < n_edges; e++) {
        if (edge_u[e] >= n_vertices || edge_v[e] >= n_vertices || !isfinite(cost[e])) {
            mmm_logf(s->log, s->log_user, MMM_LOG_ERROR,
                     "multicut: edge %u invalid (vertex id >= %u or cost not finite)", e,
                     n_vertices);
            return MMM_E_INVAL;
        }
    }
    const double t0 = mc_now_ms();
    mmm_mc_result_t r = {0};
    mmm_status_t st = MMM_OK;
    const uint32_t n = n_vertices;
    const size_t nv = n ? n : 1;
    uint32_t *uf = NULL, *cid = NULL, *cnt = NULL, *pos = NULL, *vbeg = NULL, *loclab = NULL;
    uint32_t *order = NULL, *kc = NULL, *nbr = NULL, *lmap = NULL, *lbase = NULL;
    uint32_t *jk = NULL, *jkc = NULL, *xlab = NULL, *jpairs = NULL;
    size_t *off = NULL, *cur = NULL, *joff = NULL;
    double *w = NULL, *obj_g = NULL, *jobj = NULL, *jms = NULL, *jgms = NULL;
    uint8_t *solved = NULL, *jv = NULL, *jdone = NULL;
    atomic_int *jready = NULL;
    atomic_uint *sdone = NULL;
    uint32_t *jorder = NULL;
    mc_sortkey_t *keys = NULL;
    mc_worker_t *wk = NULL;
    uint32_t nthreads = 0;
    mc_job_t job;
    memset(&job, 0, sizeof(job));

    /* 1. components of the positive-edge graph; root = smallest vertex */
    uf = malloc(nv * sizeof(uint32_t));
    cid = malloc(nv * sizeof(uint32_t));
    if (!uf || !cid)
        goto nomem;
    for (uint32_t v = 0; v < n; v++)
        uf[v] = v;
    for (uint32_t e = 0; e < n_edges; e++) {
        if (!(cost[e] > 0.0))
            continue;
        uint32_t a = mc_find_min(uf, edge_u[e]), b = mc_find_min(uf, edge_v[e]);
        if (a < b)
            uf[b] = a;
        else if (b < a)
            uf[a] = b;
    }
    uint32_t ncomp = 0;
    for (uint32_t v = 0; v < n; v++) {
        uint32_t root = mc_find_min(uf, v);
        cid[v] = (root == v) ? ncomp++ : cid[root];
    }
    /* 2. sub-problems = components with >= 2 vertices; positions contiguous per sub-problem */
    cnt = calloc(ncomp ? ncomp : 1, sizeof(uint32_t)); /* size, then sub-problem index */
    pos = malloc(nv * sizeof(uint32_t));
    if (!cnt || !pos)
        goto nomem;
    for (uint32_t v = 0; v < n; v++)
        cnt[cid[v]]++;
    uint32_t nsub = 0;
    for (uint32_t c = 0; c < ncomp; c++)
        if (cnt[c] >= 2)
            nsub++;
    vbeg = malloc(((size_t)nsub + 1) * sizeof(uint32_t));
    if (!vbeg)
        goto nomem;
    {
        uint32_t si = 0, p = 0;
        for (uint32_t c = 0; c < ncomp; c++) {
            if (cnt[c] >= 2) {
                vbeg[si] = p;
                p += cnt[c];
                cnt[c] = si++;
            } else {
                cnt[c] = MC_NIL;
            }
        }
        vbeg[nsub] = p;
    }
    const uint32_t npos = vbeg[nsub];
    /* uf is no longer needed: reuse it as the per-sub-problem fill cursor */
    for (uint32_t i = 0; i < nsub; i++)
        uf[i] = 0;
    for (uint32_t v = 0; v < n; v++) {
        uint32_t si = cnt[cid[v]];
        pos[v] = (si == MC_NIL) ? MC_NIL : vbeg[si] + uf[si]++;
    }
    free(uf);
    uf = NULL;

    /* 3. CSR of the edges inside sub-problems; the rest are cut in every optimum */
    off = calloc((size_t)npos + 1, sizeof(size_t));
    if (!off)
        goto nomem;
    mmm_mc_kahan_t between = {0.0, 0.0};
    for (uint32_t e = 0; e < n_edges; e++) {
        uint32_t a = edge_u[e], b = edge_v[e];
        if (a == b)
            continue;
        if (cid[a] != cid[b]) {
            mmm_mc_kahan_add(&between, cost[e]);
            continue;
        }
        off[pos[a] + 1]++;
        off[pos[b] + 1]++;
    }
    for (uint32_t p = 0; p < npos; p++)
        off[p + 1] += off[p];
    const size_t nh = off[npos];
    cur = malloc(((size_t)npos + 1) * sizeof(size_t));
    nbr = malloc((nh ? nh : 1) * sizeof(uint32_t));
    w = malloc((nh ? nh : 1) * sizeof(double));
    if (!cur || !nbr || !w)
        goto nomem;
    memcpy(cur, off, (size_t)npos * sizeof(size_t));
    for (uint32_t e = 0; e < n_edges; e++) {
        uint32_t a = edge_u[e], b = edge_v[e];
        if (a == b || cid[a] != cid[b])
            continue;
        uint32_t base = vbeg[cnt[cid[a]]];
        uint32_t pa = pos[a], pb = pos[b];
        size_t ja = cur[pa]++, jb = cur[pb]++;
        nbr[ja] = pb - base;
        w[ja] = cost[e];
        nbr[jb] = pa - base;
        w[jb] = cost[e];
    }
    free(cur);
    cur = NULL;

    /* 4. schedule, largest first; workspaces sized for the largest */
    uint32_t vmax = 0;
    size_t hmax = 0;
    order = malloc(((size_t)nsub + 1) * sizeof(uint32_t));
    keys = malloc(((size_t)nsub + 1) * sizeof(mc_sortkey_t));
    kc = malloc(((size_t)nsub + 1) * sizeof(uint32_t));
    obj_g = malloc(((size_t)nsub + 1) * sizeof(double));
    solved = calloc((size_t)nsub + 1, 1);
    loclab = malloc(((size_t)npos + 1) * sizeof(uint32_t));
    if (!order || !keys || !kc || !obj_g || !solved || !loclab)
        goto nomem;
    for (uint32_t k = 0; k < nsub; k++) {
        uint32_t vn = vbeg[k + 1] - vbeg[k];
        size_t hn = off[vbeg[k + 1]] - off[vbeg[k]];
        if (vn > vmax)
            vmax = vn;
        if (hn > hmax)
            hmax = hn;
        keys[k].h = hn + vn;
        keys[k].k = k;
        kc[k] = vn; /* all singletons until solved */
        for (uint32_t p = vbeg[k]; p < vbeg[k + 1]; p++)
            loclab[p] = p - vbeg[k];
    }
    qsort(keys, nsub, sizeof(mc_sortkey_t), mc_cmp_size_desc);
    for (uint32_t k = 0; k < nsub; k++)
        order[k] = keys[k].k;
    free(keys);
    keys = NULL;
    r.subproblems = ncomp;
    r.largest_subproblem = nsub ? vbeg[order[0] + 1] - vbeg[order[0]] : (n ? 1 : 0);

    /* jobs: every start of every sub-problem, in `order` (largest first), starts ascending */
    const uint32_t nstarts = s->starts ? s->starts : 1;
    uint32_t njobs = 0;
    size_t nxlab = 0;
    uint32_t vlargest = 0;
    for (uint32_t i = 0; i < nsub; i++)
        if (vbeg[i + 1] - vbeg[i] > vlargest)
            vlargest = vbeg[i + 1] - vbeg[i];
    /* several starts on sub-problems of >= MMM_MC_STARTS_MIN_V vertices and at least half the
     * largest's (those that set the wall time; the extra starts run beside them) */
    const uint32_t vstarts = vlargest / 2 > MMM_MC_STARTS_MIN_V ? vlargest / 2 : MMM_MC_STARTS_MIN_V;
    for (uint32_t i = 0; i < nsub; i++) {
        const uint32_t vn = vbeg[order[i] + 1] - vbeg[order[i]];
        const uint32_t ns = vn >= vstarts ? nstarts : 1;
        njobs += ns;
        nxlab += (size_t)(ns - 1) * vn;
    }
    jk = malloc(((size_t)njobs + 1) * sizeof(uint32_t));
    jv = malloc((size_t)njobs + 1);
    joff = malloc(((size_t)njobs + 1) * sizeof(size_t));
    jkc = malloc(((size_t)njobs + 1) * sizeof(uint32_t));
    jobj = malloc(((size_t)njobs + 1) * sizeof(double));
    jms = calloc((size_t)njobs + 1, sizeof(double));
    jgms = calloc((size_t)njobs + 1, sizeof(double));
    jpairs = calloc((size_t)njobs + 1, sizeof(uint32_t));
    jdone = calloc((size_t)njobs + 1, 1);
    jready = malloc(((size_t)njobs + 1) * sizeof(atomic_int));
    jorder = malloc(((size_t)njobs + 1) * sizeof(uint32_t));
    xlab = malloc((nxlab + 1) * sizeof(uint32_t));
    sdone = malloc(((size_t)nsub + 1) * sizeof(atomic_uint));
    if (!sdone || !jk || !jv || !joff || !jkc || !jobj || !jms || !jgms || !jpairs || !jdone || !jready ||
        !jorder || !xlab)
        goto nomem;
    {
        uint32_t j = 0;
        size_t xo = 0;
        for (uint32_t i = 0; i < nsub; i++) {
            const uint32_t k = order[i], vn = vbeg[k + 1] - vbeg[k];
            const uint32_t ns = vn >= vstarts ? nstarts : 1;
            for (uint32_t si = 0; si < ns; si++, j++) {
                jk[j] = k;
                jv[j] = (uint8_t)si;
                joff[j] = si ? xo : 0;
                if (si)
                    xo += vn;
            }
        }
    }
    for (uint32_t j = 0; j < njobs; j++)
        atomic_init(&jready[j], 0);
    for (uint32_t k = 0; k < nsub; k++)
        atomic_init(&sdone[k], 0u);
    {
        /* the order the workers take the jobs in: largest sub-problem first; the starts
         * i > 0 of a sub-problem wait for its start 0's GAEC, so (unless kl_team, whose
         * sub-problems go one at a time) they are queued after the next sub-problem's
         * start 0, when that GAEC has had a job's time to finish */
        uint32_t q = 0, pend = MC_NIL; /* first job of the sub-problem whose starts wait */
        for (uint32_t j = 0; j < njobs;) {
            uint32_t j1 = j + 1;
            while (j1 < njobs && jk[j1] == jk[j])
                j1++;
            jorder[q++] = j;
            if (pend != MC_NIL) {
                for (uint32_t i = pend + 1; i < njobs && jk[i] == jk[pend]; i++)
                    jorder[q++] = i;
                pend = MC_NIL;
            }
            if (j1 - j > 1) {
                if (s->kl_team)
                    for (uint32_t i = j + 1; i < j1; i++)
                        jorder[q++] = i;
                else
                    pend = j;
            }
            j = j1;
        }
        if (pend != MC_NIL)
            for (uint32_t i = pend + 1; i < njobs && jk[i] == jk[pend]; i++)
                jorder[q++] = i;
    }
    r.time_decompose_ms = mc_now_ms() - t0;

    const uint32_t team_threads = s->threads ? s->threads : MMM_MC_THREADS_DEFAULT;
    /* giant sub-problems (a quarter or more of all sub-problem edges, >= MC_TEAM_MIN_V
     * vertices) come first in `order`; they are solved one at a time with the KL passes on
     * all threads, the rest one sub-problem per thread. Either way the labels are the same. */
    uint32_t nteam = 0;
    if (s->kl_team && team_threads > 1)
        while (nteam < njobs &&
               vbeg[jk[jorder[nteam]] + 1] - vbeg[jk[jorder[nteam]]] >= MC_TEAM_MIN_V &&
               4 * (off[vbeg[jk[jorder[nteam]] + 1]] - off[vbeg[jk[jorder[nteam]]]]) >= nh)
            nteam++; /* jobs of giant sub-problems */
    nthreads = team_threads;
    if (nthreads > njobs - nteam)
        nthreads = njobs - nteam ? njobs - nteam : 1;
    /* progress counts the half-edges of every job */
    unsigned long long job_h = 0;
    for (uint32_t j = 0; j < njobs; j++)
        job_h += (unsigned long long)(off[vbeg[jk[j] + 1]] - off[vbeg[jk[j]]]);
    wk = calloc(nthreads, sizeof(mc_worker_t));
    if (!wk)
        goto nomem;
    job.off = off;
    job.nbr = nbr;
    job.w = w;
    job.vbeg = vbeg;
    job.jk = jk;
    job.jv = jv;
    job.joff = joff;
    job.njobs = njobs;
    job.loclab = loclab;
    job.xlab = xlab;
    job.jkc = jkc;
    job.jobj = jobj;
    job.jms = jms;
    job.jgms = jgms;
    job.jpairs = jpairs;
    job.obj_g = obj_g;
    job.jdone = jdone;
    job.jready = jready;
    job.sdone = sdone;
    job.jorder = jorder;
    job.s = s;
    atomic_init(&job.next, 0u);
    atomic_init(&job.stop, 0);
    atomic_init(&job.err, 0);
    atomic_init(&job.done_h, 0ull);
    atomic_init(&job.done, 0u);
    atomic_init(&job.kl_pairs, 0ull);
    atomic_init(&job.kl_moves, 0ull);
    atomic_init(&job.kl_outer_most, 0u);
    for (uint32_t t = 0; t < nthreads; t++) {
        wk[t].job = &job;
        wk[t].gws = mmm_gaec_ws_create(vmax, hmax);
        wk[t].kws = (t == 0 && nteam > 0)
                        ? mmm_kl_ws_create_threads(vmax, hmax, team_threads)
                        : mmm_kl_ws_create(vmax, hmax);
        wk[t].save = malloc((vmax ? vmax : 1) * sizeof(uint32_t));
        if (!wk[t].gws || !wk[t].kws || !wk[t].save)
            goto nomem;
    }
    for (uint32_t i = 0; i < nteam && st == MMM_OK; i++) {
        if (atomic_load(&job.stop))
            break;
        const uint32_t jj = jorder[atomic_fetch_add(&job.next, 1u)], k = jk[jj];
        mmm_status_t st1 = mc_solve_one(&wk[0], jj, team_threads);
        if (st1 != MMM_OK) {
            int zero = 0;
            atomic_compare_exchange_strong(&job.err, &zero, (int)st1);
            atomic_store(&job.stop, 1);
            break;
        }
        atomic_fetch_add(&job.done_h, (unsigned long long)(off[vbeg[k + 1]] - off[vbeg[k]]));
        atomic_fetch_add(&job.done, 1u);
        if (s->progress &&
            s->progress(s->progress_user, (double)atomic_load(&job.done_h) / (double)(job_h + 1))) {
            atomic_store(&job.stop, 1);
            r.stopped_early = 1;
        }
    }
    for (uint32_t t = 1; t < nthreads && st == MMM_OK; t++) {
        if (pthread_create(&wk[t].th, NULL, mc_thread, &wk[t]) != 0) {
            mmm_logf(s->log, s->log_user, MMM_LOG_ERROR, "multicut: cannot start a thread");
            atomic_store(&job.stop, 1);
            st = MMM_E_BACKEND;
            break;
        }
        wk[t].started = 1;
    }
    if (st == MMM_OK) {
        if (!s->progress) {
            mc_work(&wk[0]);
        } else {
            /* the calling thread solves and reports progress between sub-problems */
            const double total = (double)(job_h + 1);
            for (;;) {
                if (atomic_load(&job.stop))
                    break;
                unsigned i = atomic_fetch_add(&job.next, 1u);
                if (i >= njobs)
                    break;
                i = jorder[i];
                mmm_status_t st1 = mc_solve_one(&wk[0], i, 1);
                if (st1 != MMM_OK) {
                    int zero = 0;
                    atomic_compare_exchange_strong(&job.err, &zero, (int)st1);
                    atomic_store(&job.stop, 1);
                    break;
                }
                uint32_t k = jk[i];
                atomic_fetch_add(&job.done_h,
                                 (unsigned long long)(off[vbeg[k + 1]] - off[vbeg[k]]));
                atomic_fetch_add(&job.done, 1u);
                if (s->progress(s->progress_user, (double)atomic_load(&job.done_h) / total)) {
                    atomic_store(&job.stop, 1);
                    r.stopped_early = 1;
                }
            }
            while (!atomic_load(&job.stop) && atomic_load(&job.done) < njobs) {
                struct timespec ts = {0, 20 * 1000 * 1000};
                nanosleep(&ts, NULL);
                if (s->progress(s->progress_user, (double)atomic_load(&job.done_h) / total)) {
                    atomic_store(&job.stop, 1);
                    r.stopped_early = 1;
                }
            }
        }
    }
    const double t_jobs = mc_now_ms();
    for (uint32_t t = 1; t < nthreads; t++)
        if (wk[t].started)
            pthread_join(wk[t].th, NULL);
    if (st == MMM_OK && atomic_load(&job.err) != 0) {
        st = (mmm_status_t)atomic_load(&job.err);
        mmm_logf(s->log, s->log_user, MMM_LOG_ERROR, "multicut: sub-problem failed: %s",
                 mmm_status_str(st));
    }
    if (st != MMM_OK)
        goto fail;
    /* per sub-problem the best finished start (ties: the lower start); start 0 first */
    for (uint32_t j = 0; j < njobs;) {
        const uint32_t k = jk[j];
        uint32_t j1 = j + 1;
        while (j1 < njobs && jk[j1] == k)
            j1++;
        solved[k] = jdone[j];
        if (jdone[j]) {
            uint32_t best = j;
            for (uint32_t i = j + 1; i < j1; i++)
                if (jdone[i] && jobj[i] < jobj[best])
                    best = i;
            kc[k] = jkc[best];
            if (j1 - j > 1)
                for (uint32_t i = j; i < j1; i++)
                    mmm_logf(s->log, s->log_user, MMM_LOG_DEBUG,
                             "multicut: sub-problem of %u vertices, start %u: objective %.6f, "
                             "%u KL passes, %.1f CPU ms (GAEC %.1f)%s",
                             vbeg[k + 1] - vbeg[k], (unsigned)jv[i], jobj[i], jpairs[i], jms[i],
                             jgms[i],
                             i == best ? " (kept)" : "");
            if (best != j)
                memcpy(loclab + vbeg[k], xlab + joff[best],
                       (size_t)(vbeg[k + 1] - vbeg[k]) * sizeof(uint32_t));
        }
        j = j1;
    }
    for (uint32_t t = 0; t < nthreads; t++) {
        mmm_gaec_ws_destroy(wk[t].gws);
        mmm_kl_ws_destroy(wk[t].kws);
        free(wk[t].save);
    }
    free(wk);
    wk = NULL;

    const double t_joined = mc_now_ms();
    /* 5. assemble: labels numbered by smallest vertex id */
    lbase = malloc(((size_t)nsub + 1) * sizeof(uint32_t));
    if (!lbase)
        goto nomem;
    {
        uint32_t acc = 0;
        for (uint32_t k = 0; k < nsub; k++) {
            lbase[k] = acc;
            acc += kc[k];
        }
        lbase[nsub] = acc;
        lmap = malloc(((size_t)acc + 1) * sizeof(uint32_t));
        if (!lmap)
            goto nomem;
        for (uint32_t i = 0; i < acc; i++)
            lmap[i] = MC_NIL;
    }
    mmm_mc_kahan_t og = between;
    for (uint32_t k = 0; k < nsub; k++) {
        if (!solved[k]) {
            mmm_mc_csr_t g = {vbeg[k + 1] - vbeg[k], off + vbeg[k], nbr, w};
            obj_g[k] = mmm_mc_csr_objective(&g, loclab + vbeg[k]);
            r.stopped_early = 1;
        }
        mmm_mc_kahan_add(&og, obj_g[k]);
    }
    uint32_t nl = 0;
    for (uint32_t v = 0; v < n; v++) {
        uint32_t si = cnt[cid[v]];
        if (si == MC_NIL) {
            labels[v] = nl++;
            continue;
        }
        uint32_t key = lbase[si] + loclab[pos[v]];
        if (lmap[key] == MC_NIL)
            lmap[key] = nl++;
        labels[v] = lmap[key];
    }
    free(off);
    free(nbr);
    free(w);
    off = NULL;
    nbr = NULL;
    w = NULL;

    const double t_assembled = mc_now_ms();
    /* 6. validate and score */
    int valid = 0;
    uint32_t comps = 0;
    st = mmm_mc_check(n, n_edges, edge_u, edge_v, labels, &valid, &comps);
    if (st != MMM_OK)
        goto fail;
    if (!valid || comps != nl) {
        mmm_logf(s->log, s->log_user, MMM_LOG_ERROR,
                 "multicut: internal error: labelling is not a valid multicut");
        st = MMM_E_BACKEND;
        goto fail;
    }
    st = mmm_mc_objective(n, n_edges, edge_u, edge_v, cost, labels, &r.objective);
    if (st != MMM_OK)
        goto fail;
    r.objective_gaec = og.sum;
    r.kl_pairs = atomic_load(&job.kl_pairs);
    r.kl_moves = atomic_load(&job.kl_moves);
    r.kl_outer_most = atomic_load(&job.kl_outer_most);
    r.components = nl;
    r.time_ms = mc_now_ms() - t0;
    mmm_logf(s->log, s->log_user, MMM_LOG_DEBUG,
             "multicut: phases (wall ms): decompose and set up %.1f, until the calling thread "
             "ran out of jobs %.1f, until all joined %.1f, assemble %.1f, check and score %.1f",
             r.time_decompose_ms, t_jobs - t0 - r.time_decompose_ms, t_joined - t_jobs,
             t_assembled - t_joined, mc_now_ms() - t_assembled);
    if (r.objective > r.objective_gaec + 1e-9 * (1.0 + fabs(r.objective_gaec)))
        mmm_logf(s->log, s->log_user, MMM_LOG_WARN,
                 "multicut: objective %.6f above GAEC's %.6f (rounding?)", r.objective,
                 r.objective_gaec);
    mmm_logf(s->log, s->log_user, MMM_LOG_INFO,
             "multicut: n=%u m=%u subproblems=%u (largest %u vertices) gaec=%.6f final=%.6f "
             "components=%u threads=%u %.1f ms",
             n, n_edges, r.subproblems, r.largest_subproblem, r.objective_gaec, r.objective,
             r.components, nthreads, r.time_ms);
    if (res)
        *res = r;
    goto done;

nomem:
    mmm_logf(s->log, s->log_user, MMM_LOG_ERROR, "multicut: out of memory");
    st = MMM_E_NOMEM;
fail:
    if (wk) {
        atomic_store(&job.stop, 1);
        for (uint32_t t = 0; t < nthreads; t++) {
            mmm_gaec_ws_destroy(wk[t].gws);
            mmm_kl_ws_destroy(wk[t].kws);
            free(wk[t].save);
        }
        free(wk);
    }
done:
    free(jk);
    free(jv);
    free(joff);
    free(jkc);
    free(jobj);
    free(jms);
    free(jgms);
    free(jpairs);
    free(jdone);
    free(jready);
    free(sdone);
    free(jorder);
    free(xlab);
    free(lmap);
    free(lbase);
    free(loclab);
    free(solved);
    free(obj_g);
    free(kc);
    free(keys);
    free(order);
    free(w);
    free(nbr);
    free(cur);
    free(off);
    free(vbeg);
    free(pos);
    free(cnt);
    free(cid);
    free(uf);
    return st;
}
