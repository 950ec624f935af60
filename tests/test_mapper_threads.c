/* test_mapper_threads.c - the two-thread mapper (threads = 2: tiny YOLO on a second thread,
 * the next frame decoded and handed to it ahead) gives the one-thread run's output byte for
 * byte: every MMM_EDGES message, and every MMM_STATUS message apart from its stage timings.
 *
 * Both runs get the same scripted stream: POSE around every frame, frames in four pixel
 * formats, bursts of frames between steps (so frames are taken ahead), a burst that overflows
 * the queue while a frame taken ahead is in flight (evicted: dropped with its counts), a
 * JPEG that decodes only in part (its frame slot must not show older pixels) and one that
 * does not decode, a repeated utime, a size change and back, and a utime that goes backwards
 * (stream restart), right behind frames that are taken ahead. With the real tiny YOLO (models/;
 * skipped with a message when absent) on synthetic frames with drawn objects, and on 12
 * gardens_point frames when the data is there (MMM_SHARED or ../shared). The lcm detector
 * (external/oracle boxes) never uses the detector thread: that variant checks the pipeline
 * stays off there and the output is unchanged. */
#include "mmm_test.h"

#include <dirent.h>
#include <stdio.h>
#include <string.h>

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_cv_klt.h"
#include "mmm_mapper.h"
#include "mmm_mapper_fixture.h"
#include "mmm_test_log.h"
#include "mmm_msg_edges_t.h"
#include "mmm_msg_status_t.h"

#define W 320u
#define H 240u
#define TW 900u
#define TH 700u
#define DT_US 33333
#define T0_US 1700000000000000LL
#define MSG_CAP (1 << 22)

typedef struct outlog {
    size_t n, cap;
    char **chan;
    uint8_t **buf;
    size_t *len;
} outlog_t;

static int sink(void *user, const char *channel, const void *buf, size_t len)
{
    outlog_t *o = user;
    if (o->n == o->cap) {
        o->cap = o->cap ? 2 * o->cap : 256;
        o->chan = realloc(o->chan, o->cap * sizeof *o->chan);
        o->buf = realloc(o->buf, o->cap * sizeof *o->buf);
        o->len = realloc(o->len, o->cap * sizeof *o->len);
    }
    o->chan[o->n] = strdup(channel);
    o->buf[o->n] = malloc(len);
    memcpy(o->buf[o->n], buf, len);
    o->len[o->n] = len;
    o->n++;
    return 0;
}

static void outlog_free(outlog_t *o)
{
    for (size_t i = 0; i < o->n; i++) {
        free(o->chan[i]);
        free(o->buf[i]);
    }
    free(o->chan);
    free(o->buf);
    free(o->len);
    memset(o, 0, sizeof *o);
}

/* One scripted input event: a message on a channel, or a step/flush request. */
typedef struct ev {
    int kind; /* 0 message, 1 step until nothing is ready, 2 finish */
    const char *chan;
    uint8_t *buf;
    size_t len;
} ev_t;

typedef struct script {
    size_t n, cap;
    ev_t *ev;
} script_t;

static void add_ev(script_t *s, int kind, const char *chan, const uint8_t *buf, size_t len)
{
    if (s->n == s->cap) {
        s->cap = s->cap ? 2 * s->cap : 256;
        s->ev = realloc(s->ev, s->cap * sizeof *s->ev);
    }
    ev_t *e = &s->ev[s->n++];
    e->kind = kind;
    e->chan = chan;
    e->buf = NULL;
    e->len = len;
    if (buf) {
        e->buf = malloc(len);
        memcpy(e->buf, buf, len);
    }
}

static void script_free(script_t *s)
{
    for (size_t i = 0; i < s->n; i++)
        free(s->ev[i].buf);
    free(s->ev);
    memset(s, 0, sizeof *s);
}

/* Run the script through a fresh mapper with `threads`; outputs into *o, stats into *st. */
static void run(const mmm_mapper_config_t *base, uint32_t threads, const script_t *s,
                outlog_t *o, mmm_mapper_stats_t *st)
{
    mmm_mapper_config_t c = *base;
    c.threads = threads;
    c.publish = sink;
    c.publish_user = o;
    size_t need = mmm_mapper_mem_size(&c);
    assert_true(need > 0);
    void *mem = malloc(need);
    mmm_mapper_t *m = NULL;
    assert_int_equal(mmm_mapper_init(&m, &c, mem, need), MMM_OK);
    for (size_t i = 0; i < s->n; i++) {
        const ev_t *e = &s->ev[i];
        if (e->kind == 0) {
            assert_int_equal(mmm_mapper_on_message(m, e->chan, e->buf, e->len), MMM_OK);
        } else if (e->kind == 1) {
            int done = 1;
            while (done)
                assert_int_equal(mmm_mapper_step(m, 0, &done), MMM_OK);
        } else {
            assert_int_equal(mmm_mapper_finish(m, 1), MMM_OK);
        }
    }
    *st = *mmm_mapper_stats(m);
    mmm_mapper_fini(m);
    free(mem);
}

/* Status bytes with the stage timings set to 0 (the only field that depends on timing). */
static uint8_t *status_untimed(const uint8_t *buf, size_t len, int *out_len)
{
    mmm_msg_status_t s;
    assert_true(mmm_msg_status_t_decode(buf, 0, (int)len, &s) >= 0);
    for (int i = 0; i < s.nstages; i++)
        s.stage_ms[i] = 0.0f;
    int n = mmm_msg_status_t_encoded_size(&s);
    uint8_t *out = malloc((size_t)n);
    assert_true(mmm_msg_status_t_encode(out, 0, n, &s) == n);
    mmm_msg_status_t_decode_cleanup(&s);
    *out_len = n;
    return out;
}

/* A two-thread variant: frames taken ahead, the mapper thread detecting too, the OpenCV
 * threads it runs with (-1: 2, or MMM_TEST_PIPE_CV_THREADS; tools/tsan.sh runs with 1, where
 * only our two threads run), and the network layers the mapper thread runs of each frame
 * (pipe_split; 2 is the default). */
typedef struct variant {
    uint32_t depth, share;
    int cv;
    uint32_t split;
} variant_t;

static const variant_t k_variants[] = {
    {1, 0, -1, 2}, /* one frame ahead, the detector's back on its thread (OpenCV on 2) */
    {3, 0, -1, 2}, /* three frames ahead */
    {3, 0, -1, 0}, /* the whole network on the detector thread */
    {3, 1, 1, 2},  /* three ahead, both threads run backs (OpenCV sequential) */
    {3, 1, 1, 4},  /* the same, four layers on the mapper thread */
};
#define NVARIANTS (sizeof k_variants / sizeof k_variants[0])

/* The one-thread run and every two-thread variant on the script: same messages, byte for
 * byte, and the same counters; each two-thread run (vars[0..nvars)) handed min_jobs..max_jobs
 * frames to the detector, some of them ahead (when min_jobs > 0). out2[v] gets the stats of
 * variant v.
 * Returns the boxes published. */
static uint64_t compare_modes(const mmm_mapper_config_t *c, const script_t *s, const char *what,
                              uint64_t min_jobs, uint64_t max_jobs, const variant_t *vars,
                              size_t nvars, mmm_mapper_stats_t *out2)
{
    outlog_t o1 = {0};
    mmm_mapper_stats_t s1;
    const char *e = getenv("MMM_TEST_PIPE_CV_THREADS");
    mmm_cv_set_threads(1);
    run(c, 1, s, &o1, &s1);
    assert_int_equal(s1.pipe_jobs, 0);
    for (size_t v = 0; v < nvars; v++) {
        const variant_t *vr = &vars[v];
        mmm_mapper_config_t c2 = *c;
        c2.pipe_depth = vr->depth;
        c2.pipe_share = vr->share;
        c2.pipe_split = vr->split;
        outlog_t o2 = {0};
        mmm_mapper_stats_t s2;
        mmm_cv_set_threads(vr->cv >= 0 ? vr->cv : e && *e ? atoi(e) : 2);
        run(&c2, 2, s, &o2, &s2);
        mmm_cv_set_threads(1);
        print_message("%s, depth %u%s, split %u: %zu messages (1 thread) / %zu (2 threads); %llu frames, "
                      "%llu boxes, %llu edges; detector: %llu jobs, %llu taken ahead, %llu "
                      "dropped, %llu on the mapper thread\n",
                      what, vr->depth, vr->share ? " shared" : "", vr->split, o1.n, o2.n,
                      (unsigned long long)s1.counter[MMM_MC_FRAMES_PROCESSED],
                      (unsigned long long)s1.counter[MMM_MC_BOXES_OUT],
                      (unsigned long long)s1.counter[MMM_MC_EDGES_OUT],
                      (unsigned long long)s2.pipe_jobs, (unsigned long long)s2.pipe_ahead,
                      (unsigned long long)s2.pipe_discarded, (unsigned long long)s2.pipe_shared);
        assert_int_equal(o1.n, o2.n);
        size_t nedges = 0, nstatus = 0;
        for (size_t i = 0; i < o1.n; i++) {
            assert_string_equal(o1.chan[i], o2.chan[i]);
            if (!strcmp(o1.chan[i], "MMM_EDGES")) {
                if (o1.len[i] != o2.len[i] || memcmp(o1.buf[i], o2.buf[i], o1.len[i])) {
                    mmm_msg_edges_t a, b;
                    assert_true(mmm_msg_edges_t_decode(o1.buf[i], 0, (int)o1.len[i], &a) >= 0);
                    assert_true(mmm_msg_edges_t_decode(o2.buf[i], 0, (int)o2.len[i], &b) >= 0);
                    print_message("MMM_EDGES %zu differs: frame %lld / %lld, %d / %d boxes, "
                                  "%d / %d edges, %d / %d live tracks\n",
                                  i, (long long)a.frame_index, (long long)b.frame_index,
                                  a.nboxes, b.nboxes, a.nedges, b.nedges, a.ntracks_live,
                                  b.ntracks_live);
                    mmm_msg_edges_t_decode_cleanup(&a);
                    mmm_msg_edges_t_decode_cleanup(&b);
                }
                assert_int_equal(o1.len[i], o2.len[i]);
                assert_memory_equal(o1.buf[i], o2.buf[i], o1.len[i]);
                nedges++;
            } else {
                int l1, l2;
                uint8_t *a = status_untimed(o1.buf[i], o1.len[i], &l1);
                uint8_t *b = status_untimed(o2.buf[i], o2.len[i], &l2);
                assert_int_equal(l1, l2);
                assert_memory_equal(a, b, (size_t)l1);
                free(a);
                free(b);
                nstatus++;
            }
        }
        assert_int_equal(nedges, s1.counter[MMM_MC_FRAMES_PROCESSED]);
        assert_true(nstatus >= 1);
        for (int i = 0; i < MMM_MC_COUNT; i++)
            assert_int_equal(s1.counter[i], s2.counter[i]);
        assert_true(s2.pipe_jobs >= min_jobs && s2.pipe_jobs <= max_jobs);
        assert_true(s2.pipe_ahead <= s2.pipe_jobs && s2.pipe_discarded <= s2.pipe_ahead);
        assert_true(s2.pipe_shared <= s2.pipe_jobs);
        if (min_jobs)
            assert_true(s2.pipe_ahead > 0);
        if (!vr->share)
            assert_int_equal(s2.pipe_shared, 0);
        outlog_free(&o2);
        out2[v] = s2;
    }
    outlog_free(&o1);
    return s1.counter[MMM_MC_BOXES_OUT];
}

static int have_model(char *dir, size_t cap)
{
    snprintf(dir, cap, "%s/models", MMM_SOURCE_DIR);
    char p[1200];
    snprintf(p, sizeof p, "%s/yolov3-tiny.weights", dir);
    FILE *f = fopen(p, "rb");
    if (!f)
        return 0;
    fclose(f);
    return 1;
}

static void yolo_config(mmm_mapper_config_t *c, const char *dir)
{
    mmm_mapper_config_default(c);
    assert_int_equal(mmm_mapper_config_set(c, "max_width_px", "960"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "max_height_px", "540"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "max_tracks", "400"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "detector", "yolo"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "model_dir", dir), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "yolo_obj_thresh", "0.005"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "status_period_us", "200000"), MMM_OK);
}

/* yolo_config on 320 x 240 frames with the network input `input_px`; skips the test when the
 * model is not installed */
static void small_yolo_config(mmm_mapper_config_t *c, const char *input_px)
{
    char dir[1100];
    if (!have_model(dir, sizeof dir)) {
        print_message("skip: no tiny YOLO model in %s (tools/setup.sh installs it)\n", dir);
        skip();
    }
    yolo_config(c, dir);
    assert_int_equal(mmm_mapper_config_set(c, "max_width_px", "320"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "max_height_px", "240"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(c, "yolo_input_px", input_px), MMM_OK);
}

/* Texture with drawn objects: bright and dark discs and bars with a rim. */
static uint8_t *scene(void)
{
    uint8_t *t = fx_texture(TW, TH, 11);
    for (int k = 0; k < 14; k++) {
        int cx = 60 + (k * 137) % (TW - 120), cy = 60 + (k * 89) % (TH - 120);
        int r = 18 + (k * 7) % 30;
        for (int y = -r - 3; y <= r + 3; y++)
            for (int x = -r - 3; x <= r + 3; x++) {
                int d2 = x * x + (k % 2 ? y * y : 4 * y * y);
                uint8_t *p = &t[(size_t)(cy + y) * TW + cx + x];
                if (d2 <= r * r)
                    *p = (uint8_t)(k % 3 ? 235 : 20);
                else if (d2 <= (r + 3) * (r + 3))
                    *p = (uint8_t)(k % 3 ? 30 : 225);
            }
    }
    return t;
}

/* A frame message: crop at step t of the texture in pixfmt (GRAY, BGR, MJPEG), w x h. */
static int frame(const uint8_t *tex, int t, int64_t u, int32_t pixfmt, uint32_t w, uint32_t h,
                 int corrupt, uint8_t *msg, int cap)
{
    uint32_t x0 = (uint32_t)(3 * t) % (TW - w), y0 = (uint32_t)(2 * t) % (TH - h);
    uint32_t ch = pixfmt == MMM_PIXFMT_GRAY ? 1 : 3;
    uint8_t *pix = malloc((size_t)w * h * 3);
    fx_crop(tex, TW, x0, y0, w, h, ch, pix);
    int n;
    if (pixfmt == MMM_PIXFMT_MJPEG) {
        mmm_img_u8_t v = {w, h, w * 3, 3, pix};
        uint8_t *enc = NULL;
        size_t elen = 0;
        assert_int_equal(mmm_cv_encode(&v, ".jpg", 90, &enc, &elen), MMM_OK);
        if (corrupt == 1)
            memset(enc + 2, 0, 60); /* damaged tables: decodes in part */
        if (corrupt == 2)
            memset(enc, 0, 4); /* not a JPEG any more: bad_decode */
        n = fx_camera(u, (int32_t)w, (int32_t)h, 0, MMM_PIXFMT_MJPEG, enc, (int32_t)elen, msg,
                      cap);
        free(enc);
    } else {
        n = fx_camera(u, (int32_t)w, (int32_t)h, (int32_t)(w * ch), pixfmt, pix,
                      (int32_t)(w * h * ch), msg, cap);
    }
    free(pix);
    assert_true(n > 0);
    return n;
}

static void add_pose(script_t *s, int64_t u, int t, uint8_t *msg)
{
    int n = fx_pose(u, t, 0.5 * t, 0.5 * t, 0.1 * t, 0.0, msg, MSG_CAP);
    add_ev(s, 0, "POSE", msg, (size_t)n);
}

/* The synthetic script (see the file comment). */
static void synthetic_script(script_t *s, int nframes)
{
    uint8_t *tex = scene(), *msg = malloc(MSG_CAP);
    static const int32_t fmts[4] = {MMM_PIXFMT_MJPEG, MMM_PIXFMT_BGR, MMM_PIXFMT_MJPEG,
                                    MMM_PIXFMT_GRAY};
    int64_t u = T0_US;
    for (int t = 0; t < nframes; t++) {
        u += DT_US;
        int64_t fu = u;
        uint32_t w = W, h = H;
        if (t == 13)
            fu = u - DT_US; /* the previous frame's utime again: dropped */
        if (t == 17 || t == 18)
            w = 288, h = 208; /* size change and back at 19 */
        if (t == 26)
            fu = u - 20 * DT_US; /* backwards: stream restart */
        add_pose(s, fu - 5000, t, msg);
        int n = frame(tex, t, fu, fmts[t % 4], w, h, t == 8 ? 1 : t == 12 ? 2 : 0, msg, MSG_CAP);
        add_ev(s, 0, "CAMERA", msg, (size_t)n);
        /* steps: mostly after every frame; bursts of 2-3 frames. At t = 30 frames 29 and 30
         * are queued and 30 is not ready yet (its later POSE comes after the step): 29 is
         * processed, 30 taken ahead and left waiting; then 31..35 overflow the 4-frame queue
         * and evict it. */
        if (t == 30)
            add_ev(s, 1, NULL, NULL, 0);
        add_pose(s, fu + 5000, t, msg);
        int step = !(t % 5 == 1 || t % 7 == 2 || (t >= 29 && t < 35));
        if (step)
            add_ev(s, 1, NULL, NULL, 0);
    }
    add_ev(s, 2, NULL, NULL, 0);
    free(tex);
    free(msg);
}

static void test_mapper_threads_same_output_yolo_synthetic(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    small_yolo_config(&c, "160"); /* CI time */
    script_t s = {0};
    synthetic_script(&s, 40);
    mmm_mapper_stats_t s2[NVARIANTS];
    uint64_t boxes = compare_modes(&c, &s, "synthetic, tiny YOLO", 30, 40, k_variants,
                                   NVARIANTS, s2);
    assert_true(boxes > 0);
    /* the odd paths ran, in every mode alike (counters compared above) */
    assert_true(s2[0].counter[MMM_MC_BAD_DECODE] >= 1);
    assert_true(s2[0].counter[MMM_MC_UTIME_BACKWARDS] >= 2);
    assert_true(s2[0].counter[MMM_MC_SIZE_CHANGE] >= 2);
    assert_true(s2[0].counter[MMM_MC_DROPPED_QUEUE] >= 1);
    for (size_t v = 0; v < NVARIANTS; v++)
        assert_true(s2[v].pipe_discarded >= 1); /* the eviction of a frame taken ahead */
    /* the bursts that fill the 4-frame queue hold up to pipe_depth frames ahead at once */
    for (size_t v = 0; v < NVARIANTS; v++)
        assert_int_equal(s2[v].pipe_ahead_peak, k_variants[v].depth);
    /* every k-th frame only: frames without a job between frames with one */
    script_free(&s);
    synthetic_script(&s, 16);
    assert_int_equal(mmm_mapper_config_set(&c, "yolo_every_k", "3"), MMM_OK);
    (void)compare_modes(&c, &s, "synthetic, tiny YOLO every 3rd frame", 3, 6, k_variants,
                        NVARIANTS, s2);
    script_free(&s);
}

/* pipe_share: with a detector much slower than the tracker (input 416 on 320 x 240 frames)
 * and bursts of queued frames, the mapper thread detects some frames itself, the detector
 * thread the others, and the output is still the one-thread run's. The depth is capped below
 * the queue length (read-ahead). */
static void test_mapper_threads_share_detects_on_both_threads(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    small_yolo_config(&c, "416");
    script_t s = {0};
    synthetic_script(&s, 24);
    /* only with OpenCV sequential: at input 416, OpenCV on 2 threads finds other boxes than
     * on 1 (seen on frame 0 of this script), so the OpenCV-2 variants are left out here */
    /* the whole network on the detector thread (pipe_split 0) keeps it the slower stage even
     * under ThreadSanitizer, where the fronts would slow the mapper thread as much */
    static const variant_t shared[1] = {{3, 1, 1, 0}};
    mmm_mapper_stats_t s2[1];
    uint64_t boxes = compare_modes(&c, &s, "synthetic, tiny YOLO 416", 18, 24, shared, 1, s2);
    assert_true(boxes > 0);
    const mmm_mapper_stats_t *sh = &s2[0];
    assert_true(sh->pipe_shared >= 1);            /* the mapper thread detected */
    assert_true(sh->pipe_shared < sh->pipe_jobs); /* and the detector thread too */
    assert_true(sh->detect_thread_cpu_ms > 0.0);
    script_free(&s);

    /* read-ahead: pipe_depth, capped at queue_len - 1; 0 on one thread */
    c.pipe_depth = 3;
    c.pipe_share = 1;
    static const uint32_t qlen[3] = {2, 4, 8}, want[3] = {1, 3, 3};
    for (int k = 0; k < 4; k++) {
        c.queue_len = qlen[k < 3 ? k : 1];
        c.threads = k < 3 ? 2 : 1;
        size_t need = mmm_mapper_mem_size(&c);
        assert_true(need > 0);
        void *mem = malloc(need);
        mmm_mapper_t *m = NULL;
        assert_int_equal(mmm_mapper_init(&m, &c, mem, need), MMM_OK);
        assert_int_equal(mmm_mapper_read_ahead(m), k < 3 ? want[k] : 0);
        mmm_mapper_fini(m);
        free(mem);
    }
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static void test_mapper_threads_same_output_yolo_gardens(void **state)
{
    (void)state;
    char dir[1100];
    if (!have_model(dir, sizeof dir)) {
        print_message("skip: no tiny YOLO model in %s (tools/setup.sh installs it)\n", dir);
        skip();
    }
    const char *shared = getenv("MMM_SHARED");
    char img[1400];
    snprintf(img, sizeof img, "%s/data/gardens_point/day_left",
             shared && *shared ? shared : MMM_SOURCE_DIR "/../shared");
    DIR *d = opendir(img);
    if (!d) {
        print_message("skip: %s is absent (set MMM_SHARED)\n", img);
        skip();
    }
    char *names[4096];
    int nn = 0;
    struct dirent *de;
    while ((de = readdir(d)) && nn < 4096) {
        size_t l = strlen(de->d_name);
        if (l > 4 && (!strcmp(de->d_name + l - 4, ".jpg") || !strcmp(de->d_name + l - 4, ".png")))
            names[nn++] = strdup(de->d_name);
    }
    closedir(d);
    qsort(names, (size_t)nn, sizeof *names, cmp_str);
    assert_true(nn >= 12);
    mmm_mapper_config_t c;
    yolo_config(&c, dir);
    script_t s = {0};
    uint8_t *msg = malloc(MSG_CAP);
    for (int t = 0; t < 12; t++) {
        char p[1800];
        snprintf(p, sizeof p, "%s/%s", img, names[t]);
        FILE *f = fopen(p, "rb");
        assert_non_null(f);
        static uint8_t data[1 << 21];
        size_t n = fread(data, 1, sizeof data, f);
        fclose(f);
        int64_t u = T0_US + (int64_t)t * DT_US;
        add_pose(&s, u - 5000, t, msg);
        int32_t fmt = strstr(names[t], ".png") ? MMM_PIXFMT_PNG : MMM_PIXFMT_MJPEG;
        int len = fx_camera(u, 0, 0, 0, fmt, data, (int32_t)n, msg, MSG_CAP);
        assert_true(len > 0);
        add_ev(&s, 0, "CAMERA", msg, (size_t)len);
        add_pose(&s, u + 5000, t, msg);
        if (t % 3 != 1)
            add_ev(&s, 1, NULL, NULL, 0);
    }
    add_ev(&s, 2, NULL, NULL, 0);
    free(msg);
    for (int i = 0; i < nn; i++)
        free(names[i]);
    mmm_mapper_stats_t s2[NVARIANTS];
    uint64_t boxes = compare_modes(&c, &s, "gardens_point day_left, tiny YOLO", 12, 12,
                                   k_variants, NVARIANTS, s2);
    assert_true(boxes > 12);
    script_free(&s);
}

/* The lcm detector (external or oracle boxes) has no detector thread: threads = 2 keeps it on
 * one thread, with the same output. */
static void test_mapper_threads_lcm_boxes_stay_on_one_thread(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    mmm_mapper_config_default(&c);
    assert_int_equal(mmm_mapper_config_set(&c, "max_width_px", "320"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(&c, "max_height_px", "240"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(&c, "max_tracks", "400"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(&c, "detector", "lcm"), MMM_OK);
    script_t s = {0};
    synthetic_script(&s, 20);
    /* boxes for every frame, after its camera message */
    script_t s2 = {0};
    uint8_t *msg = malloc(MSG_CAP);
    for (size_t i = 0; i < s.n; i++) {
        ev_t *e = &s.ev[i];
        add_ev(&s2, e->kind, e->chan, e->buf, e->len);
        if (e->kind == 0 && !strcmp(e->chan, "CAMERA")) {
            mmm_camview_t v;
            if (mmm_camview_parse(e->buf, e->len, &v) == MMM_OK) {
                float box[10] = {40, 30, 120, 90, 0.9f, 150, 100, 100, 80, 0.6f};
                int n = fx_boxes(v.utime, (int64_t)i, box, 2, msg, MSG_CAP);
                add_ev(&s2, 0, "BOXES", msg, (size_t)n);
            }
        }
    }
    free(msg);
    mmm_mapper_stats_t st[NVARIANTS];
    uint64_t boxes = compare_modes(&c, &s2, "lcm boxes", 0, 0, k_variants, NVARIANTS, st);
    assert_true(boxes > 0);
    script_free(&s);
    script_free(&s2);
}

/* Read a log's events (channel, bytes) into *o, in order. */
static void read_log(const char *path, outlog_t *o)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    assert_non_null(log);
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log))) {
        (void)sink(o, ev->channel, ev->data, (size_t)ev->datalen);
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
}

/* mmm-mapper on a file:// log: --threads 2 (which reads one frame ahead) writes the same
 * MMM_EDGES and MMM_STATUS (but for timings) as --threads 1. */
static void test_mapper_threads_program_same_log(void **state)
{
    (void)state;
    char dir[1100], bin[1200], in[1200], out[3][1200];
    if (!have_model(dir, sizeof dir)) {
        print_message("skip: no tiny YOLO model in %s (tools/setup.sh installs it)\n", dir);
        skip();
    }
    snprintf(bin, sizeof bin, "%s/mmm-mapper", mmm_test_bin_dir());
    FILE *fb = fopen(bin, "rb");
    if (!fb) {
        print_message("skip: %s not built\n", bin);
        skip();
    }
    fclose(fb);
    snprintf(in, sizeof in, "%s/threads_in.lcmlog", mmm_test_tmp_dir());
    script_t s = {0};
    synthetic_script(&s, 24);
    lcm_eventlog_t *log = lcm_eventlog_create(in, "w");
    assert_non_null(log);
    for (size_t i = 0; i < s.n; i++)
        if (s.ev[i].kind == 0)
            mmm_test_log_event(log, (int64_t)i * 1000, s.ev[i].chan, s.ev[i].buf,
                               (int)s.ev[i].len);
    lcm_eventlog_destroy(log);
    script_free(&s);
    outlog_t o[3] = {{0}, {0}, {0}};
    const char *e = getenv("MMM_TEST_PIPE_CV_THREADS");
    char cvt[32] = "";
    if (e && *e)
        snprintf(cvt, sizeof cvt, "--cv-threads %d", atoi(e));
    /* --threads 1; --threads 2 as before session 12 (one frame ahead, not shared, the whole
     * network on the detector thread); --threads 2 with the defaults (three ahead, both
     * threads detect, two layers of each frame on the mapper thread) */
    for (int k = 0; k < 3; k++) {
        snprintf(out[k], sizeof out[k], "%s/threads_out%d.lcmlog", mmm_test_tmp_dir(), k + 1);
        assert_int_equal(mmm_test_sh("'%s' --lcm-url 'file://%s?speed=0' --out-url "
                                     "'file://%s?mode=w' --detector yolo --model '%s' --set "
                                     "max_width_px=320 --set max_height_px=240 --set "
                                     "yolo_input_px=160 --threads %d %s %s -q > /dev/null 2>&1",
                                     bin, in, out[k], dir, k ? 2 : 1, k ? cvt : "",
                                     k == 1 ? "--set pipe_depth=1 --set pipe_share=0 --set "
                                              "pipe_split=0"
                                            : ""),
                         0);
        read_log(out[k], &o[k]);
    }
    print_message("mmm-mapper: %zu messages with --threads 1, %zu with --threads 2 "
                  "pipe_depth=1 pipe_share=0 pipe_split=0, %zu with --threads 2\n", o[0].n,
                  o[1].n, o[2].n);
    assert_true(o[0].n >= 20);
    for (int k = 1; k < 3; k++) {
        assert_int_equal(o[0].n, o[k].n);
        for (size_t i = 0; i < o[0].n; i++) {
            assert_string_equal(o[0].chan[i], o[k].chan[i]);
            if (!strcmp(o[0].chan[i], "MMM_EDGES")) {
                assert_int_equal(o[0].len[i], o[k].len[i]);
                assert_memory_equal(o[0].buf[i], o[k].buf[i], o[0].len[i]);
            } else {
                int l1, l2;
                uint8_t *a = status_untimed(o[0].buf[i], o[0].len[i], &l1);
                uint8_t *b = status_untimed(o[k].buf[i], o[k].len[i], &l2);
                assert_int_equal(l1, l2);
                assert_memory_equal(a, b, (size_t)l1);
                free(a);
                free(b);
            }
        }
    }
    for (int k = 0; k < 3; k++)
        outlog_free(&o[k]);
}

/* Config: threads is 1 or 2. */
static void test_mapper_threads_config(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    mmm_mapper_config_default(&c);
    assert_int_equal(c.threads, 1);
    assert_int_equal(c.pipe_depth, 3); /* the default: three frames taken ahead */
    assert_int_equal(mmm_mapper_config_set(&c, "pipe_depth", "1"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(&c, "threads", "2"), MMM_OK);
    assert_int_equal(c.threads, 2);
    size_t n2 = mmm_mapper_mem_size(&c);
    assert_int_equal(mmm_mapper_config_set(&c, "threads", "1"), MMM_OK);
    size_t n1 = mmm_mapper_mem_size(&c);
    /* two frame slots (gray + BGR + boxes) with the pipeline */
    assert_true(n2 >= n1 + (size_t)c.max_width_px * c.max_height_px * 4);
    c.threads = 3;
    assert_int_equal(mmm_mapper_mem_size(&c), 0);
    c.threads = 0;
    assert_int_equal(mmm_mapper_mem_size(&c), 0);
    /* pipe_depth: 1..8, one more frame slot each (capped at queue_len - 1); pipe_share 0/1 */
    assert_int_equal(c.pipe_depth, 1);
    assert_int_equal(c.pipe_share, 1); /* the default since session 12 */
    c.threads = 2;
    assert_int_equal(mmm_mapper_config_set(&c, "pipe_depth", "3"), MMM_OK);
    assert_int_equal(c.pipe_depth, 3);
    size_t n3 = mmm_mapper_mem_size(&c);
    assert_true(n3 >= n2 + 2 * (size_t)c.max_width_px * c.max_height_px * 4);
    assert_int_equal(mmm_mapper_config_set(&c, "queue_len", "16"), MMM_OK);
    assert_int_equal(mmm_mapper_config_set(&c, "pipe_depth", "8"), MMM_OK);
    size_t n8 = mmm_mapper_mem_size(&c);
    assert_true(n8 >= n3 + 5 * (size_t)c.max_width_px * c.max_height_px * 4);
    assert_int_equal(mmm_mapper_config_set(&c, "queue_len", "4"), MMM_OK);
    assert_true(mmm_mapper_mem_size(&c) < n8); /* depth 8 taken as 3 below a 4-frame queue */
    assert_int_equal(mmm_mapper_config_set(&c, "pipe_share", "1"), MMM_OK);
    assert_true(mmm_mapper_mem_size(&c) > 0);
    c.pipe_depth = 0;
    assert_int_equal(mmm_mapper_mem_size(&c), 0);
    c.pipe_depth = MMM_MAPPER_PIPE_DEPTH_MAX + 1;
    assert_int_equal(mmm_mapper_mem_size(&c), 0);
    c.pipe_depth = 1;
    c.pipe_share = 2;
    assert_int_equal(mmm_mapper_mem_size(&c), 0);
    /* pipe_split: 2 by default, 0..MMM_MAPPER_PIPE_SPLIT_MAX */
    c.pipe_share = 0;
    mmm_mapper_config_t d;
    mmm_mapper_config_default(&d);
    assert_int_equal(d.pipe_split, 2);
    assert_int_equal(mmm_mapper_config_set(&c, "pipe_split", "0"), MMM_OK);
    assert_int_equal(c.pipe_split, 0);
    assert_true(mmm_mapper_mem_size(&c) > 0);
    c.pipe_split = MMM_MAPPER_PIPE_SPLIT_MAX;
    assert_true(mmm_mapper_mem_size(&c) > 0);
    c.pipe_split = MMM_MAPPER_PIPE_SPLIT_MAX + 1;
    assert_int_equal(mmm_mapper_mem_size(&c), 0);
}

/* pipe_split that the model cannot take: tiny YOLO's layer 20 (a route) reads layer 8's
 * output, so no front of 9 layers or more can be split off; init fails, and 0 runs the
 * network whole. */
static void test_mapper_threads_split_refused(void **state)
{
    (void)state;
    mmm_mapper_config_t c;
    small_yolo_config(&c, "160");
    c.threads = 2;
    c.pipe_split = 9;
    size_t need = mmm_mapper_mem_size(&c);
    assert_true(need > 0);
    void *mem = malloc(need);
    mmm_mapper_t *m = NULL;
    assert_int_equal(mmm_mapper_init(&m, &c, mem, need), MMM_E_INVAL);
    c.pipe_split = 0;
    assert_int_equal(mmm_mapper_init(&m, &c, mem, need), MMM_OK);
    mmm_mapper_fini(m);
    free(mem);
}

int main(void)
{
    mmm_cv_set_threads(1);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mapper_threads_config),
        cmocka_unit_test(test_mapper_threads_split_refused),
        cmocka_unit_test(test_mapper_threads_lcm_boxes_stay_on_one_thread),
        cmocka_unit_test(test_mapper_threads_same_output_yolo_synthetic),
        cmocka_unit_test(test_mapper_threads_same_output_yolo_gardens),
        cmocka_unit_test(test_mapper_threads_share_detects_on_both_threads),
        cmocka_unit_test(test_mapper_threads_program_same_log),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
