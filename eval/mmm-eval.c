/* mmm-eval: the evaluation protocol of DESIGN §4.8 for each place classifier: Top-X accuracy
 * of the topometric MCL at the goal of test runs, the paper's Table I form, CSV/JSON/PNG. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <lcm/eventlog.h>

#include "mmm_eval.h"
#include "mmm_localizer.h"
#include "mmm_loctool.h"
#include "mmm_map.h"
#include "mmm_plot.h"
#include "mmm_vocab.h"
#include "mmm_cnntool.h" /* cnn, mmm-cnn (issue 8) */
#include "mmm_ocdtool.h" /* ocd (issue 19) */

#define PROG "mmm-eval"
#define MAX_VPC 8

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " --map MAP --map-log LOG --query-log LOG [options]\n"
            "Top-X accuracy of the topometric MCL at the goal of test runs (DESIGN 4.8).\n"
            "  --map FILE           segment map (mmm-segment)\n"
            "  --map-log FILE       LCM log of the map run (builds the BOW vocabulary when\n"
            "                       --vocab is not given)\n"
            "  --query-log FILE     LCM log of the query run (CAMERA, POSE, POSE_GT)\n"
            "  --vpc LIST           classifiers, comma-separated (bow,mmm-bow,index)\n"
            "  --vocab FILE         BOW vocabulary + database (mmm-vocab)\n"
            "  --cnn OPTS           cnn/mmm-cnn settings key=value,... (model=DIR layer=leaky_11\n"
            "                       input=256 pool=max grid=2 temp=0.02 crops=0 onepass=0 protos=1\n"
            "                       maxprotos=0 classsim=max|mean none=1 center=0; see mmm-cnnproto\n"
            "                       and the README)\n"
            "  --ocd OPTS           ocd (MMM-OCD) settings key=value,...: model=PREFIX (the\n"
            "                       detector files PREFIX.cfg/.weights; default MAP.ocd, from\n"
            "                       mmm-ocdtrain) thresh=0.3 input=N\n"
            "  --report DIR         write eval.csv, eval.json, accuracy.png there\n"
            "  --start-every-m M    test-run start spacing (100)\n"
            "  --run-length-m M     start-to-goal distance (10)\n"
            "  --nms-m M            NMS radius at the goal (10)\n"
            "  --correct-m M        correctness radius (10)\n"
            "  --overlap-m M        viewpoint tolerance of the overlap filters (= --correct-m)\n"
            "  --topx LIST          X values (10,20,50,100,200)\n"
            "  --chance-trials N    random rankings per run for the chance level (200)\n"
            "  --all-frames         score every query frame (default: only the frames a test run\n"
            "                       spans; the others are never read by the protocol). A\n"
            "                       classifier that keeps state from frame to frame (mmm-cnn\n"
            "                       center, mmm-bow / index bg_frames) scores every frame\n"
            "                       anyway, as it would on the robot\n"
            "  --config FILE        localizer settings (key = value; see mmm-localize)\n"
            "  --work-width N|map   resize query frames before ORB (0 = as is)\n"
            "  --equalize 0|1       histogram-equalise frames before ORB (config equalize)\n"
            "  The ORB front end (normalisation, dense grid) is the one the map records; the\n"
            "  BOW vocabulary built here uses it too.\n"
            "  --vocab-levels N     depth of the BOW tree built from --map-log (auto)\n"
            "  --camera-channel NAME (CAMERA) --pose-channel NAME (POSE) --gt-channel NAME (POSE_GT)\n"
            "  -q, --quiet   -v, --verbose   -h, --help   --version\n"
            "Distances are in metres, or in the importer's frame-spacing unit for frame-aligned\n"
            "traversals. stdout: the table; each Top-X cell is the accuracy %% and its 95 %% Wilson\n"
            "interval over the n runs used (independent runs assumed; runs overlap when\n"
            "--start-every-m < --run-length-m, and then the interval is too narrow); chance is a\n"
            "point value. A cell without a scored run (n = 0) is n/a in the table, an empty field\n"
            "in eval.csv and null in eval.json. Exit 1 when no run is used at all (the table is\n"
            "still printed and the report written, without accuracy.png).\n");
}

static int quiet_flag, all_frames;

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

static const char *row_name(const char *vpc)
{
    if (!strcmp(vpc, "bow"))
        return "BOW";
    if (!strcmp(vpc, "mmm-bow"))
        return "MMM-BOW";
    if (!strcmp(vpc, "index"))
        return "MMM-index";
    if (!strcmp(vpc, "cnn"))
        return "CNN";
    if (!strcmp(vpc, "mmm-cnn"))
        return "MMM-CNN";
    if (!strcmp(vpc, "ocd"))
        return "MMM-OCD";
    return vpc;
}

typedef struct vpc_run {
    char name[32];
    const mmm_vpc_ops_t *ops;
    mmm_localizer_t loc;
    void *mem;
    mmm_eval_stream_t *es; /* the protocol, fed frame by frame (O(route) memory) */
    const float *v;        /* this frame's scores (the localizer's view) */
    mmm_status_t es_st;    /* the first failure of the stream */
    double ms_sum, cpu_sum;
    uint64_t ms_n;
    size_t model_bytes;
    int stateful;          /* keeps state across frames: scores every frame, as on the robot */
    uint64_t scored;       /* frames it scored */
    mmm_eval_result_t res;
    int ok;
    mmm_ct_t *cnn; /* cnn / mmm-cnn data (mmm_cnntool.h) */
    mmm_ot_t *ocd; /* ocd detector (mmm_ocdtool.h) */
} vpc_run_t;

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static double cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static FILE *open_tmp(const char *dir, const char *name, char *tmp, char *fin, size_t n)
{
    snprintf(fin, n, "%s/%s", dir, name);
    snprintf(tmp, n, "%s/%s.tmp.%ld", dir, name, (long)getpid());
    return fopen(tmp, "w");
}

static int close_tmp(FILE *f, const char *tmp, const char *fin)
{
    int ok = fflush(f) == 0;
    ok = fclose(f) == 0 && ok;
    if (!ok || rename(tmp, fin) != 0) {
        remove(tmp);
        return 0;
    }
    return 1;
}

/* width of a Top-X cell: "100.0 [100.0,100.0]" */
#define CELL_W 19

/* a Top-X cell: "36.1 [21.9,53.1]", or "n/a" without a scored run */
static const char *cell_text(char *buf, size_t len, uint32_t n, double acc, double lo, double hi)
{
    if (n == 0)
        snprintf(buf, len, "%5s", "n/a");
    else
        snprintf(buf, len, "%5.1f [%.1f,%.1f]", 100 * acc, 100 * lo, 100 * hi);
    return buf;
}

/* v with %.6f, or the n/a text (CSV: empty, JSON: null) */
static void put_val(FILE *f, const char *sep, int have, double v, const char *na)
{
    if (have)
        fprintf(f, "%s%.6f", sep, v);
    else
        fprintf(f, "%s%s", sep, na);
}

int main(int argc, char **argv)
{
    const char *map_path = NULL, *map_log = NULL, *query_log = NULL, *vpc_list = "bow,mmm-bow,index",
               *vocab_path = NULL, *report = NULL, *cfg_path = NULL, *work = NULL,
               *cam_ch = "CAMERA", *pose_ch = "POSE", *gt_ch = "POSE_GT";
    mmm_eval_params_t prm = mmm_eval_params_default();
    int have_overlap = 0, equalize = -1;
    const char *cnn_opts = NULL;
    const char *ocd_opts = NULL;
    uint32_t vocab_levels = 0;
    enum { O_MAP = 256, O_MLOG, O_QLOG, O_VPC, O_VOC, O_REP, O_SE, O_RL, O_NMS, O_COR, O_OV,
           O_TOPX, O_CT, O_CFG, O_WORK, O_CAM, O_POSE, O_GT, O_EQ, O_VL, O_CNN, O_VER, O_ALL,
           O_OCD };
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP},          {"map-log", required_argument, 0, O_MLOG},
        {"query-log", required_argument, 0, O_QLOG},   {"vpc", required_argument, 0, O_VPC},
        {"vocab", required_argument, 0, O_VOC},        {"report", required_argument, 0, O_REP},
        {"start-every-m", required_argument, 0, O_SE}, {"run-length-m", required_argument, 0, O_RL},
        {"nms-m", required_argument, 0, O_NMS},        {"correct-m", required_argument, 0, O_COR},
        {"overlap-m", required_argument, 0, O_OV},     {"topx", required_argument, 0, O_TOPX},
        {"chance-trials", required_argument, 0, O_CT}, {"config", required_argument, 0, O_CFG},
        {"work-width", required_argument, 0, O_WORK},  {"camera-channel", required_argument, 0, O_CAM},
        {"pose-channel", required_argument, 0, O_POSE}, {"gt-channel", required_argument, 0, O_GT},
        {"equalize", required_argument, 0, O_EQ},     {"vocab-levels", required_argument, 0, O_VL},
        {"cnn", required_argument, 0, O_CNN},          {"all-frames", no_argument, 0, O_ALL},
        {"ocd", required_argument, 0, O_OCD},
        {"quiet", no_argument, 0, 'q'},                {"verbose", no_argument, 0, 'v'},
        {"help", no_argument, 0, 'h'},                 {"version", no_argument, 0, O_VER},
        {0, 0, 0, 0}};
    int c;
    opterr = 0; /* our own message: the option and what is wrong */
    while ((c = getopt_long(argc, argv, "qvh", opts, NULL)) != -1) {
        int ok = 1;
        double d;
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_MLOG: map_log = optarg; break;
        case O_QLOG: query_log = optarg; break;
        case O_VPC: vpc_list = optarg; break;
        case O_VOC: vocab_path = optarg; break;
        case O_REP: report = optarg; break;
        case O_SE: ok = parse_dbl(optarg, &prm.start_every_m) && prm.start_every_m > 0; break;
        case O_RL: ok = parse_dbl(optarg, &prm.run_length_m); break;
        case O_NMS: ok = parse_dbl(optarg, &prm.nms_m); break;
        case O_COR: ok = parse_dbl(optarg, &prm.correct_m); break;
        case O_OV: ok = parse_dbl(optarg, &prm.overlap_m); have_overlap = 1; break;
        case O_CT: ok = parse_dbl(optarg, &d) && d <= 100000; prm.chance_trials = (uint32_t)d; break;
        case O_TOPX: ok = mmm_eval_parse_topx(optarg, &prm); break;
        case O_CFG: cfg_path = optarg; break;
        case O_WORK: work = optarg; break;
        case O_CAM: cam_ch = optarg; break;
        case O_POSE: pose_ch = optarg; break;
        case O_GT: gt_ch = optarg; break;
        case O_EQ: ok = parse_dbl(optarg, &d) && (d == 0 || d == 1); equalize = (int)d; break;
        case O_VL: ok = parse_dbl(optarg, &d) && d >= 1 && d <= 8 && d == floor(d);
                   vocab_levels = (uint32_t)d; break;
        case O_CNN: cnn_opts = optarg; break;
        case O_OCD: ocd_opts = optarg; break;
        case O_ALL: all_frames = 1; break;
        case 'q': quiet_flag = 1; break;
        case 'v': break;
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
    static vpc_run_t runs[MAX_VPC];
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
    mmm_vocab_t *voc = NULL;
    mmm_lt_poses_t pose = {0}, gt = {0};
    double *s_gt = NULL;
    uint8_t *has_class = NULL, *in_run = NULL;
    int chance_from = -1; /* the classifier whose stream draws the chance level */
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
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
    if (equalize >= 0)
        cfg.equalize = equalize;
    if (work) {
        char *e;
        if (!strcmp(work, "map"))
            cfg.work_width_px = (uint32_t)map->m.image_width_px;
        else {
            unsigned long w = strtoul(work, &e, 10);
            if (*e || e == work || w > 16384) {
                fprintf(stderr, PROG ": error: bad --work-width '%s'\n", work);
                rc = 2;
                goto done;
            }
            cfg.work_width_px = (uint32_t)w;
        }
    }
    /* the query log is checked whole before any work: garbage or nothing but foreign types on
     * the camera channel is refused (exit 1, offset named); a cut tail is used up to its last
     * complete event, with a warning naming the offset */
    mmm_lt_logscan_t qscan;
    if (mmm_lt_scan_log(query_log, cam_ch, pose_ch, logq, NULL, &qscan, err, sizeof err) !=
        MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    /* BOW baseline vocabulary */
    for (uint32_t k = 0; k < nrun; k++) {
        if (strcmp(runs[k].name, "bow") != 0)
            continue;
        if (vocab_path) {
            if (mmm_vocab_read(vocab_path, &voc, err, sizeof err) != MMM_OK) {
                fprintf(stderr, PROG ": error: %s\n", err);
                goto done;
            }
            if (!mmm_vocab_matches_map(voc, &map->m)) {
                fprintf(stderr, PROG ": error: %s was built for another map than %s\n",
                        vocab_path, map_path);
                goto done;
            }
        } else if (map_log) {
            /* the map run's log, checked as the query log is */
            if (mmm_lt_scan_log(map_log, cam_ch, NULL, logq, NULL, NULL, err, sizeof err) !=
                MMM_OK) {
                fprintf(stderr, PROG ": error: %s\n", err);
                goto done;
            }
            mmm_lt_vocab_opts_t vo = mmm_lt_vocab_opts_default();
            vo.cam_ch = cam_ch;
            vo.equalize = cfg.equalize;
            vo.orb_max_features = cfg.orb_max_features;
            vo.orb_fast_threshold = cfg.orb_fast_threshold;
            if (vocab_levels)
                vo.levels = vocab_levels;
            vo.log = logq;
            uint32_t found = 0;
            if (!quiet_flag)
                fprintf(stderr, PROG ": building the BOW vocabulary from %s\n", map_log);
            mmm_status_t st = mmm_lt_build_vocab(map, map_log, &vo, &voc, &found, err, sizeof err);
            if (st != MMM_OK) {
                fprintf(stderr, PROG ": error: BOW vocabulary: %s\n",
                        st == MMM_E_NOMEM ? "out of memory" : err);
                goto done;
            }
        } else {
            fprintf(stderr, PROG ": error: classifier bow needs --vocab or --map-log\n");
            rc = 2;
            goto done;
        }
    }
    cfg.vpc_cfg.vocab = voc;
    /* pass 1: poses */
    size_t ncam = 0;
    if (mmm_lt_read_poses(query_log, cam_ch, pose_ch, gt_ch, &pose, &gt, &ncam, err,
                          sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    if (ncam == 0 || pose.n == 0) {
        fprintf(stderr, PROG ": error: %s: %zu %s frames, %zu %s poses: nothing to evaluate "
                "(%llu events up to offset %lld)\n", query_log, ncam, cam_ch, pose.n, pose_ch,
                (unsigned long long)qscan.events, (long long)qscan.end_offset);
        goto done;
    }
    int use_gt = gt.n > 0;
    if (!quiet_flag)
        fprintf(stderr, PROG ": query %s: %zu frames; ground truth from %s\n", query_log, ncam,
                use_gt ? gt_ch : pose_ch);
    /* localizers, one per classifier */
    mmm_mcl_config_t mc = {map->m.route_length_m, cfg.hyp_spacing_m};
    for (int32_t i = 0; i < map->m.nimages; i++)
        if (map->m.image_s_m[i] > mc.route_length_m)
            mc.route_length_m = map->m.image_s_m[i];
    uint32_t nh = mmm_mcl_count(&mc);
    if (!quiet_flag)
        fprintf(stderr, PROG ": MCL: D_o %g m (%s), %u hypotheses on the %g m route\n",
                mc.spacing_m, do_from, nh, mc.route_length_m);
    (void)mmm_lt_scale_warnings(mc.spacing_m, mc.route_length_m, prm.correct_m, prm.nms_m,
                                prm.ntopx ? prm.topx[prm.ntopx - 1] : 0, logq, NULL);
    for (uint32_t k = 0; k < nrun; k++) {
        vpc_run_t *r = &runs[k];
        mmm_localizer_config_t lc = cfg;
        lc.vpc = r->ops;
        if (mmm_ct_is_cnn(r->name)) {
            mmm_ct_opts_t co = mmm_ct_opts_default();
            co.equalize = cfg.equalize;
            snprintf(co.cam_ch, sizeof co.cam_ch, "%s", cam_ch);
            co.log = logq;
            if ((cnn_opts && mmm_ct_opts_parse(cnn_opts, &co, err, sizeof err) != MMM_OK) ||
                mmm_ct_create(r->name, map, map_path, map_log, &co, &r->cnn, err,
                              sizeof err) != MMM_OK) {
                fprintf(stderr, PROG ": warning: classifier %s: %s: row skipped\n", r->name, err);
                continue;
            }
            lc.vpc_cfg.extra = mmm_ct_extra(r->cnn);
            r->stateful = co.center > 0;
        }
        if ((!strcmp(r->name, "mmm-bow") || !strcmp(r->name, "index")) && cfg.vpc_cfg.bg_frames > 0)
            r->stateful = 1;
        if (!strcmp(r->name, "ocd")) {
            /* the detector must be this map's: a missing, corrupt or foreign one is an error */
            mmm_ot_opts_t oo = mmm_ot_opts_default();
            oo.log = logq;
            if ((ocd_opts && mmm_ot_opts_parse(ocd_opts, &oo, err, sizeof err) != MMM_OK) ||
                mmm_ot_create(map, map_path, &oo, &r->ocd, err, sizeof err) != MMM_OK) {
                fprintf(stderr, PROG ": error: classifier ocd: %s\n", err);
                goto done;
            }
            lc.vpc_cfg.extra = mmm_ot_extra(r->ocd);
        }
        size_t need = mmm_localizer_mem_size(&lc, map);
        if (need == 0) {
            fprintf(stderr, PROG ": warning: classifier %s cannot serve map %s%s: row skipped\n",
                    r->name, map_path, map->m.nclasses <= 0 ? " (it has no class)" : "");
            continue;
        }
        r->mem = malloc(need);
        if (!r->mem) {
            fprintf(stderr, PROG ": error: out of memory\n");
            goto done;
        }
        if (mmm_localizer_init(&r->loc, &lc, map, r->mem, need) != MMM_OK) {
            fprintf(stderr, PROG ": warning: classifier %s: init failed: row skipped\n", r->name);
            continue;
        }
        r->ok = 1;
        r->model_bytes = mmm_vpc_model_bytes(mmm_localizer_vpc(&r->loc));
    }
    /* pass 2: score every query frame once per classifier and feed the protocol */
    s_gt = calloc(ncam, sizeof *s_gt);
    has_class = calloc((size_t)map->m.nimages, 1);
    if (!s_gt || !has_class)
        goto done;
    for (int32_t i = 0; i < map->m.nimages; i++)
        has_class[i] = map->m.image_nentries[i] > 0;
    mmm_eval_map_t em = {(uint32_t)map->m.nimages, map->m.image_s_m, has_class, mc.route_length_m,
                         mc.spacing_m};
    lcm_eventlog_t *log = lcm_eventlog_create(query_log, "r");
    if (!log) {
        fprintf(stderr, PROG ": error: %s: cannot open LCM log\n", query_log);
        goto done;
    }
    /* pre-pass: the frames' ground truth, so that frames no test run spans are not scored
     * (the protocol never reads them; --all-frames scores every frame) */
    size_t nneed = 0;
    in_run = calloc(ncam, 1);
    if (!in_run)
        goto done;
    {
        size_t n0 = 0;
        lcm_eventlog_event_t *e0;
        while ((e0 = lcm_eventlog_read_next_event(log)) != NULL && n0 < ncam) {
            mmm_camview_t c0;
            if (strcmp(e0->channel, cam_ch) == 0 &&
                mmm_camview_parse(e0->data, e0->datalen, &c0) == MMM_OK) {
                const mmm_lt_pose_t *p0 = mmm_lt_pose_at(&pose, c0.utime);
                s_gt[n0++] = (use_gt ? mmm_lt_pose_at(&gt, c0.utime) : p0)->s_m;
            }
            lcm_eventlog_free_event(e0);
        }
        if (e0)
            lcm_eventlog_free_event(e0);
        lcm_eventlog_destroy(log);
        mmm_eval_query_t q0 = {(uint32_t)n0, s_gt, s_gt, NULL};
        if (all_frames || n0 == 0)
            memset(in_run, 1, ncam), nneed = ncam;
        else
            nneed = mmm_eval_frames_needed(&prm, &q0, in_run);
        log = lcm_eventlog_create(query_log, "r");
        if (!log) {
            fprintf(stderr, PROG ": error: %s: cannot open LCM log\n", query_log);
            goto done;
        }
        if (!quiet_flag && !all_frames)
            fprintf(stderr, PROG ": %zu of %zu query frames lie in a test run and are scored\n",
                    nneed, n0);
        for (uint32_t k = 0; k < nrun && !all_frames && !quiet_flag; k++)
            if (runs[k].ok && runs[k].stateful)
                fprintf(stderr, PROG ": classifier %s keeps state from frame to frame: it "
                        "scores all %zu frames (as on the robot)\n", runs[k].name, n0);
        /* the runs, from the ground truth; the frames are fed to them as they are scored.
         * The chance level depends on the runs, N and the seed only, never on the scores:
         * the first classifier draws it and the others copy it (the same numbers) */
        mmm_eval_params_t prm_nochance = prm;
        prm_nochance.chance_trials = 0;
        for (uint32_t k = 0; k < nrun && n0 > 0; k++) {
            vpc_run_t *r = &runs[k];
            if (!r->ok)
                continue;
            mmm_status_t st = mmm_eval_stream_create(chance_from < 0 ? &prm : &prm_nochance,
                                                     &q0, &em, nh, &r->es);
            if (st != MMM_OK) {
                fprintf(stderr, PROG ": error: evaluation of %s failed: %s\n", r->name,
                        mmm_status_str(st));
                goto done;
            }
            if (chance_from < 0)
                chance_from = (int)k;
        }
        if (!quiet_flag && chance_from >= 0)
            fprintf(stderr, PROG ": %u MCL state(s) of %u hypotheses per classifier (the test "
                    "runs active at once)\n", mmm_eval_stream_mcl_slots(runs[chance_from].es),
                    nh);
    }
    size_t nf = 0;
    uint64_t bad = 0;
    double t_prog = now_ms();
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL && nf < ncam) {
        if (strcmp(ev->channel, cam_ch) != 0) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        mmm_camview_t cam;
        if (mmm_camview_parse(ev->data, ev->datalen, &cam) != MMM_OK) {
            fprintf(stderr, PROG ": warning: %s: event %lld: malformed %s message (skipped)\n",
                    query_log, (long long)ev->eventnum, cam_ch);
            bad++;
            lcm_eventlog_free_event(ev);
            continue;
        }
        const mmm_lt_pose_t *p = mmm_lt_pose_at(&pose, cam.utime);
        const mmm_lt_pose_t *g = use_gt ? mmm_lt_pose_at(&gt, cam.utime) : p;
        s_gt[nf] = g->s_m;
        int all = 1;
        for (uint32_t k = 0; k < nrun; k++) { /* a frame no test run reads: stateful ones only */
            vpc_run_t *r = &runs[k];
            r->v = NULL;
            if (!r->ok || (!in_run[nf] && !r->stateful))
                continue;
            double t0 = now_ms(), c0 = cpu_ms();
            mmm_status_t st = mmm_localizer_score(&r->loc, &cam, &r->v);
            double dt = now_ms() - t0;
            r->cpu_sum += cpu_ms() - c0;
            if (st != MMM_OK) {
                all = 0;
                continue;
            }
            r->ms_sum += dt;
            r->ms_n++;
            r->scored++;
        }
        /* a frame that one classifier cannot score gives no perception update to any */
        for (uint32_t k = 0; k < nrun; k++) {
            vpc_run_t *r = &runs[k];
            if (r->ok && r->es_st == MMM_OK)
                r->es_st = mmm_eval_stream_frame(r->es, p->s_m,
                                                 in_run[nf] && all ? r->v : NULL);
        }
        if (!all && in_run[nf]) {
            bad++;
            fprintf(stderr, PROG ": warning: %s: event %lld: frame could not be scored\n",
                    query_log, (long long)ev->eventnum);
        }
        nf++;
        lcm_eventlog_free_event(ev);
        if (!quiet_flag && now_ms() - t_prog > 1000) {
            fprintf(stderr, PROG ": %zu / %zu frames read\n", nf, ncam);
            t_prog = now_ms();
        }
    }
    if (ev)
        lcm_eventlog_free_event(ev);
    lcm_eventlog_destroy(log);
    /* the protocol's results per classifier */
    for (uint32_t k = 0; k < nrun; k++) {
        vpc_run_t *r = &runs[k];
        if (!r->ok)
            continue;
        mmm_status_t st = r->es_st != MMM_OK ? r->es_st : mmm_eval_stream_finish(r->es, &r->res);
        if (st != MMM_OK) {
            fprintf(stderr, PROG ": error: evaluation of %s failed: %s\n", r->name,
                    mmm_status_str(st));
            goto done;
        }
        if ((int)k != chance_from) /* the same runs: the first classifier's draw */
            memcpy(r->res.chance, runs[chance_from].res.chance, sizeof r->res.chance);
    }
    /* the table */
    double r_i, r_p;
    mmm_lt_map_costs(map, &r_i, &r_p);
    size_t map_bytes = mmm_lt_file_bytes(map_path);
    const mmm_eval_result_t *any = NULL;
    for (uint32_t k = 0; k < nrun; k++)
        if (runs[k].ok)
            any = &runs[k].res;
    if (!any) {
        if (map->m.nclasses <= 0)
            fprintf(stderr, PROG ": error: %s: the map has no class (C = 0, %d images): no MMM "
                    "classifier can run on it (mmm-segment says why it is empty); only the "
                    "full-map baselines (--vpc bow, cnn) can\n", map_path, map->m.nimages);
        else
            fprintf(stderr, PROG ": error: %s: none of the classifiers (%s) could run on this "
                    "map (see the warnings above)\n", map_path, vpc_list);
        goto done;
    }
    printf("# mmm-eval: map %s (%d images, %d classes, %d class bits, %zu bytes), query %s "
           "(%zu frames, %llu unscored), ground truth %s\n",
           map_path, map->m.nimages, map->m.nclasses, map->m.class_bits, map_bytes, query_log, nf,
           (unsigned long long)bad, use_gt ? gt_ch : pose_ch);
    printf("# flags: --start-every-m %g --run-length-m %g --nms-m %g --correct-m %g --overlap-m %g "
           "--topx ", prm.start_every_m, prm.run_length_m, prm.nms_m, prm.correct_m, prm.overlap_m);
    for (uint32_t x = 0; x < prm.ntopx; x++)
        printf("%s%u", x ? "," : "", prm.topx[x]);
    char fe[160];
    printf(" (MCL: %u hypotheses, D_o %g m %s, route %g m; work width %u, equalize %d, ORB %u "
           "FAST %d %s, "
           "ratio %.2f, class_norm_pow %.2f, src_sigma_m %.2f, class lookup %s%s)\n", nh,
           mc.spacing_m,
           do_from[0] == 's' ? "(set)" : "(from the map)", mc.route_length_m, cfg.work_width_px, cfg.equalize, cfg.orb_max_features,
           cfg.orb_fast_threshold, mmm_localizer_orbpre_describe(map, fe, sizeof fe),
           (double)cfg.vpc_cfg.ratio, (double)cfg.vpc_cfg.class_norm_pow,
           (double)cfg.vpc_cfg.src_sigma_m,
           cfg.vpc_cfg.match_index ? "indexed (match_index 1)" : "exact (match_index 0)",
           vocab_path ? "; vocab from file" : "");
    printf("# runs: %u on the traversal, %u used, left out %u (map viewpoint overlap < %.0f %%) + "
           "%u (segment overlap < %.0f %%)\n", any->runs_total, any->runs_used, any->left_out_seen,
           100 * prm.min_seen_share, any->left_out_segment, 100 * prm.min_segment_share);
    printf("# Top-X cells: accuracy %% [interval]; 95 %% Wilson intervals over n runs; "
           "overlapping runs (--start-every-m < --run-length-m) are correlated, so the intervals "
           "are too narrow for them%s; chance: mean of %u random rankings per run, a point value "
           "(no interval); n/a: no scored run\n", prm.start_every_m < prm.run_length_m ? " (the case here)" : "",
           prm.chance_trials);
    printf("%-10s %5s", "method", "n");
    for (uint32_t x = 0; x < prm.ntopx; x++) {
        char h[16];
        snprintf(h, sizeof h, "Top-%u", prm.topx[x]);
        printf(" %-*s", CELL_W, h);
    }
    printf(" %7s %7s %11s %9s %9s\n", "R_i%", "R_p%", "map_bytes", "ms/query", "cpu_ms/q");
    int none_used = 1;
    for (uint32_t k = 0; k < nrun; k++) {
        vpc_run_t *r = &runs[k];
        if (!r->ok)
            continue;
        none_used = none_used && r->res.runs_used == 0;
        int full = !strcmp(r->name, "bow") || !strcmp(r->name, "cnn");
        printf("%-10s %5u", row_name(r->name), r->res.runs_used);
        for (uint32_t x = 0; x < prm.ntopx; x++) {
            char cb[64];
            printf(" %-*s", CELL_W, cell_text(cb, sizeof cb, r->res.runs_used, r->res.acc[x],
                                               r->res.ci_lo[x], r->res.ci_hi[x]));
        }
        printf(" %7.1f %7.2f %11zu %9.2f %9.2f\n", full ? 100.0 : 100 * r_i,
               full ? 100.0 : 100 * r_p, r->model_bytes,
               r->ms_n ? r->ms_sum / (double)r->ms_n : 0.0,
               r->ms_n ? r->cpu_sum / (double)r->ms_n : 0.0);
    }
    int chance_ok = any->runs_used && prm.chance_trials;
    printf("%-10s %5u", "chance", any->runs_used);
    for (uint32_t x = 0; x < prm.ntopx; x++) {
        char cb[64];
        if (chance_ok)
            snprintf(cb, sizeof cb, "%5.1f", 100 * any->chance[x]);
        else
            snprintf(cb, sizeof cb, "%5s", "n/a");
        if (x + 1 < prm.ntopx)
            printf(" %-*s", CELL_W, cb);
        else
            printf(" %s", cb); /* no trailing blanks */
    }
    printf("\n");
    for (uint32_t k = 0; k < nrun; k++) { /* the class lookup's work (match_index 1) */
        if (!runs[k].ok)
            continue;
        uint64_t iq = 0, ic = 0, capped = 0;
        uint32_t bcap = 0;
        mmm_vpc_index_counts(mmm_localizer_vpc(&runs[k].loc), &iq, &ic);
        mmm_vpc_index_cap(mmm_localizer_vpc(&runs[k].loc), &bcap, &capped);
        if (!iq)
            continue;
        printf("# %s class lookup (multi-index hash): %llu query descriptors, %.1f candidates "
               "each (%u class descriptors in the map)", row_name(runs[k].name),
               (unsigned long long)iq, (double)ic / (double)iq, (unsigned)map->m.ndesc);
        if (bcap)
            printf("; bucket cap %u (%s): %.2f probes a query descriptor met a larger bucket", bcap,
                   cfg.vpc_cfg.index_bucket_sample ? "sampled" : "skipped",
                   (double)capped / (double)iq);
        printf("\n");
    }
    static const uint32_t paper_x[5] = {10, 20, 50, 100, 200};
    static const double paper[5][5] = {{66.5, 74.2, 83.4, 89.8, 95.7}, {54.2, 64.6, 73.5, 80.6, 91.7},
                                       {74.8, 79.4, 88.0, 93.8, 96.6}, {44.6, 54.5, 72.9, 86.2, 95.1},
                                       {8.9, 16.6, 35.7, 57.5, 83.4}};
    static const char *const paper_n[5] = {"BOW", "MMM-BOW", "CNN", "MMM-CNN", "MMM-OCD"};
    printf("# paper Table I (NCLT, Top-X %% at X = 10/20/50/100/200, paper's flags 100/10/10/10):\n");
    for (int k = 0; k < 5; k++) {
        printf("# %-9s", paper_n[k]);
        for (int x = 0; x < 5; x++)
            printf(" %5.1f", paper[k][x]);
        printf("\n");
    }
    (void)paper_x;
    if (report) {
        if (mkdir(report, 0777) != 0 && errno != EEXIST) {
            fprintf(stderr, PROG ": error: cannot create %s: %s\n", report, strerror(errno));
            goto done;
        }
        char tmp[4200], fin[4200];
        FILE *f = open_tmp(report, "eval.csv", tmp, fin, sizeof tmp);
        if (!f) {
            fprintf(stderr, PROG ": error: cannot write in %s\n", report);
            goto done;
        }
        /* accuracy, chance, ci_lo, ci_hi: an empty field when n = 0 (no scored run) */
        fprintf(f, "method,x,accuracy,chance,hits,runs_used,runs_total,left_out_seen,"
                   "left_out_segment,r_i,r_p,model_bytes,ms_per_query,ci_lo,ci_hi,n\n");
        for (uint32_t k = 0; k < nrun; k++) {
            vpc_run_t *r = &runs[k];
            if (!r->ok)
                continue;
            int full = !strcmp(r->name, "bow") || !strcmp(r->name, "cnn"), have = r->res.runs_used > 0;
            for (uint32_t x = 0; x < prm.ntopx; x++) {
                fprintf(f, "%s,%u", row_name(r->name), prm.topx[x]);
                put_val(f, ",", have, r->res.acc[x], "");
                put_val(f, ",", have && prm.chance_trials, r->res.chance[x], "");
                fprintf(f, ",%u,%u,%u,%u,%u,%.6f,%.6f,%zu,%.4f", r->res.hits[x],
                        r->res.runs_used, r->res.runs_total, r->res.left_out_seen,
                        r->res.left_out_segment, full ? 1.0 : r_i, full ? 1.0 : r_p,
                        r->model_bytes, r->ms_n ? r->ms_sum / (double)r->ms_n : 0.0);
                put_val(f, ",", have, r->res.ci_lo[x], "");
                put_val(f, ",", have, r->res.ci_hi[x], "");
                fprintf(f, ",%u\n", r->res.runs_used);
            }
        }
        if (!close_tmp(f, tmp, fin)) {
            fprintf(stderr, PROG ": error: %s: write failed\n", fin);
            goto done;
        }
        f = open_tmp(report, "eval.json", tmp, fin, sizeof tmp);
        if (!f) {
            fprintf(stderr, PROG ": error: cannot write in %s\n", report);
            goto done;
        }
        fprintf(f, "{\"map\":\"%s\",\"query_log\":\"%s\",\"frames\":%zu,\"unscored\":%llu,"
                   "\"ground_truth\":\"%s\",\"map_images\":%d,\"classes\":%d,\"class_bits\":%d,"
                   "\"map_file_bytes\":%zu,\"r_i\":%.6f,\"r_p\":%.6f,\n \"flags\":{"
                   "\"start_every_m\":%g,\"run_length_m\":%g,\"nms_m\":%g,\"correct_m\":%g,"
                   "\"overlap_m\":%g,\"min_seen_share\":%g,\"min_segment_share\":%g,"
                   "\"chance_trials\":%u,\"hyp_spacing_m\":%g,\"hypotheses\":%u,"
                   "\"work_width_px\":%u,\"orb_front_end\":\"%s\"},\n \"interval\":"
                   "\"Wilson score, 95 %%, z %.6f, over n runs; chance: point value\",\n \"topx\":[",
                map_path, query_log, nf, (unsigned long long)bad, use_gt ? gt_ch : pose_ch,
                map->m.nimages, map->m.nclasses, map->m.class_bits, map_bytes, r_i, r_p,
                prm.start_every_m, prm.run_length_m, prm.nms_m, prm.correct_m, prm.overlap_m,
                prm.min_seen_share, prm.min_segment_share, prm.chance_trials, mc.spacing_m, nh,
                cfg.work_width_px, mmm_localizer_orbpre_describe(map, fe, sizeof fe),
                MMM_EVAL_WILSON_Z95);
        for (uint32_t x = 0; x < prm.ntopx; x++)
            fprintf(f, "%s%u", x ? "," : "", prm.topx[x]);
        fprintf(f, "],\n \"chance\":[");
        for (uint32_t x = 0; x < prm.ntopx; x++)
            put_val(f, x ? "," : "", chance_ok, any->chance[x], "null");
        fprintf(f, "],\n \"methods\":[");
        int first = 1;
        for (uint32_t k = 0; k < nrun; k++) {
            vpc_run_t *r = &runs[k];
            if (!r->ok)
                continue;
            uint64_t iq = 0, ic = 0;
            mmm_vpc_index_counts(mmm_localizer_vpc(&r->loc), &iq, &ic);
            fprintf(f, "%s\n  {\"method\":\"%s\",\"vpc\":\"%s\",\"runs_total\":%u,\"runs_used\":%u,"
                       "\"left_out_seen\":%u,\"left_out_segment\":%u,\"model_bytes\":%zu,"
                       "\"ms_per_query\":%.4f,\"cpu_ms_per_query\":%.4f,\"frames_scored\":%llu,"
                       "\"index_queries\":%llu,\"index_candidates\":%llu,"
                       "\"n\":%u,\"accuracy\":[",
                    first ? "" : ",", row_name(r->name), r->name, r->res.runs_total,
                    r->res.runs_used, r->res.left_out_seen, r->res.left_out_segment,
                    r->model_bytes, r->ms_n ? r->ms_sum / (double)r->ms_n : 0.0,
                    r->ms_n ? r->cpu_sum / (double)r->ms_n : 0.0, (unsigned long long)r->scored,
                    (unsigned long long)iq, (unsigned long long)ic, r->res.runs_used);
            first = 0;
            int have = r->res.runs_used > 0;
            for (uint32_t x = 0; x < prm.ntopx; x++)
                put_val(f, x ? "," : "", have, r->res.acc[x], "null");
            fprintf(f, "],\"ci_lo\":[");
            for (uint32_t x = 0; x < prm.ntopx; x++)
                put_val(f, x ? "," : "", have, r->res.ci_lo[x], "null");
            fprintf(f, "],\"ci_hi\":[");
            for (uint32_t x = 0; x < prm.ntopx; x++)
                put_val(f, x ? "," : "", have, r->res.ci_hi[x], "null");
            fprintf(f, "],\"runs\":[");
            for (uint32_t j = 0; j < r->res.runs_total; j++) {
                const mmm_eval_run_info_t *ri = &r->res.runs[j];
                fprintf(f, "%s{\"start_s_m\":%g,\"goal_s_m\":%g,\"used\":%d,\"seen\":%.3f,"
                           "\"segment\":%.3f,\"rank\":%d,\"best_s_m\":%g}",
                        j ? "," : "", ri->start_s_m, ri->goal_s_m, ri->used, ri->seen_share,
                        ri->segment_share, ri->rank, isfinite(ri->best_s_m) ? ri->best_s_m : -1);
            }
            fprintf(f, "]}");
        }
        fprintf(f, "\n ]}\n");
        if (!close_tmp(f, tmp, fin)) {
            fprintf(stderr, PROG ": error: %s: write failed\n", fin);
            goto done;
        }
        /* the plot has no n/a: it shows the classifiers with a scored run, and is left out
         * (an earlier one removed) when there is none */
        snprintf(fin, sizeof fin, "%s/accuracy.png", report);
        if (none_used) {
            if (remove(fin) != 0 && errno != ENOENT) {
                fprintf(stderr, PROG ": error: cannot remove the stale %s: %s\n", fin,
                        strerror(errno));
                goto done;
            }
            if (!quiet_flag)
                fprintf(stderr, PROG ": wrote %s/eval.csv, eval.json (no accuracy.png: no run "
                        "used)\n", report);
            goto report_done;
        }
        mmm_plot_series_t ser[MMM_PLOT_MAX_SERIES];
        static const uint8_t col[4][3] = {{200, 60, 20}, {30, 30, 220}, {20, 150, 30}, {120, 0, 160}};
        uint32_t ns = 0;
        for (uint32_t k = 0; k < nrun && ns < MMM_PLOT_MAX_SERIES - 1; k++) {
            if (!runs[k].ok || runs[k].res.runs_used == 0)
                continue;
            ser[ns].label = row_name(runs[k].name);
            ser[ns].y = runs[k].res.acc;
            memcpy(ser[ns].bgr, col[ns % 4], 3);
            ser[ns].dashed = 0;
            ns++;
        }
        if (chance_ok) {
            ser[ns].label = "CHANCE";
            ser[ns].y = any->chance;
            ser[ns].bgr[0] = ser[ns].bgr[1] = ser[ns].bgr[2] = 130;
            ser[ns].dashed = 1;
            ns++;
        }
        snprintf(tmp, sizeof tmp, "%s/accuracy.tmp.%ld.png", report, (long)getpid());
        if (mmm_plot_topx_png(tmp, prm.topx, prm.ntopx, ser, ns, "TOP-X ACCURACY") != MMM_OK ||
            rename(tmp, fin) != 0) {
            remove(tmp);
            fprintf(stderr, PROG ": error: %s: write failed\n", fin);
            goto done;
        }
        if (!quiet_flag)
            fprintf(stderr, PROG ": wrote %s/eval.csv, eval.json, accuracy.png\n", report);
    }
report_done:
    if (!none_used && 2 * any->runs_used < any->runs_total)
        fprintf(stderr, PROG ": warning: only %u of %u test runs used (%u left out by map "
                "viewpoint overlap, %u by segment overlap: the map's classes lie in %.0f %% of its "
                "images): every figure rests on %u runs\n", any->runs_used, any->runs_total,
                any->left_out_seen, any->left_out_segment, 100 * r_i, any->runs_used);
    if (none_used) {
        /* every cell is n/a: say which filter took the runs */
        fprintf(stderr, PROG ": error: no test run used (n = 0 for every classifier): %u runs on "
                "the traversal, %u left out by map viewpoint overlap (< %.0f %% of the frames "
                "within --overlap-m %g of a map image), %u left out by segment overlap (< %.0f %% "
                "within --overlap-m of a segment image)", any->runs_total, any->left_out_seen,
                100 * prm.min_seen_share, prm.overlap_m, any->left_out_segment,
                100 * prm.min_segment_share);
        if (map->m.nclasses <= 0)
            fprintf(stderr, "; the map has no class (C = 0), so no run can pass the segment "
                    "filter");
        if (any->runs_total == 0) {
            double s_max = s_gt[0];
            for (size_t j = 1; j < nf; j++)
                if (s_gt[j] > s_max)
                    s_max = s_gt[j];
            fprintf(stderr, "; the query's ground truth reaches only %g m beyond its first frame "
                    "(s %g .. %g over %zu frames), less than --run-length-m %g", s_max - s_gt[0],
                    s_gt[0], s_max, nf, prm.run_length_m);
        }
        fprintf(stderr, "\n");
        goto done;
    }
    rc = 0;
done:
    for (uint32_t k = 0; k < nrun; k++) {
        if (runs[k].ok)
            mmm_localizer_fini(&runs[k].loc);
        mmm_eval_result_free(&runs[k].res);
        mmm_ct_destroy(runs[k].cnn);
        mmm_ot_destroy(runs[k].ocd);
        free(runs[k].mem);
        mmm_eval_stream_destroy(runs[k].es);
    }
    free(has_class);
    free(in_run);
    free(s_gt);
    mmm_lt_poses_free(&pose);
    mmm_lt_poses_free(&gt);
    mmm_vocab_free(voc);
    mmm_map_free(map);
    return rc;
}
