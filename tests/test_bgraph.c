/* test_bgraph: the bipartite trajectory-box graph and its bias (offline/mmm_bgraph.h). */
#include "mmm_test.h"

#include <string.h>

#include "mmm_bgraph.h"

/* Two frames.
 * frame 0: boxes B0, B1; edges (track 10, B0, .5) (track 11, B0, 1.0) (track 11, B1, .25)
 * frame 1: box B2;       edges (track 10, B2, .75) (track 12, B2, .1)
 * => trajectories 10 -> 0, 11 -> 1, 12 -> 2; boxes B0 -> 3, B1 -> 4, B2 -> 5. */
static mmm_bgraph_t *known_graph(double q)
{
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    assert_non_null(b);
    mmm_msg_frame_box_t bx0[2] = {{100, 0, 0, 50, 50, 0.9f, 0}, {101, 60, 0, 50, 50, 0.5f, 0}};
    mmm_msg_edge_t e0[3] = {{10, 0, 0.5f, 10, 10}, {11, 0, 1.0f, 20, 20}, {11, 1, 0.25f, 70, 10}};
    mmm_msg_edges_t m0;
    memset(&m0, 0, sizeof m0);
    m0.utime = 1000;
    m0.seq = 0;
    m0.width_px = 200;
    m0.height_px = 100;
    m0.pose_valid = 1;
    m0.nboxes = 2;
    m0.boxes = bx0;
    m0.nedges = 3;
    m0.edges = e0;
    assert_int_equal(mmm_bgraph_builder_add(b, &m0, 0), MMM_OK);
    mmm_msg_frame_box_t bx1[1] = {{200, 5, 5, 40, 40, 0.8f, 0}};
    mmm_msg_edge_t e1[2] = {{10, 0, 0.75f, 15, 15}, {12, 0, 0.1f, 30, 30}};
    mmm_msg_edges_t m1 = m0;
    m1.utime = 2000;
    m1.seq = 1;
    m1.s_m = 1.5;
    m1.nboxes = 1;
    m1.boxes = bx1;
    m1.nedges = 2;
    m1.edges = e1;
    assert_int_equal(mmm_bgraph_builder_add(b, &m1, 0), MMM_OK);
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, q, &g), MMM_OK);
    return g;
}

static void test_bgraph_known_input_gives_vertices_edges_and_csr(void **state)
{
    (void)state;
    mmm_bgraph_t *g = known_graph(0.8);
    assert_int_equal(g->n_frames, 2);
    assert_int_equal(g->n_traj, 3);
    assert_int_equal(g->n_boxes, 3);
    assert_int_equal(g->n_vertices, 6);
    assert_int_equal(g->n_edges, 5);
    assert_int_equal(g->traj_id[0], 10);
    assert_int_equal(g->traj_id[1], 11);
    assert_int_equal(g->traj_id[2], 12);
    const uint32_t eu[5] = {0, 1, 1, 0, 2}, ev[5] = {3, 3, 4, 5, 5};
    for (int e = 0; e < 5; e++) {
        assert_int_equal(g->edge_u[e], eu[e]);
        assert_int_equal(g->edge_v[e], ev[e]);
        assert_true(g->edge_u[e] < g->n_traj && g->edge_v[e] >= g->n_traj); /* bipartite */
    }
    assert_int_equal(mmm_bgraph_vertex_frame(g, 3), 0);
    assert_int_equal(mmm_bgraph_vertex_frame(g, 5), 1);
    assert_int_equal(g->frames[1].box_begin, 2);
    MMM_ASSERT_NEAR(g->frames[1].s_m, 1.5, 0);
    /* CSR: degrees 2 2 1 | 2 1 2 */
    const uint32_t deg[6] = {2, 2, 1, 2, 1, 2};
    for (int v = 0; v < 6; v++)
        assert_int_equal(g->off[v + 1] - g->off[v], deg[v]);
    for (uint32_t v = 0; v < 6; v++)
        for (uint32_t a = g->off[v]; a < g->off[v + 1]; a++) {
            uint32_t e = g->eid[a];
            assert_true((g->edge_u[e] == v && g->edge_v[e] == g->nbr[a]) ||
                        (g->edge_v[e] == v && g->edge_u[e] == g->nbr[a]));
        }
    MMM_ASSERT_NEAR(g->pt_x_px[2], 70, 0);
    mmm_bgraph_destroy(g);
}

static void test_bgraph_bias_is_the_quantile_of_weights(void **state)
{
    (void)state;
    /* sorted weights .1 .25 .5 .75 1.0; q = .8 -> position 3.2 -> .75 + .2 * .25 = .8 */
    mmm_bgraph_t *g = known_graph(0.8);
    MMM_ASSERT_NEAR(g->bias, 0.8, 1e-7);
    MMM_ASSERT_NEAR(g->cost[1], 1.0 - 0.8, 1e-7);
    MMM_ASSERT_NEAR(g->cost[4], 0.1 - 0.8, 1e-7);
    /* q = .5 -> the median .5; costs follow */
    assert_int_equal(mmm_bgraph_set_bias(g, 0.5), MMM_OK);
    MMM_ASSERT_NEAR(g->bias, 0.5, 1e-7);
    MMM_ASSERT_NEAR(g->cost[0], 0.0, 1e-7);
    MMM_ASSERT_NEAR(g->cost[3], 0.25, 1e-7);
    assert_int_equal(mmm_bgraph_set_bias(g, 1.5), MMM_E_INVAL);
    MMM_ASSERT_NEAR(g->bias, 0.5, 1e-7); /* unchanged */
    mmm_bgraph_destroy(g);
}

static void test_bgraph_quantile_edge_cases(void **state)
{
    (void)state;
    const float w[4] = {0.4f, 0.1f, 0.3f, 0.2f};
    double q;
    assert_int_equal(mmm_bgraph_quantile(w, 4, 0.0, &q), MMM_OK);
    MMM_ASSERT_NEAR(q, 0.1, 1e-7);
    assert_int_equal(mmm_bgraph_quantile(w, 4, 1.0, &q), MMM_OK);
    MMM_ASSERT_NEAR(q, 0.4, 1e-7);
    assert_int_equal(mmm_bgraph_quantile(w, 4, 0.5, &q), MMM_OK);
    MMM_ASSERT_NEAR(q, 0.25, 1e-7);
    assert_int_equal(mmm_bgraph_quantile(w, 1, 0.8, &q), MMM_OK);
    MMM_ASSERT_NEAR(q, 0.4, 1e-7);
    assert_int_equal(mmm_bgraph_quantile(NULL, 0, 0.8, &q), MMM_OK);
    MMM_ASSERT_NEAR(q, 0.0, 0);
    assert_int_equal(mmm_bgraph_quantile(w, 4, -0.1, &q), MMM_E_INVAL);
    assert_int_equal(mmm_bgraph_quantile(w, 4, NAN, &q), MMM_E_INVAL);
    assert_int_equal(mmm_bgraph_quantile(NULL, 3, 0.5, &q), MMM_E_INVAL);
}

static void test_bgraph_bad_and_duplicate_edges_are_counted_and_skipped(void **state)
{
    (void)state;
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    mmm_msg_frame_box_t bx[1] = {{1, 0, 0, 10, 10, 0.5f, 0}};
    mmm_msg_edge_t e[6] = {{1, 0, 0.5f, 1, 1},  {2, 1, 0.5f, 1, 1} /* box out of range */,
                           {3, 0, 0.0f, 1, 1} /* weight 0 */, {4, 0, NAN, 1, 1},
                           {5, 0, 1.5f, 1, 1} /* weight > 1 */, {1, 0, 0.7f, 2, 2} /* dup */};
    mmm_msg_edges_t m;
    memset(&m, 0, sizeof m);
    m.nboxes = 1;
    m.boxes = bx;
    m.nedges = 6;
    m.edges = e;
    assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_OK);
    m.nedges = -1;
    assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_E_INVAL);
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK);
    assert_int_equal(g->n_edges, 1);
    MMM_ASSERT_NEAR(g->weight[0], 0.5, 0); /* the first of the duplicates is kept */
    assert_int_equal(g->stats.bad_edges, 4);
    assert_int_equal(g->stats.dup_edges, 1);
    mmm_bgraph_destroy(g);
}

static void test_bgraph_same_track_id_in_two_runs_is_two_trajectories(void **state)
{
    (void)state;
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    mmm_msg_frame_box_t bx[1] = {{1, 0, 0, 10, 10, 0.5f, 0}};
    mmm_msg_edge_t e[1] = {{77, 0, 0.5f, 1, 1}};
    mmm_msg_edges_t m;
    memset(&m, 0, sizeof m);
    m.nboxes = 1;
    m.boxes = bx;
    m.nedges = 1;
    m.edges = e;
    assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_OK);
    assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_OK);
    assert_int_equal(mmm_bgraph_builder_add(b, &m, 1), MMM_OK);
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK);
    assert_int_equal(g->n_traj, 2);
    assert_int_equal(g->n_boxes, 3);
    assert_int_equal(g->stats.runs, 2);
    assert_int_equal(g->traj_run[1], 1);
    mmm_bgraph_destroy(g);
}

static void test_bgraph_many_tracks_grow_the_table(void **state)
{
    (void)state;
    /* 20000 distinct tracks in 100 frames: ids hash through several rehashes */
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    mmm_msg_frame_box_t bx[1] = {{1, 0, 0, 10, 10, 0.5f, 0}};
    mmm_msg_edge_t *e = calloc(200, sizeof *e);
    for (int f = 0; f < 100; f++) {
        for (int k = 0; k < 200; k++) {
            e[k].track_id = (int64_t)f * 200 + k + ((int64_t)1 << 40);
            e[k].weight = 0.5f;
        }
        mmm_msg_edges_t m;
        memset(&m, 0, sizeof m);
        m.seq = f;
        m.nboxes = 1;
        m.boxes = bx;
        m.nedges = 200;
        m.edges = e;
        assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_OK);
    }
    free(e);
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK);
    assert_int_equal(g->n_traj, 20000);
    assert_int_equal(g->n_edges, 20000);
    assert_int_equal(g->traj_id[12345], 12345 + ((int64_t)1 << 40));
    mmm_bgraph_destroy(g);
}

static void test_bgraph_finish_rejects_bad_quantile(void **state)
{
    (void)state;
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 2.0, &g), MMM_E_INVAL); /* consumes b */
    assert_null(g);
    b = mmm_bgraph_builder_create(NULL, NULL);
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK); /* empty graph is fine */
    assert_int_equal(g->n_vertices, 0);
    MMM_ASSERT_NEAR(g->bias, 0.0, 0);
    mmm_bgraph_destroy(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bgraph_known_input_gives_vertices_edges_and_csr),
        cmocka_unit_test(test_bgraph_bias_is_the_quantile_of_weights),
        cmocka_unit_test(test_bgraph_quantile_edge_cases),
        cmocka_unit_test(test_bgraph_bad_and_duplicate_edges_are_counted_and_skipped),
        cmocka_unit_test(test_bgraph_same_track_id_in_two_runs_is_two_trajectories),
        cmocka_unit_test(test_bgraph_many_tracks_grow_the_table),
        cmocka_unit_test(test_bgraph_finish_rejects_bad_quantile),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
