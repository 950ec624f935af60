/* test_orbpre: the ORB extractor with photometric preprocessing (mmm_cv.h orbpre block) and
 * its config plumbing (mmm_loctool.h). */
#include "mmm_test.h"

#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "mmm_cv.h"
#include "mmm_localizer.h"
#include "mmm_loctool.h"

enum { W = 320, H = 240, CAP = 2000 };

/* Random 4x4 blocks with levels lo..lo+span-1: corners everywhere, contrast set by span. */
static void fill_blocks(uint8_t *px, uint32_t lo, uint32_t span, uint32_t seed)
{
    for (int y = 0; y < H; y += 4)
        for (int x = 0; x < W; x += 4) {
            seed = seed * 1103515245u + 12345u;
            uint8_t v = (uint8_t)(lo + (seed >> 16) % span);
            for (int dy = 0; dy < 4; dy++)
                for (int dx = 0; dx < 4; dx++)
                    px[(y + dy) * W + x + dx] = v;
        }
}

static mmm_cv_orbpre_t *make(int mode, int fast, double gamma)
{
    mmm_cv_orbpre_params_t p = mmm_cv_orbpre_params_default();
    p.max_features = CAP;
    p.fast_threshold = fast;
    p.mode = mode;
    p.gamma = gamma;
    mmm_cv_orbpre_t *o = NULL;
    assert_int_equal(mmm_cv_orbpre_create(&p, &o), MMM_OK);
    assert_non_null(o);
    return o;
}

static void test_orbpre_rejects_bad_settings(void **state)
{
    (void)state;
    mmm_cv_orbpre_params_t p = mmm_cv_orbpre_params_default();
    assert_int_equal(p.max_features, 1000);
    assert_int_equal(p.fast_threshold, 20);
    assert_int_equal(p.mode, MMM_CV_ORBPRE_NONE);
    mmm_cv_orbpre_t *o = NULL;
    mmm_cv_orbpre_params_t q = p;
    q.mode = 3;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q = p;
    q.max_features = 0;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q = p;
    q.fast_threshold = 0;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q = p;
    q.clahe_tiles = 0;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q = p;
    q.gamma = 0;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    assert_int_equal(mmm_cv_orbpre_create(NULL, &o), MMM_E_INVAL);
    assert_null(o);
    int m = -1;
    assert_int_equal(mmm_cv_orbpre_mode_parse("clahe", &m), 1);
    assert_int_equal(m, MMM_CV_ORBPRE_CLAHE);
    assert_int_equal(mmm_cv_orbpre_mode_parse("equalize", &m), 1);
    assert_int_equal(m, MMM_CV_ORBPRE_EQUALIZE);
    assert_int_equal(mmm_cv_orbpre_mode_parse("none", &m), 1);
    assert_int_equal(m, MMM_CV_ORBPRE_NONE);
    assert_int_equal(mmm_cv_orbpre_mode_parse("CLAHE2", &m), 0);
    assert_string_equal(mmm_cv_orbpre_mode_name(MMM_CV_ORBPRE_CLAHE), "clahe");
    mmm_cv_orbpre_destroy(NULL);
}

static void test_orbpre_none_is_plain_orb(void **state)
{
    (void)state;
    static uint8_t px[W * H], d1[CAP * 32], d2[CAP * 32];
    fill_blocks(px, 0, 256, 7);
    mmm_img_u8_t v = {W, H, W, 1, px};
    mmm_cv_orb_t *orb = NULL;
    assert_int_equal(mmm_cv_orb_create(CAP, 20, &orb), MMM_OK);
    mmm_cv_orbpre_t *pre = make(MMM_CV_ORBPRE_NONE, 20, 1.0);
    uint32_t n1 = 0, n2 = 0;
    assert_int_equal(mmm_cv_orb_compute(orb, &v, NULL, d1, NULL, CAP, &n1), MMM_OK);
    assert_int_equal(mmm_cv_orbpre_compute(pre, &v, NULL, d2, NULL, CAP, &n2), MMM_OK);
    assert_true(n1 > 100);
    assert_int_equal(n1, n2);
    assert_memory_equal(d1, d2, (size_t)n1 * 32);
    mmm_img_u8_t out;
    assert_int_equal(mmm_cv_orbpre_apply(pre, &v, &out), MMM_OK);
    assert_ptr_equal(out.data, px); /* nothing to do: the input itself */
    mmm_cv_orbpre_destroy(pre);
    mmm_cv_orb_destroy(orb);
}

static void test_orbpre_clahe_stretches_dark_gradient(void **state)
{
    (void)state;
    static uint8_t px[W * H];
    for (int y = 0; y < H; y++) /* dark diagonal gradient, levels 0..31 */
        for (int x = 0; x < W; x++)
            px[y * W + x] = (uint8_t)((x + y) * 32 / (W + H));
    mmm_img_u8_t v = {W, H, W, 1, px};
    int modes[2] = {MMM_CV_ORBPRE_CLAHE, MMM_CV_ORBPRE_EQUALIZE};
    for (int k = 0; k < 2; k++) {
        mmm_cv_orbpre_t *o = make(modes[k], 20, 1.0);
        mmm_img_u8_t out;
        assert_int_equal(mmm_cv_orbpre_apply(o, &v, &out), MMM_OK);
        assert_int_equal(out.width, W);
        assert_int_equal(out.height, H);
        assert_int_equal(out.channels, 1);
        assert_true(out.data != px);
        uint32_t lo = 255, hi = 0, diff = 0;
        for (uint32_t y = 0; y < H; y++)
            for (uint32_t x = 0; x < W; x++) {
                uint8_t q = out.data[(size_t)y * out.stride + x];
                lo = q < lo ? q : lo;
                hi = q > hi ? q : hi;
                diff += q != px[y * W + x];
            }
        assert_true(diff > (uint32_t)(W * H / 2)); /* most pixels changed */
        print_message("%s: dark gradient 0..31 -> %u..%u\n", mmm_cv_orbpre_mode_name(modes[k]),
                      lo, hi);
        /* 32 levels stretched wider: CLAHE (clip 2) limits the slope, equalize does not */
        assert_true(hi - lo > (modes[k] == MMM_CV_ORBPRE_CLAHE ? 36u : 200u));
        assert_int_equal(px[0], 0);                /* the input is untouched */
        mmm_cv_orbpre_destroy(o);
    }
}

static void test_orbpre_clahe_finds_more_keypoints_on_dark_texture(void **state)
{
    (void)state;
    static uint8_t px[W * H], desc[CAP * 32];
    static float xy[CAP * 2];
    fill_blocks(px, 4, 18, 99); /* night-dark texture: contrast below FAST 20 */
    mmm_img_u8_t v = {W, H, W, 1, px};
    mmm_cv_orbpre_t *none = make(MMM_CV_ORBPRE_NONE, 20, 1.0);
    mmm_cv_orbpre_t *clahe = make(MMM_CV_ORBPRE_CLAHE, 20, 1.0);
    mmm_cv_orbpre_t *gam = make(MMM_CV_ORBPRE_NONE, 20, 0.4);
    uint32_t n0 = 0, n1 = 0, n2 = 0;
    assert_int_equal(mmm_cv_orbpre_compute(none, &v, NULL, desc, NULL, CAP, &n0), MMM_OK);
    assert_int_equal(mmm_cv_orbpre_compute(clahe, &v, NULL, desc, xy, CAP, &n1), MMM_OK);
    assert_int_equal(mmm_cv_orbpre_compute(gam, &v, NULL, desc, NULL, CAP, &n2), MMM_OK);
    assert_true(n1 > 200);
    assert_true(n1 > 4 * n0 + 50);
    assert_true(n2 > 2 * n0 + 50); /* gamma < 1 lifts the dark levels apart */
    /* an roi still bounds the keypoints after whole-image preprocessing */
    int32_t roi[4] = {80, 60, 120, 100};
    assert_int_equal(mmm_cv_orbpre_compute(clahe, &v, roi, desc, xy, CAP, &n1), MMM_OK);
    assert_true(n1 > 0);
    for (uint32_t k = 0; k < n1; k++) {
        assert_true(xy[2 * k] >= 80 && xy[2 * k] < 200);
        assert_true(xy[2 * k + 1] >= 60 && xy[2 * k + 1] < 160);
    }
    mmm_cv_orbpre_destroy(none);
    mmm_cv_orbpre_destroy(clahe);
    mmm_cv_orbpre_destroy(gam);
}

static void test_orbpre_bgr_equals_gray_and_is_deterministic(void **state)
{
    (void)state;
    static uint8_t px[W * H], bgr[W * H * 3], d1[CAP * 32], d2[CAP * 32];
    fill_blocks(px, 10, 40, 5);
    for (int i = 0; i < W * H; i++)
        bgr[3 * i] = bgr[3 * i + 1] = bgr[3 * i + 2] = px[i];
    mmm_img_u8_t g = {W, H, W, 1, px}, c = {W, H, W * 3, 3, bgr};
    mmm_cv_orbpre_t *o = make(MMM_CV_ORBPRE_CLAHE, 20, 1.0);
    uint32_t n1 = 0, n2 = 0;
    assert_int_equal(mmm_cv_orbpre_compute(o, &g, NULL, d1, NULL, CAP, &n1), MMM_OK);
    assert_int_equal(mmm_cv_orbpre_compute(o, &c, NULL, d2, NULL, CAP, &n2), MMM_OK);
    assert_true(n1 > 50);
    assert_int_equal(n1, n2);
    assert_memory_equal(d1, d2, (size_t)n1 * 32);
    assert_int_equal(mmm_cv_orbpre_compute(o, &g, NULL, d2, NULL, CAP, &n2), MMM_OK);
    assert_int_equal(n1, n2);
    assert_memory_equal(d1, d2, (size_t)n1 * 32);
    mmm_img_u8_t bad = {W, H, W - 1, 1, px};
    assert_int_equal(mmm_cv_orbpre_compute(o, &bad, NULL, d1, NULL, CAP, &n1), MMM_E_INVAL);
    mmm_cv_orbpre_destroy(o);
}

static void test_orbpre_night_frame_gets_more_keypoints(void **state)
{
    (void)state;
    const char *data = mmm_test_data_dir();
    char path[4096];
    struct stat sb;
    if (data)
        snprintf(path, sizeof path, "%s/gardens_point/night_right/Image100.jpg", data);
    if (!data || stat(path, &sb) != 0) {
        print_message("SKIP: gardens_point/night_right not found (set MMM_DATA_DIR or provide "
                      "../shared/data)\n");
        skip();
    }
    mmm_img_u8_mut_t img;
    assert_int_equal(mmm_cv_imread(path, 1, &img), MMM_OK);
    mmm_img_u8_t v = {img.width, img.height, img.stride, 1, img.data};
    enum { BIG = 50000 }; /* no cap: count every keypoint FAST 20 finds */
    static uint8_t desc[BIG * 32];
    mmm_cv_orbpre_params_t p = mmm_cv_orbpre_params_default();
    p.max_features = BIG;
    mmm_cv_orbpre_t *none = NULL, *clahe = NULL;
    assert_int_equal(mmm_cv_orbpre_create(&p, &none), MMM_OK);
    p.mode = MMM_CV_ORBPRE_CLAHE;
    assert_int_equal(mmm_cv_orbpre_create(&p, &clahe), MMM_OK);
    uint32_t n0 = 0, n1 = 0;
    assert_int_equal(mmm_cv_orbpre_compute(none, &v, NULL, desc, NULL, BIG, &n0), MMM_OK);
    assert_int_equal(mmm_cv_orbpre_compute(clahe, &v, NULL, desc, NULL, BIG, &n1), MMM_OK);
    print_message("night_right/Image100: ORB keypoints %u as is, %u after CLAHE\n", n0, n1);
    assert_true(n1 > n0);
    mmm_cv_orbpre_destroy(none);
    mmm_cv_orbpre_destroy(clahe);
    free(img.data);
}

static void test_orbpre_config_keys_reach_the_localizer_config(void **state)
{
    (void)state;
    char path[4096], err[256];
    snprintf(path, sizeof path, "%s/orbpre.conf", mmm_test_tmp_dir());
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fprintf(f, "orb_pre = clahe\norb_clahe_clip = 3.5\norb_clahe_tiles = 4\norb_gamma = 0.5\n");
    fclose(f);
    mmm_localizer_config_t c = mmm_localizer_config_default();
    assert_int_equal(c.orb_pre, MMM_CV_ORBPRE_NONE);
    assert_int_equal(mmm_lt_config_file(path, &c, err, sizeof err), MMM_OK);
    assert_int_equal(c.orb_pre, MMM_CV_ORBPRE_CLAHE);
    MMM_ASSERT_NEAR(c.orb_clahe_clip, 3.5, 1e-12);
    assert_int_equal(c.orb_clahe_tiles, 4);
    MMM_ASSERT_NEAR(c.orb_gamma, 0.5, 1e-12);
    f = fopen(path, "w");
    assert_non_null(f);
    fprintf(f, "orb_pre = sharpen\n");
    fclose(f);
    assert_int_equal(mmm_lt_config_file(path, &c, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "orb_pre"));
    remove(path);
}

static void test_orbpre_clis_take_the_flag(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir();
    char out[4096];
    snprintf(out, sizeof out, "%s/help.txt", mmm_test_tmp_dir());
    const char *progs[] = {"mmm-segment", "mmm-eval", "mmm-vocab", "mmm-localize"};
    for (int k = 0; k < 4; k++) {
        assert_int_equal(mmm_test_sh("'%s/%s' --help > '%s' 2>&1", bin, progs[k], out), 0);
        assert_true(mmm_test_file_has(out, "--orb-pre"));
    }
    /* an unknown mode is a usage error (exit 2) before any file is read */
    assert_int_equal(mmm_test_sh("'%s/mmm-segment' --edges /nonexistent -o /nonexistent "
                                 "--orb-pre sharpen 2> '%s'", bin, out), 2);
    assert_true(mmm_test_file_has(out, "--orb-pre"));
    assert_int_equal(mmm_test_sh("'%s/mmm-eval' --map /nonexistent --query-log /nonexistent "
                                 "--orb-pre sharpen 2> /dev/null", bin), 2);
    assert_int_equal(mmm_test_sh("'%s/mmm-vocab' --map /nonexistent --map-log /nonexistent "
                                 "-o /nonexistent --orb-pre sharpen 2> /dev/null", bin), 2);
    assert_int_equal(mmm_test_sh("'%s/mmm-localize' --map /nonexistent --orb-pre sharpen "
                                 "2> /dev/null", bin), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_orbpre_rejects_bad_settings),
        cmocka_unit_test(test_orbpre_none_is_plain_orb),
        cmocka_unit_test(test_orbpre_clahe_stretches_dark_gradient),
        cmocka_unit_test(test_orbpre_clahe_finds_more_keypoints_on_dark_texture),
        cmocka_unit_test(test_orbpre_bgr_equals_gray_and_is_deterministic),
        cmocka_unit_test(test_orbpre_night_frame_gets_more_keypoints),
        cmocka_unit_test(test_orbpre_config_keys_reach_the_localizer_config),
        cmocka_unit_test(test_orbpre_clis_take_the_flag),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
