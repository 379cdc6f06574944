import struct
import zlib

import cv2
import numpy as np
import pytest

from domain.errors import Invalid
from domain.imaging import (
    ImageError,
    decode_image,
    encode_jpeg,
    encode_png,
    encode_pnm,
    image_size,
    pnm_media_type,
    sniff_media_type,
)
from services.common.http import status_of


@pytest.fixture
def bgr() -> np.ndarray:
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, size=(30, 70, 3), dtype=np.uint8)  # not square: catches w/h swaps
    img[:, :35] = (255, 0, 0)
    return img


def crafted_png(width: int, height: int) -> bytes:
    """A PNG signature and IHDR chunk declaring width x height, and nothing else."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk + struct.pack(">I", zlib.crc32(chunk))


def test_header_sizes_without_decoding(bgr):
    assert image_size(encode_png(bgr)) == (70, 30)
    assert image_size(encode_png(bgr[:, :, 0])) == (70, 30)
    assert image_size(encode_jpeg(bgr)) == (70, 30)
    ok, progressive = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    assert ok and image_size(progressive.tobytes()) == (70, 30)  # SOF2, after DHT/DQT segments
    assert image_size(crafted_png(100_000, 3)) == (100_000, 3)


def test_header_sizes_of_non_images_are_none(bgr):
    assert image_size(b"") is None
    assert image_size(b"GIF89a....") is None
    assert image_size(encode_png(bgr)[:20]) is None
    assert image_size(encode_jpeg(bgr)[:40]) is None  # cut before the frame header


def test_sniff_media_type(bgr):
    assert sniff_media_type(encode_png(bgr)) == "image/png"
    assert sniff_media_type(encode_jpeg(bgr)) == "image/jpeg"
    assert sniff_media_type(b"hello") is None


def test_png_round_trip_is_exact(bgr):
    assert np.array_equal(decode_image(encode_png(bgr)), bgr)
    gray = bgr[:, :, 1].copy()
    back = decode_image(encode_png(gray, compression=9), grayscale=True)
    assert back.shape == (30, 70) and np.array_equal(back, gray)


def test_decode_color_png_as_gray_and_gray_as_color(bgr):
    gray = decode_image(encode_png(bgr), grayscale=True)
    assert gray.shape == (30, 70) and gray.dtype == np.uint8
    # the PNG decoder converts to gray itself, rounding differently from cvtColor
    assert np.abs(gray.astype(int) - cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)).max() <= 1
    assert decode_image(encode_png(bgr[:, :, 0])).shape == (30, 70, 3)


def test_jpeg_round_trip_is_close():
    smooth = np.tile(np.linspace(0, 255, 64, dtype=np.uint8), (48, 1))
    back = decode_image(encode_jpeg(smooth, quality=95), grayscale=True)
    assert back.shape == smooth.shape
    assert np.abs(back.astype(int) - smooth).mean() < 2.0


@pytest.mark.parametrize(
    "data, status, words",
    [
        (b"", 422, "empty"),
        (b"just some text, not a picture", 415, "not a PNG, JPEG or PNM"),
        (b"\x89PNG\r\n\x1a\n\x00\x00", 422, "header is truncated"),
        (crafted_png(100_000, 100_000), 413, "too large: 100000x100000"),
        (crafted_png(8000, 8000), 413, "too large"),  # sides under the cap, pixels over it
        (crafted_png(0, 10), 422, "empty image (0x10)"),
    ],
)
def test_refusals_name_the_problem(data, status, words):
    with pytest.raises(ImageError) as info:
        decode_image(data)
    assert words in info.value.message
    assert status_of(info.value) == status
    assert isinstance(info.value, Invalid)


def test_truncated_data_is_refused(bgr):
    for data in (encode_png(bgr), encode_jpeg(bgr)):
        with pytest.raises(ImageError, match="could not be decoded"):
            decode_image(data[: len(data) // 2])


def test_caps_are_checked_against_the_header(bgr):
    png = encode_png(bgr)
    assert decode_image(png, max_side=70, max_pixels=2100).shape == (30, 70, 3)
    with pytest.raises(ImageError, match="too large"):
        decode_image(png, max_side=69)
    with pytest.raises(ImageError, match="too large"):
        decode_image(png, max_pixels=2099)


def test_encoders_refuse_what_is_not_an_image():
    for bad in (np.zeros((4, 4), np.float32), np.zeros((0, 4), np.uint8), np.zeros((4, 4, 2), np.uint8)):
        with pytest.raises(ImageError):
            encode_png(bad)
        with pytest.raises(ImageError):
            encode_jpeg(bad)


def test_pnm_round_trips_exactly(bgr):
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    for img, media in ((gray, "image/x-portable-graymap"), (bgr, "image/x-portable-pixmap")):
        data = encode_pnm(img)
        assert sniff_media_type(data) == media == pnm_media_type(img)
        assert image_size(data) == (70, 30)
        back = decode_image(data, grayscale=img.ndim == 2)
        assert back.dtype == np.uint8 and np.array_equal(back, img)
    # a PPM decoded to gray is the usual luma conversion
    assert np.abs(decode_image(encode_pnm(bgr), grayscale=True).astype(int)
                  - cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)).max() <= 1


def test_pnm_header_with_comments_is_read():
    pixels = bytes(range(12))
    data = b"P5\n# made by hand\n4 # width\n3\n255\n" + pixels
    assert image_size(data) == (4, 3)
    assert decode_image(data, grayscale=True).tolist() == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]]


@pytest.mark.parametrize(
    "data, status, words",
    [
        (b"P5\n70000 70000\n255\n" + b"\0" * 16, 413, "too large: 70000x70000"),
        (b"P5\n64 64\n255\n" + b"\0" * 100, 422, "truncated: 100 of 4096 pixel bytes"),
        (b"P6\n64 64\n255\n" + b"\0" * 4096, 422, "truncated: 4096 of 12288 pixel bytes"),
        (b"P5\n64 64\n70000\n" + b"\0" * 64, 422, "header is truncated or malformed"),
        (b"P5\n64\n", 422, "header is truncated or malformed"),
        (b"P5 -4 4 255 " + b"\0" * 16, 422, "header is truncated or malformed"),
        (b"P5\n0 4\n255\n", 422, "empty image (0x4)"),
    ],
)
def test_pnm_refusals_name_the_problem(data, status, words):
    with pytest.raises(ImageError) as info:
        decode_image(data, grayscale=True)
    assert words in info.value.message
    assert status_of(info.value) == status
