"""N-d arrays on the wire: raw little-endian C-order bytes plus a dtype name and a shape.

An array field holds a numpy array in Python and travels as the map ``{dtype, shape, data}`` so that
any msgpack implementation (Node.js, C++, Rust) can rebuild it without numpy: ``data`` is a msgpack
``bin`` of ``prod(shape) * itemsize`` bytes.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
import numpy.typing as npt
from pydantic import PlainSerializer, PlainValidator, WithJsonSchema

# Language-neutral dtype names -> little-endian numpy dtypes. Only what the messages need.
DTYPES: dict[str, np.dtype[Any]] = {
    "uint8": np.dtype("<u1"),
    "int8": np.dtype("<i1"),
    "uint16": np.dtype("<u2"),
    "float32": np.dtype("<f4"),
    "float64": np.dtype("<f8"),
}
_NAME_OF = {dt.str: name for name, dt in DTYPES.items()}
MAX_NDIM = 3

ARRAY_JSON_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "Array",
    "description": "N-d array: raw little-endian C-order bytes (msgpack bin) with dtype name and shape.",
    "properties": {
        "dtype": {"type": "string", "enum": list(DTYPES)},
        "shape": {
            "type": "array",
            "items": {"type": "integer", "minimum": 0},
            "minItems": 1,
            "maxItems": MAX_NDIM,
        },
        "data": {
            "type": "string",
            "contentMediaType": "application/octet-stream",
            "description": "msgpack bin",
        },
    },
    "required": ["dtype", "shape", "data"],
    "additionalProperties": False,
}


def dtype_name(arr: npt.NDArray[Any]) -> str:
    """The wire name of ``arr``'s dtype; ``ValueError`` if the dtype is not one the wire carries."""
    name = _NAME_OF.get(arr.dtype.newbyteorder("<").str) if arr.dtype.byteorder in "<=|>" else None
    if name is None:
        raise ValueError(f"dtype {arr.dtype} is not carried on the wire (allowed: {', '.join(DTYPES)})")
    return name


def array_from_wire(value: Any) -> npt.NDArray[Any]:
    """Validate a numpy array or rebuild one from its ``{dtype, shape, data}`` wire map."""
    if isinstance(value, np.ndarray):
        dtype_name(value)
        if value.ndim < 1 or value.ndim > MAX_NDIM:
            raise ValueError(f"array must have 1..{MAX_NDIM} dimensions, got {value.ndim}")
        return value
    if not isinstance(value, dict) or set(value) != {"dtype", "shape", "data"}:
        raise ValueError("array must be a map with exactly the keys dtype, shape, data")
    name, shape, data = value["dtype"], value["shape"], value["data"]
    if not isinstance(name, str) or name not in DTYPES:
        raise ValueError(f"array dtype {name!r} is not one of {', '.join(DTYPES)}")
    if (
        not isinstance(shape, list | tuple)
        or not 1 <= len(shape) <= MAX_NDIM
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
    ):
        raise ValueError(f"array shape must be a list of 1..{MAX_NDIM} non-negative ints, got {shape!r}")
    if not isinstance(data, bytes | bytearray | memoryview):
        raise ValueError("array data must be bytes (msgpack bin)")
    dtype = DTYPES[name]
    expected = math.prod(shape) * dtype.itemsize
    if len(data) != expected:
        raise ValueError(f"array data has {len(data)} bytes, shape {list(shape)} of {name} needs {expected}")
    # Read-only view on the received buffer: no copy on the hot path; consumers must not write to it.
    return np.frombuffer(data, dtype=dtype).reshape(tuple(shape))


def array_to_wire(arr: npt.NDArray[Any]) -> dict[str, Any]:
    """The ``{dtype, shape, data}`` wire map of ``arr`` (little-endian, C order)."""
    name = dtype_name(arr)
    data = np.ascontiguousarray(arr, dtype=DTYPES[name]).tobytes()
    return {"dtype": name, "shape": list(arr.shape), "data": data}


WireArray = Annotated[
    npt.NDArray[Any],
    PlainValidator(array_from_wire),
    PlainSerializer(array_to_wire, return_type=dict),
    WithJsonSchema(ARRAY_JSON_SCHEMA),
]
