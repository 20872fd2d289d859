"""Shared helpers of the benchmark scripts: device info, JSON output, timing on the device."""

from __future__ import annotations

import json
import platform
import time
from datetime import datetime, timezone


def device_info(device: str) -> dict:
    """Device name and library versions for the JSON header."""
    import torch
    import warp as wp

    info = {"device": device, "warp": wp.__version__, "torch": torch.__version__, "python": platform.python_version(),
            "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")}
    try:
        import newton

        info["newton"] = newton.__version__
    except ImportError:
        pass
    if device.startswith("cuda"):
        info["gpu"] = wp.get_device(device).name
    else:
        info["cpu"] = platform.processor() or platform.machine()
    return info


def sync(device: str) -> None:
    """Wait for all queued work on ``device`` (Warp and torch)."""
    import torch
    import warp as wp

    wp.synchronize_device(device)
    if device.startswith("cuda"):
        torch.cuda.synchronize()


class Timer:
    """Wall-clock timer that synchronizes the device at both ends."""

    def __init__(self, device: str):
        self.device = device

    def __enter__(self):
        sync(self.device)
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        sync(self.device)
        self.seconds = time.perf_counter() - self.t0


def time_warp(fn, device, reps: int, graph: bool) -> float:
    """Microseconds per call of ``fn`` (Warp launches), through a captured graph when ``graph``."""
    import warp as wp

    wp.synchronize_device(device)
    if graph:
        with wp.ScopedCapture(device=device) as capture:
            fn()
        wp.capture_launch(capture.graph)  # replay warm-up
        wp.synchronize_device(device)
        start, end = wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)
        wp.record_event(start)
        for _ in range(reps):
            wp.capture_launch(capture.graph)
        wp.record_event(end)
        return wp.get_event_elapsed_time(start, end) * 1e3 / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) * 1e6 / reps


def write_json(records: list[dict], header: dict, out: str | None, print_records: bool = True) -> None:
    """Print one JSON line per record and write {header, records} to ``out`` when given."""
    for r in records if print_records else ():
        print(json.dumps({**r, "device": header.get("gpu", header["device"])}), flush=True)
    if out:
        with open(out, "w") as f:
            json.dump({"header": header, "records": records}, f, indent=2)


def emit_json(result: dict, out: str | None, printed: dict | None = None) -> None:
    """Print ``printed`` (default ``result``) as one JSON line and write ``result`` to ``out`` when given: the
    tail of the single-result benchmarks."""
    print(json.dumps(result if printed is None else printed), flush=True)
    if out:
        with open(out, "w") as f:
            json.dump(result, f, indent=2)


def run_cases(cases, header: dict, out: str | None) -> list[dict]:
    """Run ``cases`` (zero-argument callables returning a record) one by one, printing each record as it is done
    and rewriting ``out`` after each, so a run cut short keeps what it measured."""
    records = []
    for case in cases:
        records.append(case())
        write_json(records[-1:], header, None)
        write_json(records, header, out, print_records=False)
    return records


class FallReset:
    """Puts robots that fell back on their reset pose, on the device, without host synchronization.

    A robot has fallen when its trunk is less than ``min_clearance_m`` above the terrain cell under it (nearest
    cell), its trunk z axis is tilted more than 60 degrees from vertical, or its root state is not finite. This is
    what any training loop does with fallen robots; benchmarks apply it so that "walking" robots are measured, not a
    growing heap of fallen ones. ``count`` (a device tensor) accumulates the resets.
    """

    def __init__(self, core, terrain=None, min_clearance_m: float = 0.15):
        import torch

        self.core, self.min_clearance_m = core, min_clearance_m
        dev = core.torch_device
        self.count = torch.zeros((), dtype=torch.long, device=dev)
        self.heights = None
        if terrain is not None:
            self.heights = torch.as_tensor(terrain.heights_m, device=dev, dtype=torch.float32)
            self.origin = torch.as_tensor(terrain.origin_xy_m, device=dev, dtype=torch.float32)
            self.cell_m = float(terrain.cell_m)
            self.max_idx = torch.tensor(terrain.heights_m.shape, device=dev) - 1

    def __call__(self) -> None:
        import torch

        pos, quat = self.core.root_pos_w, self.core.root_quat_w  # xyzw
        finite = torch.isfinite(pos).all(dim=1) & torch.isfinite(quat).all(dim=1)
        ground = torch.zeros_like(pos[:, 2])
        if self.heights is not None:
            idx = torch.round((torch.nan_to_num(pos[:, :2]) - self.origin) / self.cell_m).long()
            idx = torch.minimum(idx.clamp(min=0), self.max_idx)
            ground = self.heights[idx[:, 0], idx[:, 1]]
        up_z = 1.0 - 2.0 * (quat[:, 0] ** 2 + quat[:, 1] ** 2)  # z component of the trunk's z axis
        fallen = ~finite | ~(pos[:, 2] - ground > self.min_clearance_m) | ~(up_z > 0.5)
        self.core.reset_mask.copy_(fallen)
        self.core.reset()
        self.count += fallen.sum()


def key_value_arg(text: str) -> tuple[str, object]:
    """argparse type of the ``--sim-arg`` / ``--collision-arg`` overrides: ``xp_engine.evaluate.sim_arg``."""
    from xp_engine.evaluate import sim_arg

    return sim_arg(text)
