#include "mmm_camview.h"

#include "mmm_img.h"

static uint64_t rd_u64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++)
        v = (v << 8) | p[i];
    return v;
}

static int32_t rd_i32(const uint8_t *p)
{
    uint32_t v = ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
    return (int32_t)v;
}

mmm_status_t mmm_camview_parse(const void *buf, size_t len, mmm_camview_t *out)
{
    if (!buf || !out)
        return MMM_E_INVAL;
    const uint8_t *p = (const uint8_t *)buf;
    const size_t hdr = 8 + 8 + 5 * 4;
    if (len < hdr)
        return MMM_E_DECODE;
    if (rd_u64(p) != MMM_CAMVIEW_FINGERPRINT)
        return MMM_E_DECODE;
    mmm_camview_t v;
    v.utime = (int64_t)rd_u64(p + 8);
    v.width = rd_i32(p + 16);
    v.height = rd_i32(p + 20);
    v.row_stride = rd_i32(p + 24);
    v.pixelformat = rd_i32(p + 28);
    v.size = rd_i32(p + 32);
    if (v.size < 0 || (size_t)v.size > len - hdr)
        return MMM_E_DECODE;
    v.data = p + hdr;
    size_t off = hdr + (size_t)v.size;
    if (len - off < 4)
        return MMM_E_DECODE;
    v.nmetadata = rd_i32(p + off);
    off += 4;
    if (v.nmetadata < 0)
        return MMM_E_DECODE;
    /* Walk (never copy) the metadata so a truncated message is caught. */
    for (int32_t i = 0; i < v.nmetadata; i++) {
        if (len - off < 4)
            return MMM_E_DECODE;
        int32_t slen = rd_i32(p + off); /* LCM string: length incl. NUL, then bytes */
        off += 4;
        if (slen < 0 || (size_t)slen > len - off)
            return MMM_E_DECODE;
        off += (size_t)slen;
        if (len - off < 4)
            return MMM_E_DECODE;
        int32_t n = rd_i32(p + off);
        off += 4;
        if (n < 0 || (size_t)n > len - off)
            return MMM_E_DECODE;
        off += (size_t)n;
    }
    uint32_t ch = mmm_pixfmt_channels(v.pixelformat);
    if (ch) {
        if (v.width <= 0 || v.height <= 0 || v.row_stride <= 0)
            return MMM_E_DECODE;
        uint64_t minstride = (uint64_t)v.width * ch;
        if ((uint64_t)v.row_stride < minstride)
            return MMM_E_DECODE;
        uint64_t need = (uint64_t)v.row_stride * (uint64_t)(v.height - 1) + minstride;
        if (need > (uint64_t)v.size)
            return MMM_E_DECODE;
    } else if (v.width < 0 || v.height < 0) {
        return MMM_E_DECODE;
    }
    *out = v;
    return MMM_OK;
}
