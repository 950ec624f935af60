/* test_localizer: the on-robot localizer object (localizer/mmm_localizer.h): init checks,
 * localization along a tiny hand-made map, rejected frames, a corrupt map refused with a
 * clear message (library and mmm-localize), and fixed memory: no heap allocation per frame.
 *
 * Heap counting: this test defines malloc/calloc/realloc/free itself (forwarding to glibc's
 * __libc_* functions) and counts calls while g_count is set. Because the shim's OpenCV calls
 * allocate by design (the documented exception), the counted window excludes them: the
 * localizer step is measured with a plug-in classifier that needs no ORB and GRAY frames
 * (zero-copy: no shim call at all), and each built-in classifier's score() is measured on
 * precomputed ORB descriptors. The full step with ORB is measured too and its count only
 * printed (those allocations are OpenCV's inside the shim). Under ASan (which owns malloc)
 * the counting tests are skipped. */
#include "mmm_test.h"
#include "mmm_test_log.h"

#include <string.h>

#include "mmm_loc_fixture.h"
#include "mmm_localizer.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_loc_t.h"

#include <lcm/eventlog.h>

#define LT_COUNTING (!MMM_TEST_ASAN)

static volatile int g_count;
static volatile long g_allocs;

#if LT_COUNTING
extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);
void *malloc(size_t n);
void *calloc(size_t a, size_t b);
void *realloc(void *p, size_t n);
void free(void *p);
void *malloc(size_t n)
{
    if (g_count)
        g_allocs++;
    return __libc_malloc(n);
}
void *calloc(size_t a, size_t b)
{
    if (g_count)
        g_allocs++;
    return __libc_calloc(a, b);
}
void *realloc(void *p, size_t n)
{
    if (g_count)
        g_allocs++;
    return __libc_realloc(p, n);
}
void free(void *p)
{
    if (g_count && p)
        g_allocs++;
    __libc_free(p);
}
#endif

typedef struct st {
    lf_map_t f;
    mmm_map_t *map;
    char path[4200];
} st_t;

static _Alignas(64) uint8_t g_mem[8 << 20];

static int setup(void **state)
{
    static st_t s;
    s.map = NULL;
    snprintf(s.path, sizeof s.path, "%s/loc.mmmmap", mmm_test_tmp_dir());
    assert_int_equal(lf_make_map(&s.f, s.path, 1.0), 0);
    char err[512];
    assert_int_equal(mmm_map_read(s.path, &s.map, err, sizeof err), MMM_OK);
    *state = &s;
    return 0;
}

static int teardown(void **state)
{
    st_t *s = *state;
    mmm_map_free(s->map);
    return 0;
}

static mmm_camview_t gray_frame(const uint8_t *img, int64_t utime)
{
    mmm_camview_t c;
    memset(&c, 0, sizeof c);
    c.utime = utime;
    c.width = LF_W;
    c.height = LF_H;
    c.row_stride = LF_W;
    c.pixelformat = MMM_PIXFMT_GRAY;
    c.size = LF_W * LF_H;
    c.data = img;
    return c;
}

static mmm_localizer_config_t small_cfg(const char *vpc)
{
    mmm_localizer_config_t c = mmm_localizer_config_default();
    c.max_width_px = LF_W;
    c.max_height_px = LF_H;
    c.orb_max_features = 500;
    c.vpc = mmm_vpc_find(vpc);
    c.top_k = 5;
    return c;
}

static void test_localizer_rejects_invalid_config(void **state)
{
    st_t *s = *state;
    mmm_localizer_t loc;
    mmm_localizer_config_t c = small_cfg("mmm-bow");
    c.top_k = 0;
    assert_int_equal(mmm_localizer_mem_size(&c, s->map), 0);
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, sizeof g_mem), MMM_E_INVAL);
    c = small_cfg("bow"); /* no vocabulary */
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, sizeof g_mem), MMM_E_INVAL);
    c = small_cfg("mmm-bow");
    c.hyp_spacing_m = 0;
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, sizeof g_mem), MMM_E_INVAL);
    c = small_cfg("mmm-bow");
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, 1000), MMM_E_NOMEM);
}

static void test_localizer_tracks_the_route(void **state)
{
    st_t *s = *state;
    mmm_localizer_t loc;
    mmm_localizer_config_t c = small_cfg("mmm-bow");
    size_t need = mmm_localizer_mem_size(&c, s->map);
    assert_true(need > 0 && need <= sizeof g_mem);
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, need), MMM_OK);
    assert_int_equal(mmm_mcl_size(mmm_localizer_mcl(&loc)), 5); /* 0..4 m */
    mmm_msg_hypothesis_t h[5];
    uint32_t n;
    /* drive along the map: pose s = i m, frame = map image i */
    for (int i = 0; i < LF_NCLS; i++) {
        mmm_msg_pose_t p = {1000 + i, i, (double)i, (double)i, 0, 0};
        assert_int_equal(mmm_localizer_pose(&loc, &p), MMM_OK);
        mmm_camview_t cam = gray_frame(s->f.img[i], 1000 + i);
        assert_int_equal(mmm_localizer_step(&loc, &cam), MMM_OK);
        assert_int_equal(mmm_localizer_ranked(&loc, h, 5, &n), MMM_OK);
        assert_int_equal(n, 5);
        MMM_ASSERT_NEAR(h[0].s_m, (double)i, 1e-9);
        assert_true(h[0].score >= h[1].score);
    }
    const mmm_localizer_stats_t *st = mmm_localizer_stats(&loc);
    assert_int_equal(st->frames_processed, LF_NCLS);
    assert_true(st->orb_last > 20);
    /* NaN pose: counted, ignored */
    mmm_msg_pose_t bad = {0, 0, NAN, 0, 0, 0};
    assert_int_equal(mmm_localizer_pose(&loc, &bad), MMM_E_INVAL);
    assert_int_equal(st->poses_bad, 1);
    /* a frame larger than the config: rejected and counted */
    static uint8_t big[(LF_W + 8) * LF_H];
    mmm_camview_t cam = gray_frame(big, 5);
    cam.width = LF_W + 8;
    cam.row_stride = LF_W + 8;
    assert_int_equal(mmm_localizer_step(&loc, &cam), MMM_E_FULL);
    assert_int_equal(st->frames_oversize, 1);
    /* bytes that are no JPEG: rejected and counted */
    static const uint8_t junk[64] = {0xff, 0xd8, 1, 2, 3};
    cam = gray_frame(junk, 6);
    cam.pixelformat = MMM_PIXFMT_MJPEG;
    cam.size = sizeof junk;
    assert_int_equal(mmm_localizer_step(&loc, &cam), MMM_E_DECODE);
    assert_int_equal(st->frames_bad, 1);
    /* reset: uniform again */
    mmm_localizer_reset(&loc);
    const double *L = mmm_mcl_likelihood(mmm_localizer_mcl(&loc));
    for (int p = 0; p < 5; p++)
        MMM_ASSERT_NEAR(L[p], 0.2, 1e-12);
    mmm_localizer_fini(&loc);
}

/* a plug-in classifier without ORB (the issue-8 path): votes for image (frame counter % N) */
typedef struct plug {
    uint32_t n, t;
} plug_t;
static size_t plug_mem(const mmm_map_t *m, const mmm_vpc_config_t *c)
{
    (void)m;
    (void)c;
    return mmm_arena_need(sizeof(plug_t));
}
static mmm_status_t plug_init(void **self, const mmm_map_t *m, const mmm_vpc_config_t *c,
                              mmm_arena_t *a)
{
    (void)c;
    plug_t *p = mmm_arena_alloc(a, sizeof *p);
    if (!p)
        return MMM_E_NOMEM;
    p->n = (uint32_t)m->m.nimages;
    *self = p;
    return MMM_OK;
}
static mmm_status_t plug_score(void *self, const mmm_vpc_query_t *q, float *out)
{
    plug_t *p = self;
    assert_int_equal(q->norb, 0);
    for (uint32_t i = 0; i < p->n; i++)
        out[i] = (i == p->t % p->n) ? 1.0f : 0.0f;
    p->t++;
    return MMM_OK;
}
static const mmm_vpc_ops_t k_plug = {"test-plug", 0, plug_mem, plug_init, plug_score, NULL};

static void test_localizer_step_allocates_nothing(void **state)
{
    st_t *s = *state;
    if (!LT_COUNTING)
        skip(); /* ASan build: the sanitizer owns malloc */
    mmm_localizer_t loc;
    mmm_localizer_config_t c = small_cfg("mmm-bow");
    c.vpc = &k_plug;
    size_t need = mmm_localizer_mem_size(&c, s->map);
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, need), MMM_OK);
    mmm_msg_hypothesis_t h[5];
    uint32_t n;
    /* warm-up frame, then count 100 frames + poses + ranking */
    mmm_camview_t cam = gray_frame(s->f.img[0], 1);
    assert_int_equal(mmm_localizer_step(&loc, &cam), MMM_OK);
    g_allocs = 0;
    g_count = 1;
    for (int t = 0; t < 100; t++) {
        mmm_msg_pose_t p = {t, t, 0.5 * t, 0, 0, 0};
        mmm_status_t a = mmm_localizer_pose(&loc, &p);
        cam = gray_frame(s->f.img[t % LF_NIMG], 2 + t);
        mmm_status_t b = mmm_localizer_step(&loc, &cam);
        mmm_status_t r = mmm_localizer_ranked(&loc, h, 5, &n);
        if (a || b || r)
            break;
    }
    g_count = 0;
    assert_int_equal(g_allocs, 0);
    assert_int_equal(mmm_localizer_stats(&loc)->frames_processed, 101);
    mmm_localizer_fini(&loc);

    /* each built-in classifier's score() on precomputed descriptors */
    mmm_cv_orb_t *orb = NULL;
    assert_int_equal(mmm_cv_orb_create(500, 20, &orb), MMM_OK);
    static uint8_t desc[500 * 32];
    uint32_t nd = 0;
    mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, s->f.img[2]};
    assert_int_equal(mmm_cv_orb_compute(orb, &v, NULL, desc, NULL, 500, &nd), MMM_OK);
    mmm_cv_orb_destroy(orb);
    const char *names[] = {"mmm-bow", "index"};
    for (int k = 0; k < 2; k++) {
        mmm_vpc_t vp;
        mmm_vpc_config_t vc = mmm_vpc_config_default();
        size_t vn = mmm_vpc_mem_size(mmm_vpc_find(names[k]), s->map, &vc);
        assert_int_equal(mmm_vpc_init(&vp, mmm_vpc_find(names[k]), s->map, &vc, g_mem, vn),
                         MMM_OK);
        float sc[LF_NIMG];
        mmm_vpc_query_t q = {v, desc, nd, NULL};
        g_allocs = 0;
        g_count = 1;
        for (int t = 0; t < 20; t++)
            if (mmm_vpc_score(&vp, &q, sc) != MMM_OK)
                break;
        g_count = 0;
        assert_int_equal(g_allocs, 0);
        assert_true(sc[2] > 0); /* the frame's own class scored */
    }
}

static void test_localizer_full_step_heap_inside_shim_only(void **state)
{
    st_t *s = *state;
    if (!LT_COUNTING)
        skip();
    mmm_localizer_t loc;
    mmm_localizer_config_t c = small_cfg("mmm-bow");
    size_t need = mmm_localizer_mem_size(&c, s->map);
    assert_int_equal(mmm_localizer_init(&loc, &c, s->map, g_mem, need), MMM_OK);
    mmm_camview_t cam = gray_frame(s->f.img[1], 1);
    assert_int_equal(mmm_localizer_step(&loc, &cam), MMM_OK);
    g_allocs = 0;
    g_count = 1;
    for (int t = 0; t < 20; t++)
        if (mmm_localizer_step(&loc, &cam) != MMM_OK)
            break;
    g_count = 0;
    /* informational: these are OpenCV's (ORB inside the shim), the documented exception */
    print_message("full step with ORB: %ld heap calls in 20 frames (OpenCV inside the shim)\n",
                  (long)g_allocs);
    assert_int_equal(mmm_localizer_stats(&loc)->frames_processed, 21);
    mmm_localizer_fini(&loc);
}

static void test_localizer_corrupt_map_refused(void **state)
{
    st_t *s = *state;
    FILE *fp = fopen(s->path, "rb");
    static uint8_t buf[1 << 20];
    size_t n = fread(buf, 1, sizeof buf, fp);
    fclose(fp);
    char bad[4200], err[512];
    snprintf(bad, sizeof bad, "%s/corrupt.mmmmap", mmm_test_tmp_dir());
    buf[n / 2] ^= 0x40;
    fp = fopen(bad, "wb");
    assert_int_equal(fwrite(buf, 1, n, fp), n);
    fclose(fp);
    mmm_map_t *m = NULL;
    assert_int_equal(mmm_map_read(bad, &m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "corrupt.mmmmap"));
    /* the program: exit 1 and a message naming the file */
    char out[4200];
    snprintf(out, sizeof out, "%s/corrupt.err", mmm_test_tmp_dir());
    int rc = mmm_test_sh("'%s/mmm-localize' --map '%s' --lcm-url memq:// 2> '%s'",
                         mmm_test_bin_dir(), bad, out);
    assert_int_equal(rc, 1);
    assert_int_equal(mmm_test_sh("grep -q 'mmm-localize: error: .*corrupt.mmmmap.*checksum' '%s'",
                                 out), 0);
    /* a file that is not a map at all (100 bytes of text) */
    snprintf(bad, sizeof bad, "%s/foreign.mmmmap", mmm_test_tmp_dir());
    fp = fopen(bad, "wb");
    for (int k = 0; k < 100; k++)
        fputc('a' + k % 26, fp);
    fclose(fp);
    assert_int_equal(mmm_test_sh("'%s/mmm-localize' --map '%s' --lcm-url memq:// 2> '%s'",
                                 mmm_test_bin_dir(), bad, out), 1);
    assert_int_equal(mmm_test_sh("grep -q 'magic' '%s'", out), 0);
    /* a usage error is exit 2 */
    assert_int_equal(mmm_test_sh("'%s/mmm-localize' --vpc nope --map x 2>/dev/null",
                                 mmm_test_bin_dir()), 2);
}

/* mmm-localize on a file:// log of the map's own frames (GRAY) with POSE: one MMM_LOC per
 * frame, the top hypothesis at the frame's route position, MMM_STATUS present, and a
 * malformed CAMERA message counted without stopping the stream. */
static void test_localizer_replay_publishes_ranked_hypotheses(void **state)
{
    st_t *s = *state;
    char in[4200], out[4200], js[4200];
    snprintf(in, sizeof in, "%s/replay_in.lcmlog", mmm_test_tmp_dir());
    snprintf(out, sizeof out, "%s/replay_out.lcmlog", mmm_test_tmp_dir());
    snprintf(js, sizeof js, "%s/replay.json", mmm_test_tmp_dir());
    lcm_eventlog_t *log = lcm_eventlog_create(in, "w");
    assert_non_null(log);
    static uint8_t buf[LF_W * LF_H + 1024];
    for (int i = 0; i < LF_NCLS; i++) {
        int64_t ut = 2000000 + i * 100000;
        mmm_msg_pose_t p = {ut, i, (double)i, (double)i, 0, 0};
        int n = mmm_msg_pose_t_encode(buf, 0, sizeof buf, &p);
        mmm_test_log_event(log, ut, "POSE", buf, n);
        mmm_msg_image_t im;
        memset(&im, 0, sizeof im);
        im.utime = ut;
        im.width = LF_W;
        im.height = LF_H;
        im.row_stride = LF_W;
        im.pixelformat = MMM_PIXFMT_GRAY;
        im.size = LF_W * LF_H;
        im.data = s->f.img[i];
        n = mmm_msg_image_t_encode(buf, 0, sizeof buf, &im);
        assert_true(n > 0);
        mmm_test_log_event(log, ut, "CAMERA", buf, n);
        if (i == 1)
            mmm_test_log_event(log, ut, "CAMERA", buf, 40); /* truncated message */
    }
    lcm_eventlog_destroy(log);
    int rc = mmm_test_sh("'%s/mmm-localize' -q --map '%s' --lcm-url 'file://%s?speed=0' "
                         "--out-url 'file://%s?mode=w' --top-k 3 > '%s'",
                         mmm_test_bin_dir(), s->path, in, out, js);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_test_sh("grep -q '\"frames_processed\":4,' '%s'", js), 0);
    assert_int_equal(mmm_test_sh("grep -q '\"bad_messages\":1,' '%s'", js), 0);
    log = lcm_eventlog_create(out, "r");
    assert_non_null(log);
    int nloc = 0, nstatus = 0;
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        if (!strcmp(ev->channel, "MMM_LOC")) {
            mmm_msg_loc_t m;
            assert_true(mmm_msg_loc_t_decode(ev->data, 0, (int)ev->datalen, &m) > 0);
            assert_int_equal(m.nhyps, 3);
            assert_int_equal(m.seq, nloc);
            MMM_ASSERT_NEAR(m.hyps[0].s_m, (double)nloc, 1e-9);
            assert_int_equal(m.utime, 2000000 + nloc * 100000);
            mmm_msg_loc_t_decode_cleanup(&m);
            nloc++;
        } else if (!strcmp(ev->channel, "MMM_STATUS")) {
            nstatus++;
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    assert_int_equal(nloc, LF_NCLS);
    assert_true(nstatus >= 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_localizer_rejects_invalid_config),
        cmocka_unit_test(test_localizer_tracks_the_route),
        cmocka_unit_test(test_localizer_step_allocates_nothing),
        cmocka_unit_test(test_localizer_full_step_heap_inside_shim_only),
        cmocka_unit_test(test_localizer_corrupt_map_refused),
        cmocka_unit_test(test_localizer_replay_publishes_ranked_hypotheses),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
