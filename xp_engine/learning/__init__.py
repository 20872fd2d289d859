"""Learning stage: the only package that imports rsl_rl (configs, runners, atomic checkpoints, export)."""
