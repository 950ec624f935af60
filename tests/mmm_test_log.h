/* mmm_test_log.h - write one event into an LCM log (tests that craft logs). Header-only so
 * that tests without LCM do not link it. */
#ifndef MMM_TEST_LOG_H
#define MMM_TEST_LOG_H

#include <lcm/eventlog.h>
#include <string.h>

#include "mmm_test.h"

/** Append (t, channel, bytes) to the log; fails the test on a write error. */
static inline void mmm_test_log_event(lcm_eventlog_t *log, int64_t t, const char *ch,
                                      const void *buf, int len)
{
    lcm_eventlog_event_t ev;
    memset(&ev, 0, sizeof ev);
    ev.timestamp = t;
    ev.channellen = (int32_t)strlen(ch);
    ev.channel = (char *)ch;
    ev.datalen = len;
    ev.data = (void *)buf;
    assert_int_equal(lcm_eventlog_write_event(log, &ev), 0);
}

#endif
