/* mmm_fileurl.h - the file behind an LCM `file://` read URL, and the FIFO refusal both online
 * programs share. Header-only (tools). */
#ifndef MMM_FILEURL_H
#define MMM_FILEURL_H

#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

/** Path of a `file://PATH[?opts]` URL opened for reading (not mode=w / mode=a) into path.
 *  @return 1 when it is one, 0 otherwise (other providers, write mode, too long). */
static inline int mmm_file_url_path(const char *url, char *path, size_t cap)
{
    if (!url || strncmp(url, "file://", 7) != 0)
        return 0;
    const char *p = url + 7, *q = strchr(p, '?');
    size_t n = q ? (size_t)(q - p) : strlen(p);
    if (n == 0 || n >= cap || (q && (strstr(q, "mode=w") || strstr(q, "mode=a"))))
        return 0;
    memcpy(path, p, n);
    path[n] = 0;
    return 1;
}

/** 1 (and a message in err) when a file:// read URL names a FIFO or another non-seekable
 *  file: LCM 1.3.1's log reader seeks back after checking each event's magic, which fails
 *  there and silently drops every second event (measured: all POSE lost behind CAMERA). */
static inline int mmm_file_url_unseekable(const char *url, char *err, size_t errlen)
{
    char path[4096];
    struct stat sb;
    if (!mmm_file_url_path(url, path, sizeof path) || stat(path, &sb) != 0 ||
        S_ISREG(sb.st_mode))
        return 0;
    snprintf(err, errlen,
             "%.512s is not a regular file (a FIFO or device): LCM's log reader loses every second "
             "event there; write the log to a file, or play it with lcm-logplayer",
             path);
    return 1;
}

#endif
