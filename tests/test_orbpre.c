/* test_orbpre: the ORB extractor with photometric preprocessing and dense keypoints
 * (mmm_cv_orb.h orbpre block), the map's record of it (map format 4) and its config plumbing
 * (mmm_loctool.h, mmm-segment). */
#include "mmm_test.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"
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
    q.mode = 4;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q = p;
    q.grid_width = 47;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q = p;
    q.grid_width = 160;
    q.grid_step = 0;
    assert_int_equal(mmm_cv_orbpre_create(&q, &o), MMM_E_INVAL);
    q.grid_step = 65;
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
    assert_int_equal(mmm_cv_orbpre_mode_parse("patchnorm", &m), 1);
    assert_int_equal(m, MMM_CV_ORBPRE_PATCHNORM);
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
    char path[4096];
    if (!mmm_test_data_path(path, sizeof path, "gardens_point/night_right/Image100.jpg"))
        skip();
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

/* Real day -> night recognition by the dense front end alone: every 4th night_right frame
 * (50 queries) against all 200 day_left frames; each query descriptor votes for the day frame
 * that owns its nearest day descriptor (ratio test 0.8), as MMM-BOW votes for classes. Right
 * when the most-voted day frame is within +-2 of the query's index (chance 5 / 200). FAST
 * corners on the same frames recognise about 14 % (README); the dense patch-normalised grid
 * should do far better than chance. */
static int hamming32(const uint8_t *a, const uint8_t *b)
{
    uint64_t t = 0;
    for (int k = 0; k < 32; k += 8) { /* SWAR bit count: no popcount call per word */
        uint64_t x, y;
        memcpy(&x, a + k, 8);
        memcpy(&y, b + k, 8);
        x ^= y;
        x = x - ((x >> 1) & 0x5555555555555555ull);
        x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
        t += (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    }
    return (int)((t * 0x0101010101010101ull) >> 56);
}

static void test_orbpre_dense_patchnorm_recognises_night_frames(void **state)
{
    (void)state;
    char path[4096];
    if (!mmm_test_data_path(path, sizeof path, "gardens_point/day_left/Image000.jpg"))
        skip();
    const char *data = mmm_test_data_dir();
    enum { N = 200, PER = 600, QSTEP = 4, DSTEP = 1 };
    mmm_cv_orbpre_params_t p = mmm_cv_orbpre_params_default();
    p.max_features = PER;
    p.mode = MMM_CV_ORBPRE_PATCHNORM;
    p.grid_width = 200;
    p.grid_step = 4;
    mmm_cv_orbpre_t *o = NULL;
    assert_int_equal(mmm_cv_orbpre_create(&p, &o), MMM_OK);
    uint8_t *day = malloc((size_t)N * PER * 32);
    uint16_t *owner = malloc((size_t)N * PER * sizeof *owner);
    static uint8_t q[PER * 32];
    assert_non_null(day);
    assert_non_null(owner);
    size_t nd = 0;
    for (int i = 0; i < N; i += DSTEP) {
        snprintf(path, sizeof path, "%s/gardens_point/day_left/Image%03d.jpg", data, i);
        mmm_img_u8_mut_t img;
        assert_int_equal(mmm_cv_imread(path, 1, &img), MMM_OK);
        mmm_img_u8_t v = {img.width, img.height, img.stride, 1, img.data};
        uint32_t n = 0;
        assert_int_equal(mmm_cv_orbpre_compute(o, &v, NULL, day + nd * 32, NULL, PER, &n),
                         MMM_OK);
        assert_true(n > 300); /* 960 x 540 -> 200 x 113: 42 x 21 grid points */
        for (uint32_t k = 0; k < n; k++)
            owner[nd + k] = (uint16_t)i;
        nd += n;
        free(img.data);
    }
    int right = 0, right5 = 0, queries = 0;
    for (int i = 0; i < N; i += QSTEP, queries++) {
        snprintf(path, sizeof path, "%s/gardens_point/night_right/Image%03d.jpg", data, i);
        mmm_img_u8_mut_t img;
        assert_int_equal(mmm_cv_imread(path, 1, &img), MMM_OK);
        mmm_img_u8_t v = {img.width, img.height, img.stride, 1, img.data};
        uint32_t n = 0;
        assert_int_equal(mmm_cv_orbpre_compute(o, &v, NULL, q, NULL, PER, &n), MMM_OK);
        free(img.data);
        int votes[N] = {0};
        for (uint32_t k = 0; k < n; k++) {
            int b1 = 257, b2 = 257, bi = -1;
            for (size_t j = 0; j < nd; j++) {
                int d = hamming32(q + (size_t)k * 32, day + j * 32);
                if (d < b1) {
                    b2 = b1;
                    b1 = d;
                    bi = (int)j;
                } else if (d < b2) {
                    b2 = d;
                }
            }
            if (bi >= 0 && b1 < 0.8 * b2)
                votes[owner[bi]]++;
        }
        for (int r = 0; r < 5; r++) { /* the five most-voted day frames, in order */
            int best = 0;
            for (int j = 1; j < N; j++)
                if (votes[j] > votes[best])
                    best = j;
            if (abs(best - i) <= 2) {
                right += r == 0;
                right5++;
                break;
            }
            votes[best] = -1;
        }
    }
    print_message("dense patchnorm 200/4: %d of %d night frames find their day frame (+-2) "
                  "first, %d among the first 5 (chance 2.5 %% and 12 %%)\n", right, queries,
                  right5);
    assert_true(right >= 8);   /* >= 16 %: over 6 times chance */
    assert_true(right5 >= 15); /* >= 30 %: 2.5 times chance */
    free(day);
    free(owner);
    mmm_cv_orbpre_destroy(o);
}

static void test_orbpre_front_end_keys_belong_to_the_map(void **state)
{
    (void)state;
    char path[4096], err[256];
    snprintf(path, sizeof path, "%s/orbpre.conf", mmm_test_tmp_dir());
    const char *keys[] = {"orb_pre = clahe", "orb_clahe_clip = 3.5", "orb_clahe_tiles = 4",
                          "orb_gamma = 0.5", "orb_grid_width = 200", "orb_grid_step = 4"};
    for (int k = 0; k < 6; k++) {
        FILE *f = fopen(path, "w");
        assert_non_null(f);
        fprintf(f, "orb_max_features = 800\n%s\n", keys[k]);
        fclose(f);
        mmm_localizer_config_t c = mmm_localizer_config_default();
        err[0] = 0;
        assert_int_equal(mmm_lt_config_file(path, &c, err, sizeof err), MMM_E_DECODE);
        assert_non_null(strstr(err, "the map records"));
        assert_non_null(strstr(err, ":2:")); /* names the line */
    }
    remove(path);
    /* the localizer's extractor settings come from the map's record */
    mmm_map_t map;
    memset(&map, 0, sizeof map);
    mmm_cv_orbpre_params_t p = mmm_localizer_orbpre_params(&map, 700, 15);
    assert_int_equal(p.max_features, 700);
    assert_int_equal(p.fast_threshold, 15);
    assert_int_equal(p.mode, MMM_CV_ORBPRE_NONE); /* zeros: the defaults, FAST keypoints */
    assert_int_equal(p.clahe_tiles, 8);
    MMM_ASSERT_NEAR(p.gamma, 1.0, 0);
    assert_int_equal(p.grid_width, 0);
    assert_int_equal(p.grid_step, 4);
    map.m.orb_pre_mode = MMM_CV_ORBPRE_PATCHNORM;
    map.m.orb_clahe_clip = 3.5;
    map.m.orb_clahe_tiles = 4;
    map.m.orb_gamma = 0.5;
    map.m.orb_grid_width_px = 200;
    map.m.orb_grid_step_px = 3;
    p = mmm_localizer_orbpre_params(&map, 700, 15);
    assert_int_equal(p.mode, MMM_CV_ORBPRE_PATCHNORM);
    MMM_ASSERT_NEAR(p.clahe_clip, 3.5, 0);
    assert_int_equal(p.clahe_tiles, 4);
    MMM_ASSERT_NEAR(p.gamma, 0.5, 0);
    assert_int_equal(p.grid_width, 200);
    assert_int_equal(p.grid_step, 3);
    char d[160];
    assert_string_equal(mmm_localizer_orbpre_describe(&map, d, sizeof d),
                        "pre patchnorm clip 3.5 tiles 4 gamma 0.5 grid 200/3");
}

static void test_orbpre_dense_grid_places_roi_and_cap(void **state)
{
    (void)state;
    static uint8_t px[W * H], d1[CAP * 32], d2[CAP * 32];
    static float xy[CAP * 2];
    fill_blocks(px, 0, 256, 3);
    mmm_img_u8_t v = {W, H, W, 1, px};
    mmm_cv_orbpre_params_t p = mmm_cv_orbpre_params_default();
    p.max_features = CAP;
    p.grid_width = 160; /* 320 x 240 -> 160 x 120; points 16..143 x 16..103 every 8 px */
    p.grid_step = 8;
    mmm_cv_orbpre_t *o = NULL;
    assert_int_equal(mmm_cv_orbpre_create(&p, &o), MMM_OK);
    mmm_img_u8_t out;
    assert_int_equal(mmm_cv_orbpre_apply(o, &v, &out), MMM_OK);
    assert_int_equal(out.width, 160);
    assert_int_equal(out.height, 120);
    uint32_t n = 0;
    assert_int_equal(mmm_cv_orbpre_compute(o, &v, NULL, d1, xy, CAP, &n), MMM_OK);
    assert_int_equal(n, 16u * 11u);
    /* raster order, in the input's pixels: grid x 16 + 8i -> (x + 0.5) * 2 - 0.5 */
    MMM_ASSERT_NEAR(xy[0], 32.5, 1e-4);
    MMM_ASSERT_NEAR(xy[1], 32.5, 1e-4);
    MMM_ASSERT_NEAR(xy[2], 48.5, 1e-4);
    MMM_ASSERT_NEAR(xy[2 * 16 + 1], 48.5, 1e-4);
    /* deterministic */
    uint32_t n2 = 0;
    assert_int_equal(mmm_cv_orbpre_compute(o, &v, NULL, d2, NULL, CAP, &n2), MMM_OK);
    assert_int_equal(n, n2);
    assert_memory_equal(d1, d2, (size_t)n * 32);
    /* an roi keeps exactly the grid points whose place falls inside it */
    int32_t roi[4] = {60, 40, 100, 80}; /* x 60..159, y 40..119 */
    uint32_t want = 0;
    for (int gy = 16; gy < 120 - 16; gy += 8)
        for (int gx = 16; gx < 160 - 16; gx += 8) {
            double x = (gx + 0.5) * 2 - 0.5, y = (gy + 0.5) * 2 - 0.5;
            want += x >= 60 && x < 160 && y >= 40 && y < 120;
        }
    assert_int_equal(mmm_cv_orbpre_compute(o, &v, roi, d2, xy, CAP, &n2), MMM_OK);
    assert_int_equal(n2, want);
    for (uint32_t k = 0; k < n2; k++) {
        assert_true(xy[2 * k] >= 60 && xy[2 * k] < 160);
        assert_true(xy[2 * k + 1] >= 40 && xy[2 * k + 1] < 120);
    }
    /* beyond cap: an even subsample, first point kept */
    assert_int_equal(mmm_cv_orbpre_compute(o, &v, NULL, d2, xy, 10, &n2), MMM_OK);
    assert_int_equal(n2, 10);
    assert_memory_equal(d2, d1, 32);
    MMM_ASSERT_NEAR(xy[0], 32.5, 1e-4);
    /* an roi off the image gives nothing */
    int32_t off[4] = {400, 400, 10, 10};
    assert_int_equal(mmm_cv_orbpre_compute(o, &v, off, d2, xy, CAP, &n2), MMM_OK);
    assert_int_equal(n2, 0);
    mmm_cv_orbpre_destroy(o);
}

static void test_orbpre_patchnorm_undoes_gain_and_offset(void **state)
{
    (void)state;
    static uint8_t px[W * H], dark[W * H], a[W * H];
    fill_blocks(px, 40, 160, 11);
    for (int i = 0; i < W * H; i++) /* a night version: gain 0.25, offset 6 */
        dark[i] = (uint8_t)(6 + px[i] / 4);
    mmm_img_u8_t v = {W, H, W, 1, px}, vd = {W, H, W, 1, dark};
    mmm_cv_orbpre_t *o = make(MMM_CV_ORBPRE_PATCHNORM, 20, 1.0);
    mmm_img_u8_t out;
    assert_int_equal(mmm_cv_orbpre_apply(o, &v, &out), MMM_OK);
    for (uint32_t y = 0; y < H; y++)
        memcpy(a + (size_t)y * W, out.data + (size_t)y * out.stride, W);
    assert_int_equal(mmm_cv_orbpre_apply(o, &vd, &out), MMM_OK);
    uint32_t far = 0, dmax = 0;
    uint64_t lo = 0, hi = 0;
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++) {
            int d = abs((int)a[y * W + x] - (int)out.data[(size_t)y * out.stride + x]);
            far += d > 6; /* the dark copy lost 2 bits to rounding */
            dmax = (uint32_t)d > dmax ? (uint32_t)d : dmax;
            lo += a[y * W + x] < 100;
            hi += a[y * W + x] > 156;
        }
    print_message("patchnorm: bright vs 0.25x dark copy, max |diff| %u, %u of %u px > 6\n", dmax,
                  far, W * H);
    assert_true(far < W * H / 100);
    assert_true(lo > W * H / 20 && hi > W * H / 20); /* contrast spread over the range */
    mmm_cv_orbpre_destroy(o);
}

static void test_orbpre_only_the_map_maker_takes_the_flag(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir();
    char out[4096];
    snprintf(out, sizeof out, "%s/help.txt", mmm_test_tmp_dir());
    const char *progs[] = {"mmm-segment", "mmm-eval", "mmm-vocab", "mmm-localize"};
    for (int k = 0; k < 4; k++) {
        assert_int_equal(mmm_test_sh("'%s/%s' --help > '%s' 2>&1", bin, progs[k], out), 0);
        /* mmm-segment sets the front end; the others say they take the map's */
        assert_int_equal(mmm_test_file_has(out, "--orb-pre"), k == 0);
        if (k > 0)
            assert_true(mmm_test_file_has(out, "the map records"));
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
        cmocka_unit_test(test_orbpre_front_end_keys_belong_to_the_map),
        cmocka_unit_test(test_orbpre_dense_grid_places_roi_and_cap),
        cmocka_unit_test(test_orbpre_dense_patchnorm_recognises_night_frames),
        cmocka_unit_test(test_orbpre_patchnorm_undoes_gain_and_offset),
        cmocka_unit_test(test_orbpre_only_the_map_maker_takes_the_flag),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
