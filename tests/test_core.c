/* test_core: arena, rng, crc32, rate limiter, status strings. */
#include "mmm_test.h"

#include <string.h>

#include "mmm_arena.h"
#include "mmm_crc32.h"
#include "mmm_log.h"
#include "mmm_rng.h"
#include "mmm_status.h"

static void test_core_arena_rejects_when_full_and_rewinds(void **state)
{
    (void)state;
    static uint8_t block[1024];
    mmm_arena_t a;
    assert_int_equal(mmm_arena_init(&a, NULL, 10), MMM_E_INVAL);
    assert_int_equal(mmm_arena_init(&a, block, sizeof block), MMM_OK);
    void *p = mmm_arena_alloc(&a, 100);
    assert_non_null(p);
    assert_int_equal(((uintptr_t)p) % MMM_ARENA_ALIGN, 0);
    size_t m = mmm_arena_mark(&a);
    assert_non_null(mmm_arena_alloc(&a, 500));
    size_t used = a.used;
    assert_null(mmm_arena_alloc(&a, 1000)); /* REJECT: state unchanged */
    assert_int_equal(a.used, used);
    mmm_arena_rewind(&a, m);
    assert_int_equal(mmm_arena_mark(&a), m);
    assert_non_null(mmm_arena_alloc(&a, 500));
    assert_true(a.peak >= used);
}

static void test_core_rng_same_seed_same_stream(void **state)
{
    (void)state;
    mmm_rng_t a, b, c;
    mmm_rng_seed(&a, 7);
    mmm_rng_seed(&b, 7);
    mmm_rng_seed(&c, 8);
    int diff = 0;
    double sum = 0;
    for (int i = 0; i < 1000; i++) {
        uint64_t x = mmm_rng_u64(&a);
        assert_true(x == mmm_rng_u64(&b));
        diff += x != mmm_rng_u64(&c);
        double u = mmm_rng_unit(&a);
        (void)mmm_rng_unit(&b);
        assert_true(u >= 0 && u < 1);
        sum += u;
        assert_true(mmm_rng_below(&a, 10) < 10);
        (void)mmm_rng_below(&b, 10);
    }
    assert_true(diff > 990);
    MMM_ASSERT_NEAR(sum / 1000, 0.5, 0.05);
}

static void test_core_crc32_matches_reference(void **state)
{
    (void)state;
    /* The standard check value of CRC-32/ISO-HDLC. */
    assert_int_equal(mmm_crc32(0, "123456789", 9), 0xcbf43926u);
    uint32_t part = mmm_crc32(0, "12345", 5);
    assert_int_equal(mmm_crc32(part, "6789", 4), 0xcbf43926u);
}

static void test_core_ratelimit_first_then_period(void **state)
{
    (void)state;
    mmm_ratelimit_t r = {0};
    uint64_t sup = 99;
    assert_int_equal(mmm_ratelimit_ok(&r, 1000000, 1000000, &sup), 1);
    assert_int_equal(sup, 0);
    assert_int_equal(mmm_ratelimit_ok(&r, 1200000, 1000000, &sup), 0);
    assert_int_equal(mmm_ratelimit_ok(&r, 1500000, 1000000, &sup), 0);
    assert_int_equal(mmm_ratelimit_ok(&r, 2000001, 1000000, &sup), 1);
    assert_int_equal(sup, 2);
}

static void test_core_status_strings_never_null(void **state)
{
    (void)state;
    for (int s = -8; s <= 0; s++)
        assert_non_null(mmm_status_str((mmm_status_t)s));
    assert_string_equal(mmm_status_str(MMM_E_DECODE), "decode error");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_core_arena_rejects_when_full_and_rewinds),
        cmocka_unit_test(test_core_rng_same_seed_same_stream),
        cmocka_unit_test(test_core_crc32_matches_reference),
        cmocka_unit_test(test_core_ratelimit_first_then_period),
        cmocka_unit_test(test_core_status_strings_never_null),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
