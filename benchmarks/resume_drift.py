"""How far a resumed run ends from the uninterrupted one (docs/RELIABILITY.md, "Resume").

    python -m benchmarks.resume_drift                 # the tests' point-mass env, a few minutes on a 2-core CPU
    python -m benchmarks.resume_drift --env flat      # the Go1 flat env at 8 envs (compiles MJX: slower)

Trains four runs of the same config into --out and compares their final policy parameters with run A's:

* A: uninterrupted, seed S;
* B: the same, stopped after interval K and resumed (optimizer state restored, as `train` does);
* C: like B, but resumed from a checkpoint whose optimizer state is hidden (how resumes were before the
  optimizer state was saved: Adam and the adaptive learning rate restart);
* D: uninterrupted, seed S + 1: the scale of run-to-run variation.

For each: the relative L2 distance of the policy parameters to A's, the training KL and learning rate of the
first report after the resume, and the last evaluation's reward. Writes resume_drift.json and prints a table.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import pathlib
import shutil
import sys

import numpy as np


def _env_and_config(name: str, timesteps: int, evals: int):
    from cpgrl_jax.training import presets

    if name == "toy":
        sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
        from toy_env import TINY, PointMass  # pylint: disable=import-outside-toplevel

        cfg = dataclasses.replace(TINY, learning_rate_schedule="ADAPTIVE_KL", log_training_metrics=False,
                                  num_timesteps=timesteps, num_evals=evals)
        return PointMass(), cfg, {"toy": 1}
    from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig  # pylint: disable=import-outside-toplevel

    env_cfg = FlatEnvConfig(episode_length=200)
    cfg = presets.scale_to_num_envs("isaacgym", 8, num_timesteps=timesteps, num_evals=evals, num_eval_envs=8,
                                    episode_length=200, policy_hidden_layer_sizes=(64, 64),
                                    value_hidden_layer_sizes=(64, 64))
    return FlatEnv(env_cfg), cfg, dataclasses.asdict(env_cfg)


def _policy_vector(path: pathlib.Path) -> np.ndarray:
    import jax

    from cpgrl_jax.training import checkpoint as ckpt

    params, _ = ckpt.load_checkpoint(path)
    return np.concatenate([np.ravel(np.asarray(x)) for x in jax.tree.leaves(params[1])])


def _first_report_after(run_dir: pathlib.Path, step: int) -> dict:
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if float(r["step"]) > step and r.get("training/kl_mean")]
    row = rows[0]
    return {"kl": float(row["training/kl_mean"]), "learning_rate": float(row["training/learning_rate"])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", choices=("toy", "flat"), default="toy")
    parser.add_argument("--num_timesteps", type=int, default=None, help="default: toy 3200, flat 19200")
    parser.add_argument("--num_evals", type=int, default=11)
    parser.add_argument("--stop_after", type=int, default=4, help="interval K after which B and C stop")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="runs/resume_drift")
    args = parser.parse_args(argv)

    from experiments import common

    common.setup()
    import importlib

    from cpgrl_jax.training import checkpoint as ckpt

    train_module = importlib.import_module("cpgrl_jax.training.train")
    timesteps = args.num_timesteps or (3200 if args.env == "toy" else 19200)
    env, cfg, env_config = _env_and_config(args.env, timesteps, args.num_evals)
    out = pathlib.Path(args.out)
    shutil.rmtree(out, ignore_errors=True)

    def run(name, seed, resume=False):
        return train_module.train(env, dataclasses.replace(cfg, seed=seed), out / name, resume=resume,
                                  env_name=env.env_name if hasattr(env, "env_name") else "toy",
                                  env_config=env_config, progress=False, keep_checkpoints=100)

    a = run("A", args.seed)
    steps = [int(p.name) for p in a.checkpoint_paths]
    stop = steps[args.stop_after - 1]
    for name, hide in (("B", False), ("C", True)):
        shutil.copytree(out / "A", out / name)
        for path in ckpt.list_checkpoints(out / name):
            if int(path.name) > stop:
                shutil.rmtree(path)
        shutil.rmtree(out / name / "policy")
        if hide:  # a checkpoint as they were before the optimizer state was saved
            meta_path = out / name / "checkpoints" / str(stop) / ckpt.METADATA_FILE
            meta = json.loads(meta_path.read_text())
            meta.update(optimizer_sha256="", optimizer_treedef="")
            meta_path.write_text(json.dumps(meta))
        run(name, args.seed, resume=True)
    run("D", args.seed + 1)
    reference = _policy_vector(out / "A" / "policy")
    rows = []
    for name in "ABCD":
        vector = _policy_vector(out / name / "policy")
        with open(out / name / "metrics.csv", newline="") as f:
            last = list(csv.DictReader(f))[-1]
        rows.append({"run": name, "relative_l2_to_A": float(np.linalg.norm(vector - reference) / np.linalg.norm(reference)),
                     "max_abs_to_A": float(np.max(np.abs(vector - reference))),
                     **{f"first_report_after_{stop}_{k}": v for k, v in _first_report_after(out / name, stop).items()},
                     "final_eval_reward": float(last["eval/episode_reward"])})
    common.write_json({"env": args.env, "num_timesteps": timesteps, "num_evals": args.num_evals, "stop_after_step": stop,
                       "seed": args.seed, "rows": rows}, out / "resume_drift.json")
    for r in rows:
        print(" | ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
