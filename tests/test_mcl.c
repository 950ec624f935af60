/* test_mcl: topometric MCL (localizer/mmm_mcl.h) on hand-made routes. */
#include "mmm_test.h"

#include <string.h>

#include "mmm_mcl.h"

static _Alignas(64) uint8_t g_mem[1 << 16];

static int setup_10m(void **state)
{
    static mmm_mcl_t m;
    mmm_mcl_config_t c = {9.0, 1.0}; /* D = 9 m, D_o = 1 m: N = 10 hypotheses at 0..9 m */
    assert_true(mmm_mcl_mem_size(&c) <= sizeof g_mem);
    assert_int_equal(mmm_mcl_init(&m, &c, g_mem, sizeof g_mem), MMM_OK);
    *state = &m;
    return 0;
}

static int teardown(void **state)
{
    mmm_mcl_fini(*state);
    return 0;
}

static void test_mcl_rejects_invalid_config(void **state)
{
    (void)state;
    mmm_mcl_t m;
    mmm_mcl_config_t bad[] = {{-1, 1}, {10, 0}, {10, -1}, {NAN, 1}, {10, NAN}, {1e12, 1e-6}};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        assert_int_equal(mmm_mcl_mem_size(&bad[k]), 0);
        assert_int_equal(mmm_mcl_init(&m, &bad[k], g_mem, sizeof g_mem), MMM_E_INVAL);
    }
    mmm_mcl_config_t ok = {9, 1};
    assert_int_equal(mmm_mcl_init(&m, &ok, g_mem, 16), MMM_E_NOMEM); /* block too small */
    assert_int_equal(mmm_mcl_count(&ok), 10);
    mmm_mcl_config_t one = {0, 1};
    assert_int_equal(mmm_mcl_count(&one), 1);
}

static void test_mcl_starts_uniform(void **state)
{
    mmm_mcl_t *m = *state;
    assert_int_equal(mmm_mcl_size(m), 10);
    const double *L = mmm_mcl_likelihood(m);
    for (uint32_t p = 0; p < 10; p++)
        MMM_ASSERT_NEAR(L[p], 0.1, 1e-12);
    MMM_ASSERT_NEAR(mmm_mcl_position_m(m, 7), 7.0, 1e-12);
    assert_int_equal(mmm_mcl_index_of(m, 3.4), 3);
    assert_int_equal(mmm_mcl_index_of(m, 3.6), 4);
    assert_int_equal(mmm_mcl_index_of(m, -5), 0);
    assert_int_equal(mmm_mcl_index_of(m, 50), 9);
}

static void test_mcl_perceive_adds_normalised_delta(void **state)
{
    mmm_mcl_t *m = *state;
    float v[10] = {0, 0, 3, 1, 0, 0, 0, 0, 0, 0};
    double dL[10];
    /* before: L = 0.1 everywhere; dL = v / 4 -> L[2] = 0.85, L[3] = 0.35 */
    assert_int_equal(mmm_mcl_perceive(m, v, dL), MMM_OK);
    double sum = 0;
    for (int p = 0; p < 10; p++)
        sum += dL[p];
    MMM_ASSERT_NEAR(sum, 1.0, 1e-12);
    const double *L = mmm_mcl_likelihood(m);
    MMM_ASSERT_NEAR(L[2], 0.85, 1e-12);
    MMM_ASSERT_NEAR(L[3], 0.35, 1e-12);
    MMM_ASSERT_NEAR(L[0], 0.1, 1e-12);
    /* all-zero scores: uniform dL = 1/N (still sums to 1) */
    float z[10] = {0};
    assert_int_equal(mmm_mcl_perceive(m, z, dL), MMM_OK);
    MMM_ASSERT_NEAR(dL[5], 0.1, 1e-12);
    assert_int_equal(mmm_mcl_stats(m)->flat_perceptions, 1);
    /* NaN / negative are refused, state unchanged */
    double before = L[2];
    v[4] = NAN;
    assert_int_equal(mmm_mcl_perceive(m, v, NULL), MMM_E_INVAL);
    v[4] = -1;
    assert_int_equal(mmm_mcl_perceive(m, v, NULL), MMM_E_INVAL);
    MMM_ASSERT_NEAR(L[2], before, 0);
    assert_int_equal(mmm_mcl_stats(m)->bad_scores, 2);
}

static void test_mcl_motion_shifts_mass(void **state)
{
    mmm_mcl_t *m = *state;
    float v[10] = {0};
    v[2] = 1; /* peak at 2 m */
    assert_int_equal(mmm_mcl_perceive(m, v, NULL), MMM_OK);
    const double *L = mmm_mcl_likelihood(m);
    /* before: peak at 2; move +3 m -> peak at 5, bins 0..2 shifted in at 0 */
    assert_int_equal(mmm_mcl_move(m, 3.0), MMM_OK);
    MMM_ASSERT_NEAR(L[5], 1.1, 1e-12);
    MMM_ASSERT_NEAR(L[0], 0.0, 0);
    MMM_ASSERT_NEAR(L[3], 0.1, 1e-12);
    /* the three bins 7..9 left the route: 0.3 dropped */
    MMM_ASSERT_NEAR(mmm_mcl_stats(m)->mass_dropped, 0.3, 1e-12);
    /* fractional motion is carried: 0.4 + 0.4 = 0.8 -> one bin after the second call */
    assert_int_equal(mmm_mcl_move(m, 0.4), MMM_OK);
    MMM_ASSERT_NEAR(L[5], 1.1, 1e-12);
    assert_int_equal(mmm_mcl_move(m, 0.4), MMM_OK);
    MMM_ASSERT_NEAR(L[6], 1.1, 1e-12);
    /* backwards */
    assert_int_equal(mmm_mcl_move(m, -4.2), MMM_OK);
    MMM_ASSERT_NEAR(L[2], 1.1, 1e-12);
    assert_int_equal(mmm_mcl_move(m, NAN), MMM_E_INVAL);
    MMM_ASSERT_NEAR(L[2], 1.1, 1e-12);
    /* reset returns to uniform */
    mmm_mcl_reset(m);
    for (uint32_t p = 0; p < 10; p++)
        MMM_ASSERT_NEAR(L[p], 0.1, 1e-12);
}

static void test_mcl_ranked_and_nms(void **state)
{
    mmm_mcl_t *m = *state;
    float v[10] = {0, 0, 5, 4, 0, 0, 3, 0, 2, 1};
    assert_int_equal(mmm_mcl_perceive(m, v, NULL), MMM_OK);
    uint32_t idx[10], n = 0;
    double s[10], L[10];
    /* no NMS: 2, 3, 6, 8, 9, then the uniform rest by index 0, 1, 4, 5, 7 */
    assert_int_equal(mmm_mcl_ranked(m, 0, idx, s, L, 10, &n), MMM_OK);
    assert_int_equal(n, 10);
    uint32_t want[10] = {2, 3, 6, 8, 9, 0, 1, 4, 5, 7};
    for (int k = 0; k < 10; k++)
        assert_int_equal(idx[k], want[k]);
    MMM_ASSERT_NEAR(s[1], 3.0, 1e-12);
    assert_true(L[0] > L[1]);
    /* NMS 1 m: 3 is within 1 m of 2 -> dropped; 9 within 1 m of 8 -> dropped;
     * 1 within 1 m of 2 -> dropped; 7 of 6/8 -> dropped; 5 of 6 -> dropped.
     * Left: 2, 6, 8, 0, 4 */
    assert_int_equal(mmm_mcl_ranked(m, 1.0, idx, NULL, NULL, 10, &n), MMM_OK);
    assert_int_equal(n, 5);
    uint32_t want2[5] = {2, 6, 8, 0, 4};
    for (int k = 0; k < 5; k++)
        assert_int_equal(idx[k], want2[k]);
    /* cap limits the output */
    assert_int_equal(mmm_mcl_ranked(m, 1.0, idx, NULL, NULL, 2, &n), MMM_OK);
    assert_int_equal(n, 2);
    assert_int_equal(mmm_mcl_ranked(m, -1, idx, NULL, NULL, 2, &n), MMM_E_INVAL);
}

static void test_mcl_same_input_same_output(void **state)
{
    (void)state;
    static _Alignas(64) uint8_t m1[1 << 14], m2[1 << 14];
    mmm_mcl_t a, b;
    mmm_mcl_config_t c = {50, 1};
    assert_int_equal(mmm_mcl_init(&a, &c, m1, sizeof m1), MMM_OK);
    assert_int_equal(mmm_mcl_init(&b, &c, m2, sizeof m2), MMM_OK);
    float v[51];
    for (int t = 0; t < 20; t++) {
        for (int p = 0; p < 51; p++)
            v[p] = (float)((p * 7 + t * 13) % 11);
        assert_int_equal(mmm_mcl_perceive(&a, v, NULL), MMM_OK);
        assert_int_equal(mmm_mcl_perceive(&b, v, NULL), MMM_OK);
        assert_int_equal(mmm_mcl_move(&a, 0.7), MMM_OK);
        assert_int_equal(mmm_mcl_move(&b, 0.7), MMM_OK);
    }
    assert_memory_equal(mmm_mcl_likelihood(&a), mmm_mcl_likelihood(&b), 51 * sizeof(double));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mcl_rejects_invalid_config),
        cmocka_unit_test_setup_teardown(test_mcl_starts_uniform, setup_10m, teardown),
        cmocka_unit_test_setup_teardown(test_mcl_perceive_adds_normalised_delta, setup_10m, teardown),
        cmocka_unit_test_setup_teardown(test_mcl_motion_shifts_mass, setup_10m, teardown),
        cmocka_unit_test_setup_teardown(test_mcl_ranked_and_nms, setup_10m, teardown),
        cmocka_unit_test(test_mcl_same_input_same_output),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
