/* fuzz_csv: the importers' line-numbered CSV reader (mmm_import_csv_next, the folder
 * importer's --poses file) on arbitrary text must never crash, read out of bounds or return a
 * row with a different number of fields. Byte 0 picks the value count (0..15). */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mmm_import_internal.h"
#include "mmm_fuzz_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    uint32_t nvals = data[0] % MMM_IMPORT_CSV_MAX_FIELDS;
    char path[64];
    int fd = mmm_fuzz_memfile(data + 1, size - 1, path, sizeof path);
    if (fd < 0)
        return 0;
    mmm_import_csv_t c;
    if (mmm_import_csv_open(&c, path, NULL, NULL) == MMM_OK) {
        int64_t utime;
        double vals[MMM_IMPORT_CSV_MAX_FIELDS];
        uint64_t rows = 0;
        mmm_status_t st;
        /* a bad row is reported and the caller may go on: read to the end */
        for (int guard = 0; guard < 100000; guard++) {
            st = mmm_import_csv_next(&c, nvals, &utime, vals);
            if (st == MMM_OK)
                rows++;
            else if (st != MMM_E_DECODE)
                break;
        }
        if (st != MMM_E_EOF && st != MMM_E_IO && st != MMM_E_DECODE)
            abort();
        if (c.rows != rows)
            abort();
        mmm_import_csv_close(&c);
    }
    close(fd);
    return 0;
}
