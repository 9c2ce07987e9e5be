"""Image similarity for simulator fidelity checks: PSNR and SSIM (Wang et al. 2004), numpy + OpenCV only."""

from __future__ import annotations

import math

import numpy as np


def psnr(a: np.ndarray, b: np.ndarray, peak: float = 255.0) -> float:
    """Peak signal-to-noise ratio in dB of two same-shape images (``inf`` when identical)."""
    a, b = _pair(a, b)
    mse = float(np.mean((a - b) ** 2))
    return math.inf if mse == 0.0 else 10.0 * math.log10(peak * peak / mse)


def ssim(a: np.ndarray, b: np.ndarray, peak: float = 255.0, sigma: float = 1.5) -> float:
    """Mean structural similarity of two same-shape images (colour: the mean over channels).

    Gaussian-weighted local statistics (sigma 1.5, 11x11 window) with the usual constants
    ``C1 = (0.01 peak)^2``, ``C2 = (0.03 peak)^2``; the mean is taken over pixels whose window lies inside the
    image, so borders do not see padding.
    """
    import cv2

    a, b = _pair(a, b)
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    c1, c2 = (0.01 * peak) ** 2, (0.03 * peak) ** 2
    half = 5
    if a.shape[0] <= 2 * half or a.shape[1] <= 2 * half:
        raise ValueError(f"ssim: images of {a.shape[:2]} are smaller than the 11x11 window")

    def blur(x: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(x, (2 * half + 1, 2 * half + 1), sigma, borderType=cv2.BORDER_REFLECT)

    scores = []
    for c in range(a.shape[2]):
        x, y = np.ascontiguousarray(a[..., c]), np.ascontiguousarray(b[..., c])
        mx, my = blur(x), blur(y)
        vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
        s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
        scores.append(float(s[half:-half, half:-half].mean()))
    return float(np.mean(scores))


def _pair(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if a.shape != b.shape:
        raise ValueError(f"images differ in shape: {a.shape} vs {b.shape}")
    return np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
