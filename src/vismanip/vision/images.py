"""Checks and conversions of the images the vision front ends take."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["as_gray"]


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
