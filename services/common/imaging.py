"""Guarded PNG/JPEG decoding and fast encoding.

Images reach the services from outside (uploads, scene folders), so decoding never
trusts the data: the width and height are read from the file header first and
checked against caps *before* any pixel is decoded, so a small file declaring a
huge canvas (a decompression bomb) is refused without allocating it.

Every refusal is an :class:`ImageError` with a message saying what is wrong. Its
HTTP status follows DESIGN: 415 when the bytes are not PNG or JPEG at all, 413
when the declared dimensions exceed the caps, 422 otherwise (empty, truncated,
undecodable).
"""

from __future__ import annotations

import struct

import cv2
import numpy as np

from services.common.http import Invalid

MAX_SIDE = 8192
MAX_PIXELS = 40_000_000

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SIGNATURE = b"\xff\xd8\xff"

# JPEG start-of-frame markers carry the dimensions; C4 (DHT), C8 (JPG) and CC (DAC)
# share the range but are not frames.
_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
# Markers with no length field after them.
_STANDALONE_MARKERS = frozenset(range(0xD0, 0xD9)) | {0x01}


class ImageError(Invalid):
    """Image data that cannot or must not be decoded."""


def sniff_media_type(data: bytes) -> str | None:
    """``"image/png"`` or ``"image/jpeg"`` from the magic bytes, else None."""
    if data.startswith(PNG_SIGNATURE):
        return "image/png"
    if data.startswith(JPEG_SIGNATURE):
        return "image/jpeg"
    return None


def image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG IHDR or JPEG SOFn header, without decoding; None if unreadable."""
    media_type = sniff_media_type(data)
    if media_type == "image/png":
        return _png_size(data)
    if media_type == "image/jpeg":
        return _jpeg_size(data)
    return None


def _png_size(data: bytes) -> tuple[int, int] | None:
    # signature, then the first chunk must be IHDR: length(4) type(4) width(4) height(4)
    if len(data) < 24 or data[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    pos = 2
    end = len(data)
    while pos < end:
        if data[pos] != 0xFF:
            return None
        while pos < end and data[pos] == 0xFF:  # fill bytes
            pos += 1
        if pos >= end:
            return None
        marker = data[pos]
        pos += 1
        if marker in _STANDALONE_MARKERS:
            continue
        if marker == 0xD9 or pos + 2 > end:  # end of image before any frame
            return None
        (length,) = struct.unpack(">H", data[pos : pos + 2])
        if length < 2:
            return None
        if marker in _SOF_MARKERS:
            # length(2) precision(1) height(2) width(2)
            if pos + 7 > end:
                return None
            height, width = struct.unpack(">HH", data[pos + 3 : pos + 7])
            return width, height
        pos += length
    return None


def decode_image(
    data: bytes,
    *,
    grayscale: bool = False,
    max_side: int = MAX_SIDE,
    max_pixels: int = MAX_PIXELS,
) -> np.ndarray:
    """Decode PNG/JPEG bytes to uint8 BGR (H, W, 3), or gray (H, W) when ``grayscale``."""
    if not data:
        raise ImageError("empty image data")
    media_type = sniff_media_type(data)
    if media_type is None:
        raise ImageError("not a PNG or JPEG image (unrecognised leading bytes)", status=415)
    size = image_size(data)
    if size is None:
        raise ImageError(f"{media_type} header is truncated or malformed: no image dimensions")
    width, height = size
    if width == 0 or height == 0:
        raise ImageError(f"{media_type} declares an empty image ({width}x{height})")
    if width > max_side or height > max_side or width * height > max_pixels:
        raise ImageError(
            f"image too large: {width}x{height} declared "
            f"(limits: {max_side} pixels a side, {max_pixels} pixels in all)",
            status=413,
        )
    flags = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags)
    if image is None:
        raise ImageError(f"{media_type} data could not be decoded (corrupt or truncated)")
    if image.dtype != np.uint8:  # 16-bit PNG: keep the high byte
        image = (image >> 8).astype(np.uint8)
    return image


def _check_encodable(img: np.ndarray) -> None:
    if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.size == 0:
        raise ImageError("can only encode a non-empty uint8 image")
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
        raise ImageError(f"cannot encode an array of shape {img.shape} as an image")


def encode_png(img: np.ndarray, compression: int = 1) -> bytes:
    """PNG bytes of a gray, BGR or BGRA uint8 image; low compression: fast, still small here."""
    _check_encodable(img)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, int(compression)])
    if not ok:
        raise ImageError("PNG encoding failed")
    return buf.tobytes()


def encode_jpeg(img: np.ndarray, quality: int = 90) -> bytes:
    """JPEG bytes of a gray or BGR uint8 image."""
    _check_encodable(img)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ImageError("JPEG encoding failed")
    return buf.tobytes()
