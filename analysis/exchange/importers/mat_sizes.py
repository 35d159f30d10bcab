"""What a MATLAB file declares it holds, read from its tags before scipy.io.loadmat reads it.

``loadmat`` decompresses a variable whole and allocates the array its header declares: a 2 MB
file of 2^28 compressed zeros takes 6.5 GB and half a minute (``scipy.io.whosmat`` decompresses
each variable whole, too). :func:`declared_sizes` walks the file's top-level elements (MAT v5
and v7: a tag of type and byte count each), reads each variable's array header (class and
dimensions), decompresses a compressed one in bounded pieces only to count its bytes, and stops
as soon as either passes the budget. No array is ever allocated.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

#: MAT v5 data types (the MAT-File Format, table 1-1) and array classes (table 1-3).
MI_INT8, MI_INT32, MI_UINT32, MI_MATRIX, MI_COMPRESSED = 1, 5, 6, 14, 15
NUMERIC_CLASSES = frozenset({4, *range(6, 16)})  # char, double, single, int8 ... uint64
COMPLEX_FLAG = 0x0800
#: Decompressed bytes read at a time while counting [bytes].
PIECE = 1 << 20
#: Bytes of a variable's start that hold its array header (flags, dimensions, name) [bytes].
HEADER_BYTES = 4096


class TooLarge(Exception):
    """A variable passes the budget: ``args = (its name, bytes, "declared" or "decompressed")``."""


def declared_sizes(path: Path, budget: int) -> tuple[int, int]:
    """Elements of the numeric arrays a MAT v5 file declares, and its variables' decompressed bytes.

    Parameters
    ----------
    path : pathlib.Path
        A MAT v5 / v7 file (v4 and v7.3 are the caller's: :func:`scipy.io.matlab.matfile_version`).
    budget : int
        The reading budget [bytes]: the walk stops at the first variable that takes it past
        (numeric elements x 8, float64 once read) or whose decompressed bytes do.

    Returns
    -------
    (int, int)
        Numeric elements declared by the top-level variables [-], bytes of the variables once
        decompressed [bytes].

    Raises
    ------
    TooLarge
        Past ``budget``.
    ValueError
        Tags that do not parse (loadmat would refuse the file too).
    """
    elements = unpacked = 0
    with open(path, "rb") as fh:
        head = fh.read(128)
        if len(head) < 128:
            raise ValueError("shorter than a MAT file's header")
        order = "<" if head[126:128] == b"IM" else ">"
        for kind, size, body in _elements(fh, order):
            if kind == MI_COMPRESSED:
                count, nbytes, name = _compressed(body, size, order, budget - unpacked, budget - elements * 8)
            elif kind == MI_MATRIX:
                count, name = _array_header(fh.read(min(size, HEADER_BYTES)), order)
                nbytes = size
            else:
                continue
            elements += count
            unpacked += nbytes
            if elements * 8 > budget:
                raise TooLarge(name, elements * 8, "declared")
            if unpacked > budget:
                raise TooLarge(name, unpacked, "decompressed")
    return elements, unpacked


def _elements(fh: BinaryIO, order: str) -> Iterator[tuple[int, int, BinaryIO]]:
    """(data type, byte count, the file at the element's data) of each top-level element."""
    while True:
        tag = fh.read(8)
        if len(tag) < 8:
            return
        kind, size = struct.unpack(order + "II", tag)
        start = fh.tell()
        yield kind, size, fh
        fh.seek(start + size)  # loadmat's next element: no padding after a compressed one


def _compressed(fh: BinaryIO, size: int, order: str, room: int, room_declared: int) -> tuple[int, int, str]:
    """Declared numeric elements, decompressed bytes and name of a compressed variable.

    Decompressed piece by piece, each piece counted and dropped: never more than ``room``
    [bytes] (and a piece) in all; a header declaring more than ``room_declared`` [bytes] as
    float64 stops it at its first piece.
    """
    inflate = zlib.decompressobj()
    left, unpacked, head, pending = size, 0, b"", b""
    judged = False
    while True:
        if not pending:
            pending = fh.read(min(left, PIECE)) if left > 0 else b""
            left -= len(pending)
            if not pending:
                break
        piece = inflate.decompress(pending, PIECE)
        pending = inflate.unconsumed_tail
        if len(head) < HEADER_BYTES:
            head += piece[:HEADER_BYTES - len(head)]
        unpacked += len(piece)
        if not judged and len(head) >= min(HEADER_BYTES, unpacked) and unpacked >= 8:
            judged = True  # the first piece holds the header: a forged shape ends the walk here
            try:
                count, name = _array_header(head[8:], order)
            except (ValueError, struct.error):
                count, name = 0, "?"
            if count * 8 > room_declared:
                raise TooLarge(name, count * 8, "declared")
        if unpacked > room:
            raise TooLarge(_name(head, order), unpacked, "decompressed")
        if inflate.eof:
            break
    if len(head) < 8 or struct.unpack(order + "II", head[:8])[0] != MI_MATRIX:
        raise ValueError("a compressed element that is not an array")
    count, name = _array_header(head[8:], order)
    return count, unpacked, name


def _name(head: bytes, order: str) -> str:
    """A compressed variable's name from its first decompressed bytes ("?" if they do not say)."""
    try:
        return _array_header(head[8:], order)[1]
    except (ValueError, struct.error):
        return "?"


def _array_header(data: bytes, order: str) -> tuple[int, str]:
    """Numeric elements (0 for a struct, cell or sparse array) and name of an array's header bytes."""
    flags, offset = _sub_element(data, 0, order)
    dims, offset = _sub_element(data, offset, order)
    raw_name, _ = _sub_element(data, offset, order)
    if len(flags) < 8 or len(dims) < 4:
        raise ValueError("an array header that does not parse")
    word = struct.unpack(order + "I", flags[:4])[0]
    shape = struct.unpack(order + f"{len(dims) // 4}i", dims[: len(dims) // 4 * 4])
    name = raw_name.decode("latin-1") or "?"
    if word & 0xFF not in NUMERIC_CLASSES:
        return 0, name  # a struct or cell: its fields are variables of their own, counted as bytes
    count = 1
    for n in shape:
        count *= max(0, n)
    return count * (2 if word & COMPLEX_FLAG else 1), name


def _sub_element(data: bytes, offset: int, order: str) -> tuple[bytes, int]:
    """The payload of the sub-element at ``offset`` and the offset after it (8-byte aligned)."""
    if offset + 8 > len(data):
        return b"", len(data)
    first, second = struct.unpack(order + "II", data[offset:offset + 8])
    if first >> 16:  # the small element format: 2-byte count, 2-byte type, 4 bytes of data
        return data[offset + 4: offset + 4 + (first >> 16)], offset + 8
    end = offset + 8 + second
    return data[offset + 8: end], end + (-second % 8)
