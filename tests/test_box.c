/* test_box.c - box sources: tiny YOLO load errors and detections, the cap, and BOXES
 * matching by utime. */
#include "mmm_test.h"

#include <math.h>

#include <string.h>

#include "mmm_box.h"
#include "mmm_cv_dnn.h"
#include "mmm_cv_img.h"

static char g_cfg[1024], g_weights[1024];

static int have_model(void)
{
    snprintf(g_cfg, sizeof g_cfg, "%s/models/yolov3-tiny.cfg", MMM_SOURCE_DIR);
    snprintf(g_weights, sizeof g_weights, "%s/models/yolov3-tiny.weights", MMM_SOURCE_DIR);
    FILE *f = fopen(g_weights, "rb");
    if (!f)
        return 0;
    fclose(f);
    return 1;
}

static mmm_status_t init_box(mmm_box_t *b, const mmm_box_config_t *c, void **mem)
{
    size_t n = mmm_box_mem_size(c);
    if (!n)
        return MMM_E_INVAL;
    *mem = malloc(n);
    return mmm_box_init(b, c, *mem, n);
}

static void test_box_rejects_invalid_config(void **state)
{
    (void)state;
    mmm_box_config_t c;
    mmm_box_config_default(&c);
    c.kind = MMM_BOX_YOLO; /* no paths */
    assert_int_equal(mmm_box_mem_size(&c), 0);
    c.kind = MMM_BOX_LCM;
    c.ring_len = 12; /* not a power of two */
    assert_int_equal(mmm_box_mem_size(&c), 0);
    c.ring_len = 16;
    c.max_boxes = 65;
    assert_int_equal(mmm_box_mem_size(&c), 0);
    c.max_boxes = 4;
    assert_true(mmm_box_mem_size(&c) > 0);
    c.kind = MMM_BOX_YOLO;
    c.cfg_path = "a";
    c.weights_path = "b";
    c.input_px = 250; /* not a multiple of 32 */
    assert_int_equal(mmm_box_mem_size(&c), 0);
}

static void test_box_missing_or_corrupt_model_is_clear_error(void **state)
{
    (void)state;
    if (!have_model()) {
        print_message("skip: models/yolov3-tiny.* absent (tools/setup.sh fetches them)\n");
        skip();
    }
    mmm_box_config_t c;
    mmm_box_config_default(&c);
    mmm_box_t b;
    void *mem = NULL;
    c.cfg_path = g_cfg;
    c.weights_path = "/nonexistent/yolov3-tiny.weights";
    assert_int_equal(init_box(&b, &c, &mem), MMM_E_IO);
    free(mem);
    /* a truncated weights file and a garbage cfg */
    char trunc[1200], junk[1200];
    snprintf(trunc, sizeof trunc, "%s/trunc.weights", mmm_test_tmp_dir());
    snprintf(junk, sizeof junk, "%s/junk.cfg", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("head -c 100000 '%s' > '%s'", g_weights, trunc), 0);
    assert_int_equal(mmm_test_sh("echo 'this is not a darknet cfg' > '%s'", junk), 0);
    c.weights_path = trunc;
    mmm_status_t st = init_box(&b, &c, &mem);
    print_message("truncated weights: %s\n", mmm_status_str(st));
    assert_int_equal(st, MMM_E_DECODE);
    free(mem);
    c.cfg_path = junk;
    c.weights_path = g_weights;
    st = init_box(&b, &c, &mem);
    print_message("garbage cfg: %s\n", mmm_status_str(st));
    assert_int_equal(st, MMM_E_DECODE);
    free(mem);
}

/* The model and udacity_dashcam frame 100 as BGR; 0 (after saying why) when either is absent. */
static int dashcam_frame(mmm_img_u8_mut_t *img)
{
    const char *data = mmm_test_data_dir();
    if (!have_model() || !data) {
        print_message("skip: model or ../shared/data absent\n");
        return 0;
    }
    char path[1200];
    snprintf(path, sizeof path, "%s/udacity_dashcam/frames/000100.jpg", data);
    if (mmm_cv_imread(path, 3, img) != MMM_OK) {
        print_message("skip: %s absent\n", path);
        return 0;
    }
    return 1;
}

static void test_box_yolo_finds_objects_in_dashcam(void **state)
{
    (void)state;
    mmm_img_u8_mut_t img;
    if (!dashcam_frame(&img))
        skip();
    mmm_box_config_t c;
    mmm_box_config_default(&c);
    c.cfg_path = g_cfg;
    c.weights_path = g_weights;
    mmm_box_t b;
    void *mem = NULL;
    assert_int_equal(init_box(&b, &c, &mem), MMM_OK);
    mmm_box_det_t det[MMM_BOX_MAX_PER_FRAME];
    uint32_t n = 0;
    mmm_img_u8_t v = {img.width, img.height, img.stride, 3, img.data};
    assert_int_equal(mmm_box_detect(&b, &v, det, &n), MMM_OK);
    print_message("dashcam frame 100: %u boxes, best score %.3f\n", n, n ? det[0].score : 0.0);
    assert_true(n >= 1);
    for (uint32_t i = 0; i < n; i++) {
        assert_true(det[i].score >= c.obj_thresh && det[i].score <= 1.0f);
        assert_true(det[i].w_px > 0 && det[i].h_px > 0);
        if (i)
            assert_true(det[i].score <= det[i - 1].score);
    }
    /* same frame, same boxes */
    mmm_box_det_t det2[MMM_BOX_MAX_PER_FRAME];
    uint32_t n2 = 0;
    assert_int_equal(mmm_box_detect(&b, &v, det2, &n2), MMM_OK);
    assert_int_equal(n, n2);
    assert_memory_equal(det, det2, n * sizeof det[0]);
    mmm_box_fini(&b);
    free(mem);
    /* capacity 1: one box kept, the rest dropped and counted */
    c.max_boxes = 1;
    assert_int_equal(init_box(&b, &c, &mem), MMM_OK);
    assert_int_equal(mmm_box_detect(&b, &v, det2, &n2), MMM_OK);
    assert_int_equal(n2, 1);
    assert_int_equal(mmm_box_stats(&b)->boxes_dropped, n - 1);
    MMM_ASSERT_NEAR(det2[0].score, det[0].score, 1e-6);
    mmm_box_fini(&b);
    free(mem);
    free(img.data);
}

/* A network split into a front (the first k layers) and a back gives the whole network's
 * boxes bit for bit (k = 2, the mapper's default pipe_split, and 4), also when another
 * object's back runs on this object's front output (pipe_share); splits the model cannot take
 * are refused and leave the object whole. Frames: the dashcam frame when present, and a drawn
 * one (always). */
static void test_box_split_network_same_boxes(void **state)
{
    (void)state;
    if (!have_model()) {
        print_message("skip: models/yolov3-tiny.* absent (tools/setup.sh fetches them)\n");
        skip();
    }
    enum { W = 320, H = 240 };
    uint8_t *drawn = malloc((size_t)W * H * 3);
    assert_non_null(drawn);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            uint8_t *p = &drawn[((size_t)y * W + x) * 3];
            const int in_a = (x - 90) * (x - 90) + (y - 120) * (y - 120) < 50 * 50;
            const int in_b = x > 180 && x < 290 && y > 60 && y < 200;
            p[0] = (uint8_t)(in_a ? 30 : in_b ? 200 : (x * 3 + y) & 255);
            p[1] = (uint8_t)(in_a ? 40 : in_b ? 60 : (x + 2 * y) & 255);
            p[2] = (uint8_t)(in_a ? 220 : in_b ? 90 : (x ^ y) & 255);
        }
    mmm_img_u8_mut_t dash;
    const int have_dash = dashcam_frame(&dash);
    mmm_img_u8_t frames[2] = {{W, H, W * 3, 3, drawn}, {0, 0, 0, 3, NULL}};
    if (have_dash)
        frames[1] = (mmm_img_u8_t){dash.width, dash.height, dash.stride, 3, dash.data};
    mmm_box_config_t c;
    mmm_box_config_default(&c);
    c.cfg_path = g_cfg;
    c.weights_path = g_weights;
    mmm_box_t whole, part, other;
    void *m0 = NULL, *m1 = NULL, *m2 = NULL;
    assert_int_equal(init_box(&whole, &c, &m0), MMM_OK);
    static const uint32_t ks[2] = {2, 4};
    for (int ki = 0; ki < 2; ki++) {
        mmm_box_config_t cs = c;
        cs.split_layers = ks[ki];
        cs.split_bufs = 2;
        assert_int_equal(init_box(&part, &cs, &m1), MMM_OK);
        cs.split_bufs = 0; /* backs only */
        assert_int_equal(init_box(&other, &cs, &m2), MMM_OK);
        for (int f = 0; f < (have_dash ? 2 : 1); f++) {
            mmm_box_det_t a[MMM_BOX_MAX_PER_FRAME], b[MMM_BOX_MAX_PER_FRAME],
                o[MMM_BOX_MAX_PER_FRAME];
            uint32_t na = 0, nb = 0, no = 0;
            mmm_box_stats_t sb, so;
            memset(&sb, 0, sizeof sb);
            memset(&so, 0, sizeof so);
            assert_int_equal(mmm_box_detect(&whole, &frames[f], a, &na), MMM_OK);
            assert_int_equal(mmm_box_front(&part, &frames[f], (uint32_t)f), MMM_OK);
            assert_int_equal(mmm_box_detect_mid_counted(&part, &part, (uint32_t)f, b, &nb, &sb),
                             MMM_OK);
            assert_int_equal(mmm_box_detect_mid_counted(&other, &part, (uint32_t)f, o, &no, &so),
                             MMM_OK);
            print_message("split %u, frame %d (%ux%u): %u boxes whole, %u split, %u on "
                          "another back\n", ks[ki], f, frames[f].width, frames[f].height, na, nb,
                          no);
            assert_true(f == 0 || na >= 1);
            assert_int_equal(na, nb);
            assert_int_equal(na, no);
            assert_memory_equal(a, b, na * sizeof a[0]);
            assert_memory_equal(a, o, na * sizeof a[0]);
            assert_int_equal(sb.frames_detected, 1);
            assert_int_equal(sb.boxes, na);
            /* mmm_box_detect on a split object (its whole network released): front + back */
            uint32_t nw = 0;
            assert_int_equal(mmm_box_detect(&part, &frames[f], b, &nw), MMM_OK);
            assert_int_equal(nw, na);
            assert_memory_equal(a, b, na * sizeof a[0]);
        }
        /* buffer out of range; a buffer never filled; a front on an object without buffers */
        mmm_box_det_t d[MMM_BOX_MAX_PER_FRAME];
        uint32_t nd = 0;
        mmm_box_stats_t st;
        memset(&st, 0, sizeof st);
        assert_int_equal(mmm_box_front(&part, &frames[0], 2), MMM_E_INVAL);
        assert_int_equal(mmm_box_front(&other, &frames[0], 0), MMM_E_INVAL);
        assert_int_equal(mmm_box_detect_mid_counted(&part, &other, 0, d, &nd, &st), MMM_E_INVAL);
        assert_int_equal(mmm_box_front(&whole, &frames[0], 0), MMM_E_INVAL); /* not split */
        mmm_box_fini(&part);
        mmm_box_fini(&other);
        free(m1);
        free(m2);
    }
    /* layer 20 of tiny YOLO (a route) reads layer 8: no front of 9 or more layers; layer 11
     * is a stride-1 pool; 0 layers is no split */
    static const uint32_t bad[3] = {9, 12, 0};
    mmm_cv_dnn_t *dn = NULL;
    assert_int_equal(mmm_cv_dnn_create(g_cfg, g_weights, 256, 64, &dn), MMM_OK);
    for (int k = 0; k < 3; k++)
        assert_int_equal(mmm_cv_dnn_split(dn, g_cfg, g_weights, bad[k], 1), MMM_E_INVAL);
    assert_int_equal(mmm_cv_dnn_front(dn, &frames[0], 0), MMM_E_INVAL); /* still whole */
    assert_int_equal(mmm_cv_dnn_split(dn, g_cfg, "/nonexistent/w", 2, 1), MMM_E_IO);
    assert_int_equal(mmm_cv_dnn_split(dn, g_cfg, g_weights, 2, 1), MMM_OK);
    assert_int_equal(mmm_cv_dnn_split(dn, g_cfg, g_weights, 2, 1), MMM_E_INVAL); /* once */
    float cls[80];
    mmm_cv_dnn_heads_t hs;
    assert_int_equal(mmm_cv_dnn_class_scores(dn, &frames[0], cls, 80), MMM_E_INVAL);
    assert_int_equal(mmm_cv_dnn_head_shapes(dn, W, H, &hs), MMM_E_INVAL);
    mmm_cv_dnn_destroy(dn);
    mmm_box_fini(&whole);
    free(m0);
    free(drawn);
    if (have_dash)
        free(dash.data);
}

static void test_box_input_keeps_aspect(void **state)
{
    (void)state;
    uint32_t w = 0, h = 0;
    mmm_cv_dnn_input_size(256, 1, 640, 480, &w, &h);
    assert_true(w == 256 && h == 192);
    mmm_cv_dnn_input_size(256, 1, 960, 540, &w, &h); /* 144 up to a multiple of 32 */
    assert_true(w == 256 && h == 160);
    mmm_cv_dnn_input_size(256, 1, 480, 640, &w, &h);
    assert_true(w == 192 && h == 256);
    mmm_cv_dnn_input_size(256, 1, 4000, 10, &w, &h); /* at least 32 */
    assert_true(w == 256 && h == 32);
    mmm_cv_dnn_input_size(256, 1, 300, 300, &w, &h);
    assert_true(w == 256 && h == 256);
    mmm_cv_dnn_input_size(256, 0, 640, 480, &w, &h);
    assert_true(w == 256 && h == 256);
}

static float box_iou(const mmm_box_det_t *a, const mmm_box_det_t *b)
{
    float x0 = fmaxf(a->x_px, b->x_px), y0 = fmaxf(a->y_px, b->y_px);
    float x1 = fminf(a->x_px + a->w_px, b->x_px + b->w_px);
    float y1 = fminf(a->y_px + a->h_px, b->y_px + b->h_px);
    float in = fmaxf(0.0f, x1 - x0) * fmaxf(0.0f, y1 - y0);
    return in / (a->w_px * a->h_px + b->w_px * b->h_px - in);
}

/* The aspect-keeping input (the default) finds the same strongest object as the square one. */
static void test_box_yolo_aspect_finds_same_object(void **state)
{
    (void)state;
    mmm_img_u8_mut_t img;
    if (!dashcam_frame(&img))
        skip();
    mmm_img_u8_t v = {img.width, img.height, img.stride, 3, img.data};
    mmm_box_det_t det[2][MMM_BOX_MAX_PER_FRAME];
    uint32_t n[2] = {0, 0};
    for (uint32_t keep = 0; keep <= 1; keep++) {
        mmm_box_config_t c;
        mmm_box_config_default(&c);
        c.cfg_path = g_cfg;
        c.weights_path = g_weights;
        c.keep_aspect = keep;
        mmm_box_t b;
        void *mem = NULL;
        assert_int_equal(init_box(&b, &c, &mem), MMM_OK);
        assert_int_equal(mmm_box_detect(&b, &v, det[keep], &n[keep]), MMM_OK);
        mmm_box_fini(&b);
        free(mem);
    }
    assert_true(n[0] >= 1 && n[1] >= 1);
    float best = 0.0f; /* the square input's strongest box, matched among the others */
    for (uint32_t i = 0; i < n[1]; i++)
        best = fmaxf(best, box_iou(&det[0][0], &det[1][i]));
    print_message("dashcam %ux%u: %u boxes square, %u keeping aspect; strongest IoU %.2f\n",
                  img.width, img.height, n[0], n[1], best);
    assert_true(best >= 0.5f);
    free(img.data);
}

static void offer(mmm_box_t *b, int64_t utime, int n)
{
    mmm_msg_boxes_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime;
    m.nboxes = n;
    for (int i = 0; i < n; i++) {
        m.boxes[i].x_px = 10.0f * (float)i;
        m.boxes[i].y_px = 5;
        m.boxes[i].w_px = 8;
        m.boxes[i].h_px = 8;
        m.boxes[i].score = 1;
        m.boxes[i].class_id = i;
    }
    assert_int_equal(mmm_box_offer(b, &m), MMM_OK);
}

static void test_box_lcm_matches_by_utime(void **state)
{
    (void)state;
    mmm_box_config_t c;
    mmm_box_config_default(&c);
    c.kind = MMM_BOX_LCM;
    c.ring_len = 4;
    mmm_box_t b;
    void *mem = NULL;
    assert_int_equal(init_box(&b, &c, &mem), MMM_OK);
    mmm_box_det_t det[MMM_BOX_MAX_PER_FRAME];
    uint32_t n = 9;
    assert_false(mmm_box_ready(&b, 100));
    offer(&b, 100, 2);
    offer(&b, 150, 1); /* a frame never seen */
    offer(&b, 200, 3);
    assert_true(mmm_box_ready(&b, 100));
    assert_int_equal(mmm_box_take(&b, 100, det, &n), MMM_OK);
    assert_int_equal(n, 2);
    MMM_ASSERT_NEAR(det[1].x_px, 10, 0);
    assert_int_equal(mmm_box_take(&b, 200, det, &n), MMM_OK); /* 150 is passed: unmatched */
    assert_int_equal(n, 3);
    assert_int_equal(mmm_box_stats(&b)->boxes_unmatched, 1);
    assert_int_equal(mmm_box_take(&b, 300, det, &n), MMM_OK); /* no entry */
    assert_int_equal(n, 0);
    assert_int_equal(mmm_box_stats(&b)->frames_no_boxes, 1);
    offer(&b, 250, 1); /* older than the last frame (300): unmatched at once */
    assert_int_equal(mmm_box_stats(&b)->boxes_unmatched, 2);
    /* ring of 4: the 5th evicts the oldest (before: 400..700, after: 500..800) */
    for (int64_t t = 400; t <= 800; t += 100)
        offer(&b, t, 1);
    assert_int_equal(mmm_box_stats(&b)->boxes_unmatched, 3);
    assert_int_equal(mmm_box_take(&b, 400, det, &n), MMM_OK);
    assert_int_equal(n, 0);
    assert_int_equal(mmm_box_take(&b, 500, det, &n), MMM_OK);
    assert_int_equal(n, 1);
    mmm_msg_boxes_t bad;
    memset(&bad, 0, sizeof bad);
    bad.nboxes = 65;
    assert_int_equal(mmm_box_offer(&b, &bad), MMM_E_DECODE);
    mmm_box_reset(&b); /* 600..800 pending -> unmatched */
    assert_int_equal(mmm_box_stats(&b)->boxes_unmatched, 6);
    assert_false(mmm_box_ready(&b, 0));
    mmm_box_fini(&b);
    free(mem);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_box_rejects_invalid_config),
        cmocka_unit_test(test_box_missing_or_corrupt_model_is_clear_error),
        cmocka_unit_test(test_box_yolo_finds_objects_in_dashcam),
        cmocka_unit_test(test_box_split_network_same_boxes),
        cmocka_unit_test(test_box_input_keeps_aspect),
        cmocka_unit_test(test_box_yolo_aspect_finds_same_object),
        cmocka_unit_test(test_box_lcm_matches_by_utime),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
