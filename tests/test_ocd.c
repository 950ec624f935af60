/* test_ocd.c - MMM-OCD (issue 19): the darknet file codec, the training of tiny YOLOv3's heads
 * on a synthetic route with known classes, the written files in OpenCV DNN, the "ocd"
 * classifier and its clear errors on corrupt or foreign detector files. */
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

#include "mmm_cv_dnn.h"
#include "mmm_map.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_ocdtool.h"
#include "mmm_ocdtrain.h"
#include "mmm_rng.h"
#include "mmm_test.h"
#include "mmm_test_log.h"
#include "mmm_vpc.h"
#include "mmm_vpc_ocd.h"

#define W 320
#define H 240
#define NI 24   /* images 0..20 hold one object of class i % 3; 21..23 none */
#define NOBJ 21
#define NC 3

/* the validation mAP@0.5 the training must reach on this route (measured 0.9x-1.00 over
 * seeds; asserted with a margin) */
#define OCD_TEST_MIN_MAP 0.6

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

/* ---- the synthetic route ----------------------------------------------------------------- */

typedef struct fix {
    uint8_t img[NI][W * H];
    int16_t box[NI][4];
    int32_t cls[NI];
    /* map message storage */
    mmm_msg_map_t m;
    int64_t utime[NI];
    double s[NI], x[NI], y[NI];
    int32_t nent[NI];
    uint32_t codes[NOBJ];
    uint8_t packed[16];
    int16_t *rows[NOBJ];
    int16_t boxes[NOBJ][4];
    int32_t cls_nimg[NC], cls_ntraj[NC], cls_ndesc[NC], inv[NOBJ];
    char map_path[1024], log_path[1024], prefix[1024], query_path[1024];
    mmm_map_t *map;
    mmm_cv_dnn_t *base;
    mmm_ocd_data_t *data;
    mmm_ocd_heads_t *heads;
    mmm_ocd_train_result_t res;
    mmm_ot_t *ot;          /* the written files, loaded once for the tests */
    int ok;
} fix_t;

static fix_t *g;

/* class patterns: 0 checkerboard, 1 rings, 2 diagonal stripes */
static uint8_t pattern(int c, int u, int v, int w, int h)
{
    switch (c) {
    case 0:
        return ((u / 12 + v / 12) & 1) ? 235 : 20;
    case 1: {
        double dx = u - w / 2.0, dy = v - h / 2.0;
        return ((int)(sqrt(dx * dx + dy * dy) / 9) & 1) ? 240 : 30;
    }
    default:
        return (((u + v) / 10) & 1) ? 200 : 60;
    }
}

static void make_image(fix_t *f, int i)
{
    mmm_rng_t r;
    mmm_rng_seed(&r, 500 + (uint64_t)i);
    uint8_t *im = f->img[i];
    /* smooth random background with small blobs */
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++)
            im[y * W + x] = (uint8_t)(110 + 30 * sin(x * 0.03 + i) * cos(y * 0.05 - i));
    for (int k = 0; k < 25; k++) {
        int w = 4 + (int)mmm_rng_below(&r, 24), h = 4 + (int)mmm_rng_below(&r, 24);
        int x0 = (int)mmm_rng_below(&r, W - w), y0 = (int)mmm_rng_below(&r, H - h);
        uint8_t c = (uint8_t)(60 + mmm_rng_below(&r, 120));
        for (int y = y0; y < y0 + h; y++)
            for (int x = x0; x < x0 + w; x++)
                im[y * W + x] = c;
    }
    f->cls[i] = -1;
    if (i >= NOBJ)
        return;
    const int c = i % NC;
    const int bw = 100 + (int)mmm_rng_below(&r, 50), bh = 100 + (int)mmm_rng_below(&r, 40);
    const int x0 = (int)mmm_rng_below(&r, W - bw), y0 = (int)mmm_rng_below(&r, H - bh);
    for (int v = 0; v < bh; v++)
        for (int u = 0; u < bw; u++)
            im[(y0 + v) * W + x0 + u] = pattern(c, u, v, bw, bh);
    f->cls[i] = c;
    f->box[i][0] = (int16_t)x0;
    f->box[i][1] = (int16_t)y0;
    f->box[i][2] = (int16_t)bw;
    f->box[i][3] = (int16_t)bh;
}

static int write_map_and_log(fix_t *f)
{
    mmm_msg_map_t *m = &f->m;
    memset(m, 0, sizeof *m);
    int e = 0;
    for (int i = 0; i < NI; i++) {
        f->utime[i] = 2000000 + (int64_t)i * 100000;
        f->s[i] = 5.0 * i;
        f->x[i] = 5.0 * i;
        f->y[i] = 0;
        f->nent[i] = f->cls[i] >= 0;
        if (f->cls[i] >= 0) {
            f->codes[e] = (uint32_t)f->cls[i];
            memcpy(f->boxes[e], f->box[i], sizeof f->boxes[e]);
            f->rows[e] = f->boxes[e];
            e++;
        }
    }
    /* inverted file: per class its images, ascending */
    int k = 0;
    for (int c = 0; c < NC; c++) {
        f->cls_nimg[c] = 0;
        f->cls_ntraj[c] = 10;
        f->cls_ndesc[c] = 0;
        for (int i = 0; i < NI; i++)
            if (f->cls[i] == c) {
                f->inv[k++] = i;
                f->cls_nimg[c]++;
            }
    }
    mmm_map_pack(f->codes, (uint32_t)e, 2, f->packed);
    static char no_layer[1] = "";
    m->utime_created = 1;
    m->format_version = MMM_MAP_FORMAT_VERSION;
    m->cnn_layer = no_layer;
    m->image_width_px = W;
    m->image_height_px = H;
    m->route_length_m = 5.0 * (NI - 1);
    m->spacing_m = 5.0;
    m->nimages = NI;
    m->image_utime = f->utime;
    m->image_s_m = f->s;
    m->image_x_m = f->x;
    m->image_y_m = f->y;
    m->image_nentries = f->nent;
    m->nclasses = NC;
    m->class_bits = 2;
    m->nentries = e;
    m->packed_bytes = (int32_t)mmm_map_packed_bytes((uint32_t)e, 2);
    m->packed_classes = f->packed;
    m->entry_box_px = f->rows;
    m->class_nimages = f->cls_nimg;
    m->class_ntrajectories = f->cls_ntraj;
    m->ninv = k;
    m->inv_images = f->inv;
    m->class_ndesc = f->cls_ndesc;
    m->ndesc = 0;
    char err[512];
    if (mmm_map_write(f->map_path, m, err, sizeof err) != MMM_OK) {
        print_message("map write: %s\n", err);
        return -1;
    }
    static uint8_t buf[W * H + 1024];
    /* the query run: the same frames, each after its POSE and POSE_GT at s = 5 i m */
    lcm_eventlog_t *q = lcm_eventlog_create(f->query_path, "w");
    if (!q)
        return -2;
    for (int i = 0; i < NI; i++) {
        const int64_t ut = f->utime[i] + 50000000;
        mmm_msg_pose_t p = {ut, i, f->s[i], f->x[i], 0, 0};
        int n = mmm_msg_pose_t_encode(buf, 0, sizeof buf, &p);
        if (n <= 0)
            return -3;
        mmm_test_log_event(q, ut, "POSE", buf, n);
        mmm_test_log_event(q, ut, "POSE_GT", buf, n);
        mmm_msg_image_t im;
        memset(&im, 0, sizeof im);
        im.utime = ut;
        im.width = W;
        im.height = H;
        im.row_stride = W;
        im.pixelformat = MMM_PIXFMT_GRAY;
        im.size = W * H;
        im.data = f->img[i];
        n = mmm_msg_image_t_encode(buf, 0, sizeof buf, &im);
        if (n <= 0)
            return -3;
        mmm_test_log_event(q, ut, "CAMERA", buf, n);
    }
    lcm_eventlog_destroy(q);
    lcm_eventlog_t *log = lcm_eventlog_create(f->log_path, "w");
    if (!log)
        return -2;
    for (int i = 0; i < NI; i++) {
        mmm_msg_image_t im;
        memset(&im, 0, sizeof im);
        im.utime = f->utime[i];
        im.width = W;
        im.height = H;
        im.row_stride = W;
        im.pixelformat = MMM_PIXFMT_GRAY;
        im.size = W * H;
        im.data = f->img[i];
        int n = mmm_msg_image_t_encode(buf, 0, sizeof buf, &im);
        if (n <= 0)
            return -3;
        mmm_test_log_event(log, im.utime, "CAMERA", buf, n);
    }
    lcm_eventlog_destroy(log);
    return 0;
}

static uint8_t *read_all(const char *path, size_t *len)
{
    uint8_t *b = NULL;
    char err[512];
    if (mmm_file_read_all(path, (size_t)1 << 30, &b, len, err, sizeof err) != MMM_OK)
        return NULL;
    return b;
}

static int write_all(const char *path, const void *b, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return 0;
    int ok = fwrite(b, 1, len, f) == len;
    return (fclose(f) == 0) && ok;
}

/* group setup: the route, its map and log, features through the base detector, and one
 * training run that the tests below read */
static int group_setup(void **state)
{
    (void)state;
    if (!have_model())
        return 0; /* g stays NULL: every test skips */
    g = calloc(1, sizeof *g);
    if (!g)
        return -1;
    snprintf(g->map_path, sizeof g->map_path, "%s/test_ocd.mmmmap", mmm_test_tmp_dir());
    snprintf(g->log_path, sizeof g->log_path, "%s/test_ocd.lcmlog", mmm_test_tmp_dir());
    snprintf(g->prefix, sizeof g->prefix, "%s/test_ocd.mmmmap.ocd", mmm_test_tmp_dir());
    snprintf(g->query_path, sizeof g->query_path, "%s/test_ocd_query.lcmlog", mmm_test_tmp_dir());
    for (int i = 0; i < NI; i++)
        make_image(g, i);
    if (write_map_and_log(g) != 0)
        return -1;
    char err[1024];
    if (mmm_map_read(g->map_path, &g->map, err, sizeof err) != MMM_OK) {
        print_message("%s\n", err);
        return -1;
    }
    if (mmm_cv_dnn_create(g_cfg, g_weights, 256, 64, &g->base) != MMM_OK)
        return -1;
    mmm_cv_dnn_keep_aspect(g->base, 1);
    mmm_ocd_load_opts_t lo = mmm_ocd_load_opts_default();
    if (mmm_ocd_data_load(g->map, g->log_path, g->base, &lo, &g->data, err, sizeof err) !=
        MMM_OK) {
        print_message("load: %s\n", err);
        return -1;
    }
    mmm_ot_cfg_t *bc = malloc(sizeof *bc);
    size_t wl = 0;
    uint8_t *wb = read_all(g_weights, &wl);
    if (!bc || !wb || mmm_ot_cfg_read(g_cfg, bc, err, sizeof err) != MMM_OK)
        return -1;
    g->heads = mmm_ocd_heads_create(bc, wb, wl, &g->data->shape, NC, 7);
    free(wb);
    free(bc);
    if (!g->heads)
        return -1;
    mmm_ocd_train_opts_t to = mmm_ocd_train_opts_default();
    to.max_epochs = 40;
    to.patience = 10;
    to.lr = 2e-3f;
    to.val_share = 0.25f;
    if (mmm_ocd_train(g->data, g->heads, &to, &g->res) != MMM_OK)
        return -1;
    print_message("OCD test training: %u train / %u val images, %u val boxes, %u epochs (best "
                  "%u), val mAP@0.5 %.3f (start %.3f), loss %.2f -> %.2f, %.1f s\n",
                  g->res.ntrain, g->res.nval, g->res.nval_boxes, g->res.epochs,
                  g->res.best_epoch, g->res.best_val_map, g->res.start_val_map,
                  g->res.first_loss, g->res.last_loss, g->res.ms / 1e3);
    uint32_t crc = 0;
    if (mmm_ot_map_crc(g->map_path, &crc, err, sizeof err) != MMM_OK ||
        mmm_ocd_write(g_cfg, g_weights, g->prefix, g->heads, crc, 256, err, sizeof err) !=
            MMM_OK) {
        print_message("write: %s\n", err);
        return -1;
    }
    mmm_ot_opts_t oo = mmm_ot_opts_default();
    if (mmm_ot_create(g->map, g->map_path, &oo, &g->ot, err, sizeof err) != MMM_OK) {
        print_message("load: %s\n", err);
        return -1;
    }
    g->ok = 1;
    return 0;
}

static int group_teardown(void **state)
{
    (void)state;
    /* this process's scratch folder holds three copies of the 35 MB weights: remove it */
    if (mmm_test_sh("rm -rf '%s'", mmm_test_tmp_dir()) != 0)
        print_message("warning: could not remove %s\n", mmm_test_tmp_dir());
    if (!g)
        return 0;
    mmm_ot_destroy(g->ot);
    mmm_ocd_heads_destroy(g->heads);
    mmm_ocd_data_destroy(g->data);
    mmm_cv_dnn_destroy(g->base);
    mmm_map_free(g->map);
    free(g);
    g = NULL;
    return 0;
}

#define SKIP_NO_FIX()                                                                        \
    do {                                                                                     \
        if (!g || !g->ok) {                                                                  \
            print_message("skip: models/yolov3-tiny.* absent (tools/setup.sh fetches them)\n"); \
            skip();                                                                          \
        }                                                                                    \
    } while (0)

/* ---- tests ------------------------------------------------------------------------------- */

/* the base cfg: two heads after 1x1 convs of 255 filters on 512 / 256 channels; the weights
 * file holds exactly the parameters the cfg asks for; the shim finds the same heads */
static void test_ocd_cfg_codec_reads_the_base_model(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    mmm_ot_cfg_t *c = malloc(sizeof *c);
    char err[512];
    assert_int_equal(mmm_ot_cfg_read(g_cfg, c, err, sizeof err), MMM_OK);
    assert_int_equal(c->nheads, 2);
    assert_false(c->tagged);
    const mmm_ot_layer_t *h0 = &c->layer[c->head_conv[0]], *h1 = &c->layer[c->head_conv[1]];
    assert_int_equal(h0->filters, 255);
    assert_int_equal(h0->in_ch, 512);
    assert_int_equal(h1->filters, 255);
    assert_int_equal(h1->in_ch, 256);
    size_t wl = 0;
    uint8_t *wb = read_all(g_weights, &wl);
    assert_non_null(wb);
    assert_int_equal(wl, mmm_ot_weights_header_bytes(wb, wl) + 4 * c->total_floats);
    free(wb);
    mmm_cv_dnn_heads_t hs;
    assert_int_equal(mmm_cv_dnn_head_shapes(g->base, W, H, &hs), MMM_OK);
    assert_int_equal(hs.nheads, 2);
    assert_int_equal(hs.in_ch[0], 512);
    assert_int_equal(hs.in_ch[1], 256);
    assert_int_equal(hs.out_ch[0], 255);
    assert_int_equal(hs.net_w_px, 256); /* 4:3 at 256 keeping the aspect: 256 x 192 */
    assert_int_equal(hs.net_h_px, 192);
    assert_int_equal(hs.gw[0], 8);
    assert_int_equal(hs.gh[0], 6);
    assert_int_equal(hs.gw[1], 16);
    assert_int_equal(hs.gh[1], 12);
    assert_int_equal(mmm_cv_dnn_classes(g->base), 80);
    /* malformed cfgs are refused with the line */
    const char *bad = "[net]\nwidth=416\n[convolutional]\nfilters=abc\n";
    assert_int_equal(mmm_ot_cfg_parse(bad, strlen(bad), c, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "line 4"));
    const char *nohead = "[net]\n[convolutional]\nfilters=4\nsize=1\n";
    assert_int_equal(mmm_ot_cfg_parse(nohead, strlen(nohead), c, err, sizeof err),
                     MMM_E_DECODE);
    free(c);
}

/* the data: one training box per object image, the negatives without any */
static void test_ocd_data_holds_the_class_boxes(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    const mmm_ocd_data_t *d = g->data;
    assert_int_equal(d->n, NI); /* 21 with a box, 3 negatives (<= half as many as positives) */
    assert_int_equal(d->ntrain_boxes, NOBJ);
    for (uint32_t k = 0; k < d->n; k++) {
        uint32_t i = d->image[k], nb = d->box_begin[k + 1] - d->box_begin[k];
        assert_int_equal(nb, g->cls[i] >= 0 ? 1u : 0u);
        if (nb) {
            const mmm_ocd_box_t *b = &d->box[d->box_begin[k]];
            assert_int_equal(b->cls, g->cls[i]);
            MMM_ASSERT_NEAR(b->w * W, g->box[i][2], 1e-3);
            MMM_ASSERT_NEAR(b->cx * W, g->box[i][0] + g->box[i][2] / 2.0, 1e-3);
        }
    }
}

/* training: the validation mAP@0.5 reaches OCD_TEST_MIN_MAP and beats the start, the loss
 * falls */
static void test_ocd_training_reaches_validation_map(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    assert_true(g->res.nval >= 4);
    assert_true(g->res.nval_boxes >= 3);
    assert_true(g->res.best_val_map >= OCD_TEST_MIN_MAP);
    assert_true(g->res.best_val_map > g->res.start_val_map + 0.2);
    assert_true(g->res.last_loss < g->res.first_loss);
    assert_true(g->res.best_epoch >= 1);
    /* the same on every image (training ones included) */
    assert_true(mmm_ocd_map50(g->data, g->heads, NULL, 0, NULL) >= OCD_TEST_MIN_MAP);
}

/* the written files: OpenCV DNN loads them, the heads' raw outputs equal the in-process
 * model's, the class scores equal its decoding, the best box is the object's */
static void test_ocd_files_load_and_match_in_process(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    const mmm_ot_t *ot = g->ot; /* loaded by OpenCV DNN from the written files */
    assert_int_equal(ot->cfg.classes, NC);
    assert_true(ot->cfg.tagged);
    assert_int_equal(mmm_cv_dnn_classes(ot->net), NC);
    const mmm_cv_dnn_heads_t *s = &g->data->shape;
    size_t zn = 0;
    for (int k = 0; k < 2; k++)
        zn += (size_t)g->heads->out_ch[k] * s->gw[k] * s->gh[k];
    float *z_cv = malloc(zn * sizeof(float)), *z_me = malloc(zn * sizeof(float));
    double maxd = 0;
    for (uint32_t t = 0; t < g->data->n; t += 5) {
        const uint32_t i = g->data->image[t];
        mmm_img_u8_t v = {W, H, W, 1, g->img[i]};
        size_t n = 0;
        mmm_cv_dnn_heads_t hs;
        assert_int_equal(mmm_cv_dnn_head_tensors(ot->net, &v, MMM_CV_DNN_HEAD_OUTPUTS, z_cv, zn,
                                                 &hs, &n), MMM_OK);
        assert_int_equal(n, zn);
        assert_int_equal(hs.out_ch[0], 3 * (5 + NC));
        mmm_ocd_heads_forward(g->heads, s, g->data->feat + (size_t)t * g->data->feat_floats,
                              z_me);
        for (size_t k = 0; k < zn; k++) {
            double dd = fabs((double)z_cv[k] - z_me[k]);
            if (dd > maxd)
                maxd = dd;
        }
        /* class scores: OpenCV's yolo decoding of the file's outputs against our own
         * decoding of the in-process outputs (obj x sigmoid(class), max over boxes) */
        float cs[NC], mine[NC] = {0, 0, 0};
        assert_int_equal(mmm_cv_dnn_class_scores(ot->net, &v, cs, NC), MMM_OK);
        const uint32_t per = 5 + NC;
        size_t zo = 0;
        for (int k = 0; k < 2; k++) {
            const uint32_t G = s->gw[k] * s->gh[k];
            for (uint32_t a = 0; a < 3; a++)
                for (uint32_t gg = 0; gg < G; gg++) {
                    const float *z0 = z_me + zo + (size_t)(a * per) * G + gg;
                    float obj = 1.0f / (1.0f + expf(-z0[4 * (size_t)G]));
                    for (uint32_t c = 0; c < NC; c++) {
                        float p = obj / (1.0f + expf(-z0[(5 + (size_t)c) * G]));
                        if (p > mine[c])
                            mine[c] = p;
                    }
                }
            zo += (size_t)g->heads->out_ch[k] * G;
        }
        for (uint32_t c = 0; c < NC; c++)
            if (mine[c] >= 0.25f) /* OpenCV zeroes class scores below its threshold */
                MMM_ASSERT_NEAR(cs[c], mine[c], 2e-3);
            else
                assert_true(cs[c] <= mine[c] + 2e-3f);
        if (g->cls[i] >= 0) {
            /* the object's class is detected, and its best box is the object's */
            assert_true(cs[g->cls[i]] >= 0.3f);
            mmm_cv_det_t det[8];
            uint32_t nd = 0, over = 0;
            static uint8_t bgr[W * H * 3];
            for (size_t p = 0; p < (size_t)W * H; p++)
                bgr[3 * p] = bgr[3 * p + 1] = bgr[3 * p + 2] = g->img[i][p];
            mmm_img_u8_t vb = {W, H, 3 * W, 3, bgr};
            assert_int_equal(mmm_cv_dnn_detect(ot->net, &vb, 0.3f, 0.45f, det, 8, &nd, &over),
                             MMM_OK);
            assert_true(nd >= 1);
            const int16_t *b = g->box[i];
            float ix0 = fmaxf(det[0].x_px, b[0]), iy0 = fmaxf(det[0].y_px, b[1]);
            float ix1 = fminf(det[0].x_px + det[0].w_px, (float)(b[0] + b[2]));
            float iy1 = fminf(det[0].y_px + det[0].h_px, (float)(b[1] + b[3]));
            float in = (ix1 > ix0 && iy1 > iy0) ? (ix1 - ix0) * (iy1 - iy0) : 0;
            float iou = in / (det[0].w_px * det[0].h_px + (float)b[2] * b[3] - in);
            assert_true(iou >= 0.4f);
        }
    }
    print_message("OCD files vs in-process heads: max |diff| %.2e\n", maxd);
    assert_true(maxd < 1e-3);
    free(z_cv);
    free(z_me);
}

/* the classifier: a frame's bag holds its object's class; the images of that class score
 * highest; an object-free frame scores all zero; the block is sized at init */
static void test_ocd_classifier_scores_the_class_images(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    const mmm_ot_t *ot = g->ot;
    const mmm_vpc_ops_t *ops = mmm_vpc_find("ocd");
    assert_non_null(ops);
    assert_non_null(strstr(mmm_vpc_names(), "ocd"));
    mmm_vpc_config_t cfg = mmm_vpc_config_default();
    assert_int_equal(mmm_vpc_mem_size(ops, g->map, &cfg), 0); /* no extra: cannot serve */
    cfg.extra = mmm_ot_extra(ot);
    size_t need = mmm_vpc_mem_size(ops, g->map, &cfg);
    assert_true(need > 0);
    void *mem = malloc(need);
    mmm_vpc_t v;
    assert_int_equal(mmm_vpc_init(&v, ops, g->map, &cfg, mem, need), MMM_OK);
    /* the trained heads count (24 filters on 512 + 256 channels, with biases), the shared
     * backbone does not; plus the lookup */
    const size_t heads_bytes = 4 * (size_t)(24 * (512 + 1) + 24 * (256 + 1));
    assert_true(mmm_vpc_model_bytes(&v) >= heads_bytes);
    assert_true(mmm_vpc_model_bytes(&v) < heads_bytes + 1000);
    float sc[NI];
    uint32_t hits = 0, nobj = 0;
    for (int i = 0; i < NI; i++) {
        mmm_vpc_query_t q = {{W, H, W, 1, g->img[i]}, NULL, 0, NULL};
        assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
        const float *cm = mmm_vpc_ocd_class_scores(&v);
        assert_non_null(cm);
        float best = 0;
        for (int k = 0; k < NI; k++) {
            assert_true(sc[k] >= 0);
            if (sc[k] > best)
                best = sc[k];
        }
        if (g->cls[i] < 0) {
            continue; /* object-free frames: whatever the detector sees, no check */
        }
        nobj++;
        /* its own image is among the best scored ones */
        hits += sc[i] > 0 && sc[i] >= best;
    }
    print_message("OCD classifier: %u of %u object frames score their own image highest\n",
                  hits, nobj);
    assert_true(hits >= nobj * 8 / 10);
    /* a blank frame: no class reaches the threshold, all scores zero */
    static uint8_t blank[W * H];
    memset(blank, 128, sizeof blank);
    mmm_vpc_query_t q = {{W, H, W, 1, blank}, NULL, 0, NULL};
    assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
    for (int k = 0; k < NI; k++)
        assert_true(sc[k] == 0.0f);
    assert_null(mmm_vpc_ocd_class_scores(NULL));
    mmm_vpc_fini(&v);
    free(mem);
}

static void expect_fail(const char *prefix, mmm_status_t want, const char *needle)
{
    mmm_ot_opts_t o = mmm_ot_opts_default();
    snprintf(o.prefix, sizeof o.prefix, "%s", prefix);
    mmm_ot_t *ot = NULL;
    char err[1200] = "";
    mmm_status_t st = mmm_ot_create(g->map, g->map_path, &o, &ot, err, sizeof err);
    print_message("expected error: %s\n", err);
    assert_int_equal(st, want);
    assert_null(ot);
    assert_non_null(strstr(err, needle));
}

/* corrupt, truncated, foreign or missing detector files: a clear error at start */
static void test_ocd_corrupt_or_mismatched_detector_is_clear_error(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    char cfgp[1100], wp[1100], bad[900], badc[1100], badw[1100];
    snprintf(cfgp, sizeof cfgp, "%s.cfg", g->prefix);
    snprintf(wp, sizeof wp, "%s.weights", g->prefix);
    snprintf(bad, sizeof bad, "%s/bad", mmm_test_tmp_dir());
    snprintf(badc, sizeof badc, "%s.cfg", bad);
    snprintf(badw, sizeof badw, "%s.weights", bad);
    size_t cl = 0, wl = 0;
    uint8_t *cb = read_all(cfgp, &cl), *wb = read_all(wp, &wl);
    assert_non_null(cb);
    assert_non_null(wb);
    /* missing files */
    expect_fail(bad, MMM_E_IO, "bad.cfg");
    /* one flipped bit in the trained head */
    assert_true(write_all(badc, cb, cl));
    wb[wl - 100] ^= 0x10;
    assert_true(write_all(badw, wb, wl));
    expect_fail(bad, MMM_E_DECODE, "checksum");
    wb[wl - 100] ^= 0x10;
    /* truncated weights */
    assert_true(write_all(badw, wb, wl - 4096));
    expect_fail(bad, MMM_E_DECODE, "truncated");
    /* a detector of another map: the tie line's map checksum differs */
    assert_true(write_all(badw, wb, wl));
    char *c2 = malloc(cl + 1);
    memcpy(c2, cb, cl);
    c2[cl] = '\0';
    char *at = strstr(c2, "map_crc=");
    assert_non_null(at);
    at[8] = at[8] == '0' ? '1' : '0';
    assert_true(write_all(badc, c2, cl));
    expect_fail(bad, MMM_E_DECODE, "trained for the map with checksum");
    /* the base cfg (no tie line) */
    size_t bl = 0;
    uint8_t *base = read_all(g_cfg, &bl);
    assert_true(write_all(badc, base, bl));
    expect_fail(bad, MMM_E_DECODE, "no '# mmm-ocd");
    /* a garbled tie line */
    memcpy(c2, cb, cl);
    at = strstr(c2, "classes=");
    at[8] = 'x';
    assert_true(write_all(badc, c2, cl));
    expect_fail(bad, MMM_E_DECODE, "malformed");
    /* the files intact again load */
    assert_true(write_all(badc, cb, cl));
    mmm_ot_opts_t o = mmm_ot_opts_default();
    snprintf(o.prefix, sizeof o.prefix, "%s", bad);
    mmm_ot_t *ot = NULL;
    char err[1200];
    assert_int_equal(mmm_ot_create(g->map, g->map_path, &o, &ot, err, sizeof err), MMM_OK);
    mmm_ot_destroy(ot);
    /* options */
    assert_int_equal(mmm_ot_opts_parse("thresh=0", &o, err, sizeof err), MMM_E_INVAL);
    assert_int_equal(mmm_ot_opts_parse("bogus=1", &o, err, sizeof err), MMM_E_INVAL);
    assert_int_equal(mmm_ot_opts_parse("thresh=0.5,input=320", &o, err, sizeof err), MMM_OK);
    MMM_ASSERT_NEAR(o.thresh, 0.5, 1e-6);
    free(base);
    free(c2);
    free(cb);
    free(wb);
    remove(badc);
    remove(badw);
}

/* the program: mmm-ocdtrain on the route writes loadable files and reports its figures */
static void test_ocd_program_trains_and_reports(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    char js[1100], pre[900];
    snprintf(js, sizeof js, "%s/ocdtrain.json", mmm_test_tmp_dir());
    snprintf(pre, sizeof pre, "%s/prog", mmm_test_tmp_dir());
    int rc = mmm_test_sh("'%s/mmm-ocdtrain' -q --map '%s' --map-log '%s' -o '%s' --model "
                         "'%s/models' --epochs 3 --lr 0.002 > '%s'", mmm_test_bin_dir(),
                         g->map_path, g->log_path, pre, MMM_SOURCE_DIR, js);
    assert_int_equal(rc, 0);
    assert_true(mmm_test_file_has(js, "\"classes\":3"));
    assert_true(mmm_test_file_has(js, "\"val_map50\":"));
    mmm_ot_opts_t o = mmm_ot_opts_default();
    snprintf(o.prefix, sizeof o.prefix, "%s", pre);
    mmm_ot_t *ot = NULL;
    char err[1200];
    assert_int_equal(mmm_ot_create(g->map, g->map_path, &o, &ot, err, sizeof err), MMM_OK);
    mmm_ot_destroy(ot);
    /* usage errors exit 2, a missing log exits 1 */
    assert_int_equal(mmm_test_sh("'%s/mmm-ocdtrain' --map '%s' 2>/dev/null", mmm_test_bin_dir(),
                                 g->map_path), 2);
    assert_int_equal(mmm_test_sh("'%s/mmm-ocdtrain' -q --map '%s' --map-log /nonexistent "
                                 "--model '%s/models' 2>/dev/null", mmm_test_bin_dir(),
                                 g->map_path, MMM_SOURCE_DIR), 1);
}

/* --vpc ocd in mmm-eval (the MMM-OCD row beside the paper's) and mmm-localize; a detector of
 * another map stops both at start with the reason, exit 1 */
static void test_ocd_eval_and_localize_use_the_detector(void **state)
{
    (void)state;
    SKIP_NO_FIX();
    char out[1100], errp[1100], other[900];
    snprintf(out, sizeof out, "%s/eval_ocd.txt", mmm_test_tmp_dir());
    snprintf(errp, sizeof errp, "%s/eval_ocd.err", mmm_test_tmp_dir());
    int rc = mmm_test_sh("'%s/mmm-eval' -q --map '%s' --map-log '%s' --query-log '%s' --vpc ocd "
                         "--start-every-m 20 --run-length-m 10 --nms-m 5 --correct-m 5 --topx 1,2,5 "
                         "> '%s' 2> '%s'", mmm_test_bin_dir(), g->map_path, g->log_path,
                         g->query_path, out, errp);
    assert_int_equal(rc, 0);
    assert_true(mmm_test_file_has(out, "MMM-OCD "));
    assert_true(mmm_test_file_has(out, "# MMM-OCD     8.9  16.6  35.7  57.5  83.4"));
    /* a detector trained for another map (here: the test's own files under another name,
     * with the map checksum changed) */
    snprintf(other, sizeof other, "%s/other", mmm_test_tmp_dir());
    {
        char a[1100], b[1100];
        size_t cl = 0, wl = 0;
        snprintf(a, sizeof a, "%s.cfg", g->prefix);
        uint8_t *cb = read_all(a, &cl);
        snprintf(a, sizeof a, "%s.weights", g->prefix);
        uint8_t *wb = read_all(a, &wl);
        assert_non_null(cb);
        assert_non_null(wb);
        char *txt = malloc(cl + 1); /* NUL-terminated copy for strstr */
        assert_non_null(txt);
        memcpy(txt, cb, cl);
        txt[cl] = '\0';
        char *at = strstr(txt, "map_crc=");
        assert_non_null(at);
        at[8] = at[8] == '0' ? '1' : '0';
        snprintf(b, sizeof b, "%s.cfg", other);
        assert_true(write_all(b, txt, cl));
        free(txt);
        snprintf(b, sizeof b, "%s.weights", other);
        assert_true(write_all(b, wb, wl));
        free(cb);
        free(wb);
    }
    rc = mmm_test_sh("'%s/mmm-eval' -q --map '%s' --query-log '%s' --vpc ocd --ocd model='%s' "
                     "> /dev/null 2> '%s'", mmm_test_bin_dir(), g->map_path, g->query_path, other,
                     errp);
    assert_int_equal(rc, 1);
    assert_true(mmm_test_file_has(errp, "trained for the map with checksum"));
    rc = mmm_test_sh("'%s/mmm-localize' -q --map '%s' --lcm-url 'file://%s?speed=0' "
                     "--out-url 'memq://' --vpc ocd --ocd model='%s' > /dev/null 2> '%s'",
                     mmm_test_bin_dir(), g->map_path, g->query_path, other, errp);
    assert_int_equal(rc, 1);
    assert_true(mmm_test_file_has(errp, "--vpc ocd"));
    assert_true(mmm_test_file_has(errp, "trained for the map with checksum"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ocd_cfg_codec_reads_the_base_model),
        cmocka_unit_test(test_ocd_data_holds_the_class_boxes),
        cmocka_unit_test(test_ocd_training_reaches_validation_map),
        cmocka_unit_test(test_ocd_files_load_and_match_in_process),
        cmocka_unit_test(test_ocd_classifier_scores_the_class_images),
        cmocka_unit_test(test_ocd_corrupt_or_mismatched_detector_is_clear_error),
        cmocka_unit_test(test_ocd_program_trains_and_reports),
        cmocka_unit_test(test_ocd_eval_and_localize_use_the_detector),
    };
    return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
