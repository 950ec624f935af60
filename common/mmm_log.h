/* mmm_log.h - the logging hook. Libraries never print; they call the config's mmm_log_fn.
 * Tools install mmm_log_stderr (or their own). Thread-safety: a hook is called from the
 * thread that runs the library call. Allocates: never. */
#ifndef MMM_LOG_H
#define MMM_LOG_H

#include <stdarg.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum { MMM_LOG_ERROR = 0, MMM_LOG_WARN = 1, MMM_LOG_INFO = 2, MMM_LOG_DEBUG = 3 };

/** Log sink. @param[in] msg NUL-terminated, borrowed for the call only. */
typedef void (*mmm_log_fn)(void *user, int level, const char *msg);

/** Format into a stack buffer (truncated at 512 bytes) and pass to fn; fn NULL = silent.
 *  Allocates: never. */
void mmm_logf(mmm_log_fn fn, void *user, int level, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/** A sink for tools: writes "<prefix>: <level>: msg\n" to stderr; user is the prefix
 *  (const char *, e.g. the program name), levels above MMM_LOG_INFO are shown only when the
 *  MMM_VERBOSE environment variable is set. */
void mmm_log_stderr(void *user, int level, const char *msg);

/** Rate limiter for repeated log lines: the first event logs, then at most one per period. */
typedef struct mmm_ratelimit {
    int64_t last_utime; /**< utime of the last line let through, us; 0 = never */
    uint64_t suppressed; /**< events swallowed since the last line let through */
} mmm_ratelimit_t;

/** Decide whether to log an event at now_utime (us), at most one line per period_us.
 *  @return 1 to log (and *out_suppressed = events swallowed since the previous line), 0 not.
 *  Allocates: never. */
int mmm_ratelimit_ok(mmm_ratelimit_t *r, int64_t now_utime, int64_t period_us,
                     uint64_t *out_suppressed);

#ifdef __cplusplus
}
#endif
#endif
