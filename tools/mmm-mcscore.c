/* mmm-mcscore - score a multicut labelling against the ground truth of a benchmark instance.
 *
 * Usage: mmm-mcscore --labels LABELS --vtx VTX[.gz]
 *   LABELS: one segment label per vertex and line (mmm-segment --graph ... --labels OUT).
 *   VTX:    ../shared/multicut/tracks_<size>.vtx(.gz): per vertex "T birth death object"
 *           (trajectory; object -1 = background) or "B frame object score" (box; -1 = false
 *           positive).
 * Prints one line of key=value figures on stdout:
 *   ari_traj        adjusted Rand index of segments vs true objects, over trajectories on objects
 *   ari_box         the same over true-positive boxes
 *   purity_box      share of true-positive boxes whose segment's majority object is theirs
 *   frag_box        mean number of segments the boxes of one true object fall into
 *   bg_traj_alone   share of background trajectories in a segment with no true-positive box
 * Exit: 0 ok, 1 runtime failure (file and line named), 2 usage error. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PROG "mmm-mcscore"

typedef struct pair {
    uint32_t a, b;
} pair_t;

static int cmp_pair(const void *x, const void *y)
{
    const pair_t *p = x, *q = y;
    if (p->a != q->a)
        return p->a < q->a ? -1 : 1;
    return (p->b > q->b) - (p->b < q->b);
}

static double choose2(double x)
{
    return x * (x - 1.0) / 2.0;
}

/* ARI of labels a (segments) vs b (objects) over k items. Sorts `p`. */
static double ari(pair_t *p, size_t k, uint32_t na, uint32_t nb)
{
    if (k < 2)
        return 1.0;
    qsort(p, k, sizeof(pair_t), cmp_pair);
    double *ra = calloc(na + 1, sizeof(double)), *rb = calloc(nb + 1, sizeof(double));
    if (!ra || !rb) {
        free(ra);
        free(rb);
        return NAN;
    }
    double sij = 0.0;
    for (size_t i = 0; i < k;) {
        size_t j = i;
        while (j < k && p[j].a == p[i].a && p[j].b == p[i].b)
            j++;
        sij += choose2((double)(j - i));
        i = j;
    }
    for (size_t i = 0; i < k; i++) {
        ra[p[i].a] += 1.0;
        rb[p[i].b] += 1.0;
    }
    double sa = 0.0, sb = 0.0;
    for (uint32_t i = 0; i <= na; i++)
        sa += choose2(ra[i]);
    for (uint32_t i = 0; i <= nb; i++)
        sb += choose2(rb[i]);
    free(ra);
    free(rb);
    double expct = sa * sb / choose2((double)k);
    double maxi = 0.5 * (sa + sb);
    if (maxi - expct == 0.0)
        return 1.0;
    return (sij - expct) / (maxi - expct);
}

static FILE *open_maybe_gz(const char *path, int *is_pipe)
{
    size_t n = strlen(path);
    *is_pipe = 0;
    if (n > 3 && strcmp(path + n - 3, ".gz") == 0) {
        if (strchr(path, '\''))
            return NULL;
        char cmd[4200];
        if (n > 4000)
            return NULL;
        snprintf(cmd, sizeof(cmd), "gzip -dc < '%s'", path);
        *is_pipe = 1;
        return popen(cmd, "r");
    }
    return fopen(path, "r");
}

static void usage(FILE *f)
{
    fprintf(f, "Usage: %s --labels LABELS --vtx VTX[.gz]\n"
               "Score a multicut labelling against the instance's ground truth (.vtx).\n"
               "Prints: vertices=... ari_traj=... ari_box=... purity_box=... frag_box=... "
               "bg_traj_alone=...\n",
            PROG);
}

int main(int argc, char **argv)
{
    const char *lpath = NULL, *vpath = NULL;
    static const struct option opts[] = {{"labels", required_argument, NULL, 'l'},
                                         {"vtx", required_argument, NULL, 't'},
                                         {"help", no_argument, NULL, 'h'},
                                         {"version", no_argument, NULL, 'V'},
                                         {NULL, 0, NULL, 0}};
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'l':
            lpath = optarg;
            break;
        case 't':
            vpath = optarg;
            break;
        case 'h':
            usage(stdout);
            return 0;
        case 'V':
            printf("%s 0.1.0\n", PROG);
            return 0;
        default:
            fprintf(stderr, "%s: error: bad option '%s'\n", PROG, argv[optind - 1]);
            usage(stderr);
            return 2;
        }
    }
    if (!lpath || !vpath || optind < argc) {
        fprintf(stderr, "%s: error: --labels and --vtx are required\n", PROG);
        usage(stderr);
        return 2;
    }
    /* labels */
    FILE *lf = fopen(lpath, "r");
    if (!lf) {
        fprintf(stderr, "%s: error: %s: %s\n", PROG, lpath, strerror(errno));
        return 1;
    }
    size_t cap = 1 << 16, n = 0;
    uint32_t *lab = malloc(cap * sizeof(uint32_t));
    unsigned long x;
    while (lab && fscanf(lf, "%lu", &x) == 1) {
        if (n == cap) {
            cap *= 2;
            uint32_t *nl = realloc(lab, cap * sizeof(uint32_t));
            if (!nl) {
                free(lab);
                lab = NULL;
                break;
            }
            lab = nl;
        }
        lab[n++] = (uint32_t)x;
    }
    int bad = !lab || !feof(lf);
    fclose(lf);
    if (bad) {
        fprintf(stderr, "%s: error: %s: bad label at line %zu\n", PROG, lpath, n + 1);
        free(lab);
        return 1;
    }
    uint32_t nlab = 0;
    for (size_t i = 0; i < n; i++)
        if (lab[i] + 1 > nlab)
            nlab = lab[i] + 1;
    /* ground truth */
    int is_pipe = 0;
    FILE *vf = open_maybe_gz(vpath, &is_pipe);
    if (!vf) {
        fprintf(stderr, "%s: error: %s: cannot open\n", PROG, vpath);
        free(lab);
        return 1;
    }
    char *is_box = calloc(n ? n : 1, 1);
    int32_t *obj = malloc((n ? n : 1) * sizeof(int32_t));
    char line[256];
    size_t nv = 0;
    int32_t maxobj = -1;
    while (obj && is_box && fgets(line, sizeof(line), vf)) {
        char kind;
        long f1, f2, o;
        double sc;
        if (nv >= n) {
            nv++;
            break;
        }
        if (sscanf(line, " %c %ld %ld %ld", &kind, &f1, &f2, &o) == 4 && kind == 'T') {
            is_box[nv] = 0;
            obj[nv] = (int32_t)o;
        } else if (sscanf(line, " %c %ld %ld %lf", &kind, &f1, &o, &sc) == 4 && kind == 'B') {
            is_box[nv] = 1;
            obj[nv] = (int32_t)o;
        } else {
            fprintf(stderr, "%s: error: %s:%zu: bad vertex line\n", PROG, vpath, nv + 1);
            nv = (size_t)-1;
            break;
        }
        if (obj[nv] > maxobj)
            maxobj = obj[nv];
        nv++;
    }
    if (is_pipe)
        pclose(vf);
    else
        fclose(vf);
    if (nv != n) {
        if (nv != (size_t)-1)
            fprintf(stderr, "%s: error: %s has %zu+ vertices, %s has %zu labels\n", PROG, vpath,
                    nv, lpath, n);
        free(lab);
        free(is_box);
        free(obj);
        return 1;
    }
    uint32_t nobj = (uint32_t)(maxobj + 1);
    pair_t *p = malloc((n ? n : 1) * sizeof(pair_t));
    /* trajectories on objects */
    size_t k = 0;
    for (size_t i = 0; i < n; i++)
        if (!is_box[i] && obj[i] >= 0)
            p[k++] = (pair_t){lab[i], (uint32_t)obj[i]};
    size_t n_traj_obj = k;
    double ari_t = ari(p, k, nlab, nobj);
    /* true-positive boxes */
    k = 0;
    for (size_t i = 0; i < n; i++)
        if (is_box[i] && obj[i] >= 0)
            p[k++] = (pair_t){lab[i], (uint32_t)obj[i]};
    size_t n_box = k;
    double ari_b = ari(p, k, nlab, nobj); /* p sorted by (segment, object) now */
    /* purity: per segment, the majority object's count */
    size_t pure = 0;
    for (size_t i = 0; i < k;) {
        size_t j = i, best = 0;
        while (j < k && p[j].a == p[i].a) {
            size_t r = j;
            while (r < k && p[r].a == p[j].a && p[r].b == p[j].b)
                r++;
            if (r - j > best)
                best = r - j;
            j = r;
        }
        pure += best;
        i = j;
    }
    /* fragmentation: distinct segments per object */
    for (size_t i = 0; i < k; i++) {
        uint32_t t = p[i].a;
        p[i].a = p[i].b;
        p[i].b = t;
    }
    qsort(p, k, sizeof(pair_t), cmp_pair);
    size_t objs = 0, segs = 0;
    for (size_t i = 0; i < k; i++) {
        if (i == 0 || p[i].a != p[i - 1].a)
            objs++;
        if (i == 0 || p[i].a != p[i - 1].a || p[i].b != p[i - 1].b)
            segs++;
    }
    /* background trajectories kept out of object segments */
    char *seg_has_box = calloc(nlab ? nlab : 1, 1);
    size_t bg = 0, bg_alone = 0;
    for (size_t i = 0; i < n; i++)
        if (is_box[i] && obj[i] >= 0)
            seg_has_box[lab[i]] = 1;
    for (size_t i = 0; i < n; i++) {
        if (!is_box[i] && obj[i] < 0) {
            bg++;
            bg_alone += !seg_has_box[lab[i]];
        }
    }
    printf("vertices=%zu segments=%u traj_on_objects=%zu tp_boxes=%zu objects=%zu ari_traj=%.4f "
           "ari_box=%.4f purity_box=%.4f frag_box=%.2f bg_traj_alone=%.4f\n",
           n, nlab, n_traj_obj, n_box, objs, ari_t, ari_b, n_box ? (double)pure / n_box : 0.0,
           objs ? (double)segs / objs : 0.0, bg ? (double)bg_alone / bg : 0.0);
    free(seg_has_box);
    free(p);
    free(lab);
    free(is_box);
    free(obj);
    return 0;
}
