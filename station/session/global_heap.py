"""Refuse HDF5 files whose global heap would send the HDF5 library into an endless loop.

Why: variable-length strings (our root attributes) live in HDF5 "global heap collections",
which, unlike object headers, carry no checksum. HDF5 (2.0.0 included) parses a
collection object by object, advancing by each object's recorded size; a free-space
object (index 0) recorded with size 0 makes it advance by nothing, for ever, inside the
C library with the GIL held, so neither a thread nor a timer can stop the read. A valid
writer never records that: the free-space object's size includes its own 16-byte header.
(A size near 2**64 is as bad: the library's overrun check overflows with the pointer.)

Format (HDF5 File Format Specification, "Global Heap"): a collection is the signature
"GCOL", version 1, 3 reserved bytes, the collection size (size-of-lengths bytes,
little-endian, at least 4096), then objects: heap index (2 bytes), reference count (2),
reserved (4), object size (size-of-lengths), the data padded to a multiple of 8 bytes.
Index 0 is the free space, whose size counts its header and is not padded. The walk below
follows the library's own (H5HG__cache_heap_deserialize) and stops wherever the library
would stop with an error, so it refuses only what would hang it.

Every "GCOL" in the file is walked, not only the collections the file's objects point to:
finding those needs the object headers parsed, and four bytes "GCOL" followed by a
version 1 and a plausible size do not occur by chance in a session's data.
"""

from __future__ import annotations

import mmap
from pathlib import Path

from station.inputs.kinds import HDF5_MAGIC

MAGIC = b"GCOL"
VERSION = 1
MIN_SIZE = 4096  # H5HG_MINSIZE: the library refuses smaller collections
_SIZE_T = 2**64
_WRAPS = 2**63  # an advance this large overflows the library's pointer (its check with it)


def size_of_lengths(head: bytes) -> int:
    """Size of lengths from a superblock at offset 0 (8, h5py's default, if unreadable)."""
    if head[:8] != HDF5_MAGIC or len(head) < 15:
        return 8
    version = head[8]
    value = head[10] if version in (2, 3) else head[14] if version in (0, 1) else 8
    return value if value in (2, 4, 8) else 8


def endless_collection(path: str | Path) -> int | None:
    """File offset of a global heap collection HDF5 would never finish parsing, or None."""
    with open(path, "rb") as handle:
        head = handle.read(16)
        if handle.seek(0, 2) == 0:
            return None
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as data:
            lengths = size_of_lengths(head)
            at = data.find(MAGIC)
            while at >= 0:
                if _walk_never_ends(data, at, lengths):
                    return at
                at = data.find(MAGIC, at + 1)
    return None


def _walk_never_ends(data: mmap.mmap, at: int, lengths: int) -> bool:
    """True if walking the collection at `at` would not end: an object the library would
    advance past by 0 bytes, or by so many that its pointer wraps round."""
    header = 8 + lengths  # the collection's header and each object's are both this long
    if data[at + 4 : at + 5] != bytes([VERSION]):
        return False
    size = _uint(data, at + 8, lengths)
    end = at + size
    if size < MIN_SIZE or end > len(data):
        return False  # the library refuses it: too small, or past the end of the file
    p = at + header
    while p + header <= end:
        index = _uint(data, p, 2)
        length = _uint(data, p + 8, lengths)
        # size_t arithmetic as in the library: need = 16 + ALIGN8(length) or length
        need = (header + (length + 7) % _SIZE_T // 8 * 8) % _SIZE_T if index else length
        if need == 0 or need >= _WRAPS:
            return True  # no progress, or a pointer that wraps round and walks back
        if need > end - p:
            return False  # the library refuses it: "ran off end of input buffer"
        p += need
    return False


def _uint(data: mmap.mmap, offset: int, size: int) -> int:
    """The little-endian unsigned integer of `size` bytes at `offset`."""
    return int.from_bytes(data[offset : offset + size], "little")
