/* test_edges.c - trajectory-box edges: membership, weights of every scheme, capacity. */
#include "mmm_test.h"

#include <string.h>

#include "mmm_edges.h"
#include "mmm_klt.h"

/* A tracker with hand-placed points (no frames needed: slots are written directly, as a
 * snapshot of live tracks). */
typedef struct fx {
    mmm_klt_t k;
    void *mem;
} fx_t;

static int setup(void **state)
{
    fx_t *f = calloc(1, sizeof *f);
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, 64, 64);
    c.max_tracks = 8;
    c.max_corners = 8;
    c.refill_min_free = 1;
    size_t n = mmm_klt_mem_size(&c);
    f->mem = malloc(n);
    assert_int_equal(mmm_klt_init(&f->k, &c, f->mem, n), MMM_OK);
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fx_t *f = *state;
    mmm_klt_fini(&f->k);
    free(f->mem);
    free(f);
    return 0;
}

static void place(fx_t *f, uint32_t slot, uint64_t id, float x, float y)
{
    f->k.id[slot] = id;
    f->k.x_px[slot] = x;
    f->k.y_px[slot] = y;
    f->k.nlive++;
}

static void test_edges_weight_centre_border_outside(void **state)
{
    (void)state;
    mmm_box_det_t b = {10, 20, 40, 20, 0.5f, 0};
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 30, 30, MMM_EDGES_SCORE_CENTRALITY, 0.01f), 0.5, 1e-6);
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 40, 30, MMM_EDGES_SCORE_CENTRALITY, 0.01f), 0.25, 1e-6);
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 30, 35, MMM_EDGES_CENTRALITY, 0.01f), 0.5, 1e-6);
    /* on the border: centrality 0, clamped to the floor, times the score, clamped again */
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 10, 30, MMM_EDGES_SCORE_CENTRALITY, 0.01f), 0.01, 1e-6);
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 9.9f, 30, MMM_EDGES_SCORE_CENTRALITY, 0.01f), 0.0, 0);
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 30, 40.1f, MMM_EDGES_UNIFORM, 0.01f), 0.0, 0);
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 11, 21, MMM_EDGES_UNIFORM, 0.01f), 1.0, 0);
    MMM_ASSERT_NEAR(mmm_edges_weight(&b, 11, 21, MMM_EDGES_SCORE, 0.01f), 0.5, 1e-6);
    /* every inside weight lies in (0, 1] */
    for (float x = 10; x <= 50; x += 0.5f)
        for (float y = 20; y <= 40; y += 0.5f) {
            float w = mmm_edges_weight(&b, x, y, MMM_EDGES_SCORE_CENTRALITY, 0.01f);
            assert_true(w > 0.0f && w <= 1.0f);
        }
}

static void test_edges_build_joins_points_inside(void **state)
{
    fx_t *f = *state;
    /* tracks: 1 @ (5,5) in A; 2 @ (30,30) in A and B; 3 @ (60,60) in none */
    place(f, 0, 1, 5, 5);
    place(f, 3, 2, 30, 30);
    place(f, 5, 3, 60, 60);
    mmm_box_det_t boxes[2] = {{0, 0, 40, 40, 0.9f, 0}, {20, 20, 20, 20, 0.3f, 1}};
    mmm_edge_t e[8];
    uint32_t n = 0, dropped = 0;
    assert_int_equal(mmm_edges_build(&f->k, boxes, 2, MMM_EDGES_SCORE_CENTRALITY, 0.01f, e, 8, &n,
                                     &dropped),
                     MMM_OK);
    assert_int_equal(n, 3);
    assert_int_equal(dropped, 0);
    assert_int_equal(e[0].track_id, 1);
    assert_int_equal(e[0].box_index, 0);
    assert_int_equal(e[1].track_id, 2);
    assert_int_equal(e[1].box_index, 0);
    assert_int_equal(e[2].track_id, 2);
    assert_int_equal(e[2].box_index, 1);
    MMM_ASSERT_NEAR(e[2].weight, 0.3, 1e-6); /* the centre of box B */
    MMM_ASSERT_NEAR(e[0].x_px, 5, 0);
    MMM_ASSERT_NEAR(e[1].weight, 0.9 * 0.5, 1e-6);
}

static void test_edges_full_drops_and_counts(void **state)
{
    fx_t *f = *state;
    for (uint32_t i = 0; i < 8; i++)
        place(f, i, i + 1, 10 + i, 10);
    mmm_box_det_t box = {0, 0, 64, 64, 1.0f, 0};
    mmm_edge_t e[5];
    uint32_t n = 0, dropped = 0;
    /* before: 8 candidate edges; capacity 5 -> 5 written, 3 dropped */
    assert_int_equal(mmm_edges_build(&f->k, &box, 1, MMM_EDGES_UNIFORM, 0.01f, e, 5, &n, &dropped),
                     MMM_E_FULL);
    assert_int_equal(n, 5);
    assert_int_equal(dropped, 3);
}

static void test_edges_rejects_invalid_arguments(void **state)
{
    fx_t *f = *state;
    mmm_edge_t e[1];
    uint32_t n, d;
    assert_int_equal(mmm_edges_build(&f->k, NULL, 0, MMM_EDGES_UNIFORM, 0.0f, e, 1, &n, &d),
                     MMM_E_INVAL);
    assert_int_equal(mmm_edges_build(&f->k, NULL, 1, MMM_EDGES_UNIFORM, 0.1f, e, 1, &n, &d),
                     MMM_E_INVAL);
    mmm_edges_scheme_t s;
    assert_int_equal(mmm_edges_scheme_parse("uniform", &s), MMM_OK);
    assert_int_equal(s, MMM_EDGES_UNIFORM);
    assert_int_equal(mmm_edges_scheme_parse("bogus", &s), MMM_E_INVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_edges_weight_centre_border_outside),
        cmocka_unit_test_setup_teardown(test_edges_build_joins_points_inside, setup, teardown),
        cmocka_unit_test_setup_teardown(test_edges_full_drops_and_counts, setup, teardown),
        cmocka_unit_test_setup_teardown(test_edges_rejects_invalid_arguments, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
