/* mmm_fuzz_records.h - fuzz helper: split a fuzz input into tagged records
 * [kind:1][len:2 little-endian][bytes], the last one cut to what is left. Fuzz code only. */
#ifndef MMM_FUZZ_RECORDS_H
#define MMM_FUZZ_RECORDS_H

#include <stddef.h>
#include <stdint.h>

/* Next record from data[*at..size): 1 with kind, body and len set and *at advanced, or 0
 * when fewer than 3 bytes are left. */
static inline int mmm_fuzz_next_record(const uint8_t *data, size_t size, size_t *at,
                                       uint8_t *kind, const uint8_t **body, size_t *len)
{
    size_t i = *at;
    if (i + 3 > size)
        return 0;
    *kind = data[i];
    size_t n = (size_t)data[i + 1] | (size_t)data[i + 2] << 8;
    i += 3;
    if (n > size - i)
        n = size - i;
    *body = data + i;
    *len = n;
    *at = i + n;
    return 1;
}

#endif
