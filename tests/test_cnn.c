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

#include "mmm_loc_fixture.h"
#include "mmm_test.h"
#include "mmm_cv.h"
#include "mmm_map.h"
#include "mmm_vpc.h"
#include "mmm_vpc_cnn.h"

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
    int32_t r[4 * 17];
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
        mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[i]}, NULL, 0};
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
            mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[i]}, NULL, 0};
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
    mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, x->f.img[2]}, NULL, 0};
    assert_int_equal(mmm_vpc_score(&v, &q, scores), MMM_OK);
    assert_int_equal(argmax(scores, LF_NIMG), 2);
    mmm_vpc_fini(&v);
    free(mem);
    mmm_map_free(map);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cnn_descriptor_has_layer_dim_and_unit_norm),
        cmocka_unit_test(test_cnn_same_image_is_deterministic_cosine_one),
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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
