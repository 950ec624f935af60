/* mmm-segment-edges.c - the --edges (and --compare) path of mmm-segment. See mmm-segment.h. */
#include "mmm-segment.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mmm_baselines.h"
#include "mmm_bgraph.h"
#include "mmm_cv_orb.h"
#include "mmm_edgelog.h"
#include "mmm_invariance.h"
#include "mmm_map.h"
#include "mmm_mapwrite.h"
#include "mmm_mc.h"
#include "mmm_report.h"
#include "mmm_segments.h"

#ifndef MMM_VERSION_STRING
#define MMM_VERSION_STRING "0.1.0"
#endif

#define SEG_MAX_INPUTS 64
#define SEG_MAX_SWEEP 32
#define SEG_K_DEFAULT 50u
#define SEG_TILE_PX 96u
#define SEG_SEED_DEFAULT 1u
#define SEG_SPECTRAL_REPORT_MAX_MB 1024
/* warn when the classes span less than this share of the route */
#define SEG_WARN_CLASS_SPAN_SHARE 0.25

typedef struct seg_ui {
    const char *prog;
    int quiet, verbose, tty;
    double last_ms;
    int line_open;
} seg_ui_t;

static double mono_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void ui_endline(seg_ui_t *u)
{
    if (u->line_open) {
        fputs("\r\033[K", stderr);
        u->line_open = 0;
    }
}

static void ui_log(void *user, int level, const char *msg)
{
    seg_ui_t *u = user;
    if (level >= MMM_LOG_DEBUG && !u->verbose)
        return;
    if (level == MMM_LOG_INFO && u->quiet)
        return;
    ui_endline(u);
    const char *lv = level == MMM_LOG_ERROR  ? "error"
                     : level == MMM_LOG_WARN ? "warning"
                     : level == MMM_LOG_INFO ? "info"
                                             : "debug";
    fprintf(stderr, "%s: %s: %s\n", u->prog, lv, msg);
}

static void ui_progress(seg_ui_t *u, const char *what, double frac)
{
    if (u->quiet || !u->tty)
        return;
    double now = mono_ms();
    if (now - u->last_ms < 1000.0 && frac < 1.0)
        return;
    u->last_ms = now;
    int bar = (int)lround(fmin(fmax(frac, 0.0), 1.0) * 30);
    fprintf(stderr, "\r%s: %-10s [%.*s%*s] %5.1f %%", u->prog, what, bar,
            "##############################", 30 - bar, "", 100.0 * frac);
    fflush(stderr);
    u->line_open = 1;
}

typedef struct seg_solve_cb {
    seg_ui_t *ui;
} seg_solve_cb_t;

static int solve_progress(void *user, double frac)
{
    seg_solve_cb_t *c = user;
    ui_progress(c->ui, "multicut", frac);
    return 0;
}

/* ---- options and config ---------------------------------------------------------------- */

typedef struct seg_opts {
    const char *edges[SEG_MAX_INPUTS];
    uint32_t n_edges;
    const char *camera, *out, *report, *config;
    const char *edges_channel, *camera_channel;
    int method; /* MMM_REPORT_* */
    double q;
    int q_set;
    mmm_seg_config_t seg;
    int min_traj_set, min_boxes_set, min_frames_set, train_px_set, min_train_set, max_span_set,
        train_only_set, max_ri_set, spread_set, bg_desc_set;
    mmm_mapwrite_config_t mw;
    uint32_t k;
    uint32_t threads;
    uint64_t seed;
    int no_baselines;
    double sweep[SEG_MAX_SWEEP];
    uint32_t n_sweep;
    const char *cmp_a, *cmp_b;
    double cell_m;
    int spacing_set;
    int orb_pre_set;
    int orb_grid_set;
    int allow_empty;           /* --allow-empty: write a map with no class (exit 0) */
    const char *train_px_from; /* NULL = not set: scaled to the frame size */
} seg_opts_t;

static void usage(FILE *f, const char *prog)
{
    fprintf(f,
            "Usage: %s --edges LOG [--edges LOG2 ...] [--camera LOG] -o MAP [--report DIR]\n"
            "          [--method multicut|equal|spectral] [--bias-quantile Q] [--config FILE]\n"
            "          [--min-traj N] [--min-boxes N] [--min-frames N] [--train-min-px N]\n"
            "          [--min-train N] [--orb-pre none|equalize|clahe|patchnorm] [--orb-grid W[,S]]\n"
            "          [--edges-channel NAME] [--camera-channel NAME] [--k N] [--sweep Q,Q,...]\n"
            "          [--no-baselines] [--threads N] [--seed S] [--spacing-m M] [--allow-empty]\n"
            "          [-q] [-v]\n"
            "       %s --compare MAP_A MAP_B [--cell-m M]\n"
            "       %s --graph FILE [--labels OUT] ...   (see --graph x --help)\n"
            "\n"
            "Segments the trajectory-box graph of MMM_EDGES logs into minimal map segments and\n"
            "writes the segment map (and with --report a folder with report.json, report.md and\n"
            "three PNGs). Prints a JSON summary on stdout.\n"
            "  --edges LOG         MMM_EDGES log (lcm-logger); repeat for split logs\n"
            "  --camera LOG        the map run's CAMERA log (ORB models, class montage)\n"
            "  -o, --output MAP    map file (written atomically)\n"
            "  --report DIR        report folder\n"
            "  --method M          multicut (default), equal or spectral\n"
            "  --bias-quantile Q   c_o = Q-quantile of the edge weights (default 0.8)\n"
            "  --config FILE       key = value lines (min_traj, min_boxes, min_frames, max_span_frames,\n"
            "                      presence, max_ri, spread_frames, train_min_box_px, min_train,\n"
            "                      bias_quantile, orb_per_class,\n"
            "                      orb_per_box, orb_box_scale, orb_features, orb_fast_threshold, orb_pre,\n"
            "                      orb_clahe_clip, orb_clahe_tiles, orb_gamma,\n"
            "                      orb_grid_width, orb_grid_step, bg_desc, bg_margin,\n"
            "                      bg_min_hamming,\n"
            "                      camera_tol_us, spacing_m, k_baseline, threads, seed);\n"
            "                      flags override it\n"
            "  --min-traj/--min-boxes/--min-frames N   class thresholds (default 5/2/2)\n"
            "  --max-span-frames N a class may span at most N map images (0 = no limit)\n"
            "  --presence train|all  an image holds a class where its box has training size\n"
            "                      (train, default) or wherever its points are (all)\n"
            "  --max-ri R          keep the strongest classes while R_i <= R (default 0.3;\n"
            "                      0 = keep every class that passes the thresholds)\n"
            "  --spread-frames N   within the budget, first the strongest class of every\n"
            "                      stretch of N map images, then strongest first (0 = strongest\n"
            "                      first only, the paper's selection; default)\n"
            "  --bg-desc N         also store N background ORB descriptors from the map images,\n"
            "                      outside every class box (grown 1.5x): the class matchers'\n"
            "                      \"none of the classes\" outcome (default 0, the paper's map)\n"
            "  --train-min-px N    boxes under N px in width or height do not train (default\n"
            "                      100 px for map images of 640 x 480 px or larger, scaled down\n"
            "                      with smaller images: 100 x min(W / 640, H / 480); the summary\n"
            "                      says which was used)\n"
            "  --allow-empty       write the map even when it has no class (it serves only the\n"
            "                      full-map baselines); without it such a run exits 1 saying why\n"
            , prog, prog, prog);
    fprintf(f,
            "  --orb-pre MODE      none (default), equalize, clahe or patchnorm (local mean and\n"
            "                      contrast): photometric normalisation before ORB\n"
            "  --orb-grid W[,S]    dense ORB: upright keypoints every S px (default 4) in the\n"
            "                      image resized to W px wide (0 = FAST corners, default);\n"
            "                      --orb-grid 200 --orb-pre patchnorm is the day/night setting.\n"
            "                      The map records this ORB front end; mmm-localize, mmm-vocab\n"
            "                      and mmm-eval describe query frames and the vocabulary with it\n"
            "  --min-train N       a class also needs N training-size boxes (default 0)\n"
            "  --k N               clusters of the baselines (default: the multicut's C)\n"
            "  --sweep Q,...       also solve at these bias quantiles (report table)\n"
            "  --no-baselines      do not run the other two methods for the report\n"
            "  --compare A B       cross-season invariance of map A's classes against map B\n"
            "  --cell-m M          grid cell of --compare (default 10 m)\n"
            "  -q, --quiet         no progress or info; -v, --verbose more detail\n"
            "  -h, --help          this text; --version  program version\n"
            "Exit: 0 ok, 1 runtime failure (file and offset named) or a map with no class\n"
            "(the cause in figures; --allow-empty writes it), 2 usage error.\n");
}

static int parse_u32(const char *s, uint32_t *out)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno || end == s || *end || v > UINT32_MAX || s[0] == '-')
        return -1;
    *out = (uint32_t)v;
    return 0;
}

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}

/* Apply one config key; returns 0, or -1 on an unknown key / bad value. */
static int config_set(seg_opts_t *o, const char *key, const char *val)
{
    uint32_t u;
    double d;
    if (!strcmp(key, "bias_quantile")) {
        if (parse_double(val, &d) || d < 0 || d > 1)
            return -1;
        if (!o->q_set)
            o->q = d;
    } else if (!strcmp(key, "min_traj")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->min_traj_set)
            o->seg.min_traj = u;
    } else if (!strcmp(key, "min_boxes")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->min_boxes_set)
            o->seg.min_boxes = u;
    } else if (!strcmp(key, "min_frames")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->min_frames_set)
            o->seg.min_frames = u;
    } else if (!strcmp(key, "max_span_frames")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->max_span_set)
            o->seg.max_span_frames = u;
    } else if (!strcmp(key, "spread_frames")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->spread_set)
            o->seg.spread_frames = u;
    } else if (!strcmp(key, "presence")) {
        if (strcmp(val, "train") && strcmp(val, "all"))
            return -1;
        if (!o->train_only_set)
            o->seg.train_only = strcmp(val, "train") == 0;
    } else if (!strcmp(key, "max_ri")) {
        if (parse_double(val, &d) || d < 0 || d > 1)
            return -1;
        if (!o->max_ri_set)
            o->seg.max_ri = d;
    } else if (!strcmp(key, "train_min_box_px")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->train_px_set) {
            o->seg.train_min_box_px = u;
            o->train_px_from = "config";
        }
    } else if (!strcmp(key, "min_train")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->min_train_set)
            o->seg.min_train = u;
    } else if (!strcmp(key, "orb_per_class")) {
        if (parse_u32(val, &u) || !u)
            return -1;
        o->mw.orb_per_class = u;
    } else if (!strcmp(key, "orb_box_scale")) {
        double sc;
        if (parse_double(val, &sc) || sc < 1 || sc > 8)
            return -1;
        o->mw.orb_box_scale = sc;
    } else if (!strcmp(key, "bg_desc")) {
        if (parse_u32(val, &u) || u > (1u << 24))
            return -1;
        if (!o->bg_desc_set)
            o->mw.bg_desc = u;
    } else if (!strcmp(key, "bg_margin")) {
        if (parse_double(val, &d) || d < 1 || d > 8)
            return -1;
        o->mw.bg_margin = d;
    } else if (!strcmp(key, "bg_min_hamming")) {
        if (parse_u32(val, &u) || u > 256)
            return -1;
        o->mw.bg_min_hamming = u;
    } else if (!strcmp(key, "orb_per_box")) {
        if (parse_u32(val, &u) || !u)
            return -1;
        o->mw.orb_per_box = u;
    } else if (!strcmp(key, "orb_features")) {
        if (parse_u32(val, &u) || !u)
            return -1;
        o->mw.orb_features = u;
    } else if (!strcmp(key, "orb_fast_threshold")) {
        if (parse_u32(val, &u) || u > 255)
            return -1;
        o->mw.orb_fast_threshold = (int)u;
    } else if (!strcmp(key, "orb_pre")) {
        int m;
        if (!mmm_cv_orbpre_mode_parse(val, &m))
            return -1;
        if (!o->orb_pre_set)
            o->mw.orb_pre = m;
    } else if (!strcmp(key, "orb_clahe_clip")) {
        if (parse_double(val, &d) || d < 0 || d > 1000)
            return -1;
        o->mw.orb_clahe_clip = d;
    } else if (!strcmp(key, "orb_clahe_tiles")) {
        if (parse_u32(val, &u) || u < 1 || u > 64)
            return -1;
        o->mw.orb_clahe_tiles = u;
    } else if (!strcmp(key, "orb_grid_width")) {
        if (parse_u32(val, &u) || !mmm_cv_orbpre_grid_ok(u, 1))
            return -1;
        if (!o->orb_grid_set)
            o->mw.orb_grid_width = u;
    } else if (!strcmp(key, "orb_grid_step")) {
        if (parse_u32(val, &u) || !mmm_cv_orbpre_grid_ok(0, u))
            return -1;
        if (!o->orb_grid_set)
            o->mw.orb_grid_step = u;
    } else if (!strcmp(key, "orb_gamma")) {
        if (parse_double(val, &d) || d < 0.05 || d > 20)
            return -1;
        o->mw.orb_gamma = d;
    } else if (!strcmp(key, "camera_tol_us")) {
        if (parse_u32(val, &u))
            return -1;
        o->mw.camera_tol_us = u;
    } else if (!strcmp(key, "spacing_m")) {
        if (parse_double(val, &d) || !(d > 0))
            return -1;
        if (!o->spacing_set)
            o->mw.spacing_m = d;
    } else if (!strcmp(key, "k_baseline")) {
        if (parse_u32(val, &u))
            return -1;
        if (!o->k)
            o->k = u;
    } else if (!strcmp(key, "threads")) {
        if (parse_u32(val, &u) || u > MMM_MC_THREADS_MAX)
            return -1;
        if (!o->threads)
            o->threads = u;
    } else if (!strcmp(key, "seed")) {
        if (parse_u32(val, &u))
            return -1;
        o->seed = u;
    } else {
        return -1;
    }
    return 0;
}

/* Read a key = value config; returns 0, 1 (cannot open: runtime), 2 (bad line: usage). */
static int config_load(seg_opts_t *o, const char *path, seg_ui_t *ui)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "%s: error: %s: cannot open config file (%s)\n", ui->prog, path,
                strerror(errno));
        return 1;
    }
    char line[512];
    int ln = 0;
    while (fgets(line, sizeof line, f)) {
        ln++;
        char *p = line;
        char *hash = strchr(p, '#');
        if (hash)
            *hash = '\0';
        while (*p == ' ' || *p == '\t')
            p++;
        size_t n = strlen(p);
        while (n && (p[n - 1] == '\n' || p[n - 1] == '\r' || p[n - 1] == ' ' || p[n - 1] == '\t'))
            p[--n] = '\0';
        if (!*p)
            continue;
        char *eq = strchr(p, '=');
        if (!eq) {
            fprintf(stderr, "%s: error: %s:%d: expected key = value\n", ui->prog, path, ln);
            fclose(f);
            return 2;
        }
        *eq = '\0';
        char *key = p, *val = eq + 1;
        size_t kn = strlen(key);
        while (kn && (key[kn - 1] == ' ' || key[kn - 1] == '\t'))
            key[--kn] = '\0';
        while (*val == ' ' || *val == '\t')
            val++;
        if (config_set(o, key, val)) {
            fprintf(stderr, "%s: error: %s:%d: unknown key or bad value '%s = %s'\n", ui->prog,
                    path, ln, key, val);
            fclose(f);
            return 2;
        }
    }
    fclose(f);
    return 0;
}

enum {
    OPT_EDGES = 256, OPT_CAMERA, OPT_REPORT, OPT_METHOD, OPT_Q, OPT_CONFIG, OPT_MIN_TRAJ,
    OPT_MIN_BOXES, OPT_MIN_FRAMES, OPT_MAX_SPAN, OPT_TRAIN_ONLY, OPT_MAX_RI, OPT_TRAIN_PX, OPT_MIN_TRAIN, OPT_EDGES_CH, OPT_CAMERA_CH, OPT_K, OPT_SWEEP,
    OPT_NO_BASELINES, OPT_THREADS, OPT_SEED, OPT_SPACING, OPT_COMPARE, OPT_CELL, OPT_VERSION,
    OPT_ORB_PRE,
    OPT_ORB_GRID, OPT_SPREAD, OPT_ALLOW_EMPTY, OPT_BG_DESC
};

static int usage_error(seg_ui_t *ui, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int usage_error(seg_ui_t *ui, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "%s: error: ", ui->prog);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    usage(stderr, ui->prog);
    return 2;
}

/* Returns -1 to go on, else an exit code. */
static int parse_args(int argc, char **argv, seg_opts_t *o, seg_ui_t *ui)
{
    static const struct option lo[] = {
        {"edges", required_argument, 0, OPT_EDGES},
        {"camera", required_argument, 0, OPT_CAMERA},
        {"output", required_argument, 0, 'o'},
        {"report", required_argument, 0, OPT_REPORT},
        {"method", required_argument, 0, OPT_METHOD},
        {"bias-quantile", required_argument, 0, OPT_Q},
        {"config", required_argument, 0, OPT_CONFIG},
        {"min-traj", required_argument, 0, OPT_MIN_TRAJ},
        {"min-boxes", required_argument, 0, OPT_MIN_BOXES},
        {"min-frames", required_argument, 0, OPT_MIN_FRAMES},
        {"max-span-frames", required_argument, 0, OPT_MAX_SPAN},
        {"presence", required_argument, 0, OPT_TRAIN_ONLY},
        {"max-ri", required_argument, 0, OPT_MAX_RI},
        {"spread-frames", required_argument, 0, OPT_SPREAD},
        {"bg-desc", required_argument, 0, OPT_BG_DESC},
        {"train-min-px", required_argument, 0, OPT_TRAIN_PX},
        {"min-train", required_argument, 0, OPT_MIN_TRAIN},
        {"edges-channel", required_argument, 0, OPT_EDGES_CH},
        {"camera-channel", required_argument, 0, OPT_CAMERA_CH},
        {"k", required_argument, 0, OPT_K},
        {"sweep", required_argument, 0, OPT_SWEEP},
        {"no-baselines", no_argument, 0, OPT_NO_BASELINES},
        {"allow-empty", no_argument, 0, OPT_ALLOW_EMPTY},
        {"threads", required_argument, 0, OPT_THREADS},
        {"seed", required_argument, 0, OPT_SEED},
        {"spacing-m", required_argument, 0, OPT_SPACING},
        {"orb-pre", required_argument, 0, OPT_ORB_PRE},
        {"orb-grid", required_argument, 0, OPT_ORB_GRID},
        {"compare", required_argument, 0, OPT_COMPARE},
        {"cell-m", required_argument, 0, OPT_CELL},
        {"quiet", no_argument, 0, 'q'},
        {"verbose", no_argument, 0, 'v'},
        {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, OPT_VERSION},
        {0, 0, 0, 0}};
    int c;
    uint32_t u;
    double d;
    optind = 1;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":o:qvh", lo, NULL)) != -1) {
        switch (c) {
        case OPT_EDGES:
            if (o->n_edges >= SEG_MAX_INPUTS)
                return usage_error(ui, "at most %d --edges logs", SEG_MAX_INPUTS);
            o->edges[o->n_edges++] = optarg;
            break;
        case OPT_CAMERA: o->camera = optarg; break;
        case 'o': o->out = optarg; break;
        case OPT_REPORT: o->report = optarg; break;
        case OPT_METHOD:
            if (!strcmp(optarg, "multicut")) o->method = MMM_REPORT_MULTICUT;
            else if (!strcmp(optarg, "equal")) o->method = MMM_REPORT_EQUAL;
            else if (!strcmp(optarg, "spectral")) o->method = MMM_REPORT_SPECTRAL;
            else return usage_error(ui, "--method: unknown method '%s'", optarg);
            break;
        case OPT_Q:
            if (parse_double(optarg, &d) || d < 0 || d > 1)
                return usage_error(ui, "--bias-quantile: expected a number in [0, 1], got '%s'", optarg);
            o->q = d;
            o->q_set = 1;
            break;
        case OPT_CONFIG: o->config = optarg; break;
        case OPT_MIN_TRAJ:
            if (parse_u32(optarg, &u) || !u)
                return usage_error(ui, "--min-traj: expected a count >= 1, got '%s'", optarg);
            o->seg.min_traj = u;
            o->min_traj_set = 1;
            break;
        case OPT_MIN_BOXES:
            if (parse_u32(optarg, &u))
                return usage_error(ui, "--min-boxes: expected a count, got '%s'", optarg);
            o->seg.min_boxes = u;
            o->min_boxes_set = 1;
            break;
        case OPT_MIN_FRAMES:
            if (parse_u32(optarg, &u) || !u)
                return usage_error(ui, "--min-frames: expected a count >= 1, got '%s'", optarg);
            o->seg.min_frames = u;
            o->min_frames_set = 1;
            break;
        case OPT_MAX_SPAN:
            if (parse_u32(optarg, &u))
                return usage_error(ui, "--max-span-frames: expected a count, got '%s'", optarg);
            o->seg.max_span_frames = u;
            o->max_span_set = 1;
            break;
        case OPT_TRAIN_ONLY:
            if (strcmp(optarg, "train") && strcmp(optarg, "all"))
                return usage_error(ui, "--presence: expected train or all, got '%s'", optarg);
            o->seg.train_only = strcmp(optarg, "train") == 0;
            o->train_only_set = 1;
            break;
        case OPT_MAX_RI:
            if (parse_double(optarg, &d) || d < 0 || d > 1)
                return usage_error(ui, "--max-ri: expected a share in [0, 1], got '%s'", optarg);
            o->seg.max_ri = d;
            o->max_ri_set = 1;
            break;
        case OPT_SPREAD:
            if (parse_u32(optarg, &u))
                return usage_error(ui, "--spread-frames: expected a count, got '%s'", optarg);
            o->seg.spread_frames = u;
            o->spread_set = 1;
            break;
        case OPT_BG_DESC:
            if (parse_u32(optarg, &u) || u > (1u << 24))
                return usage_error(ui, "--bg-desc: expected a count up to 16777216, got '%s'",
                                   optarg);
            o->mw.bg_desc = u;
            o->bg_desc_set = 1;
            break;
        case OPT_TRAIN_PX:
            if (parse_u32(optarg, &u))
                return usage_error(ui, "--train-min-px: expected px, got '%s'", optarg);
            o->seg.train_min_box_px = u;
            o->train_px_set = 1;
            o->train_px_from = "--train-min-px";
            break;
        case OPT_MIN_TRAIN:
            if (parse_u32(optarg, &u))
                return usage_error(ui, "--min-train: expected a count, got '%s'", optarg);
            o->seg.min_train = u;
            o->min_train_set = 1;
            break;
        case OPT_EDGES_CH: o->edges_channel = optarg; break;
        case OPT_CAMERA_CH: o->camera_channel = optarg; break;
        case OPT_K:
            if (parse_u32(optarg, &u) || u < 2)
                return usage_error(ui, "--k: expected a count >= 2, got '%s'", optarg);
            o->k = u;
            break;
        case OPT_SWEEP: {
            char buf[512];
            snprintf(buf, sizeof buf, "%s", optarg);
            for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
                if (o->n_sweep >= SEG_MAX_SWEEP)
                    return usage_error(ui, "--sweep: at most %d values", SEG_MAX_SWEEP);
                if (parse_double(tok, &d) || d < 0 || d > 1)
                    return usage_error(ui, "--sweep: '%s' is not a quantile in [0, 1]", tok);
                o->sweep[o->n_sweep++] = d;
            }
            break;
        }
        case OPT_NO_BASELINES: o->no_baselines = 1; break;
        case OPT_ALLOW_EMPTY: o->allow_empty = 1; break;
        case OPT_THREADS:
            if (parse_u32(optarg, &u) || u > MMM_MC_THREADS_MAX)
                return usage_error(ui, "--threads: expected 0..%u, got '%s'", MMM_MC_THREADS_MAX, optarg);
            o->threads = u;
            break;
        case OPT_SEED:
            if (parse_u32(optarg, &u))
                return usage_error(ui, "--seed: expected a number, got '%s'", optarg);
            o->seed = u;
            break;
        case OPT_SPACING:
            if (parse_double(optarg, &d) || !(d > 0))
                return usage_error(ui, "--spacing-m: expected metres > 0, got '%s'", optarg);
            o->mw.spacing_m = d;
            o->spacing_set = 1;
            break;
        case OPT_ORB_PRE:
            if (!mmm_cv_orbpre_mode_parse(optarg, &o->mw.orb_pre))
                return usage_error(ui, "--orb-pre: expected none, equalize, clahe or patchnorm, "
                                   "got '%s'", optarg);
            o->orb_pre_set = 1;
            break;
        case OPT_ORB_GRID: {
            /* WIDTH[,STEP]: 0 = FAST keypoints */
            char wbuf[32];
            const char *comma = strchr(optarg, ',');
            size_t wl = comma ? (size_t)(comma - optarg) : strlen(optarg);
            uint32_t gw = 0, gs = o->mw.orb_grid_step;
            int bad = wl == 0 || wl >= sizeof wbuf;
            if (!bad) {
                memcpy(wbuf, optarg, wl);
                wbuf[wl] = 0;
                bad = parse_u32(wbuf, &gw) != 0;
            }
            if (!bad && comma)
                bad = parse_u32(comma + 1, &gs) != 0;
            if (bad || !mmm_cv_orbpre_grid_ok(gw, gs))
                return usage_error(ui, "--orb-grid: expected WIDTH[,STEP] with WIDTH 0 or "
                                   "%u..%u px and STEP 1..%u px, got '%s'",
                                   MMM_CV_ORBPRE_GRID_MIN_PX, MMM_CV_ORBPRE_GRID_MAX_PX,
                                   MMM_CV_ORBPRE_STEP_MAX_PX, optarg);
            o->mw.orb_grid_width = gw;
            o->mw.orb_grid_step = gs;
            o->orb_grid_set = 1;
            break;
        }
        case OPT_COMPARE:
            o->cmp_a = optarg;
            if (optind >= argc || argv[optind][0] == '-')
                return usage_error(ui, "--compare needs two map files");
            o->cmp_b = argv[optind++];
            break;
        case OPT_CELL:
            if (parse_double(optarg, &d) || !(d > 0))
                return usage_error(ui, "--cell-m: expected metres > 0, got '%s'", optarg);
            o->cell_m = d;
            break;
        case 'q': ui->quiet = 1; break;
        case 'v': ui->verbose = 1; break;
        case 'h': usage(stdout, ui->prog); return 0;
        case OPT_VERSION: printf("mmm-segment %s\n", MMM_VERSION_STRING); return 0;
        case ':': return usage_error(ui, "option '%s' needs a value", argv[optind - 1]);
        default: return usage_error(ui, "unknown option '%s'", argv[optind - 1]);
        }
    }
    if (optind < argc)
        return usage_error(ui, "unexpected argument '%s'", argv[optind]);
    if (o->cmp_a) {
        if (o->n_edges)
            return usage_error(ui, "--compare and --edges do not mix");
        return -1;
    }
    if (!o->n_edges)
        return usage_error(ui, "--edges LOG is required");
    if (!o->out)
        return usage_error(ui, "-o MAP is required");
    return -1;
}

/* ---- --compare ------------------------------------------------------------------------- */

static int run_compare(const seg_opts_t *o, seg_ui_t *ui)
{
    char err[512];
    mmm_map_t *a = NULL, *b = NULL;
    mmm_status_t st = mmm_map_read(o->cmp_a, &a, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, "%s: error: %s\n", ui->prog, err);
        return 1;
    }
    st = mmm_map_read(o->cmp_b, &b, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, "%s: error: %s\n", ui->prog, err);
        mmm_map_free(a);
        return 1;
    }
    mmm_inv_result_t *r = NULL;
    st = mmm_invariance_compare(a, b, o->cell_m > 0 ? o->cell_m : MMM_INV_CELL_M_DEFAULT, &r);
    int rc = 1;
    if (st == MMM_OK && mmm_invariance_json(r, stdout) == MMM_OK)
        rc = 0;
    else
        fprintf(stderr, "%s: error: compare failed (%s)\n", ui->prog, mmm_status_str(st));
    mmm_invariance_destroy(r);
    mmm_map_free(a);
    mmm_map_free(b);
    return rc;
}

/* ---- the --edges run ------------------------------------------------------------------- */

typedef struct seg_cam_ctx {
    mmm_mapwrite_t *mw;
    mmm_report_crops_t *crops;
    mmm_status_t st;
    seg_ui_t *ui;
    uint32_t n_frames;
} seg_cam_ctx_t;

static int cam_want(void *user, uint32_t frame)
{
    seg_cam_ctx_t *c = user;
    ui_progress(c->ui, "camera", (double)(frame + 1) / (double)(c->n_frames ? c->n_frames : 1));
    return mmm_mapwrite_wants(c->mw, frame) || mmm_report_crops_wants(c->crops, frame);
}

static int cam_frame(void *user, uint32_t frame, const mmm_img_u8_t *img)
{
    seg_cam_ctx_t *c = user;
    mmm_status_t st = mmm_mapwrite_add_image(c->mw, frame, img);
    if (st == MMM_OK && c->crops)
        st = mmm_report_crops_add(c->crops, frame, img);
    if (st != MMM_OK) {
        c->st = st;
        return 1;
    }
    return 0;
}

/* Why a selection holds no class, in figures: the first stage that let nothing through. */
static void why_no_class(const mmm_bgraph_t *g, const mmm_segments_t *sg, const seg_opts_t *o,
                         int32_t fw, int32_t fh, char *buf, size_t n)
{
    const mmm_seg_stats_t *S = &sg->stats;
    const mmm_seg_config_t *c = &o->seg;
    const uint32_t T = c->train_min_box_px;
    uint32_t box_train = 0;
    float box_side = 0.0f;
    for (uint32_t b = 0; b < g->n_boxes; b++) {
        const mmm_bgraph_box_t *x = &g->boxes[b];
        if (!(x->w_px >= 0.0f && x->h_px >= 0.0f))
            continue;
        box_train += x->w_px >= (float)T && x->h_px >= (float)T;
        if (fminf(x->w_px, x->h_px) > box_side)
            box_side = fminf(x->w_px, x->h_px);
    }
    if (g->n_boxes == 0) {
        snprintf(buf, n, "not one detector box in the %u map images (frames are %dx%d, %u "
                 "trajectories): nothing to segment; check mmm-mapper's --detector and --model",
                 g->n_frames, fw, fh, g->n_traj);
    } else if (g->n_edges == 0) {
        snprintf(buf, n, "%u detector boxes in %u map images but no trajectory point inside any "
                 "of them (%u trajectories; frames are %dx%d): the mapper tied no track to a box",
                 g->n_boxes, g->n_frames, g->n_traj, fw, fh);
    } else if (c->train_only && S->n_groups_train == 0 && S->group_side_max_px < 1.0f) {
        snprintf(buf, n, "0 of %u segment boxes reach the %u px training minimum: every one is "
                 "a single point or a line (0 px; %u of %u detector boxes reach it, largest %.0f "
                 "px; frames are %dx%d): the trajectories give no box extent; try --presence all",
                 S->n_groups, T, box_train, g->n_boxes, (double)box_side, fw, fh);
    } else if (c->train_only && S->n_groups_train == 0) {
        snprintf(buf, n, "0 of %u segment boxes reach the %u px training minimum (largest %.0f "
                 "px; %u of %u detector boxes reach it, largest %.0f px; frames are %dx%d): "
                 "lower --train-min-px (to %.0f at most) or use larger images",
                 S->n_groups, T, (double)S->group_side_max_px, box_train, g->n_boxes,
                 (double)box_side, fw, fh, floor((double)S->group_side_max_px));
    } else if (S->n_candidates == 0) {
        char extra[128] = "";
        size_t k = 0;
        if (c->min_train)
            k += (size_t)snprintf(extra + k, sizeof extra - k, ", %u have < %u training boxes",
                                  S->fail_train, c->min_train);
        if (c->max_span_frames && k < sizeof extra)
            snprintf(extra + k, sizeof extra - k, ", %u span > %u images", S->fail_span,
                     c->max_span_frames);
        snprintf(buf, n, "none of the %u segments passes the class thresholds: %u have < %u "
                 "trajectories (the largest has %u), %u < %u boxes, %u are held by < %u "
                 "%simages%s (a segment may fail several); %u of %u segment boxes reach the %u "
                 "px training minimum (frames are %dx%d): lower --min-traj, --min-boxes, "
                 "--min-frames%s",
                 S->n_labels, S->fail_traj, c->min_traj, S->traj_max, S->fail_boxes,
                 c->min_boxes, S->fail_frames, c->min_frames,
                 c->train_only ? "training-size " : "", extra, S->n_groups_train, S->n_groups,
                 T, fw, fh, c->train_only ? " or --train-min-px, or use --presence all" : "");
    } else {
        snprintf(buf, n, "%u segments pass the class thresholds (holding %.1f %% of the %u map "
                 "images) but none fits the R_i budget of %.2f (%.0f images): raise --max-ri "
                 "(0 = no budget)",
                 S->n_candidates, 100.0 * S->r_i_candidates, g->n_frames, c->max_ri,
                 floor(c->max_ri * (double)g->n_frames + 1e-9));
    }
}

static mmm_status_t run_multicut(const mmm_bgraph_t *g, const seg_opts_t *o, seg_ui_t *ui,
                                 uint32_t *labels, mmm_mc_result_t *res)
{
    mmm_mc_settings_t s;
    mmm_mc_settings_default(&s);
    if (o->threads)
        s.threads = o->threads;
    seg_solve_cb_t cb = {ui};
    s.progress = solve_progress;
    s.progress_user = &cb;
    s.log = ui_log;
    s.log_user = ui;
    return mmm_mc_solve(g->n_vertices, g->n_edges, g->edge_u, g->edge_v, g->cost, &s, labels, res);
}

static int run_edges(seg_opts_t *o, seg_ui_t *ui)
{
    double t0 = mono_ms();
    int rc = 1;
    mmm_status_t st;
    mmm_report_input_t inputs[SEG_MAX_INPUTS];
    memset(inputs, 0, sizeof inputs);
    mmm_bgraph_t *g = NULL;
    uint32_t *labels[MMM_REPORT_NMETHODS] = {NULL, NULL, NULL};
    mmm_segments_t *segs[MMM_REPORT_NMETHODS] = {NULL, NULL, NULL};
    mmm_mapwrite_t *mw = NULL;
    mmm_report_crops_t *crops = NULL;
    mmm_report_sweep_t sweep[SEG_MAX_SWEEP];
    uint32_t *sweep_labels = NULL;
    mmm_report_t rep;
    memset(&rep, 0, sizeof rep);
    memset(sweep, 0, sizeof sweep);

    /* 1. read the logs */
    long long total_bytes = 0, done_bytes = 0;
    for (uint32_t i = 0; i < o->n_edges; i++) {
        FILE *f = fopen(o->edges[i], "rb");
        if (f) {
            if (fseek(f, 0, SEEK_END) == 0)
                total_bytes += ftell(f);
            fclose(f);
        }
    }
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(ui_log, ui);
    if (!b) {
        ui_log(ui, MMM_LOG_ERROR, "out of memory");
        return 1;
    }
    uint32_t run = 0;
    int64_t prev_seq = -1;
    int any = 0;
    for (uint32_t i = 0; i < o->n_edges; i++) {
        mmm_edgelog_t *r = NULL;
        st = mmm_edgelog_open(o->edges[i], o->edges_channel, ui_log, ui, &r);
        if (st != MMM_OK) {
            if (st == MMM_E_INVAL)
                fprintf(stderr, "%s: error: %s: bad channel name (offset 0)\n", ui->prog, o->edges[i]);
            mmm_bgraph_builder_destroy(b);
            return 1;
        }
        inputs[i].path = o->edges[i];
        const mmm_msg_edges_t *m;
        int64_t off = 0;
        int first = 1;
        while ((st = mmm_edgelog_next(r, &m, &off)) == MMM_OK) {
            if (any && m->seq <= prev_seq) {
                run++;
                mmm_logf(ui_log, ui, MMM_LOG_WARN,
                         "%s: seq %lld at offset %lld does not follow %lld: a new run (#%u); its "
                         "track ids are kept apart",
                         o->edges[i], (long long)m->seq, (long long)off, (long long)prev_seq, run);
            }
            if (first) {
                inputs[i].run = run;
                first = 0;
            }
            any = 1;
            prev_seq = m->seq;
            st = mmm_bgraph_builder_add(b, m, run);
            if (st != MMM_OK) {
                ui_endline(ui);
                fprintf(stderr, "%s: error: %s: message at offset %lld: %s\n", ui->prog,
                        o->edges[i], (long long)off, mmm_status_str(st));
                mmm_edgelog_destroy(r);
                mmm_bgraph_builder_destroy(b);
                return 1;
            }
            if (total_bytes > 0)
                ui_progress(ui, "reading",
                            (double)(done_bytes + mmm_edgelog_position(r)) / (double)total_bytes);
        }
        inputs[i].st = *mmm_edgelog_stats(r);
        done_bytes += inputs[i].st.file_bytes;
        if (inputs[i].st.edge_events == 0)
            mmm_logf(ui_log, ui, MMM_LOG_WARN, "%s: no %s messages (%llu events read)",
                     o->edges[i], o->edges_channel ? o->edges_channel : MMM_EDGELOG_CHANNEL_DEFAULT,
                     (unsigned long long)inputs[i].st.events);
        mmm_edgelog_destroy(r);
    }
    ui_endline(ui);
    st = mmm_bgraph_builder_finish(b, o->q, &g);
    if (st != MMM_OK) {
        ui_log(ui, MMM_LOG_ERROR, "cannot build the graph (out of memory)");
        return 1;
    }
    if (g->n_frames == 0) {
        fprintf(stderr, "%s: error: %s: no edge messages in the input (offset %lld)\n", ui->prog,
                o->edges[0], (long long)inputs[0].st.end_offset);
        goto done;
    }
    mmm_logf(ui_log, ui, MMM_LOG_INFO,
             "graph: %u map images, %u trajectories, %u boxes, %u edges; c_o = %.4f (q = %.2f)",
             g->n_frames, g->n_traj, g->n_boxes, g->n_edges, g->bias, g->quantile);
    if (g->stats.bad_edges || g->stats.dup_edges)
        mmm_logf(ui_log, ui, MMM_LOG_WARN, "refused %llu bad and %llu duplicate edges",
                 (unsigned long long)g->stats.bad_edges, (unsigned long long)g->stats.dup_edges);

    rep.version = MMM_VERSION_STRING;
    rep.g = g;
    rep.inputs = inputs;
    rep.n_inputs = o->n_edges;
    rep.primary = o->method;
    rep.segcfg = &o->seg;
    /* the map images' size, and the training box side for it */
    int32_t fw = 0, fh = 0;
    double s_lo = 0, s_hi = 0;
    for (uint32_t f = 0; f < g->n_frames; f++) {
        if (g->frames[f].width_px > fw)
            fw = g->frames[f].width_px;
        if (g->frames[f].height_px > fh)
            fh = g->frames[f].height_px;
        if (f == 0 || g->frames[f].s_m < s_lo)
            s_lo = g->frames[f].s_m;
        if (f == 0 || g->frames[f].s_m > s_hi)
            s_hi = g->frames[f].s_m;
    }
    if (!o->train_px_from) {
        o->seg.train_min_box_px =
            mmm_seg_train_px_for_frame(fw > 0 ? (uint32_t)fw : 0, fh > 0 ? (uint32_t)fh : 0);
        o->train_px_from = o->seg.train_min_box_px == MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT
                               ? "default" : "scaled to the frame size";
        if (o->seg.train_min_box_px != MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT)
            mmm_logf(ui_log, ui, MMM_LOG_INFO,
                     "training boxes: at least %u px (the %u px default scaled to %dx%d map "
                     "images; --train-min-px sets it)",
                     o->seg.train_min_box_px, MMM_SEG_TRAIN_MIN_BOX_PX_DEFAULT, fw, fh);
    }
    rep.train_px_from = o->train_px_from;
    rep.frame_width_px = fw;
    rep.frame_height_px = fh;
    static const char *const names[MMM_REPORT_NMETHODS] = {"multicut", "equal", "spectral"};
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++)
        rep.methods[m].name = names[m];
    int want[MMM_REPORT_NMETHODS] = {0, 0, 0};
    want[o->method] = 1;
    if (o->report && !o->no_baselines)
        want[0] = want[1] = want[2] = 1;
    if ((want[1] || want[2]) && !o->k)
        want[0] = 1; /* the baselines' k defaults to the multicut's C */
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++)
        if (want[m]) {
            labels[m] = malloc(((size_t)g->n_vertices + 1) * sizeof *labels[m]);
            if (!labels[m]) {
                ui_log(ui, MMM_LOG_ERROR, "out of memory");
                goto done;
            }
        }

    /* 2. segment */
    if (want[MMM_REPORT_MULTICUT]) {
        mmm_mc_result_t res;
        memset(&res, 0, sizeof res);
        st = run_multicut(g, o, ui, labels[0], &res);
        ui_endline(ui);
        if (st != MMM_OK) {
            fprintf(stderr, "%s: error: multicut failed (%s)\n", ui->prog, mmm_status_str(st));
            goto done;
        }
        st = mmm_segments_build(g, labels[0], &o->seg, &segs[0]);
        if (st != MMM_OK)
            goto fail_status;
        mmm_report_method_t *mt = &rep.methods[0];
        mt->ran = 1;
        mt->labels = labels[0];
        mt->seg = segs[0];
        mt->objective = res.objective;
        mt->objective_gaec = res.objective_gaec;
        mt->solve_ms = res.time_ms;
        snprintf(mt->note, sizeof mt->note,
                 "GAEC+KLj: %u components, %u independent sub-problems (largest %u vertices), "
                 "objective %.4f (GAEC %.4f)",
                 res.components, res.subproblems, res.largest_subproblem, res.objective,
                 res.objective_gaec);
    }
    uint32_t k = o->k ? o->k : (segs[0] && segs[0]->n_classes >= 2 ? segs[0]->n_classes : SEG_K_DEFAULT);
    for (int m = 1; m < MMM_REPORT_NMETHODS; m++) {
        if (!want[m])
            continue;
        mmm_report_method_t *mt = &rep.methods[m];
        uint32_t km = k;
        if (km >= g->n_vertices)
            km = g->n_vertices > 2 ? g->n_vertices - 1 : 2;
        if (m == MMM_REPORT_SPECTRAL && km > MMM_BASELINE_SPECTRAL_K_MAX)
            km = MMM_BASELINE_SPECTRAL_K_MAX;
        mt->k = km;
        double ts = mono_ms();
        if (m == MMM_REPORT_EQUAL) {
            st = mmm_baseline_equal(g, km, labels[m]);
            snprintf(mt->note, sizeof mt->note, "%u equal-length subsequences of the route", km);
        } else {
            /* Lanczos basis (2k+20 vectors) plus the embedding: skip a report-only run that
             * would not fit comfortably */
            double need_mb = (double)g->n_vertices * (3.0 * km + 20.0) * 8.0 / 1048576.0;
            if (m != o->method && need_mb > SEG_SPECTRAL_REPORT_MAX_MB) {
                snprintf(mt->note, sizeof mt->note,
                         "skipped: would need about %.0f MB (> %d MB); run --method spectral",
                         need_mb, SEG_SPECTRAL_REPORT_MAX_MB);
                mmm_logf(ui_log, ui, MMM_LOG_INFO, "spectral baseline %s", mt->note);
                continue;
            }
            mmm_spectral_info_t info;
            memset(&info, 0, sizeof info);
            st = g->n_vertices > 2 ? mmm_baseline_spectral(g, km, o->seed, labels[m], &info)
                                   : MMM_E_INVAL;
            ui_endline(ui);
            snprintf(mt->note, sizeof mt->note,
                     "k = %u clusters; %u eigenvectors converged (smallest kept eigenvalue %.4f) "
                     "in %.0f ms; %u k-means iterations",
                     km, info.nconv, info.lambda_min, info.eig_ms, info.kmeans_iter);
        }
        mt->solve_ms = mono_ms() - ts;
        if (st != MMM_OK) {
            snprintf(mt->note, sizeof mt->note, "failed: %s", mmm_status_str(st));
            mmm_logf(ui_log, ui, m == o->method ? MMM_LOG_ERROR : MMM_LOG_WARN,
                     "%s baseline failed (%s)", names[m], mmm_status_str(st));
            if (m == o->method)
                goto done;
            continue;
        }
        st = mmm_mc_objective(g->n_vertices, g->n_edges, g->edge_u, g->edge_v, g->cost,
                              labels[m], &mt->objective);
        if (st != MMM_OK)
            goto fail_status;
        st = mmm_segments_build(g, labels[m], &o->seg, &segs[m]);
        if (st != MMM_OK)
            goto fail_status;
        mt->ran = 1;
        mt->labels = labels[m];
        mt->seg = segs[m];
    }
    const mmm_segments_t *ps = segs[o->method];
    char why[1024];
    if (ps->n_classes == 0) {
        /* a map with no class serves no MMM classifier: say why, in figures, and stop unless
         * asked to write it anyway (the full-map baselines can use it) */
        why_no_class(g, ps, o, fw, fh, why, sizeof why);
        rep.no_class_reason = why;
        ui_endline(ui);
        if (!o->allow_empty) {
            fprintf(stderr, "%s: error: %s: no class (%s): %s; the map would serve no MMM "
                    "classifier, so %s is not written (--allow-empty writes it)\n", ui->prog,
                    o->edges[0], names[o->method], why, o->out);
            goto done;
        }
        fprintf(stderr, "%s: warning: %s: no class (%s): %s; writing %s anyway "
                "(--allow-empty): it serves only the full-map baselines\n", ui->prog,
                o->edges[0], names[o->method], why, o->out);
    } else {
        /* degenerate maps: say so, with the figures (the map is still usable) */
        const mmm_seg_stats_t *S = &ps->stats;
        double a = g->frames[S->first_class_frame].s_m, z = g->frames[S->last_class_frame].s_m;
        double route = s_hi - s_lo;
        if (ps->n_classes == 1)
            mmm_logf(ui_log, ui, MMM_LOG_WARN,
                     "only 1 class (map images %u..%u of %u): an MMM classifier can only say "
                     "whether a frame looks like it, so most of the route gets no place evidence",
                     S->first_class_frame, S->last_class_frame, g->n_frames);
        if (route > 0 && (z - a) < SEG_WARN_CLASS_SPAN_SHARE * route)
            mmm_logf(ui_log, ui, MMM_LOG_WARN,
                     "the %u class%s between s = %.1f and %.1f m (map images %u..%u), %.0f %% "
                     "of the %.1f m route: test runs elsewhere see no class and are left out by "
                     "mmm-eval's segment filter",
                     ps->n_classes, ps->n_classes == 1 ? " lies" : "es lie", a, z,
                     S->first_class_frame, S->last_class_frame,
                     100.0 * (z - a) / route, route);
    }

    /* 3. the map (with ORB models from the camera log) */
    mmm_mapwrite_config_t mwc = o->mw;
    mwc.log = ui_log;
    mwc.log_user = ui;
    st = mmm_mapwrite_create(g, ps, &mwc, &mw);
    if (st != MMM_OK)
        goto fail_status;
    if (o->report && o->camera) {
        crops = mmm_report_crops_create(g, ps, SEG_TILE_PX);
        if (!crops) {
            st = MMM_E_NOMEM;
            goto fail_status;
        }
    }
    if (o->camera) {
        seg_cam_ctx_t cc = {mw, crops, MMM_OK, ui, g->n_frames};
        ui_progress(ui, "camera", 0.0);
        st = mmm_mapwrite_camera_pass(o->camera, o->camera_channel, g, mwc.camera_tol_us,
                                      cam_want, cam_frame, &cc, ui_log, ui, &rep.camera);
        ui_endline(ui);
        if (st == MMM_OK)
            st = cc.st;
        if (st != MMM_OK) {
            fprintf(stderr, "%s: error: %s: camera pass failed (%s, offset %lld)\n", ui->prog,
                    o->camera, mmm_status_str(st), (long long)rep.camera.end_offset);
            goto done;
        }
        rep.camera_path = o->camera;
        if (rep.camera.matched == 0)
            mmm_logf(ui_log, ui, MMM_LOG_WARN,
                     "%s: no camera frame matches a map image by utime (%llu frames on the "
                     "channel): no appearance models",
                     o->camera, (unsigned long long)rep.camera.camera_events);
    } else if (ps->n_classes) {
        mmm_logf(ui_log, ui, MMM_LOG_INFO, "no --camera: the map's classes carry no ORB descriptors");
    }
    const mmm_msg_map_t *mapmsg = NULL;
    st = mmm_mapwrite_finish(mw, &mapmsg);
    if (st != MMM_OK)
        goto fail_status;
    char err[512];
    st = mmm_mapwrite_write(mw, o->out, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, "%s: error: %s\n", ui->prog, err);
        goto done;
    }
    rep.map_path = o->out;
    rep.map = mmm_mapwrite_stats(mw);
    if (o->camera && ps->n_classes && rep.map->classes_without_desc)
        mmm_logf(ui_log, ui, MMM_LOG_WARN,
                 "%u of %u classes have no ORB descriptor (%u descriptors from %u of %u training "
                 "boxes; ORB keeps a 31 px border, so boxes and images of a few tens of px give "
                 "none; frames are %dx%d): mmm-bow and index cannot recognise them",
                 rep.map->classes_without_desc, ps->n_classes, rep.map->ndesc,
                 rep.map->boxes_described, rep.map->train_boxes, fw, fh);

    /* 4. bias sweep */
    if (o->n_sweep) {
        sweep_labels = malloc(((size_t)g->n_vertices + 1) * sizeof *sweep_labels);
        if (!sweep_labels) {
            st = MMM_E_NOMEM;
            goto fail_status;
        }
        double q0 = g->quantile;
        for (uint32_t i = 0; i < o->n_sweep; i++) {
            st = mmm_bgraph_set_bias(g, o->sweep[i]);
            mmm_mc_result_t res;
            memset(&res, 0, sizeof res);
            if (st == MMM_OK)
                st = run_multicut(g, o, ui, sweep_labels, &res);
            ui_endline(ui);
            mmm_segments_t *sw = NULL;
            if (st == MMM_OK)
                st = mmm_segments_build(g, sweep_labels, &o->seg, &sw);
            if (st != MMM_OK)
                goto fail_status;
            sweep[i].q = o->sweep[i];
            sweep[i].bias = g->bias;
            sweep[i].segments = res.components;
            sweep[i].st = sw->stats;
            sweep[i].objective = res.objective;
            sweep[i].solve_ms = res.time_ms;
            mmm_segments_destroy(sw);
            mmm_logf(ui_log, ui, MMM_LOG_INFO, "sweep q=%.2f: C=%u R_i=%.3f R_p=%.4f",
                     o->sweep[i], sweep[i].st.n_classes, sweep[i].st.r_i, sweep[i].st.r_p);
        }
        rep.sweep = sweep;
        rep.n_sweep = o->n_sweep;
        st = mmm_bgraph_set_bias(g, q0);
        if (st != MMM_OK)
            goto fail_status;
    }

    /* 5. report and summary */
    rep.total_ms = mono_ms() - t0;
    if (o->report) {
        st = mmm_report_write_dir(&rep, o->report, crops, ui_log, ui);
        if (st != MMM_OK)
            goto done;
    }
    st = mmm_report_json(&rep, 0, stdout);
    if (st != MMM_OK || fflush(stdout) != 0) {
        fprintf(stderr, "%s: error: cannot write to stdout\n", ui->prog);
        goto done;
    }
    rc = 0;
    goto done;
fail_status:
    fprintf(stderr, "%s: error: %s\n", ui->prog, mmm_status_str(st));
done:
    ui_endline(ui);
    free(sweep_labels);
    mmm_report_crops_destroy(crops);
    mmm_mapwrite_destroy(mw);
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++) {
        mmm_segments_destroy(segs[m]);
        free(labels[m]);
    }
    mmm_bgraph_destroy(g);
    return rc;
}

int mmm_segment_edges_main(int argc, char **argv)
{
    seg_ui_t ui;
    memset(&ui, 0, sizeof ui);
    ui.prog = "mmm-segment";
    ui.tty = isatty(2);
    ui.last_ms = -1e9;
    seg_opts_t o;
    memset(&o, 0, sizeof o);
    o.q = MMM_BGRAPH_QUANTILE_DEFAULT;
    o.method = MMM_REPORT_MULTICUT;
    o.seed = SEG_SEED_DEFAULT;
    mmm_seg_config_default(&o.seg);
    mmm_mapwrite_config_default(&o.mw);
    int rc = parse_args(argc, argv, &o, &ui);
    if (rc >= 0)
        return rc;
    if (o.config) {
        rc = config_load(&o, o.config, &ui);
        if (rc)
            return rc;
    }
    if (mmm_seg_config_check(&o.seg) != MMM_OK)
        return usage_error(&ui, "class thresholds: min_traj and min_frames must be >= 1");
    if (o.cmp_a)
        return run_compare(&o, &ui);
    return run_edges(&o, &ui);
}
