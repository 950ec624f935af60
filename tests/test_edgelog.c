/* test_edgelog: streaming MMM_EDGES logs (offline/mmm_edgelog.h). */
#include "mmm_test.h"

#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mmm_edgelog.h"
#include "seg_fixture.h"

typedef struct logcap {
    char last[512];
    int warnings;
    char all[4096];
} logcap_t;

static void cap_log(void *user, int level, const char *msg)
{
    logcap_t *c = user;
    if (level <= MMM_LOG_WARN)
        c->warnings++;
    snprintf(c->last, sizeof c->last, "%s", msg);
    size_t n = strlen(c->all);
    snprintf(c->all + n, sizeof c->all - n, "%s\n", msg);
}

static void path_in_tmp(char *out, size_t n, const char *name)
{
    snprintf(out, n, "%s/%s", mmm_test_tmp_dir(), name);
}

static long file_size(const char *p)
{
    struct stat sb;
    return stat(p, &sb) == 0 ? (long)sb.st_size : -1;
}

/* Read everything; returns the number of messages, fills seqs[] (cap 64). */
static int read_all(const char *path, logcap_t *cap, mmm_edgelog_stats_t *st, int64_t *seqs)
{
    mmm_edgelog_t *r = NULL;
    assert_int_equal(mmm_edgelog_open(path, NULL, cap_log, cap, &r), MMM_OK);
    const mmm_msg_edges_t *m;
    int n = 0;
    mmm_status_t s;
    while ((s = mmm_edgelog_next(r, &m, NULL)) == MMM_OK) {
        if (seqs && n < 64)
            seqs[n] = m->seq;
        n++;
    }
    assert_int_equal(s, MMM_E_EOF);
    *st = *mmm_edgelog_stats(r);
    mmm_edgelog_destroy(r);
    return n;
}

static void test_edgelog_reads_every_message(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "clean.lcmlog");
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 12;
    assert_int_equal(seg_fix_write(&f, p), 0);
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    int64_t seqs[64];
    assert_int_equal(read_all(p, &cap, &st, seqs), 12);
    for (int i = 0; i < 12; i++)
        assert_int_equal(seqs[i], i);
    assert_int_equal(st.edge_events, 12);
    assert_int_equal(st.truncated, 0);
    assert_int_equal(st.seq_gaps, 0);
    assert_int_equal(st.end_offset, file_size(p));
    assert_int_equal(cap.warnings, 0);
}

static void test_edgelog_message_content_round_trips(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "content.lcmlog");
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 3;
    assert_int_equal(seg_fix_write(&f, p), 0);
    mmm_msg_frame_box_t boxes[16];
    mmm_msg_edge_t edges[256];
    mmm_msg_edges_t want;
    seg_fix_frame(&f, 1, &want, boxes, edges);
    mmm_edgelog_t *r = NULL;
    assert_int_equal(mmm_edgelog_open(p, "MMM_EDGES", NULL, NULL, &r), MMM_OK);
    const mmm_msg_edges_t *m;
    int64_t off0 = -1, off1 = -1;
    assert_int_equal(mmm_edgelog_next(r, &m, &off0), MMM_OK);
    assert_int_equal(mmm_edgelog_next(r, &m, &off1), MMM_OK);
    assert_int_equal(off0, 0);
    assert_true(off1 > off0);
    assert_int_equal(m->utime, want.utime);
    assert_int_equal(m->nboxes, want.nboxes);
    assert_int_equal(m->nedges, want.nedges);
    for (int k = 0; k < m->nedges; k++) {
        assert_int_equal(m->edges[k].track_id, want.edges[k].track_id);
        MMM_ASSERT_NEAR(m->edges[k].weight, want.edges[k].weight, 0);
    }
    mmm_edgelog_destroy(r);
}

static void test_edgelog_truncated_log_used_up_to_last_complete_event(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "cut.lcmlog");
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 5;
    assert_int_equal(seg_fix_write(&f, p), 0);
    long full = file_size(p);
    /* size after 4 complete events: write a 4-frame log */
    char p4[512];
    path_in_tmp(p4, sizeof p4, "cut4.lcmlog");
    f.nframes = 4;
    assert_int_equal(seg_fix_write(&f, p4), 0);
    long four = file_size(p4);
    assert_true(four > 0 && full > four);
    /* before: 5 events; after the cut: 4 events + half of the 5th */
    long cut = four + (full - four) / 2;
    assert_int_equal(truncate(p, cut), 0);
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    assert_int_equal(read_all(p, &cap, &st, NULL), 4);
    assert_int_equal(st.truncated, 1);
    assert_int_equal(st.end_offset, four);
    assert_int_equal(st.file_bytes, cut);
    char want[64];
    snprintf(want, sizeof want, "offset %ld", four);
    assert_non_null(strstr(cap.last, want));
    assert_non_null(strstr(cap.last, p));
}

static void test_edgelog_cut_inside_header_is_truncated(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "cuthdr.lcmlog");
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 2;
    assert_int_equal(seg_fix_write(&f, p), 0);
    char p1[512];
    path_in_tmp(p1, sizeof p1, "cuthdr1.lcmlog");
    f.nframes = 1;
    assert_int_equal(seg_fix_write(&f, p1), 0);
    long one = file_size(p1);
    assert_int_equal(truncate(p, one + 10), 0); /* inside the 2nd event's header */
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    assert_int_equal(read_all(p, &cap, &st, NULL), 1);
    assert_int_equal(st.truncated, 1);
    assert_int_equal(st.end_offset, one);
}

static void test_edgelog_seq_gap_is_reported(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "gap.lcmlog");
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 6;
    f.seq_gap_at = 3; /* seqs 0 1 2 6 7 8 */
    assert_int_equal(seg_fix_write(&f, p), 0);
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    int64_t seqs[64];
    assert_int_equal(read_all(p, &cap, &st, seqs), 6);
    assert_int_equal(seqs[3], 6);
    assert_int_equal(st.seq_gaps, 1);
    assert_int_equal(st.seq_missing, 3);
    assert_int_equal(st.truncated, 0);
    assert_int_equal(cap.warnings, 1);
    assert_non_null(strstr(cap.last, "gap"));
}

static void test_edgelog_skips_other_channels_and_bad_events(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "mixed.lcmlog");
    lcm_eventlog_t *log = lcm_eventlog_create(p, "w");
    assert_non_null(log);
    seg_fix_t f;
    seg_fix_default(&f);
    mmm_msg_frame_box_t boxes[16];
    mmm_msg_edge_t edges[256];
    mmm_msg_edges_t m;
    seg_fix_frame(&f, 0, &m, boxes, edges);
    assert_int_equal(seg_write_msg(log, "MMM_EDGES", 1, &m), 0);
    assert_int_equal(seg_write_msg(log, "OTHER", 2, &m), 0);
    /* garbage on the edges channel */
    uint8_t junk[40];
    memset(junk, 0x5a, sizeof junk);
    lcm_eventlog_event_t ev;
    memset(&ev, 0, sizeof ev);
    ev.timestamp = 3;
    ev.channel = (char *)"MMM_EDGES";
    ev.channellen = 9;
    ev.data = junk;
    ev.datalen = sizeof junk;
    assert_int_equal(lcm_eventlog_write_event(log, &ev), 0);
    seg_fix_frame(&f, 1, &m, boxes, edges);
    assert_int_equal(seg_write_msg(log, "MMM_EDGES", 4, &m), 0);
    /* an exact repeat of the previous message is dropped */
    assert_int_equal(seg_write_msg(log, "MMM_EDGES", 5, &m), 0);
    lcm_eventlog_destroy(log);
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    assert_int_equal(read_all(p, &cap, &st, NULL), 2);
    assert_int_equal(st.events, 5);
    assert_int_equal(st.other_events, 1);
    assert_int_equal(st.decode_errors, 1);
    assert_int_equal(st.duplicates, 1);
    assert_true(st.first_error_offset > 0);
    assert_int_equal(st.truncated, 0);
}

static void test_edgelog_open_rejects_missing_file_and_bad_args(void **state)
{
    (void)state;
    mmm_edgelog_t *r = NULL;
    logcap_t cap = {{0}, 0, {0}};
    assert_int_equal(mmm_edgelog_open("/nonexistent/x.lcmlog", NULL, cap_log, &cap, &r), MMM_E_IO);
    assert_null(r);
    assert_non_null(strstr(cap.last, "/nonexistent/x.lcmlog"));
    assert_int_equal(mmm_edgelog_open(NULL, NULL, NULL, NULL, &r), MMM_E_INVAL);
    assert_int_equal(mmm_edgelog_open("/tmp", "", NULL, NULL, &r), MMM_E_INVAL);
    assert_int_equal(mmm_edgelog_open("/tmp", NULL, NULL, NULL, &r), MMM_E_IO); /* a folder */
}

static void test_edgelog_empty_file_is_a_clean_end(void **state)
{
    (void)state;
    char p[512];
    path_in_tmp(p, sizeof p, "empty.lcmlog");
    FILE *fp = fopen(p, "wb");
    assert_non_null(fp);
    fclose(fp);
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    assert_int_equal(read_all(p, &cap, &st, NULL), 0);
    assert_int_equal(st.truncated, 0);
    assert_int_equal(st.end_offset, 0);
}

static void test_edgelog_garbage_between_events_is_skipped_and_reported(void **state)
{
    (void)state;
    char p2[512], p1[512], pt[512], p[512];
    path_in_tmp(p2, sizeof p2, "g_e01.lcmlog");
    path_in_tmp(p1, sizeof p1, "g_e0.lcmlog");
    path_in_tmp(pt, sizeof pt, "g_e23.lcmlog");
    path_in_tmp(p, sizeof p, "garbage.lcmlog");
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 2;
    assert_int_equal(seg_fix_write(&f, p2), 0);
    f.nframes = 1;
    assert_int_equal(seg_fix_write(&f, p1), 0);
    long e0_end = file_size(p1), two = file_size(p2);
    lcm_eventlog_t *log = lcm_eventlog_create(pt, "w");
    mmm_msg_frame_box_t boxes[16];
    mmm_msg_edge_t edges[256];
    for (uint32_t i = 2; i < 4; i++) {
        mmm_msg_edges_t m;
        seg_fix_frame(&f, i, &m, boxes, edges);
        assert_int_equal(seg_write_msg(log, "MMM_EDGES", m.utime, &m), 0);
    }
    lcm_eventlog_destroy(log);
    /* [e0 e1] + 50 junk bytes + [e2 e3]: LCM refuses e1 (no sync word after it), the reader
     * resynchronises at e2 */
    assert_int_equal(mmm_test_sh("cat %s > %s && head -c 50 /dev/zero | tr '\\0' 'J' >> %s && "
                                 "cat %s >> %s", p2, p, p, pt, p), 0);
    logcap_t cap = {{0}, 0, {0}};
    mmm_edgelog_stats_t st;
    int64_t seqs[64];
    assert_int_equal(read_all(p, &cap, &st, seqs), 3);
    assert_int_equal(seqs[0], 0);
    assert_int_equal(seqs[1], 2);
    assert_int_equal(seqs[2], 3);
    assert_int_equal(st.skipped_bytes, (uint64_t)(two - e0_end + 50));
    assert_int_equal(st.truncated, 0);
    assert_int_equal(st.seq_gaps, 1);
    assert_int_equal(st.end_offset, file_size(p));
    char want[96];
    snprintf(want, sizeof want, "corrupt data at offset %ld", e0_end);
    assert_non_null(strstr(cap.all, want));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_edgelog_reads_every_message),
        cmocka_unit_test(test_edgelog_message_content_round_trips),
        cmocka_unit_test(test_edgelog_truncated_log_used_up_to_last_complete_event),
        cmocka_unit_test(test_edgelog_cut_inside_header_is_truncated),
        cmocka_unit_test(test_edgelog_seq_gap_is_reported),
        cmocka_unit_test(test_edgelog_skips_other_channels_and_bad_events),
        cmocka_unit_test(test_edgelog_open_rejects_missing_file_and_bad_args),
        cmocka_unit_test(test_edgelog_empty_file_is_a_clean_end),
        cmocka_unit_test(test_edgelog_garbage_between_events_is_skipped_and_reported),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
