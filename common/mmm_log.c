#include "mmm_log.h"

#include <stdio.h>
#include <stdlib.h>

void mmm_logf(mmm_log_fn fn, void *user, int level, const char *fmt, ...)
{
    if (!fn)
        return;
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    fn(user, level, buf);
}

void mmm_log_stderr(void *user, int level, const char *msg)
{
    static const char *const names[] = {"error", "warning", "info", "debug"};
    if (level > MMM_LOG_INFO && !getenv("MMM_VERBOSE"))
        return;
    const char *prog = user ? (const char *)user : "mmm";
    const char *lv = (level >= 0 && level <= MMM_LOG_DEBUG) ? names[level] : "log";
    fprintf(stderr, "%s: %s: %s\n", prog, lv, msg);
}

int mmm_ratelimit_ok(mmm_ratelimit_t *r, int64_t now_utime, int64_t period_us,
                     uint64_t *out_suppressed)
{
    if (r->last_utime == 0 || now_utime - r->last_utime >= period_us ||
        now_utime < r->last_utime) {
        if (out_suppressed)
            *out_suppressed = r->suppressed;
        r->suppressed = 0;
        r->last_utime = now_utime ? now_utime : 1;
        return 1;
    }
    r->suppressed++;
    return 0;
}
