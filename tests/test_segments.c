/* test_segments: class selection, class boxes and map-maintenance figures
 * (offline/mmm_segments.h), and the equal / spectral baselines (offline/mmm_baselines.h). */
#include "mmm_test.h"

#include <string.h>

#include "mmm_baselines.h"
#include "mmm_segments.h"

enum { OBJ_A = 7, OBJ_B = 3, OBJ_C = 9 };

static void add_frame(mmm_bgraph_builder_t *b, uint32_t f, const mmm_msg_frame_box_t *bx, int nb,
                      const mmm_msg_edge_t *e, int ne)
{
    mmm_msg_edges_t m;
    memset(&m, 0, sizeof m);
    m.utime = 1000 + f;
    m.seq = f;
    m.frame_index = f;
    m.width_px = 640;
    m.height_px = 480;
    m.s_m = 2.0 * f;
    m.x_m = 2.0 * f;
    m.pose_valid = 1;
    m.nboxes = nb;
    m.boxes = (mmm_msg_frame_box_t *)bx;
    m.nedges = ne;
    m.edges = (mmm_msg_edge_t *)e;
    assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_OK);
}

/* Four frames. A: tracks 1..5 in frames 0-2 (points span 120 x 100 px: trains).
 * B: tracks 11..14 in frames 1-2 (30 x 15 px). C: tracks 21..26 in frame 3 only.
 * Vertices: traj A 0-4, B 5-8, C 9-14; boxes f0 A 15, f1 A 16 B 17, f2 A 18 B 19, f3 C 20. */
static mmm_bgraph_t *abc_graph(uint32_t *labels)
{
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    for (uint32_t f = 0; f < 4; f++) {
        mmm_msg_frame_box_t bx[2];
        mmm_msg_edge_t e[16];
        memset(bx, 0, sizeof bx);
        int nb = 0, ne = 0;
        if (f <= 2) {
            bx[nb] = (mmm_msg_frame_box_t){nb, 90, 90, 150, 150, 0.9f, 0};
            for (int t = 0; t < 5; t++)
                e[ne++] = (mmm_msg_edge_t){1 + t, nb, 0.9f, 100.0f + 30 * t, 100.0f + 25 * t + 10.0f * f};
            nb++;
        }
        if (f == 1 || f == 2) {
            bx[nb] = (mmm_msg_frame_box_t){nb, 390, 40, 50, 40, 0.9f, 0};
            for (int t = 0; t < 4; t++)
                e[ne++] = (mmm_msg_edge_t){11 + t, nb, 0.9f, 400.0f + 10 * t, 50.0f + 5 * t};
            nb++;
        }
        if (f == 3) {
            bx[nb] = (mmm_msg_frame_box_t){nb, 0, 0, 100, 100, 0.9f, 0};
            for (int t = 0; t < 6; t++)
                e[ne++] = (mmm_msg_edge_t){21 + t, nb, 0.9f, 10.0f + 10 * t, 10.0f};
            nb++;
        }
        add_frame(b, f, bx, nb, e, ne);
    }
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK);
    assert_int_equal(g->n_traj, 15);
    assert_int_equal(g->n_boxes, 6);
    if (labels) {
        for (uint32_t v = 0; v < 5; v++) labels[v] = OBJ_A;
        for (uint32_t v = 5; v < 9; v++) labels[v] = OBJ_B;
        for (uint32_t v = 9; v < 15; v++) labels[v] = OBJ_C;
        labels[15] = labels[16] = labels[18] = OBJ_A;
        labels[17] = labels[19] = OBJ_B;
        labels[20] = OBJ_C;
    }
    return g;
}

static void test_segments_default_thresholds_keep_only_the_landmark(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c); /* 5 trajectories, 2 boxes, 2 images, 100 px */
    mmm_segments_t *s = NULL;
    /* the default R_i budget (0.3 of 4 images: 1) has no room for A's 3 images */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 0);
    mmm_segments_destroy(s);
    c.max_ri = 0.0;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_labels, 3);
    assert_int_equal(s->n_classes, 1); /* B: 4 trajectories; C: 1 image, 1 box */
    assert_int_equal(s->classes[0].label, OBJ_A);
    assert_int_equal(s->classes[0].n_traj, 5);
    assert_int_equal(s->classes[0].n_boxes, 3);
    assert_int_equal(s->classes[0].n_frames, 3);
    assert_int_equal(s->classes[0].n_train, 3);
    assert_int_equal(s->vertex_class[0], 0);
    assert_int_equal(s->vertex_class[5], -1);
    assert_int_equal(s->vertex_class[20], -1);
    /* class box = bbox of the points: x 100..220, y 100+10f..200+10f */
    assert_int_equal(s->n_entries, 3);
    for (uint32_t k = 0; k < 3; k++) {
        assert_int_equal(s->entries[k].frame, k);
        MMM_ASSERT_NEAR(s->entries[k].x_px, 100, 0);
        MMM_ASSERT_NEAR(s->entries[k].y_px, 100 + 10.0 * k, 1e-4);
        MMM_ASSERT_NEAR(s->entries[k].w_px, 120, 1e-4);
        MMM_ASSERT_NEAR(s->entries[k].h_px, 100, 1e-4);
        assert_int_equal(s->entries[k].npts, 5);
        assert_int_equal(s->entries[k].train, 1);
    }
    const mmm_seg_stats_t *st = &s->stats;
    MMM_ASSERT_NEAR(st->r_i, 0.75, 1e-12);
    MMM_ASSERT_NEAR(st->r_p, 3 * 120.0 * 100.0 / (4 * 640.0 * 480.0), 1e-12);
    MMM_ASSERT_NEAR(st->px_mean, 12000, 1e-9);
    MMM_ASSERT_NEAR(st->px_sd, 0, 1e-9);
    MMM_ASSERT_NEAR(st->traj_mean, 5, 0);
    MMM_ASSERT_NEAR(st->r_p_train, st->r_p, 1e-12);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
}

static void test_segments_lower_thresholds_admit_more_classes_in_route_order(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c);
    c.train_only = 0;
    c.max_ri = 0.0;
    c.min_traj = 4; /* before: {A}; after: {A, B} */
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 2);
    assert_int_equal(s->classes[0].label, OBJ_A); /* first image 0 */
    assert_int_equal(s->classes[1].label, OBJ_B); /* first image 1 */
    assert_int_equal(s->classes[1].n_train, 0);   /* 30 x 15 px boxes do not train */
    MMM_ASSERT_NEAR(s->stats.traj_mean, 4.5, 1e-12);
    MMM_ASSERT_NEAR(s->stats.traj_sd, sqrt(0.5), 1e-12);
    MMM_ASSERT_NEAR(s->stats.r_i, 0.75, 1e-12);
    MMM_ASSERT_NEAR(s->stats.r_p, (3 * 12000.0 + 2 * 30 * 15) / (4 * 640.0 * 480.0), 1e-12);
    MMM_ASSERT_NEAR(s->stats.r_p_train, 3 * 12000.0 / (4 * 640.0 * 480.0), 1e-12);
    assert_int_equal(s->stats.n_train, 3);
    /* entries by image then class: (0,A) (1,A) (1,B) (2,A) (2,B) */
    assert_int_equal(s->n_entries, 5);
    assert_int_equal(s->entries[2].frame, 1);
    assert_int_equal(s->entries[2].cls, 1);
    mmm_segments_destroy(s);
    c.min_train = 1; /* B has no training-size box: {A, B} -> {A} */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 1);
    assert_int_equal(s->classes[0].label, OBJ_A);
    mmm_segments_destroy(s);
    c.min_train = 0;
    c.min_traj = 1;
    c.min_boxes = 1;
    c.min_frames = 1; /* now C too */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 3);
    assert_int_equal(s->classes[2].label, OBJ_C);
    MMM_ASSERT_NEAR(s->stats.r_i, 1.0, 1e-12);
    mmm_segments_destroy(s);
    c.min_boxes = 4; /* nothing has 4 boxes */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 0);
    MMM_ASSERT_NEAR(s->stats.r_i, 0.0, 0);
    MMM_ASSERT_NEAR(s->stats.r_p, 0.0, 0);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
}

static void test_segments_overlapping_boxes_count_pixels_once(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    /* A's tracks t = 0..4 lie on a diagonal: class 1 = {0, 2, 4} spans x 100..220,
     * y 100..200 (+10f); class 2 = {1, 3} spans x 130..190, y 125..175: inside class 1. */
    for (uint32_t v = 0; v < 21; v++)
        lab[v] = (v < 5 && v % 2 == 0) ? 1 : (v < 5 ? 2 : 99);
    mmm_seg_config_t c = {.min_traj = 1, .min_boxes = 0, .min_frames = 1, .train_min_box_px = 100};
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 3); /* 1, 2 and the rest (99: B's and C's points) */
    /* per image 0..2: union 120 x 100 (not 12000 + 3000); B adds 30 x 15 in images 1, 2;
     * C's points lie on one row (zero area) */
    MMM_ASSERT_NEAR(s->stats.r_p, (3 * 12000.0 + 2 * 450.0) / (4 * 640.0 * 480.0), 1e-12);
    MMM_ASSERT_NEAR(s->stats.r_i, 1.0, 0);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
}

static void test_segments_train_only_keeps_training_size_presence(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c);
    c.min_traj = c.min_boxes = c.min_frames = 1; /* before: A, B, C all kept */
    c.max_ri = 0.0;
    c.train_only = 1; /* after: B (30 x 15 px) and C (one row of points) hold no image */
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 1);
    assert_int_equal(s->classes[0].label, OBJ_A);
    assert_int_equal(s->classes[0].n_frames, 3);
    assert_int_equal(s->n_entries, 3);
    for (uint32_t k = 0; k < s->n_entries; k++)
        assert_int_equal(s->entries[k].train, 1);
    MMM_ASSERT_NEAR(s->stats.r_i, 0.75, 1e-12);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
}

/* Why a selection is empty: the figures of each stage (issue 17) */
static void test_segments_empty_selection_says_which_stage(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c); /* 5 trajectories, 2 boxes, 2 training-size images */
    mmm_segments_t *s = NULL;
    /* the R_i budget 0.3 allows 1 of the 4 images: A (3 images) passes the thresholds and
     * then does not fit */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 0);
    assert_int_equal(s->stats.n_candidates, 1);
    mmm_segments_destroy(s);
    c.max_ri = 0.0;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 1); /* A, in images 0..2 */
    assert_int_equal(s->stats.first_class_frame, 0);
    assert_int_equal(s->stats.last_class_frame, 2);
    assert_int_equal(s->stats.n_groups, 6);       /* A 3 images, B 2, C 1 */
    assert_int_equal(s->stats.n_groups_train, 3); /* A's 120 x 100 px */
    MMM_ASSERT_NEAR(s->stats.group_side_max_px, 100.0, 1e-3);
    assert_int_equal(s->stats.traj_max, 6);       /* C */
    assert_int_equal(s->stats.fail_traj, 1);      /* B: 4 < 5 */
    assert_int_equal(s->stats.fail_boxes, 1);     /* C: 1 < 2 */
    assert_int_equal(s->stats.fail_frames, 2);    /* B, C: no training-size image */
    mmm_segments_destroy(s);
    c.train_min_box_px = 101; /* after: nothing trains, no class */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 0);
    assert_int_equal(s->stats.n_candidates, 0);
    assert_int_equal(s->stats.n_groups_train, 0);
    assert_int_equal(s->stats.fail_frames, 3);
    assert_int_equal(s->stats.first_class_frame, 0);
    assert_int_equal(s->stats.last_class_frame, 0);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
    /* the training side for the frame size: 100 px from 640 x 480 up, scaled below */
    assert_int_equal(mmm_seg_train_px_for_frame(640, 480), 100);
    assert_int_equal(mmm_seg_train_px_for_frame(960, 540), 100);
    assert_int_equal(mmm_seg_train_px_for_frame(320, 240), 50);
    assert_int_equal(mmm_seg_train_px_for_frame(64, 32), 7);
    assert_int_equal(mmm_seg_train_px_for_frame(1920, 240), 50);
    assert_int_equal(mmm_seg_train_px_for_frame(4, 2), 1);
    assert_int_equal(mmm_seg_train_px_for_frame(0, 480), 100);
}

static void test_segments_ri_budget_keeps_strongest_within_budget(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c);
    c.min_traj = c.min_boxes = c.min_frames = 1;
    c.train_only = 0;
    /* A: 3 images, B: 2 (both shared with A), C: 1; one box per held image each, so the
     * order is C, B, A (fewer images first). */
    mmm_segments_t *s = NULL;
    c.max_ri = 0.5; /* 2 of 4 images: C (1); B would make 3; A would make 4 */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 1);
    assert_int_equal(s->classes[0].label, OBJ_C);
    MMM_ASSERT_NEAR(s->stats.r_i, 0.25, 1e-12);
    /* coverage by stage: A's points reach 120 x 100 px in images 0-2 (training size), the
     * three candidates hold all four images, the budget leaves one */
    MMM_ASSERT_NEAR(s->stats.r_i_trainsize, 0.75, 1e-12);
    assert_int_equal(s->stats.n_candidates, 3);
    MMM_ASSERT_NEAR(s->stats.r_i_candidates, 1.0, 1e-12);
    mmm_segments_destroy(s);
    c.max_ri = 0.75; /* 3 images: C, then B (3); A adds image 0 -> 4: skipped */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 2);
    assert_int_equal(s->classes[0].label, OBJ_B); /* route order: B starts in image 1 */
    assert_int_equal(s->classes[1].label, OBJ_C);
    MMM_ASSERT_NEAR(s->stats.r_i, 0.75, 1e-12);
    assert_int_equal(s->vertex_class[0], -1); /* A's trajectories: unimportant portion */
    mmm_segments_destroy(s);
    c.max_ri = 1.0; /* everything fits */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 3);
    mmm_segments_destroy(s);
    c.max_ri = 1.5;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_E_INVAL);
    mmm_bgraph_destroy(g);
}

/* spread_frames: the budget first serves every stretch of N images with its strongest class.
 * Budget 2 of 4 images: strongest-first keeps only C (image 3), leaving images 0-2 without a
 * class; with stretches of 2 images, stretch 0-1 takes B (images 1, 2) and the budget is
 * then spent, so C no longer fits. */
static void test_segments_spread_serves_each_stretch_first(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c);
    c.min_traj = c.min_boxes = c.min_frames = 1;
    c.train_only = 0;
    c.max_ri = 0.5;
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK); /* before: C */
    assert_int_equal(s->n_classes, 1);
    assert_int_equal(s->classes[0].label, OBJ_C);
    mmm_segments_destroy(s);
    c.spread_frames = 2; /* after: B */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 1);
    assert_int_equal(s->classes[0].label, OBJ_B);
    MMM_ASSERT_NEAR(s->stats.r_i, 0.5, 1e-12);
    mmm_segments_destroy(s);
    c.max_ri = 0.75; /* room for both stretches: B, then C; A (image 0) does not fit */
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 2);
    assert_int_equal(s->classes[0].label, OBJ_B);
    assert_int_equal(s->classes[1].label, OBJ_C);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
}

static void test_segments_invalid_config_is_rejected(void **state)
{
    (void)state;
    uint32_t lab[21];
    mmm_bgraph_t *g = abc_graph(lab);
    mmm_seg_config_t c;
    mmm_seg_config_default(&c);
    c.train_only = 0;
    c.max_ri = 0.0;
    c.min_traj = 0;
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_E_INVAL);
    assert_null(s);
    mmm_seg_config_default(&c);
    c.train_only = 0;
    c.max_ri = 0.0;
    c.min_frames = 0;
    assert_int_equal(mmm_seg_config_check(&c), MMM_E_INVAL);
    assert_int_equal(mmm_segments_build(g, NULL, &c, &s), MMM_E_INVAL);
    mmm_bgraph_destroy(g);
}

static void test_segments_baseline_equal_is_a_valid_partition(void **state)
{
    (void)state;
    mmm_bgraph_t *g = abc_graph(NULL);
    uint32_t lab[21];
    /* s = 0 2 4 6 m, k = 2: images 0, 1 -> 0; images 2, 3 -> 1 */
    assert_int_equal(mmm_baseline_equal(g, 2, lab), MMM_OK);
    for (uint32_t v = g->n_traj; v < g->n_vertices; v++)
        assert_int_equal(lab[v], mmm_bgraph_vertex_frame(g, v) >= 2 ? 1u : 0u);
    for (uint32_t t = 0; t < 5; t++)
        assert_int_equal(lab[t], 0); /* A starts in image 0 */
    for (uint32_t t = 5; t < 9; t++)
        assert_int_equal(lab[t], 0); /* B starts in image 1 */
    for (uint32_t t = 9; t < 15; t++)
        assert_int_equal(lab[t], 1); /* C in image 3 */
    /* k larger than the images: every label still < k */
    assert_int_equal(mmm_baseline_equal(g, 50, lab), MMM_OK);
    for (uint32_t v = 0; v < g->n_vertices; v++)
        assert_true(lab[v] < 50);
    assert_int_equal(mmm_baseline_equal(g, 0, lab), MMM_E_INVAL);
    mmm_seg_config_t c = {.min_traj = 1, .min_boxes = 1, .min_frames = 1, .train_min_box_px = 100};
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_baseline_equal(g, 2, lab), MMM_OK);
    assert_int_equal(mmm_segments_build(g, lab, &c, &s), MMM_OK);
    assert_int_equal(s->n_classes, 2);
    mmm_segments_destroy(s);
    mmm_bgraph_destroy(g);
}

/* Two disjoint objects of 8 tracks over 4 frames each (plus one weak link between them). */
static mmm_bgraph_t *two_objects(void)
{
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    for (uint32_t f = 0; f < 4; f++) {
        mmm_msg_frame_box_t bx[2] = {{0, 0, 0, 100, 100, 0.9f, 0}, {1, 200, 0, 100, 100, 0.9f, 0}};
        mmm_msg_edge_t e[17];
        int ne = 0;
        for (int o = 0; o < 2; o++)
            for (int t = 0; t < 8; t++)
                e[ne++] = (mmm_msg_edge_t){100 * o + t, o, 0.9f, 200.0f * o + 10 * t, 50};
        if (f == 0)
            e[ne++] = (mmm_msg_edge_t){0, 1, 0.01f, 250, 50};
        add_frame(b, f, bx, 2, e, ne);
    }
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK);
    return g;
}

static void test_segments_baseline_spectral_separates_two_objects(void **state)
{
    (void)state;
    mmm_bgraph_t *g = two_objects();
    uint32_t n = g->n_vertices;
    uint32_t *lab = calloc(n, sizeof *lab), *lab2 = calloc(n, sizeof *lab2);
    mmm_spectral_info_t info;
    assert_int_equal(mmm_baseline_spectral(g, 2, 1, lab, &info), MMM_OK);
    assert_int_equal(info.nconv, 2);
    /* trajectories 0-7 are object 0, 8-15 object 1; boxes alternate 0, 1 per frame */
    for (uint32_t v = 0; v < n; v++) {
        assert_true(lab[v] < 2);
        int obj = v < g->n_traj ? (v >= 8) : (int)((v - g->n_traj) % 2);
        assert_int_equal(lab[v], obj ? lab[8] : lab[0]);
    }
    assert_true(lab[0] != lab[8]);
    /* same seed, same labels */
    assert_int_equal(mmm_baseline_spectral(g, 2, 1, lab2, NULL), MMM_OK);
    assert_memory_equal(lab, lab2, n * sizeof *lab);
    /* more clusters: still a labelling with every label < k */
    assert_int_equal(mmm_baseline_spectral(g, 4, 7, lab, &info), MMM_OK);
    for (uint32_t v = 0; v < n; v++)
        assert_true(lab[v] < 4);
    assert_int_equal(mmm_baseline_spectral(g, 1, 1, lab, NULL), MMM_E_INVAL);
    assert_int_equal(mmm_baseline_spectral(g, n, 1, lab, NULL), MMM_E_INVAL);
    free(lab);
    free(lab2);
    mmm_bgraph_destroy(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_segments_default_thresholds_keep_only_the_landmark),
        cmocka_unit_test(test_segments_lower_thresholds_admit_more_classes_in_route_order),
        cmocka_unit_test(test_segments_overlapping_boxes_count_pixels_once),
        cmocka_unit_test(test_segments_train_only_keeps_training_size_presence),
        cmocka_unit_test(test_segments_empty_selection_says_which_stage),
        cmocka_unit_test(test_segments_ri_budget_keeps_strongest_within_budget),
        cmocka_unit_test(test_segments_spread_serves_each_stretch_first),
        cmocka_unit_test(test_segments_invalid_config_is_rejected),
        cmocka_unit_test(test_segments_baseline_equal_is_a_valid_partition),
        cmocka_unit_test(test_segments_baseline_spectral_separates_two_objects),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
