"""ONE_PIXEL_PNG: the PNG file that stands in for a report's plot in the tests that read what a
report writes, not how its plots look (tests/conftest.py's `unrasterized_plots` says where the
plots themselves are rasterized and tested)."""
from __future__ import annotations

import struct
import zlib


def _one_pixel_png() -> bytes:
    """A valid PNG of one grey pixel (signature, IHDR, IDAT, IEND, each chunk with its CRC)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00\x80")) + chunk(b"IEND", b""))


ONE_PIXEL_PNG = _one_pixel_png()
