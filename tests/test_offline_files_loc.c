/* test_offline_files_loc: corrupt offline inputs given to the real mmm-localize (file://
 * input) and mmm-eval binaries. A map file that is garbage, truncated (every cut tried), of a
 * foreign type (an LCM log) or has inconsistent counts (valid header and CRC), and a
 * camera/query log that is garbage or carries a foreign type on CAMERA: exit 1, an error that
 * names the file and the offset, and no output left behind (mmm-localize --out-url file://,
 * mmm-eval --report DIR: the directory stays empty, no temp file either). A log whose tail is
 * cut mid-event is used up to its last complete event, with a warning naming the offset.
 * Map: the hand-made map of tests/mmm_loc_fixture.h; logs are written here with lcm_eventlog.
 * Prints a table case -> program -> exit -> first error/warning line. */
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

#include "mmm_crc32.h"
#include "mmm_loc_fixture.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_map_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_test.h"
#include "mmm_test_log.h"

#define OL_PATH 1200

typedef struct ol_state {
    lf_map_t f;
    char map[OL_PATH];   /* a valid map */
    char query[OL_PATH]; /* a valid query log: the map's frames with POSE and POSE_GT */
} ol_state_t;

/* Query log: per map image i, POSE and POSE_GT at s = i m, then the image as GRAY on CAMERA.
 * With foreign_camera, CAMERA carries pose_t messages instead. */
static void ol_query_log(const ol_state_t *s, const char *path, int foreign_camera)
{
    lcm_eventlog_t *ev = lcm_eventlog_create(path, "w");
    assert_non_null(ev);
    static uint8_t buf[LF_W * LF_H + 1024];
    for (int i = 0; i < LF_NIMG; i++) {
        int64_t ut = 2000000 + i * 100000;
        mmm_msg_pose_t p = {ut, i, (double)i, (double)i, 0, 0};
        int n = mmm_msg_pose_t_encode(buf, 0, sizeof buf, &p);
        assert_true(n > 0);
        mmm_test_log_event(ev, ut, "POSE", buf, n);
        mmm_test_log_event(ev, ut, "POSE_GT", buf, n);
        if (!foreign_camera) {
            mmm_msg_image_t im;
            memset(&im, 0, sizeof im);
            im.utime = ut;
            im.width = LF_W;
            im.height = LF_H;
            im.row_stride = LF_W;
            im.pixelformat = MMM_MSG_IMAGE_T_PIXEL_FORMAT_GRAY;
            im.size = LF_W * LF_H;
            im.data = (uint8_t *)s->f.img[i];
            n = mmm_msg_image_t_encode(buf, 0, sizeof buf, &im);
            assert_true(n > 0);
        }
        mmm_test_log_event(ev, ut, "CAMERA", buf, n);
    }
    lcm_eventlog_destroy(ev);
}

static void ol_garbage(const char *path, size_t n, uint32_t seed)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    for (size_t i = 0; i < n; i++) {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        fputc((int)(seed >> 24), f);
    }
    fclose(f);
}

/* A map file from an encoded map_t payload: header with magic, length and CRC (mmm_map.h). */
static void ol_map_file(const char *path, const uint8_t *payload, size_t n)
{
    uint8_t hdr[MMM_MAP_HEADER_BYTES] = {'M', 'M', 'M', 'M', 'A', 'P', 0, 1};
    uint64_t len = n;
    for (int i = 15; i >= 8; i--, len >>= 8)
        hdr[i] = (uint8_t)len;
    uint32_t crc = mmm_crc32(0, payload, n);
    for (int i = 19; i >= 16; i--, crc >>= 8)
        hdr[i] = (uint8_t)crc;
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(hdr, 1, sizeof hdr, f), sizeof hdr);
    assert_int_equal(fwrite(payload, 1, n, f), n);
    fclose(f);
}

static int ol_setup(void **state)
{
    static ol_state_t s;
    snprintf(s.map, sizeof s.map, "%s/ol_valid.map", mmm_test_tmp_dir());
    snprintf(s.query, sizeof s.query, "%s/ol_query.lcmlog", mmm_test_tmp_dir());
    if (lf_make_map(&s.f, s.map, 1.0) != 0)
        return -1;
    ol_query_log(&s, s.query, 0);
    *state = &s;
    return 0;
}

/* the first "error:" line of a file, else its first "warning:" line (for the table) */
static void ol_first_diag(const char *path, char *out, size_t cap)
{
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    char line[1024];
    out[0] = 0;
    int have_warning = 0;
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\n")] = 0;
        if (strstr(line, "error:")) {
            snprintf(out, cap, "%s", line);
            break;
        }
        if (!have_warning && strstr(line, "warning:")) {
            snprintf(out, cap, "%s", line);
            have_warning = 1;
        }
    }
    fclose(f);
}

typedef enum { OL_LOCALIZE, OL_EVAL } ol_prog_t;

/* Run a program on map + log with every output it has pointed into a fresh directory
 * out/<name>.<prog>; stderr to err, stdout to js. Returns the exit code. */
static int ol_run(ol_prog_t prog, const char *name, const char *map, const char *log,
                  const char *eval_vpc, char *dir, char *err, char *js)
{
    const char *tmp = mmm_test_tmp_dir(), *pn = prog == OL_LOCALIZE ? "localize" : "eval";
    snprintf(dir, OL_PATH, "%s/ol_%s.%s.out", tmp, name, pn);
    snprintf(err, OL_PATH, "%s/ol_%s.%s.stderr", tmp, name, pn);
    snprintf(js, OL_PATH, "%s/ol_%s.%s.stdout", tmp, name, pn);
    assert_int_equal(mmm_test_sh("rm -rf '%s' && mkdir -p '%s'", dir, dir), 0);
    if (prog == OL_LOCALIZE)
        return mmm_test_sh("'%s/mmm-localize' -q --map '%s' --lcm-url 'file://%s?speed=0' "
                           "--out-url 'file://%s/out.lcmlog?mode=w' > '%s' 2> '%s'",
                           mmm_test_bin_dir(), map, log, dir, js, err);
    return mmm_test_sh("'%s/mmm-eval' -q --map '%s' --query-log '%s' %s "
                       "--start-every-m 1 --run-length-m 2 --nms-m 1 --correct-m 1 --topx 1,2 "
                       "--chance-trials 5 --report '%s/report' > '%s' 2> '%s'",
                       mmm_test_bin_dir(), map, log, eval_vpc ? eval_vpc : "--vpc mmm-bow,index",
                       dir, js, err);
}

static const char *ol_pname(ol_prog_t p) { return p == OL_LOCALIZE ? "mmm-localize" : "mmm-eval"; }

/* exit 1, the error names the file and "offset", nothing left in the output directory */
static void ol_expect_refused_vpc(ol_prog_t prog, const char *name, const char *map,
                                  const char *log, const char *eval_vpc, const char *bad_file)
{
    char dir[OL_PATH], err[OL_PATH], js[OL_PATH], diag[1024];
    int rc = ol_run(prog, name, map, log, eval_vpc, dir, err, js);
    ol_first_diag(err, diag, sizeof diag);
    int names_file = mmm_test_file_has(err, bad_file), names_off = mmm_test_file_has(err, "offset");
    int empty = mmm_test_dir_empty(dir);
    printf("%-26s %-13s exit %d  %s%s\n", name, ol_pname(prog), rc, diag,
           empty ? "" : "  [OUTPUT LEFT]");
    assert_int_equal(rc, 1);
    assert_true(names_file);
    assert_true(names_off);
    assert_true(empty);
}

static void ol_expect_refused(ol_prog_t prog, const char *name, const char *map,
                              const char *log, const char *bad_file)
{
    ol_expect_refused_vpc(prog, name, map, log, NULL, bad_file);
}

static void test_offline_files_loc_garbage_map_refused(void **state)
{
    ol_state_t *s = *state;
    char bad[OL_PATH];
    snprintf(bad, sizeof bad, "%s/ol_garbage.map", mmm_test_tmp_dir());
    ol_garbage(bad, 4000, 7);
    ol_expect_refused(OL_LOCALIZE, "garbage map", bad, s->query, bad);
    ol_expect_refused(OL_EVAL, "garbage map", bad, s->query, bad);
}

static void test_offline_files_loc_truncated_map_always_refused(void **state)
{
    ol_state_t *s = *state;
    char cut[OL_PATH];
    snprintf(cut, sizeof cut, "%s/ol_cut.map", mmm_test_tmp_dir());
    struct stat sb;
    assert_int_equal(stat(s->map, &sb), 0);
    int n = 0;
    /* cuts 1, 9, 73, 585, ... bytes short of the end (arrays, counts, header), then empty */
    for (long long drop = 1;; drop = drop * 8 + 1) {
        long long keep = drop < (long long)sb.st_size ? (long long)sb.st_size - drop : 0;
        assert_int_equal(mmm_test_sh("head -c %lld '%s' > '%s'", keep, s->map, cut), 0);
        char name[64];
        snprintf(name, sizeof name, "truncated map (%lld B)", keep);
        ol_expect_refused(OL_LOCALIZE, name, cut, s->query, cut);
        ol_expect_refused(OL_EVAL, name, cut, s->query, cut);
        n++;
        if (keep == 0)
            break;
    }
    printf("%-26s %d truncations, each refused by both programs\n", "truncated map", n);
}

static void test_offline_files_loc_foreign_type_map_refused(void **state)
{
    ol_state_t *s = *state;
    /* an LCM log given as the map */
    ol_expect_refused(OL_LOCALIZE, "LCM log as map", s->query, s->query, s->query);
    ol_expect_refused(OL_EVAL, "LCM log as map", s->query, s->query, s->query);
    /* a pose_t payload behind a valid map header and CRC: foreign fingerprint */
    char bad[OL_PATH];
    snprintf(bad, sizeof bad, "%s/ol_pose_payload.map", mmm_test_tmp_dir());
    uint8_t buf[256];
    mmm_msg_pose_t p = {1, 2, 3, 4, 5, 6};
    int n = mmm_msg_pose_t_encode(buf, 0, sizeof buf, &p);
    assert_true(n > 0);
    ol_map_file(bad, buf, (size_t)n);
    ol_expect_refused(OL_LOCALIZE, "pose_t payload as map", bad, s->query, bad);
    ol_expect_refused(OL_EVAL, "pose_t payload as map", bad, s->query, bad);
}

/* map_t fields before image_nentries[0]: fingerprint 8, utime_created 8, format_version,
 * width, height 4 each, route_length_m, spacing_m 8 each, nimages 4, then 4 arrays of
 * nimages 8-byte values */
#define OL_NENTRIES0_AT (8 + 8 + 4 + 4 + 4 + 8 + 8 + 4 + LF_NIMG * 4 * 8)

static void test_offline_files_loc_inconsistent_counts_refused(void **state)
{
    ol_state_t *s = *state;
    static uint8_t buf[1 << 16];
    char bad[OL_PATH];
    /* image 0 claims 2 entries: the images then hold 5, nentries says 4 */
    int n = mmm_msg_map_t_encode(buf, 0, sizeof buf, &s->f.m);
    assert_true(n > OL_NENTRIES0_AT + 4);
    assert_int_equal(buf[OL_NENTRIES0_AT + 3], 1); /* before: image_nentries[0] = 1 */
    buf[OL_NENTRIES0_AT + 3] = 2;
    snprintf(bad, sizeof bad, "%s/ol_counts.map", mmm_test_tmp_dir());
    ol_map_file(bad, buf, (size_t)n);
    ol_expect_refused(OL_LOCALIZE, "entry counts disagree", bad, s->query, bad);
    ol_expect_refused(OL_EVAL, "entry counts disagree", bad, s->query, bad);
    /* the inverted file names image 77 of 5 */
    mmm_msg_map_t m = s->f.m;
    int32_t inv[LF_NCLS];
    memcpy(inv, s->f.inv, sizeof inv);
    inv[0] = 77;
    m.inv_images = inv;
    n = mmm_msg_map_t_encode(buf, 0, sizeof buf, &m);
    assert_true(n > 0);
    snprintf(bad, sizeof bad, "%s/ol_inv.map", mmm_test_tmp_dir());
    ol_map_file(bad, buf, (size_t)n);
    ol_expect_refused(OL_LOCALIZE, "inverted file out of range", bad, s->query, bad);
    ol_expect_refused(OL_EVAL, "inverted file out of range", bad, s->query, bad);
}

static void test_offline_files_loc_garbage_log_refused(void **state)
{
    ol_state_t *s = *state;
    char bad[OL_PATH];
    snprintf(bad, sizeof bad, "%s/ol_garbage.lcmlog", mmm_test_tmp_dir());
    ol_garbage(bad, 20000, 99);
    ol_expect_refused(OL_LOCALIZE, "garbage log", s->map, bad, bad);
    ol_expect_refused(OL_EVAL, "garbage log", s->map, bad, bad);
    /* as mmm-eval's --map-log (the BOW baseline builds its vocabulary from it) */
    char opt[OL_PATH + 64];
    snprintf(opt, sizeof opt, "--vpc bow --map-log '%s'", bad);
    ol_expect_refused_vpc(OL_EVAL, "garbage --map-log (bow)", s->map, s->query, opt, bad);
}

static void test_offline_files_loc_foreign_type_on_camera_refused(void **state)
{
    ol_state_t *s = *state;
    char bad[OL_PATH];
    snprintf(bad, sizeof bad, "%s/ol_foreign.lcmlog", mmm_test_tmp_dir());
    ol_query_log(s, bad, 1);
    ol_expect_refused(OL_LOCALIZE, "pose_t on CAMERA", s->map, bad, bad);
    ol_expect_refused(OL_EVAL, "pose_t on CAMERA", s->map, bad, bad);
}

/* A FIFO as file:// input: LCM 1.3.1's reader would silently drop every second event there,
 * so mmm-localize and mmm-mapper refuse it at start (exit 1, naming the path). */
static void test_offline_files_loc_fifo_input_refused(void **state)
{
    ol_state_t *s = *state;
    char fifo[OL_PATH], dir[OL_PATH], err[OL_PATH], js[OL_PATH];
    snprintf(fifo, sizeof fifo, "%s/ol_in.fifo", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("rm -f '%s' && mkfifo '%s'", fifo, fifo), 0);
    int rc = ol_run(OL_LOCALIZE, "fifo", s->map, fifo, NULL, dir, err, js);
    assert_int_equal(rc, 1);
    assert_true(mmm_test_file_has(err, "not a regular file"));
    assert_true(mmm_test_file_has(err, fifo));
    assert_true(mmm_test_dir_empty(dir));
    assert_int_equal(mmm_test_sh("'%s/mmm-mapper' --detector none --lcm-url 'file://%s?speed=0' "
                                 "--out-url 'file://%s/edges.lcmlog?mode=w' 2> '%s'",
                                 mmm_test_bin_dir(), fifo, dir, err),
                     1);
    assert_true(mmm_test_file_has(err, "not a regular file"));
    assert_true(mmm_test_dir_empty(dir));
    printf("%-26s %-13s exit 1  refused: not a regular file\n", "FIFO as file:// input",
           "both");
}

static void test_offline_files_loc_cut_tail_used_with_warning(void **state)
{
    ol_state_t *s = *state;
    char cut[OL_PATH];
    snprintf(cut, sizeof cut, "%s/ol_cut.lcmlog", mmm_test_tmp_dir());
    ol_query_log(s, cut, 0);
    struct stat sb;
    assert_int_equal(stat(cut, &sb), 0);
    /* the last event (image 4 on CAMERA, 76 kB) loses its last 1000 bytes */
    assert_int_equal(truncate(cut, sb.st_size - 1000), 0);
    for (int k = 0; k < 2; k++) {
        ol_prog_t prog = k ? OL_EVAL : OL_LOCALIZE;
        char dir[OL_PATH], err[OL_PATH], js[OL_PATH], diag[1024];
        int rc = ol_run(prog, "cut tail", s->map, cut, NULL, dir, err, js);
        ol_first_diag(err, diag, sizeof diag);
        printf("%-26s %-13s exit %d  %s\n", "log cut mid-event", ol_pname(prog), rc, diag);
        assert_int_equal(rc, 0);
        assert_true(mmm_test_file_has(err, cut));
        assert_true(mmm_test_file_has(err, "log cut at offset"));
        /* 4 complete frames of 5, each with POSE and POSE_GT, plus the last POSE, POSE_GT */
        assert_true(mmm_test_file_has(err, "after 14 complete events"));
        if (prog == OL_LOCALIZE) {
            assert_true(mmm_test_file_has(js, "\"frames_processed\":4,"));
        } else {
            assert_true(mmm_test_file_has(js, "4 frames, 0 unscored"));
            char p[OL_PATH + 32];
            snprintf(p, sizeof p, "%s/report/eval.json", dir);
            assert_int_equal(access(p, R_OK), 0);
        }
    }
}

/* mmm-eval scores only the frames a test run spans, but a classifier that keeps state from
 * frame to frame (mmm-bow / index with bg_frames) scores every frame, as on the robot; the
 * counts are in eval.json (frames_scored), with the class lookup's work (index_queries:
 * query descriptors looked up, index_candidates: class descriptors measured for them) */
static long long ol_json_count(const char *json, const char *method, const char *field)
{
    FILE *f = fopen(json, "r");
    assert_non_null(f);
    static char buf[1 << 16];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    char key[64], fk[64];
    snprintf(key, sizeof key, "{\"method\":\"%s\"", method);
    snprintf(fk, sizeof fk, "\"%s\":", field);
    const char *m = strstr(buf, key), *fs = m ? strstr(m, fk) : NULL;
    assert_non_null(fs);
    return atoll(fs + strlen(fk));
}

static int ol_frames_scored(const char *json, const char *method)
{
    return (int)ol_json_count(json, method, "frames_scored");
}

static void test_offline_files_loc_stateful_classifier_scores_every_frame(void **state)
{
    ol_state_t *s = *state;
    const char *tmp = mmm_test_tmp_dir();
    char cfg[OL_PATH], js[OL_PATH + 32];
    snprintf(cfg, sizeof cfg, "%s/ol_bg.conf", tmp);
    FILE *f = fopen(cfg, "w");
    assert_non_null(f);
    fprintf(f, "bg_frames = 2\n");
    fclose(f);
    /* runs of 1 m every 3 m on the 5-frame route: frame 2 lies in none */
    static const char *const variants[3] = {"", "--all-frames", "--config"};
    int scored[3][2];
    long long lookups[3], cands[3];
    for (int v = 0; v < 3; v++) {
        char dir[OL_PATH];
        snprintf(dir, sizeof dir, "%s/ol_state%d.out", tmp, v);
        int rc = mmm_test_sh("rm -rf '%s' && '%s/mmm-eval' -q --map '%s' --query-log '%s' "
                             "--vpc mmm-bow,index %s %s --start-every-m 3 --run-length-m 1 "
                             "--nms-m 1 --correct-m 1 --topx 1 --chance-trials 5 --report '%s' "
                             "> /dev/null 2>&1", dir, mmm_test_bin_dir(), s->map, s->query,
                             variants[v], v == 2 ? cfg : "", dir);
        assert_int_equal(rc, 0);
        snprintf(js, sizeof js, "%s/eval.json", dir);
        scored[v][0] = ol_frames_scored(js, "MMM-BOW");
        scored[v][1] = ol_frames_scored(js, "MMM-index");
        lookups[v] = ol_json_count(js, "MMM-BOW", "index_queries");
        cands[v] = ol_json_count(js, "MMM-BOW", "index_candidates");
        /* the default lookup is the multi-index hash: each scored frame looks its ORB
         * descriptors up, and each lookup measures at least one and at most every class
         * descriptor of the map */
        assert_true(lookups[v] >= scored[v][0]);
        assert_int_equal(ol_json_count(js, "MMM-index", "index_queries"), lookups[v]);
        assert_true(cands[v] >= lookups[v] && cands[v] <= lookups[v] * s->f.m.ndesc);
        printf("%-14s frames scored: MMM-BOW %d, MMM-index %d of %d\n",
               v == 2 ? "bg_frames = 2" : v ? "--all-frames" : "default", scored[v][0],
               scored[v][1], LF_NIMG);
    }
    assert_true(scored[0][0] > 0 && scored[0][0] < LF_NIMG); /* only the runs' frames */
    assert_int_equal(scored[0][1], scored[0][0]);
    for (int v = 1; v < 3; v++)
        for (int k = 0; k < 2; k++)
            assert_int_equal(scored[v][k], LF_NIMG);
    assert_true(lookups[1] > lookups[0]); /* every frame looks up more than the runs' */
}

/* mmm-diag on the fixture (4 of its 5 map images hold a class): the three tables, the JSON
 * and one route PNG per classifier; a garbage map is refused naming the file */
static void test_offline_files_loc_diag_tables_and_pictures(void **state)
{
    ol_state_t *s = *state;
    char dir[OL_PATH], js[OL_PATH], err[OL_PATH], p[OL_PATH + 32];
    snprintf(dir, sizeof dir, "%s/ol_diag.out", mmm_test_tmp_dir());
    snprintf(js, sizeof js, "%s/ol_diag.stdout", mmm_test_tmp_dir());
    snprintf(err, sizeof err, "%s/ol_diag.stderr", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("rm -rf '%s'", dir), 0);
    int rc = mmm_test_sh("'%s/mmm-diag' -q --map '%s' --query-log '%s' --vpc mmm-bow,index "
                         "--start-every-m 1 --run-length-m 2 --nms-m 1 --correct-m 1 --topx 1,2 "
                         "--out '%s' > '%s' 2> '%s'", mmm_test_bin_dir(), s->map, s->query, dir,
                         js, err);
    assert_int_equal(rc, 0);
    assert_true(mmm_test_file_has(js, "map_images_with_class   80.0 %  (4 of 5)"));
    assert_true(mmm_test_file_has(js, "# recognition"));
    assert_true(mmm_test_file_has(js, "oracle"));
    assert_true(mmm_test_file_has(js, "mmm-bow+gate"));
    assert_true(mmm_test_file_has(js, "index+gate"));
    snprintf(p, sizeof p, "%s/diag.json", dir);
    assert_true(mmm_test_file_has(p, "\"oracle\":["));
    snprintf(p, sizeof p, "%s/route_mmm-bow.png", dir);
    assert_int_equal(access(p, R_OK), 0);
    snprintf(p, sizeof p, "%s/route_index.png", dir);
    assert_int_equal(access(p, R_OK), 0);
    char bad[OL_PATH];
    snprintf(bad, sizeof bad, "%s/ol_diag_garbage.map", mmm_test_tmp_dir());
    assert_int_equal(mmm_test_sh("head -c 5000 /dev/urandom > '%s'", bad), 0);
    rc = mmm_test_sh("'%s/mmm-diag' -q --map '%s' --query-log '%s' > /dev/null 2> '%s'",
                     mmm_test_bin_dir(), bad, s->query, err);
    assert_int_equal(rc, 1);
    assert_true(mmm_test_file_has(err, bad));
    assert_int_equal(mmm_test_sh("'%s/mmm-diag' --query-log x > /dev/null 2>&1",
                                 mmm_test_bin_dir()), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_offline_files_loc_garbage_map_refused),
        cmocka_unit_test(test_offline_files_loc_truncated_map_always_refused),
        cmocka_unit_test(test_offline_files_loc_foreign_type_map_refused),
        cmocka_unit_test(test_offline_files_loc_inconsistent_counts_refused),
        cmocka_unit_test(test_offline_files_loc_garbage_log_refused),
        cmocka_unit_test(test_offline_files_loc_foreign_type_on_camera_refused),
        cmocka_unit_test(test_offline_files_loc_cut_tail_used_with_warning),
        cmocka_unit_test(test_offline_files_loc_fifo_input_refused),
        cmocka_unit_test(test_offline_files_loc_diag_tables_and_pictures),
        cmocka_unit_test(test_offline_files_loc_stateful_classifier_scores_every_frame),
    };
    return cmocka_run_group_tests(tests, ol_setup, NULL);
}
