/* mmm-mapper - the online mapper node (DESIGN 7): subscribes CAMERA / POSE / BOXES, publishes
 * MMM_EDGES (one per processed frame) and MMM_STATUS (1 Hz by message utime).
 *
 *   mmm-mapper --lcm-url 'file:///in.lcmlog?speed=0' --out-url 'file:///out.lcmlog?mode=w'
 *   mmm-mapper --lcm-url 'udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304'
 *
 * A file:// input is read deterministically (a frame is processed as soon as it is ready);
 * the program ends at its end. Live inputs run until SIGINT/SIGTERM. The final line on stdout
 * is a JSON summary. */
#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <lcm/lcm.h>

#include "mmm_cv_klt.h"
#include "mmm_fileurl.h"
#include "mmm_log.h"
#include "mmm_mapper.h"

#define PROG "mmm-mapper"
#define MMM_MAPPER_VERSION "0.1.0"

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " [options]\n"
            "  --lcm-url URL         input bus (default: LCM's default); a file:// log is read\n"
            "                        deterministically and ends the run at its end, e.g.\n"
            "                        'file:///tmp/in.lcmlog?speed=0'\n"
            "  --out-url URL         output bus (default: the input bus; required for file://\n"
            "                        inputs), e.g. 'file:///tmp/edges.lcmlog?mode=w'\n"
            "  --detector KIND       yolo (built-in tiny YOLOv3) | lcm (BOXES channel) | none\n"
            "  --model DIR           folder with yolov3-tiny.cfg/.weights (default: models)\n"
            "  --config FILE         'key = value' lines (see mapper/mmm_mapper.h for keys)\n"
            "  --set KEY=VALUE       one config field (after --config; repeatable)\n"
            "  --camera-channel C, --pose-channel C, --boxes-channel C,\n"
            "  --edges-channel C, --status-channel C   channel names\n"
            "  --max-frames N        stop after N processed frames\n"
            "  --threads N           1 (or 0): one thread (KLT, then the detector, OpenCV\n"
            "                        sequential);\n"
            "                        2: two-stage pipeline, tiny YOLO on a second thread (same\n"
            "                        output). Default: 2 with 2+ online CPUs, else 1\n"
            "                        --set pipe_depth=K takes up to K queued frames ahead\n"
            "                        (default 3);\n"
            "                        this thread detects too (on a second network) while it\n"
            "                        would wait for boxes (--set pipe_share=0: only the\n"
            "                        detector thread detects);\n"
            "                        --set pipe_split=L: this thread runs the network's\n"
            "                        first L layers of each frame, the detector thread the\n"
            "                        rest (default 2; 0 = all on the detector thread)\n"
            "  --cv-threads N        OpenCV worker threads (0/1 = sequential; default 1: each\n"
            "                        pipeline stage has its own core, see README)\n"
            "  --lcm-queue N         LCM subscription queue capacity (default 1000)\n"
            "  -q, --quiet           no progress on stderr\n"
            "  -v, --verbose         more detail on stderr\n"
            "  -h, --help            this text\n"
            "      --version         version\n"
            "Exit: 0 success, 1 runtime failure, 2 usage error. stdout: one JSON summary line.\n");
}

typedef struct app {
    mmm_mapper_t *m;
    lcm_t *in;
    lcm_t *out;
    int out_failed_logged;
} app_t;

static int publish_cb(void *user, const char *channel, const void *buf, size_t len)
{
    app_t *a = user;
    return lcm_publish(a->out, channel, buf, (unsigned int)len) == 0 ? 0 : 1;
}

static void on_lcm(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    app_t *a = user;
    if (mmm_mapper_on_message(a->m, channel, rbuf->data, rbuf->data_size) != MMM_OK)
        a->out_failed_logged++; /* NULL mapper only: cannot happen after init */
}

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\n' || s[n - 1] == '\r'))
        s[--n] = '\0';
    return s;
}

/* Returns 0, or 1 on I/O failure, 2 on a bad line (message printed). */
static int read_config(const char *path, mmm_mapper_config_t *cfg)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, PROG ": error: cannot open config %s: %s\n", path, strerror(errno));
        return 1;
    }
    char line[2048];
    int lineno = 0, rc = 0;
    while (fgets(line, sizeof line, f)) {
        lineno++;
        char *s = trim(line);
        if (!*s || *s == '#')
            continue;
        char *eq = strchr(s, '=');
        if (!eq) {
            fprintf(stderr, PROG ": error: %s:%d: expected 'key = value'\n", path, lineno);
            rc = 2;
            break;
        }
        *eq = '\0';
        char *key = trim(s), *val = trim(eq + 1);
        char *hash = strchr(val, '#');
        if (hash) {
            *hash = '\0';
            val = trim(val);
        }
        if (mmm_mapper_config_set(cfg, key, val) != MMM_OK) {
            fprintf(stderr, PROG ": error: %s:%d: bad key or value '%s = %s'\n", path, lineno,
                    key, val);
            rc = 2;
            break;
        }
    }
    fclose(f);
    return rc;
}

static int set_kv(mmm_mapper_config_t *cfg, const char *key, const char *val)
{
    if (mmm_mapper_config_set(cfg, key, val) != MMM_OK) {
        fprintf(stderr, PROG ": error: bad value for %s: '%s'\n", key, val);
        return 0;
    }
    return 1;
}

static int file_readable(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0;
    int c = fgetc(f);
    fclose(f);
    return c != EOF;
}

enum {
    OPT_LCM_URL = 256, OPT_OUT_URL, OPT_DETECTOR, OPT_MODEL, OPT_CONFIG, OPT_SET, OPT_CAM,
    OPT_POSE, OPT_BOXES, OPT_EDGES, OPT_STATUS, OPT_MAXF, OPT_THREADS, OPT_LCMQ, OPT_VERSION,
    OPT_CV_THREADS
};

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"lcm-url", required_argument, 0, OPT_LCM_URL},
        {"out-url", required_argument, 0, OPT_OUT_URL},
        {"detector", required_argument, 0, OPT_DETECTOR},
        {"model", required_argument, 0, OPT_MODEL},
        {"config", required_argument, 0, OPT_CONFIG},
        {"set", required_argument, 0, OPT_SET},
        {"camera-channel", required_argument, 0, OPT_CAM},
        {"pose-channel", required_argument, 0, OPT_POSE},
        {"boxes-channel", required_argument, 0, OPT_BOXES},
        {"edges-channel", required_argument, 0, OPT_EDGES},
        {"status-channel", required_argument, 0, OPT_STATUS},
        {"max-frames", required_argument, 0, OPT_MAXF},
        {"threads", required_argument, 0, OPT_THREADS},
        {"cv-threads", required_argument, 0, OPT_CV_THREADS},
        {"lcm-queue", required_argument, 0, OPT_LCMQ},
        {"quiet", no_argument, 0, 'q'},
        {"verbose", no_argument, 0, 'v'},
        {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, OPT_VERSION},
        {0, 0, 0, 0},
    };
    const char *in_url = NULL, *out_url = NULL, *config = NULL;
    /* Flags are applied after the config file, in order: keep them as key/value pairs. */
    enum { MAXKV = 64 };
    const char *kv_key[MAXKV], *kv_val[MAXKV];
    char *kv_own[MAXKV];
    int nkv = 0, quiet = 0, verbose = 0, threads = -1, cv_threads = -1, lcm_queue = 1000;
    long long max_frames = -1;
    int c;
    opterr = 0; /* our own message: the option and what is wrong */
    while ((c = getopt_long(argc, argv, "qvh", opts, NULL)) != -1) {
        const char *key = NULL;
        switch (c) {
        case OPT_LCM_URL: in_url = optarg; break;
        case OPT_OUT_URL: out_url = optarg; break;
        case OPT_CONFIG: config = optarg; break;
        case OPT_DETECTOR: key = "detector"; break;
        case OPT_MODEL: key = "model_dir"; break;
        case OPT_CAM: key = "camera_channel"; break;
        case OPT_POSE: key = "pose_channel"; break;
        case OPT_BOXES: key = "boxes_channel"; break;
        case OPT_EDGES: key = "edges_channel"; break;
        case OPT_STATUS: key = "status_channel"; break;
        case OPT_SET: {
            char *eq = strchr(optarg, '=');
            if (!eq || eq == optarg) {
                fprintf(stderr, PROG ": error: --set wants KEY=VALUE, got '%s'\n", optarg);
                usage(stderr);
                return 2;
            }
            if (nkv == MAXKV) {
                fprintf(stderr, PROG ": error: too many --set options\n");
                return 2;
            }
            kv_own[nkv] = strdup(optarg);
            if (!kv_own[nkv])
                return 1;
            kv_own[nkv][eq - optarg] = '\0';
            kv_key[nkv] = kv_own[nkv];
            kv_val[nkv] = kv_own[nkv] + (eq - optarg) + 1;
            nkv++;
            break;
        }
        case OPT_MAXF: {
            char *end;
            max_frames = strtoll(optarg, &end, 10);
            if (*end || max_frames < 0) {
                fprintf(stderr, PROG ": error: bad --max-frames '%s'\n", optarg);
                return 2;
            }
            break;
        }
        case OPT_THREADS:
        case OPT_CV_THREADS: {
            char *end;
            long v = strtol(optarg, &end, 10);
            if (c == OPT_THREADS && (*end || v < 0 || v > 2)) {
                fprintf(stderr, PROG ": error: bad --threads '%s' (0, 1 or 2)\n", optarg);
                return 2;
            }
            if (c == OPT_CV_THREADS && (*end || v < 0 || v > 256)) {
                fprintf(stderr, PROG ": error: bad --cv-threads '%s' (0..256)\n", optarg);
                return 2;
            }
            if (c == OPT_THREADS)
                threads = (int)v;
            else
                cv_threads = (int)v;
            break;
        }
        case OPT_LCMQ: {
            char *end;
            long v = strtol(optarg, &end, 10);
            if (*end || v < 1 || v > 1000000) {
                fprintf(stderr, PROG ": error: bad --lcm-queue '%s'\n", optarg);
                return 2;
            }
            lcm_queue = (int)v;
            break;
        }
        case 'q': quiet = 1; break;
        case 'v': verbose = 1; break;
        case 'h': usage(stdout); return 0;
        case OPT_VERSION: printf(PROG " " MMM_MAPPER_VERSION "\n"); return 0;
        default:
            fprintf(stderr, PROG ": error: option '%s': unknown, or its value is missing\n",
                    argv[optind - 1]);
            usage(stderr);
            return 2;
        }
        if (key) {
            if (nkv == MAXKV) {
                fprintf(stderr, PROG ": error: too many options\n");
                return 2;
            }
            kv_own[nkv] = NULL;
            kv_key[nkv] = key;
            kv_val[nkv] = optarg;
            nkv++;
        }
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": error: unexpected argument '%s'\n", argv[optind]);
        usage(stderr);
        return 2;
    }
    if (verbose)
        setenv("MMM_VERBOSE", "1", 0);

    mmm_mapper_config_t cfg;
    mmm_mapper_config_default(&cfg);
    if (config) {
        int rc = read_config(config, &cfg);
        if (rc)
            return rc;
    }
    for (int i = 0; i < nkv; i++)
        if (!set_kv(&cfg, kv_key[i], kv_val[i])) {
            usage(stderr);
            return 2;
        }
    for (int i = 0; i < nkv; i++)
        free(kv_own[i]);
    int is_file = in_url && strncmp(in_url, "file://", 7) == 0;
    if (is_file && !out_url) {
        fprintf(stderr, PROG ": error: --out-url is required with a file:// input\n");
        usage(stderr);
        return 2;
    }
    if (cfg.box.kind == MMM_BOX_YOLO) {
        char path[2 * MMM_MAPPER_PATH_MAX + 2];
        const char *names[2] = {cfg.yolo_cfg, cfg.yolo_weights};
        for (int i = 0; i < 2; i++) {
            snprintf(path, sizeof path, "%s/%s", cfg.model_dir, names[i]);
            if (!file_readable(path)) {
                fprintf(stderr, PROG ": error: cannot read model file %s (run tools/setup.sh or "
                        "pass --model DIR)\n", path);
                return 1;
            }
        }
    }
    if (threads < 0)
        threads = sysconf(_SC_NPROCESSORS_ONLN) >= 2 ? 2 : 1;
    /* OpenCV sequential by default, also with the pipeline: there each stage has its own core
     * and the pipeline reads pipe_depth (3) frames ahead, so neither waits for the other; two
     * OpenCV workers beside the tracker left the threads waiting for a CPU (28-32 ms a frame
     * in mmm-bench-mapper, session 9) and ran slower than sequential OpenCV at depth 3 */
    cfg.threads = threads == 2 ? 2u : 1u;
    const int cv_default = cfg.threads == 2 ? 1 : threads;
    mmm_cv_set_threads(cv_threads >= 0 ? cv_threads : cv_default);
    size_t need = mmm_mapper_mem_size(&cfg);
    if (!need) {
        fprintf(stderr, PROG ": error: invalid configuration (check capacities and constants)\n");
        return 2;
    }

    app_t app = {0};
    cfg.publish = publish_cb;
    cfg.publish_user = &app;
    cfg.log = mmm_log_stderr;
    cfg.log_user = (void *)PROG;
    void *mem = malloc(need);
    if (!mem) {
        fprintf(stderr, PROG ": error: cannot allocate %zu bytes\n", need);
        return 1;
    }
    int exit_code = 0;
    char uerr[1024];
    if (mmm_file_url_unseekable(in_url, uerr, sizeof uerr)) {
        fprintf(stderr, PROG ": error: --lcm-url: %s\n", uerr);
        free(mem);
        return 1;
    }
    mmm_status_t st = mmm_mapper_init(&app.m, &cfg, mem, need);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: mapper init failed: %s\n", mmm_status_str(st));
        free(mem);
        return 1;
    }
    app.in = lcm_create(in_url);
    if (!app.in) {
        fprintf(stderr, PROG ": error: cannot open input %s\n", in_url ? in_url : "(default)");
        exit_code = 1;
        goto fail_in;
    }
    if (out_url) {
        app.out = lcm_create(out_url);
        if (!app.out) {
            fprintf(stderr, PROG ": error: cannot open output %s\n", out_url);
            exit_code = 1;
            goto fail_out;
        }
    } else {
        app.out = app.in;
    }
    lcm_subscription_t *subs[3];
    const char *chans[3] = {cfg.camera_channel, cfg.pose_channel, cfg.boxes_channel};
    int nsubs = cfg.box.kind == MMM_BOX_LCM ? 3 : 2;
    for (int i = 0; i < nsubs; i++) {
        subs[i] = lcm_subscribe(app.in, chans[i], on_lcm, &app);
        if (!subs[i]) {
            fprintf(stderr, PROG ": error: cannot subscribe %s\n", chans[i]);
            exit_code = 1;
            goto fail_sub;
        }
        lcm_subscription_set_queue_capacity(subs[i], lcm_queue);
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);

    const mmm_mapper_stats_t *ms = mmm_mapper_stats(app.m);
    const uint32_t read_ahead = mmm_mapper_read_ahead(app.m);
    double t_start = wall_s(), t_progress = t_start, t_idle = t_start;
    int processed = 0;
    while (!g_stop) {
        if (max_frames >= 0 && ms->counter[MMM_MC_FRAMES_PROCESSED] >= (uint64_t)max_frames)
            break;
        if (is_file) {
            int rc = lcm_handle_timeout(app.in, 2000);
            if (rc <= 0) /* < 0: end of log (or read error); 0: nothing more arrives */
                break;
            /* Pipeline: read pipe_depth frames ahead (step only while 1 + pipe_depth are
             * queued; below the queue length), so the detector can take the next frames while
             * this one finishes. The frame order and the data each frame sees are those of
             * stepping at once (a newer frame makes the oldest ready anyway), so the output
             * is the same. */
            do {
                processed = 0;
                if ((read_ahead && mmm_mapper_queued(app.m) < 1 + read_ahead) ||
                    mmm_mapper_step(app.m, 0, &processed) != MMM_OK)
                    processed = 0;
            } while (processed && !(max_frames >= 0 &&
                                    ms->counter[MMM_MC_FRAMES_PROCESSED] >= (uint64_t)max_frames));
        } else {
            int rc = lcm_handle_timeout(app.in, processed ? 0 : 50);
            if (rc < 0 && g_stop)
                break; /* interrupted by SIGINT/SIGTERM */
            if (rc < 0) {
                fprintf(stderr, PROG ": error: LCM receive failed\n");
                exit_code = 1;
                break;
            }
            if (rc > 0) {
                /* Drain what LCM holds into our bounded queue (drops are ours, counted). */
                for (int i = 0; i < 10000 && lcm_handle_timeout(app.in, 0) > 0; i++) {
                }
                t_idle = wall_s();
            }
            if (mmm_mapper_step(app.m, 0, &processed) != MMM_OK)
                processed = 0;
            if (!processed && rc == 0 && mmm_mapper_queued(app.m) && wall_s() - t_idle > 0.5) {
                if (mmm_mapper_step(app.m, 1, &processed) != MMM_OK) /* stream paused: flush */
                    processed = 0;
            }
        }
        double now = wall_s();
        if (!quiet && now - t_progress >= 1.0) {
            t_progress = now;
            fprintf(stderr, PROG ": %llu frames in, %llu processed, %llu dropped, %llu tracks\n",
                    (unsigned long long)ms->counter[MMM_MC_FRAMES_IN],
                    (unsigned long long)ms->counter[MMM_MC_FRAMES_PROCESSED],
                    (unsigned long long)ms->counter[MMM_MC_DROPPED_QUEUE],
                    (unsigned long long)ms->counter[MMM_MC_TRACKS_LIVE]);
        }
    }
    /* At the end of the input, process what is still queued; after --max-frames, do not. */
    int flush = !(max_frames >= 0 && ms->counter[MMM_MC_FRAMES_PROCESSED] >= (uint64_t)max_frames);
    if (mmm_mapper_finish(app.m, flush) != MMM_OK)
        exit_code = 1;
    double t_end = wall_s();
    char js[8192];
    if (mmm_mapper_summary_json(app.m, t_end - t_start, js, sizeof js) == MMM_OK)
        printf("%s\n", js);
    fflush(stdout);
    if (ms->counter[MMM_MC_PUBLISH_FAIL])
        exit_code = 1;

fail_sub:
    for (int i = 0; i < nsubs; i++)
        if (subs[i])
            lcm_unsubscribe(app.in, subs[i]);
    if (app.out && app.out != app.in)
        lcm_destroy(app.out);
fail_out:
    lcm_destroy(app.in);
fail_in:
    mmm_mapper_fini(app.m);
    free(mem);
    return exit_code;
}
