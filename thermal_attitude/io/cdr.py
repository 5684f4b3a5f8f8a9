"""CDR (XCDR1, little endian) serialization of rclpy messages, with zeroed padding.

:func:`serialize` gives the bytes ``rclpy.serialization.serialize_message``
gives, with two differences that carry no data:

* alignment padding is zero.  rclpy leaves it uninitialised: the pad bytes
  after a header's ``frame_id`` hold whatever the heap held before, and differ
  from process to process (measured for 9 of the plant's 10 telemetry types).
  Zero padding is what makes a recording of the same inputs the same bytes;
* the payload ends after its last member.  Fast DDS reports a longer length
  for some types (rounded up to 4 bytes, or its size estimate); every CDR
  reader stops after the last member anyway.

:func:`encode_rows` serializes many messages that differ only in primitive
fields at once (numpy), for batch recordings.
"""

from __future__ import annotations

import struct
from functools import cache

import numpy as np
from rosidl_parser import definition as D

from .ros_types import fields, nested_class, ros_type_name

_BASIC = {  # rosidl typename -> (struct code, size)
    "boolean": ("?", 1), "octet": ("c", 1), "char": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4), "float": ("f", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "double": ("d", 8),
}


class UnsupportedFieldType(TypeError):
    """A field type the generated encoder does not handle (wstring, wchar, long double: none installed here)."""


def _basic(t) -> tuple[str, int]:
    if isinstance(t, D.BasicType) and t.typename in _BASIC:
        return _BASIC[t.typename]
    raise UnsupportedFieldType(f"CDR encoder: unsupported field type {type(t).__name__} {getattr(t, 'typename', '')}")


class _Codegen:
    """Generates the source of a function appending one message's CDR to ``buf``.

    Consecutive fixed-size primitives are packed by one ``struct.Struct``; its padding depends only on
    the offset modulo 8, so each run gets eight precompiled structs.
    """

    def __init__(self):
        self.lines: list[str] = []
        self.consts: dict[str, object] = {}
        self.run: list[tuple[int, str, int, str]] = []  # (alignment, struct code, count, expression)
        self.nvar = 0

    def var(self, stem: str) -> str:
        self.nvar += 1
        return f"_{stem}{self.nvar}"

    def const(self, value) -> str:
        name = f"_K{len(self.consts)}"
        self.consts[name] = value
        return name

    def emit(self, indent: int, line: str) -> None:
        self.lines.append("    " * indent + line)

    def flush(self, indent: int) -> None:
        """Emit the pending run of fixed-size primitives as one pack call."""
        if not self.run:
            return
        structs = []
        for residue in range(8):
            fmt, off = "<", residue
            for align, code, count, _ in self.run:
                pad = -off % align
                fmt += "x" * pad + (f"{count}{code}" if count != 1 else code)
                off += pad + align * count
            structs.append(struct.Struct(fmt))
        args = ", ".join(f"*{e}" if n != 1 else e for _, _, n, e in self.run)
        self.emit(indent, f"buf += {self.const(tuple(structs))}[(len(buf) - 4) & 7].pack({args})")
        self.run = []

    def align(self, indent: int, size: int) -> None:
        self.emit(indent, f"buf += _ZEROS[-(len(buf) - 4) % {size}]")

    def message(self, cls, expr: str, indent: int) -> None:
        members = fields(cls)
        if not members:
            self.run.append((1, "B", 1, "0"))  # rosidl gives an empty structure one uint8 member
        for name, t in members:
            self.member(t, f"{expr}.{name}", indent)

    def member(self, t, expr: str, indent: int) -> None:
        if isinstance(t, D.BasicType):
            code, size = _basic(t)
            self.run.append((size, code, 1, expr))
        elif isinstance(t, D.AbstractString):
            self.flush(indent)
            s = self.var("s")
            self.emit(indent, f"{s} = {expr}.encode()")
            self.align(indent, 4)
            self.emit(indent, f"buf += _U32(len({s}) + 1)")
            self.emit(indent, f"buf += {s}")
            self.emit(indent, "buf += b'\\x00'")
        elif isinstance(t, D.NamespacedType):
            self.flush(indent)
            v = self.var("m")
            self.emit(indent, f"{v} = {expr}")
            self.message(nested_class(t), v, indent)
        elif isinstance(t, D.Array) and isinstance(t.value_type, D.BasicType):
            code, size = _basic(t.value_type)
            self.run.append((size, code, t.size, expr))
        elif isinstance(t, D.Array):
            self.loop(t.value_type, expr, indent)
        elif isinstance(t, D.AbstractSequence):
            self.sequence(t, expr, indent)
        else:
            raise UnsupportedFieldType(f"CDR encoder: unsupported field type {type(t).__name__}")

    def loop(self, value_type, expr: str, indent: int) -> None:
        self.flush(indent)
        x = self.var("x")
        self.emit(indent, f"for {x} in {expr}:")
        self.member(value_type, x, indent + 1)
        self.flush(indent + 1)
        self.emit(indent + 1, "pass")

    def sequence(self, t, expr: str, indent: int) -> None:
        self.flush(indent)
        v = self.var("v")
        self.emit(indent, f"{v} = {expr}")
        self.align(indent, 4)
        self.emit(indent, f"buf += _U32(len({v}))")
        if not isinstance(t.value_type, D.BasicType):
            self.loop(t.value_type, v, indent)
            return
        code, size = _basic(t.value_type)
        self.emit(indent, f"if {v}:")
        self.emit(indent + 1, f"buf += _ZEROS[-(len(buf) - 4) % {size}]")
        self.emit(indent + 1, f"buf += _pack('<%d{code}' % len({v}), *{v})")


@cache
def encoder(cls):
    """A compiled function ``msg -> bytes``: the CDR serialization of an rclpy message of class ``cls``."""
    ros_type_name(cls)  # TypeError if cls is not a message class
    g = _Codegen()
    g.message(cls, "m", 1)
    g.flush(1)
    head = "def encode(m):\n    buf = bytearray(b'\\x00\\x01\\x00\\x00')\n"  # encapsulation: CDR little endian
    src = head + "\n".join(g.lines) + "\n    return bytes(buf)\n"
    ns = dict(g.consts, _ZEROS=tuple(bytes(i) for i in range(8)), _U32=struct.Struct("<I").pack, _pack=struct.pack)
    exec(compile(src, f"<CDR encoder of {ros_type_name(cls)}>", "exec"), ns)  # noqa: S102 - generated above
    fn = ns["encode"]
    fn.source = src
    return fn


def serialize(msg) -> bytes:
    """CDR bytes of an rclpy message (see the module docstring); TypeError for a non-message or unsupported field."""
    return encoder(type(msg))(msg)


# --------------------------------------------------------------------------------------------------
# Many messages at once: a template with per-row primitive fields
# --------------------------------------------------------------------------------------------------

_NUMPY_OF = {"double": "<f8", "float": "<f4", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
             "int16": "<i2", "uint16": "<u2", "int8": "i1", "uint8": "u1", "boolean": "u1"}


def _leaf(msg, path: str):
    """(parent object, field name, rosidl type) of a dotted primitive field path."""
    *parents, name = path.split(".")
    obj = msg
    for p in parents:
        obj = getattr(obj, p)
    t = dict(fields(type(obj))).get(name)
    if not isinstance(t, D.BasicType) or t.typename not in _NUMPY_OF:
        raise ValueError(f"{ros_type_name(msg)}: {path} is not a numeric primitive field")
    return obj, name, t


def leaf_offset(msg, path: str) -> tuple[int, np.dtype]:
    """Byte offset and numpy dtype of primitive field ``path`` in ``serialize(msg)``.

    Found by encoding the message with two probe values whose bytes all differ, so the CDR layout
    knowledge stays in one place (the encoder).  The layout must not depend on the field's value,
    which holds for every fixed-size primitive.
    """
    obj, name, t = _leaf(msg, path)
    dtype = np.dtype(_NUMPY_OF[t.typename])
    saved = getattr(obj, name)
    probes = [np.frombuffer(bytes([b]) * dtype.itemsize, dtype=dtype)[0].item() for b in (0x11, 0x22)]
    if t.typename == "boolean":
        probes = [False, True]
    enc = encoder(type(msg))
    try:
        encoded = []
        for value in probes:
            setattr(obj, name, value)
            encoded.append(np.frombuffer(enc(msg), dtype=np.uint8))
    finally:
        setattr(obj, name, saved)
    if len(encoded[0]) != len(encoded[1]):
        raise ValueError(f"{ros_type_name(msg)}: the layout depends on {path}")
    diff = np.flatnonzero(encoded[0] != encoded[1])
    if t.typename == "boolean":
        return int(diff[0]), dtype
    if len(diff) != dtype.itemsize or diff[-1] - diff[0] != dtype.itemsize - 1:
        raise ValueError(f"{ros_type_name(msg)}: could not locate {path} in its CDR")
    return int(diff[0]), dtype


def encode_rows(template, columns: dict[str, np.ndarray]) -> np.ndarray:
    """(n, L) uint8: ``serialize(template)`` repeated, with each primitive field ``path`` set per row.

    ``columns`` maps dotted field paths to length-n arrays.  Values are cast to the field's type the way
    rclpy stores them (float64 fields keep every bit).
    """
    base = np.frombuffer(serialize(template), dtype=np.uint8)
    n = len(next(iter(columns.values()))) if columns else 1
    rows = np.tile(base, (n, 1))
    for path, values in columns.items():
        offset, dtype = leaf_offset(template, path)
        values = np.asarray(values)
        if values.shape != (n,):
            raise ValueError(f"column {path} has shape {values.shape}, expected ({n},)")
        rows[:, offset:offset + dtype.itemsize] = values.astype(dtype).view(np.uint8).reshape(n, dtype.itemsize)
    return rows
