/* test_hostile: crafted LCM logs (written here with lcm_eventlog) played into the real
 * mmm-mapper binary (file:// input, --detector none). Each case must be survived (exit 0),
 * counted by the right counter of the final MMM_STATUS (decoded from the output log), and
 * must not raise the process's peak RSS (its VmHWM, polled) above a clean run of the same frames
 * by more than a small tolerance. Prints a table case -> outcome, counter. The same crafted
 * streams (those the localizer has a counter for) are then played into mmm-localize with a
 * tiny hand-made map (tests/mmm_loc_fixture.h). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <fcntl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>
#include <lcm/eventlog.h>

#include "mmm_loc_fixture.h"
#include "mmm_mapper_fixture.h"
#include "mmm_msg_status_t.h"
#include "mmm_test.h"


#define H_W 96
#define H_H 72
#define H_TEX 256
#define H_FRAMES 40
#define H_DT_US 100000
#define H_T0 1700000000000000LL
/* peak RSS tolerance over the clean run: 10 % + 3 MiB (LCM's own event buffers; the
 * sampling every 2 ms may miss the last growth of a run) */
#define H_RSS_TOL_FRAC 0.10
#define H_RSS_TOL_KB 3072

typedef struct h_log {
    lcm_eventlog_t *ev;
    uint8_t *tex;
    uint8_t buf[H_W * H_H * 3 + 4096];
    uint8_t px[H_W * H_H];
    uint32_t rng;
} h_log_t;

static uint32_t h_rand(h_log_t *L)
{
    L->rng ^= L->rng << 13;
    L->rng ^= L->rng >> 17;
    L->rng ^= L->rng << 5;
    return L->rng;
}

static void h_put(h_log_t *L, int64_t t, const char *ch, const void *b, int n)
{
    assert_true(n >= 0);
    fx_log_write(L->ev, t, ch, b, n);
}

/* Clean frame i (gray, moving by 1 px per frame) at utime t, preceded by its pose. */
static void h_frame(h_log_t *L, int i, int64_t t)
{
    int n = fx_pose(t, i, 0.1 * i, 0.1 * i, 0.0, 0.0, L->buf, sizeof L->buf);
    h_put(L, t, "POSE", L->buf, n);
    fx_crop(L->tex, H_TEX, (uint32_t)(20 + i), 30, H_W, H_H, 1, L->px);
    n = fx_camera(t, H_W, H_H, H_W, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, L->px, H_W * H_H, L->buf,
                  sizeof L->buf);
    h_put(L, t, "CAMERA", L->buf, n);
}

typedef struct h_case {
    const char *name;
    void (*inject)(h_log_t *L, int i, int64_t t); /* called before clean frame i */
    const char *counter;  /* counter that must count the case */
    int64_t expect;       /* its exact value; -1 = at least 1 */
    int64_t processed;    /* frames_processed expected; -1 = H_FRAMES */
} h_case_t;

static void inj_none(h_log_t *L, int i, int64_t t) { (void)L; (void)i; (void)t; }

static void inj_random_camera(h_log_t *L, int i, int64_t t)
{
    if (i % 2)
        return;
    int n = 1 + (int)(h_rand(L) % 12000);
    for (int k = 0; k < n; k++)
        L->buf[k] = (uint8_t)h_rand(L);
    if (i % 4 == 0 && n >= 8) { /* half of them with CAMERA's own fingerprint: garbage past it */
        uint8_t hdr[64], none = 0;
        fx_camera(0, 0, 0, 0, 0, &none, 0, hdr, sizeof hdr);
        memcpy(L->buf, hdr, 8);
    }
    h_put(L, t - 10, "CAMERA", L->buf, n);
}

static void inj_foreign_type(h_log_t *L, int i, int64_t t)
{
    if (i % 4)
        return;
    int n = fx_pose(t - 10, i, 0, 0, 0, 0, L->buf, sizeof L->buf);
    h_put(L, t - 10, "CAMERA", L->buf, n); /* a pose on CAMERA */
    uint8_t px[16] = {0};
    n = fx_camera(t - 10, 4, 4, 4, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, px, 16, L->buf,
                  sizeof L->buf);
    h_put(L, t - 10, "POSE", L->buf, n); /* an image on POSE */
}

/* Patch the int32 at byte offset off (big-endian) of an encoded message. */
static void h_patch32(uint8_t *b, int off, int32_t v)
{
    uint32_t u = (uint32_t)v;
    for (int k = 3; k >= 0; k--, u >>= 8)
        b[off + k] = (uint8_t)u;
}

/* image_t header: fingerprint 8, utime 8, width @16, height @20, row_stride @24,
 * pixelformat @28, size @32, data @36 */
static void inj_wh_overflow(h_log_t *L, int i, int64_t t)
{
    if (i % 8)
        return;
    uint8_t px[64] = {0};
    int n = fx_camera(t - 10, 8, 8, 8, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, px, 64, L->buf,
                      sizeof L->buf);
    h_patch32(L->buf, 16, 65536); /* 65536 x 65537: w*h wraps to 65536 in 32 bits */
    h_patch32(L->buf, 20, 65537);
    h_patch32(L->buf, 24, 65536);
    h_put(L, t - 10, "CAMERA", L->buf, n);
    n = fx_camera(t - 10, 8, 8, 8, MMM_MSG_IMAGE_T_PIXEL_FORMAT_BGR, px, 64, L->buf,
                  sizeof L->buf);
    h_patch32(L->buf, 16, 0x40000000); /* w * 3 overflows 32 bits */
    h_patch32(L->buf, 20, 1);
    h_patch32(L->buf, 24, 0x7fffffff); /* stride would need 3 * 2^30 */
    h_put(L, t - 10, "CAMERA", L->buf, n);
}

static void inj_neg_zero(h_log_t *L, int i, int64_t t)
{
    if (i % 8)
        return;
    uint8_t px[64] = {0};
    const int32_t f[3][4] = {{-8, 8, 8, 64}, {0, 0, 0, 0}, {8, 8, 8, -1}};
    for (int k = 0; k < 3; k++) {
        int n = fx_camera(t - 10, 8, 8, 8, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, px, 64, L->buf,
                          sizeof L->buf);
        h_patch32(L->buf, 16, f[k][0]);
        h_patch32(L->buf, 20, f[k][1]);
        h_patch32(L->buf, 24, f[k][2]);
        h_patch32(L->buf, 32, f[k][3]);
        h_put(L, t - 10, "CAMERA", L->buf, n);
    }
}

static void inj_size_larger(h_log_t *L, int i, int64_t t)
{
    if (i % 8)
        return;
    uint8_t px[64] = {0};
    int n = fx_camera(t - 10, 8, 8, 8, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, px, 64, L->buf,
                      sizeof L->buf);
    h_patch32(L->buf, 32, 1 << 20); /* claims 1 MiB, carries 64 bytes */
    h_put(L, t - 10, "CAMERA", L->buf, n);
    h_put(L, t - 10, "CAMERA", L->buf, 50); /* and one cut inside the data */
}

static void inj_interleaved(h_log_t *L, int i, int64_t t)
{
    float box[5] = {10, 10, 20, 20, 0.9f};
    int n = fx_boxes(t, i, box, 1, L->buf, sizeof L->buf);
    h_put(L, t - 30, "BOXES", L->buf, n);
    for (int k = 0; k < 64; k++)
        L->buf[k] = (uint8_t)h_rand(L);
    h_put(L, t - 20, "SOMETHING_ELSE", L->buf, 64);
    n = fx_pose(t - H_DT_US / 2, i, 0.1 * i - 0.05, 0.1 * i - 0.05, 0, 0, L->buf, sizeof L->buf);
    h_put(L, t - 10, "POSE", L->buf, n);
}

/* frame 20 one hour ahead, then the stream continues where it was (a jump back) */
static void inj_utime_jump(h_log_t *L, int i, int64_t t)
{
    if (i != 20)
        return;
    fx_crop(L->tex, H_TEX, 40, 30, H_W, H_H, 1, L->px);
    int n = fx_camera(t + 3600000000LL, H_W, H_H, H_W, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, L->px,
                      H_W * H_H, L->buf, sizeof L->buf);
    h_put(L, t - 10, "CAMERA", L->buf, n);
}

/* frame i's copy again after it (duplicate) for i = 10, 20, 30; an older frame re-sent */
static int64_t g_prev_t;
static void inj_dup_reorder(h_log_t *L, int i, int64_t t)
{
    if (i == 11 || i == 21 || i == 31) { /* duplicate of frame i-1: same utime, same bytes */
        fx_crop(L->tex, H_TEX, (uint32_t)(20 + i - 1), 30, H_W, H_H, 1, L->px);
        int n = fx_camera(g_prev_t, H_W, H_H, H_W, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, L->px,
                          H_W * H_H, L->buf, sizeof L->buf);
        h_put(L, t - 10, "CAMERA", L->buf, n);
    }
    g_prev_t = t;
}

static void inj_nan_pose(h_log_t *L, int i, int64_t t)
{
    if (i % 4)
        return;
    const double v[3] = {NAN, INFINITY, -INFINITY};
    int n = fx_pose(t - 20, i, v[i % 3], 0, 0, 0, L->buf, sizeof L->buf);
    h_put(L, t - 20, "POSE", L->buf, n);
    n = fx_pose(t - 15, i, 0, v[(i + 1) % 3], v[i % 3], NAN, L->buf, sizeof L->buf);
    h_put(L, t - 15, "POSE", L->buf, n);
}

/* 10 poses whose s_m is finite but x_m / y_m are NaN or infinite (yaw finite) */
static void inj_nan_xy_pose(h_log_t *L, int i, int64_t t)
{
    if (i % 4)
        return;
    const double v[3] = {NAN, INFINITY, -INFINITY};
    int n = fx_pose(t - 20, i, 0.1 * i, v[i % 3], (i % 8) ? 0.0 : v[(i + 1) % 3], 0.0, L->buf,
                    sizeof L->buf);
    h_put(L, t - 20, "POSE", L->buf, n);
}

static void inj_oversize(h_log_t *L, int i, int64_t t)
{
    if (i % 10)
        return;
    static uint8_t big[2000 * 4];
    int n = fx_camera(t - 10, 2000, 4, 2000, MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY, big, sizeof big,
                      L->buf, sizeof L->buf);
    h_put(L, t - 10, "CAMERA", L->buf, n);
}

static void inj_bad_pixfmt(h_log_t *L, int i, int64_t t)
{
    if (i % 8)
        return;
    uint8_t px[64] = {0};
    int n = fx_camera(t - 10, 8, 8, 8, 0x12345678, px, 64, L->buf, sizeof L->buf);
    h_put(L, t - 10, "CAMERA", L->buf, n);
}

static const h_case_t k_cases[] = {
    {"clean", inj_none, "bad_message", 0, -1},
    {"random bytes on CAMERA", inj_random_camera, "bad_message", 20, -1},
    {"foreign type on CAMERA/POSE", inj_foreign_type, "bad_message", 20, -1},
    {"width x height overflows 32 bits", inj_wh_overflow, "bad_message", 10, -1},
    {"negative or zero sizes", inj_neg_zero, "bad_message", 15, -1},
    {"claimed size > data", inj_size_larger, "bad_message", 10, -1},
    {"interleaved channels", inj_interleaved, "pose_missing", 0, -1},
    {"utime jump forward and back", inj_utime_jump, "utime_backwards", -1, -1},
    {"duplicated frames", inj_dup_reorder, "utime_backwards", 3, -1},
    {"pose NaN/Inf", inj_nan_pose, "bad_pose", 20, -1},
    {"unknown pixel format", inj_bad_pixfmt, "bad_pixfmt", 5, -1},
    {"frame over capacity", inj_oversize, "rejected_oversize", 4, -1},
};
#define H_NCASES (sizeof k_cases / sizeof k_cases[0])

static void h_write_log(const char *path, const h_case_t *c)
{
    h_log_t *L = calloc(1, sizeof *L);
    assert_non_null(L);
    L->rng = 12345;
    L->tex = fx_texture(H_TEX, H_TEX, 7);
    L->ev = lcm_eventlog_create(path, "w");
    assert_non_null(L->ev);
    g_prev_t = 0;
    for (int i = 0; i < H_FRAMES; i++) {
        int64_t t = H_T0 + (int64_t)i * H_DT_US;
        c->inject(L, i, t);
        h_frame(L, i, t);
    }
    lcm_eventlog_destroy(L->ev);
    free(L->tex);
    free(L);
}

/* Run mmm-mapper (map == NULL) or mmm-localize --map map on in -> out; returns the exit
 * status (-1: signal) and the peak RSS (kB). */
static int h_run(const char *in, const char *out, const char *errlog, const char *map,
                 long *maxrss_kb)
{
    char bin[1024], url_in[1200], url_out[1200];
    const char *prog = map ? "mmm-localize" : "mmm-mapper";
    snprintf(bin, sizeof bin, "%s/%s", mmm_test_bin_dir(), prog);
    snprintf(url_in, sizeof url_in, "file://%s?speed=0", in);
    snprintf(url_out, sizeof url_out, "file://%s?mode=w", out);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        int fd = open(errlog, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            dup2(fd, 1);
            dup2(fd, 2);
        }
        if (map)
            execl(bin, bin, "--map", map, "--lcm-url", url_in, "--out-url", url_out, "-q",
                  (char *)NULL);
        else
            execl(bin, bin, "--lcm-url", url_in, "--out-url", url_out, "--detector", "none",
                  "--threads", "0", "-q", (char *)NULL);
        _exit(127);
    }
    /* Peak RSS of the program itself: its VmHWM, polled until it exits. (wait4's ru_maxrss
     * is not used: Linux folds the forked copy of this test process, before exec, into it.) */
    int status = 0;
    long hwm = 0;
    char st_path[64];
    snprintf(st_path, sizeof st_path, "/proc/%d/status", (int)pid);
    for (;;) {
        pid_t r = waitpid(pid, &status, WNOHANG);
        assert_true(r >= 0);
        if (r == pid)
            break;
        FILE *f = fopen(st_path, "r");
        if (f) {
            char line[256], name[64] = "";
            long v;
            while (fgets(line, sizeof line, f)) {
                if (sscanf(line, "Name: %63s", name) == 1)
                    continue;
                /* only after exec: before it the child is a copy of this test process */
                if (!strcmp(name, prog) && sscanf(line, "VmHWM: %ld kB", &v) == 1 && v > hwm)
                    hwm = v;
            }
            fclose(f);
        }
        struct timespec ts = {0, 2000000};
        nanosleep(&ts, NULL);
    }
    *maxrss_kb = hwm;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* The last MMM_STATUS of a log, decoded (caller cleans it up). 0 when there is none. */
static int h_last_status(const char *path, mmm_msg_status_t *out)
{
    lcm_eventlog_t *ev = lcm_eventlog_create(path, "r");
    if (!ev)
        return 0;
    int found = 0;
    lcm_eventlog_event_t *e;
    while ((e = lcm_eventlog_read_next_event(ev)) != NULL) {
        if (!strcmp(e->channel, "MMM_STATUS")) {
            if (found)
                mmm_msg_status_t_decode_cleanup(out);
            found = mmm_msg_status_t_decode(e->data, 0, e->datalen, out) >= 0;
        }
        lcm_eventlog_free_event(e);
    }
    lcm_eventlog_destroy(ev);
    return found;
}

static int64_t h_counter(const mmm_msg_status_t *s, const char *name)
{
    for (int i = 0; i < s->ncounters; i++)
        if (!strcmp(s->counter_name[i], name))
            return s->counter_value[i];
    fail_msg("MMM_STATUS has no counter %s", name);
    return -1;
}

static void h_battery(const h_case_t *cases, size_t ncases, const char *prefix,
                      const char *map)
{
    const char *tmp = mmm_test_tmp_dir();
    long rss_clean = 0;
    int failures = 0;
    printf("%s\n%-34s %-6s %-18s %6s %6s %6s %8s  %s\n", map ? "mmm-localize" : "mmm-mapper",
           "case", "exit", "counter", "value", "expect", "frames", "rss_kB", "outcome");
    for (size_t ci = 0; ci < ncases; ci++) {
        const h_case_t *c = &cases[ci];
        char in[1024], out[1024], err[1024];
        snprintf(in, sizeof in, "%s/%s%zu.lcmlog", tmp, prefix, ci);
        snprintf(out, sizeof out, "%s/%s%zu.out.lcmlog", tmp, prefix, ci);
        snprintf(err, sizeof err, "%s/%s%zu.stderr", tmp, prefix, ci);
        h_write_log(in, c);
        long rss = 0;
        int rc = h_run(in, out, err, map, &rss);
        mmm_msg_status_t s;
        memset(&s, 0, sizeof s);
        int have = rc == 0 && h_last_status(out, &s);
        int64_t v = have ? h_counter(&s, c->counter) : -1;
        int64_t proc = have ? h_counter(&s, "frames_processed") : -1;
        int64_t want_proc = c->processed < 0 ? H_FRAMES : c->processed;
        if (ci == 0)
            rss_clean = rss;
        long rss_lim = (long)((double)rss_clean * (1.0 + H_RSS_TOL_FRAC)) + H_RSS_TOL_KB;
        int ok_count = c->expect < 0 ? v >= 1 : v == c->expect;
        /* the utime jump may process the jumped frame on top of the clean ones */
        int ok_proc = c->inject == inj_utime_jump ? proc >= H_FRAMES - 1 : proc == want_proc;
        int ok = rc == 0 && have && ok_count && ok_proc && rss <= rss_lim;
        char expect[32];
        snprintf(expect, sizeof expect, c->expect < 0 ? ">=1" : "%lld", (long long)c->expect);
        printf("%-34s %-6d %-18s %6lld %6s %6lld %8ld  %s\n", c->name, rc, c->counter,
               (long long)v, expect, (long long)proc, rss,
               ok ? "survived, counted" : rc != 0 ? "EXIT != 0" : !ok_count ? "WRONG COUNT"
               : !ok_proc ? "FRAMES LOST" : "RSS GREW");
        if (!ok)
            failures++;
        if (have)
            mmm_msg_status_t_decode_cleanup(&s);
    }
    fflush(stdout);
    assert_int_equal(failures, 0);
}

static void test_hostile_mapper_survives_counts_and_keeps_memory(void **state)
{
    (void)state;
    h_battery(k_cases, H_NCASES, "mapper", NULL);
}

/* The localizer's counters (localizer/mmm-localize.c): bad_messages (does not decode),
 * poses_bad (NaN/inf pose). */
static const h_case_t k_loc_cases[] = {
    {"clean", inj_none, "bad_messages", 0, -1},
    {"random bytes on CAMERA", inj_random_camera, "bad_messages", 20, -1},
    {"foreign type on CAMERA/POSE", inj_foreign_type, "bad_messages", 20, -1},
    {"width x height overflows 32 bits", inj_wh_overflow, "bad_messages", 10, -1},
    {"negative or zero sizes", inj_neg_zero, "bad_messages", 15, -1},
    {"claimed size > data", inj_size_larger, "bad_messages", 10, -1},
    {"interleaved channels", inj_interleaved, "bad_messages", 0, -1},
    /* a POSE with any NaN/inf field is ignored and counted: the 10 with a NaN/inf s_m and
     * the 10 with NaN/inf x/y/yaw but a finite s_m (only s_m moves the MCL) */
    {"pose NaN/Inf", inj_nan_pose, "poses_bad", 20, -1},
    {"pose NaN/Inf x/y, finite s_m", inj_nan_xy_pose, "poses_bad", 10, -1},
};

static void test_hostile_localize_survives_counts_and_keeps_memory(void **state)
{
    (void)state;
    static lf_map_t f;
    char map[1024];
    snprintf(map, sizeof map, "%s/hostile.map", mmm_test_tmp_dir());
    assert_int_equal(lf_make_map(&f, map, 1.0), 0);
    h_battery(k_loc_cases, sizeof k_loc_cases / sizeof k_loc_cases[0], "loc", map);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hostile_mapper_survives_counts_and_keeps_memory),
        cmocka_unit_test(test_hostile_localize_survives_counts_and_keeps_memory),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
