/* mmm_status.h - status codes shared by every mmm module.
 *
 * Every function that can fail returns mmm_status_t and is MMM_NODISCARD; results travel
 * through out-params. No errno, no thread-local "last error".
 * Thread-safety: stateless. Allocates: never. */
#ifndef MMM_STATUS_H
#define MMM_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__) || defined(__clang__)
#define MMM_NODISCARD __attribute__((warn_unused_result))
#else
#define MMM_NODISCARD
#endif

/** Result of any fallible mmm call. */
typedef enum mmm_status {
    MMM_OK = 0,          /**< success */
    MMM_E_INVAL = -1,    /**< invalid argument or config */
    MMM_E_NOMEM = -2,    /**< caller's block too small, or heap exhausted (offline) */
    MMM_E_FULL = -3,     /**< bounded container full (REJECT policy) */
    MMM_E_IO = -4,       /**< file or transport failure */
    MMM_E_EOF = -5,      /**< normal end of stream */
    MMM_E_DECODE = -6,   /**< malformed data */
    MMM_E_BACKEND = -7   /**< a shim caught a C++ failure */
} mmm_status_t;

/** Name of a status code.
 *  @return a static string, never NULL ("unknown status" for values outside the enum).
 *  Allocates: never. */
const char *mmm_status_str(mmm_status_t s);

#ifdef __cplusplus
}
#endif
#endif
