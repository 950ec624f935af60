/* mmm_ocdtrain.h - MMM-OCD training (issue 19): tiny YOLOv3 fine-tuned so that its classes
 * are a map's segment classes, offline on the CPU.
 *
 * Data: the self-supervised class boxes of the map (its entries: a class's box in a map
 * image, the bounding box of the class's trajectory points there; boxes of at least
 * min_box_px a side train, smaller ones are regions where no objectness is asked for), in
 * the map run's frames (mmm_ct_for_map_frames, the path of mmm-cnnproto). The backbone is
 * frozen: each frame goes through OpenCV DNN once and keeps the inputs of the two heads'
 * final 1x1 convolutions (mmm_cv_dnn_head_tensors). Only those two convolutions train
 * (filters = 3 (5 + C)), on the YOLOv3 loss: objectness (binary cross-entropy; a prediction
 * overlapping a true box by more than ignore_iou is not pushed down), class (binary
 * cross-entropy per class) and box (x, y: cross-entropy on the offsets in the cell; w, h:
 * squared error of the log size against the anchor; both scaled by 2 - w h), the anchor of
 * each true box the one of the six whose shape fits it best, in the cell of its centre.
 * Adam over mini-batches; a held-out share of the images validates after every epoch
 * (mAP at IoU 0.5, VOC all-point AP over the classes present there); the best epoch's heads
 * are kept and training stops after `patience` epochs without a better mAP.
 *
 * Call sequence: mmm_ocd_data_load (or _data_create + _data_add) -> mmm_ocd_heads_create ->
 * mmm_ocd_train -> mmm_ocd_write -> mmm_ocd_heads_destroy, mmm_ocd_data_destroy.
 * Allocates: yes (workstation). Thread-safety: objects are single-threaded. */
#ifndef MMM_OCDTRAIN_H
#define MMM_OCDTRAIN_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_cnntool.h"
#include "mmm_cv_dnn.h"
#include "mmm_log.h"
#include "mmm_map.h"
#include "mmm_ocdtool.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** One box of a training image, normalised to the frame ([0, 1]). */
typedef struct mmm_ocd_box {
    float cx, cy, w, h;  /**< centre and size / frame width, height */
    int32_t cls;         /**< class code, or -1: a region too small to train (no objectness
                              penalty there) */
} mmm_ocd_box_t;

/** Frozen-backbone features and boxes of the training images. */
typedef struct mmm_ocd_data {
    mmm_cv_dnn_heads_t shape;   /**< heads' shapes (all images share the frame size) */
    uint32_t nclasses;
    size_t feat_floats;         /**< per image: head 0's input then head 1's */
    uint32_t n, cap;            /**< images */
    float *feat;                /**< n * feat_floats */
    uint32_t *image;            /**< n: map image index */
    uint32_t *box_begin;        /**< n + 1 offsets into box */
    mmm_ocd_box_t *box;
    uint32_t nbox, box_cap;
    uint32_t ntrain_boxes;      /**< boxes with cls >= 0 */
    uint32_t frame_w, frame_h;  /**< px of the frames */
} mmm_ocd_data_t;

/** Empty data set for C classes and these head shapes. Allocates: the object. */
mmm_ocd_data_t *mmm_ocd_data_create(uint32_t nclasses, const mmm_cv_dnn_heads_t *shape);

/** Add one image: its features (feat_floats) and boxes (copied).
 *  @return MMM_OK, MMM_E_INVAL (class out of range), MMM_E_NOMEM. */
MMM_NODISCARD mmm_status_t mmm_ocd_data_add(mmm_ocd_data_t *d, uint32_t image, const float *feat,
                                            const mmm_ocd_box_t *boxes, uint32_t nboxes);

void mmm_ocd_data_destroy(mmm_ocd_data_t *d);

/** Settings of the data loading. */
typedef struct mmm_ocd_load_opts {
    uint32_t min_box_px;     /**< training boxes need w and h >= this (100) */
    uint32_t negatives;      /**< 1: also images without any class box, up to half as many
                                  as the images with one, evenly spaced (0: none) */
    uint32_t max_images;     /**< at most this many images with a class box, evenly spaced
                                  over the route (400; each keeps its head inputs: about
                                  250 kB at 256 px) */
    mmm_ct_opts_t frames;    /**< equalize, camera channel, log of the frame walk */
} mmm_ocd_load_opts_t;

mmm_ocd_load_opts_t mmm_ocd_load_opts_default(void);

/** Features and boxes of a map's images from the map run's log, through the detector d
 *  (the base tiny YOLOv3, keep_aspect as set on it).
 *  @param[out] out   new data set (mmm_ocd_data_destroy)
 *  @param[out] err   "FILE: reason"
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (no map image in the log, frames of different
 *          sizes, no class box large enough), MMM_E_NOMEM, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_ocd_data_load(const mmm_map_t *map, const char *map_log,
                                             mmm_cv_dnn_t *d, const mmm_ocd_load_opts_t *o,
                                             mmm_ocd_data_t **out, char *err, size_t errlen);

/** The two trained convolutions. out_ch[k] = 3 (5 + nclasses); w[k] is out_ch x in_ch
 *  (darknet's filter order for a 1x1 conv), b[k] out_ch; channel a (5 + C) + j of head k is
 *  field j (x, y, w, h, objectness, class 0..C-1) of anchor mask[k][a]. */
typedef struct mmm_ocd_heads {
    uint32_t nclasses, nheads;
    uint32_t in_ch[2], out_ch[2];
    float *w[2], *b[2];
    float anchors[12];          /**< px of the network input, pairs w, h */
    uint32_t mask[2][3];
} mmm_ocd_heads_t;

/** Heads for C classes, started from the base detector's: the box and objectness rows
 *  copied from the base heads (anchor by anchor), the class rows small random weights and
 *  a negative bias (seeded).
 *  @param[in] base      the base cfg, parsed; borrowed
 *  @param[in] base_w, base_len  the base weights file bytes; borrowed
 *  @return NULL on a shape mismatch or out of memory. */
mmm_ocd_heads_t *mmm_ocd_heads_create(const mmm_ot_cfg_t *base, const uint8_t *base_w,
                                      size_t base_len, const mmm_cv_dnn_heads_t *shape,
                                      uint32_t nclasses, uint64_t seed);

void mmm_ocd_heads_destroy(mmm_ocd_heads_t *h);

/** Raw outputs of the heads for one image's features: head 0 then head 1, each out_ch x
 *  gh x gw, channel-major (what OpenCV's final convs output). out: sum of out_ch * cells. */
void mmm_ocd_heads_forward(const mmm_ocd_heads_t *h, const mmm_cv_dnn_heads_t *shape,
                           const float *feat, float *out);

/** Settings of the training. */
typedef struct mmm_ocd_train_opts {
    uint32_t max_epochs;    /**< (60) */
    uint32_t patience;      /**< epochs without a better validation mAP before stopping (8) */
    uint32_t batch;         /**< images per Adam step (4) */
    float lr;               /**< Adam step (1e-3) */
    float weight_decay;     /**< L2 on the weights (5e-4) */
    float val_share;        /**< share of the images held out, evenly spaced (0.2) */
    float ignore_iou;       /**< objectness of a prediction overlapping a true box more is
                                 not pushed down (0.7, darknet's ignore_thresh) */
    float noobj_weight;     /**< weight of the no-object term (1) */
    uint64_t seed;          /**< batch order (1) */
    mmm_log_fn log;         /**< progress: one line per epoch (epoch, loss, val mAP) */
    void *log_user;
} mmm_ocd_train_opts_t;

mmm_ocd_train_opts_t mmm_ocd_train_opts_default(void);

/** What the training did. */
typedef struct mmm_ocd_train_result {
    uint32_t epochs;        /**< epochs run */
    uint32_t best_epoch;    /**< 1-based epoch of the kept heads (0 = the start) */
    double best_val_map;    /**< its validation mAP@0.5, [0, 1] */
    double start_val_map;   /**< before training */
    double last_loss;       /**< mean training loss per image, last epoch */
    double first_loss;      /**< same, first epoch */
    uint32_t ntrain, nval;  /**< images */
    uint32_t nval_boxes;    /**< training-size boxes in the validation images */
    double ms;              /**< wall time */
} mmm_ocd_train_result_t;

/** Train h on d (see the file comment); h ends as the best epoch's heads.
 *  @return MMM_OK, MMM_E_INVAL (shapes differ, fewer than 2 images), MMM_E_NOMEM. */
MMM_NODISCARD mmm_status_t mmm_ocd_train(const mmm_ocd_data_t *d, mmm_ocd_heads_t *h,
                                         const mmm_ocd_train_opts_t *o,
                                         mmm_ocd_train_result_t *res);

/** mAP at IoU 0.5 of h over the images idx[0..n) of d (all when idx is NULL).
 *  @param[out] nboxes  training-size boxes in those images (may be NULL)
 *  @return the mAP in [0, 1] over the classes with a box there (0 with none). */
double mmm_ocd_map50(const mmm_ocd_data_t *d, const mmm_ocd_heads_t *h, const uint32_t *idx,
                     uint32_t n, uint32_t *nboxes);

/** Write PREFIX.cfg / PREFIX.weights (mmm_ocdtool.h): the base cfg with classes = C and the
 *  heads' filters, [net] width/height = the input, the tie line first; the base weights
 *  with the two final convolutions replaced. Each written atomically (temp + rename), the
 *  weights first.
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (base files inconsistent), MMM_E_NOMEM. */
MMM_NODISCARD mmm_status_t mmm_ocd_write(const char *base_cfg, const char *base_weights,
                                         const char *prefix, const mmm_ocd_heads_t *h,
                                         uint32_t map_crc, uint32_t input_px, char *err,
                                         size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
