// mmm_cv_dnn.cpp - tiny YOLOv3 and the CNN descriptor over OpenCV DNN (mmm_cv_dnn.h).
// Every entry point catches everything.
#include "mmm_cv_dnn.h"
#include "mmm_cv_internal.hpp"

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

extern "C" {

/* ---- dnn ----------------------------------------------------------------------------- */

struct mmm_cv_dnn {
    cv::dnn::Net net;
    std::vector<cv::String> out_names;
    std::vector<cv::Mat> outs;
    cv::Mat blob;
    int input_px;
    int keep_aspect; // see mmm_cv_dnn_keep_aspect
    size_t max_dets;
    std::vector<cv::Rect2d> cand;
    std::vector<float> cand_score;
    std::vector<int> cand_class;
    std::vector<int> keep;
    // heads (issue 19): the final 1x1 convs before the yolo outputs, found at create
    uint32_t nheads = 0;
    uint32_t head_in[MMM_CV_DNN_MAX_HEADS] = {0, 0}, head_out[MMM_CV_DNN_MAX_HEADS] = {0, 0};
    uint32_t head_stride[MMM_CV_DNN_MAX_HEADS] = {0, 0};
    uint32_t classes = 0;
    std::vector<cv::String> head_conv, head_feat;
    std::vector<cv::Mat> head_outs;
    cv::Mat bgr3; // gray input replicated to 3 channels
    // split (mmm_cv_dnn_split): the front (first split_layers layers) and the back (the rest);
    // the front's members are used only by mmm_cv_dnn_front, the back's by detect_mid
    uint32_t split_layers = 0;
    cv::dnn::Net front, back;
    cv::Mat front_blob;
    std::vector<cv::String> back_names;
    std::vector<cv::Mat> back_outs;
    int mid_ch = 0, mid_div = 1;              // front output: channels, input / its size
    std::vector<std::vector<float>> mid;      // [nbuf] front outputs, NCHW
    std::vector<int> mid_w, mid_h;            // [nbuf] front output width, height (0: empty)
    std::vector<uint32_t> mid_img_w, mid_img_h; // [nbuf] frame size of that front call
    std::vector<float> own_mid;               // mmm_cv_dnn_detect on a split object
};

// Darknet weights: int32 major, minor, revision, then "seen" (int64 from version 0.2 on,
// else int32), then the float parameters of every convolution and batch-norm layer. A
// truncated or foreign weights file makes OpenCV read short without an error, so the size
// is checked against the parameters the cfg asks for.
static size_t dnn_weights_header_bytes(int32_t major, int32_t minor)
{
    return 12 + ((major * 10 + minor) >= 2 ? 8 : 4);
}

static bool dnn_weights_size_ok(const char *path, const cv::dnn::Net &net)
{
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return false;
    int32_t ver[3] = {0, 0, 0};
    bool ok = std::fread(ver, sizeof ver, 1, f) == 1;
    long size = -1;
    if (ok && std::fseek(f, 0, SEEK_END) == 0)
        size = std::ftell(f);
    std::fclose(f);
    if (!ok || size < 0)
        return false;
    const size_t header = dnn_weights_header_bytes(ver[0], ver[1]);
    size_t floats = 0;
    for (const cv::String &name : net.getLayerNames()) {
        cv::Ptr<cv::dnn::Layer> layer = net.getLayer(net.getLayerId(name));
        if (layer->type != "Convolution" && layer->type != "BatchNorm")
            continue;
        for (const cv::Mat &b : layer->blobs)
            floats += b.total();
    }
    return floats > 0 && (size_t)size == header + 4 * floats;
}

static bool dnn_readable(const char *path)
{
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return false;
    int c = std::fgetc(f);
    std::fclose(f);
    return c != EOF;
}

// The final 1x1 convolution feeding each yolo output and that convolution's input layer.
// A net of another shape keeps nheads = 0 (the head functions then refuse it).
static void dnn_find_heads(mmm_cv_dnn_t *d)
{
    d->nheads = 0;
    if (d->out_names.empty() || d->out_names.size() > MMM_CV_DNN_MAX_HEADS)
        return;
    std::vector<cv::String> conv, feat;
    uint32_t in_ch[MMM_CV_DNN_MAX_HEADS] = {0, 0}, out_ch[MMM_CV_DNN_MAX_HEADS] = {0, 0};
    uint32_t stride[MMM_CV_DNN_MAX_HEADS] = {0, 0};
    for (size_t k = 0; k < d->out_names.size(); k++) {
        // the yolo (Region) layer's first input, through OpenCV's Permute/Reshape glue
        std::vector<cv::Ptr<cv::dnn::Layer>> in =
            d->net.getLayerInputs(d->net.getLayerId(d->out_names[k]));
        for (int hop = 0; hop < 4 && !in.empty() && in[0]->type != "Convolution" &&
                          in[0]->blobs.empty();
             hop++)
            in = d->net.getLayerInputs(d->net.getLayerId(in[0]->name));
        if (in.size() < 1 || in[0]->type != "Convolution" || in[0]->blobs.empty())
            return;
        const cv::Mat &w = in[0]->blobs[0];
        if (w.dims != 4 || w.size[2] != 1 || w.size[3] != 1)
            return;
        std::vector<cv::Ptr<cv::dnn::Layer>> fin =
            d->net.getLayerInputs(d->net.getLayerId(in[0]->name));
        if (fin.size() != 1)
            return;
        conv.push_back(in[0]->name);
        feat.push_back(fin[0]->name);
        out_ch[k] = (uint32_t)w.size[0];
        in_ch[k] = (uint32_t)w.size[1];
        // rows of the warm-up output: gw * gh * anchors at the square input
        const int ncols = d->outs[k].cols, rows = d->outs[k].rows;
        const int per_anchor = ncols, anchors = per_anchor > 0 ? (int)out_ch[k] / per_anchor : 0;
        if (anchors <= 0 || (int)out_ch[k] != anchors * per_anchor || rows % anchors != 0)
            return;
        const int cells = rows / anchors;
        int g = (int)std::lround(std::sqrt((double)cells));
        if (g <= 0 || g * g != cells || d->input_px % g != 0)
            return;
        stride[k] = (uint32_t)(d->input_px / g);
        if (k == 0)
            d->classes = (uint32_t)(ncols - 5);
    }
    d->head_conv = conv;
    d->head_feat = feat;
    for (size_t k = 0; k < conv.size(); k++) {
        d->head_in[k] = in_ch[k];
        d->head_out[k] = out_ch[k];
        d->head_stride[k] = stride[k];
    }
    d->nheads = (uint32_t)conv.size();
}

mmm_status_t mmm_cv_dnn_create(const char *cfg_path, const char *weights_path, uint32_t input_px,
                               uint32_t max_dets, mmm_cv_dnn_t **out)
{
    mmm_cv_dnn_t *d = nullptr;
    try {
        if (!cfg_path || !weights_path || !out || input_px < 32 || input_px > 4096 ||
            input_px % 32 != 0 || max_dets == 0)
            return MMM_E_INVAL;
        if (!dnn_readable(cfg_path) || !dnn_readable(weights_path))
            return MMM_E_IO;
        d = new mmm_cv_dnn_t();
        d->input_px = (int)input_px;
        d->max_dets = max_dets;
        try {
            d->net = cv::dnn::readNetFromDarknet(cfg_path, weights_path);
        } catch (const cv::Exception &) {
            delete d;
            return MMM_E_DECODE;
        }
        if (d->net.empty() || !dnn_weights_size_ok(weights_path, d->net)) {
            delete d;
            return MMM_E_DECODE;
        }
        d->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
        d->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
        d->out_names = d->net.getUnconnectedOutLayersNames();
        d->cand.reserve(max_dets);
        d->cand_score.reserve(max_dets);
        d->cand_class.reserve(max_dets);
        d->keep.reserve(max_dets);
        // Warm-up on a blank frame: allocates the blobs once and proves the model runs.
        cv::Mat blank((int)input_px, (int)input_px, CV_8UC3, cv::Scalar(0, 0, 0));
        cv::dnn::blobFromImage(blank, d->blob, 1.0 / 255.0, cv::Size(d->input_px, d->input_px),
                               cv::Scalar(), true, false, CV_32F);
        try {
            d->net.setInput(d->blob);
            d->net.forward(d->outs, d->out_names);
        } catch (const cv::Exception &) {
            delete d;
            return MMM_E_DECODE;
        }
        for (const cv::Mat &o : d->outs)
            if (o.dims != 2 || o.cols < 5 || o.type() != CV_32F) {
                delete d;
                return MMM_E_DECODE;
            }
        try {
            dnn_find_heads(d); // a net of another shape keeps nheads = 0, never fails create
        } catch (...) {
            d->nheads = 0;
        }
        *out = d;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete d;
        return MMM_E_NOMEM;
    } catch (...) {
        delete d;
        return MMM_E_BACKEND;
    }
}

void mmm_cv_dnn_keep_aspect(mmm_cv_dnn_t *d, int keep)
{
    if (d)
        d->keep_aspect = keep ? 1 : 0;
}

void mmm_cv_dnn_input_size(uint32_t input_px, int keep_aspect, uint32_t w, uint32_t h,
                           uint32_t *out_w, uint32_t *out_h)
{
    uint32_t a = input_px, b = input_px;
    if (keep_aspect && w && h && w != h) {
        const uint32_t lo = w < h ? w : h, hi = w < h ? h : w;
        uint64_t sh = ((uint64_t)input_px * lo + hi - 1) / hi;
        sh = (sh + 31) / 32 * 32;
        if (sh < 32)
            sh = 32;
        if (sh > input_px)
            sh = input_px;
        if (w > h)
            b = (uint32_t)sh;
        else
            a = (uint32_t)sh;
    }
    if (out_w)
        *out_w = a;
    if (out_h)
        *out_h = b;
}

static cv::Size dnn_input_size(const mmm_cv_dnn_t *d, uint32_t w, uint32_t h)
{
    uint32_t a = 0, b = 0;
    mmm_cv_dnn_input_size((uint32_t)d->input_px, d->keep_aspect, w, h, &a, &b);
    return cv::Size((int)a, (int)b);
}

void mmm_cv_dnn_destroy(mmm_cv_dnn_t *d)
{
    try {
        delete d;
    } catch (...) {
    }
}

// The boxes of the yolo outputs `outs` for a W x H frame, as mmm_cv_dnn_detect returns them:
// rows with objectness >= obj_thresh, NMS, strongest first. wh_scale multiplies the size
// columns first (1, or the exact power of two a split back's smaller input leaves in them).
static void dnn_decode(mmm_cv_dnn_t *d, const std::vector<cv::Mat> &outs, double W, double H,
                       float wh_scale, float obj_thresh, float nms_iou, mmm_cv_det_t *out,
                       uint32_t cap, uint32_t *out_n, uint32_t *out_over)
{
    d->cand.clear();
    d->cand_score.clear();
    d->cand_class.clear();
    uint32_t over = 0;
    for (const cv::Mat &o : outs) {
        for (int r = 0; r < o.rows; r++) {
            const float *row = o.ptr<float>(r);
            const float obj = row[4];
            if (!(obj >= obj_thresh))
                continue;
            if (d->cand.size() >= d->max_dets) {
                over++;
                continue;
            }
            int best = -1;
            float bestp = -1.0f;
            for (int c = 5; c < o.cols; c++)
                if (row[c] > bestp) {
                    bestp = row[c];
                    best = c - 5;
                }
            const double cw = (row[2] * wh_scale) * W, ch = (row[3] * wh_scale) * H;
            d->cand.emplace_back(row[0] * W - cw / 2, row[1] * H - ch / 2, cw, ch);
            d->cand_score.push_back(obj);
            d->cand_class.push_back(best);
        }
    }
    d->keep.clear();
    if (!d->cand.empty())
        cv::dnn::NMSBoxes(d->cand, d->cand_score, obj_thresh, nms_iou, d->keep);
    uint32_t n = 0;
    for (int idx : d->keep) {
        if (n >= cap) {
            over++;
            continue;
        }
        const cv::Rect2d &b = d->cand[(size_t)idx];
        out[n].x_px = (float)b.x;
        out[n].y_px = (float)b.y;
        out[n].w_px = (float)b.width;
        out[n].h_px = (float)b.height;
        out[n].score = d->cand_score[(size_t)idx];
        out[n].class_id = d->cand_class[(size_t)idx];
        n++;
    }
    *out_n = n;
    *out_over = over;
}

static bool front_into(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr, float *dst, size_t cap, int *w,
                       int *h);
static void back_from(mmm_cv_dnn_t *d, const float *mid, int h, int w, uint32_t W, uint32_t H,
                      float obj_thresh, float nms_iou, mmm_cv_det_t *out, uint32_t cap,
                      uint32_t *out_n, uint32_t *out_over);

mmm_status_t mmm_cv_dnn_detect(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr, float obj_thresh,
                               float nms_iou, mmm_cv_det_t *out, uint32_t cap, uint32_t *out_n,
                               uint32_t *out_over)
{
    try {
        if (!d || !view_ok(bgr) || bgr->channels != 3 || !out_n || !out_over || (cap && !out) ||
            !(obj_thresh >= 0) || !(nms_iou > 0 && nms_iou <= 1))
            return MMM_E_INVAL;
        *out_n = 0;
        *out_over = 0;
        if (d->split_layers) { /* the whole net was released at split: front, then back */
            int w = 0, h = 0;
            if (!front_into(d, bgr, d->own_mid.data(), d->own_mid.size(), &w, &h))
                return MMM_E_BACKEND;
            back_from(d, d->own_mid.data(), h, w, bgr->width, bgr->height, obj_thresh, nms_iou,
                      out, cap, out_n, out_over);
            return MMM_OK;
        }
        cv::dnn::blobFromImage(wrap(bgr), d->blob, 1.0 / 255.0,
                               dnn_input_size(d, bgr->width, bgr->height), cv::Scalar(), true,
                               false, CV_32F);
        d->net.setInput(d->blob);
        d->net.forward(d->outs, d->out_names);
        dnn_decode(d, d->outs, bgr->width, bgr->height, 1.0f, obj_thresh, nms_iou, out, cap,
                   out_n, out_over);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- split --------------------------------------------------------------------------- */

} // extern "C": the split's C++ helpers below have C++ linkage

namespace {

// One section of a Darknet cfg: its name ("net", "convolutional", ...) and its key = value
// lines, in order.
struct dk_section {
    std::string name;
    std::vector<std::pair<std::string, std::string>> kv;
    const std::string *get(const char *key) const
    {
        for (const auto &p : kv)
            if (p.first == key)
                return &p.second;
        return nullptr;
    }
    long num(const char *key, long dflt) const
    {
        const std::string *v = get(key);
        return v ? std::strtol(v->c_str(), nullptr, 10) : dflt;
    }
};

std::string dk_trim(const std::string &s)
{
    size_t a = 0, b = s.size();
    while (a < b && std::isspace((unsigned char)s[a]))
        a++;
    while (b > a && std::isspace((unsigned char)s[b - 1]))
        b--;
    return s.substr(a, b - a);
}

// Darknet's reading of a cfg: '#' and ';' lines are comments; false on a line that is
// neither a section, a key = value line nor blank, or on text before the first section.
bool dk_parse(const std::string &text, std::vector<dk_section> &out)
{
    size_t at = 0;
    while (at < text.size()) {
        size_t nl = text.find('\n', at);
        if (nl == std::string::npos)
            nl = text.size();
        const std::string line = dk_trim(text.substr(at, nl - at));
        at = nl + 1;
        if (line.empty() || line[0] == '#' || line[0] == ';')
            continue;
        if (line[0] == '[') {
            if (line.back() != ']')
                return false;
            out.push_back(dk_section());
            out.back().name = dk_trim(line.substr(1, line.size() - 2));
            continue;
        }
        const size_t eq = line.find('=');
        if (eq == std::string::npos || out.empty())
            return false;
        out.back().kv.emplace_back(dk_trim(line.substr(0, eq)), dk_trim(line.substr(eq + 1)));
    }
    return !out.empty() && out[0].name == "net";
}

std::string dk_text(const dk_section &s)
{
    std::string t = "[" + s.name + "]\n";
    for (const auto &p : s.kv)
        t += p.first + "=" + p.second + "\n";
    return t;
}

bool slurp(const char *path, std::string &out)
{
    std::ifstream f(path, std::ios::binary);
    if (!f)
        return false;
    out.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    return !f.bad();
}

} // namespace

extern "C" {

mmm_status_t mmm_cv_dnn_split(mmm_cv_dnn_t *d, const char *cfg_path, const char *weights_path,
                              uint32_t layers, uint32_t nbuf)
{
    try {
        if (!d || !cfg_path || !weights_path || layers == 0 || d->split_layers)
            return MMM_E_INVAL;
        std::string cfg, wts;
        if (!slurp(cfg_path, cfg) || !slurp(weights_path, wts))
            return MMM_E_IO;
        std::vector<dk_section> sec;
        if (!dk_parse(cfg, sec))
            return MMM_E_DECODE;
        if (sec.size() <= (size_t)layers + 1) // no layer left for the back
            return MMM_E_INVAL;
        // the front: convolutions of stride 1 and 2 x 2 max-pools of stride 2
        long ch = sec[0].num("channels", 3), div = 1;
        size_t front_floats = 0;
        std::string front_txt = dk_text(sec[0]);
        for (uint32_t i = 1; i <= layers; i++) {
            const dk_section &l = sec[i];
            if (l.name == "convolutional") {
                const long f = l.num("filters", 0), k = l.num("size", 0), g = l.num("groups", 1);
                if (f <= 0 || k <= 0 || g <= 0 || ch % g || l.num("stride", 1) != 1)
                    return MMM_E_INVAL;
                front_floats += (size_t)(l.num("batch_normalize", 0) ? 4 * f : f) +
                                (size_t)f * (size_t)(ch / g) * (size_t)(k * k);
                ch = f;
            } else if (l.name == "maxpool") {
                if (l.num("size", 0) != 2 || l.num("stride", 1) != 2)
                    return MMM_E_INVAL;
                div *= 2;
            } else {
                return MMM_E_INVAL;
            }
            front_txt += dk_text(l);
        }
        if (div > 32 || d->input_px % div) // inputs are multiples of 32
            return MMM_E_INVAL;
        // the back: its own [net] (the front's output as input), the layers after the
        // front, absolute layer references moved down by `layers`
        dk_section net = sec[0];
        for (auto &p : net.kv) {
            if (p.first == "channels")
                p.second = std::to_string(ch);
            else if (p.first == "width" || p.first == "height")
                p.second = std::to_string(std::strtol(p.second.c_str(), nullptr, 10) / div);
        }
        if (!net.get("channels"))
            net.kv.emplace_back("channels", std::to_string(ch));
        std::string back_txt = dk_text(net);
        for (size_t i = (size_t)layers + 1; i < sec.size(); i++) {
            dk_section l = sec[i];
            const long at = (long)i - 1; // this layer's index in the whole network
            for (auto &p : l.kv) {
                if (!((l.name == "route" && p.first == "layers") ||
                      (l.name == "shortcut" && p.first == "from")))
                    continue;
                std::string moved;
                size_t a = 0;
                while (a <= p.second.size()) {
                    size_t c = p.second.find(',', a);
                    if (c == std::string::npos)
                        c = p.second.size();
                    long v = std::strtol(dk_trim(p.second.substr(a, c - a)).c_str(), nullptr, 10);
                    const long abs_ix = v < 0 ? at + v : v;
                    if (abs_ix < (long)layers)
                        return MMM_E_INVAL; // refers into the front
                    if (v >= 0)
                        v -= (long)layers;
                    moved += (moved.empty() ? "" : ",") + std::to_string(v);
                    a = c + 1;
                }
                p.second = moved;
            }
            back_txt += dk_text(l);
        }
        // the weights: the header, then the front's parameters, then the back's
        if (wts.size() < 12)
            return MMM_E_DECODE;
        int32_t ver[2];
        std::memcpy(ver, wts.data(), sizeof ver);
        const size_t header = dnn_weights_header_bytes(ver[0], ver[1]);
        if (wts.size() < header + 4 * front_floats)
            return MMM_E_DECODE;
        cv::dnn::Net front, back;
        try {
            front = cv::dnn::readNetFromDarknet(front_txt.data(), front_txt.size(), wts.data(),
                                                header + 4 * front_floats);
            // the back's weights: the header moved in place to just before its parameters
            // (no second copy of the file in memory)
            const size_t off = 4 * front_floats;
            std::memmove(&wts[off], wts.data(), header);
            back = cv::dnn::readNetFromDarknet(back_txt.data(), back_txt.size(), wts.data() + off,
                                               wts.size() - off);
        } catch (const cv::Exception &) {
            return MMM_E_DECODE;
        }
        std::string().swap(wts); // released before the warm-up
        if (front.empty() || back.empty())
            return MMM_E_DECODE;
        for (cv::dnn::Net *n : {&front, &back}) {
            n->setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
            n->setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
        }
        std::vector<cv::String> back_names = back.getUnconnectedOutLayersNames();
        if (back_names.size() != d->out_names.size())
            return MMM_E_INVAL;
        // warm-up on a blank frame, as create does: shapes checked, blobs allocated once
        const int S = d->input_px;
        cv::Mat blank(S, S, CV_8UC3, cv::Scalar(0, 0, 0)), blob, mid;
        cv::dnn::blobFromImage(blank, blob, 1.0 / 255.0, cv::Size(S, S), cv::Scalar(), true, false,
                               CV_32F);
        std::vector<cv::Mat> outs;
        try {
            front.setInput(blob);
            mid = front.forward().clone();
            if (mid.dims != 4 || mid.size[1] != ch || mid.size[2] != S / div ||
                mid.size[3] != S / div || mid.type() != CV_32F)
                return MMM_E_DECODE;
            back.setInput(mid);
            back.forward(outs, back_names);
        } catch (const cv::Exception &) {
            return MMM_E_DECODE;
        }
        if (outs.size() != d->out_names.size())
            return MMM_E_DECODE;
        for (const cv::Mat &o : outs)
            if (o.dims != 2 || o.cols < 5 || o.type() != CV_32F)
                return MMM_E_DECODE;
        d->mid.assign(nbuf, std::vector<float>((size_t)mid.total()));
        d->mid_w.assign(nbuf, 0);
        d->mid_h.assign(nbuf, 0);
        d->mid_img_w.assign(nbuf, 0);
        d->mid_img_h.assign(nbuf, 0);
        d->front = front;
        d->back = back;
        d->back_names = back_names;
        d->front_blob = blob;
        d->back_outs = outs;
        d->mid_ch = (int)ch;
        d->mid_div = (int)div;
        d->own_mid.assign((size_t)mid.total(), 0.0f);
        // the whole network is no longer needed (mmm_cv_dnn_detect runs front and back): its
        // weights and activations would double the object's memory
        d->net = cv::dnn::Net();
        d->outs.clear();
        d->head_outs.clear();
        d->nheads = 0;
        d->split_layers = layers;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        return MMM_E_NOMEM;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

// The front on a frame into dst (cap floats); the output's width and height in *w, *h.
static bool front_into(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr, float *dst, size_t cap, int *w,
                       int *h)
{
    const cv::Size in = dnn_input_size(d, bgr->width, bgr->height);
    cv::dnn::blobFromImage(wrap(bgr), d->front_blob, 1.0 / 255.0, in, cv::Scalar(), true, false,
                           CV_32F);
    d->front.setInput(d->front_blob);
    const cv::Mat o = d->front.forward();
    *w = in.width / d->mid_div;
    *h = in.height / d->mid_div;
    if (o.dims != 4 || o.type() != CV_32F || o.size[0] != 1 || o.size[1] != d->mid_ch ||
        o.size[2] != *h || o.size[3] != *w || !o.isContinuous() || o.total() > cap)
        return false;
    std::memcpy(dst, o.ptr<float>(), o.total() * sizeof(float));
    return true;
}

// d's back on a front output (ch x h x w floats) of a W x H frame, decoded.
static void back_from(mmm_cv_dnn_t *d, const float *mid, int h, int w, uint32_t W, uint32_t H,
                      float obj_thresh, float nms_iou, mmm_cv_det_t *out, uint32_t cap,
                      uint32_t *out_n, uint32_t *out_over)
{
    const int dims[4] = {1, d->mid_ch, h, w};
    // a header over the buffer, never written through (setInput only reads it)
    const cv::Mat m(4, dims, CV_32F, const_cast<float *>(mid));
    d->back.setInput(m);
    d->back.forward(d->back_outs, d->back_names);
    dnn_decode(d, d->back_outs, W, H, 1.0f / (float)d->mid_div, obj_thresh, nms_iou, out, cap,
               out_n, out_over);
}

mmm_status_t mmm_cv_dnn_front(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr, uint32_t buf)
{
    try {
        if (!d || !d->split_layers || buf >= d->mid.size() || !view_ok(bgr) ||
            bgr->channels != 3)
            return MMM_E_INVAL;
        d->mid_w[buf] = d->mid_h[buf] = 0;
        int w = 0, h = 0;
        if (!front_into(d, bgr, d->mid[buf].data(), d->mid[buf].size(), &w, &h))
            return MMM_E_BACKEND;
        d->mid_w[buf] = w;
        d->mid_h[buf] = h;
        d->mid_img_w[buf] = bgr->width;
        d->mid_img_h[buf] = bgr->height;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_dnn_detect_mid(mmm_cv_dnn_t *d, const mmm_cv_dnn_t *src, uint32_t buf,
                                   float obj_thresh, float nms_iou, mmm_cv_det_t *out,
                                   uint32_t cap, uint32_t *out_n, uint32_t *out_over)
{
    try {
        if (!d || !src || !d->split_layers || src->split_layers != d->split_layers ||
            src->mid_ch != d->mid_ch || src->mid_div != d->mid_div || buf >= src->mid.size() ||
            !src->mid_w[buf] || !out_n || !out_over || (cap && !out) || !(obj_thresh >= 0) ||
            !(nms_iou > 0 && nms_iou <= 1))
            return MMM_E_INVAL;
        *out_n = 0;
        *out_over = 0;
        back_from(d, src->mid[buf].data(), src->mid_h[buf], src->mid_w[buf], src->mid_img_w[buf],
                  src->mid_img_h[buf], obj_thresh, nms_iou, out, cap, out_n, out_over);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end dnn ------------------------------------------------------------------------- */

/* ---- heads --------------------------------------------------------------------------- */

// the network input blob for a frame, gray replicated to BGR, as mmm_cv_dnn_detect makes it
static void dnn_blob(mmm_cv_dnn_t *d, const mmm_img_u8_t *img)
{
    cv::Mat src = wrap(img);
    if (img->channels == 1) {
        cv::cvtColor(src, d->bgr3, cv::COLOR_GRAY2BGR);
        src = d->bgr3;
    }
    cv::dnn::blobFromImage(src, d->blob, 1.0 / 255.0, dnn_input_size(d, img->width, img->height),
                           cv::Scalar(), true, false, CV_32F);
}

mmm_status_t mmm_cv_dnn_head_shapes(const mmm_cv_dnn_t *d, uint32_t w, uint32_t h,
                              mmm_cv_dnn_heads_t *heads)
{
    try {
        if (!d || !heads || d->nheads == 0 || w == 0 || h == 0)
            return MMM_E_INVAL;
        std::memset(heads, 0, sizeof *heads);
        const cv::Size in = dnn_input_size(d, w, h);
        heads->nheads = d->nheads;
        heads->net_w_px = (uint32_t)in.width;
        heads->net_h_px = (uint32_t)in.height;
        for (uint32_t k = 0; k < d->nheads; k++) {
            heads->in_ch[k] = d->head_in[k];
            heads->out_ch[k] = d->head_out[k];
            heads->gw[k] = (uint32_t)in.width / d->head_stride[k];
            heads->gh[k] = (uint32_t)in.height / d->head_stride[k];
            std::snprintf(heads->conv_name[k], sizeof heads->conv_name[k], "%s",
                          d->head_conv[k].c_str());
            std::snprintf(heads->feat_name[k], sizeof heads->feat_name[k], "%s",
                          d->head_feat[k].c_str());
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_dnn_head_tensors(mmm_cv_dnn_t *d, const mmm_img_u8_t *img, uint32_t what,
                                     float *out, size_t cap, mmm_cv_dnn_heads_t *heads,
                                     size_t *out_n)
{
    try {
        if (!d || !view_ok(img) || (img->channels != 1 && img->channels != 3) || !out_n ||
            (cap && !out) || d->nheads == 0 ||
            (what != MMM_CV_DNN_HEAD_INPUTS && what != MMM_CV_DNN_HEAD_OUTPUTS))
            return MMM_E_INVAL;
        *out_n = 0;
        mmm_cv_dnn_heads_t hs;
        mmm_status_t st = mmm_cv_dnn_head_shapes(d, img->width, img->height, &hs);
        if (st != MMM_OK)
            return st;
        if (heads)
            *heads = hs;
        dnn_blob(d, img);
        d->net.setInput(d->blob);
        d->net.forward(d->head_outs, what == MMM_CV_DNN_HEAD_INPUTS ? d->head_feat : d->head_conv);
        size_t need = 0;
        for (uint32_t k = 0; k < d->nheads; k++) {
            const cv::Mat &m = d->head_outs[k];
            const uint32_t ch = what == MMM_CV_DNN_HEAD_INPUTS ? hs.in_ch[k] : hs.out_ch[k];
            if (m.dims != 4 || m.type() != CV_32F || m.size[0] != 1 || m.size[1] != (int)ch ||
                m.size[2] != (int)hs.gh[k] || m.size[3] != (int)hs.gw[k] || !m.isContinuous())
                return MMM_E_BACKEND;
            need += m.total();
        }
        *out_n = need;
        if (need > cap)
            return MMM_E_FULL;
        size_t at = 0;
        for (uint32_t k = 0; k < d->nheads; k++) {
            const cv::Mat &m = d->head_outs[k];
            std::memcpy(out + at, m.ptr<float>(), m.total() * sizeof(float));
            at += m.total();
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_dnn_class_scores(mmm_cv_dnn_t *d, const mmm_img_u8_t *img, float *class_max,
                                     uint32_t ncls)
{
    try {
        if (!d || !view_ok(img) || (img->channels != 1 && img->channels != 3) || !class_max ||
            ncls == 0 || ncls != d->classes || d->split_layers)
            return MMM_E_INVAL;
        dnn_blob(d, img);
        d->net.setInput(d->blob);
        d->net.forward(d->outs, d->out_names);
        for (uint32_t c = 0; c < ncls; c++)
            class_max[c] = 0.0f;
        for (const cv::Mat &o : d->outs) {
            if (o.dims != 2 || o.cols != (int)ncls + 5)
                return MMM_E_BACKEND;
            for (int r = 0; r < o.rows; r++) {
                const float *row = o.ptr<float>(r);
                for (uint32_t c = 0; c < ncls; c++)
                    if (row[5 + c] > class_max[c])
                        class_max[c] = row[5 + c];
            }
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

uint32_t mmm_cv_dnn_classes(const mmm_cv_dnn_t *d) { return d ? d->classes : 0; }

/* ---- end heads ----------------------------------------------------------------------- */

/* ---- cnn ----------------------------------------------------------------------------- */

struct mmm_cv_cnn {
    cv::dnn::Net own;          // empty when shared
    cv::dnn::Net *net;         // &own or the detector's net
    mmm_cv_cnn_params_t p;
    std::vector<cv::String> layer_names;
    int C, H, W;               // layer output shape
    uint32_t dim;
    cv::Mat blob, out, bgr, crop;
};

mmm_cv_cnn_params_t mmm_cv_cnn_params_default(void)
{
    mmm_cv_cnn_params_t p;
    std::memset(&p, 0, sizeof p);
    std::snprintf(p.layer, sizeof p.layer, "%s", "leaky_11");
    p.input_px = 256;
    p.pool = MMM_CV_CNN_POOL_MAX;
    p.grid = 2;
    return p;
}

static bool cnn_params_ok(const mmm_cv_cnn_params_t *p)
{
    return p && p->input_px >= 32 && p->input_px <= 1024 && p->input_px % 32 == 0 &&
           (p->pool == MMM_CV_CNN_POOL_SUM || p->pool == MMM_CV_CNN_POOL_MAX) &&
           p->roi_context <= 1 && p->grid >= 1 &&
           p->grid <= MMM_CV_CNN_MAX_GRID && p->layer[0] != '\0' &&
           std::memchr(p->layer, '\0', sizeof p->layer) != nullptr;
}

static bool cnn_file_readable(const char *path)
{
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return false;
    int ch = std::fgetc(f);
    std::fclose(f);
    return ch != EOF;
}

// A short or foreign weights file reads short silently in OpenCV: same size check as the
// dnn block's.
static bool cnn_weights_fit(const char *path, const cv::dnn::Net &net)
{
    return dnn_weights_size_ok(path, net);
}

// run the chosen layer once on a blank image and size the descriptor
static mmm_status_t cnn_setup(mmm_cv_cnn_t *c)
{
    c->layer_names = c->net->getLayerNames();
    bool found = false;
    for (const cv::String &n : c->layer_names)
        if (n == c->p.layer)
            found = true;
    if (!found)
        return MMM_E_INVAL;
    const int S = (int)c->p.input_px;
    cv::Mat blank(S, S, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::dnn::blobFromImage(blank, c->blob, 1.0 / 255.0, cv::Size(S, S), cv::Scalar(), true,
                           false, CV_32F);
    try {
        c->net->setInput(c->blob);
        c->out = c->net->forward(c->p.layer);
    } catch (const cv::Exception &) {
        return MMM_E_DECODE;
    }
    if (c->out.dims != 4 || c->out.size[0] != 1 || c->out.type() != CV_32F)
        return MMM_E_INVAL; // not a feature map (e.g. a YOLO region output)
    c->C = c->out.size[1];
    c->H = c->out.size[2];
    c->W = c->out.size[3];
    if (c->C <= 0 || c->H < (int)c->p.grid || c->W < (int)c->p.grid)
        return MMM_E_INVAL;
    c->dim = (uint32_t)c->C * c->p.grid * c->p.grid;
    return MMM_OK;
}

mmm_status_t mmm_cv_cnn_create(const char *cfg_path, const char *weights_path,
                               const mmm_cv_cnn_params_t *p, mmm_cv_cnn_t **out)
{
    mmm_cv_cnn_t *c = nullptr;
    try {
        if (!cfg_path || !weights_path || !out || !cnn_params_ok(p))
            return MMM_E_INVAL;
        *out = nullptr;
        if (!cnn_file_readable(cfg_path) || !cnn_file_readable(weights_path))
            return MMM_E_IO;
        c = new mmm_cv_cnn_t();
        c->p = *p;
        try {
            c->own = cv::dnn::readNetFromDarknet(cfg_path, weights_path);
        } catch (const cv::Exception &) {
            delete c;
            return MMM_E_DECODE;
        }
        if (c->own.empty() || !cnn_weights_fit(weights_path, c->own)) {
            delete c;
            return MMM_E_DECODE;
        }
        c->own.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
        c->own.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
        c->net = &c->own;
        mmm_status_t st = cnn_setup(c);
        if (st != MMM_OK) {
            delete c;
            return st;
        }
        *out = c;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete c;
        return MMM_E_NOMEM;
    } catch (...) {
        delete c;
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_cnn_create_shared(mmm_cv_dnn_t *dnn, const mmm_cv_cnn_params_t *p,
                                      mmm_cv_cnn_t **out)
{
    mmm_cv_cnn_t *c = nullptr;
    try {
        if (!dnn || !out || !cnn_params_ok(p) || dnn->net.empty())
            return MMM_E_INVAL;
        *out = nullptr;
        c = new mmm_cv_cnn_t();
        c->p = *p;
        c->net = &dnn->net;
        mmm_status_t st = cnn_setup(c);
        if (st != MMM_OK) {
            delete c;
            return st;
        }
        *out = c;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete c;
        return MMM_E_NOMEM;
    } catch (...) {
        delete c;
        return MMM_E_BACKEND;
    }
}

void mmm_cv_cnn_destroy(mmm_cv_cnn_t *c)
{
    try {
        delete c;
    } catch (...) {
    }
}

uint32_t mmm_cv_cnn_dim(const mmm_cv_cnn_t *c) { return c ? c->dim : 0; }

const mmm_cv_cnn_params_t *mmm_cv_cnn_get_params(const mmm_cv_cnn_t *c) { return c ? &c->p : nullptr; }

uint32_t mmm_cv_cnn_layer_name(const mmm_cv_cnn_t *c, uint32_t k, char *buf, size_t n)
{
    try {
        if (!c)
            return 0;
        if (buf && n > 0 && k < c->layer_names.size())
            std::snprintf(buf, n, "%s", c->layer_names[k].c_str());
        return (uint32_t)c->layer_names.size();
    } catch (...) {
        return 0;
    }
}

/* Resize src to the network input, run up to the layer into c->out; false when the layer's
 * output is not the C x H x W float map measured at create. */
static bool cnn_forward(mmm_cv_cnn_t *c, const cv::Mat &src)
{
    const int S = (int)c->p.input_px;
    cv::resize(src, c->crop, cv::Size(S, S), 0, 0, cv::INTER_AREA);
    if (c->crop.channels() == 1)
        cv::cvtColor(c->crop, c->bgr, cv::COLOR_GRAY2BGR);
    else
        c->crop.copyTo(c->bgr);
    cv::dnn::blobFromImage(c->bgr, c->blob, 1.0 / 255.0, cv::Size(S, S), cv::Scalar(), true,
                           false, CV_32F);
    c->net->setInput(c->blob);
    c->out = c->net->forward(c->p.layer);
    return c->out.dims == 4 && c->out.size[1] == c->C && c->out.size[2] == c->H &&
           c->out.size[3] == c->W && c->out.type() == CV_32F;
}

/* Pool c->out over the cells [fx0, fx1) x [fy0, fy1) per grid cell (each at least one cell),
 * per channel, then L2-normalise into out (dim floats). */
static void cnn_pool(const mmm_cv_cnn_t *c, int fx0, int fx1, int fy0, int fy1, float *out)
{
    const int g = (int)c->p.grid, rw = fx1 - fx0, rh = fy1 - fy0;
    const bool use_max = c->p.pool == MMM_CV_CNN_POOL_MAX;
    double norm2 = 0;
    for (int ch = 0; ch < c->C; ch++) {
        const float *plane = c->out.ptr<float>(0, ch);
        for (int gy = 0; gy < g; gy++)
            for (int gx = 0; gx < g; gx++) {
                const int ya = fy0 + gy * rh / g, yb = fy0 + (gy + 1) * rh / g;
                const int xa = fx0 + gx * rw / g, xb = fx0 + (gx + 1) * rw / g;
                double acc = use_max ? -HUGE_VAL : 0.0;
                for (int y = ya; y < std::max(yb, ya + 1); y++)
                    for (int x = xa; x < std::max(xb, xa + 1); x++) {
                        const double v = plane[y * c->W + x];
                        acc = use_max ? std::max(acc, v) : acc + v;
                    }
                out[((size_t)(gy * g + gx)) * (size_t)c->C + (size_t)ch] = (float)acc;
                norm2 += acc * acc;
            }
    }
    const double inv = norm2 > 0 ? 1.0 / std::sqrt(norm2) : 0.0;
    for (uint32_t k = 0; k < c->dim; k++)
        out[k] = (float)(out[k] * inv);
}

mmm_status_t mmm_cv_cnn_describe(mmm_cv_cnn_t *c, const mmm_img_u8_t *img,
                                 const int32_t *roi_xywh, float *out, uint32_t cap)
{
    try {
        if (!c || !view_ok(img) || (img->channels != 1 && img->channels != 3) || !out ||
            cap < c->dim)
            return MMM_E_INVAL;
        if (roi_xywh && c->p.roi_context)
            return mmm_cv_cnn_describe_regions(c, img, roi_xywh, 1, out, cap);
        cv::Mat src = wrap(img);
        if (roi_xywh) {
            const int64_t W = img->width, H = img->height;
            int64_t x0 = std::max<int64_t>(0, roi_xywh[0]), y0 = std::max<int64_t>(0, roi_xywh[1]);
            int64_t x1 = std::min<int64_t>(W, (int64_t)roi_xywh[0] + roi_xywh[2]);
            int64_t y1 = std::min<int64_t>(H, (int64_t)roi_xywh[1] + roi_xywh[3]);
            if (roi_xywh[2] <= 0 || roi_xywh[3] <= 0 || x1 <= x0 || y1 <= y0)
                return MMM_E_INVAL;
            src = src(cv::Rect((int)x0, (int)y0, (int)(x1 - x0), (int)(y1 - y0)));
        }
        if (!cnn_forward(c, src))
            return MMM_E_BACKEND;
        cnn_pool(c, 0, c->W, 0, c->H, out);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_cnn_describe_regions(mmm_cv_cnn_t *c, const mmm_img_u8_t *img,
                                         const int32_t *rois_xywh, uint32_t n, float *out,
                                         uint32_t stride)
{
    try {
        if (!c || !view_ok(img) || (img->channels != 1 && img->channels != 3) || !rois_xywh ||
            n == 0 || !out || stride < c->dim)
            return MMM_E_INVAL;
        const int64_t W = img->width, H = img->height;
        for (uint32_t k = 0; k < n; k++) {
            const int32_t *r = rois_xywh + 4 * k;
            int64_t x0 = std::max<int64_t>(0, r[0]), y0 = std::max<int64_t>(0, r[1]);
            int64_t x1 = std::min<int64_t>(W, (int64_t)r[0] + r[2]);
            int64_t y1 = std::min<int64_t>(H, (int64_t)r[1] + r[3]);
            if (r[2] <= 0 || r[3] <= 0 || x1 <= x0 || y1 <= y0)
                return MMM_E_INVAL;
        }
        if (!cnn_forward(c, wrap(img)))
            return MMM_E_BACKEND;
        const int g = (int)c->p.grid;
        for (uint32_t k = 0; k < n; k++) {
            const int32_t *r = rois_xywh + 4 * k;
            const int64_t x0 = std::max<int64_t>(0, r[0]), y0 = std::max<int64_t>(0, r[1]);
            const int64_t x1 = std::min<int64_t>(W, (int64_t)r[0] + r[2]);
            const int64_t y1 = std::min<int64_t>(H, (int64_t)r[1] + r[3]);
            /* the region in layer cells: [fx0, fx1) x [fy0, fy1), at least g cells a side
             * where the layer has them */
            int fx0 = (int)(x0 * c->W / W), fx1 = (int)((x1 * c->W + W - 1) / W);
            int fy0 = (int)(y0 * c->H / H), fy1 = (int)((y1 * c->H + H - 1) / H);
            while (fx1 - fx0 < g && (fx0 > 0 || fx1 < c->W)) {
                if (fx1 < c->W)
                    fx1++;
                if (fx1 - fx0 < g && fx0 > 0)
                    fx0--;
            }
            while (fy1 - fy0 < g && (fy0 > 0 || fy1 < c->H)) {
                if (fy1 < c->H)
                    fy1++;
                if (fy1 - fy0 < g && fy0 > 0)
                    fy0--;
            }
            cnn_pool(c, fx0, fx1, fy0, fy1, out + (size_t)k * stride);
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end cnn ------------------------------------------------------------------------- */

} // extern "C"
