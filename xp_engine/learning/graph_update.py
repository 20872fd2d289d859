"""The teacher's PPO minibatch step replayed as a CUDA graph (``PPOCfg.graph_update``).

At the teacher's layer widths one minibatch step (forward of actor, critic and encoders, backward, three fused
Adam steps, clipping, the adaptive learning rate) is a few hundred small kernels, and the update is bound by
launching them. ``GraphedUpdate`` captures ``ROAPPO._minibatch_step`` once per kind of iteration (history or
privileged) on static minibatch buffers and replays it for every minibatch:

- at the start of an update the rollout (observation groups, actions, values, returns, log-probabilities,
  advantages, the old action distribution) is copied into persistent flat buffers;
- per minibatch the permutation's slice is copied into a static index tensor; the graph gathers the minibatch
  from the flat buffers, runs the step, and leaves its 7 logged values in a static output that is summed on the
  device;
- the first use of each kind warms up with three eager steps on a side stream (real gradient steps on the first
  minibatches, as the eager update would take), then captures; a capture that fails falls back to the
  eager step for the rest of the run, with a warning (``failed`` holds the error).

Requirements met by ``ROAPPO``: no host read inside the step (learning rate and ROA coefficient are device
tensors), fused Adam with ``capturable=True``, gradients zeroed in place, normalizer statistics updated in place.
One GPU only (the multi-GPU collectives stay eager).
"""

from __future__ import annotations

import warnings

import torch
from tensordict import TensorDict

WARMUP_STEPS = 3


class GraphedUpdate:
    """CUDA-graph replay of ``alg._minibatch_step`` over the minibatches of one update (module doc)."""

    def __init__(self, alg, use_graphs: bool = True):
        self.alg = alg
        self.use_graphs = use_graphs
        """False: run the same staged steps eagerly (CPU tests of everything but the capture)."""
        self.graphs: dict[bool, torch.cuda.CUDAGraph] = {}
        self.outputs: dict[bool, torch.Tensor] = {}
        self.flat: dict | None = None
        self.replays = 0
        self.failed: str | None = None
        """The capture error, where a capture failed and the update fell back to eager steps."""

    def _stage_rollout(self) -> None:
        """Copy the rollout into persistent flat buffers (allocated on the first update)."""
        st = self.alg.storage
        src = {"obs": {k: v.flatten(0, 1) for k, v in st.observations.items()}, "actions": st.actions.flatten(0, 1),
               "values": st.values.flatten(0, 1), "returns": st.returns.flatten(0, 1),
               "log_prob": st.actions_log_prob.flatten(0, 1), "advantages": st.advantages.flatten(0, 1),
               "dist": [p.flatten(0, 1) for p in st.distribution_params]}
        if self.flat is None:
            self.flat = {"obs": {k: torch.empty_like(v) for k, v in src["obs"].items()},
                         **{k: torch.empty_like(src[k]) for k in ("actions", "values", "returns", "log_prob",
                                                                   "advantages")},
                         "dist": [torch.empty_like(p) for p in src["dist"]]}
            total = src["actions"].shape[0]
            mb = total // self.alg.num_mini_batches
            self.mini_batch_size = mb
            self.index = torch.zeros(mb, dtype=torch.long, device=src["actions"].device)
        for k, v in src["obs"].items():
            self.flat["obs"][k].copy_(v)
        for k in ("actions", "values", "returns", "log_prob", "advantages"):
            self.flat[k].copy_(src[k])
        for dst, p in zip(self.flat["dist"], src["dist"]):
            dst.copy_(p)

    def _step(self, train_hist: bool, set_to_none: bool) -> torch.Tensor:
        f, idx = self.flat, self.index
        obs = TensorDict({k: v.index_select(0, idx) for k, v in f["obs"].items()}, batch_size=[idx.shape[0]])
        old = tuple(p.index_select(0, idx) for p in f["dist"])
        return self.alg._minibatch_step(obs, f["actions"].index_select(0, idx), f["values"].index_select(0, idx),
                                        f["returns"].index_select(0, idx), f["log_prob"].index_select(0, idx),
                                        f["advantages"].index_select(0, idx), old, train_hist,
                                        set_to_none=set_to_none)

    def run(self, train_hist: bool) -> tuple[torch.Tensor, int]:
        """All minibatch steps of one update; returns (sum of the logged values [7], number of steps)."""
        alg = self.alg
        self._stage_rollout()
        mb, n_mb = self.mini_batch_size, alg.num_mini_batches
        perm = torch.randperm(n_mb * mb, device=self.index.device)
        sums = torch.zeros(7, device=self.index.device)
        steps = [(e, i) for e in range(alg.num_learning_epochs) for i in range(n_mb)]
        k = 0
        if not self.use_graphs:
            for _, i in steps:
                self.index.copy_(perm[i * mb:(i + 1) * mb])
                sums += self._step(train_hist, set_to_none=True)
            return sums, len(steps)
        if train_hist not in self.graphs:
            side = torch.cuda.Stream()
            side.wait_stream(torch.cuda.current_stream())
            with torch.cuda.stream(side):
                for _ in range(min(WARMUP_STEPS, len(steps))):
                    _, i = steps[k]
                    self.index.copy_(perm[i * mb:(i + 1) * mb])
                    sums += self._step(train_hist, set_to_none=False)
                    k += 1
            torch.cuda.current_stream().wait_stream(side)
            try:
                graph = torch.cuda.CUDAGraph()
                with torch.cuda.graph(graph):
                    self.outputs[train_hist] = self._step(train_hist, set_to_none=False)
            except RuntimeError as err:  # a failed capture: the run goes on with the eager update
                warnings.warn(f"graph_update: CUDA-graph capture of the minibatch step failed ({err}); "
                              "the update runs eagerly from here on", RuntimeWarning, stacklevel=2)
                self.use_graphs = False
                self.failed = str(err)
                for _, i in steps[k:]:
                    self.index.copy_(perm[i * mb:(i + 1) * mb])
                    sums += self._step(train_hist, set_to_none=True)
                return sums, len(steps)
            self.graphs[train_hist] = graph
        graph, out = self.graphs[train_hist], self.outputs[train_hist]
        for _, i in steps[k:]:
            self.index.copy_(perm[i * mb:(i + 1) * mb])
            graph.replay()
            sums += out
            self.replays += 1
        return sums, len(steps)
