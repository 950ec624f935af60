/* test_cv: the OpenCV and Eigen shims' core entry points. */
#include "mmm_test.h"

#include <string.h>

#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"
#include "mmm_eig.h"

static void fill_pattern(uint8_t *px, uint32_t w, uint32_t h)
{
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            uint8_t *p = px + (y * w + x) * 3;
            p[0] = (uint8_t)(x * 4);
            p[1] = (uint8_t)(y * 4);
            p[2] = (uint8_t)((x / 8 + y / 8) % 2 ? 200 : 30);
        }
}

static void test_cv_png_round_trip_into_caller_buffer(void **state)
{
    (void)state;
    enum { W = 48, H = 32 };
    static uint8_t px[W * H * 3], out[W * H * 3];
    fill_pattern(px, W, H);
    mmm_img_u8_t v = {W, H, W * 3, 3, px};
    uint8_t *enc = NULL;
    size_t n = 0;
    assert_int_equal(mmm_cv_encode(&v, ".png", 0, &enc, &n), MMM_OK);
    uint32_t w, h;
    assert_int_equal(mmm_cv_probe(enc, n, &w, &h), MMM_OK);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    mmm_img_u8_mut_t d = {0, 0, 0, 3, out};
    assert_int_equal(mmm_cv_decode(enc, n, &d, sizeof out), MMM_OK);
    assert_int_equal(d.width, W);
    assert_memory_equal(out, px, sizeof px); /* PNG is lossless */
    /* a buffer one byte short is rejected, never written past */
    assert_int_equal(mmm_cv_decode(enc, n, &d, sizeof out - 1), MMM_E_FULL);
    free(enc);
}

static void test_cv_jpeg_probe_and_corrupt_data(void **state)
{
    (void)state;
    enum { W = 64, H = 40 };
    static uint8_t px[W * H * 3], gray[W * H];
    fill_pattern(px, W, H);
    mmm_img_u8_t v = {W, H, W * 3, 3, px};
    uint8_t *enc = NULL;
    size_t n = 0;
    assert_int_equal(mmm_cv_encode(&v, ".jpg", 90, &enc, &n), MMM_OK);
    uint32_t w, h;
    assert_int_equal(mmm_cv_probe(enc, n, &w, &h), MMM_OK);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    mmm_img_u8_mut_t d = {0, 0, 0, 1, gray};
    assert_int_equal(mmm_cv_decode(enc, n, &d, sizeof gray), MMM_OK);
    assert_int_equal(d.stride, W);
    uint8_t junk[100];
    memset(junk, 0x5a, sizeof junk);
    assert_int_equal(mmm_cv_decode(junk, sizeof junk, &d, sizeof gray), MMM_E_DECODE);
    /* a JPEG cut in half keeps its header: it must fail or decode, never crash */
    mmm_status_t s = mmm_cv_decode(enc, n / 2, &d, sizeof gray);
    assert_true(s == MMM_OK || s == MMM_E_DECODE);
    free(enc);
}

static void test_cv_convert_resize_rotate(void **state)
{
    (void)state;
    uint8_t rgb[2 * 2 * 3] = {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30};
    uint8_t bgr[12], small[3], rot[12];
    mmm_img_u8_t s = {2, 2, 6, 3, rgb};
    mmm_img_u8_mut_t d = {2, 2, 6, 3, bgr};
    assert_int_equal(mmm_cv_convert(&s, MMM_PIXFMT_RGB, &d), MMM_OK);
    assert_int_equal(bgr[0], 0);
    assert_int_equal(bgr[2], 255);
    assert_int_equal(mmm_cv_convert(&s, MMM_PIXFMT_GRAY, &d), MMM_E_INVAL); /* wrong channels */
    mmm_img_u8_mut_t r = {1, 1, 3, 3, small};
    assert_int_equal(mmm_cv_resize(&s, &r), MMM_OK);
    uint8_t col[6] = {1, 2, 3, 4, 5, 6}; /* 3 wide, 2 tall, gray */
    mmm_img_u8_t g = {3, 2, 3, 1, col};
    mmm_img_u8_mut_t gr = {2, 3, 2, 1, rot};
    assert_int_equal(mmm_cv_rotate90(&g, 1, &gr), MMM_OK); /* clockwise */
    assert_int_equal(rot[0], 4);
    assert_int_equal(rot[1], 1);
    mmm_img_u8_mut_t wrong = {3, 2, 3, 1, rot};
    assert_int_equal(mmm_cv_rotate90(&g, 1, &wrong), MMM_E_INVAL);
}

static void test_cv_orb_finds_descriptors_in_texture_and_roi(void **state)
{
    (void)state;
    enum { W = 160, H = 120, CAP = 300 };
    static uint8_t px[W * H];
    uint32_t seed = 12345;
    for (int y = 0; y < H; y += 4) /* random 4x4 blocks: plenty of corners */
        for (int x = 0; x < W; x += 4) {
            seed = seed * 1103515245u + 12345u;
            uint8_t v = (uint8_t)(seed >> 24);
            for (int dy = 0; dy < 4; dy++)
                for (int dx = 0; dx < 4; dx++)
                    px[(y + dy) * W + x + dx] = v;
        }
    mmm_cv_orb_t *orb = NULL;
    assert_int_equal(mmm_cv_orb_create(0, 20, &orb), MMM_E_INVAL);
    assert_int_equal(mmm_cv_orb_create(200, 20, &orb), MMM_OK);
    static uint8_t desc[CAP * 32];
    static float xy[CAP * 2];
    uint32_t n = 0;
    mmm_img_u8_t v = {W, H, W, 1, px};
    assert_int_equal(mmm_cv_orb_compute(orb, &v, NULL, desc, xy, CAP, &n), MMM_OK);
    assert_true(n > 50);
    uint32_t n2 = 0;
    static uint8_t desc2[CAP * 32];
    assert_int_equal(mmm_cv_orb_compute(orb, &v, NULL, desc2, NULL, CAP, &n2), MMM_OK);
    assert_int_equal(n2, n); /* deterministic */
    assert_memory_equal(desc, desc2, (size_t)n * 32);
    int32_t roi[4] = {40, 30, 60, 50};
    assert_int_equal(mmm_cv_orb_compute(orb, &v, roi, desc, xy, CAP, &n), MMM_OK);
    assert_true(n > 0);
    for (uint32_t k = 0; k < n; k++) {
        assert_true(xy[2 * k] >= 40 && xy[2 * k] < 100);
        assert_true(xy[2 * k + 1] >= 30 && xy[2 * k + 1] < 80);
    }
    assert_int_equal(mmm_cv_orb_compute(orb, &v, NULL, desc, xy, 5, &n), MMM_OK);
    assert_int_equal(n, 5); /* capped */
    mmm_cv_orb_destroy(orb);
}

static void test_eig_sym_eigenvalues(void **state)
{
    (void)state;
    double a[4] = {2, 1, 1, 2};
    double ev[2], vec[4];
    assert_int_equal(mmm_eig_sym_dense(a, 2, ev, vec), MMM_OK);
    MMM_ASSERT_NEAR(ev[0], 1, 1e-12);
    MMM_ASSERT_NEAR(ev[1], 3, 1e-12);
    MMM_ASSERT_NEAR(fabs(vec[0 * 2 + 1]), sqrt(0.5), 1e-12);
    double A[6] = {1, 0, 0, 1, 1, 1}, b[3] = {1, 2, 3.1}, x[2];
    assert_int_equal(mmm_eig_lstsq(A, 3, 2, b, x), MMM_OK);
    MMM_ASSERT_NEAR(x[0], 1.0333333333, 1e-6);
    assert_int_equal(mmm_eig_sym_dense(a, 0, ev, vec), MMM_E_INVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cv_png_round_trip_into_caller_buffer),
        cmocka_unit_test(test_cv_jpeg_probe_and_corrupt_data),
        cmocka_unit_test(test_cv_convert_resize_rotate),
        cmocka_unit_test(test_cv_orb_finds_descriptors_in_texture_and_roi),
        cmocka_unit_test(test_eig_sym_eigenvalues),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
