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


def write_json(records: list[dict], header: dict, out: str | None, print_records: bool = True) -> None:
    """Print one JSON line per record and write {header, records} to ``out`` when given."""
    for r in records if print_records else ():
        print(json.dumps({**r, "device": header.get("gpu", header["device"])}), flush=True)
    if out:
        with open(out, "w") as f:
            json.dump({"header": header, "records": records}, f, indent=2)


def run_cases(cases, header: dict, out: str | None) -> list[dict]:
    """Run ``cases`` (zero-argument callables returning a record) one by one, printing each record as it is done
    and rewriting ``out`` after each, so a run cut short keeps what it measured."""
    records = []
    for case in cases:
        records.append(case())
        write_json(records[-1:], header, None)
        write_json(records, header, out, print_records=False)
    return records
