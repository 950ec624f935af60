/* test_eval: the evaluation protocol (eval/mmm_eval.h) on fabricated score tables with
 * known Top-X. */
#include "mmm_test.h"

#include <string.h>

#include "mmm_eval.h"

/* Route of 100 m, D_o = 1 m -> 101 hypotheses; 101 map images at s = 0..100; query 101 frames
 * at s = 0..100 (frame-aligned). */
#define NF 101
#define NH 101

typedef struct fx {
    double s[NF];
    double img_s[NF];
    uint8_t has[NF];
    float scores[NF * NH];
    mmm_eval_params_t prm;
    mmm_eval_query_t q;
    mmm_eval_map_t map;
} fx_t;

static void make(fx_t *f)
{
    memset(f, 0, sizeof *f);
    for (int i = 0; i < NF; i++) {
        f->s[i] = i;
        f->img_s[i] = i;
        f->has[i] = 1;
    }
    f->prm = mmm_eval_params_default();
    f->prm.start_every_m = 20; /* starts at 0, 20, 40, 60, 80 (goal 90); 100 has no goal */
    f->prm.run_length_m = 10;
    f->prm.nms_m = 2;
    f->prm.correct_m = 2;
    f->prm.overlap_m = 0.5;
    f->prm.ntopx = 3;
    f->prm.topx[0] = 1;
    f->prm.topx[1] = 2;
    f->prm.topx[2] = 5;
    f->prm.chance_trials = 100;
    f->q = (mmm_eval_query_t){NF, f->s, f->s, NULL};
    f->map = (mmm_eval_map_t){NF, f->img_s, f->has, 100.0, 1.0};
}

/* every frame votes for the position `s + offset` (a perfect classifier at offset 0) */
static void fill_peak(fx_t *f, int offset)
{
    memset(f->scores, 0, sizeof f->scores);
    for (int j = 0; j < NF; j++) {
        int p = j + offset;
        if (p >= 0 && p < NH)
            f->scores[j * NH + p] = 1;
    }
}

static void test_eval_perfect_classifier_scores_all_runs(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    fill_peak(&f, 0);
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
    assert_int_equal(r.runs_total, 5);
    assert_int_equal(r.runs_used, 5);
    for (int x = 0; x < 3; x++)
        MMM_ASSERT_NEAR(r.acc[x], 1.0, 0);
    assert_int_equal(r.runs[1].start_frame, 20);
    assert_int_equal(r.runs[1].goal_frame, 30);
    assert_int_equal(r.runs[1].rank, 1);
    MMM_ASSERT_NEAR(r.runs[1].best_s_m, 30.0, 0);
    /* chance on 101 hypotheses with NMS 2, correct 2: Top-1 about 5/101, well below 1 */
    assert_true(r.chance[0] > 0.01 && r.chance[0] < 0.15);
    assert_true(r.chance[2] > r.chance[0]);
    mmm_eval_result_free(&r);
}

static void test_eval_offset_classifier_misses_then_hits_at_rank(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    /* votes 5 m ahead of the truth: the top hypothesis is wrong (5 > correct 2). Add a weaker
     * vote at the truth: after NMS it is second -> Top-1 0 %, Top-2 100 %. */
    fill_peak(&f, 5);
    for (int j = 0; j < NF; j++)
        f.scores[j * NH + j] += 0.5f;
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
    /* the run starting at 80 has its goal at 90: the +5 peak at 95 still exists */
    MMM_ASSERT_NEAR(r.acc[0], 0.0, 0);
    MMM_ASSERT_NEAR(r.acc[1], 1.0, 0);
    assert_int_equal(r.runs[0].rank, 2);
    mmm_eval_result_free(&r);
}

static void test_eval_leaves_out_unseen_and_segmentless_runs(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    fill_peak(&f, 0);
    /* map images missing over 20..30 (the run 20 -> 30 sees the map < 80 % of the time) */
    for (int i = 20; i <= 29; i++)
        f.img_s[i] = 1000;
    /* no class in the images 40..50: the run 40 -> 50 overlaps the segments 0 % */
    for (int i = 40; i <= 50; i++)
        f.has[i] = 0;
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
    assert_int_equal(r.runs_total, 5);
    assert_int_equal(r.left_out_seen, 1);
    assert_int_equal(r.left_out_segment, 1);
    assert_int_equal(r.runs_used, 3);
    assert_false(r.runs[1].used);
    assert_false(r.runs[2].used);
    MMM_ASSERT_NEAR(r.acc[0], 1.0, 0);
    mmm_eval_result_free(&r);
}

static void test_eval_mixed_table_known_topx(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    fill_peak(&f, 0);
    /* runs 0 and 1 (goals 10, 30) perfect; run 2 (goal 50): a strong vote 5 m ahead that
     * moves with the robot (accumulates at 55) and a weak truth vote (accumulates at 50):
     * rank 2; runs 3, 4 (goals 70, 90): only a fixed far vote at 5 m, which the motion
     * smears over 5..15 m: miss. Top-1 = 2/5, Top-2 = 3/5 */
    for (int j = 40; j <= 100; j++)
        memset(&f.scores[j * NH], 0, NH * sizeof(float));
    for (int j = 40; j <= 50; j++) {
        f.scores[j * NH + j + 5] = 1;
        f.scores[j * NH + j] = 0.5f;
    }
    for (int j = 60; j <= 100; j++)
        f.scores[j * NH + 5] = 1;
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
    MMM_ASSERT_NEAR(r.acc[0], 0.4, 1e-12);
    MMM_ASSERT_NEAR(r.acc[1], 0.6, 1e-12);
    assert_int_equal(r.hits[0], 2);
    mmm_eval_result_free(&r);
}

/* Wilson, z = 1.959964 (z^2 = 3.841459): 5/10: p = 0.5, z^2/n = 0.384146, centre
 * (0.5 + 0.192073) / 1.384146 = 0.5, half width 1.959964 * sqrt(0.025 + 0.0096036) / 1.384146
 * = 0.364593 / 1.384146 = 0.263407 (with z = 1.96 the paper-style figures 0.2366, 0.7634) */
static void test_eval_wilson_matches_hand_computed_half(void **state)
{
    (void)state;
    double lo, hi;
    mmm_eval_wilson(5, 10, MMM_EVAL_WILSON_Z95, &lo, &hi);
    MMM_ASSERT_NEAR(lo, 0.2366, 1e-3);
    MMM_ASSERT_NEAR(hi, 0.7634, 1e-3);
    MMM_ASSERT_NEAR(lo, 0.236593, 1e-5);
    MMM_ASSERT_NEAR(hi, 0.763407, 1e-5);
    /* 2/5 (the mixed table's Top-1): centre 0.4 + 0.384146 -> 0.784146 / 1.768293 = 0.443448,
     * half 1.959964 * sqrt(0.048 + 0.038415) / 1.768293 = 0.325827 */
    mmm_eval_wilson(2, 5, MMM_EVAL_WILSON_Z95, &lo, &hi);
    MMM_ASSERT_NEAR(lo, 0.117621, 1e-5);
    MMM_ASSERT_NEAR(hi, 0.769276, 1e-5);
}

/* 0/10: the lower end is exactly 0, the upper z^2/n / (1 + z^2/n) = 0.384146 / 1.384146;
 * 10/10 mirrors it (upper end exactly 1) */
static void test_eval_wilson_no_hits_starts_at_zero(void **state)
{
    (void)state;
    double lo, hi;
    mmm_eval_wilson(0, 10, MMM_EVAL_WILSON_Z95, &lo, &hi);
    assert_true(lo == 0.0);
    MMM_ASSERT_NEAR(hi, 0.277533, 1e-5);
    mmm_eval_wilson(10, 10, MMM_EVAL_WILSON_Z95, &lo, &hi);
    MMM_ASSERT_NEAR(lo, 1 - 0.277533, 1e-5);
    assert_true(hi == 1.0);
    /* z = 0: the interval shrinks to the point hits / n */
    mmm_eval_wilson(3, 4, 0, &lo, &hi);
    MMM_ASSERT_NEAR(lo, 0.75, 1e-12);
    MMM_ASSERT_NEAR(hi, 0.75, 1e-12);
}

/* n = 0 has no interval: NaN (the program prints n/a); so have hits > n and a bad z */
static void test_eval_wilson_without_trials_is_nan(void **state)
{
    (void)state;
    double lo = 0, hi = 0;
    mmm_eval_wilson(0, 0, MMM_EVAL_WILSON_Z95, &lo, &hi);
    assert_true(isnan(lo) && isnan(hi));
    lo = hi = 0;
    mmm_eval_wilson(3, 2, MMM_EVAL_WILSON_Z95, &lo, &hi);
    assert_true(isnan(lo) && isnan(hi));
    lo = hi = 0;
    mmm_eval_wilson(1, 2, -1, &lo, &hi);
    assert_true(isnan(lo) && isnan(hi));
    lo = hi = 0;
    mmm_eval_wilson(1, 2, NAN, &lo, &hi);
    assert_true(isnan(lo) && isnan(hi));
}

/* ci_lo <= acc <= ci_hi for every X on the fabricated tables above, and the ends are the
 * Wilson interval of (hits, runs_used) */
static void check_interval(const mmm_eval_result_t *r, uint32_t ntopx)
{
    for (uint32_t x = 0; x < ntopx; x++) {
        double lo, hi;
        mmm_eval_wilson(r->hits[x], r->runs_used, MMM_EVAL_WILSON_Z95, &lo, &hi);
        MMM_ASSERT_NEAR(r->ci_lo[x], lo, 0);
        MMM_ASSERT_NEAR(r->ci_hi[x], hi, 0);
        assert_true(r->ci_lo[x] >= 0 && r->ci_lo[x] <= r->acc[x]);
        assert_true(r->acc[x] <= r->ci_hi[x] && r->ci_hi[x] <= 1);
        /* a proper interval: at most 5 runs cannot pin the accuracy down */
        assert_true(r->ci_hi[x] - r->ci_lo[x] > 0.2);
    }
}

static void test_eval_run_fills_interval_around_accuracy(void **state)
{
    (void)state;
    static fx_t f;
    mmm_eval_result_t r;
    for (int table = 0; table < 4; table++) {
        make(&f);
        fill_peak(&f, table == 1 ? 5 : 0);
        if (table == 1) /* offset: Top-1 0 %, Top-2 100 % */
            for (int j = 0; j < NF; j++)
                f.scores[j * NH + j] += 0.5f;
        if (table == 2) { /* two runs left out (see above): 3 used */
            for (int i = 20; i <= 29; i++)
                f.img_s[i] = 1000;
            for (int i = 40; i <= 50; i++)
                f.has[i] = 0;
        }
        if (table == 3) { /* mixed: Top-1 2/5, Top-2 3/5 */
            for (int j = 40; j <= 100; j++)
                memset(&f.scores[j * NH], 0, NH * sizeof(float));
            for (int j = 40; j <= 50; j++) {
                f.scores[j * NH + j + 5] = 1;
                f.scores[j * NH + j] = 0.5f;
            }
            for (int j = 60; j <= 100; j++)
                f.scores[j * NH + 5] = 1;
        }
        assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
        assert_int_equal(r.runs_used, table == 2 ? 3 : 5);
        check_interval(&r, f.prm.ntopx);
        if (table == 3) {
            MMM_ASSERT_NEAR(r.ci_lo[0], 0.117621, 1e-5);
            MMM_ASSERT_NEAR(r.ci_hi[0], 0.769276, 1e-5);
        }
        mmm_eval_result_free(&r);
    }
}

/* every run left out (no image holds a class): n = 0, the interval is NaN, acc 0 */
static void test_eval_run_without_used_runs_has_no_interval(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    fill_peak(&f, 0);
    memset(f.has, 0, sizeof f.has);
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
    assert_int_equal(r.runs_total, 5);
    assert_int_equal(r.left_out_segment, 5);
    assert_int_equal(r.runs_used, 0);
    for (uint32_t x = 0; x < f.prm.ntopx; x++) {
        assert_int_equal(r.hits[x], 0);
        MMM_ASSERT_NEAR(r.acc[x], 0, 0);
        assert_true(isnan(r.ci_lo[x]) && isnan(r.ci_hi[x]));
    }
    mmm_eval_result_free(&r);
}

/* The frames a run spans are exactly those of mmm_eval_run's runs; scores outside them do not
 * change the result (garbage there, same table). */
static void test_eval_frames_needed_are_the_runs_frames(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    fill_peak(&f, 0);
    uint8_t need[NF];
    uint32_t n = mmm_eval_frames_needed(&f.prm, &f.q, need);
    assert_int_equal(n, 5 * 11); /* runs 0-10, 20-30, 40-50, 60-70, 80-90 */
    mmm_eval_result_t r, r2;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_OK);
    uint32_t inside = 0;
    for (uint32_t j = 0; j < NF; j++) {
        int in = 0;
        for (uint32_t k = 0; k < r.runs_total; k++)
            in |= j >= r.runs[k].start_frame && j <= r.runs[k].goal_frame;
        assert_int_equal(need[j], in);
        inside += (uint32_t)in;
        if (!need[j]) /* a wrong answer where no run reads it */
            for (int p = 0; p < NH; p++)
                f.scores[j * NH + p] = (float)((p * 7 + (int)j) % 13);
    }
    assert_int_equal(inside, n);
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r2), MMM_OK);
    for (uint32_t x = 0; x < f.prm.ntopx; x++)
        MMM_ASSERT_NEAR(r2.acc[x], r.acc[x], 0);
    /* overlapping runs (start every 5 m, 10 m long) flag the union once */
    f.prm.start_every_m = 5;
    assert_int_equal(mmm_eval_frames_needed(&f.prm, &f.q, need), 101); /* 0 .. 100: the run from 90 ends at 100 */
    mmm_eval_result_free(&r);
    mmm_eval_result_free(&r2);
}

static void test_eval_parse_topx_ascending_integers(void **state)
{
    (void)state;
    mmm_eval_params_t p = mmm_eval_params_default();
    assert_int_equal(mmm_eval_parse_topx("1,2,5", &p), 1);
    assert_int_equal(p.ntopx, 3);
    assert_int_equal(p.topx[2], 5);
    const char *bad[] = {"", "0", "2,1", "1,1", "1,", ",1", "1,x", "-1", "1.5", " 1"};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        assert_int_equal(mmm_eval_parse_topx(bad[k], &p), 0);
        assert_int_equal(p.ntopx, 3); /* unchanged */
    }
    char many[128] = "1";
    for (int k = 2; k <= MMM_EVAL_MAX_TOPX + 1; k++)
        snprintf(many + strlen(many), sizeof many - strlen(many), ",%d", k);
    assert_int_equal(mmm_eval_parse_topx(many, &p), 0);
}

static void test_eval_rejects_bad_parameters(void **state)
{
    (void)state;
    static fx_t f;
    make(&f);
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH - 1, &r), MMM_E_INVAL);
    f.prm.topx[1] = 1; /* not ascending */
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_E_INVAL);
    make(&f);
    f.prm.start_every_m = 0;
    assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, NH, &r), MMM_E_INVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_eval_perfect_classifier_scores_all_runs),
        cmocka_unit_test(test_eval_offset_classifier_misses_then_hits_at_rank),
        cmocka_unit_test(test_eval_leaves_out_unseen_and_segmentless_runs),
        cmocka_unit_test(test_eval_mixed_table_known_topx),
        cmocka_unit_test(test_eval_rejects_bad_parameters),
        cmocka_unit_test(test_eval_parse_topx_ascending_integers),
        cmocka_unit_test(test_eval_frames_needed_are_the_runs_frames),
        cmocka_unit_test(test_eval_wilson_matches_hand_computed_half),
        cmocka_unit_test(test_eval_wilson_no_hits_starts_at_zero),
        cmocka_unit_test(test_eval_wilson_without_trials_is_nan),
        cmocka_unit_test(test_eval_run_fills_interval_around_accuracy),
        cmocka_unit_test(test_eval_run_without_used_runs_has_no_interval),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
