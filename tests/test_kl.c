/* test_kl.c - Kernighan-Lin with joins: moves, joins, splits, never worse than its input. */
#include <stdlib.h>
#include <string.h>

#include "mmm_gaec.h"
#include "mmm_kl.h"
#include "mmm_mc.h"
#include "mmm_rng.h"
#include "mmm_test.h"

#define NMAX 16
#define MMAX 120

typedef struct small_csr {
    size_t off[NMAX + 1];
    uint32_t nbr[2 * MMAX];
    double w[2 * MMAX];
    mmm_mc_csr_t g;
} small_csr_t;

static void build_csr(small_csr_t *s, uint32_t n, uint32_t m, const uint32_t *u, const uint32_t *v,
                      const double *c)
{
    memset(s, 0, sizeof(*s));
    for (uint32_t e = 0; e < m; e++) {
        s->off[u[e] + 1]++;
        s->off[v[e] + 1]++;
    }
    for (uint32_t i = 0; i < n; i++)
        s->off[i + 1] += s->off[i];
    size_t cur[NMAX];
    memcpy(cur, s->off, sizeof(cur));
    for (uint32_t e = 0; e < m; e++) {
        s->nbr[cur[u[e]]] = v[e];
        s->w[cur[u[e]]++] = c[e];
        s->nbr[cur[v[e]]] = u[e];
        s->w[cur[v[e]]++] = c[e];
    }
    s->g.n = n;
    s->g.off = s->off;
    s->g.nbr = s->nbr;
    s->g.w = s->w;
}

static const mmm_kl_settings_t k_settings = {0, 0, 0, 1e-9, NULL, 1, 0, NULL};

static int setup(void **state)
{
    *state = mmm_kl_ws_create(NMAX, 2 * MMAX);
    return *state ? 0 : -1;
}

static int teardown(void **state)
{
    mmm_kl_ws_destroy(*state);
    return 0;
}

static void test_kl_joins_attractive_clusters(void **state)
{
    /* before: {0} {1} {2} on a triangle of +1 edges; after: {0,1,2} */
    uint32_t u[3] = {0, 1, 0}, v[3] = {1, 2, 2}, lab[3] = {0, 1, 2}, k = 0;
    double c[3] = {1.0, 1.0, 1.0};
    small_csr_t s;
    build_csr(&s, 3, 3, u, v, c);
    mmm_kl_stats_t st;
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, &st), MMM_OK);
    assert_int_equal(k, 1);
    MMM_ASSERT_NEAR(st.objective_before, 3.0, 1e-12);
    MMM_ASSERT_NEAR(st.objective_after, 0.0, 1e-12);
}

static void test_kl_splits_into_new_cluster(void **state)
{
    /* two +1 triangles {0,1,2} {3,4,5} tied by a -4 edge 2-3, all in one cluster.
     * before: {0..5}; after: {0,1,2} {3,4,5} (objective 0 -> -4) */
    uint32_t u[7] = {0, 1, 0, 3, 4, 3, 2}, v[7] = {1, 2, 2, 4, 5, 5, 3}, k = 0;
    uint32_t lab[6] = {0, 0, 0, 0, 0, 0};
    double c[7] = {1, 1, 1, 1, 1, 1, -4};
    small_csr_t s;
    build_csr(&s, 6, 7, u, v, c);
    mmm_kl_stats_t st;
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, &st), MMM_OK);
    assert_int_equal(k, 2);
    uint32_t want[6] = {0, 0, 0, 1, 1, 1};
    assert_memory_equal(lab, want, sizeof(want));
    MMM_ASSERT_NEAR(st.objective_after, -4.0, 1e-12);
}

static void test_kl_moves_boundary_vertex(void **state)
{
    /* path 0-1-2-3-4: 0-1 +1, 1-2 +0.2, 2-3 +2, 3-4 +1; before {0,1,2} {3,4} (cut 2-3: 2.0);
     * after {0,1} {2,3,4} (cut 1-2: 0.2) */
    uint32_t u[4] = {0, 1, 2, 3}, v[4] = {1, 2, 3, 4}, lab[5] = {0, 0, 0, 1, 1}, k = 0;
    double c[4] = {1.0, 0.2, 2.0, 1.0};
    small_csr_t s;
    build_csr(&s, 5, 4, u, v, c);
    /* an iteration limit of 1 keeps the join (objective 0) out of reach? no: join gains 0.2
     * more than the move, so allow it and check the optimum (all joined, objective 0) */
    mmm_kl_stats_t st;
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, &st), MMM_OK);
    MMM_ASSERT_NEAR(st.objective_after, 0.0, 1e-12);
    /* with 0-1 repulsive the best is {0} {1,2,3,4}: 1 moves over to the big side */
    c[0] = -1.0;
    uint32_t lab2[5] = {0, 0, 0, 1, 1};
    build_csr(&s, 5, 4, u, v, c);
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab2, &k, &st), MMM_OK);
    uint32_t want[5] = {0, 1, 1, 1, 1};
    assert_memory_equal(lab2, want, sizeof(want));
    MMM_ASSERT_NEAR(st.objective_after, -1.0, 1e-12);
}

static void test_kl_never_worse_than_input(void **state)
{
    uint32_t u[MMAX], v[MMAX], lab[NMAX], k = 0;
    double c[MMAX];
    int improved = 0;
    for (uint64_t seed = 1; seed <= 300; seed++) {
        mmm_rng_t r;
        mmm_rng_seed(&r, seed);
        uint32_t n = 3 + mmm_rng_below(&r, NMAX - 2), m = 0;
        for (uint32_t i = 0; i < n; i++)
            for (uint32_t j = i + 1; j < n; j++)
                if (m < MMAX && mmm_rng_unit(&r) < 0.5) {
                    u[m] = i;
                    v[m] = j;
                    c[m++] = mmm_rng_unit(&r) < 0.4 ? mmm_rng_unit(&r) : -mmm_rng_unit(&r);
                }
        for (uint32_t i = 0; i < n; i++)
            lab[i] = mmm_rng_below(&r, n); /* arbitrary, possibly disconnected classes */
        small_csr_t s;
        build_csr(&s, n, m, u, v, c);
        double before = mmm_mc_csr_objective(&s.g, lab);
        mmm_kl_stats_t st;
        assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, &st), MMM_OK);
        double after = mmm_mc_csr_objective(&s.g, lab);
        MMM_ASSERT_NEAR(after, st.objective_after, 1e-12);
        assert_true(after <= before + 1e-12);
        improved += after < before - 1e-9;
        int valid = 0;
        uint32_t comps = 0;
        assert_int_equal(mmm_mc_check(n, m, u, v, lab, &valid, &comps), MMM_OK);
        assert_int_equal(valid, 1);
        assert_int_equal(comps, k);
    }
    assert_true(improved > 100);
}

static void test_kl_improves_on_gaec_sometimes_never_worse(void **state)
{
    mmm_gaec_ws_t *gws = mmm_gaec_ws_create(NMAX, 2 * MMAX);
    assert_non_null(gws);
    uint32_t u[MMAX], v[MMAX], lab[NMAX], k = 0;
    double c[MMAX];
    int better = 0;
    for (uint64_t seed = 1; seed <= 500; seed++) {
        mmm_rng_t r;
        mmm_rng_seed(&r, 1000 + seed);
        uint32_t n = 6 + mmm_rng_below(&r, NMAX - 5), m = 0;
        for (uint32_t i = 0; i < n; i++)
            for (uint32_t j = i + 1; j < n; j++)
                if (m < MMAX && mmm_rng_unit(&r) < 0.6) {
                    u[m] = i;
                    v[m] = j;
                    c[m++] = mmm_rng_normal(&r) + 0.2;
                }
        small_csr_t s;
        build_csr(&s, n, m, u, v, c);
        assert_int_equal(mmm_gaec_run(&s.g, gws, lab, &k), MMM_OK);
        double g = mmm_mc_csr_objective(&s.g, lab);
        mmm_kl_stats_t st;
        assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, &st), MMM_OK);
        MMM_ASSERT_NEAR(st.objective_before, g, 1e-12);
        assert_true(st.objective_after <= g + 1e-12);
        better += st.objective_after < g - 1e-9;
    }
    printf("# KLj improved GAEC on %d of 500 random graphs\n", better);
    assert_true(better > 0);
    mmm_gaec_ws_destroy(gws);
}

static void test_kl_invalid_input_rejected(void **state)
{
    uint32_t u[1] = {0}, v[1] = {1}, lab[2] = {0, 2}, k = 0;
    double c[1] = {1.0};
    small_csr_t s;
    build_csr(&s, 2, 1, u, v, c);
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, NULL), MMM_E_INVAL);
    lab[1] = 1;
    mmm_kl_settings_t bad = k_settings;
    bad.epsilon = -1.0;
    assert_int_equal(mmm_kl_run(&s.g, &bad, *state, lab, &k, NULL), MMM_E_INVAL);
    mmm_kl_ws_t *tiny = mmm_kl_ws_create(1, 2);
    assert_non_null(tiny);
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, tiny, lab, &k, NULL), MMM_E_NOMEM);
    mmm_kl_ws_destroy(tiny);
}

static void test_kl_stop_flag_keeps_input(void **state)
{
    uint32_t u[3] = {0, 1, 0}, v[3] = {1, 2, 2}, lab[3] = {0, 1, 2}, k = 0;
    double c[3] = {1.0, 1.0, 1.0};
    small_csr_t s;
    build_csr(&s, 3, 3, u, v, c);
    atomic_int stop;
    atomic_init(&stop, 1);
    mmm_kl_settings_t ks = k_settings;
    ks.stop = &stop;
    assert_int_equal(mmm_kl_run(&s.g, &ks, *state, lab, &k, NULL), MMM_OK);
    assert_int_equal(k, 3);
}

/* A banded random graph (clusters along the band), n vertices, each joined to up to `deg`
 * of the next 24 vertices; heap CSR. */
typedef struct big_graph {
    uint32_t n, m;
    uint32_t *u, *v;
    double *c;
    size_t *off;
    uint32_t *nbr;
    double *w;
    mmm_mc_csr_t g;
} big_graph_t;

static void big_graph_make(big_graph_t *b, uint32_t n, uint32_t deg, uint64_t seed)
{
    mmm_rng_t r;
    mmm_rng_seed(&r, seed);
    b->n = n;
    b->m = 0;
    b->u = malloc((size_t)n * deg * sizeof(uint32_t));
    b->v = malloc((size_t)n * deg * sizeof(uint32_t));
    b->c = malloc((size_t)n * deg * sizeof(double));
    b->off = calloc((size_t)n + 1, sizeof(size_t));
    assert_non_null(b->u);
    assert_non_null(b->v);
    assert_non_null(b->c);
    assert_non_null(b->off);
    for (uint32_t i = 0; i < n; i++) {
        for (uint32_t k = 0; k < deg; k++) {
            uint32_t j = i + 1 + mmm_rng_below(&r, 24);
            if (j >= n)
                continue;
            b->u[b->m] = i;
            b->v[b->m] = j;
            /* attractive inside blocks of ~40 along the band, mostly repulsive across */
            double mean = (i / 40 == j / 40) ? 0.6 : -0.5;
            b->c[b->m++] = mean + mmm_rng_normal(&r);
        }
    }
    for (uint32_t e = 0; e < b->m; e++) {
        b->off[b->u[e] + 1]++;
        b->off[b->v[e] + 1]++;
    }
    for (uint32_t i = 0; i < n; i++)
        b->off[i + 1] += b->off[i];
    b->nbr = malloc(2 * (size_t)b->m * sizeof(uint32_t));
    b->w = malloc(2 * (size_t)b->m * sizeof(double));
    size_t *cur = malloc((size_t)n * sizeof(size_t));
    assert_non_null(b->nbr);
    assert_non_null(b->w);
    assert_non_null(cur);
    memcpy(cur, b->off, (size_t)n * sizeof(size_t));
    for (uint32_t e = 0; e < b->m; e++) {
        b->nbr[cur[b->u[e]]] = b->v[e];
        b->w[cur[b->u[e]]++] = b->c[e];
        b->nbr[cur[b->v[e]]] = b->u[e];
        b->w[cur[b->v[e]]++] = b->c[e];
    }
    free(cur);
    b->g.n = n;
    b->g.off = b->off;
    b->g.nbr = b->nbr;
    b->g.w = b->w;
}

static void big_graph_free(big_graph_t *b)
{
    free(b->u);
    free(b->v);
    free(b->c);
    free(b->off);
    free(b->nbr);
    free(b->w);
}

/* Passes on several threads: the same labels, clusters and figures as on one thread. */
static void test_kl_threads_do_not_change_the_result(void **state)
{
    (void)state;
    const uint32_t n = 3000;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        big_graph_t b;
        big_graph_make(&b, n, 6, 77 + seed);
        mmm_gaec_ws_t *gws = mmm_gaec_ws_create(n, 2 * (size_t)b.m);
        mmm_kl_ws_t *kws = mmm_kl_ws_create_threads(n, 2 * (size_t)b.m, 4);
        assert_non_null(gws);
        assert_non_null(kws);
        uint32_t *lab0 = malloc(n * sizeof(uint32_t)), *lab = malloc(n * sizeof(uint32_t));
        uint32_t *ref = malloc(n * sizeof(uint32_t));
        assert_non_null(lab0);
        assert_non_null(lab);
        assert_non_null(ref);
        uint32_t k = 0, kref = 0;
        assert_int_equal(mmm_gaec_run(&b.g, gws, lab0, &k), MMM_OK);
        mmm_kl_stats_t sref, st;
        for (uint32_t t = 1; t <= 4; t++) {
            mmm_kl_settings_t ks = k_settings;
            ks.threads = t;
            memcpy(lab, lab0, n * sizeof(uint32_t));
            assert_int_equal(mmm_kl_run(&b.g, &ks, kws, lab, &k, &st), MMM_OK);
            if (t == 1) {
                memcpy(ref, lab, n * sizeof(uint32_t));
                kref = k;
                sref = st;
                assert_true(st.objective_after < st.objective_before - 1e-6);
                assert_true(st.moves_applied + st.joins_applied > 0);
                int valid = 0;
                uint32_t comps = 0;
                assert_int_equal(mmm_mc_check(n, b.m, b.u, b.v, lab, &valid, &comps), MMM_OK);
                assert_int_equal(valid, 1);
                assert_int_equal(comps, k);
                MMM_ASSERT_NEAR(mmm_mc_csr_objective(&b.g, lab), st.objective_after, 1e-9);
                continue;
            }
            assert_memory_equal(lab, ref, n * sizeof(uint32_t));
            assert_int_equal(k, kref);
            assert_true(st.objective_after == sref.objective_after);
            assert_true(st.pairs_tried == sref.pairs_tried);
            assert_true(st.moves_tried == sref.moves_tried);
            assert_int_equal(st.moves_applied, sref.moves_applied);
            assert_int_equal(st.joins_applied, sref.joins_applied);
            assert_int_equal(st.outer_iterations, sref.outer_iterations);
        }
        printf("# seed %llu: KLj %.6f -> %.6f, %u outer iterations, same on 1-4 threads\n",
               (unsigned long long)seed, sref.objective_before, sref.objective_after,
               sref.outer_iterations);
        /* a workspace made for fewer threads refuses more */
        mmm_kl_ws_t *one = mmm_kl_ws_create(n, 2 * (size_t)b.m);
        assert_non_null(one);
        mmm_kl_settings_t ks = k_settings;
        ks.threads = 2;
        assert_int_equal(mmm_kl_run(&b.g, &ks, one, lab, &k, NULL), MMM_E_INVAL);
        mmm_kl_ws_destroy(one);
        free(lab0);
        free(lab);
        free(ref);
        mmm_kl_ws_destroy(kws);
        mmm_gaec_ws_destroy(gws);
        big_graph_free(&b);
    }
    assert_null(mmm_kl_ws_create_threads(4, 8, 0));
    assert_null(mmm_kl_ws_create_threads(4, 8, MMM_MC_THREADS_MAX + 1));
}

/* Passes against a single vertex cut short (singleton_patience): far fewer tentative moves,
 * still a valid improvement, and still the same result on any thread count. */
static void test_kl_singleton_patience_cuts_work(void **state)
{
    (void)state;
    const uint32_t n = 3000;
    for (uint64_t seed = 1; seed <= 2; seed++) {
        big_graph_t b;
        big_graph_make(&b, n, 6, 177 + seed);
        mmm_gaec_ws_t *gws = mmm_gaec_ws_create(n, 2 * (size_t)b.m);
        mmm_kl_ws_t *kws = mmm_kl_ws_create_threads(n, 2 * (size_t)b.m, 2);
        assert_non_null(gws);
        assert_non_null(kws);
        uint32_t *lab0 = malloc(n * sizeof(uint32_t)), *lab = malloc(n * sizeof(uint32_t));
        uint32_t *ref = malloc(n * sizeof(uint32_t));
        assert_non_null(lab0);
        assert_non_null(lab);
        assert_non_null(ref);
        uint32_t k = 0;
        assert_int_equal(mmm_gaec_run(&b.g, gws, lab0, &k), MMM_OK);
        mmm_kl_stats_t full, cut, cut2;
        mmm_kl_settings_t ks = k_settings;
        memcpy(lab, lab0, n * sizeof(uint32_t));
        assert_int_equal(mmm_kl_run(&b.g, &ks, kws, lab, &k, &full), MMM_OK);
        ks.singleton_patience = 4;
        memcpy(ref, lab0, n * sizeof(uint32_t));
        assert_int_equal(mmm_kl_run(&b.g, &ks, kws, ref, &k, &cut), MMM_OK);
        assert_true(cut.objective_after < cut.objective_before - 1e-6);
        assert_true(cut.moves_tried < full.moves_tried);
        int valid = 0;
        uint32_t comps = 0;
        assert_int_equal(mmm_mc_check(n, b.m, b.u, b.v, ref, &valid, &comps), MMM_OK);
        assert_int_equal(valid, 1);
        assert_int_equal(comps, k);
        MMM_ASSERT_NEAR(mmm_mc_csr_objective(&b.g, ref), cut.objective_after, 1e-9);
        ks.threads = 2;
        memcpy(lab, lab0, n * sizeof(uint32_t));
        assert_int_equal(mmm_kl_run(&b.g, &ks, kws, lab, &k, &cut2), MMM_OK);
        assert_memory_equal(lab, ref, n * sizeof(uint32_t));
        assert_true(cut2.moves_tried == cut.moves_tried);
        /* a patience above every pass length changes nothing */
        ks.threads = 1;
        ks.singleton_patience = n;
        memcpy(lab, lab0, n * sizeof(uint32_t));
        assert_int_equal(mmm_kl_run(&b.g, &ks, kws, lab, &k, &cut2), MMM_OK);
        assert_true(cut2.moves_tried == full.moves_tried);
        assert_true(cut2.objective_after == full.objective_after);
        printf("# seed %llu: full passes %.6f in %llu moves; singleton patience 4: %.6f in %llu\n",
               (unsigned long long)seed, full.objective_after,
               (unsigned long long)full.moves_tried, cut.objective_after,
               (unsigned long long)cut.moves_tried);
        free(lab0);
        free(lab);
        free(ref);
        mmm_kl_ws_destroy(kws);
        mmm_gaec_ws_destroy(gws);
        big_graph_free(&b);
    }
}

/* An 8-vertex instance (found by a random search against brute force) where KLj from GAEC
 * stops at -16: every pass between two clusters, every pass into a new cluster and every join
 * loses. The optimum, -17, is {0,3} {1,2,4,6} {5,7}: reached by mmm_kl_perturb's forced join
 * of {1,2,5} and {4,6} followed by KL re-splitting the union. */
static const uint32_t k_trap_u[14] = {1, 2, 3, 4, 5, 6, 7, 0, 1, 4, 5, 4, 5, 7};
static const uint32_t k_trap_v[14] = {0, 1, 0, 0, 2, 3, 3, 6, 5, 6, 4, 2, 7, 2};
static const double k_trap_c[14] = {-4, 2, 5, -2, 3, -1, -3, -3, -1, 4, -3, 1, 2, -3};

static void test_kl_perturb_escapes_a_kl_optimum(void **state)
{
    small_csr_t s;
    build_csr(&s, 8, 14, k_trap_u, k_trap_v, k_trap_c);
    uint32_t lab[8] = {0, 1, 1, 0, 2, 1, 2, 3}, k = 0; /* KLj's result from GAEC */
    mmm_kl_stats_t st;
    assert_int_equal(mmm_kl_run(&s.g, &k_settings, *state, lab, &k, &st), MMM_OK);
    MMM_ASSERT_NEAR(st.objective_after, -16.0, 1e-12); /* KL alone: stuck */
    assert_int_equal(st.moves_applied + st.joins_applied, 0);
    uint32_t lab0[8];
    memcpy(lab0, lab, sizeof(lab0));
    /* no rounds: the input back */
    mmm_kl_perturb_stats_t ps;
    assert_int_equal(mmm_kl_perturb(&s.g, &k_settings, *state, 0, 0, 1, lab, &k, &ps), MMM_OK);
    assert_memory_equal(lab, lab0, sizeof(lab0));
    MMM_ASSERT_NEAR(ps.objective_after, -16.0, 1e-12);
    /* rounds: the optimum (brute force: -17), the partition {0,3} {1,2,4,6} {5,7} */
    assert_int_equal(mmm_kl_perturb(&s.g, &k_settings, *state, 20, 0, 1, lab, &k, &ps), MMM_OK);
    MMM_ASSERT_NEAR(ps.objective_before, -16.0, 1e-12);
    MMM_ASSERT_NEAR(ps.objective_after, -17.0, 1e-12);
    MMM_ASSERT_NEAR(mmm_mc_csr_objective(&s.g, lab), -17.0, 1e-12);
    assert_true(ps.accepted >= 1);
    assert_int_equal(k, 3);
    assert_int_equal(lab[0], lab[3]);
    assert_int_equal(lab[1], lab[2]);
    assert_int_equal(lab[1], lab[4]);
    assert_int_equal(lab[1], lab[6]);
    assert_int_equal(lab[5], lab[7]);
    assert_int_not_equal(lab[0], lab[1]);
    assert_int_not_equal(lab[1], lab[5]);
    /* a join limit below the needed union (3 + 2 vertices): no escape */
    memcpy(lab, lab0, sizeof(lab0));
    assert_int_equal(mmm_kl_perturb(&s.g, &k_settings, *state, 20, 4, 1, lab, &k, &ps), MMM_OK);
    MMM_ASSERT_NEAR(ps.objective_after, -16.0, 1e-12);
    assert_int_equal(ps.accepted, 0);
}

/* Focus: only the pairs and new-cluster passes of clusters with a focus vertex are examined
 * in the first outer iteration. */
static void test_kl_focus_limits_the_first_iteration(void **state)
{
    /* two +1 triangles {0,1,2} {3,4,5} (joined by a -4 edge), all singletons */
    uint32_t u[7] = {0, 1, 0, 3, 4, 3, 2}, v[7] = {1, 2, 2, 4, 5, 5, 3}, k = 0;
    double c[7] = {1, 1, 1, 1, 1, 1, -4};
    small_csr_t s;
    build_csr(&s, 6, 7, u, v, c);
    uint8_t focus[6] = {0};
    mmm_kl_settings_t ks = k_settings;
    ks.focus = focus;
    uint32_t lab[6] = {0, 1, 2, 3, 4, 5};
    mmm_kl_stats_t st;
    /* no focus vertex: taken as converged, nothing examined */
    assert_int_equal(mmm_kl_run(&s.g, &ks, *state, lab, &k, &st), MMM_OK);
    assert_int_equal(k, 6);
    assert_int_equal(st.pairs_tried, 0);
    /* focus on vertex 4: its triangle joins, the other stays apart */
    focus[4] = 1;
    assert_int_equal(mmm_kl_run(&s.g, &ks, *state, lab, &k, &st), MMM_OK);
    assert_int_equal(k, 4);
    assert_int_equal(lab[3], lab[4]);
    assert_int_equal(lab[4], lab[5]);
    assert_int_not_equal(lab[0], lab[1]);
    MMM_ASSERT_NEAR(st.objective_after, -1.0, 1e-12); /* -4 + 3 inside {0,1,2} still cut */
    MMM_ASSERT_NEAR(st.objective_before, -1.0 + 3.0, 1e-12);
}

/* On a larger graph: never worse than KL's result, deterministic for a seed, and better than
 * KL on some of these graphs. */
static void test_kl_perturb_never_worse_and_deterministic(void **state)
{
    (void)state;
    const uint32_t n = 2000;
    int better = 0;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        big_graph_t b;
        big_graph_make(&b, n, 6, 500 + seed);
        mmm_gaec_ws_t *gws = mmm_gaec_ws_create(n, 2 * (size_t)b.m);
        mmm_kl_ws_t *kws = mmm_kl_ws_create(n, 2 * (size_t)b.m);
        assert_non_null(gws);
        assert_non_null(kws);
        uint32_t *lab = malloc(n * sizeof(uint32_t)), *lab2 = malloc(n * sizeof(uint32_t));
        assert_non_null(lab);
        assert_non_null(lab2);
        uint32_t k = 0, k2 = 0;
        assert_int_equal(mmm_gaec_run(&b.g, gws, lab, &k), MMM_OK);
        mmm_kl_stats_t st;
        assert_int_equal(mmm_kl_run(&b.g, &k_settings, kws, lab, &k, &st), MMM_OK);
        memcpy(lab2, lab, n * sizeof(uint32_t));
        mmm_kl_perturb_stats_t p1, p2;
        assert_int_equal(mmm_kl_perturb(&b.g, &k_settings, kws, 40, 200, 9, lab, &k, &p1),
                         MMM_OK);
        assert_int_equal(mmm_kl_perturb(&b.g, &k_settings, kws, 40, 200, 9, lab2, &k2, &p2),
                         MMM_OK);
        assert_true(p1.objective_after <= st.objective_after);
        MMM_ASSERT_NEAR(p1.objective_before, st.objective_after, 1e-9);
        MMM_ASSERT_NEAR(mmm_mc_csr_objective(&b.g, lab), p1.objective_after, 1e-6);
        assert_int_equal(k, k2);
        assert_memory_equal(lab, lab2, n * sizeof(uint32_t));
        assert_int_equal(p1.rounds, 40);
        better += p1.objective_after < st.objective_after - 1e-9;
        free(lab);
        free(lab2);
        mmm_kl_ws_destroy(kws);
        mmm_gaec_ws_destroy(gws);
        big_graph_free(&b);
    }
    assert_true(better >= 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_kl_joins_attractive_clusters, setup, teardown),
        cmocka_unit_test_setup_teardown(test_kl_splits_into_new_cluster, setup, teardown),
        cmocka_unit_test_setup_teardown(test_kl_moves_boundary_vertex, setup, teardown),
        cmocka_unit_test_setup_teardown(test_kl_never_worse_than_input, setup, teardown),
        cmocka_unit_test_setup_teardown(test_kl_improves_on_gaec_sometimes_never_worse, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_kl_invalid_input_rejected, setup, teardown),
        cmocka_unit_test_setup_teardown(test_kl_stop_flag_keeps_input, setup, teardown),
        cmocka_unit_test(test_kl_threads_do_not_change_the_result),
        cmocka_unit_test(test_kl_singleton_patience_cuts_work),
        cmocka_unit_test_setup_teardown(test_kl_perturb_escapes_a_kl_optimum, setup, teardown),
        cmocka_unit_test_setup_teardown(test_kl_focus_limits_the_first_iteration, setup,
                                        teardown),
        cmocka_unit_test(test_kl_perturb_never_worse_and_deterministic),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
