/* mmm-localize: the on-robot localizer node. Subscribes CAMERA and POSE, publishes MMM_LOC
 * (ranked route hypotheses) after each update and MMM_STATUS at 1 Hz (DESIGN §3, §7).
 * Memory: the localizer's block is allocated once at start from the config and the map
 * (mmm_localizer.h); the message buffers too. Nothing per frame in our code. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include <lcm/lcm.h>

#include "mmm_camview.h"
#include "mmm_fileurl.h"
#include "mmm_localizer.h"
#include "mmm_loctool.h"
#include "mmm_map.h"
#include "mmm_msg_loc_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_msg_status_t.h"
#include "mmm_vocab.h"
#include "mmm_cnntool.h" /* cnn, mmm-cnn (issue 8) */
#include "mmm_ocdtool.h" /* ocd (issue 19) */

#define PROG "mmm-localize"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " --map MAP --lcm-url URL [options]\n"
            "Topometric MCL on the map route from CAMERA + POSE; publishes MMM_LOC, MMM_STATUS.\n"
            "  --map FILE               segment map (mmm-segment)\n"
            "  --lcm-url URL            input bus, e.g. 'file:///x.lcmlog?speed=0' (default: LCM's)\n"
            "  --out-url URL            output bus (default: the input's; needed for file:// input)\n"
            "  --vpc NAME               classifier: mmm-bow (default), index, bow\n"
            "  --vocab FILE             vocabulary + database for --vpc bow (mmm-vocab)\n"
            "  --cnn OPTS               --vpc cnn|mmm-cnn settings key=value,... (model=DIR\n"
            "                           layer=leaky_11 temp=0.02 crops=0); cnn reads MAP.cnn\n"
            "                           (mmm-eval writes it), mmm-cnn the map's prototypes\n"
            "                           (mmm-cnnproto)\n"
            "  --ocd OPTS               --vpc ocd settings key=value,... (model=PREFIX: the\n"
            "                           detector PREFIX.cfg/.weights from mmm-ocdtrain, default\n"
            "                           MAP.ocd; thresh=0.3 input=N)\n"
            "  --camera-channel NAME    (CAMERA)   --pose-channel NAME (POSE)\n"
            "  --loc-channel NAME       (MMM_LOC)  --status-channel NAME (MMM_STATUS)\n"
            "  --config FILE            key = value localizer settings (see mmm_loctool.h)\n"
            "  --top-k N                hypotheses per MMM_LOC (config top_k; 200)\n"
            "  --nms-m M                NMS radius of the published list (0)\n"
            "  --work-width N|map       resize frames to this width before ORB (0 = as is;\n"
            "                           'map' = the map's image width)\n"
            "  The ORB front end (normalisation, dense grid) is the one the map records.\n"
            "  -q, --quiet   -v, --verbose   -h, --help   --version\n"
            "stdout at the end: one JSON line with counters, mean ms per frame and peak RSS.\n");
}

typedef struct app {
    mmm_localizer_t loc;
    lcm_t *out;
    const char *loc_ch, *status_ch;
    uint8_t *loc_buf;
    size_t loc_cap;
    mmm_msg_hypothesis_t *hyps;
    uint32_t top_k;
    int64_t seq, status_seq;
    uint64_t published, publish_failed, bad_msgs;
    double ms_sum[4];
    uint64_t ms_n;
    double ms_total;
    uint64_t ms_total_n;
    int64_t last_utime;
    uint8_t *status_buf;
    size_t status_cap;
    int quiet;
} app_t;

static void logq(void *user, int level, const char *msg)
{
    int quiet = *(int *)user;
    if (quiet && level > MMM_LOG_WARN)
        return;
    fprintf(stderr, PROG ": %s%s\n", level == MMM_LOG_ERROR ? "error: " :
            level == MMM_LOG_WARN ? "warning: " : "", msg);
}

static void on_pose(const lcm_recv_buf_t *rb, const char *ch, void *user)
{
    (void)ch;
    app_t *a = user;
    mmm_msg_pose_t p;
    /* pose_t has no variable-length member: decode never allocates */
    if (mmm_msg_pose_t_decode(rb->data, 0, (int)rb->data_size, &p) < 0) {
        a->bad_msgs++;
        return;
    }
    if (mmm_localizer_pose(&a->loc, &p) != MMM_OK && a->loc.stats.poses_bad == 1)
        fprintf(stderr, PROG ": warning: NaN/infinite pose ignored (counted)\n");
}

static void on_camera(const lcm_recv_buf_t *rb, const char *ch, void *user)
{
    (void)ch;
    app_t *a = user;
    mmm_camview_t cam;
    if (mmm_camview_parse(rb->data, rb->data_size, &cam) != MMM_OK) {
        a->bad_msgs++;
        return;
    }
    mmm_status_t st = mmm_localizer_step(&a->loc, &cam);
    if (st != MMM_OK) {
        const mmm_localizer_stats_t *s = mmm_localizer_stats(&a->loc);
        if (s->frames_bad + s->frames_oversize == 1)
            fprintf(stderr, PROG ": warning: frame utime %lld rejected: %s (counted)\n",
                    (long long)cam.utime, mmm_status_str(st));
        return;
    }
    const mmm_localizer_stats_t *s = mmm_localizer_stats(&a->loc);
    a->ms_sum[0] += s->ms_decode;
    a->ms_sum[1] += s->ms_orb;
    a->ms_sum[2] += s->ms_vpc;
    a->ms_sum[3] += s->ms_mcl;
    a->ms_n++;
    a->ms_total += s->ms_decode + s->ms_orb + s->ms_vpc + s->ms_mcl;
    a->ms_total_n++;
    a->last_utime = cam.utime;
    uint32_t n = 0;
    if (mmm_localizer_ranked(&a->loc, a->hyps, a->top_k, &n) != MMM_OK)
        return;
    mmm_msg_loc_t msg = {cam.utime, a->seq++, (int32_t)n, a->hyps};
    int len = mmm_msg_loc_t_encode(a->loc_buf, 0, (int)a->loc_cap, &msg);
    if (len < 0 || lcm_publish(a->out, a->loc_ch, a->loc_buf, (unsigned)len) != 0)
        a->publish_failed++;
    else
        a->published++;
}

static void publish_status(app_t *a)
{
    const mmm_localizer_stats_t *s = mmm_localizer_stats(&a->loc);
    static const char *const cn[] = {"frames_in", "frames_processed", "frames_bad",
                                     "frames_oversize", "poses_in", "poses_bad", "bad_messages",
                                     "loc_published", "publish_failed", "orb_features_last",
                                     "orb_features_cap", "hypotheses"};
    int64_t cv[] = {(int64_t)s->frames_in, (int64_t)s->frames_processed, (int64_t)s->frames_bad,
                    (int64_t)s->frames_oversize, (int64_t)s->poses_in, (int64_t)s->poses_bad,
                    (int64_t)a->bad_msgs, (int64_t)a->published, (int64_t)a->publish_failed,
                    (int64_t)s->orb_last, (int64_t)a->loc.cfg.orb_max_features,
                    (int64_t)mmm_mcl_size(mmm_localizer_mcl(&a->loc))};
    static const char *const sn[] = {"decode", "orb", "vpc", "mcl"};
    float sm[4];
    for (int k = 0; k < 4; k++)
        sm[k] = a->ms_n ? (float)(a->ms_sum[k] / (double)a->ms_n) : 0.0f;
    mmm_msg_status_t st;
    memset(&st, 0, sizeof st);
    st.utime = a->last_utime;
    st.seq = a->status_seq++;
    st.node = (char *)PROG;
    st.ncounters = (int32_t)(sizeof cv / sizeof cv[0]);
    st.counter_name = (char **)cn;
    st.counter_value = cv;
    st.nstages = 4;
    st.stage_name = (char **)sn;
    st.stage_ms = sm;
    int len = mmm_msg_status_t_encode(a->status_buf, 0, (int)a->status_cap, &st);
    if (len < 0 || lcm_publish(a->out, a->status_ch, a->status_buf, (unsigned)len) != 0)
        a->publish_failed++;
    memset(a->ms_sum, 0, sizeof a->ms_sum);
    a->ms_n = 0;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int parse_u32(const char *s, uint32_t *out)
{
    char *e;
    unsigned long v = strtoul(s, &e, 10);
    if (e == s || *e || v > 100000000UL || s[0] == '-')
        return 0;
    *out = (uint32_t)v;
    return 1;
}

/* The file of a file:// input URL opened for reading ("file://PATH?opts"), else 0. */
int main(int argc, char **argv)
{
    const char *map_path = NULL, *url = NULL, *out_url = NULL, *vpc_name = "mmm-bow",
               *vocab_path = NULL, *cam_ch = "CAMERA", *pose_ch = "POSE", *cfg_path = NULL,
               *work = NULL;
    static app_t a;
    a.loc_ch = "MMM_LOC";
    a.status_ch = "MMM_STATUS";
    int quiet = 0, have_topk = 0, have_nms = 0;
    const char *cnn_opts = NULL;
    const char *ocd_opts = NULL;
    uint32_t top_k = 0;
    double nms = 0;
    enum { O_MAP = 256, O_URL, O_OUT, O_VPC, O_VOC, O_CAM, O_POSE, O_LOC, O_STAT, O_CFG, O_TOPK,
           O_NMS, O_WORK, O_CNN, O_VER, O_OCD };
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP},        {"lcm-url", required_argument, 0, O_URL},
        {"out-url", required_argument, 0, O_OUT},    {"vpc", required_argument, 0, O_VPC},
        {"vocab", required_argument, 0, O_VOC},      {"camera-channel", required_argument, 0, O_CAM},
        {"pose-channel", required_argument, 0, O_POSE},
        {"loc-channel", required_argument, 0, O_LOC},
        {"status-channel", required_argument, 0, O_STAT},
        {"config", required_argument, 0, O_CFG},     {"top-k", required_argument, 0, O_TOPK},
        {"nms-m", required_argument, 0, O_NMS},      {"work-width", required_argument, 0, O_WORK},
        {"cnn", required_argument, 0, O_CNN},        {"ocd", required_argument, 0, O_OCD},
        {"quiet", no_argument, 0, 'q'},              {"verbose", no_argument, 0, 'v'},
        {"help", no_argument, 0, 'h'},               {"version", no_argument, 0, O_VER},
        {0, 0, 0, 0}};
    int c;
    opterr = 0; /* our own message: the option and what is wrong */
    while ((c = getopt_long(argc, argv, "qvh", opts, NULL)) != -1) {
        int ok = 1;
        char *e;
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_URL: url = optarg; break;
        case O_OUT: out_url = optarg; break;
        case O_VPC: vpc_name = optarg; break;
        case O_VOC: vocab_path = optarg; break;
        case O_CAM: cam_ch = optarg; break;
        case O_POSE: pose_ch = optarg; break;
        case O_LOC: a.loc_ch = optarg; break;
        case O_STAT: a.status_ch = optarg; break;
        case O_CFG: cfg_path = optarg; break;
        case O_TOPK: ok = parse_u32(optarg, &top_k) && top_k > 0; have_topk = 1; break;
        case O_NMS: nms = strtod(optarg, &e); ok = *e == 0 && e != optarg && nms >= 0; have_nms = 1; break;
        case O_WORK: work = optarg; break;
        case O_CNN: cnn_opts = optarg; break;
        case O_OCD: ocd_opts = optarg; break;
        case 'q': quiet = 1; break;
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
            fprintf(stderr, PROG ": error: bad value '%s'\n", optarg);
            usage(stderr);
            return 2;
        }
    }
    const mmm_vpc_ops_t *ops = mmm_vpc_find(vpc_name);
    if (!map_path || optind != argc || !ops) {
        if (!ops)
            fprintf(stderr, PROG ": error: unknown --vpc '%s' (known: %s)\n", vpc_name,
                    mmm_vpc_names());
        else
            fprintf(stderr, PROG ": error: %s\n", optind != argc ? "unexpected argument"
                                                              : "--map is required");
        usage(stderr);
        return 2;
    }
    if (!strcmp(vpc_name, "bow") && !vocab_path) {
        fprintf(stderr, PROG ": error: --vpc bow needs --vocab FILE (build it with mmm-vocab)\n");
        return 2;
    }
    a.quiet = quiet;
    char err[1024];
    mmm_map_t *map = NULL;
    mmm_vocab_t *voc = NULL;
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    mmm_localizer_config_t cfg = mmm_localizer_config_default();
    cfg.vpc = ops;
    cfg.log = logq;
    cfg.log_user = &quiet;
    cfg.hyp_spacing_m = 0; /* unset: from the map (mmm_lt_hyp_spacing) */
    if (cfg_path && mmm_lt_config_file(cfg_path, &cfg, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        mmm_map_free(map);
        return 1;
    }
    char do_from[160];
    mmm_lt_hyp_spacing(map, &cfg.hyp_spacing_m, do_from, sizeof do_from);
    if (have_topk)
        cfg.top_k = top_k;
    if (have_nms)
        cfg.nms_m = nms;
    if (work) {
        uint32_t w = 0;
        if (!strcmp(work, "map"))
            w = (uint32_t)map->m.image_width_px;
        else if (!parse_u32(work, &w)) {
            fprintf(stderr, PROG ": error: bad --work-width '%s'\n", work);
            mmm_map_free(map);
            return 2;
        }
        cfg.work_width_px = w;
    }
    if (vocab_path) {
        if (mmm_vocab_read(vocab_path, &voc, err, sizeof err) != MMM_OK) {
            fprintf(stderr, PROG ": error: %s\n", err);
            mmm_map_free(map);
            return 1;
        }
        if (!mmm_vocab_matches_map(voc, &map->m)) {
            fprintf(stderr, PROG ": error: %s was built for another map than %s\n", vocab_path,
                    map_path);
            mmm_vocab_free(voc);
            mmm_map_free(map);
            return 1;
        }
        cfg.vpc_cfg.vocab = voc;
    }
    /* a log input is checked whole before any output exists: garbage or nothing but foreign
     * types on the camera channel is refused (exit 1, offset named); a cut tail is used up to
     * its last complete event, with a warning naming the offset */
    char in_path[4096];
    if (mmm_file_url_unseekable(url, err, sizeof err)) {
        fprintf(stderr, PROG ": error: --lcm-url: %s\n", err);
        mmm_vocab_free(voc);
        mmm_map_free(map);
        return 1;
    }
    if (mmm_file_url_path(url, in_path, sizeof in_path) &&
        mmm_lt_scan_log(in_path, cam_ch, pose_ch, logq, &quiet, NULL, err, sizeof err) !=
            MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        mmm_vocab_free(voc);
        mmm_map_free(map);
        return 1;
    }
    int rc = 1;
    lcm_t *in = NULL, *out = NULL;
    void *mem = NULL;
    mmm_ct_t *cnn = NULL; /* cnn / mmm-cnn data: MAP.cnn cache or the map's prototypes */
    mmm_ot_t *ocd = NULL; /* ocd: the detector trained for this map (mmm-ocdtrain) */
    if (mmm_ct_is_cnn(vpc_name)) {
        mmm_ct_opts_t co = mmm_ct_opts_default();
        co.equalize = cfg.equalize;
        snprintf(co.cam_ch, sizeof co.cam_ch, "%s", cam_ch);
        co.log = logq;
        co.log_user = &quiet;
        if ((cnn_opts && mmm_ct_opts_parse(cnn_opts, &co, err, sizeof err) != MMM_OK) ||
            mmm_ct_create(vpc_name, map, map_path, NULL, &co, &cnn, err, sizeof err) != MMM_OK) {
            fprintf(stderr, PROG ": error: --vpc %s: %s\n", vpc_name, err);
            goto done;
        }
        cfg.vpc_cfg.extra = mmm_ct_extra(cnn);
    }
    if (!strcmp(vpc_name, "ocd")) {
        mmm_ot_opts_t oo = mmm_ot_opts_default();
        oo.log = logq;
        oo.log_user = &quiet;
        if ((ocd_opts && mmm_ot_opts_parse(ocd_opts, &oo, err, sizeof err) != MMM_OK) ||
            mmm_ot_create(map, map_path, &oo, &ocd, err, sizeof err) != MMM_OK) {
            fprintf(stderr, PROG ": error: --vpc ocd: %s\n", err);
            goto done;
        }
        cfg.vpc_cfg.extra = mmm_ot_extra(ocd);
    }
    size_t need = mmm_localizer_mem_size(&cfg, map);
    if (need == 0) {
        if (map->m.nclasses <= 0 && strcmp(vpc_name, "bow") && strcmp(vpc_name, "cnn"))
            fprintf(stderr, PROG ": error: %s: the map has no class (C = 0, %d images): "
                    "classifier %s has nothing to recognise (mmm-segment says why the map is "
                    "empty; --vpc bow or cnn serve it)\n", map_path, map->m.nimages, vpc_name);
        else
            fprintf(stderr, PROG ": error: %s: the config does not fit the map (classifier %s, "
                    "%d images, %d classes, %d descriptors)\n", map_path, vpc_name,
                    map->m.nimages, map->m.nclasses, map->m.ndesc);
        goto done;
    }
    mem = malloc(need);
    a.top_k = cfg.top_k;
    a.hyps = calloc(cfg.top_k, sizeof *a.hyps);
    {
        mmm_msg_loc_t worst = {0, 0, (int32_t)cfg.top_k, a.hyps};
        a.loc_cap = (size_t)mmm_msg_loc_t_encoded_size(&worst);
        a.loc_buf = malloc(a.loc_cap);
        a.status_cap = 4096;
        a.status_buf = malloc(a.status_cap);
    }
    if (!mem || !a.hyps || !a.loc_buf || !a.status_buf) {
        fprintf(stderr, PROG ": error: out of memory (%zu bytes)\n", need);
        goto done;
    }
    mmm_status_t st = mmm_localizer_init(&a.loc, &cfg, map, mem, need);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: localizer init: %s\n", mmm_status_str(st));
        goto done;
    }
    in = lcm_create(url);
    if (!in) {
        fprintf(stderr, PROG ": error: cannot open LCM url '%s'\n", url ? url : "(default)");
        goto done_loc;
    }
    out = out_url ? lcm_create(out_url) : in;
    if (!out) {
        fprintf(stderr, PROG ": error: cannot open output LCM url '%s'\n", out_url);
        goto done_loc;
    }
    a.out = out;
    lcm_subscription_t *s1 = lcm_subscribe(in, cam_ch, on_camera, &a);
    lcm_subscription_t *s2 = lcm_subscribe(in, pose_ch, on_pose, &a);
    if (!s1 || !s2) {
        fprintf(stderr, PROG ": error: cannot subscribe\n");
        goto done_loc;
    }
    lcm_subscription_set_queue_capacity(s1, 4);
    lcm_subscription_set_queue_capacity(s2, 64);
    if (!quiet) {
        char fe[160];
        fprintf(stderr, PROG ": map %s: %d images, %d classes, route %.1f m, %u hypotheses "
                "(D_o %g m, %s); classifier %s; ORB front end %s\n", map_path, map->m.nimages,
                map->m.nclasses, map->m.route_length_m,
                mmm_mcl_size(mmm_localizer_mcl(&a.loc)), cfg.hyp_spacing_m, do_from, vpc_name,
                mmm_localizer_orbpre_describe(map, fe, sizeof fe));
    }
    (void)mmm_lt_scale_warnings(cfg.hyp_spacing_m, map->m.route_length_m, -1.0, cfg.nms_m, 0,
                                logq, &quiet);
    int is_file = url && strncmp(url, "file://", 7) == 0;
    double last_status = now_s(), last_prog = last_status;
    for (;;) {
        int r = lcm_handle_timeout(in, 200);
        double t = now_s();
        if (t - last_status >= 1.0) {
            publish_status(&a);
            last_status = t;
        }
        if (!quiet && t - last_prog >= 1.0) {
            fprintf(stderr, PROG ": %llu frames, %llu published\n",
                    (unsigned long long)a.loc.stats.frames_processed,
                    (unsigned long long)a.published);
            last_prog = t;
        }
        if (r < 0) {
            if (is_file)
                break; /* end of the log */
            fprintf(stderr, PROG ": error: LCM receive failed\n");
            goto done_loc;
        }
    }
    publish_status(&a);
    {
        const mmm_localizer_stats_t *s = mmm_localizer_stats(&a.loc);
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        printf("{\"frames_in\":%llu,\"frames_processed\":%llu,\"frames_bad\":%llu,"
               "\"frames_oversize\":%llu,\"poses_in\":%llu,\"poses_bad\":%llu,\"bad_messages\":%llu,"
               "\"loc_published\":%llu,\"ms_per_frame\":%.3f,\"block_bytes\":%zu,"
               "\"peak_rss_kb\":%ld}\n",
               (unsigned long long)s->frames_in, (unsigned long long)s->frames_processed,
               (unsigned long long)s->frames_bad, (unsigned long long)s->frames_oversize,
               (unsigned long long)s->poses_in, (unsigned long long)s->poses_bad,
               (unsigned long long)a.bad_msgs, (unsigned long long)a.published,
               a.ms_total_n ? a.ms_total / (double)a.ms_total_n : 0.0, need, ru.ru_maxrss);
    }
    rc = 0;
done_loc:
    mmm_localizer_fini(&a.loc);
done:
    if (out && out != in)
        lcm_destroy(out);
    if (in)
        lcm_destroy(in);
    free(mem);
    free(a.hyps);
    free(a.loc_buf);
    free(a.status_buf);
    mmm_vocab_free(voc);
    mmm_ct_destroy(cnn);
    mmm_ot_destroy(ocd);
    mmm_map_free(map);
    return rc;
}
