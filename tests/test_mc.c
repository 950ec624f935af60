/* test_mc.c - multicut problem, loader, objective, validity and the full solver
 * (decomposition + GAEC + KLj), against brute force on tiny graphs and on the shared
 * benchmark instances. */
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mmm_gaec.h"
#include "mmm_mc.h"
#include "mmm_rng.h"
#include "mmm_test.h"

/* ---- helpers ---- */

typedef struct cap_log {
    char last[512];
    int n_error;
} cap_log_t;

static void cap_log_fn(void *user, int level, const char *msg)
{
    cap_log_t *c = user;
    if (level == MMM_LOG_ERROR) {
        c->n_error++;
        snprintf(c->last, sizeof(c->last), "%s", msg);
    }
}

static const char *write_tmp(const char *name, const char *text)
{
    static char path[1024];
    snprintf(path, sizeof(path), "%s/%s", mmm_test_tmp_dir(), name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(text, 1, strlen(text), f), strlen(text));
    assert_int_equal(fclose(f), 0);
    return path;
}

/* Minimum objective over all set partitions of n <= 8 vertices (restricted growth strings). */
static double brute_force_opt(uint32_t n, uint32_t m, const uint32_t *u, const uint32_t *v,
                              const double *c)
{
    uint32_t a[8] = {0}, mx[8] = {0};
    double best = 0.0; /* all in one cluster */
    for (;;) {
        double obj = 0.0;
        for (uint32_t e = 0; e < m; e++)
            if (a[u[e]] != a[v[e]])
                obj += c[e];
        if (obj < best)
            best = obj;
        /* next restricted growth string: a[0] = 0, a[i] <= max(a[0..i-1]) + 1 */
        int i = (int)n - 1;
        while (i > 0 && a[i] == mx[i - 1] + 1)
            i--;
        if (i <= 0)
            break;
        a[i]++;
        mx[i] = a[i] > mx[i - 1] ? a[i] : mx[i - 1];
        for (uint32_t j = (uint32_t)i + 1; j < n; j++) {
            a[j] = 0;
            mx[j] = mx[j - 1];
        }
    }
    return best;
}

/* Labels numbered by smallest vertex: the first occurrence of label k precedes that of k+1. */
static int labels_canonical(uint32_t n, const uint32_t *lab)
{
    uint32_t next = 0;
    for (uint32_t i = 0; i < n; i++) {
        if (lab[i] > next)
            return 0;
        if (lab[i] == next)
            next++;
    }
    return 1;
}

/* ---- settings and input validation ---- */

static void test_mc_settings_invalid_rejected(void **state)
{
    (void)state;
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    assert_int_equal(mmm_mc_settings_check(&s), MMM_OK);
    uint32_t u[1] = {0}, v[1] = {1}, lab[2];
    double c[1] = {1.0};
    s.threads = MMM_MC_THREADS_MAX + 1;
    assert_int_equal(mmm_mc_settings_check(&s), MMM_E_INVAL);
    assert_int_equal(mmm_mc_solve(2, 1, u, v, c, &s, lab, NULL), MMM_E_INVAL);
    mmm_mc_settings_default(&s);
    s.epsilon = -1.0;
    assert_int_equal(mmm_mc_solve(2, 1, u, v, c, &s, lab, NULL), MMM_E_INVAL);
    s.epsilon = NAN;
    assert_int_equal(mmm_mc_solve(2, 1, u, v, c, &s, lab, NULL), MMM_E_INVAL);
    mmm_mc_settings_default(&s);
    s.starts = MMM_MC_STARTS_MAX + 1;
    assert_int_equal(mmm_mc_settings_check(&s), MMM_E_INVAL);
    assert_int_equal(mmm_mc_settings_check(NULL), MMM_E_INVAL);
}

static void test_mc_solve_rejects_bad_input(void **state)
{
    (void)state;
    uint32_t u[2] = {0, 1}, v[2] = {1, 5}, lab[3];
    double c[2] = {1.0, 1.0};
    /* vertex id 5 >= n = 3 */
    assert_int_equal(mmm_mc_solve(3, 2, u, v, c, NULL, lab, NULL), MMM_E_INVAL);
    v[1] = 2;
    c[1] = INFINITY;
    assert_int_equal(mmm_mc_solve(3, 2, u, v, c, NULL, lab, NULL), MMM_E_INVAL);
    c[1] = 1.0;
    assert_int_equal(mmm_mc_solve(3, 2, u, v, c, NULL, NULL, NULL), MMM_E_INVAL);
    assert_int_equal(mmm_mc_solve(3, 2, NULL, v, c, NULL, lab, NULL), MMM_E_INVAL);
    assert_int_equal(mmm_mc_solve(3, 2, u, v, c, NULL, lab, NULL), MMM_OK);
}

static void test_mc_solve_empty_and_edgeless(void **state)
{
    (void)state;
    mmm_mc_result_t r;
    assert_int_equal(mmm_mc_solve(0, 0, NULL, NULL, NULL, NULL, NULL, &r), MMM_OK);
    assert_int_equal(r.components, 0);
    uint32_t lab[4] = {9, 9, 9, 9};
    assert_int_equal(mmm_mc_solve(4, 0, NULL, NULL, NULL, NULL, lab, &r), MMM_OK);
    assert_int_equal(r.components, 4);
    for (uint32_t i = 0; i < 4; i++)
        assert_int_equal(lab[i], i);
    MMM_ASSERT_NEAR(r.objective, 0.0, 0.0);
}

/* ---- objective and validity ---- */

static void test_mc_objective_and_check(void **state)
{
    (void)state;
    /* square 0-1-2-3-0 plus a self-loop on 2 (never cut) */
    uint32_t u[5] = {0, 1, 2, 3, 2}, v[5] = {1, 2, 3, 0, 2};
    double c[5] = {1.0, -2.0, 0.5, -0.25, 7.0};
    uint32_t lab[4] = {0, 0, 1, 1}; /* cut: 1-2 and 3-0 */
    double obj;
    assert_int_equal(mmm_mc_objective(4, 5, u, v, c, lab, &obj), MMM_OK);
    MMM_ASSERT_NEAR(obj, -2.25, 1e-15);
    int valid = 0;
    uint32_t comps = 0;
    assert_int_equal(mmm_mc_check(4, 5, u, v, lab, &valid, &comps), MMM_OK);
    assert_int_equal(valid, 1);
    assert_int_equal(comps, 2);
    /* {0,2} share a label but are joined only through cut edges: invalid */
    uint32_t bad[4] = {0, 1, 0, 1};
    assert_int_equal(mmm_mc_check(4, 5, u, v, bad, &valid, &comps), MMM_OK);
    assert_int_equal(valid, 0);
    /* label out of range */
    uint32_t oor[4] = {0, 0, 4, 1};
    assert_int_equal(mmm_mc_check(4, 5, u, v, oor, &valid, &comps), MMM_E_INVAL);
}

/* ---- loader ---- */

static void test_mc_load_plain_parses_values_exactly(void **state)
{
    (void)state;
    const char *p = write_tmp("ok.txt", "# comment\n3 4\n0 1 0.205256359\n\n1 2 -7.5e-3\r\n"
                                        "2 0 1e-30\n  0   2\t-0.0759491025");
    mmm_mc_problem_t *pr = NULL;
    assert_int_equal(mmm_mc_load_plain(p, NULL, NULL, &pr), MMM_OK);
    assert_int_equal(pr->n_vertices, 3);
    assert_int_equal(pr->n_edges, 4);
    assert_int_equal(pr->edge_u[1], 1);
    assert_int_equal(pr->edge_v[1], 2);
    /* bit-exact against strtod */
    assert_true(pr->cost[0] == strtod("0.205256359", NULL));
    assert_true(pr->cost[1] == strtod("-7.5e-3", NULL));
    assert_true(pr->cost[2] == strtod("1e-30", NULL));
    assert_true(pr->cost[3] == strtod("-0.0759491025", NULL));
    mmm_mc_problem_destroy(pr);
}

static void test_mc_load_plain_reads_gzip(void **state)
{
    (void)state;
    const char *p = write_tmp("g.txt", "2 1\n0 1 0.5\n");
    char gz[1100];
    snprintf(gz, sizeof(gz), "%s.gz", p);
    assert_int_equal(mmm_test_sh("gzip -c '%s' > '%s'", p, gz), 0);
    mmm_mc_problem_t *pr = NULL;
    assert_int_equal(mmm_mc_load_plain(gz, NULL, NULL, &pr), MMM_OK);
    assert_int_equal(pr->n_edges, 1);
    assert_true(pr->cost[0] == 0.5);
    mmm_mc_problem_destroy(pr);
    /* a truncated .gz is an I/O error, not a silent short read */
    char tr[1200];
    snprintf(tr, sizeof(tr), "%s/trunc.txt.gz", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("seq 1 20000 | "
                                 "awk 'BEGIN{print 20001, 20000} {print $1-1, $1, 0.25}' "
                                 "| gzip -c | head -c 2000 > '%s'",
                                 tr),
                     0);
    cap_log_t cl = {{0}, 0};
    mmm_status_t st = mmm_mc_load_plain(tr, cap_log_fn, &cl, &pr);
    assert_true(st == MMM_E_IO || st == MMM_E_DECODE);
    assert_null(pr);
    assert_true(cl.n_error > 0);
}

static void expect_decode_error(const char *name, const char *text, const char *where)
{
    const char *p = write_tmp(name, text);
    cap_log_t cl = {{0}, 0};
    mmm_mc_problem_t *pr = (mmm_mc_problem_t *)1;
    assert_int_equal(mmm_mc_load_plain(p, cap_log_fn, &cl, &pr), MMM_E_DECODE);
    assert_null(pr);
    assert_int_equal(cl.n_error, 1);
    if (!strstr(cl.last, where))
        fail_msg("log message '%s' lacks '%s'", cl.last, where);
}

static void test_mc_load_plain_errors_name_the_line(void **state)
{
    (void)state;
    expect_decode_error("h1.txt", "3\n0 1 1\n", "h1.txt:1: bad header");
    expect_decode_error("h2.txt", "x y\n", "h2.txt:1: bad header");
    expect_decode_error("h3.txt", "# c\n3 2 9\n", "h3.txt:2: bad header");
    expect_decode_error("l1.txt", "3 2\n0 1 0.5\n1 2 abc\n", "l1.txt:3: bad edge line");
    expect_decode_error("l2.txt", "3 2\n0 1 0.5\n1 2\n", "l2.txt:3: bad edge line");
    expect_decode_error("l3.txt", "3 2\n0 1 0.5 7\n", "l3.txt:2: bad edge line");
    expect_decode_error("r1.txt", "3 1\n0 3 0.5\n", "r1.txt:2: vertex id out of range");
    expect_decode_error("f1.txt", "3 1\n0 1 nan\n", "f1.txt:2: cost is not finite");
    expect_decode_error("c1.txt", "3 3\n0 1 1\n1 2 1\n", "header says m = 3");
    expect_decode_error("c2.txt", "3 1\n0 1 1\n1 2 1\n", "c2.txt:3: more edge lines");
    expect_decode_error("e1.txt", "", "no header");
    cap_log_t cl = {{0}, 0};
    mmm_mc_problem_t *pr = NULL;
    assert_int_equal(mmm_mc_load_plain("/nonexistent/x.txt", cap_log_fn, &cl, &pr), MMM_E_IO);
    assert_int_equal(mmm_mc_load_plain(NULL, NULL, NULL, &pr), MMM_E_INVAL);
}

/* ---- solver against brute force ---- */

static void test_mc_solve_matches_brute_force_on_tiny_graphs(void **state)
{
    (void)state;
    enum { SEEDS = 500 };
    uint32_t u[28], v[28], lab[8], glab[8];
    double c[28];
    int optimal = 0, gaec_optimal = 0, total = 0;
    mmm_gaec_ws_t *gws = mmm_gaec_ws_create(8, 56);
    assert_non_null(gws);
    for (int dense = 0; dense < 2; dense++) {
        for (uint64_t seed = 1; seed <= SEEDS; seed++) {
            mmm_rng_t r;
            mmm_rng_seed(&r, seed * 7919u + (uint64_t)dense);
            uint32_t n = 4 + mmm_rng_below(&r, 5); /* 4..8 */
            uint32_t m = 0;
            for (uint32_t i = 0; i < n; i++) {
                for (uint32_t j = i + 1; j < n; j++) {
                    if (!dense && mmm_rng_unit(&r) > 0.45)
                        continue;
                    u[m] = (mmm_rng_unit(&r) < 0.5) ? i : j; /* both orientations */
                    v[m] = (u[m] == i) ? j : i;
                    /* mostly repulsive, like the benchmark's 80/20 split */
                    c[m] = mmm_rng_unit(&r) < 0.4 ? mmm_rng_unit(&r) : -mmm_rng_unit(&r);
                    m++;
                }
            }
            double opt = brute_force_opt(n, m, u, v, c);
            mmm_mc_settings_t s;
            mmm_mc_settings_default(&s);
            s.threads = 1 + (uint32_t)(seed & 1u);
            mmm_mc_result_t res;
            assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, lab, &res), MMM_OK);
            int valid = 0;
            assert_int_equal(mmm_mc_check(n, m, u, v, lab, &valid, NULL), MMM_OK);
            assert_int_equal(valid, 1);
            assert_true(labels_canonical(n, lab));
            double obj;
            assert_int_equal(mmm_mc_objective(n, m, u, v, c, lab, &obj), MMM_OK);
            MMM_ASSERT_NEAR(obj, res.objective, 1e-12);
            assert_true(obj >= opt - 1e-9);                       /* nothing beats brute force */
            assert_true(res.objective <= res.objective_gaec + 1e-12); /* never worse than GAEC */
            /* GAEC alone on the same graph agrees with the solver's GAEC figure */
            s.run_kl = 0;
            mmm_mc_result_t rg;
            assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, glab, &rg), MMM_OK);
            MMM_ASSERT_NEAR(rg.objective, res.objective_gaec, 1e-12);
            total++;
            optimal += obj <= opt + 1e-9;
            gaec_optimal += rg.objective <= opt + 1e-9;
        }
    }
    mmm_gaec_ws_destroy(gws);
    double share = (double)optimal / total;
    printf("# brute force: GAEC+KLj optimal on %d/%d (%.1f %%), GAEC alone on %d/%d (%.1f %%)\n",
           optimal, total, 100.0 * share, gaec_optimal, total, 100.0 * gaec_optimal / total);
    assert_true(share >= 0.95);
    assert_true(optimal >= gaec_optimal);
}

/* ---- progress callback stops early with a valid labelling ---- */

static int stop_now(void *user, double f)
{
    (void)f;
    (*(int *)user)++;
    return 1;
}

static void test_mc_solve_progress_can_stop(void **state)
{
    (void)state;
    /* 40 disjoint triangles with attractive edges: 40 sub-problems */
    enum { T = 40 };
    uint32_t u[3 * T], v[3 * T], lab[3 * T];
    double c[3 * T];
    for (uint32_t t = 0; t < T; t++) {
        for (uint32_t k = 0; k < 3; k++) {
            u[3 * t + k] = 3 * t + k;
            v[3 * t + k] = 3 * t + (k + 1) % 3;
            c[3 * t + k] = 1.0;
        }
    }
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    s.threads = 1;
    int calls = 0;
    s.progress = stop_now;
    s.progress_user = &calls;
    mmm_mc_result_t r;
    assert_int_equal(mmm_mc_solve(3 * T, 3 * T, u, v, c, &s, lab, &r), MMM_OK);
    assert_int_equal(r.stopped_early, 1);
    assert_true(calls >= 1);
    int valid = 0;
    assert_int_equal(mmm_mc_check(3 * T, 3 * T, u, v, lab, &valid, NULL), MMM_OK);
    assert_int_equal(valid, 1);
    assert_true(r.components > T); /* unsolved triangles stay split */
    s.progress = NULL;
    assert_int_equal(mmm_mc_solve(3 * T, 3 * T, u, v, c, &s, lab, &r), MMM_OK);
    assert_int_equal(r.components, T);
    MMM_ASSERT_NEAR(r.objective, 0.0, 0.0);
}

static int count_calls(void *user, double f)
{
    assert_true(f >= 0.0 && f <= 1.0);
    (*(int *)user)++;
    return 0;
}

/* ---- shared benchmark instances ---- */

static const char *instance_path(const char *name)
{
    static char path[1024];
    snprintf(path, sizeof(path), "%s/../shared/multicut/%s", MMM_SOURCE_DIR, name);
    return access(path, R_OK) == 0 ? path : NULL;
}

static double solve_instance_checked(const char *name, double best_reference)
{
    const char *path = instance_path(name);
    if (!path) {
        printf("# %s not found under %s/../shared/multicut: skipped\n", name, MMM_SOURCE_DIR);
        skip();
    }
    mmm_mc_problem_t *p = NULL;
    assert_int_equal(mmm_mc_load_plain(path, NULL, NULL, &p), MMM_OK);
    uint32_t *l1 = malloc(p->n_vertices * sizeof(uint32_t));
    uint32_t *l2 = malloc(p->n_vertices * sizeof(uint32_t));
    assert_non_null(l1);
    assert_non_null(l2);
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    s.threads = 1;
    mmm_mc_result_t r1, r2;
    assert_int_equal(mmm_mc_solve(p->n_vertices, p->n_edges, p->edge_u, p->edge_v, p->cost, &s,
                                  l1, &r1),
                     MMM_OK);
    s.threads = 2;
    assert_int_equal(mmm_mc_solve(p->n_vertices, p->n_edges, p->edge_u, p->edge_v, p->cost, &s,
                                  l2, &r2),
                     MMM_OK);
    /* deterministic whatever the thread count and timing */
    assert_memory_equal(l1, l2, p->n_vertices * sizeof(uint32_t));
    assert_true(r1.objective == r2.objective);
    /* the same with a progress callback (the calling thread reports between sub-problems) */
    int calls = 0;
    s.progress = count_calls;
    s.progress_user = &calls;
    assert_int_equal(mmm_mc_solve(p->n_vertices, p->n_edges, p->edge_u, p->edge_v, p->cost, &s,
                                  l2, &r2),
                     MMM_OK);
    assert_true(calls > 0);
    assert_int_equal(r2.stopped_early, 0);
    assert_memory_equal(l1, l2, p->n_vertices * sizeof(uint32_t));
    int valid = 0;
    uint32_t comps = 0;
    assert_int_equal(mmm_mc_check(p->n_vertices, p->n_edges, p->edge_u, p->edge_v, l1, &valid,
                                  &comps),
                     MMM_OK);
    assert_int_equal(valid, 1);
    assert_int_equal(comps, r1.components);
    assert_true(labels_canonical(p->n_vertices, l1));
    double obj;
    assert_int_equal(mmm_mc_objective(p->n_vertices, p->n_edges, p->edge_u, p->edge_v, p->cost,
                                      l1, &obj),
                     MMM_OK);
    MMM_ASSERT_NEAR(obj, r1.objective, 1e-9);
    assert_true(r1.objective <= r1.objective_gaec);
    printf("# %s: objective %.6f (GAEC %.6f, best reference %.6f), %u components\n", name,
           r1.objective, r1.objective_gaec, best_reference, r1.components);
    assert_true(r1.objective <= best_reference + 1e-6);
    free(l1);
    free(l2);
    mmm_mc_problem_destroy(p);
    return r1.objective;
}

static void test_mc_solve_tracks_1e4_valid_and_deterministic(void **state)
{
    (void)state;
    solve_instance_checked("tracks_1e4.txt.gz", -2325.453085);
}

static void test_mc_solve_tracks_1e5_valid_and_deterministic(void **state)
{
    (void)state;
    double obj = solve_instance_checked("tracks_1e5.txt.gz", -19790.130685);
    /* no regression: the objective of the sequential KLj before its passes ran on threads */
    assert_true(obj <= -19807.370384 + 1e-6);
}

/* One giant positive component (>= 3000 vertices, all the edges, so several starts): its KL
 * passes run on all threads; the labels must not depend on the thread count. */
static void test_mc_solve_giant_component_same_on_any_thread_count(void **state)
{
    (void)state;
    const uint32_t n = 3200, deg = 6;
    uint32_t *u = malloc((size_t)n * deg * sizeof(uint32_t));
    uint32_t *v = malloc((size_t)n * deg * sizeof(uint32_t));
    double *c = malloc((size_t)n * deg * sizeof(double));
    uint32_t *l1 = malloc(n * sizeof(uint32_t)), *l2 = malloc(n * sizeof(uint32_t));
    assert_non_null(u);
    assert_non_null(v);
    assert_non_null(c);
    assert_non_null(l1);
    assert_non_null(l2);
    mmm_rng_t r;
    mmm_rng_seed(&r, 4242);
    uint32_t m = 0;
    for (uint32_t i = 0; i < n; i++)
        for (uint32_t k = 0; k < deg; k++) {
            uint32_t j = i + 1 + mmm_rng_below(&r, 24);
            if (j >= n)
                continue;
            u[m] = i;
            v[m] = j;
            c[m++] = ((i / 40 == j / 40) ? 0.6 : -0.5) + mmm_rng_normal(&r);
        }
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    s.threads = 1;
    s.kl_team = 1;
    mmm_mc_result_t r1, r2;
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l1, &r1), MMM_OK);
    assert_true(r1.largest_subproblem >= MMM_MC_STARTS_MIN_V); /* gets several starts */
    assert_true(r1.objective < r1.objective_gaec - 1e-6);
    for (uint32_t t = 2; t <= 3; t++) {
        s.threads = t;
        assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l2, &r2), MMM_OK);
        assert_memory_equal(l1, l2, n * sizeof(uint32_t));
        assert_true(r1.objective == r2.objective);
        assert_true(r1.kl_moves == r2.kl_moves);
    }
    s.kl_team = 0; /* the giant sub-problem's KL on one thread: the same labels */
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l2, &r2), MMM_OK);
    assert_memory_equal(l1, l2, n * sizeof(uint32_t));
    /* the best of several starts is never worse than the first start alone, and the
     * starts, run as separate jobs, give the same labels on any thread count */
    mmm_mc_result_t r1s, r3s;
    s.starts = 1;
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l2, &r1s), MMM_OK);
    for (uint32_t ns = 2; ns <= 4; ns++) {
        s.starts = ns;
        s.threads = 1;
        assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l1, &r3s), MMM_OK);
        assert_true(r3s.objective <= r1s.objective);
        MMM_ASSERT_NEAR(r3s.objective_gaec, r1s.objective_gaec, 0.0);
        s.threads = 2;
        assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l2, &r2), MMM_OK);
        assert_memory_equal(l1, l2, n * sizeof(uint32_t));
        assert_true(r2.objective == r3s.objective);
        printf("# %u starts: %.6f (first start alone %.6f)\n", ns, r3s.objective,
               r1s.objective);
    }
    s.starts = MMM_MC_STARTS_DEFAULT;
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l1, &r1), MMM_OK);
    int valid = 0;
    assert_int_equal(mmm_mc_check(n, m, u, v, l1, &valid, NULL), MMM_OK);
    assert_int_equal(valid, 1);
    printf("# giant component of %u vertices: GAEC %.6f, KLj %.6f, same on 1-3 threads\n",
           r1.largest_subproblem, r1.objective_gaec, r1.objective);
    free(u);
    free(v);
    free(c);
    free(l1);
    free(l2);
}

/* Edges of a noisy block graph on vertices base..base+n-1 (blocks of 40, neighbours within 24
 * ids), appended at m; returns the new edge count. */
static uint32_t block_graph(uint32_t base, uint32_t n, uint64_t seed, uint32_t *u, uint32_t *v,
                            double *c, uint32_t m)
{
    mmm_rng_t r;
    mmm_rng_seed(&r, seed);
    for (uint32_t i = 0; i < n; i++)
        for (uint32_t k = 0; k < 6; k++) {
            uint32_t j = i + 1 + mmm_rng_below(&r, 24);
            if (j >= n)
                continue;
            u[m] = base + i;
            v[m] = base + j;
            c[m++] = ((i / 40 == j / 40) ? 0.6 : -0.5) + mmm_rng_normal(&r);
        }
    return m;
}

/* The two-block graph of the start and perturb tests: block A (vertices 0..na-1, seed 5) beside
 * block B (na..na+nb-1, seed 77), edges of A first (ma of them), m in all. */
typedef struct two_blocks {
    uint32_t na, nb, n, ma, m;
    uint32_t *u, *v;
    double *c;
} two_blocks_t;

static void two_blocks_make(two_blocks_t *g, uint32_t na, uint32_t nb)
{
    g->na = na;
    g->nb = nb;
    g->n = na + nb;
    g->u = malloc((size_t)g->n * 6 * sizeof(uint32_t));
    g->v = malloc((size_t)g->n * 6 * sizeof(uint32_t));
    g->c = malloc((size_t)g->n * 6 * sizeof(double));
    assert_non_null(g->u);
    assert_non_null(g->v);
    assert_non_null(g->c);
    g->ma = block_graph(0, na, 5, g->u, g->v, g->c, 0);
    g->m = block_graph(na, nb, 77, g->u, g->v, g->c, g->ma);
}

static void two_blocks_free(two_blocks_t *g)
{
    free(g->u);
    free(g->v);
    free(g->c);
}

/* Several starts only on sub-problems of at least half the largest's vertices; start 0's
 * singleton patience max(kl_singleton_patience, n / kl_singleton_scale). */
static void test_mc_starts_and_patience_follow_the_sub_problem_size(void **state)
{
    (void)state;
    two_blocks_t g;
    two_blocks_make(&g, 3200, 6600);
    const uint32_t na = g.na, nb = g.nb, n = g.n, ma = g.ma, m = g.m;
    const uint32_t *u = g.u, *v = g.v;
    const double *c = g.c;
    uint32_t *l1 = malloc(n * sizeof(uint32_t)), *l2 = malloc(n * sizeof(uint32_t));
    assert_non_null(l1);
    assert_non_null(l2);
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    s.threads = 2;
    mmm_mc_result_t r1, r2;
    /* A (3200 vertices, ids first) beside B (6600): A is below half the largest, so it gets
     * one start, and its labels are those of A alone with one start */
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l1, &r1), MMM_OK);
    assert_int_equal(r1.largest_subproblem, nb);
    s.starts = 1;
    assert_int_equal(mmm_mc_solve(na, ma, u, v, c, &s, l2, &r2), MMM_OK);
    assert_memory_equal(l1, l2, na * sizeof(uint32_t));
    /* A alone is the largest: several starts, and on this graph they find a better result (so
     * the labels above are those of one start, not a coincidence) */
    s.starts = MMM_MC_STARTS_DEFAULT;
    mmm_mc_result_t r3;
    assert_int_equal(mmm_mc_solve(na, ma, u, v, c, &s, l1, &r3), MMM_OK);
    assert_true(r3.objective < r2.objective - 1e-6);
    printf("# A alone: one start %.6f, %u starts %.6f\n", r2.objective, s.starts, r3.objective);
    /* patience: n / scale below kl_singleton_patience changes nothing ... */
    s.starts = 1;
    s.kl_singleton_scale = 0;
    assert_int_equal(mmm_mc_solve(na, ma, u, v, c, &s, l1, &r1), MMM_OK);
    const uint64_t moves64 = r1.kl_moves;
    s.kl_singleton_scale = na / 32; /* n / scale = 32 < 64 */
    assert_int_equal(mmm_mc_solve(na, ma, u, v, c, &s, l2, &r2), MMM_OK);
    assert_memory_equal(l1, l2, na * sizeof(uint32_t));
    assert_true(r1.kl_moves == r2.kl_moves);
    /* ... above it, it is the patience: scale 1 = patience n = full-depth passes */
    s.kl_singleton_scale = 1;
    assert_int_equal(mmm_mc_solve(na, ma, u, v, c, &s, l1, &r1), MMM_OK);
    s.kl_singleton_scale = 0;
    s.kl_singleton_patience = na;
    assert_int_equal(mmm_mc_solve(na, ma, u, v, c, &s, l2, &r2), MMM_OK);
    assert_memory_equal(l1, l2, na * sizeof(uint32_t));
    assert_true(r1.kl_moves == r2.kl_moves);
    assert_true(r1.kl_moves > moves64); /* deeper passes than with patience 64 */
    two_blocks_free(&g);
    free(l1);
    free(l2);
}

/* Perturb and repair: only on sub-problems of >= kl_perturb_min_v vertices, never worse, better
 * on this graph, and the same labels on any thread count. */
static void test_mc_perturb_only_on_large_sub_problems(void **state)
{
    (void)state;
    two_blocks_t g;
    two_blocks_make(&g, 3200, 6600);
    const uint32_t na = g.na, n = g.n, m = g.m;
    const uint32_t *u = g.u, *v = g.v;
    const double *c = g.c;
    uint32_t *l0 = malloc(n * sizeof(uint32_t)), *l1 = malloc(n * sizeof(uint32_t));
    uint32_t *l2 = malloc(n * sizeof(uint32_t));
    assert_non_null(l0);
    assert_non_null(l1);
    assert_non_null(l2);
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    assert_int_equal(s.kl_perturb, MMM_MC_PERTURB_DEFAULT);
    assert_int_equal(s.kl_perturb_min_v, MMM_MC_PERTURB_MIN_V_DEFAULT);
    s.threads = 2;
    mmm_mc_result_t r0, r1, r2;
    s.kl_perturb = 0;
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l0, &r0), MMM_OK);
    /* both below the default size: as without */
    s.kl_perturb = MMM_MC_PERTURB_DEFAULT;
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l1, &r1), MMM_OK);
    assert_memory_equal(l0, l1, n * sizeof(uint32_t));
    /* B (6600) perturbed, A (3200) not: A's labels as before, the objective lower */
    s.kl_perturb = 20;
    s.kl_perturb_min_v = 5000;
    assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l1, &r1), MMM_OK);
    assert_true(r1.objective < r0.objective - 1e-6);
    for (uint32_t i = 1; i < na; i++) /* same partition of A */
        assert_int_equal(l1[i] == l1[i - 1], l0[i] == l0[i - 1]);
    int valid = 0;
    assert_int_equal(mmm_mc_check(n, m, u, v, l1, &valid, NULL), MMM_OK);
    assert_int_equal(valid, 1);
    double obj = 0.0;
    assert_int_equal(mmm_mc_objective(n, m, u, v, c, l1, &obj), MMM_OK);
    MMM_ASSERT_NEAR(obj, r1.objective, 1e-9);
    for (uint32_t t = 1; t <= 3; t++) {
        s.threads = t;
        assert_int_equal(mmm_mc_solve(n, m, u, v, c, &s, l2, &r2), MMM_OK);
        assert_memory_equal(l1, l2, n * sizeof(uint32_t));
        assert_true(r2.objective == r1.objective);
    }
    printf("# perturb on the 6600-vertex sub-problem: %.6f -> %.6f, same on 1-3 threads\n",
           r0.objective, r1.objective);
    two_blocks_free(&g);
    free(l0);
    free(l1);
    free(l2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mc_settings_invalid_rejected),
        cmocka_unit_test(test_mc_solve_rejects_bad_input),
        cmocka_unit_test(test_mc_solve_empty_and_edgeless),
        cmocka_unit_test(test_mc_objective_and_check),
        cmocka_unit_test(test_mc_load_plain_parses_values_exactly),
        cmocka_unit_test(test_mc_load_plain_reads_gzip),
        cmocka_unit_test(test_mc_load_plain_errors_name_the_line),
        cmocka_unit_test(test_mc_solve_matches_brute_force_on_tiny_graphs),
        cmocka_unit_test(test_mc_solve_progress_can_stop),
        cmocka_unit_test(test_mc_solve_tracks_1e4_valid_and_deterministic),
        cmocka_unit_test(test_mc_solve_tracks_1e5_valid_and_deterministic),
        cmocka_unit_test(test_mc_solve_giant_component_same_on_any_thread_count),
        cmocka_unit_test(test_mc_starts_and_patience_follow_the_sub_problem_size),
        cmocka_unit_test(test_mc_perturb_only_on_large_sub_problems),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
