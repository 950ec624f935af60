/* mmm-bench-mcl - CPU cost of the topometric MCL's updates against the number of hypotheses N
 * (prints figures; never pass/fail).
 *
 *   mmm-bench-mcl [--sizes 200,1000,5000,25000] [--frames 2000] [--ranked 200]
 *
 * For each N (a route of N - 1 m at D_o = 1 m): --frames motion + perception updates
 * (mmm_mcl_move 0.5 m, mmm_mcl_perceive with fixed pseudo-random scores), then --ranked calls
 * of mmm_mcl_ranked (NMS 10 m, the best 200), each timed by process CPU time.
 * stderr: the load average at start. stdout: CSV n,update_cpu_ms,ranked_cpu_ms. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_mcl.h"

static double bm_cpu_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

static void bm_usage(FILE *f)
{
    fprintf(f, "usage: mmm-bench-mcl [--sizes N,N,...] [--frames F] [--ranked R]\n"
               "CPU ms of the MCL's motion + perception update and of its NMS ranking against\n"
               "the number of hypotheses N (defaults: 200,1000,5000,25000; 2000; 200).\n"
               "stdout: CSV n,update_cpu_ms,ranked_cpu_ms.\n");
}

static int bm_one(uint32_t want, int frames, int ranked)
{
    mmm_mcl_config_t c = {(double)want - 1.0, 1.0};
    size_t len = mmm_mcl_mem_size(&c);
    void *mem = len ? malloc(len) : NULL;
    if (!mem) {
        fprintf(stderr, "mmm-bench-mcl: error: N %u: no memory or bad size\n", want);
        return 1;
    }
    mmm_mcl_t m;
    if (mmm_mcl_init(&m, &c, mem, len) != MMM_OK) {
        free(mem);
        return 1;
    }
    const uint32_t n = mmm_mcl_size(&m);
    float *v = malloc((size_t)n * sizeof *v);
    if (!v) {
        free(mem);
        return 1;
    }
    uint32_t x = 12345u; /* xorshift: the same scores on every run */
    for (uint32_t i = 0; i < n; i++) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        v[i] = (float)(x % 1000u) / 1000.0f;
    }
    int rc = 0;
    const double t0 = bm_cpu_ms();
    for (int f = 0; f < frames && rc == 0; f++)
        if (mmm_mcl_move(&m, 0.5) != MMM_OK || mmm_mcl_perceive(&m, v, NULL) != MMM_OK)
            rc = 1;
    const double t1 = bm_cpu_ms();
    uint32_t idx[200], got = 0;
    for (int r = 0; r < ranked && rc == 0; r++)
        if (mmm_mcl_ranked(&m, 10.0, idx, NULL, NULL, 200, &got) != MMM_OK || got == 0)
            rc = 1;
    const double t2 = bm_cpu_ms();
    if (rc == 0)
        printf("%u,%.5f,%.4f\n", n, (t1 - t0) / frames, ranked > 0 ? (t2 - t1) / ranked : 0.0);
    free(v);
    mmm_mcl_fini(&m);
    free(mem);
    return rc;
}

int main(int argc, char **argv)
{
    const char *sizes = "200,1000,5000,25000";
    int frames = 2000, ranked = 200;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            bm_usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--sizes") && i + 1 < argc) {
            sizes = argv[++i];
        } else if (!strcmp(argv[i], "--frames") && i + 1 < argc) {
            frames = atoi(argv[++i]);
        } else if (!strcmp(argv[i], "--ranked") && i + 1 < argc) {
            ranked = atoi(argv[++i]);
        } else {
            bm_usage(stderr);
            return 2;
        }
    }
    if (frames < 1 || ranked < 0) {
        bm_usage(stderr);
        return 2;
    }
    FILE *la = fopen("/proc/loadavg", "r");
    char buf[128] = "?";
    if (la) {
        if (!fgets(buf, sizeof buf, la))
            snprintf(buf, sizeof buf, "?\n");
        fclose(la);
    }
    fprintf(stderr, "mmm-bench-mcl: load average at start: %s", buf);
    printf("n,update_cpu_ms,ranked_cpu_ms\n");
    const char *p = sizes;
    while (*p) {
        char *end;
        unsigned long n = strtoul(p, &end, 10);
        if (end == p || n < 1 || n > MMM_MCL_MAX_HYPS || (*end && *end != ',')) {
            fprintf(stderr, "mmm-bench-mcl: error: bad --sizes '%s'\n", sizes);
            return 2;
        }
        if (bm_one((uint32_t)n, frames, ranked))
            return 1;
        p = *end ? end + 1 : end;
    }
    return 0;
}
