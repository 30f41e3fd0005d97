"""Export a policy to ONNX: its deterministic action, the observation normaliser included.

Examples:
  python -m experiments.export --policy a1_gap_heightmap --onnx a1_gap_heightmap.onnx
  python -m experiments.export --policy runs/flat_go1_trot/policy --onnx trot.onnx

--policy takes a shipped policy's name (``cpgrl_jax.pretrained``) or a checkpoint directory. The model takes
``obs`` (batch, obs_size) float32, the env's raw observation, and returns ``action`` (batch, action_size), the
mode of the policy's action distribution (``cpgrl_jax.export`` says how the graph is built). With onnxruntime
installed (``pip install "cpgrl-jax[export]"``) the export is checked against the JAX policy on random
observations; a difference above 1e-5 (times the largest |action| where that exceeds 1: float32 rounding
scales with the values) is an error (exit status 1).
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import sys

from experiments import common

_LOG = logging.getLogger("export")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True, help="shipped policy name or checkpoint directory")
    parser.add_argument("--onnx", required=True, metavar="OUT.onnx", help="where to write the model")
    parser.add_argument("--check_obs", type=int, default=256,
                        help="random observations the export is checked on (0: no check)")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    common.setup()
    from cpgrl_jax import export

    if importlib.util.find_spec("onnx") is None:
        return common.usage_error(ValueError('ONNX export needs the onnx package: pip install "cpgrl-jax[export]"'))
    try:
        path = export.to_onnx(args.policy, args.onnx)
    except common.USAGE_ERRORS as err:
        return common.usage_error(err)
    _LOG.info("wrote %s", path)
    if args.check_obs > 0:
        if importlib.util.find_spec("onnxruntime") is None:
            _LOG.warning("onnxruntime is not installed: the export is not checked (pip install onnxruntime)")
            return 0
        diff, largest = export.check(path, args.policy, num_obs=args.check_obs)
        _LOG.info("largest |ONNX - JAX| action difference on %d random observations: %.2e (largest |action| %.3g)",
                  args.check_obs, diff, largest)
        if not export.within_tolerance(diff, largest):
            print(f"error: the ONNX model's actions differ from the JAX policy's by {diff:.2e} "
                  f"(> {export.TOLERANCE:g} x max(1, {largest:.3g}))", file=sys.stderr)
            return 1
    print(f"ONNX model written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
