"""Editing ULog files for tests (imported by the test modules): records, and where
actuator_outputs' float[16] output array sits in a sample."""

import struct

SIZES = {"uint64_t": 8, "uint32_t": 4, "float": 4, "uint8_t": 1}


def records(data: bytes) -> list[tuple[str, bytes]]:
    """A ULog's records after its 16-byte header: (type, payload). A record is uint16 size,
    uint8 type, payload."""
    out, pos = [], 16
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from("<HB", data, pos)
        out.append((chr(kind), data[pos + 3:pos + 3 + size]))
        pos += 3 + size
    return out


def record(kind: str, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), ord(kind)) + body


def outputs_offset(recs: list[tuple[str, bytes]]) -> int:
    """Byte offset of actuator_outputs' `output` field in a sample's struct, from its 'F'
    (format) record."""
    for kind, body in recs:
        if kind == "F" and body.startswith(b"actuator_outputs:"):
            off = 0
            for item in body.split(b":", 1)[1].decode().rstrip(";").split(";"):
                typ, name = item.split(" ")
                if name == "output":
                    return off
                off += SIZES[typ.split("[")[0]]
    raise AssertionError("no actuator_outputs format with an output field")
