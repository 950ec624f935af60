/* mmm-contact - contact sheet of camera logs: one PNG grid, rows = logs (e.g. seasons),
 * columns = the same places. Places are spread evenly along the first log's POSE_GT route;
 * every other log contributes the frame whose POSE_GT position is nearest to each place.
 * stdout: one CSV line per tile (row,col,log,utime,s_m,dist_m). */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lcm/eventlog.h>

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_cv_render.h"
#include "mmm_msg_pose_t.h"

#define PROG "mmm-contact"
#define VERSION "0.1.0"
#define MAX_PLACES 16
#define MAX_LOGS 16

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " -o OUT.png [options] LOG [LOG...]\n"
            "Tiles frames of LCM logs into one image: rows = logs, columns = places.\n"
            "  -o, --output PNG        output image\n"
            "  -p, --places N          places (columns), 1..16 (default 5)\n"
            "  -w, --thumb-width PX    tile width (default 320; height keeps the aspect)\n"
            "      --channel-camera C  (default CAMERA)\n"
            "      --channel-gt C      (default POSE_GT)\n"
            "  -h, --help, --version\n"
            "Exit: 0 ok, 1 runtime failure, 2 usage error.\n");
}

typedef struct gt_rec {
    int64_t utime;
    double s, x, y;
} gt_rec_t;

typedef struct gt_list {
    gt_rec_t *v;
    size_t n, cap;
} gt_list_t;

static int read_gt(const char *path, const char *chan, gt_list_t *out)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    if (!log) {
        fprintf(stderr, PROG ": error: cannot open %s\n", path);
        return 0;
    }
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        if (strcmp(ev->channel, chan) == 0) {
            mmm_msg_pose_t p;
            if (mmm_msg_pose_t_decode(ev->data, 0, ev->datalen, &p) >= 0) {
                if (out->n == out->cap) {
                    size_t nc = out->cap ? out->cap * 2 : 1024;
                    gt_rec_t *nv = realloc(out->v, nc * sizeof *nv);
                    if (!nv) {
                        lcm_eventlog_free_event(ev);
                        lcm_eventlog_destroy(log);
                        return 0;
                    }
                    out->v = nv;
                    out->cap = nc;
                }
                out->v[out->n++] = (gt_rec_t){p.utime, p.s_m, p.x_m, p.y_m};
            }
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    if (out->n == 0) {
        fprintf(stderr, PROG ": error: %s has no %s messages\n", path, chan);
        return 0;
    }
    return 1;
}

/* Decode the CAMERA frame with the given utime and resize it into the tile. */
static int read_tile(const char *path, const char *chan, int64_t utime, mmm_img_u8_mut_t *tile)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    if (!log)
        return 0;
    int ok = 0;
    lcm_eventlog_event_t *ev;
    while (!ok && (ev = lcm_eventlog_read_next_event(log)) != NULL) {
        mmm_camview_t cv;
        if (strcmp(ev->channel, chan) == 0 &&
            mmm_camview_parse(ev->data, (size_t)ev->datalen, &cv) == MMM_OK && cv.utime == utime) {
            size_t full = (size_t)cv.width * cv.height * 3;
            uint8_t *px = malloc(full ? full : 1);
            mmm_img_u8_mut_t bgr = {(uint32_t)cv.width, (uint32_t)cv.height,
                                    (uint32_t)cv.width * 3, 3, px};
            mmm_status_t st = MMM_E_DECODE;
            if (px && (cv.pixelformat == MMM_PIXFMT_MJPEG || cv.pixelformat == MMM_PIXFMT_PNG)) {
                st = mmm_cv_decode(cv.data, (size_t)cv.size, &bgr, full);
            } else if (px && mmm_pixfmt_channels(cv.pixelformat)) {
                mmm_img_u8_t src = {(uint32_t)cv.width, (uint32_t)cv.height, (uint32_t)cv.row_stride,
                                    mmm_pixfmt_channels(cv.pixelformat), cv.data};
                st = mmm_cv_convert(&src, cv.pixelformat, &bgr);
            }
            if (st == MMM_OK) {
                mmm_img_u8_t v = {bgr.width, bgr.height, bgr.stride, 3, bgr.data};
                ok = mmm_cv_resize(&v, tile) == MMM_OK;
            }
            free(px);
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    return ok;
}

static int probe_size(const char *path, const char *chan, uint32_t *w, uint32_t *h)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    if (!log)
        return 0;
    int ok = 0;
    lcm_eventlog_event_t *ev;
    while (!ok && (ev = lcm_eventlog_read_next_event(log)) != NULL) {
        mmm_camview_t cv;
        if (strcmp(ev->channel, chan) == 0 &&
            mmm_camview_parse(ev->data, (size_t)ev->datalen, &cv) == MMM_OK) {
            *w = (uint32_t)cv.width;
            *h = (uint32_t)cv.height;
            ok = *w > 0 && *h > 0;
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    return ok;
}

int main(int argc, char **argv)
{
    enum { OPT_CAM = 256, OPT_GT, OPT_VERSION };
    static const struct option opts[] = {{"output", required_argument, 0, 'o'},
                                         {"places", required_argument, 0, 'p'},
                                         {"thumb-width", required_argument, 0, 'w'},
                                         {"channel-camera", required_argument, 0, OPT_CAM},
                                         {"channel-gt", required_argument, 0, OPT_GT},
                                         {"help", no_argument, 0, 'h'},
                                         {"version", no_argument, 0, OPT_VERSION},
                                         {0, 0, 0, 0}};
    const char *out = NULL, *cam = "CAMERA", *gtch = "POSE_GT";
    long places = 5, tw = 320;
    int c;
    char *end;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "o:p:w:h", opts, NULL)) != -1) {
        switch (c) {
        case 'o': out = optarg; break;
        case 'p':
            places = strtol(optarg, &end, 10);
            if (*end || places < 1 || places > MAX_PLACES) {
                fprintf(stderr, PROG ": error: --places must be 1..%d\n", MAX_PLACES);
                usage(stderr);
                return 2;
            }
            break;
        case 'w':
            tw = strtol(optarg, &end, 10);
            if (*end || tw < 16 || tw > 2048) {
                fprintf(stderr, PROG ": error: --thumb-width must be 16..2048\n");
                usage(stderr);
                return 2;
            }
            break;
        case OPT_CAM: cam = optarg; break;
        case OPT_GT: gtch = optarg; break;
        case 'h': usage(stdout); return 0;
        case OPT_VERSION: printf(PROG " " VERSION "\n"); return 0;
        default:
            fprintf(stderr, PROG ": error: unknown option or missing argument: %s\n", argv[optind - 1]);
            usage(stderr);
            return 2;
        }
    }
    int nlogs = argc - optind;
    if (!out || nlogs < 1 || nlogs > MAX_LOGS) {
        fprintf(stderr, PROG ": error: need -o OUT and 1..%d logs\n", MAX_LOGS);
        usage(stderr);
        return 2;
    }
    char **logs = argv + optind;
    uint32_t fw, fh;
    if (!probe_size(logs[0], cam, &fw, &fh)) {
        fprintf(stderr, PROG ": error: %s has no readable %s frames\n", logs[0], cam);
        return 1;
    }
    uint32_t th = (uint32_t)((double)tw * fh / fw + 0.5);
    uint32_t gap = 4, label = 18;
    uint32_t W = (uint32_t)places * ((uint32_t)tw + gap) + gap;
    uint32_t H = (uint32_t)nlogs * (th + gap + label) + gap;
    uint8_t *sheet = malloc((size_t)W * H * 3);
    uint8_t *tile = malloc((size_t)tw * th * 3);
    if (!sheet || !tile) {
        fprintf(stderr, PROG ": error: out of memory\n");
        return 1;
    }
    memset(sheet, 255, (size_t)W * H * 3);
    mmm_img_u8_mut_t sv = {W, H, W * 3, 3, sheet};
    double px_[MAX_PLACES], py_[MAX_PLACES];
    int rc = 0;
    printf("row,col,log,utime,s_m,dist_m\n");
    for (int r = 0; r < nlogs; r++) {
        gt_list_t g = {0};
        if (!read_gt(logs[r], gtch, &g)) {
            rc = 1;
            break;
        }
        if (r == 0) { /* places: evenly along the first log */
            for (long p = 0; p < places; p++) {
                size_t i = (size_t)(((double)p + 0.5) / (double)places * (double)g.n);
                if (i >= g.n)
                    i = g.n - 1;
                px_[p] = g.v[i].x;
                py_[p] = g.v[i].y;
            }
        }
        const char *base = strrchr(logs[r], '/');
        base = base ? base + 1 : logs[r];
        for (long p = 0; p < places; p++) {
            size_t best = 0;
            double bd = INFINITY;
            for (size_t i = 0; i < g.n; i++) {
                double d = hypot(g.v[i].x - px_[p], g.v[i].y - py_[p]);
                if (d < bd) {
                    bd = d;
                    best = i;
                }
            }
            mmm_img_u8_mut_t tv = {(uint32_t)tw, th, (uint32_t)tw * 3, 3, tile};
            uint32_t x0 = gap + (uint32_t)p * ((uint32_t)tw + gap);
            uint32_t y0 = gap + (uint32_t)r * (th + gap + label) + label;
            if (!read_tile(logs[r], cam, g.v[best].utime, &tv)) {
                fprintf(stderr, PROG ": error: cannot decode the %s frame at utime %lld in %s\n",
                        cam, (long long)g.v[best].utime, logs[r]);
                rc = 1;
                continue;
            }
            for (uint32_t y = 0; y < th; y++)
                memcpy(sheet + ((size_t)(y0 + y) * W + x0) * 3, tile + (size_t)y * tw * 3,
                       (size_t)tw * 3);
            char txt[160];
            snprintf(txt, sizeof txt, "%.40s  s=%.1f m", base, g.v[best].s);
            static const uint8_t black[3] = {0, 0, 0};
            if (mmm_cv_synth_text(&sv, txt, (int32_t)x0, (int32_t)y0 - 5, 10.0, black, 1) != MMM_OK)
                rc = 1;
            printf("%d,%ld,%s,%lld,%.3f,%.3f\n", r, p, logs[r], (long long)g.v[best].utime,
                   g.v[best].s, bd);
        }
        free(g.v);
    }
    if (rc == 0) {
        mmm_img_u8_t v = {W, H, W * 3, 3, sheet};
        if (mmm_cv_imwrite(out, &v) != MMM_OK) {
            fprintf(stderr, PROG ": error: cannot write %s\n", out);
            rc = 1;
        }
    }
    free(tile);
    free(sheet);
    return rc;
}
