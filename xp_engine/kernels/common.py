"""Input checks and the height-grid upload shared by the Warp kernels and their numpy references."""

from __future__ import annotations

import math

import numpy as np
import warp as wp


def check_heights_numpy(heights_m, name: str = "heights_m") -> np.ndarray:
    """A finite 2-D height grid [m] as float32 [nx, ny] (at least 2 x 2); ValueError naming ``name`` otherwise."""
    h = np.asarray(heights_m)
    if h.ndim != 2:
        raise ValueError(f"{name} must be a 2-D height grid [nx, ny], got shape {h.shape}")
    if h.shape[0] < 2 or h.shape[1] < 2:
        raise ValueError(f"{name} must be at least 2 x 2 cells, got shape {h.shape}")
    if not np.issubdtype(h.dtype, np.number) or not np.all(np.isfinite(h)):
        raise ValueError(f"{name} contains NaN, infinite or non-numeric values; every cell needs a finite height [m]")
    return h.astype(np.float32, copy=False)


def check_heights_warp(heights_m, name: str = "heights_m") -> None:
    """Shape/dtype check of a device height grid (no read-back, so it is safe inside a CUDA-graph capture)."""
    if not isinstance(heights_m, wp.array) or heights_m.ndim != 2 or heights_m.dtype != wp.float32:
        desc = f"{heights_m.dtype} ndim={heights_m.ndim}" if isinstance(heights_m, wp.array) else type(heights_m)
        raise ValueError(f"{name} must be a 2-D wp.array of float32 [nx, ny], got {desc}")
    if heights_m.shape[0] < 2 or heights_m.shape[1] < 2:
        raise ValueError(f"{name} must be at least 2 x 2 cells, got shape {heights_m.shape}")


def check_cell(cell_m: float, name: str = "cell_m") -> float:
    """A finite cell size > 0 [m]."""
    cell = float(cell_m)
    if not (math.isfinite(cell) and cell > 0):
        raise ValueError(f"{name} must be a finite cell size > 0 [m], got {cell_m}")
    return cell


def check_array(arr, name: str, dtype, shape: tuple[int, ...], device) -> None:
    """A caller-owned wp.array of the given dtype, shape and device."""
    if not isinstance(arr, wp.array):
        raise ValueError(f"{name} must be a wp.array, got {type(arr)}")  # noqa: TRY004 (bad input: ValueError)
    if arr.dtype != dtype:
        raise ValueError(f"{name} must have dtype {dtype.__name__}, got {arr.dtype.__name__}")
    if tuple(arr.shape) != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {tuple(arr.shape)}")
    if arr.device != device:
        raise ValueError(f"{name} is on {arr.device}, expected {device}")


def upload_heights(heights_m, device=None) -> wp.array:
    """Validate a numpy height grid [m] and copy it to ``device``: float32 wp.array2d [nx, ny]. A new copy per call;
    the kernels of ``edges``, ``scandots`` and the raycaster take a ``height_grid.HeightGrid`` instead."""
    return wp.array(check_heights_numpy(heights_m), dtype=wp.float32, device=device)
