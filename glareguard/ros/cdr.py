"""Plain CDR (XCDR1) as ROS 2 middlewares put it on the wire.

A ROS 2 payload starts with the 4-byte encapsulation header ``00 01 00 00`` (CDR little-endian,
options 0). Primitives are aligned to their own size (8 for 64-bit types) counted from the end of
that header; strings are a uint32 length that counts the terminating NUL, the bytes and the NUL;
sequences are a uint32 element count followed by the elements.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.errors import SchemaError

ENCAPSULATION_CDR_BE = b"\x00\x00\x00\x00"
ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
_HEADER_LEN = 4


class CdrWriter:
    """Append-only little-endian CDR writer; ``bytes()`` gives the payload with its header."""

    def __init__(self) -> None:
        self._buf = bytearray(ENCAPSULATION_CDR_LE)

    def _align(self, size: int) -> None:
        pad = (-(len(self._buf) - _HEADER_LEN)) % size
        if pad:
            self._buf.extend(b"\x00" * pad)

    def _put(self, fmt: str, size: int, value: float | int | bool) -> None:
        self._align(size)
        try:
            self._buf.extend(struct.pack("<" + fmt, value))
        except struct.error as exc:
            raise SchemaError(f"value {value!r} does not fit CDR type {fmt!r}: {exc}") from exc

    def int8(self, value: int) -> None:
        self._put("b", 1, value)

    def uint8(self, value: int) -> None:
        self._put("B", 1, value)

    def boolean(self, value: bool) -> None:
        self._put("?", 1, value)

    def int32(self, value: int) -> None:
        self._put("i", 4, value)

    def uint32(self, value: int) -> None:
        self._put("I", 4, value)

    def int64(self, value: int) -> None:
        self._put("q", 8, value)

    def float32(self, value: float) -> None:
        self._put("f", 4, value)

    def float64(self, value: float) -> None:
        self._put("d", 8, value)

    def string(self, value: str) -> None:
        raw = value.encode("utf-8")
        if b"\x00" in raw:
            raise SchemaError("a CDR string cannot hold a NUL character")
        self.uint32(len(raw) + 1)
        self._buf.extend(raw)
        self._buf.append(0)

    def int8_sequence(self, values: npt.NDArray[np.int8]) -> None:
        """A ``sequence<int8>``: uint32 count, then the bytes (alignment 1, so no padding)."""
        flat = np.ascontiguousarray(values, dtype=np.int8).reshape(-1)
        self.uint32(int(flat.size))
        self._buf.extend(flat.tobytes())

    def uint8_sequence(self, values: bytes) -> None:
        self.uint32(len(values))
        self._buf.extend(values)

    def __bytes__(self) -> bytes:
        return bytes(self._buf)


class CdrReader:
    """CDR reader for either endianness (taken from the encapsulation header)."""

    def __init__(self, data: bytes | bytearray | memoryview) -> None:
        self._data = bytes(data)
        if len(self._data) < _HEADER_LEN:
            raise SchemaError(f"CDR payload of {len(self._data)} bytes has no encapsulation header")
        kind = self._data[:2]
        if kind == ENCAPSULATION_CDR_LE[:2]:
            self._endian = "<"
        elif kind == ENCAPSULATION_CDR_BE[:2]:
            self._endian = ">"
        else:
            raise SchemaError(
                f"unsupported CDR encapsulation {kind.hex()} (expected plain CDR 0000 or 0001; XCDR2 is not read)"
            )
        self._pos = _HEADER_LEN

    @property
    def remaining(self) -> int:
        return len(self._data) - self._pos

    def _align(self, size: int) -> None:
        self._pos += (-(self._pos - _HEADER_LEN)) % size

    def _get(self, fmt: str, size: int) -> Any:
        self._align(size)
        end = self._pos + size
        if end > len(self._data):
            raise SchemaError(f"CDR payload truncated: need {end} bytes, have {len(self._data)}")
        (value,) = struct.unpack_from(self._endian + fmt, self._data, self._pos)
        self._pos = end
        return value

    def int8(self) -> int:
        return int(self._get("b", 1))

    def uint8(self) -> int:
        return int(self._get("B", 1))

    def boolean(self) -> bool:
        return bool(self._get("?", 1))

    def int32(self) -> int:
        return int(self._get("i", 4))

    def uint32(self) -> int:
        return int(self._get("I", 4))

    def int64(self) -> int:
        return int(self._get("q", 8))

    def float32(self) -> float:
        return float(self._get("f", 4))

    def float64(self) -> float:
        return float(self._get("d", 8))

    def _take(self, count: int) -> bytes:
        end = self._pos + count
        if count < 0 or end > len(self._data):
            raise SchemaError(f"CDR payload truncated: need {end} bytes, have {len(self._data)}")
        out = self._data[self._pos : end]
        self._pos = end
        return out

    def string(self) -> str:
        length = self.uint32()
        if length == 0:
            return ""  # some writers send 0 for the empty string
        raw = self._take(length)
        if raw[-1] != 0:
            raise SchemaError("CDR string is not NUL-terminated")
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SchemaError(f"CDR string is not UTF-8: {exc}") from exc

    def int8_sequence(self) -> npt.NDArray[np.int8]:
        count = self.uint32()
        return np.frombuffer(self._take(count), dtype=np.int8).copy()

    def uint8_sequence(self) -> bytes:
        return self._take(self.uint32())
