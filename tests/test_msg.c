/* test_msg: LCM type round trips and the bot_core.image_t wire compatibility. */
#include "mmm_test.h"

#include <string.h>

#include <lcm/lcm.h>

#include "bot_core_image_t.h"
#include "mmm_camview.h"
#include "mmm_img.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_msg_edges_t.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_loc_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_msg_status_t.h"

static void test_msg_image_fingerprint_equals_bot_core(void **state)
{
    (void)state;
    /* Both definitions are run through the installed lcm-gen at build time. */
    int64_t ours = __mmm_msg_image_t_get_hash();
    int64_t theirs = __bot_core_image_t_get_hash();
    assert_true(ours == theirs);
    assert_true((uint64_t)ours == MMM_CAMVIEW_FINGERPRINT);
}

static void test_msg_image_bytes_decode_as_bot_core(void **state)
{
    (void)state;
    uint8_t px[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    mmm_msg_image_t m = {.utime = 1234567, .width = 4, .height = 3, .row_stride = 4,
                         .pixelformat = MMM_PIXFMT_GRAY, .size = 12, .data = px, .nmetadata = 0};
    int n = mmm_msg_image_t_encoded_size(&m);
    uint8_t buf[256];
    assert_true(n > 0 && n <= (int)sizeof buf);
    assert_int_equal(mmm_msg_image_t_encode(buf, 0, n, &m), n);
    bot_core_image_t b;
    assert_int_equal(bot_core_image_t_decode(buf, 0, n, &b), n);
    assert_int_equal(b.utime, 1234567);
    assert_int_equal(b.width, 4);
    assert_int_equal(b.size, 12);
    assert_memory_equal(b.data, px, 12);
    bot_core_image_t_decode_cleanup(&b);
    /* and the in-place parser sees the same */
    mmm_camview_t v;
    assert_int_equal(mmm_camview_parse(buf, (size_t)n, &v), MMM_OK);
    assert_int_equal(v.utime, 1234567);
    assert_int_equal(v.height, 3);
    assert_ptr_equal(v.data, buf + 36);
}

static void test_msg_camview_rejects_bad_lengths(void **state)
{
    (void)state;
    uint8_t px[12] = {0};
    mmm_msg_image_metadata_t md = {.key = "k", .n = 2, .value = px};
    mmm_msg_image_t m = {.utime = 1, .width = 4, .height = 3, .row_stride = 4,
                         .pixelformat = MMM_PIXFMT_GRAY, .size = 12, .data = px,
                         .nmetadata = 1, .metadata = &md};
    uint8_t buf[256];
    int n = mmm_msg_image_t_encode(buf, 0, sizeof buf, &m);
    assert_true(n > 0);
    mmm_camview_t v;
    assert_int_equal(mmm_camview_parse(buf, (size_t)n, &v), MMM_OK);
    assert_int_equal(v.nmetadata, 1);
    for (int cut = 0; cut < n; cut++) /* every truncation is refused */
        assert_int_equal(mmm_camview_parse(buf, (size_t)cut, &v), MMM_E_DECODE);
    uint8_t bad[256];
    memcpy(bad, buf, (size_t)n);
    bad[0] ^= 1; /* foreign fingerprint */
    assert_int_equal(mmm_camview_parse(bad, (size_t)n, &v), MMM_E_DECODE);
    memcpy(bad, buf, (size_t)n);
    bad[27] = 2; /* row_stride 2 < width 4 */
    assert_int_equal(mmm_camview_parse(bad, (size_t)n, &v), MMM_E_DECODE);
    memcpy(bad, buf, (size_t)n);
    bad[32] = 0x80; /* negative size */
    assert_int_equal(mmm_camview_parse(bad, (size_t)n, &v), MMM_E_DECODE);
    memcpy(bad, buf, (size_t)n);
    bad[16] = 0x40; /* width huge: stride check */
    assert_int_equal(mmm_camview_parse(bad, (size_t)n, &v), MMM_E_DECODE);
}

typedef struct rx {
    int npose, nedges;
    mmm_msg_pose_t pose;
    int64_t edges_track0;
    int32_t edges_n;
} rx_t;

static void on_msg(const lcm_recv_buf_t *rb, const char *ch, void *user)
{
    rx_t *r = user;
    if (strcmp(ch, "POSE") == 0) {
        assert_int_equal(mmm_msg_pose_t_decode(rb->data, 0, (int)rb->data_size, &r->pose),
                         (int)rb->data_size);
        r->npose++;
    } else {
        mmm_msg_edges_t m;
        assert_int_equal(mmm_msg_edges_t_decode(rb->data, 0, (int)rb->data_size, &m),
                         (int)rb->data_size);
        r->nedges++;
        r->edges_n = m.nedges;
        r->edges_track0 = m.nedges ? m.edges[0].track_id : -1;
        mmm_msg_edges_t_decode_cleanup(&m);
    }
}

static void test_msg_memq_round_trip(void **state)
{
    (void)state;
    lcm_t *lcm = lcm_create("memq://");
    assert_non_null(lcm);
    rx_t r = {0};
    lcm_subscription_t *sp = lcm_subscribe(lcm, "POSE", on_msg, &r);
    lcm_subscription_t *se = lcm_subscribe(lcm, "MMM_EDGES", on_msg, &r);
    assert_non_null(sp);
    assert_non_null(se);
    uint8_t buf[4096];

    mmm_msg_pose_t p = {.utime = 42, .seq = 7, .s_m = 1.5, .x_m = -2.0, .y_m = 3.25, .yaw_rad = 0.5};
    int n = mmm_msg_pose_t_encode(buf, 0, sizeof buf, &p);
    assert_true(n > 0);
    assert_int_equal(lcm_publish(lcm, "POSE", buf, (unsigned)n), 0);
    mmm_msg_frame_box_t fb = {.box_id = 9, .x_px = 1, .y_px = 2, .w_px = 30, .h_px = 40, .score = 0.5f};
    mmm_msg_edge_t e[2] = {{.track_id = (int64_t)1 << 40, .box_index = 0, .weight = 0.25f},
                           {.track_id = 5, .box_index = 0, .weight = 1.0f}};
    mmm_msg_edges_t em = {.utime = 42, .seq = 1, .frame_index = 3, .nboxes = 1, .boxes = &fb,
                          .nedges = 2, .edges = e};
    n = mmm_msg_edges_t_encode(buf, 0, sizeof buf, &em);
    assert_true(n > 0);
    assert_int_equal(lcm_publish(lcm, "MMM_EDGES", buf, (unsigned)n), 0);
    while (lcm_handle_timeout(lcm, 0) > 0) {
    }
    assert_int_equal(r.npose, 1);
    assert_int_equal(r.pose.seq, 7);
    MMM_ASSERT_NEAR(r.pose.y_m, 3.25, 0);
    assert_int_equal(r.nedges, 1);
    assert_int_equal(r.edges_n, 2);
    assert_true(r.edges_track0 == ((int64_t)1 << 40));
    lcm_unsubscribe(lcm, sp);
    lcm_unsubscribe(lcm, se);
    lcm_destroy(lcm);
}

static void test_msg_fixed_size_types_round_trip(void **state)
{
    (void)state;
    mmm_msg_boxes_t b;
    memset(&b, 0, sizeof b);
    b.utime = 11;
    b.nboxes = 2;
    b.boxes[1].w_px = 17.5f;
    b.boxes[1].class_id = 3;
    uint8_t buf[8192];
    int n = mmm_msg_boxes_t_encode(buf, 0, sizeof buf, &b);
    assert_true(n > 0);
    mmm_msg_boxes_t d;
    assert_int_equal(mmm_msg_boxes_t_decode(buf, 0, n, &d), n);
    assert_int_equal(d.nboxes, 2);
    assert_int_equal(d.boxes[1].class_id, 3);
    MMM_ASSERT_NEAR(d.boxes[1].w_px, 17.5, 0);
    mmm_msg_boxes_t_decode_cleanup(&d);
    assert_int_equal(MMM_MSG_BOXES_T_MAX_BOXES, 64);

    mmm_msg_hypothesis_t h[2] = {{.s_m = 10, .score = 0.7}, {.s_m = 20, .score = 0.2}};
    mmm_msg_loc_t l = {.utime = 5, .seq = 2, .nhyps = 2, .hyps = h};
    n = mmm_msg_loc_t_encode(buf, 0, sizeof buf, &l);
    mmm_msg_loc_t ld;
    assert_int_equal(mmm_msg_loc_t_decode(buf, 0, n, &ld), n);
    MMM_ASSERT_NEAR(ld.hyps[1].s_m, 20, 0);
    mmm_msg_loc_t_decode_cleanup(&ld);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_msg_image_fingerprint_equals_bot_core),
        cmocka_unit_test(test_msg_image_bytes_decode_as_bot_core),
        cmocka_unit_test(test_msg_camview_rejects_bad_lengths),
        cmocka_unit_test(test_msg_memq_round_trip),
        cmocka_unit_test(test_msg_fixed_size_types_round_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
