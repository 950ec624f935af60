/* test_offline_files: corrupt offline inputs given to the real mmm-segment binary. A log with
 * nothing usable (garbage, a foreign type on MMM_EDGES, inconsistent counts) exits 1 with the
 * offset in the error and leaves no output (nor temp) file; a log whose tail is cut
 * mid-event is used up to its last complete event with a warning naming the offset; a
 * truncated map file is refused (exit 1). Logs are written here with lcm_eventlog. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>
#include <lcm/eventlog.h>

#include "mmm_msg_edges_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_test.h"
#include "mmm_test_log.h"

/* n edges_t messages: 3 boxes, 6 edges each, moving along x */
static void of_edges_log(const char *path, int n)
{
    lcm_eventlog_t *ev = lcm_eventlog_create(path, "w");
    assert_non_null(ev);
    static uint8_t buf[8192];
    for (int i = 0; i < n; i++) {
        mmm_msg_frame_box_t boxes[3];
        mmm_msg_edge_t edges[6];
        memset(boxes, 0, sizeof boxes);
        memset(edges, 0, sizeof edges);
        for (int b = 0; b < 3; b++) {
            boxes[b].box_id = (int64_t)i * 3 + b;
            boxes[b].x_px = 10.0f + 50.0f * b;
            boxes[b].y_px = 20.0f;
            boxes[b].w_px = 40.0f;
            boxes[b].h_px = 40.0f;
            boxes[b].score = 0.9f;
            boxes[b].class_id = b;
        }
        for (int k = 0; k < 6; k++) {
            edges[k].track_id = k;
            edges[k].box_index = k / 2;
            edges[k].weight = 0.5f;
            edges[k].x_px = 20.0f + 50.0f * (k / 2);
            edges[k].y_px = 30.0f;
        }
        mmm_msg_edges_t m;
        memset(&m, 0, sizeof m);
        m.utime = 1000000 + i * 100000;
        m.seq = i;
        m.frame_index = i;
        m.width_px = 320;
        m.height_px = 240;
        m.x_m = 0.1 * i;
        m.pose_valid = 1;
        m.ntracks_live = 6;
        m.nboxes = 3;
        m.boxes = boxes;
        m.nedges = 6;
        m.edges = edges;
        int len = mmm_msg_edges_t_encode(buf, 0, sizeof buf, &m);
        assert_true(len > 0);
        mmm_test_log_event(ev, m.utime, "MMM_EDGES", buf, len);
    }
    lcm_eventlog_destroy(ev);
}

/* Run mmm-segment --edges log -o outdir/map; returns its exit code; stderr into errf. */
static int of_segment(const char *log, const char *outdir, const char *errf)
{
    return mmm_test_sh("'%s/mmm-segment' --edges '%s' -o '%s/map.bin' --no-baselines --allow-empty -q "
                       ">/dev/null 2>'%s'", mmm_test_bin_dir(), log, outdir, errf);
}

static void of_paths(const char *name, char *log, char *dir, char *err, size_t cap)
{
    const char *tmp = mmm_test_tmp_dir();
    snprintf(log, cap, "%s/%s.lcmlog", tmp, name);
    snprintf(dir, cap, "%s/%s.out", tmp, name);
    snprintf(err, cap, "%s/%s.stderr", tmp, name);
    mkdir(dir, 0755);
}

static void of_expect_refused(const char *name, const char *log, const char *dir,
                              const char *err)
{
    int rc = of_segment(log, dir, err);
    printf("%-24s exit %d, offset named: %s, output left: %s\n", name, rc,
           mmm_test_file_has(err, "offset") ? "yes" : "no", mmm_test_dir_empty(dir) ? "no" : "YES");
    assert_int_equal(rc, 1);
    assert_true(mmm_test_file_has(err, "offset"));
    assert_true(mmm_test_dir_empty(dir));
}

static void test_offline_files_garbage_log_refused_with_offset(void **state)
{
    (void)state;
    char log[1024], dir[1024], err[1024];
    of_paths("garbage", log, dir, err, sizeof log);
    FILE *f = fopen(log, "wb");
    assert_non_null(f);
    uint32_t s = 99;
    for (int i = 0; i < 20000; i++) {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        fputc((int)(s >> 24), f);
    }
    fclose(f);
    of_expect_refused("garbage", log, dir, err);
}

static void test_offline_files_foreign_type_refused_with_offset(void **state)
{
    (void)state;
    char log[1024], dir[1024], err[1024];
    of_paths("foreign", log, dir, err, sizeof log);
    lcm_eventlog_t *ev = lcm_eventlog_create(log, "w");
    assert_non_null(ev);
    uint8_t buf[256];
    for (int i = 0; i < 5; i++) {
        mmm_msg_pose_t p = {1000 + i, i, 0, 0, 0, 0};
        int n = mmm_msg_pose_t_encode(buf, 0, sizeof buf, &p);
        mmm_test_log_event(ev, 1000 + i, "MMM_EDGES", buf, n); /* a pose where edges belong */
    }
    lcm_eventlog_destroy(ev);
    of_expect_refused("foreign type", log, dir, err);
}

static void test_offline_files_inconsistent_counts_refused_with_offset(void **state)
{
    (void)state;
    char log[1024], dir[1024], err[1024], good[1024];
    of_paths("counts", log, dir, err, sizeof log);
    snprintf(good, sizeof good, "%s/counts_src.lcmlog", mmm_test_tmp_dir());
    of_edges_log(good, 3);
    /* rewrite every event with nboxes (byte 77 of the message) set to 1e6 and -5 */
    lcm_eventlog_t *in = lcm_eventlog_create(good, "r"), *out = lcm_eventlog_create(log, "w");
    assert_non_null(in);
    assert_non_null(out);
    lcm_eventlog_event_t *e;
    int k = 0;
    while ((e = lcm_eventlog_read_next_event(in)) != NULL) {
        uint8_t *d = e->data;
        int32_t v = k++ % 2 ? -5 : 1000000;
        for (int b = 3; b >= 0; b--, v = (int32_t)((uint32_t)v >> 8))
            d[77 + b] = (uint8_t)v;
        mmm_test_log_event(out, e->timestamp, e->channel, e->data, e->datalen);
        lcm_eventlog_free_event(e);
    }
    lcm_eventlog_destroy(in);
    lcm_eventlog_destroy(out);
    of_expect_refused("inconsistent counts", log, dir, err);
}

static void test_offline_files_cut_tail_used_with_warning(void **state)
{
    (void)state;
    char log[1024], dir[1024], err[1024];
    of_paths("cut", log, dir, err, sizeof log);
    of_edges_log(log, 6);
    struct stat sb;
    assert_int_equal(stat(log, &sb), 0);
    assert_int_equal(truncate(log, sb.st_size - 100), 0); /* the last event loses its tail */
    int rc = of_segment(log, dir, err);
    printf("%-24s exit %d, warning names offset: %s\n", "cut tail", rc,
           mmm_test_file_has(err, "cut at offset") ? "yes" : "no");
    assert_int_equal(rc, 0);
    assert_true(mmm_test_file_has(err, "cut at offset"));
    assert_true(mmm_test_file_has(err, "after 5 complete events"));
}

static void test_offline_files_truncated_map_refused(void **state)
{
    (void)state;
    char log[1024], dir[1024], err[1024], map[1200], cut[1200];
    of_paths("map", log, dir, err, sizeof log);
    of_edges_log(log, 8);
    assert_int_equal(of_segment(log, dir, err), 0);
    snprintf(map, sizeof map, "%s/map.bin", dir);
    snprintf(cut, sizeof cut, "%s/cut.bin", mmm_test_tmp_dir());
    struct stat sb;
    assert_int_equal(stat(map, &sb), 0);
    int refused = 0;
    for (int drop = 1; drop < sb.st_size; drop = drop * 2 + 1) {
        assert_int_equal(mmm_test_sh("head -c %lld '%s' > '%s'", (long long)sb.st_size - drop,
                                     map, cut), 0);
        int rc = mmm_test_sh("'%s/mmm-segment' --compare '%s' '%s' >/dev/null 2>'%s'",
                             mmm_test_bin_dir(), map, cut, err);
        assert_int_equal(rc, 1);
        refused++;
    }
    printf("%-24s %d truncations, all refused (exit 1)\n", "truncated map", refused);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_offline_files_garbage_log_refused_with_offset),
        cmocka_unit_test(test_offline_files_foreign_type_refused_with_offset),
        cmocka_unit_test(test_offline_files_inconsistent_counts_refused_with_offset),
        cmocka_unit_test(test_offline_files_cut_tail_used_with_warning),
        cmocka_unit_test(test_offline_files_truncated_map_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
