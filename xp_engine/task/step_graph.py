"""Whole-step CUDA graphs: the env's policy step (torch task code + Warp kernels + physics) replayed as one graph.

The eager step issues ~600 small torch kernels; on a GPU their launch cost rivals the physics. ``StepGraphs``
captures the step body once per combination of host-side flags (``key``, e.g. (push_now, heading_refresh)) and
replays it. The capture runs under ``torch.cuda.graph`` (private memory pool, graph-safe RNG for the env's
generator) with Warp told that the stream is already capturing (``wp.capture_begin(external=True)``), and with
the physics core issuing its kernels inline (a graph cannot be launched into a capturing stream).

Rules the body must follow (the env's step does): no host synchronization, no host-to-device copies, every
value carried to the next step lives in a persistent buffer updated in place; per-step outputs may be fresh
tensors (they become the graph's static outputs, overwritten by the next replay of the same key).
"""

from __future__ import annotations

import gc
import warnings
from typing import Any, Callable, Hashable

import torch
import warp as wp

__all__ = ["StepGraphs"]


class StepGraphs:
    """Capture-on-second-use graphs of ``body(actions, *key)``, keyed by host flags.

    The first call with a new key runs ``body`` eagerly (warm-up: lazy initializations happen outside the
    capture); the second captures it and replays; later calls only replay. If a capture fails the object
    disables itself, warns once, and every later call runs eagerly (``enabled`` turns False).

    Args:
        body: ``body(actions, *key) -> Any`` (the step's outputs; tensors in it are the graph's outputs).
        actions_like: Tensor shaped like the actions [N, A]; a static input copy is allocated from it.
        warp_device: Warp CUDA device of the simulation (its stream is torch's current stream).
        inline: Context-manager factory that makes the physics issue raw kernels (``PhysicsCore.inline_launches``).
        generator: torch CUDA generator the body draws from (registered with every graph), or None.
    """

    def __init__(self, body: Callable[..., Any], actions_like: torch.Tensor, warp_device, inline: Callable,
                 generator: torch.Generator | None):
        self.body = body
        self.inline = inline
        self.generator = generator
        self.warp_device = wp.get_device(warp_device)
        self.actions = torch.zeros_like(actions_like)
        """Static action input [N, A]; ``run`` copies the caller's actions here before a replay."""
        self.enabled = True
        self.graphs: dict[Hashable, torch.cuda.CUDAGraph] = {}
        self.outputs: dict[Hashable, Any] = {}
        self._seen: set[Hashable] = set()
        self._pool = None
        self.replays = 0
        """Number of graph replays so far (eager warm-up calls are not counted)."""

    def run(self, key: tuple, actions: torch.Tensor) -> tuple[Any, bool]:
        """One step with host flags ``key``; returns (body outputs, replayed?)."""
        if not self.enabled:
            return self.body(actions, *key), False
        if key not in self.graphs:
            if key not in self._seen:
                self._seen.add(key)
                return self.body(actions, *key), False
            if not self._capture(key):
                return self.body(actions, *key), False
        self.actions.copy_(actions)
        self.graphs[key].replay()
        self.replays += 1
        return self.outputs[key], True

    def _capture(self, key: tuple) -> bool:
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()  # a collected cycle may unload a CUDA module mid-capture, which invalidates the capture
        try:
            graph = torch.cuda.CUDAGraph()
            if self.generator is not None:
                graph.register_generator_state(self.generator)
            stream = torch.cuda.current_stream()
            wstream = self.warp_device.stream
            if stream.cuda_stream != wstream.cuda_stream:
                raise RuntimeError("torch's current stream is not the simulation's Warp stream")
            with (wp.ScopedStream(wstream, sync_enter=False, sync_exit=False),
                  torch.cuda.graph(graph, pool=self._pool, stream=stream, capture_error_mode="thread_local"),
                  wp.ScopedCapture(stream=wstream, external=True, capture_mode=wp.CaptureMode.THREAD_LOCAL),
                  self.inline()):
                out = self.body(self.actions, *key)
        except Exception as exc:  # capture is an optimization: fall back to the eager step, loudly
            self.enabled = False
            warnings.warn(f"whole-step CUDA graph capture failed ({type(exc).__name__}: {exc}); "
                          "the env steps eagerly from now on", RuntimeWarning, stacklevel=3)
            return False
        finally:
            if gc_was_enabled:
                gc.enable()
        self._pool = graph.pool()
        self.graphs[key] = graph
        self.outputs[key] = out
        return True
