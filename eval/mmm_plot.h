/* mmm_plot.h - a tiny line-plot rasteriser for reports (tools only): series of y(x) over
 * categorical x positions, axes, grid, 5x7 bitmap labels; written with mmm_cv_imwrite.
 * Allocates: the image (freed). */
#ifndef MMM_PLOT_H
#define MMM_PLOT_H

#include <stdint.h>

#include "mmm_status.h"

#define MMM_PLOT_MAX_SERIES 8

/** One series: n values in 0..1 (drawn as 0..100 %), colour BGR, dashed or solid. */
typedef struct mmm_plot_series {
    const char *label;  /**< upper-case letters, digits, '-', '%', ' ' */
    const double *y;
    uint8_t bgr[3];
    int dashed;
} mmm_plot_series_t;

/** Plot accuracy (0..1) against the X labels and write a PNG.
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM, MMM_E_IO, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_plot_topx_png(const char *path, const uint32_t *x, uint32_t nx,
                                             const mmm_plot_series_t *s, uint32_t ns,
                                             const char *title);

/** Route plot of a classifier's answers: one dot per query frame at x = its ground-truth
 *  route position and y = the route position the classifier reports (its best map image),
 *  green within correct_m of the truth, red outside, grey at the bottom edge when the frame got
 *  no score at all (flat); the truth diagonal in black; a light-blue band under the x
 *  positions where a class truly lies within reach (truth_has_class[i] = 1).
 *  @param[in] s_true_m, s_said_m  n positions each (s_said_m NaN = no answer); borrowed
 *  @param[in] truth_has_class     n flags, or NULL
 *  @param[in] route_m             axis range 0..route_m (both axes)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM, MMM_E_IO, MMM_E_BACKEND.
 *  Allocates: the image (freed). */
MMM_NODISCARD mmm_status_t mmm_plot_route_png(const char *path, const double *s_true_m,
                                              const double *s_said_m,
                                              const uint8_t *truth_has_class, uint32_t n,
                                              double route_m, double correct_m,
                                              const char *title);

#endif
