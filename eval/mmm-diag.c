/* mmm-diag: where the place information of a minimal map is lost (issue 14 §2). For one map
 * and one query traversal with ground truth it measures, in three stages:
 *   coverage     the share of map images that hold a class, the share of route stretches of
 *                --run-length-m that hold one, the longest stretch without one, and the share
 *                of query frames that have a class within --overlap-m of their true position;
 *   recognition  per classifier and query frame: the class it ranks first (the class whose
 *                best map image scores highest) against the classes that truly lie there
 *                (class top-1 / top-5), and on frames where no class lies, the share of its
 *                score mass on map images farther than --correct-m from the truth;
 *   integration  the evaluation protocol (mmm_eval.h, the same runs as mmm-eval) fed by an
 *                oracle that gives the true classes' images score 1 (flat where no class
 *                lies), beside each classifier's own Top-X: the oracle row is what the MCL
 *                makes of perfect recognition on this map; and each classifier's scores made
 *                flat on the frames where no class lies ("+gate": what a perfect presence
 *                detector in front of that classifier would give).
 * --out DIR writes diag.json and route_<classifier>.png (true position against the position
 * the classifier reports, truth overlaid). Uses the query ground truth only to score. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <lcm/eventlog.h>

#include "mmm_cnntool.h"
#include "mmm_eval.h"
#include "mmm_localizer.h"
#include "mmm_loctool.h"
#include "mmm_map.h"
#include "mmm_mcl.h"
#include "mmm_plot.h"

#define PROG "mmm-diag"
#define MAX_VPC 6
#define TOPC 5 /* class top-k of the recognition figures */

static int quiet_flag;

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " --map MAP --query-log LOG [options]\n"
            "Where a minimal map loses place information: coverage, recognition, integration.\n"
            "  --map FILE           segment map (mmm-segment; mmm-cnnproto for mmm-cnn)\n"
            "  --map-log FILE       LCM log of the map run (needed by mmm-cnn)\n"
            "  --query-log FILE     LCM log of the query run (CAMERA, POSE, POSE_GT)\n"
            "  --vpc LIST           classifiers, comma-separated (mmm-bow,index)\n"
            "  --cnn OPTS           mmm-cnn settings (as mmm-eval)\n"
            "  --config FILE        localizer settings (as mmm-localize)\n"
            "  --out DIR            write diag.json and route_<classifier>.png\n"
            "  --start-every-m M --run-length-m M --nms-m M --correct-m M --overlap-m M\n"
            "  --topx LIST          the protocol, as mmm-eval (100, 10, 10, 10, = correct;\n"
            "                       10,20,50,100,200)\n"
            "  --camera-channel NAME (CAMERA) --pose-channel NAME (POSE) --gt-channel NAME (POSE_GT)\n"
            "  -q, --quiet   -h, --help   --version\n"
            "stdout: the three tables. Exit 0 ok, 1 runtime failure, 2 usage error.\n");
}

static void logq(void *user, int level, const char *msg)
{
    (void)user;
    if (quiet_flag && level > MMM_LOG_WARN)
        return;
    fprintf(stderr, PROG ": %s%s\n", level == MMM_LOG_ERROR ? "error: " :
            level == MMM_LOG_WARN ? "warning: " : "", msg);
}

static int parse_dbl(const char *s, double *out)
{
    char *e;
    errno = 0;
    double v = strtod(s, &e);
    if (errno || e == s || *e || !isfinite(v) || v < 0)
        return 0;
    *out = v;
    return 1;
}

typedef struct diag_vpc {
    char name[32];
    const mmm_vpc_ops_t *ops;
    mmm_localizer_t loc;
    void *mem;
    mmm_ct_t *cnn;
    int ok;
    float *scores;      /* nframes x nhyps, for the protocol */
    double *said_s;     /* nframes: route position of the best map image (NaN: no score) */
    /* recognition */
    uint32_t frames_true;      /* frames with a true class */
    uint32_t top1, top5;       /* of those: true class ranked first / among the first 5 */
    uint32_t answered_true;    /* of those: any non-zero score */
    uint32_t frames_none;      /* frames with no true class */
    uint32_t answered_none;    /* of those: any non-zero score (spurious) */
    double off_mass_none;      /* sum over frames_none of the score share beyond correct_m */
    double off_mass_true;      /* the same over frames_true */
    uint32_t place_hit_true;   /* frames_true whose best image lies within correct_m */
    double *top_score;         /* nframes: the best map image's score (0: no answer) */
    mmm_eval_result_t res;
    float *gated;              /* nframes x nhyps: scores, zeroed on frames with no true class */
    mmm_eval_result_t gres;    /* the protocol on the gated scores */
} diag_vpc_t;

/* the classes with an entry at a map image within r of s (flags per class) */
static uint32_t true_classes(const mmm_map_t *map, double s, double r, uint8_t *flag)
{
    memset(flag, 0, (size_t)map->m.nclasses);
    uint32_t n = 0;
    for (int32_t i = 0; i < map->m.nimages; i++) {
        if (fabs(map->m.image_s_m[i] - s) > r)
            continue;
        for (uint32_t e = map->entry_begin[i]; e < map->entry_begin[i + 1]; e++)
            if (!flag[map->entry_class[e]]) {
                flag[map->entry_class[e]] = 1;
                n++;
            }
    }
    return n;
}

/* AUC of score as a detector of "a class lies here": the probability that a frame with a
 * true class scores higher than one without (ties count half); NaN without both kinds */
static double presence_auc(const double *score, const uint8_t *truth, size_t n)
{
    double pairs = 0, wins = 0;
    for (size_t a = 0; a < n; a++) {
        if (!truth[a])
            continue;
        for (size_t b = 0; b < n; b++) {
            if (truth[b])
                continue;
            pairs += 1;
            wins += score[a] > score[b] ? 1.0 : score[a] == score[b] ? 0.5 : 0.0;
        }
    }
    return pairs > 0 ? wins / pairs : NAN;
}

static void print_eval_row(const char *name, const mmm_eval_result_t *r, uint32_t ntopx)
{
    printf("%-12s %5u", name, r->runs_used);
    for (uint32_t x = 0; x < ntopx; x++) {
        if (r->runs_used == 0)
            printf(" %8s", "n/a");
        else
            printf(" %8.1f", 100.0 * r->acc[x]);
    }
    printf("\n");
}

int main(int argc, char **argv)
{
    const char *map_path = NULL, *map_log = NULL, *query_log = NULL, *vpc_list = "mmm-bow,index",
               *out_dir = NULL, *cfg_path = NULL, *cnn_opts = NULL, *cam_ch = "CAMERA",
               *pose_ch = "POSE", *gt_ch = "POSE_GT";
    mmm_eval_params_t prm = mmm_eval_params_default();
    int have_overlap = 0;
    enum { O_MAP = 256, O_MLOG, O_QLOG, O_VPC, O_OUT, O_CFG, O_CNN, O_SE, O_RL, O_NMS, O_COR,
           O_OV, O_TOPX, O_CAM, O_POSE, O_GT, O_VER };
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP},          {"map-log", required_argument, 0, O_MLOG},
        {"query-log", required_argument, 0, O_QLOG},   {"vpc", required_argument, 0, O_VPC},
        {"out", required_argument, 0, O_OUT},          {"config", required_argument, 0, O_CFG},
        {"cnn", required_argument, 0, O_CNN},
        {"start-every-m", required_argument, 0, O_SE}, {"run-length-m", required_argument, 0, O_RL},
        {"nms-m", required_argument, 0, O_NMS},        {"correct-m", required_argument, 0, O_COR},
        {"overlap-m", required_argument, 0, O_OV},     {"topx", required_argument, 0, O_TOPX},
        {"camera-channel", required_argument, 0, O_CAM},
        {"pose-channel", required_argument, 0, O_POSE}, {"gt-channel", required_argument, 0, O_GT},
        {"quiet", no_argument, 0, 'q'},                {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, O_VER},            {0, 0, 0, 0}};
    int c;
    opterr = 0; /* our own message: the option and what is wrong */
    while ((c = getopt_long(argc, argv, "qh", opts, NULL)) != -1) {
        int ok = 1;
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_MLOG: map_log = optarg; break;
        case O_QLOG: query_log = optarg; break;
        case O_VPC: vpc_list = optarg; break;
        case O_OUT: out_dir = optarg; break;
        case O_CFG: cfg_path = optarg; break;
        case O_CNN: cnn_opts = optarg; break;
        case O_SE: ok = parse_dbl(optarg, &prm.start_every_m) && prm.start_every_m > 0; break;
        case O_RL: ok = parse_dbl(optarg, &prm.run_length_m); break;
        case O_NMS: ok = parse_dbl(optarg, &prm.nms_m); break;
        case O_COR: ok = parse_dbl(optarg, &prm.correct_m); break;
        case O_OV: ok = parse_dbl(optarg, &prm.overlap_m); have_overlap = 1; break;
        case O_TOPX: ok = mmm_eval_parse_topx(optarg, &prm); break;
        case O_CAM: cam_ch = optarg; break;
        case O_POSE: pose_ch = optarg; break;
        case O_GT: gt_ch = optarg; break;
        case 'q': quiet_flag = 1; break;
        case 'h': usage(stdout); return 0;
        case O_VER: printf(PROG " 0.1.0\n"); return 0;
        default:
            fprintf(stderr, PROG ": error: option '%s': unknown, or its value is missing\n",
                    argv[optind - 1]);
            usage(stderr);
            return 2;
        }
        if (!ok) {
            fprintf(stderr, PROG ": error: bad value '%s' (distances >= 0; --topx ascending "
                    "integers)\n", optarg);
            usage(stderr);
            return 2;
        }
    }
    if (!have_overlap)
        prm.overlap_m = prm.correct_m;
    if (!map_path || !query_log || optind != argc) {
        fprintf(stderr, PROG ": error: --map and --query-log are required\n");
        usage(stderr);
        return 2;
    }
    static diag_vpc_t runs[MAX_VPC];
    uint32_t nrun = 0;
    {
        char buf[256];
        snprintf(buf, sizeof buf, "%s", vpc_list);
        for (char *t = strtok(buf, ","); t; t = strtok(NULL, ",")) {
            const mmm_vpc_ops_t *ops = mmm_vpc_find(t);
            if (!ops || nrun == MAX_VPC) {
                fprintf(stderr, PROG ": error: unknown classifier '%s' (known: %s)\n", t,
                        mmm_vpc_names());
                return 2;
            }
            snprintf(runs[nrun].name, sizeof runs[nrun].name, "%s", t);
            runs[nrun++].ops = ops;
        }
    }
    char err[1024];
    int rc = 1;
    mmm_map_t *map = NULL;
    mmm_lt_poses_t pose = {0}, gt = {0};
    double *s_odo = NULL, *s_gt = NULL;
    uint8_t *scored = NULL, *has_class = NULL, *tflag = NULL, *truth_any = NULL;
    float *oracle = NULL, *cls = NULL;
    void *mcl_mem = NULL;
    mmm_eval_result_t ores = {0};
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    if (map->m.nclasses <= 0) {
        fprintf(stderr, PROG ": error: %s holds no class: nothing to diagnose\n", map_path);
        goto done;
    }
    mmm_localizer_config_t cfg = mmm_localizer_config_default();
    cfg.log = logq;
    cfg.hyp_spacing_m = 0; /* unset: from the map (mmm_lt_hyp_spacing) */
    if (cfg_path && mmm_lt_config_file(cfg_path, &cfg, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    char do_from[160];
    mmm_lt_hyp_spacing(map, &cfg.hyp_spacing_m, do_from, sizeof do_from);
    if (mmm_lt_scan_log(query_log, cam_ch, pose_ch, logq, NULL, NULL, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    size_t ncam = 0;
    if (mmm_lt_read_poses(query_log, cam_ch, pose_ch, gt_ch, &pose, &gt, &ncam, err,
                          sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    if (ncam == 0 || pose.n == 0) {
        fprintf(stderr, PROG ": error: %s: %zu %s frames, %zu %s poses: nothing to diagnose\n",
                query_log, ncam, cam_ch, pose.n, pose_ch);
        goto done;
    }
    int use_gt = gt.n > 0;
    const uint32_t nimg = (uint32_t)map->m.nimages, ncls = (uint32_t)map->m.nclasses;
    mmm_mcl_config_t mc = {map->m.route_length_m, cfg.hyp_spacing_m};
    for (uint32_t i = 0; i < nimg; i++)
        if (map->m.image_s_m[i] > mc.route_length_m)
            mc.route_length_m = map->m.image_s_m[i];
    const uint32_t nh = mmm_mcl_count(&mc);
    if (!quiet_flag)
        fprintf(stderr, PROG ": MCL: D_o %g m (%s), %u hypotheses on the %g m route\n",
                mc.spacing_m, do_from, nh, mc.route_length_m);
    (void)mmm_lt_scale_warnings(mc.spacing_m, mc.route_length_m, prm.correct_m, prm.nms_m,
                                prm.ntopx ? prm.topx[prm.ntopx - 1] : 0, logq, NULL);
    mmm_mcl_t mcl;
    size_t mcl_need = mmm_mcl_mem_size(&mc);
    mcl_mem = mcl_need ? malloc(mcl_need) : NULL;
    if (!mcl_mem || mmm_mcl_init(&mcl, &mc, mcl_mem, mcl_need) != MMM_OK) {
        fprintf(stderr, PROG ": error: MCL for route %g m, D_o %g m\n", mc.route_length_m,
                mc.spacing_m);
        goto done;
    }
    for (uint32_t k = 0; k < nrun; k++) {
        diag_vpc_t *r = &runs[k];
        mmm_localizer_config_t lc = cfg;
        lc.vpc = r->ops;
        if (mmm_ct_is_cnn(r->name)) {
            mmm_ct_opts_t co = mmm_ct_opts_default();
            co.equalize = cfg.equalize;
            snprintf(co.cam_ch, sizeof co.cam_ch, "%s", cam_ch);
            co.log = logq;
            if ((cnn_opts && mmm_ct_opts_parse(cnn_opts, &co, err, sizeof err) != MMM_OK) ||
                mmm_ct_create(r->name, map, map_path, map_log, &co, &r->cnn, err, sizeof err) !=
                    MMM_OK) {
                fprintf(stderr, PROG ": warning: classifier %s: %s: skipped\n", r->name, err);
                continue;
            }
            lc.vpc_cfg.extra = mmm_ct_extra(r->cnn);
        }
        size_t need = mmm_localizer_mem_size(&lc, map);
        if (need == 0) {
            fprintf(stderr, PROG ": warning: classifier %s cannot serve %s: skipped\n", r->name,
                    map_path);
            continue;
        }
        r->mem = malloc(need);
        r->scores = calloc(ncam * (size_t)nh, sizeof(float));
        r->said_s = malloc(ncam * sizeof(double));
        r->top_score = calloc(ncam, sizeof(double));
        r->gated = calloc(ncam * (size_t)nh, sizeof(float));
        if (!r->mem || !r->scores || !r->said_s || !r->top_score || !r->gated) {
            fprintf(stderr, PROG ": error: out of memory\n");
            goto done;
        }
        if (mmm_localizer_init(&r->loc, &lc, map, r->mem, need) != MMM_OK) {
            fprintf(stderr, PROG ": warning: classifier %s: init failed: skipped\n", r->name);
            continue;
        }
        r->ok = 1;
    }
    s_odo = calloc(ncam, sizeof *s_odo);
    s_gt = calloc(ncam, sizeof *s_gt);
    scored = calloc(ncam, 1);
    truth_any = calloc(ncam, 1);
    tflag = calloc(ncls, 1);
    cls = calloc(ncls, sizeof *cls);
    oracle = calloc(ncam * (size_t)nh, sizeof(float));
    has_class = calloc(nimg, 1);
    if (!s_odo || !s_gt || !scored || !truth_any || !tflag || !cls || !oracle || !has_class) {
        fprintf(stderr, PROG ": error: out of memory\n");
        goto done;
    }
    for (uint32_t i = 0; i < nimg; i++)
        has_class[i] = map->m.image_nentries[i] > 0;
    lcm_eventlog_t *log = lcm_eventlog_create(query_log, "r");
    if (!log) {
        fprintf(stderr, PROG ": error: %s: cannot open LCM log\n", query_log);
        goto done;
    }
    size_t nf = 0;
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL && nf < ncam) {
        mmm_camview_t cam;
        if (strcmp(ev->channel, cam_ch) != 0 ||
            mmm_camview_parse(ev->data, ev->datalen, &cam) != MMM_OK) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        const mmm_lt_pose_t *p = mmm_lt_pose_at(&pose, cam.utime);
        const mmm_lt_pose_t *g = use_gt ? mmm_lt_pose_at(&gt, cam.utime) : p;
        s_odo[nf] = p->s_m;
        s_gt[nf] = g->s_m;
        scored[nf] = 1;
        uint32_t ntrue = true_classes(map, s_gt[nf], prm.overlap_m, tflag);
        truth_any[nf] = ntrue > 0;
        /* oracle: the true classes' images score 1, the per-hypothesis maximum as the
         * localizer takes it; no true class = all zero = flat */
        float *orow = oracle + nf * (size_t)nh;
        for (uint32_t i = 0; i < nimg && ntrue; i++)
            for (uint32_t e = map->entry_begin[i]; e < map->entry_begin[i + 1]; e++)
                if (tflag[map->entry_class[e]])
                    orow[mmm_mcl_index_of(&mcl, map->m.image_s_m[i])] = 1.0f;
        for (uint32_t k = 0; k < nrun; k++) {
            diag_vpc_t *r = &runs[k];
            if (!r->ok)
                continue;
            const float *v = NULL;
            r->said_s[nf] = NAN;
            if (mmm_localizer_score(&r->loc, &cam, &v) != MMM_OK) {
                scored[nf] = 0;
                continue;
            }
            memcpy(r->scores + nf * (size_t)nh, v, (size_t)nh * sizeof(float));
            if (ntrue)
                memcpy(r->gated + nf * (size_t)nh, v, (size_t)nh * sizeof(float));
            const float *is = mmm_localizer_image_scores(&r->loc);
            double tot = 0, off = 0, best = 0;
            uint32_t bi = UINT32_MAX;
            for (uint32_t i = 0; i < nimg; i++) {
                double x = is[i];
                if (!(x > 0))
                    continue;
                tot += x;
                if (fabs(map->m.image_s_m[i] - s_gt[nf]) > prm.correct_m)
                    off += x;
                if (x > best) {
                    best = x;
                    bi = i;
                }
            }
            if (bi != UINT32_MAX)
                r->said_s[nf] = map->m.image_s_m[bi];
            r->top_score[nf] = best;
            if (ntrue) {
                r->frames_true++;
                if (tot > 0) {
                    r->answered_true++;
                    r->off_mass_true += off / tot;
                    if (fabs(map->m.image_s_m[bi] - s_gt[nf]) <= prm.correct_m)
                        r->place_hit_true++;
                    /* class score: its best map image's score; rank of the best true class */
                    for (uint32_t cc = 0; cc < ncls; cc++) {
                        float m = 0;
                        for (uint32_t q = map->inv_begin[cc]; q < map->inv_begin[cc + 1]; q++)
                            if (is[map->m.inv_images[q]] > m)
                                m = is[map->m.inv_images[q]];
                        cls[cc] = m;
                    }
                    float tb = 0;
                    for (uint32_t cc = 0; cc < ncls; cc++)
                        if (tflag[cc] && cls[cc] > tb)
                            tb = cls[cc];
                    if (tb > 0) {
                        uint32_t above = 0;
                        for (uint32_t cc = 0; cc < ncls; cc++)
                            if (!tflag[cc] && cls[cc] > tb)
                                above++;
                        r->top1 += above == 0;
                        r->top5 += above < TOPC;
                    }
                } else {
                    r->off_mass_true += 1.0; /* no answer: nothing on the place */
                }
            } else {
                r->frames_none++;
                if (tot > 0) {
                    r->answered_none++;
                    r->off_mass_none += off / tot;
                }
            }
        }
        nf++;
        lcm_eventlog_free_event(ev);
        if (!quiet_flag && nf % 200 == 0)
            fprintf(stderr, PROG ": %zu / %zu frames\n", nf, ncam);
    }
    if (ev)
        lcm_eventlog_free_event(ev);
    lcm_eventlog_destroy(log);
    /* ---- coverage ---- */
    uint32_t img_cls = 0;
    for (uint32_t i = 0; i < nimg; i++)
        img_cls += has_class[i];
    const double L = prm.run_length_m, step = mc.spacing_m > 0 ? mc.spacing_m : 1.0;
    uint32_t win = 0, win_cls = 0;
    for (double s0 = 0; s0 + L <= mc.route_length_m + 1e-9; s0 += step) {
        win++;
        for (uint32_t i = 0; i < nimg; i++)
            if (has_class[i] && map->m.image_s_m[i] >= s0 && map->m.image_s_m[i] <= s0 + L) {
                win_cls++;
                break;
            }
    }
    double gap = 0, last = 0;
    for (uint32_t i = 0; i < nimg; i++)
        if (has_class[i]) {
            if (map->m.image_s_m[i] - last > gap)
                gap = map->m.image_s_m[i] - last;
            last = map->m.image_s_m[i];
        }
    if (mc.route_length_m - last > gap)
        gap = mc.route_length_m - last;
    uint32_t q_true = 0;
    for (size_t f = 0; f < nf; f++)
        q_true += truth_any[f];
    printf("# mmm-diag: map %s (%u images, %u classes), query %s (%zu frames), ground truth %s\n",
           map_path, nimg, ncls, query_log, nf, use_gt ? gt_ch : pose_ch);
    printf("# coverage (route %.1f m; stretches of %g m every %g m; reach %g m)\n",
           mc.route_length_m, L, step, prm.overlap_m);
    printf("map_images_with_class  %5.1f %%  (%u of %u)\n", nimg ? 100.0 * img_cls / nimg : 0.0,
           img_cls, nimg);
    printf("stretches_with_class   %5.1f %%  (%u of %u)\n", win ? 100.0 * win_cls / win : 0.0,
           win_cls, win);
    printf("longest_gap_m          %7.1f\n", gap);
    printf("query_frames_with_class %5.1f %%  (%zu frames)\n", nf ? 100.0 * q_true / nf : 0.0, nf);
    printf("# recognition (class top-k: the true class's best image against every other "
           "class's; off-place: score share beyond %g m of the truth)\n", prm.correct_m);
    printf("%-12s %8s %8s %8s %9s %9s %10s %12s\n", "classifier", "frames", "answered", "top1%",
           "top5%", "place1%", "offplace%", "spurious%");
    for (uint32_t k = 0; k < nrun; k++) {
        diag_vpc_t *r = &runs[k];
        if (!r->ok)
            continue;
        double ft = r->frames_true ? (double)r->frames_true : NAN;
        printf("%-12s %8u %7.1f%% %7.1f%% %8.1f%% %8.1f%% %9.1f%% %11.1f%%\n", r->name,
               r->frames_true, 100.0 * r->answered_true / ft, 100.0 * r->top1 / ft,
               100.0 * r->top5 / ft, 100.0 * r->place_hit_true / ft, 100.0 * r->off_mass_true / ft,
               r->frames_none ? 100.0 * r->answered_none / r->frames_none : NAN);
        printf("%-12s %8u frames without a class: %.1f %% answered; of their score mass %.1f %% "
               "off-place\n", "", r->frames_none,
               r->frames_none ? 100.0 * r->answered_none / r->frames_none : NAN,
               r->answered_none ? 100.0 * r->off_mass_none / r->answered_none : NAN);
        printf("%-12s %8s AUC of the best image score as a class-presence detector: %.3f\n", "",
               "", presence_auc(r->top_score, truth_any, nf));
    }
    /* ---- integration ---- */
    mmm_eval_query_t q = {(uint32_t)nf, s_odo, s_gt, scored};
    mmm_eval_map_t em = {nimg, map->m.image_s_m, has_class, mc.route_length_m, mc.spacing_m};
    if (mmm_eval_run(&prm, &q, &em, oracle, nh, &ores) != MMM_OK) {
        fprintf(stderr, PROG ": error: evaluation of the oracle failed\n");
        goto done;
    }
    for (uint32_t k = 0; k < nrun; k++)
        if (runs[k].ok && (mmm_eval_run(&prm, &q, &em, runs[k].scores, nh, &runs[k].res) != MMM_OK ||
                           mmm_eval_run(&prm, &q, &em, runs[k].gated, nh, &runs[k].gres) != MMM_OK)) {
            fprintf(stderr, PROG ": error: evaluation of %s failed\n", runs[k].name);
            goto done;
        }
    printf("# integration: Top-X %% over the same runs (--start-every-m %g --run-length-m %g "
           "--nms-m %g --correct-m %g); oracle = true classes given; +gate = the classifier's own "
           "scores, made flat on frames where no class lies (a perfect presence detector)\n", prm.start_every_m,
           prm.run_length_m, prm.nms_m, prm.correct_m);
    printf("%-12s %5s", "method", "n");
    for (uint32_t x = 0; x < prm.ntopx; x++) {
        char h[16];
        snprintf(h, sizeof h, "Top-%u", prm.topx[x]);
        printf(" %8s", h);
    }
    printf("\n");
    print_eval_row("oracle", &ores, prm.ntopx);
    for (uint32_t k = 0; k < nrun; k++)
        if (runs[k].ok) {
            char gname[48];
            print_eval_row(runs[k].name, &runs[k].res, prm.ntopx);
            snprintf(gname, sizeof gname, "%.24s+gate", runs[k].name);
            print_eval_row(gname, &runs[k].gres, prm.ntopx);
        }
    printf("%-12s %5u", "chance", ores.runs_used);
    for (uint32_t x = 0; x < prm.ntopx; x++)
        printf(" %8.1f", 100.0 * ores.chance[x]);
    printf("\n");
    if (out_dir) {
        if (mkdir(out_dir, 0777) != 0 && errno != EEXIST) {
            fprintf(stderr, PROG ": error: cannot create %s: %s\n", out_dir, strerror(errno));
            goto done;
        }
        char path[4200];
        for (uint32_t k = 0; k < nrun; k++) {
            if (!runs[k].ok)
                continue;
            char title[96];
            snprintf(title, sizeof title, "%.31s ANSWER AGAINST TRUTH", runs[k].name);
            snprintf(path, sizeof path, "%.4000s/route_%.31s.png", out_dir, runs[k].name);
            if (mmm_plot_route_png(path, s_gt, runs[k].said_s, truth_any, (uint32_t)nf,
                                   mc.route_length_m, prm.correct_m, title) != MMM_OK) {
                fprintf(stderr, PROG ": error: %s: write failed\n", path);
                goto done;
            }
        }
        snprintf(path, sizeof path, "%s/diag.json", out_dir);
        FILE *f = fopen(path, "w");
        if (!f) {
            fprintf(stderr, PROG ": error: cannot write %s: %s\n", path, strerror(errno));
            goto done;
        }
        fprintf(f, "{\"map\":\"%s\",\"query_log\":\"%s\",\"frames\":%zu,\"coverage\":{"
                   "\"map_images_with_class\":%.6f,\"stretches_with_class\":%.6f,"
                   "\"longest_gap_m\":%.3f,\"query_frames_with_class\":%.6f},\n \"oracle\":[",
                map_path, query_log, nf, nimg ? (double)img_cls / nimg : 0.0,
                win ? (double)win_cls / win : 0.0, gap, nf ? (double)q_true / nf : 0.0);
        for (uint32_t x = 0; x < prm.ntopx; x++)
            fprintf(f, "%s%.6f", x ? "," : "", ores.acc[x]);
        fprintf(f, "],\"runs_used\":%u,\n \"classifiers\":[", ores.runs_used);
        int first = 1;
        for (uint32_t k = 0; k < nrun; k++) {
            diag_vpc_t *r = &runs[k];
            if (!r->ok)
                continue;
            fprintf(f, "%s\n  {\"vpc\":\"%s\",\"frames_true\":%u,\"answered_true\":%u,\"top1\":%u,"
                       "\"top5\":%u,\"place1\":%u,\"frames_none\":%u,\"answered_none\":%u,"
                       "\"accuracy\":[", first ? "" : ",", r->name, r->frames_true,
                    r->answered_true, r->top1, r->top5, r->place_hit_true, r->frames_none,
                    r->answered_none);
            for (uint32_t x = 0; x < prm.ntopx; x++)
                fprintf(f, "%s%.6f", x ? "," : "", r->res.acc[x]);
            fprintf(f, "]}");
            first = 0;
        }
        fprintf(f, "\n ]}\n");
        if (fclose(f) != 0) {
            fprintf(stderr, PROG ": error: %s: write failed\n", path);
            goto done;
        }
        if (!quiet_flag)
            fprintf(stderr, PROG ": wrote %s/diag.json and route_*.png\n", out_dir);
    }
    rc = 0;
done:
    for (uint32_t k = 0; k < nrun; k++) {
        if (runs[k].ok)
            mmm_localizer_fini(&runs[k].loc);
        mmm_eval_result_free(&runs[k].res);
        mmm_eval_result_free(&runs[k].gres);
        free(runs[k].gated);
        mmm_ct_destroy(runs[k].cnn);
        free(runs[k].mem);
        free(runs[k].scores);
        free(runs[k].said_s);
        free(runs[k].top_score);
    }
    mmm_eval_result_free(&ores);
    free(mcl_mem);
    free(oracle);
    free(cls);
    free(tflag);
    free(truth_any);
    free(has_class);
    free(scored);
    free(s_odo);
    free(s_gt);
    mmm_lt_poses_free(&pose);
    mmm_lt_poses_free(&gt);
    mmm_map_free(map);
    return rc;
}
