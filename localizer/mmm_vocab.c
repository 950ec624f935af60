/* mmm_vocab.c - vocabulary training, database building, file I/O (see mmm_vocab.h).
 * Offline/start-up code: allocates. */
#include "mmm_vocab.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mmm_crc32.h"
#include "mmm_map.h"
#include "mmm_rng.h"
#include "mmm_vpc_internal.h"

static const uint8_t k_vmagic[8] = {'M', 'M', 'M', 'V', 'O', 'C', 0, 1};
#define VOC_D MMM_VOCAB_DESC_BYTES

static void verr(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void verr(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || errlen == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

void mmm_vocab_free(mmm_vocab_t *v)
{
    if (!v)
        return;
    free(v->node_first);
    free(v->node_nchild);
    free(v->node_word);
    free(v->node_desc);
    free(v->word_idf);
    free(v->post_begin);
    free(v->post_image);
    free(v->post_weight);
    free(v->build_w);
    free(v->build_word);
    free(v);
}

/* ---- training -------------------------------------------------------------------------- */

typedef struct voc_task {
    uint32_t node, begin, end, level;
} voc_task_t;

typedef struct voc_build {
    mmm_vocab_t *v;
    uint32_t cap; /* node capacity */
} voc_build_t;

static int voc_reserve(voc_build_t *b, uint32_t more)
{
    mmm_vocab_t *v = b->v;
    if (v->nnodes + more <= b->cap)
        return 1;
    uint32_t nc = b->cap ? b->cap : 64;
    while (nc < v->nnodes + more)
        nc *= 2;
    uint32_t *f = realloc(v->node_first, (size_t)nc * 4);
    if (f)
        v->node_first = f;
    uint32_t *c = realloc(v->node_nchild, (size_t)nc * 4);
    if (c)
        v->node_nchild = c;
    uint32_t *w = realloc(v->node_word, (size_t)nc * 4);
    if (w)
        v->node_word = w;
    uint8_t *d = realloc(v->node_desc, (size_t)nc * VOC_D);
    if (d)
        v->node_desc = d;
    if (!f || !c || !w || !d)
        return 0;
    b->cap = nc;
    return 1;
}

static uint32_t voc_new_node(voc_build_t *b, const uint8_t *desc)
{
    mmm_vocab_t *v = b->v;
    uint32_t id = v->nnodes++;
    v->node_first[id] = 0;
    v->node_nchild[id] = 0;
    v->node_word[id] = UINT32_MAX;
    if (desc)
        memcpy(v->node_desc + (size_t)id * VOC_D, desc, VOC_D);
    else
        memset(v->node_desc + (size_t)id * VOC_D, 0, VOC_D);
    return id;
}

/* k-majority clustering of idx[0..n) into kk clusters; writes assign[], centers */
static void voc_kmajority(const uint8_t *desc, const uint32_t *idx, uint32_t n, uint32_t kk,
                          uint32_t iters, mmm_rng_t *rng, uint8_t *centers, uint32_t *assign,
                          double *dmin, uint32_t *cnt, uint32_t *bits)
{
    /* k-means++ seeding on Hamming distance squared */
    uint32_t first = mmm_rng_below(rng, n);
    memcpy(centers, desc + (size_t)idx[first] * VOC_D, VOC_D);
    for (uint32_t i = 0; i < n; i++) {
        double h = mmm_vpc_hamming(desc + (size_t)idx[i] * VOC_D, centers);
        dmin[i] = h * h;
    }
    for (uint32_t c = 1; c < kk; c++) {
        double sum = 0;
        for (uint32_t i = 0; i < n; i++)
            sum += dmin[i];
        uint32_t pick = 0;
        if (sum > 0) {
            double r = mmm_rng_unit(rng) * sum, acc = 0;
            for (pick = 0; pick < n - 1; pick++) {
                acc += dmin[pick];
                if (acc > r)
                    break;
            }
        } else {
            pick = mmm_rng_below(rng, n);
        }
        uint8_t *cc = centers + (size_t)c * VOC_D;
        memcpy(cc, desc + (size_t)idx[pick] * VOC_D, VOC_D);
        for (uint32_t i = 0; i < n; i++) {
            double h = mmm_vpc_hamming(desc + (size_t)idx[i] * VOC_D, cc);
            if (h * h < dmin[i])
                dmin[i] = h * h;
        }
    }
    for (uint32_t i = 0; i < n; i++)
        assign[i] = UINT32_MAX;
    for (uint32_t it = 0; it < iters; it++) {
        int changed = 0;
        for (uint32_t i = 0; i < n; i++) {
            const uint8_t *d = desc + (size_t)idx[i] * VOC_D;
            uint32_t best = 0, bd = 1000;
            for (uint32_t c = 0; c < kk; c++) {
                uint32_t h = mmm_vpc_hamming(d, centers + (size_t)c * VOC_D);
                if (h < bd) {
                    bd = h;
                    best = c;
                }
            }
            if (assign[i] != best) {
                assign[i] = best;
                changed = 1;
            }
        }
        if (!changed)
            break;
        /* bitwise majority of each cluster */
        memset(cnt, 0, (size_t)kk * 4);
        memset(bits, 0, (size_t)kk * 256 * 4);
        for (uint32_t i = 0; i < n; i++) {
            const uint8_t *d = desc + (size_t)idx[i] * VOC_D;
            uint32_t *bc = bits + (size_t)assign[i] * 256;
            cnt[assign[i]]++;
            for (int b = 0; b < 256; b++)
                bc[b] += (d[b >> 3] >> (7 - (b & 7))) & 1u;
        }
        for (uint32_t c = 0; c < kk; c++) {
            if (cnt[c] == 0)
                continue; /* empty cluster keeps its seed */
            uint8_t *cc = centers + (size_t)c * VOC_D;
            memset(cc, 0, VOC_D);
            for (int b = 0; b < 256; b++)
                if (2 * bits[(size_t)c * 256 + (size_t)b] > cnt[c])
                    cc[b >> 3] |= (uint8_t)(1u << (7 - (b & 7)));
        }
    }
}

mmm_status_t mmm_vocab_train(const uint8_t *desc, uint32_t n, uint32_t k, uint32_t levels,
                             uint32_t iters, uint64_t seed, uint32_t nimages, mmm_vocab_t **out)
{
    if (!out || !desc || n == 0 || k < 2 || k > 32 || levels < 1 || levels > 8 || iters == 0)
        return MMM_E_INVAL;
    *out = NULL;
    mmm_status_t st = MMM_E_NOMEM;
    mmm_vocab_t *v = calloc(1, sizeof *v);
    uint32_t *idx = malloc((size_t)n * 4), *idx2 = malloc((size_t)n * 4);
    uint32_t *assign = malloc((size_t)n * 4), *cnt = malloc((size_t)k * 4);
    uint32_t *bits = malloc((size_t)k * 256 * 4);
    double *dmin = malloc((size_t)n * sizeof(double));
    uint8_t *centers = malloc((size_t)k * VOC_D);
    size_t tcap = 1024, nt = 0;
    voc_task_t *tasks = malloc(tcap * sizeof *tasks);
    voc_build_t b = {v, 0};
    if (!v || !idx || !idx2 || !assign || !cnt || !bits || !dmin || !centers || !tasks)
        goto fail;
    v->k = k;
    v->levels = levels;
    v->nimages = nimages;
    for (uint32_t i = 0; i < n; i++)
        idx[i] = i;
    mmm_rng_t rng;
    mmm_rng_seed(&rng, seed);
    if (!voc_reserve(&b, 1))
        goto fail;
    voc_new_node(&b, NULL);
    tasks[nt++] = (voc_task_t){0, 0, n, 0};
    /* FIFO over tasks (breadth first): task i is processed before the tasks it creates */
    for (size_t t = 0; t < nt; t++) {
        voc_task_t tk = tasks[t];
        uint32_t m = tk.end - tk.begin;
        if (tk.level >= levels || m <= 1)
            continue;
        uint32_t kk = m < k ? m : k;
        if (m <= k) {
            /* every descriptor becomes its own child */
            if (!voc_reserve(&b, m))
                goto fail;
            v->node_first[tk.node] = v->nnodes;
            v->node_nchild[tk.node] = m;
            for (uint32_t i = 0; i < m; i++)
                voc_new_node(&b, desc + (size_t)idx[tk.begin + i] * VOC_D);
            continue;
        }
        voc_kmajority(desc, idx + tk.begin, m, kk, iters, &rng, centers, assign, dmin, cnt, bits);
        memset(cnt, 0, (size_t)kk * 4);
        for (uint32_t i = 0; i < m; i++)
            cnt[assign[i]]++;
        uint32_t nonempty = 0;
        for (uint32_t c = 0; c < kk; c++)
            nonempty += cnt[c] > 0;
        if (nonempty <= 1)
            continue; /* all identical: leaf */
        if (!voc_reserve(&b, nonempty))
            goto fail;
        if (nt + nonempty > tcap) {
            while (nt + nonempty > tcap)
                tcap *= 2;
            voc_task_t *nt2 = realloc(tasks, tcap * sizeof *tasks);
            if (!nt2)
                goto fail;
            tasks = nt2;
        }
        v->node_first[tk.node] = v->nnodes;
        v->node_nchild[tk.node] = nonempty;
        uint32_t pos = tk.begin;
        for (uint32_t c = 0; c < kk; c++) {
            if (cnt[c] == 0)
                continue;
            uint32_t child = voc_new_node(&b, centers + (size_t)c * VOC_D);
            uint32_t start = pos;
            for (uint32_t i = 0; i < m; i++)
                if (assign[i] == c)
                    idx2[pos++] = idx[tk.begin + i];
            tasks[nt++] = (voc_task_t){child, start, pos, tk.level + 1};
        }
        memcpy(idx + tk.begin, idx2 + tk.begin, (size_t)m * 4);
    }
    /* words = leaves, in node order */
    for (uint32_t i = 0; i < v->nnodes; i++)
        if (v->node_nchild[i] == 0 && i > 0)
            v->node_word[i] = v->nwords++;
    if (v->nwords == 0) { /* a single root leaf (all descriptors equal) */
        v->node_word[0] = v->nwords++;
    }
    v->word_idf = calloc(v->nwords, sizeof(float));
    v->build_w = calloc(v->nwords, sizeof(float));
    v->post_begin = calloc((size_t)v->nwords + 1, 4);
    if (!v->word_idf || !v->build_w || !v->post_begin)
        goto fail;
    *out = v;
    v = NULL;
    st = MMM_OK;
fail:
    free(tasks);
    free(centers);
    free(dmin);
    free(bits);
    free(cnt);
    free(assign);
    free(idx2);
    free(idx);
    mmm_vocab_free(v);
    return st;
}

void mmm_vocab_count_image(const mmm_vocab_t *v, const uint8_t *desc, uint32_t n,
                           uint32_t *image_count)
{
    /* count each word once per image: mark with build_w as a scratch flag */
    for (uint32_t i = 0; i < n; i++) {
        uint32_t w = mmm_vocab_word(v, desc + (size_t)i * VOC_D);
        if (v->build_w[w] == 0) {
            v->build_w[w] = 1;
            image_count[w]++;
        }
    }
    for (uint32_t i = 0; i < n; i++)
        v->build_w[mmm_vocab_word(v, desc + (size_t)i * VOC_D)] = 0;
}

void mmm_vocab_set_idf(mmm_vocab_t *v, const uint32_t *image_count)
{
    for (uint32_t w = 0; w < v->nwords; w++)
        v->word_idf[w] = image_count[w] > 0
                             ? (float)log((double)v->nimages / (double)image_count[w])
                             : 0.0f;
}

/* postings are collected as (word, image, weight) in image order and grouped by word in
 * _finish */
mmm_status_t mmm_vocab_add_image(mmm_vocab_t *v, uint32_t image, const uint8_t *desc, uint32_t n)
{
    if (!v || image >= v->nimages || (n > 0 && !desc) || !v->build_w)
        return MMM_E_INVAL;
    uint32_t *words = malloc((size_t)(n ? n : 1) * 4);
    if (!words)
        return MMM_E_NOMEM;
    uint32_t nt = 0;
    double sum = 0;
    for (uint32_t i = 0; i < n; i++) {
        uint32_t w = mmm_vocab_word(v, desc + (size_t)i * VOC_D);
        if (v->word_idf[w] <= 0)
            continue;
        if (v->build_w[w] == 0)
            words[nt++] = w;
        v->build_w[w] += v->word_idf[w];
        sum += v->word_idf[w];
    }
    if (v->npost + nt > v->post_cap) {
        uint32_t nc = v->post_cap ? v->post_cap : 4096;
        while (nc < v->npost + nt)
            nc *= 2;
        uint32_t *pi = realloc(v->post_image, (size_t)nc * 4);
        if (pi)
            v->post_image = pi;
        float *pw = realloc(v->post_weight, (size_t)nc * 4);
        if (pw)
            v->post_weight = pw;
        uint32_t *bw = realloc(v->build_word, (size_t)nc * 4);
        if (bw)
            v->build_word = bw;
        if (!pi || !pw || !bw) {
            free(words);
            return MMM_E_NOMEM;
        }
        v->post_cap = nc;
    }
    for (uint32_t t = 0; t < nt; t++) {
        uint32_t w = words[t];
        v->post_image[v->npost] = image;
        v->post_weight[v->npost] = (float)(v->build_w[w] / sum);
        v->build_word[v->npost] = w;
        v->npost++;
        v->build_w[w] = 0;
    }
    free(words);
    return MMM_OK;
}

mmm_status_t mmm_vocab_finish(mmm_vocab_t *v, const mmm_msg_map_t *map)
{
    if (!v || !map || !v->build_w || map->nimages < 0 || (uint32_t)map->nimages != v->nimages)
        return MMM_E_INVAL;
    uint32_t np = v->npost;
    uint32_t *img = malloc((size_t)(np ? np : 1) * 4);
    float *wt = malloc((size_t)(np ? np : 1) * 4);
    if (!img || !wt) {
        free(img);
        free(wt);
        return MMM_E_NOMEM;
    }
    memset(v->post_begin, 0, ((size_t)v->nwords + 1) * 4);
    for (uint32_t j = 0; j < np; j++)
        v->post_begin[v->build_word[j] + 1]++;
    for (uint32_t w = 0; w < v->nwords; w++)
        v->post_begin[w + 1] += v->post_begin[w];
    /* stable counting sort: images stay ascending within each word */
    for (uint32_t j = 0; j < np; j++) {
        uint32_t w = v->build_word[j];
        uint32_t at = v->post_begin[w]++;
        img[at] = v->post_image[j];
        wt[at] = v->post_weight[j];
    }
    for (uint32_t w = v->nwords; w > 0; w--)
        v->post_begin[w] = v->post_begin[w - 1];
    v->post_begin[0] = 0;
    free(v->post_image);
    free(v->post_weight);
    v->post_image = img;
    v->post_weight = wt;
    free(v->build_word);
    v->build_word = NULL;
    free(v->build_w);
    v->build_w = NULL;
    v->post_cap = np;
    v->map_utime_crc = mmm_vocab_map_crc(map);
    return MMM_OK;
}

/* ---- file ------------------------------------------------------------------------------ */

static void put_le32(uint8_t **p, uint32_t x)
{
    for (int k = 0; k < 4; k++)
        (*p)[k] = (uint8_t)(x >> (8 * k));
    *p += 4;
}

static void put_f32(uint8_t **p, float f)
{
    uint32_t x;
    memcpy(&x, &f, 4);
    put_le32(p, x);
}

static void put_be(uint8_t *p, uint64_t v, int n)
{
    for (int k = 0; k < n; k++)
        p[k] = (uint8_t)(v >> (8 * (n - 1 - k)));
}

static uint64_t get_be(const uint8_t *p, int n)
{
    uint64_t v = 0;
    for (int k = 0; k < n; k++)
        v = (v << 8) | p[k];
    return v;
}

mmm_status_t mmm_vocab_write(const char *path, const mmm_vocab_t *v, char *err, size_t errlen)
{
    if (!path || !v || v->build_w)
        return MMM_E_INVAL;
    size_t total = mmm_vocab_file_bytes(v), n = total - MMM_VOCAB_HEADER_BYTES;
    uint8_t *buf = malloc(total);
    if (!buf)
        return MMM_E_NOMEM;
    uint8_t *p = buf + MMM_VOCAB_HEADER_BYTES;
    put_le32(&p, MMM_VOCAB_VERSION);
    put_le32(&p, v->k);
    put_le32(&p, v->levels);
    put_le32(&p, v->nnodes);
    put_le32(&p, v->nwords);
    put_le32(&p, v->nimages);
    put_le32(&p, v->map_utime_crc);
    put_le32(&p, v->npost);
    for (uint32_t i = 0; i < v->nnodes; i++) {
        put_le32(&p, v->node_first[i]);
        put_le32(&p, v->node_nchild[i]);
        put_le32(&p, v->node_word[i]);
        memcpy(p, v->node_desc + (size_t)i * VOC_D, VOC_D);
        p += VOC_D;
    }
    for (uint32_t w = 0; w < v->nwords; w++)
        put_f32(&p, v->word_idf[w]);
    for (uint32_t w = 0; w <= v->nwords; w++)
        put_le32(&p, v->post_begin[w]);
    for (uint32_t j = 0; j < v->npost; j++)
        put_le32(&p, v->post_image[j]);
    for (uint32_t j = 0; j < v->npost; j++)
        put_f32(&p, v->post_weight[j]);
    memcpy(buf, k_vmagic, 8);
    put_be(buf + 8, (uint64_t)n, 8);
    put_be(buf + 16, mmm_crc32(0, buf + MMM_VOCAB_HEADER_BYTES, n), 4);
    put_be(buf + 20, 0, 4);
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        free(buf);
        verr(err, errlen, "%s: cannot create: %s", tmp, strerror(errno));
        return MMM_E_IO;
    }
    int ok = fwrite(buf, 1, total, f) == total;
    ok = (fflush(f) == 0) && ok;
    ok = (fsync(fileno(f)) == 0) && ok;
    ok = (fclose(f) == 0) && ok;
    free(buf);
    if (!ok || rename(tmp, path) != 0) {
        verr(err, errlen, "%s: write failed: %s", path, strerror(errno));
        remove(tmp);
        return MMM_E_IO;
    }
    return MMM_OK;
}

typedef struct vscan {
    const uint8_t *p;
    size_t len, off;
} vscan_t;

static int vs_u32(vscan_t *s, uint32_t *out)
{
    if (s->len - s->off < 4)
        return 0;
    const uint8_t *q = s->p + s->off;
    *out = (uint32_t)q[0] | ((uint32_t)q[1] << 8) | ((uint32_t)q[2] << 16) |
           ((uint32_t)q[3] << 24);
    s->off += 4;
    return 1;
}

static int vs_f32(vscan_t *s, float *out)
{
    uint32_t x;
    if (!vs_u32(s, &x))
        return 0;
    memcpy(out, &x, 4);
    return 1;
}

static mmm_status_t vocab_parse(const uint8_t *file, size_t len, mmm_vocab_t **out, char *why,
                                size_t whylen)
{
    if (len < MMM_VOCAB_HEADER_BYTES || memcmp(file, k_vmagic, 8) != 0) {
        verr(why, whylen, "offset 0: bad magic (not an mmm vocabulary file)");
        return MMM_E_DECODE;
    }
    uint64_t n = get_be(file + 8, 8);
    if (n != len - MMM_VOCAB_HEADER_BYTES) {
        verr(why, whylen, "offset 8: payload length %llu but %zu bytes follow (truncated?)",
             (unsigned long long)n, len - MMM_VOCAB_HEADER_BYTES);
        return MMM_E_DECODE;
    }
    if (get_be(file + 16, 4) != mmm_crc32(0, file + MMM_VOCAB_HEADER_BYTES, (size_t)n)) {
        verr(why, whylen, "offset 16: checksum mismatch");
        return MMM_E_DECODE;
    }
    vscan_t s = {file + MMM_VOCAB_HEADER_BYTES, (size_t)n, 0};
    uint32_t hdr[8];
    for (int i = 0; i < 8; i++)
        if (!vs_u32(&s, &hdr[i])) {
            verr(why, whylen, "offset %zu: truncated header", s.off + MMM_VOCAB_HEADER_BYTES);
            return MMM_E_DECODE;
        }
    if (hdr[0] != MMM_VOCAB_VERSION) {
        verr(why, whylen, "offset 24: version %u, expected %u", hdr[0], MMM_VOCAB_VERSION);
        return MMM_E_DECODE;
    }
    uint32_t nnodes = hdr[3], nwords = hdr[4], npost = hdr[7];
    uint64_t need = (uint64_t)nnodes * (12 + VOC_D) + (uint64_t)nwords * 8 + 4 + (uint64_t)npost * 8;
    if (nnodes == 0 || nwords == 0 || nwords > nnodes || need != s.len - s.off) {
        verr(why, whylen, "offset 24: counts (nodes %u, words %u, postings %u) disagree with "
             "the payload size", nnodes, nwords, npost);
        return MMM_E_DECODE;
    }
    mmm_vocab_t *v = calloc(1, sizeof *v);
    if (!v)
        return MMM_E_NOMEM;
    v->k = hdr[1];
    v->levels = hdr[2];
    v->nnodes = nnodes;
    v->nwords = nwords;
    v->nimages = hdr[5];
    v->map_utime_crc = hdr[6];
    v->npost = npost;
    v->node_first = malloc((size_t)nnodes * 4);
    v->node_nchild = malloc((size_t)nnodes * 4);
    v->node_word = malloc((size_t)nnodes * 4);
    v->node_desc = malloc((size_t)nnodes * VOC_D);
    v->word_idf = malloc((size_t)nwords * 4);
    v->post_begin = malloc(((size_t)nwords + 1) * 4);
    v->post_image = malloc((size_t)(npost ? npost : 1) * 4);
    v->post_weight = malloc((size_t)(npost ? npost : 1) * 4);
    uint8_t *seen = calloc(nwords, 1);
    if (!v->node_first || !v->node_nchild || !v->node_word || !v->node_desc || !v->word_idf ||
        !v->post_begin || !v->post_image || !v->post_weight || !seen) {
        free(seen);
        mmm_vocab_free(v);
        return MMM_E_NOMEM;
    }
    size_t bad = 0;
    const char *what = NULL;
    for (uint32_t i = 0; i < nnodes && !what; i++) {
        size_t at = s.off;
        (void)vs_u32(&s, &v->node_first[i]);
        (void)vs_u32(&s, &v->node_nchild[i]);
        (void)vs_u32(&s, &v->node_word[i]);
        memcpy(v->node_desc + (size_t)i * VOC_D, s.p + s.off, VOC_D);
        s.off += VOC_D;
        uint32_t f = v->node_first[i], c = v->node_nchild[i], w = v->node_word[i];
        if (c > 0 && (f <= i || (uint64_t)f + c > nnodes))
            what = "child range out of order or out of range", bad = at;
        else if (c == 0 && (w >= nwords || seen[w]))
            what = "leaf word out of range or repeated", bad = at;
        else if (c == 0)
            seen[w] = 1;
    }
    for (uint32_t w = 0; w < nwords && !what; w++) {
        size_t at = s.off;
        (void)vs_f32(&s, &v->word_idf[w]);
        if (!seen[w])
            what = "word without a leaf", bad = at;
        else if (!isfinite(v->word_idf[w]) || v->word_idf[w] < 0)
            what = "bad idf", bad = at;
    }
    for (uint32_t w = 0; w <= nwords && !what; w++) {
        size_t at = s.off;
        (void)vs_u32(&s, &v->post_begin[w]);
        if ((w == 0 && v->post_begin[0] != 0) || (w > 0 && v->post_begin[w] < v->post_begin[w - 1]) ||
            v->post_begin[w] > npost || (w == nwords && v->post_begin[w] != npost))
            what = "inverted file offsets not ascending", bad = at;
    }
    for (uint32_t j = 0; j < npost && !what; j++) {
        size_t at = s.off;
        (void)vs_u32(&s, &v->post_image[j]);
        if (v->post_image[j] >= v->nimages)
            what = "posting image out of range", bad = at;
    }
    for (uint32_t j = 0; j < npost && !what; j++) {
        size_t at = s.off;
        (void)vs_f32(&s, &v->post_weight[j]);
        if (!isfinite(v->post_weight[j]) || v->post_weight[j] < 0)
            what = "bad posting weight", bad = at;
    }
    free(seen);
    if (what) {
        verr(why, whylen, "offset %zu: %s", bad + MMM_VOCAB_HEADER_BYTES, what);
        mmm_vocab_free(v);
        return MMM_E_DECODE;
    }
    *out = v;
    return MMM_OK;
}

mmm_status_t mmm_vocab_read(const char *path, mmm_vocab_t **out, char *err, size_t errlen)
{
    if (!path || !out)
        return MMM_E_INVAL;
    *out = NULL;
    uint8_t *buf = NULL;
    size_t len = 0;
    mmm_status_t st = mmm_file_read_all(path, SIZE_MAX, &buf, &len, err, errlen);
    if (st != MMM_OK)
        return st;
    char why[400];
    st = vocab_parse(buf, len, out, why, sizeof why);
    free(buf);
    if (st != MMM_OK)
        verr(err, errlen, "%s: %s", path, why);
    return st;
}
