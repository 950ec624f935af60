/* test_mapper_replay.c - live udpm replay equals the deterministic file:// run.
 *
 * In a private network namespace (unshare -n, loopback multicast): lcm-logplayer -s 1 plays a
 * log, mmm-mapper runs live on udpm (recv_buf_size=4194304, large LCM subscription queues),
 * lcm-logger records MMM_EDGES and MMM_STATUS. The recorded edges must equal, frame for
 * frame, what the same mapper writes from the same log through file://: every field but seq
 * (which counts published messages). A frame may be missing only where the live mapper's
 * MMM_STATUS counted a drop; frames after the first drop see a different previous frame, so
 * they are compared only up to it.
 * Logs: a synthetic one made here (MJPEG 320x240 at 15 Hz, POSE, BOXES; detector lcm), and
 * gardens_point day_left imported by the built mmm-import (detector none), when present. */
#include "mmm_test.h"

#include <string.h>
#include <sys/stat.h>

#include <lcm/eventlog.h>

#include "mmm_cv_img.h"
#include "mmm_mapper_fixture.h"
#include "mmm_msg_edges_t.h"
#include "mmm_msg_status_t.h"

typedef struct edges_log {
    int n;
    mmm_msg_edges_t *e;      /* decoded (heap: test code) */
    int64_t dropped;         /* dropped_queue + rejected_oversize from the last status */
    int64_t frames_in;       /* from the last status */
    int nstatus;
} edges_log_t;

static int64_t counter_of(const mmm_msg_status_t *s, const char *name)
{
    for (int j = 0; j < s->ncounters; j++)
        if (!strcmp(s->counter_name[j], name))
            return s->counter_value[j];
    return -1;
}

static void read_edges(const char *path, edges_log_t *out)
{
    memset(out, 0, sizeof *out);
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    assert_non_null(log);
    int cap = 0;
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log))) {
        if (!strcmp(ev->channel, "MMM_EDGES")) {
            if (out->n == cap) {
                cap = cap ? 2 * cap : 256;
                out->e = realloc(out->e, (size_t)cap * sizeof *out->e);
            }
            assert_true(mmm_msg_edges_t_decode(ev->data, 0, ev->datalen, &out->e[out->n]) >= 0);
            out->n++;
        } else if (!strcmp(ev->channel, "MMM_STATUS")) {
            mmm_msg_status_t s;
            assert_true(mmm_msg_status_t_decode(ev->data, 0, ev->datalen, &s) >= 0);
            out->dropped = counter_of(&s, "dropped_queue") + counter_of(&s, "rejected_oversize");
            out->frames_in = counter_of(&s, "frames_in");
            out->nstatus++;
            mmm_msg_status_t_decode_cleanup(&s);
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
}

static void free_edges(edges_log_t *l)
{
    for (int i = 0; i < l->n; i++)
        mmm_msg_edges_t_decode_cleanup(&l->e[i]);
    free(l->e);
}

static int same_frame(const mmm_msg_edges_t *a, const mmm_msg_edges_t *b)
{
    if (a->utime != b->utime || a->frame_index != b->frame_index || a->width_px != b->width_px ||
        a->height_px != b->height_px || a->s_m != b->s_m || a->x_m != b->x_m ||
        a->y_m != b->y_m || a->yaw_rad != b->yaw_rad || a->pose_valid != b->pose_valid ||
        a->ntracks_live != b->ntracks_live || a->nboxes != b->nboxes || a->nedges != b->nedges)
        return 0;
    for (int i = 0; i < a->nboxes; i++) {
        const mmm_msg_frame_box_t *p = &a->boxes[i], *q = &b->boxes[i];
        if (p->x_px != q->x_px || p->y_px != q->y_px || p->w_px != q->w_px ||
            p->h_px != q->h_px || p->score != q->score || p->class_id != q->class_id)
            return 0;
    }
    for (int i = 0; i < a->nedges; i++) {
        const mmm_msg_edge_t *p = &a->edges[i], *q = &b->edges[i];
        if (p->track_id != q->track_id || p->box_index != q->box_index ||
            p->weight != q->weight || p->x_px != q->x_px || p->y_px != q->y_px)
            return 0;
    }
    return 1;
}

/* Runs the file:// reference and the live replay of `log`; returns 0 when skipped. */
static int replay_and_compare(const char *name, const char *log, int ncamera,
                              const char *mapper_args)
{
    const char *why = NULL;
    if (!mmm_test_netns_ok(&why)) {
        print_message("skip: %s\n", why);
        return 0;
    }
    if (mmm_test_sh("command -v lcm-logplayer >/dev/null && command -v lcm-logger >/dev/null")) {
        print_message("skip: lcm-logplayer / lcm-logger not installed\n");
        return 0;
    }
    const char *tmp = mmm_test_tmp_dir(), *bin = mmm_test_bin_dir();
    char ref[1200], live[1200], sh[1200];
    snprintf(ref, sizeof ref, "%s/%s_ref.lcmlog", tmp, name);
    snprintf(live, sizeof live, "%s/%s_live.lcmlog", tmp, name);
    snprintf(sh, sizeof sh, "%s/%s_live.sh", tmp, name);
    assert_int_equal(mmm_test_sh("'%s/mmm-mapper' --lcm-url 'file://%s?speed=0' "
                                 "--out-url 'file://%s?mode=w' %s -q > '%s/%s_ref.json'",
                                 bin, log, ref, mapper_args, tmp, name),
                     0);
    FILE *f = fopen(sh, "w");
    assert_non_null(f);
    fprintf(f,
            "ip link set lo up || exit 1\n"
            "ip route add 224.0.0.0/4 dev lo || exit 1\n"
            "URL='udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304'\n"
            "lcm-logger -f -c 'MMM_.*' --lcm-url=\"$URL\" '%s' >/dev/null 2>&1 &\n"
            "LOGGER=$!\n"
            "trap 'kill -INT $LOGGER 2>/dev/null; kill -INT $MAPPER 2>/dev/null' EXIT\n"
            "'%s/mmm-mapper' --lcm-url \"$URL\" --lcm-queue 100000 %s -q > '%s/%s_live.json' &\n"
            "MAPPER=$!\n"
            "sleep 1.5\n"
            "lcm-logplayer -s 1 --lcm-url=\"$URL\" '%s' || exit 1\n"
            "sleep 2\n"
            "kill -INT $MAPPER\n"
            "wait $MAPPER\n"
            "RC=$?\n"
            "sleep 1\n"
            "kill -INT $LOGGER\n"
            "wait $LOGGER\n"
            "trap - EXIT\n"
            "exit $RC\n",
            live, bin, mapper_args, tmp, name, log);
    fclose(f);
    assert_int_equal(mmm_test_sh("unshare -n sh '%s'", sh), 0);

    edges_log_t r, l;
    read_edges(ref, &r);
    read_edges(live, &l);
    assert_int_equal(r.n, ncamera);
    assert_int_equal(r.dropped, 0);
    assert_true(l.nstatus >= 1);
    print_message("%s: file:// %d frames; live udpm %d frames, %lld frames in, %lld dropped "
                  "(counted), %d MMM_STATUS\n",
                  name, r.n, l.n, (long long)l.frames_in, (long long)l.dropped, l.nstatus);
    assert_int_equal(l.frames_in, ncamera); /* LCM itself lost nothing */
    /* frame for frame: */
    int first_missing = -1, equal = 0, j = 0;
    for (int i = 0; i < r.n; i++) {
        if (j < l.n && l.e[j].frame_index == r.e[i].frame_index) {
            if (first_missing < 0) {
                if (!same_frame(&l.e[j], &r.e[i]))
                    fail_msg("%s: frame %lld differs between live and file://", name,
                             (long long)r.e[i].frame_index);
                equal++;
            }
            j++;
        } else if (first_missing < 0) {
            first_missing = i;
        }
    }
    assert_int_equal(j, l.n); /* live produced no frame the reference lacks */
    int missing = r.n - l.n;
    print_message("%s: %d frames equal field for field, %d missing (first at %d)\n", name,
                  equal, missing, first_missing);
    assert_int_equal(missing, (int)l.dropped); /* a missing frame only where counted */
    if (missing == 0)
        assert_int_equal(equal, r.n);
    free_edges(&r);
    free_edges(&l);
    return 1;
}

static void test_mapper_replay_synthetic_equals_file(void **state)
{
    (void)state;
    const char *tmp = mmm_test_tmp_dir();
    char log[1200];
    snprintf(log, sizeof log, "%s/synth_in.lcmlog", tmp);
    const uint32_t W = 320, H = 240, TW = 1400, TH = 1000;
    uint8_t *tex = fx_texture(TW, TH, 5), *pix = malloc((size_t)W * H * 3);
    int cap = (int)(W * H * 4 + 4096);
    uint8_t *msg = malloc((size_t)cap);
    lcm_eventlog_t *lg = lcm_eventlog_create(log, "w");
    assert_non_null(lg);
    const int N = 60;
    for (int t = 0; t < N; t++) { /* 15 Hz */
        int64_t u = 1700000000000000LL + (int64_t)t * 66666;
        fx_crop(tex, TW, 30 + 3u * (uint32_t)t, 40 + (uint32_t)t, W, H, 3, pix);
        mmm_img_u8_t v = {W, H, W * 3, 3, pix};
        uint8_t *jpg = NULL;
        size_t jl = 0;
        assert_int_equal(mmm_cv_encode(&v, ".jpg", 90, &jpg, &jl), MMM_OK);
        int n = fx_camera(u, (int32_t)W, (int32_t)H, 0, 1196444237, jpg, (int32_t)jl, msg, cap);
        free(jpg);
        fx_log_write(lg, u, "CAMERA", msg, n);
        float box[10] = {40, 30, 120, 90, 0.9f, 150, 100, 140, 120, 0.5f};
        n = fx_boxes(u, t, box, 2, msg, cap);
        fx_log_write(lg, u + 1, "BOXES", msg, n);
        n = fx_pose(u, t, 0.4 * t, 0.4 * t, 0, 0, msg, cap);
        fx_log_write(lg, u + 2, "POSE", msg, n);
    }
    lcm_eventlog_destroy(lg);
    free(tex);
    free(pix);
    free(msg);
    if (!replay_and_compare("synth", log, N,
                            "--detector lcm --set max_width_px=320 --set max_height_px=240 "
                            "--set max_tracks=400 --set queue_len=64"))
        skip();
}

static void test_mapper_replay_gardens_point_equals_file(void **state)
{
    (void)state;
    const char *data = mmm_test_data_dir();
    char imp[1200], dir[1200], log[1200];
    snprintf(imp, sizeof imp, "%s/mmm-import", mmm_test_bin_dir());
    struct stat st;
    if (!data) {
        print_message("skip: ../shared/data absent\n");
        skip();
    }
    snprintf(dir, sizeof dir, "%s/gardens_point/day_left", data);
    if (stat(dir, &st) != 0 || stat(imp, &st) != 0) {
        print_message("skip: %s or the built mmm-import is absent\n", dir);
        skip();
    }
    snprintf(log, sizeof log, "%s/gp_day_left.lcmlog", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("'%s' folder --images '%s' --fps 10 -o '%s' -q >/dev/null",
                                 imp, dir, log),
                     0);
    if (!replay_and_compare("gardens_day_left", log, 200,
                            "--detector none --set queue_len=32 --set max_width_px=960 "
                            "--set max_height_px=540"))
        skip();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mapper_replay_synthetic_equals_file),
        cmocka_unit_test(test_mapper_replay_gardens_point_equals_file),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
