/* test_klt.c - KLT tracker: translation tracking, pyramid depth for large motion, ids never
 * reused, capacity, reset, oversize frames, determinism, and a real ViSP sequence. */
#include "mmm_test.h"

#include <dirent.h>
#include <string.h>

#include "mmm_cv_img.h"
#include "mmm_cv_klt.h"
#include "mmm_klt.h"
#include "mmm_mapper_fixture.h"

#define W 320u
#define H 240u
#define TW 1200u
#define TH 900u

typedef struct fx {
    mmm_klt_t k;
    void *mem;
    uint8_t *tex;
    uint8_t *frame;
} fx_t;

static int setup_cfg(void **state, const mmm_klt_config_t *cfg)
{
    fx_t *f = calloc(1, sizeof *f);
    size_t n = mmm_klt_mem_size(cfg);
    assert_true(n > 0);
    f->mem = malloc(n);
    assert_int_equal(mmm_klt_init(&f->k, cfg, f->mem, n), MMM_OK);
    f->tex = fx_texture(TW, TH, 7);
    f->frame = malloc((size_t)W * H);
    *state = f;
    return 0;
}

static int setup(void **state)
{
    mmm_klt_config_t cfg;
    mmm_klt_config_default(&cfg, W, H);
    return setup_cfg(state, &cfg);
}

static int teardown(void **state)
{
    fx_t *f = *state;
    mmm_klt_fini(&f->k);
    free(f->mem);
    free(f->tex);
    free(f->frame);
    free(f);
    return 0;
}

static void push_at(fx_t *f, uint32_t x0, uint32_t y0)
{
    fx_crop(f->tex, TW, x0, y0, W, H, 1, f->frame);
    mmm_img_u8_t v = {W, H, W, 1, f->frame};
    assert_int_equal(mmm_klt_step(&f->k, &v), MMM_OK);
}

/* Track ids and points of every slot, copied (free with snap_free). */
typedef struct snap {
    uint64_t *id;
    float *x, *y;
} snap_t;

static snap_t snapshot(const fx_t *f)
{
    uint32_t cap = mmm_klt_capacity(&f->k);
    snap_t r = {calloc(cap, sizeof(uint64_t)), calloc(cap, sizeof(float)),
                calloc(cap, sizeof(float))};
    assert_true(r.id && r.x && r.y);
    for (uint32_t s = 0; s < cap; s++) {
        r.id[s] = f->k.id[s];
        r.x[s] = f->k.x_px[s];
        r.y[s] = f->k.y_px[s];
    }
    return r;
}

static void snap_free(snap_t *s)
{
    free(s->id);
    free(s->x);
    free(s->y);
}

static void test_klt_rejects_invalid_config(void **state)
{
    (void)state;
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, W, H);
    mmm_klt_config_t bad = c;
    bad.max_tracks = 0;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.win_px = 20; /* even window */
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.quality = 0.0f;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.max_corners = c.max_tracks + 1;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.levels = 9;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.min_levels = c.levels + 1;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.level_margin = 0.0f;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.retry_ratio = NAN;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.fb_levels = -2;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.fb_levels = 9;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.predict = 2;
    assert_int_equal(mmm_klt_mem_size(&bad), 0);
    bad = c;
    bad.levels = 9;
    mmm_klt_t k;
    char small[64];
    assert_int_equal(mmm_klt_init(&k, &bad, small, sizeof small), MMM_E_INVAL);
    assert_int_equal(mmm_klt_init(&k, &c, small, sizeof small), MMM_E_NOMEM);
}

/* Points follow a known translation to within a fraction of a pixel. */
static void test_klt_tracks_translation(void **state)
{
    fx_t *f = *state;
    push_at(f, 100, 100);
    uint32_t cap = mmm_klt_capacity(&f->k);
    assert_true(mmm_klt_track_count(&f->k) >= 150); /* 200 corners asked for */
    snap_t s0 = snapshot(f);
    uint64_t *id0 = s0.id;
    float *x0 = s0.x, *y0 = s0.y;
    for (int t = 1; t <= 10; t++) /* the scene moves left/up: points move by (-3, -2) */
        push_at(f, 100 + 3u * (uint32_t)t, 100 + 2u * (uint32_t)t);
    int checked = 0;
    double maxerr = 0, sumerr = 0;
    for (uint32_t s = 0; s < cap; s++) {
        if (!id0[s] || f->k.id[s] != id0[s])
            continue;
        double ex = fabs(f->k.x_px[s] - (x0[s] - 30.0f)), ey = fabs(f->k.y_px[s] - (y0[s] - 20.0f));
        sumerr += ex + ey;
        if (ex > maxerr) maxerr = ex;
        if (ey > maxerr) maxerr = ey;
        assert_int_equal(f->k.age[s], 11);
        checked++;
    }
    double meanerr = checked ? sumerr / (2.0 * checked) : 1e9;
    print_message("translation: %d tracks survived 10 frames, error mean %.3f max %.3f px\n",
                  checked, meanerr, maxerr);
    assert_true(checked >= 100);
    assert_true(meanerr < 0.1);  /* accumulated over 10 frames */
    assert_true(maxerr < 1.0);
    snap_free(&s0);
}

/* gardens_point-like motion (33 px a frame) needs the pyramid: survival with the default
 * 4 levels vs none. */
static double survival_at_shift(uint32_t levels, uint32_t shift)
{
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, W, H);
    c.levels = levels;
    c.adaptive_levels = 0; /* the fixed depth under test */
    c.min_levels = 0;
    void *st;
    setup_cfg(&st, &c);
    fx_t *f = st;
    /* Survival = 1 - (LK + forward-backward deaths) / tracks offered, over 8 frame pairs;
     * points that leave the image are not counted as failures. */
    uint64_t offered = 0;
    push_at(f, 50, 50);
    for (uint32_t t = 1; t <= 8; t++) {
        offered += mmm_klt_track_count(&f->k);
        push_at(f, 50 + shift * t, 50 + shift * t / 3);
    }
    uint64_t died = f->k.stats.died_lk + f->k.stats.died_fb;
    double surv = offered ? 1.0 - (double)died / (double)offered : 0.0;
    teardown(&st);
    return surv;
}

static void test_klt_pyramid_handles_33px_motion(void **state)
{
    (void)state;
    double deep = survival_at_shift(4, 33), flat = survival_at_shift(0, 33);
    double deep_small = survival_at_shift(4, 3);
    print_message("survival per frame at 33 px: 4 levels %.3f, 0 levels %.3f; at 3 px: %.3f\n",
                  deep, flat, deep_small);
    assert_true(deep > 0.6);
    assert_true(flat < deep - 0.3);
    assert_true(deep_small > 0.85);
}

static void test_klt_levels_for_covers_motion(void **state)
{
    (void)state;
    /* win 21: half 10 px; reach(L) = 10 (2^(L+1) - 1) = 10, 30, 70, 150, 310 px */
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 1, 2.0f, 2.0f), 1);   /* 4 <= 30 */
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 0, 2.0f, 2.0f), 0);   /* 4 <= 10 */
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 1, 2.0f, 33.0f), 2);  /* 66 <= 70 */
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 1, 2.0f, 36.0f), 3);  /* 72 > 70 */
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 1, 2.0f, 500.0f), 4); /* none reaches */
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 1, 2.0f, INFINITY), 4);
    assert_int_equal(mmm_cv_klt_levels_for(21, 4, 1, 2.0f, NAN), 4);
    assert_int_equal(mmm_cv_klt_levels_for(21, 2, 5, 2.0f, 1.0f), 2); /* min clipped to max */
}

/* Adaptive depth: slow motion runs shallow, and a sudden jump (3 px a frame, then one 33 px
 * step) is caught by the full-depth retry, so the tracks survive as with the fixed depth. */
typedef struct jump_run {
    uint32_t live_after_jump;
    uint64_t levels_sum, tracked_frames, retried, rescued;
} jump_run_t;

static jump_run_t run_jump(uint32_t adaptive)
{
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, W, H);
    c.adaptive_levels = adaptive;
    void *st;
    setup_cfg(&st, &c);
    fx_t *f = st;
    uint32_t x = 40, y = 40;
    for (int t = 0; t < 10; t++) {
        push_at(f, x, y);
        x += 3;
        y += 1;
    }
    uint32_t before = mmm_klt_track_count(&f->k);
    uint64_t born = f->k.stats.born;
    push_at(f, x + 30, y + 11); /* the jump */
    jump_run_t r;
    /* tracks that came through the jump (new corners of this frame not counted) */
    r.live_after_jump = mmm_klt_track_count(&f->k) - (uint32_t)(f->k.stats.born - born);
    r.levels_sum = f->k.stats.levels_sum;
    r.tracked_frames = f->k.stats.tracked_frames;
    r.retried = f->k.stats.retried;
    r.rescued = f->k.stats.rescued;
    print_message("adaptive %u: %u live before the jump, %u through it; levels mean %.2f, "
                  "retried %llu, rescued %llu\n",
                  adaptive, before, r.live_after_jump,
                  (double)r.levels_sum / (double)r.tracked_frames,
                  (unsigned long long)r.retried, (unsigned long long)r.rescued);
    teardown(&st);
    return r;
}

static void test_klt_adaptive_depth_survives_jump(void **state)
{
    (void)state;
    jump_run_t fixed = run_jump(0), ad = run_jump(1);
    assert_int_equal(fixed.levels_sum, 4 * fixed.tracked_frames);
    assert_true(ad.levels_sum < 2 * ad.tracked_frames); /* mostly 1 level at 3 px a frame */
    assert_true(fixed.live_after_jump > 100);
    assert_true(ad.retried > 0 && ad.rescued > 0);
    assert_true((double)ad.live_after_jump >= 0.95 * (double)fixed.live_after_jump);
}

/* The forward-backward check must still kill tracks whose patch is gone when the backward
 * pass is seeded at the original point (fb_levels >= 0): a 33 px step where a 90 x 70 block
 * of the next frame shows other texture (an occluder). Tracks outside the block survive. */
typedef struct occl_run {
    uint32_t in_block, in_block_kept, outside, outside_kept, outside_off;
} occl_run_t;

static occl_run_t run_occlusion(int32_t fb_levels)
{
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, W, H);
    c.fb_levels = fb_levels;
    c.adaptive_levels = 0;
    c.max_corners = 1000;
    void *st;
    setup_cfg(&st, &c);
    fx_t *f = st;
    push_at(f, 60, 60);
    uint32_t cap = mmm_klt_capacity(&f->k);
    snap_t s0 = snapshot(f);
    uint64_t *id0 = s0.id;
    float *x0 = s0.x, *y0 = s0.y;
    const uint32_t bx = 120, by = 80, bw = 90, bh = 70; /* block in the next frame */
    fx_crop(f->tex, TW, 60 + 33, 60 + 11, W, H, 1, f->frame);
    for (uint32_t y = 0; y < bh; y++) /* occluder: texture from far away */
        memcpy(f->frame + (size_t)(by + y) * W + bx, f->tex + (size_t)(700 + y) * TW + 900, bw);
    mmm_img_u8_t v = {W, H, W, 1, f->frame};
    assert_int_equal(mmm_klt_step(&f->k, &v), MMM_OK);
    occl_run_t r = {0, 0, 0, 0, 0};
    for (uint32_t s = 0; s < cap; s++) {
        if (!id0[s])
            continue;
        float ex = x0[s] - 33.0f, ey = y0[s] - 11.0f; /* where the point should be */
        if (ex < 12 || ey < 12 || ex > W - 13 || ey > H - 13)
            continue; /* near the border: may leave the image */
        /* a window that overlaps the block's edge is ambiguous: count clear cases only */
        int inside = ex >= bx + 12 && ex <= bx + bw - 12 && ey >= by + 12 && ey <= by + bh - 12;
        int outside = ex < bx - 12 || ex > bx + bw + 12 || ey < by - 12 || ey > by + bh + 12;
        int kept = f->k.id[s] == id0[s];
        if (inside) {
            r.in_block++;
            r.in_block_kept += (uint32_t)kept;
        } else if (outside) {
            r.outside++;
            r.outside_kept += (uint32_t)kept;
            if (kept) /* kept tracks outside should be where the motion says */
                r.outside_off += (uint32_t)(fabsf(f->k.x_px[s] - ex) > 1.0f ||
                                            fabsf(f->k.y_px[s] - ey) > 1.0f);
        }
    }
    print_message("fb_levels %d: occluded %u kept %u; clear %u kept %u (%u more than 1 px off)\n",
                  fb_levels, r.in_block, r.in_block_kept, r.outside, r.outside_kept,
                  r.outside_off);
    snap_free(&s0);
    teardown(&st);
    return r;
}

static void test_klt_seeded_backward_kills_occluded(void **state)
{
    (void)state;
    /* Measured (320 x 240, 1000 corners): occluded 44, kept 2 / 14 / 5 / 4 / 2 for
     * fb_levels -1 / 0 / 1 / 2 / 3; clear 615, kept 586-596, with 2 false accepts (far off)
     * at fb_levels 0, 1 at 1 and none otherwise. The seeded check with 0 levels is
     * too weak; 1 (the default) keeps a little more of both than the independent one. */
    const int32_t modes[] = {-1, 1, 2};
    for (size_t i = 0; i < sizeof modes / sizeof modes[0]; i++) {
        occl_run_t r = run_occlusion(modes[i]);
        assert_true(r.in_block >= 30 && r.outside >= 500);
        assert_true(r.in_block_kept * 100u <= 15u * r.in_block); /* occluded points die */
        assert_true(r.outside_kept >= (r.outside * 9u) / 10u);  /* visible ones live */
        assert_true(r.outside_off * 100u <= r.outside_kept);     /* <= 1 % false accepts */
    }
}

/* Prediction: at a steady 20 px a frame, starting each point at its last displacement leaves
 * a near-zero error, so the adaptive depth drops to the minimum (1); without it, 20 px needs
 * 2 levels (reach 30 px < margin 2 x 20 px <= 70 px, see mmm_cv_klt_levels_for). */
static void run_steady(uint32_t predict, uint64_t *levels_sum, uint64_t *frames, uint32_t *live)
{
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, W, H);
    c.predict = predict;
    void *st;
    setup_cfg(&st, &c);
    fx_t *f = st;
    for (uint32_t t = 0; t < 12; t++)
        push_at(f, 20 + 20 * t, 40 + 6 * t);
    *levels_sum = f->k.stats.levels_sum;
    *frames = f->k.stats.tracked_frames;
    *live = (uint32_t)(f->k.stats.born - f->k.stats.died_lk - f->k.stats.died_fb -
                       f->k.stats.died_border);
    print_message("predict %u: levels mean %.2f, live %u, died lk %llu fb %llu\n", predict,
                  (double)*levels_sum / (double)*frames, *live,
                  (unsigned long long)f->k.stats.died_lk, (unsigned long long)f->k.stats.died_fb);
    teardown(&st);
}

static void test_klt_prediction_tracks_shallow(void **state)
{
    (void)state;
    uint64_t l0, f0, l1, f1;
    uint32_t live0, live1;
    run_steady(0, &l0, &f0, &live0);
    run_steady(1, &l1, &f1, &live1);
    assert_int_equal(f0, 11);
    assert_int_equal(f1, 11);
    assert_true(l0 >= 2 * f0);     /* 20 px: 2 levels after the first full-depth frame */
    assert_true(l1 <= f1 + 4);     /* predicted: 1 level (min) after the first two frames */
    assert_true((double)live1 >= 0.97 * (double)live0);
}

static void test_klt_ids_never_reused(void **state)
{
    fx_t *f = *state;
    uint64_t last_max = 0;
    for (int t = 0; t < 30; t++) {
        if (t == 15)
            mmm_klt_reset(&f->k); /* ids go on increasing across a reset */
        push_at(f, 10u + (uint32_t)(t * 13 % 400), 20u + (uint32_t)(t * 7 % 300));
        uint64_t mx = 0;
        uint32_t live = 0;
        for (uint32_t s = 0; s < mmm_klt_capacity(&f->k); s++) {
            uint64_t id = mmm_klt_track_id(&f->k, s);
            if (!id)
                continue;
            live++;
            if (id > mx)
                mx = id;
            for (uint32_t r = s + 1; r < mmm_klt_capacity(&f->k); r++)
                assert_true(mmm_klt_track_id(&f->k, r) != id);
        }
        assert_int_equal(live, mmm_klt_track_count(&f->k));
        assert_true(mx >= last_max);
        last_max = mx;
    }
    /* every id handed out is unique: next_id - 1 == born */
    assert_int_equal(f->k.next_id - 1, f->k.stats.born);
}

static void test_klt_full_rejects_extra_corners(void **state)
{
    (void)state;
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, W, H);
    c.max_tracks = 50; /* before: 0 live; after frame 1: 50 live (capacity), no more */
    c.max_corners = 50;
    c.refill_min_free = 1;
    void *st;
    setup_cfg(&st, &c);
    fx_t *f = st;
    push_at(f, 0, 0);
    assert_int_equal(mmm_klt_track_count(&f->k), 50);
    push_at(f, 1, 0);
    assert_true(mmm_klt_track_count(&f->k) <= 50);
    assert_int_equal(f->k.nfree + mmm_klt_track_count(&f->k), 50);
    teardown(&st);
}

static void test_klt_reset_returns_to_initial_state(void **state)
{
    fx_t *f = *state;
    push_at(f, 0, 0);
    push_at(f, 2, 1);
    assert_true(mmm_klt_track_count(&f->k) > 0);
    uint32_t live = mmm_klt_track_count(&f->k);
    mmm_klt_reset(&f->k);
    assert_int_equal(mmm_klt_track_count(&f->k), 0);
    assert_int_equal(f->k.nfree, mmm_klt_capacity(&f->k));
    assert_int_equal(f->k.stats.died_reset, live);
    assert_false(mmm_cv_klt_can_track(f->k.cv));
    push_at(f, 5, 5); /* detects afresh */
    assert_true(mmm_klt_track_count(&f->k) > 0);
}

static void test_klt_oversize_frame_rejected(void **state)
{
    fx_t *f = *state;
    uint8_t *big = calloc((size_t)(W + 1) * H, 1);
    mmm_img_u8_t v = {W + 1, H, W + 1, 1, big};
    assert_int_equal(mmm_klt_step(&f->k, &v), MMM_E_FULL);
    assert_int_equal(mmm_klt_track_count(&f->k), 0);
    free(big);
    mmm_img_u8_t c3 = {W, H, W * 3, 3, f->frame};
    assert_int_equal(mmm_klt_step(&f->k, &c3), MMM_E_INVAL);
}

static void test_klt_size_change_restarts(void **state)
{
    fx_t *f = *state;
    push_at(f, 0, 0);
    uint32_t live = mmm_klt_track_count(&f->k);
    fx_crop(f->tex, TW, 0, 0, W / 2, H / 2, 1, f->frame);
    mmm_img_u8_t v = {W / 2, H / 2, W / 2, 1, f->frame};
    assert_int_equal(mmm_klt_step(&f->k, &v), MMM_OK);
    assert_int_equal(f->k.stats.died_reset, live);
    assert_int_equal(f->k.width_px, W / 2);
    assert_true(mmm_klt_track_count(&f->k) > 0);
}

static void test_klt_same_input_same_output(void **state)
{
    (void)state;
    void *s1, *s2;
    setup(&s1);
    setup(&s2);
    fx_t *a = s1, *b = s2;
    for (uint32_t t = 0; t < 12; t++) {
        push_at(a, 10 + 5 * t, 10 + 2 * t);
        push_at(b, 10 + 5 * t, 10 + 2 * t);
    }
    uint32_t cap = mmm_klt_capacity(&a->k);
    assert_memory_equal(a->k.id, b->k.id, cap * sizeof(uint64_t));
    for (uint32_t s = 0; s < cap; s++)
        if (a->k.id[s]) {
            assert_true(a->k.x_px[s] == b->k.x_px[s]);
            assert_true(a->k.y_px[s] == b->k.y_px[s]);
        }
    teardown(&s1);
    teardown(&s2);
}

/* A real camera sequence (ViSP cube): tracks persist over many frames. */
static void test_klt_tracks_visp_cube(void **state)
{
    (void)state;
    const char *dir = "/usr/share/visp-images-data/ViSP-images/cube";
    char path[512];
    snprintf(path, sizeof path, "%s/image.0000.pgm", dir);
    FILE *probe = fopen(path, "rb");
    if (!probe) {
        print_message("skip: %s absent (Debian package visp-images-data)\n", dir);
        skip();
    }
    fclose(probe);
    mmm_klt_config_t c;
    mmm_klt_config_default(&c, 640, 480);
    size_t n = mmm_klt_mem_size(&c);
    void *mem = malloc(n);
    mmm_klt_t k;
    assert_int_equal(mmm_klt_init(&k, &c, mem, n), MMM_OK);
    double live_sum = 0;
    int frames = 0;
    for (int i = 0; i < 80; i++) {
        snprintf(path, sizeof path, "%s/image.%04d.pgm", dir, i);
        mmm_img_u8_mut_t img;
        if (mmm_cv_imread(path, 1, &img) != MMM_OK)
            break;
        mmm_img_u8_t v = {img.width, img.height, img.stride, 1, img.data};
        assert_int_equal(mmm_klt_step(&k, &v), MMM_OK);
        live_sum += mmm_klt_track_count(&k);
        frames++;
        free(img.data);
    }
    uint32_t old = 0;
    for (uint32_t s = 0; s < c.max_tracks; s++)
        if (k.id[s] && k.age[s] >= 20)
            old++;
    print_message("visp cube: %d frames, %.1f live tracks/frame, %u tracks >= 20 frames old, "
                  "born %llu\n", frames, live_sum / frames, old, (unsigned long long)k.stats.born);
    assert_true(frames >= 40);
    assert_true(old >= 20);
    mmm_klt_fini(&k);
    free(mem);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_klt_rejects_invalid_config),
        cmocka_unit_test_setup_teardown(test_klt_tracks_translation, setup, teardown),
        cmocka_unit_test(test_klt_pyramid_handles_33px_motion),
        cmocka_unit_test(test_klt_seeded_backward_kills_occluded),
        cmocka_unit_test(test_klt_prediction_tracks_shallow),
        cmocka_unit_test(test_klt_levels_for_covers_motion),
        cmocka_unit_test(test_klt_adaptive_depth_survives_jump),
        cmocka_unit_test_setup_teardown(test_klt_ids_never_reused, setup, teardown),
        cmocka_unit_test(test_klt_full_rejects_extra_corners),
        cmocka_unit_test_setup_teardown(test_klt_reset_returns_to_initial_state, setup, teardown),
        cmocka_unit_test_setup_teardown(test_klt_oversize_frame_rejected, setup, teardown),
        cmocka_unit_test_setup_teardown(test_klt_size_change_restarts, setup, teardown),
        cmocka_unit_test(test_klt_same_input_same_output),
        cmocka_unit_test(test_klt_tracks_visp_cube),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
