/* test_graphcli.c - the `mmm-segment --graph` path (mmm_segment_graph_main), in process:
 * output format, --labels file, exit codes 0/1/2. */
#include <string.h>
#include <unistd.h>

#include "mmm-segment.h"
#include "mmm_test.h"

static char g_out[1024], g_graph[1024], g_labels[1024];

static int setup(void **state)
{
    (void)state;
    snprintf(g_graph, sizeof(g_graph), "%s/g.txt", mmm_test_tmp_dir());
    snprintf(g_out, sizeof(g_out), "%s/out.txt", mmm_test_tmp_dir());
    snprintf(g_labels, sizeof(g_labels), "%s/labels.txt", mmm_test_tmp_dir());
    /* two attractive triangles joined by a repulsive edge */
    FILE *f = fopen(g_graph, "w");
    if (!f)
        return -1;
    fprintf(f, "6 7\n0 1 1\n1 2 1\n0 2 1\n3 4 1\n4 5 1\n3 5 1\n2 3 -4\n");
    return fclose(f);
}

/* Run with stdout redirected into g_out; returns the exit code. */
static int run(int argc, const char **argv)
{
    fflush(stdout);
    int saved = dup(1);
    FILE *f = freopen(g_out, "w", stdout);
    assert_non_null(f);
    int rc = mmm_segment_graph_main(argc, (char **)argv);
    fflush(stdout);
    dup2(saved, 1);
    close(saved);
    clearerr(stdout);
    return rc;
}

static void slurp(const char *path, char *buf, size_t cap)
{
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    size_t n = fread(buf, 1, cap - 1, f);
    buf[n] = '\0';
    fclose(f);
}

static void test_graphcli_prints_objective_and_writes_labels(void **state)
{
    (void)state;
    const char *argv[] = {"mmm-segment", "--graph", g_graph, "--labels", g_labels, "-q"};
    assert_int_equal(run(6, argv), 0);
    char buf[4096];
    slurp(g_out, buf, sizeof(buf));
    double obj = 1.0;
    unsigned comps = 0;
    double tms = -1.0;
    assert_int_equal(sscanf(buf, "objective=%lf components=%u time_ms=%lf", &obj, &comps, &tms),
                     3);
    MMM_ASSERT_NEAR(obj, -4.0, 1e-9);
    assert_int_equal(comps, 2);
    assert_true(tms >= 0.0);
    assert_non_null(strstr(buf, " valid=1"));
    slurp(g_labels, buf, sizeof(buf));
    assert_string_equal(buf, "0\n0\n0\n1\n1\n1\n");
}

static void test_graphcli_exit_codes(void **state)
{
    (void)state;
    const char *help[] = {"mmm-segment", "--graph", g_graph, "--help"};
    assert_int_equal(run(4, help), 0);
    const char *ver[] = {"mmm-segment", "--graph", g_graph, "--version"};
    assert_int_equal(run(4, ver), 0);
    const char *bad_opt[] = {"mmm-segment", "--graph", g_graph, "--bogus"};
    assert_int_equal(run(4, bad_opt), 2);
    const char *bad_threads[] = {"mmm-segment", "--graph", g_graph, "--threads", "0"};
    assert_int_equal(run(5, bad_threads), 2);
    const char *no_graph[] = {"mmm-segment", "--graph"};
    assert_int_equal(run(2, no_graph), 2);
    const char *missing[] = {"mmm-segment", "--graph", "/nonexistent/g.txt", "-q"};
    assert_int_equal(run(4, missing), 1);
    assert_int_equal(mmm_segment_has_graph_opt(4, (char **)missing), 1);
    const char *edges[] = {"mmm-segment", "--edges", "x.lcmlog"};
    assert_int_equal(mmm_segment_has_graph_opt(3, (char **)edges), 0);
    const char *eq[] = {"mmm-segment", "--graph=x"};
    assert_int_equal(mmm_segment_has_graph_opt(2, (char **)eq), 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_graphcli_prints_objective_and_writes_labels),
        cmocka_unit_test(test_graphcli_exit_codes),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
