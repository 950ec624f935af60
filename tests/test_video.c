/* test_video: the FFmpeg shim (common/shim/mmm_av) and `mmm-import video`, on small videos the
 * test makes itself with the shim's writer (FFmpeg's own encoders and muxers): MP4 with audio
 * and a GoPro-style data track, a cut MP4, an MKV with a damaged packet, a variable frame
 * rate MKV, an MJPEG AVI. Checks frame counts, timestamps and pixels; the importer runs as the
 * built binary and its log is read back. */
#include "mmm_test.h"

#include <dirent.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <lcm/eventlog.h>

#include "mmm_av.h"
#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_img.h"
#include "mmm_import.h"
#include "mmm_msg_pose_t.h"

#pragma GCC diagnostic ignored "-Wformat-truncation"

#define EPOCH MMM_IMPORT_EPOCH_UTIME
#define W 64
#define H 48

/* ---- pattern ---------------------------------------------------------------------------- */

/* Frame i: R rises with x, G with y, B names the frame (smooth, so lossy codecs keep it). */
static uint8_t pat_b(uint32_t i)
{
    return (uint8_t)(40 + (i * 37) % 180);
}

static void pattern_rgb(uint8_t *px, uint32_t i)
{
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++) {
            uint8_t *p = px + (y * W + x) * 3;
            p[0] = (uint8_t)(30 + 3 * x);
            p[1] = (uint8_t)(30 + 4 * y);
            p[2] = pat_b(i);
        }
}

/* Mean absolute difference between an RGB (or BGR when bgr) image and pattern i, resampled
 * to w x h by taking the pattern at the pixel centre. */
static double pattern_mad(const uint8_t *px, uint32_t w, uint32_t h, uint32_t stride, int bgr,
                          uint32_t i)
{
    double sum = 0;
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            double sx = ((double)x + 0.5) * W / w - 0.5, sy = ((double)y + 0.5) * H / h - 0.5;
            double e[3] = {30 + 3 * sx, 30 + 4 * sy, pat_b(i)};
            const uint8_t *p = px + (size_t)y * stride + (size_t)x * 3;
            for (int c = 0; c < 3; c++)
                sum += fabs((double)p[bgr ? 2 - c : c] - e[c]);
        }
    return sum / ((double)w * h * 3);
}

/* ---- making clips ------------------------------------------------------------------------- */

typedef struct clip {
    const char *container, *codec;
    uint32_t frames;
    int32_t tb_den, fps;
    const int64_t *pts; /* NULL = 0, 1, 2, ... in 1/tb_den */
    int audio, data, faststart, rgb;
    const char *creation; /* NULL or ISO 8601 */
} clip_t;

static void make_clip(const char *path, const clip_t *c)
{
    mmm_av_writer_config_t wc = {0};
    wc.path = path;
    wc.container = c->container;
    wc.codec = c->codec;
    wc.width_px = W;
    wc.height_px = H;
    wc.tb_num = 1;
    wc.tb_den = c->tb_den;
    wc.fps = c->fps;
    wc.gop = 5;
    wc.rgb = c->rgb;
    wc.extra_audio = c->audio;
    wc.extra_data = c->data;
    wc.faststart = c->faststart;
    wc.creation_time = c->creation;
    mmm_av_writer_t *w = NULL;
    assert_int_equal(mmm_av_writer_open(&wc, mmm_log_stderr, (void *)"test_video", &w), MMM_OK);
    static uint8_t px[W * H * 3];
    for (uint32_t i = 0; i < c->frames; i++) {
        int64_t pts = c->pts ? c->pts[i] : (int64_t)i;
        pattern_rgb(px, i);
        mmm_img_u8_t v = {W, H, W * 3, 3, px};
        if (c->audio || c->data)
            assert_int_equal(mmm_av_writer_extra(w, pts * 1000000 / c->tb_den), MMM_OK);
        assert_int_equal(mmm_av_writer_frame(w, &v, pts), MMM_OK);
    }
    assert_int_equal(mmm_av_writer_close(w, 1), MMM_OK);
}

static char *tmp_path(char *buf, size_t n, const char *name)
{
    snprintf(buf, n, "%s/%s", mmm_test_tmp_dir(), name);
    return buf;
}

/* ---- reading logs and runs ----------------------------------------------------------------- */

typedef struct cam {
    mmm_camview_t v;
    uint8_t *buf;
} cam_t;

typedef struct vlog {
    cam_t cam[64];
    mmm_msg_pose_t pose[64];
    int64_t pose_ts[64];
    size_t ncam, npose;
} vlog_t;

static void vlog_free(vlog_t *l)
{
    for (size_t i = 0; i < l->ncam; i++)
        free(l->cam[i].buf);
    l->ncam = l->npose = 0;
}

static void vlog_load(const char *path, vlog_t *l)
{
    memset(l, 0, sizeof *l);
    lcm_eventlog_t *lg = lcm_eventlog_create(path, "r");
    assert_non_null(lg);
    lcm_eventlog_event_t *e;
    while ((e = lcm_eventlog_read_next_event(lg)) != NULL) {
        if (e->channellen == 6 && !memcmp(e->channel, "CAMERA", 6)) {
            assert_true(l->ncam < 64);
            cam_t *c = &l->cam[l->ncam++];
            c->buf = malloc((size_t)e->datalen);
            assert_non_null(c->buf);
            memcpy(c->buf, e->data, (size_t)e->datalen);
            assert_int_equal(mmm_camview_parse(c->buf, (size_t)e->datalen, &c->v), MMM_OK);
            assert_true(c->v.utime == e->timestamp);
        } else if (e->channellen == 4 && !memcmp(e->channel, "POSE", 4)) {
            assert_true(l->npose < 64);
            assert_int_equal(mmm_msg_pose_t_decode(e->data, 0, e->datalen, &l->pose[l->npose]),
                             e->datalen);
            l->pose_ts[l->npose++] = e->timestamp;
        } else {
            fail_msg("unexpected channel %.*s", e->channellen, e->channel);
        }
        lcm_eventlog_free_event(e);
    }
    lcm_eventlog_destroy(lg);
}

static int run_import(const char *tag, const char *args)
{
    const char *t = mmm_test_tmp_dir();
    return mmm_test_sh("'%s/mmm-import' video %s >'%s/%s.out' 2>'%s/%s.err'",
                       mmm_test_bin_dir(), args, t, tag, t, tag);
}

static char *captured(const char *tag, const char *ext)
{
    char p[4096];
    snprintf(p, sizeof p, "%s/%s.%s", mmm_test_tmp_dir(), tag, ext);
    FILE *f = fopen(p, "rb");
    assert_non_null(f);
    static char buf[65536];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    char *s = malloc(n + 1);
    assert_non_null(s);
    memcpy(s, buf, n + 1);
    return s;
}

static void assert_contains(const char *hay, const char *needle)
{
    if (!strstr(hay, needle))
        fail_msg("expected \"%s\" in:\n%s", needle, hay);
}

static int file_exists(const char *p)
{
    struct stat sb;
    return stat(p, &sb) == 0;
}

/* No file whose name starts with prefix in the temp dir (no log, no LOG.tmp.<pid>). */
static void assert_no_output(const char *prefix)
{
    DIR *d = opendir(mmm_test_tmp_dir());
    assert_non_null(d);
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strncmp(e->d_name, prefix, strlen(prefix)) == 0)
            fail_msg("%s was left behind", e->d_name);
    closedir(d);
}

/* Every frame of a file through the shim: count, times (us), packet positions. */
typedef struct scan {
    uint64_t n;
    int64_t t_us[64];
    int64_t pos[64];
    int32_t size[64];
    double mad[64];
    mmm_status_t end;
    mmm_av_info_t info;
    mmm_av_counts_t counts;
} scan_t;

static void scan_file(const char *path, scan_t *s)
{
    memset(s, 0, sizeof *s);
    mmm_av_reader_t *r = NULL;
    assert_int_equal(mmm_av_open(path, 1, NULL, NULL, &r, &s->info), MMM_OK);
    assert_int_equal(mmm_av_set_output(r, W, H, MMM_AV_PIX_RGB), MMM_OK);
    static uint8_t px[W * H * 3];
    mmm_img_u8_mut_t dst = {W, H, W * 3, 3, px};
    for (;;) {
        mmm_av_frame_t f;
        mmm_status_t st = mmm_av_next(r, &f);
        if (st != MMM_OK) {
            s->end = st;
            break;
        }
        assert_true(s->n < 64);
        assert_int_equal(f.index, s->n);
        assert_int_equal(mmm_av_convert(r, &dst), MMM_OK);
        s->t_us[s->n] = f.t_us;
        s->pos[s->n] = f.pkt_pos;
        s->size[s->n] = f.pkt_size;
        s->mad[s->n] = pattern_mad(px, W, H, W * 3, 0, (uint32_t)s->n);
        s->n++;
    }
    s->counts = *mmm_av_counts(r);
    mmm_av_close(r);
}

static void setup_quiet(void)
{
    mmm_av_backend_verbosity(0);
}

/* ---- shim ------------------------------------------------------------------------------------ */

static void test_video_av_ffv1_mkv_is_lossless_and_counted(void **state)
{
    (void)state;
    setup_quiet();
    char p[4096];
    clip_t c = {"matroska", "ffv1", 12, 25, 25, NULL, 0, 0, 0, 1, NULL};
    make_clip(tmp_path(p, sizeof p, "ffv1.mkv"), &c);
    scan_t s;
    scan_file(p, &s);
    assert_int_equal(s.end, MMM_E_EOF);
    assert_int_equal(s.n, 12);
    assert_int_equal(s.counts.packets, 12);
    assert_int_equal(s.info.width_px, W);
    assert_int_equal(s.info.height_px, H);
    assert_string_equal(s.info.codec, "ffv1");
    for (uint32_t i = 0; i < 12; i++) {
        assert_true(s.t_us[i] == (int64_t)i * 40000); /* 25 fps */
        /* lossless RGB: only the rounding of the pattern's own x/y model */
        if (!(s.mad[i] < 0.01))
            fail_msg("frame %u differs from its pattern by %.3f on average", i, s.mad[i]);
    }
}

static void test_video_av_rejects_non_media_and_bad_args(void **state)
{
    (void)state;
    setup_quiet();
    char p[4096];
    FILE *f = fopen(tmp_path(p, sizeof p, "notvideo.mp4"), "wb");
    assert_non_null(f);
    fputs("this is not a video file at all\n", f);
    fclose(f);
    mmm_av_reader_t *r = NULL;
    mmm_av_info_t info;
    mmm_status_t st = mmm_av_open(p, 1, NULL, NULL, &r, &info);
    assert_true(st == MMM_E_IO || st == MMM_E_DECODE);
    assert_null(r);
    assert_int_equal(mmm_av_open(tmp_path(p, sizeof p, "missing.mkv"), 1, NULL, NULL, &r, &info),
                     MMM_E_IO);
    assert_int_equal(mmm_av_open(NULL, 1, NULL, NULL, &r, &info), MMM_E_INVAL);
    /* a valid file: output size 0 and next before open are rejected */
    clip_t c = {"matroska", "ffv1", 2, 25, 25, NULL, 0, 0, 0, 1, NULL};
    make_clip(tmp_path(p, sizeof p, "tiny.mkv"), &c);
    assert_int_equal(mmm_av_open(p, 1, NULL, NULL, &r, &info), MMM_OK);
    assert_int_equal(mmm_av_set_output(r, 0, 10, MMM_AV_PIX_RGB), MMM_E_INVAL);
    static uint8_t px[W * H * 3];
    mmm_img_u8_mut_t dst = {W, H, W * 3, 3, px};
    assert_int_equal(mmm_av_convert(r, &dst), MMM_E_INVAL); /* no frame yet, no output */
    mmm_av_close(r);
}

/* ---- importer ------------------------------------------------------------------------------ */

/* MP4 (MPEG-4 part 2) with an AAC track and a "gpmd" data track interleaved: every video
 * frame arrives, in order, at its container time, with its pixels. */
static void test_video_import_mp4_with_audio_and_data_tracks(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], args[12288];
    clip_t c = {"mov", "mpeg4", 30, 30, 30, NULL, 1, 1, 0, 0, "2021-06-01T12:00:00Z"};
    make_clip(tmp_path(v, sizeof v, "gopro_like.mov"), &c);
    scan_t s;
    scan_file(v, &s);
    assert_int_equal(s.info.streams, 3);
    assert_int_equal(s.info.other_audio, 1);
    assert_int_equal(s.info.other_data, 1);
    assert_int_equal(s.info.frames_header, 30);
    assert_int_equal(s.n, 30);
    snprintf(args, sizeof args, "'%s' -q -o '%s'", v, tmp_path(lg, sizeof lg, "mp4.lcmlog"));
    assert_int_equal(run_import("mp4", args), 0);
    char *out = captured("mp4", "out");
    assert_contains(out, "\"frames_container\":30,");
    assert_contains(out, "\"frames_decoded\":30,");
    assert_contains(out, "\"streams\":3,");
    free(out);
    vlog_t l;
    vlog_load(lg, &l);
    assert_int_equal(l.ncam, 30);
    assert_int_equal(l.npose, 30);
    for (size_t i = 0; i < 30; i++) {
        const mmm_camview_t *cv = &l.cam[i].v;
        int64_t want = EPOCH + (int64_t)((i * 1000000 + 15) / 30);
        if (llabs(cv->utime - want) > 1)
            fail_msg("frame %zu: utime %lld, want %lld", i, (long long)cv->utime,
                     (long long)want);
        assert_int_equal(cv->pixelformat, MMM_PIXFMT_RGB);
        assert_int_equal(cv->width, W);
        assert_int_equal(cv->height, H);
        assert_int_equal(cv->row_stride, W * 3);
        double mad = pattern_mad(cv->data, W, H, W * 3, 0, (uint32_t)i);
        if (!(mad < 4.0))
            fail_msg("frame %zu differs from its pattern by %.2f on average", i, mad);
        /* POSE before CAMERA, same utime, along x at 1 m */
        assert_true(l.pose_ts[i] == cv->utime);
        MMM_ASSERT_NEAR(l.pose[i].s_m, (double)i, 1e-12);
        MMM_ASSERT_NEAR(l.pose[i].x_m, (double)i, 1e-12);
        assert_int_equal(l.pose[i].seq, (int64_t)i);
    }
    vlog_free(&l);
    /* --start-utime creation: the file's creation_time (2021-06-01T12:00:00Z) is frame 0 */
    snprintf(args, sizeof args, "'%s' --start-utime creation --end-s 0.1 -q -o '%s'", v, lg);
    assert_int_equal(run_import("mp4c", args), 0);
    vlog_load(lg, &l);
    assert_int_equal(l.ncam, 3); /* 0, 1/30, 2/30 s */
    assert_true(l.cam[0].v.utime == 1622548800000000LL);
    vlog_free(&l);
    out = captured("mp4c", "out");
    assert_contains(out, "\"packets\":30,"); /* the rest counted, not decoded */
    free(out);
}

/* A cut MP4 (index at the front): cut where video packet 15 starts, the demuxer runs out of
 * data early; the importer compares with the sample table (30) and fails, naming frame and
 * time. Cut inside packet 15, the decoder rejects the partial packet: an error too. */
static void test_video_import_cut_mp4_is_an_error_not_a_short_log(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], args[12288];
    clip_t c = {"mp4", "mpeg4", 30, 30, 30, NULL, 1, 0, 1, 0, NULL};
    make_clip(tmp_path(v, sizeof v, "cut.mp4"), &c);
    scan_t s;
    scan_file(v, &s);
    assert_int_equal(s.n, 30);
    int64_t p15 = s.pos[15], mid15 = s.pos[15] + s.size[15] / 2;
    assert_true(p15 > 0 && s.size[15] > 8);
    assert_int_equal(truncate(v, (off_t)p15), 0);
    scan_file(v, &s);
    assert_int_equal(s.info.frames_header, 30);
    assert_int_equal(s.n, 15);
    snprintf(args, sizeof args, "'%s' -o '%s'", v, tmp_path(lg, sizeof lg, "cut.lcmlog"));
    assert_int_equal(run_import("cut", args), 1);
    char *err = captured("cut", "err");
    assert_contains(err, "stopped at frame 15 (t = 0.4");
    assert_contains(err, "lists 30 frames");
    assert_contains(err, "decoded 15 frames");
    assert_contains(err, "the container states 30");
    free(err);
    assert_no_output("cut.lcmlog");
    /* again, cut inside packet 15 */
    make_clip(v, &c);
    assert_int_equal(truncate(v, (off_t)mid15), 0);
    assert_int_equal(run_import("cut2", args), 1);
    err = captured("cut2", "err");
    assert_contains(err, "stopped at frame 15 (t = 0.500 s");
    assert_contains(err, "the container states 30");
    free(err);
    assert_no_output("cut.lcmlog");
}

/* A cut MKV (no frame count stated): caught by the container's duration instead. */
static void test_video_import_cut_mkv_caught_by_duration(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], args[12288];
    clip_t c = {"matroska", "ffv1", 30, 10, 10, NULL, 0, 0, 0, 1, NULL};
    make_clip(tmp_path(v, sizeof v, "cut.mkv"), &c);
    scan_t s;
    scan_file(v, &s);
    assert_int_equal(s.n, 30);
    assert_int_equal(s.info.frames_header, 0);
    MMM_ASSERT_NEAR(s.info.duration_us, 3000000, 100000);
    assert_int_equal(truncate(v, (off_t)s.pos[10]), 0);
    snprintf(args, sizeof args, "'%s' -o '%s'", v, tmp_path(lg, sizeof lg, "cutmkv.lcmlog"));
    assert_int_equal(run_import("cutmkv", args), 1);
    char *err = captured("cutmkv", "err");
    assert_contains(err, "stopped at frame 10 (t = 0.900 s), but the container's duration is 3.0");
    assert_contains(err, "about 30 frames expected");
    free(err);
    assert_no_output("cutmkv.lcmlog");
}

/* An MKV (FFV1 with slice CRCs) whose packet 7 is overwritten: the importer stops with an
 * error naming frame 7 and its time; no log. */
static void test_video_import_corrupt_packet_is_an_error(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], args[12288];
    clip_t c = {"matroska", "ffv1", 12, 25, 25, NULL, 0, 0, 0, 1, NULL};
    make_clip(tmp_path(v, sizeof v, "corrupt.mkv"), &c);
    scan_t s;
    scan_file(v, &s);
    assert_int_equal(s.n, 12);
    assert_true(s.pos[7] > 0 && s.size[7] > 64);
    FILE *f = fopen(v, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, (long)(s.pos[7] + s.size[7] / 2), SEEK_SET), 0);
    for (int i = 0; i < 32; i++)
        fputc(0x5a ^ i, f);
    assert_int_equal(fclose(f), 0);
    snprintf(args, sizeof args, "'%s' -o '%s'", v, tmp_path(lg, sizeof lg, "corrupt.lcmlog"));
    assert_int_equal(run_import("corrupt", args), 1);
    char *err = captured("corrupt", "err");
    assert_contains(err, "stopped at frame 7 (t = 0.280 s");
    free(err);
    assert_no_output("corrupt.lcmlog");
}

/* Variable frame rate (MKV, ms time base, irregular gaps): CAMERA utimes are the container
 * times exactly, not a made-up rate. */
static void test_video_import_variable_frame_rate_keeps_container_times(void **state)
{
    (void)state;
    setup_quiet();
    static const int64_t pts_ms[10] = {0, 33, 50, 120, 121, 300, 333, 334, 700, 1000};
    char v[4096], lg[4096], args[12288];
    clip_t c = {"matroska", "mpeg4", 10, 1000, 30, pts_ms, 0, 0, 0, 0, NULL};
    make_clip(tmp_path(v, sizeof v, "vfr.mkv"), &c);
    snprintf(args, sizeof args, "'%s' --start-utime 5000000 -q -o '%s'", v,
             tmp_path(lg, sizeof lg, "vfr.lcmlog"));
    assert_int_equal(run_import("vfr", args), 0);
    vlog_t l;
    vlog_load(lg, &l);
    assert_int_equal(l.ncam, 10);
    for (size_t i = 0; i < 10; i++) {
        if (l.cam[i].v.utime != 5000000 + pts_ms[i] * 1000)
            fail_msg("frame %zu: utime %lld, want %lld", i, (long long)l.cam[i].v.utime,
                     (long long)(5000000 + pts_ms[i] * 1000));
        double mad = pattern_mad(l.cam[i].v.data, W, H, W * 3, 0, (uint32_t)i);
        if (!(mad < 4.0))
            fail_msg("frame %zu differs from its pattern by %.2f on average", i, mad);
    }
    vlog_free(&l);
    char *out = captured("vfr", "out");
    assert_contains(out, "\"frames_decoded\":10,");
    assert_contains(out, "\"last_frame_s\":1.000000,");
    free(out);
}

/* MJPEG AVI, 30 frames at 10 fps: window [1 s, 2.5 s), every 2nd frame, 32 px wide, JPEG
 * q 90: frames 10, 12, ..., 24; the rest of the file is still counted. */
static void test_video_import_window_every_maxwidth_jpeg(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], args[12288];
    clip_t c = {"avi", "mjpeg", 30, 10, 10, NULL, 0, 0, 0, 0, NULL};
    make_clip(tmp_path(v, sizeof v, "mjpeg.avi"), &c);
    snprintf(args, sizeof args,
             "'%s' --start-s 1 --end-s 2.5 --every 2 --max-width 32 --jpeg 90 --spacing-m 0.5 "
             "-q -o '%s'", v, tmp_path(lg, sizeof lg, "win.lcmlog"));
    assert_int_equal(run_import("win", args), 0);
    char *out = captured("win", "out");
    assert_contains(out, "\"frames\":8,");
    assert_contains(out, "\"packets\":30,");
    assert_contains(out, "\"frames_container\":30,");
    assert_contains(out, "\"out_width\":32,\"out_height\":24,");
    free(out);
    vlog_t l;
    vlog_load(lg, &l);
    assert_int_equal(l.ncam, 8);
    static uint8_t bgr[32 * 24 * 3];
    for (size_t k = 0; k < 8; k++) {
        const mmm_camview_t *cv = &l.cam[k].v;
        uint32_t i = (uint32_t)(10 + 2 * k);
        assert_int_equal(cv->pixelformat, MMM_PIXFMT_MJPEG);
        assert_int_equal(cv->width, 32);
        assert_int_equal(cv->height, 24);
        assert_true(cv->utime == EPOCH + (int64_t)i * 100000);
        MMM_ASSERT_NEAR(l.pose[k].s_m, 0.5 * (double)k, 1e-12);
        mmm_img_u8_mut_t d = {0, 0, 32 * 3, 3, bgr};
        assert_int_equal(mmm_cv_decode(cv->data, (size_t)cv->size, &d, sizeof bgr), MMM_OK);
        assert_int_equal(d.width, 32);
        double mad = pattern_mad(bgr, 32, 24, 32 * 3, 1, i);
        if (!(mad < 6.0))
            fail_msg("frame %u differs from its pattern by %.2f on average", i, mad);
    }
    vlog_free(&l);
}

/* Poses from a CSV on the frames' clock, interpolated; a frame outside its span fails. */
static void test_video_import_poses_csv_interpolated(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], csv[4096], args[12288];
    clip_t c = {"matroska", "ffv1", 5, 10, 10, NULL, 0, 0, 0, 1, NULL};
    make_clip(tmp_path(v, sizeof v, "poses.mkv"), &c);
    /* frames at 0, 0.1, ..., 0.4 s from utime 1e6; rows every 0.2 s moving 2 m along y */
    FILE *f = fopen(tmp_path(csv, sizeof csv, "poses.csv"), "w");
    assert_non_null(f);
    fputs("utime,x,y,yaw\n1000000,5,0,0\n1200000,5,2,0.2\n1400000,5,4,0.4\n", f);
    fclose(f);
    snprintf(args, sizeof args, "'%s' --poses '%s' --start-utime 1000000 -q -o '%s'", v, csv,
             tmp_path(lg, sizeof lg, "poses.lcmlog"));
    assert_int_equal(run_import("poses", args), 0);
    vlog_t l;
    vlog_load(lg, &l);
    assert_int_equal(l.npose, 5);
    for (size_t i = 0; i < 5; i++) {
        assert_true(l.pose[i].utime == 1000000 + (int64_t)i * 100000);
        MMM_ASSERT_NEAR(l.pose[i].x_m, 5.0, 1e-9);
        MMM_ASSERT_NEAR(l.pose[i].y_m, (double)i, 1e-9);
        MMM_ASSERT_NEAR(l.pose[i].s_m, (double)i, 1e-9);
        MMM_ASSERT_NEAR(l.pose[i].yaw_rad, 0.1 * (double)i, 1e-9);
    }
    vlog_free(&l);
    /* start 0.25 s later: frame 2 (utime 1.45e6) is past the last row */
    snprintf(args, sizeof args, "'%s' --poses '%s' --start-utime 1250000 -o '%s'", v, csv,
             tmp_path(lg, sizeof lg, "poses2.lcmlog"));
    assert_int_equal(run_import("poses2", args), 1);
    char *err = captured("poses2", "err");
    assert_contains(err, "frame 2 (t = 0.200 s, utime 1450000) lies outside");
    assert_contains(err, "rows from utime 1000000");
    free(err);
    assert_no_output("poses2.lcmlog");
}

/* Gray output, and the command line's usage errors. */
static void test_video_import_gray_and_usage_errors(void **state)
{
    (void)state;
    setup_quiet();
    char v[4096], lg[4096], args[12288];
    clip_t c = {"matroska", "ffv1", 3, 10, 10, NULL, 0, 0, 0, 1, NULL};
    make_clip(tmp_path(v, sizeof v, "gray.mkv"), &c);
    snprintf(args, sizeof args, "'%s' --gray -q -o '%s'", v,
             tmp_path(lg, sizeof lg, "gray.lcmlog"));
    assert_int_equal(run_import("gray", args), 0);
    vlog_t l;
    vlog_load(lg, &l);
    assert_int_equal(l.ncam, 3);
    const mmm_camview_t *cv = &l.cam[1].v;
    assert_int_equal(cv->pixelformat, MMM_PIXFMT_GRAY);
    assert_int_equal(cv->row_stride, W);
    /* BT.601 luma of the pattern at (10, 20), frame 1 */
    double want = 0.299 * (30 + 30) + 0.587 * (30 + 80) + 0.114 * pat_b(1);
    MMM_ASSERT_NEAR(cv->data[20 * W + 10], want, 3.0);
    vlog_free(&l);

    tmp_path(lg, sizeof lg, "usage.lcmlog");
    snprintf(args, sizeof args, "'%s' --every 0 -o '%s'", v, lg);
    assert_int_equal(run_import("u1", args), 2);
    snprintf(args, sizeof args, "-o '%s'", lg);
    assert_int_equal(run_import("u2", args), 2);
    char *err = captured("u2", "err");
    assert_contains(err, "missing FILE");
    free(err);
    snprintf(args, sizeof args, "'%s' --jpeg 101 -o '%s'", v, lg);
    assert_int_equal(run_import("u3", args), 2);
    snprintf(args, sizeof args, "'%s' --start-s 2 --end-s 1 -o '%s'", v, lg);
    assert_int_equal(run_import("u4", args), 2);
    snprintf(args, sizeof args, "'%s' --verify -o '%s'", v, lg); /* a folder option */
    assert_int_equal(run_import("u5", args), 2);
    snprintf(args, sizeof args, "'%s' --start-utime creation -o '%s'", v, lg);
    assert_int_equal(run_import("u8", args), 1);
    err = captured("u8", "err");
    assert_contains(err, "no creation_time in the file");
    free(err);
    /* a window past the end: no frames is an error, not an empty log */
    snprintf(args, sizeof args, "'%s' --start-s 10 -o '%s/empty.lcmlog'", v, mmm_test_tmp_dir());
    assert_int_equal(run_import("u6", args), 1);
    err = captured("u6", "err");
    assert_contains(err, "no frame in the window");
    free(err);
    assert_no_output("empty.lcmlog");
    /* not a video */
    char p[4096];
    FILE *f = fopen(tmp_path(p, sizeof p, "text.avi"), "w");
    assert_non_null(f);
    fputs("hello\n", f);
    fclose(f);
    snprintf(args, sizeof args, "'%s' -o '%s'", p, lg);
    assert_int_equal(run_import("u7", args), 1);
    err = captured("u7", "err");
    assert_contains(err, "text.avi");
    free(err);
    assert_false(file_exists(lg));
}

/* A real clip, when present (MMM_DATA_DIR or ../shared/data, or Debian's visp-images-data):
 * ViSP's cube.mpeg, an MPEG-1 elementary stream with no frame count. */
static void test_video_import_real_clip_when_present(void **state)
{
    (void)state;
    setup_quiet();
    const char *clip = "/usr/share/visp-images-data/ViSP-images/video/cube.mpeg";
    if (!file_exists(clip)) {
        printf("skip: %s absent (Debian package visp-images-data)\n", clip);
        skip();
    }
    char lg[4096], args[12288];
    snprintf(args, sizeof args, "'%s' --jpeg 90 -o '%s'", clip,
             tmp_path(lg, sizeof lg, "cube.lcmlog"));
    assert_int_equal(run_import("cube", args), 0);
    char *out = captured("cube", "out");
    char *err = captured("cube", "err");
    printf("%s%s", err, out);
    assert_contains(out, "\"frames_decoded\":79,");
    assert_contains(out, "\"frames\":79,");
    assert_contains(out, "\"ts_guessed\":1,"); /* its last frame has no timestamp */
    assert_contains(err, "decoded 79 frames, 79 video packets");
    free(out);
    free(err);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_video_av_ffv1_mkv_is_lossless_and_counted),
        cmocka_unit_test(test_video_av_rejects_non_media_and_bad_args),
        cmocka_unit_test(test_video_import_mp4_with_audio_and_data_tracks),
        cmocka_unit_test(test_video_import_cut_mp4_is_an_error_not_a_short_log),
        cmocka_unit_test(test_video_import_cut_mkv_caught_by_duration),
        cmocka_unit_test(test_video_import_corrupt_packet_is_an_error),
        cmocka_unit_test(test_video_import_variable_frame_rate_keeps_container_times),
        cmocka_unit_test(test_video_import_window_every_maxwidth_jpeg),
        cmocka_unit_test(test_video_import_poses_csv_interpolated),
        cmocka_unit_test(test_video_import_gray_and_usage_errors),
        cmocka_unit_test(test_video_import_real_clip_when_present),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
