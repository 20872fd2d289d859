"""Whole-step CUDA graphs: the env's policy step replayed as two torch graphs around the physics graph.

The eager step issues a few hundred small torch kernels; on a GPU their launch cost rivals the physics.
``StepGraphs`` splits the step into ``pre`` (action processing, up to the joint targets), ``mid`` (the physics:
``PhysicsCore.step``, itself one Warp graph) and ``post`` (contacts, kernels, rewards, masked resets,
observations). ``pre`` and ``post`` are captured once per combination of host-side flags (``key``, e.g.
(push_now, heading_refresh)) and replayed; ``mid`` is launched between them. A step is three graph launches.

Why not one graph: the MuJoCo solver's iteration loop is a CUDA conditional node (``wp.capture_while``), which
pauses and resumes the stream capture. Inside a torch capture that resume starts a new capture id, after which
torch no longer routes allocations to the graph's pool. The physics keeps its own graph, with its early exit.

Each capture runs under ``torch.cuda.graph`` (private memory pool shared by all graphs, graph-safe RNG for the
env's generator) with Warp told that the stream is already capturing (``wp.ScopedCapture(external=True)``, for
the Warp kernels of ``post``) and the physics core issuing its kernels inline (its reset graph cannot be launched
into a capturing stream).

Rules ``pre``/``post`` follow (the env's step does): no host synchronization, no host-to-device copies, every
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
    """Capture-on-second-use graphs of ``pre(actions, *key)`` and ``post(*key)``, with ``mid()`` between.

    The first call with a new key runs eagerly (warm-up: lazy initializations happen outside the capture); the
    second captures and replays; later calls only replay. If the capture cannot start (no CUDA, a stream
    mismatch) the object disables itself, warns once, and every later call runs eagerly (``enabled`` turns
    False). A failure after a capture has begun raises: the generator and the allocator may be left in capture
    mode, so stepping on eagerly would not be safe (set ``EnvCfg.capture_step=False`` instead).

    Args:
        pre: ``pre(actions, *key) -> None``: the device work before the physics.
        mid: ``mid() -> None``: the physics step (launched between the two graphs, never captured here).
        post: ``post(*key) -> Any``: the device work after the physics; its tensors are the step's outputs.
        actions_like: Tensor shaped like the actions [N, A]; a static input copy is allocated from it.
        warp_device: Warp CUDA device of the simulation (its stream is torch's current stream).
        inline: Context-manager factory that makes the physics issue raw kernels (``PhysicsCore.inline_launches``).
        generator: torch CUDA generator the step draws from (registered with every graph), or None.
    """

    def __init__(self, pre: Callable[..., None], mid: Callable[[], None], post: Callable[..., Any],
                 actions_like: torch.Tensor, warp_device, inline: Callable, generator: torch.Generator | None):
        self.pre, self.mid, self.post = pre, mid, post
        self.inline = inline
        self.generator = generator
        self.warp_device = wp.get_device(warp_device)
        self.actions = torch.zeros_like(actions_like)
        """Static action input [N, A]; ``run`` copies the caller's actions here before a replay."""
        self.enabled = True
        self.graphs: dict[Hashable, tuple[torch.cuda.CUDAGraph, torch.cuda.CUDAGraph]] = {}
        self.outputs: dict[Hashable, Any] = {}
        self._warp_graphs: dict[Hashable, tuple] = {}
        """Warp's records of each capture: they keep the captured kernels' modules loaded."""
        self._seen: set[Hashable] = set()
        self._pool = None
        self.replays = 0
        """Number of graph replays so far (eager warm-up calls are not counted)."""

    def eager(self, actions: torch.Tensor, key: tuple) -> Any:
        """One step without graphs."""
        self.pre(actions, *key)
        self.mid()
        return self.post(*key)

    def run(self, key: tuple, actions: torch.Tensor) -> tuple[Any, bool]:
        """One step with host flags ``key``; returns (outputs of ``post``, replayed?)."""
        if not self.enabled:
            return self.eager(actions, key), False
        if key not in self.graphs:
            if key not in self._seen:
                self._seen.add(key)
                return self.eager(actions, key), False
            if not self._capture(key):
                return self.eager(actions, key), False
        g_pre, g_post = self.graphs[key]
        self.actions.copy_(actions)
        g_pre.replay()
        self.mid()
        g_post.replay()
        self.replays += 1
        return self.outputs[key], True

    def _capture(self, key: tuple) -> bool:
        try:  # everything that can fail before a capture begins: fall back to eager steps, loudly
            stream = torch.cuda.current_stream()
            wstream = self.warp_device.stream
            if stream.cuda_stream != wstream.cuda_stream:
                raise RuntimeError("torch's current stream is not the simulation's Warp stream")
            g_pre, g_post = torch.cuda.CUDAGraph(), torch.cuda.CUDAGraph()
            if self.generator is not None:
                g_pre.register_generator_state(self.generator)
                g_post.register_generator_state(self.generator)
        except Exception as exc:
            self.enabled = False
            warnings.warn(f"whole-step CUDA graph capture failed ({type(exc).__name__}: {exc}); "
                          "the env steps eagerly from now on", RuntimeWarning, stacklevel=3)
            return False
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()  # a collected cycle may unload a CUDA module mid-capture, which invalidates the capture
        try:
            w_pre = self._capture_one(g_pre, stream, wstream, lambda: self.pre(self.actions, *key))
            self._pool = g_pre.pool()
            out: list = []
            w_post = self._capture_one(g_post, stream, wstream, lambda: out.append(self.post(*key)))
        except Exception as exc:
            raise RuntimeError(f"whole-step CUDA graph capture failed after it began ({type(exc).__name__}: {exc}); "
                               "build the env with EnvCfg(capture_step=False) to step eagerly") from exc
        finally:
            if gc_was_enabled:
                gc.enable()
        self.graphs[key] = (g_pre, g_post)
        self._warp_graphs[key] = (w_pre, w_post)
        self.outputs[key] = out[0]
        return True

    def _capture_one(self, graph: torch.cuda.CUDAGraph, stream, wstream, fn: Callable[[], None]):
        with (wp.ScopedStream(wstream, sync_enter=False, sync_exit=False),
              torch.cuda.graph(graph, pool=self._pool, stream=stream, capture_error_mode="thread_local"),
              wp.ScopedCapture(stream=wstream, external=True, capture_mode=wp.CaptureMode.THREAD_LOCAL) as wcap,
              self.inline()):
            fn()
        return wcap.graph
