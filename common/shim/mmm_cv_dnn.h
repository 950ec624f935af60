/* mmm_cv_dnn.h - the OpenCV DNN shim (mmm_cv_dnn.cpp): the class-agnostic tiny YOLOv3
 * detector (mapper/mmm_box) and the CNN place descriptor (pooled tiny-YOLO activations),
 * which may share the detector's network.
 *
 * Plain C over OpenCV: every entry point catches every C++ exception and returns
 * MMM_E_BACKEND; no OpenCV type or header leaks out. Images cross as mmm_img_u8 views that
 * the shim wraps without copying. Backend state (networks, input blobs, output tensors)
 * lives in opaque objects built once at create and reused every frame.
 * Call sequence: mmm_cv_dnn_create -> mmm_cv_dnn_detect... -> mmm_cv_dnn_destroy;
 * mmm_cv_cnn_create (or _create_shared on a detector) -> mmm_cv_cnn_describe... ->
 * mmm_cv_cnn_destroy (before the detector it shares).
 * Allocates: OpenCV allocates internally (DNN blobs and layer scratch); this is the one
 * documented exception to the no-heap rule of the online code. Buffers that the caller
 * receives are always caller-owned.
 * Thread-safety: stateless functions are reentrant; an object is single-threaded. */
#ifndef MMM_CV_DNN_H
#define MMM_CV_DNN_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_img.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- dnn: tiny YOLOv3 through OpenCV DNN, class-agnostic --------------------------- */

/** Opaque network state: the net, its input blob and output tensors, NMS scratch. */
typedef struct mmm_cv_dnn mmm_cv_dnn_t;

/** One detection in the pixels of the input image (x, y = top-left corner). */
typedef struct mmm_cv_det {
    float x_px;   /**< left, px */
    float y_px;   /**< top, px */
    float w_px;   /**< px */
    float h_px;   /**< px */
    float score;  /**< objectness, [0, 1] */
    int32_t class_id; /**< best class (argmax of the class columns), informative */
} mmm_cv_det_t;

/** Load a Darknet network (cfg + weights) once, and run it once on a blank image.
 *  @param[in]  cfg_path, weights_path  files; borrowed
 *  @param[in]  input_px   square network input side, px (multiple of 32)
 *  @param[in]  max_dets   capacity of the candidate lists (before NMS)
 *  @param[out] out        new object; release with mmm_cv_dnn_destroy
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO (a file cannot be read), MMM_E_DECODE (OpenCV
 *          refused the model: corrupt cfg or weights), MMM_E_BACKEND.
 *  Allocates: the network and its buffers (heap, inside the shim), once. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_create(const char *cfg_path, const char *weights_path,
                                             uint32_t input_px, uint32_t max_dets,
                                             mmm_cv_dnn_t **out);

/** Release the network (NULL is a no-op). Allocates: never. */
void mmm_cv_dnn_destroy(mmm_cv_dnn_t *d);

/** Network input shape for later mmm_cv_dnn_detect calls: keep = 0 (as created): a square of
 *  input_px (the frame is stretched); keep = 1: input_px on the frame's longer side and the
 *  shorter side scaled alike, rounded up to a multiple of 32 (a 4:3 frame at 256 gives
 *  256 x 192: less work, no stretching). The network reshapes when the shape changes (OpenCV
 *  scratch, once per frame size). Allocates: never in our code. */
void mmm_cv_dnn_keep_aspect(mmm_cv_dnn_t *d, int keep);

/** The network input size mmm_cv_dnn_detect uses for a w x h frame (see
 *  mmm_cv_dnn_keep_aspect); input_px a multiple of 32. Allocates: never. */
void mmm_cv_dnn_input_size(uint32_t input_px, int keep_aspect, uint32_t w, uint32_t h,
                           uint32_t *out_w, uint32_t *out_h);

/** Detect class-agnostic boxes: score = objectness (YOLO column 4) >= obj_thresh, then NMS
 *  at nms_iou, strongest first, at most cap kept.
 *  @param[in]  bgr        3-channel BGR view; borrowed
 *  @param[out] out        cap entries
 *  @param[out] out_n      boxes written
 *  @param[out] out_over   boxes that survived NMS but did not fit in cap (or the candidate
 *                         list), dropped
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_detect(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr,
                                             float obj_thresh, float nms_iou, mmm_cv_det_t *out,
                                             uint32_t cap, uint32_t *out_n, uint32_t *out_over);

/* ---- split: the detector in two parts, for a two-thread pipeline (issue 16) ----------- */

/** Also load the network as two parts: the "front", its first `layers` Darknet layers
 *  (convolutions of stride 1 and 2 x 2 max-pools of stride 2 only), and the "back", the rest,
 *  whose input is the front's output (C channels at 1 / 2^pools of the network input). The
 *  back's layers compute what the whole network computes, so mmm_cv_dnn_front followed by
 *  mmm_cv_dnn_detect_mid gives mmm_cv_dnn_detect's boxes bit for bit (the yolo layers of the
 *  back normalise box sizes by its own, smaller, input; the factor is a power of two and is
 *  taken out exactly). `nbuf` front outputs are kept (one per pipeline slot), each sized for
 *  the largest input (input_px square). Both parts are run once on a blank frame. The whole
 *  network is then released (it would double the object's memory): mmm_cv_dnn_detect runs
 *  front and back (the same boxes), and the heads calls (head_tensors, head_shapes,
 *  class_scores) refuse a split object (MMM_E_INVAL).
 *  Call once, after create (and keep_aspect), before any other thread uses the object.
 *  @return MMM_OK, MMM_E_INVAL (NULL, layers 0, or a front that is not convolutions and
 *          max-pools, or a back layer that refers into the front), MMM_E_IO, MMM_E_DECODE,
 *          MMM_E_NOMEM, MMM_E_BACKEND. On failure the object is as before (no split).
 *  Allocates: at this call only (the two nets, the cfg and weights text, nbuf buffers). */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_split(mmm_cv_dnn_t *d, const char *cfg_path,
                                            const char *weights_path, uint32_t layers,
                                            uint32_t nbuf);

/** Run the front on a frame (preprocessed as mmm_cv_dnn_detect does) into buffer `buf`.
 *  Thread-safety: uses only the front's state and buffer `buf`, so it may run while another
 *  thread runs mmm_cv_dnn_detect_mid on another buffer (of this object or of another).
 *  @return MMM_OK, MMM_E_INVAL (not split, buf >= nbuf, bad view), MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_front(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr,
                                            uint32_t buf);

/** Run d's back on buffer `buf` of `src` (d itself or another object split alike, whose
 *  mmm_cv_dnn_front filled it) and decode the boxes exactly as mmm_cv_dnn_detect does, in the
 *  pixels of the frame given to that front call.
 *  Thread-safety: uses d's back and detection scratch and only reads src's buffer.
 *  @return as mmm_cv_dnn_detect; MMM_E_INVAL also when d or src is not split, the two parts
 *          differ, or buffer `buf` was never filled.
 *  Allocates: never in our code; OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_detect_mid(mmm_cv_dnn_t *d, const mmm_cv_dnn_t *src,
                                                 uint32_t buf, float obj_thresh, float nms_iou,
                                                 mmm_cv_det_t *out, uint32_t cap,
                                                 uint32_t *out_n, uint32_t *out_over);

/* ---- end dnn ------------------------------------------------------------------------- */

/* ---- heads: the two YOLO heads' final 1x1 convolutions (MMM-OCD, issue 19) ----------- */

#define MMM_CV_DNN_MAX_HEADS 2u        /**< tiny YOLOv3 has two detection heads */
#define MMM_CV_DNN_HEAD_NAME_CHARS 64u /**< longest layer name + NUL */

/** The detection heads of a loaded detector, in the order of its outputs (tiny YOLOv3: the
 *  13 x 13-type head at stride 32 first, then the stride-16 one). Head k's final layer is a
 *  1x1 convolution (conv_name[k]) from in_ch[k] channels (the output of feat_name[k]) to
 *  out_ch[k] = 3 (5 + classes) channels, on a gw[k] x gh[k] grid for the current input. */
typedef struct mmm_cv_dnn_heads {
    uint32_t nheads;                 /**< 0 when the net has no such heads */
    uint32_t net_w_px, net_h_px;     /**< network input of the last call, px */
    uint32_t in_ch[MMM_CV_DNN_MAX_HEADS];  /**< input channels of the final 1x1 conv */
    uint32_t out_ch[MMM_CV_DNN_MAX_HEADS]; /**< its filters */
    uint32_t gw[MMM_CV_DNN_MAX_HEADS], gh[MMM_CV_DNN_MAX_HEADS]; /**< grid, cells */
    char conv_name[MMM_CV_DNN_MAX_HEADS][MMM_CV_DNN_HEAD_NAME_CHARS]; /**< final conv layer */
    char feat_name[MMM_CV_DNN_MAX_HEADS][MMM_CV_DNN_HEAD_NAME_CHARS]; /**< its input layer */
} mmm_cv_dnn_heads_t;

#define MMM_CV_DNN_HEAD_INPUTS 0u  /**< mmm_cv_dnn_head_tensors: the final convs' inputs */
#define MMM_CV_DNN_HEAD_OUTPUTS 1u /**< ... their raw outputs (before the yolo decoding) */

/** Run the detector on an image (as mmm_cv_dnn_detect preprocesses it: keep_aspect, RGB
 *  swap, 1/255) and return, per head, the input (what = MMM_CV_DNN_HEAD_INPUTS) or the raw
 *  output (MMM_CV_DNN_HEAD_OUTPUTS) of its final 1x1 convolution: head 0's tensor then head
 *  1's, each channels x gh x gw floats, channel-major (OpenCV's NCHW).
 *  @param[in]  img    1-channel gray (replicated to 3) or 3-channel BGR view; borrowed
 *  @param[out] out    cap floats
 *  @param[out] heads  the shapes for this input (may be NULL)
 *  @param[out] out_n  floats written
 *  @return MMM_OK, MMM_E_INVAL (NULL, bad view, a net without heads, what unknown),
 *          MMM_E_FULL (cap too small: nothing written but heads/out_n), MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_head_tensors(mmm_cv_dnn_t *d, const mmm_img_u8_t *img,
                                                   uint32_t what, float *out, size_t cap,
                                                   mmm_cv_dnn_heads_t *heads, size_t *out_n);

/** The heads' shapes for a w x h frame without running anything (grid = network input /
 *  the head's stride, measured at create).
 *  @return MMM_OK, MMM_E_INVAL (NULL, a net without heads, w or h 0). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_head_shapes(const mmm_cv_dnn_t *d, uint32_t w,
                                                  uint32_t h, mmm_cv_dnn_heads_t *heads);

/** Per class, the best detection score over every box of the frame: max over the YOLO
 *  output rows of objectness x class probability (OpenCV's class columns; OpenCV zeroes
 *  those below its layer threshold, 0.2 in 4.6, hence scores below it read 0).
 *  @param[in]  img        1-channel gray or 3-channel BGR view; borrowed
 *  @param[out] class_max  ncls floats in [0, 1]
 *  @param[in]  ncls       must equal the network's classes
 *  @return MMM_OK, MMM_E_INVAL (NULL, bad view, ncls differs), MMM_E_BACKEND.
 *  Allocates: never in our code; OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_dnn_class_scores(mmm_cv_dnn_t *d, const mmm_img_u8_t *img,
                                                   float *class_max, uint32_t ncls);

/** Classes of the network (columns after the 5 box/objectness columns); 0 on NULL. */
uint32_t mmm_cv_dnn_classes(const mmm_cv_dnn_t *d);

/* ---- end heads ----------------------------------------------------------------------- */

/* ---- cnn: pooled tiny-YOLO activations as a place descriptor (issue 8) ----------------- */

/** Opaque descriptor network: the Darknet net (own, or borrowed from an mmm_cv_dnn_t), the
 *  chosen layer, input blob, output tensor and crop scratch, all built once at create. */
typedef struct mmm_cv_cnn mmm_cv_cnn_t;

#define MMM_CV_CNN_POOL_SUM 0u   /**< per channel and cell: sum of the activations */
#define MMM_CV_CNN_POOL_MAX 1u   /**< per channel and cell: max of the activations */
#define MMM_CV_CNN_MAX_GRID 4u   /**< largest spatial grid side */
#define MMM_CV_CNN_LAYER_CHARS 64u /**< longest layer name + NUL */

/** What the descriptor is. Measured on gardens_point day_left -> night_right (see the
 *  report of issue 8): leaky_11 with 2 x 2 max pooling is the default. */
typedef struct mmm_cv_cnn_params {
    char layer[MMM_CV_CNN_LAYER_CHARS]; /**< layer whose output is pooled, a name of
                                             mmm_cv_cnn_layer_name (e.g. "leaky_11") */
    uint32_t input_px; /**< square network input side, px (multiple of 32, 32..1024) */
    uint32_t pool;     /**< MMM_CV_CNN_POOL_SUM or MMM_CV_CNN_POOL_MAX */
    uint32_t grid;     /**< spatial grid side g, 1..MMM_CV_CNN_MAX_GRID: the layer output
                            is cut into g x g cells, each pooled, concatenated */
    uint32_t roi_context; /**< 0: a crop (roi) is resized and run through the network alone;
                               1: a crop is pooled from its cells of one pass of the whole
                               image (mmm_cv_cnn_describe_regions), so it carries its
                               surroundings and n crops of one image cost one pass */
} mmm_cv_cnn_params_t;

/** Defaults: "leaky_11", 256 px, max pooling, grid 2 (dim 512 * 4 = 2048), roi_context 0. */
mmm_cv_cnn_params_t mmm_cv_cnn_params_default(void);

/** Load a Darknet network (cfg + weights) once and run it once on a blank image to size the
 *  chosen layer's output.
 *  @param[in]  cfg_path, weights_path  files; borrowed
 *  @param[in]  p     descriptor params; copied
 *  @param[out] out   new object; release with mmm_cv_cnn_destroy
 *  @return MMM_OK, MMM_E_INVAL (bad params, unknown layer name, layer output smaller than
 *          the grid), MMM_E_IO (a file is missing or unreadable), MMM_E_DECODE (OpenCV
 *          refused the model, or the weights file does not fit the cfg), MMM_E_NOMEM,
 *          MMM_E_BACKEND.
 *  Allocates: the network and its buffers (heap, inside the shim), once. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_create(const char *cfg_path, const char *weights_path,
                                             const mmm_cv_cnn_params_t *p, mmm_cv_cnn_t **out);

/** Same, on the network of a detector already loaded (one network instance per process
 *  where the detector and the descriptor both run). The detector's forward pass and this
 *  one ask the net for different outputs (and maybe another input size), so OpenCV
 *  re-plans the net when calls alternate: correct, but slower than two instances.
 *  @param[in]  dnn   detector; kept (must outlive the descriptor; not used concurrently)
 *  @return as mmm_cv_cnn_create without MMM_E_IO. Allocates: the object and its buffers. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_create_shared(mmm_cv_dnn_t *dnn,
                                                    const mmm_cv_cnn_params_t *p,
                                                    mmm_cv_cnn_t **out);

/** Release the object (a shared detector is not touched; NULL is a no-op). */
void mmm_cv_cnn_destroy(mmm_cv_cnn_t *c);

/** Floats in one descriptor: channels of the layer * grid * grid. */
uint32_t mmm_cv_cnn_dim(const mmm_cv_cnn_t *c);

/** The params the object was built with. */
const mmm_cv_cnn_params_t *mmm_cv_cnn_get_params(const mmm_cv_cnn_t *c);

/** Layers of the network, in order (candidates for params.layer).
 *  @return layer count; name k (k < count) copied into buf (truncated to n - 1 chars);
 *  0 on a NULL object. Allocates: never in our code. */
uint32_t mmm_cv_cnn_layer_name(const mmm_cv_cnn_t *c, uint32_t k, char *buf, size_t n);

/** Describe an image, or a crop of it: resize to input_px x input_px, forward up to the
 *  layer, pool per grid cell, L2-normalise (an all-zero pooling stays all zero). With
 *  roi_context a crop is described as mmm_cv_cnn_describe_regions describes it.
 *  @param[in]  img       1-channel gray (replicated to 3 channels) or 3-channel BGR view;
 *                        borrowed
 *  @param[in]  roi_xywh  x, y, w, h px of a crop, clipped to the image; NULL = whole image
 *  @param[out] out       cap floats; the first mmm_cv_cnn_dim are written
 *  @return MMM_OK, MMM_E_INVAL (NULL, bad view, cap < dim, crop empty after clipping),
 *          MMM_E_BACKEND. Deterministic for equal input. Allocates: never in our code;
 *          OpenCV DNN scratch inside. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_describe(mmm_cv_cnn_t *c, const mmm_img_u8_t *img,
                                               const int32_t *roi_xywh, float *out,
                                               uint32_t cap);

/** Describe n regions of one image from ONE forward pass: the whole image is resized to
 *  input_px x input_px and run up to the layer once; each region's descriptor pools the
 *  layer's activations over the cells its rectangle covers (at least one cell per grid cell),
 *  per grid cell, then L2-normalises. A whole-image region gives exactly what
 *  mmm_cv_cnn_describe(img, NULL) gives; smaller regions see their surroundings through the
 *  layer's receptive field, so they differ from describing the crop alone (its cost is one
 *  pass instead of n).
 *  @param[in]  rois_xywh  n rectangles, x, y, w, h px (clipped to the image)
 *  @param[out] out        n * stride floats; row k holds region k's mmm_cv_cnn_dim floats
 *  @return MMM_OK, MMM_E_INVAL (NULL, bad view, n = 0, stride < dim, a region empty after
 *          clipping), MMM_E_BACKEND. Allocates: never in our code; OpenCV DNN scratch. */
MMM_NODISCARD mmm_status_t mmm_cv_cnn_describe_regions(mmm_cv_cnn_t *c, const mmm_img_u8_t *img,
                                                       const int32_t *rois_xywh, uint32_t n,
                                                       float *out, uint32_t stride);

/* ---- end cnn ------------------------------------------------------------------------- */

#ifdef __cplusplus
}
#endif
#endif
