/* test_gaec.c - greedy additive edge contraction on small graphs with known results. */
#include <math.h>
#include <string.h>

#include "mmm_gaec.h"
#include "mmm_mc.h"
#include "mmm_test.h"

/* CSR from an edge list (both directions), for n <= 16, m <= 64. */
typedef struct small_csr {
    size_t off[17];
    uint32_t nbr[128];
    double w[128];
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
    size_t cur[16];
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

static int setup(void **state)
{
    *state = mmm_gaec_ws_create(16, 128);
    return *state ? 0 : -1;
}

static int teardown(void **state)
{
    mmm_gaec_ws_destroy(*state);
    return 0;
}

static void test_gaec_contracts_positive_path(void **state)
{
    /* before: 0 -1- 1 -1- 2   3 (isolated)   after: {0,1,2} {3} */
    uint32_t u[2] = {0, 1}, v[2] = {1, 2}, lab[4], k = 0;
    double c[2] = {1.0, 1.0};
    small_csr_t s;
    build_csr(&s, 4, 2, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, *state, lab, &k), MMM_OK);
    assert_int_equal(k, 2);
    assert_int_equal(lab[0], 0);
    assert_int_equal(lab[1], 0);
    assert_int_equal(lab[2], 0);
    assert_int_equal(lab[3], 1);
}

static void test_gaec_sums_costs_between_clusters(void **state)
{
    /* triangle 0-1 (+3), 1-2 (+1), 0-2 (-2): contract 0-1 first (largest); then the cluster
     * {0,1} meets 2 with 1 - 2 = -1 < 0: stop. before: 3 singletons, after: {0,1} {2} */
    uint32_t u[3] = {0, 1, 0}, v[3] = {1, 2, 2}, lab[3], k = 0;
    double c[3] = {3.0, 1.0, -2.0};
    small_csr_t s;
    build_csr(&s, 3, 3, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, *state, lab, &k), MMM_OK);
    assert_int_equal(k, 2);
    assert_int_equal(lab[0], lab[1]);
    assert_true(lab[2] != lab[0]);
    /* with 0-2 at -0.5 the summed edge is +0.5: everything joins */
    c[2] = -0.5;
    build_csr(&s, 3, 3, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, *state, lab, &k), MMM_OK);
    assert_int_equal(k, 1);
}

static void test_gaec_merges_parallel_edges(void **state)
{
    /* parallel edges 0-1: +1 and -3 sum to -2: not contracted */
    uint32_t u[2] = {0, 1}, v[2] = {1, 0}, lab[2], k = 0;
    double c[2] = {1.0, -3.0};
    small_csr_t s;
    build_csr(&s, 2, 2, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, *state, lab, &k), MMM_OK);
    assert_int_equal(k, 2);
}

static void test_gaec_negative_edges_stay_cut(void **state)
{
    uint32_t u[3] = {0, 1, 2}, v[3] = {1, 2, 3}, lab[4], k = 0;
    double c[3] = {-1.0, -0.1, -5.0};
    small_csr_t s;
    build_csr(&s, 4, 3, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, *state, lab, &k), MMM_OK);
    assert_int_equal(k, 4);
    for (uint32_t i = 0; i < 4; i++)
        assert_int_equal(lab[i], i);
}

static void test_gaec_rejects_graph_bigger_than_workspace(void **state)
{
    (void)state;
    mmm_gaec_ws_t *small = mmm_gaec_ws_create(2, 2);
    assert_non_null(small);
    uint32_t u[2] = {0, 1}, v[2] = {1, 2}, lab[3], k = 0;
    double c[2] = {1.0, 1.0};
    small_csr_t s;
    build_csr(&s, 3, 2, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, small, lab, &k), MMM_E_NOMEM);
    assert_int_equal(mmm_gaec_run(NULL, small, lab, &k), MMM_E_INVAL);
    mmm_gaec_ws_destroy(small);
}

static void test_gaec_same_input_same_output(void **state)
{
    /* ties: every edge +1 on a 6-cycle; two runs give the same labels */
    uint32_t u[6] = {0, 1, 2, 3, 4, 5}, v[6] = {1, 2, 3, 4, 5, 0}, a[6], b[6], k1, k2;
    double c[6] = {1, 1, 1, 1, 1, 1};
    small_csr_t s;
    build_csr(&s, 6, 6, u, v, c);
    assert_int_equal(mmm_gaec_run(&s.g, *state, a, &k1), MMM_OK);
    assert_int_equal(mmm_gaec_run(&s.g, *state, b, &k2), MMM_OK);
    assert_int_equal(k1, 1);
    assert_memory_equal(a, b, sizeof(a));
}

static void test_gaec_until_stops_at_the_threshold(void **state)
{
    /* path 0 -3- 1 -2- 2 -0.5- 3 -1- 4: merges in the order 3, 2, 1, 0.5 */
    uint32_t u[4] = {0, 1, 2, 3}, v[4] = {1, 2, 3, 4}, a[5], b[5], k1 = 0, k2 = 0;
    double c[4] = {3.0, 2.0, 0.5, 1.0};
    small_csr_t s;
    build_csr(&s, 5, 4, u, v, c);
    /* 0 = plain GAEC */
    assert_int_equal(mmm_gaec_run(&s.g, *state, a, &k1), MMM_OK);
    assert_int_equal(mmm_gaec_run_until(&s.g, 0.0, *state, b, &k2), MMM_OK);
    assert_int_equal(k1, 1);
    assert_int_equal(k2, 1);
    assert_memory_equal(a, b, sizeof(a));
    /* stop at 0.75: the 0.5 edge stays cut: {0,1,2} {3,4} */
    assert_int_equal(mmm_gaec_run_until(&s.g, 0.75, *state, b, &k2), MMM_OK);
    assert_int_equal(k2, 2);
    assert_int_equal(b[0], 0);
    assert_int_equal(b[1], 0);
    assert_int_equal(b[2], 0);
    assert_int_equal(b[3], 1);
    assert_int_equal(b[4], 1);
    /* an edge exactly at the threshold is not contracted: {0,1,2} {3} {4} */
    assert_int_equal(mmm_gaec_run_until(&s.g, 1.0, *state, b, &k2), MMM_OK);
    assert_int_equal(k2, 3);
    assert_int_equal(b[2], 0);
    assert_int_equal(b[3], 1);
    assert_int_equal(b[4], 2);
    /* above every cost: all singletons */
    assert_int_equal(mmm_gaec_run_until(&s.g, 5.0, *state, b, &k2), MMM_OK);
    assert_int_equal(k2, 5);
    assert_int_equal(mmm_gaec_run_until(&s.g, -1.0, *state, b, &k2), MMM_E_INVAL);
    assert_int_equal(mmm_gaec_run_until(&s.g, NAN, *state, b, &k2), MMM_E_INVAL);
    assert_int_equal(mmm_gaec_run_until(&s.g, INFINITY, *state, b, &k2), MMM_E_INVAL);
}

static void test_gaec_stops_equal_separate_runs(void **state)
{
    /* same path as above; one run with stops 5, 1.0, 0.75, 0.75, 0 gives at each stop the
     * labels of the stopped run alone */
    uint32_t u[4] = {0, 1, 2, 3}, v[4] = {1, 2, 3, 4};
    double c[4] = {3.0, 2.0, 0.5, 1.0};
    small_csr_t s;
    build_csr(&s, 5, 4, u, v, c);
    const double stop[5] = {5.0, 1.0, 0.75, 0.75, 0.0};
    uint32_t lab[5][5], one[5], k[5], k1 = 0;
    uint32_t *lp[5] = {lab[0], lab[1], lab[2], lab[3], lab[4]};
    memset(lab, 0xff, sizeof(lab));
    assert_int_equal(mmm_gaec_run_stops(&s.g, 5, stop, *state, lp, k), MMM_OK);
    const uint32_t want_k[5] = {5, 3, 2, 2, 1};
    for (int i = 0; i < 5; i++) {
        assert_int_equal(mmm_gaec_run_until(&s.g, stop[i], *state, one, &k1), MMM_OK);
        assert_int_equal(k[i], want_k[i]);
        assert_int_equal(k[i], k1);
        assert_memory_equal(lab[i], one, sizeof(one));
    }
    /* thresholds must not increase; each must be >= 0 and finite; labels must be given */
    const double up[2] = {0.5, 1.0}, bad[2] = {1.0, NAN};
    assert_int_equal(mmm_gaec_run_stops(&s.g, 2, up, *state, lp, k), MMM_E_INVAL);
    assert_int_equal(mmm_gaec_run_stops(&s.g, 2, bad, *state, lp, k), MMM_E_INVAL);
    assert_int_equal(mmm_gaec_run_stops(&s.g, 0, stop, *state, lp, k), MMM_E_INVAL);
    uint32_t *nul[2] = {lab[0], NULL};
    assert_int_equal(mmm_gaec_run_stops(&s.g, 2, stop, *state, nul, k), MMM_E_INVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_gaec_contracts_positive_path, setup, teardown),
        cmocka_unit_test_setup_teardown(test_gaec_sums_costs_between_clusters, setup, teardown),
        cmocka_unit_test_setup_teardown(test_gaec_merges_parallel_edges, setup, teardown),
        cmocka_unit_test_setup_teardown(test_gaec_negative_edges_stay_cut, setup, teardown),
        cmocka_unit_test(test_gaec_rejects_graph_bigger_than_workspace),
        cmocka_unit_test_setup_teardown(test_gaec_same_input_same_output, setup, teardown),
        cmocka_unit_test_setup_teardown(test_gaec_until_stops_at_the_threshold, setup, teardown),
        cmocka_unit_test_setup_teardown(test_gaec_stops_equal_separate_runs, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
