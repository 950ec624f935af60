#include "mmm_map.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mmm_crc32.h"
#include "shim/mmm_cv_dnn.h" /* the CNN descriptor's limits (macros only) */
#include "shim/mmm_cv_orb.h" /* the ORB front end's limits (macros only) */

_Static_assert(MMM_MAP_CNN_LAYER_CHARS == MMM_CV_CNN_LAYER_CHARS,
               "the map's CNN layer name limit is the shim's");

static const uint8_t k_magic[8] = {'M', 'M', 'M', 'M', 'A', 'P', 0, 1};

static void seterr(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void seterr(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || !errlen)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

uint32_t mmm_map_class_bits(uint32_t nclasses)
{
    uint32_t b = 1;
    while (b < 32 && ((uint64_t)1 << b) < nclasses)
        b++;
    return b;
}

size_t mmm_map_packed_bytes(uint32_t count, uint32_t bits)
{
    return ((size_t)count * bits + 7) / 8;
}

void mmm_map_pack(const uint32_t *codes, uint32_t count, uint32_t bits, uint8_t *out)
{
    memset(out, 0, mmm_map_packed_bytes(count, bits));
    for (uint32_t k = 0; k < count; k++) {
        uint64_t bit = (uint64_t)k * bits;
        for (uint32_t j = 0; j < bits; j++, bit++)
            if ((codes[k] >> j) & 1u)
                out[bit >> 3] |= (uint8_t)(1u << (bit & 7));
    }
}

uint32_t mmm_map_unpack(const uint8_t *packed, uint32_t k, uint32_t bits)
{
    uint32_t v = 0;
    uint64_t bit = (uint64_t)k * bits;
    for (uint32_t j = 0; j < bits; j++, bit++)
        v |= (uint32_t)((packed[bit >> 3] >> (bit & 7)) & 1u) << j;
    return v;
}

mmm_status_t mmm_map_check(const mmm_msg_map_t *m, char *err, size_t errlen)
{
    if (!m)
        return MMM_E_INVAL;
    if (m->nimages < 0 || m->nclasses < 0 || m->nentries < 0 || m->ninv < 0 || m->ndesc < 0 ||
        m->nproto < 0 || m->proto_dim < 0 || m->packed_bytes < 0 || m->ndesc_image < 0 ||
        m->nproto_image < 0 || m->nbg_desc < 0 || m->nbg_proto < 0 || m->proto_qdim < 0 ||
        m->nproto_qscale < 0) {
        seterr(err, errlen, "negative count");
        return MMM_E_DECODE;
    }
    /* the ORB front end: the ranges mmm_cv_orbpre_create accepts, where 0 means the default
     * for tiles, gamma and step (mmm_cv_orbpre_params_make) */
    if (m->orb_pre_mode < 0 || m->orb_pre_mode > MMM_CV_ORBPRE_PATCHNORM ||
        !(m->orb_clahe_clip >= 0 && m->orb_clahe_clip <= 1000) || m->orb_clahe_tiles < 0 ||
        m->orb_clahe_tiles > 64 ||
        !(m->orb_gamma == 0 || (m->orb_gamma >= 0.05 && m->orb_gamma <= 20)) ||
        (m->orb_grid_width_px != 0 &&
         (m->orb_grid_width_px < (int32_t)MMM_CV_ORBPRE_GRID_MIN_PX ||
          m->orb_grid_width_px > (int32_t)MMM_CV_ORBPRE_GRID_MAX_PX)) ||
        m->orb_grid_step_px < 0 || m->orb_grid_step_px > (int32_t)MMM_CV_ORBPRE_STEP_MAX_PX) {
        seterr(err, errlen, "ORB front end out of range (mode %d, clip %g, tiles %d, gamma %g, "
               "grid width %d, step %d)", m->orb_pre_mode, m->orb_clahe_clip,
               m->orb_clahe_tiles, m->orb_gamma, m->orb_grid_width_px, m->orb_grid_step_px);
        return MMM_E_DECODE;
    }
    /* the prototypes' CNN descriptor: unknown ("" and zeros) or a plausible one */
    int cnn_known = m->cnn_layer && m->cnn_layer[0];
    if (cnn_known && strlen(m->cnn_layer) >= MMM_MAP_CNN_LAYER_CHARS) {
        seterr(err, errlen, "CNN layer name longer than %d characters",
               MMM_MAP_CNN_LAYER_CHARS - 1);
        return MMM_E_DECODE;
    }
    if (cnn_known ? (m->cnn_input_px < 32 || m->cnn_input_px > 1024 || m->cnn_input_px % 32 ||
                     m->cnn_pool < 0 ||
                     (m->cnn_pool & ~MMM_MAP_CNN_POOL_CONTEXT) > (int32_t)MMM_CV_CNN_POOL_MAX ||
                     m->cnn_grid < 1 || m->cnn_grid > (int32_t)MMM_CV_CNN_MAX_GRID)
                  : (m->cnn_input_px || m->cnn_pool || m->cnn_grid)) {
        seterr(err, errlen, "CNN descriptor out of range (layer '%s', input %d, pool %d, "
               "grid %d)", m->cnn_layer ? m->cnn_layer : "", m->cnn_input_px, m->cnn_pool,
               m->cnn_grid);
        return MMM_E_DECODE;
    }
    if (m->nentries > 0 && m->nclasses == 0) {
        /* else class_bits is unchecked and unpacking the codes reads past packed_classes */
        seterr(err, errlen, "%d entries but no classes", m->nentries);
        return MMM_E_DECODE;
    }
    if (m->nclasses > 0 && (uint32_t)m->class_bits != mmm_map_class_bits((uint32_t)m->nclasses)) {
        seterr(err, errlen, "class_bits %d does not match %d classes", m->class_bits, m->nclasses);
        return MMM_E_DECODE;
    }
    if ((size_t)m->packed_bytes !=
        mmm_map_packed_bytes((uint32_t)m->nentries, (uint32_t)(m->class_bits > 0 ? m->class_bits : 1))) {
        seterr(err, errlen, "packed_bytes %d does not hold %d entries", m->packed_bytes, m->nentries);
        return MMM_E_DECODE;
    }
    int64_t sum = 0;
    for (int32_t i = 0; i < m->nimages; i++) {
        if (m->image_nentries[i] < 0) {
            seterr(err, errlen, "image %d: negative entry count", i);
            return MMM_E_DECODE;
        }
        sum += m->image_nentries[i];
    }
    if (sum != m->nentries) {
        seterr(err, errlen, "images hold %lld entries, nentries is %d", (long long)sum, m->nentries);
        return MMM_E_DECODE;
    }
    for (int32_t k = 0; k < m->nentries; k++) {
        uint32_t c = mmm_map_unpack(m->packed_classes, (uint32_t)k, (uint32_t)m->class_bits);
        if (c >= (uint32_t)m->nclasses) {
            seterr(err, errlen, "entry %d: class code %u >= %d classes", k, c, m->nclasses);
            return MMM_E_DECODE;
        }
    }
    sum = 0;
    for (int32_t c = 0; c < m->nclasses; c++) {
        if (m->class_nimages[c] < 0 || m->class_ndesc[c] < 0) {
            seterr(err, errlen, "class %d: negative count", c);
            return MMM_E_DECODE;
        }
        sum += m->class_nimages[c];
    }
    if (sum != m->ninv) {
        seterr(err, errlen, "inverted file lists %lld images, ninv is %d", (long long)sum, m->ninv);
        return MMM_E_DECODE;
    }
    for (int32_t k = 0; k < m->ninv; k++)
        if (m->inv_images[k] < 0 || m->inv_images[k] >= m->nimages) {
            seterr(err, errlen, "inverted file entry %d: image %d out of range", k, m->inv_images[k]);
            return MMM_E_DECODE;
        }
    sum = 0;
    for (int32_t c = 0; c < m->nclasses; c++)
        sum += m->class_ndesc[c];
    if (sum != m->ndesc) {
        seterr(err, errlen, "classes hold %lld descriptors, ndesc is %d", (long long)sum, m->ndesc);
        return MMM_E_DECODE;
    }
    if (m->ndesc_image != 0 && m->ndesc_image != m->ndesc) {
        seterr(err, errlen, "%d descriptor images for %d descriptors", m->ndesc_image, m->ndesc);
        return MMM_E_DECODE;
    }
    for (int32_t k = 0; k < m->ndesc_image; k++)
        if (m->desc_image[k] < 0 || m->desc_image[k] >= m->nimages) {
            seterr(err, errlen, "descriptor %d: image %d out of range", k, m->desc_image[k]);
            return MMM_E_DECODE;
        }
    for (int32_t k = 0; k < m->nproto; k++)
        if (m->proto_class[k] < 0 || m->proto_class[k] >= m->nclasses) {
            seterr(err, errlen, "prototype %d: class %d out of range", k, m->proto_class[k]);
            return MMM_E_DECODE;
        }
    if (m->nproto_image != 0 && m->nproto_image != m->nproto) {
        seterr(err, errlen, "%d prototype images for %d prototypes", m->nproto_image, m->nproto);
        return MMM_E_DECODE;
    }
    for (int32_t k = 0; k < m->nproto_image; k++)
        if (m->proto_image[k] < 0 || m->proto_image[k] >= m->nimages) {
            seterr(err, errlen, "prototype %d: image %d out of range", k, m->proto_image[k]);
            return MMM_E_DECODE;
        }
    if (m->nbg_proto > 0 && m->proto_dim == 0 && m->proto_qdim == 0) {
        seterr(err, errlen, "%d background prototypes of dimension 0", m->nbg_proto);
        return MMM_E_DECODE;
    }
    /* int8 prototypes: as encoded (proto_dim 0, a scale per prototype) or as loaded / to be
     * written (the floats of proto_qdim dimensions, which the writer quantises) */
    if (m->proto_qdim == 0 && m->nproto_qscale != 0) {
        seterr(err, errlen, "%d prototype scales without int8 prototypes", m->nproto_qscale);
        return MMM_E_DECODE;
    }
    if (m->proto_qdim > 0 && m->proto_dim != 0 && m->proto_dim != m->proto_qdim) {
        seterr(err, errlen, "int8 prototypes of dimension %d beside float ones of %d",
               m->proto_qdim, m->proto_dim);
        return MMM_E_DECODE;
    }
    if (m->proto_qdim > 0 && m->proto_dim == 0) {
        if ((int64_t)m->nproto_qscale != (int64_t)m->nproto + m->nbg_proto) {
            seterr(err, errlen, "%d prototype scales for %d + %d int8 prototypes",
                   m->nproto_qscale, m->nproto, m->nbg_proto);
            return MMM_E_DECODE;
        }
        for (int32_t k = 0; k < m->nproto_qscale; k++)
            if (!(m->proto_qscale[k] >= 0 && m->proto_qscale[k] < 1e30f)) {
                seterr(err, errlen, "prototype %d: scale %g out of range", k,
                       (double)m->proto_qscale[k]);
                return MMM_E_DECODE;
            }
    }
    return MMM_OK;
}

static void put_be(uint8_t *p, uint64_t v, int n)
{
    for (int i = n - 1; i >= 0; i--, v >>= 8)
        p[i] = (uint8_t)v;
}

static uint64_t get_be(const uint8_t *p, int n)
{
    uint64_t v = 0;
    for (int i = 0; i < n; i++)
        v = (v << 8) | p[i];
    return v;
}


/* A shallow copy whose strings are never NULL (LCM's encoder calls strlen on them): a writer
 * that left cnn_layer unset (calloc) means "unknown", written as "". */
static mmm_msg_map_t map_strings_set(const mmm_msg_map_t *m)
{
    static char empty[1] = "";
    mmm_msg_map_t c = *m;
    if (!c.cnn_layer)
        c.cnn_layer = empty;
    return c;
}

/* The arrays the encoded form needs beyond the caller's map: row pointers for the int8
 * fields (LCM's encoder reads a pointer per row even for empty rows) and, when the map asks for
 * int8 prototypes (proto_qdim > 0 with float rows), the quantised rows and their scales. */
typedef struct map_qbuf {
    int8_t **rows;  /**< nproto + nbg_proto row pointers (class rows, then background) */
    int8_t *q;      /**< (nproto + nbg_proto) * proto_qdim, or NULL */
    float *scale;   /**< nproto + nbg_proto, or NULL */
    float **frows;  /**< nproto + nbg_proto empty float rows (proto_dim 0), or NULL */
} map_qbuf_t;

static void map_qbuf_free(map_qbuf_t *b)
{
    free(b->rows);
    free(b->q);
    free(b->scale);
    free(b->frows);
    memset(b, 0, sizeof *b);
}

/* v ~ scale * q, q in [-127, 127], scale = max |v| / 127 (0 for a zero row) */
static float map_quantize_row(const float *v, int32_t dim, int8_t *q)
{
    float amax = 0;
    for (int32_t i = 0; i < dim; i++) {
        float a = v[i] < 0 ? -v[i] : v[i];
        if (a > amax)
            amax = a;
    }
    if (!(amax > 0) || !(amax < 1e30f)) {
        memset(q, 0, (size_t)dim);
        return 0;
    }
    const float inv = 127.0f / amax;
    for (int32_t i = 0; i < dim; i++) {
        long r = lrintf(v[i] * inv);
        q[i] = (int8_t)(r > 127 ? 127 : r < -127 ? -127 : r);
    }
    return amax / 127.0f;
}

/* *out := the map as encoded: m's fields, with the int8 prototypes made from the float rows
 * when m->proto_qdim > 0 and m->proto_dim == proto_qdim (then proto_dim 0 in *out). */
static mmm_status_t map_file_form(const mmm_msg_map_t *m, mmm_msg_map_t *out, map_qbuf_t *b)
{
    memset(b, 0, sizeof *b);
    *out = map_strings_set(m);
    if (m->proto_qdim > 0 && m->proto_dim == 0)
        return MMM_OK; /* already as encoded: the caller's int8 rows and scales */
    const size_t n = (size_t)(m->nproto > 0 ? m->nproto : 0) +
                     (size_t)(m->nbg_proto > 0 ? m->nbg_proto : 0);
    const int quant = m->proto_qdim > 0 && m->proto_dim == m->proto_qdim;
    const size_t dim = quant ? (size_t)m->proto_qdim : 0;
    b->rows = malloc((n + 1) * sizeof *b->rows);
    b->q = quant ? malloc(n * dim + 1) : NULL;
    b->scale = quant ? malloc((n + 1) * sizeof *b->scale) : NULL;
    b->frows = quant ? malloc((n + 1) * sizeof *b->frows) : NULL;
    if (!b->rows || (quant && (!b->q || !b->scale || !b->frows))) {
        map_qbuf_free(b);
        return MMM_E_NOMEM;
    }
    static int8_t empty_q[1];
    static float empty_f[1];
    for (size_t k = 0; k < n; k++) {
        b->rows[k] = quant ? b->q + k * dim : empty_q;
        if (quant) {
            const float *v = k < (size_t)m->nproto ? m->proto[k] : m->bg_proto[k - (size_t)m->nproto];
            b->scale[k] = map_quantize_row(v, (int32_t)dim, b->rows[k]);
            b->frows[k] = empty_f;
        }
    }
    out->proto_q = b->rows;
    out->bg_proto_q = b->rows + (m->nproto > 0 ? m->nproto : 0);
    if (quant) {
        out->proto_dim = 0;
        out->proto = b->frows;
        out->bg_proto = b->frows + (m->nproto > 0 ? m->nproto : 0);
        out->nproto_qscale = (int32_t)n;
        out->proto_qscale = b->scale;
    } else if (m->proto_qdim == 0) {
        out->nproto_qscale = 0;
    }
    return MMM_OK;
}

size_t mmm_map_file_bytes(const mmm_msg_map_t *m)
{
    mmm_msg_map_t c;
    map_qbuf_t b;
    if (map_file_form(m, &c, &b) != MMM_OK)
        return 0;
    size_t n = MMM_MAP_HEADER_BYTES + (size_t)mmm_msg_map_t_encoded_size(&c);
    map_qbuf_free(&b);
    return n;
}

mmm_status_t mmm_map_write(const char *path, const mmm_msg_map_t *m_in, char *err,
                           size_t errlen)
{
    if (!path || !m_in)
        return MMM_E_INVAL;
    char why[256];
    if (mmm_map_check(m_in, why, sizeof why) != MMM_OK) {
        seterr(err, errlen, "%s: refusing to write an inconsistent map: %s", path, why);
        return MMM_E_DECODE;
    }
    mmm_msg_map_t mc;
    map_qbuf_t qb;
    if (map_file_form(m_in, &mc, &qb) != MMM_OK)
        return MMM_E_NOMEM;
    const mmm_msg_map_t *m = &mc; /* checked above: the quantiser's scales are valid */
    int n = mmm_msg_map_t_encoded_size(m);
    uint8_t *buf = malloc((size_t)n + MMM_MAP_HEADER_BYTES);
    if (!buf) {
        map_qbuf_free(&qb);
        return MMM_E_NOMEM;
    }
    int enc = mmm_msg_map_t_encode(buf + MMM_MAP_HEADER_BYTES, 0, n, m);
    map_qbuf_free(&qb);
    if (enc != n) {
        free(buf);
        seterr(err, errlen, "%s: encode failed", path);
        return MMM_E_DECODE;
    }
    memcpy(buf, k_magic, 8);
    put_be(buf + 8, (uint64_t)n, 8);
    put_be(buf + 16, mmm_crc32(0, buf + MMM_MAP_HEADER_BYTES, (size_t)n), 4);
    put_be(buf + 20, 0, 4);
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        free(buf);
        seterr(err, errlen, "%s: cannot create: %s", tmp, strerror(errno));
        return MMM_E_IO;
    }
    size_t total = (size_t)n + MMM_MAP_HEADER_BYTES;
    int ok = fwrite(buf, 1, total, f) == total;
    ok = (fflush(f) == 0) && ok;
    ok = (fsync(fileno(f)) == 0) && ok;
    ok = (fclose(f) == 0) && ok;
    free(buf);
    if (!ok || rename(tmp, path) != 0) {
        seterr(err, errlen, "%s: write failed: %s", path, strerror(errno));
        remove(tmp);
        return MMM_E_IO;
    }
    return MMM_OK;
}

void mmm_map_free(mmm_map_t *map)
{
    if (!map)
        return;
    mmm_msg_map_t_decode_cleanup(&map->m);
    free(map->entry_begin);
    free(map->entry_class);
    free(map->inv_begin);
    free(map->desc_begin);
    free(map);
}

mmm_status_t mmm_file_read_all(const char *path, size_t max_len, uint8_t **out, size_t *out_len,
                               char *err, size_t errlen)
{
    if (!path || !out || !out_len)
        return MMM_E_INVAL;
    *out = NULL;
    *out_len = 0;
    FILE *f = fopen(path, "rb");
    if (!f) {
        seterr(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return MMM_E_IO;
    }
    size_t cap = 1 << 16, len = 0;
    uint8_t *buf = malloc(cap);
    mmm_status_t st = buf ? MMM_OK : MMM_E_NOMEM;
    while (st == MMM_OK) {
        len += fread(buf + len, 1, cap - len, f);
        if (len < cap)
            break;
        if (len > max_len) {
            seterr(err, errlen, "%s: longer than %zu bytes", path, max_len);
            st = MMM_E_DECODE;
            break;
        }
        uint8_t *nb = realloc(buf, cap * 2);
        if (!nb) {
            st = MMM_E_NOMEM;
            break;
        }
        buf = nb;
        cap *= 2;
    }
    if (st == MMM_OK && ferror(f)) {
        seterr(err, errlen, "%s: read error", path);
        st = MMM_E_IO;
    }
    if (st == MMM_OK && len > max_len) {
        seterr(err, errlen, "%s: longer than %zu bytes", path, max_len);
        st = MMM_E_DECODE;
    }
    fclose(f);
    if (st != MMM_OK) {
        free(buf);
        return st;
    }
    *out = buf;
    *out_len = len;
    return MMM_OK;
}

mmm_status_t mmm_map_read(const char *path, mmm_map_t **out, char *err, size_t errlen)
{
    if (!path || !out)
        return MMM_E_INVAL;
    *out = NULL;
    uint8_t *buf = NULL;
    size_t len = 0;
    /* larger than any valid map (the header caps the payload at 2^31 bytes) */
    mmm_status_t st = mmm_file_read_all(path, ((size_t)1 << 31) + MMM_MAP_HEADER_BYTES, &buf,
                                        &len, err, errlen);
    if (st != MMM_OK)
        return st;
    char why[400];
    st = mmm_map_parse(buf, len, out, why, sizeof why);
    free(buf);
    if (st != MMM_OK)
        seterr(err, errlen, "%s: %s", path, why);
    return st;
}

/* Walk the LCM encoding of map_t (layout of lcmtypes/map_t.lcm, big-endian, after the 8-byte
 * fingerprint) and check every array count against the bytes that remain, so the generated
 * decoder never allocates for counts the payload cannot hold. Returns the failing offset in
 * *bad_off (payload-relative). */
typedef struct scan {
    const uint8_t *p;
    size_t len, off;
    int ok;
} scan_t;

static void sc_skip(scan_t *s, uint64_t bytes)
{
    if (!s->ok || bytes > s->len - s->off)
        s->ok = 0;
    else
        s->off += (size_t)bytes;
}

static int64_t sc_count(scan_t *s)
{
    if (!s->ok || s->len - s->off < 4) {
        s->ok = 0;
        return 0;
    }
    int32_t v = (int32_t)get_be(s->p + s->off, 4);
    s->off += 4;
    if (v < 0)
        s->ok = 0;
    return v;
}

/* Payload offsets of map_t's main count fields, recorded by map_prescan so that an
 * inconsistency found after the decode can name where the counts lie in the file. */
typedef struct map_counts_at {
    size_t nimages, nclasses, nentries, ninv, ndesc, nproto, nbg_proto, proto_qdim;
} map_counts_at_t;

static int map_prescan(const uint8_t *p, size_t len, size_t *bad_off, map_counts_at_t *at)
{
    scan_t s = {p, len, 0, 1};
    sc_skip(&s, 8 + 8 + 4 + 4 + 4 + 8 + 8); /* fingerprint .. spacing_m */
    at->nimages = s.off;
    int64_t ni = sc_count(&s);
    sc_skip(&s, (uint64_t)ni * (8 + 8 + 8 + 8 + 4));
    at->nclasses = s.off;
    int64_t nc = sc_count(&s);
    sc_skip(&s, 4); /* class_bits */
    at->nentries = s.off;
    int64_t ne = sc_count(&s);
    int64_t pb = sc_count(&s);
    sc_skip(&s, (uint64_t)pb);
    sc_skip(&s, (uint64_t)ne * 8);
    sc_skip(&s, (uint64_t)nc * 8);
    at->ninv = s.off;
    int64_t ninv = sc_count(&s);
    sc_skip(&s, (uint64_t)ninv * 4);
    sc_skip(&s, (uint64_t)nc * 4);
    at->ndesc = s.off;
    int64_t nd = sc_count(&s);
    sc_skip(&s, (uint64_t)nd * 32);
    int64_t ndi = sc_count(&s);
    sc_skip(&s, (uint64_t)ndi * 4);
    int64_t dim = sc_count(&s);
    at->nproto = s.off;
    int64_t np = sc_count(&s);
    sc_skip(&s, (uint64_t)np * 4);
    sc_skip(&s, (uint64_t)np * (uint64_t)dim * 4);
    int64_t npi = sc_count(&s);
    sc_skip(&s, (uint64_t)npi * 4);
    sc_skip(&s, 4 + 8 + 4 + 8 + 4 + 4); /* orb_pre_mode .. orb_grid_step_px */
    /* cnn_layer: LCM writes length (with the NUL), bytes, NUL; its decoder checks none of it */
    int64_t sl = sc_count(&s);
    if (s.ok && (sl < 1 || sl > MMM_MAP_CNN_LAYER_CHARS || (uint64_t)sl > s.len - s.off ||
                 s.p[s.off + (size_t)sl - 1] != 0 || memchr(s.p + s.off, 0, (size_t)sl) !=
                                                        s.p + s.off + (size_t)sl - 1))
        s.ok = 0;
    sc_skip(&s, (uint64_t)sl);
    sc_skip(&s, 4 + 4 + 4); /* cnn_input_px, cnn_pool, cnn_grid */
    int64_t nbg = sc_count(&s);
    sc_skip(&s, (uint64_t)nbg * 32);
    at->nbg_proto = s.off; /* format 6 */
    int64_t nbgp = sc_count(&s);
    /* with dim 0 its rows hold no float, but the decoder still allocates a pointer a row: no
     * valid map has more of them than bytes follow (their int8 rows, or none at all) */
    if (s.ok && dim == 0 && (uint64_t)nbgp > s.len - s.off)
        s.ok = 0;
    sc_skip(&s, (uint64_t)nbgp * (uint64_t)dim * 4);
    at->proto_qdim = s.off; /* format 7 */
    int64_t qdim = sc_count(&s);
    sc_skip(&s, (uint64_t)(np + nbgp) * (uint64_t)qdim);
    int64_t nqs = sc_count(&s);
    sc_skip(&s, (uint64_t)nqs * 4);
    *bad_off = s.off;
    return s.ok && s.off == len;
}

mmm_status_t mmm_map_parse(const uint8_t *file, size_t len, mmm_map_t **out, char *err,
                           size_t errlen)
{
    if (!file || !out)
        return MMM_E_INVAL;
    *out = NULL;
    if (len < MMM_MAP_HEADER_BYTES) {
        seterr(err, errlen, "truncated at offset %zu: the header needs %d bytes", len,
               MMM_MAP_HEADER_BYTES);
        return MMM_E_DECODE;
    }
    const uint8_t *hdr = file;
    if (memcmp(hdr, k_magic, 8) != 0) {
        seterr(err, errlen, "offset 0: not an mmm map file (bad magic)");
        return MMM_E_DECODE;
    }
    uint64_t n = get_be(hdr + 8, 8);
    uint32_t crc = (uint32_t)get_be(hdr + 16, 4);
    if (n > ((uint64_t)1 << 31)) {
        seterr(err, errlen, "offset 8: payload length %llu is implausible", (unsigned long long)n);
        return MMM_E_DECODE;
    }
    size_t got = len - MMM_MAP_HEADER_BYTES;
    if (got != n) {
        if (got < n)
            seterr(err, errlen, "truncated at offset %zu: header promises %llu payload bytes", len,
                   (unsigned long long)n);
        else
            seterr(err, errlen, "offset %llu: trailing bytes after the payload",
                   (unsigned long long)(n + MMM_MAP_HEADER_BYTES));
        return MMM_E_DECODE;
    }
    const uint8_t *buf = file + MMM_MAP_HEADER_BYTES;
    if (mmm_crc32(0, buf, (size_t)n) != crc) {
        seterr(err, errlen, "offset %d: checksum mismatch (corrupt file)", MMM_MAP_HEADER_BYTES);
        return MMM_E_DECODE;
    }
    /* formats 5 and 6: format 7's encoding without its last counts (nbg_proto; proto_qdim
     * and nproto_qscale), under other fingerprints: read a copy with this build's fingerprint
     * and those counts appended as 0 */
    uint8_t *up = NULL;
    const size_t n_file = (size_t)n;
    int32_t want_version = MMM_MAP_FORMAT_VERSION;
    const uint64_t fp = n >= 8 ? get_be(buf, 8) : 0;
    if (fp == MMM_MAP_FORMAT5_FINGERPRINT || fp == MMM_MAP_FORMAT6_FINGERPRINT) {
        const size_t add = fp == MMM_MAP_FORMAT5_FINGERPRINT ? 12 : 8;
        up = malloc((size_t)n + add);
        if (!up)
            return MMM_E_NOMEM;
        memcpy(up, buf, (size_t)n);
        put_be(up, (uint64_t)__mmm_msg_map_t_get_hash(), 8);
        memset(up + n, 0, add);
        buf = up;
        n += add;
        want_version = fp == MMM_MAP_FORMAT5_FINGERPRINT ? 5 : 6;
    }
    if (n >= 8 && get_be(buf, 8) != (uint64_t)__mmm_msg_map_t_get_hash()) {
        /* every format so far starts fingerprint, utime_created, format_version: name an
         * older map's version, so the user knows to rebuild it rather than suspect the file */
        int64_t v = n >= 20 ? (int32_t)get_be(buf + 16, 4) : 0;
        if (v >= 1 && v < MMM_MAP_FORMAT_VERSION)
            seterr(err, errlen, "offset %d: payload is not an mmm_msg.map_t of this build "
                   "(fingerprint %016llx; the version field reads %d: a map of an older format? "
                   "this build reads formats %d to %d: rebuild the map with mmm-segment)",
                   MMM_MAP_HEADER_BYTES, (unsigned long long)get_be(buf, 8), (int)v,
                   MMM_MAP_FORMAT_OLDEST_READ, MMM_MAP_FORMAT_VERSION);
        else
            seterr(err, errlen, "offset %d: payload is not an mmm_msg.map_t (foreign LCM type, "
                   "fingerprint %016llx)", MMM_MAP_HEADER_BYTES,
                   (unsigned long long)get_be(buf, 8));
        return MMM_E_DECODE; /* up is NULL: a format-5/6 copy carries this build's fingerprint */
    }
    size_t bad_off = 0;
    map_counts_at_t at;
    if (!map_prescan(buf, (size_t)n, &bad_off, &at)) {
        free(up);
        if (bad_off > n_file) /* in the counts appended to a format-5/6 payload */
            bad_off = n_file;
        seterr(err, errlen, "offset %zu: payload is not a well-formed mmm_msg.map_t (a count "
               "exceeds the bytes that follow, or trailing bytes)", MMM_MAP_HEADER_BYTES + bad_off);
        return MMM_E_DECODE;
    }
    mmm_map_t *map = calloc(1, sizeof *map);
    if (!map) {
        free(up);
        return MMM_E_NOMEM;
    }
    int dec = mmm_msg_map_t_decode(buf, 0, (int)n, &map->m);
    free(up);
    buf = up = NULL;
    if (dec != (int)n) {
        if (dec >= 0)
            mmm_msg_map_t_decode_cleanup(&map->m);
        free(map);
        seterr(err, errlen, "offset %d: payload is not an mmm_msg.map_t (foreign type or "
               "corrupt encoding)", MMM_MAP_HEADER_BYTES);
        return MMM_E_DECODE;
    }
    char why[256];
    if (mmm_map_check(&map->m, why, sizeof why) != MMM_OK) {
        mmm_map_free(map);
        const size_t h = MMM_MAP_HEADER_BYTES;
        /* the counts this format has: nbg_proto from format 6, proto_qdim from format 7 */
        char ver[24] = "", tail[64] = "";
        if (want_version < MMM_MAP_FORMAT_VERSION)
            snprintf(ver, sizeof ver, " (format %d)", (int)want_version);
        if (want_version >= 7)
            snprintf(tail, sizeof tail, ", nbg_proto %zu, proto_qdim %zu", h + at.nbg_proto,
                     h + at.proto_qdim);
        else if (want_version == 6)
            snprintf(tail, sizeof tail, ", nbg_proto %zu", h + at.nbg_proto);
        seterr(err, errlen, "inconsistent map%s: %s (count fields at offsets: nimages %zu, "
               "nclasses %zu, nentries %zu, ninv %zu, ndesc %zu, nproto %zu%s)", ver, why,
               h + at.nimages, h + at.nclasses, h + at.nentries, h + at.ninv, h + at.ndesc,
               h + at.nproto, tail);
        return MMM_E_DECODE;
    }
    if (map->m.format_version != want_version) {
        int v = map->m.format_version;
        mmm_map_free(map);
        if (want_version < MMM_MAP_FORMAT_VERSION)
            seterr(err, errlen, "map format version %d in a format-%d encoding", v,
                   (int)want_version);
        else
            seterr(err, errlen, "map format version %d, this build reads %d", v,
                   MMM_MAP_FORMAT_VERSION);
        return MMM_E_DECODE;
    }
    if (map->m.proto_qdim > 0) { /* int8 prototypes: expanded into the float rows */
        mmm_msg_map_t *w = &map->m;
        const int32_t dim = w->proto_qdim;
        for (int32_t k = 0; k < w->nproto + w->nbg_proto; k++) {
            float **row = k < w->nproto ? &w->proto[k] : &w->bg_proto[k - w->nproto];
            const int8_t *q = k < w->nproto ? w->proto_q[k] : w->bg_proto_q[k - w->nproto];
            float *v = malloc((size_t)dim * sizeof *v);
            if (!v) {
                mmm_map_free(map);
                return MMM_E_NOMEM;
            }
            const float sc = w->proto_qscale[k];
            for (int32_t i = 0; i < dim; i++)
                v[i] = sc * (float)q[i];
            free(*row); /* the decoder's empty row */
            *row = v;
        }
        w->proto_dim = dim;
    }
    const mmm_msg_map_t *m = &map->m;
    map->entry_begin = malloc(sizeof(uint32_t) * ((size_t)m->nimages + 1));
    map->entry_class = malloc(sizeof(uint32_t) * ((size_t)m->nentries + 1));
    map->inv_begin = malloc(sizeof(uint32_t) * ((size_t)m->nclasses + 1));
    map->desc_begin = malloc(sizeof(uint32_t) * ((size_t)m->nclasses + 1));
    if (!map->entry_begin || !map->entry_class || !map->inv_begin || !map->desc_begin) {
        mmm_map_free(map);
        return MMM_E_NOMEM;
    }
    map->entry_begin[0] = 0;
    for (int32_t i = 0; i < m->nimages; i++)
        map->entry_begin[i + 1] = map->entry_begin[i] + (uint32_t)m->image_nentries[i];
    for (int32_t k = 0; k < m->nentries; k++)
        map->entry_class[k] = mmm_map_unpack(m->packed_classes, (uint32_t)k, (uint32_t)m->class_bits);
    map->inv_begin[0] = map->desc_begin[0] = 0;
    for (int32_t c = 0; c < m->nclasses; c++) {
        map->inv_begin[c + 1] = map->inv_begin[c] + (uint32_t)m->class_nimages[c];
        map->desc_begin[c + 1] = map->desc_begin[c] + (uint32_t)m->class_ndesc[c];
    }
    *out = map;
    return MMM_OK;
}
