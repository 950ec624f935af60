/* mmm_mc.c - multicut problem: settings, objective, validity, plain loader, CSR objective.
 * The solver driver (decomposition + threads) is in mmm_mc_solve.c. See mmm_mc.h. */
#include "mmm_mc.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "mmm_mc_internal.h"

void mmm_mc_settings_default(mmm_mc_settings_t *s)
{
    if (!s)
        return;
    memset(s, 0, sizeof(*s));
    s->threads = MMM_MC_THREADS_DEFAULT;
    s->kl_outer_max = MMM_MC_KL_OUTER_DEFAULT;
    s->kl_inner_max = 0;
    s->run_kl = 1;
    s->kl_singleton_patience = MMM_MC_KL_SINGLETON_PATIENCE_DEFAULT;
    s->kl_singleton_scale = MMM_MC_KL_SINGLETON_SCALE_DEFAULT;
    s->starts = MMM_MC_STARTS_DEFAULT;
    s->start_singleton_patience = MMM_MC_START_SINGLETON_PATIENCE_DEFAULT;
    s->kl_perturb = MMM_MC_PERTURB_DEFAULT;
    s->kl_perturb_min_v = MMM_MC_PERTURB_MIN_V_DEFAULT;
    s->epsilon = MMM_MC_EPSILON_DEFAULT;
}

mmm_status_t mmm_mc_settings_check(const mmm_mc_settings_t *s)
{
    if (!s)
        return MMM_E_INVAL;
    if (s->threads > MMM_MC_THREADS_MAX || s->starts > MMM_MC_STARTS_MAX)
        return MMM_E_INVAL;
    if (!isfinite(s->epsilon) || s->epsilon < 0.0)
        return MMM_E_INVAL;
    return MMM_OK;
}

/* ---- objective ---- */

mmm_status_t mmm_mc_objective(uint32_t n_vertices, uint32_t n_edges, const uint32_t *edge_u,
                              const uint32_t *edge_v, const double *cost, const uint32_t *labels,
                              double *out_objective)
{
    if (!out_objective || (n_edges && (!edge_u || !edge_v || !cost || !labels)))
        return MMM_E_INVAL;
    mmm_mc_kahan_t k = {0.0, 0.0};
    for (uint32_t e = 0; e < n_edges; e++) {
        uint32_t u = edge_u[e], v = edge_v[e];
        if (u >= n_vertices || v >= n_vertices)
            return MMM_E_INVAL;
        if (labels[u] != labels[v])
            mmm_mc_kahan_add(&k, cost[e]);
    }
    *out_objective = k.sum;
    return MMM_OK;
}

double mmm_mc_csr_objective(const mmm_mc_csr_t *g, const uint32_t *labels)
{
    mmm_mc_kahan_t k = {0.0, 0.0};
    for (uint32_t i = 0; i < g->n; i++) {
        const uint32_t li = labels[i];
        for (size_t j = g->off[i]; j < g->off[i + 1]; j++) {
            uint32_t b = g->nbr[j];
            if (b > i && labels[b] != li)
                mmm_mc_kahan_add(&k, g->w[j]);
        }
    }
    return k.sum;
}

/* ---- validity ---- */

static uint32_t mc_find(uint32_t *p, uint32_t x)
{
    while (p[x] != x) {
        p[x] = p[p[x]];
        x = p[x];
    }
    return x;
}

mmm_status_t mmm_mc_check(uint32_t n_vertices, uint32_t n_edges, const uint32_t *edge_u,
                          const uint32_t *edge_v, const uint32_t *labels, int *out_valid,
                          uint32_t *out_components)
{
    if (!out_valid || (n_vertices && !labels) || (n_edges && (!edge_u || !edge_v)))
        return MMM_E_INVAL;
    *out_valid = 0;
    for (uint32_t v = 0; v < n_vertices; v++)
        if (labels[v] >= n_vertices)
            return MMM_E_INVAL;
    for (uint32_t e = 0; e < n_edges; e++)
        if (edge_u[e] >= n_vertices || edge_v[e] >= n_vertices)
            return MMM_E_INVAL;
    size_t nv = n_vertices ? n_vertices : 1;
    uint32_t *p = malloc(nv * sizeof(uint32_t));
    uint32_t *first = malloc(nv * sizeof(uint32_t));
    if (!p || !first) {
        free(p);
        free(first);
        return MMM_E_NOMEM;
    }
    for (uint32_t v = 0; v < n_vertices; v++) {
        p[v] = v;
        first[v] = UINT32_MAX;
    }
    for (uint32_t e = 0; e < n_edges; e++) {
        uint32_t u = edge_u[e], v = edge_v[e];
        if (labels[u] != labels[v])
            continue;
        uint32_t a = mc_find(p, u), b = mc_find(p, v);
        if (a != b) {
            if (a < b)
                p[b] = a;
            else
                p[a] = b;
        }
    }
    int valid = 1;
    uint32_t comps = 0;
    for (uint32_t v = 0; v < n_vertices; v++) {
        uint32_t r = mc_find(p, v), l = labels[v];
        if (first[l] == UINT32_MAX) {
            first[l] = r;
            comps++;
        } else if (first[l] != r) {
            valid = 0; /* one label, two components of uncut edges */
        }
    }
    free(p);
    free(first);
    *out_valid = valid;
    if (out_components)
        *out_components = comps;
    return MMM_OK;
}

/* ---- plain loader ---- */

#define MC_READ_CHUNK (1u << 20)

typedef struct mc_src {
    int fd;     /* read end */
    int filefd; /* the file itself (when fd is a pipe from gzip) */
    pid_t pid;  /* gzip child, or -1 */
} mc_src_t;

static mmm_status_t mc_src_open(const char *path, mc_src_t *s, mmm_log_fn log, void *lu)
{
    s->fd = s->filefd = -1;
    s->pid = -1;
    int fd = open(path, O_RDONLY);
    if (fd < 0) {
        mmm_logf(log, lu, MMM_LOG_ERROR, "%s: cannot open: %s", path, strerror(errno));
        return MMM_E_IO;
    }
    unsigned char magic[2] = {0, 0};
    ssize_t r = read(fd, magic, 2);
    if (r == 2 && magic[0] == 0x1f && magic[1] == 0x8b) {
        if (lseek(fd, 0, SEEK_SET) != 0) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "%s: cannot seek: %s", path, strerror(errno));
            close(fd);
            return MMM_E_IO;
        }
        int pp[2];
        if (pipe(pp) != 0) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "%s: pipe: %s", path, strerror(errno));
            close(fd);
            return MMM_E_IO;
        }
        pid_t pid = fork();
        if (pid < 0) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "%s: fork: %s", path, strerror(errno));
            close(pp[0]);
            close(pp[1]);
            close(fd);
            return MMM_E_IO;
        }
        if (pid == 0) {
            int dn = open("/dev/null", O_WRONLY);
            if (dup2(fd, 0) < 0 || dup2(pp[1], 1) < 0)
                _exit(127);
            if (dn >= 0)
                (void)dup2(dn, 2);
            close(pp[0]);
            execlp("gzip", "gzip", "-dc", (char *)NULL);
            _exit(127);
        }
        close(pp[1]);
        s->fd = pp[0];
        s->filefd = fd;
        s->pid = pid;
        return MMM_OK;
    }
    if (r < 0 || lseek(fd, 0, SEEK_SET) != 0) {
        mmm_logf(log, lu, MMM_LOG_ERROR, "%s: cannot read: %s", path, strerror(errno));
        close(fd);
        return MMM_E_IO;
    }
    s->fd = fd;
    return MMM_OK;
}

/* Close; returns MMM_E_IO when gzip failed (unless `quiet`, when the read already failed). */
static mmm_status_t mc_src_close(mc_src_t *s, const char *path, int quiet, mmm_log_fn log,
                                 void *lu)
{
    mmm_status_t st = MMM_OK;
    if (s->fd >= 0)
        close(s->fd);
    if (s->filefd >= 0)
        close(s->filefd);
    if (s->pid > 0) {
        int ws = 0;
        if (quiet)
            kill(s->pid, SIGTERM);
        while (waitpid(s->pid, &ws, 0) < 0 && errno == EINTR) {
        }
        if (!quiet && !(WIFEXITED(ws) && WEXITSTATUS(ws) == 0)) {
            mmm_logf(log, lu, MMM_LOG_ERROR,
                     "%s: gzip -dc failed (status %d): corrupt or truncated .gz?", path,
                     WIFEXITED(ws) ? WEXITSTATUS(ws) : -1);
            st = MMM_E_IO;
        }
    }
    s->fd = s->filefd = -1;
    s->pid = -1;
    return st;
}

static inline int mc_is_blank(char c)
{
    return c == ' ' || c == '\t' || c == '\r';
}

static const char *mc_skip_blank(const char *p, const char *end)
{
    while (p < end && mc_is_blank(*p))
        p++;
    return p;
}

/* Unsigned decimal; NULL when no digit or overflow of 64 bits. */
static const char *mc_parse_u64(const char *p, const char *end, uint64_t *out)
{
    uint64_t v = 0;
    const char *s = p;
    while (p < end && *p >= '0' && *p <= '9') {
        uint64_t d = (uint64_t)(*p - '0');
        if (v > (UINT64_MAX - d) / 10)
            return NULL;
        v = v * 10 + d;
        p++;
    }
    if (p == s)
        return NULL;
    *out = v;
    return p;
}

static const double mc_pow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                    1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                    1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* Decimal floating point; the fast path is exact (mantissa <= 2^53, |exp10| <= 22: one
 * correctly rounded IEEE operation), everything else goes through strtod, so the value is
 * always the correctly rounded one. NULL when not a number. */
static const char *mc_parse_double(const char *p, const char *end, double *out)
{
    const char *s = p;
    int neg = 0;
    if (p < end && (*p == '-' || *p == '+')) {
        neg = *p == '-';
        p++;
    }
    uint64_t mant = 0;
    int nd = 0, exp10 = 0, any = 0, inexact = 0;
    while (p < end && *p >= '0' && *p <= '9') {
        any = 1;
        if (nd < 19) {
            mant = mant * 10 + (uint64_t)(*p - '0');
            if (mant)
                nd++;
        } else {
            exp10++;
            inexact = 1;
        }
        p++;
    }
    if (p < end && *p == '.') {
        p++;
        while (p < end && *p >= '0' && *p <= '9') {
            any = 1;
            if (nd < 19) {
                mant = mant * 10 + (uint64_t)(*p - '0');
                if (mant)
                    nd++;
                exp10--;
            } else {
                inexact = 1;
            }
            p++;
        }
    }
    if (!any)
        goto slow;
    if (p < end && (*p == 'e' || *p == 'E')) {
        const char *q = p + 1;
        int eneg = 0;
        if (q < end && (*q == '-' || *q == '+')) {
            eneg = *q == '-';
            q++;
        }
        if (!(q < end && *q >= '0' && *q <= '9'))
            return NULL;
        int e = 0;
        while (q < end && *q >= '0' && *q <= '9') {
            if (e < 100000)
                e = e * 10 + (*q - '0');
            q++;
        }
        exp10 += eneg ? -e : e;
        p = q;
    }
    if (!inexact && mant <= (1ull << 53) && exp10 >= -22 && exp10 <= 22) {
        double v = (double)mant;
        v = exp10 < 0 ? v / mc_pow10[-exp10] : v * mc_pow10[exp10];
        *out = neg ? -v : v;
        return p;
    }
slow:;
    char buf[128];
    const char *t = s;
    while (t < end && !mc_is_blank(*t) && *t != '\n')
        t++;
    size_t len = (size_t)(t - s);
    if (len == 0 || len >= sizeof(buf))
        return NULL;
    memcpy(buf, s, len);
    buf[len] = '\0';
    char *ep = NULL;
    double v = strtod(buf, &ep);
    if (ep == buf)
        return NULL;
    *out = v;
    return s + (ep - buf);
}

typedef struct mc_loader {
    const char *path;
    mmm_log_fn log;
    void *lu;
    uint64_t line;
    int have_header;
    uint32_t n, m, count;
    uint32_t cap; /* edges allocated so far: grows with the lines read, up to m */
    mmm_mc_problem_t *p;
} mc_loader_t;

/* First allocation of the edge arrays: the header's m is not trusted for memory (a corrupt
 * header would ask for gigabytes before any line is read); the arrays double as lines come. */
#define MC_EDGES_FIRST_CAP 4096u

static int mc_grow(mc_loader_t *L)
{
    uint64_t want = L->cap ? 2ull * L->cap : MC_EDGES_FIRST_CAP;
    if (want > L->m)
        want = L->m ? L->m : 1;
    mmm_mc_problem_t *pr = L->p;
    uint32_t *u = realloc(pr->edge_u, (size_t)want * sizeof(uint32_t));
    if (u)
        pr->edge_u = u;
    uint32_t *v = u ? realloc(pr->edge_v, (size_t)want * sizeof(uint32_t)) : NULL;
    if (v)
        pr->edge_v = v;
    double *c = v ? realloc(pr->cost, (size_t)want * sizeof(double)) : NULL;
    if (c)
        pr->cost = c;
    if (!c)
        return 0;
    L->cap = (uint32_t)want;
    return 1;
}

static mmm_status_t mc_bad(mc_loader_t *L, const char *what)
{
    mmm_logf(L->log, L->lu, MMM_LOG_ERROR, "%s:%llu: %s", L->path, (unsigned long long)L->line,
             what);
    return MMM_E_DECODE;
}

static mmm_status_t mc_line(mc_loader_t *L, const char *p, const char *end)
{
    p = mc_skip_blank(p, end);
    if (p == end || *p == '#')
        return MMM_OK;
    if (!L->have_header) {
        uint64_t n, m;
        const char *q = mc_parse_u64(p, end, &n);
        if (!q || !mc_is_blank(*q))
            return mc_bad(L, "bad header: expected \"n m\"");
        q = mc_skip_blank(q, end);
        q = mc_parse_u64(q, end, &m);
        if (!q || mc_skip_blank(q, end) != end)
            return mc_bad(L, "bad header: expected \"n m\"");
        if (n > UINT32_MAX || m >= (1ull << 31))
            return mc_bad(L, "bad header: n must be < 2^32 and m < 2^31");
        L->n = (uint32_t)n;
        L->m = (uint32_t)m;
        L->have_header = 1;
        mmm_mc_problem_t *pr = L->p;
        pr->n_vertices = L->n;
        pr->n_edges = 0;
        if (!mc_grow(L)) {
            mmm_logf(L->log, L->lu, MMM_LOG_ERROR, "%s: out of memory for %llu edges", L->path,
                     (unsigned long long)m);
            return MMM_E_NOMEM;
        }
        return MMM_OK;
    }
    if (L->count >= L->m)
        return mc_bad(L, "more edge lines than m of the header");
    if (L->count >= L->cap && !mc_grow(L)) {
        mmm_logf(L->log, L->lu, MMM_LOG_ERROR, "%s: out of memory for %llu edges", L->path,
                 (unsigned long long)L->m);
        return MMM_E_NOMEM;
    }
    uint64_t u, v;
    double c;
    const char *q = mc_parse_u64(p, end, &u);
    if (!q || q == end || !mc_is_blank(*q))
        return mc_bad(L, "bad edge line: expected \"u v cost\"");
    q = mc_parse_u64(mc_skip_blank(q, end), end, &v);
    if (!q || q == end || !mc_is_blank(*q))
        return mc_bad(L, "bad edge line: expected \"u v cost\"");
    q = mc_parse_double(mc_skip_blank(q, end), end, &c);
    if (!q || mc_skip_blank(q, end) != end)
        return mc_bad(L, "bad edge line: expected \"u v cost\"");
    if (u >= L->n || v >= L->n)
        return mc_bad(L, "vertex id out of range (must be < n of the header)");
    if (!isfinite(c))
        return mc_bad(L, "cost is not finite");
    L->p->edge_u[L->count] = (uint32_t)u;
    L->p->edge_v[L->count] = (uint32_t)v;
    L->p->cost[L->count] = c;
    L->count++;
    return MMM_OK;
}

mmm_status_t mmm_mc_load_plain(const char *path, mmm_log_fn log, void *log_user,
                               mmm_mc_problem_t **out)
{
    if (!path || !out)
        return MMM_E_INVAL;
    *out = NULL;
    mc_loader_t L = {.path = path, .log = log, .lu = log_user};
    mc_src_t src;
    char *buf = NULL;
    mmm_status_t st = MMM_OK;
    L.p = calloc(1, sizeof(*L.p));
    if (!L.p)
        return MMM_E_NOMEM;
    st = mc_src_open(path, &src, log, log_user);
    if (st != MMM_OK)
        goto fail_src;
    buf = malloc(2 * (size_t)MC_READ_CHUNK);
    if (!buf) {
        st = MMM_E_NOMEM;
        goto fail;
    }
    size_t have = 0;
    int eof = 0;
    while (!eof) {
        ssize_t r = read(src.fd, buf + have, 2 * (size_t)MC_READ_CHUNK - have);
        if (r < 0) {
            if (errno == EINTR)
                continue;
            mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: read error after line %llu: %s", path,
                     (unsigned long long)L.line, strerror(errno));
            st = MMM_E_IO;
            goto fail;
        }
        if (r == 0)
            eof = 1;
        have += (size_t)r;
        const char *p = buf, *end = buf + have;
        for (;;) {
            const char *nl = memchr(p, '\n', (size_t)(end - p));
            if (!nl) {
                if (eof && p < end) {
                    L.line++;
                    st = mc_line(&L, p, end);
                    if (st != MMM_OK)
                        goto fail;
                    p = end;
                }
                break;
            }
            L.line++;
            st = mc_line(&L, p, nl);
            if (st != MMM_OK)
                goto fail;
            p = nl + 1;
        }
        size_t rest = (size_t)(end - p);
        if (rest >= (size_t)MC_READ_CHUNK) {
            L.line++;
            st = mc_bad(&L, "line too long");
            goto fail;
        }
        memmove(buf, p, rest);
        have = rest;
    }
    free(buf);
    buf = NULL;
    st = mc_src_close(&src, path, 0, log, log_user);
    if (st != MMM_OK)
        goto fail_src;
    if (!L.have_header) {
        st = mc_bad(&L, "no header line \"n m\" (empty file)");
        goto fail_src;
    }
    if (L.count != L.m) {
        char msg[160];
        snprintf(msg, sizeof(msg), "file ends after %u edge lines, header says m = %u", L.count,
                 L.m);
        st = mc_bad(&L, msg);
        goto fail_src;
    }
    L.p->n_edges = L.m;
    *out = L.p;
    return MMM_OK;
fail:
    free(buf);
    (void)mc_src_close(&src, path, 1, log, log_user);
fail_src:
    mmm_mc_problem_destroy(L.p);
    return st;
}

void mmm_mc_problem_destroy(mmm_mc_problem_t *p)
{
    if (!p)
        return;
    free(p->edge_u);
    free(p->edge_v);
    free(p->cost);
    free(p);
}
