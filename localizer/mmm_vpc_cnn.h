/* mmm_vpc_cnn.h - the two CNN place classifiers (issue 8) behind the mmm_vpc.h interface.
 *
 * Descriptor: pooled, L2-normalised activations of one layer of the tiny-YOLOv3 network the
 * mapper loads (mmm_cv_cnn_* in the OpenCV shim). Similarity = cosine (dot product).
 *
 *   "cnn"      full-map baseline: the descriptor of every map image (computed by a tool from
 *              the map run's camera log, or read from a cache file beside the map);
 *              image score = exp((cos_i - max_j cos_j) / temperature).
 *   "mmm-cnn"  PartCNN style: per segment class one or a few prototypes (descriptors of the
 *              class's training crops, boxes >= 100 px, stored in the map's proto fields);
 *              the live image's crops (the whole image, plus a crop_grid x crop_grid grid of
 *              half-overlapping crops when crop_grid >= 2) are described; class similarity =
 *              max over crops and the class's prototypes of the cosine (class_sim MAX) or
 *              max over crops of the cosine with the normalised mean of the class's
 *              prototypes (class_sim MEAN); class weight =
 *              exp((sim_c - max_k sim_k) / temperature); image score = sum of the weights of
 *              the classes the image holds (inverted file), as mmm-bow. Where each
 *              prototype records the map image its crop came from (map proto_image, format
 *              3, or the extra's proto_image) and src_sigma_m > 0, a class's weight is not
 *              spread evenly over its images but with a Gaussian of sd src_sigma_m (route
 *              metres) around the image of its best-matching prototype, scaled so that the
 *              class's total over its images stays weight * class_nimages (as mmm-bow).
 *              Background prototypes (map format 6, mmm-cnnproto bgprotos=N: whole map
 *              images that hold no class) give a "none of the classes" outcome (none):
 *              b = max over crops and background prototypes of the cosine; a frame with
 *              b >= max_k sim_k scores all zero, the flat update the MCL takes for "no
 *              class" (as mmm-bow's frames without votes); none = 2 (soft) instead keeps
 *              the share 1 / (1 + exp((b - max_k sim_k) / temperature)) of the frame's
 *              unit of score on the classes and spreads the rest flat over the map images.
 *
 * Both read their data from mmm_vpc_config_t.extra, which must point to an
 * mmm_vpc_cnn_extra_t (the tools fill it: localizer/mmm_cnntool.h). The descriptor network is a
 * shim object owned by the caller; these classifiers keep a pointer to it and run it from
 * score() (one object per classifier instance; not shared between threads).
 *
 * Allocates: never (state and every scratch buffer from the classifier block; OpenCV
 * allocates inside the shim, the documented exception of mmm_cv_dnn.h). */
#ifndef MMM_VPC_CNN_H
#define MMM_VPC_CNN_H

#include <stdint.h>

#include "mmm_cv_dnn.h"
#include "mmm_vpc.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MMM_VPC_CNN_MAX_CROP_GRID 4u /**< largest crop grid side of mmm-cnn */
#define MMM_VPC_CNN_CROPS_MULTI 5u /**< crop_grid value: the whole image and the grids 2, 3
                                        and 4 together (30 crops, three scales) */
#define MMM_VPC_CNN_MAX_CROPS 30u  /**< most crops of any crop_grid */

/** mmm-cnn class similarity (mmm_vpc_cnn_extra_t.class_sim). */
#define MMM_VPC_CNN_CLASS_MAX 0u  /**< max over crops and the class's prototypes */
#define MMM_VPC_CNN_CLASS_MEAN 1u /**< max over crops of the cosine with the normalised mean
                                       of the class's prototypes (computed at init); the
                                       best single prototype still names the image */

/** mmm-cnn "none of the classes" outcome from background prototypes (extra.none). */
#define MMM_VPC_CNN_NONE_OFF 0u  /**< background prototypes unused (the paper's) */
#define MMM_VPC_CNN_NONE_HARD 1u /**< b >= best class similarity: all-zero scores (default) */
#define MMM_VPC_CNN_NONE_SOFT 2u /**< class share 1 / (1 + exp((b - best) / temperature)),
                                      the rest flat over the map images */

/** mmm-cnn spreading of a located class's weight w (extra.spread). */
#define MMM_VPC_CNN_SPREAD_TOTAL 0u /**< the class's total over its images is w * its image
                                         count (as mmm-bow's inverted file; default) */
#define MMM_VPC_CNN_SPREAD_PEAK 1u  /**< w at the best prototype's image, w * exp(-ds^2 / 2
                                         sigma^2) around it: a class with many images does not
                                         put more on its best image than a short one */

/** Data and settings of the CNN classifiers (mmm_vpc_config_t.extra). */
typedef struct mmm_vpc_cnn_extra {
    mmm_cv_cnn_t *net;        /**< descriptor network; kept; used by score() */
    uint32_t dim;             /**< descriptor floats (= mmm_cv_cnn_dim(net)) */
    float temperature;        /**< score sharpness, cosine units (> 0; 0.02) */
    /* cnn */
    const float *image_desc;  /**< nimages * dim map image descriptors (row i = map image
                                   i); kept; NULL = cnn cannot serve */
    uint32_t nimages;         /**< rows of image_desc (must equal the map's nimages) */
    /* mmm-cnn */
    uint32_t crop_grid;       /**< live crops: 0/1 = whole image only; g = 2..4 = whole image
                                   plus g x g crops of 2/(g+1) of the width and height;
                                   MMM_VPC_CNN_CROPS_MULTI = the grids 2, 3, 4 together */
    const float *proto;       /**< nproto * dim prototypes overriding the map's (NULL = use
                                   map->m.proto); kept */
    const int32_t *proto_class; /**< nproto class codes of proto; kept */
    const int32_t *proto_image; /**< nproto map image indices (the image each prototype's
                                     crop came from) of proto, or NULL = unknown (spread
                                     evenly); kept; read only when proto is set */
    uint32_t nproto;          /**< rows of proto */
    uint32_t class_sim;       /**< MMM_VPC_CNN_CLASS_MAX (default) or _MEAN */
    uint32_t one_pass;        /**< mmm-cnn: 0 = each live crop is resized and run through the
                                   network alone (1 + g*g passes); 1 = one pass of the whole
                                   image, each crop pooled from its cells of the layer
                                   (mmm_cv_cnn_describe_regions) */
    uint32_t none;            /**< mmm-cnn: MMM_VPC_CNN_NONE_OFF, _HARD (default) or _SOFT; no
                                   effect without background prototypes */
    const float *bg_proto;    /**< nbg_proto * dim background prototypes, read only when proto
                                   is set (the map's bg_proto otherwise, when its proto_dim is
                                   dim); kept */
    uint32_t nbg_proto;       /**< rows of bg_proto */
    uint32_t center;          /**< mmm-cnn: 0 = off (default). W > 0 = every descriptor
                                   centred on its run's mean before the cosine: the map's
                                   prototypes (class and background) on their mean, computed
                                   at init; each live frame's crops on a running mean of the
                                   live crops, which starts at the map's mean and moves by
                                   max(1 / (n + 1), 1 / W) a frame (n = frames seen): the
                                   shared part of a traversal (light, season) drops out */
    uint32_t spread;          /**< mmm-cnn, where a class's weight is spread around its best
                                   prototype's image: MMM_VPC_CNN_SPREAD_TOTAL (default) or
                                   MMM_VPC_CNN_SPREAD_PEAK */
} mmm_vpc_cnn_extra_t;

/** Defaults: temperature 0.02, crop_grid 0, none MMM_VPC_CNN_NONE_HARD, everything else
 *  zero / NULL. */
mmm_vpc_cnn_extra_t mmm_vpc_cnn_extra_default(void);

/** Crops of a w x h live image for crop_grid g (the whole image first).
 *  @param[out] xywh  4 * MMM_VPC_CNN_MAX_CROPS int32 (x, y, w, h px)
 *  @return crops written (1 + g*g for g = 2..4, 30 for MMM_VPC_CNN_CROPS_MULTI, else 1).
 *  Allocates: never. */
uint32_t mmm_vpc_cnn_crops(uint32_t w, uint32_t h, uint32_t g, int32_t *xywh);

extern const mmm_vpc_ops_t mmm_vpc_ops_cnn;
extern const mmm_vpc_ops_t mmm_vpc_ops_mmmcnn;

#ifdef __cplusplus
}
#endif
#endif
