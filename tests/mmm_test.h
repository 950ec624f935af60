/* mmm_test.h - helpers shared by the cmocka tests. */
#ifndef MMM_TEST_H
#define MMM_TEST_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <math.h>

#include <cmocka.h>

/** 1 in a build with AddressSanitizer (GCC's __SANITIZE_ADDRESS__ or clang's feature), else 0:
 *  tests that count allocations or measure RSS adapt to its allocator. */
#if defined(__SANITIZE_ADDRESS__)
#define MMM_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MMM_TEST_ASAN 1
#endif
#endif
#ifndef MMM_TEST_ASAN
#define MMM_TEST_ASAN 0
#endif

/** |a - b| <= tol, with both values printed on failure. */
#define MMM_ASSERT_NEAR(a, b, tol)                                                           \
    do {                                                                                     \
        double mmm_a_ = (double)(a), mmm_b_ = (double)(b);                                   \
        if (!(fabs(mmm_a_ - mmm_b_) <= (double)(tol)))                                       \
            fail_msg("%s = %.9g, %s = %.9g, differ by more than %g", #a, mmm_a_, #b, mmm_b_, \
                     (double)(tol));                                                         \
    } while (0)

/** Data folder: $MMM_DATA_DIR, else the project's ../shared/data. Returns NULL if absent. */
const char *mmm_test_data_dir(void);

/** Build tree's bin/ folder (where the mmm-* programs are). */
const char *mmm_test_bin_dir(void);

/** The path of rel (e.g. "gardens_point/day_left/Image000.jpg") under mmm_test_data_dir().
 *  @return 1 when it exists; else 0, after printing why the test is skipped (the caller then
 *          calls skip()). */
int mmm_test_data_path(char *out, size_t len, const char *rel);

/** Scratch folder unique to this test process (created on first call, under the build tree). */
const char *mmm_test_tmp_dir(void);

/** Run a shell command, return its exit status (or -1). Output goes to the test's log. */
int mmm_test_sh(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/** 1 when `unshare -n` with loopback multicast works here (private network namespace), else 0
 *  and *why names the reason. */
int mmm_test_netns_ok(const char **why);

/** 1 when the folder exists and holds no entry (besides . and ..); fails the test when it
 *  cannot be opened. */
int mmm_test_dir_empty(const char *dir);

/** 1 when the text file (its first 64 KiB) contains needle; fails the test when it cannot be
 *  opened. */
int mmm_test_file_has(const char *path, const char *needle);

#endif
