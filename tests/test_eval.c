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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
