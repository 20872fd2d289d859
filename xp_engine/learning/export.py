"""Export of the deployable teacher: TorchScript, ONNX (weights inline, batch size free) and ``policy_io.json``.

The exported network is ``teacher.DeployableTeacher``: it reads only what a robot has (proprio + history,
scandots) and runs the estimator and the history encoder inside. Every file is written into a scratch folder and
moved into place, so a failed export never leaves a partial file under a final name, nor a scratch folder.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import warnings

import torch

POLICY_JIT = "policy.pt"
POLICY_ONNX = "policy.onnx"


def export_onnx(module: torch.nn.Module, path: str) -> None:
    """``module(policy, scandots) -> actions`` as one self-contained ONNX file (opset 18, dynamic batch)."""
    import onnx

    module = module.to("cpu").eval()
    dummy = module.get_dummy_inputs()
    scratch = path + ".d"
    os.makedirs(scratch, exist_ok=True)
    try:
        raw = os.path.join(scratch, "model.onnx")
        onnx_log = logging.getLogger("torch.onnx")
        level = onnx_log.level
        onnx_log.setLevel(logging.ERROR)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                torch.onnx.export(module, dummy, raw, input_names=module.input_names, output_names=module.output_names,
                                  opset_version=18, dynamo=False,
                                  dynamic_axes={name: {0: "batch"} for name in (*module.input_names,
                                                                                *module.output_names)})
        finally:
            onnx_log.setLevel(level)
        model = onnx.load(raw)  # reads external weights, if any, from the scratch folder
        onnx.checker.check_model(model)
        onnx.save(model, path, save_as_external_data=False)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def export_deployable(actor, out_dir: str, io_spec: dict | None = None) -> dict[str, str]:
    """Write ``policy.pt`` (TorchScript), ``policy.onnx`` and ``policy_io.json`` (given ``io_spec``) into
    ``out_dir`` atomically. Returns {kind: path} of what was written; an ONNX failure is reported, not raised."""
    from xp_engine.learning.policy_io import POLICY_IO_FILE, write_json_atomic

    os.makedirs(out_dir, exist_ok=True)
    scratch = tempfile.mkdtemp(prefix=".export-", dir=out_dir)
    written: dict[str, str] = {}
    try:
        module = actor.as_jit().to("cpu").eval()
        torch.jit.script(module).save(os.path.join(scratch, POLICY_JIT))
        os.replace(os.path.join(scratch, POLICY_JIT), os.path.join(out_dir, POLICY_JIT))
        written["torchscript"] = os.path.join(out_dir, POLICY_JIT)
        try:
            export_onnx(actor.as_onnx(), os.path.join(scratch, POLICY_ONNX))
            os.replace(os.path.join(scratch, POLICY_ONNX), os.path.join(out_dir, POLICY_ONNX))
            written["onnx"] = os.path.join(out_dir, POLICY_ONNX)
        except Exception as err:  # noqa: BLE001  (onnx missing or an exporter limitation: TorchScript still stands)
            written["onnx_error"] = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        if io_spec is not None:
            write_json_atomic(io_spec, os.path.join(out_dir, POLICY_IO_FILE))
            written["io"] = os.path.join(out_dir, POLICY_IO_FILE)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return written


def export_run_policy(actor, log_dir: str, io_spec: dict, prog: str, what: str) -> dict[str, str]:
    """Export ``actor`` into ``<log_dir>/exported`` (``export_deployable``) at the end of a training run and say
    so on stdout, prefixed with ``[prog]``; ``what`` names the policy in the message ("policy", "student")."""
    out_dir = os.path.join(log_dir, "exported")
    written = export_deployable(actor, out_dir, io_spec=io_spec)
    if "onnx_error" in written:
        print(f"[{prog}] ONNX export failed ({written['onnx_error']}); TorchScript written")
    print(f"[{prog}] exported the deployable {what} to {out_dir}")
    return written
