"""Lossless codecs for what the store keeps per step: camera frames and physics state.

PNG at zlib level 1: measured on 96x96 sim frames, ~0.4 ms to encode and ~2.5-3 KB per
frame, against ~0.9 ms / 2.2 KB at Pillow's default level 6 and 27 KB uncompressed.
Physics state is float64 bytes through zlib level 1 (18 KB -> ~8 KB, ~0.1 ms): mostly
cloth vertices, which do not shuffle-compress much better.
"""

from __future__ import annotations

import io
import zlib

import numpy as np
from PIL import Image

PNG_COMPRESS_LEVEL = 1


def encode_png(image: np.ndarray) -> bytes:
    """uint8 (H, W, 3) RGB -> PNG bytes."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"frame: expected uint8 (H, W, 3), got {image.dtype} {image.shape}")
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    return buffer.getvalue()


def decode_png(data: bytes) -> np.ndarray:
    """PNG bytes -> uint8 (H, W, 3). (tobytes + frombuffer measured ~30% faster than
    np.asarray(image) on 96x96 frames.)"""
    with Image.open(io.BytesIO(data), formats=("PNG",)) as image:
        if image.mode != "RGB":
            image = image.convert("RGB")
        width, height = image.size
        return np.frombuffer(image.tobytes(), np.uint8).reshape(height, width, 3)


def encode_physics(state: np.ndarray) -> bytes:
    """float64 (N,) physics state -> zlib-compressed little-endian float64 bytes."""
    return zlib.compress(np.asarray(state, dtype="<f8").tobytes(), 1)


def decode_physics(data: bytes) -> np.ndarray:
    return np.frombuffer(zlib.decompress(data), dtype="<f8").copy()
