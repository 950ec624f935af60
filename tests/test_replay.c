/* test_replay: an imported log survives a real LCM round trip. Inside a private network
 * namespace made here (unshare -n; loopback up, multicast routed to lo), lcm-logger records a
 * udpm bus while lcm-logplayer -s 1 plays the log; every CAMERA event must come back with
 * identical bytes. Skips (saying why) where unshare is not permitted. */
#include "mmm_test.h"

#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <lcm/eventlog.h>

#include "mmm_cv_img.h"
#include "mmm_img.h"

/* Paths are built in fixed 4 kB buffers; see test_import.c. */
#pragma GCC diagnostic ignored "-Wformat-truncation"

/* A port of its own, so it never meets another test's bus. ttl=0: never leaves the host. */
#define REPLAY_URL "udpm://239.255.76.67:7701?ttl=0&recv_buf_size=4194304"
/* Frame rate of the imported log: 200 frames play in 10 s at -s 1. */
#define REPLAY_FPS 20

typedef struct chan_events {
    size_t n, cap;
    uint8_t **data;
    int32_t *len;
} chan_events_t;

static void chan_free(chan_events_t *c)
{
    for (size_t i = 0; i < c->n; i++)
        free(c->data[i]);
    free(c->data);
    free(c->len);
    memset(c, 0, sizeof *c);
}

/* Events of one channel, in log order; *n_pose counts the POSE events. */
static int load_channel(const char *path, const char *channel, chan_events_t *out,
                        size_t *n_pose)
{
    memset(out, 0, sizeof *out);
    *n_pose = 0;
    lcm_eventlog_t *lg = lcm_eventlog_create(path, "r");
    if (!lg)
        return -1;
    lcm_eventlog_event_t *e;
    while ((e = lcm_eventlog_read_next_event(lg)) != NULL) {
        size_t cl = strlen(channel);
        if ((size_t)e->channellen == cl && memcmp(e->channel, channel, cl) == 0) {
            if (out->n == out->cap) {
                out->cap = out->cap ? out->cap * 2 : 64;
                out->data = realloc(out->data, out->cap * sizeof *out->data);
                out->len = realloc(out->len, out->cap * sizeof *out->len);
                assert_true(out->data && out->len);
            }
            out->data[out->n] = malloc((size_t)e->datalen + 1);
            assert_non_null(out->data[out->n]);
            memcpy(out->data[out->n], e->data, (size_t)e->datalen);
            out->len[out->n++] = e->datalen;
        } else if (e->channellen == 4 && memcmp(e->channel, "POSE", 4) == 0) {
            (*n_pose)++;
        }
        lcm_eventlog_free_event(e);
    }
    lcm_eventlog_destroy(lg);
    return 0;
}

/* Source images: gardens_point/day_left when present, else 40 generated JPEG/PNG frames. */
static void make_source_log(const char *src_log)
{
    const char *t = mmm_test_tmp_dir();
    const char *data = mmm_test_data_dir();
    char dir[4096];
    struct stat sb;
    if (data)
        snprintf(dir, sizeof dir, "%s/gardens_point/day_left", data);
    if (!data || stat(dir, &sb) != 0) {
        print_message("gardens_point/day_left absent: replaying 40 generated frames\n");
        snprintf(dir, sizeof dir, "%s/replay_src", t);
        assert_int_equal(mmm_test_sh("mkdir -p '%s'", dir), 0);
        static uint8_t px[320 * 240 * 3];
        for (int i = 0; i < 40; i++) {
            for (size_t k = 0; k < sizeof px; k++)
                px[k] = (uint8_t)(k * 31 + (size_t)i * 17 + (k / 960) * 3);
            mmm_img_u8_t v = {320, 240, 960, 3, px};
            char p[4096 + 32];
            snprintf(p, sizeof p, "%s/f%03d.%s", dir, i, i % 2 ? "png" : "jpg");
            assert_int_equal(mmm_cv_imwrite(p, &v), MMM_OK);
        }
    }
    assert_int_equal(mmm_test_sh("'%s/mmm-import' folder --images '%s' --fps %d -q -o '%s' "
                                 ">/dev/null",
                                 mmm_test_bin_dir(), dir, REPLAY_FPS, src_log),
                     0);
}

static void test_replay_logplayer_to_logger_keeps_camera_bytes(void **state)
{
    (void)state;
    const char *why = NULL;
    if (!mmm_test_netns_ok(&why)) {
        print_message("SKIP: %s\n", why);
        skip();
    }
    if (mmm_test_sh("command -v lcm-logger >/dev/null && command -v lcm-logplayer >/dev/null")) {
        print_message("SKIP: lcm-logger/lcm-logplayer not installed (liblcm-bin)\n");
        skip();
    }
    const char *t = mmm_test_tmp_dir();
    char src[4096], rec[4096], script[4096];
    snprintf(src, sizeof src, "%s/replay_src.lcmlog", t);
    snprintf(rec, sizeof rec, "%s/replay_rec.lcmlog", t);
    snprintf(script, sizeof script, "%s/replay.sh", t);
    make_source_log(src);

    /* Everything multicast happens inside the namespace; the files are shared with it. */
    FILE *f = fopen(script, "w");
    assert_non_null(f);
    fprintf(f,
            "set -e\n"
            "ip link set lo up\n"
            "ip route add 224.0.0.0/4 dev lo\n"
            "URL='%s'\n"
            "lcm-logger -q -f --lcm-url=\"$URL\" '%s' &\n" /* 1.3.1 rejects -l */
            "LOGGER=$!\n"
            "sleep 1\n"
            "rc=0\n"
            "lcm-logplayer -s 1 --lcm-url=\"$URL\" '%s' || rc=$?\n"
            "sleep 1   # let the logger drain its queue before SIGINT\n"
            "kill -INT $LOGGER\n"
            "wait $LOGGER || true\n"
            "exit $rc\n",
            REPLAY_URL, rec, src);
    assert_int_equal(fclose(f), 0);
    assert_int_equal(mmm_test_sh("unshare -n sh '%s'", script), 0);

    chan_events_t a, b;
    size_t pose_a, pose_b;
    assert_int_equal(load_channel(src, "CAMERA", &a, &pose_a), 0);
    assert_int_equal(load_channel(rec, "CAMERA", &b, &pose_b), 0);
    print_message("replay: played %zu CAMERA + %zu POSE, recorded %zu CAMERA + %zu POSE\n", a.n,
                  pose_a, b.n, pose_b);
    assert_true(a.n > 0);
    assert_int_equal(b.n, a.n);
    assert_int_equal(pose_b, pose_a);
    for (size_t i = 0; i < a.n; i++) {
        assert_int_equal(b.len[i], a.len[i]);
        assert_memory_equal(b.data[i], a.data[i], (size_t)a.len[i]);
    }
    chan_free(&a);
    chan_free(&b);
    unlink(src);
    unlink(rec);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_replay_logplayer_to_logger_keeps_camera_bytes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
