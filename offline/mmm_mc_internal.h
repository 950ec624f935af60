/* mmm_mc_internal.h - helpers shared by the multicut sources and their tests; not installed. */
#ifndef MMM_MC_INTERNAL_H
#define MMM_MC_INTERNAL_H

#include <stdint.h>

#include "mmm_mc.h"

/** Kahan-compensated sum. */
typedef struct mmm_mc_kahan {
    double sum; /**< running sum */
    double c;   /**< compensation */
} mmm_mc_kahan_t;

/** Add x to a compensated sum. Allocates: never. */
static inline void mmm_mc_kahan_add(mmm_mc_kahan_t *k, double x)
{
    double y = x - k->c;
    double t = k->sum + y;
    k->c = (t - k->sum) - y;
    k->sum = t;
}

#endif
