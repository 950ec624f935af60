/* test_eval: the evaluation protocol (eval/mmm_eval.h) on fabricated score tables with
 * known Top-X. */
#include "mmm_test.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_eval.h"
#include "mmm_mcl.h"
#include "mmm_rng.h"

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

/* ---- streamed protocol against the table-at-once one ------------------------------------ */
/* An irregular traversal: 240 frames whose ground truth advances 0, 0.5, 1 or 3.5 m a frame
 * (stops, and jumps that give two runs one goal), odometry 2 % long; map images every 1 m on
 * a 300 m route except none in [100, 115) (runs there fail the viewpoint filter) and classes
 * only in [150, 180) beyond 140 m (runs in [190, 300) fail the segment filter). */
#define SF 240
#define SR 300.0
#define SH 301 /* floor(SR / 1) + 1 */

typedef struct sx {
    double s_gt[SF], s_odo[SF];
    uint8_t scored[SF];
    double img_s[SH];
    uint8_t has[SH];
    uint32_t nimg;
    float scores[SF * SH];
    mmm_eval_params_t prm;
    mmm_eval_query_t q;
    mmm_eval_map_t map;
} sx_t;

static void make_stream(sx_t *f, uint64_t seed)
{
    memset(f, 0, sizeof *f);
    mmm_rng_t rng;
    mmm_rng_seed(&rng, seed);
    static const double step[5] = {0, 0.5, 1, 1, 3.5};
    for (int j = 0; j < SF; j++) {
        f->s_gt[j] = j ? f->s_gt[j - 1] + step[mmm_rng_below(&rng, 5)] : 0;
        f->s_odo[j] = 1.02 * f->s_gt[j];
        f->scored[j] = j % 17 != 5; /* every 17th frame unscored: no perception update */
        int truth = (int)lround(f->s_gt[j]);
        for (int p = 0; p < SH; p++) { /* noise, and a peak near the truth on most frames */
            float v = (float)mmm_rng_unit(&rng);
            if (abs(p - truth) <= 1 && mmm_rng_below(&rng, 3) != 0)
                v += 4;
            f->scores[j * SH + p] = v;
        }
    }
    assert_true(f->s_gt[SF - 1] < SR);
    for (int i = 0; i < SH; i++) {
        if (i >= 100 && i < 115)
            continue;
        f->img_s[f->nimg] = i;
        f->has[f->nimg] = i < 140 ? i % 3 == 0 : (i >= 150 && i < 180);
        f->nimg++;
    }
    f->prm = mmm_eval_params_default();
    f->prm.start_every_m = 2.5; /* overlapping: about 5 runs active at once */
    f->prm.run_length_m = 10;
    f->prm.nms_m = 2;
    f->prm.correct_m = 2;
    f->prm.overlap_m = 1;
    f->prm.ntopx = 4;
    f->prm.topx[0] = 1;
    f->prm.topx[1] = 2;
    f->prm.topx[2] = 5;
    f->prm.topx[3] = 10;
    f->prm.chance_trials = 20;
    f->prm.seed = seed;
    f->q = (mmm_eval_query_t){SF, f->s_odo, f->s_gt, f->scored};
    f->map = (mmm_eval_map_t){f->nimg, f->img_s, f->has, SR, 1.0};
}

/* The protocol as written before streaming: the runs one after the other, each with the one
 * MCL reset at its start and fed from the full table; overlap filters by brute force. */
static void reference_eval(const sx_t *f, mmm_eval_result_t *out, uint32_t *out_most_active)
{
    const mmm_eval_params_t *prm = &f->prm;
    memset(out, 0, sizeof *out);
    out->runs = calloc(SF, sizeof *out->runs);
    assert_non_null(out->runs);
    mmm_mcl_config_t mc = {SR, 1.0};
    static unsigned char mem[1 << 16];
    assert_true(mmm_mcl_mem_size(&mc) <= sizeof mem);
    mmm_mcl_t mcl;
    assert_int_equal(mmm_mcl_init(&mcl, &mc, mem, sizeof mem), MMM_OK);
    mmm_rng_t rng;
    mmm_rng_seed(&rng, prm->seed);
    double chance[MMM_EVAL_MAX_TOPX] = {0};
    static double rnd[SH];
    static uint32_t order[SH], idx[SH];
    static uint8_t supp[SH];
    int32_t active[SF + 1] = {0};
    uint32_t xmax = prm->topx[prm->ntopx - 1], j0 = 0, last = UINT32_MAX;
    for (uint32_t k = 0;; k++) {
        while (j0 < SF && f->s_gt[j0] < f->s_gt[0] + k * prm->start_every_m - 1e-9)
            j0++;
        if (j0 >= SF)
            break;
        if (j0 == last)
            continue;
        last = j0;
        uint32_t jg = j0;
        while (jg < SF && f->s_gt[jg] - f->s_gt[j0] < prm->run_length_m - 1e-9)
            jg++;
        if (jg >= SF)
            break;
        mmm_eval_run_info_t *ri = &out->runs[out->runs_total++];
        *ri = (mmm_eval_run_info_t){j0, jg, f->s_gt[j0], f->s_gt[jg], 0, 0, 0, -1, 0};
        uint32_t nseen = 0, nseg = 0;
        for (uint32_t j = j0; j <= jg; j++) {
            int seen = 0, seg = 0;
            for (uint32_t i = 0; i < f->nimg; i++)
                if (fabs(f->img_s[i] - f->s_gt[j]) <= prm->overlap_m) {
                    seen = 1;
                    seg |= f->has[i];
                }
            nseen += (uint32_t)seen;
            nseg += (uint32_t)seg;
        }
        ri->seen_share = nseen / (double)(jg - j0 + 1);
        ri->segment_share = nseg / (double)(jg - j0 + 1);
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
        active[j0]++;
        active[jg + 1]--;
        mmm_mcl_reset(&mcl);
        for (uint32_t j = j0; j <= jg; j++) {
            if (j > j0)
                assert_int_equal(mmm_mcl_move(&mcl, f->s_odo[j] - f->s_odo[j - 1]), MMM_OK);
            if (f->scored[j])
                assert_int_equal(mmm_mcl_perceive(&mcl, f->scores + j * SH, NULL), MMM_OK);
        }
        uint32_t n = 0;
        assert_int_equal(mmm_mcl_ranked(&mcl, prm->nms_m, idx, NULL, NULL, xmax, &n), MMM_OK);
        ri->best_s_m = n ? mmm_mcl_position_m(&mcl, idx[0]) : NAN;
        for (uint32_t r = 0; r < n && ri->rank < 0; r++)
            if (fabs((double)idx[r] - ri->goal_s_m) <= prm->correct_m + 1e-9)
                ri->rank = (int32_t)r + 1;
        for (uint32_t x = 0; x < prm->ntopx; x++)
            out->hits[x] += ri->rank > 0 && (uint32_t)ri->rank <= prm->topx[x];
        for (uint32_t t = 0; t < prm->chance_trials; t++) {
            for (uint32_t p = 0; p < SH; p++)
                rnd[p] = mmm_rng_unit(&rng);
            assert_int_equal(mmm_mcl_rank_array(rnd, SH, 1.0, prm->nms_m, order, supp, idx, xmax,
                                                &n), MMM_OK);
            int32_t rk = -1;
            for (uint32_t r = 0; r < n && rk < 0; r++)
                if (fabs((double)idx[r] - ri->goal_s_m) <= prm->correct_m + 1e-9)
                    rk = (int32_t)r + 1;
            for (uint32_t x = 0; x < prm->ntopx; x++)
                chance[x] += rk > 0 && (uint32_t)rk <= prm->topx[x];
        }
    }
    for (uint32_t x = 0; x < prm->ntopx; x++) {
        out->acc[x] = out->runs_used ? (double)out->hits[x] / out->runs_used : 0;
        out->chance[x] = out->runs_used ? chance[x] / ((double)out->runs_used * prm->chance_trials)
                                        : 0;
    }
    int32_t now = 0, most = 0;
    for (uint32_t j = 0; j < SF; j++) {
        now += active[j];
        most = now > most ? now : most;
    }
    *out_most_active = (uint32_t)most;
    mmm_mcl_fini(&mcl);
}

/* every field equal, to the bit (the same arithmetic in the same order per run) */
static void assert_same_result(const mmm_eval_result_t *a, const mmm_eval_result_t *b,
                               uint32_t ntopx)
{
    assert_int_equal(a->runs_total, b->runs_total);
    assert_int_equal(a->runs_used, b->runs_used);
    assert_int_equal(a->left_out_seen, b->left_out_seen);
    assert_int_equal(a->left_out_segment, b->left_out_segment);
    for (uint32_t x = 0; x < ntopx; x++) {
        assert_int_equal(a->hits[x], b->hits[x]);
        assert_memory_equal(&a->acc[x], &b->acc[x], sizeof(double));
        assert_memory_equal(&a->chance[x], &b->chance[x], sizeof(double));
    }
    for (uint32_t k = 0; k < a->runs_total; k++) {
        const mmm_eval_run_info_t *p = &a->runs[k], *q = &b->runs[k];
        assert_int_equal(p->start_frame, q->start_frame);
        assert_int_equal(p->goal_frame, q->goal_frame);
        assert_int_equal(p->used, q->used);
        assert_int_equal(p->rank, q->rank);
        assert_memory_equal(&p->seen_share, &q->seen_share, sizeof(double));
        assert_memory_equal(&p->segment_share, &q->segment_share, sizeof(double));
        if (p->used)
            assert_memory_equal(&p->best_s_m, &q->best_s_m, sizeof(double));
    }
}

/* Overlapping runs, shared goals, unscored frames, both overlap filters: the stream, fed one
 * frame at a time, gives what the runs one after the other over the whole table give, with
 * one MCL per run active at once (not one per frame) */
static void test_eval_stream_matches_runs_one_after_the_other(void **state)
{
    (void)state;
    static sx_t f;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        make_stream(&f, seed);
        mmm_eval_result_t ref, r, rt;
        uint32_t most = 0;
        reference_eval(&f, &ref, &most);
        /* the case covers what it claims */
        assert_true(ref.runs_used >= 20);
        assert_true(ref.left_out_seen >= 1);
        assert_true(ref.left_out_segment >= 1);
        assert_true(most >= 3);
        int shared_goal = 0;
        for (uint32_t k = 1; k < ref.runs_total; k++)
            shared_goal |= ref.runs[k].goal_frame == ref.runs[k - 1].goal_frame;
        assert_true(shared_goal);
        mmm_eval_stream_t *es;
        assert_int_equal(mmm_eval_stream_create(&f.prm, &f.q, &f.map, SH, &es), MMM_OK);
        assert_int_equal(mmm_eval_stream_mcl_slots(es), most);
        for (uint32_t j = 0; j < SF; j++)
            assert_int_equal(mmm_eval_stream_frame(es, f.s_odo[j],
                                                   f.scored[j] ? f.scores + j * SH : NULL),
                             MMM_OK);
        assert_int_equal(mmm_eval_stream_finish(es, &r), MMM_OK);
        /* after the last frame: refused */
        assert_int_equal(mmm_eval_stream_frame(es, 0, NULL), MMM_E_INVAL);
        mmm_eval_stream_destroy(es);
        assert_same_result(&r, &ref, f.prm.ntopx);
        assert_int_equal(mmm_eval_run(&f.prm, &f.q, &f.map, f.scores, SH, &rt), MMM_OK);
        assert_same_result(&rt, &ref, f.prm.ntopx);
        mmm_eval_result_free(&r);
        mmm_eval_result_free(&rt);
        free(ref.runs);
    }
}

/* finish before the last frame, NaN odometry inside a used run: refused, and a failed stream
 * refuses every later call */
static void test_eval_stream_refuses_short_or_broken_input(void **state)
{
    (void)state;
    static sx_t f;
    make_stream(&f, 1);
    mmm_eval_stream_t *es;
    mmm_eval_result_t r;
    assert_int_equal(mmm_eval_stream_create(&f.prm, &f.q, &f.map, SH - 1, &es), MMM_E_INVAL);
    assert_null(es);
    assert_int_equal(mmm_eval_stream_create(&f.prm, &f.q, &f.map, SH, &es), MMM_OK);
    for (uint32_t j = 0; j < SF / 2; j++)
        assert_int_equal(mmm_eval_stream_frame(es, f.s_odo[j], f.scores + j * SH), MMM_OK);
    assert_int_equal(mmm_eval_stream_finish(es, &r), MMM_E_INVAL); /* frames missing */
    assert_int_equal(mmm_eval_stream_frame(es, NAN, NULL), MMM_E_INVAL); /* inside a run */
    assert_int_equal(mmm_eval_stream_frame(es, f.s_odo[SF / 2 + 1], NULL), MMM_E_INVAL);
    mmm_eval_stream_destroy(es);
    mmm_eval_stream_destroy(NULL);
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
        cmocka_unit_test(test_eval_stream_matches_runs_one_after_the_other),
        cmocka_unit_test(test_eval_stream_refuses_short_or_broken_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
