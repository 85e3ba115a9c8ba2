"""Checks and conversions of the images the vision front ends take."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

__all__ = ["as_gray", "read_gray"]


def as_gray(name: str, image: np.ndarray) -> np.ndarray:
    """``image`` as a (H, W) uint8 grey image: a grey image as it is, an RGB one converted.

    Raises ValueError naming ``name`` for another dtype or shape.

    >>> as_gray("img", np.zeros((2, 3, 3), np.uint8)).shape
    (2, 3)
    """
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ValueError(f"{name}: expected a uint8 image, got dtype {img.dtype}")
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    raise ValueError(f"{name}: expected shape (H, W) or (H, W, 3), got {img.shape}")


def read_gray(path: str | Path) -> np.ndarray:
    """The image file ``path`` (PNG, JPEG, anything OpenCV reads) as a (H, W) uint8 grey image.

    Raises ValueError naming ``path`` when it is not a file or not an image OpenCV can read.
    """
    p = Path(path)
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) if p.is_file() else None
    if img is None:
        raise ValueError(f"{p}: {'not an image OpenCV can read' if p.is_file() else 'no such file'}")
    return img
