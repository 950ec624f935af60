/* mmm-cnnproto: add CNN class prototypes (the mmm-cnn classifier's appearance models, issue 8)
 * to a segment map: descriptors of each class's training crops (boxes >= 100 px) in the map
 * run's frames, one per map image that holds the class at training size, each tagged with
 * that image (map proto_image, format 3), capped per class (protos=, evenly spaced along the
 * class; default 0 = every crop, 1 = the untagged class mean) and optionally in total
 * (maxprotos=); optionally background prototypes (bgprotos=, map format 6: whole map images
 * away from every class); written into the map's proto fields as a new map file (atomic). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_cnntool.h"
#include "mmm_map.h"

#define PROG "mmm-cnnproto"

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
    fprintf(f, "usage: " PROG " --map MAP --map-log LOG -o OUT [options]\n"
               "Add CNN class prototypes (tiny-YOLO descriptors of the class crops) to a map.\n"
               "  --map FILE        segment map (mmm-segment)\n"
               "  --map-log FILE    LCM log of the map run (CAMERA)\n"
               "  -o, --out FILE    new map file (written atomically; may equal --map)\n"
               "  --cnn OPTS        descriptor / prototype settings, key=value,...: model=DIR\n"
               "                    layer=leaky_11 input=256 pool=max|sum grid=1 minbox=PX (class\n"
               "                    crops of at least PX; default 100, scaled down for map images\n"
               "                    under 640 x 480 px as mmm-segment scales its training boxes)\n"
               "                    context=1 (default): each class crop pooled from one pass\n"
               "                    of the whole map image (its surroundings included; the map\n"
               "                    records it and mmm-cnn describes live crops alike, in one\n"
               "                    pass); 0 = each crop resized and run alone\n"
               "                    protos=P: per class, up to P map images' crops evenly\n"
               "                    spaced along the class; 0 (default) = one per map image\n"
               "                    holding the class; 1 = the class mean (no image: mmm-cnn\n"
               "                    spreads it evenly over the class)\n"
               "                    The paper's prototypes: protos=1,context=0,grid=2\n"
               "                    maxprotos=N: at most N prototypes in all (default 0 = no\n"
               "                    budget; every class keeps one)\n"
               "                    bgprotos=N: also N background prototypes (default 0 =\n"
               "                    none): whole map images that hold no class and lie at\n"
               "                    least bgaway=K (2) map images from every image holding\n"
               "                    one, evenly spaced along the route; each described as the\n"
               "                    whole image with the class prototypes' settings (map\n"
               "                    format 6; mmm-cnn's \"none of the classes\" outcome)\n"
               "                    q8=1: store the prototypes as int8 rows with one scale\n"
               "                    each (map format 7): a quarter of the bytes, each value\n"
               "                    within half a step (max |v| / 254); 0 (default) = floats\n"
               "                    align=G: each prototype's region is the live crop of\n"
               "                    mmm-cnn crops=G (1..5) that best covers the (grown) class\n"
               "                    box (largest IoU), so a prototype and the live crop of the\n"
               "                    same view pool the same layer cells; 0 (default) = the box\n"
               "  --equalize 0|1    histogram-equalise frames (must match the localizer)\n"
               "  --camera-channel NAME (CAMERA)\n"
               "  -q, --quiet   -h, --help   --version\n"
               "stdout: one JSON line {classes, covered, prototypes, tagged, dim, proto_bytes,\n"
               "bg_protos, nbg_proto, bg_proto_bytes, map_bytes, proto_type}.\n");
}

int main(int argc, char **argv)
{
    const char *map_path = NULL, *map_log = NULL, *out_path = NULL, *cnn = NULL;
    mmm_ct_opts_t o = mmm_ct_opts_default();
    /* the prototypes' defaults (measured in tools/bench_ablation.sh; README): tagged crops
     * with their surroundings, 1 x 1 pooling (a quarter of the bytes of 2 x 2) */
    o.protos_per_class = 0;
    o.net.roi_context = 1;
    o.net.grid = 1;
    enum { O_MAP = 256, O_LOG, O_CNN, O_EQ, O_CAM, O_VER };
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP}, {"map-log", required_argument, 0, O_LOG},
        {"out", required_argument, 0, 'o'},  {"cnn", required_argument, 0, O_CNN},
        {"equalize", required_argument, 0, O_EQ}, {"camera-channel", required_argument, 0, O_CAM},
        {"quiet", no_argument, 0, 'q'},      {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, O_VER},  {0, 0, 0, 0}};
    int c;
    opterr = 0; /* our own message: the option and what is wrong */
    while ((c = getopt_long(argc, argv, "o:qh", opts, NULL)) != -1) {
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_LOG: map_log = optarg; break;
        case 'o': out_path = optarg; break;
        case O_CNN: cnn = optarg; break;
        case O_EQ:
            if (strcmp(optarg, "0") && strcmp(optarg, "1")) {
                fprintf(stderr, PROG ": error: --equalize takes 0 or 1\n");
                return 2;
            }
            o.equalize = optarg[0] == '1';
            break;
        case O_CAM: snprintf(o.cam_ch, sizeof o.cam_ch, "%s", optarg); break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return 0;
        case O_VER: printf(PROG " 0.1.0\n"); return 0;
        default:
            fprintf(stderr, PROG ": error: option '%s': unknown, or its value is missing\n",
                    argv[optind - 1]);
            usage(stderr);
            return 2;
        }
    }
    char err[1024];
    if (cnn && mmm_ct_opts_parse(cnn, &o, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        usage(stderr);
        return 2;
    }
    if (!map_path || !map_log || !out_path || optind != argc) {
        fprintf(stderr, PROG ": error: --map, --map-log and -o are required\n");
        usage(stderr);
        return 2;
    }
    o.log = logq;
    mmm_map_t *map = NULL;
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    int rc = 1;
    float *P = NULL, **rows = NULL, **bgrows = NULL;
    if (map->m.nclasses <= 0) {
        fprintf(stderr, PROG ": error: %s: the map has no class (C = %d, %d map images): no "
                "class crop to make a CNN prototype of; %s is not written (mmm-segment says why "
                "its map is empty)\n", map_path, map->m.nclasses, map->m.nimages, out_path);
        mmm_map_free(map);
        return 1;
    }
    int32_t *PC = NULL, *PI = NULL;
    uint32_t np = 0, covered = 0;
    mmm_ct_t *ct = NULL;
    o.map_protos = 0;
    /* the class crops' minimum side follows the map images' size unless set (minbox=): the
     * 100 px default for 640 x 480 px images and larger, else 100 px x min(W / 640, H / 480),
     * mmm-segment's rule for its training boxes */
    const char *minbox_from = "--cnn minbox";
    if (!cnn || !strstr(cnn, "minbox=")) {
        double f = 1.0;
        if (map->m.image_width_px > 0 && map->m.image_height_px > 0) {
            double fx = map->m.image_width_px / 640.0, fy = map->m.image_height_px / 480.0;
            f = fx < fy ? fx : fy;
        }
        minbox_from = f < 1.0 ? "scaled to the map images" : "default";
        if (f < 1.0) {
            o.min_box_px = (uint32_t)(o.min_box_px * f + 0.5);
            if (o.min_box_px < 1)
                o.min_box_px = 1;
            if (!quiet)
                fprintf(stderr, PROG ": class crops of at least %u px (the 100 px default scaled "
                        "to %dx%d map images; --cnn minbox=N sets it)\n", o.min_box_px,
                        map->m.image_width_px, map->m.image_height_px);
        }
    }
    /* mmm_ct_create("mmm-cnn") loads the net and computes the prototypes from the log */
    err[0] = '\0';
    mmm_status_t st = mmm_ct_create("mmm-cnn", map, map_path, map_log, &o, &ct, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: %s: %s\n", map_path, err[0] ? err : mmm_status_str(st));
        goto done;
    }
    P = ct->proto;
    PC = ct->proto_class;
    PI = ct->proto_image;
    np = ct->nproto;
    covered = ct->classes_with_proto;
    uint32_t dim = ct->extra.dim;
    rows = malloc(((size_t)np + 1) * sizeof *rows);
    if (!rows) {
        fprintf(stderr, PROG ": error: out of memory\n");
        goto done;
    }
    for (uint32_t p = 0; p < np; p++)
        rows[p] = P + (size_t)p * dim;
    const uint32_t nbg = ct->nbg_proto;
    bgrows = malloc(((size_t)nbg + 1) * sizeof *bgrows);
    if (!bgrows) {
        fprintf(stderr, PROG ": error: out of memory\n");
        goto done;
    }
    for (uint32_t b = 0; b < nbg; b++)
        bgrows[b] = ct->bg_proto + (size_t)b * dim;
    if (o.bg_protos > 0 && nbg < o.bg_protos && !quiet)
        fprintf(stderr, PROG ": %u of the %u background prototypes asked for (bgprotos=): "
                "only so many map images hold no class at least %u images from every class "
                "image\n", nbg, o.bg_protos, o.bg_away);
    /* swap the prototype fields in, write, swap back (the map owns its own arrays) */
    mmm_msg_map_t m = map->m;
    m.proto_dim = (int32_t)dim;
    m.nproto = (int32_t)np;
    m.proto_class = PC;
    m.proto = rows;
    m.nproto_image = PI ? (int32_t)np : 0;
    m.proto_image = PI;
    m.nbg_proto = (int32_t)nbg; /* the input map's (other descriptor, maybe) are replaced */
    m.bg_proto = nbg ? bgrows : NULL;
    /* int8 prototypes: mmm_map_write quantises the float rows (format 7) */
    m.proto_qdim = o.quant8 ? (int32_t)dim : 0;
    m.nproto_qscale = 0;
    m.proto_qscale = NULL;
    m.proto_q = m.bg_proto_q = NULL;
    m.format_version = MMM_MAP_FORMAT_VERSION;
    /* the descriptor the prototypes were made with: mmm-cnn describes live crops alike */
    const mmm_cv_cnn_params_t *np_ = mmm_cv_cnn_get_params(ct->net);
    char layer[MMM_CV_CNN_LAYER_CHARS];
    snprintf(layer, sizeof layer, "%s", np_->layer);
    m.cnn_layer = layer;
    m.cnn_input_px = (int32_t)np_->input_px;
    m.cnn_pool = (int32_t)np_->pool + (np_->roi_context ? MMM_MAP_CNN_POOL_CONTEXT : 0);
    m.cnn_grid = (int32_t)np_->grid;
    if (mmm_map_write(out_path, &m, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        goto done;
    }
    /* proto_bytes: the prototypes (floats, or int8 rows and a float scale each), their class
     * codes and (tagged) image indices as stored in the map file */
    const size_t row_bytes = o.quant8 ? (size_t)dim + 4 : (size_t)dim * 4;
    printf("{\"map\":\"%s\",\"out\":\"%s\",\"classes\":%d,\"covered\":%u,\"prototypes\":%u,"
           "\"tagged\":%s,\"protos_per_class\":%u,\"max_protos\":%u,\"dim\":%u,"
           "\"layer\":\"%s\",\"min_box_px\":%u,\"min_box_px_from\":\"%s\","
           "\"proto_bytes\":%zu,\"bg_protos\":%u,\"bg_away\":%u,\"nbg_proto\":%u,"
           "\"bg_proto_bytes\":%zu,\"map_bytes\":%zu,\"proto_type\":\"%s\",\"align\":%u}\n",
           map_path, out_path, map->m.nclasses, covered, np, PI ? "true" : "false",
           o.protos_per_class, o.max_protos, dim, o.net.layer, o.min_box_px, minbox_from,
           (size_t)np * row_bytes + (size_t)np * 4 + (PI ? (size_t)np * 4 : 0), o.bg_protos,
           o.bg_away, nbg, (size_t)nbg * row_bytes, mmm_map_file_bytes(&m), o.quant8 ? "int8" : "float",
           o.align_grid);
    rc = 0;
done:
    free(bgrows);
    free(rows);
    mmm_ct_destroy(ct);
    mmm_map_free(map);
    return rc;
}
