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

#endif
