"""The training curve: ``curve.json`` and a PNG (reward, terrain level, goals reached, falls vs iteration)."""

from __future__ import annotations

import json
import os

from xp_engine.learning.ppo import atomic_write

CURVE_JSON = "curve.json"
CURVE_PNG = "curve.png"
PANELS = (("mean_reward", "mean episode reward"), ("terrain_level", "mean terrain level"),
          ("goals_reached_frac", "goals reached (fraction)"), ("fell_frac", "episodes ended by a fall (fraction)"))


def write_curve(curve: list[dict], folder: str, panels=PANELS, title: str = "",
                what: str = "training") -> tuple[str, str]:
    """Write ``curve`` (one dict per iteration, ``ParkourRunner.curve``) as JSON and a 2 x 2 PNG of ``panels``
    ((key, title) pairs; a tuple of keys draws one labelled line each) into ``folder``, atomically; returns the two
    paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    js, png = os.path.join(folder, CURVE_JSON), os.path.join(folder, CURVE_PNG)

    def write_json(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(curve, f)

    atomic_write(js, write_json, suffix=".json")
    its = [c["iteration"] for c in curve]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for ax, (key, panel) in zip(axes.flat, panels):
        keys = (key,) if isinstance(key, str) else tuple(key)  # several keys: one line each, labelled
        for k in keys:
            ax.plot(its, [c.get(k, float("nan")) for c in curve], lw=1.0, label=k if len(keys) > 1 else None)
        if len(keys) > 1:
            ax.legend(fontsize=8)
        ax.set_title(panel, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("iteration")
    minutes = curve[-1].get("wall_s", 0.0) / 60.0 if curve else 0.0
    fig.suptitle(f"{title}{len(curve)} iterations, {minutes:.1f} min of {what}", fontsize=11)
    fig.tight_layout()
    atomic_write(png, lambda tmp: fig.savefig(tmp, dpi=90, format="png"), suffix=".png")
    plt.close(fig)
    return js, png
