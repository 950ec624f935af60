"""The segment map file (mmm-segment's output) as a dict of numpy arrays.

File layout (common/mmm_map.h): a 24-byte header, then one LCM-encoded ``mmm_msg.map_t``::

    bytes 0..7    magic b"MMMMAP\\0\\1"
    bytes 8..15   payload length, uint64 big-endian
    bytes 16..19  CRC-32 (zlib's) of the payload, uint32 big-endian
    bytes 20..23  zero

:func:`read_map` applies the checks of the C reader (common/mmm_map.c ``mmm_map_parse``) in the
same order: header length, magic, payload length (truncated or trailing bytes), checksum, the
LCM fingerprint, a walk over the encoding that checks every count against the bytes that
follow (so a crafted count never makes the decoder loop or allocate), the decode itself, the
consistency checks of ``mmm_map_check`` (counts, class codes, indices, ORB front end and CNN
descriptor ranges), and last the format version. Like the C reader it also reads formats 5 and
6 (the encodings without format 7's last counts: ``nbg_proto``, ``proto_qdim`` and
``nproto_qscale`` read as 0), and it expands int8 prototypes (format 7, ``proto_qdim`` > 0)
into float ``proto`` / ``bg_proto`` rows (scale times the int8 row) as the C reader does. A failure
raises :class:`MapError`, whose message names the file, the byte offset where one is known,
and the reason.
"""

import struct
import zlib

import numpy as np

from mmm_msg import map_t

MAGIC = b"MMMMAP\x00\x01"
HEADER_BYTES = 24
FORMAT_VERSION = 7
FORMAT_OLDEST_READ = 5
# map_t's LCM fingerprints in formats 5 and 6, whose encodings are format 7's without the last
# counts (nbg_proto; proto_qdim and nproto_qscale): the reader reads them with those counts 0
FORMAT5_FINGERPRINT = struct.pack(">Q", 0x697E60E9011896C9)
FORMAT6_FINGERPRINT = struct.pack(">Q", 0x00B49FD9E905C842)
DESC_BYTES = 32
CNN_LAYER_CHARS = 64  # longest cnn_layer + NUL
CNN_POOL_CONTEXT = 2
# limits of the shim (common/shim/mmm_cv_orb.h, mmm_cv_dnn.h) that mmm_map_check applies
ORBPRE_PATCHNORM = 3
ORBPRE_GRID_MIN_PX = 48
ORBPRE_GRID_MAX_PX = 4096
ORBPRE_STEP_MAX_PX = 64
CNN_POOL_MAX = 1
CNN_MAX_GRID = 4


class MapError(ValueError):
    """A map file that the C reader would refuse too."""


def class_bits(nclasses):
    """Bits per class code: ceil(log2 C), at least 1 (mmm_map_class_bits)."""
    b = 1
    while b < 32 and (1 << b) < nclasses:
        b += 1
    return b


def packed_bytes(count, bits):
    """Bytes that ``count`` codes of ``bits`` bits take when packed."""
    return (count * bits + 7) // 8


def unpack_codes(packed, count, bits):
    """Unpack ``count`` codes of ``bits`` bits each, LSB first, as a uint32 array."""
    if count == 0:
        return np.zeros(0, dtype=np.uint32)
    b = np.unpackbits(np.frombuffer(bytes(packed), dtype=np.uint8), bitorder="little")
    b = b[: count * bits].reshape(count, bits).astype(np.uint64)
    return (b << np.arange(bits, dtype=np.uint64)).sum(axis=1).astype(np.uint32)


class _Scan:
    """Walks map_t's encoding (lcmtypes/map_t.lcm, big-endian, after the fingerprint)."""

    def __init__(self, data):
        self.p, self.off, self.ok = data, 0, True

    def skip(self, n):
        if not self.ok or n > len(self.p) - self.off:
            self.ok = False
        else:
            self.off += n

    def count(self):
        if not self.ok or len(self.p) - self.off < 4:
            self.ok = False
            return 0
        (v,) = struct.unpack_from(">i", self.p, self.off)
        self.off += 4
        if v < 0:
            self.ok = False
            return 0
        return v


def _prescan(payload):
    """Returns (ok, failing payload offset, payload offsets of the main count fields)."""
    s = _Scan(payload)
    at = {}
    s.skip(8 + 8 + 4 + 4 + 4 + 8 + 8)  # fingerprint .. spacing_m
    at["nimages"] = s.off
    ni = s.count()
    s.skip(ni * (8 + 8 + 8 + 8 + 4))
    at["nclasses"] = s.off
    nc = s.count()
    s.skip(4)  # class_bits
    at["nentries"] = s.off
    ne = s.count()
    pb = s.count()
    s.skip(pb)
    s.skip(ne * 8)
    s.skip(nc * 8)
    at["ninv"] = s.off
    ninv = s.count()
    s.skip(ninv * 4)
    s.skip(nc * 4)
    at["ndesc"] = s.off
    nd = s.count()
    s.skip(nd * DESC_BYTES)
    ndi = s.count()
    s.skip(ndi * 4)
    dim = s.count()
    at["nproto"] = s.off
    npr = s.count()
    s.skip(npr * 4)
    s.skip(npr * dim * 4)
    npi = s.count()
    s.skip(npi * 4)
    s.skip(4 + 8 + 4 + 8 + 4 + 4)  # orb_pre_mode .. orb_grid_step_px
    sl = s.count()  # cnn_layer: length with the NUL, bytes, NUL
    if s.ok:
        if not (1 <= sl <= CNN_LAYER_CHARS) or sl > len(payload) - s.off:
            s.ok = False
        else:
            raw = payload[s.off : s.off + sl]
            if raw[-1] != 0 or raw.index(0) != sl - 1:
                s.ok = False
    s.skip(sl)
    s.skip(4 + 4 + 4)  # cnn_input_px, cnn_pool, cnn_grid
    nbg = s.count()  # format 5: background descriptors
    s.skip(nbg * DESC_BYTES)
    at["nbg_proto"] = s.off  # format 6: background CNN prototypes
    nbgp = s.count()
    # with dim 0 its rows hold no float: no valid map has more of them than bytes follow
    if s.ok and dim == 0 and nbgp > len(payload) - s.off:
        s.ok = False
    s.skip(nbgp * dim * 4)
    at["proto_qdim"] = s.off  # format 7: int8 prototypes
    qdim = s.count()
    s.skip((npr + nbgp) * qdim)
    nqs = s.count()
    s.skip(nqs * 4)
    return s.ok and s.off == len(payload), s.off, at


def check(m):
    """Consistency checks of mmm_map_check on a decoded map_t; returns None or the reason."""
    if min(m.nimages, m.nclasses, m.nentries, m.ninv, m.ndesc, m.nproto, m.proto_dim,
           m.packed_bytes, m.ndesc_image, m.nproto_image, m.nbg_desc, m.nbg_proto,
           m.proto_qdim, m.nproto_qscale) < 0:
        return "negative count"
    g = m.orb_gamma
    if (m.orb_pre_mode < 0 or m.orb_pre_mode > ORBPRE_PATCHNORM
            or not (0 <= m.orb_clahe_clip <= 1000) or m.orb_clahe_tiles < 0
            or m.orb_clahe_tiles > 64 or not (g == 0 or 0.05 <= g <= 20)
            or (m.orb_grid_width_px != 0
                and not ORBPRE_GRID_MIN_PX <= m.orb_grid_width_px <= ORBPRE_GRID_MAX_PX)
            or m.orb_grid_step_px < 0 or m.orb_grid_step_px > ORBPRE_STEP_MAX_PX):
        return ("ORB front end out of range (mode %d, clip %g, tiles %d, gamma %g, grid width "
                "%d, step %d)" % (m.orb_pre_mode, m.orb_clahe_clip, m.orb_clahe_tiles, g,
                                  m.orb_grid_width_px, m.orb_grid_step_px))
    if m.cnn_layer:
        if len(m.cnn_layer.encode()) >= CNN_LAYER_CHARS:
            return "CNN layer name longer than %d characters" % (CNN_LAYER_CHARS - 1)
        bad = (m.cnn_input_px < 32 or m.cnn_input_px > 1024 or m.cnn_input_px % 32
               or m.cnn_pool < 0 or (m.cnn_pool & ~CNN_POOL_CONTEXT) > CNN_POOL_MAX
               or m.cnn_grid < 1 or m.cnn_grid > CNN_MAX_GRID)
    else:
        bad = bool(m.cnn_input_px or m.cnn_pool or m.cnn_grid)
    if bad:
        return ("CNN descriptor out of range (layer '%s', input %d, pool %d, grid %d)"
                % (m.cnn_layer, m.cnn_input_px, m.cnn_pool, m.cnn_grid))
    if m.nentries > 0 and m.nclasses == 0:
        return "%d entries but no classes" % m.nentries
    if m.nclasses > 0 and m.class_bits != class_bits(m.nclasses):
        return "class_bits %d does not match %d classes" % (m.class_bits, m.nclasses)
    if m.packed_bytes != packed_bytes(m.nentries, m.class_bits if m.class_bits > 0 else 1):
        return "packed_bytes %d does not hold %d entries" % (m.packed_bytes, m.nentries)
    for i, n in enumerate(m.image_nentries):
        if n < 0:
            return "image %d: negative entry count" % i
    if sum(m.image_nentries) != m.nentries:
        return "images hold %d entries, nentries is %d" % (sum(m.image_nentries), m.nentries)
    if m.nentries:
        codes = unpack_codes(m.packed_classes, m.nentries, m.class_bits)
        bad = np.nonzero(codes >= m.nclasses)[0]
        if len(bad):
            k = int(bad[0])
            return "entry %d: class code %d >= %d classes" % (k, codes[k], m.nclasses)
    for c in range(m.nclasses):
        if m.class_nimages[c] < 0 or m.class_ndesc[c] < 0:
            return "class %d: negative count" % c
    if sum(m.class_nimages) != m.ninv:
        return "inverted file lists %d images, ninv is %d" % (sum(m.class_nimages), m.ninv)
    for k, i in enumerate(m.inv_images):
        if i < 0 or i >= m.nimages:
            return "inverted file entry %d: image %d out of range" % (k, i)
    if sum(m.class_ndesc) != m.ndesc:
        return "classes hold %d descriptors, ndesc is %d" % (sum(m.class_ndesc), m.ndesc)
    if m.ndesc_image != 0 and m.ndesc_image != m.ndesc:
        return "%d descriptor images for %d descriptors" % (m.ndesc_image, m.ndesc)
    for k, i in enumerate(m.desc_image):
        if i < 0 or i >= m.nimages:
            return "descriptor %d: image %d out of range" % (k, i)
    for k, c in enumerate(m.proto_class):
        if c < 0 or c >= m.nclasses:
            return "prototype %d: class %d out of range" % (k, c)
    if m.nproto_image != 0 and m.nproto_image != m.nproto:
        return "%d prototype images for %d prototypes" % (m.nproto_image, m.nproto)
    for k, i in enumerate(m.proto_image):
        if i < 0 or i >= m.nimages:
            return "prototype %d: image %d out of range" % (k, i)
    if m.nbg_proto > 0 and m.proto_dim == 0 and m.proto_qdim == 0:
        return "%d background prototypes of dimension 0" % m.nbg_proto
    if m.proto_qdim == 0 and m.nproto_qscale != 0:
        return "%d prototype scales without int8 prototypes" % m.nproto_qscale
    if m.proto_qdim > 0 and m.proto_dim not in (0, m.proto_qdim):
        return ("int8 prototypes of dimension %d beside float ones of %d"
                % (m.proto_qdim, m.proto_dim))
    if m.proto_qdim > 0 and m.proto_dim == 0:
        if m.nproto_qscale != m.nproto + m.nbg_proto:
            return ("%d prototype scales for %d + %d int8 prototypes"
                    % (m.nproto_qscale, m.nproto, m.nbg_proto))
        for k, v in enumerate(m.proto_qscale):
            if not (0 <= v < 1e30):
                return "prototype %d: scale %g out of range" % (k, v)
    return None


def parse_map(data):
    """Parse and validate a map file held in memory; see :func:`read_map`.

    Raises MapError("offset N: reason") without a file name."""
    data = bytes(data)
    if len(data) < HEADER_BYTES:
        raise MapError("truncated at offset %d: the header needs %d bytes"
                       % (len(data), HEADER_BYTES))
    if data[:8] != MAGIC:
        raise MapError("offset 0: not an mmm map file (bad magic)")
    (n,) = struct.unpack_from(">Q", data, 8)
    (crc,) = struct.unpack_from(">I", data, 16)
    if n > (1 << 31):
        raise MapError("offset 8: payload length %d is implausible" % n)
    got = len(data) - HEADER_BYTES
    if got < n:
        raise MapError("truncated at offset %d: header promises %d payload bytes"
                       % (len(data), n))
    if got > n:
        raise MapError("offset %d: trailing bytes after the payload" % (n + HEADER_BYTES))
    payload = data[HEADER_BYTES:]
    if zlib.crc32(payload) & 0xFFFFFFFF != crc:
        raise MapError("offset %d: checksum mismatch (corrupt file)" % HEADER_BYTES)
    fp = map_t._get_packed_fingerprint()
    want_version, n_file = FORMAT_VERSION, n
    if n >= 8 and payload[:8] in (FORMAT5_FINGERPRINT, FORMAT6_FINGERPRINT):
        # as format 7 with the missing counts 0
        want_version = 5 if payload[:8] == FORMAT5_FINGERPRINT else 6
        payload = fp + payload[8:] + b"\0" * (12 if want_version == 5 else 8)
    if n >= 8 and payload[:8] != fp:
        v = struct.unpack_from(">i", payload, 16)[0] if n >= 20 else 0
        if 1 <= v < FORMAT_VERSION:
            raise MapError("offset %d: payload is not an mmm_msg.map_t of this build "
                           "(fingerprint %s; the version field reads %d: a map of an older "
                           "format? this reader reads formats %d to %d: rebuild the map with "
                           "mmm-segment)" % (HEADER_BYTES, payload[:8].hex(), v,
                                             FORMAT_OLDEST_READ, FORMAT_VERSION))
        raise MapError("offset %d: payload is not an mmm_msg.map_t (foreign LCM type, "
                       "fingerprint %s)" % (HEADER_BYTES, payload[:8].hex()))
    ok, bad_off, at = _prescan(payload)
    if not ok:
        raise MapError("offset %d: payload is not a well-formed mmm_msg.map_t (a count "
                       "exceeds the bytes that follow, or trailing bytes)"
                       % (HEADER_BYTES + min(bad_off, n_file)))
    try:
        m = map_t.decode(payload)
    except (ValueError, struct.error) as e:
        raise MapError("offset %d: payload is not an mmm_msg.map_t (foreign type or corrupt "
                       "encoding: %s)" % (HEADER_BYTES, e)) from None
    why = check(m)
    if why is not None:
        if want_version == 5:
            at.pop("nbg_proto")
        if want_version < FORMAT_VERSION:
            at.pop("proto_qdim")
        raise MapError("inconsistent map%s: %s (count fields at offsets: %s)" % (
            " (format %d)" % want_version if want_version < FORMAT_VERSION else "", why,
            ", ".join("%s %d" % (k, HEADER_BYTES + v) for k, v in at.items())))
    if m.format_version != want_version:
        if want_version < FORMAT_VERSION:
            raise MapError("map format version %d in a format-%d encoding"
                           % (m.format_version, want_version))
        raise MapError("map format version %d, this reader reads %d"
                       % (m.format_version, FORMAT_VERSION))
    return _to_dict(m)


def _expand_int8(m):
    """Format 7's int8 prototypes as float rows (scale times the row), as the C reader."""
    dim = m.proto_qdim
    sc = np.array(m.proto_qscale, dtype=np.float32)
    q = np.array(list(m.proto_q) + list(m.bg_proto_q), dtype=np.int8).reshape(-1, dim)
    rows = sc[:, None] * q.astype(np.float32)
    return rows[: m.nproto], rows[m.nproto :]


def _to_dict(m):
    i32, i64, f64 = np.int32, np.int64, np.float64
    if m.proto_qdim > 0:
        proto, bg_proto, proto_dim = (*_expand_int8(m), m.proto_qdim)
    else:
        proto_dim = m.proto_dim
        proto = np.array(m.proto, dtype=np.float32).reshape(m.nproto, proto_dim)
        bg_proto = np.array(m.bg_proto, dtype=np.float32).reshape(m.nbg_proto, proto_dim)
    d = {
        "utime_created": m.utime_created,
        "format_version": m.format_version,
        "image_width_px": m.image_width_px,
        "image_height_px": m.image_height_px,
        "route_length_m": m.route_length_m,
        "spacing_m": m.spacing_m,
        "nimages": m.nimages,
        "image_utime": np.array(m.image_utime, dtype=i64),
        "image_s_m": np.array(m.image_s_m, dtype=f64),
        "image_x_m": np.array(m.image_x_m, dtype=f64),
        "image_y_m": np.array(m.image_y_m, dtype=f64),
        "image_nentries": np.array(m.image_nentries, dtype=i32),
        "nclasses": m.nclasses,
        "class_bits": m.class_bits,
        "nentries": m.nentries,
        "packed_classes": bytes(m.packed_classes),
        "entry_box_px": np.array(m.entry_box_px, dtype=np.int16).reshape(m.nentries, 4),
        "class_nimages": np.array(m.class_nimages, dtype=i32),
        "class_ntrajectories": np.array(m.class_ntrajectories, dtype=i32),
        "inv_images": np.array(m.inv_images, dtype=i32),
        "class_ndesc": np.array(m.class_ndesc, dtype=i32),
        "desc": np.frombuffer(b"".join(m.desc), dtype=np.uint8).reshape(m.ndesc, DESC_BYTES),
        "desc_image": np.array(m.desc_image, dtype=i32),
        "proto_dim": proto_dim,
        "proto_class": np.array(m.proto_class, dtype=i32),
        "proto": proto,
        "proto_image": np.array(m.proto_image, dtype=i32),
        "orb_pre_mode": m.orb_pre_mode,
        "orb_clahe_clip": m.orb_clahe_clip,
        "orb_clahe_tiles": m.orb_clahe_tiles,
        "orb_gamma": m.orb_gamma,
        "orb_grid_width_px": m.orb_grid_width_px,
        "orb_grid_step_px": m.orb_grid_step_px,
        "cnn_layer": m.cnn_layer,
        "cnn_input_px": m.cnn_input_px,
        "cnn_pool": m.cnn_pool,
        "cnn_grid": m.cnn_grid,
        "bg_desc": np.frombuffer(b"".join(m.bg_desc), dtype=np.uint8).reshape(m.nbg_desc,
                                                                               DESC_BYTES),
        "bg_proto": bg_proto,
        "proto_qdim": m.proto_qdim,
        "proto_qscale": np.array(m.proto_qscale, dtype=np.float32),
    }
    # derived tables, as the C reader's mmm_map_t
    d["entry_class"] = unpack_codes(m.packed_classes, m.nentries, max(m.class_bits, 1))
    d["entry_begin"] = np.concatenate(([0], np.cumsum(d["image_nentries"]))).astype(np.uint32)
    d["entry_image"] = np.repeat(np.arange(m.nimages, dtype=i32), d["image_nentries"])
    d["inv_begin"] = np.concatenate(([0], np.cumsum(d["class_nimages"]))).astype(np.uint32)
    d["desc_begin"] = np.concatenate(([0], np.cumsum(d["class_ndesc"]))).astype(np.uint32)
    return d


def read_map(path):
    """Read and fully validate a map file (mmm-segment's ``-o MAP``).

    Returns a dict: every field of ``mmm_msg.map_t`` under its own name (arrays as numpy:
    ``entry_box_px`` (nentries, 4) int16, ``desc`` (ndesc, 32) uint8, ``proto`` (nproto,
    proto_dim) float32, ...), plus the tables the C reader derives: ``entry_class`` (unpacked
    class code of each entry), ``entry_image`` (map image of each entry), ``entry_begin``
    (nimages + 1 offsets), ``inv_begin`` and ``desc_begin`` (nclasses + 1 offsets).
    Raises MapError naming the file, the offset and the reason; OSError when unreadable."""
    with open(path, "rb") as f:
        data = f.read((1 << 31) + HEADER_BYTES + 1)
    try:
        return parse_map(data)
    except MapError as e:
        raise MapError("%s: %s" % (path, e)) from None
