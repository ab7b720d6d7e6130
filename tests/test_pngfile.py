"""exporters.pngfile: every PNG islandkit writes, read back by two independent decoders, exactly and deterministically."""
from __future__ import annotations

import io
import zlib

import numpy as np
import pytest
from PIL import Image

from exporters import pngfile

png = pytest.importorskip("png", reason="pypng (a PNG reader independent of the writer) is not installed")


def _pypng(data: bytes) -> np.ndarray:
    width, height, rows, info = png.Reader(bytes=data).asDirect()
    dtype = np.uint16 if info["bitdepth"] == 16 else np.uint8
    return np.vstack([np.asarray(row, dtype=dtype) for row in rows]).reshape(height, width, info["planes"])


def _images():
    rng = np.random.default_rng(3)
    # Flat areas with blank stretches (rows repeating the row above, as in a mask), a height that
    # is no multiple of the stretch, noise, and 16-bit samples.
    flat = np.zeros((pngfile.SEGMENT_ROWS * 3 + 7, 50, 4), dtype=np.uint8)
    flat[40:45, 10:30] = (255, 0, 7, 255)
    flat[-1, 0] = 9
    yield "rgba blank stretches", flat
    yield "gray noise", rng.integers(0, 256, (33, 17), dtype=np.uint8)
    yield "rgb", rng.integers(0, 256, (70, 9, 3), dtype=np.uint8)
    yield "gray16", rng.integers(0, 65536, (65, 40), dtype=np.uint16)
    yield "rgb16 smooth", (np.arange(64 * 64 * 3, dtype=np.uint16).reshape(64, 64, 3) * 7)
    yield "one row", np.full((1, 5), 200, dtype=np.uint8)
    yield "all zero", np.zeros((pngfile.SEGMENT_ROWS * 2, 8, 3), dtype=np.uint8)


@pytest.mark.parametrize("strategy", [pngfile.RUNS, pngfile.DEFAULT], ids=["runs", "default"])
def test_encoded_pngs_decode_to_the_same_pixels_in_two_decoders(strategy):
    for label, image in _images():
        data = pngfile.encode_png(image, {"islandkit:test": label}, level=pngfile.SMOOTH_LEVEL, strategy=strategy)
        assert data == pngfile.encode_png(image, {"islandkit:test": label}, level=pngfile.SMOOTH_LEVEL,
                                          strategy=strategy), label  # deterministic
        np.testing.assert_array_equal(_pypng(data), image.reshape(image.shape[0], image.shape[1], -1), err_msg=label)
        if image.dtype == np.uint8:  # Pillow reads 16-bit RGB as 8-bit
            with Image.open(io.BytesIO(data)) as im:
                np.testing.assert_array_equal(np.asarray(im), image, err_msg=label)
                assert im.text["islandkit:test"] == label


def test_the_run_length_stream_is_one_valid_zlib_stream_with_its_checksum():
    # Stretches deflated apart and a blank stretch reused: zlib itself checks the Adler-32.
    image = np.zeros((pngfile.SEGMENT_ROWS * 4, 30, 4), dtype=np.uint8)
    image[pngfile.SEGMENT_ROWS + 3] = 17
    data = pngfile.encode_png(image)
    start = data.index(b"IDAT") + 4
    end = data.index(b"IEND") - 8
    raw = zlib.decompress(data[start:end])
    assert raw == pngfile.filtered_rows(image).tobytes()


def test_text_chunks_follow_pillows_latin1_rule():
    image = np.zeros((2, 2), dtype=np.uint8)
    data = pngfile.encode_png(image, {"a": "caf\u00e9", "b": "\u5cf6"})
    assert b"tEXta\x00caf\xe9" in data and b"iTXtb\x00\x00\x00\x00\x00" in data
    with Image.open(io.BytesIO(data)) as im:
        assert im.text == {"a": "caf\u00e9", "b": "\u5cf6"}


def test_bad_arrays_are_refused():
    for bad in (np.zeros((2, 2), dtype=np.float32), np.zeros((2, 2, 5), dtype=np.uint8), np.zeros((0, 3), np.uint8)):
        with pytest.raises(ValueError, match="cannot encode"):
            pngfile.encode_png(bad)
