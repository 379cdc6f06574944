"""Guarded PNG/JPEG/PNM decoding and fast encoding.

Images reach the services from outside (uploads, scene folders), so decoding never
trusts the data: the width and height are read from the file header first and
checked against caps *before* any pixel is decoded, so a small file declaring a
huge canvas (a decompression bomb) is refused without allocating it.

Every refusal is an :class:`ImageError` with a message saying what is wrong. Its kind
gives the HTTP status DESIGN fixes: :class:`NotAnImage` (415) when the bytes are not PNG,
JPEG or PNM at all, :class:`ImageTooLarge` (413) when the declared dimensions exceed the
caps, a plain ImageError (422) otherwise (empty, truncated, undecodable).

PNM (binary PGM ``P5`` for gray, PPM ``P6`` for colour) is the camera's raw pixels
behind a one-line header: the cheapest to encode and decode by far (JPEG costs some twenty
times more each way, PNG of a noisy frame hundreds of times more). The agent sends its
camera images so; PNG and JPEG stay for people and for slow links.
"""

from __future__ import annotations

import struct

import cv2
import numpy as np

from domain.errors import Invalid, TooLarge, WrongMediaType

MAX_SIDE = 8192
MAX_PIXELS = 40_000_000

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SIGNATURE = b"\xff\xd8\xff"
#: binary Netpbm magic numbers -> media type (P5 gray, P6 RGB)
PNM_TYPES = {b"P5": "image/x-portable-graymap", b"P6": "image/x-portable-pixmap"}
_PNM_SPACE = b" \t\r\n\x0b\x0c"

# JPEG start-of-frame markers carry the dimensions; C4 (DHT), C8 (JPG) and CC (DAC)
# share the range but are not frames.
_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
# Markers with no length field after them.
_STANDALONE_MARKERS = frozenset(range(0xD0, 0xD9)) | {0x01}


class ImageError(Invalid):
    """Image data that cannot or must not be decoded."""


class NotAnImage(WrongMediaType, ImageError):
    """Bytes that are none of the image formats read here."""


class ImageTooLarge(TooLarge, ImageError):
    """An image whose declared size is over the limits."""


def sniff_media_type(data: bytes) -> str | None:
    """``"image/png"``, ``"image/jpeg"`` or a PNM type from the magic bytes, else None."""
    if data.startswith(PNG_SIGNATURE):
        return "image/png"
    if data.startswith(JPEG_SIGNATURE):
        return "image/jpeg"
    if len(data) > 2 and data[2] in _PNM_SPACE:
        return PNM_TYPES.get(data[:2])
    return None


def image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG IHDR, JPEG SOFn or PNM header, without decoding; None if unreadable."""
    media_type = sniff_media_type(data)
    if media_type == "image/png":
        return _png_size(data)
    if media_type == "image/jpeg":
        return _jpeg_size(data)
    if media_type in PNM_TYPES.values():
        header = pnm_header(data)
        return header[:2] if header else None
    return None


def pnm_header(data: bytes) -> tuple[int, int, int, int] | None:
    """(width, height, maxval, pixel offset) of a binary PGM/PPM, or None if the header is
    malformed; ``#`` comments are allowed between the fields, as Netpbm allows."""
    fields: list[int] = []
    pos, end = 2, min(len(data), 1024)
    while len(fields) < 3:
        while pos < end and data[pos] in _PNM_SPACE:
            pos += 1
        if pos < end and data[pos] == ord("#"):
            newline = data.find(b"\n", pos, end)
            if newline < 0:
                return None
            pos = newline + 1
            continue
        start = pos
        while pos < end and 48 <= data[pos] <= 57:
            pos += 1
        if pos == start or pos - start > 9 or pos >= end or data[pos] not in _PNM_SPACE:
            return None
        fields.append(int(data[start:pos]))
    width, height, maxval = fields
    if not 1 <= maxval <= 65535:
        return None
    return width, height, maxval, pos + 1  # exactly one whitespace byte before the pixels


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
    """Decode PNG/JPEG/PNM bytes to uint8 BGR (H, W, 3), or gray (H, W) when ``grayscale``."""
    if not data:
        raise ImageError("empty image data")
    media_type = sniff_media_type(data)
    if media_type is None:
        raise NotAnImage("not a PNG, JPEG or PNM image (unrecognised leading bytes)")
    size = image_size(data)
    if size is None:
        raise ImageError(f"{media_type} header is truncated or malformed: no image dimensions")
    width, height = size
    if width == 0 or height == 0:
        raise ImageError(f"{media_type} declares an empty image ({width}x{height})")
    if width > max_side or height > max_side or width * height > max_pixels:
        raise ImageTooLarge(
            f"image too large: {width}x{height} declared "
            f"(limits: {max_side} pixels a side, {max_pixels} pixels in all)"
        )
    if media_type in PNM_TYPES.values():
        _check_pnm_length(data, media_type, width, height)
    flags = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags)
    if image is None:
        raise ImageError(f"{media_type} data could not be decoded (corrupt or truncated)")
    if image.dtype != np.uint8:  # 16-bit PNG: keep the high byte
        image = (image >> 8).astype(np.uint8)
    return image


def _check_pnm_length(data: bytes, media_type: str, width: int, height: int) -> None:
    _, _, maxval, offset = pnm_header(data)
    channels = 1 if media_type == PNM_TYPES[b"P5"] else 3
    need = width * height * channels * (1 if maxval < 256 else 2)
    if len(data) - offset < need:
        raise ImageError(f"{media_type} is truncated: {len(data) - offset} of {need} pixel bytes")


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


def encode_pnm(img: np.ndarray) -> bytes:
    """Binary PGM (gray) or PPM (BGR) bytes: the raw pixels, no compression."""
    _check_encodable(img)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    ok, buf = cv2.imencode(".pgm" if img.ndim == 2 else ".ppm", img)
    if not ok:
        raise ImageError("PNM encoding failed")
    return buf.tobytes()


def pnm_media_type(img: np.ndarray) -> str:
    """The media type :func:`encode_pnm` gives ``img``."""
    return PNM_TYPES[b"P5"] if img.ndim == 2 or img.shape[2] == 1 else PNM_TYPES[b"P6"]
