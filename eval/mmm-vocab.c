/* mmm-vocab: build the full-map BOW baseline's vocabulary + image database (mmm_vocab.h) from
 * the map run's camera log, stored beside the map in its own checksummed file. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_loctool.h"
#include "mmm_map.h"
#include "mmm_vocab.h"

#define PROG "mmm-vocab"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " --map MAP --map-log LOG -o VOCAB [options]\n"
            "Builds the BOW baseline (binary ORB vocabulary tree, TF-IDF, inverted file over\n"
            "all map images) from the map run's CAMERA frames.\n"
            "  --map FILE             segment map (mmm-segment)\n"
            "  --map-log FILE         LCM log of the map run (CAMERA frames)\n"
            "  -o, --output FILE      vocabulary file to write (atomic)\n"
            "  --k N                  branching factor (10)\n"
            "  --levels N             tree depth (0 = auto: deepest tree <= 6 with >= 2\n"
            "                         training descriptors per word)\n"
            "  --iters N              k-majority iterations per node (10)\n"
            "  --orb-features N       ORB features per map image (1000)\n"
            "  --fast-threshold N     FAST threshold (20)\n"
            "  --equalize 0|1         histogram-equalise frames before ORB (0)\n"
            "  --config FILE          localizer config (mmm-localize --config): its ORB keys\n"
            "                         (orb_max_features, orb_fast_threshold, equalize) are used\n"
            "  The ORB front end (normalisation, dense grid) is the one the map records\n"
            "  (set when mmm-segment made it), as in mmm-localize and mmm-eval.\n"
            "  --camera-channel NAME  (CAMERA)\n"
            "  --seed N               training seed (1)\n"
            "  -q, --quiet            no progress   -v, --verbose  more detail\n"
            "  -h, --help             --version\n"
            "stdout: one JSON line {images, descriptors, nodes, words, postings, bytes}.\n");
}

static void logq(void *user, int level, const char *msg)
{
    int quiet = *(int *)user;
    if (quiet && level > MMM_LOG_WARN)
        return;
    fprintf(stderr, PROG ": %s%s\n", level == MMM_LOG_ERROR ? "error: " :
            level == MMM_LOG_WARN ? "warning: " : "", msg);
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

int main(int argc, char **argv)
{
    const char *map_path = NULL, *log_path = NULL, *out_path = NULL;
    mmm_lt_vocab_opts_t o = mmm_lt_vocab_opts_default();
    int quiet = 0;
    uint32_t seed = 1;
    enum { O_MAP = 256, O_LOG, O_K, O_L, O_IT, O_ORB, O_CAM, O_SEED, O_VER, O_FAST, O_EQ,
           O_CFG };
    const char *cfg_path = NULL;
    int have_orb = 0, have_fast = 0, have_eq = 0;
    uint32_t fast = 0;
    static const struct option opts[] = {
        {"map", required_argument, 0, O_MAP},       {"map-log", required_argument, 0, O_LOG},
        {"output", required_argument, 0, 'o'},      {"k", required_argument, 0, O_K},
        {"levels", required_argument, 0, O_L},      {"iters", required_argument, 0, O_IT},
        {"orb-features", required_argument, 0, O_ORB},
        {"fast-threshold", required_argument, 0, O_FAST},
        {"equalize", required_argument, 0, O_EQ},
        {"config", required_argument, 0, O_CFG},
        {"camera-channel", required_argument, 0, O_CAM},
        {"seed", required_argument, 0, O_SEED},     {"quiet", no_argument, 0, 'q'},
        {"verbose", no_argument, 0, 'v'},           {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, O_VER},         {0, 0, 0, 0}};
    int c;
    opterr = 0; /* our own message: the option and what is wrong */
    while ((c = getopt_long(argc, argv, "o:qvh", opts, NULL)) != -1) {
        int ok = 1;
        switch (c) {
        case O_MAP: map_path = optarg; break;
        case O_LOG: log_path = optarg; break;
        case 'o': out_path = optarg; break;
        case O_K: ok = parse_u32(optarg, &o.k); break;
        case O_L: ok = parse_u32(optarg, &o.levels); break;
        case O_IT: ok = parse_u32(optarg, &o.iters); break;
        case O_ORB: ok = parse_u32(optarg, &o.orb_max_features) && o.orb_max_features > 0;
                    have_orb = 1; break;
        case O_FAST: ok = parse_u32(optarg, &fast) && fast > 0 && fast < 256;
                     o.orb_fast_threshold = (int)fast; have_fast = 1; break;
        case O_EQ: ok = (!strcmp(optarg, "0") || !strcmp(optarg, "1"));
                   o.equalize = optarg[0] == '1'; have_eq = 1; break;
        case O_CFG: cfg_path = optarg; break;
        case O_CAM: o.cam_ch = optarg; break;
        case O_SEED: ok = parse_u32(optarg, &seed); o.seed = seed; break;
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
    if (!map_path || !log_path || !out_path || optind != argc || o.k < 2 || o.k > 32 ||
        o.levels > 8 || o.iters == 0) {
        fprintf(stderr, PROG ": error: --map, --map-log and -o are required (k 2..32, levels 1..8)\n");
        usage(stderr);
        return 2;
    }
    o.log = logq;
    o.log_user = &quiet;
    char err[1024];
    if (cfg_path) { /* the localizer's ORB settings; flags override them */
        mmm_localizer_config_t lc = mmm_localizer_config_default();
        if (mmm_lt_config_file(cfg_path, &lc, err, sizeof err) != MMM_OK) {
            fprintf(stderr, PROG ": error: %s\n", err);
            return 1;
        }
        if (!have_orb)
            o.orb_max_features = lc.orb_max_features;
        if (!have_fast)
            o.orb_fast_threshold = lc.orb_fast_threshold;
        if (!have_eq)
            o.equalize = lc.equalize;
    }
    mmm_map_t *map = NULL;
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    mmm_vocab_t *v = NULL;
    uint32_t found = 0;
    mmm_status_t st = mmm_lt_build_vocab(map, log_path, &o, &v, &found, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", st == MMM_E_NOMEM ? "out of memory" :
                st == MMM_E_BACKEND ? "OpenCV failure" : err);
        mmm_map_free(map);
        return 1;
    }
    st = mmm_vocab_write(out_path, v, err, sizeof err);
    if (st != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        mmm_vocab_free(v);
        mmm_map_free(map);
        return 1;
    }
    if (found < (uint32_t)map->m.nimages)
        fprintf(stderr, PROG ": warning: %u of %d map images have no frame in %s (empty rows)\n",
                found, map->m.nimages, log_path);
    printf("{\"images\":%u,\"map_images\":%d,\"nodes\":%u,\"words\":%u,\"postings\":%u,"
           "\"bytes\":%zu}\n", found, map->m.nimages, v->nnodes, v->nwords, v->npost,
           mmm_vocab_file_bytes(v));
    mmm_vocab_free(v);
    mmm_map_free(map);
    return 0;
}
