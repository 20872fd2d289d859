"""One rank of the 2-rank gloo training test (tests/test_distributed.py): trains the smoke task through the
training CLI's code path and prints a checksum of the actor parameters."""

import sys

from xp_engine import train


def main() -> int:
    log_dir = sys.argv[1]
    args = train.parse_args(["--task", "smoke", "--num-envs", "2", "--device", "cpu", "--max-iterations", "2",
                             "--log-dir", log_dir, "--run-name", "dist", "--no-export", "--seed", "5"])
    rc, runner = train.run_training(args)
    if rc != 0:
        return rc
    import torch

    params = torch.cat([p.detach().flatten() for p in runner.alg.get_policy().parameters()])
    levels = runner.env.terrain_levels.tolist()
    print(f"CHECKSUM rank={train.distributed_rank()[1]} sum={float(params.double().sum()):.10f} "
          f"first_obs={float(runner.env.obs_buf.double().sum()):.6f} levels={levels}", flush=True)
    torch.distributed.destroy_process_group()
    return 0


if __name__ == "__main__":
    sys.exit(main())
