/* fuzz_nclt: the NCLT odometry / ground-truth track (mmm_import_track_open + _at, the CSV
 * utime,x,y,z,roll,pitch,heading read with a two-row window) on arbitrary text, queried at
 * increasing times, must never crash and only return finite poses with yaw in (-pi, pi].
 * Bytes 0..1 set the query step (us); the rest is the file. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mmm_import_internal.h"
#include "mmm_fuzz_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 2)
        return 0;
    int64_t step = 1 + ((int64_t)data[0] | (int64_t)data[1] << 8) * 997;
    char path[64];
    int fd = mmm_fuzz_memfile(data + 2, size - 2, path, sizeof path);
    if (fd < 0)
        return 0;
    mmm_import_track_t t;
    if (mmm_import_track_open(&t, path, 6, 0, 1, 5, NULL, NULL) == MMM_OK) {
        int64_t q = t.ta - 3 * step;
        for (int i = 0; i < 2000; i++, q += step) {
            int in = 0;
            double s, x, y, yaw;
            if (mmm_import_track_at(&t, q, &in, &s, &x, &y, &yaw) != MMM_OK)
                break;
            if (in && (!isfinite(s) || !isfinite(x) || !isfinite(y) || !(yaw > -3.14159265358979323846 - 1e-9) ||
                       !(yaw <= 3.14159265358979323846 + 1e-9)))
                abort();
            if (t.eof && !in && q > t.tb)
                break;
        }
        mmm_import_track_close(&t);
    }
    close(fd);
    return 0;
}
