"""How viser 1.1.1's client turns the colours we send into pixels, so what shows is what the legends say.

Measured in headless Chromium (see benchmarks/workbench.py's screenshot): the client renders with
three.js' ACES filmic tone mapping and an sRGB output, and it takes per-vertex and per-instance colours
(line segments, batched meshes) as *linear* values. A line sent as (225, 125, 0) orange therefore shows
as (227, 197, 59) yellow, and a batched sphere comes out far paler than a primitive of the same colour
(primitives' `color=` is read as sRGB). These functions pick what to send for an intended sRGB colour.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares

# three.js' ACESFilmicToneMapping (exposure 1): input and output matrices around the RRT+ODT fit.
_ACES_IN = np.array([[0.59719, 0.35458, 0.04823], [0.07600, 0.90834, 0.01566], [0.02840, 0.13383, 0.83777]])
_ACES_OUT = np.array([[1.60475, -0.53108, -0.07367], [-0.10208, 1.10813, -0.00605], [-0.00327, -0.07276, 1.07602]])


def srgb_to_linear(rgb: np.ndarray) -> np.ndarray:
    """sRGB components in [0, 1] -> linear ones."""
    c = np.asarray(rgb, dtype=float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(lin: np.ndarray) -> np.ndarray:
    """Linear components in [0, 1] -> sRGB ones."""
    c = np.clip(np.asarray(lin, dtype=float), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def _aces(lin: np.ndarray) -> np.ndarray:
    v = _ACES_IN @ (np.asarray(lin, dtype=float) / 0.6)
    v = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081)
    return np.clip(_ACES_OUT @ v, 0.0, 1.0)


def shown_unlit(sent: tuple[int, int, int]) -> tuple[int, int, int]:
    """The pixel colour an unlit vertex colour `sent` (0-255, e.g. a line segment) renders as."""
    out = linear_to_srgb(_aces(np.asarray(sent, dtype=float) / 255.0)) * 255.0
    return tuple(int(x) for x in np.round(out))  # type: ignore[return-value]


@lru_cache(maxsize=256)
def line_rgb(wanted: tuple[int, int, int]) -> tuple[int, int, int]:
    """What to send as a line colour so it renders as close as it can to sRGB `wanted` (0-255).

    The tone mapping caps brightness near 230 and mixes channels a little, so a very bright or very
    saturated colour is approached, not reached: legends should show `shown_unlit(line_rgb(c))`.
    """
    target = srgb_to_linear(np.asarray(wanted, dtype=float) / 255.0)
    fit = least_squares(lambda x: _aces(x) - target, np.clip(target, 0.0, 1.0), bounds=(0.0, 1.0))
    return tuple(int(x) for x in np.round(fit.x * 255.0))  # type: ignore[return-value]


def instance_rgb(wanted: np.ndarray) -> np.ndarray:
    """Per-instance colours (N, 3) uint8 for a batched mesh so it is shaded like a primitive of sRGB `wanted`."""
    return np.round(srgb_to_linear(np.asarray(wanted, dtype=float) / 255.0) * 255.0).astype(np.uint8)
