"""Lossless codecs for what the store keeps per step: camera frames and physics state.

Frames are PNG at zlib level 1, through OpenCV (libpng): measured on real 96x96 sim frames
(~3.7 KB each, against 27 KB uncompressed), 0.28 ms to encode and 0.13 ms to decode, against
Pillow's 0.33 and 0.19 ms for the same frames; `decode_pngs` on two threads, 0.076 ms a frame.
Decoding is most of loading a dataset for training and of the robomimic export. Physics state
is float64 bytes through zlib level 1 (18 KB -> ~8 KB, ~0.1 ms): mostly cloth vertices, which
do not shuffle-compress much better.
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

PNG_COMPRESS_LEVEL = 1
_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESS_LEVEL]
# OpenCV lets go of the GIL while it decodes: two threads, each filling every other frame of
# one array, measured 1.6-1.8x one thread (2 cores).
DECODE_THREADS = min(4, os.cpu_count() or 1)
_decoders = ThreadPoolExecutor(DECODE_THREADS, thread_name_prefix="png-decode")


def encode_png(image: np.ndarray) -> bytes:
    """uint8 (H, W, 3) RGB -> PNG bytes."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"frame: expected uint8 (H, W, 3), got {image.dtype} {image.shape}")
    ok, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), _PNG_PARAMS)
    if not ok:
        raise ValueError(f"frame: OpenCV could not encode a {image.shape} image as PNG")
    return png.tobytes()


def decode_png(data: bytes) -> np.ndarray:
    """PNG bytes -> uint8 (H, W, 3) RGB (grey or alpha PNGs are made RGB). libpng writes RGB
    itself (IMREAD_COLOR_RGB): 5% faster than decoding to BGR and converting."""
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR_RGB)
    if image is None:
        raise ValueError("frame: not a PNG that OpenCV can decode")
    return image


def decode_pngs(blobs: Sequence[bytes]) -> np.ndarray:
    """Many same-sized PNGs -> one uint8 (N, H, W, 3) array, decoded on DECODE_THREADS threads."""
    return start_decoding(blobs)()


def start_decoding(blobs: Sequence[bytes]) -> Callable[[], np.ndarray]:
    """Start decoding `blobs` on the decode threads and return at once: calling the result waits
    for them and gives decode_pngs' array. Work started this way queues, so the threads go
    from one batch to the next without waiting for the caller."""
    first = decode_png(blobs[0])
    out = np.empty((len(blobs), *first.shape), np.uint8)
    out[0] = first

    def fill(start: int) -> None:
        for i in range(start, len(blobs), DECODE_THREADS):
            out[i] = decode_png(blobs[i])

    parts = [_decoders.submit(fill, start) for start in range(1, 1 + DECODE_THREADS)]

    def result() -> np.ndarray:
        for part in parts:
            part.result()
        return out

    return result


def encode_physics(state: np.ndarray) -> bytes:
    """float64 (N,) physics state -> zlib-compressed little-endian float64 bytes."""
    return zlib.compress(np.asarray(state, dtype="<f8").tobytes(), 1)


def decode_physics(data: bytes) -> np.ndarray:
    return np.frombuffer(zlib.decompress(data), dtype="<f8").copy()
