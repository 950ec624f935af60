/* mmm-bench-vpc - per-query cost of the mmm-bow class-descriptor matching, exact
 * (match_index 0) against the multi-index hash (match_index 1), on maps built in memory
 * (prints figures; never pass/fail).
 *
 *   mmm-bench-vpc [--sizes 10000,30000,100000,300000] [--per-class 100] [--frames 10]
 *                 [--query-desc 1000] [--noisy 0.5] [--max-flip 40] [--dup 0.2]
 *                 [--classifier mmm-bow|index] [--seed 1] [-q] [-v]
 *
 * Map of each size N: N / per-class classes of per-class descriptors, class c held by map
 * image c alone. A class descriptor is uniform random, or (share --dup) a copy of a
 * descriptor of one of the 3 previous classes with 8..40 random bits flipped (an object seen
 * from neighbouring places: the ratio test's rivals). A live frame looks at a random class
 * c*: --query-desc descriptors, a share --noisy of them copies of descriptors of class c*
 * (half of them) or of c*-2, c*-1, c*+1, c*+2 (the other half) with 0..--max-flip random
 * bits flipped, the rest uniform random.
 * For each size: CPU ms per frame (mmm_vpc_score) of exact and indexed, alternating which
 * runs first frame by frame (one untimed warm-up frame each); the recall of the indexed mode
 * against exact: the share of query descriptors with the same decision (rejected, or
 * accepted for the same class), scored one descriptor per call, over all queries and over
 * the noisy / random ones apart; the share of frames whose best image is the same
 * (frame_best_same, the lowest image on ties) or is one of exact's best images
 * (frame_best_tied); the shares of descriptors each mode accepts; the two block sizes and
 * the peak RSS so far. Uses the public mmm_vpc.h only.
 * stderr: the load average at start, progress. stdout: CSV, one line per size. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "mmm_map.h"
#include "mmm_rng.h"
#include "mmm_vpc.h"

#define PROG "mmm-bench-vpc"
#define BENCH_MAX_SIZES 16

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static long rss_kb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss;
}

static void *xcalloc(size_t n, size_t sz)
{
    void *p = calloc(n ? n : 1, sz ? sz : 1);
    if (!p) {
        fprintf(stderr, PROG ": error: out of memory (%zu x %zu bytes)\n", n, sz);
        exit(1);
    }
    return p;
}

static void rand_desc(mmm_rng_t *r, uint8_t *out)
{
    for (int k = 0; k < 32; k += 8) {
        uint64_t v = mmm_rng_u64(r);
        memcpy(out + k, &v, 8);
    }
}

/* out = src with k distinct random bits flipped */
static void flip_bits(mmm_rng_t *r, const uint8_t *src, uint32_t k, uint8_t *out)
{
    uint8_t pos[256];
    for (int b = 0; b < 256; b++)
        pos[b] = (uint8_t)b;
    memmove(out, src, 32);
    for (uint32_t i = 0; i < k && i < 256; i++) {
        uint32_t j = i + mmm_rng_below(r, 256 - i);
        uint8_t t = pos[i];
        pos[i] = pos[j];
        pos[j] = t;
        out[pos[i] >> 3] ^= (uint8_t)(1u << (pos[i] & 7));
    }
}

/* A map held in memory, with the derived tables mmm_map_read would build. */
typedef struct bench_map {
    mmm_map_t map;
    uint8_t *desc;
    uint8_t **rows;
    int64_t *utime;
    double *s, *x, *y;
    int32_t *nent, *cls_nimg, *cls_ntraj, *inv, *cls_ndesc;
    int16_t *boxes;
    int16_t **box_rows;
    uint32_t *codes;
    uint8_t *packed;
} bench_map_t;

static void bench_map_free(bench_map_t *b)
{
    free(b->desc);
    free(b->rows);
    free(b->utime);
    free(b->s);
    free(b->x);
    free(b->y);
    free(b->nent);
    free(b->cls_nimg);
    free(b->cls_ntraj);
    free(b->inv);
    free(b->cls_ndesc);
    free(b->boxes);
    free(b->box_rows);
    free(b->codes);
    free(b->packed);
    free(b->map.entry_begin);
    free(b->map.entry_class);
    free(b->map.inv_begin);
    free(b->map.desc_begin);
    memset(b, 0, sizeof *b);
}

static int bench_map_make(bench_map_t *b, uint32_t nclasses, uint32_t per, double dup,
                          mmm_rng_t *r)
{
    memset(b, 0, sizeof *b);
    const uint32_t nd = nclasses * per, nc = nclasses;
    b->desc = xcalloc(nd, 32);
    b->rows = xcalloc(nd, sizeof *b->rows);
    b->utime = xcalloc(nc, sizeof *b->utime);
    b->s = xcalloc(nc, sizeof(double));
    b->x = xcalloc(nc, sizeof(double));
    b->y = xcalloc(nc, sizeof(double));
    b->nent = xcalloc(nc, 4);
    b->cls_nimg = xcalloc(nc, 4);
    b->cls_ntraj = xcalloc(nc, 4);
    b->inv = xcalloc(nc, 4);
    b->cls_ndesc = xcalloc(nc, 4);
    b->boxes = xcalloc(nc, 4 * sizeof(int16_t));
    b->box_rows = xcalloc(nc, sizeof *b->box_rows);
    b->codes = xcalloc(nc, 4);
    uint32_t bits = mmm_map_class_bits(nc);
    b->packed = xcalloc(mmm_map_packed_bytes(nc, bits), 1);
    mmm_map_t *map = &b->map;
    map->entry_begin = xcalloc(nc + 1, 4);
    map->entry_class = xcalloc(nc + 1, 4);
    map->inv_begin = xcalloc(nc + 1, 4);
    map->desc_begin = xcalloc(nc + 1, 4);
    for (uint32_t c = 0; c < nc; c++) {
        for (uint32_t k = 0; k < per; k++) {
            uint8_t *d = b->desc + ((size_t)c * per + k) * 32;
            if (c > 0 && mmm_rng_unit(r) < dup) {
                uint32_t back = 1 + mmm_rng_below(r, c < 3 ? c : 3);
                const size_t from = (size_t)(c - back) * per + mmm_rng_below(r, per);
                const uint8_t *src = b->desc + from * 32;
                flip_bits(r, src, 8 + mmm_rng_below(r, 33), d);
            } else {
                rand_desc(r, d);
            }
        }
        b->utime[c] = 1000000 + (int64_t)c * 100000;
        b->s[c] = b->x[c] = (double)c;
        b->nent[c] = b->cls_nimg[c] = 1;
        b->cls_ntraj[c] = 10;
        b->inv[c] = (int32_t)c;
        b->cls_ndesc[c] = (int32_t)per;
        int16_t *box = b->boxes + 4 * (size_t)c;
        box[0] = 20;
        box[1] = 20;
        box[2] = 200;
        box[3] = 150;
        b->box_rows[c] = box;
        b->codes[c] = c;
        map->entry_begin[c + 1] = c + 1;
        map->entry_class[c] = c;
        map->inv_begin[c + 1] = c + 1;
        map->desc_begin[c + 1] = (c + 1) * per;
    }
    for (uint32_t d = 0; d < nd; d++)
        b->rows[d] = b->desc + (size_t)d * 32;
    mmm_map_pack(b->codes, nc, bits, b->packed);
    mmm_msg_map_t *m = &map->m;
    m->format_version = MMM_MAP_FORMAT_VERSION;
    m->image_width_px = 640;
    m->image_height_px = 480;
    m->spacing_m = 1;
    m->route_length_m = nc - 1;
    m->nimages = (int32_t)nc;
    m->image_utime = b->utime;
    m->image_s_m = b->s;
    m->image_x_m = b->x;
    m->image_y_m = b->y;
    m->image_nentries = b->nent;
    m->nclasses = (int32_t)nc;
    m->class_bits = (int32_t)bits;
    m->nentries = (int32_t)nc;
    m->packed_bytes = (int32_t)mmm_map_packed_bytes(nc, bits);
    m->packed_classes = b->packed;
    m->entry_box_px = b->box_rows;
    m->class_nimages = b->cls_nimg;
    m->class_ntrajectories = b->cls_ntraj;
    m->ninv = (int32_t)nc;
    m->inv_images = b->inv;
    m->class_ndesc = b->cls_ndesc;
    m->ndesc = (int32_t)nd;
    m->desc = b->rows;
    char err[256];
    if (mmm_map_check(m, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: built map inconsistent: %s\n", err);
        return -1;
    }
    return 0;
}

/* an unsigned option value in [lo, hi] */
static int arg_u32(const char *s, uint32_t lo, uint32_t hi, uint32_t *out)
{
    char *end;
    unsigned long v = strtoul(s, &end, 10);
    if (end == s || *end || *s == '-' || v < lo || v > hi)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

/* a real option value in [lo, hi] */
static int arg_dbl(const char *s, double lo, double hi, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !(v >= lo && v <= hi))
        return 0;
    *out = v;
    return 1;
}

/* the best image (lowest index on ties), or -1 when every score is 0 */
static int32_t best_image(const float *sc, uint32_t n)
{
    int32_t b = -1;
    for (uint32_t i = 0; i < n; i++)
        if (sc[i] > 0 && (b < 0 || sc[i] > sc[b]))
            b = (int32_t)i;
    return b;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " [options]\n"
            "  --sizes LIST        total class descriptors per map (10000,30000,100000,300000)\n"
            "  --per-class D       descriptors per class (100)\n"
            "  --frames F          timed frames per size and mode (10)\n"
            "  --query-desc Q      descriptors per frame (1000)\n"
            "  --noisy P           share of a frame's descriptors that copy map ones (0.5)\n"
            "  --max-flip K        those copies have 0..K bits flipped (40)\n"
            "  --dup P             share of class descriptors copying a neighbour class's (0.2)\n"
            "  --classifier NAME   mmm-bow or index (mmm-bow)\n"
            "  --seed S            (1)\n"
            "  -q, --quiet         no progress\n"
            "  -v, --verbose       also the frames whose best image differs, with scores\n"
            "  -h, --help   --version\n"
            "stdout: CSV, one line per size\n");
}

int main(int argc, char **argv)
{
    enum { O_SIZES = 256, O_PER, O_FRAMES, O_QD, O_NOISY, O_FLIP, O_DUP, O_CLS, O_SEED, O_VER };
    static const struct option opts[] = {
        {"sizes", required_argument, 0, O_SIZES},   {"per-class", required_argument, 0, O_PER},
        {"frames", required_argument, 0, O_FRAMES}, {"query-desc", required_argument, 0, O_QD},
        {"noisy", required_argument, 0, O_NOISY},   {"max-flip", required_argument, 0, O_FLIP},
        {"dup", required_argument, 0, O_DUP},       {"classifier", required_argument, 0, O_CLS},
        {"seed", required_argument, 0, O_SEED},     {"quiet", no_argument, 0, 'q'},
        {"verbose", no_argument, 0, 'v'},           {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, O_VER},
        {0, 0, 0, 0}};
    uint32_t sizes[BENCH_MAX_SIZES] = {10000, 30000, 100000, 300000}, nsizes = 4;
    uint32_t per = 100, frames = 10, qdesc = 1000, max_flip = 40;
    double noisy = 0.5, dup = 0.2;
    uint64_t seed = 1;
    const char *cls_name = "mmm-bow";
    int quiet = 0, verbose = 0, c, ok;
    char *end;
    while ((c = getopt_long(argc, argv, "qvh", opts, NULL)) != -1) {
        ok = 1;
        switch (c) {
        case O_SIZES: {
            nsizes = 0;
            const char *p = optarg;
            while (*p && nsizes < BENCH_MAX_SIZES) {
                unsigned long v = strtoul(p, &end, 10);
                if (end == p || v == 0 || v > 50000000ul || (*end && *end != ',')) {
                    fprintf(stderr, PROG ": error: bad --sizes '%s'\n", optarg);
                    usage(stderr);
                    return 2;
                }
                sizes[nsizes++] = (uint32_t)v;
                p = *end ? end + 1 : end;
            }
            break;
        }
        case O_PER: ok = arg_u32(optarg, 1, 1000000, &per); break;
        case O_FRAMES: ok = arg_u32(optarg, 1, 1000000, &frames); break;
        case O_QD: ok = arg_u32(optarg, 1, 100000, &qdesc); break;
        case O_FLIP: ok = arg_u32(optarg, 0, 256, &max_flip); break;
        case O_NOISY: ok = arg_dbl(optarg, 0, 1, &noisy); break;
        case O_DUP: ok = arg_dbl(optarg, 0, 1, &dup); break;
        case O_CLS: cls_name = optarg; break;
        case O_SEED:
            seed = strtoull(optarg, &end, 10);
            ok = end != optarg && !*end;
            break;
        case 'q': quiet = 1; break;
        case 'v': verbose = 1; break;
        case 'h': usage(stdout); return 0;
        case O_VER: printf(PROG " 1\n"); return 0;
        default: usage(stderr); return 2;
        }
        if (!ok) {
            fprintf(stderr, PROG ": error: bad value '%s'\n", optarg);
            usage(stderr);
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": error: unexpected argument '%s'\n", argv[optind]);
        usage(stderr);
        return 2;
    }
    const mmm_vpc_ops_t *ops = mmm_vpc_find(cls_name);
    if (!ops || (strcmp(cls_name, "mmm-bow") != 0 && strcmp(cls_name, "index") != 0)) {
        fprintf(stderr, PROG ": error: --classifier must be mmm-bow or index\n");
        return 2;
    }
    {
        char la[128] = "unknown";
        FILE *f = fopen("/proc/loadavg", "r");
        if (f) {
            if (!fgets(la, sizeof la, f))
                strcpy(la, "unknown");
            fclose(f);
            la[strcspn(la, "\n")] = 0;
        }
        fprintf(stderr, PROG ": load average at start (/proc/loadavg: 1, 5, 15 min, ...): %s\n",
                la);
    }
    printf("ndesc,nclasses,exact_ms,indexed_ms,speedup,recall,recall_noisy,recall_random,"
           "frame_best_same,frame_best_tied,exact_accept,indexed_accept,mem_exact_bytes,mem_indexed_bytes,"
           "peak_rss_kb,indexed_cand_per_query\n");
    fflush(stdout);
    mmm_rng_t r;
    mmm_rng_seed(&r, seed);
    for (uint32_t si = 0; si < nsizes; si++) {
        const uint32_t nc = sizes[si] / per > 0 ? sizes[si] / per : 1, nd = nc * per;
        bench_map_t bm;
        if (bench_map_make(&bm, nc, per, dup, &r) != 0)
            return 1;
        mmm_vpc_config_t cfg[2];
        cfg[0] = mmm_vpc_config_default();
        cfg[0].match_index = 0; /* the exact scan */
        cfg[0].max_query_desc = qdesc;
        cfg[1] = cfg[0];
        cfg[1].match_index = 1;
        mmm_vpc_t v[2];
        void *mem[2];
        size_t need[2];
        for (int k = 0; k < 2; k++) {
            need[k] = mmm_vpc_mem_size(ops, &bm.map, &cfg[k]);
            if (need[k] == 0) {
                fprintf(stderr, PROG ": error: the classifier cannot serve the map\n");
                return 1;
            }
            mem[k] = aligned_alloc(64, (need[k] + 63) / 64 * 64);
            if (!mem[k]) {
                fprintf(stderr, PROG ": error: out of memory (%zu bytes)\n", need[k]);
                return 1;
            }
            mmm_status_t st = mmm_vpc_init(&v[k], ops, &bm.map, &cfg[k], mem[k], need[k]);
            if (st != MMM_OK) {
                fprintf(stderr, PROG ": error: init: %s\n", mmm_status_str(st));
                return 1;
            }
        }
        /* frames + 1 warm-up; each descriptor tagged noisy (1) or random (0) */
        const uint32_t nf = frames + 1;
        uint8_t *q = xcalloc((size_t)nf * qdesc, 32);
        uint8_t *is_noisy = xcalloc((size_t)nf * qdesc, 1);
        for (uint32_t f = 0; f < nf; f++) {
            const uint32_t cstar = mmm_rng_below(&r, nc);
            for (uint32_t i = 0; i < qdesc; i++) {
                uint8_t *d = q + ((size_t)f * qdesc + i) * 32;
                if (mmm_rng_unit(&r) < noisy) {
                    static const int off[4] = {-2, -1, 1, 2};
                    int64_t cc = (int64_t)cstar;
                    if (mmm_rng_unit(&r) >= 0.5)
                        cc += off[mmm_rng_below(&r, 4)];
                    cc = cc < 0 ? 0 : cc >= (int64_t)nc ? (int64_t)nc - 1 : cc;
                    const uint8_t *src = bm.desc + ((size_t)cc * per + mmm_rng_below(&r, per)) * 32;
                    flip_bits(&r, src, mmm_rng_below(&r, max_flip + 1), d);
                    is_noisy[(size_t)f * qdesc + i] = 1;
                } else {
                    rand_desc(&r, d);
                }
            }
        }
        float *sc[2] = {xcalloc(nc, sizeof(float)), xcalloc(nc, sizeof(float))};
        double t[2] = {0, 0};
        uint32_t frame_same = 0, frame_tied = 0;
        for (uint32_t f = 0; f < nf; f++) {
            mmm_vpc_query_t qq = {{0, 0, 0, 1, NULL}, q + (size_t)f * qdesc * 32, qdesc, NULL};
            int32_t best[2];
            for (int o = 0; o < 2; o++) {
                const int k = (int)(f & 1) ^ o; /* alternate which mode runs first */
                double t0 = cpu_s();
                if (mmm_vpc_score(&v[k], &qq, sc[k]) != MMM_OK) {
                    fprintf(stderr, PROG ": error: score\n");
                    return 1;
                }
                if (f > 0)
                    t[k] += cpu_s() - t0;
                best[k] = best_image(sc[k], nc);
            }
            if (f > 0) {
                frame_same += best[0] == best[1];
                frame_tied += best[0] == best[1] ||
                              (best[0] >= 0 && best[1] >= 0 && sc[0][best[1]] == sc[0][best[0]]);
            }
            if (f > 0 && best[0] != best[1] && verbose)
                fprintf(stderr,
                        PROG ": %u descriptors, frame %u: best image exact %d (score %.4f, "
                        "indexed %.4f), indexed %d (score %.4f, exact %.4f)\n",
                        nd, f, best[0], best[0] >= 0 ? sc[0][best[0]] : 0.0,
                        best[0] >= 0 ? sc[1][best[0]] : 0.0, best[1],
                        best[1] >= 0 ? sc[1][best[1]] : 0.0, best[1] >= 0 ? sc[0][best[1]] : 0.0);
        }
        /* the index's candidates a query descriptor over the timed frames (before the recall
         * calls below add theirs) */
        uint64_t iq = 0, icand = 0;
        mmm_vpc_index_counts(&v[1], &iq, &icand);
        const double cand_per_q = iq ? (double)icand / (double)iq : 0.0;
        /* recall: one descriptor per call, so the best image (= the class) is its decision */
        uint64_t same[2] = {0, 0}, count[2] = {0, 0}, acc[2] = {0, 0};
        for (uint32_t f = 1; f < nf; f++) {
            for (uint32_t i = 0; i < qdesc; i++) {
                const size_t qi = (size_t)f * qdesc + i;
                mmm_vpc_query_t qq = {{0, 0, 0, 1, NULL}, q + qi * 32, 1, NULL};
                int32_t dec[2];
                for (int k = 0; k < 2; k++) {
                    if (mmm_vpc_score(&v[k], &qq, sc[k]) != MMM_OK)
                        return 1;
                    dec[k] = best_image(sc[k], nc);
                    acc[k] += dec[k] >= 0;
                }
                same[is_noisy[qi]] += dec[0] == dec[1];
                count[is_noisy[qi]]++;
            }
            if (!quiet)
                fprintf(stderr, "\r" PROG ": %u descriptors: recall frame %u/%u", nd, f, frames);
        }
        if (!quiet)
            fprintf(stderr, "\n");
        const double nq = (double)frames * qdesc;
        const double rn = count[1] ? (double)same[1] / (double)count[1] : 1.0;
        const double rr = count[0] ? (double)same[0] / (double)count[0] : 1.0;
        printf("%u,%u,%.3f,%.3f,%.1f,%.4f,%.4f,%.4f,%.3f,%.3f,%.4f,%.4f,%zu,%zu,%ld,%.1f\n", nd, nc,
               1e3 * t[0] / frames, 1e3 * t[1] / frames, t[1] > 0 ? t[0] / t[1] : 0.0,
               (double)(same[0] + same[1]) / nq, rn, rr, (double)frame_same / frames,
               (double)frame_tied / frames, (double)acc[0] / nq, (double)acc[1] / nq, need[0], need[1], rss_kb(), cand_per_q);
        fflush(stdout);
        for (int k = 0; k < 2; k++) {
            mmm_vpc_fini(&v[k]);
            free(mem[k]);
            free(sc[k]);
        }
        free(q);
        free(is_noisy);
        bench_map_free(&bm);
    }
    return 0;
}
