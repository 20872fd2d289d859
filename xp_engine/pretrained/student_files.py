"""The shipped student in compact form, and its export rebuilt from it on first use.

A student export is about 36.5 MB as TorchScript and as much as ONNX, nearly all of it the depth backbone's
62400 x 128 layer. The package keeps instead ``student/weights.pt``: the export's tensors in float16 (about 18 MB)
with a format tag, beside ``policy_io.json`` and the run's ``config.json``. ``export_from_weights`` rebuilds the
export (``policy.pt``, ``policy.onnx``, ``policy_io.json``: the training run's exporter, float32 weights) into a
cache folder named by the weights' sha256, once (``cache.py``); later calls return the cached file.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from xp_engine.pretrained.cache import cached_export

FORMAT = "xp_engine.student_weights/1"
WEIGHTS_DTYPE = torch.float16


def compact_weights(export_path: str | Path) -> dict:
    """The data-only compact form of a student's TorchScript export: its state dict, floating tensors in float16."""
    net = torch.jit.load(str(export_path), map_location="cpu")
    state = {k: (v.to(WEIGHTS_DTYPE) if v.is_floating_point() else v).clone() for k, v in net.state_dict().items()}
    return {"format": FORMAT, "dtype": str(WEIGHTS_DTYPE).replace("torch.", ""), "state_dict": state}


def _student_module(encoder_proprio: str = "all"):
    """A fresh ``DepthStudent`` of the shipped layout (its weights are replaced right after)."""
    from tensordict import TensorDict

    from xp_engine.learning.distill import StudentCfg
    from xp_engine.learning.student import DEPTH_SHAPE, POLICY_DIM, STUDENT_OBS_GROUPS, DepthStudent

    obs = TensorDict({"policy": torch.zeros(1, POLICY_DIM), "depth": torch.zeros(1, *DEPTH_SHAPE),
                      "depth_fresh": torch.ones(1, 1)}, batch_size=[1])
    cfg = StudentCfg(encoder_proprio=encoder_proprio).student_cfg()
    cfg.pop("class_name")
    return DepthStudent(obs, {"student": list(STUDENT_OBS_GROUPS)}, "student", 12, **cfg)


def load_weights(weights_path: str | Path) -> dict:
    """The compact weights file as data (``weights_only``); ValueError naming the file when it is not one."""
    try:
        data = torch.load(str(weights_path), map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 (any unreadable file: a ValueError naming it)
        raise ValueError(f"{str(weights_path)!r} does not load as a compact student: {str(err).splitlines()[0]}") \
            from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("state_dict"), dict):
        raise ValueError(f"{str(weights_path)!r} is not a compact student ({FORMAT})")
    return data


def student_from_weights(weights_path: str | Path):
    """A ``DepthStudent`` (CPU, eval mode) holding the compact weights in float32."""
    from xp_engine.learning.student import encoder_proprio_of

    data = load_weights(weights_path)
    state = {k: (v.float() if v.is_floating_point() else v) for k, v in data["state_dict"].items()}
    keep = state.pop("encoder_keep", None)  # the columns its depth encoder sees (absent: the reference's)
    try:
        mode = "all" if keep is None else encoder_proprio_of(keep)
    except ValueError as err:
        raise ValueError(f"{str(weights_path)!r}: {err}") from None
    student = _student_module(mode)
    missing, unexpected = student.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.startswith("distribution.")]  # the std: the export acts with the mean
    if missing or unexpected:
        raise ValueError(f"{str(weights_path)!r} does not fit today's student: missing {missing}, unexpected "
                         f"{list(unexpected)}")
    return student.eval()


def export_from_weights(weights_path: str | Path, io_path: str | Path, config_path: str | Path | None = None
                        ) -> Path:
    """The export rebuilt from the compact weights in the cache (module doc); returns ``.../exported/policy.pt``."""
    from xp_engine.learning.export import export_deployable

    def build(out_dir: Path) -> None:
        io_spec = json.loads(Path(io_path).read_text())
        export_deployable(student_from_weights(weights_path), str(out_dir), io_spec=io_spec)

    return cached_export("student", weights_path, build, config_path)
