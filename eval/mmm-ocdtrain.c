/* mmm-ocdtrain: fine-tune tiny YOLOv3 on a map's segment classes (MMM-OCD, issue 19) and
 * write the detector as standard darknet files tied to the map (see mmm_ocdtrain.h,
 * mmm_ocdtool.h). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_ocdtrain.h"

#define PROG "mmm-ocdtrain"

static int quiet;

static void logq(void *user, int level, const char *msg)
{
    (void)user;
    if (quiet && level > MMM_LOG_WARN)
        return;
    fprintf(stderr, PROG ": %s%s\n", level == MMM_LOG_ERROR ? "error: " :
            level == MMM_LOG_WARN ? "warning: " : "", msg);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: " PROG " --map MAP --map-log LOG [-o PREFIX] [options]\n"
               "Fine-tune tiny YOLOv3 so that its classes are the map's segment classes: the\n"
               "class boxes (>= --min-box px) in the map run's frames train the two heads'\n"
               "final 1x1 convolutions (backbone frozen, YOLOv3 loss, Adam, CPU); a held-out\n"
               "share of the images gives the validation mAP@0.5 and the early stop.\n"
               "Writes PREFIX.cfg and PREFIX.weights (darknet; OpenCV DNN loads them), tied\n"
               "to the map by its checksum (first cfg line); mmm-eval / mmm-localize\n"
               "--vpc ocd read them.\n"
               "  --map FILE          segment map (mmm-segment)\n"
               "  --map-log FILE      LCM log of the map run (CAMERA)\n"
               "  -o, --out PREFIX    output prefix (default MAP.ocd)\n"
               "  --model DIR         base yolov3-tiny.cfg / .weights (models, $MMM_MODEL_DIR)\n"
               "  --input N           network input, longer side, multiple of 32 (256)\n"
               "  --epochs N          at most N epochs (60)\n"
               "  --patience N        stop after N epochs without a better val mAP (8)\n"
               "  --batch N           images per step (4)\n"
               "  --lr X              Adam step (0.001)\n"
               "  --val-share X       share of the images held out, (0, 1) (0.2)\n"
               "  --min-box N         training boxes need w and h >= N px (100)\n"
               "  --negatives 0|1     also images without any class, up to half as many (1)\n"
               "  --max-images N      at most N images with a class box, evenly spaced (400)\n"
               "  --equalize 0|1      histogram-equalise frames (must match the localizer)\n"
               "  --camera-channel NAME (CAMERA)   --seed N (1)\n"
               "  -q, --quiet   -h, --help   --version\n"
               "stdout: one JSON line {classes, images, train, val, val_boxes, epochs,\n"
               "best_epoch, val_map50, start_val_map50, loss_first, loss_last,\n"
               "features_ms, train_ms, cfg, weights}.\n");
}

static int parse_u32(const char *v, uint32_t lo, uint32_t hi, uint32_t *out)
{
    char *e;
    unsigned long x = strtoul(v, &e, 10);
    if (e == v || *e || x < lo || x > hi)
        return 0;
    *out = (uint32_t)x;
    return 1;
}

static int parse_f(const char *v, double lo, double hi, float *out)
{
    char *e;
    double x = strtod(v, &e);
    if (e == v || *e || !(x > lo && x < hi))
        return 0;
    *out = (float)x;
    return 1;
}

int main(int argc, char **argv)
{
    const char *map_path = NULL, *map_log = NULL, *prefix = NULL;
    const char *env = getenv("MMM_MODEL_DIR");
    char model_dir[1024];
    snprintf(model_dir, sizeof model_dir, "%s", env && *env ? env : "models");
    uint32_t input = 256;
    mmm_ocd_load_opts_t lo = mmm_ocd_load_opts_default();
    mmm_ocd_train_opts_t to = mmm_ocd_train_opts_default();
    uint32_t seed = 1;
    enum { O_MAP = 256, O_LOG, O_MODEL, O_INPUT, O_EPOCHS, O_PAT, O_BATCH, O_LR, O_VAL, O_MINBOX,
           O_NEG, O_EQ, O_CAM, O_SEED, O_VER, O_MAXIMG };
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP},       {"map-log", required_argument, 0, O_LOG},
        {"out", required_argument, 0, 'o'},         {"model", required_argument, 0, O_MODEL},
        {"input", required_argument, 0, O_INPUT},   {"epochs", required_argument, 0, O_EPOCHS},
        {"patience", required_argument, 0, O_PAT},  {"batch", required_argument, 0, O_BATCH},
        {"lr", required_argument, 0, O_LR},         {"val-share", required_argument, 0, O_VAL},
        {"min-box", required_argument, 0, O_MINBOX}, {"negatives", required_argument, 0, O_NEG},
        {"equalize", required_argument, 0, O_EQ},   {"camera-channel", required_argument, 0, O_CAM},
        {"seed", required_argument, 0, O_SEED},     {"quiet", no_argument, 0, 'q'},
        {"max-images", required_argument, 0, O_MAXIMG},
        {"help", no_argument, 0, 'h'},              {"version", no_argument, 0, O_VER},
        {0, 0, 0, 0}};
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "o:qh", opts, NULL)) != -1) {
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_LOG: map_log = optarg; break;
        case 'o': prefix = optarg; break;
        case O_MODEL: snprintf(model_dir, sizeof model_dir, "%s", optarg); break;
        case O_INPUT: bad |= !parse_u32(optarg, 32, 1024, &input) || input % 32; break;
        case O_EPOCHS: bad |= !parse_u32(optarg, 1, 100000, &to.max_epochs); break;
        case O_PAT: bad |= !parse_u32(optarg, 1, 100000, &to.patience); break;
        case O_BATCH: bad |= !parse_u32(optarg, 1, 100000, &to.batch); break;
        case O_LR: bad |= !parse_f(optarg, 0, 1, &to.lr); break;
        case O_VAL: bad |= !parse_f(optarg, 0, 1, &to.val_share); break;
        case O_MINBOX: bad |= !parse_u32(optarg, 1, 100000, &lo.min_box_px); break;
        case O_NEG: bad |= !parse_u32(optarg, 0, 1, &lo.negatives); break;
        case O_MAXIMG: bad |= !parse_u32(optarg, 1, 1000000, &lo.max_images); break;
        case O_EQ: {
            uint32_t e = 0;
            bad |= !parse_u32(optarg, 0, 1, &e);
            lo.frames.equalize = (int)e;
            break;
        }
        case O_CAM: snprintf(lo.frames.cam_ch, sizeof lo.frames.cam_ch, "%s", optarg); break;
        case O_SEED: bad |= !parse_u32(optarg, 0, UINT32_MAX, &seed); break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return 0;
        case O_VER: printf(PROG " 0.1.0\n"); return 0;
        default: usage(stderr); return 2;
        }
        if (bad) {
            fprintf(stderr, PROG ": error: bad value '%s' for an option\n", optarg);
            usage(stderr);
            return 2;
        }
    }
    if (!map_path || !map_log || optind != argc) {
        fprintf(stderr, PROG ": error: --map and --map-log are required\n");
        usage(stderr);
        return 2;
    }
    char def_prefix[1100];
    if (!prefix) {
        snprintf(def_prefix, sizeof def_prefix, "%s.ocd", map_path);
        prefix = def_prefix;
    }
    to.seed = seed;
    to.log = logq;
    lo.frames.log = logq;
    char base_cfg[1100], base_w[1100], err[1200];
    snprintf(base_cfg, sizeof base_cfg, "%s/yolov3-tiny.cfg", model_dir);
    snprintf(base_w, sizeof base_w, "%s/yolov3-tiny.weights", model_dir);
    int rc = 1;
    mmm_map_t *map = NULL;
    mmm_cv_dnn_t *dnn = NULL;
    mmm_ocd_data_t *data = NULL;
    mmm_ocd_heads_t *heads = NULL;
    uint8_t *wb = NULL;
    size_t wlen = 0;
    mmm_ot_cfg_t *bcfg = malloc(sizeof *bcfg);
    if (!bcfg) {
        fprintf(stderr, PROG ": error: out of memory\n");
        return 1;
    }
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    uint32_t map_crc = 0;
    if (mmm_ot_map_crc(map_path, &map_crc, err, sizeof err) != MMM_OK ||
        mmm_ot_cfg_read(base_cfg, bcfg, err, sizeof err) != MMM_OK ||
        mmm_file_read_all(base_w, (size_t)1 << 30, &wb, &wlen, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    mmm_status_t st = mmm_cv_dnn_create(base_cfg, base_w, input, 64, &dnn);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: %s: cannot load the base detector: %s\n", base_cfg,
                mmm_status_str(st));
        goto done;
    }
    mmm_cv_dnn_keep_aspect(dnn, 1);
    double t0 = 0;
    {
        struct timespec ts;
        clock_gettime(CLOCK_MONOTONIC, &ts);
        t0 = (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
    }
    st = mmm_ocd_data_load(map, map_log, dnn, &lo, &data, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    double feat_ms = 0;
    {
        struct timespec ts;
        clock_gettime(CLOCK_MONOTONIC, &ts);
        feat_ms = (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6 - t0;
    }
    fprintf(stderr, PROG ": %u images (%u boxes for training), %ux%u frames -> %ux%u network "
            "input, features in %.1f s\n", data->n, data->ntrain_boxes, data->frame_w,
            data->frame_h, data->shape.net_w_px, data->shape.net_h_px, feat_ms / 1e3);
    heads = mmm_ocd_heads_create(bcfg, wb, wlen, &data->shape, (uint32_t)map->m.nclasses, seed);
    if (!heads) {
        fprintf(stderr, PROG ": error: %s: the base heads do not fit the network\n", base_cfg);
        goto done;
    }
    mmm_ocd_train_result_t res;
    st = mmm_ocd_train(data, heads, &to, &res);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: training: %s (%u images)\n", mmm_status_str(st), data->n);
        goto done;
    }
    if (mmm_ocd_write(base_cfg, base_w, prefix, heads, map_crc, input, err, sizeof err) !=
        MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    printf("{\"map\":\"%s\",\"classes\":%d,\"images\":%u,\"train\":%u,\"val\":%u,"
           "\"val_boxes\":%u,\"epochs\":%u,\"best_epoch\":%u,\"val_map50\":%.4f,"
           "\"start_val_map50\":%.4f,\"loss_first\":%.4f,\"loss_last\":%.4f,"
           "\"features_ms\":%.0f,\"train_ms\":%.0f,\"cfg\":\"%s.cfg\",\"weights\":\"%s.weights\"}\n",
           map_path, map->m.nclasses, data->n, res.ntrain, res.nval, res.nval_boxes, res.epochs,
           res.best_epoch, res.best_val_map, res.start_val_map, res.first_loss, res.last_loss,
           feat_ms, res.ms, prefix, prefix);
    rc = 0;
done:
    mmm_ocd_heads_destroy(heads);
    mmm_ocd_data_destroy(data);
    mmm_cv_dnn_destroy(dnn);
    free(wb);
    free(bcfg);
    mmm_map_free(map);
    return rc;
}
