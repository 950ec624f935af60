/* mmm-cnnbench: frame retrieval with the tiny-YOLO CNN descriptor alone between two aligned
 * image folders (e.g. gardens_point day_left -> night_right): for each descriptor setting,
 * Top-1 / Top-5 share of query frames whose best (five best) reference frames lie within
 * +-tolerance frames, and ms per descriptor. Used to choose the layer (issue 8). */
#include <dirent.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_cnntool.h"
#include "mmm_cv_dnn.h"
#include "mmm_cv_img.h"

#define PROG "mmm-cnnbench"
#define MAX_FILES 100000

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* sorted .jpg/.png names of a folder */
static char **list_images(const char *dir, uint32_t *n)
{
    DIR *d = opendir(dir);
    *n = 0;
    if (!d)
        return NULL;
    char **v = malloc(MAX_FILES * sizeof *v);
    struct dirent *e;
    while (v && (e = readdir(d)) != NULL && *n < MAX_FILES) {
        size_t l = strlen(e->d_name);
        if (l > 4 && (!strcmp(e->d_name + l - 4, ".jpg") || !strcmp(e->d_name + l - 4, ".png")))
            v[(*n)++] = strdup(e->d_name);
    }
    closedir(d);
    if (v)
        qsort(v, *n, sizeof *v, cmp_str);
    return v;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: " PROG " --ref DIR --query DIR [options]\n"
               "  --ref DIR, --query DIR  aligned image folders (frame i = same place)\n"
               "  --desc LIST   settings layer:pool:grid, comma-separated\n"
               "                (leaky_9:max:2,leaky_11:max:1,leaky_11:max:2,leaky_13:max:1)\n"
               "  --input N     network input side, px (256)\n"
               "  --tolerance K frames (2)   --gray 0|1 (1: as the localizer)\n"
               "  --limit N     first N frames of each folder (all)\n"
               "  --model DIR   (models)\n"
               "  -h, --help   --version\n"
               "stdout: CSV layer,pool,grid,dim,top1,top5,ms_per_desc,desc_bytes\n");
}

int main(int argc, char **argv)
{
    const char *ref = NULL, *qry = NULL,
               *list = "leaky_9:max:2,leaky_11:max:1,leaky_11:max:2,leaky_13:max:1";
    mmm_ct_opts_t o = mmm_ct_opts_default();
    uint32_t input = 256, tol = 2, limit = 0;
    int gray = 1;
    enum { O_REF = 256, O_Q, O_D, O_IN, O_TOL, O_G, O_LIM, O_MOD, O_VER };
    static const struct option opts[] = {
        {"ref", required_argument, 0, O_REF},   {"query", required_argument, 0, O_Q},
        {"desc", required_argument, 0, O_D},    {"input", required_argument, 0, O_IN},
        {"tolerance", required_argument, 0, O_TOL}, {"gray", required_argument, 0, O_G},
        {"limit", required_argument, 0, O_LIM}, {"model", required_argument, 0, O_MOD},
        {"help", no_argument, 0, 'h'},          {"version", no_argument, 0, O_VER},
        {0, 0, 0, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case O_REF: ref = optarg; break;
        case O_Q: qry = optarg; break;
        case O_D: list = optarg; break;
        case O_IN: input = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_TOL: tol = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_G: gray = atoi(optarg) != 0; break;
        case O_LIM: limit = (uint32_t)strtoul(optarg, NULL, 10); break;
        case O_MOD: snprintf(o.model_dir, sizeof o.model_dir, "%s", optarg); break;
        case 'h': usage(stdout); return 0;
        case O_VER: printf(PROG " 0.1.0\n"); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (!ref || !qry || optind != argc || input < 32 || input % 32) {
        fprintf(stderr, PROG ": error: --ref and --query are required (--input multiple of 32)\n");
        usage(stderr);
        return 2;
    }
    uint32_t nr = 0, nq = 0;
    char **fr = list_images(ref, &nr), **fq = list_images(qry, &nq);
    uint32_t n = nr < nq ? nr : nq;
    if (limit && limit < n)
        n = limit;
    if (n == 0) {
        fprintf(stderr, PROG ": error: no images in %s or %s\n", ref, qry);
        return 1;
    }
    /* decode every frame once */
    mmm_img_u8_mut_t *img = calloc(2 * (size_t)n, sizeof *img);
    for (uint32_t s = 0; s < 2; s++)
        for (uint32_t i = 0; i < n; i++) {
            char p[4200];
            snprintf(p, sizeof p, "%s/%s", s ? qry : ref, s ? fq[i] : fr[i]);
            if (mmm_cv_imread(p, gray ? 1 : 3, &img[s * n + i]) != MMM_OK) {
                fprintf(stderr, PROG ": error: %s: cannot read\n", p);
                return 1;
            }
        }
    printf("layer,pool,grid,dim,top1,top5,ms_per_desc,desc_bytes\n");
    char buf[1024];
    snprintf(buf, sizeof buf, "%s", list);
    char *save = NULL;
    int rc = 0;
    for (char *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
        mmm_cv_cnn_params_t p = mmm_cv_cnn_params_default();
        char pool[16] = "max";
        unsigned g = 1;
        char *c1 = strchr(t, ':');
        if (c1) {
            *c1 = '\0';
            if (sscanf(c1 + 1, "%15[a-z]:%u", pool, &g) < 1) {
                fprintf(stderr, PROG ": error: bad setting '%s'\n", t);
                return 2;
            }
        }
        snprintf(p.layer, sizeof p.layer, "%s", t);
        p.input_px = input;
        p.pool = strcmp(pool, "sum") ? MMM_CV_CNN_POOL_MAX : MMM_CV_CNN_POOL_SUM;
        p.grid = g;
        char cp[600], wp[600];
        snprintf(cp, sizeof cp, "%s/yolov3-tiny.cfg", o.model_dir);
        snprintf(wp, sizeof wp, "%s/yolov3-tiny.weights", o.model_dir);
        mmm_cv_cnn_t *net = NULL;
        mmm_status_t st = mmm_cv_cnn_create(cp, wp, &p, &net);
        if (st != MMM_OK) {
            fprintf(stderr, PROG ": error: %s:%s:%u: %s\n", t, pool, g, mmm_status_str(st));
            rc = 1;
            continue;
        }
        uint32_t dim = mmm_cv_cnn_dim(net);
        float *D = malloc(2 * (size_t)n * dim * sizeof(float));
        double t0 = now_ms();
        for (uint32_t k = 0; k < 2 * n && st == MMM_OK; k++) {
            mmm_img_u8_t v = {img[k].width, img[k].height, img[k].stride, img[k].channels,
                              img[k].data};
            st = mmm_cv_cnn_describe(net, &v, NULL, D + (size_t)k * dim, dim);
        }
        double ms = (now_ms() - t0) / (2.0 * n);
        uint32_t t1 = 0, t5 = 0;
        float *sc = malloc(n * sizeof(float));
        for (uint32_t q = 0; q < n && st == MMM_OK; q++) {
            const float *qd = D + ((size_t)n + q) * dim;
            for (uint32_t r = 0; r < n; r++) {
                double s = 0;
                for (uint32_t j = 0; j < dim; j++)
                    s += (double)qd[j] * D[(size_t)r * dim + j];
                sc[r] = (float)s;
            }
            /* rank of the best reference within tolerance: count references scoring higher */
            for (uint32_t k = 0; k < 5; k++) {
                uint32_t best = UINT32_MAX;
                for (uint32_t r = 0; r < n; r++)
                    if (sc[r] > -1e30f && (best == UINT32_MAX || sc[r] > sc[best]))
                        best = r;
                if (best == UINT32_MAX)
                    break;
                uint32_t dq = best > q ? best - q : q - best;
                if (dq <= tol) {
                    if (k == 0)
                        t1++;
                    t5++;
                    break;
                }
                sc[best] = -1e31f;
            }
        }
        printf("%s,%s,%u,%u,%.1f,%.1f,%.1f,%zu\n", p.layer, pool, g, dim, 100.0 * t1 / n,
               100.0 * t5 / n, ms, (size_t)dim * 4);
        fflush(stdout);
        free(sc);
        free(D);
        mmm_cv_cnn_destroy(net);
        if (st != MMM_OK) {
            fprintf(stderr, PROG ": error: describe failed: %s\n", mmm_status_str(st));
            rc = 1;
        }
    }
    for (uint32_t k = 0; k < 2 * n; k++)
        free(img[k].data);
    free(img);
    for (uint32_t i = 0; i < nr; i++)
        free(fr[i]);
    for (uint32_t i = 0; i < nq; i++)
        free(fq[i]);
    free(fr);
    free(fq);
    return rc;
}
