/* test_import: mmm-import (folder and NCLT) run as the real built binary; the log is read back
 * with lcm's eventlog reader. Internals (CSV reader, interpolation) via mmm_import_internal.h. */
#define _DEFAULT_SOURCE /* wait4 for the memory test */
#include "mmm_test.h"

#include <dirent.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <lcm/eventlog.h>

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_img.h"
#include "mmm_import_internal.h"
#include "mmm_msg_pose_t.h"

/* Paths are built in fixed 4 kB buffers; the temp dir is short, so truncation cannot
 * happen here, but GCC cannot prove it. */
#pragma GCC diagnostic ignored "-Wformat-truncation"

#define EPOCH MMM_IMPORT_EPOCH_UTIME
#define PI 3.14159265358979323846

/* ---- helpers --------------------------------------------------------------------------- */

typedef struct ev {
    char channel[64];
    int64_t ts;
    int32_t len;
    uint8_t *data;
} ev_t;

typedef struct evlog {
    ev_t *v;
    size_t n;
} evlog_t;

static void evlog_free(evlog_t *l)
{
    for (size_t i = 0; i < l->n; i++)
        free(l->v[i].data);
    free(l->v);
    l->v = NULL;
    l->n = 0;
}

/* Read every event of an LCM log (test code: heap is fine). */
static int evlog_load(const char *path, evlog_t *out)
{
    out->v = NULL;
    out->n = 0;
    lcm_eventlog_t *lg = lcm_eventlog_create(path, "r");
    if (!lg)
        return -1;
    size_t cap = 0;
    lcm_eventlog_event_t *e;
    while ((e = lcm_eventlog_read_next_event(lg)) != NULL) {
        if (out->n == cap) {
            cap = cap ? cap * 2 : 64;
            out->v = realloc(out->v, cap * sizeof *out->v);
            assert_non_null(out->v);
        }
        ev_t *d = &out->v[out->n++];
        snprintf(d->channel, sizeof d->channel, "%.*s", e->channellen, e->channel);
        d->ts = e->timestamp;
        d->len = e->datalen;
        d->data = malloc((size_t)e->datalen + 1);
        assert_non_null(d->data);
        memcpy(d->data, e->data, (size_t)e->datalen);
        lcm_eventlog_free_event(e);
    }
    lcm_eventlog_destroy(lg);
    return 0;
}

static uint8_t *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *p = malloc((size_t)n + 1);
    assert_non_null(p);
    size_t got = fread(p, 1, (size_t)n, f);
    fclose(f);
    assert_int_equal(got, (size_t)n);
    p[n] = 0;
    *len = (size_t)n;
    return p;
}

static void write_all(const char *path, const void *buf, size_t len)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(buf, 1, len, f), len);
    assert_int_equal(fclose(f), 0);
}

static void write_text(const char *path, const char *text)
{
    write_all(path, text, strlen(text));
}

static char *path_of(char *buf, size_t n, const char *dir, const char *name)
{
    snprintf(buf, n, "%s/%s", dir, name);
    return buf;
}

static void make_dir(const char *fmt, const char *a)
{
    assert_int_equal(mmm_test_sh("mkdir -p '%s%s'", fmt, a), 0);
}

/* Deterministic BGR/gray test pattern. */
static void pattern(uint8_t *px, uint32_t w, uint32_t h, uint32_t ch, uint32_t seed)
{
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++)
            for (uint32_t c = 0; c < ch; c++)
                px[(y * w + x) * ch + c] = (uint8_t)(x * 7 + y * 13 + c * 71 + seed * 29);
}

/* Run mmm-import with args; stdout/stderr captured to <tmp>/<tag>.out/.err. Returns exit. */
static int run_import(const char *tag, const char *args)
{
    const char *t = mmm_test_tmp_dir();
    return mmm_test_sh("'%s/mmm-import' %s >'%s/%s.out' 2>'%s/%s.err'", mmm_test_bin_dir(), args,
                       t, tag, t, tag);
}

static char *captured(const char *tag, const char *ext)
{
    char p[4096];
    snprintf(p, sizeof p, "%s/%s.%s", mmm_test_tmp_dir(), tag, ext);
    size_t n;
    char *s = (char *)read_all(p, &n);
    assert_non_null(s);
    return s;
}

static void assert_contains(const char *hay, const char *needle)
{
    if (!strstr(hay, needle))
        fail_msg("expected \"%s\" in:\n%s", needle, hay);
}

/* No file in dir whose name starts with prefix (the log and its LOG.tmp.<pid>). */
static void assert_no_output(const char *dir, const char *prefix)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strncmp(e->d_name, prefix, strlen(prefix)) == 0)
            fail_msg("%s/%s was left behind", dir, e->d_name);
    closedir(d);
}

static void get_pose(const ev_t *e, mmm_msg_pose_t *p)
{
    assert_int_equal(mmm_msg_pose_t_decode(e->data, 0, e->len, p), e->len);
}

static void get_cam(const ev_t *e, mmm_camview_t *v)
{
    assert_int_equal(mmm_camview_parse(e->data, (size_t)e->len, v), MMM_OK);
    assert_true(v->utime == e->ts); /* event time = message utime */
}

/* ---- folder -------------------------------------------------------------------------------- */

static void test_import_folder_mixed_formats_and_sizes(void **state)
{
    (void)state;
    char dir[4096], p[4096], args[8192], logp[4096];
    snprintf(dir, sizeof dir, "%s/mixed", mmm_test_tmp_dir());
    make_dir(dir, "");
    /* a.png 48x32 BGR, b.jpg 64x40 BGR, c.pgm 30x20 gray, d.ppm 20x10 BGR, notes.txt */
    static uint8_t pa[48 * 32 * 3], pb[64 * 40 * 3], pc[30 * 20], pd[20 * 10 * 3];
    pattern(pa, 48, 32, 3, 1);
    pattern(pb, 64, 40, 3, 2);
    pattern(pc, 30, 20, 1, 3);
    pattern(pd, 20, 10, 3, 4);
    mmm_img_u8_t va = {48, 32, 48 * 3, 3, pa}, vb = {64, 40, 64 * 3, 3, pb};
    mmm_img_u8_t vc = {30, 20, 30, 1, pc}, vd = {20, 10, 20 * 3, 3, pd};
    assert_int_equal(mmm_cv_imwrite(path_of(p, sizeof p, dir, "a.png"), &va), MMM_OK);
    assert_int_equal(mmm_cv_imwrite(path_of(p, sizeof p, dir, "b.jpg"), &vb), MMM_OK);
    assert_int_equal(mmm_cv_imwrite(path_of(p, sizeof p, dir, "c.pgm"), &vc), MMM_OK);
    assert_int_equal(mmm_cv_imwrite(path_of(p, sizeof p, dir, "d.ppm"), &vd), MMM_OK);
    write_text(path_of(p, sizeof p, dir, "notes.txt"), "not an image\n");
    snprintf(logp, sizeof logp, "%s/mixed.lcmlog", mmm_test_tmp_dir());
    snprintf(args, sizeof args, "folder --images '%s' --fps 20 --spacing-m 2.5 -q -o '%s'", dir,
             logp);
    assert_int_equal(run_import("mixed", args), 0);
    char *js = captured("mixed", "out");
    assert_contains(js, "\"frames\":4");
    assert_contains(js, "\"spacing_m\":2.5");
    assert_contains(js, "\"ignored_files\":1");
    free(js);

    evlog_t lg;
    assert_int_equal(evlog_load(logp, &lg), 0);
    assert_int_equal(lg.n, 8); /* per frame: POSE then CAMERA */
    const char *names[4] = {"a.png", "b.jpg", "c.pgm", "d.ppm"};
    for (int i = 0; i < 4; i++) {
        const ev_t *pe = &lg.v[2 * i], *ce = &lg.v[2 * i + 1];
        assert_string_equal(pe->channel, "POSE");
        assert_string_equal(ce->channel, "CAMERA");
        int64_t ut = EPOCH + (int64_t)i * 50000; /* 20 fps */
        mmm_msg_pose_t po;
        get_pose(pe, &po);
        assert_true(po.utime == ut && pe->ts == ut);
        assert_int_equal(po.seq, i);
        MMM_ASSERT_NEAR(po.s_m, 2.5 * i, 1e-12);
        MMM_ASSERT_NEAR(po.x_m, 2.5 * i, 1e-12);
        MMM_ASSERT_NEAR(po.y_m, 0.0, 0.0);
        MMM_ASSERT_NEAR(po.yaw_rad, 0.0, 0.0);
        mmm_camview_t cv;
        get_cam(ce, &cv);
        assert_true(cv.utime == ut);
        size_t flen;
        uint8_t *file = read_all(path_of(p, sizeof p, dir, names[i]), &flen);
        assert_non_null(file);
        if (i == 0 || i == 1) { /* passed through byte for byte */
            assert_int_equal(cv.pixelformat, i == 0 ? MMM_PIXFMT_PNG : MMM_PIXFMT_MJPEG);
            assert_int_equal(cv.width, i == 0 ? 48 : 64);
            assert_int_equal(cv.height, i == 0 ? 32 : 40);
            assert_int_equal(cv.row_stride, 0);
            assert_int_equal(cv.size, (int32_t)flen);
            assert_memory_equal(cv.data, file, flen);
        } else if (i == 2) { /* gray source -> GRAY raw, exact */
            assert_int_equal(cv.pixelformat, MMM_PIXFMT_GRAY);
            assert_int_equal(cv.width, 30);
            assert_int_equal(cv.height, 20);
            assert_int_equal(cv.row_stride, 30);
            assert_int_equal(cv.size, 600);
            assert_memory_equal(cv.data, pc, sizeof pc);
        } else { /* colour source -> RGB raw, exact */
            assert_int_equal(cv.pixelformat, MMM_PIXFMT_RGB);
            assert_int_equal(cv.width, 20);
            assert_int_equal(cv.height, 10);
            assert_int_equal(cv.row_stride, 60);
            assert_int_equal(cv.size, 600);
            for (int k = 0; k < 200; k++) {
                assert_int_equal(cv.data[3 * k + 0], pd[3 * k + 2]);
                assert_int_equal(cv.data[3 * k + 1], pd[3 * k + 1]);
                assert_int_equal(cv.data[3 * k + 2], pd[3 * k + 0]);
            }
        }
        free(file);
    }
    evlog_free(&lg);
}

static void test_import_folder_poses_from_csv(void **state)
{
    (void)state;
    char dir[4096], p[4096], args[8192], logp[4096], csv[4096];
    snprintf(dir, sizeof dir, "%s/csvdir", mmm_test_tmp_dir());
    make_dir(dir, "");
    static uint8_t px[16 * 12 * 3];
    for (int i = 0; i < 3; i++) {
        pattern(px, 16, 12, 3, (uint32_t)i);
        mmm_img_u8_t v = {16, 12, 48, 3, px};
        char nm[32];
        snprintf(nm, sizeof nm, "f%d.png", i);
        assert_int_equal(mmm_cv_imwrite(path_of(p, sizeof p, dir, nm), &v), MMM_OK);
    }
    snprintf(csv, sizeof csv, "%s/poses.csv", mmm_test_tmp_dir());
    /* header, then a 3-4-5 leg and a 6 m leg: s = 0, 5, 11 */
    write_text(csv, "utime,x,y,yaw\n1000,0,0,0.5\n\n2000, 3, 4, -3.0\n3500,3,10,3.1\n");
    snprintf(logp, sizeof logp, "%s/csv.lcmlog", mmm_test_tmp_dir());
    snprintf(args, sizeof args, "folder --images '%s' --poses '%s' -o '%s'", dir, csv, logp);
    assert_int_equal(run_import("csv", args), 0);
    evlog_t lg;
    assert_int_equal(evlog_load(logp, &lg), 0);
    assert_int_equal(lg.n, 6);
    const int64_t ut[3] = {1000, 2000, 3500};
    const double s[3] = {0, 5, 11}, x[3] = {0, 3, 3}, y[3] = {0, 4, 10}, yaw[3] = {0.5, -3, 3.1};
    for (int i = 0; i < 3; i++) {
        mmm_msg_pose_t po;
        get_pose(&lg.v[2 * i], &po);
        assert_true(po.utime == ut[i]);
        MMM_ASSERT_NEAR(po.s_m, s[i], 1e-12);
        MMM_ASSERT_NEAR(po.x_m, x[i], 1e-12);
        MMM_ASSERT_NEAR(po.y_m, y[i], 1e-12);
        MMM_ASSERT_NEAR(po.yaw_rad, yaw[i], 1e-12);
        mmm_camview_t cv;
        get_cam(&lg.v[2 * i + 1], &cv);
        assert_true(cv.utime == ut[i]);
    }
    evlog_free(&lg);
}

static void test_import_folder_gardens_point_day_left(void **state)
{
    (void)state;
    const char *data = mmm_test_data_dir();
    char dir[4096], args[8192], logp[4096], p[4096];
    struct stat sb;
    if (data)
        snprintf(dir, sizeof dir, "%s/gardens_point/day_left", data);
    if (!data || stat(dir, &sb) != 0) {
        print_message("SKIP: gardens_point/day_left not found (set MMM_DATA_DIR or provide "
                      "../shared/data)\n");
        skip();
    }
    snprintf(logp, sizeof logp, "%s/day_left.lcmlog", mmm_test_tmp_dir());
    snprintf(args, sizeof args, "folder --images '%s' --spacing-m 1 -q -o '%s'", dir, logp);
    assert_int_equal(run_import("gp", args), 0);
    evlog_t lg;
    assert_int_equal(evlog_load(logp, &lg), 0);
    size_t ncam = 0, npose = 0;
    for (size_t i = 0; i < lg.n; i++) {
        const ev_t *e = &lg.v[i];
        if (!strcmp(e->channel, "POSE")) {
            mmm_msg_pose_t po;
            get_pose(e, &po);
            assert_int_equal(po.seq, (int64_t)npose);
            MMM_ASSERT_NEAR(po.s_m, (double)npose, 1e-9);
            npose++;
            continue;
        }
        assert_string_equal(e->channel, "CAMERA");
        mmm_camview_t cv;
        get_cam(e, &cv);
        assert_int_equal(cv.pixelformat, MMM_PIXFMT_MJPEG);
        assert_int_equal(cv.width, 960);
        assert_int_equal(cv.height, 540);
        char nm[32];
        snprintf(nm, sizeof nm, "Image%03zu.jpg", ncam);
        size_t flen;
        uint8_t *file = read_all(path_of(p, sizeof p, dir, nm), &flen);
        assert_non_null(file);
        assert_int_equal(cv.size, (int32_t)flen);
        assert_memory_equal(cv.data, file, flen);
        free(file);
        ncam++;
    }
    assert_int_equal(ncam, 200);
    assert_int_equal(npose, 200);
    print_message("day_left: %zu CAMERA + %zu POSE events, JPEG bytes identical\n", ncam, npose);
    evlog_free(&lg);
    unlink(logp);
}

/* Peak RSS (kB) of one mmm-import run. */
static long run_rss_kb(const char *images, const char *logp)
{
    char bin[4096];
    snprintf(bin, sizeof bin, "%s/mmm-import", mmm_test_bin_dir());
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        if (!freopen("/dev/null", "w", stdout))
            _exit(126);
        /* under ASan, freed blocks sit in quarantine and would look like growth */
        char asan[1024];
        const char *prev = getenv("ASAN_OPTIONS");
        snprintf(asan, sizeof asan, "%s%squarantine_size_mb=0", prev ? prev : "",
                 prev && *prev ? ":" : "");
        setenv("ASAN_OPTIONS", asan, 1);
        execl(bin, bin, "folder", "--images", images, "-q", "-o", logp, (char *)NULL);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    assert_int_equal(wait4(pid, &status, 0, &ru), pid);
    assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    return ru.ru_maxrss;
}

static void test_import_folder_memory_does_not_grow_with_frames(void **state)
{
    (void)state;
    char small[4096], big[4096], src[4096], logp[4096];
    const char *t = mmm_test_tmp_dir();
    snprintf(small, sizeof small, "%s/mem10", t);
    snprintf(big, sizeof big, "%s/mem2000", t);
    make_dir(small, "");
    make_dir(big, "");
    static uint8_t px[160 * 120 * 3];
    pattern(px, 160, 120, 3, 9);
    mmm_img_u8_t v = {160, 120, 480, 3, px};
    snprintf(src, sizeof src, "%s/mem_src.jpg", t);
    assert_int_equal(mmm_cv_imwrite(src, &v), MMM_OK);
    /* the same JPEG under 10 and 2000 names (hard links: no disk cost) */
    for (int i = 0; i < 2000; i++) {
        char nm[4096 + 32];
        if (i < 10) {
            snprintf(nm, sizeof nm, "%s/f%04d.jpg", small, i);
            unlink(nm);
            assert_int_equal(link(src, nm), 0);
        }
        snprintf(nm, sizeof nm, "%s/f%04d.jpg", big, i);
        unlink(nm);
        assert_int_equal(link(src, nm), 0);
    }
    snprintf(logp, sizeof logp, "%s/mem.lcmlog", t);
    long rss10 = run_rss_kb(small, logp);
    long rss2000 = run_rss_kb(big, logp);
    evlog_t lg;
    assert_int_equal(evlog_load(logp, &lg), 0);
    assert_int_equal(lg.n, 4000);
    evlog_free(&lg);
    print_message("peak RSS: 10 frames %ld kB, 2000 frames %ld kB\n", rss10, rss2000);
    /* streaming: only the name list grows (about 100 bytes a name). Under ASan its allocator
     * maps size-class regions as they fill (2.6-3.1 MB more at 2000 frames measured), so the plain build holds the 2 MB bound and the
     * sanitized one a 4 MB bound; a leaked frame (57 kB here) breaks either at once. */
    const long slack_kb = MMM_TEST_ASAN ? 4096 : 2048;
    assert_true(rss2000 <= rss10 + slack_kb);
    unlink(logp);
    assert_int_equal(mmm_test_sh("rm -rf '%s' '%s'", small, big), 0);
}

/* ---- NCLT ---------------------------------------------------------------------------------- */

#define NCLT_T0 1326044400000000LL /* first odometry/GT row, us */
#define NCLT_DATE "2012-01-08"
enum { NW = 6, NH = 4 }; /* stored (rotated) TIFF size */

/* Odometry: 1 m/s north, heading 3.0 rad + 0.5 rad/s (crosses +-pi at 283.2 ms). GT: (2, 0.5) m/s, yaw
 * -0.2 + 0.1 rad/s. Both at 100 Hz for 1 s; GT row 50 is NaN (skipped, bridged). */
static double odo_x(double dt) { return 1.0 * dt; }
static double odo_yaw(double dt) { return 3.0 + 0.5 * dt; }
static double gt_x(double dt) { return 2.0 * dt; }
static double gt_y(double dt) { return 0.5 * dt; }
static double gt_yaw(double dt) { return -0.2 + 0.1 * dt; }

static void nclt_write_csvs(const char *root, int with_odo, int with_gt, const char *bad_line)
{
    char p[4096];
    snprintf(p, sizeof p, "%s/sensor_data/%s", root, NCLT_DATE);
    make_dir(p, "");
    if (with_odo) {
        snprintf(p, sizeof p, "%s/sensor_data/%s/odometry_mu_100hz.csv", root, NCLT_DATE);
        FILE *f = fopen(p, "w");
        assert_non_null(f);
        for (int k = 0; k <= 100; k++) {
            double dt = k * 0.01;
            if (bad_line && k == 30) {
                fprintf(f, "%s\n", bad_line);
                continue;
            }
            fprintf(f, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                    (long long)(NCLT_T0 + k * 10000), odo_x(dt), 0.0, 0.1, 0.01, -0.02,
                    mmm_import_wrap_rad(odo_yaw(dt)));
        }
        assert_int_equal(fclose(f), 0);
    }
    if (with_gt) {
        snprintf(p, sizeof p, "%s/groundtruth_%s.csv", root, NCLT_DATE);
        FILE *f = fopen(p, "w");
        assert_non_null(f);
        for (int k = 0; k <= 100; k++) {
            double dt = k * 0.01;
            if (k == 50)
                fprintf(f, "%lld,nan,nan,nan,nan,nan,nan\n", (long long)(NCLT_T0 + k * 10000));
            else
                fprintf(f, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                        (long long)(NCLT_T0 + k * 10000), gt_x(dt), gt_y(dt), -0.3, 0.0, 0.0,
                        gt_yaw(dt));
        }
        assert_int_equal(fclose(f), 0);
    }
}

/* images at t0 - 5 ms (too early), t0 + 123.456 ms, t0 + 283.7 ms (odometry rows on both
 * sides of the +-pi wrap), t0 + 505 ms (across the NaN GT row), t0 + 987.654 ms,
 * t0 + 1.2 s (too late) */
enum { NIMG = 6, NIN = 4 };
static const int64_t k_img_dt[NIMG] = {-5000, 123456, 283700, 505000, 987654, 1200000};

static void nclt_px(uint8_t *px, int i)
{
    pattern(px, NW, NH, 3, (uint32_t)(10 + i));
}

static void nclt_write_images(const char *root)
{
    char d[4096], p[4096];
    snprintf(d, sizeof d, "%s/images/%s/lb3/Cam5", root, NCLT_DATE);
    make_dir(d, "");
    for (int i = 0; i < NIMG; i++) {
        uint8_t px[NW * NH * 3];
        nclt_px(px, i);
        mmm_img_u8_t v = {NW, NH, NW * 3, 3, px};
        snprintf(p, sizeof p, "%s/%lld.tiff", d, (long long)(NCLT_T0 + k_img_dt[i]));
        assert_int_equal(mmm_cv_imwrite(p, &v), MMM_OK);
    }
    snprintf(p, sizeof p, "%s/images/%s/lb3/Cam4", root, NCLT_DATE); /* other cameras exist */
    make_dir(p, "");
}

static void test_import_nclt_interpolates_and_rotates(void **state)
{
    (void)state;
    char root[4096], args[8192], logp[4096];
    snprintf(root, sizeof root, "%s/nclt_ok", mmm_test_tmp_dir());
    nclt_write_csvs(root, 1, 1, NULL);
    nclt_write_images(root);
    snprintf(logp, sizeof logp, "%s/nclt.lcmlog", mmm_test_tmp_dir());
    snprintf(args, sizeof args, "nclt --session '%s' --cam 5 -o '%s'", root, logp);
    assert_int_equal(run_import("nclt", args), 0);
    char *js = captured("nclt", "out");
    assert_contains(js, "\"frames\":4");
    assert_contains(js, "\"out_of_range\":2");
    assert_contains(js, "\"rows_nonfinite\":1");
    free(js);
    evlog_t lg;
    assert_int_equal(evlog_load(logp, &lg), 0);
    assert_int_equal(lg.n, 3 * NIN); /* per frame: POSE, POSE_GT, CAMERA */
    double so0 = 0, sg0 = 0;
    for (int f = 0; f < NIN; f++) {
        int i = f + 1; /* the first and the last image are out of range */
        int64_t ut = NCLT_T0 + k_img_dt[i];
        double dt = (double)k_img_dt[i] * 1e-6;
        mmm_msg_pose_t po, pg;
        assert_string_equal(lg.v[3 * f].channel, "POSE");
        assert_string_equal(lg.v[3 * f + 1].channel, "POSE_GT");
        assert_string_equal(lg.v[3 * f + 2].channel, "CAMERA");
        get_pose(&lg.v[3 * f], &po);
        get_pose(&lg.v[3 * f + 1], &pg);
        assert_true(po.utime == ut && pg.utime == ut && lg.v[3 * f].ts == ut);
        assert_int_equal(po.seq, f);
        assert_int_equal(pg.seq, f);
        /* linear motion: interpolation is exact up to rounding */
        MMM_ASSERT_NEAR(po.x_m, odo_x(dt), 1e-9);
        MMM_ASSERT_NEAR(po.y_m, 0.0, 1e-12);
        MMM_ASSERT_NEAR(po.yaw_rad, mmm_import_wrap_rad(odo_yaw(dt)), 1e-9);
        MMM_ASSERT_NEAR(pg.x_m, gt_x(dt), 1e-9);
        MMM_ASSERT_NEAR(pg.y_m, gt_y(dt), 1e-9);
        MMM_ASSERT_NEAR(pg.yaw_rad, gt_yaw(dt), 1e-9);
        assert_true(po.yaw_rad > -PI && po.yaw_rad <= PI);
        /* s: cumulative planar distance, 0 at the first frame written */
        if (f == 0) {
            so0 = odo_x(dt);
            sg0 = hypot(gt_x(dt), gt_y(dt));
        }
        MMM_ASSERT_NEAR(po.s_m, odo_x(dt) - so0, 1e-9);
        MMM_ASSERT_NEAR(pg.s_m, hypot(gt_x(dt), gt_y(dt)) - sg0, 1e-9);
        /* CAMERA: stored W x H, sent rotated 90 degrees clockwise (H x W), RGB */
        mmm_camview_t cv;
        get_cam(&lg.v[3 * f + 2], &cv);
        assert_int_equal(cv.pixelformat, MMM_PIXFMT_RGB);
        assert_int_equal(cv.width, NH);
        assert_int_equal(cv.height, NW);
        assert_int_equal(cv.row_stride, NH * 3);
        uint8_t px[NW * NH * 3];
        nclt_px(px, i);
        for (int r = 0; r < NW; r++)
            for (int c = 0; c < NH; c++) {
                /* clockwise: dst(r, c) = src(row NH-1-c, col r) */
                const uint8_t *s = px + ((NH - 1 - c) * NW + r) * 3;
                const uint8_t *d = cv.data + r * cv.row_stride + c * 3;
                assert_int_equal(d[0], s[2]);
                assert_int_equal(d[1], s[1]);
                assert_int_equal(d[2], s[0]);
            }
    }
    /* frame 0 is before the +-pi wrap, frame 1 just after it (interpolated across it) */
    mmm_msg_pose_t p0, p1;
    get_pose(&lg.v[0], &p0);
    get_pose(&lg.v[3], &p1);
    assert_true(p0.yaw_rad > 3.0 && p1.yaw_rad < -3.14);
    evlog_free(&lg);

    /* --png: the same pixels as PNG bytes */
    snprintf(args, sizeof args, "nclt --session '%s' --date %s --png -q -o '%s'", root,
             NCLT_DATE, logp);
    assert_int_equal(run_import("nclt_png", args), 0);
    assert_int_equal(evlog_load(logp, &lg), 0);
    assert_int_equal(lg.n, 3 * NIN);
    mmm_camview_t cv;
    get_cam(&lg.v[2], &cv);
    assert_int_equal(cv.pixelformat, MMM_PIXFMT_PNG);
    assert_int_equal(cv.width, NH);
    assert_int_equal(cv.height, NW);
    uint8_t dec[NW * NH * 3], px[NW * NH * 3];
    mmm_img_u8_mut_t d = {0, 0, 0, 3, dec};
    assert_int_equal(mmm_cv_decode(cv.data, (size_t)cv.size, &d, sizeof dec), MMM_OK);
    nclt_px(px, 1);
    for (int r = 0; r < NW; r++)
        for (int c = 0; c < NH; c++)
            assert_memory_equal(dec + (r * NH + c) * 3, px + ((NH - 1 - c) * NW + r) * 3, 3);
    evlog_free(&lg);
}

/* ---- bad input ------------------------------------------------------------------------------ */

/* Expect exit 1, the message naming `needle`, and no out.lcmlog* left in the tmp dir. */
static void expect_failure(const char *tag, const char *args, const char *needle)
{
    assert_int_equal(run_import(tag, args), 1);
    char *err = captured(tag, "err");
    assert_contains(err, "mmm-import: error: ");
    assert_contains(err, needle);
    free(err);
    assert_no_output(mmm_test_tmp_dir(), "bad.lcmlog");
}

static void make_png_folder(const char *dir, int n)
{
    char p[4096];
    make_dir(dir, "");
    static uint8_t px[16 * 8 * 3];
    for (int i = 0; i < n; i++) {
        pattern(px, 16, 8, 3, (uint32_t)i);
        mmm_img_u8_t v = {16, 8, 48, 3, px};
        char nm[32];
        snprintf(nm, sizeof nm, "img%02d.png", i);
        assert_int_equal(mmm_cv_imwrite(path_of(p, sizeof p, dir, nm), &v), MMM_OK);
    }
}

static void test_import_bad_image_in_middle_fails_cleanly(void **state)
{
    (void)state;
    char dir[4096], p[4096], args[8192];
    const char *t = mmm_test_tmp_dir();
    /* garbage bytes named .png in the middle */
    snprintf(dir, sizeof dir, "%s/bad_mid", t);
    make_png_folder(dir, 4);
    write_text(path_of(p, sizeof p, dir, "img01.png"), "this is not an image at all\n");
    snprintf(args, sizeof args, "folder --images '%s' -q -o '%s/bad.lcmlog'", dir, t);
    expect_failure("bad_mid", args, "img01.png");
    /* a truncated JPEG in the middle (header intact, end missing) */
    snprintf(dir, sizeof dir, "%s/bad_trunc", t);
    make_png_folder(dir, 3);
    static uint8_t px[64 * 48 * 3];
    pattern(px, 64, 48, 3, 5);
    mmm_img_u8_t v = {64, 48, 64 * 3, 3, px};
    uint8_t *enc;
    size_t n;
    assert_int_equal(mmm_cv_encode(&v, ".jpg", 90, &enc, &n), MMM_OK);
    write_all(path_of(p, sizeof p, dir, "img01b.jpg"), enc, n / 2);
    free(enc);
    snprintf(args, sizeof args, "folder --images '%s' -q -o '%s/bad.lcmlog'", dir, t);
    expect_failure("bad_trunc", args, "img01b.jpg: truncated JPEG");
    /* an empty file */
    snprintf(dir, sizeof dir, "%s/bad_empty_file", t);
    make_png_folder(dir, 3);
    write_all(path_of(p, sizeof p, dir, "img01.png"), "", 0);
    snprintf(args, sizeof args, "folder --images '%s' -q -o '%s/bad.lcmlog'", dir, t);
    expect_failure("bad_empty_file", args, "img01.png: empty file");
}

static void test_import_empty_or_missing_folder_fails(void **state)
{
    (void)state;
    char dir[4096], args[8192], p[4096];
    const char *t = mmm_test_tmp_dir();
    snprintf(dir, sizeof dir, "%s/empty", t);
    make_dir(dir, "");
    write_text(path_of(p, sizeof p, dir, "readme.txt"), "no images here\n");
    snprintf(args, sizeof args, "folder --images '%s' -o '%s/bad.lcmlog'", dir, t);
    expect_failure("empty", args, "empty: no image files");
    snprintf(args, sizeof args, "folder --images '%s/does_not_exist' -o '%s/bad.lcmlog'", t, t);
    expect_failure("nodir", args, "does_not_exist: cannot open folder");
}

static void test_import_bad_csv_names_file_and_line(void **state)
{
    (void)state;
    char dir[4096], args[8192], csv[4096];
    const char *t = mmm_test_tmp_dir();
    snprintf(dir, sizeof dir, "%s/csvbad", t);
    make_png_folder(dir, 3);
    snprintf(csv, sizeof csv, "%s/bad_poses.csv", t);
    write_text(csv, "utime,x,y,yaw\n100,0,0,0\n200,1.0,abc,0\n300,2,0,0\n");
    snprintf(args, sizeof args, "folder --images '%s' --poses '%s' -o '%s/bad.lcmlog'", dir, csv,
             t);
    expect_failure("csv_field", args, "bad_poses.csv:3: field 3 'abc' is not a number");
    write_text(csv, "100,0,0,0\n200,1,0\n300,2,0,0\n");
    expect_failure("csv_count", args, "bad_poses.csv:2: expected 4 comma-separated fields, got 3");
    write_text(csv, "100,0,0,0\n200,1,0,0\n");
    expect_failure("csv_short", args, "bad_poses.csv:2: 2 pose rows for 3 images");
    write_text(csv, "100,0,0,0\n200,1,0,0\n300,1,0,0\n400,1,0,0\n");
    expect_failure("csv_long", args, "bad_poses.csv:4: more pose rows than the 3 images");
    write_text(csv, "100,0,0,0\n200,1,0,0\n150,1,0,0\n");
    expect_failure("csv_back", args, "bad_poses.csv:3: utime 150 does not increase");
    snprintf(args, sizeof args, "folder --images '%s' --poses '%s/nope.csv' -o '%s/bad.lcmlog'",
             dir, t, t);
    expect_failure("csv_missing", args, "nope.csv: cannot open");
}

static void test_import_nclt_missing_or_bad_file_fails(void **state)
{
    (void)state;
    char root[4096], args[8192];
    const char *t = mmm_test_tmp_dir();
    snprintf(root, sizeof root, "%s/nclt_no_odo", t);
    nclt_write_csvs(root, 0, 1, NULL);
    nclt_write_images(root);
    snprintf(args, sizeof args, "nclt --session '%s' -o '%s/bad.lcmlog'", root, t);
    expect_failure("nclt_no_odo", args, "odometry_mu_100hz.csv: missing NCLT file");
    snprintf(root, sizeof root, "%s/nclt_no_gt", t);
    nclt_write_csvs(root, 1, 0, NULL);
    nclt_write_images(root);
    snprintf(args, sizeof args, "nclt --session '%s' -o '%s/bad.lcmlog'", root, t);
    expect_failure("nclt_no_gt", args, "groundtruth_2012-01-08.csv: missing NCLT file");
    snprintf(args, sizeof args, "nclt --session '%s' --cam 2 -o '%s/bad.lcmlog'", root, t);
    expect_failure("nclt_no_cam", args, "lb3/Cam2: missing NCLT image folder");
    /* a bad odometry row (line 31) */
    snprintf(root, sizeof root, "%s/nclt_bad_row", t);
    nclt_write_csvs(root, 1, 1, "1326044400300000,0.3,x,0,0,0,0");
    nclt_write_images(root);
    snprintf(args, sizeof args, "nclt --session '%s' -o '%s/bad.lcmlog'", root, t);
    expect_failure("nclt_bad_row", args, "odometry_mu_100hz.csv:31: field 3 'x' is not a number");
    /* a corrupt TIFF */
    snprintf(root, sizeof root, "%s/nclt_bad_tiff", t);
    nclt_write_csvs(root, 1, 1, NULL);
    nclt_write_images(root);
    char p[4096];
    snprintf(p, sizeof p, "%s/images/%s/lb3/Cam5/%lld.tiff", root, NCLT_DATE,
             (long long)(NCLT_T0 + k_img_dt[2]));
    write_text(p, "II*\0garbage");
    snprintf(args, sizeof args, "nclt --session '%s' -o '%s/bad.lcmlog'", root, t);
    char needle[64];
    snprintf(needle, sizeof needle, "%lld.tiff: cannot read", (long long)(NCLT_T0 + k_img_dt[2]));
    expect_failure("nclt_bad_tiff", args, needle);
    snprintf(args, sizeof args, "nclt --session '%s/none' -o '%s/bad.lcmlog'", t, t);
    expect_failure("nclt_none", args, "none: no such NCLT session folder");
}

static void test_import_usage_errors_exit_2(void **state)
{
    (void)state;
    assert_int_equal(run_import("u0", ""), 2);
    assert_int_equal(run_import("u1", "scan --images x -o y"), 2);
    assert_int_equal(run_import("u2", "folder --images x"), 2);
    assert_int_equal(run_import("u3", "folder --images x --spacing-m -1 -o y"), 2);
    assert_int_equal(run_import("u4", "folder --images x --fps 0 -o y"), 2);
    assert_int_equal(run_import("u5", "nclt --session x --cam 7 -o y"), 2);
    assert_int_equal(run_import("u6", "folder --session x -o y"), 2);
    assert_int_equal(run_import("u7", "folder --bogus -o y"), 2);
    char *err = captured("u3", "err");
    assert_contains(err, "mmm-import: error: --spacing-m");
    assert_contains(err, "usage:");
    free(err);
    assert_int_equal(run_import("h", "--help"), 0);
    char *out = captured("h", "out");
    assert_contains(out, "usage: mmm-import folder");
    free(out);
    assert_int_equal(run_import("h2", "nclt --help"), 0);
    assert_int_equal(run_import("v", "--version"), 0);
    out = captured("v", "out");
    assert_contains(out, "mmm-import ");
    free(out);
}

/* ---- internals ---------------------------------------------------------------------------- */

typedef struct capture {
    char last[600];
    int n;
} capture_t;

static void capture_log(void *user, int level, const char *msg)
{
    capture_t *c = user;
    if (level == MMM_LOG_ERROR) {
        snprintf(c->last, sizeof c->last, "%s", msg);
        c->n++;
    }
}

static void test_import_csv_header_comments_and_line_numbers(void **state)
{
    (void)state;
    char p[4096];
    snprintf(p, sizeof p, "%s/unit.csv", mmm_test_tmp_dir());
    write_text(p, "# comment\ntime,a,b\r\n\n 5 , 1.5 ,-2\r\n6,nan,3\n7,1\n");
    capture_t cap = {{0}, 0};
    mmm_import_csv_t c;
    assert_int_equal(mmm_import_csv_open(&c, p, capture_log, &cap), MMM_OK);
    int64_t ut;
    double v[2];
    assert_int_equal(mmm_import_csv_next(&c, 2, &ut, v), MMM_OK); /* header skipped */
    assert_true(ut == 5);
    MMM_ASSERT_NEAR(v[0], 1.5, 0);
    MMM_ASSERT_NEAR(v[1], -2, 0);
    assert_int_equal(c.line_no, 4);
    assert_int_equal(mmm_import_csv_next(&c, 2, &ut, v), MMM_OK);
    assert_true(isnan(v[0]));
    assert_int_equal(mmm_import_csv_next(&c, 2, &ut, v), MMM_E_DECODE);
    assert_int_equal(cap.n, 1);
    assert_contains(cap.last, "unit.csv:6: expected 3");
    mmm_import_csv_close(&c);
    /* a non-numeric first field after line 1 is an error, not a header */
    write_text(p, "1,2,3\nx,2,3\n");
    assert_int_equal(mmm_import_csv_open(&c, p, capture_log, &cap), MMM_OK);
    assert_int_equal(mmm_import_csv_next(&c, 2, &ut, v), MMM_OK);
    assert_int_equal(mmm_import_csv_next(&c, 2, &ut, v), MMM_E_DECODE);
    assert_contains(cap.last, "unit.csv:2: utime 'x' is not an integer");
    assert_int_equal(mmm_import_csv_next(&c, 2, &ut, v), MMM_E_EOF);
    mmm_import_csv_close(&c);
}

static void test_import_yaw_interpolates_the_short_way(void **state)
{
    (void)state;
    MMM_ASSERT_NEAR(mmm_import_lerp_yaw(3.0, -3.0, 0.5), PI, 1e-12); /* across +-pi */
    MMM_ASSERT_NEAR(mmm_import_lerp_yaw(-3.0, 3.0, 0.25), -3.0 - 0.25 * (2 * PI - 6), 1e-12);
    MMM_ASSERT_NEAR(mmm_import_lerp_yaw(0.1, 0.3, 0.5), 0.2, 1e-12);
    MMM_ASSERT_NEAR(mmm_import_wrap_rad(-PI), PI, 1e-12); /* range (-pi, pi] */
    MMM_ASSERT_NEAR(mmm_import_wrap_rad(7.0), 7.0 - 2 * PI, 1e-12);
}

static void test_import_track_window_and_range(void **state)
{
    (void)state;
    char p[4096];
    snprintf(p, sizeof p, "%s/track.csv", mmm_test_tmp_dir());
    /* utime,x,y,yaw: a 3-4-5 leg then a 5 m leg back along y */
    write_text(p, "100,0,0,0\n200,3,4,1\n200,3,4,1\n300,3,-1,2\n");
    capture_t cap = {{0}, 0};
    mmm_import_track_t t;
    assert_int_equal(mmm_import_track_open(&t, p, 3, 0, 1, 2, capture_log, &cap), MMM_OK);
    int in;
    double s, x, y, yaw;
    assert_int_equal(mmm_import_track_at(&t, 99, &in, &s, &x, &y, &yaw), MMM_OK);
    assert_int_equal(in, 0); /* before the first row */
    assert_int_equal(mmm_import_track_at(&t, 150, &in, &s, &x, &y, &yaw), MMM_OK);
    assert_int_equal(in, 1);
    MMM_ASSERT_NEAR(x, 1.5, 1e-12);
    MMM_ASSERT_NEAR(y, 2.0, 1e-12);
    MMM_ASSERT_NEAR(s, 2.5, 1e-12);
    MMM_ASSERT_NEAR(yaw, 0.5, 1e-12);
    assert_int_equal(mmm_import_track_at(&t, 200, &in, &s, &x, &y, &yaw), MMM_OK);
    MMM_ASSERT_NEAR(s, 5.0, 1e-12); /* duplicate row adds no distance */
    assert_int_equal(mmm_import_track_at(&t, 260, &in, &s, &x, &y, &yaw), MMM_OK);
    MMM_ASSERT_NEAR(y, 1.0, 1e-12);
    MMM_ASSERT_NEAR(s, 8.0, 1e-12);
    assert_int_equal(mmm_import_track_at(&t, 300, &in, &s, &x, &y, &yaw), MMM_OK);
    assert_int_equal(in, 1);
    MMM_ASSERT_NEAR(s, 10.0, 1e-12);
    assert_int_equal(mmm_import_track_at(&t, 301, &in, &s, &x, &y, &yaw), MMM_OK);
    assert_int_equal(in, 0); /* after the last row */
    mmm_import_track_close(&t);
    assert_int_equal(cap.n, 0);
    /* time going back inside the file is an error naming the line */
    write_text(p, "100,0,0,0\n200,1,0,0\n150,2,0,0\n");
    assert_int_equal(mmm_import_track_open(&t, p, 3, 0, 1, 2, capture_log, &cap), MMM_OK);
    assert_int_equal(mmm_import_track_at(&t, 250, &in, &s, &x, &y, &yaw), MMM_E_DECODE);
    assert_contains(cap.last, "track.csv:3: utime 150 is before");
    mmm_import_track_close(&t);
}

static void test_import_sniff_and_end_markers(void **state)
{
    (void)state;
    static uint8_t px[32 * 16 * 3];
    pattern(px, 32, 16, 3, 7);
    mmm_img_u8_t v = {32, 16, 96, 3, px};
    const char *ext[2] = {".jpg", ".png"};
    const int kind[2] = {MMM_IMPORT_KIND_JPEG, MMM_IMPORT_KIND_PNG};
    for (int i = 0; i < 2; i++) {
        uint8_t *enc;
        size_t n;
        assert_int_equal(mmm_cv_encode(&v, ext[i], 90, &enc, &n), MMM_OK);
        assert_int_equal(mmm_import_sniff(enc, n), kind[i]);
        assert_int_equal(mmm_import_has_end_marker(kind[i], enc, n), 1);
        assert_int_equal(mmm_import_has_end_marker(kind[i], enc, n - 20), 0);
        free(enc);
    }
    assert_int_equal(mmm_import_sniff((const uint8_t *)"P5\n", 3), MMM_IMPORT_KIND_OTHER);
    assert_int_equal(mmm_import_is_image_name("a.JPG"), 1);
    assert_int_equal(mmm_import_is_image_name("a.tiff"), 1);
    assert_int_equal(mmm_import_is_image_name(".hidden.png"), 0);
    assert_int_equal(mmm_import_is_image_name("poses.csv"), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_import_folder_mixed_formats_and_sizes),
        cmocka_unit_test(test_import_folder_poses_from_csv),
        cmocka_unit_test(test_import_folder_gardens_point_day_left),
        cmocka_unit_test(test_import_folder_memory_does_not_grow_with_frames),
        cmocka_unit_test(test_import_nclt_interpolates_and_rotates),
        cmocka_unit_test(test_import_bad_image_in_middle_fails_cleanly),
        cmocka_unit_test(test_import_empty_or_missing_folder_fails),
        cmocka_unit_test(test_import_bad_csv_names_file_and_line),
        cmocka_unit_test(test_import_nclt_missing_or_bad_file_fails),
        cmocka_unit_test(test_import_usage_errors_exit_2),
        cmocka_unit_test(test_import_csv_header_comments_and_line_numbers),
        cmocka_unit_test(test_import_yaw_interpolates_the_short_way),
        cmocka_unit_test(test_import_track_window_and_range),
        cmocka_unit_test(test_import_sniff_and_end_markers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
