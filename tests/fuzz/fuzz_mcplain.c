/* fuzz_mcplain: the plain multicut graph reader of `mmm-segment --graph` (mmm_mc_load_plain:
 * "n m" then m lines "u v cost") on arbitrary text must never crash, and a graph it accepts
 * has every id in range and every cost finite. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mmm_mc.h"
#include "mmm_fuzz_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[64];
    int fd = mmm_fuzz_memfile(data, size, path, sizeof path);
    if (fd < 0)
        return 0;
    mmm_mc_problem_t *p = NULL;
    if (mmm_mc_load_plain(path, NULL, NULL, &p) == MMM_OK) {
        if (!p)
            abort();
        for (size_t e = 0; e < p->n_edges; e++)
            if (p->edge_u[e] >= p->n_vertices || p->edge_v[e] >= p->n_vertices || !isfinite(p->cost[e]))
                abort();
        mmm_mc_problem_destroy(p);
    } else if (p) {
        abort();
    }
    close(fd);
    return 0;
}
