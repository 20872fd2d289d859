"""Warp kernels over the terrain height grid: edge mask, foot-on-edge lookup, scandot sampling.

The kernels read the terrain through ``HeightGrid`` (``height_grid.py``: device heights [m] and grid geometry);
``shared_height_grid(terrain_map, device)`` gives the process's one device copy of a map.

Every kernel has a public launch wrapper that writes into caller-owned arrays (no allocation per call) and a
numpy reference ``<name>_reference`` beside it. Nothing here imports torch: share buffers with torch through
``wp.to_torch`` / ``wp.from_torch`` at the call site.
"""

from xp_engine.kernels.common import upload_heights
from xp_engine.kernels.edges import (
    EDGE_MODES,
    REFERENCE_EDGE_RADIUS_M,
    compute_edge_mask,
    default_threshold_m,
    edge_mask_reference,
    feet_on_edge,
    feet_on_edge_reference,
)
from xp_engine.kernels.height_grid import HeightGrid, make_height_grid, shared_height_grid
from xp_engine.kernels.scandots import (
    INTERP_MODES,
    ScandotGrid,
    ScandotNoise,
    noisy_elevation_map_noise,
    sample_scandots,
    sample_scandots_reference,
)

__all__ = [
    "EDGE_MODES",
    "HeightGrid",
    "INTERP_MODES",
    "REFERENCE_EDGE_RADIUS_M",
    "ScandotGrid",
    "ScandotNoise",
    "compute_edge_mask",
    "default_threshold_m",
    "edge_mask_reference",
    "feet_on_edge",
    "feet_on_edge_reference",
    "make_height_grid",
    "noisy_elevation_map_noise",
    "sample_scandots",
    "sample_scandots_reference",
    "shared_height_grid",
    "upload_heights",
]
