/* mmm_cnntool.h - tool-side preparation of the CNN place classifiers (issue 8) for
 * mmm-eval, mmm-localize and mmm-cnnproto: the descriptor network, the map image
 * descriptors of the "cnn" baseline (from the map run's camera log, cached beside the map)
 * and the class prototypes of "mmm-cnn" (from the map file, or computed from the log).
 *
 * Cache file (MAP.cnn, written atomically: temp file + rename):
 *   bytes 0..7   magic "MMMCNN\0\1"
 *   then uint32 little-endian: version (1), dim, nimages, input_px, pool, grid, equalize,
 *   map_crc (CRC-32 of the map payload, from the map file header), then 64 bytes layer
 *   name, then nimages * dim float32 (little-endian), then uint32 CRC-32 of all bytes
 *   before it. A cache for another map or other descriptor settings is ignored (rebuilt).
 *
 * Call sequence: mmm_ct_opts_default -> [mmm_ct_opts_parse] -> mmm_ct_create ->
 *                mmm_ct_extra (-> mmm_vpc_config_t.extra) ... -> mmm_ct_destroy.
 * Allocates: yes (tools). Thread-safety: an mmm_ct_t is single-threaded. */
#ifndef MMM_CNNTOOL_H
#define MMM_CNNTOOL_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_cv_dnn.h"
#include "mmm_log.h"
#include "mmm_map.h"
#include "mmm_status.h"
#include "mmm_vpc_cnn.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Settings of the CNN classifiers' preparation. */
typedef struct mmm_ct_opts {
    char model_dir[512];        /**< holds yolov3-tiny.cfg / .weights ("models", or
                                     $MMM_MODEL_DIR when set) */
    mmm_cv_cnn_params_t net;    /**< descriptor (mmm_cv_cnn_params_default) */
    float temperature;          /**< classifier score sharpness (0.02) */
    uint32_t crop_grid;         /**< mmm-cnn live crops (0 = whole image) */
    uint32_t one_pass;          /**< mmm-cnn: crops pooled from one pass of the whole image
                                     (1) or each run alone (0, default) */
    uint32_t protos_per_class;  /**< 0 = one prototype per training crop (one per map image
                                     holding the class at training size), each tagged with
                                     its map image; 1 = the class's mean crop descriptor
                                     (untagged: mmm-cnn spreads it evenly); P > 1 = up to P
                                     tagged crops, evenly spaced over the class's crops in
                                     route order (default 1: the class mean) */
    uint32_t max_protos;        /**< budget of tagged prototypes over all classes (0 = none):
                                     when the per-class rule gives more, one common per-class
                                     cap q (the largest that fits) is applied, but every
                                     class keeps at least one (default 0; each prototype
                                     takes dim * 4 + 8 bytes, 8200 at dim 2048) */
    uint32_t class_sim;         /**< mmm-cnn class similarity: MMM_VPC_CNN_CLASS_MAX (max
                                     over the class's prototypes) or _MEAN (their mean) */
    uint32_t min_box_px;        /**< training crops need w and h >= this (100) */
    float grow;                 /**< prototype region: the class box scaled by this about
                                     its centre, clipped to the image (1 = the box) */
    uint32_t align_grid;        /**< mmm-cnnproto: 0 = the prototype region is the (grown)
                                     box (default); G = 1..5: the live crop of mmm-cnn
                                     crops=G (mmm_vpc_cnn_crops) that best covers the grown
                                     box (largest IoU), so that a prototype and the live crop
                                     of the same view pool the same layer cells (use with
                                     mmm-cnn's crops=G) */
    uint32_t bg_protos;         /**< background prototypes to make with the class ones (0 =
                                     none, the default): whole map images that hold no class
                                     and lie at least bg_away map images from every image
                                     holding one (mmm_ct_bg_images) */
    uint32_t bg_away;           /**< background images' least index distance to a class
                                     image (2) */
    uint32_t none;              /**< mmm-cnn's none outcome (MMM_VPC_CNN_NONE_*; 1 = hard) */
    uint32_t center;            /**< mmm-cnn: descriptors centred on their run's mean
                                     (extra.center; 0 = off, the default) */
    uint32_t spread;            /**< mmm-cnn: MMM_VPC_CNN_SPREAD_TOTAL (default) or _PEAK
                                     (extra.spread) */
    int quant8;                 /**< mmm-cnnproto: write the prototypes as int8 rows with a
                                     scale each (map format 7; a quarter of the bytes), 0 =
                                     floats (the default) */
    int equalize;               /**< histogram-equalise map frames (as the localizer) */
    int use_cache;              /**< read/write MAP.cnn (1) */
    int map_protos;             /**< 1 = use the map's prototypes when they fit (1) */
    char cam_ch[64];            /**< "CAMERA" */
    mmm_log_fn log;             /**< progress, warnings (may be NULL) */
    void *log_user;
} mmm_ct_opts_t;

/** Defaults (see the fields). */
mmm_ct_opts_t mmm_ct_opts_default(void);

/** Apply "key=value,key=value" settings: model, layer, input, pool (max|sum), grid, temp,
 *  crops, onepass (0|1: live crops from one pass; the map's prototypes may not be), context
 *  (0|1: crops, the prototypes' too, pooled from one pass of the whole image), protos (per
 *  class), maxprotos (total budget), classsim (max|mean), minbox, grow (prototype region =
 *  box scaled about its centre), bgprotos (background prototypes), bgaway (their least
 *  distance to a class image, map images), none (0 off|1 hard|2 soft), cache (0|1),
 *  mapprotos (0|1), q8 (0|1: mmm-cnnproto writes int8 prototypes), align (0 off | G = 1..5:
 *  prototype region = the live crop of crops=G that best covers the grown box), spread
 *  (total|peak: mmm-cnn's located class weight, extra.spread).
 *  @param[out] err  reason on failure
 *  @return MMM_OK, MMM_E_INVAL (unknown key or bad value). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_ct_opts_parse(const char *s, mmm_ct_opts_t *o, char *err,
                                             size_t errlen);

/** The prototype region under align_grid g: of the live crops of a w x h frame for crop grid g
 *  (mmm_vpc_cnn_crops), the one with the largest intersection over union with roi (the first
 *  of equal ones; the whole image comes first).
 *  @param[in]  roi_xywh  x, y, w, h px (the grown class box, clipped to the frame)
 *  @param[out] out_xywh  the chosen crop, x, y, w, h px
 *  @return the chosen crop's index in mmm_vpc_cnn_crops order. Allocates: never. */
uint32_t mmm_ct_align_region(uint32_t w, uint32_t h, uint32_t g, const int32_t *roi_xywh,
                             int32_t *out_xywh);

/** Scale v[0..n) to unit L2 norm (left as is when all zero). Allocates: never. */
void mmm_ct_normalise(float *v, uint32_t n);

/** 1 when name is one of the CNN classifiers ("cnn", "mmm-cnn"). */
int mmm_ct_is_cnn(const char *vpc_name);

/** Prepared classifier data. Fields are read-only for callers. */
typedef struct mmm_ct {
    mmm_cv_cnn_t *net;
    mmm_vpc_cnn_extra_t extra;
    float *image_desc;          /**< cnn: nimages * dim, or NULL */
    float *proto;               /**< mmm-cnn: prototypes computed here, or NULL (map's) */
    int32_t *proto_class;
    int32_t *proto_image;       /**< map image of each computed prototype, or NULL (means) */
    uint32_t nproto;
    float *bg_proto;            /**< mmm-cnn: background prototypes computed here (with the
                                     class prototypes, o->bg_protos > 0), or NULL */
    uint32_t nbg_proto;
    uint32_t images_found;      /**< map images found in the log */
    uint32_t classes_with_proto;/**< classes that have at least one prototype */
    int from_cache;             /**< 1 = image descriptors read from MAP.cnn */
    double ms_prepare;          /**< wall time of mmm_ct_create, ms */
} mmm_ct_t;

/** Load the network and prepare the data of classifier vpc_name for this map.
 *  cnn: image descriptors from MAP.cnn when valid, else from map_log (then cached).
 *  mmm-cnn: the map's prototypes when they fit the descriptor, else computed from map_log.
 *  When the map records its prototypes' descriptor (map format 4), mmm-cnn's network uses
 *  that layer, input, pool and grid instead of o->net (logged when they differ).
 *  @param[in] map_path  map file (for the cache and its payload CRC); borrowed
 *  @param[in] map_log   map run's LCM log, may be NULL when not needed
 *  @param[out] err      "FILE: reason" on failure
 *  @return MMM_OK, MMM_E_INVAL (not a CNN classifier, bad options, map_log needed but NULL,
 *          unknown layer), MMM_E_IO, MMM_E_DECODE (model refused, no map frame in the log,
 *          no class crop big enough), MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: the object, the network, the descriptor arrays. */
MMM_NODISCARD mmm_status_t mmm_ct_create(const char *vpc_name, const mmm_map_t *map,
                                         const char *map_path, const char *map_log,
                                         const mmm_ct_opts_t *o, mmm_ct_t **out, char *err,
                                         size_t errlen);

/** The classifier data for mmm_vpc_config_t.extra (valid while ct lives). */
const mmm_vpc_cnn_extra_t *mmm_ct_extra(const mmm_ct_t *ct);

/** Release (NULL is fine). */
void mmm_ct_destroy(mmm_ct_t *ct);

/** Class prototypes from the map's class boxes in the map run's frames (o->protos_per_class,
 *  o->max_protos say how many).
 *  @param[in]  net   descriptor; borrowed
 *  @param[out] proto, proto_class, nproto  malloc'ed (free()); nproto * dim floats
 *  @param[out] proto_image  malloc'ed nproto map image indices (the image of each
 *                    prototype's crop), or NULL for class means (protos=1)
 *  @param[out] classes_with_proto  classes that got at least one prototype
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (no crop big enough), MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: the outputs and frame buffers. */
MMM_NODISCARD mmm_status_t mmm_ct_protos(const mmm_map_t *map, const char *map_log,
                                         mmm_cv_cnn_t *net, const mmm_ct_opts_t *o,
                                         float **proto, int32_t **proto_class,
                                         int32_t **proto_image, uint32_t *nproto,
                                         uint32_t *classes_with_proto, char *err, size_t errlen);

/** The map images for n background prototypes: those that hold no class (no entry) and lie
 *  at least `away` map images (index distance) from every image that holds one, then n of
 *  them evenly spaced in route order (the centres of n equal parts; all when there are at
 *  most n). Deterministic.
 *  @param[in]  m      map (reads nimages and image_nentries); borrowed
 *  @param[out] out    up to n ascending map image indices (caller's array of n)
 *  @param[out] eligible  images that qualify (may be NULL)
 *  @return images written, min(n, eligible). Allocates: never. */
uint32_t mmm_ct_bg_images(const mmm_msg_map_t *m, uint32_t n, uint32_t away, int32_t *out,
                          uint32_t *eligible);

/** Background prototypes (o->bg_protos of them, chosen by mmm_ct_bg_images with o->bg_away):
 *  each the descriptor of its whole map image (region = the image, one pass, the net's
 *  settings), in route order.
 *  @param[out] bg      malloc'ed nbg * dim floats (free()); NULL when nbg is 0
 *  @param[out] bg_image  malloc'ed nbg map image indices (free()), or NULL
 *  @param[out] nbg     prototypes made (images missing from the log are left out, logged)
 *  @return MMM_OK (also when no image qualifies: nbg 0, logged), MMM_E_INVAL, MMM_E_IO,
 *          MMM_E_DECODE (no map image in the log), MMM_E_NOMEM, MMM_E_BACKEND.
 *  Allocates: the outputs and frame buffers. */
MMM_NODISCARD mmm_status_t mmm_ct_bg_protos(const mmm_map_t *map, const char *map_log,
                                            mmm_cv_cnn_t *net, const mmm_ct_opts_t *o,
                                            float **bg, int32_t **bg_image, uint32_t *nbg,
                                            char *err, size_t errlen);

/** Whole-image descriptors of every map image from the map run's frames.
 *  @param[out] desc   malloc'ed nimages * dim floats (rows of images not found are zero)
 *  @param[out] found  map images found in the log
 *  @return MMM_OK, MMM_E_IO, MMM_E_DECODE (no map frame found), MMM_E_NOMEM, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_ct_image_desc(const mmm_map_t *map, const char *map_log,
                                             mmm_cv_cnn_t *net, const mmm_ct_opts_t *o,
                                             float **desc, uint32_t *found, char *err,
                                             size_t errlen);

/** Callback of mmm_ct_for_map_frames: map image `image`'s frame (gray, equalised when the
 *  options say so); the view is valid during the call. Return MMM_OK to go on. */
typedef mmm_status_t (*mmm_ct_frame_fn)(void *user, uint32_t image, const mmm_img_u8_t *gray);

/** Call fn once per map image found in the map run's log (the first CAMERA frame whose utime
 *  is the image's), in log order: the path mmm_ct_protos takes to the class boxes' frames
 *  (and mmm-ocdtrain's, issue 19).
 *  @param[out] found  map images found
 *  @return MMM_OK, MMM_E_IO (log unreadable), MMM_E_DECODE (no map image in the log),
 *          MMM_E_NOMEM, or fn's failure. Allocates: frame buffers (freed before return). */
MMM_NODISCARD mmm_status_t mmm_ct_for_map_frames(const mmm_map_t *map, const char *map_log,
                                                 const mmm_ct_opts_t *o, mmm_ct_frame_fn fn,
                                                 void *user, uint32_t *found, char *err,
                                                 size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
