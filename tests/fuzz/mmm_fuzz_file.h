/* mmm_fuzz_file.h - fuzz helper: hand a byte string to a reader that takes a path, through
 * an in-memory file (memfd, named /proc/self/fd/N), so no disk is touched. Fuzz code only. */
#ifndef MMM_FUZZ_FILE_H
#define MMM_FUZZ_FILE_H

#include <stdio.h>
#include <stdlib.h>
#include <sys/syscall.h>
#include <unistd.h>

/* Create the memfd holding data; writes its path into path (>= 32 bytes). -1 on failure. */
static inline int mmm_fuzz_memfile(const uint8_t *data, size_t size, char *path, size_t cap)
{
    int fd = (int)syscall(SYS_memfd_create, "mmm-fuzz", 0u);
    if (fd < 0)
        return -1;
    size_t off = 0;
    while (off < size) {
        ssize_t w = write(fd, data + off, size - off);
        if (w <= 0) {
            close(fd);
            return -1;
        }
        off += (size_t)w;
    }
    snprintf(path, cap, "/proc/self/fd/%d", fd);
    return fd;
}

#endif
