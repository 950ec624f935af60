"""The Python map reader against the C reader (tests/mmm_mapdump.c), and corrupt maps."""

import json
import struct
import subprocess
import zlib

import numpy as np
import pytest

import mmm
from mmm import mapfile
from mmm_msg import loc_t, map_t
from conftest import program


def c_dump(path):
    return subprocess.run([program("mmm-mapdump"), str(path)], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)


def test_map_matches_c_reader(world):
    r = c_dump(world.map)
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)
    p = mmm.read_map(world.map)
    assert c["nclasses"] >= 2 and c["nentries"] > 0 and len(c["desc"]) > 0, \
        "the fixture map should have classes, entries and descriptors"
    assert len(c["bg_desc"]) > 0, "the fixture map should have background descriptors"
    assert c["nclasses"] == world.segment["C"] and c["nentries"] == world.segment["entries"]
    hexes = {"packed_classes": p["packed_classes"].hex(),
             "desc": [bytes(row).hex() for row in p["desc"]],
             "bg_desc": [bytes(row).hex() for row in p["bg_desc"]]}
    for k, v in c.items():
        assert k in p, "Python reader lacks %s" % k
        if k in hexes:
            assert hexes[k] == v, k
        elif isinstance(v, list):
            a = np.asarray(p[k])
            want = np.asarray(v, dtype=a.dtype if a.size else None)
            assert a.shape == want.shape or (a.size == 0 and want.size == 0), k
            assert np.array_equal(a.reshape(want.shape), want), k
        else:
            assert p[k] == v, k
    missing = set(p) - set(c) - {"entry_image"}
    assert not missing, "fields the C dump lacks: %s" % missing
    # entry_image agrees with entry_begin
    for i in range(p["nimages"]):
        b, e = p["entry_begin"][i], p["entry_begin"][i + 1]
        assert np.all(p["entry_image"][b:e] == i)


def _reframe(payload):
    """A well-framed file around payload (valid magic, length, checksum)."""
    return (mapfile.MAGIC + struct.pack(">Q", len(payload))
            + struct.pack(">I", zlib.crc32(payload) & 0xFFFFFFFF) + b"\0" * 4 + payload)


def _corrupt(good, kind):
    h = mapfile.HEADER_BYTES
    payload = good[h:]
    if kind == "magic":
        return b"MMMMAQ" + good[6:]
    if kind == "truncated":
        return good[:-5]
    if kind == "trailing":
        return good + b"\0"
    if kind == "header":
        return good[:10]
    if kind == "checksum":
        b = bytearray(good)
        b[h + 50] ^= 0x40
        return bytes(b)
    if kind == "foreign":  # another LCM type's fingerprint, re-checksummed
        return _reframe(loc_t._get_packed_fingerprint() + payload[8:])
    if kind == "version":  # format_version (payload offset 16) = 3, re-checksummed
        return _reframe(payload[:16] + struct.pack(">i", 3) + payload[20:])
    if kind == "count":  # nimages = 2^31 - 1, re-checksummed: must not loop or allocate
        return _reframe(payload[:44] + struct.pack(">i", 0x7FFFFFFF) + payload[48:])
    if kind == "class_bits":  # class_bits + 1, re-checksummed: inconsistent map
        (nimages,) = struct.unpack_from(">i", payload, 44)
        off = 48 + nimages * 36 + 4
        (bits,) = struct.unpack_from(">i", payload, off)
        return _reframe(payload[:off] + struct.pack(">i", bits + 1) + payload[off + 4:])
    if kind == "bg_rows":  # nbg_proto = 2^30 with proto_dim 0 (rows of no float: no byte bounds
        # the count; a fuzzer's find that made the decoders allocate a pointer a row), the 4
        # bytes before the last 8 (proto_qdim, nproto_qscale), re-checksummed
        at = len(payload) - 8 - 4
        assert struct.unpack_from(">i", payload, at)[0] == 0
        return _reframe(payload[:at] + struct.pack(">i", 1 << 30) + payload[at + 4:])
    raise ValueError(kind)


KINDS = ["magic", "truncated", "trailing", "header", "checksum", "foreign", "version", "count",
         "class_bits", "bg_rows"]
EXPECT = {"magic": "offset 0: not an mmm map file", "truncated": "truncated at offset",
          "trailing": "trailing bytes", "header": "the header needs 24 bytes",
          "checksum": "offset 24: checksum mismatch", "foreign": "foreign LCM type",
          "version": "map format version 3", "count": "not a well-formed mmm_msg.map_t",
          "class_bits": "class_bits", "bg_rows": "a count exceeds the bytes that follow"}


@pytest.mark.parametrize("kind", KINDS)
def test_corrupt_map_rejected_like_c(world, tmp_path, kind):
    good = world.map.read_bytes()
    mmm.read_map(world.map)  # the untouched map reads
    bad = tmp_path / ("bad_%s.mmmmap" % kind)
    bad.write_bytes(_corrupt(good, kind))
    with pytest.raises(mmm.MapError) as e:
        mmm.read_map(bad)
    msg = str(e.value)
    assert msg.startswith(str(bad) + ": "), msg
    assert EXPECT[kind] in msg, msg
    r = c_dump(bad)  # the C reader refuses the same file, naming the same offset
    assert r.returncode == 1, "C reader accepted the %s-corrupted map" % kind
    py_reason = msg[len(str(bad)) + 2:]
    if py_reason.startswith("offset "):
        assert py_reason.split(":")[0] in r.stderr, (py_reason, r.stderr)
    assert EXPECT[kind] in r.stderr, r.stderr


def _with_bg_proto(good, rows):
    """The map file good with proto_dim = len(rows[0]) and bg_proto = rows (format 6)."""
    m = map_t.decode(good[mapfile.HEADER_BYTES:])
    assert m.nproto == 0, "the fixture map has no class prototypes (no mmm-cnnproto)"
    m.proto_dim, m.nbg_proto, m.bg_proto = len(rows[0]), len(rows), [list(r) for r in rows]
    m.bg_proto_q = [[] for _ in rows]  # no int8 rows (proto_qdim 0)
    return _reframe(m.encode())


def test_bg_proto_matches_c_reader(world, tmp_path):
    rows = [[0.5, -0.25, 0.125], [1.0, 0.0, -1.0]]
    path = tmp_path / "bgp.mmmmap"
    path.write_bytes(_with_bg_proto(world.map.read_bytes(), rows))
    p = mmm.read_map(path)
    assert p["format_version"] == mapfile.FORMAT_VERSION == 7
    assert p["bg_proto"].shape == (2, 3) and p["bg_proto"].dtype == np.float32
    assert np.array_equal(p["bg_proto"], np.array(rows, dtype=np.float32))
    r = c_dump(path)
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)
    assert np.array_equal(np.array(c["bg_proto"], dtype=np.float32), p["bg_proto"])
    # nbg_proto (the 4 bytes before the 2 x 3 floats at the end) promising 3: both refuse at
    # the same offset
    good = path.read_bytes()
    payload = good[mapfile.HEADER_BYTES:]
    at = len(payload) - 8 - 24 - 4  # (then proto_qdim = nproto_qscale = 0)
    assert struct.unpack_from(">i", payload, at)[0] == 2
    bad = tmp_path / "bgp_bad.mmmmap"
    bad.write_bytes(_reframe(payload[:at] + struct.pack(">i", 3) + payload[at + 4:]))
    with pytest.raises(mmm.MapError) as e:
        mmm.read_map(bad)
    assert "not a well-formed mmm_msg.map_t" in str(e.value)
    r = c_dump(bad)
    assert r.returncode == 1 and "not a well-formed mmm_msg.map_t" in r.stderr
    assert str(e.value).split(": ")[1] in r.stderr, (str(e.value), r.stderr)


def _as_older_format(payload, strip, fingerprint, version):
    """A format-7 payload as an older format's: its last ``strip`` bytes (the counts that
    format lacks, all zero) dropped, the fingerprint and version field replaced."""
    assert payload[-strip:] == b"\0" * strip
    return fingerprint + payload[8:16] + struct.pack(">i", version) + payload[20:-strip]


def test_format5_map_reads_like_c(world, tmp_path):
    """A format-5 file (format 7 without the last three counts) reads in both readers as
    nbg_proto 0."""
    good = world.map.read_bytes()
    payload = good[mapfile.HEADER_BYTES:]
    old = _as_older_format(payload, 12, mapfile.FORMAT5_FINGERPRINT, 5)
    path = tmp_path / "v5.mmmmap"
    path.write_bytes(_reframe(old))
    p = mmm.read_map(path)
    q = mmm.read_map(world.map)
    assert p["format_version"] == 5 and p["bg_proto"].shape == (0, q["proto_dim"])
    assert p["nclasses"] == q["nclasses"] and np.array_equal(p["bg_desc"], q["bg_desc"])
    r = c_dump(path)
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)
    assert c["format_version"] == 5 and c["bg_proto"] == []
    assert c["nclasses"] == q["nclasses"] and len(c["bg_desc"]) == len(q["bg_desc"])
    # a format-5 fingerprint with the version field of format 6 is refused by both
    bad = tmp_path / "v5_bad.mmmmap"
    bad.write_bytes(_reframe(old[:16] + struct.pack(">i", 6) + old[20:]))
    with pytest.raises(mmm.MapError) as e:
        mmm.read_map(bad)
    assert "format version 6 in a format-5 encoding" in str(e.value)
    r = c_dump(bad)
    assert r.returncode == 1 and "format version 6 in a format-5 encoding" in r.stderr


def test_format6_map_reads_like_c(world, tmp_path):
    """A format-6 file (format 7 without proto_qdim and nproto_qscale) reads in both readers,
    its float background prototypes as they were."""
    rows = [[0.5, -0.25, 0.125], [1.0, 0.0, -1.0]]
    payload = _with_bg_proto(world.map.read_bytes(), rows)[mapfile.HEADER_BYTES:]
    old = _as_older_format(payload, 8, mapfile.FORMAT6_FINGERPRINT, 6)
    path = tmp_path / "v6.mmmmap"
    path.write_bytes(_reframe(old))
    p = mmm.read_map(path)
    assert p["format_version"] == 6 and p["proto_qdim"] == 0
    assert np.array_equal(p["bg_proto"], np.array(rows, dtype=np.float32))
    r = c_dump(path)
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)
    assert c["format_version"] == 6 and c["proto_qdim"] == 0
    assert np.array_equal(np.array(c["bg_proto"], dtype=np.float32), p["bg_proto"])
    bad = tmp_path / "v6_bad.mmmmap"
    bad.write_bytes(_reframe(old[:16] + struct.pack(">i", 7) + old[20:]))
    with pytest.raises(mmm.MapError) as e:
        mmm.read_map(bad)
    assert "format version 7 in a format-6 encoding" in str(e.value)
    r = c_dump(bad)
    assert r.returncode == 1 and "format version 7 in a format-6 encoding" in r.stderr


def test_int8_prototypes_match_c_reader(world, tmp_path):
    """Format 7's int8 prototypes (proto_dim 0, a scale a row) expand alike in both readers:
    scale times the row, class rows then background rows; a scale count that does not match
    is refused by both."""
    m = map_t.decode(world.map.read_bytes()[mapfile.HEADER_BYTES:])
    assert m.nproto == 0 and m.nclasses >= 1
    dim = 5
    m.proto_dim, m.proto_qdim = 0, dim
    m.nproto, m.proto_class, m.proto = 2, [0, m.nclasses - 1], [[], []]
    m.nbg_proto, m.bg_proto = 1, [[]]
    m.proto_q = [[127, -3, 0, 5, -127], [0, 0, 0, 0, 0]]
    m.bg_proto_q = [[1, 2, 3, 4, -5]]
    m.nproto_qscale, m.proto_qscale = 3, [0.004, 0.0, 0.25]
    path = tmp_path / "q8.mmmmap"
    path.write_bytes(_reframe(m.encode()))
    p = mmm.read_map(path)
    assert p["format_version"] == 7 and p["proto_dim"] == dim and p["proto_qdim"] == dim
    want = np.array(m.proto_q, dtype=np.float32) * np.array([[0.004], [0.0]], dtype=np.float32)
    assert p["proto"].dtype == np.float32 and np.array_equal(p["proto"], want)
    assert np.array_equal(p["bg_proto"], np.array([[0.25, 0.5, 0.75, 1.0, -1.25]], np.float32))
    r = c_dump(path)
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)
    assert c["proto_dim"] == dim and c["proto_qdim"] == dim
    assert np.array_equal(np.array(c["proto"], dtype=np.float32), p["proto"])
    assert np.array_equal(np.array(c["bg_proto"], dtype=np.float32), p["bg_proto"])
    assert np.array_equal(np.array(c["proto_qscale"], dtype=np.float32), p["proto_qscale"])
    m.nproto_qscale, m.proto_qscale = 2, [0.004, 0.0]
    bad = tmp_path / "q8_bad.mmmmap"
    bad.write_bytes(_reframe(m.encode()))
    with pytest.raises(mmm.MapError) as e:
        mmm.read_map(bad)
    assert "2 prototype scales for 2 + 1 int8 prototypes" in str(e.value)
    r = c_dump(bad)
    assert r.returncode == 1 and "2 prototype scales for 2 + 1 int8 prototypes" in r.stderr


def test_pack_unpack_roundtrip():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 17, 300):
        bits = mapfile.class_bits(n)
        codes = rng.integers(0, n, size=97)
        packed = bytearray(mapfile.packed_bytes(len(codes), bits))
        for k, c in enumerate(codes):  # pack as mmm_map_pack does, bit by bit
            for j in range(bits):
                if (int(c) >> j) & 1:
                    b = k * bits + j
                    packed[b >> 3] |= 1 << (b & 7)
        assert np.array_equal(mapfile.unpack_codes(bytes(packed), len(codes), bits), codes)
