/* mmm-segment-graph.c - `mmm-segment --graph FILE`: solve a plain multicut instance. See
 * mmm-segment.h. */
#include "mmm-segment.h"

#include <errno.h>
#include <getopt.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "mmm_mc.h"

#ifndef MMM_VERSION_STRING
#define MMM_VERSION_STRING "0.0.0"
#endif

typedef struct gc_log {
    const char *prog;
    int verbose; /* -1 quiet, 0 normal, 1 verbose */
} gc_log_t;

static void gc_log(void *user, int level, const char *msg)
{
    const gc_log_t *l = user;
    static const char *const names[] = {"error", "warning", "info", "debug"};
    if (level >= MMM_LOG_INFO && l->verbose < 1)
        return;
    if (level == MMM_LOG_WARN && l->verbose < 0)
        return;
    const char *lv = (level >= 0 && level <= MMM_LOG_DEBUG) ? names[level] : "log";
    fprintf(stderr, "%s: %s: %s\n", l->prog, lv, msg);
}

typedef struct gc_progress {
    double last_ms;
    int tty;
} gc_progress_t;

static double gc_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

/* CPU time (user + system) of all threads of this process, ms. */
static double gc_cpu_ms(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return 0.0;
    return (double)(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1e3 +
           (double)(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-3;
}

static int gc_on_progress(void *user, double f)
{
    gc_progress_t *p = user;
    double now = gc_now_ms();
    if (now - p->last_ms >= 1000.0) {
        p->last_ms = now;
        fprintf(stderr, p->tty ? "\rmmm-segment: solving %5.1f %%"
                               : "mmm-segment: solving %.1f %%\n",
                100.0 * f);
    }
    return 0;
}

static void gc_usage(FILE *f, const char *prog)
{
    fprintf(f,
            "Usage: %s --graph FILE [--labels OUT] [--threads N] [--no-kl] [--kl-outer N] [-q] "
            "[-v]\n"
            "       [--kl-patience N] [--kl-singleton-patience N] [--kl-singleton-scale N]\n"
            "       [--starts N] [--kl-team] [--kl-perturb N] [--kl-perturb-min-v N] [--seed N]\n"
            "Solve a minimum-cost multicut instance (line 1 \"n m\", then \"u v cost\" per edge;\n"
            ".gz is read through gzip) by decomposition + GAEC + Kernighan-Lin with joins.\n"
            "Prints objective=... components=... time_ms=... (and more key=value figures).\n"
            "  --graph FILE     the instance\n"
            "  --labels OUT     write one segment label per vertex and line\n"
            "  --threads N      worker threads (default 2)\n"
            "  --no-kl          GAEC only\n"
            "  --kl-outer N     KL outer iterations (default %u)\n"
            "  --kl-patience N  end a KL pass after N moves without a new best (default 0 =\n"
            "                   full depth; faster, usually slightly worse objective)\n"
            "  --kl-singleton-patience N  patience of KL passes between a cluster and a\n"
            "                   single vertex (default %u; 0 = as --kl-patience)\n"
            "  --kl-singleton-scale N  start 0 on a sub-problem of n vertices uses singleton\n"
            "                   patience max(--kl-singleton-patience, n / N) (default %u; 0 = off)\n"
            "  --starts N       starts (GAEC stopped at different gains, then KL) tried on a\n"
            "                   sub-problem of >= %u vertices and >= half the largest, best\n"
            "                   kept (1..%u, default %u)\n"
            "  --kl-team        KL passes of a giant sub-problem on all threads (same labels)\n"
            "  --kl-perturb N   perturb-and-repair rounds per 1000 vertices (a forced join of\n"
            "                   two neighbouring clusters, then KL around it; kept when\n"
            "                   better) on the best start of each sub-problem of >=\n"
            "                   --kl-perturb-min-v vertices (default %u; 0 = off)\n"
            "  --kl-perturb-min-v N  see --kl-perturb (default %u)\n"
            "  --seed N         seed of the perturb rounds' random draws (default 0)\n"
            "  -q, --quiet      no progress or warnings\n"
            "  -v, --verbose    solver details on stderr\n"
            "  -h, --help       this help\n"
            "      --version    print the version\n"
            "Exit: 0 ok, 1 runtime failure, 2 usage error.\n",
            prog, MMM_MC_KL_OUTER_DEFAULT, MMM_MC_KL_SINGLETON_PATIENCE_DEFAULT,
            MMM_MC_KL_SINGLETON_SCALE_DEFAULT,
            MMM_MC_STARTS_MIN_V, MMM_MC_STARTS_MAX, MMM_MC_STARTS_DEFAULT, MMM_MC_PERTURB_DEFAULT,
            MMM_MC_PERTURB_MIN_V_DEFAULT);
}

int mmm_segment_has_graph_opt(int argc, char **argv)
{
    for (int i = 1; i < argc && argv[i]; i++) {
        if (strcmp(argv[i], "--") == 0)
            break;
        if (strcmp(argv[i], "--graph") == 0 || strncmp(argv[i], "--graph=", 8) == 0)
            return 1;
    }
    return 0;
}

static int gc_parse_u32(const char *s, uint32_t *out)
{
    char *end = NULL;
    errno = 0;
    unsigned long v = strtoul(s, &end, 10);
    if (errno || !end || *end || end == s || v > UINT32_MAX || s[0] == '-')
        return -1;
    *out = (uint32_t)v;
    return 0;
}

/* Write labels atomically: OUT.tmp.<pid>, then rename. */
static int gc_write_labels(const char *path, const uint32_t *labels, uint32_t n, gc_log_t *lg)
{
    size_t len = strlen(path) + 32;
    char *tmp = malloc(len);
    if (!tmp)
        return -1;
    snprintf(tmp, len, "%s.tmp.%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        fprintf(stderr, "%s: error: %s: cannot create: %s\n", lg->prog, tmp, strerror(errno));
        free(tmp);
        return -1;
    }
    static const size_t cap = 1u << 16;
    char buf[1u << 16];
    size_t k = 0;
    int ok = 1;
    for (uint32_t v = 0; v < n && ok; v++) {
        char d[12];
        int nd = 0;
        uint32_t x = labels[v];
        do {
            d[nd++] = (char)('0' + x % 10);
            x /= 10;
        } while (x);
        while (nd)
            buf[k++] = d[--nd];
        buf[k++] = '\n';
        if (k > cap - 16) {
            ok = fwrite(buf, 1, k, f) == k;
            k = 0;
        }
    }
    if (ok && k)
        ok = fwrite(buf, 1, k, f) == k;
    if (fclose(f) != 0)
        ok = 0;
    if (!ok || rename(tmp, path) != 0) {
        fprintf(stderr, "%s: error: %s: cannot write: %s\n", lg->prog, path, strerror(errno));
        remove(tmp);
        free(tmp);
        return -1;
    }
    free(tmp);
    return 0;
}

int mmm_segment_graph_main(int argc, char **argv)
{
    const char *prog = "mmm-segment";
    gc_log_t lg = {prog, 0};
    const char *graph = NULL, *labels_out = NULL;
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    enum {
        OPT_VERSION = 256,
        OPT_NO_KL,
        OPT_KL_OUTER,
        OPT_KL_PATIENCE,
        OPT_KL_TEAM,
        OPT_KL_SPAT,
        OPT_KL_SSCALE,
        OPT_STARTS,
        OPT_PERTURB,
        OPT_PERTURB_MIN,
        OPT_SEED,
        OPT_THREADS,
        OPT_LABELS,
        OPT_GRAPH
    };
    static const struct option opts[] = {
        {"graph", required_argument, NULL, OPT_GRAPH},
        {"labels", required_argument, NULL, OPT_LABELS},
        {"threads", required_argument, NULL, OPT_THREADS},
        {"no-kl", no_argument, NULL, OPT_NO_KL},
        {"kl-outer", required_argument, NULL, OPT_KL_OUTER},
        {"kl-patience", required_argument, NULL, OPT_KL_PATIENCE},
        {"kl-team", no_argument, NULL, OPT_KL_TEAM},
        {"kl-singleton-patience", required_argument, NULL, OPT_KL_SPAT},
        {"kl-singleton-scale", required_argument, NULL, OPT_KL_SSCALE},
        {"starts", required_argument, NULL, OPT_STARTS},
        {"kl-perturb", required_argument, NULL, OPT_PERTURB},
        {"kl-perturb-min-v", required_argument, NULL, OPT_PERTURB_MIN},
        {"seed", required_argument, NULL, OPT_SEED},
        {"quiet", no_argument, NULL, 'q'},
        {"verbose", no_argument, NULL, 'v'},
        {"help", no_argument, NULL, 'h'},
        {"version", no_argument, NULL, OPT_VERSION},
        {NULL, 0, NULL, 0}};
    optind = 1;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, ":qvh", opts, NULL)) != -1) {
        switch (c) {
        case OPT_GRAPH:
            graph = optarg;
            break;
        case OPT_LABELS:
            labels_out = optarg;
            break;
        case OPT_THREADS:
            if (gc_parse_u32(optarg, &s.threads) != 0 || s.threads < 1 ||
                s.threads > MMM_MC_THREADS_MAX) {
                fprintf(stderr, "%s: error: --threads wants 1..%u, got '%s'\n", prog,
                        MMM_MC_THREADS_MAX, optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_NO_KL:
            s.run_kl = 0;
            break;
        case OPT_KL_TEAM:
            s.kl_team = 1;
            break;
        case OPT_KL_OUTER:
            if (gc_parse_u32(optarg, &s.kl_outer_max) != 0 || s.kl_outer_max < 1) {
                fprintf(stderr, "%s: error: --kl-outer wants a positive integer, got '%s'\n",
                        prog, optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_KL_PATIENCE:
            if (gc_parse_u32(optarg, &s.kl_patience) != 0) {
                fprintf(stderr, "%s: error: --kl-patience wants an integer >= 0, got '%s'\n",
                        prog, optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_KL_SPAT:
            if (gc_parse_u32(optarg, &s.kl_singleton_patience) != 0) {
                fprintf(stderr,
                        "%s: error: --kl-singleton-patience wants an integer >= 0, got '%s'\n",
                        prog, optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_KL_SSCALE:
            if (gc_parse_u32(optarg, &s.kl_singleton_scale) != 0) {
                fprintf(stderr,
                        "%s: error: --kl-singleton-scale wants an integer >= 0, got '%s'\n",
                        prog, optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_STARTS:
            if (gc_parse_u32(optarg, &s.starts) != 0 || s.starts < 1 ||
                s.starts > MMM_MC_STARTS_MAX) {
                fprintf(stderr, "%s: error: --starts wants 1..%u, got '%s'\n", prog,
                        MMM_MC_STARTS_MAX, optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_PERTURB:
        case OPT_PERTURB_MIN:
            if (gc_parse_u32(optarg, c == OPT_PERTURB ? &s.kl_perturb : &s.kl_perturb_min_v) !=
                0) {
                fprintf(stderr, "%s: error: %s wants an integer >= 0, got '%s'\n", prog,
                        c == OPT_PERTURB ? "--kl-perturb" : "--kl-perturb-min-v", optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            break;
        case OPT_SEED: {
            char *end = NULL;
            errno = 0;
            const unsigned long long v = strtoull(optarg, &end, 10);
            if (errno != 0 || !end || end == optarg || *end != '\0' || optarg[0] == '-') {
                fprintf(stderr, "%s: error: --seed wants an integer >= 0, got '%s'\n", prog,
                        optarg);
                gc_usage(stderr, prog);
                return 2;
            }
            s.seed = (uint64_t)v;
            break;
        }
        case 'q':
            lg.verbose = -1;
            break;
        case 'v':
            lg.verbose = 1;
            break;
        case 'h':
            gc_usage(stdout, prog);
            return 0;
        case OPT_VERSION:
            printf("%s %s\n", prog, MMM_VERSION_STRING);
            return 0;
        case ':':
            fprintf(stderr, "%s: error: option '%s' needs an argument\n", prog, argv[optind - 1]);
            gc_usage(stderr, prog);
            return 2;
        default:
            fprintf(stderr, "%s: error: unknown option '%s' (with --graph)\n", prog,
                    argv[optind - 1]);
            gc_usage(stderr, prog);
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "%s: error: unexpected argument '%s'\n", prog, argv[optind]);
        gc_usage(stderr, prog);
        return 2;
    }
    if (!graph) {
        fprintf(stderr, "%s: error: --graph FILE is required\n", prog);
        gc_usage(stderr, prog);
        return 2;
    }
    s.log = gc_log;
    s.log_user = &lg;
    gc_progress_t pr = {gc_now_ms(), isatty(2)};
    if (lg.verbose >= 0 && pr.tty) {
        s.progress = gc_on_progress;
        s.progress_user = &pr;
    }

    double t0 = gc_now_ms();
    mmm_mc_problem_t *p = NULL;
    mmm_status_t st = mmm_mc_load_plain(graph, gc_log, &lg, &p);
    if (st != MMM_OK) {
        fprintf(stderr, "%s: error: %s: cannot load (%s)\n", prog, graph, mmm_status_str(st));
        return 1;
    }
    double load_ms = gc_now_ms() - t0;
    uint32_t *labels = malloc((p->n_vertices ? p->n_vertices : 1) * sizeof(uint32_t));
    if (!labels) {
        fprintf(stderr, "%s: error: out of memory\n", prog);
        mmm_mc_problem_destroy(p);
        return 1;
    }
    mmm_mc_result_t res;
    const double cpu0 = gc_cpu_ms();
    st = mmm_mc_solve(p->n_vertices, p->n_edges, p->edge_u, p->edge_v, p->cost, &s, labels, &res);
    const double solve_cpu_ms = gc_cpu_ms() - cpu0;
    if (pr.tty && s.progress)
        fprintf(stderr, "\r%40s\r", "");
    if (st != MMM_OK) {
        fprintf(stderr, "%s: error: %s: solver failed (%s)\n", prog, graph, mmm_status_str(st));
        free(labels);
        mmm_mc_problem_destroy(p);
        return 1;
    }
    struct rusage ru;
    double rss_mib = 0.0;
    if (getrusage(RUSAGE_SELF, &ru) == 0)
        rss_mib = (double)ru.ru_maxrss / 1024.0;
    printf("objective=%.6f components=%u time_ms=%.1f objective_gaec=%.6f subproblems=%u "
           "largest_subproblem=%u load_ms=%.1f decompose_ms=%.1f n=%u m=%u threads=%u kl=%d "
           "valid=1 stopped_early=%d kl_pairs=%llu kl_moves=%llu kl_outer_most=%u "
           "solve_cpu_ms=%.1f peak_rss_mib=%.1f\n",
           res.objective, res.components, res.time_ms, res.objective_gaec, res.subproblems,
           res.largest_subproblem, load_ms, res.time_decompose_ms, p->n_vertices, p->n_edges,
           s.threads, s.run_kl ? 1 : 0, res.stopped_early, (unsigned long long)res.kl_pairs,
           (unsigned long long)res.kl_moves, res.kl_outer_most, solve_cpu_ms, rss_mib);
    fflush(stdout);
    int rc = 0;
    if (labels_out && gc_write_labels(labels_out, labels, p->n_vertices, &lg) != 0)
        rc = 1;
    free(labels);
    mmm_mc_problem_destroy(p);
    return rc;
}
