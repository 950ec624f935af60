/* mmm_rng.h - small deterministic PRNG (splitmix64 seeding + xoshiro256**), state in the
 * caller's object: two instances never interact. Allocates: never. */
#ifndef MMM_RNG_H
#define MMM_RNG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Generator state. */
typedef struct mmm_rng {
    uint64_t s[4]; /**< xoshiro256** state */
} mmm_rng_t;

/** Seed deterministically from one 64-bit value. */
void mmm_rng_seed(mmm_rng_t *r, uint64_t seed);
/** Next 64 random bits. */
uint64_t mmm_rng_u64(mmm_rng_t *r);
/** Uniform double in [0, 1). */
double mmm_rng_unit(mmm_rng_t *r);
/** Uniform integer in [0, n); n > 0. */
uint32_t mmm_rng_below(mmm_rng_t *r, uint32_t n);
/** Standard normal sample (Box-Muller). */
double mmm_rng_normal(mmm_rng_t *r);

#ifdef __cplusplus
}
#endif
#endif
