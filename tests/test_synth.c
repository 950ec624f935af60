/* test_synth: the synthetic route world (synth/mmm_synth) and the mmm-synth program. */
#include "mmm_test.h"

#include <lcm/eventlog.h>
#include <string.h>

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"
#include "mmm_cv_render.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_synth_internal.h"

static mmm_synth_t *make(uint32_t season, uint64_t seed)
{
    mmm_synth_config_t c;
    mmm_synth_config_default(&c);
    c.season = season;
    c.seed = seed;
    mmm_synth_t *s = NULL;
    assert_int_equal(mmm_synth_create(&c, &s), MMM_OK);
    assert_non_null(s);
    return s;
}

static void test_synth_config_rejects_invalid(void **state)
{
    (void)state;
    mmm_synth_config_t c, b;
    mmm_synth_config_default(&c);
    assert_int_equal(mmm_synth_config_check(&c), MMM_OK);
    b = c; b.frames = 0;           assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.season = 4;           assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.width_px = 8;         assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.fx_px = 0.0;          assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.cx_px = 1000.0;       assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.fps = -1.0;           assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.speed_mps = 0.0;      assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.view_dist_m = 500.0;  assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.jpeg_quality = 101;   assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    b = c; b.odom_noise = -0.1;    assert_int_equal(mmm_synth_config_check(&b), MMM_E_INVAL);
    mmm_synth_t *s = (mmm_synth_t *)&c;
    b = c; b.season = 9;
    assert_int_equal(mmm_synth_create(&b, &s), MMM_E_INVAL);
    assert_null(s);
}

/* Every BOXES_GT box contains the projection of its object's content centre (when that
 * centre is in front of the camera and inside the image); boxes are nearest first. */
static void test_synth_boxes_contain_object_centres(void **state)
{
    (void)state;
    mmm_synth_t *s = make(0, 11);
    static mmm_synth_frame_t f;
    uint32_t checked = 0, total = 0;
    for (uint32_t i = 0; i < 400; i++) {
        assert_int_equal(mmm_synth_step(s, &f), MMM_OK);
        assert_true(f.nboxes <= MMM_SYNTH_MAX_BOXES);
        for (uint32_t k = 0; k < f.nboxes; k++) {
            const mmm_synth_box_t *b = &f.boxes[k];
            total++;
            if (k > 0)
                assert_true(b->dist_m >= f.boxes[k - 1].dist_m);
            assert_true(b->x_px >= 0 && b->y_px >= 0 && b->w_px > 0 && b->h_px > 0);
            assert_true(b->x_px + b->w_px <= 639.0f + 1e-3f && b->y_px + b->h_px <= 479.0f + 1e-3f);
            mmm_synth_object_info_t o;
            assert_int_equal(mmm_synth_find_object(s, b->object_id, &o), MMM_OK);
            assert_true(o.present);
            double u, v, z;
            mmm_synth_project(s, &f.gt, o.centre_m, &u, &v, &z);
            if (z < 0.5 || u < 0 || v < 0 || u > 639 || v > 479)
                continue;
            if (!(u >= b->x_px - 1.0 && u <= b->x_px + b->w_px + 1.0 && v >= b->y_px - 1.0 &&
                  v <= b->y_px + b->h_px + 1.0))
                fail_msg("frame %u object %u centre (%.1f, %.1f) outside box %.1f %.1f %.1f %.1f", i,
                         b->object_id, u, v, b->x_px, b->y_px, b->w_px, b->h_px);
            checked++;
        }
    }
    assert_true(total > 400 * 5);     /* a street is full of objects */
    assert_true(checked > total / 2); /* most centres were checkable */
    mmm_synth_destroy(s);
}

/* POSE_GT: s = i * speed / fps exactly, and the distance travelled in x, y matches s. */
static void test_synth_gt_distance_matches_route_length(void **state)
{
    (void)state;
    mmm_synth_t *s = make(0, 3);
    static mmm_synth_frame_t f;
    double len = 0.0, px = 0.0, py = 0.0, yaw_change = 0.0, pyaw = 0.0;
    const uint32_t n = 1000; /* 100 m: the first straight (60 m) and the first arc */
    for (uint32_t i = 0; i < n; i++) {
        assert_int_equal(mmm_synth_step(s, &f), MMM_OK);
        MMM_ASSERT_NEAR(f.gt.s_m, i * 0.1, 1e-9);
        assert_true(f.utime == MMM_SYNTH_DEFAULT_START_UTIME + (int64_t)i * 100000);
        if (i > 0) {
            len += hypot(f.gt.x_m - px, f.gt.y_m - py);
            double d = f.gt.yaw_rad - pyaw;
            yaw_change += fabs(atan2(sin(d), cos(d)));
        }
        px = f.gt.x_m;
        py = f.gt.y_m;
        pyaw = f.gt.yaw_rad;
        /* odometry without noise is the ground truth */
        assert_memory_equal(&f.odom, &f.gt, sizeof f.gt);
    }
    MMM_ASSERT_NEAR(len, f.gt.s_m, 1e-3 * f.gt.s_m);
    assert_true(yaw_change > 0.3); /* the route turns */
    mmm_synth_destroy(s);
}

/* Seasons 0 and 2 show the same places at the same poses, with a different appearance. */
static void test_synth_seasons_share_places(void **state)
{
    (void)state;
    mmm_synth_t *a = make(0, 5), *b = make(2, 5), *c = make(3, 5);
    static mmm_synth_frame_t fa, fb, fc;
    double diff_ab = 0.0, diff_ac = 0.0;
    uint32_t same_ids = 0, ids = 0;
    for (uint32_t i = 0; i < 200; i++) {
        assert_int_equal(mmm_synth_step(a, &fa), MMM_OK);
        assert_int_equal(mmm_synth_step(b, &fb), MMM_OK);
        assert_int_equal(mmm_synth_step(c, &fc), MMM_OK);
        assert_memory_equal(&fa.gt, &fb.gt, sizeof fa.gt);
        assert_memory_equal(&fa.gt, &fc.gt, sizeof fa.gt);
        assert_true(fa.utime == fb.utime);
        if (i % 20 == 0) {
            size_t n = (size_t)640 * 480 * 3;
            double sab = 0, sac = 0;
            for (size_t k = 0; k < n; k++) {
                sab += abs((int)fa.image.data[k] - (int)fb.image.data[k]);
                sac += abs((int)fa.image.data[k] - (int)fc.image.data[k]);
            }
            diff_ab += sab / n;
            diff_ac += sac / n;
        }
        /* the same objects: most ids of season 0 boxes are in season 3's boxes */
        for (uint32_t k = 0; k < fa.nboxes; k++) {
            ids++;
            for (uint32_t j = 0; j < fc.nboxes; j++)
                if (fc.boxes[j].object_id == fa.boxes[k].object_id) {
                    same_ids++;
                    break;
                }
        }
    }
    diff_ab /= 10;
    diff_ac /= 10;
    print_message("mean |I0 - I2| = %.1f, |I0 - I3| = %.1f grey levels; shared box ids %u/%u\n",
                  diff_ab, diff_ac, same_ids, ids);
    assert_true(diff_ab > 15.0);
    assert_true(diff_ac > 40.0);
    assert_true(same_ids > ids * 9 / 10);
    mmm_synth_destroy(a);
    mmm_synth_destroy(b);
    mmm_synth_destroy(c);
}

/* Shi-Tomasi (quality 0.05, min distance 5) finds >= 300 corners and ORB finds descriptors in
 * every sampled reference frame at 640 x 480. */
static void test_synth_corners_per_frame_above_floor(void **state)
{
    (void)state;
    mmm_synth_t *s = make(0, 21);
    static mmm_synth_frame_t f;
    static uint8_t desc[500 * 32];
    mmm_cv_orb_t *orb = NULL;
    assert_int_equal(mmm_cv_orb_create(500, 20, &orb), MMM_OK);
    uint32_t min_c = UINT32_MAX, min_orb = UINT32_MAX;
    for (uint32_t i = 0; i < 600; i++) {
        assert_int_equal(mmm_synth_step(s, &f), MMM_OK);
        if (i % 25)
            continue;
        uint32_t n = 0, no = 0;
        assert_int_equal(mmm_cv_count_corners(&f.image, 3000, 0.05, 5.0, &n), MMM_OK);
        assert_int_equal(mmm_cv_orb_compute(orb, &f.image, NULL, desc, NULL, 500, &no), MMM_OK);
        if (n < min_c)
            min_c = n;
        if (no < min_orb)
            min_orb = no;
    }
    print_message("fewest Shi-Tomasi corners %u, fewest ORB features %u (cap 500)\n", min_c, min_orb);
    assert_true(min_c >= 300);
    assert_true(min_orb >= 250);
    mmm_cv_orb_destroy(orb);
    mmm_synth_destroy(s);
}

static void test_synth_odometry_noise_changes_pose_only(void **state)
{
    (void)state;
    mmm_synth_config_t c;
    mmm_synth_config_default(&c);
    c.odom_noise = 0.05;
    mmm_synth_t *a = make(0, 9), *b = NULL;
    assert_int_equal(mmm_synth_create(&c, &b), MMM_OK);
    mmm_synth_destroy(a);
    a = make(0, 1); /* default seed 1, same as c */
    static mmm_synth_frame_t fa, fb;
    for (uint32_t i = 0; i < 100; i++) {
        assert_int_equal(mmm_synth_step(a, &fa), MMM_OK);
        assert_int_equal(mmm_synth_step(b, &fb), MMM_OK);
        assert_memory_equal(&fa.gt, &fb.gt, sizeof fa.gt);
    }
    assert_true(fabs(fb.odom.s_m - fb.gt.s_m) > 1e-6);
    MMM_ASSERT_NEAR(fb.odom.s_m, fb.gt.s_m, 0.05 * fb.gt.s_m + 0.1);
    mmm_synth_destroy(a);
    mmm_synth_destroy(b);
}


static long rss_anon_kb(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long v = -1;
    if (!f)
        return -1;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, "RssAnon:", 8) == 0)
            v = atol(line + 8);
    fclose(f);
    return v;
}

/* Streaming: 3 km of route (150 world segments) in bounded state and flat memory. */
static void test_synth_memory_is_fixed_along_the_route(void **state)
{
    (void)state;
    mmm_synth_config_t c;
    mmm_synth_config_default(&c);
    c.speed_mps = 50.0; /* 5 m a frame */
    c.seed = 8;
    mmm_synth_t *s = NULL;
    assert_int_equal(mmm_synth_create(&c, &s), MMM_OK);
    static mmm_synth_frame_t f;
    long rss_early = 0;
    for (uint32_t i = 0; i < 600; i++) {
        assert_int_equal(mmm_synth_step(s, &f), MMM_OK);
        assert_true(mmm_synth_live_objects(s) <= 8 * 48);
        if (i == 40)
            rss_early = rss_anon_kb();
    }
    MMM_ASSERT_NEAR(f.gt.s_m, 2995.0, 1e-6);
    size_t cap = 0;
    uint64_t dropped = 1;
    size_t peak = mmm_synth_arena_peak(s, &cap, &dropped);
    print_message("texture arena peak %zu of %zu bytes per segment, %llu objects dropped\n", peak,
                  cap, (unsigned long long)dropped);
    assert_true(peak <= cap);
    assert_int_equal(dropped, 0);
#if MMM_TEST_ASAN
    print_message("RSS check skipped under AddressSanitizer (its quarantine holds freed memory)\n");
    (void)rss_early;
#else
    long rss_late = rss_anon_kb();
    print_message("anonymous RSS after 200 m %ld kB, after 3 km %ld kB\n", rss_early, rss_late);
    assert_true(rss_early > 0);
    assert_true(rss_late <= rss_early + rss_early / 50 + 512); /* flat within 2 % */
#endif
    mmm_synth_destroy(s);
}

/* ---- the program ------------------------------------------------------------------------ */

static void test_synth_same_flags_same_bytes(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir(), *tmp = mmm_test_tmp_dir();
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 40 --season 2 --seed 4 -o %s/a.lcmlog", bin, tmp), 0);
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 40 --season 2 --seed 4 -o %s/b.lcmlog", bin, tmp), 0);
    assert_int_equal(mmm_test_sh("cmp %s/a.lcmlog %s/b.lcmlog", tmp, tmp), 0);
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 30 --season 3 --seed 4 --jpeg 85 --odom-noise 0.02 -o %s/c.lcmlog", bin, tmp), 0);
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 30 --season 3 --seed 4 --jpeg 85 --odom-noise 0.02 -o %s/d.lcmlog", bin, tmp), 0);
    assert_int_equal(mmm_test_sh("cmp %s/c.lcmlog %s/d.lcmlog", tmp, tmp), 0);
    /* another seed is another world */
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 40 --season 2 --seed 5 -o %s/e.lcmlog", bin, tmp), 0);
    assert_int_not_equal(mmm_test_sh("cmp -s %s/a.lcmlog %s/e.lcmlog", tmp, tmp), 0);
    /* no temp file left behind */
    assert_int_not_equal(mmm_test_sh("test -e %s/a.lcmlog.tmp", tmp), 0);
}

/* The log holds, per frame, CAMERA, POSE, POSE_GT and BOXES_GT with event timestamp = utime. */
static void test_synth_log_has_four_channels_per_frame(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir(), *tmp = mmm_test_tmp_dir();
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 12 --seed 2 --jpeg 90 --width 320 --height 240 "
                                 "--channel-camera CAM2 --channel-boxes BX -o %s/f.lcmlog", bin, tmp), 0);
    char path[4200];
    snprintf(path, sizeof path, "%s/f.lcmlog", tmp);
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    assert_non_null(log);
    lcm_eventlog_event_t *ev;
    uint32_t n[4] = {0};
    static uint8_t px[320 * 240 * 3];
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        if (strcmp(ev->channel, "CAM2") == 0) {
            mmm_camview_t cv;
            assert_int_equal(mmm_camview_parse(ev->data, (size_t)ev->datalen, &cv), MMM_OK);
            assert_int_equal(cv.pixelformat, MMM_PIXFMT_MJPEG);
            assert_true(cv.utime == ev->timestamp);
            assert_true(cv.utime == MMM_SYNTH_DEFAULT_START_UTIME + (int64_t)n[0] * 100000);
            mmm_img_u8_mut_t d = {0, 0, 0, 3, px};
            assert_int_equal(mmm_cv_decode(cv.data, (size_t)cv.size, &d, sizeof px), MMM_OK);
            assert_int_equal(d.width, 320);
            assert_int_equal(d.height, 240);
            n[0]++;
        } else if (strcmp(ev->channel, "POSE") == 0 || strcmp(ev->channel, "POSE_GT") == 0) {
            mmm_msg_pose_t p;
            assert_true(mmm_msg_pose_t_decode(ev->data, 0, ev->datalen, &p) >= 0);
            assert_true(p.utime == ev->timestamp);
            n[ev->channel[4] ? 2 : 1]++;
        } else if (strcmp(ev->channel, "BX") == 0) {
            mmm_msg_boxes_t b;
            assert_true(mmm_msg_boxes_t_decode(ev->data, 0, ev->datalen, &b) >= 0);
            assert_true(b.utime == ev->timestamp);
            assert_true(b.nboxes >= 0 && b.nboxes <= 64);
            for (int k = 0; k < b.nboxes; k++) {
                MMM_ASSERT_NEAR(b.boxes[k].score, 1.0, 0);
                assert_true(b.boxes[k].class_id > 0);
            }
            n[3]++;
        } else {
            fail_msg("unexpected channel %s", ev->channel);
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    for (int k = 0; k < 4; k++)
        assert_int_equal(n[k], 12);
}

static void test_synth_bad_flags_exit_2(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir(), *tmp = mmm_test_tmp_dir();
    const char *bad[] = {"--frames 0", "--frames x", "--season 4", "--season -1", "--jpeg 101",
                         "--jpeg 0", "--width 8", "--fps 0", "--speed-mps -1", "--bogus",
                         "--odom-noise 2", "--view-dist-m 1000", "--fx abc", "extra-arg",
                         "--seed", "--channel-pose ''"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int rc = mmm_test_sh("%s/mmm-synth -q --frames 2 -o %s/bad.lcmlog %s 2>/dev/null", bin, tmp, bad[i]);
        if (rc != 2)
            fail_msg("'%s' gave exit %d, want 2", bad[i], rc);
    }
    assert_int_equal(mmm_test_sh("%s/mmm-synth --frames 2 2>/dev/null", bin), 2); /* no -o */
    assert_int_equal(mmm_test_sh("%s/mmm-synth --help >/dev/null", bin), 0);
    assert_int_equal(mmm_test_sh("%s/mmm-synth --version | grep -q mmm-synth", bin), 0);
    /* an unwritable output is a runtime failure */
    assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 2 -o /nonexistent/dir/x.lcmlog 2>/dev/null", bin), 1);
    assert_int_not_equal(mmm_test_sh("test -e %s/bad.lcmlog", tmp), 0);
}

static void test_synth_contact_sheet_tiles_logs(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir(), *tmp = mmm_test_tmp_dir();
    for (int k = 0; k < 2; k++)
        assert_int_equal(mmm_test_sh("%s/mmm-synth -q --frames 30 --season %d --seed 6 --width 160 "
                                     "--height 120 -o %s/cs%d.lcmlog", bin, k * 3, tmp, k), 0);
    assert_int_equal(mmm_test_sh("%s/mmm-contact -p 3 -w 80 -o %s/cs.png %s/cs0.lcmlog %s/cs1.lcmlog "
                                 "> %s/cs.csv", bin, tmp, tmp, tmp, tmp), 0);
    char path[4200];
    snprintf(path, sizeof path, "%s/cs.png", tmp);
    mmm_img_u8_mut_t img;
    assert_int_equal(mmm_cv_imread(path, 3, &img), MMM_OK);
    assert_int_equal(img.width, 3 * (80 + 4) + 4);
    assert_int_equal(img.height, 2 * (60 + 4 + 18) + 4);
    free(img.data);
    /* header + 6 tiles, each at distance 0 from its place (same seed: same poses) */
    assert_int_equal(mmm_test_sh("test $(wc -l < %s/cs.csv) -eq 7", tmp), 0);
    assert_int_equal(mmm_test_sh("tail -n +2 %s/cs.csv | cut -d, -f6 | grep -qv '^0.000$'", tmp), 1);
    assert_int_equal(mmm_test_sh("%s/mmm-contact -o %s/x.png 2>/dev/null", bin, tmp), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_synth_config_rejects_invalid),
        cmocka_unit_test(test_synth_boxes_contain_object_centres),
        cmocka_unit_test(test_synth_gt_distance_matches_route_length),
        cmocka_unit_test(test_synth_seasons_share_places),
        cmocka_unit_test(test_synth_corners_per_frame_above_floor),
        cmocka_unit_test(test_synth_odometry_noise_changes_pose_only),
        cmocka_unit_test(test_synth_memory_is_fixed_along_the_route),
        cmocka_unit_test(test_synth_same_flags_same_bytes),
        cmocka_unit_test(test_synth_log_has_four_channels_per_frame),
        cmocka_unit_test(test_synth_bad_flags_exit_2),
        cmocka_unit_test(test_synth_contact_sheet_tiles_logs),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
