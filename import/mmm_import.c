/* mmm_import.c - folder and NCLT importers (see mmm_import.h). */
#include "mmm_import.h"
#include "mmm_import_internal.h"

#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include <lcm/eventlog.h>

#include "mmm_cv_img.h"
#include "mmm_img.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_pose_t.h"

#define IMP_PI 3.14159265358979323846
/** Bytes searched at the end of a JPEG/PNG for its end marker (tolerates padding). */
#define IMP_END_MARKER_WINDOW 64
/** Largest file the folder importer takes (CAMERA size is an int32). */
#define IMP_MAX_FILE_BYTES ((size_t)INT32_MAX - 1024)

/* ---- small helpers -------------------------------------------------------------------- */

static mmm_status_t grow(uint8_t **buf, size_t *cap, size_t need)
{
    if (need <= *cap)
        return MMM_OK;
    size_t n = *cap ? *cap : 4096;
    while (n < need)
        n *= 2;
    uint8_t *p = realloc(*buf, n);
    if (!p)
        return MMM_E_NOMEM;
    *buf = p;
    *cap = n;
    return MMM_OK;
}

static char *join_path(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    char *p = malloc(la + lb + 2);
    if (!p)
        return NULL;
    memcpy(p, a, la);
    size_t o = la;
    if (la && a[la - 1] != '/')
        p[o++] = '/';
    memcpy(p + o, b, lb + 1);
    return p;
}

static char *str_dup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *p = malloc(n);
    if (p)
        memcpy(p, s, n);
    return p;
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r' || s[n - 1] == '\n'))
        s[--n] = 0;
    return s;
}

static int parse_i64(const char *s, int64_t *out)
{
    if (!*s)
        return 0;
    char *end = NULL;
    errno = 0;
    long long v = strtoll(s, &end, 10);
    if (errno || *end)
        return 0;
    *out = (int64_t)v;
    return 1;
}

static int parse_f64(const char *s, double *out)
{
    if (!*s)
        return 0;
    char *end = NULL;
    double v = strtod(s, &end);
    if (*end)
        return 0;
    *out = v;
    return 1;
}

double mmm_import_wrap_rad(double a)
{
    if (!isfinite(a))
        return a;
    a = fmod(a, 2.0 * IMP_PI);
    if (a <= -IMP_PI)
        a += 2.0 * IMP_PI;
    else if (a > IMP_PI)
        a -= 2.0 * IMP_PI;
    return a;
}

double mmm_import_lerp_yaw(double a, double b, double f)
{
    double d = mmm_import_wrap_rad(b - a);
    return mmm_import_wrap_rad(a + f * d);
}

int mmm_import_sniff(const uint8_t *buf, size_t len)
{
    static const uint8_t png_sig[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a};
    if (len >= 3 && buf[0] == 0xff && buf[1] == 0xd8 && buf[2] == 0xff)
        return MMM_IMPORT_KIND_JPEG;
    if (len >= 8 && memcmp(buf, png_sig, 8) == 0)
        return MMM_IMPORT_KIND_PNG;
    return MMM_IMPORT_KIND_OTHER;
}

int mmm_import_has_end_marker(int kind, const uint8_t *buf, size_t len)
{
    size_t from = len > IMP_END_MARKER_WINDOW ? len - IMP_END_MARKER_WINDOW : 0;
    if (kind == MMM_IMPORT_KIND_JPEG) {
        for (size_t i = len; i >= from + 2; i--)
            if (buf[i - 2] == 0xff && buf[i - 1] == 0xd9)
                return 1;
        return 0;
    }
    if (kind == MMM_IMPORT_KIND_PNG) {
        static const uint8_t iend[4] = {'I', 'E', 'N', 'D'};
        for (size_t i = from; i + 4 <= len; i++)
            if (memcmp(buf + i, iend, 4) == 0)
                return 1;
        return 0;
    }
    return 1;
}

int mmm_import_is_image_name(const char *name)
{
    static const char *const exts[] = {"jpg", "jpeg", "jpe", "png", "pgm", "ppm", "pbm",
                                       "pnm", "bmp", "dib", "tif", "tiff", "webp"};
    if (!name || name[0] == '.')
        return 0;
    const char *dot = strrchr(name, '.');
    if (!dot || dot == name)
        return 0;
    for (size_t i = 0; i < sizeof exts / sizeof exts[0]; i++)
        if (strcasecmp(dot + 1, exts[i]) == 0)
            return 1;
    return 0;
}

/* ---- CSV ------------------------------------------------------------------------------ */

mmm_status_t mmm_import_csv_open(mmm_import_csv_t *c, const char *path, mmm_log_fn log,
                                 void *log_user)
{
    if (!c || !path)
        return MMM_E_INVAL;
    memset(c, 0, sizeof *c);
    c->path = path;
    c->log = log;
    c->log_user = log_user;
    c->f = fopen(path, "r");
    if (!c->f) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open (%s)", path, strerror(errno));
        return MMM_E_IO;
    }
    return MMM_OK;
}

mmm_status_t mmm_import_csv_next(mmm_import_csv_t *c, uint32_t nvals, int64_t *utime,
                                 double *vals)
{
    if (!c || !c->f || !utime || (nvals && !vals) || nvals + 1 > MMM_IMPORT_CSV_MAX_FIELDS)
        return MMM_E_INVAL;
    for (;;) {
        ssize_t n = getline(&c->line, &c->cap, c->f);
        if (n < 0) {
            if (ferror(c->f)) {
                mmm_logf(c->log, c->log_user, MMM_LOG_ERROR, "%s:%llu: read error", c->path,
                         (unsigned long long)c->line_no + 1);
                return MMM_E_IO;
            }
            return MMM_E_EOF;
        }
        c->line_no++;
        if ((size_t)n != strlen(c->line)) {
            mmm_logf(c->log, c->log_user, MMM_LOG_ERROR, "%s:%llu: NUL byte in line", c->path,
                     (unsigned long long)c->line_no);
            return MMM_E_DECODE;
        }
        char *s = trim(c->line);
        if (!*s || *s == '#')
            continue;
        char *field[MMM_IMPORT_CSV_MAX_FIELDS];
        uint32_t nf = 0;
        char *p = s;
        for (;;) {
            char *comma = strchr(p, ',');
            if (comma)
                *comma = 0;
            if (nf < MMM_IMPORT_CSV_MAX_FIELDS)
                field[nf] = trim(p);
            nf++;
            if (!comma)
                break;
            p = comma + 1;
        }
        int first = !c->seen_first;
        c->seen_first = 1;
        int64_t t;
        if (!parse_i64(field[0], &t)) {
            if (first)
                continue; /* header line */
            mmm_logf(c->log, c->log_user, MMM_LOG_ERROR,
                     "%s:%llu: utime '%.40s' is not an integer (us)", c->path,
                     (unsigned long long)c->line_no, field[0]);
            return MMM_E_DECODE;
        }
        if (nf != nvals + 1) {
            mmm_logf(c->log, c->log_user, MMM_LOG_ERROR,
                     "%s:%llu: expected %u comma-separated fields, got %u", c->path,
                     (unsigned long long)c->line_no, nvals + 1, nf);
            return MMM_E_DECODE;
        }
        for (uint32_t i = 0; i < nvals; i++) {
            if (!parse_f64(field[i + 1], &vals[i])) {
                mmm_logf(c->log, c->log_user, MMM_LOG_ERROR,
                         "%s:%llu: field %u '%.40s' is not a number", c->path,
                         (unsigned long long)c->line_no, i + 2, field[i + 1]);
                return MMM_E_DECODE;
            }
        }
        *utime = t;
        c->rows++;
        return MMM_OK;
    }
}

void mmm_import_csv_close(mmm_import_csv_t *c)
{
    if (!c)
        return;
    if (c->f)
        fclose(c->f);
    free(c->line);
    c->f = NULL;
    c->line = NULL;
    c->cap = 0;
}

/* ---- interpolated pose track ------------------------------------------------------------ */

/* Next row with finite x, y, yaw. */
static mmm_status_t track_read(mmm_import_track_t *t, int64_t *ut, double *x, double *y,
                               double *yaw)
{
    double v[MMM_IMPORT_CSV_MAX_FIELDS];
    for (;;) {
        mmm_status_t st = mmm_import_csv_next(&t->csv, t->nvals, ut, v);
        if (st != MMM_OK)
            return st;
        if (isfinite(v[t->ix]) && isfinite(v[t->iy]) && isfinite(v[t->iyaw])) {
            *x = v[t->ix];
            *y = v[t->iy];
            *yaw = v[t->iyaw];
            return MMM_OK;
        }
        if (t->rows_nonfinite++ == 0)
            mmm_logf(t->csv.log, t->csv.log_user, MMM_LOG_WARN,
                     "%s:%llu: NaN/inf pose, row skipped (further ones counted)", t->csv.path,
                     (unsigned long long)t->csv.line_no);
    }
}

static mmm_status_t track_push(mmm_import_track_t *t, int64_t ut, double x, double y, double yaw)
{
    int64_t prev = t->have_b ? t->tb : t->ta;
    if (ut < prev) {
        mmm_logf(t->csv.log, t->csv.log_user, MMM_LOG_ERROR,
                 "%s:%llu: utime %lld is before the previous row's %lld", t->csv.path,
                 (unsigned long long)t->csv.line_no, (long long)ut, (long long)prev);
        return MMM_E_DECODE;
    }
    if (t->have_b) {
        t->ta = t->tb;
        t->xa = t->xb;
        t->ya = t->yb;
        t->yawa = t->yawb;
        t->sa = t->sb;
    }
    t->tb = ut;
    t->xb = x;
    t->yb = y;
    t->yawb = yaw;
    t->sb = t->sa + hypot(x - t->xa, y - t->ya);
    t->have_b = 1;
    t->one_row = 0;
    return MMM_OK;
}

mmm_status_t mmm_import_track_open(mmm_import_track_t *t, const char *path, uint32_t nvals,
                                   uint32_t ix, uint32_t iy, uint32_t iyaw, mmm_log_fn log,
                                   void *log_user)
{
    if (!t || !path || ix >= nvals || iy >= nvals || iyaw >= nvals ||
        nvals + 1 > MMM_IMPORT_CSV_MAX_FIELDS)
        return MMM_E_INVAL;
    memset(t, 0, sizeof *t);
    t->nvals = nvals;
    t->ix = ix;
    t->iy = iy;
    t->iyaw = iyaw;
    mmm_status_t st = mmm_import_csv_open(&t->csv, path, log, log_user);
    if (st != MMM_OK)
        return st;
    st = track_read(t, &t->ta, &t->xa, &t->ya, &t->yawa);
    if (st == MMM_E_EOF) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: no data rows", path);
        st = MMM_E_DECODE;
    }
    if (st != MMM_OK)
        goto fail;
    t->sa = 0.0;
    t->one_row = 1;
    int64_t ut;
    double x, y, yaw;
    st = track_read(t, &ut, &x, &y, &yaw);
    if (st == MMM_E_EOF) {
        t->eof = 1;
        return MMM_OK;
    }
    if (st == MMM_OK)
        st = track_push(t, ut, x, y, yaw);
    if (st != MMM_OK)
        goto fail;
    return MMM_OK;
fail:
    mmm_import_csv_close(&t->csv);
    return st;
}

mmm_status_t mmm_import_track_at(mmm_import_track_t *t, int64_t utime, int *in_range,
                                 double *s_m, double *x_m, double *y_m, double *yaw_rad)
{
    if (!t || !in_range || !s_m || !x_m || !y_m || !yaw_rad)
        return MMM_E_INVAL;
    *in_range = 0;
    if (utime < t->ta)
        return MMM_OK;
    if (!t->have_b) { /* a single row in the whole file */
        if (utime == t->ta) {
            *in_range = 1;
            *s_m = t->sa;
            *x_m = t->xa;
            *y_m = t->ya;
            *yaw_rad = mmm_import_wrap_rad(t->yawa);
        }
        return MMM_OK;
    }
    while (utime > t->tb) {
        if (t->eof)
            return MMM_OK;
        int64_t ut;
        double x, y, yaw;
        mmm_status_t st = track_read(t, &ut, &x, &y, &yaw);
        if (st == MMM_E_EOF) {
            t->eof = 1;
            return MMM_OK;
        }
        if (st == MMM_OK)
            st = track_push(t, ut, x, y, yaw);
        if (st != MMM_OK)
            return st;
    }
    double f = t->tb > t->ta ? (double)(utime - t->ta) / (double)(t->tb - t->ta) : 1.0;
    if (utime < t->ta) /* cannot happen after the loop unless queries went back */
        return MMM_E_INVAL;
    *in_range = 1;
    *x_m = t->xa + f * (t->xb - t->xa);
    *y_m = t->ya + f * (t->yb - t->ya);
    *s_m = t->sa + f * (t->sb - t->sa);
    *yaw_rad = mmm_import_lerp_yaw(t->yawa, t->yawb, f);
    return MMM_OK;
}

void mmm_import_track_close(mmm_import_track_t *t)
{
    if (t)
        mmm_import_csv_close(&t->csv);
}

/* ---- log writer --------------------------------------------------------------------------- */

typedef struct imp_out {
    lcm_eventlog_t *ev;   /* open log */
    char *tmp;            /* temporary path, owned */
    const char *path;     /* final path, borrowed */
    mmm_log_fn log;
    void *log_user;
    uint8_t *buf;         /* encode buffer, owned */
    size_t cap;
    int64_t seq_pose, seq_gt;
} imp_out_t;

static mmm_status_t out_open(imp_out_t *o, const char *path, mmm_log_fn log, void *log_user)
{
    memset(o, 0, sizeof *o);
    o->path = path;
    o->log = log;
    o->log_user = log_user;
    struct stat sb;
    if (stat(path, &sb) == 0 && S_ISDIR(sb.st_mode)) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: is a folder, not a log file name", path);
        return MMM_E_IO;
    }
    size_t n = strlen(path) + 32;
    o->tmp = malloc(n);
    if (!o->tmp)
        return MMM_E_NOMEM;
    snprintf(o->tmp, n, "%s.tmp.%ld", path, (long)getpid());
    o->ev = lcm_eventlog_create(o->tmp, "w");
    if (!o->ev) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot create the log (%s)", o->tmp,
                 strerror(errno));
        free(o->tmp);
        o->tmp = NULL;
        return MMM_E_IO;
    }
    return MMM_OK;
}

static mmm_status_t out_event(imp_out_t *o, const char *channel, int64_t utime,
                              const void *data, size_t len)
{
    lcm_eventlog_event_t e;
    memset(&e, 0, sizeof e);
    e.timestamp = utime;
    e.channellen = (int32_t)strlen(channel);
    e.datalen = (int32_t)len;
    e.channel = (char *)channel;
    e.data = (void *)data;
    if (lcm_eventlog_write_event(o->ev, &e) != 0) {
        mmm_logf(o->log, o->log_user, MMM_LOG_ERROR, "%s: write failed (%s)", o->tmp,
                 strerror(errno));
        return MMM_E_IO;
    }
    return MMM_OK;
}

static mmm_status_t out_camera(imp_out_t *o, const char *channel, int64_t utime, uint32_t w,
                               uint32_t h, uint32_t stride, int32_t pixfmt, const uint8_t *data,
                               size_t n)
{
    if (n > IMP_MAX_FILE_BYTES || w > INT32_MAX || h > INT32_MAX || stride > INT32_MAX)
        return MMM_E_INVAL;
    mmm_msg_image_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime;
    m.width = (int32_t)w;
    m.height = (int32_t)h;
    m.row_stride = (int32_t)stride;
    m.pixelformat = pixfmt;
    m.size = (int32_t)n;
    m.data = (uint8_t *)data;
    m.nmetadata = 0;
    m.metadata = NULL;
    int sz = mmm_msg_image_t_encoded_size(&m);
    if (sz <= 0)
        return MMM_E_INVAL;
    mmm_status_t st = grow(&o->buf, &o->cap, (size_t)sz);
    if (st != MMM_OK)
        return st;
    if (mmm_msg_image_t_encode(o->buf, 0, sz, &m) != sz)
        return MMM_E_INVAL;
    return out_event(o, channel, utime, o->buf, (size_t)sz);
}

static mmm_status_t out_pose(imp_out_t *o, const char *channel, int64_t *seq, int64_t utime,
                             double s, double x, double y, double yaw)
{
    mmm_msg_pose_t p = {.utime = utime, .seq = (*seq)++, .s_m = s, .x_m = x, .y_m = y,
                        .yaw_rad = yaw};
    uint8_t buf[128];
    int sz = mmm_msg_pose_t_encoded_size(&p);
    if (sz <= 0 || sz > (int)sizeof buf || mmm_msg_pose_t_encode(buf, 0, sz, &p) != sz)
        return MMM_E_INVAL;
    return out_event(o, channel, utime, buf, (size_t)sz);
}

static mmm_status_t out_finish(imp_out_t *o, uint64_t *log_bytes)
{
    FILE *f = o->ev->f;
    int bad = fflush(f) != 0 || ferror(f) || fsync(fileno(f)) != 0;
    int err = errno;
    struct stat sb;
    if (!bad && fstat(fileno(f), &sb) == 0)
        *log_bytes = (uint64_t)sb.st_size;
    lcm_eventlog_destroy(o->ev);
    o->ev = NULL;
    if (bad) {
        mmm_logf(o->log, o->log_user, MMM_LOG_ERROR, "%s: write failed (%s)", o->tmp,
                 strerror(err));
        return MMM_E_IO;
    }
    if (rename(o->tmp, o->path) != 0) {
        mmm_logf(o->log, o->log_user, MMM_LOG_ERROR, "%s: cannot rename to %s (%s)", o->tmp,
                 o->path, strerror(errno));
        return MMM_E_IO;
    }
    free(o->tmp);
    o->tmp = NULL;
    return MMM_OK;
}

/* Release everything; removes the temporary file if the log was not finished. */
static void out_close(imp_out_t *o)
{
    if (o->ev)
        lcm_eventlog_destroy(o->ev);
    if (o->tmp)
        unlink(o->tmp);
    free(o->tmp);
    free(o->buf);
    memset(o, 0, sizeof *o);
}

/* ---- file lists ----------------------------------------------------------------------------- */

typedef struct imp_entry {
    char *name;    /* owned */
    int64_t utime; /* NCLT: from the name */
} imp_entry_t;

typedef struct imp_list {
    imp_entry_t *v;
    size_t n, cap;
} imp_list_t;

static void list_free(imp_list_t *l)
{
    for (size_t i = 0; i < l->n; i++)
        free(l->v[i].name);
    free(l->v);
    memset(l, 0, sizeof *l);
}

static mmm_status_t list_push(imp_list_t *l, const char *name, int64_t utime)
{
    if (l->n == l->cap) {
        size_t nc = l->cap ? l->cap * 2 : 256;
        imp_entry_t *p = realloc(l->v, nc * sizeof *p);
        if (!p)
            return MMM_E_NOMEM;
        l->v = p;
        l->cap = nc;
    }
    char *d = str_dup(name);
    if (!d)
        return MMM_E_NOMEM;
    l->v[l->n].name = d;
    l->v[l->n].utime = utime;
    l->n++;
    return MMM_OK;
}

static int cmp_name(const void *a, const void *b)
{
    return strcmp(((const imp_entry_t *)a)->name, ((const imp_entry_t *)b)->name);
}

static int cmp_utime(const void *a, const void *b)
{
    const imp_entry_t *x = a, *y = b;
    if (x->utime != y->utime)
        return x->utime < y->utime ? -1 : 1;
    return strcmp(x->name, y->name);
}

/* NCLT image name "<utime>.tiff" (or .tif). */
static int nclt_name_utime(const char *name, int64_t *utime)
{
    const char *dot = strrchr(name, '.');
    if (!dot || dot == name || (strcasecmp(dot, ".tiff") != 0 && strcasecmp(dot, ".tif") != 0))
        return 0;
    char digits[32];
    size_t n = (size_t)(dot - name);
    if (n >= sizeof digits)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (name[i] < '0' || name[i] > '9')
            return 0;
    memcpy(digits, name, n);
    digits[n] = 0;
    return parse_i64(digits, utime);
}

/* List the regular files of dir. mode 0: image names (folder), 1: NCLT "<utime>.tiff",
 * 2: sub-folders. */
static mmm_status_t list_dir(const char *dir, int mode, imp_list_t *out, uint64_t *ignored,
                             mmm_log_fn log, void *log_user)
{
    DIR *d = opendir(dir);
    if (!d) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open folder (%s)", dir,
                 strerror(errno));
        return MMM_E_IO;
    }
    mmm_status_t st = MMM_OK;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.')
            continue;
        char *p = join_path(dir, e->d_name);
        if (!p) {
            st = MMM_E_NOMEM;
            break;
        }
        struct stat sb;
        int ok = stat(p, &sb) == 0;
        free(p);
        if (mode == 2) {
            if (ok && S_ISDIR(sb.st_mode))
                st = list_push(out, e->d_name, 0);
        } else if (ok && S_ISREG(sb.st_mode)) {
            int64_t ut = 0;
            int take = mode == 0 ? mmm_import_is_image_name(e->d_name)
                                 : nclt_name_utime(e->d_name, &ut);
            if (take)
                st = list_push(out, e->d_name, ut);
            else if (ignored)
                (*ignored)++;
        } else if (!ok && mode != 2 && mmm_import_is_image_name(e->d_name)) {
            /* a dangling link or an entry that vanished: take it, reading it reports it */
            st = list_push(out, e->d_name, 0);
        }
        if (st != MMM_OK)
            break;
    }
    closedir(d);
    if (st != MMM_OK)
        return st;
    if (out->n)
        qsort(out->v, out->n, sizeof out->v[0], mode == 1 ? cmp_utime : cmp_name);
    return MMM_OK;
}

/* Read a whole file into *buf (grown as needed). */
static mmm_status_t read_file(const char *path, uint8_t **buf, size_t *cap, size_t *len,
                              mmm_log_fn log, void *log_user)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open (%s)", path, strerror(errno));
        return MMM_E_IO;
    }
    mmm_status_t st = MMM_OK;
    size_t n = 0;
    for (;;) {
        st = grow(buf, cap, n + 65536);
        if (st != MMM_OK)
            break;
        size_t got = fread(*buf + n, 1, *cap - n, f);
        n += got;
        if (got == 0) {
            if (ferror(f)) {
                mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: read error (%s)", path,
                         strerror(errno));
                st = MMM_E_IO;
            }
            break;
        }
        if (n > IMP_MAX_FILE_BYTES) {
            mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: file too large for a CAMERA message",
                     path);
            st = MMM_E_IO;
            break;
        }
    }
    fclose(f);
    if (st == MMM_OK && n == 0) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: empty file", path);
        st = MMM_E_DECODE;
    }
    *len = n;
    return st;
}

static void swap_rb(mmm_img_u8_mut_t *im)
{
    if (im->channels != 3)
        return;
    for (uint32_t y = 0; y < im->height; y++) {
        uint8_t *p = im->data + (size_t)y * im->stride;
        for (uint32_t x = 0; x < im->width; x++, p += 3) {
            uint8_t t = p[0];
            p[0] = p[2];
            p[2] = t;
        }
    }
}

static void stats_zero(mmm_import_stats_t *s)
{
    memset(s, 0, sizeof *s);
}

static int progress(mmm_import_progress_fn fn, void *user, uint64_t done, uint64_t total)
{
    return fn ? fn(user, done, total) : 0;
}

/* ---- folder ------------------------------------------------------------------------------------ */

mmm_import_folder_config_t mmm_import_folder_config_default(void)
{
    mmm_import_folder_config_t c;
    memset(&c, 0, sizeof c);
    c.spacing_m = 1.0;
    c.fps = 10.0;
    c.start_utime = MMM_IMPORT_EPOCH_UTIME;
    c.channel_camera = "CAMERA";
    c.channel_pose = "POSE";
    return c;
}

/* One folder frame: CAMERA from the file at path. */
static mmm_status_t folder_camera(const mmm_import_folder_config_t *cfg, imp_out_t *o,
                                  const char *path, int64_t utime, uint8_t **fbuf,
                                  size_t *fcap, uint8_t **vbuf, size_t *vcap,
                                  mmm_import_stats_t *stats)
{
    size_t len = 0;
    mmm_status_t st = read_file(path, fbuf, fcap, &len, cfg->log, cfg->log_user);
    if (st != MMM_OK)
        return st;
    int kind = mmm_import_sniff(*fbuf, len);
    if (kind != MMM_IMPORT_KIND_OTHER) {
        const char *kn = kind == MMM_IMPORT_KIND_JPEG ? "JPEG" : "PNG";
        uint32_t w = 0, h = 0;
        if (mmm_cv_probe(*fbuf, len, &w, &h) != MMM_OK || w > INT32_MAX || h > INT32_MAX) {
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "%s: cannot read the %s header (corrupt or truncated)", path, kn);
            return MMM_E_DECODE;
        }
        if (!mmm_import_has_end_marker(kind, *fbuf, len)) {
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "%s: truncated %s (no %s marker at the end)", path, kn,
                     kind == MMM_IMPORT_KIND_JPEG ? "end-of-image" : "IEND");
            return MMM_E_DECODE;
        }
        if (cfg->verify) {
            st = grow(vbuf, vcap, (size_t)w * h);
            if (st != MMM_OK)
                return st;
            mmm_img_u8_mut_t d = {0, 0, 0, 1, *vbuf};
            if (mmm_cv_decode(*fbuf, len, &d, *vcap) != MMM_OK) {
                mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "%s: %s data do not decode",
                         path, kn);
                return MMM_E_DECODE;
            }
        }
        int32_t pf = kind == MMM_IMPORT_KIND_JPEG ? MMM_PIXFMT_MJPEG : MMM_PIXFMT_PNG;
        st = out_camera(o, cfg->channel_camera, utime, w, h, 0, pf, *fbuf, len);
        if (st == MMM_OK) {
            stats->frames_passthrough++;
            stats->image_bytes += len;
        }
        return st;
    }
    mmm_img_u8_mut_t im = {0, 0, 0, 0, NULL};
    st = mmm_cv_imread_native(path, &im);
    if (st != MMM_OK) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                 "%s: cannot decode the image (corrupt, or a format OpenCV cannot read)%s%s",
                 path, st == MMM_E_IO ? "" : ": ", st == MMM_E_IO ? "" : mmm_status_str(st));
        return MMM_E_DECODE;
    }
    swap_rb(&im); /* BGR -> RGB */
    size_t n = (size_t)im.stride * im.height;
    st = out_camera(o, cfg->channel_camera, utime, im.width, im.height, im.stride,
                    im.channels == 1 ? MMM_PIXFMT_GRAY : MMM_PIXFMT_RGB, im.data, n);
    free(im.data);
    if (st == MMM_OK) {
        stats->frames_raw++;
        stats->image_bytes += n;
    }
    return st;
}

mmm_status_t mmm_import_folder(const mmm_import_folder_config_t *cfg, mmm_import_stats_t *stats)
{
    mmm_import_stats_t local;
    if (!stats)
        stats = &local;
    stats_zero(stats);
    if (!cfg || !cfg->images_dir || !cfg->out_path || !cfg->channel_camera ||
        !cfg->channel_pose || !*cfg->channel_camera || !*cfg->channel_pose)
        return MMM_E_INVAL;
    if (!cfg->poses_csv && (!(cfg->spacing_m > 0.0) || !isfinite(cfg->spacing_m) ||
                            !(cfg->fps > 0.0) || !isfinite(cfg->fps)))
        return MMM_E_INVAL;

    mmm_log_fn log = cfg->log;
    void *lu = cfg->log_user;
    imp_list_t list = {0};
    imp_out_t out;
    memset(&out, 0, sizeof out);
    mmm_import_csv_t csv;
    memset(&csv, 0, sizeof csv);
    uint8_t *fbuf = NULL, *vbuf = NULL;
    size_t fcap = 0, vcap = 0;
    char *path = NULL;
    mmm_status_t st;

    st = list_dir(cfg->images_dir, 0, &list, &stats->files_ignored, log, lu);
    if (st != MMM_OK)
        goto fail;
    if (list.n == 0) {
        mmm_logf(log, lu, MMM_LOG_ERROR,
                 "%s: no image files (jpg, jpeg, png, pgm, ppm, pnm, bmp, tif, tiff, webp)",
                 cfg->images_dir);
        st = MMM_E_IO;
        goto fail;
    }
    if (cfg->poses_csv) {
        st = mmm_import_csv_open(&csv, cfg->poses_csv, log, lu);
        if (st != MMM_OK)
            goto fail;
    }
    st = out_open(&out, cfg->out_path, log, lu);
    if (st != MMM_OK)
        goto fail;

    double px = 0.0, py = 0.0, s = 0.0;
    int64_t prev_utime = 0;
    for (size_t i = 0; i < list.n; i++) {
        free(path);
        path = join_path(cfg->images_dir, list.v[i].name);
        if (!path) {
            st = MMM_E_NOMEM;
            goto fail;
        }
        int64_t utime;
        double x, y, yaw;
        if (cfg->poses_csv) {
            double v[3];
            st = mmm_import_csv_next(&csv, 3, &utime, v);
            if (st == MMM_E_EOF) {
                mmm_logf(log, lu, MMM_LOG_ERROR,
                         "%s:%llu: %llu pose rows for %zu images (no row for %s)",
                         cfg->poses_csv, (unsigned long long)csv.line_no,
                         (unsigned long long)csv.rows, list.n, list.v[i].name);
                st = MMM_E_DECODE;
            }
            if (st != MMM_OK)
                goto fail;
            if (i > 0 && utime <= prev_utime) {
                mmm_logf(log, lu, MMM_LOG_ERROR,
                         "%s:%llu: utime %lld does not increase (previous row: %lld)",
                         cfg->poses_csv, (unsigned long long)csv.line_no, (long long)utime,
                         (long long)prev_utime);
                st = MMM_E_DECODE;
                goto fail;
            }
            x = v[0];
            y = v[1];
            yaw = v[2];
            if (!isfinite(x) || !isfinite(y) || !isfinite(yaw)) {
                mmm_logf(log, lu, MMM_LOG_ERROR, "%s:%llu: NaN/inf in the pose",
                         cfg->poses_csv, (unsigned long long)csv.line_no);
                st = MMM_E_DECODE;
                goto fail;
            }
            if (i > 0)
                s += hypot(x - px, y - py);
            px = x;
            py = y;
        } else {
            utime = cfg->start_utime + llround((double)i * 1e6 / cfg->fps);
            s = (double)i * cfg->spacing_m;
            x = s;
            y = 0.0;
            yaw = 0.0;
        }
        prev_utime = utime;
        st = out_pose(&out, cfg->channel_pose, &out.seq_pose, utime, s, x, y, yaw);
        if (st != MMM_OK)
            goto fail;
        stats->poses++;
        st = folder_camera(cfg, &out, path, utime, &fbuf, &fcap, &vbuf, &vcap, stats);
        if (st != MMM_OK)
            goto fail;
        if (stats->frames == 0)
            stats->first_utime = utime;
        stats->frames++;
        stats->last_utime = utime;
        stats->route_m = s;
        if (progress(cfg->progress, cfg->progress_user, i + 1, list.n)) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "interrupted after %zu of %zu frames", i + 1,
                     list.n);
            st = MMM_E_IO;
            goto fail;
        }
    }
    if (cfg->poses_csv) {
        int64_t ut;
        double v[3];
        st = mmm_import_csv_next(&csv, 3, &ut, v);
        if (st == MMM_OK) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "%s:%llu: more pose rows than the %zu images",
                     cfg->poses_csv, (unsigned long long)csv.line_no, list.n);
            st = MMM_E_DECODE;
        }
        if (st != MMM_E_EOF)
            goto fail;
    }
    st = out_finish(&out, &stats->log_bytes);
    if (st != MMM_OK)
        goto fail;
    st = MMM_OK;
fail:
    out_close(&out);
    mmm_import_csv_close(&csv);
    free(path);
    free(vbuf);
    free(fbuf);
    list_free(&list);
    return st;
}

/* ---- NCLT ------------------------------------------------------------------------------------ */

mmm_import_nclt_config_t mmm_import_nclt_config_default(void)
{
    mmm_import_nclt_config_t c;
    memset(&c, 0, sizeof c);
    c.cam = 5;
    c.channel_camera = "CAMERA";
    c.channel_pose = "POSE";
    c.channel_pose_gt = "POSE_GT";
    return c;
}

static int file_exists(const char *p, int want_dir)
{
    struct stat sb;
    if (stat(p, &sb) != 0)
        return 0;
    return want_dir ? S_ISDIR(sb.st_mode) : S_ISREG(sb.st_mode);
}

/* Pick the session date: the given one, or the only folder under images/. */
static mmm_status_t nclt_date(const mmm_import_nclt_config_t *cfg, char **date)
{
    if (cfg->date) {
        *date = str_dup(cfg->date);
        return *date ? MMM_OK : MMM_E_NOMEM;
    }
    char *dir = join_path(cfg->session_dir, "images");
    if (!dir)
        return MMM_E_NOMEM;
    imp_list_t l = {0};
    mmm_status_t st = list_dir(dir, 2, &l, NULL, cfg->log, cfg->log_user);
    if (st == MMM_OK && l.n != 1) {
        if (l.n == 0)
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "%s: no session date folder (images/<date>/lb3/Cam<k>/)", dir);
        else
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "%s: %zu session folders (%s, %s, ...); choose one with --date", dir, l.n,
                     l.v[0].name, l.v[1].name);
        st = MMM_E_IO;
    }
    if (st == MMM_OK) {
        *date = l.v[0].name;
        l.v[0].name = NULL;
    }
    list_free(&l);
    free(dir);
    return st;
}

mmm_status_t mmm_import_nclt(const mmm_import_nclt_config_t *cfg, mmm_import_stats_t *stats)
{
    mmm_import_stats_t local;
    if (!stats)
        stats = &local;
    stats_zero(stats);
    if (!cfg || !cfg->session_dir || !cfg->out_path || cfg->cam < 0 || cfg->cam > 5 ||
        !cfg->channel_camera || !cfg->channel_pose || !cfg->channel_pose_gt ||
        !*cfg->channel_camera || !*cfg->channel_pose || !*cfg->channel_pose_gt)
        return MMM_E_INVAL;
    mmm_log_fn log = cfg->log;
    void *lu = cfg->log_user;
    char *date = NULL, *img_dir = NULL, *gt_path = NULL, *odo_path = NULL, *path = NULL;
    imp_list_t list = {0};
    imp_out_t out;
    memset(&out, 0, sizeof out);
    mmm_import_track_t odo, gt;
    memset(&odo, 0, sizeof odo);
    memset(&gt, 0, sizeof gt);
    uint8_t *rbuf = NULL;
    size_t rcap = 0;
    mmm_img_u8_mut_t im = {0, 0, 0, 0, NULL};
    mmm_status_t st;

    if (!file_exists(cfg->session_dir, 1)) {
        mmm_logf(log, lu, MMM_LOG_ERROR, "%s: no such NCLT session folder", cfg->session_dir);
        st = MMM_E_IO;
        goto fail;
    }
    st = nclt_date(cfg, &date);
    if (st != MMM_OK)
        goto fail;
    {
        size_t n = strlen(cfg->session_dir) + strlen(date) + 96;
        img_dir = malloc(n);
        gt_path = malloc(n);
        odo_path = malloc(n);
        if (!img_dir || !gt_path || !odo_path) {
            st = MMM_E_NOMEM;
            goto fail;
        }
        snprintf(img_dir, n, "%s/images/%s/lb3/Cam%d", cfg->session_dir, date, cfg->cam);
        snprintf(gt_path, n, "%s/groundtruth_%s.csv", cfg->session_dir, date);
        snprintf(odo_path, n, "%s/sensor_data/%s/odometry_mu_100hz.csv", cfg->session_dir,
                 date);
    }
    if (!file_exists(img_dir, 1)) {
        mmm_logf(log, lu, MMM_LOG_ERROR, "%s: missing NCLT image folder", img_dir);
        st = MMM_E_IO;
        goto fail;
    }
    const char *need[2] = {odo_path, gt_path};
    for (int k = 0; k < 2; k++)
        if (!file_exists(need[k], 0)) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "%s: missing NCLT file", need[k]);
            st = MMM_E_IO;
            goto fail;
        }
    st = list_dir(img_dir, 1, &list, &stats->files_ignored, log, lu);
    if (st != MMM_OK)
        goto fail;
    if (list.n == 0) {
        mmm_logf(log, lu, MMM_LOG_ERROR, "%s: no <utime>.tiff images", img_dir);
        st = MMM_E_IO;
        goto fail;
    }
    /* columns after utime: x y z roll pitch yaw|heading */
    st = mmm_import_track_open(&odo, odo_path, 6, 0, 1, 5, log, lu);
    if (st != MMM_OK)
        goto fail;
    st = mmm_import_track_open(&gt, gt_path, 6, 0, 1, 5, log, lu);
    if (st != MMM_OK)
        goto fail;
    st = out_open(&out, cfg->out_path, log, lu);
    if (st != MMM_OK)
        goto fail;

    double s0_odo = 0.0, s0_gt = 0.0;
    for (size_t i = 0; i < list.n; i++) {
        int64_t utime = list.v[i].utime;
        int in_o = 0, in_g = 0;
        double so, xo, yo, wo, sg, xg, yg, wg;
        st = mmm_import_track_at(&odo, utime, &in_o, &so, &xo, &yo, &wo);
        if (st != MMM_OK)
            goto fail;
        st = mmm_import_track_at(&gt, utime, &in_g, &sg, &xg, &yg, &wg);
        if (st != MMM_OK)
            goto fail;
        if (!in_o || !in_g) {
            stats->frames_out_of_range++;
        } else {
            free(path);
            path = join_path(img_dir, list.v[i].name);
            if (!path) {
                st = MMM_E_NOMEM;
                goto fail;
            }
            st = mmm_cv_imread_native(path, &im);
            if (st != MMM_OK) {
                mmm_logf(log, lu, MMM_LOG_ERROR, "%s: cannot read the TIFF image%s%s", path,
                         st == MMM_E_IO ? " (corrupt or not an image)" : ": ",
                         st == MMM_E_IO ? "" : mmm_status_str(st));
                st = MMM_E_DECODE;
                goto fail;
            }
            /* NCLT stores the Ladybug images rotated; a 90 degree CLOCKWISE turn (k = 1)
             * makes them upright: width and height swap. */
            size_t rstride = (size_t)im.height * im.channels;
            st = grow(&rbuf, &rcap, rstride * im.width);
            if (st != MMM_OK)
                goto fail;
            mmm_img_u8_t src = {im.width, im.height, im.stride, im.channels, im.data};
            mmm_img_u8_mut_t rot = {im.height, im.width, (uint32_t)rstride, im.channels, rbuf};
            st = mmm_cv_rotate90(&src, 1, &rot);
            free(im.data);
            im.data = NULL;
            if (st != MMM_OK) {
                mmm_logf(log, lu, MMM_LOG_ERROR, "%s: rotation failed (%s)", path,
                         mmm_status_str(st));
                goto fail;
            }
            if (stats->frames == 0) {
                s0_odo = so;
                s0_gt = sg;
                stats->first_utime = utime;
            }
            st = out_pose(&out, cfg->channel_pose, &out.seq_pose, utime, so - s0_odo, xo, yo, wo);
            if (st != MMM_OK)
                goto fail;
            stats->poses++;
            st = out_pose(&out, cfg->channel_pose_gt, &out.seq_gt, utime, sg - s0_gt, xg, yg, wg);
            if (st != MMM_OK)
                goto fail;
            stats->poses_gt++;
            if (cfg->encode_png) {
                mmm_img_u8_t rv = {rot.width, rot.height, rot.stride, rot.channels, rot.data};
                uint8_t *png = NULL;
                size_t plen = 0;
                st = mmm_cv_encode(&rv, ".png", 0, &png, &plen);
                if (st != MMM_OK) {
                    mmm_logf(log, lu, MMM_LOG_ERROR, "%s: PNG encoding failed (%s)", path,
                             mmm_status_str(st));
                    goto fail;
                }
                st = out_camera(&out, cfg->channel_camera, utime, rot.width, rot.height, 0,
                                MMM_PIXFMT_PNG, png, plen);
                free(png);
                stats->image_bytes += plen;
                stats->frames_passthrough++;
            } else {
                swap_rb(&rot); /* BGR -> RGB */
                size_t n = (size_t)rot.stride * rot.height;
                st = out_camera(&out, cfg->channel_camera, utime, rot.width, rot.height,
                                rot.stride, rot.channels == 1 ? MMM_PIXFMT_GRAY : MMM_PIXFMT_RGB,
                                rot.data, n);
                stats->image_bytes += n;
                stats->frames_raw++;
            }
            if (st != MMM_OK)
                goto fail;
            stats->frames++;
            stats->last_utime = utime;
            stats->route_m = so - s0_odo;
        }
        if (progress(cfg->progress, cfg->progress_user, i + 1, list.n)) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "interrupted after %zu of %zu images", i + 1,
                     list.n);
            st = MMM_E_IO;
            goto fail;
        }
    }
    stats->rows_nonfinite = odo.rows_nonfinite + gt.rows_nonfinite;
    if (stats->frames == 0) {
        mmm_logf(log, lu, MMM_LOG_ERROR,
                 "%s: none of the %zu images lies within the time span of %s and %s", img_dir,
                 list.n, odo_path, gt_path);
        st = MMM_E_IO;
        goto fail;
    }
    st = out_finish(&out, &stats->log_bytes);
fail:
    if (stats->rows_nonfinite == 0)
        stats->rows_nonfinite = odo.rows_nonfinite + gt.rows_nonfinite;
    out_close(&out);
    mmm_import_track_close(&gt);
    mmm_import_track_close(&odo);
    free(im.data);
    free(rbuf);
    free(path);
    list_free(&list);
    free(odo_path);
    free(gt_path);
    free(img_dir);
    free(date);
    return st;
}

/* ---- log writer for the other importer files (mmm_import_internal.h) -------------------- */

struct mmm_import_log {
    imp_out_t o;
};

mmm_status_t mmm_import_log_open(const char *path, mmm_log_fn log, void *log_user,
                                 mmm_import_log_t **out)
{
    if (!path || !out)
        return MMM_E_INVAL;
    *out = NULL;
    mmm_import_log_t *l = calloc(1, sizeof *l);
    if (!l)
        return MMM_E_NOMEM;
    mmm_status_t st = out_open(&l->o, path, log, log_user);
    if (st != MMM_OK) {
        out_close(&l->o);
        free(l);
        return st;
    }
    *out = l;
    return MMM_OK;
}

mmm_status_t mmm_import_log_reserve(mmm_import_log_t *l, size_t image_bytes)
{
    if (!l || image_bytes > IMP_MAX_FILE_BYTES)
        return MMM_E_INVAL;
    return grow(&l->o.buf, &l->o.cap, image_bytes + 1024);
}

mmm_status_t mmm_import_log_camera(mmm_import_log_t *l, const char *channel, int64_t utime,
                                   uint32_t w, uint32_t h, uint32_t stride, int32_t pixfmt,
                                   const uint8_t *data, size_t n)
{
    if (!l || !channel || !data)
        return MMM_E_INVAL;
    return out_camera(&l->o, channel, utime, w, h, stride, pixfmt, data, n);
}

mmm_status_t mmm_import_log_pose(mmm_import_log_t *l, const char *channel, int64_t utime,
                                 double s_m, double x_m, double y_m, double yaw_rad)
{
    if (!l || !channel)
        return MMM_E_INVAL;
    return out_pose(&l->o, channel, &l->o.seq_pose, utime, s_m, x_m, y_m, yaw_rad);
}

mmm_status_t mmm_import_log_finish(mmm_import_log_t *l, uint64_t *log_bytes)
{
    if (!l || !log_bytes || !l->o.ev)
        return MMM_E_INVAL;
    return out_finish(&l->o, log_bytes);
}

void mmm_import_log_close(mmm_import_log_t *l)
{
    if (!l)
        return;
    out_close(&l->o);
    free(l);
}
