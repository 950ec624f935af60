/* test_cnn.c - the CNN descriptor (shim cnn block) and the cnn / mmm-cnn classifiers. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include <lcm/eventlog.h>

#include "mmm_cnntool.h"
#include "mmm_loc_fixture.h"
#include "mmm_msg_image_t.h"
#include "mmm_test_log.h"
#include "mmm_test.h"
#include "mmm_cv_dnn.h"
#include "mmm_cv_img.h"
#include "mmm_map.h"
#include "mmm_vpc.h"
#include "mmm_vpc_cnn.h"
#include "mmm_vpc_cnn_internal.h"

static char g_cfg[1024], g_weights[1024];

static int have_model(void)
{
    snprintf(g_cfg, sizeof g_cfg, "%s/models/yolov3-tiny.cfg", MMM_SOURCE_DIR);
    snprintf(g_weights, sizeof g_weights, "%s/models/yolov3-tiny.weights", MMM_SOURCE_DIR);
    FILE *a = fopen(g_cfg, "rb"), *b = fopen(g_weights, "rb");
    int ok = a && b;
    if (a)
        fclose(a);
    if (b)
        fclose(b);
    return ok;
}

#define SKIP_NO_MODEL()                                                                    \
    do {                                                                                   \
        if (!have_model()) {                                                               \
            print_message("skip: models/yolov3-tiny.* absent (tools/setup.sh fetches them)\n"); \
            skip();                                                                        \
        }                                                                                  \
    } while (0)

static float dot(const float *a, const float *b, uint32_t n)
{
    double s = 0;
    for (uint32_t k = 0; k < n; k++)
        s += (double)a[k] * b[k];
    return (float)s;
}

static mmm_cv_cnn_t *make_net(void)
{
    mmm_cv_cnn_params_t p = mmm_cv_cnn_params_default();
    mmm_cv_cnn_t *c = NULL;
    assert_int_equal(mmm_cv_cnn_create(g_cfg, g_weights, &p, &c), MMM_OK);
    return c;
}

static void test_cnn_descriptor_has_layer_dim_and_unit_norm(void **state)
{
    (void)state;
    SKIP_NO_MODEL();
    mmm_cv_cnn_t *c = make_net();
    /* leaky_11 has 512 channels; 2 x 2 grid */
    assert_int_equal(mmm_cv_cnn_dim(c), 512 * 4);
    assert_string_equal(mmm_cv_cnn_get_params(c)->layer, "leaky_11");
    char name[64];
    uint32_t n = mmm_cv_cnn_layer_name(c, 0, name, sizeof name);
    assert_true(n > 20);
    assert_string_equal(name, "conv_0");
    static uint8_t img[LF_W * LF_H];
    lf_texture(img, 7);
    mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, img};
    float *d = calloc(mmm_cv_cnn_dim(c) + 1, sizeof(float));
    d[mmm_cv_cnn_dim(c)] = 12345.0f; /* guard */
    assert_int_equal(mmm_cv_cnn_describe(c, &v, NULL, d, mmm_cv_cnn_dim(c) + 1), MMM_OK);
    MMM_ASSERT_NEAR(dot(d, d, mmm_cv_cnn_dim(c)), 1.0, 1e-4);
    assert_true(d[mmm_cv_cnn_dim(c)] == 12345.0f);
    for (uint32_t k = 0; k < mmm_cv_cnn_dim(c); k++)
        assert_true(isfinite(d[k]));
    /* too small an output buffer, an empty crop, a 2-channel view are refused */
    assert_int_equal(mmm_cv_cnn_describe(c, &v, NULL, d, mmm_cv_cnn_dim(c) - 1), MMM_E_INVAL);
    int32_t outside[4] = {LF_W + 5, 0, 10, 10};
    assert_int_equal(mmm_cv_cnn_describe(c, &v, outside, d, mmm_cv_cnn_dim(c)), MMM_E_INVAL);
    mmm_img_u8_t two = {LF_W / 2, LF_H, LF_W, 2, img};
    assert_int_equal(mmm_cv_cnn_describe(c, &two, NULL, d, mmm_cv_cnn_dim(c)), MMM_E_INVAL);
    free(d);
    mmm_cv_cnn_destroy(c);
}

static void test_cnn_same_image_is_deterministic_cosine_one(void **state)
{
    (void)state;
    SKIP_NO_MODEL();
    mmm_cv_cnn_t *c = make_net(), *c2 = make_net();
    uint32_t n = mmm_cv_cnn_dim(c);
    static uint8_t img[LF_W * LF_H], other[LF_W * LF_H];
    lf_texture(img, 11);
    lf_texture(other, 12);
    mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, img}, w = {LF_W, LF_H, LF_W, 1, other};
    float *a = malloc(n * sizeof(float)), *b = malloc(n * sizeof(float));
    assert_int_equal(mmm_cv_cnn_describe(c, &v, NULL, a, n), MMM_OK);
    assert_int_equal(mmm_cv_cnn_describe(c, &w, NULL, b, n), MMM_OK); /* another image between */
    assert_int_equal(mmm_cv_cnn_describe(c2, &v, NULL, b, n), MMM_OK); /* a second instance */
    assert_memory_equal(a, b, n * sizeof(float));
    assert_int_equal(mmm_cv_cnn_describe(c, &v, NULL, b, n), MMM_OK);
    assert_memory_equal(a, b, n * sizeof(float));
    MMM_ASSERT_NEAR(dot(a, b, n), 1.0, 1e-5);
    /* gray and the same gray as BGR give the same descriptor */
    uint8_t *bgr = malloc((size_t)LF_W * LF_H * 3);
    for (size_t k = 0; k < (size_t)LF_W * LF_H; k++)
        bgr[3 * k] = bgr[3 * k + 1] = bgr[3 * k + 2] = img[k];
    mmm_img_u8_t vb = {LF_W, LF_H, LF_W * 3, 3, bgr};
    assert_int_equal(mmm_cv_cnn_describe(c, &vb, NULL, b, n), MMM_OK);
    MMM_ASSERT_NEAR(dot(a, b, n), 1.0, 1e-5);
    free(bgr);
    free(a);
    free(b);
    mmm_cv_cnn_destroy(c);
    mmm_cv_cnn_destroy(c2);
}

/* one pass, several regions: the whole-image region equals mmm_cv_cnn_describe(NULL); a
 * region of the image is closer to the same region of the same image than to it in an
 * unrelated one; an empty region is refused */
static void test_cnn_regions_from_one_pass(void **state)
{
    (void)state;
    SKIP_NO_MODEL();
    mmm_cv_cnn_t *c = make_net();
    uint32_t n = mmm_cv_cnn_dim(c);
    static uint8_t img[LF_W * LF_H], other[LF_W * LF_H];
    lf_texture(img, 31);
    lf_texture(other, 32);
    mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, img}, w = {LF_W, LF_H, LF_W, 1, other};
    int32_t rois[8] = {0, 0, LF_W, LF_H, LF_W / 2, LF_H / 2, LF_W / 2, LF_H / 2};
    float *whole = malloc(n * sizeof(float)), *r = malloc(2 * n * sizeof(float)),
          *u = malloc(2 * n * sizeof(float));
    assert_int_equal(mmm_cv_cnn_describe(c, &v, NULL, whole, n), MMM_OK);
    assert_int_equal(mmm_cv_cnn_describe_regions(c, &v, rois, 2, r, n), MMM_OK);
    for (uint32_t k = 0; k < n; k++)
        MMM_ASSERT_NEAR(r[k], whole[k], 1e-6);
    MMM_ASSERT_NEAR(dot(r + n, r + n, n), 1.0, 1e-5);
    assert_int_equal(mmm_cv_cnn_describe_regions(c, &w, rois, 2, u, n), MMM_OK);
    assert_true(dot(r + n, r + n, n) > dot(r + n, u + n, n) + 0.02f);
    int32_t empty[4] = {LF_W + 5, 0, 10, 10};
    assert_int_equal(mmm_cv_cnn_describe_regions(c, &v, empty, 1, r, n), MMM_E_INVAL);
    assert_int_equal(mmm_cv_cnn_describe_regions(c, &v, rois, 2, r, n - 1), MMM_E_INVAL);
    free(whole);
    free(r);
    free(u);
    mmm_cv_cnn_destroy(c);
}

/* a crop shifted by 10 % of the image is closer to the image than an unrelated image */
static void test_cnn_shifted_crop_beats_unrelated_image(void **state)
{
    (void)state;
    SKIP_NO_MODEL();
    mmm_cv_cnn_t *c = make_net();
    uint32_t n = mmm_cv_cnn_dim(c);
    float *a = malloc(n * sizeof(float)), *s = malloc(n * sizeof(float)),
          *u = malloc(n * sizeof(float));
    /* synthetic textures */
    static uint8_t img[LF_W * LF_H], other[LF_W * LF_H];
    lf_texture(img, 21);
    lf_texture(other, 22);
    mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, img}, w = {LF_W, LF_H, LF_W, 1, other};
    int32_t a_roi[4] = {0, 0, LF_W * 9 / 10, LF_H * 9 / 10};
    int32_t s_roi[4] = {LF_W / 10, LF_H / 10, LF_W * 9 / 10, LF_H * 9 / 10};
    assert_int_equal(mmm_cv_cnn_describe(c, &v, a_roi, a, n), MMM_OK);
    assert_int_equal(mmm_cv_cnn_describe(c, &v, s_roi, s, n), MMM_OK);
    assert_int_equal(mmm_cv_cnn_describe(c, &w, a_roi, u, n), MMM_OK);
    print_message("synthetic: cos(crop, shifted crop) %.3f, cos(crop, unrelated) %.3f\n",
                  (double)dot(a, s, n), (double)dot(a, u, n));
    assert_true(dot(a, s, n) > dot(a, u, n) + 0.02f);
    /* real frames when the data is there: gardens_point day_left 0 vs 100 */
    const char *data = mmm_test_data_dir();
    if (data) {
        char p0[1024], p1[1024];
        snprintf(p0, sizeof p0, "%s/gardens_point/day_left/Image000.jpg", data);
        snprintf(p1, sizeof p1, "%s/gardens_point/day_left/Image100.jpg", data);
        mmm_img_u8_mut_t i0, i1;
        if (mmm_cv_imread(p0, 3, &i0) == MMM_OK && mmm_cv_imread(p1, 3, &i1) == MMM_OK) {
            mmm_img_u8_t r0 = {i0.width, i0.height, i0.stride, 3, i0.data};
            mmm_img_u8_t r1 = {i1.width, i1.height, i1.stride, 3, i1.data};
            int32_t ra[4] = {0, 0, (int32_t)i0.width * 9 / 10, (int32_t)i0.height * 9 / 10};
            int32_t rs[4] = {(int32_t)i0.width / 10, (int32_t)i0.height / 10, ra[2], ra[3]};
            assert_int_equal(mmm_cv_cnn_describe(c, &r0, ra, a, n), MMM_OK);
            assert_int_equal(mmm_cv_cnn_describe(c, &r0, rs, s, n), MMM_OK);
            assert_int_equal(mmm_cv_cnn_describe(c, &r1, ra, u, n), MMM_OK);
            print_message("gardens_point: cos(crop, shifted crop) %.3f, cos(crop, frame 100) "
                          "%.3f\n", (double)dot(a, s, n), (double)dot(a, u, n));
            assert_true(dot(a, s, n) > dot(a, u, n));
            free(i0.data);
            free(i1.data);
        }
    } else {
        print_message("note: ../shared/data absent: real-frame part skipped\n");
    }
    free(a);
    free(s);
    free(u);
    mmm_cv_cnn_destroy(c);
}

static void test_cnn_missing_or_corrupt_model_is_clear_error(void **state)
{
    (void)state;
    mmm_cv_cnn_params_t p = mmm_cv_cnn_params_default();
    mmm_cv_cnn_t *c = (mmm_cv_cnn_t *)&p; /* must be reset to NULL on failure */
    assert_int_equal(mmm_cv_cnn_create("/nonexistent/yolov3-tiny.cfg",
                                       "/nonexistent/yolov3-tiny.weights", &p, &c), MMM_E_IO);
    assert_null(c);
    SKIP_NO_MODEL();
    /* a truncated weights file: refused at create, not mid-run */
    char trunc[1024];
    snprintf(trunc, sizeof trunc, "%s/test_cnn_trunc.weights", mmm_test_tmp_dir());
    FILE *in = fopen(g_weights, "rb"), *out = fopen(trunc, "wb");
    assert_non_null(in);
    assert_non_null(out);
    static uint8_t buf[1 << 16];
    for (int k = 0; k < 16; k++) {
        size_t r = fread(buf, 1, sizeof buf, in);
        assert_int_equal(fwrite(buf, 1, r, out), r);
    }
    fclose(in);
    fclose(out);
    assert_int_equal(mmm_cv_cnn_create(g_cfg, trunc, &p, &c), MMM_E_DECODE);
    remove(trunc);
    /* unknown layer, a YOLO region output, a grid larger than the layer, bad params */
    snprintf(p.layer, sizeof p.layer, "%s", "no_such_layer");
    assert_int_equal(mmm_cv_cnn_create(g_cfg, g_weights, &p, &c), MMM_E_INVAL);
    snprintf(p.layer, sizeof p.layer, "%s", "yolo_16");
    assert_int_equal(mmm_cv_cnn_create(g_cfg, g_weights, &p, &c), MMM_E_INVAL);
    p = mmm_cv_cnn_params_default();
    p.input_px = 64; /* leaky_11 is 2 x 2 at 64 px: grid 4 does not fit */
    p.grid = 4;
    assert_int_equal(mmm_cv_cnn_create(g_cfg, g_weights, &p, &c), MMM_E_INVAL);
    p = mmm_cv_cnn_params_default();
    p.input_px = 250;
    assert_int_equal(mmm_cv_cnn_create(g_cfg, g_weights, &p, &c), MMM_E_INVAL);
    p = mmm_cv_cnn_params_default();
    p.pool = 7;
    assert_int_equal(mmm_cv_cnn_create(g_cfg, g_weights, &p, &c), MMM_E_INVAL);
}

static void test_cnn_shared_network_matches_own(void **state)
{
    (void)state;
    SKIP_NO_MODEL();
    mmm_cv_dnn_t *det = NULL;
    assert_int_equal(mmm_cv_dnn_create(g_cfg, g_weights, 256, 1000, &det), MMM_OK);
    mmm_cv_cnn_params_t p = mmm_cv_cnn_params_default();
    mmm_cv_cnn_t *shared = NULL, *own = make_net();
    assert_int_equal(mmm_cv_cnn_create_shared(det, &p, &shared), MMM_OK);
    uint32_t n = mmm_cv_cnn_dim(own);
    assert_int_equal(mmm_cv_cnn_dim(shared), n);
    static uint8_t img[LF_W * LF_H * 3];
    uint8_t gray[LF_W * LF_H];
    lf_texture(gray, 31);
    for (size_t k = 0; k < (size_t)LF_W * LF_H; k++)
        img[3 * k] = img[3 * k + 1] = img[3 * k + 2] = gray[k];
    mmm_img_u8_t v = {LF_W, LF_H, LF_W * 3, 3, img};
    float *a = malloc(n * sizeof(float)), *b = malloc(n * sizeof(float));
    mmm_cv_det_t dets[16];
    uint32_t nd, over;
    /* detector and descriptor alternate on one network */
    assert_int_equal(mmm_cv_dnn_detect(det, &v, 0.5f, 0.45f, dets, 16, &nd, &over), MMM_OK);
    assert_int_equal(mmm_cv_cnn_describe(shared, &v, NULL, a, n), MMM_OK);
    assert_int_equal(mmm_cv_dnn_detect(det, &v, 0.5f, 0.45f, dets, 16, &nd, &over), MMM_OK);
    assert_int_equal(mmm_cv_cnn_describe(own, &v, NULL, b, n), MMM_OK);
    MMM_ASSERT_NEAR(dot(a, b, n), 1.0, 1e-4);
    free(a);
    free(b);
    mmm_cv_cnn_destroy(shared);
    mmm_cv_cnn_destroy(own);
    mmm_cv_dnn_destroy(det);
}

static void test_cnn_crops_cover_the_image(void **state)
{
    (void)state;
    int32_t r[4 * MMM_VPC_CNN_MAX_CROPS];
    assert_int_equal(mmm_vpc_cnn_crops(960, 540, 0, r), 1);
    assert_int_equal(r[2], 960);
    assert_int_equal(mmm_vpc_cnn_crops(960, 540, 2, r), 5);
    /* whole image, then 2 x 2 crops of 2/3 size at 0 and 1/3 */
    assert_int_equal(r[4], 0);
    assert_int_equal(r[6], 640);
    assert_int_equal(r[7], 360);
    assert_int_equal(r[16], 320);
    assert_int_equal(r[17], 180);
    assert_int_equal(mmm_vpc_cnn_crops(960, 540, 4, r), 17);
    for (int k = 1; k < 17; k++) {
        assert_true(r[4 * k] >= 0 && r[4 * k] + r[4 * k + 2] <= 960);
        assert_true(r[4 * k + 1] >= 0 && r[4 * k + 1] + r[4 * k + 3] <= 540);
    }
    /* the multi-scale set: whole, 2 x 2 (640 wide), 3 x 3 (480), 4 x 4 (384), in that order */
    assert_int_equal(mmm_vpc_cnn_crops(960, 540, MMM_VPC_CNN_CROPS_MULTI, r), 30);
    assert_int_equal(r[4 * 1 + 2], 640);
    assert_int_equal(r[4 * 5 + 2], 480);
    assert_int_equal(r[4 * 14 + 2], 384);
    assert_int_equal(r[4 * 29 + 0] + r[4 * 29 + 2], 960);
    for (int k = 1; k < 30; k++) {
        assert_true(r[4 * k] >= 0 && r[4 * k] + r[4 * k + 2] <= 960);
        assert_true(r[4 * k + 1] >= 0 && r[4 * k + 1] + r[4 * k + 3] <= 540);
    }
    assert_int_equal(mmm_vpc_cnn_crops(960, 540, MMM_VPC_CNN_CROPS_MULTI + 1, r), 1);
}

/* the hand-made map of mmm_loc_fixture.h: image i (< 4) holds class i, box 20,20,280x200 */
typedef struct cnn_fix {
    lf_map_t f;
    mmm_map_t *map;
    mmm_cv_cnn_t *net;
    uint32_t dim;
    float *img_desc;   /* LF_NIMG * dim */
    float *proto;      /* LF_NCLS * dim: the class box crops */
    int32_t proto_class[LF_NCLS];
} cnn_fix_t;

static int fix_setup(void **state)
{
    if (!have_model()) {
        *state = NULL;
        return 0;
    }
    cnn_fix_t *x = calloc(1, sizeof *x);
    char path[1024], err[512];
    snprintf(path, sizeof path, "%s/test_cnn_map.mmmmap", mmm_test_tmp_dir());
    if (!x || lf_make_map(&x->f, path, 1.0) != 0 || mmm_map_read(path, &x->map, err, sizeof err))
        return -1;
    mmm_cv_cnn_params_t p = mmm_cv_cnn_params_default();
    if (mmm_cv_cnn_create(g_cfg, g_weights, &p, &x->net) != MMM_OK)
        return -1;
    x->dim = mmm_cv_cnn_dim(x->net);
    x->img_desc = malloc((size_t)LF_NIMG * x->dim * sizeof(float));
    x->proto = malloc((size_t)LF_NCLS * x->dim * sizeof(float));
    for (int i = 0; i < LF_NIMG; i++) {
        mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, x->f.img[i]};
        if (mmm_cv_cnn_describe(x->net, &v, NULL, x->img_desc + (size_t)i * x->dim, x->dim))
            return -1;
        if (i < LF_NCLS) {
            int32_t roi[4] = {20, 20, LF_W - 40, LF_H - 40};
            if (mmm_cv_cnn_describe(x->net, &v, roi, x->proto + (size_t)i * x->dim, x->dim))
                return -1;
            x->proto_class[i] = i;
        }
    }
    remove(path);
    *state = x;
    return 0;
}

static int fix_teardown(void **state)
{
    cnn_fix_t *x = *state;
    if (!x)
        return 0;
    mmm_cv_cnn_destroy(x->net);
    mmm_map_free(x->map);
    free(x->img_desc);
    free(x->proto);
    free(x);
    return 0;
}

static mmm_vpc_cnn_extra_t fix_extra(const cnn_fix_t *x)
{
    mmm_vpc_cnn_extra_t e = mmm_vpc_cnn_extra_default();
    e.net = x->net;
    e.dim = x->dim;
    e.image_desc = x->img_desc;
    e.nimages = LF_NIMG;
    e.proto = x->proto;
    e.proto_class = x->proto_class;
    e.nproto = LF_NCLS;
    return e;
}

static uint32_t argmax(const float *v, uint32_t n)
{
    uint32_t b = 0;
    for (uint32_t k = 1; k < n; k++)
        if (v[k] > v[b])
            b = k;
    return b;
}

static void test_cnn_vpc_ranks_the_query_image_first(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    mmm_vpc_cnn_extra_t e = fix_extra(x);
    mmm_vpc_config_t cfg = mmm_vpc_config_default();
    const mmm_vpc_ops_t *ops = mmm_vpc_find("cnn");
    assert_non_null(ops);
    assert_non_null(strstr(mmm_vpc_names(), "cnn"));
    /* without its data the classifier cannot serve */
    assert_int_equal(mmm_vpc_mem_size(ops, x->map, &cfg), 0);
    e.nimages = LF_NIMG - 1;
    cfg.extra = &e;
    assert_int_equal(mmm_vpc_mem_size(ops, x->map, &cfg), 0);
    e.nimages = LF_NIMG;
    e.temperature = 0;
    assert_int_equal(mmm_vpc_mem_size(ops, x->map, &cfg), 0);
    e.temperature = 0.02f;
    size_t need = mmm_vpc_mem_size(ops, x->map, &cfg);
    assert_true(need > 0);
    void *mem = malloc(need);
    mmm_vpc_t v;
    assert_int_equal(mmm_vpc_init(&v, ops, x->map, &cfg, mem, need - 1), MMM_E_NOMEM);
    assert_int_equal(mmm_vpc_init(&v, ops, x->map, &cfg, mem, need), MMM_OK);
    float scores[LF_NIMG];
    for (uint32_t i = 0; i < LF_NIMG; i++) {
        mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[i]}, NULL, 0, NULL};
        assert_int_equal(mmm_vpc_score(&v, &q, scores), MMM_OK);
        assert_int_equal(argmax(scores, LF_NIMG), i);
        MMM_ASSERT_NEAR(scores[i], 1.0, 1e-6);
        for (uint32_t j = 0; j < LF_NIMG; j++)
            assert_true(scores[j] >= 0 && scores[j] <= 1.0f);
    }
    assert_int_equal(mmm_vpc_model_bytes(&v), (size_t)LF_NIMG * x->dim * 4);
    mmm_vpc_fini(&v);
    free(mem);
}

static void test_cnn_mmmcnn_scores_the_class_images(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-cnn");
    assert_non_null(ops);
    mmm_vpc_config_t cfg = mmm_vpc_config_default();
    mmm_vpc_cnn_extra_t e = fix_extra(x);
    e.image_desc = NULL;
    cfg.extra = &e;
    /* a prototype of an unknown class makes the data unusable */
    int32_t bad[LF_NCLS] = {0, 1, 2, LF_NCLS};
    e.proto_class = bad;
    assert_int_equal(mmm_vpc_mem_size(ops, x->map, &cfg), 0);
    e.proto_class = x->proto_class;
    for (uint32_t grid = 0; grid <= 2; grid += 2) {
        e.crop_grid = grid;
        size_t need = mmm_vpc_mem_size(ops, x->map, &cfg);
        assert_true(need > 0);
        void *mem = malloc(need);
        mmm_vpc_t v;
        assert_int_equal(mmm_vpc_init(&v, ops, x->map, &cfg, mem, need), MMM_OK);
        float scores[LF_NIMG];
        for (uint32_t i = 0; i < LF_NCLS; i++) {
            mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[i]}, NULL, 0, NULL};
            assert_int_equal(mmm_vpc_score(&v, &q, scores), MMM_OK);
            assert_int_equal(argmax(scores, LF_NIMG), i);
            assert_true(scores[LF_NIMG - 1] == 0.0f); /* image 4 holds no class */
        }
        assert_int_equal(mmm_vpc_model_bytes(&v), (size_t)LF_NCLS * x->dim * 4 + LF_NCLS * 4 +
                                                      LF_NCLS * 4 + LF_NCLS * 4);
        mmm_vpc_fini(&v);
        free(mem);
    }
}

/* prototypes stored in the map file's proto fields are read back and used */
static void test_cnn_mmmcnn_uses_prototypes_from_the_map_file(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    float *rows[LF_NCLS];
    for (int c = 0; c < LF_NCLS; c++)
        rows[c] = x->proto + (size_t)c * x->dim;
    mmm_msg_map_t m = x->f.m;
    m.proto_dim = (int32_t)x->dim;
    m.nproto = LF_NCLS;
    m.proto_class = x->proto_class;
    m.proto = rows;
    char path[1024], err[512];
    snprintf(path, sizeof path, "%s/test_cnn_proto.mmmmap", mmm_test_tmp_dir());
    assert_int_equal(mmm_map_write(path, &m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    remove(path);
    assert_int_equal(map->m.nproto, LF_NCLS);
    assert_int_equal(map->m.proto_dim, (int32_t)x->dim);
    mmm_vpc_cnn_extra_t e = mmm_vpc_cnn_extra_default();
    e.net = x->net;
    e.dim = x->dim;
    mmm_vpc_config_t cfg = mmm_vpc_config_default();
    cfg.extra = &e;
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-cnn");
    size_t need = mmm_vpc_mem_size(ops, map, &cfg);
    assert_true(need > 0);
    /* the original fixture map has no prototypes: cannot serve */
    assert_int_equal(mmm_vpc_mem_size(ops, x->map, &cfg), 0);
    void *mem = malloc(need);
    mmm_vpc_t v;
    assert_int_equal(mmm_vpc_init(&v, ops, map, &cfg, mem, need), MMM_OK);
    float scores[LF_NIMG];
    mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[2]}, NULL, 0, NULL};
    assert_int_equal(mmm_vpc_score(&v, &q, scores), MMM_OK);
    assert_int_equal(argmax(scores, LF_NIMG), 2);
    mmm_vpc_fini(&v);
    free(mem);
    mmm_map_free(map);
}

/* One class held by all 5 fixture images, one prototype per image (that image's whole-image
 * descriptor, tagged with the image: map format 3). A query whose descriptor equals image
 * i's prototype ranks image i first with sigma 1 m (images 1 m apart); with sigma 0 the
 * class's score is flat over its images; either way the class's total is the same. */
static void test_cnn_mmmcnn_prototype_image_locates_within_class(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    mmm_msg_map_t m = x->f.m; /* the fixture's images (s = 0..4 m) and ORB descriptors */
    int32_t nent[LF_NIMG], inv[LF_NIMG], nimg[1] = {LF_NIMG}, ntraj[1] = {10};
    int32_t ndesc[1] = {m.ndesc};
    int16_t boxes[LF_NIMG][4];
    int16_t *brows[LF_NIMG];
    uint32_t codes[LF_NIMG] = {0};
    uint8_t packed[8] = {0};
    int32_t pclass[LF_NIMG], pimg[LF_NIMG];
    float *prow[LF_NIMG];
    for (int i = 0; i < LF_NIMG; i++) {
        nent[i] = 1;
        inv[i] = i;
        boxes[i][0] = 20;
        boxes[i][1] = 20;
        boxes[i][2] = LF_W - 40;
        boxes[i][3] = LF_H - 40;
        brows[i] = boxes[i];
        pclass[i] = 0;
        pimg[i] = i;
        prow[i] = x->img_desc + (size_t)i * x->dim;
    }
    /* the per-image prototypes are distinct (so the best match names one image) */
    for (int i = 0; i + 1 < LF_NIMG; i++)
        assert_true(dot(prow[i], prow[i + 1], x->dim) < 0.999f);
    m.image_nentries = nent;
    m.nclasses = 1;
    m.class_bits = (int32_t)mmm_map_class_bits(1);
    m.nentries = LF_NIMG;
    m.packed_bytes = (int32_t)mmm_map_packed_bytes(LF_NIMG, (uint32_t)m.class_bits);
    mmm_map_pack(codes, LF_NIMG, (uint32_t)m.class_bits, packed);
    m.packed_classes = packed;
    m.entry_box_px = brows;
    m.class_nimages = nimg;
    m.class_ntrajectories = ntraj;
    m.ninv = LF_NIMG;
    m.inv_images = inv;
    m.class_ndesc = ndesc;
    m.proto_dim = (int32_t)x->dim;
    m.nproto = LF_NIMG;
    m.proto_class = pclass;
    m.proto = prow;
    m.nproto_image = LF_NIMG;
    m.proto_image = pimg;
    char path[1024], err[512];
    snprintf(path, sizeof path, "%s/test_cnn_span.mmmmap", mmm_test_tmp_dir());
    assert_int_equal(mmm_map_write(path, &m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    remove(path);
    assert_int_equal(map->m.nproto_image, LF_NIMG);
    assert_int_equal(map->m.proto_image[3], 3);
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-cnn");
    mmm_vpc_cnn_extra_t e = mmm_vpc_cnn_extra_default();
    e.net = x->net;
    e.dim = x->dim;
    e.crop_grid = 0; /* the whole live image only: its descriptor = that image's prototype */
    const size_t img_bits = mmm_map_packed_bytes(LF_NIMG, mmm_map_class_bits(LF_NIMG));
    const size_t base = (size_t)LF_NIMG * x->dim * 4 + LF_NIMG * 4 + LF_NIMG * 4 + 1 * 4;
    float sc[LF_NIMG];
    /* passes 0, 1: class similarity = best prototype; 2, 3: the prototypes' mean (the
     * best prototype still names the image) */
    for (int pass = 0; pass < 4; pass++) {
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        e.class_sim = pass < 2 ? MMM_VPC_CNN_CLASS_MAX : MMM_VPC_CNN_CLASS_MEAN;
        cfg.src_sigma_m = pass % 2 == 0 ? 0.0f : 1.0f; /* before: evenly; after: located */
        cfg.extra = &e;
        size_t need = mmm_vpc_mem_size(ops, map, &cfg);
        assert_true(need > 0);
        void *mem = malloc(need);
        mmm_vpc_t v;
        assert_int_equal(mmm_vpc_init(&v, ops, map, &cfg, mem, need), MMM_OK);
        /* the map bytes count the extra prototypes and, when used, their image indices */
        assert_int_equal(mmm_vpc_model_bytes(&v), base + (pass % 2 == 0 ? 0 : img_bits));
        for (int i = 0; i < LF_NIMG; i++) {
            /* the descriptor of image i's prototype itself */
            assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, prow[i], 1, sc), MMM_OK);
            double sum = 0;
            for (int k = 0; k < LF_NIMG; k++) {
                assert_true(sc[k] >= 0);
                sum += sc[k];
            }
            /* the class contributes its weight (1: it is the best class) once per image */
            MMM_ASSERT_NEAR(sum, (double)LF_NIMG, 1e-4);
            if (pass % 2 == 0) {
                for (int k = 1; k < LF_NIMG; k++)
                    MMM_ASSERT_NEAR(sc[k], sc[0], 1e-6); /* flat over the class */
            } else {
                assert_int_equal(argmax(sc, LF_NIMG), (uint32_t)i);
                for (int k = 0; k < LF_NIMG; k++) /* falls off with the route distance */
                    if (k != i && abs(k - i) >= 2)
                        assert_true(sc[i] > 5.0f * sc[k]);
            }
        }
        /* the real path: the live image 3, whose descriptor equals image 3's prototype */
        mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[3]}, NULL, 0, NULL};
        assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
        if (pass % 2 == 0) {
            for (int k = 1; k < LF_NIMG; k++)
                MMM_ASSERT_NEAR(sc[k], sc[0], 1e-6);
        } else {
            assert_int_equal(argmax(sc, LF_NIMG), 3);
            assert_true(sc[3] > sc[2] && sc[3] > sc[4] && sc[2] > sc[1] && sc[4] > 0);
        }
        assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, prow[0], 0, sc), MMM_E_INVAL);
        mmm_vpc_fini(&v);
        free(mem);
    }
    /* extra.spread = peak: the class's weight (1, the best class) at its best prototype's
     * image, exp(-ds^2 / 2 sigma^2) around it (images 1 m apart, sigma 1 m), with no
     * rescaling to the class's image count (total: sum = 5, as above) */
    {
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        cfg.src_sigma_m = 1.0f;
        cfg.extra = &e;
        e.class_sim = MMM_VPC_CNN_CLASS_MAX;
        e.spread = MMM_VPC_CNN_SPREAD_PEAK + 1; /* unknown: refused */
        assert_int_equal(mmm_vpc_mem_size(ops, map, &cfg), 0);
        e.spread = MMM_VPC_CNN_SPREAD_PEAK;
        size_t need = mmm_vpc_mem_size(ops, map, &cfg);
        assert_true(need > 0);
        void *mem = malloc(need);
        mmm_vpc_t v;
        assert_int_equal(mmm_vpc_init(&v, ops, map, &cfg, mem, need), MMM_OK);
        assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, prow[2], 1, sc), MMM_OK);
        MMM_ASSERT_NEAR(sc[2], 1.0, 1e-5);
        MMM_ASSERT_NEAR(sc[1], exp(-0.5), 1e-5);
        MMM_ASSERT_NEAR(sc[3], exp(-0.5), 1e-5);
        MMM_ASSERT_NEAR(sc[0], exp(-2.0), 1e-5);
        MMM_ASSERT_NEAR(sc[4], exp(-2.0), 1e-5);
        mmm_vpc_fini(&v);
        free(mem);
        e.spread = MMM_VPC_CNN_SPREAD_TOTAL;
        /* the option */
        mmm_ct_opts_t o = mmm_ct_opts_default();
        char perr[256];
        assert_int_equal(o.spread, MMM_VPC_CNN_SPREAD_TOTAL);
        assert_int_equal(mmm_ct_opts_parse("spread=peak", &o, perr, sizeof perr), MMM_OK);
        assert_int_equal(o.spread, MMM_VPC_CNN_SPREAD_PEAK);
        assert_int_equal(mmm_ct_opts_parse("spread=total", &o, perr, sizeof perr), MMM_OK);
        assert_int_equal(o.spread, MMM_VPC_CNN_SPREAD_TOTAL);
        assert_int_equal(mmm_ct_opts_parse("spread=max", &o, perr, sizeof perr), MMM_E_INVAL);
    }
    /* extra.center: live descriptors carrying a shared shift towards image 0's prototype
     * (a traversal's light or season) all rank image 0 first on the raw cosine; centred on
     * their running mean, against the prototypes centred on theirs, each ranks its own image
     * first again once the mean has seen the traversal */
    {
        const uint32_t dim = x->dim;
        float *shifted = malloc((size_t)LF_NIMG * dim * sizeof(float));
        for (int i = 0; i < LF_NIMG; i++) {
            float *q = shifted + (size_t)i * dim;
            double n2 = 0;
            for (uint32_t j = 0; j < dim; j++) {
                q[j] = prow[i][j] + 3.0f * prow[0][j];
                n2 += (double)q[j] * q[j];
            }
            for (uint32_t j = 0; j < dim; j++)
                q[j] = (float)(q[j] / sqrt(n2));
        }
        int own[2] = {0, 0};
        for (uint32_t center = 0; center <= 1; center++) {
            e.center = center ? 40 : 0;
            mmm_vpc_config_t cfg = mmm_vpc_config_default();
            cfg.src_sigma_m = 1.0f;
            cfg.extra = &e;
            size_t need = mmm_vpc_mem_size(ops, map, &cfg);
            assert_true(need > 0);
            void *mem = malloc(need);
            mmm_vpc_t v;
            assert_int_equal(mmm_vpc_init(&v, ops, map, &cfg, mem, need), MMM_OK);
            for (int t = 0; t < 400; t++) { /* the traversal, 80 times over */
                int i = t % LF_NIMG;
                assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, shifted + (size_t)i * dim, 1,
                                                           sc),
                                 MMM_OK);
                if (t >= 400 - LF_NIMG && argmax(sc, LF_NIMG) == (uint32_t)i)
                    own[center]++;
            }
            mmm_vpc_fini(&v);
            free(mem);
        }
        e.center = 0;
        print_message("center: own image first on %d / %d shifted queries raw, %d centred\n",
                      own[0], LF_NIMG, own[1]);
        assert_true(own[0] <= 1); /* raw: image 0 wins everywhere (only its own query counts) */
        assert_int_equal(own[1], LF_NIMG);
        free(shifted);
    }
    /* an unknown class-similarity mode cannot serve */
    {
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        cfg.extra = &e;
        e.class_sim = 2;
        assert_int_equal(mmm_vpc_mem_size(ops, map, &cfg), 0);
        e.class_sim = MMM_VPC_CNN_CLASS_MAX;
    }
    /* the same prototypes through the extra (as mmm-eval computes them from the log): the
     * images are checked there, since no map parser saw them */
    e.proto = x->img_desc;
    e.proto_class = pclass;
    e.proto_image = pimg;
    e.nproto = LF_NIMG;
    mmm_vpc_config_t cfg = mmm_vpc_config_default();
    cfg.src_sigma_m = 1.0f;
    cfg.extra = &e;
    assert_true(mmm_vpc_mem_size(ops, map, &cfg) > 0);
    pimg[2] = LF_NIMG;
    assert_int_equal(mmm_vpc_mem_size(ops, map, &cfg), 0);
    pimg[2] = 2;
    mmm_map_free(map);
}

/* mmm_ct_protos / mmm-cnnproto: per-image prototypes of the class boxes in the map run's
 * frames, each tagged with its map image, capped per class (protos=) and in total
 * (maxprotos=). Map: class 0 in images 0..4, class 1 in images 1 and 2. */
typedef struct pt_map {
    mmm_msg_map_t m;
    int32_t nent[LF_NIMG], inv[7], nimg[2], ntraj[2], ndesc[2];
    uint32_t codes[7];
    uint8_t packed[4];
    int16_t boxes[7][4];
    int16_t *rows[7];
} pt_map_t;

static void pt_make(pt_map_t *t, const lf_map_t *f)
{
    memset(t, 0, sizeof *t);
    t->m = f->m;
    /* entries image after image: 0:{0} 1:{0,1} 2:{0,1} 3:{0} 4:{0} */
    const uint32_t codes[7] = {0, 0, 1, 0, 1, 0, 0};
    int k = 0;
    for (int i = 0; i < LF_NIMG; i++) {
        t->nent[i] = (i == 1 || i == 2) ? 2 : 1;
        for (int j = 0; j < t->nent[i]; j++, k++) {
            t->codes[k] = codes[k];
            int16_t b0[4] = {20, 20, LF_W - 40, LF_H - 40}, b1[4] = {0, 0, 160, 120};
            memcpy(t->boxes[k], codes[k] == 0 ? b0 : b1, sizeof b0);
            t->rows[k] = t->boxes[k];
        }
    }
    const int32_t inv[7] = {0, 1, 2, 3, 4, 1, 2};
    memcpy(t->inv, inv, sizeof inv);
    t->nimg[0] = 5;
    t->nimg[1] = 2;
    t->ntraj[0] = t->ntraj[1] = 10;
    t->ndesc[0] = f->m.ndesc;
    t->ndesc[1] = 0;
    mmm_map_pack(t->codes, 7, 1, t->packed);
    t->m.image_nentries = t->nent;
    t->m.nclasses = 2;
    t->m.class_bits = 1;
    t->m.nentries = 7;
    t->m.packed_bytes = (int32_t)mmm_map_packed_bytes(7, 1);
    t->m.packed_classes = t->packed;
    t->m.entry_box_px = t->rows;
    t->m.class_nimages = t->nimg;
    t->m.class_ntrajectories = t->ntraj;
    t->m.ninv = 7;
    t->m.inv_images = t->inv;
    t->m.class_ndesc = t->ndesc;
}

static void pt_expect(const mmm_map_t *map, mmm_cv_cnn_t *net, const char *opts,
                      uint32_t want_n, const int32_t *want_class, const int32_t *want_image,
                      const char *log_path)
{
    mmm_ct_opts_t o = mmm_ct_opts_default();
    char err[512];
    assert_int_equal(mmm_ct_opts_parse(opts, &o, err, sizeof err), MMM_OK);
    float *P = NULL;
    int32_t *PC = NULL, *PI = NULL;
    uint32_t np = 0, cw = 0;
    assert_int_equal(mmm_ct_protos(map, log_path, net, &o, &P, &PC, &PI, &np, &cw, err,
                                   sizeof err), MMM_OK);
    assert_int_equal(np, want_n);
    assert_int_equal(cw, 2);
    for (uint32_t p = 0; p < np; p++) {
        assert_int_equal(PC[p], want_class[p]);
        if (want_image) {
            assert_non_null(PI);
            assert_int_equal(PI[p], want_image[p]);
        }
        MMM_ASSERT_NEAR(dot(P + (size_t)p * mmm_cv_cnn_dim(net), P + (size_t)p * mmm_cv_cnn_dim(net),
                            mmm_cv_cnn_dim(net)), 1.0, 1e-4);
    }
    if (!want_image)
        assert_null(PI); /* class means: no image */
    free(P);
    free(PC);
    free(PI);
}

/* the map run: the 5 fixture images as CAMERA (GRAY) at the map images' utimes */
static void write_map_run(cnn_fix_t *x, const char *lpath)
{
    lcm_eventlog_t *log = lcm_eventlog_create(lpath, "w");
    assert_non_null(log);
    static uint8_t buf[LF_W * LF_H + 1024];
    for (int i = LF_NIMG - 1; i >= 0; i--) { /* out of route order on purpose */
        mmm_msg_image_t im;
        memset(&im, 0, sizeof im);
        im.utime = x->f.utime[i];
        im.width = LF_W;
        im.height = LF_H;
        im.row_stride = LF_W;
        im.pixelformat = MMM_PIXFMT_GRAY;
        im.size = LF_W * LF_H;
        im.data = x->f.img[i];
        int n = mmm_msg_image_t_encode(buf, 0, sizeof buf, &im);
        assert_true(n > 0);
        mmm_test_log_event(log, im.utime, "CAMERA", buf, n);
    }
    lcm_eventlog_destroy(log);
}

static void test_cnn_cnnproto_prototypes_tagged_and_capped(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    pt_map_t t;
    pt_make(&t, &x->f);
    char mpath[1024], lpath[1024], opath[1024], js[1024], err[512];
    snprintf(mpath, sizeof mpath, "%s/test_cnn_pt.mmmmap", mmm_test_tmp_dir());
    snprintf(lpath, sizeof lpath, "%s/test_cnn_pt.lcmlog", mmm_test_tmp_dir());
    snprintf(opath, sizeof opath, "%s/test_cnn_pt_out.mmmmap", mmm_test_tmp_dir());
    snprintf(js, sizeof js, "%s/test_cnn_pt.json", mmm_test_tmp_dir());
    assert_int_equal(mmm_map_write(mpath, &t.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(mpath, &map, err, sizeof err), MMM_OK);
    write_map_run(x, lpath);
    /* protos=0: every training crop, class after class, each class's in route order */
    const int32_t c_all[7] = {0, 0, 0, 0, 0, 1, 1}, i_all[7] = {0, 1, 2, 3, 4, 1, 2};
    pt_expect(map, x->net, "protos=0", 7, c_all, i_all, lpath);
    /* protos=2: the centres of 2 equal parts of each class (images 1, 3 of 0..4) */
    const int32_t c_2[4] = {0, 0, 1, 1}, i_2[4] = {1, 3, 1, 2};
    pt_expect(map, x->net, "protos=2", 4, c_2, i_2, lpath);
    /* protos=4: class 0 gets 4 of its 5 images */
    const int32_t c_4[6] = {0, 0, 0, 0, 1, 1}, i_4[6] = {0, 1, 3, 4, 1, 2};
    pt_expect(map, x->net, "protos=4", 6, c_4, i_4, lpath);
    /* a total budget: one common per-class cap, the largest that fits (2 + 2 <= 4; 3 + 2
     * <= 5, whose 3 of class 0 sit at the centres of thirds: images 0, 2, 4) */
    pt_expect(map, x->net, "protos=0,maxprotos=4", 4, c_2, i_2, lpath);
    const int32_t c_3[5] = {0, 0, 0, 1, 1}, i_3[5] = {0, 2, 4, 1, 2};
    pt_expect(map, x->net, "protos=0,maxprotos=5", 5, c_3, i_3, lpath);
    /* a budget below the class count still leaves every class one prototype */
    const int32_t c_1[2] = {0, 1}, i_1[2] = {2, 2};
    pt_expect(map, x->net, "protos=0,maxprotos=1", 2, c_1, i_1, lpath);
    /* protos=1 (the default): the class means, untagged */
    pt_expect(map, x->net, "protos=1", 2, c_1, NULL, lpath);
    pt_expect(map, x->net, "model=models", 2, c_1, NULL, lpath);
    /* class 0's prototype from image 2 is that image's class-box crop */
    {
        mmm_ct_opts_t o = mmm_ct_opts_default();
        assert_int_equal(mmm_ct_opts_parse("protos=4", &o, err, sizeof err), MMM_OK);
        float *P = NULL;
        int32_t *PC = NULL, *PI = NULL;
        uint32_t np = 0, cw = 0;
        assert_int_equal(mmm_ct_protos(map, lpath, x->net, &o, &P, &PC, &PI, &np, &cw, err,
                                       sizeof err), MMM_OK);
        MMM_ASSERT_NEAR(dot(P + (size_t)1 * x->dim, x->proto + (size_t)1 * x->dim, x->dim), 1.0,
                        1e-4); /* prototype 1 = class 0 in image 1 = the fixture's crop 1 */
        /* grow=100: each prototype pools its class box scaled about its centre, clipped to
         * the frame; class 1's box (the top-left quarter) becomes the whole image 1, so its
         * prototype is image 1's whole-image descriptor and no longer its box crop */
        {
            mmm_ct_opts_t og = mmm_ct_opts_default();
            assert_int_equal(mmm_ct_opts_parse("protos=4,grow=100", &og, err, sizeof err),
                             MMM_OK);
            float *G = NULL;
            int32_t *GC = NULL, *GI = NULL;
            uint32_t ng = 0, cg = 0;
            assert_int_equal(mmm_ct_protos(map, lpath, x->net, &og, &G, &GC, &GI, &ng, &cg, err,
                                           sizeof err), MMM_OK);
            assert_int_equal(ng, 6);
            assert_int_equal(GC[4], 1);
            assert_int_equal(GI[4], 1);
            float *whole = malloc((size_t)x->dim * sizeof *whole);
            assert_non_null(whole);
            mmm_img_u8_t v1 = {LF_W, LF_H, LF_W, 1, x->f.img[1]};
            assert_int_equal(mmm_cv_cnn_describe(x->net, &v1, NULL, whole, x->dim), MMM_OK);
            MMM_ASSERT_NEAR(dot(G + (size_t)4 * x->dim, whole, x->dim), 1.0, 1e-4);
            assert_true(dot(P + (size_t)4 * x->dim, whole, x->dim) < 0.999);
            free(whole);
            free(P);
            free(PC);
            free(PI);
            free(G);
            free(GC);
            free(GI);
            /* below 1 or not a number: refused */
            assert_int_equal(mmm_ct_opts_parse("grow=0.5", &og, err, sizeof err), MMM_E_INVAL);
            assert_int_equal(mmm_ct_opts_parse("grow=x", &og, err, sizeof err), MMM_E_INVAL);
        }
        /* no box of training size: a clear error */
        assert_int_equal(mmm_ct_opts_parse("minbox=1000", &o, err, sizeof err), MMM_OK);
        assert_int_equal(mmm_ct_protos(map, lpath, x->net, &o, &P, &PC, &PI, &np, &cw, err,
                                       sizeof err), MMM_E_DECODE);
        assert_non_null(strstr(err, "no class box"));
    }
    /* the program: a format-3 map whose prototypes carry their images */
    int rc = mmm_test_sh("'%s/mmm-cnnproto' -q --map '%s' --map-log '%s' -o '%s' "
                         "--cnn model='%s/models',protos=2 > '%s'", mmm_test_bin_dir(), mpath,
                         lpath, opath, MMM_SOURCE_DIR, js);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_test_sh("grep -q '\"prototypes\":4,\"tagged\":true' '%s'", js), 0);
    mmm_map_t *out = NULL;
    assert_int_equal(mmm_map_read(opath, &out, err, sizeof err), MMM_OK);
    assert_int_equal(out->m.format_version, MMM_MAP_FORMAT_VERSION);
    assert_int_equal(out->m.nproto, 4);
    assert_int_equal(out->m.nproto_image, 4);
    for (int p = 0; p < 4; p++) {
        assert_int_equal(out->m.proto_class[p], c_2[p]);
        assert_int_equal(out->m.proto_image[p], i_2[p]);
    }
    /* format 4: the map records the prototypes' descriptor (the program's defaults here:
     * crops pooled from one pass of the whole image, 1 x 1 grid) */
    assert_string_equal(out->m.cnn_layer, "leaky_11");
    assert_int_equal(out->m.cnn_input_px, 256);
    assert_int_equal(out->m.cnn_pool, (int32_t)MMM_CV_CNN_POOL_MAX + MMM_MAP_CNN_POOL_CONTEXT);
    assert_int_equal(out->m.cnn_grid, 1);
    mmm_map_free(out);
    /* the paper's prototypes: each crop alone, 2 x 2 */
    rc = mmm_test_sh("'%s/mmm-cnnproto' -q --map '%s' --map-log '%s' -o '%s' "
                     "--cnn model='%s/models',protos=2,context=0,grid=2 > /dev/null",
                     mmm_test_bin_dir(), mpath, lpath, opath, MMM_SOURCE_DIR);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_map_read(opath, &out, err, sizeof err), MMM_OK);
    assert_int_equal(out->m.cnn_pool, (int32_t)MMM_CV_CNN_POOL_MAX);
    assert_int_equal(out->m.cnn_grid, 2);
    mmm_map_free(out);
    /* prototypes made at input 160: mmm-cnn then describes live crops at 160 too, whatever
     * it was asked; with mapprotos=0 it recomputes prototypes with what it was asked */
    rc = mmm_test_sh("'%s/mmm-cnnproto' -q --map '%s' --map-log '%s' -o '%s' "
                     "--cnn model='%s/models',input=160 > /dev/null", mmm_test_bin_dir(), mpath,
                     lpath, opath, MMM_SOURCE_DIR);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_map_read(opath, &out, err, sizeof err), MMM_OK);
    assert_int_equal(out->m.cnn_input_px, 160);
    {
        mmm_ct_opts_t o = mmm_ct_opts_default();
        snprintf(o.model_dir, sizeof o.model_dir, "%s/models", MMM_SOURCE_DIR);
        o.use_cache = 0;
        assert_int_equal(o.net.input_px, 256);
        mmm_ct_t *ct = NULL;
        assert_int_equal(mmm_ct_create("mmm-cnn", out, opath, NULL, &o, &ct, err, sizeof err),
                         MMM_OK);
        assert_int_equal(mmm_cv_cnn_get_params(ct->net)->input_px, 160);
        assert_int_equal(mmm_cv_cnn_get_params(ct->net)->roi_context, 1); /* as the map */
        assert_int_equal(ct->extra.one_pass, 1);
        assert_int_equal(ct->nproto, (uint32_t)out->m.nproto);
        mmm_ct_destroy(ct);
        o.map_protos = 0;
        assert_int_equal(mmm_ct_create("mmm-cnn", out, opath, lpath, &o, &ct, err, sizeof err),
                         MMM_OK);
        assert_int_equal(mmm_cv_cnn_get_params(ct->net)->input_px, 256);
        mmm_ct_destroy(ct);
    }
    mmm_map_free(out);
    assert_int_equal(mmm_test_sh("'%s/mmm-cnnproto' --map '%s' --map-log '%s' -o '%s' "
                                 "--cnn protos=x 2>/dev/null", mmm_test_bin_dir(), mpath, lpath,
                                 opath), 2);
    mmm_map_free(map);
    remove(mpath);
    remove(lpath);
    remove(opath);
    remove(js);
}

/* align=G (mmm-cnnproto): the prototype region is the live crop of crops=G that best covers
 * the grown box. 640 x 480 with crops=5: whole, 2 x 2 of 426 x 320 at 0 / 213, 3 x 3 of
 * 320 x 240 at 0 / 160 / 320, 4 x 4 of 256 x 192 at 0 / 128 / ... */
static void test_cnn_align_region_picks_the_best_covering_crop(void **state)
{
    (void)state;
    int32_t out[4];
    const int32_t whole[4] = {0, 0, 640, 480}, br[4] = {320, 240, 320, 240},
                  tl[4] = {0, 0, 256, 192}, big[4] = {10, 10, 400, 300};
    assert_int_equal(mmm_ct_align_region(640, 480, 5, whole, out), 0);
    assert_int_equal(out[2], 640);
    /* the bottom-right 3 x 3 crop exactly: index 1 + 4 + (2 * 3 + 2) */
    assert_int_equal(mmm_ct_align_region(640, 480, 5, br, out), 13);
    assert_int_equal(out[0], 320);
    assert_int_equal(out[1], 240);
    assert_int_equal(out[2], 320);
    assert_int_equal(out[3], 240);
    /* the top-left 4 x 4 crop: index 1 + 4 + 9 */
    assert_int_equal(mmm_ct_align_region(640, 480, 5, tl, out), 14);
    assert_int_equal(out[2], 256);
    assert_int_equal(out[3], 192);
    /* 400 x 300 near the corner: IoU 0.88 with the top-left 2 x 2 crop, 0.57 with the
     * 3 x 3 one, 0.39 with the whole image */
    assert_int_equal(mmm_ct_align_region(640, 480, 5, big, out), 1);
    assert_int_equal(out[0], 0);
    assert_int_equal(out[2], 426);
    assert_int_equal(out[3], 320);
    /* crops=2 has no 4 x 4: the top-left quarter goes to the 2 x 2 crop; grid 0 = whole */
    assert_int_equal(mmm_ct_align_region(640, 480, 2, tl, out), 1);
    assert_int_equal(mmm_ct_align_region(640, 480, 0, br, out), 0);
    assert_int_equal(out[3], 480);
    /* the option: 0..5, default 0 */
    mmm_ct_opts_t o = mmm_ct_opts_default();
    char err[256];
    assert_int_equal(o.align_grid, 0);
    assert_int_equal(mmm_ct_opts_parse("align=5", &o, err, sizeof err), MMM_OK);
    assert_int_equal(o.align_grid, 5);
    assert_int_equal(mmm_ct_opts_parse("align=6", &o, err, sizeof err), MMM_E_INVAL);
    assert_int_equal(mmm_ct_opts_parse("align=x", &o, err, sizeof err), MMM_E_INVAL);
}

/* mmm_ct_protos with align=2 on the fixture (320 x 240; crops=2: whole, 2 x 2 of 213 x 160):
 * class 1's box, the top-left quarter, becomes the top-left crop (IoU 0.56 against 0.25 for
 * the whole image), so its prototype is exactly that live crop's descriptor; class 0's box
 * (20, 20, 280 x 200; IoU 0.73 with the whole image) becomes the whole image. */
static void test_cnn_cnnproto_align_prototype_is_the_live_crop(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    pt_map_t t;
    pt_make(&t, &x->f);
    char mpath[1024], lpath[1024], err[512];
    snprintf(mpath, sizeof mpath, "%s/test_cnn_al.mmmmap", mmm_test_tmp_dir());
    snprintf(lpath, sizeof lpath, "%s/test_cnn_al.lcmlog", mmm_test_tmp_dir());
    assert_int_equal(mmm_map_write(mpath, &t.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(mpath, &map, err, sizeof err), MMM_OK);
    write_map_run(x, lpath);
    float *P[2] = {NULL, NULL};
    int32_t *PC[2] = {NULL, NULL}, *PI[2] = {NULL, NULL};
    uint32_t np[2] = {0, 0}, cw = 0;
    const char *opt[2] = {"protos=4", "protos=4,align=2"};
    for (int a = 0; a < 2; a++) {
        mmm_ct_opts_t o = mmm_ct_opts_default();
        assert_int_equal(mmm_ct_opts_parse(opt[a], &o, err, sizeof err), MMM_OK);
        assert_int_equal(mmm_ct_protos(map, lpath, x->net, &o, &P[a], &PC[a], &PI[a], &np[a],
                                       &cw, err, sizeof err), MMM_OK);
        assert_int_equal(np[a], 6); /* classes 0 0 0 0 1 1 in images 0 1 3 4 1 2 */
        assert_int_equal(PC[a][4], 1);
        assert_int_equal(PI[a][4], 1);
        assert_int_equal(PI[a][1], 1);
    }
    int32_t crops[4 * MMM_VPC_CNN_MAX_CROPS];
    assert_int_equal(mmm_vpc_cnn_crops(LF_W, LF_H, 2, crops), 5);
    float *live = malloc((size_t)x->dim * sizeof *live);
    assert_non_null(live);
    mmm_img_u8_t v1 = {LF_W, LF_H, LF_W, 1, x->f.img[1]};
    assert_int_equal(mmm_cv_cnn_describe(x->net, &v1, crops + 4, live, x->dim), MMM_OK);
    const float *al1 = P[1] + (size_t)4 * x->dim, *box1 = P[0] + (size_t)4 * x->dim;
    MMM_ASSERT_NEAR(dot(al1, live, x->dim), 1.0, 1e-4);
    assert_true(dot(box1, live, x->dim) < 0.999);
    /* class 0 in image 1: the whole image's descriptor */
    MMM_ASSERT_NEAR(dot(P[1] + (size_t)1 * x->dim, x->img_desc + (size_t)1 * x->dim, x->dim),
                    1.0, 1e-4);
    assert_true(dot(P[0] + (size_t)1 * x->dim, x->img_desc + (size_t)1 * x->dim, x->dim) <
                0.999);
    free(live);
    for (int a = 0; a < 2; a++) {
        free(P[a]);
        free(PC[a]);
        free(PI[a]);
    }
    mmm_map_free(map);
    remove(mpath);
    remove(lpath);
}

/* mmm_ct_bg_images: only images that hold no class and lie >= away images from every one
 * that does, evenly spaced (centres of n equal parts of them in route order), always the same.
 * Route of 20 images, classes in images 3, 4 and 10: with away 2 the eligible images are
 * 0 1 6 7 8 12 .. 19 (13); n = 4 takes ranks 1, 4, 8, 11 = images 1, 8, 15, 18. */
static void test_cnn_bg_images_away_from_classes(void **state)
{
    (void)state;
    enum { NI = 20 };
    int32_t nent[NI] = {0};
    nent[3] = 1;
    nent[4] = 2;
    nent[10] = 1;
    mmm_msg_map_t m;
    memset(&m, 0, sizeof m);
    m.nimages = NI;
    m.image_nentries = nent;
    int32_t out[NI], again[NI];
    uint32_t elig = 0;
    assert_int_equal(mmm_ct_bg_images(&m, 4, 2, out, &elig), 4);
    assert_int_equal(elig, 13);
    const int32_t want[4] = {1, 8, 15, 18};
    assert_memory_equal(out, want, sizeof want);
    assert_int_equal(mmm_ct_bg_images(&m, 4, 2, again, NULL), 4);
    assert_memory_equal(again, out, sizeof want); /* deterministic */
    /* every eligible image when n is larger, each at least 2 images from every class image */
    assert_int_equal(mmm_ct_bg_images(&m, 100, 2, out, &elig), 13);
    for (uint32_t k = 0; k < 13; k++) {
        assert_int_equal(nent[out[k]], 0);
        for (int j = 0; j < NI; j++)
            if (nent[j] > 0)
                assert_true(abs(out[k] - j) >= 2);
        if (k > 0)
            assert_true(out[k] > out[k - 1]);
    }
    /* away 3 drops 1, 6, 8 and 12 (distance 2 to a class image): 9 left */
    assert_int_equal(mmm_ct_bg_images(&m, 100, 3, out, &elig), 9);
    const int32_t want3[9] = {0, 7, 13, 14, 15, 16, 17, 18, 19};
    assert_memory_equal(out, want3, sizeof want3);
    /* away 0 or 1: every image without a class */
    assert_int_equal(mmm_ct_bg_images(&m, 100, 1, out, &elig), 17);
    assert_int_equal(mmm_ct_bg_images(&m, 100, 0, out, &elig), 17);
    /* no image qualifies: a class everywhere, or away longer than the route */
    assert_int_equal(mmm_ct_bg_images(&m, 4, 1000000, out, &elig), 0);
    assert_int_equal(elig, 0);
    for (int i = 0; i < NI; i++)
        nent[i] = 1;
    assert_int_equal(mmm_ct_bg_images(&m, 4, 2, out, &elig), 0);
    assert_int_equal(mmm_ct_bg_images(&m, 0, 2, out, NULL), 0);
}

/* A map of the 5 fixture images with class 0 in image 0 and class 1 in image 1 (boxes of
 * training size); images 2..4 hold no class, and 3, 4 lie >= 2 images from both. */
typedef struct bg_map {
    mmm_msg_map_t m;
    int32_t nent[LF_NIMG], inv[2], nimg[2], ntraj[2], ndesc[2];
    uint32_t codes[2];
    uint8_t packed[1];
    int16_t boxes[2][4];
    int16_t *rows[2];
} bg_map_t;

static void bg_make(bg_map_t *t, const lf_map_t *f)
{
    memset(t, 0, sizeof *t);
    t->m = f->m;
    t->nent[0] = t->nent[1] = 1;
    t->codes[0] = 0;
    t->codes[1] = 1;
    for (int k = 0; k < 2; k++) {
        const int16_t b0[4] = {20, 20, LF_W - 40, LF_H - 40};
        memcpy(t->boxes[k], b0, sizeof b0);
        t->rows[k] = t->boxes[k];
        t->inv[k] = k;
        t->nimg[k] = 1;
        t->ntraj[k] = 10;
    }
    t->ndesc[0] = f->m.ndesc;
    mmm_map_pack(t->codes, 2, 1, t->packed);
    t->m.image_nentries = t->nent;
    t->m.nclasses = 2;
    t->m.class_bits = 1;
    t->m.nentries = 2;
    t->m.packed_bytes = 1;
    t->m.packed_classes = t->packed;
    t->m.entry_box_px = t->rows;
    t->m.class_nimages = t->nimg;
    t->m.class_ntrajectories = t->ntraj;
    t->m.ninv = 2;
    t->m.inv_images = t->inv;
    t->m.class_ndesc = t->ndesc;
}

static double sum_of(const float *v, uint32_t n)
{
    double s = 0;
    for (uint32_t k = 0; k < n; k++)
        s += v[k];
    return s;
}

/* mmm-cnnproto bgprotos=N picks whole map images away from the classes (here 3 and 4) and
 * describes them as whole images; mmm-cnn then scores a frame equal to a background image
 * as "none of the classes" (all zero, the MCL's flat update) and one equal to a class crop
 * as that class; none=0 is the old behaviour, none=2 the soft one. */
static void test_cnn_mmmcnn_background_prototypes_say_none(void **state)
{
    cnn_fix_t *x = *state;
    if (!x) {
        print_message("skip: models/yolov3-tiny.* absent\n");
        skip();
    }
    bg_map_t t;
    bg_make(&t, &x->f);
    char mpath[1024], lpath[1024], opath[1024], js[1024], err[512];
    snprintf(mpath, sizeof mpath, "%s/test_cnn_bg.mmmmap", mmm_test_tmp_dir());
    snprintf(lpath, sizeof lpath, "%s/test_cnn_bg.lcmlog", mmm_test_tmp_dir());
    snprintf(opath, sizeof opath, "%s/test_cnn_bg_out.mmmmap", mmm_test_tmp_dir());
    snprintf(js, sizeof js, "%s/test_cnn_bg.json", mmm_test_tmp_dir());
    assert_int_equal(mmm_map_write(mpath, &t.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(mpath, &map, err, sizeof err), MMM_OK);
    write_map_run(x, lpath);
    const uint32_t dim = x->dim;
    /* the library: bgprotos=1 takes the centre of {3, 4} (rank 1: image 4), 2 both, and
     * each is the whole image's descriptor (the fixture net's settings) */
    {
        mmm_ct_opts_t o = mmm_ct_opts_default();
        float *B = NULL;
        int32_t *BI = NULL;
        uint32_t nb = 7;
        assert_int_equal(mmm_ct_bg_protos(map, lpath, x->net, &o, &B, &BI, &nb, err,
                                          sizeof err), MMM_OK);
        assert_int_equal(nb, 0); /* default: none */
        assert_null(B);
        assert_int_equal(mmm_ct_opts_parse("bgprotos=1", &o, err, sizeof err), MMM_OK);
        assert_int_equal(mmm_ct_bg_protos(map, lpath, x->net, &o, &B, &BI, &nb, err,
                                          sizeof err), MMM_OK);
        assert_int_equal(nb, 1);
        assert_int_equal(BI[0], 4);
        MMM_ASSERT_NEAR(dot(B, x->img_desc + (size_t)4 * dim, dim), 1.0, 1e-4);
        free(B);
        free(BI);
        assert_int_equal(mmm_ct_opts_parse("bgprotos=5,bgaway=1", &o, err, sizeof err), MMM_OK);
        assert_int_equal(mmm_ct_bg_protos(map, lpath, x->net, &o, &B, &BI, &nb, err,
                                          sizeof err), MMM_OK);
        assert_int_equal(nb, 3); /* images 2, 3, 4 */
        for (uint32_t b = 0; b < nb; b++) {
            assert_int_equal(BI[b], (int32_t)(2 + b));
            MMM_ASSERT_NEAR(dot(B + (size_t)b * dim, x->img_desc + (size_t)(2 + b) * dim, dim),
                            1.0, 1e-4);
        }
        free(B);
        free(BI);
        assert_int_equal(mmm_ct_opts_parse("none=3", &o, err, sizeof err), MMM_E_INVAL);
    }
    /* the program, with the fixture net's settings (each crop alone, 2 x 2): class
     * prototypes from images 0 and 1, background ones from images 3 and 4 */
    int rc = mmm_test_sh("'%s/mmm-cnnproto' -q --map '%s' --map-log '%s' -o '%s' "
                         "--cnn model='%s/models',protos=0,context=0,grid=2,bgprotos=2 > '%s'",
                         mmm_test_bin_dir(), mpath, lpath, opath, MMM_SOURCE_DIR, js);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_test_sh("grep -q '\"bg_protos\":2,\"bg_away\":2,\"nbg_proto\":2,"
                                 "\"bg_proto_bytes\":%u,' '%s'", 2 * dim * 4, js), 0);
    mmm_map_t *out = NULL;
    assert_int_equal(mmm_map_read(opath, &out, err, sizeof err), MMM_OK);
    assert_int_equal(out->m.format_version, MMM_MAP_FORMAT_VERSION);
    assert_int_equal(out->m.nproto, 2);
    assert_int_equal(out->m.nbg_proto, 2);
    assert_int_equal(out->m.proto_dim, (int32_t)dim);
    for (int b = 0; b < 2; b++)
        MMM_ASSERT_NEAR(dot(out->m.bg_proto[b], x->img_desc + (size_t)(3 + b) * dim, dim), 1.0,
                        1e-4);
    /* the classifier on the written map */
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-cnn");
    mmm_vpc_cnn_extra_t e = mmm_vpc_cnn_extra_default();
    assert_int_equal(e.none, MMM_VPC_CNN_NONE_HARD);
    e.net = x->net;
    e.dim = dim;
    e.crop_grid = 0; /* the whole live image only */
    float sc[LF_NIMG];
    const float *q_bg = x->img_desc + (size_t)3 * dim; /* = background prototype 0 */
    const float *q_cls = out->m.proto[0];               /* = class 0's prototype (image 0) */
    assert_int_equal(out->m.proto_class[0], 0);
    assert_int_equal(out->m.proto_image[0], 0);
    size_t bytes[3];
    for (uint32_t none = 0; none <= 2; none++) {
        e.none = none;
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        cfg.extra = &e;
        size_t need = mmm_vpc_mem_size(ops, out, &cfg);
        assert_true(need > 0);
        void *mem = malloc(need);
        mmm_vpc_t v;
        assert_int_equal(mmm_vpc_init(&v, ops, out, &cfg, mem, need), MMM_OK);
        bytes[none] = mmm_vpc_model_bytes(&v);
        /* a query equal to a background image */
        assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, q_bg, 1, sc), MMM_OK);
        if (none == MMM_VPC_CNN_NONE_HARD) {
            for (int k = 0; k < LF_NIMG; k++)
                assert_true(sc[k] == 0.0f); /* none of the classes: all zero */
            assert_int_equal(mmm_vpc_mmmcnn_none_frames(v.self), 1);
        } else if (none == MMM_VPC_CNN_NONE_SOFT) {
            MMM_ASSERT_NEAR(sum_of(sc, LF_NIMG), 1.0, 1e-5); /* one unit, nearly all flat */
            for (int k = 0; k < LF_NIMG; k++)
                MMM_ASSERT_NEAR(sc[k], 1.0 / LF_NIMG, 0.05);
            assert_int_equal(mmm_vpc_mmmcnn_none_frames(v.self), 1);
        } else {
            assert_true(sum_of(sc, LF_NIMG) > 0.5); /* off: the classes score as before */
            assert_int_equal(mmm_vpc_mmmcnn_none_frames(v.self), 0);
        }
        /* a query equal to class 0's prototype scores class 0's image, with every setting */
        assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, q_cls, 1, sc), MMM_OK);
        assert_true(sum_of(sc, LF_NIMG) > 0);
        assert_int_equal(argmax(sc, LF_NIMG), 0);
        if (none == MMM_VPC_CNN_NONE_SOFT)
            assert_true(sc[0] > 0.5f); /* most of the unit on the class */
        assert_int_equal(mmm_vpc_mmmcnn_none_frames(v.self), none ? 1 : 0);
        /* the real path: the live images 3 (a background image) and 0 (class 0's) */
        mmm_vpc_query_t q3 = {{LF_W, LF_H, LF_W, 1, x->f.img[3]}, NULL, 0, NULL};
        assert_int_equal(mmm_vpc_score(&v, &q3, sc), MMM_OK);
        if (none == MMM_VPC_CNN_NONE_HARD)
            assert_true(sum_of(sc, LF_NIMG) == 0.0);
        mmm_vpc_query_t q0 = {{LF_W, LF_H, LF_W, 1, x->f.img[0]}, NULL, 0, NULL};
        assert_int_equal(mmm_vpc_score(&v, &q0, sc), MMM_OK);
        assert_true(sum_of(sc, LF_NIMG) > 0);
        mmm_vpc_fini(&v);
        free(mem);
    }
    /* model bytes count the background prototypes where they are used */
    assert_int_equal(bytes[1], bytes[0] + (size_t)2 * dim * 4);
    assert_int_equal(bytes[2], bytes[1]);
    /* the same through the extra (prototypes computed by a tool): background rows given
     * with the class ones; without them (or with none off) no none outcome */
    {
        e.none = MMM_VPC_CNN_NONE_HARD;
        float *prow = malloc((size_t)2 * dim * sizeof(float));
        float *brow = malloc((size_t)2 * dim * sizeof(float));
        int32_t pc[2] = {0, 1};
        for (int k = 0; k < 2; k++) {
            memcpy(prow + (size_t)k * dim, out->m.proto[k], dim * sizeof(float));
            memcpy(brow + (size_t)k * dim, out->m.bg_proto[k], dim * sizeof(float));
        }
        e.proto = prow;
        e.proto_class = pc;
        e.nproto = 2;
        e.bg_proto = brow;
        e.nbg_proto = 2;
        for (int with = 1; with >= 0; with--) {
            e.nbg_proto = with ? 2 : 0;
            mmm_vpc_config_t cfg = mmm_vpc_config_default();
            cfg.extra = &e;
            size_t need = mmm_vpc_mem_size(ops, map, &cfg); /* the map without background */
            assert_true(need > 0);
            void *mem = malloc(need);
            mmm_vpc_t v;
            assert_int_equal(mmm_vpc_init(&v, ops, map, &cfg, mem, need), MMM_OK);
            assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, q_bg, 1, sc), MMM_OK);
            if (with)
                assert_true(sum_of(sc, LF_NIMG) == 0.0);
            else
                assert_true(sum_of(sc, LF_NIMG) > 0.5);
            mmm_vpc_fini(&v);
            free(mem);
        }
        /* rows promised but not given: cannot serve */
        e.bg_proto = NULL;
        e.nbg_proto = 2;
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        cfg.extra = &e;
        assert_int_equal(mmm_vpc_mem_size(ops, map, &cfg), 0);
        free(prow);
        free(brow);
    }
    /* q8=1: the same prototypes as int8 rows (map format 7), a quarter of the bytes; the
     * classifier on that map answers as on the float one */
    {
        char qpath[1100];
        snprintf(qpath, sizeof qpath, "%s.q8", opath);
        rc = mmm_test_sh("'%s/mmm-cnnproto' -q --map '%s' --map-log '%s' -o '%s' "
                         "--cnn model='%s/models',protos=0,context=0,grid=2,bgprotos=2,q8=1 "
                         "> '%s'", mmm_test_bin_dir(), mpath, lpath, qpath, MMM_SOURCE_DIR, js);
        assert_int_equal(rc, 0);
        assert_int_equal(mmm_test_sh("grep -q '\"bg_proto_bytes\":%u,.*\"proto_type\":\"int8\"' "
                                     "'%s'", 2 * (dim + 4), js), 0);
        mmm_map_t *qm = NULL;
        assert_int_equal(mmm_map_read(qpath, &qm, err, sizeof err), MMM_OK);
        assert_int_equal(qm->m.proto_qdim, (int32_t)dim);
        assert_int_equal(qm->m.proto_dim, (int32_t)dim);
        assert_int_equal(qm->m.nproto, 2);
        assert_int_equal(qm->m.nbg_proto, 2);
        for (int k = 0; k < 4; k++) {
            const float *a = k < 2 ? out->m.proto[k] : out->m.bg_proto[k - 2];
            const float *b = k < 2 ? qm->m.proto[k] : qm->m.bg_proto[k - 2];
            const float half = 0.5f * qm->m.proto_qscale[k] + 1e-7f;
            assert_true(qm->m.proto_qscale[k] > 0);
            for (uint32_t i = 0; i < dim; i++)
                assert_true(fabsf(a[i] - b[i]) <= half);
        }
        e = mmm_vpc_cnn_extra_default(); /* the map's prototypes (none hard) */
        e.net = x->net;
        e.dim = dim;
        e.crop_grid = 0;
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        cfg.extra = &e;
        size_t need = mmm_vpc_mem_size(ops, qm, &cfg);
        void *mem = malloc(need);
        mmm_vpc_t v;
        assert_int_equal(mmm_vpc_init(&v, ops, qm, &cfg, mem, need), MMM_OK);
        /* each of the 4 prototypes: dim bytes and a 4-byte scale instead of dim floats */
        assert_int_equal(mmm_vpc_model_bytes(&v), bytes[1] - (size_t)4 * (3 * dim - 4));
        assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, q_cls, 1, sc), MMM_OK);
        assert_int_equal(argmax(sc, LF_NIMG), 0);
        assert_int_equal(mmm_vpc_mmmcnn_score_desc(v.self, q_bg, 1, sc), MMM_OK);
        assert_true(sum_of(sc, LF_NIMG) == 0.0); /* none of the classes */
        mmm_vpc_fini(&v);
        free(mem);
        mmm_map_free(qm);
        remove(qpath);
    }
    mmm_map_free(out);
    /* bgprotos=0 (the default) writes no background prototypes */
    rc = mmm_test_sh("'%s/mmm-cnnproto' -q --map '%s' --map-log '%s' -o '%s' "
                     "--cnn model='%s/models',protos=0 > '%s'", mmm_test_bin_dir(), mpath,
                     lpath, opath, MMM_SOURCE_DIR, js);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_test_sh("grep -q '\"nbg_proto\":0,\"bg_proto_bytes\":0,' '%s'", js), 0);
    assert_int_equal(mmm_map_read(opath, &out, err, sizeof err), MMM_OK);
    assert_int_equal(out->m.nbg_proto, 0);
    mmm_map_free(out);
    mmm_map_free(map);
    remove(mpath);
    remove(lpath);
    remove(opath);
    remove(js);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cnn_descriptor_has_layer_dim_and_unit_norm),
        cmocka_unit_test(test_cnn_same_image_is_deterministic_cosine_one),
        cmocka_unit_test(test_cnn_regions_from_one_pass),
        cmocka_unit_test(test_cnn_shifted_crop_beats_unrelated_image),
        cmocka_unit_test(test_cnn_missing_or_corrupt_model_is_clear_error),
        cmocka_unit_test(test_cnn_shared_network_matches_own),
        cmocka_unit_test(test_cnn_crops_cover_the_image),
        cmocka_unit_test_setup_teardown(test_cnn_vpc_ranks_the_query_image_first, fix_setup,
                                        fix_teardown),
        cmocka_unit_test_setup_teardown(test_cnn_mmmcnn_scores_the_class_images, fix_setup,
                                        fix_teardown),
        cmocka_unit_test_setup_teardown(test_cnn_mmmcnn_uses_prototypes_from_the_map_file,
                                        fix_setup, fix_teardown),
        cmocka_unit_test_setup_teardown(test_cnn_mmmcnn_prototype_image_locates_within_class,
                                        fix_setup, fix_teardown),
        cmocka_unit_test_setup_teardown(test_cnn_cnnproto_prototypes_tagged_and_capped,
                                        fix_setup, fix_teardown),
        cmocka_unit_test(test_cnn_align_region_picks_the_best_covering_crop),
        cmocka_unit_test_setup_teardown(test_cnn_cnnproto_align_prototype_is_the_live_crop,
                                        fix_setup, fix_teardown),
        cmocka_unit_test(test_cnn_bg_images_away_from_classes),
        cmocka_unit_test_setup_teardown(test_cnn_mmmcnn_background_prototypes_say_none,
                                        fix_setup, fix_teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
