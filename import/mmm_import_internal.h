/* mmm_import_internal.h - pieces of mmm_import that its test reaches directly (never
 * installed): the line-numbered CSV reader, the streaming pose interpolator, yaw wrapping
 * and the JPEG/PNG sniffing. Thread-safety: one object per thread. Allocates: noted per
 * function. */
#ifndef MMM_IMPORT_INTERNAL_H
#define MMM_IMPORT_INTERNAL_H

#include <stdint.h>
#include <stdio.h>

#include "mmm_import.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Most numeric fields a CSV row may carry (NCLT: 7). */
#define MMM_IMPORT_CSV_MAX_FIELDS 16

/** Kinds of encoded file the folder importer recognises by content. */
enum { MMM_IMPORT_KIND_OTHER = 0, MMM_IMPORT_KIND_JPEG = 1, MMM_IMPORT_KIND_PNG = 2 };

/** A CSV file read one row at a time, counting lines for error messages.
 *  Data rows: an integer utime (field 0) then numbers, separated by commas (spaces around
 *  fields are allowed). Blank lines and lines starting with '#' are skipped; the first
 *  non-blank line is taken as a header when its first field is not a number. */
typedef struct mmm_import_csv {
    FILE *f;             /**< owned */
    const char *path;    /**< borrowed, for messages */
    char *line;          /**< getline buffer, owned */
    size_t cap;          /**< bytes at line */
    uint64_t line_no;    /**< 1-based number of the line last read; 0 before the first */
    uint64_t rows;       /**< data rows returned so far */
    int seen_first;      /**< a non-blank line was read */
    mmm_log_fn log;      /**< error sink; may be NULL */
    void *log_user;      /**< passed to log */
} mmm_import_csv_t;

/** Open a CSV file.
 *  @param[out] c     reader; on failure nothing to close
 *  @param[in]  path  file; kept (must outlive the reader)
 *  @return MMM_OK, MMM_E_IO (cannot open; logged with the path), MMM_E_INVAL.
 *  Allocates: the FILE. */
MMM_NODISCARD mmm_status_t mmm_import_csv_open(mmm_import_csv_t *c, const char *path,
                                               mmm_log_fn log, void *log_user);

/** Read the next data row: exactly 1 + nvals fields.
 *  @param[out] utime  field 0, us
 *  @param[out] vals   fields 1..nvals
 *  @return MMM_OK, MMM_E_EOF (no more rows), MMM_E_DECODE (row does not parse or has the
 *          wrong number of fields; logged as "path:line: ..."), MMM_E_IO (read error),
 *          MMM_E_INVAL (nvals > MMM_IMPORT_CSV_MAX_FIELDS - 1).
 *  Allocates: the line buffer grows to the longest line. */
MMM_NODISCARD mmm_status_t mmm_import_csv_next(mmm_import_csv_t *c, uint32_t nvals,
                                               int64_t *utime, double *vals);

/** Close the file and free the line buffer (safe on a zeroed or closed reader). */
void mmm_import_csv_close(mmm_import_csv_t *c);

/** Planar pose stream from a CSV (utime + columns), interpolated at increasing query times
 *  with a two-row window: constant memory however long the file.
 *  Rows with a NaN/inf in x, y or yaw are skipped (counted in rows_nonfinite); utime must not
 *  decrease. s accumulates the planar distance between consecutive rows, 0 at the first. */
typedef struct mmm_import_track {
    mmm_import_csv_t csv; /**< the source */
    uint32_t nvals;       /**< value columns after utime */
    uint32_t ix, iy, iyaw;/**< indices of x, y, yaw among the value columns */
    int64_t ta, tb;       /**< window row times, us */
    double xa, ya, yawa, sa; /**< row a: m, m, rad, m */
    double xb, yb, yawb, sb; /**< row b */
    int have_b;           /**< window holds two rows (a valid when have_b or one_row) */
    int one_row;          /**< only row a so far */
    int eof;              /**< source exhausted */
    uint64_t rows_nonfinite; /**< skipped rows */
} mmm_import_track_t;

/** Open a track and read its first rows.
 *  @return MMM_OK, MMM_E_IO (missing file), MMM_E_DECODE (bad row, or no data row at all;
 *          logged). Allocates: see mmm_import_csv_open. */
MMM_NODISCARD mmm_status_t mmm_import_track_open(mmm_import_track_t *t, const char *path,
                                                 uint32_t nvals, uint32_t ix, uint32_t iy,
                                                 uint32_t iyaw, mmm_log_fn log, void *log_user);

/** Interpolate the track at utime. Queries must not decrease.
 *  @param[out] in_range  1 when utime lies within [first row, last row] (pose set), else 0
 *  @param[out] s_m, x_m, y_m, yaw_rad  interpolated pose; yaw in (-pi, pi]
 *  @return MMM_OK, MMM_E_DECODE (bad row or decreasing utime in the file; logged), MMM_E_IO. */
MMM_NODISCARD mmm_status_t mmm_import_track_at(mmm_import_track_t *t, int64_t utime,
                                               int *in_range, double *s_m, double *x_m,
                                               double *y_m, double *yaw_rad);

/** Close the track's file. */
void mmm_import_track_close(mmm_import_track_t *t);

/** Wrap an angle into (-pi, pi]. */
double mmm_import_wrap_rad(double a);

/** Interpolate between two angles on the circle (shorter way), f in [0, 1].
 *  @return angle in (-pi, pi]. */
double mmm_import_lerp_yaw(double a, double b, double f);

/** Classify encoded bytes by their magic number.
 *  @return MMM_IMPORT_KIND_JPEG, _PNG or _OTHER. */
int mmm_import_sniff(const uint8_t *buf, size_t len);

/** Cheap completeness check of a JPEG (EOI marker) or PNG (IEND chunk) near the end.
 *  @return 1 when the end marker is there, else 0. */
int mmm_import_has_end_marker(int kind, const uint8_t *buf, size_t len);

/** 1 when the file name has one of the image extensions the folder importer takes. */
int mmm_import_is_image_name(const char *name);

/** The importers' log writer (mmm_import.c), shared with the video importer: writes
 *  "<path>.tmp.<pid>" and renames it to path in _finish; _close without _finish removes it.
 *  CAMERA and POSE events carry the message utime as event time; POSE seq counts from 0. */
typedef struct mmm_import_log mmm_import_log_t;

/** Create the temporary log. @return MMM_OK, MMM_E_IO (logged), MMM_E_NOMEM, MMM_E_INVAL.
 *  Allocates: the writer and the path. */
MMM_NODISCARD mmm_status_t mmm_import_log_open(const char *path, mmm_log_fn log,
                                               void *log_user, mmm_import_log_t **out);

/** Size the encode buffer once for CAMERA payloads up to image_bytes, so writing frames
 *  never allocates. @return MMM_OK, MMM_E_NOMEM, MMM_E_INVAL. Allocates: that buffer. */
MMM_NODISCARD mmm_status_t mmm_import_log_reserve(mmm_import_log_t *l, size_t image_bytes);

/** Append a CAMERA event (mmm_msg_image_t; data borrowed). @return MMM_OK, MMM_E_IO,
 *  MMM_E_INVAL, MMM_E_NOMEM (buffer grows if the reservation was too small). */
MMM_NODISCARD mmm_status_t mmm_import_log_camera(mmm_import_log_t *l, const char *channel,
                                                 int64_t utime, uint32_t w, uint32_t h,
                                                 uint32_t stride, int32_t pixfmt,
                                                 const uint8_t *data, size_t n);

/** Append a POSE event (m, m, m, rad). @return MMM_OK, MMM_E_IO, MMM_E_INVAL. */
MMM_NODISCARD mmm_status_t mmm_import_log_pose(mmm_import_log_t *l, const char *channel,
                                               int64_t utime, double s_m, double x_m,
                                               double y_m, double yaw_rad);

/** Flush, fsync and rename the log into place. @param[out] log_bytes its size.
 *  @return MMM_OK, MMM_E_IO (logged), MMM_E_INVAL. */
MMM_NODISCARD mmm_status_t mmm_import_log_finish(mmm_import_log_t *l, uint64_t *log_bytes);

/** Release the writer; removes the temporary file unless finished. NULL is fine. */
void mmm_import_log_close(mmm_import_log_t *l);

#ifdef __cplusplus
}
#endif
#endif
