/* mmm-synth - write a synthetic multi-season route log (CAMERA, POSE, POSE_GT, BOXES_GT).
 * Thin main: parse flags, fill the config, call mmm_synth_write_log, map the status. */
#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mmm_synth.h"

#define PROG "mmm-synth"
#define VERSION "0.1.0"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " --frames N --season K --seed S -o LOG [options]\n"
            "Writes a synthetic route through a textured street world as an LCM log:\n"
            "CAMERA (mmm_msg.image_t, raw BGR unless --jpeg), POSE (odometry), POSE_GT (exact),\n"
            "BOXES_GT (visible world objects, class_id = object id, nearest first, <= 64).\n"
            "Same flags give a byte-identical log; memory does not depend on --frames.\n"
            "\n"
            "  -n, --frames N          frames (default 100)\n"
            "  -k, --season K          0 reference, 1 overcast, 2 autumn, 3 night (default 0)\n"
            "  -s, --seed S            world seed (default 1); same seed = same places\n"
            "  -o, --output LOG        output log (written as LOG.tmp, then renamed)\n"
            "      --width PX          image width (default 640)\n"
            "      --height PX         image height (default 480)\n"
            "      --fx PX, --fy PX    focal lengths (default 500 * width / 640)\n"
            "      --cx PX, --cy PX    principal point (default (width-1)/2, (height-1)/2)\n"
            "      --fps HZ            frame rate (default 10)\n"
            "      --speed-mps V       speed along the route (default 1.0)\n"
            "      --cam-height-m H    camera height (default 1.5)\n"
            "      --view-dist-m D     draw distance, 10..120 (default 100)\n"
            "      --odom-noise R      POSE noise: relative sd of each step (heading: 0.1*R rad)\n"
            "      --jpeg Q            CAMERA as MJPEG at quality Q (1..100); default raw BGR\n"
            "      --start-utime US    utime of frame 0 (default 1704067200000000)\n"
            "      --channel-camera C  (default CAMERA)    --channel-pose C   (default POSE)\n"
            "      --channel-gt C      (default POSE_GT)   --channel-boxes C  (default BOXES_GT)\n"
            "  -q, --quiet             no progress on stderr\n"
            "  -h, --help              this text\n"
            "      --version           print the version\n"
            "Exit: 0 ok, 1 runtime failure, 2 usage error.\n");
}

static int bad(const char *fmt, const char *arg)
{
    fprintf(stderr, PROG ": error: ");
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\n");
    usage(stderr);
    return 2;
}

static int parse_u32(const char *s, uint32_t *out)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno || end == s || *end || s[0] == '-' || v > UINT32_MAX)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

static int parse_u64(const char *s, uint64_t *out)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 0);
    if (errno || end == s || *end || s[0] == '-')
        return 0;
    *out = (uint64_t)v;
    return 1;
}

static int parse_dbl(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || v != v)
        return 0;
    *out = v;
    return 1;
}

typedef struct progress {
    int quiet, tty;
    struct timespec last;
} progress_t;

static void on_progress(void *user, uint32_t done, uint32_t total)
{
    progress_t *p = user;
    if (p->quiet)
        return;
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    double dt = (double)(now.tv_sec - p->last.tv_sec) + 1e-9 * (double)(now.tv_nsec - p->last.tv_nsec);
    if (dt < 1.0 && done != total)
        return;
    p->last = now;
    fprintf(stderr, p->tty ? "\r" PROG ": frame %u/%u" : PROG ": frame %u/%u\n", done, total);
    if (p->tty && done == total)
        fputc('\n', stderr);
}

enum {
    OPT_WIDTH = 256, OPT_HEIGHT, OPT_FX, OPT_FY, OPT_CX, OPT_CY, OPT_FPS, OPT_SPEED, OPT_CAMH,
    OPT_VIEW, OPT_ODOM, OPT_JPEG, OPT_START, OPT_CH_CAM, OPT_CH_POSE, OPT_CH_GT, OPT_CH_BOX,
    OPT_VERSION
};

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"frames", required_argument, 0, 'n'},   {"season", required_argument, 0, 'k'},
        {"seed", required_argument, 0, 's'},     {"output", required_argument, 0, 'o'},
        {"width", required_argument, 0, OPT_WIDTH}, {"height", required_argument, 0, OPT_HEIGHT},
        {"fx", required_argument, 0, OPT_FX},    {"fy", required_argument, 0, OPT_FY},
        {"cx", required_argument, 0, OPT_CX},    {"cy", required_argument, 0, OPT_CY},
        {"fps", required_argument, 0, OPT_FPS},  {"speed-mps", required_argument, 0, OPT_SPEED},
        {"cam-height-m", required_argument, 0, OPT_CAMH},
        {"view-dist-m", required_argument, 0, OPT_VIEW},
        {"odom-noise", required_argument, 0, OPT_ODOM}, {"jpeg", required_argument, 0, OPT_JPEG},
        {"start-utime", required_argument, 0, OPT_START},
        {"channel-camera", required_argument, 0, OPT_CH_CAM},
        {"channel-pose", required_argument, 0, OPT_CH_POSE},
        {"channel-gt", required_argument, 0, OPT_CH_GT},
        {"channel-boxes", required_argument, 0, OPT_CH_BOX},
        {"quiet", no_argument, 0, 'q'},          {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, OPT_VERSION}, {0, 0, 0, 0}};
    mmm_synth_config_t cfg;
    mmm_synth_config_default(&cfg);
    mmm_synth_channels_t ch;
    mmm_synth_channels_default(&ch);
    const char *out = NULL;
    int quiet = 0, have_fx = 0, have_fy = 0, have_cx = 0, have_cy = 0;
    double d;
    uint64_t u64;
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "n:k:s:o:qh", opts, NULL)) != -1) {
        switch (c) {
        case 'n':
            if (!parse_u32(optarg, &cfg.frames) || cfg.frames == 0)
                return bad("--frames needs a positive integer, got '%s'", optarg);
            break;
        case 'k':
            if (!parse_u32(optarg, &cfg.season) || cfg.season >= MMM_SYNTH_SEASONS)
                return bad("--season must be 0..3, got '%s'", optarg);
            break;
        case 's':
            if (!parse_u64(optarg, &cfg.seed))
                return bad("--seed needs a non-negative integer, got '%s'", optarg);
            break;
        case 'o': out = optarg; break;
        case OPT_WIDTH:
            if (!parse_u32(optarg, &cfg.width_px) || cfg.width_px < 16 || cfg.width_px > 4096)
                return bad("--width must be 16..4096, got '%s'", optarg);
            break;
        case OPT_HEIGHT:
            if (!parse_u32(optarg, &cfg.height_px) || cfg.height_px < 16 || cfg.height_px > 4096)
                return bad("--height must be 16..4096, got '%s'", optarg);
            break;
        case OPT_FX: if (!parse_dbl(optarg, &cfg.fx_px)) return bad("bad --fx '%s'", optarg); have_fx = 1; break;
        case OPT_FY: if (!parse_dbl(optarg, &cfg.fy_px)) return bad("bad --fy '%s'", optarg); have_fy = 1; break;
        case OPT_CX: if (!parse_dbl(optarg, &cfg.cx_px)) return bad("bad --cx '%s'", optarg); have_cx = 1; break;
        case OPT_CY: if (!parse_dbl(optarg, &cfg.cy_px)) return bad("bad --cy '%s'", optarg); have_cy = 1; break;
        case OPT_FPS: if (!parse_dbl(optarg, &cfg.fps)) return bad("bad --fps '%s'", optarg); break;
        case OPT_SPEED: if (!parse_dbl(optarg, &cfg.speed_mps)) return bad("bad --speed-mps '%s'", optarg); break;
        case OPT_CAMH: if (!parse_dbl(optarg, &cfg.cam_height_m)) return bad("bad --cam-height-m '%s'", optarg); break;
        case OPT_VIEW: if (!parse_dbl(optarg, &cfg.view_dist_m)) return bad("bad --view-dist-m '%s'", optarg); break;
        case OPT_ODOM: if (!parse_dbl(optarg, &cfg.odom_noise)) return bad("bad --odom-noise '%s'", optarg); break;
        case OPT_JPEG:
            if (!parse_dbl(optarg, &d) || d < 1 || d > 100 || d != (int)d)
                return bad("--jpeg needs a quality 1..100, got '%s'", optarg);
            cfg.jpeg_quality = (int)d;
            break;
        case OPT_START:
            if (!parse_u64(optarg, &u64) || u64 > (uint64_t)INT64_MAX)
                return bad("bad --start-utime '%s'", optarg);
            cfg.start_utime = (int64_t)u64;
            break;
        case OPT_CH_CAM: ch.camera = optarg; break;
        case OPT_CH_POSE: ch.pose = optarg; break;
        case OPT_CH_GT: ch.gt = optarg; break;
        case OPT_CH_BOX: ch.boxes = optarg; break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return 0;
        case OPT_VERSION: printf(PROG " " VERSION "\n"); return 0;
        default:
            return bad("unknown option or missing argument: %s", argv[optind - 1]);
        }
    }
    if (optind < argc)
        return bad("unexpected argument '%s'", argv[optind]);
    if (!out)
        return bad("%s", "-o LOG is required");
    if (!have_fx)
        cfg.fx_px = 500.0 * cfg.width_px / 640.0;
    if (!have_fy)
        cfg.fy_px = have_fx ? cfg.fx_px : 500.0 * cfg.width_px / 640.0;
    if (!have_cx)
        cfg.cx_px = (cfg.width_px - 1) / 2.0;
    if (!have_cy)
        cfg.cy_px = (cfg.height_px - 1) / 2.0;
    const char *names[4] = {ch.camera, ch.pose, ch.gt, ch.boxes};
    for (int i = 0; i < 4; i++)
        if (!names[i][0] || strlen(names[i]) > 63)
            return bad("channel names must be 1..63 bytes: '%s'", names[i]);
    cfg.log = mmm_log_stderr;
    cfg.log_user = (void *)PROG;
    if (mmm_synth_config_check(&cfg) != MMM_OK) {
        usage(stderr);
        return 2;
    }
    progress_t p = {quiet, isatty(2), {0, 0}};
    clock_gettime(CLOCK_MONOTONIC, &p.last);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    mmm_status_t st = mmm_synth_write_log(&cfg, &ch, out, on_progress, &p);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: writing %s failed: %s\n", out, mmm_status_str(st));
        return st == MMM_E_INVAL ? 2 : 1;
    }
    double sec = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    double fps = sec > 0 ? cfg.frames / sec : 0.0;
    if (!quiet)
        fprintf(stderr, PROG ": wrote %u frames (season %u %s, seed %llu) to %s in %.2f s (%.1f fps)\n",
                cfg.frames, cfg.season, mmm_synth_season_name(cfg.season),
                (unsigned long long)cfg.seed, out, sec, fps);
    /* result line (JSON) on stdout; the path is printed as given */
    printf("{\"output\":\"");
    for (const char *q = out; *q; q++)
        printf(*q == '"' || *q == '\\' ? "\\%c" : "%c", *q);
    printf("\",\"frames\":%u,\"season\":%u,\"seed\":%llu,\"route_m\":%.3f,\"seconds\":%.3f,"
           "\"fps\":%.1f}\n",
           cfg.frames, cfg.season, (unsigned long long)cfg.seed,
           (cfg.frames - 1) * cfg.speed_mps / cfg.fps, sec, fps);
    return 0;
}
