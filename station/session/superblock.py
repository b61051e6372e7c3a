"""Read and clear the HDF5 superblock's file-consistency flags (what `h5clear -s` does).

Why: a file written with the v1.10 format (superblock version 3, needed for SWMR) carries
status flags that the library sets while a writer has the file open and clears on a clean
close. A writer killed mid-session leaves them set, and HDF5 then refuses to open the file
for writing ("file is already open for write"). Resuming a session after a crash must clear
them, and HDF5 offers no public call for that, so this module patches the 48-byte
superblock in place, exactly as the `h5clear` tool does.

Format (HDF5 File Format Specification, "Superblock Version 2 and 3"): signature (8 bytes),
version, size of offsets, size of lengths, file consistency flags (1 byte each), base
address, superblock extension address, end-of-file address, root object header address
(size-of-offsets bytes each, little-endian), then a Jenkins lookup3 checksum (4 bytes) of
everything before it. Every write is refused unless the stored checksum verifies with our
implementation first, so a patch can never turn a readable superblock into garbage.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from station.inputs.kinds import HDF5_MAGIC

_MASK = 0xFFFFFFFF
WRITE_ACCESS = 0x01  # H5F_SUPER_WRITE_ACCESS
SWMR_WRITE_ACCESS = 0x04  # H5F_SUPER_SWMR_WRITE_ACCESS


_MIX = ((0, 2, 1, 4), (1, 0, 2, 6), (2, 1, 0, 8), (0, 2, 1, 16), (1, 0, 2, 19), (2, 1, 0, 4))
_FINAL = ((2, 1, 14), (0, 2, 11), (1, 0, 25), (2, 1, 16), (0, 2, 4), (1, 0, 14), (2, 1, 24))


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _MASK


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 `hashlittle`, the checksum HDF5 uses for its metadata.

    The state is v = [a, b, c]; `_MIX` and `_FINAL` spell out lookup3's mix() and final()
    steps as (target, source, other, rotation) index tuples.
    """
    length = len(data)
    seed = (0xDEADBEEF + length + initval) & _MASK
    v = [seed, seed, seed]
    if length == 0:
        return v[2]
    padded = data + bytes(-length % 12 if length % 12 else 0)
    blocks = len(padded) // 12
    for n in range(blocks):
        words = struct.unpack_from("<III", padded, 12 * n)
        v = [(x + w) & _MASK for x, w in zip(v, words, strict=True)]
        if n == blocks - 1:
            break
        for i, j, other, k in _MIX:
            v[i] = (v[i] - v[j]) & _MASK
            v[i] ^= _rot(v[j], k)
            v[j] = (v[j] + v[other]) & _MASK
    for i, j, k in _FINAL:
        v[i] ^= v[j]
        v[i] = (v[i] - _rot(v[j], k)) & _MASK
    return v[2]


@dataclass(frozen=True)
class Superblock:
    """The fields of a version 2/3 superblock at offset 0 that this module needs."""

    version: int
    status_flags: int
    eof_address: int
    size: int  # bytes, checksum included

    @property
    def open_for_write(self) -> bool:
        """True when a writer has the file open or died without closing it."""
        return self.status_flags != 0

    @property
    def swmr_write(self) -> bool:
        """True when that writer was in SWMR mode (then SWMR readers may open the file)."""
        return bool(self.status_flags & SWMR_WRITE_ACCESS)


def read_superblock(path: str | Path) -> Superblock | None:
    """The superblock of `path`, or None if it is not a version 2/3 superblock at offset 0
    with a valid checksum (older formats have no status flags; HDF5 reports the rest)."""
    with open(path, "rb") as handle:
        head = handle.read(12)
        if len(head) < 12 or head[:8] != HDF5_MAGIC or head[8] not in (2, 3):
            return None
        offset_size = head[9]
        if offset_size not in (2, 4, 8):
            return None
        body = head + handle.read(4 * offset_size + 4)
    size = 12 + 4 * offset_size + 4
    if len(body) < size:
        return None
    (stored,) = struct.unpack_from("<I", body, size - 4)
    if lookup3(body[: size - 4]) != stored:
        return None
    eof = int.from_bytes(body[12 + 2 * offset_size : 12 + 3 * offset_size], "little")
    return Superblock(version=body[8], status_flags=body[11], eof_address=eof, size=size)


def clear_status_flags(path: str | Path) -> bool:
    """Clear the consistency flags left by a writer that did not close the file.

    Also reconciles the end-of-file address the superblock records with the file's size:
    a killed SWMR writer can have written blocks past the recorded end (and object headers
    pointing to them) before it rewrote the superblock, so a larger file raises the
    recorded end to the file's size (what `h5clear --increment=0` does); a writer that had
    allocated space it never wrote leaves a shorter file, which is extended with zeros up
    to the recorded end (HDF5 rejects it as truncated otherwise). Nothing else in the file
    is changed. Returns True if anything was done.
    The caller must make sure no writer has the file open.
    """
    block = read_superblock(path)
    if block is None:
        return False
    changed = False
    with open(path, "r+b") as handle:
        actual = os.fstat(handle.fileno()).st_size
        if block.status_flags or actual > block.eof_address:
            body = bytearray(handle.read(block.size))
            body[11] = 0
            if actual > block.eof_address:
                # The killed writer allocated and wrote space past the end address it last
                # recorded (the superblock is flushed after the blocks that use it): own it,
                # or HDF5 refuses those blocks ("addr overflow") and allocates over them.
                offset_size = body[9]
                start = 12 + 2 * offset_size
                body[start : start + offset_size] = actual.to_bytes(offset_size, "little")
            struct.pack_into("<I", body, block.size - 4, lookup3(bytes(body[: block.size - 4])))
            handle.seek(0)
            handle.write(body)
            changed = True
        handle.flush()
        if actual < block.eof_address:
            handle.truncate(block.eof_address)
            changed = True
        os.fsync(handle.fileno())
    return changed
