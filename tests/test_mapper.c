/* test_mapper.c - the whole mapper: edges per frame with pose and boxes, every kind of bad
 * input counted while the stream goes on, the bounded queue, determinism, status at 1 Hz,
 * every pixel format, the mmm-mapper program on a log, and zero heap allocations by our code
 * over 500 frames after warm-up.
 *
 * Allocation counting: this executable defines malloc/calloc/realloc/free (forwarding to
 * glibc's __libc_*) and counts, per thread, the calls made while g_count_on is set — around
 * the mapper's intake and step calls only. Every entry point of the OpenCV shim that the step
 * uses is wrapped at link time (-Wl,--wrap=mmm_cv_..., tests/mapper.cmake): while a shim call
 * runs, calls are counted separately as "inside the shim" (OpenCV's own scratch, the one
 * documented exception). Expected: zero calls from everything else (mapper/, common/, the
 * generated LCM codecs, libc calls they make). Skipped under ASan, whose allocator must
 * not be replaced. */
#include "mmm_test.h"

#include <string.h>

#include <lcm/eventlog.h>

#include "mmm_cv_dnn.h"
#include "mmm_cv_img.h"
#include "mmm_cv_klt.h"
#include "mmm_mapper.h"
#include "mmm_mapper_fixture.h"
#include "mmm_msg_edges_t.h"
#include "mmm_msg_status_t.h"

/* ---- allocation counting ------------------------------------------------------------ */

#define MMM_COUNT_ALLOCS (!MMM_TEST_ASAN)

static _Thread_local int g_count_on;
static _Thread_local int g_in_shim;

#if MMM_COUNT_ALLOCS
static _Thread_local unsigned long g_ours, g_shim;
void *__libc_malloc(size_t n);
void *__libc_calloc(size_t n, size_t s);
void *__libc_realloc(void *p, size_t n);
void __libc_free(void *p);

static void note_alloc(void)
{
    if (!g_count_on)
        return;
    if (g_in_shim)
        g_shim++;
    else
        g_ours++;
}

void *malloc(size_t n)
{
    note_alloc();
    return __libc_malloc(n);
}

void *calloc(size_t n, size_t s)
{
    note_alloc();
    return __libc_calloc(n, s);
}

void *realloc(void *p, size_t n)
{
    note_alloc();
    return __libc_realloc(p, n);
}

void free(void *p)
{
    if (p)
        note_alloc();
    __libc_free(p);
}
#endif

/* Shim wrappers: mark "inside the shim" for the duration of each call. */
#define SHIM_WRAP(ret, name, params, args)                                                   \
    ret __real_##name params;                                                                \
    ret __wrap_##name params;                                                                \
    ret __wrap_##name params                                                                 \
    {                                                                                        \
        g_in_shim++;                                                                         \
        ret r = __real_##name args;                                                          \
        g_in_shim--;                                                                         \
        return r;                                                                            \
    }
SHIM_WRAP(mmm_status_t, mmm_cv_klt_push, (mmm_cv_klt_t * k, const mmm_img_u8_t *g), (k, g))
SHIM_WRAP(mmm_status_t, mmm_cv_klt_track,
          (mmm_cv_klt_t * k, uint32_t l, const float *p, const float *g, uint32_t n, float *q,
           float *fb, uint8_t *ok),
          (k, l, p, g, n, q, fb, ok))
SHIM_WRAP(mmm_status_t, mmm_cv_klt_detect,
          (mmm_cv_klt_t * k, const float *a, uint32_t na, uint32_t mx, float *o, uint32_t *on),
          (k, a, na, mx, o, on))
SHIM_WRAP(mmm_status_t, mmm_cv_decode,
          (const uint8_t *b, size_t l, mmm_img_u8_mut_t *d, size_t c), (b, l, d, c))
SHIM_WRAP(mmm_status_t, mmm_cv_probe, (const uint8_t *b, size_t l, uint32_t *w, uint32_t *h),
          (b, l, w, h))
SHIM_WRAP(mmm_status_t, mmm_cv_convert,
          (const mmm_img_u8_t *s, int32_t f, mmm_img_u8_mut_t *d), (s, f, d))
SHIM_WRAP(mmm_status_t, mmm_cv_dnn_detect,
          (mmm_cv_dnn_t * d, const mmm_img_u8_t *b, float t, float i, mmm_cv_det_t *o,
           uint32_t c, uint32_t *n, uint32_t *ov),
          (d, b, t, i, o, c, n, ov))

/* ---- fixture ------------------------------------------------------------------------ */

#define W 320u
#define H 240u
#define TW 1400u
#define TH 1000u
#define DT_US 33333
#define T0_US 1700000000000000LL

typedef struct msgs {
    size_t n, cap;
    char **chan;
    uint8_t **buf;
    size_t *len;
    int keep;        /* 0: count only (allocation test) */
    size_t nedges, nstatus;
} msgs_t;

static int sink(void *user, const char *channel, const void *buf, size_t len)
{
    msgs_t *m = user;
    if (!strcmp(channel, "MMM_EDGES"))
        m->nedges++;
    else if (!strcmp(channel, "MMM_STATUS"))
        m->nstatus++;
    if (!m->keep)
        return 0;
    int was = g_count_on;
    g_count_on = 0;
    if (m->n == m->cap) {
        m->cap = m->cap ? 2 * m->cap : 64;
        m->chan = realloc(m->chan, m->cap * sizeof *m->chan);
        m->buf = realloc(m->buf, m->cap * sizeof *m->buf);
        m->len = realloc(m->len, m->cap * sizeof *m->len);
    }
    m->chan[m->n] = strdup(channel);
    m->buf[m->n] = malloc(len);
    memcpy(m->buf[m->n], buf, len);
    m->len[m->n] = len;
    m->n++;
    g_count_on = was;
    return 0;
}

static void msgs_free(msgs_t *m)
{
    for (size_t i = 0; i < m->n; i++) {
        free(m->chan[i]);
        free(m->buf[i]);
    }
    free(m->chan);
    free(m->buf);
    free(m->len);
    memset(m, 0, sizeof *m);
}

typedef struct fx {
    mmm_mapper_config_t cfg;
    mmm_mapper_t *m;
    void *mem;
    msgs_t out;
    uint8_t *tex;
    uint8_t *pix;  /* W*H*4 */
    uint8_t *msg;  /* encode buffer */
    int msg_cap;
} fx_t;

static void fx_config(mmm_mapper_config_t *c, const char *detector)
{
    mmm_mapper_config_default(c);
    assert_int_equal(mmm_mapper_config_set(c, "max_width_px", "320"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "max_height_px", "240"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "detector", detector), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "max_tracks", "600"), MMM_OK);
}

static fx_t *fx_new(const mmm_mapper_config_t *cfg, int keep)
{
    fx_t *f = calloc(1, sizeof *f);
    f->cfg = *cfg;
    f->out.keep = keep;
    f->cfg.publish = sink;
    f->cfg.publish_user = &f->out;
    size_t n = mmm_mapper_mem_size(&f->cfg);
    assert_true(n > 0);
    f->mem = malloc(n);
    assert_int_equal(mmm_mapper_init(&f->m, &f->cfg, f->mem, n), MMM_OK);
    f->tex = fx_texture(TW, TH, 11);
    f->pix = malloc((size_t)W * H * 4);
    f->msg_cap = (int)(W * H * 4 + 4096);
    f->msg = malloc((size_t)f->msg_cap);
    return f;
}

static void fx_free(fx_t *f)
{
    mmm_mapper_fini(f->m);
    free(f->mem);
    msgs_free(&f->out);
    free(f->tex);
    free(f->pix);
    free(f->msg);
    free(f);
}

/* Frame t: the scene moves by (2, 1) px a frame. */
static int frame_msg(fx_t *f, int t, int64_t utime, int32_t pixfmt, uint32_t w, uint32_t h)
{
    uint32_t ch = pixfmt == MMM_PIXFMT_GRAY ? 1 : pixfmt == MMM_PIXFMT_BGRA ? 4 : 3;
    uint32_t x0 = 20 + 2u * (uint32_t)(t % 400), y0 = 20 + (uint32_t)(t % 400);
    if (pixfmt == MMM_PIXFMT_MJPEG || pixfmt == MMM_PIXFMT_PNG) {
        fx_crop(f->tex, TW, x0, y0, w, h, 3, f->pix);
        mmm_img_u8_t v = {w, h, w * 3, 3, f->pix};
        uint8_t *enc = NULL;
        size_t len = 0;
        assert_int_equal(mmm_cv_encode(&v, pixfmt == MMM_PIXFMT_PNG ? ".png" : ".jpg", 90, &enc, &len),
                         MMM_OK);
        int n = fx_camera(utime, (int32_t)w, (int32_t)h, 0, pixfmt, enc, (int32_t)len, f->msg,
                          f->msg_cap);
        free(enc);
        return n;
    }
    if (ch == 4) {
        fx_crop(f->tex, TW, x0, y0, w, h, 3, f->pix + (size_t)w * h * 4 - (size_t)w * h * 3);
        const uint8_t *s = f->pix + (size_t)w * h * 4 - (size_t)w * h * 3;
        for (size_t i = 0; i < (size_t)w * h; i++) {
            uint8_t b = s[3 * i], g = s[3 * i + 1], r = s[3 * i + 2];
            f->pix[4 * i] = b;
            f->pix[4 * i + 1] = g;
            f->pix[4 * i + 2] = r;
            f->pix[4 * i + 3] = 255;
        }
    } else {
        fx_crop(f->tex, TW, x0, y0, w, h, ch, f->pix);
    }
    return fx_camera(utime, (int32_t)w, (int32_t)h, (int32_t)(w * ch), pixfmt, f->pix,
                     (int32_t)(w * h * ch), f->msg, f->msg_cap);
}

static void feed(fx_t *f, const char *chan, int len)
{
    assert_true(len > 0);
    assert_int_equal(mmm_mapper_on_message(f->m, chan, f->msg, (size_t)len), MMM_OK);
}

static void drain(fx_t *f)
{
    int done = 1;
    while (done)
        assert_int_equal(mmm_mapper_step(f->m, 0, &done), MMM_OK);
}

/* One frame with its pose (s = 0.5 m per frame, given 10 ms before and after the frame so
 * the mapper must interpolate) and, for the lcm detector, one box at the image centre. */
static void feed_frame(fx_t *f, int t, int32_t pixfmt)
{
    int64_t u = T0_US + (int64_t)t * DT_US;
    feed(f, "POSE", fx_pose(u - 10000, 2 * t, 0.5 * t - 0.15, 1.0, 2.0, 0.1, f->msg, f->msg_cap));
    feed(f, "CAMERA", frame_msg(f, t, u, pixfmt, W, H));
    if (f->cfg.box.kind == MMM_BOX_LCM) {
        float box[5] = {80, 60, 160, 120, 0.8f};
        feed(f, "BOXES", fx_boxes(u, t, box, 1, f->msg, f->msg_cap));
    }
    feed(f, "POSE", fx_pose(u + 10000, 2 * t + 1, 0.5 * t + 0.15, 1.0, 2.0, 0.1, f->msg, f->msg_cap));
    drain(f);
}

static const mmm_mapper_stats_t *S(fx_t *f)
{
    return mmm_mapper_stats(f->m);
}

/* ---- tests -------------------------------------------------------------------------- */

static void test_mapper_rejects_invalid_config(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    fx_config(&c, "none");
    assert_true(mmm_mapper_mem_size(&c) > 0);
    mmm_mapper_config_t b = c;
    b.queue_len = 3; /* not a power of two */
    assert_int_equal(mmm_mapper_mem_size(&b), 0);
    b = c;
    b.klt.max_tracks = 0;
    assert_int_equal(mmm_mapper_mem_size(&b), 0);
    b = c;
    b.weight_floor = 0.0f;
    assert_int_equal(mmm_mapper_mem_size(&b), 0);
    b = c;
    b.box.max_boxes = 100;
    assert_int_equal(mmm_mapper_mem_size(&b), 0);
    mmm_mapper_t *m;
    char small[256];
    assert_int_equal(mmm_mapper_init(&m, &b, small, sizeof small), MMM_E_INVAL);
    assert_int_equal(mmm_mapper_init(&m, &c, small, sizeof small), MMM_E_NOMEM);
    assert_int_equal(mmm_mapper_config_set(&c, "no_such_key", "1"), MMM_E_INVAL);
    assert_int_equal(mmm_mapper_config_set(&c, "max_tracks", "-5"), MMM_E_INVAL);
    assert_int_equal(mmm_mapper_config_set(&c, "klt_quality", "abc"), MMM_E_INVAL);
    assert_int_equal(mmm_mapper_config_set(&c, "detector", "ssd"), MMM_E_INVAL);
    assert_int_equal(mmm_mapper_config_set(&c, "weight_scheme", "uniform"), MMM_OK);
    assert_int_equal(c.scheme, MMM_EDGES_UNIFORM);
    /* missing model: a clear error at init */
    mmm_mapper_config_t y;
    fx_config(&y, "yolo");
    assert_int_equal(mmm_mapper_config_set(&y, "model_dir", "/nonexistent"), MMM_OK);
    size_t n = mmm_mapper_mem_size(&y);
    void *mem = malloc(n);
    assert_int_equal(mmm_mapper_init(&m, &y, mem, n), MMM_E_IO);
    free(mem);
}

static void test_mapper_emits_edges_pose_and_boxes_per_frame(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    fx_config(&c, "lcm");
    fx_t *f = fx_new(&c, 1);
    for (int t = 0; t < 40; t++)
        feed_frame(f, t, MMM_PIXFMT_GRAY);
    assert_int_equal(mmm_mapper_finish(f->m, 1), MMM_OK);
    assert_int_equal(S(f)->counter[MMM_MC_FRAMES_PROCESSED], 40);
    int k = 0;
    int64_t last_box_id = -1;
    size_t total_edges = 0;
    for (size_t i = 0; i < f->out.n; i++) {
        if (strcmp(f->out.chan[i], "MMM_EDGES"))
            continue;
        mmm_msg_edges_t e;
        assert_true(mmm_msg_edges_t_decode(f->out.buf[i], 0, (int)f->out.len[i], &e) >= 0);
        assert_int_equal(e.seq, k);
        assert_int_equal(e.frame_index, k);
        assert_int_equal(e.utime, T0_US + (int64_t)k * DT_US);
        assert_int_equal(e.width_px, W);
        assert_int_equal(e.pose_valid, 1);
        MMM_ASSERT_NEAR(e.s_m, 0.5 * k, 1e-9); /* interpolated midway */
        MMM_ASSERT_NEAR(e.yaw_rad, 0.1, 1e-12);
        assert_int_equal(e.nboxes, 1);
        assert_true(e.boxes[0].box_id > last_box_id);
        last_box_id = e.boxes[0].box_id;
        assert_true(e.ntracks_live > 50);
        if (k > 0)
            assert_true(e.nedges > 10);
        for (int j = 0; j < e.nedges; j++) {
            const mmm_msg_edge_t *ed = &e.edges[j];
            assert_int_equal(ed->box_index, 0);
            assert_true(ed->x_px >= 80 && ed->x_px <= 240 && ed->y_px >= 60 && ed->y_px <= 180);
            assert_true(ed->weight > 0 && ed->weight <= 0.8f + 1e-6f);
            assert_true(ed->track_id > 0);
        }
        total_edges += (size_t)e.nedges;
        mmm_msg_edges_t_decode_cleanup(&e);
        k++;
    }
    assert_int_equal(k, 40);
    assert_true(f->out.nstatus >= 2); /* 1.3 s of utime + the final one */
    assert_int_equal(S(f)->counter[MMM_MC_EDGES_OUT], total_edges);
    assert_int_equal(S(f)->counter[MMM_MC_BOXES_UNMATCHED], 0);
    assert_int_equal(S(f)->counter[MMM_MC_POSE_MISSING], 0);
    fx_free(f);
}

static int64_t status_counter(const msgs_t *o, const char *name)
{
    for (size_t i = o->n; i-- > 0;) {
        if (strcmp(o->chan[i], "MMM_STATUS"))
            continue;
        mmm_msg_status_t s;
        assert_true(mmm_msg_status_t_decode(o->buf[i], 0, (int)o->len[i], &s) >= 0);
        int64_t v = -1;
        for (int j = 0; j < s.ncounters; j++)
            if (!strcmp(s.counter_name[j], name))
                v = s.counter_value[j];
        assert_string_equal(s.node, "mmm-mapper");
        assert_int_equal(s.nstages, 5);
        mmm_msg_status_t_decode_cleanup(&s);
        return v;
    }
    return -1;
}

static void test_mapper_counts_bad_input_and_goes_on(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    fx_config(&c, "lcm");
    fx_t *f = fx_new(&c, 1);
    int t = 0;
    for (; t < 5; t++)
        feed_frame(f, t, MMM_PIXFMT_GRAY);
    int64_t u = T0_US + (int64_t)t * DT_US;
    /* a corrupt JPEG */
    uint8_t junk[4000];
    for (size_t i = 0; i < sizeof junk; i++)
        junk[i] = (uint8_t)(i * 37 + 11);
    junk[0] = 0xff;
    junk[1] = 0xd8;
    feed(f, "CAMERA", fx_camera(u, W, H, 0, MMM_PIXFMT_MJPEG, junk, sizeof junk, f->msg, f->msg_cap));
    drain(f);
    u += DT_US;
    /* an unknown pixel format */
    feed(f, "CAMERA", fx_camera(u, W, H, W, 12345, junk, sizeof junk, f->msg, f->msg_cap));
    drain(f);
    u += DT_US;
    /* messages that do not decode (CAMERA, POSE, BOXES) */
    assert_int_equal(mmm_mapper_on_message(f->m, "CAMERA", junk, 100), MMM_OK);
    assert_int_equal(mmm_mapper_on_message(f->m, "POSE", junk, 10), MMM_OK);
    assert_int_equal(mmm_mapper_on_message(f->m, "BOXES", junk, 30), MMM_OK);
    /* a NaN pose */
    feed(f, "POSE", fx_pose(u, 99, NAN, 0, 0, 0, f->msg, f->msg_cap));
    /* BOXES for a frame never seen (older than the last processed frame) */
    float box[5] = {1, 1, 5, 5, 1};
    feed(f, "BOXES", fx_boxes(T0_US + DT_US / 2, 5, box, 1, f->msg, f->msg_cap));
    /* a frame larger than the capacity (raw) */
    uint8_t *big = calloc((size_t)(W + 16) * H, 1);
    int len = fx_camera(u, (int32_t)W + 16, H, (int32_t)W + 16, MMM_PIXFMT_GRAY, big,
                        (int32_t)((W + 16) * H), f->msg, f->msg_cap);
    feed(f, "CAMERA", len);
    free(big);
    drain(f);
    /* a size change within the capacity: the tracker restarts */
    for (int i = 0; i < 3; i++, t++) {
        u = T0_US + (int64_t)(t + 10) * DT_US;
        feed(f, "CAMERA", frame_msg(f, t, u, MMM_PIXFMT_GRAY, W / 2, H / 2));
        drain(f);
    }
    /* utime going backwards: the stream restarts */
    u = T0_US + 2 * DT_US;
    feed(f, "CAMERA", frame_msg(f, t++, u, MMM_PIXFMT_GRAY, W, H));
    drain(f);
    for (int i = 0; i < 5; i++, t++) { /* the stream goes on */
        u += DT_US;
        feed(f, "CAMERA", frame_msg(f, t, u, MMM_PIXFMT_GRAY, W, H));
        drain(f);
    }
    assert_int_equal(mmm_mapper_finish(f->m, 1), MMM_OK);
    const uint64_t *k = S(f)->counter;
    assert_int_equal(k[MMM_MC_BAD_DECODE], 1);
    assert_int_equal(k[MMM_MC_BAD_PIXFMT], 1);
    assert_int_equal(k[MMM_MC_BAD_MESSAGE], 3);
    assert_int_equal(k[MMM_MC_BAD_POSE], 1);
    assert_int_equal(k[MMM_MC_REJECTED_OVERSIZE], 1);
    /* to W/2 only: the return to W comes with the utime restart, a new stream */
    assert_int_equal(k[MMM_MC_SIZE_CHANGE], 1);
    assert_int_equal(k[MMM_MC_UTIME_BACKWARDS], 1);
    assert_true(k[MMM_MC_BOXES_UNMATCHED] >= 1);
    assert_int_equal(k[MMM_MC_FRAMES_PROCESSED], 5 + 3 + 1 + 5);
    assert_true(mmm_klt_track_count(mmm_mapper_klt(f->m)) > 50);
    /* the counters reach MMM_STATUS */
    assert_int_equal(status_counter(&f->out, "bad_decode"), 1);
    assert_int_equal(status_counter(&f->out, "bad_pixfmt"), 1);
    assert_int_equal(status_counter(&f->out, "bad_message"), 3);
    assert_int_equal(status_counter(&f->out, "bad_pose"), 1);
    assert_int_equal(status_counter(&f->out, "rejected_oversize"), 1);
    assert_int_equal(status_counter(&f->out, "size_change"), 1);
    assert_int_equal(status_counter(&f->out, "utime_backwards"), 1);
    assert_true(status_counter(&f->out, "boxes_unmatched") >= 1);
    fx_free(f);
}

static void test_mapper_full_queue_drops_oldest_and_counts(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    fx_config(&c, "none");
    c.queue_len = 4;
    fx_t *f = fx_new(&c, 1);
    /* before: [] ; 10 frames in without processing ; after: [6 7 8 9], 6 dropped */
    for (int t = 0; t < 10; t++)
        feed(f, "CAMERA", frame_msg(f, t, T0_US + t * DT_US, MMM_PIXFMT_GRAY, W, H));
    assert_int_equal(mmm_mapper_queued(f->m), 4);
    assert_int_equal(S(f)->counter[MMM_MC_DROPPED_QUEUE], 6);
    assert_int_equal(mmm_mapper_finish(f->m, 1), MMM_OK);
    assert_int_equal(S(f)->counter[MMM_MC_FRAMES_PROCESSED], 4);
    mmm_msg_edges_t e;
    assert_true(mmm_msg_edges_t_decode(f->out.buf[0], 0, (int)f->out.len[0], &e) >= 0);
    assert_int_equal(e.frame_index, 6);
    mmm_msg_edges_t_decode_cleanup(&e);
    fx_free(f);
}

static void run_stream(fx_t *f, int n, int32_t pixfmt)
{
    for (int t = 0; t < n; t++)
        feed_frame(f, t, pixfmt);
    assert_int_equal(mmm_mapper_finish(f->m, 1), MMM_OK);
}

static void test_mapper_same_input_same_output(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    fx_config(&c, "lcm");
    fx_t *a = fx_new(&c, 1), *b = fx_new(&c, 1);
    run_stream(a, 25, MMM_PIXFMT_GRAY);
    run_stream(b, 25, MMM_PIXFMT_GRAY);
    size_t ne = 0;
    assert_int_equal(a->out.n, b->out.n);
    for (size_t i = 0; i < a->out.n; i++) {
        assert_string_equal(a->out.chan[i], b->out.chan[i]);
        if (strcmp(a->out.chan[i], "MMM_EDGES"))
            continue; /* status carries timings */
        assert_int_equal(a->out.len[i], b->out.len[i]);
        assert_memory_equal(a->out.buf[i], b->out.buf[i], a->out.len[i]);
        ne++;
    }
    assert_int_equal(ne, 25);
    fx_free(a);
    fx_free(b);
}

static void test_mapper_status_at_1hz_by_utime(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    fx_config(&c, "none");
    fx_t *f = fx_new(&c, 0);
    /* 100 frames at 30 Hz: utime spans 3.3 s -> 3 periodic messages, then the final one */
    run_stream(f, 100, MMM_PIXFMT_GRAY);
    assert_int_equal(f->out.nedges, 100);
    assert_int_equal(f->out.nstatus, 4);
    fx_free(f);
}

static void test_mapper_decodes_every_pixel_format(void **state)
{
    (void)state;
    static const int32_t fmts[] = {MMM_PIXFMT_GRAY, MMM_PIXFMT_RGB, MMM_PIXFMT_BGR,
                                   MMM_PIXFMT_BGRA, MMM_PIXFMT_MJPEG, MMM_PIXFMT_PNG};
    for (int detector = 0; detector < 2; detector++) {
        uint32_t live[6];
        for (int i = 0; i < 6; i++) {
            mmm_mapper_config_t c;
            fx_config(&c, detector ? "yolo" : "none");
            if (detector) {
                char dir[1100];
                snprintf(dir, sizeof dir, "%s/models", MMM_SOURCE_DIR);
                assert_int_equal(mmm_mapper_config_set(&c, "model_dir", dir), MMM_OK);
                FILE *fm = fopen(MMM_SOURCE_DIR "/models/yolov3-tiny.weights", "rb");
                if (!fm) {
                    print_message("yolo part skipped: no model\n");
                    return;
                }
                fclose(fm);
            }
            fx_t *f = fx_new(&c, 0);
            run_stream(f, 6, fmts[i]);
            assert_int_equal(S(f)->counter[MMM_MC_FRAMES_PROCESSED], 6);
            assert_int_equal(S(f)->counter[MMM_MC_BAD_DECODE], 0);
            live[i] = (uint32_t)S(f)->counter[MMM_MC_TRACKS_LIVE];
            print_message("%s %s: %u live tracks after 6 frames\n", detector ? "yolo" : "none",
                          mmm_pixfmt_name(fmts[i]), live[i]);
            assert_true(live[i] > 100);
            fx_free(f);
        }
    }
}

static void test_mapper_allocations_zero_after_warmup(void **state)
{
    (void)state;
#if !MMM_COUNT_ALLOCS
    print_message("skip: allocation counting is off under AddressSanitizer\n");
    skip();
#else
    /* the counting machinery works: */
    g_count_on = 1;
    void *p = malloc(16);
    g_count_on = 0;
    free(p);
    assert_int_equal(g_ours, 1);
    g_ours = 0;

    static const int32_t fmts[2] = {MMM_PIXFMT_GRAY, MMM_PIXFMT_MJPEG};
    for (int v = 0; v < 2; v++) {
        mmm_mapper_config_t c;
        fx_config(&c, "lcm");
        fx_t *f = fx_new(&c, 0);
        unsigned long ours = 0, shim = 0;
        for (int t = 0; t < 520; t++) {
            int64_t u = T0_US + (int64_t)t * DT_US;
            int lens[4];
            uint8_t *bufs[4];
            const char *chans[4] = {"POSE", "CAMERA", "BOXES", "POSE"};
            /* inputs are made with counting off */
            lens[0] = fx_pose(u - 10000, 2 * t, 0.5 * t, 0, 0, 0, f->msg, f->msg_cap);
            bufs[0] = malloc((size_t)lens[0]);
            memcpy(bufs[0], f->msg, (size_t)lens[0]);
            lens[1] = frame_msg(f, t, u, fmts[v], W, H);
            bufs[1] = malloc((size_t)lens[1]);
            memcpy(bufs[1], f->msg, (size_t)lens[1]);
            float box[5] = {80, 60, 160, 120, 0.8f};
            lens[2] = fx_boxes(u, t, box, 1, f->msg, f->msg_cap);
            bufs[2] = malloc((size_t)lens[2]);
            memcpy(bufs[2], f->msg, (size_t)lens[2]);
            lens[3] = fx_pose(u + 10000, 2 * t + 1, 0.5 * t, 0, 0, 0, f->msg, f->msg_cap);
            bufs[3] = malloc((size_t)lens[3]);
            memcpy(bufs[3], f->msg, (size_t)lens[3]);
            const int counted = t >= 20; /* warm-up: 20 frames */
            g_ours = g_shim = 0;
            g_count_on = counted;
            int done = 1;
            mmm_status_t st = MMM_OK;
            for (int i = 0; i < 4 && st == MMM_OK; i++)
                st = mmm_mapper_on_message(f->m, chans[i], bufs[i], (size_t)lens[i]);
            while (done && st == MMM_OK)
                st = mmm_mapper_step(f->m, 0, &done);
            g_count_on = 0;
            ours += g_ours;
            shim += g_shim;
            assert_int_equal(st, MMM_OK);
            for (int i = 0; i < 4; i++)
                free(bufs[i]);
        }
        assert_int_equal(S(f)->counter[MMM_MC_FRAMES_PROCESSED], 520);
        print_message("%s frames: 500 counted, %lu heap calls by our code, %lu inside the OpenCV "
                      "shim (%.1f per frame); %llu MMM_STATUS sent\n",
                      mmm_pixfmt_name(fmts[v]), ours, shim, shim / 500.0,
                      (unsigned long long)S(f)->status_sent);
        assert_int_equal(ours, 0);
        assert_true(S(f)->status_sent >= 10); /* status encoding was exercised too */
        fx_free(f);
    }
#endif
}

/* mmm-mapper reads a file:// log to its end and writes MMM_EDGES + MMM_STATUS. */
static void test_mapper_tool_reads_log_to_end(void **state)
{
    (void)state;
    char in[1200], out[1200], js[1200], bin[1200];
    snprintf(in, sizeof in, "%s/tool_in.lcmlog", mmm_test_tmp_dir());
    snprintf(out, sizeof out, "%s/tool_out.lcmlog", mmm_test_tmp_dir());
    snprintf(js, sizeof js, "%s/tool_out.json", mmm_test_tmp_dir());
    snprintf(bin, sizeof bin, "%s/mmm-mapper", mmm_test_bin_dir());
    FILE *fb = fopen(bin, "rb");
    if (!fb) {
        print_message("skip: %s not built\n", bin);
        skip();
    }
    fclose(fb);
    mmm_mapper_config_t c;
    fx_config(&c, "none");
    fx_t *f = fx_new(&c, 0);
    lcm_eventlog_t *log = lcm_eventlog_create(in, "w");
    assert_non_null(log);
    for (int t = 0; t < 30; t++) {
        int64_t u = T0_US + (int64_t)t * DT_US;
        int n = frame_msg(f, t, u, MMM_PIXFMT_MJPEG, W, H);
        fx_log_write(log, u, "CAMERA", f->msg, n);
        n = fx_pose(u, t, 0.3 * t, 0, 0, 0, f->msg, f->msg_cap);
        fx_log_write(log, u, "POSE", f->msg, n);
    }
    lcm_eventlog_destroy(log);
    fx_free(f);
    char conf[1200];
    snprintf(conf, sizeof conf, "%s/mapper.conf", mmm_test_tmp_dir());
    FILE *cf = fopen(conf, "w");
    assert_non_null(cf);
    fprintf(cf, "# test config\nmax_width_px = 320\nmax_height_px = 240   # capacity\n"
                "detector = yolo\n");
    fclose(cf);
    /* the --detector flag overrides the file */
    int rc = mmm_test_sh("'%s' --lcm-url 'file://%s?speed=0' --out-url 'file://%s?mode=w' "
                         "--config '%s' --detector none -q > '%s'",
                         bin, in, out, conf, js);
    assert_int_equal(rc, 0);
    assert_int_equal(mmm_test_sh("grep -q '\"frames\":30,' '%s'", js), 0);
    log = lcm_eventlog_create(out, "r");
    assert_non_null(log);
    int nedges = 0, nstatus = 0;
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log))) {
        if (!strcmp(ev->channel, "MMM_EDGES")) {
            mmm_msg_edges_t e;
            assert_true(mmm_msg_edges_t_decode(ev->data, 0, ev->datalen, &e) >= 0);
            assert_int_equal(e.frame_index, nedges);
            MMM_ASSERT_NEAR(e.s_m, 0.3 * nedges, 1e-9);
            mmm_msg_edges_t_decode_cleanup(&e);
            nedges++;
        } else if (!strcmp(ev->channel, "MMM_STATUS")) {
            nstatus++;
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    assert_int_equal(nedges, 30);
    assert_true(nstatus >= 1);
    /* usage error -> 2, missing model -> 1 */
    assert_int_equal(mmm_test_sh("'%s' --bogus 2>/dev/null", bin), 2);
    assert_int_equal(mmm_test_sh("'%s' --lcm-url 'file://%s?speed=0' --out-url 'file://%s?mode=w' "
                                 "--detector yolo --model /nonexistent -q 2>/dev/null",
                                 bin, in, out),
                     1);
    assert_int_equal(mmm_test_sh("'%s' --help > /dev/null", bin), 0);
    /* a bad config line is a usage error naming the line */
    cf = fopen(conf, "w");
    assert_non_null(cf);
    fprintf(cf, "max_tracks = lots\n");
    fclose(cf);
    assert_int_equal(mmm_test_sh("'%s' --lcm-url 'file://%s?speed=0' --out-url 'file://%s?mode=w' "
                                 "--config '%s' -q 2>/dev/null", bin, in, out, conf),
                     2);
}

/* gardens_point day_left (imported by the built mmm-import) through mmm-mapper with tiny
 * YOLO: the figures of DESIGN 4.1/4.2 within broad bounds. */
static void test_mapper_gardens_point_day_left_figures(void **state)
{
    (void)state;
    const char *data = mmm_test_data_dir();
    char imp[1200], bin[1200], dir[1200], log[1200], out[1200], js[1200];
    snprintf(imp, sizeof imp, "%s/mmm-import", mmm_test_bin_dir());
    snprintf(bin, sizeof bin, "%s/mmm-mapper", mmm_test_bin_dir());
    FILE *probe = data ? fopen(imp, "rb") : NULL;
    FILE *model = fopen(MMM_SOURCE_DIR "/models/yolov3-tiny.weights", "rb");
    if (!probe || !model) {
        print_message("skip: ../shared/data, the built mmm-import or the model is absent\n");
        if (probe)
            fclose(probe);
        if (model)
            fclose(model);
        skip();
    }
    fclose(probe);
    fclose(model);
    snprintf(dir, sizeof dir, "%s/gardens_point/day_left", data);
    snprintf(log, sizeof log, "%s/gp_day_left.lcmlog", mmm_test_tmp_dir());
    snprintf(out, sizeof out, "%s/gp_day_left_edges.lcmlog", mmm_test_tmp_dir());
    snprintf(js, sizeof js, "%s/gp_day_left.json", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("'%s' folder --images '%s' -o '%s' -q >/dev/null", imp, dir, log), 0);
    assert_int_equal(mmm_test_sh("'%s' --lcm-url 'file://%s?speed=0' --out-url 'file://%s?mode=w' "
                                 "--detector yolo --model '%s/models' -q > '%s'",
                                 bin, log, out, MMM_SOURCE_DIR, js),
                     0);
    FILE *f = fopen(js, "r");
    assert_non_null(f);
    char line[8192] = "";
    assert_non_null(fgets(line, sizeof line, f));
    fclose(f);
    double frames = 0, tracks = 0, boxes = 0, edges = 0;
    const char *p;
    assert_non_null(p = strstr(line, "\"frames\":"));
    frames = atof(p + 9);
    assert_non_null(p = strstr(line, "\"tracks_mean\":"));
    tracks = atof(p + 14);
    assert_non_null(p = strstr(line, "\"boxes_per_frame\":"));
    boxes = atof(p + 18);
    assert_non_null(p = strstr(line, "\"edges_per_frame\":"));
    edges = atof(p + 18);
    print_message("gardens_point day_left: %.0f frames, %.1f live tracks, %.2f boxes, %.1f edges "
                  "per frame\n", frames, tracks, boxes, edges);
    assert_int_equal((int)frames, 200);
    assert_true(tracks > 150 && tracks < 1500); /* DESIGN 5: about 300 */
    assert_true(boxes > 4 && boxes < 40);      /* DESIGN 4.2: about 12 at objectness >= 0.01 */
    assert_true(edges > 10);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mapper_rejects_invalid_config),
        cmocka_unit_test(test_mapper_emits_edges_pose_and_boxes_per_frame),
        cmocka_unit_test(test_mapper_counts_bad_input_and_goes_on),
        cmocka_unit_test(test_mapper_full_queue_drops_oldest_and_counts),
        cmocka_unit_test(test_mapper_same_input_same_output),
        cmocka_unit_test(test_mapper_status_at_1hz_by_utime),
        cmocka_unit_test(test_mapper_decodes_every_pixel_format),
        cmocka_unit_test(test_mapper_allocations_zero_after_warmup),
        cmocka_unit_test(test_mapper_tool_reads_log_to_end),
        cmocka_unit_test(test_mapper_gardens_point_day_left_figures),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
