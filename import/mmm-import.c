/* mmm-import: image folder, NCLT session or video file -> LCM log (CAMERA, POSE[, POSE_GT]).
 * Thin main: parse the command line, fill the config, call mmm_import_*, map the status.
 * Prints one JSON line with what was written on stdout; progress and errors on stderr. */
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mmm_av.h"
#include "mmm_import.h"
#include "mmm_log.h"

#ifndef MMM_VERSION
#define MMM_VERSION "0.1.0"
#endif

static const char *const k_prog = "mmm-import";

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static void usage(FILE *f)
{
    fprintf(f,
        "usage: mmm-import folder --images DIR [--poses CSV] [--spacing-m M] [--fps F]\n"
        "                         [--start-utime US] [--verify] [--channel-camera C]\n"
        "                         [--channel-pose C] -o LOG [-q] [-v]\n"
        "       mmm-import nclt --session DIR [--cam K] [--date D] [--png]\n"
        "                       [--channel-camera C] [--channel-pose C] [--channel-pose-gt C]\n"
        "                       -o LOG [-q] [-v]\n"
        "       mmm-import video FILE [--poses CSV] [--spacing-m M] [--start-utime US|creation]\n"
        "                        [--every K] [--start-s S] [--end-s S] [--max-width W]\n"
        "                        [--jpeg Q] [--gray] [--channel-camera C] [--channel-pose C]\n"
        "                        -o LOG [-q] [-v]\n"
        "       mmm-import --help | --version\n"
        "\n"
        "Writes an LCM log with one CAMERA (mmm_msg.image_t = bot_core.image_t) and one POSE\n"
        "(mmm_msg.pose_t) event per frame (NCLT: also POSE_GT); event time = message utime.\n"
        "\n"
        "folder: images sorted by name. JPEG and PNG bytes pass through unchanged (MJPEG / PNG\n"
        "  pixel formats); other formats (pgm, ppm, bmp, tiff, ...) are decoded and sent raw as\n"
        "  GRAY or RGB. Poses from --poses CSV (rows utime,x,y,yaw in us, m, m, rad; header\n"
        "  optional; one row per image, in order) or along a straight line every --spacing-m\n"
        "  metres (default 1) at --fps frames per second (default 10) from --start-utime\n"
        "  (default %lld us, so logs are reproducible). s = cumulative distance.\n"
        "  --verify decodes every JPEG/PNG fully (default: header and end-marker check).\n"
        "nclt: images/<date>/lb3/Cam<K>/<utime>.tiff (K default 5), groundtruth_<date>.csv,\n"
        "  sensor_data/<date>/odometry_mu_100hz.csv. Images are turned 90 degrees clockwise\n"
        "  (upright) and sent as raw RGB (--png: PNG bytes). POSE = odometry, POSE_GT = ground\n"
        "  truth, both interpolated to the image utime; images outside either span are\n"
        "  skipped and counted. --date defaults to the only folder under images/.\n"
        "video: the video stream of an MP4/MOV/MKV/AVI/... file, read with FFmpeg (other\n"
        "  streams - audio, GoPro telemetry, subtitles - are ignored). Every frame is decoded;\n"
        "  frame utime = --start-utime (default as above; 'creation' = the file's\n"
        "  creation_time) + the frame's container timestamp from the first frame. Frames in\n"
        "  [--start-s, --end-s) of video time are kept, every K-th of them (--every, default\n"
        "  1), scaled down to --max-width px (aspect kept), sent raw RGB (--gray: GRAY) or as\n"
        "  JPEG at --jpeg Q (1..100). POSE: --poses CSV (utime,x,y,yaw rows on the frames'\n"
        "  clock, interpolated at each frame; a frame outside its span is an error) or along\n"
        "  x every --spacing-m metres per written frame. The decoded count is compared with\n"
        "  the container's frame count (both printed); a short read is an error naming the\n"
        "  frame and time where decoding stopped, and no log is written.\n"
        "\n"
        "  -o, --output LOG   log to write (atomically: LOG.tmp.<pid>, then renamed)\n"
        "  -q, --quiet        no progress   -v, --verbose  more detail\n"
        "  -h, --help         this text     -V, --version  version\n"
        "Exit: 0 ok, 1 runtime failure (message names the file and line), 2 usage error.\n"
        "stdout: one JSON line {\"mode\",\"frames\",\"bytes\",...,\"seconds\",\"MBps\"}.\n",
        (long long)MMM_IMPORT_EPOCH_UTIME);
}

static int usage_error(const char *fmt, const char *arg)
{
    fprintf(stderr, "%s: error: ", k_prog);
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\n");
    usage(stderr);
    return 2;
}

typedef struct progress_state {
    int quiet;
    int tty;
    double t0, last;
    int drew;
} progress_state_t;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int on_progress(void *user, uint64_t done, uint64_t total)
{
    progress_state_t *p = user;
    if (g_stop)
        return 1;
    if (p->quiet)
        return 0;
    double t = now_s();
    if (t - p->last < 1.0 && done != total)
        return 0;
    if (done == total && !p->drew)
        return 0; /* short runs: no progress line at all */
    p->last = t;
    p->drew = 1;
    fprintf(stderr, "%s: %llu/%llu frames, %.1f s%s", k_prog, (unsigned long long)done,
            (unsigned long long)total, t - p->t0, p->tty ? "\r" : "\n");
    if (p->tty && done == total)
        fputc('\n', stderr);
    return 0;
}

static int parse_double(const char *s, double *out)
{
    char *end = NULL;
    double v = strtod(s, &end);
    if (!*s || *end || !isfinite(v))
        return 0;
    *out = v;
    return 1;
}

static int parse_ll(const char *s, long long *out)
{
    char *end = NULL;
    long long v = strtoll(s, &end, 10);
    if (!*s || *end)
        return 0;
    *out = v;
    return 1;
}

static void json_stats(const char *mode, const mmm_import_stats_t *s, double secs,
                       const char *extra)
{
    double mb = (double)s->image_bytes / 1e6;
    printf("{\"mode\":\"%s\",\"frames\":%llu,\"poses\":%llu,\"poses_gt\":%llu,\"bytes\":%llu,"
           "\"log_bytes\":%llu,\"passthrough\":%llu,\"raw\":%llu,\"ignored_files\":%llu,"
           "\"route_m\":%.3f,\"first_utime\":%lld,\"last_utime\":%lld,%s"
           "\"seconds\":%.3f,\"import_fps\":%.1f,\"MBps\":%.1f}\n",
           mode, (unsigned long long)s->frames, (unsigned long long)s->poses,
           (unsigned long long)s->poses_gt, (unsigned long long)s->image_bytes,
           (unsigned long long)s->log_bytes, (unsigned long long)s->frames_passthrough,
           (unsigned long long)s->frames_raw, (unsigned long long)s->files_ignored, s->route_m,
           (long long)s->first_utime, (long long)s->last_utime, extra, secs,
           secs > 0 ? (double)s->frames / secs : 0.0, secs > 0 ? mb / secs : 0.0);
}

static int exit_code(mmm_status_t st)
{
    if (st == MMM_OK)
        return 0;
    if (st == MMM_E_INVAL) {
        fprintf(stderr, "%s: error: invalid settings\n", k_prog);
        usage(stderr);
        return 2;
    }
    return 1;
}

enum {
    OPT_SPACING = 256, OPT_FPS, OPT_START, OPT_VERIFY, OPT_CH_CAM, OPT_CH_POSE, OPT_CH_GT,
    OPT_SESSION, OPT_CAM, OPT_DATE, OPT_PNG,
    OPT_EVERY, OPT_START_S, OPT_END_S, OPT_MAX_WIDTH, OPT_JPEG, OPT_GRAY
};

static int parse_u32(const char *s, uint32_t lo, uint32_t hi, uint32_t *out)
{
    long long v;
    if (!parse_ll(s, &v) || v < (long long)lo || v > (long long)hi)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"images", required_argument, NULL, 'i'},
        {"poses", required_argument, NULL, 'p'},
        {"spacing-m", required_argument, NULL, OPT_SPACING},
        {"fps", required_argument, NULL, OPT_FPS},
        {"start-utime", required_argument, NULL, OPT_START},
        {"verify", no_argument, NULL, OPT_VERIFY},
        {"channel-camera", required_argument, NULL, OPT_CH_CAM},
        {"channel-pose", required_argument, NULL, OPT_CH_POSE},
        {"channel-pose-gt", required_argument, NULL, OPT_CH_GT},
        {"session", required_argument, NULL, OPT_SESSION},
        {"cam", required_argument, NULL, OPT_CAM},
        {"date", required_argument, NULL, OPT_DATE},
        {"png", no_argument, NULL, OPT_PNG},
        {"every", required_argument, NULL, OPT_EVERY},
        {"start-s", required_argument, NULL, OPT_START_S},
        {"end-s", required_argument, NULL, OPT_END_S},
        {"max-width", required_argument, NULL, OPT_MAX_WIDTH},
        {"jpeg", required_argument, NULL, OPT_JPEG},
        {"gray", no_argument, NULL, OPT_GRAY},
        {"output", required_argument, NULL, 'o'},
        {"quiet", no_argument, NULL, 'q'},
        {"verbose", no_argument, NULL, 'v'},
        {"help", no_argument, NULL, 'h'},
        {"version", no_argument, NULL, 'V'},
        {NULL, 0, NULL, 0},
    };
    if (argc < 2)
        return usage_error("%s", "missing mode (folder, nclt or video)");
    const char *mode = argv[1];
    if (!strcmp(mode, "-h") || !strcmp(mode, "--help")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(mode, "-V") || !strcmp(mode, "--version")) {
        printf("mmm-import %s\n", MMM_VERSION);
        return 0;
    }
    int is_folder = !strcmp(mode, "folder"), is_nclt = !strcmp(mode, "nclt");
    int is_video = !strcmp(mode, "video");
    if (!is_folder && !is_nclt && !is_video)
        return usage_error("unknown mode '%s' (folder, nclt or video)", mode);

    mmm_import_folder_config_t fc = mmm_import_folder_config_default();
    mmm_import_nclt_config_t nc = mmm_import_nclt_config_default();
    mmm_import_video_config_t vc = mmm_import_video_config_default();
    const char *out = NULL, *ch_cam = NULL, *ch_pose = NULL, *ch_gt = NULL;
    int quiet = 0, verbose = 0, spacing_set = 0, fps_set = 0;
    int c;
    optind = 2;
    while ((c = getopt_long(argc, argv, "i:p:o:qvhV", opts, NULL)) != -1) {
        double d;
        long long ll;
        int folder_only = (c == 'i' || c == OPT_FPS || c == OPT_VERIFY);
        int folder_video = (c == 'p' || c == OPT_SPACING || c == OPT_START);
        int nclt_only = (c == OPT_SESSION || c == OPT_CAM || c == OPT_DATE || c == OPT_PNG ||
                         c == OPT_CH_GT);
        int video_only = (c == OPT_EVERY || c == OPT_START_S || c == OPT_END_S ||
                          c == OPT_MAX_WIDTH || c == OPT_JPEG || c == OPT_GRAY);
        if ((folder_only && !is_folder) || (nclt_only && !is_nclt) ||
            (video_only && !is_video) || (folder_video && !is_folder && !is_video))
            return usage_error("option %s does not apply to this mode", argv[optind - 1]);
        if (is_video && (c == 'p' || c == OPT_SPACING || c == OPT_START)) {
            switch (c) {
            case 'p': vc.poses_csv = optarg; break;
            case OPT_SPACING:
                if (!parse_double(optarg, &d) || !(d > 0))
                    return usage_error("--spacing-m wants a positive number, got '%s'", optarg);
                vc.spacing_m = d;
                spacing_set = 1;
                break;
            default:
                if (!strcmp(optarg, "creation"))
                    vc.start_from_creation = 1;
                else if (!parse_ll(optarg, &ll) || ll < 0)
                    return usage_error("--start-utime wants microseconds >= 0 or 'creation', "
                                       "got '%s'", optarg);
                else
                    vc.start_utime = ll;
                break;
            }
            continue;
        }
        switch (c) {
        case 'i': fc.images_dir = optarg; break;
        case 'p': fc.poses_csv = optarg; break;
        case OPT_SPACING:
            if (!parse_double(optarg, &d) || !(d > 0))
                return usage_error("--spacing-m wants a positive number, got '%s'", optarg);
            fc.spacing_m = d;
            spacing_set = 1;
            break;
        case OPT_FPS:
            if (!parse_double(optarg, &d) || !(d > 0))
                return usage_error("--fps wants a positive number, got '%s'", optarg);
            fc.fps = d;
            fps_set = 1;
            break;
        case OPT_START:
            if (!parse_ll(optarg, &ll) || ll < 0)
                return usage_error("--start-utime wants microseconds >= 0, got '%s'", optarg);
            fc.start_utime = ll;
            break;
        case OPT_VERIFY: fc.verify = 1; break;
        case OPT_CH_CAM: ch_cam = optarg; break;
        case OPT_CH_POSE: ch_pose = optarg; break;
        case OPT_CH_GT: ch_gt = optarg; break;
        case OPT_SESSION: nc.session_dir = optarg; break;
        case OPT_CAM:
            if (!parse_ll(optarg, &ll) || ll < 0 || ll > 5)
                return usage_error("--cam wants a Ladybug camera 0..5, got '%s'", optarg);
            nc.cam = (int)ll;
            break;
        case OPT_DATE: nc.date = optarg; break;
        case OPT_PNG: nc.encode_png = 1; break;
        case OPT_EVERY:
            if (!parse_u32(optarg, 1, 1000000, &vc.every))
                return usage_error("--every wants an integer >= 1, got '%s'", optarg);
            break;
        case OPT_START_S:
            if (!parse_double(optarg, &d) || d < 0)
                return usage_error("--start-s wants seconds >= 0, got '%s'", optarg);
            vc.start_s = d;
            break;
        case OPT_END_S:
            if (!parse_double(optarg, &d) || !(d > 0))
                return usage_error("--end-s wants seconds > 0, got '%s'", optarg);
            vc.end_s = d;
            break;
        case OPT_MAX_WIDTH:
            if (!parse_u32(optarg, 1, 16384, &vc.max_width_px))
                return usage_error("--max-width wants pixels 1..16384, got '%s'", optarg);
            break;
        case OPT_JPEG: {
            uint32_t q;
            if (!parse_u32(optarg, 1, 100, &q))
                return usage_error("--jpeg wants a quality 1..100, got '%s'", optarg);
            vc.jpeg_quality = (int)q;
            break;
        }
        case OPT_GRAY: vc.gray = 1; break;
        case 'o': out = optarg; break;
        case 'q': quiet = 1; break;
        case 'v': verbose = 1; break;
        case 'h': usage(stdout); return 0;
        case 'V': printf("mmm-import %s\n", MMM_VERSION); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (is_video) {
        if (optind >= argc)
            return usage_error("%s", "video: missing FILE");
        vc.video_path = argv[optind++];
    }
    if (optind < argc)
        return usage_error("unexpected argument '%s'", argv[optind]);
    if (is_video && vc.end_s >= 0 && !(vc.end_s > vc.start_s))
        return usage_error("%s", "--end-s must be after --start-s");
    if (!out)
        return usage_error("%s", "missing -o LOG");
    if ((ch_cam && !*ch_cam) || (ch_pose && !*ch_pose) || (ch_gt && !*ch_gt))
        return usage_error("%s", "channel names must not be empty");
    if (is_folder && !fc.images_dir)
        return usage_error("%s", "folder: missing --images DIR");
    if (is_nclt && !nc.session_dir)
        return usage_error("%s", "nclt: missing --session DIR");
    if (verbose)
        setenv("MMM_VERBOSE", "1", 1);
    if (is_video)
        mmm_av_backend_verbosity(verbose ? 2 : quiet ? 0 : 1); /* FFmpeg's own messages */

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    progress_state_t ps = {quiet, isatty(2), now_s(), now_s(), 0};
    mmm_import_stats_t stats;
    mmm_status_t st;
    char extra[1024];
    double t0 = now_s();
    if (is_folder) {
        fc.out_path = out;
        if (ch_cam) fc.channel_camera = ch_cam;
        if (ch_pose) fc.channel_pose = ch_pose;
        fc.log = mmm_log_stderr;
        fc.log_user = (void *)k_prog;
        fc.progress = on_progress;
        fc.progress_user = &ps;
        if (fc.poses_csv && (spacing_set || fps_set) && !quiet)
            fprintf(stderr, "%s: warning: --poses given: --spacing-m/--fps are ignored\n",
                    k_prog);
        st = mmm_import_folder(&fc, &stats);
        if (fc.poses_csv)
            snprintf(extra, sizeof extra, "\"poses_from\":\"csv\",\"spacing_m\":null,\"fps\":null,");
        else
            snprintf(extra, sizeof extra,
                     "\"poses_from\":\"spacing\",\"spacing_m\":%.9g,\"fps\":%.9g,",
                     fc.spacing_m, fc.fps);
    } else if (is_video) {
        vc.out_path = out;
        if (ch_cam) vc.channel_camera = ch_cam;
        if (ch_pose) vc.channel_pose = ch_pose;
        vc.log = mmm_log_stderr;
        vc.log_user = (void *)k_prog;
        vc.progress = on_progress;
        vc.progress_user = &ps;
        if (vc.poses_csv && spacing_set && !quiet)
            fprintf(stderr, "%s: warning: --poses given: --spacing-m is ignored\n", k_prog);
        mmm_import_video_stats_t vs;
        st = mmm_import_video(&vc, &vs);
        stats = vs.log;
        if (!quiet || st != MMM_OK) {
            char cont[128];
            if (vs.frames_container >= 0)
                snprintf(cont, sizeof cont, "the container states %lld",
                         (long long)vs.frames_container);
            else if (vs.frames_estimate >= 0)
                snprintf(cont, sizeof cont, "the container states no count (about %lld from "
                         "its duration)", (long long)vs.frames_estimate);
            else
                snprintf(cont, sizeof cont, "the container states no count");
            fprintf(stderr, "%s: %s: %s %ux%u, %u streams: decoded %llu frames, %llu video "
                    "packets; %s; wrote %llu\n", k_prog, vc.video_path, vs.codec, vs.width_px,
                    vs.height_px, vs.streams, (unsigned long long)vs.frames_decoded,
                    (unsigned long long)vs.packets, cont, (unsigned long long)vs.log.frames);
        }
        snprintf(extra, sizeof extra,
                 "\"codec\":\"%s\",\"width\":%u,\"height\":%u,\"out_width\":%u,"
                 "\"out_height\":%u,\"streams\":%u,\"frames_container\":%lld,"
                 "\"frames_estimate\":%lld,\"frames_decoded\":%llu,\"packets\":%llu,"
                 "\"duration_s\":%.6f,\"last_frame_s\":%.6f,\"rotation_deg\":%d,"
                 "\"start_utime\":%lld,\"encoding\":\"%s\",\"jpeg_quality\":%d,"
                 "\"poses_from\":\"%s\",\"ts_guessed\":%llu,",
                 vs.codec, vs.width_px, vs.height_px, vs.out_width_px, vs.out_height_px,
                 vs.streams, (long long)vs.frames_container, (long long)vs.frames_estimate,
                 (unsigned long long)vs.frames_decoded, (unsigned long long)vs.packets,
                 vs.duration_us >= 0 ? (double)vs.duration_us / 1e6 : -1.0,
                 vs.last_frame_us >= 0 ? (double)vs.last_frame_us / 1e6 : -1.0,
                 vs.rotation_deg, (long long)vs.start_utime,
                 vc.jpeg_quality ? "mjpeg" : vc.gray ? "gray" : "rgb", vc.jpeg_quality,
                 vc.poses_csv ? "csv" : "spacing",
                 (unsigned long long)vs.frames_ts_guessed);
    } else {
        nc.out_path = out;
        if (ch_cam) nc.channel_camera = ch_cam;
        if (ch_pose) nc.channel_pose = ch_pose;
        if (ch_gt) nc.channel_pose_gt = ch_gt;
        nc.log = mmm_log_stderr;
        nc.log_user = (void *)k_prog;
        nc.progress = on_progress;
        nc.progress_user = &ps;
        st = mmm_import_nclt(&nc, &stats);
        snprintf(extra, sizeof extra,
                 "\"cam\":%d,\"encoding\":\"%s\",\"out_of_range\":%llu,\"rows_nonfinite\":%llu,",
                 nc.cam, nc.encode_png ? "png" : "raw",
                 (unsigned long long)stats.frames_out_of_range,
                 (unsigned long long)stats.rows_nonfinite);
    }
    double secs = now_s() - t0;
    if (st != MMM_OK) {
        if (st != MMM_E_INVAL)
            fprintf(stderr, "%s: error: import failed (%s); no log written to %s\n", k_prog,
                    mmm_status_str(st), out);
        return exit_code(st);
    }
    if (!quiet && stats.frames_out_of_range)
        fprintf(stderr, "%s: %llu images outside the odometry/ground-truth span skipped\n",
                k_prog, (unsigned long long)stats.frames_out_of_range);
    json_stats(is_folder ? "folder" : is_video ? "video" : "nclt", &stats, secs, extra);
    return 0;
}
