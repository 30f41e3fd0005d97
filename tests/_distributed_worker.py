"""One process of a multi-process (`jax.distributed`) toy PPO run, for test_scale.py.

Run two of these on one machine (CPU, gloo collectives), one per process id:

  python tests/_distributed_worker.py --coordinator 127.0.0.1:PORT \
      --num_processes 2 --process_id 0 --run_dir RUN [--resume] [--num_timesteps N]

Each process trains the toy `PointMass` env with `cpgrl_jax.training.train` on
its local CPU device(s) and prints one JSON line prefixed `RESULT ` (process id,
device counts, samples, final reward, whether it resumed).
"""

import argparse
import dataclasses
import faulthandler
import json
import logging
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from experiments import common  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--coordinator", required=True)
    parser.add_argument("--num_processes", type=int, required=True)
    parser.add_argument("--process_id", type=int, required=True)
    parser.add_argument("--run_dir", required=True)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--num_timesteps", type=int, default=None)
    parser.add_argument("--hang_dump_s", type=float, default=0.0,
                        help="dump all stacks to stderr after this many seconds (0: never)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    if args.hang_dump_s > 0:
        faulthandler.dump_traceback_later(args.hang_dump_s, exit=True)
    common.init_distributed(args)

    import jax  # pylint: disable=import-outside-toplevel
    import numpy as np  # pylint: disable=import-outside-toplevel

    from cpgrl_jax.training.train import train  # pylint: disable=import-outside-toplevel
    from toy_env import TINY, PointMass  # pylint: disable=import-outside-toplevel

    cfg = TINY
    if args.num_timesteps is not None:
        cfg = dataclasses.replace(TINY, num_timesteps=args.num_timesteps)
    try:
        result = train(PointMass(), cfg, args.run_dir, resume=args.resume, progress=False,
                       env_name="point_mass")
    except ValueError as err:
        print(f"ERROR {err}", flush=True)
        return 2
    policy_sum = float(sum(float(np.sum(x)) for x in jax.tree.leaves(result.params[1])))
    reward = result.final_metrics.get("eval/episode_reward", math.nan)
    print("RESULT " + json.dumps({
        "process_index": jax.process_index(), "process_count": jax.process_count(),
        "device_count": jax.device_count(), "local_device_count": jax.local_device_count(),
        "num_samples": result.num_samples, "start_step": result.start_step,
        "reward": reward, "resumed_from": str(result.resumed_from) if result.resumed_from else None,
        "policy_param_sum": policy_sum,
        "params_finite": bool(all(bool(jax.numpy.all(jax.numpy.isfinite(x)))
                                  for x in jax.tree.leaves(result.params))),
    }), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
