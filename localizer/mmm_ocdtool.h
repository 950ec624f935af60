/* mmm_ocdtool.h - the MMM-OCD detector files (issue 19): a tiny YOLOv3 in standard darknet
 * form whose classes are the map's segment classes, and its set-up for the "ocd" classifier
 * in mmm-eval and mmm-localize. Workstation side (allocates).
 *
 * Files (written by mmm-ocdtrain, read by any darknet runtime, e.g. OpenCV DNN):
 *   PREFIX.cfg      the base cfg with classes=C in every [yolo] section and filters=3(5+C)
 *                   in the 1x1 [convolutional] before it, [net] width/height = the input
 *                   the detector was trained at; its FIRST line is the tie to the map:
 *                   "# mmm-ocd map_crc=XXXXXXXX weights_crc=XXXXXXXX classes=C input=N"
 *                   (map_crc: CRC-32 of the map payload from the map file header;
 *                   weights_crc: CRC-32 of the whole PREFIX.weights file)
 *   PREFIX.weights  darknet weights: the base header and backbone bytes unchanged, the two
 *                   heads' final convolutions (biases, then filters x channels weights)
 *                   replaced by the trained ones.
 * Default PREFIX: MAP.ocd (beside the map).
 *
 * Call sequence (classifier): mmm_ot_opts_default -> [mmm_ot_opts_parse] -> mmm_ot_create
 *   -> mmm_ot_extra (-> mmm_vpc_config_t.extra) ... -> mmm_ot_destroy.
 * Thread-safety: an mmm_ot_t is single-threaded. Allocates: yes (tools). */
#ifndef MMM_OCDTOOL_H
#define MMM_OCDTOOL_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_cv_dnn.h"
#include "mmm_log.h"
#include "mmm_map.h"
#include "mmm_status.h"
#include "mmm_vpc_ocd.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MMM_OT_MAX_LAYERS 128u  /**< darknet sections a cfg may have */
#define MMM_OT_TAG "# mmm-ocd"  /**< first line of a detector cfg */

/** Darknet layer kinds the codec understands (tiny YOLOv3's). */
enum { MMM_OT_NET = 0, MMM_OT_CONV, MMM_OT_MAXPOOL, MMM_OT_YOLO, MMM_OT_ROUTE,
       MMM_OT_UPSAMPLE, MMM_OT_OTHER };

/** One parsed cfg section (after [net]). */
typedef struct mmm_ot_layer {
    int kind;             /**< MMM_OT_* */
    uint32_t line;        /**< 1-based line of the section header */
    uint32_t filters, size, bn; /**< conv: filters, kernel side, batch_normalize */
    uint32_t in_ch, out_ch;     /**< channels in / out */
    size_t woff, wfloats;       /**< conv: first float of its parameters in the weights
                                     file (after the header) and how many */
    uint32_t classes;           /**< yolo: classes */
    uint32_t mask[3];           /**< yolo: anchor indices */
    int32_t route[2];           /**< route: absolute indices of the layers it joins */
    uint32_t nroute;            /**< route: 1 or 2 */
} mmm_ot_layer_t;

/** A parsed darknet cfg. */
typedef struct mmm_ot_cfg {
    mmm_ot_layer_t layer[MMM_OT_MAX_LAYERS];
    uint32_t nlayers;
    uint32_t net_w, net_h;      /**< [net] width, height */
    float anchors[12];          /**< the yolo anchors (px), pairs w, h */
    uint32_t nanchors;          /**< pairs */
    uint32_t nheads;            /**< [yolo] sections */
    uint32_t head_conv[2];      /**< layer index of the 1x1 conv before each yolo, in order */
    uint32_t head_yolo[2];      /**< layer index of each yolo */
    size_t total_floats;        /**< parameters the weights file holds */
    /* the tie line, when present */
    int tagged;                 /**< 1 when line 1 is MMM_OT_TAG ... */
    uint32_t map_crc, weights_crc, classes, input_px;
} mmm_ot_cfg_t;

/** Parse a darknet cfg held in memory (tiny YOLOv3's section kinds).
 *  @param[out] err  "line N: reason" on failure
 *  @return MMM_OK, MMM_E_DECODE (unknown section, bad value, more than two heads, no head,
 *          a head not preceded by a 1x1 conv). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_ot_cfg_parse(const char *text, size_t len, mmm_ot_cfg_t *out,
                                            char *err, size_t errlen);

/** Read and parse a cfg file (mmm_ot_cfg_parse; the message names the file).
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE, MMM_E_NOMEM. Allocates: a read buffer. */
MMM_NODISCARD mmm_status_t mmm_ot_cfg_read(const char *path, mmm_ot_cfg_t *out, char *err,
                                           size_t errlen);

/** Bytes of a darknet weights header (16 or 20, from its version fields); 0 when the
 *  buffer is shorter than 12 bytes. */
size_t mmm_ot_weights_header_bytes(const uint8_t *w, size_t len);

/** The CRC-32 of the map payload recorded in a map file's header.
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (not a map file). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_ot_map_crc(const char *map_path, uint32_t *crc, char *err,
                                          size_t errlen);

/** Settings of the ocd classifier's set-up. */
typedef struct mmm_ot_opts {
    char prefix[1024];     /**< detector files PREFIX.cfg / .weights ("" = MAP.ocd) */
    float thresh;          /**< a class is in the bag when its best detection score
                                (objectness x class probability) >= thresh (0.3; OpenCV
                                zeroes scores below 0.2, so lower values act as 0.2) */
    uint32_t input_px;     /**< network input, longer side (0 = the cfg tie line's) */
    mmm_log_fn log;        /**< progress, warnings (may be NULL) */
    void *log_user;
} mmm_ot_opts_t;

/** Defaults (see the fields). */
mmm_ot_opts_t mmm_ot_opts_default(void);

/** Apply "key=value,..." settings: model=PREFIX, thresh=T, input=N.
 *  @return MMM_OK, MMM_E_INVAL (unknown key, bad value; err says which). */
MMM_NODISCARD mmm_status_t mmm_ot_opts_parse(const char *s, mmm_ot_opts_t *o, char *err,
                                             size_t errlen);

/** Loaded detector for the ocd classifier. Fields are read-only for callers. */
typedef struct mmm_ot {
    mmm_cv_dnn_t *net;
    mmm_vpc_ocd_extra_t extra;
    mmm_ot_cfg_t cfg;
    char cfg_path[1100], weights_path[1100];
    double ms_load;        /**< wall time of mmm_ot_create, ms */
} mmm_ot_t;

/** Check the detector files against the map and load them: the cfg must carry the tie line
 *  with this map's payload CRC and class count, the weights file must have the recorded
 *  CRC-32 and the size the cfg asks for, and OpenCV must accept both.
 *  @param[out] err  "FILE: reason" on failure
 *  @return MMM_OK, MMM_E_INVAL (bad options), MMM_E_IO (a file missing or unreadable),
 *          MMM_E_DECODE (corrupt file, or a detector of another map), MMM_E_NOMEM,
 *          MMM_E_BACKEND. Allocates: the object and the network. */
MMM_NODISCARD mmm_status_t mmm_ot_create(const mmm_map_t *map, const char *map_path,
                                         const mmm_ot_opts_t *o, mmm_ot_t **out, char *err,
                                         size_t errlen);

/** The classifier data for mmm_vpc_config_t.extra (valid while ot lives). */
const mmm_vpc_ocd_extra_t *mmm_ot_extra(const mmm_ot_t *ot);

/** Release (NULL is fine). */
void mmm_ot_destroy(mmm_ot_t *ot);

#ifdef __cplusplus
}
#endif
#endif
