/* mmm-cnnstat: why MMM-CNN's class recognition changes between query traversals (issue 14,
 * session 13). On every K-th query frame it describes the live crops as mmm-cnn does (the
 * map's prototype descriptor, crops=G), and ranks the classes by class similarity (max over
 * crops and the class's prototypes of the cosine) under several descriptor transforms:
 *   raw      the L2-normalised descriptors as they are (mmm-cnn without center)
 *   run      mmm-cnn center=W: prototypes minus the map's prototype mean, live crops minus a
 *            running mean of the live crops (started at the map's mean), re-normalised
 *   trav     the same with the mean of every sampled frame of the query (an ideal, uses the
 *            whole query: diagnostic only)
 *   frame    each frame's crops minus that frame's crop mean; each prototype minus the crop
 *            mean of its own map image (per-frame centring)
 *   ssr      signed square root of every component, re-normalised, then as run
 *   ssrfr    signed square root, then as frame
 * and reports, per transform, class top-1 / top-5 (the best true class against every other
 * class; true = a class with an entry within --overlap-m of the frame's true position), the
 * mean best true and best false similarity; plus the full-image descriptor's place top-1 /
 * top-5 against the map images (within --overlap-m), and descriptor statistics (the share of
 * a crop descriptor's energy in the traversal's mean, the cosine of the traversal's crop mean
 * with the map's prototype mean). Uses the query ground truth only to score.
 * stdout: key value lines. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lcm/eventlog.h>

#include "mmm_camview.h"
#include "mmm_cnntool.h"
#include "mmm_loctool.h"
#include "mmm_map.h"

#define PROG "mmm-cnnstat"
#define NV 10

static const char *const k_vname[NV] = {"raw", "run", "trav", "frame", "ssr", "ssrfr",
                                        "al_raw", "al_run", "wh_raw", "wh_run"};

static void logq(void *user, int level, const char *msg)
{
    (void)user;
    if (level <= MMM_LOG_WARN)
        fprintf(stderr, PROG ": %s\n", msg);
}

static void ssr(float *v, uint32_t n)
{
    for (uint32_t k = 0; k < n; k++)
        v[k] = v[k] >= 0 ? sqrtf(v[k]) : -sqrtf(-v[k]);
    mmm_ct_normalise(v, n);
}

static float dot(const float *a, const float *b, uint32_t n)
{
    float s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    uint32_t k = 0;
    for (; k + 4 <= n; k += 4) {
        s0 += a[k] * b[k];
        s1 += a[k + 1] * b[k + 1];
        s2 += a[k + 2] * b[k + 2];
        s3 += a[k + 3] * b[k + 3];
    }
    for (; k < n; k++)
        s0 += a[k] * b[k];
    return (s0 + s1) + (s2 + s3);
}

/* crop means of the map images that hold a prototype */
typedef struct imgmean {
    mmm_cv_cnn_t *net;
    uint32_t dim, ncrop;
    const int32_t *crops;
    const uint8_t *want; /* nimages */
    float *mean;         /* nimages * dim (rows of wanted images) */
    float *tmp;          /* ncrop * dim */
    float *mean_s;       /* nimages * dim: mean of the signed-square-rooted crops */
    uint32_t np;
    const int32_t *pimg; /* np prototype images */
    const uint32_t *pcrop; /* np: the live crop that best covers the prototype's region */
    float *pal, *pwh;    /* np * dim: aligned (that crop's) and whole-image descriptors */
} imgmean_t;

static mmm_status_t imgmean_fn(void *user, uint32_t image, const mmm_img_u8_t *gray)
{
    imgmean_t *u = user;
    if (!u->want[image])
        return MMM_OK;
    mmm_status_t st =
        mmm_cv_cnn_describe_regions(u->net, gray, u->crops, u->ncrop, u->tmp, u->dim);
    if (st != MMM_OK)
        return st;
    for (uint32_t p = 0; p < u->np; p++)
        if (u->pimg[p] == (int32_t)image) {
            memcpy(u->pal + (size_t)p * u->dim, u->tmp + (size_t)u->pcrop[p] * u->dim,
                   (size_t)u->dim * sizeof(float));
            memcpy(u->pwh + (size_t)p * u->dim, u->tmp, (size_t)u->dim * sizeof(float));
        }
    float *m = u->mean + (size_t)image * u->dim;
    for (uint32_t j = 0; j < u->dim; j++) {
        double s = 0;
        for (uint32_t k = 0; k < u->ncrop; k++)
            s += u->tmp[(size_t)k * u->dim + j];
        m[j] = (float)(s / u->ncrop);
    }
    for (uint32_t k = 0; k < u->ncrop; k++)
        ssr(u->tmp + (size_t)k * u->dim, u->dim);
    float *ms = u->mean_s + (size_t)image * u->dim;
    for (uint32_t j = 0; j < u->dim; j++) {
        double s = 0;
        for (uint32_t k = 0; k < u->ncrop; k++)
            s += u->tmp[(size_t)k * u->dim + j];
        ms[j] = (float)(s / u->ncrop);
    }
    return MMM_OK;
}

typedef struct frame_rec {
    float *q;       /* ncrop * dim raw crop descriptors */
    double s_gt;
} frame_rec_t;

int main(int argc, char **argv)
{
    const char *map_path = NULL, *map_log = NULL, *qlog = NULL, *cnn_map = NULL,
               *cnn_opts = "crops=5";
    uint32_t every = 4, center_w = 100;
    double overlap = 10;
    static const struct option opts[] = {{"map", required_argument, 0, 'm'},
                                         {"map-log", required_argument, 0, 'l'},
                                         {"query-log", required_argument, 0, 'Q'},
                                         {"cnn-map", required_argument, 0, 'C'},
                                         {"cnn", required_argument, 0, 'o'},
                                         {"every", required_argument, 0, 'e'},
                                         {"center", required_argument, 0, 'w'},
                                         {"overlap-m", required_argument, 0, 'r'},
                                         {"help", no_argument, 0, 'h'},
                                         {0, 0, 0, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'm': map_path = optarg; break;
        case 'l': map_log = optarg; break;
        case 'Q': qlog = optarg; break;
        case 'C': cnn_map = optarg; break;
        case 'o': cnn_opts = optarg; break;
        case 'e':
        case 'w':
        case 'r': {
            char *end = NULL;
            double v = strtod(optarg, &end);
            const char *name = c == 'e' ? "--every" : c == 'w' ? "--center" : "--overlap-m";
            if (!end || end == optarg || *end || !(v > 0) || v > 1e9 ||
                (c != 'r' && v != floor(v))) {
                fprintf(stderr, PROG ": error: %s '%s': %s\n", name, optarg,
                        c == 'r' ? "a distance > 0 in m" : "a whole number > 0");
                return 2;
            }
            if (c == 'e')
                every = (uint32_t)v;
            else if (c == 'w')
                center_w = (uint32_t)v;
            else
                overlap = v;
            break;
        }
        case 'h':
            printf("usage: " PROG " --map MAP --map-log LOG --query-log LOG [options]\n"
                   "Why MMM-CNN's class recognition changes between query traversals: on every\n"
                   "K-th query frame, the live crops as mmm-cnn describes them against the map's\n"
                   "class prototypes, under several descriptor transforms (raw, centred as\n"
                   "center=W, centred on the whole query, per frame, signed square root, aligned\n"
                   "and whole-image regions); class top-1 / top-5 per transform, the full-image\n"
                   "descriptor's place top-1 / top-5, descriptor statistics. The query's ground\n"
                   "truth (POSE_GT) is used only to score. Offline diagnostic.\n"
                   "  --map MAP           map with class prototypes (mmm-cnnproto)\n"
                   "  --map-log LOG       LCM log of the map run (CAMERA frames)\n"
                   "  --query-log LOG     LCM log of the query run (CAMERA, POSE_GT)\n"
                   "  --cnn-map MAP_CNN   full-map CNN map (for the full-image place figures)\n"
                   "  --cnn OPTS          mmm-cnn options (crops=5; model=DIR ...)\n"
                   "  --every K           every K-th query frame (4)\n"
                   "  --center W          window of the running centring, frames (100)\n"
                   "  --overlap-m M       a class is true within M m of the frame (10)\n"
                   "  -h, --help\n"
                   "stdout: key value lines\n");
            return 0;
        default: return 2;
        }
    }
    if (!map_path || !map_log || !qlog) {
        fprintf(stderr, PROG ": error: --map, --map-log and --query-log are required (--help)\n");
        return 2;
    }
    char err[1024];
    mmm_map_t *map = NULL, *cmap = NULL;
    if (mmm_map_read(map_path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    mmm_ct_opts_t co = mmm_ct_opts_default();
    co.log = logq;
    if (mmm_ct_opts_parse(cnn_opts, &co, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 2;
    }
    mmm_ct_t *ct = NULL, *ctc = NULL;
    if (mmm_ct_create("mmm-cnn", map, map_path, map_log, &co, &ct, err, sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    const mmm_vpc_cnn_extra_t *ex = mmm_ct_extra(ct);
    const uint32_t dim = ex->dim, np = (uint32_t)map->m.nproto,
                   nc = (uint32_t)map->m.nclasses, ni = (uint32_t)map->m.nimages;
    if (ex->proto || map->m.nproto_image != map->m.nproto) {
        fprintf(stderr, PROG ": error: needs a map with tagged prototypes (protos=0)\n");
        return 1;
    }
    /* full-image descriptors of the map images (the cnn baseline), when asked */
    const float *idesc = NULL;
    if (cnn_map) {
        mmm_ct_opts_t cc = mmm_ct_opts_default();
        cc.log = logq;
        snprintf(cc.model_dir, sizeof cc.model_dir, "%s", co.model_dir);
        if (mmm_map_read(cnn_map, &cmap, err, sizeof err) != MMM_OK ||
            mmm_ct_create("cnn", cmap, cnn_map, map_log, &cc, &ctc, err, sizeof err) != MMM_OK) {
            fprintf(stderr, PROG ": error: %s\n", err);
            return 1;
        }
        idesc = mmm_ct_extra(ctc)->image_desc;
    }
    int32_t crops[4 * MMM_VPC_CNN_MAX_CROPS];
    /* crops of the map frames (all map images have the same size as the first query) */
    float *P = malloc((size_t)np * dim * sizeof(float));
    for (uint32_t p = 0; p < np; p++)
        memcpy(P + (size_t)p * dim, map->m.proto[p], (size_t)dim * sizeof(float));
    /* ---- query frames ---- */
    mmm_lt_poses_t pose = {0}, gt = {0};
    size_t ncam = 0;
    if (mmm_lt_read_poses(qlog, "CAMERA", "POSE", "POSE_GT", &pose, &gt, &ncam, err,
                          sizeof err) != MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    size_t nfmax = ncam / every + 2, nf = 0;
    frame_rec_t *fr = calloc(nfmax, sizeof *fr);
    lcm_eventlog_t *log = lcm_eventlog_create(qlog, "r");
    lcm_eventlog_event_t *ev;
    uint8_t *gbuf = NULL;
    size_t gcap = 0, fi = 0;
    uint32_t ncrop = 0, fw = 0, fh = 0;
    while (log && (ev = lcm_eventlog_read_next_event(log)) != NULL) {
        mmm_camview_t cam;
        if (strcmp(ev->channel, "CAMERA") != 0 ||
            mmm_camview_parse(ev->data, ev->datalen, &cam) != MMM_OK) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        if (fi++ % every != 0 || nf == nfmax) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        mmm_img_u8_t img;
        if (mmm_lt_gray(&cam, &gbuf, &gcap, &img) != MMM_OK) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        fw = img.width;
        fh = img.height;
        ncrop = mmm_vpc_cnn_crops(img.width, img.height, ex->crop_grid, crops);
        const mmm_lt_pose_t *g = mmm_lt_pose_at(gt.n ? &gt : &pose, cam.utime);
        fr[nf].s_gt = g->s_m;
        fr[nf].q = malloc((size_t)ncrop * dim * sizeof(float));
        mmm_status_t st = ex->one_pass
                              ? mmm_cv_cnn_describe_regions(ex->net, &img, crops, ncrop,
                                                            fr[nf].q, dim)
                              : MMM_OK;
        for (uint32_t k = 0; !ex->one_pass && k < ncrop && st == MMM_OK; k++)
            st = mmm_cv_cnn_describe(ex->net, &img, crops + 4 * k, fr[nf].q + (size_t)k * dim,
                                     dim);
        lcm_eventlog_free_event(ev);
        if (st != MMM_OK) {
            fprintf(stderr, PROG ": error: describe: %s\n", mmm_status_str(st));
            return 1;
        }
        nf++;
    }
    if (log)
        lcm_eventlog_destroy(log);
    fprintf(stderr, PROG ": %zu query frames described (every %u of %zu), %u crops\n", nf, every,
            fi, ncrop);
    /* ---- per-map-image crop means of the prototypes' images ---- */
    uint8_t *want = calloc(ni, 1);
    for (uint32_t p = 0; p < np; p++)
        want[map->m.proto_image[p]] = 1;
    (void)mmm_vpc_cnn_crops(fw, fh, ex->crop_grid, crops);
    /* each prototype's box (the j-th box >= 100 px of its class in its image for its j-th
     * prototype there), grown 4x about its centre, and the live crop of the best IoU */
    uint32_t *pcrop = calloc(np, sizeof *pcrop);
    for (uint32_t p = 0; p < np; p++) {
        const int32_t im = map->m.proto_image[p], cl = map->m.proto_class[p];
        uint32_t j = 0;
        for (uint32_t q = 0; q < p; q++)
            j += map->m.proto_image[q] == im && map->m.proto_class[q] == cl;
        const int16_t *b = NULL;
        for (uint32_t e = map->entry_begin[im]; e < map->entry_begin[im + 1]; e++) {
            const int16_t *eb = map->m.entry_box_px[e];
            if ((int32_t)map->entry_class[e] != cl || eb[2] < 100 || eb[3] < 100)
                continue;
            if (j-- == 0) {
                b = eb;
                break;
            }
        }
        if (!b)
            continue;
        double cx = b[0] + 0.5 * b[2], cy = b[1] + 0.5 * b[3], hw = 2.0 * b[2], hh = 2.0 * b[3];
        double x0 = fmax(0, cx - hw), y0 = fmax(0, cy - hh), x1 = fmin(fw, cx + hw),
               y1 = fmin(fh, cy + hh), best = -1;
        for (uint32_t k = 0; k < ncrop; k++) {
            const int32_t *r = crops + 4 * k;
            double ix = fmin(x1, r[0] + r[2]) - fmax(x0, r[0]),
                   iy = fmin(y1, r[1] + r[3]) - fmax(y0, r[1]);
            double in = ix > 0 && iy > 0 ? ix * iy : 0;
            double iou = in / ((x1 - x0) * (y1 - y0) + (double)r[2] * r[3] - in);
            if (iou > best) {
                best = iou;
                pcrop[p] = k;
            }
        }
    }
    imgmean_t um = {ex->net, dim, ncrop, crops, want, calloc((size_t)ni * dim, sizeof(float)),
                    malloc((size_t)ncrop * dim * sizeof(float)),
                    calloc((size_t)ni * dim, sizeof(float)), np, map->m.proto_image, pcrop,
                    calloc((size_t)np * dim, sizeof(float)), calloc((size_t)np * dim, sizeof(float))};
    uint32_t found = 0;
    if (mmm_ct_for_map_frames(map, map_log, &co, imgmean_fn, &um, &found, err, sizeof err) !=
        MMM_OK) {
        fprintf(stderr, PROG ": error: %s\n", err);
        return 1;
    }
    /* ---- means ---- */
    double *mu_map = calloc(dim, sizeof(double)), *mu_trav = calloc(dim, sizeof(double));
    for (uint32_t p = 0; p < np; p++)
        for (uint32_t j = 0; j < dim; j++)
            mu_map[j] += P[(size_t)p * dim + j] / np;
    for (size_t f = 0; f < nf; f++)
        for (uint32_t k = 0; k < ncrop; k++)
            for (uint32_t j = 0; j < dim; j++)
                mu_trav[j] += fr[f].q[(size_t)k * dim + j] / ((double)nf * ncrop);
    /* statistics: energy share of the mean, cosine of the means, whole-crop norms */
    {
        double mm = 0, tt = 0, mt = 0, e_share = 0, pm = 0;
        for (uint32_t j = 0; j < dim; j++) {
            mm += mu_map[j] * mu_map[j];
            tt += mu_trav[j] * mu_trav[j];
            mt += mu_map[j] * mu_trav[j];
        }
        /* E |q - mu_trav|^2 = 1 - |mu_trav|^2; share of the mean = |mu|^2 */
        e_share = tt;
        pm = mm;
        /* per-dim: the share of dims whose traversal mean is above the map's by 2x */
        uint32_t up = 0, down = 0;
        for (uint32_t j = 0; j < dim; j++) {
            if (mu_trav[j] > 2 * mu_map[j] + 1e-4)
                up++;
            if (2 * mu_trav[j] + 1e-4 < mu_map[j])
                down++;
        }
        /* mean positive fraction (activation sparsity) of live crops and prototypes */
        double pos_q = 0, pos_p = 0;
        for (size_t f = 0; f < nf; f++)
            for (size_t k = 0; k < (size_t)ncrop * dim; k++)
                pos_q += fr[f].q[k] > 0.005f;
        pos_q /= (double)nf * ncrop * dim;
        for (size_t k = 0; k < (size_t)np * dim; k++)
            pos_p += P[k] > 0.005f;
        pos_p /= (double)np * dim;
        printf("frames %zu crops %u prototypes %u classes %u\n", nf, ncrop, np, nc);
        printf("mean_energy_share live %.4f map_protos %.4f cos(mu_live,mu_map) %.4f\n", e_share,
               pm, mt / sqrt(mm * tt));
        printf("dims_live_mean_gt_2x_map %u lt_half_map %u of %u\n", up, down, dim);
        printf("share_components_gt_0.005 live %.4f protos %.4f\n", pos_q, pos_p);
    }
    /* ---- the transforms: prototypes per variant ---- */
    float *PV[NV];
    for (int v = 0; v < NV; v++) {
        PV[v] = malloc((size_t)np * dim * sizeof(float));
        for (uint32_t p = 0; p < np; p++) {
            float *d = PV[v] + (size_t)p * dim;
            memcpy(d, v >= 8 ? um.pwh + (size_t)p * dim : v >= 6 ? um.pal + (size_t)p * dim
                                                               : P + (size_t)p * dim,
                   (size_t)dim * sizeof(float));
            const float *im = um.mean + (size_t)map->m.proto_image[p] * dim;
            if (v == 4 || v == 5)
                ssr(d, dim);
            if (v == 1 || v == 2 || v == 4 || v == 7 || v == 9)
                for (uint32_t j = 0; j < dim; j++)
                    d[j] -= (float)mu_map[j];
            if (v == 3)
                for (uint32_t j = 0; j < dim; j++)
                    d[j] -= im[j];
            if (v == 5) {
                const float *ims = um.mean_s + (size_t)map->m.proto_image[p] * dim;
                for (uint32_t j = 0; j < dim; j++)
                    d[j] -= ims[j];
            }
            if (v != 0 && v != 6 && v != 8)
                mmm_ct_normalise(d, dim);
        }
    }
    /* ssr mean of the map prototypes (for v4) */
    double *mu_map_s = calloc(dim, sizeof(double));
    {
        float *t = malloc((size_t)dim * sizeof(float));
        for (uint32_t p = 0; p < np; p++) {
            memcpy(t, P + (size_t)p * dim, (size_t)dim * sizeof(float));
            ssr(t, dim);
            for (uint32_t j = 0; j < dim; j++)
                mu_map_s[j] += t[j] / np;
        }
        free(t);
        /* v4 prototypes: ssr then minus the ssr mean */
        for (uint32_t p = 0; p < np; p++) {
            float *d = PV[4] + (size_t)p * dim;
            memcpy(d, P + (size_t)p * dim, (size_t)dim * sizeof(float));
            ssr(d, dim);
            for (uint32_t j = 0; j < dim; j++)
                d[j] -= (float)mu_map_s[j];
            mmm_ct_normalise(d, dim);
        }
    }
    uint32_t top1[NV] = {0}, top5[NV] = {0}, ntrue = 0, ptop1 = 0, ptop5 = 0, place1[NV] = {0};
    double sum_t[NV] = {0}, sum_f[NV] = {0};
    float *cs = malloc((size_t)nc * sizeof(float));
    uint8_t *tf = malloc(nc);
    float *Q = malloc((size_t)ncrop * dim * sizeof(float));
    float *mu_run = malloc((size_t)dim * sizeof(float)), *mu_run_s = malloc((size_t)dim * sizeof(float));
    float *fm = malloc((size_t)dim * sizeof(float));
    for (uint32_t j = 0; j < dim; j++) {
        mu_run[j] = (float)mu_map[j];
        mu_run_s[j] = (float)mu_map_s[j];
    }
    for (size_t f = 0; f < nf; f++) {
        /* truth */
        memset(tf, 0, nc);
        uint32_t nt = 0;
        for (uint32_t i = 0; i < ni; i++) {
            if (fabs(map->m.image_s_m[i] - fr[f].s_gt) > overlap)
                continue;
            for (uint32_t e = map->entry_begin[i]; e < map->entry_begin[i + 1]; e++)
                if (!tf[map->entry_class[e]]) {
                    tf[map->entry_class[e]] = 1;
                    nt++;
                }
        }
        /* full image against the map images */
        if (idesc && nt) {
            float bt = -2;
            uint32_t above_cnt = 0;
            for (uint32_t i = 0; i < ni; i++)
                if (fabs(cmap->m.image_s_m[i] - fr[f].s_gt) <= overlap) {
                    float v = dot(idesc + (size_t)i * dim, fr[f].q, dim);
                    if (v > bt)
                        bt = v;
                }
            for (uint32_t i = 0; i < ni; i++)
                if (fabs(cmap->m.image_s_m[i] - fr[f].s_gt) > overlap &&
                    dot(idesc + (size_t)i * dim, fr[f].q, dim) > bt)
                    above_cnt++;
            ptop1 += above_cnt == 0;
            ptop5 += above_cnt < 5;
        }
        const double w = (double)center_w / every; /* W frames of the full rate */
        double alpha = 1.0 / ((double)f + 1.0 + w / 4.0);
        if (alpha < 1.0 / w)
            alpha = 1.0 / w;
        for (int v = 0; v < NV; v++) {
            memcpy(Q, fr[f].q, (size_t)ncrop * dim * sizeof(float));
            if (v == 4 || v == 5)
                for (uint32_t k = 0; k < ncrop; k++)
                    ssr(Q + (size_t)k * dim, dim);
            if (v == 3 || v == 5) {
                for (uint32_t j = 0; j < dim; j++) {
                    double s = 0;
                    for (uint32_t k = 0; k < ncrop; k++)
                        s += Q[(size_t)k * dim + j];
                    fm[j] = (float)(s / ncrop);
                }
            }
            for (uint32_t k = 0; k < ncrop; k++) {
                float *q = Q + (size_t)k * dim;
                for (uint32_t j = 0; j < dim; j++) {
                    if (v == 1 || v == 7 || v == 9)
                        q[j] -= mu_run[j];
                    else if (v == 2)
                        q[j] -= (float)mu_trav[j];
                    else if (v == 3 || v == 5)
                        q[j] -= fm[j];
                    else if (v == 4)
                        q[j] -= mu_run_s[j];
                }
                if (v != 0 && v != 6 && v != 8)
                    mmm_ct_normalise(q, dim);
            }
            if (nt) {
                for (uint32_t cc = 0; cc < nc; cc++)
                    cs[cc] = -2;
                float bp = -2;
                uint32_t bpi = 0;
                for (uint32_t p = 0; p < np; p++) {
                    uint32_t cc = (uint32_t)map->m.proto_class[p];
                    for (uint32_t k = 0; k < ncrop; k++) {
                        float s = dot(PV[v] + (size_t)p * dim, Q + (size_t)k * dim, dim);
                        if (s > cs[cc])
                            cs[cc] = s;
                        if (s > bp) {
                            bp = s;
                            bpi = p;
                        }
                    }
                }
                /* the best prototype's map image within overlap of the truth */
                place1[v] += fabs(map->m.image_s_m[map->m.proto_image[bpi]] - fr[f].s_gt) <=
                             overlap;
                float bt = -2, bf = -2;
                for (uint32_t cc = 0; cc < nc; cc++) {
                    if (tf[cc] && cs[cc] > bt)
                        bt = cs[cc];
                    if (!tf[cc] && cs[cc] > bf)
                        bf = cs[cc];
                }
                uint32_t above = 0;
                for (uint32_t cc = 0; cc < nc; cc++)
                    if (!tf[cc] && cs[cc] > bt)
                        above++;
                top1[v] += above == 0 && bt > -1.5f;
                top5[v] += above < 5 && bt > -1.5f;
                sum_t[v] += bt;
                sum_f[v] += bf;
            }
        }
        ntrue += nt > 0;
        /* running means move with this frame's crop mean (raw, and ssr'd) */
        for (uint32_t j = 0; j < dim; j++) {
            double s = 0;
            for (uint32_t k = 0; k < ncrop; k++)
                s += fr[f].q[(size_t)k * dim + j];
            mu_run[j] += (float)(alpha * (s / ncrop - mu_run[j]));
        }
        {
            memcpy(Q, fr[f].q, (size_t)ncrop * dim * sizeof(float));
            for (uint32_t k = 0; k < ncrop; k++)
                ssr(Q + (size_t)k * dim, dim);
            for (uint32_t j = 0; j < dim; j++) {
                double s = 0;
                for (uint32_t k = 0; k < ncrop; k++)
                    s += Q[(size_t)k * dim + j];
                mu_run_s[j] += (float)(alpha * (s / ncrop - mu_run_s[j]));
            }
        }
    }
    printf("frames_with_true_class %u\n", ntrue);
    if (idesc)
        printf("full_image place top1 %.1f top5 %.1f\n", 100.0 * ptop1 / ntrue,
               100.0 * ptop5 / ntrue);
    for (int v = 0; v < NV; v++)
        printf("class %-6s top1 %5.1f top5 %5.1f place1 %5.1f mean_best_true %.4f "
               "mean_best_false %.4f\n", k_vname[v], 100.0 * top1[v] / ntrue,
               100.0 * top5[v] / ntrue, 100.0 * place1[v] / ntrue, sum_t[v] / ntrue,
               sum_f[v] / ntrue);
    return 0;
}
