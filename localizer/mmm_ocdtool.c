/* mmm_ocdtool.c - the MMM-OCD detector files and their set-up (see mmm_ocdtool.h). */
#include "mmm_ocdtool.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_crc32.h"

#define OT_MAX_CFG_BYTES (1u << 20)
#define OT_MAX_WEIGHTS_BYTES ((size_t)1 << 30)

static void ot_err(char *err, size_t n, const char *fmt, ...)
{
    if (!err || n == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, n, fmt, ap);
    va_end(ap);
}

static double ot_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

/* ---- cfg ------------------------------------------------------------------------------ */

static int ot_u32(const char *v, uint32_t lo, uint32_t hi, uint32_t *out)
{
    char *e;
    unsigned long x = strtoul(v, &e, 10);
    while (*e == ' ' || *e == '\t' || *e == '\r')
        e++;
    if (e == v || *e || x < lo || x > hi)
        return 0;
    *out = (uint32_t)x;
    return 1;
}

/* the tie line: "# mmm-ocd map_crc=XXXXXXXX weights_crc=XXXXXXXX classes=C input=N" */
static int ot_parse_tag(const char *line, mmm_ot_cfg_t *c)
{
    unsigned a = 0, b = 0, k = 0, n = 0;
    if (strncmp(line, MMM_OT_TAG " ", sizeof MMM_OT_TAG) != 0)
        return 0;
    if (sscanf(line + sizeof MMM_OT_TAG, "map_crc=%8x weights_crc=%8x classes=%u input=%u", &a,
               &b, &k, &n) != 4)
        return -1;
    c->map_crc = a;
    c->weights_crc = b;
    c->classes = k;
    c->input_px = n;
    return 1;
}

mmm_status_t mmm_ot_cfg_parse(const char *text, size_t len, mmm_ot_cfg_t *out, char *err,
                              size_t errlen)
{
    if (!text || !out)
        return MMM_E_INVAL;
    memset(out, 0, sizeof *out);
    int cur = -2; /* -2 before any section, -1 = [net], else layer index */
    uint32_t lineno = 0;
    size_t p = 0;
    char line[512];
    while (p < len) {
        size_t q = p;
        while (q < len && text[q] != '\n')
            q++;
        lineno++;
        size_t n = q - p < sizeof line - 1 ? q - p : sizeof line - 1;
        memcpy(line, text + p, n);
        line[n] = '\0';
        p = q + 1;
        /* strip CR and blanks at the ends */
        while (n > 0 && (line[n - 1] == '\r' || line[n - 1] == ' ' || line[n - 1] == '\t'))
            line[--n] = '\0';
        char *s = line;
        while (*s == ' ' || *s == '\t')
            s++;
        if (lineno == 1) {
            int t = ot_parse_tag(s, out);
            if (t < 0) {
                ot_err(err, errlen, "line 1: malformed '%s' line", MMM_OT_TAG);
                return MMM_E_DECODE;
            }
            out->tagged = t;
        }
        if (*s == '\0' || *s == '#' || *s == ';')
            continue;
        if (*s == '[') {
            char *e = strchr(s, ']');
            if (!e) {
                ot_err(err, errlen, "line %u: unterminated section header", lineno);
                return MMM_E_DECODE;
            }
            *e = '\0';
            const char *name = s + 1;
            if (!strcmp(name, "net") || !strcmp(name, "network")) {
                if (cur != -2) {
                    ot_err(err, errlen, "line %u: [net] must come first", lineno);
                    return MMM_E_DECODE;
                }
                cur = -1;
                continue;
            }
            if (cur == -2) {
                ot_err(err, errlen, "line %u: no [net] section first", lineno);
                return MMM_E_DECODE;
            }
            if (out->nlayers >= MMM_OT_MAX_LAYERS) {
                ot_err(err, errlen, "line %u: more than %u layers", lineno, MMM_OT_MAX_LAYERS);
                return MMM_E_DECODE;
            }
            mmm_ot_layer_t *L = &out->layer[out->nlayers];
            memset(L, 0, sizeof *L);
            L->line = lineno;
            L->size = 1;
            if (!strcmp(name, "convolutional"))
                L->kind = MMM_OT_CONV;
            else if (!strcmp(name, "maxpool"))
                L->kind = MMM_OT_MAXPOOL;
            else if (!strcmp(name, "yolo"))
                L->kind = MMM_OT_YOLO;
            else if (!strcmp(name, "route"))
                L->kind = MMM_OT_ROUTE;
            else if (!strcmp(name, "upsample"))
                L->kind = MMM_OT_UPSAMPLE;
            else {
                ot_err(err, errlen, "line %u: section [%s] is not supported", lineno, name);
                return MMM_E_DECODE;
            }
            cur = (int)out->nlayers++;
            continue;
        }
        char *eq = strchr(s, '=');
        if (!eq || cur == -2) {
            ot_err(err, errlen, "line %u: expected key=value", lineno);
            return MMM_E_DECODE;
        }
        char *ke = eq;
        while (ke > s && (ke[-1] == ' ' || ke[-1] == '\t'))
            ke--;
        *ke = '\0';
        char *v = eq + 1;
        while (*v == ' ' || *v == '\t')
            v++;
        int ok = 1;
        if (cur == -1) {
            if (!strcmp(s, "width"))
                ok = ot_u32(v, 1, 8192, &out->net_w);
            else if (!strcmp(s, "height"))
                ok = ot_u32(v, 1, 8192, &out->net_h);
        } else {
            mmm_ot_layer_t *L = &out->layer[cur];
            if (L->kind == MMM_OT_CONV && !strcmp(s, "filters"))
                ok = ot_u32(v, 1, 1u << 16, &L->filters);
            else if (L->kind == MMM_OT_CONV && !strcmp(s, "size"))
                ok = ot_u32(v, 1, 15, &L->size);
            else if (L->kind == MMM_OT_CONV && !strcmp(s, "batch_normalize"))
                ok = ot_u32(v, 0, 1, &L->bn);
            else if (L->kind == MMM_OT_YOLO && !strcmp(s, "classes"))
                ok = ot_u32(v, 1, 100000, &L->classes);
            else if (L->kind == MMM_OT_YOLO && !strcmp(s, "mask"))
                ok = sscanf(v, "%u , %u , %u", &L->mask[0], &L->mask[1], &L->mask[2]) == 3 &&
                     L->mask[0] < 6 && L->mask[1] < 6 && L->mask[2] < 6;
            else if (L->kind == MMM_OT_YOLO && !strcmp(s, "anchors")) {
                float a[12];
                ok = sscanf(v, "%f , %f , %f , %f , %f , %f , %f , %f , %f , %f , %f , %f",
                            &a[0], &a[1], &a[2], &a[3], &a[4], &a[5], &a[6], &a[7], &a[8],
                            &a[9], &a[10], &a[11]) == 12;
                if (ok) {
                    memcpy(out->anchors, a, sizeof a);
                    out->nanchors = 6;
                }
            } else if (L->kind == MMM_OT_ROUTE && !strcmp(s, "layers")) {
                int r0 = 0, r1 = 0;
                int nr = sscanf(v, "%d , %d", &r0, &r1);
                ok = nr >= 1;
                int refs[2] = {r0, r1};
                for (int k = 0; ok && k < nr; k++) {
                    int idx = refs[k] < 0 ? cur + refs[k] : refs[k];
                    ok = idx >= 0 && idx < cur;
                    L->route[k] = idx;
                }
                L->nroute = (uint32_t)nr;
            }
        }
        if (!ok) {
            ot_err(err, errlen, "line %u: bad value '%s' for '%s'", lineno, v, s);
            return MMM_E_DECODE;
        }
    }
    if (cur == -2 || out->nlayers == 0) {
        ot_err(err, errlen, "no [net] section or no layer");
        return MMM_E_DECODE;
    }
    /* channels and parameter offsets, in order */
    uint32_t ch = 3;
    size_t off = 0;
    for (uint32_t i = 0; i < out->nlayers; i++) {
        mmm_ot_layer_t *L = &out->layer[i];
        L->in_ch = ch;
        switch (L->kind) {
        case MMM_OT_CONV:
            if (L->filters == 0) {
                ot_err(err, errlen, "line %u: convolution without filters", L->line);
                return MMM_E_DECODE;
            }
            L->out_ch = L->filters;
            L->woff = off;
            L->wfloats = (size_t)L->filters * (L->bn ? 4 : 1) +
                         (size_t)L->filters * ch * L->size * L->size;
            off += L->wfloats;
            break;
        case MMM_OT_ROUTE:
            L->out_ch = 0;
            for (uint32_t k = 0; k < L->nroute; k++)
                L->out_ch += out->layer[L->route[k]].out_ch;
            break;
        default:
            L->out_ch = ch;
            break;
        }
        ch = L->out_ch;
    }
    out->total_floats = off;
    for (uint32_t i = 0; i < out->nlayers; i++) {
        if (out->layer[i].kind != MMM_OT_YOLO)
            continue;
        if (out->nheads >= 2) {
            ot_err(err, errlen, "line %u: more than two [yolo] heads", out->layer[i].line);
            return MMM_E_DECODE;
        }
        const mmm_ot_layer_t *C = i > 0 ? &out->layer[i - 1] : NULL;
        if (!C || C->kind != MMM_OT_CONV || C->size != 1 || C->bn ||
            C->filters != 3 * (5 + out->layer[i].classes)) {
            ot_err(err, errlen, "line %u: [yolo] not preceded by a 1x1 convolution of "
                   "3 (5 + classes) filters", out->layer[i].line);
            return MMM_E_DECODE;
        }
        out->head_yolo[out->nheads] = i;
        out->head_conv[out->nheads++] = i - 1;
    }
    if (out->nheads == 0 || out->nanchors != 6) {
        ot_err(err, errlen, "no [yolo] head with 6 anchors");
        return MMM_E_DECODE;
    }
    if (out->nheads == 2 &&
        out->layer[out->head_yolo[0]].classes != out->layer[out->head_yolo[1]].classes) {
        ot_err(err, errlen, "line %u: the two [yolo] heads differ in classes",
               out->layer[out->head_yolo[1]].line);
        return MMM_E_DECODE;
    }
    return MMM_OK;
}

mmm_status_t mmm_ot_cfg_read(const char *path, mmm_ot_cfg_t *out, char *err, size_t errlen)
{
    uint8_t *buf = NULL;
    size_t len = 0;
    char e2[400];
    mmm_status_t st = mmm_file_read_all(path, OT_MAX_CFG_BYTES, &buf, &len, e2, sizeof e2);
    if (st != MMM_OK) {
        ot_err(err, errlen, "%s", e2);
        return st;
    }
    st = mmm_ot_cfg_parse((const char *)buf, len, out, e2, sizeof e2);
    free(buf);
    if (st != MMM_OK)
        ot_err(err, errlen, "%s: %s", path, e2);
    return st;
}

size_t mmm_ot_weights_header_bytes(const uint8_t *w, size_t len)
{
    if (!w || len < 12)
        return 0;
    int32_t major, minor;
    memcpy(&major, w, 4);
    memcpy(&minor, w + 4, 4);
    return (major * 10 + minor) >= 2 ? 20 : 16;
}

mmm_status_t mmm_ot_map_crc(const char *map_path, uint32_t *crc, char *err, size_t errlen)
{
    FILE *f = map_path ? fopen(map_path, "rb") : NULL;
    if (!f) {
        ot_err(err, errlen, "%s: cannot open map file", map_path ? map_path : "(null)");
        return MMM_E_IO;
    }
    uint8_t h[MMM_MAP_HEADER_BYTES];
    int ok = fread(h, sizeof h, 1, f) == 1;
    fclose(f);
    if (!ok || memcmp(h, "MMMMAP\0\1", 8) != 0) {
        ot_err(err, errlen, "%s: offset 0: not a map file header", map_path);
        return MMM_E_DECODE;
    }
    *crc = ((uint32_t)h[16] << 24) | ((uint32_t)h[17] << 16) | ((uint32_t)h[18] << 8) | h[19];
    return MMM_OK;
}

/* ---- classifier set-up ------------------------------------------------------------------ */

mmm_ot_opts_t mmm_ot_opts_default(void)
{
    mmm_ot_opts_t o;
    memset(&o, 0, sizeof o);
    o.thresh = 0.3f;
    o.input_px = 0;
    return o;
}

mmm_status_t mmm_ot_opts_parse(const char *s, mmm_ot_opts_t *o, char *err, size_t errlen)
{
    if (!s || !o)
        return MMM_E_INVAL;
    char buf[1200];
    if (strlen(s) >= sizeof buf) {
        ot_err(err, errlen, "OCD options too long");
        return MMM_E_INVAL;
    }
    snprintf(buf, sizeof buf, "%s", s);
    char *save = NULL;
    for (char *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(t, '=');
        if (!eq) {
            ot_err(err, errlen, "OCD option '%s': expected key=value", t);
            return MMM_E_INVAL;
        }
        *eq = '\0';
        const char *k = t, *v = eq + 1;
        int ok = 1;
        if (!strcmp(k, "model"))
            ok = *v && strlen(v) < sizeof o->prefix &&
                 snprintf(o->prefix, sizeof o->prefix, "%s", v) > 0;
        else if (!strcmp(k, "thresh")) {
            char *e;
            double d = strtod(v, &e);
            ok = e != v && !*e && d > 0 && d <= 1;
            o->thresh = (float)d;
        } else if (!strcmp(k, "input"))
            ok = ot_u32(v, 32, 1024, &o->input_px) && o->input_px % 32 == 0;
        else {
            ot_err(err, errlen, "unknown OCD option '%s' (model thresh input)", k);
            return MMM_E_INVAL;
        }
        if (!ok) {
            ot_err(err, errlen, "bad value '%s' for OCD option '%s'", v, k);
            return MMM_E_INVAL;
        }
    }
    return MMM_OK;
}

mmm_status_t mmm_ot_create(const mmm_map_t *map, const char *map_path, const mmm_ot_opts_t *o,
                           mmm_ot_t **out, char *err, size_t errlen)
{
    if (!map || !map_path || !o || !out || !(o->thresh > 0 && o->thresh <= 1))
        return MMM_E_INVAL;
    *out = NULL;
    double t0 = ot_now_ms();
    mmm_ot_t *ot = calloc(1, sizeof *ot);
    uint8_t *wb = NULL;
    if (!ot)
        return MMM_E_NOMEM;
    char prefix[1040];
    if (o->prefix[0])
        snprintf(prefix, sizeof prefix, "%s", o->prefix);
    else
        snprintf(prefix, sizeof prefix, "%s.ocd", map_path);
    snprintf(ot->cfg_path, sizeof ot->cfg_path, "%s.cfg", prefix);
    snprintf(ot->weights_path, sizeof ot->weights_path, "%s.weights", prefix);
    mmm_status_t st = mmm_ot_cfg_read(ot->cfg_path, &ot->cfg, err, errlen);
    if (st != MMM_OK)
        goto fail;
    const mmm_ot_cfg_t *c = &ot->cfg;
    if (!c->tagged) {
        ot_err(err, errlen, "%s: line 1: no '%s map_crc=...' line: not a detector trained for a "
               "map (mmm-ocdtrain writes one)", ot->cfg_path, MMM_OT_TAG);
        st = MMM_E_DECODE;
        goto fail;
    }
    uint32_t map_crc = 0;
    st = mmm_ot_map_crc(map_path, &map_crc, err, errlen);
    if (st != MMM_OK)
        goto fail;
    if (c->map_crc != map_crc) {
        ot_err(err, errlen, "%s: line 1: detector trained for the map with checksum %08x, but "
               "%s has %08x (retrain with mmm-ocdtrain)", ot->cfg_path, c->map_crc, map_path,
               map_crc);
        st = MMM_E_DECODE;
        goto fail;
    }
    if (c->classes != (uint32_t)map->m.nclasses ||
        c->layer[c->head_yolo[0]].classes != (uint32_t)map->m.nclasses) {
        ot_err(err, errlen, "%s: detector has %u classes, the map %d", ot->cfg_path,
               c->layer[c->head_yolo[0]].classes, map->m.nclasses);
        st = MMM_E_DECODE;
        goto fail;
    }
    size_t wlen = 0;
    char e2[600];
    st = mmm_file_read_all(ot->weights_path, OT_MAX_WEIGHTS_BYTES, &wb, &wlen, e2, sizeof e2);
    if (st != MMM_OK) {
        ot_err(err, errlen, "%s", e2);
        goto fail;
    }
    size_t hb = mmm_ot_weights_header_bytes(wb, wlen);
    if (hb == 0 || wlen != hb + 4 * c->total_floats) {
        ot_err(err, errlen, "%s: %zu bytes, the cfg asks for %zu (truncated or foreign weights)",
               ot->weights_path, wlen, hb + 4 * c->total_floats);
        st = MMM_E_DECODE;
        goto fail;
    }
    uint32_t wcrc = mmm_crc32(0, wb, wlen);
    if (wcrc != c->weights_crc) {
        ot_err(err, errlen, "%s: checksum %08x, the cfg records %08x (corrupt or replaced "
               "weights)", ot->weights_path, wcrc, c->weights_crc);
        st = MMM_E_DECODE;
        goto fail;
    }
    free(wb);
    wb = NULL;
    uint32_t input = o->input_px ? o->input_px : c->input_px;
    st = mmm_cv_dnn_create(ot->cfg_path, ot->weights_path, input, 64, &ot->net);
    if (st != MMM_OK) {
        ot_err(err, errlen, "%s: OpenCV DNN refused the detector: %s", ot->cfg_path,
               mmm_status_str(st));
        goto fail;
    }
    mmm_cv_dnn_keep_aspect(ot->net, 1);
    if (mmm_cv_dnn_classes(ot->net) != (uint32_t)map->m.nclasses) {
        ot_err(err, errlen, "%s: the network outputs %u classes, the map has %d", ot->cfg_path,
               mmm_cv_dnn_classes(ot->net), map->m.nclasses);
        st = MMM_E_DECODE;
        goto fail;
    }
    ot->extra.net = ot->net;
    ot->extra.thresh = o->thresh;
    /* the map's own part of the detector: the two trained convolutions (the backbone is the
     * mapper's tiny YOLO, unchanged, as mmm-cnn counts its prototypes and not the network) */
    ot->extra.model_bytes = 4 * (c->layer[c->head_conv[0]].wfloats +
                                 (c->nheads > 1 ? c->layer[c->head_conv[1]].wfloats : 0));
    ot->ms_load = ot_now_ms() - t0;
    mmm_logf(o->log, o->log_user, MMM_LOG_INFO, "OCD: %s: %u classes, input %u, loaded in %.0f ms",
             prefix, c->classes, input, ot->ms_load);
    *out = ot;
    return MMM_OK;
fail:
    free(wb);
    mmm_ot_destroy(ot);
    return st;
}

const mmm_vpc_ocd_extra_t *mmm_ot_extra(const mmm_ot_t *ot) { return ot ? &ot->extra : NULL; }

void mmm_ot_destroy(mmm_ot_t *ot)
{
    if (!ot)
        return;
    mmm_cv_dnn_destroy(ot->net);
    free(ot);
}
