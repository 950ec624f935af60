/* mmm-bench-ocd: per-query cost of the MMM-OCD classifier ("ocd", issue 19) on synthetic
 * W x H gray frames, against the mapper's base tiny-YOLO detection at the same input as the
 * reference, alternating frame by frame which runs first (one untimed warm-up each). Prints
 * figures, never pass/fail: CPU ms (process CPU time, all threads) and wall ms per query, and
 * the load average at start and end (the machine may be loaded: say so when quoting).
 *   mmm-bench-ocd --map MAP [--ocd PREFIX] [--model DIR] [--frames N] [--width W]
 *                 [--height H] [--input N] [--threads T (OpenCV workers; -1 = its default)]
 * stdout: one CSV line per method. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_cv_dnn.h"
#include "mmm_cv_klt.h" /* mmm_cv_set_threads */
#include "mmm_map.h"
#include "mmm_ocdtool.h"
#include "mmm_rng.h"
#include "mmm_vpc.h"
#include "mmm_vpc_ocd.h"

#define PROG "mmm-bench-ocd"

static double clk_ms(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void loadavg(const char *when)
{
    FILE *f = fopen("/proc/loadavg", "r");
    char b[128] = "?";
    if (f) {
        if (!fgets(b, sizeof b, f))
            snprintf(b, sizeof b, "?\n");
        fclose(f);
    }
    fprintf(stderr, PROG ": load average at %s: %s", when, b);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: " PROG " --map MAP [--ocd PREFIX] [--model DIR] [--frames N] [--width W]\n"
               "       [--height H] [--input N] [--threads T]\n"
               "CPU and wall ms per query of --vpc ocd (the detector MAP.ocd or PREFIX) against\n"
               "the base tiny YOLO detection at the same input, alternating; synthetic gray\n"
               "frames (640 x 480 by default). stdout: CSV method,input,frames,cpu_ms,wall_ms.\n");
}

int main(int argc, char **argv)
{
    const char *map_path = NULL, *prefix = NULL, *model = "models";
    uint32_t frames = 50, w = 640, h = 480, input = 0;
    int threads = -1;
    enum { O_MAP = 256, O_OCD, O_MODEL, O_FR, O_W, O_H, O_IN, O_TH };
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP},   {"ocd", required_argument, 0, O_OCD},
        {"model", required_argument, 0, O_MODEL}, {"frames", required_argument, 0, O_FR},
        {"width", required_argument, 0, O_W},   {"height", required_argument, 0, O_H},
        {"input", required_argument, 0, O_IN},  {"help", no_argument, 0, 'h'},
        {"threads", required_argument, 0, O_TH},
        {0, 0, 0, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_OCD: prefix = optarg; break;
        case O_MODEL: model = optarg; break;
        case O_FR: frames = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_W: w = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_H: h = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_IN: input = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_TH: threads = atoi(optarg); break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (!map_path || frames == 0 || w < 32 || h < 32 || w > 8192 || h > 8192 ||
        (input && input % 32)) {
        usage(stderr);
        return 2;
    }
    mmm_cv_set_threads(threads);
    char err[1200];
    mmm_map_t *map = NULL;
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    mmm_ot_opts_t oo = mmm_ot_opts_default();
    if (prefix)
        snprintf(oo.prefix, sizeof oo.prefix, "%s", prefix);
    oo.input_px = input;
    mmm_ot_t *ot = NULL;
    if (mmm_ot_create(map, map_path, &oo, &ot, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        mmm_map_free(map);
        return 1;
    }
    const uint32_t in_px = input ? input : ot->cfg.input_px;
    char cfg[1100], wts[1100];
    snprintf(cfg, sizeof cfg, "%s/yolov3-tiny.cfg", model);
    snprintf(wts, sizeof wts, "%s/yolov3-tiny.weights", model);
    mmm_cv_dnn_t *base = NULL;
    if (mmm_cv_dnn_create(cfg, wts, in_px, 256, &base) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s: cannot load the base detector\n", cfg);
        mmm_ot_destroy(ot);
        mmm_map_free(map);
        return 1;
    }
    mmm_cv_dnn_keep_aspect(base, 1);
    const mmm_vpc_ops_t *ops = mmm_vpc_find("ocd");
    mmm_vpc_config_t vc = mmm_vpc_config_default();
    vc.extra = mmm_ot_extra(ot);
    size_t need = mmm_vpc_mem_size(ops, map, &vc);
    void *mem = need ? malloc(need) : NULL;
    float *scores = malloc((size_t)map->m.nimages * sizeof(float));
    uint8_t *gray = malloc((size_t)w * h), *bgr = malloc((size_t)w * h * 3);
    mmm_cv_det_t det[256];
    mmm_vpc_t v;
    int rc = 1;
    if (!mem || !scores || !gray || !bgr ||
        mmm_vpc_init(&v, ops, map, &vc, mem, need) != MMM_OK) {
        fprintf(stderr, PROG ": error: classifier set-up failed\n");
        goto done;
    }
    loadavg("start");
    mmm_rng_t r;
    mmm_rng_seed(&r, 1);
    double cpu[2] = {0, 0}, wall[2] = {0, 0};
    for (uint32_t f = 0; f <= frames; f++) {
        /* a frame of random rectangles on a gradient */
        for (uint32_t y = 0; y < h; y++)
            for (uint32_t x = 0; x < w; x++)
                gray[(size_t)y * w + x] = (uint8_t)((x + y + 7 * f) & 0xff);
        for (int k = 0; k < 40; k++) {
            uint32_t bw = 8 + (uint32_t)mmm_rng_below(&r, w / 4), bh = 8 + (uint32_t)mmm_rng_below(&r, h / 4);
            uint32_t x0 = (uint32_t)mmm_rng_below(&r, w - bw), y0 = (uint32_t)mmm_rng_below(&r, h - bh);
            uint8_t g = (uint8_t)mmm_rng_below(&r, 256);
            for (uint32_t y = y0; y < y0 + bh; y++)
                memset(gray + (size_t)y * w + x0, g, bw);
        }
        for (size_t p = 0; p < (size_t)w * h; p++)
            bgr[3 * p] = bgr[3 * p + 1] = bgr[3 * p + 2] = gray[p];
        mmm_vpc_query_t q = {{w, h, w, 1, gray}, NULL, 0, NULL};
        mmm_img_u8_t vb = {w, h, 3 * w, 3, bgr};
        for (int t = 0; t < 2; t++) {
            const int which = (int)((f + (uint32_t)t) & 1u); /* alternate the order */
            double c0 = clk_ms(CLOCK_PROCESS_CPUTIME_ID), w0 = clk_ms(CLOCK_MONOTONIC);
            mmm_status_t st;
            uint32_t nd = 0, over = 0;
            if (which == 0)
                st = mmm_vpc_score(&v, &q, scores);
            else
                st = mmm_cv_dnn_detect(base, &vb, 0.03f, 0.45f, det, 256, &nd, &over);
            if (st != MMM_OK) {
                fprintf(stderr, PROG ": error: frame %u: %s\n", f, mmm_status_str(st));
                goto done;
            }
            if (f > 0) { /* frame 0: warm-up */
                cpu[which] += clk_ms(CLOCK_PROCESS_CPUTIME_ID) - c0;
                wall[which] += clk_ms(CLOCK_MONOTONIC) - w0;
            }
        }
    }
    loadavg("end");
    printf("method,input,frames,width,height,cpu_ms,wall_ms\n");
    printf("ocd,%u,%u,%u,%u,%.2f,%.2f\n", in_px, frames, w, h, cpu[0] / frames, wall[0] / frames);
    printf("base_yolo_detect,%u,%u,%u,%u,%.2f,%.2f\n", in_px, frames, w, h, cpu[1] / frames,
           wall[1] / frames);
    rc = 0;
done:
    free(mem);
    free(scores);
    free(gray);
    free(bgr);
    mmm_cv_dnn_destroy(base);
    mmm_ot_destroy(ot);
    mmm_map_free(map);
    return rc;
}
