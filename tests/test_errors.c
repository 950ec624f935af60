/* test_errors: every program's failure paths, driven from one table (issue 17). Each row runs
 * a real mmm-* binary on a bad input (bad option, missing file, truncated or corrupt file, a
 * map with no class, a run nothing can be scored on, ...) and checks that it exits with the
 * code the row expects (never 0), that every "error:" line on stderr gives a reason (text
 * after "error:"), and that stderr names what was wrong (the file, option or figure the row
 * names). Prints one line per row and the number of paths driven. The inputs are made here:
 * a hand-made map (tests/mmm_loc_fixture.h), an MMM_EDGES log whose segments give no class
 * (written with lcm_eventlog), a 64 x 32 query log from mmm-synth, and garbage / empty / cut
 * copies. */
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

#include "mmm_loc_fixture.h"
#include "mmm_loctool.h"
#include "mmm_msg_edges_t.h"
#include "mmm_test.h"
#include "mmm_test_log.h"

/* one failure path: program, arguments (with {name} placeholders), expected exit code, and a
 * text stderr must hold (placeholders too) */
typedef struct err_case {
    const char *prog;
    const char *args;
    int rc;
    const char *must;
} err_case_t;

static const err_case_t k_cases[] = {
    /* mmm-segment */
    {"mmm-segment", "--bogus", 2, "--bogus"},
    {"mmm-segment", "-o {out}/a.map", 2, "--edges"},
    {"mmm-segment", "--edges {edges0}", 2, "-o MAP"},
    {"mmm-segment", "--edges {missing} -o {out}/a.map", 1, "{missing}"},
    {"mmm-segment", "--edges {garbage} -o {out}/a.map", 1, "{garbage}"},
    {"mmm-segment", "--edges {empty} -o {out}/a.map", 1, "{empty}"},
    {"mmm-segment", "--edges {edges0} -o {out}/a.map", 1, "no class"},
    {"mmm-segment", "--edges {edges0} -o {out}/a.map -q", 1, "training minimum"},
    {"mmm-segment", "--edges {edges0} -o {out}/a.map --train-min-px x", 2, "--train-min-px"},
    {"mmm-segment", "--edges {edges0} -o {out}/a.map --config {missing}", 1, "{missing}"},
    {"mmm-segment", "--edges {edges0} -o {out}/a.map --config {badcfg}", 2, "{badcfg}"},
    {"mmm-segment", "--edges {edges0} -o {missing}/a.map --allow-empty", 1, "{missing}"},
    {"mmm-segment", "--compare {map} {missing}", 1, "{missing}"},
    {"mmm-segment", "--compare {map} {cutmap}", 1, "{cutmap}"},
    {"mmm-segment", "--graph {missing}", 1, "{missing}"},
    {"mmm-segment", "--graph {garbage}", 1, "{garbage}"},
    /* mmm-localize */
    {"mmm-localize", "--bogus", 2, "--bogus"},
    {"mmm-localize", "", 2, "--map"},
    {"mmm-localize", "--map {missing}", 1, "{missing}"},
    {"mmm-localize", "--map {garbage}", 1, "{garbage}"},
    {"mmm-localize", "--map {cutmap}", 1, "{cutmap}"},
    {"mmm-localize", "--map {map} --config {badcfg}", 1, "{badcfg}"},
    {"mmm-localize", "--map {map} --vpc nosuch", 2, "nosuch"},
    {"mmm-localize", "--map {map0} --lcm-url file://{qlog}?speed=0", 1, "no class"},
    /* mmm-eval */
    {"mmm-eval", "--bogus", 2, "--bogus"},
    {"mmm-eval", "--map {map}", 2, "--query-log"},
    {"mmm-eval", "--map {missing} --query-log {qlog}", 1, "{missing}"},
    {"mmm-eval", "--map {cutmap} --query-log {qlog}", 1, "{cutmap}"},
    {"mmm-eval", "--map {map} --query-log {missing} --vpc mmm-bow", 1, "{missing}"},
    {"mmm-eval", "--map {map} --query-log {garbage} --vpc mmm-bow", 1, "{garbage}"},
    {"mmm-eval", "--map {map} --query-log {empty} --vpc mmm-bow", 1, "{empty}"},
    {"mmm-eval", "--map {map} --query-log {qlog} --vpc nosuch", 2, "nosuch"},
    {"mmm-eval", "--map {map} --query-log {qlog} --vpc mmm-bow --config {badcfg}", 1, "{badcfg}"},
    {"mmm-eval", "--map {map} --query-log {qlog} --vpc bow", 2, "--vocab"},
    {"mmm-eval", "--map {map} --query-log {qlog} --vpc mmm-bow --nms-m -1", 2, "-1"},
    {"mmm-eval", "--map {map} --query-log {qlog} --vpc mmm-bow --run-length-m 500", 1,
     "less than --run-length-m"},
    {"mmm-eval", "--map {map0} --query-log {qlog} --vpc mmm-bow -q", 1, "no class"},
    /* mmm-diag */
    {"mmm-diag", "--bogus", 2, "--bogus"},
    {"mmm-diag", "--map {missing} --query-log {qlog}", 1, "{missing}"},
    {"mmm-diag", "--map {map0} --query-log {qlog}", 1, "no class"},
    {"mmm-diag", "--map {map} --query-log {missing}", 1, "{missing}"},
    /* mmm-vocab */
    {"mmm-vocab", "--bogus", 2, "--bogus"},
    {"mmm-vocab", "--map {missing} --map-log {qlog} -o {out}/v", 1, "{missing}"},
    {"mmm-vocab", "--map {map} --map-log {missing} -o {out}/v", 1, "{missing}"},
    {"mmm-vocab", "--map {map} --map-log {garbage} -o {out}/v", 1, "{garbage}"},
    {"mmm-vocab", "--map {map} --map-log {qlog} -o {out}/v", 1, "{qlog}"},
    /* mmm-cnnproto */
    {"mmm-cnnproto", "--bogus", 2, "--bogus"},
    {"mmm-cnnproto", "--map {map}", 2, "-o"},
    {"mmm-cnnproto", "--map {missing} --map-log {qlog} -o {out}/p", 1, "{missing}"},
    {"mmm-cnnproto", "--map {map0} --map-log {qlog} -o {out}/p", 1, "no class"},
    {"mmm-cnnproto", "--map {map} --map-log {qlog} -o {out}/p --cnn bogus=1", 2, "bogus"},
    {"mmm-cnnproto", "--map {map} --map-log {qlog} -o {out}/p --cnn model={missing}", 1,
     "{missing}"},
    /* mmm-mapper */
    {"mmm-mapper", "--bogus", 2, "--bogus"},
    {"mmm-mapper", "--lcm-url file://{missing}?speed=0 --out-url file://{out}/e.lcmlog?mode=w "
                   "--detector none", 1, "{missing}"},
    {"mmm-mapper", "--lcm-url file://{qlog}?speed=0 --detector none", 2, "--out-url"},
    {"mmm-mapper", "--config {missing} --detector none", 1, "{missing}"},
    {"mmm-mapper", "--config {badcfg} --detector none", 2, "{badcfg}"},
    {"mmm-mapper", "--lcm-url file://{qlog}?speed=0 --out-url file://{out}/e.lcmlog?mode=w "
                   "--detector yolo --model {missing}", 1, "{missing}"},
    /* mmm-import */
    {"mmm-import", "", 2, "folder"},
    {"mmm-import", "nosuch", 2, "nosuch"},
    {"mmm-import", "folder --images {missing} -o {out}/i.lcmlog", 1, "{missing}"},
    {"mmm-import", "folder --images {emptydir} -o {out}/i.lcmlog", 1, "{emptydir}"},
    {"mmm-import", "folder --images {imgdir} --poses {missing} -o {out}/i.lcmlog", 1,
     "{missing}"},
    {"mmm-import", "folder --images {imgdir} --poses {garbage} -o {out}/i.lcmlog", 1,
     "{garbage}"},
    {"mmm-import", "nclt --session {missing} -o {out}/n.lcmlog", 1, "{missing}"},
    /* mmm-synth */
    {"mmm-synth", "--frames x -o {out}/s.lcmlog", 2, "--frames"},
    {"mmm-synth", "--frames 2 --width 0 -o {out}/s.lcmlog", 2, "--width"},
    {"mmm-synth", "--frames 2 -o {missing}/s.lcmlog", 1, "{missing}"},
    /* mmm-contact */
    {"mmm-contact", "{qlog}", 2, "-o"},
    {"mmm-contact", "-o {out}/c.png {missing}", 1, "{missing}"},
    {"mmm-contact", "-o {out}/c.png {garbage}", 1, "{garbage}"},
};

#define N_CASES (sizeof k_cases / sizeof k_cases[0])

typedef struct err_env {
    char tmp[512], out[600], missing[600], garbage[600], empty[600], map[600], map0[600],
        cutmap[600], qlog[600], badcfg[600], edges0[600], emptydir[600], imgdir[600];
} err_env_t;

static err_env_t g_env;

/* Replace each {name} of the template by the environment's path. */
static void err_expand(const char *tpl, char *out, size_t cap)
{
    static const struct {
        const char *key;
        size_t off;
    } keys[] = {
        {"{out}", offsetof(err_env_t, out)},         {"{missing}", offsetof(err_env_t, missing)},
        {"{garbage}", offsetof(err_env_t, garbage)}, {"{empty}", offsetof(err_env_t, empty)},
        {"{map}", offsetof(err_env_t, map)},         {"{map0}", offsetof(err_env_t, map0)},
        {"{cutmap}", offsetof(err_env_t, cutmap)},   {"{qlog}", offsetof(err_env_t, qlog)},
        {"{badcfg}", offsetof(err_env_t, badcfg)},   {"{edges0}", offsetof(err_env_t, edges0)},
        {"{emptydir}", offsetof(err_env_t, emptydir)}, {"{imgdir}", offsetof(err_env_t, imgdir)},
    };
    size_t n = 0;
    while (*tpl && n + 1 < cap) {
        int hit = 0;
        for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++) {
            size_t kl = strlen(keys[k].key);
            if (!strncmp(tpl, keys[k].key, kl)) {
                const char *v = (const char *)&g_env + keys[k].off;
                size_t vl = strlen(v);
                assert_true(n + vl + 1 < cap);
                memcpy(out + n, v, vl);
                n += vl;
                tpl += kl;
                hit = 1;
                break;
            }
        }
        if (!hit)
            out[n++] = *tpl++;
    }
    out[n] = '\0';
}

/* n MMM_EDGES messages of 320 x 240 frames: 3 boxes of 40 px with 2 points each, so no
 * segment reaches a training box (mmm-segment: no class) */
static void err_edges_log(const char *path, int n)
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
        m.utime = 1704067200000000LL + i * 100000;
        m.seq = i;
        m.frame_index = i;
        m.width_px = 320;
        m.height_px = 240;
        m.x_m = 0.2 * i;
        m.s_m = 0.2 * i;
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

static int err_setup(void **state)
{
    (void)state;
    err_env_t *e = &g_env;
    const char *t = mmm_test_tmp_dir();
    snprintf(e->tmp, sizeof e->tmp, "%s", t);
    snprintf(e->out, sizeof e->out, "%s/out", t);
    snprintf(e->missing, sizeof e->missing, "%s/no_such_file", t);
    snprintf(e->garbage, sizeof e->garbage, "%s/garbage.bin", t);
    snprintf(e->empty, sizeof e->empty, "%s/empty.bin", t);
    snprintf(e->map, sizeof e->map, "%s/good.mmmmap", t);
    snprintf(e->map0, sizeof e->map0, "%s/noclass.mmmmap", t);
    snprintf(e->cutmap, sizeof e->cutmap, "%s/cut.mmmmap", t);
    snprintf(e->qlog, sizeof e->qlog, "%s/query.lcmlog", t);
    snprintf(e->badcfg, sizeof e->badcfg, "%s/bad.conf", t);
    snprintf(e->edges0, sizeof e->edges0, "%s/edges_noclass.lcmlog", t);
    snprintf(e->emptydir, sizeof e->emptydir, "%s/emptydir", t);
    snprintf(e->imgdir, sizeof e->imgdir, "%s/imgdir", t);
    mkdir(e->out, 0755);
    mkdir(e->emptydir, 0755);
    mkdir(e->imgdir, 0755);
    FILE *f = fopen(e->garbage, "wb");
    assert_non_null(f);
    uint32_t s = 12345;
    for (int i = 0; i < 4096; i++) {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        fputc((int)(s >> 24), f);
    }
    fclose(f);
    f = fopen(e->empty, "wb");
    assert_non_null(f);
    fclose(f);
    f = fopen(e->badcfg, "w");
    assert_non_null(f);
    fputs("no_such_key = 1\n", f);
    fclose(f);
    static lf_map_t lf;
    assert_int_equal(lf_make_map(&lf, e->map, 1.0), 0);
    struct stat sb;
    assert_int_equal(stat(e->map, &sb), 0);
    assert_int_equal(mmm_test_sh("head -c %lld '%s' > '%s'", (long long)sb.st_size / 2, e->map,
                                 e->cutmap), 0);
    err_edges_log(e->edges0, 8);
    /* the map with no class, written anyway (the path the baselines use) */
    assert_int_equal(mmm_test_sh("'%s/mmm-segment' --edges '%s' -o '%s' --no-baselines "
                                 "--allow-empty -q > /dev/null 2> '%s/allow_empty.err'",
                                 mmm_test_bin_dir(), e->edges0, e->map0, t), 0);
    char p[700];
    snprintf(p, sizeof p, "%s/allow_empty.err", t);
    assert_true(mmm_test_file_has(p, "no class"));
    assert_true(mmm_test_file_has(p, "--allow-empty"));
    /* a short query run of 64 x 32 frames, and one image for the folder importer */
    assert_int_equal(mmm_test_sh("'%s/mmm-synth' --frames 20 --width 64 --height 32 -q -o '%s' "
                                 "> /dev/null", mmm_test_bin_dir(), e->qlog), 0);
    assert_int_equal(mmm_test_sh("printf 'P5\\n4 4\\n255\\n0123456789abcdef' > '%s/a.pgm'",
                                 e->imgdir), 0);
    return 0;
}

/* 1 when every "error:" line of the file gives a reason after it; *n_err counts them */
static int err_reasons_given(const char *path, int *n_err, char *bad, size_t badlen)
{
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    char line[4096];
    int ok = 1;
    *n_err = 0;
    while (fgets(line, sizeof line, f)) {
        const char *p = strstr(line, "error:");
        if (!p)
            continue;
        (*n_err)++;
        p += strlen("error:");
        size_t text = 0;
        for (; *p; p++)
            text += *p != ' ' && *p != '\t' && *p != '\n' && *p != '\r';
        if (text < 3) {
            ok = 0;
            snprintf(bad, badlen, "%s", line);
        }
    }
    fclose(f);
    return ok;
}

static void test_errors_every_path_exits_nonzero_with_a_reason(void **state)
{
    (void)state;
    int failed = 0;
    for (size_t i = 0; i < N_CASES; i++) {
        const err_case_t *c = &k_cases[i];
        char args[4096], must[1024], errf[700];
        err_expand(c->args, args, sizeof args);
        err_expand(c->must, must, sizeof must);
        snprintf(errf, sizeof errf, "%s/case%02zu.err", g_env.tmp, i);
        int rc = mmm_test_sh("cd '%s' && '%s/%s' %s > /dev/null 2> '%s'", g_env.tmp,
                             mmm_test_bin_dir(), c->prog, args, errf);
        int n_err = 0;
        char bad[4096] = "";
        int reasons = err_reasons_given(errf, &n_err, bad, sizeof bad);
        int named = mmm_test_file_has(errf, must);
        int ok = rc == c->rc && rc != 0 && n_err > 0 && reasons && named;
        char first[4096] = "";
        FILE *f = fopen(errf, "r");
        if (f) {
            char line[4096];
            while (fgets(line, sizeof line, f))
                if (strstr(line, "error:")) {
                    snprintf(first, sizeof first, "%s", line);
                    break;
                }
            fclose(f);
        }
        first[strcspn(first, "\n")] = '\0';
        printf("%-4s %2zu %-12s %-56.56s exit %d (want %d) | %s\n", ok ? "ok" : "FAIL", i,
               c->prog, c->args, rc, c->rc, first);
        if (!ok) {
            failed++;
            if (!reasons)
                printf("     empty reason: %s", bad);
            if (!named)
                printf("     stderr does not name '%s'\n", must);
            if (n_err == 0)
                printf("     no 'error:' line on stderr\n");
        }
    }
    printf("%zu failure paths of 10 programs driven, %d wrong\n", N_CASES, failed);
    assert_int_equal(failed, 0);
}

static void err_count_warn(void *user, int level, const char *msg)
{
    if (level == MMM_LOG_WARN) {
        (*(int *)user)++;
        printf("     warning: %s\n", msg);
    }
}

/* D_o follows the map unless set; the scales that cannot meet are warned about */
static void test_errors_hyp_spacing_follows_the_map_and_warns(void **state)
{
    (void)state;
    static lf_map_t lf;
    const double spacing[3] = {0.5, 2.0, 1.0};
    const double want[3] = {0.5, 1.0, 1.0}; /* the median, capped at the paper's 1 m */
    for (int k = 0; k < 3; k++) {
        char path[700], err[512], desc[160];
        snprintf(path, sizeof path, "%s/spacing%d.mmmmap", mmm_test_tmp_dir(), k);
        assert_int_equal(lf_make_map(&lf, path, spacing[k]), 0);
        mmm_map_t *map = NULL;
        assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
        double d = 0;
        mmm_lt_hyp_spacing(map, &d, desc, sizeof desc);
        printf("map images %.1f m apart: D_o %g m (%s)\n", spacing[k], d, desc);
        MMM_ASSERT_NEAR(d, want[k], 1e-12);
        assert_non_null(strstr(desc, "median image spacing"));
        assert_true((strstr(desc, "capped") != NULL) == (spacing[k] > 1.0));
        d = 0.3; /* set in the config: kept */
        mmm_lt_hyp_spacing(map, &d, desc, sizeof desc);
        MMM_ASSERT_NEAR(d, 0.3, 1e-12);
        assert_non_null(strstr(desc, "set"));
        mmm_map_free(map);
    }
    /* D_o, route, correct, nms, largest X -> warnings */
    const struct {
        double d_o, route, correct, nms;
        uint32_t x;
        int warnings;
    } rows[] = {
        {1.0, 19.8, 0.6, 5.0, 10, 2},  /* D_o > correct; NMS keeps at most 4 < 10 */
        {0.2, 19.8, 0.6, 5.0, 10, 1},  /* NMS keeps at most 4 */
        {0.2, 19.8, 0.6, 5.0, 4, 0},   /* 4 can be reached */
        {0.2, 199.8, 5.0, 5.0, 20, 0}, /* the demo: 39 kept */
        {1.0, 199.8, 5.0, 5.0, 20, 0}, /* the demo at 1 m: 34 kept */
        {2.0, 100.0, 1.0, 1.0, 0, 2},  /* D_o > correct and > nms */
        {0.5, 10.0, -1.0, 0.0, 21, 0}, /* no NMS: 21 hypotheses */
        {0.5, 10.0, -1.0, 0.0, 22, 1},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; i++) {
        int n = 0;
        uint32_t r = mmm_lt_scale_warnings(rows[i].d_o, rows[i].route, rows[i].correct,
                                           rows[i].nms, rows[i].x, err_count_warn, &n);
        printf("D_o %g route %g correct %g nms %g Top-%u: %u warnings\n", rows[i].d_o,
               rows[i].route, rows[i].correct, rows[i].nms, rows[i].x, r);
        assert_int_equal((int)r, rows[i].warnings);
        assert_int_equal(n, rows[i].warnings);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_errors_every_path_exits_nonzero_with_a_reason, err_setup),
        cmocka_unit_test(test_errors_hyp_spacing_follows_the_map_and_warns),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
