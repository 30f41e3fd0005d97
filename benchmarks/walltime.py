"""Training wall time as a user gets it: README's commands, timed from launch to exit, on JAX's default device.

    python -m benchmarks.walltime                                  # README's flat and gap commands, their size
    python -m benchmarks.walltime --commands quickstart flat --num_envs 32 --num_timesteps 6e4 \\
        --flat_args "--eval_episodes 8 --eval_seconds 2" --out results/walltime_cpu

Each command runs ``--launches`` times (default 2) as its own process, into a fresh ``--out`` directory, with
``CPGRL_JAX_CACHE`` pointing at one compilation cache per command: a fresh one unless ``--cache`` names one, so
the first launch compiles (cold) and the second one reads what the first wrote (warm). The commands:

* ``quickstart``: ``python -m experiments.quickstart`` (its own size unless --num_envs / --num_timesteps);
* ``flat``: README's ``python -m experiments.train_flat --gait trot --coupling_strength 5 --speed 0.3 1.0
  --num_envs 4096 --num_timesteps 4e7``;
* ``gap``: README's ``python -m experiments.train_gap --num_envs 4096 --robot a1 --obs heightmap --viability high
  --num_timesteps 1.83e8 --full_range_timesteps 7.2e7``; --num_timesteps splits over the two phases as README's.

The child process (``--child``) runs the command's ``main`` unchanged and times, from outside it: brax's
evaluations (the evaluator's construction and every ``run_evaluation``, compilation included), every checkpoint
and policy save (``training.checkpoint.save_step`` / ``save_checkpoint``), each progress report (``train``'s
``policy_params_fn``), the ``train`` calls, and XLA's compilations and persistent-cache hits (``jax.monitoring``).
Columns of the one table (``walltime.md``, ``walltime.json``):

* first_update_s: launch to the end of the first PPO update, = first_report_s minus the rest of the first
  report's updates at the steady training rate (exact when a report is one update);
* first_report_s: launch to the first progress report after training began;
* steady_samples_per_s: samples between the first and the last report of the first ``train`` call over the
  wall time between them (evaluations and checkpoints included: the rate of the progress line);
* train_samples_per_s: the same without the evaluation and checkpoint time in between;
* eval_s / ckpt_s, evals / ckpts: time in (count of) evaluations (the evaluator's construction included) and
  saves during the ``train`` calls;
  share_pct: (eval_s + ckpt_s) / the ``train`` calls' wall time;
* compile_s / compiles / cache_hits: XLA backend compilations of the process, persistent-cache loads included
  (JAX's backend-compile event: s, count), and the cache hits among them; eval_compiles: those of brax's eval
  unroll (1 when it compiles once);
* post_train_s: after the last ``train`` call (the script's own evaluation, plots); total_s: launch to exit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import pathlib
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

REPO = pathlib.Path(__file__).resolve().parents[1]
COMMANDS = ("quickstart", "flat", "gap")
FLAT_README = ("--gait", "trot", "--coupling_strength", "5", "--speed", "0.3", "1.0")
FLAT_SAMPLES = 4e7
GAP_README = ("--robot", "a1", "--obs", "heightmap", "--viability", "high")
GAP_SAMPLES = (1.83e8, 7.2e7)
"""README's gap command: curriculum phase, whole-range phase (samples)."""
README_NUM_ENVS = 4096
COLUMNS = ("command", "launch", "first_update_s", "first_report_s", "steady_samples_per_s", "train_samples_per_s",
           "eval_s", "evals", "ckpt_s", "ckpts", "share_pct", "compile_s", "compiles", "cache_hits",
           "eval_compiles", "post_train_s", "total_s", "exit")
_BACKEND_COMPILE = "/jax/core/compile/backend_compile_duration"
_CACHE_HIT = "/jax/compilation_cache/cache_hits"
_EVAL_UNROLL = "generate_eval_unroll"


# --------------------------------------------------------------------------
# The child: one command, instrumented from outside.
# --------------------------------------------------------------------------


def _timed(record: list, fn: Callable, depth: list[int] | None = None) -> Callable:
    """``fn`` appending (start unix, seconds) to ``record`` per call (outermost calls only when ``depth``)."""

    def wrapper(*args, **kwargs):
        if depth is not None and depth[0]:
            return fn(*args, **kwargs)
        if depth is not None:
            depth[0] += 1
        t0 = time.time()
        try:
            return fn(*args, **kwargs)
        finally:
            record.append((t0, time.time() - t0))
            if depth is not None:
                depth[0] -= 1

    return wrapper


def _instrument(record: dict[str, Any]) -> None:
    """Installs the timers of the module docstring, writing into ``record``."""
    import importlib

    from jax import monitoring

    def on_duration(event: str, duration: float, **kwargs) -> None:
        if event == _BACKEND_COMPILE:
            record["compiles"].append((str(kwargs.get("fun_name", "")), duration))

    def on_event(event: str, **_) -> None:
        if event == _CACHE_HIT:
            record["cache_hits"] += 1

    monitoring.register_event_duration_secs_listener(on_duration)
    monitoring.register_event_listener(on_event)

    from brax.training import acting

    train_module = importlib.import_module("cpgrl_jax.training.train")
    ckpt = importlib.import_module("cpgrl_jax.training.checkpoint")
    base = acting.Evaluator.__mro__[-2]  # brax's own class (cpgrl's evaluators subclass it)
    base.__init__ = _timed(record["eval_inits"], base.__init__)
    base.run_evaluation = _timed(record["evals"], base.run_evaluation)
    depth = [0]
    ckpt.save_step = _timed(record["ckpts"], ckpt.save_step, depth)
    ckpt.save_checkpoint = _timed(record["ckpts"], ckpt.save_checkpoint, depth)
    on_params = train_module._Session.on_params  # pylint: disable=protected-access

    def timed_on_params(self, step, *args):
        if int(step) > 0 and _process_index() == 0:
            record["reports"].append((time.time(), self.start.step + int(step), len(record["train_calls"])))
        return on_params(self, step, *args)

    train_module._Session.on_params = timed_on_params  # pylint: disable=protected-access
    train = train_module.train

    def timed_train(env, ppo_cfg, *args, **kwargs):
        t0 = time.time()
        call = {"start": t0, "samples_per_update": ppo_cfg.samples_per_update, "num_envs": ppo_cfg.num_envs}
        try:
            result = train(env, ppo_cfg, *args, **kwargs)
            call.update(num_samples=result.num_samples, start_step=result.start_step, complete=result.complete)
            return result
        finally:
            call["end"] = time.time()
            record["train_calls"].append(call)

    train_module.train = timed_train


def _process_index() -> int:
    import jax

    return jax.process_index()


def child(result_path: str, module: str, argv: Sequence[str]) -> int:
    """Runs ``python -m module *argv`` in this process under the timers; writes the record as JSON."""
    import runpy

    record: dict[str, Any] = {"child_start": time.time(), "module": module, "argv": list(argv), "compiles": [],
                              "cache_hits": 0, "eval_inits": [], "evals": [], "ckpts": [], "reports": [],
                              "train_calls": []}
    _instrument(record)
    sys.argv = [module, *argv]
    code: Any = 0
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code
    import jax

    record.update(child_end=time.time(), exit=code if isinstance(code, int) else 1,
                  device=jax.devices()[0].device_kind, platform=jax.devices()[0].platform, jax=jax.__version__,
                  cache_dir=jax.config.jax_compilation_cache_dir)
    pathlib.Path(result_path).write_text(json.dumps(record, indent=1) + "\n")
    return 0


# --------------------------------------------------------------------------
# The parent: commands, launches, the table.
# --------------------------------------------------------------------------


def command_argv(name: str, out: pathlib.Path, num_envs: int | None, num_timesteps: float | None,
                 extra: Sequence[str]) -> list[str]:
    """``python -m`` module and arguments of a README command at the given size, into ``out``."""
    if name == "quickstart":
        size = ([] if num_envs is None else ["--num_envs", str(num_envs)]) + \
               ([] if num_timesteps is None else ["--num_timesteps", f"{num_timesteps:g}"])
        return ["experiments.quickstart", *size, "--out", str(out), *extra]
    envs = ["--num_envs", str(num_envs or README_NUM_ENVS)]
    if name == "flat":
        samples = FLAT_SAMPLES if num_timesteps is None else num_timesteps
        return ["experiments.train_flat", *FLAT_README, *envs, "--num_timesteps", f"{samples:g}", "--out", str(out),
                *extra]
    total = sum(GAP_SAMPLES)
    scale = 1.0 if num_timesteps is None else num_timesteps / total
    first, second = (s * scale for s in GAP_SAMPLES)
    return ["experiments.train_gap", *envs, *GAP_README, "--num_timesteps", f"{first:.4g}",
            "--full_range_timesteps", f"{second:.4g}", "--out", str(out), *extra]


def _between(items: Sequence[Sequence[float]], start: float, end: float) -> list[float]:
    """Durations of the (start unix, seconds) items that began in [start, end)."""
    return [d for t, d in items if start <= t < end]


def summarize(record: dict[str, Any], t_launch: float, t_exit: float) -> dict[str, Any]:
    """One table row from a child's record and the parent's launch / exit times (unix s)."""
    row: dict[str, Any] = {"exit": record.get("exit", "-"), "total_s": t_exit - t_launch}
    calls = record["train_calls"]
    compiles = record["compiles"]
    row.update(compile_s=sum(d for _, d in compiles), compiles=len(compiles), cache_hits=record["cache_hits"],
               eval_compiles=sum(1 for name, _ in compiles if _EVAL_UNROLL in name))
    if not calls:
        return row
    train_s = sum(c["end"] - c["start"] for c in calls)
    evals = [d for c in calls for d in _between(record["evals"], c["start"], c["end"])]
    inits = [d for c in calls for d in _between(record.get("eval_inits", []), c["start"], c["end"])]
    ckpts = [d for c in calls for d in _between(record["ckpts"], c["start"], c["end"])]
    row.update(eval_s=sum(evals) + sum(inits), evals=len(evals), ckpt_s=sum(ckpts), ckpts=len(ckpts),
               share_pct=100.0 * (sum(evals) + sum(inits) + sum(ckpts)) / train_s,
               post_train_s=record["child_end"] - calls[-1]["end"])
    reports = [r for r in record["reports"] if r[2] == 0]  # the first train call's
    if not reports:
        return row
    first_t, first_step, _ = reports[0]
    row["first_report_s"] = first_t - t_launch
    if len(reports) >= 2:
        last_t, last_step, _ = reports[-1]
        side = sum(sum(_between(record.get(k, []), first_t, last_t)) for k in ("eval_inits", "evals", "ckpts"))
        row["steady_samples_per_s"] = (last_step - first_step) / (last_t - first_t)
        train_rate = (last_step - first_step) / max(last_t - first_t - side, 1e-9)
        row["train_samples_per_s"] = train_rate
        start_step = calls[0].get("start_step", 0)
        rest = max(first_step - start_step - calls[0]["samples_per_update"], 0)
        row["first_update_s"] = row["first_report_s"] - rest / train_rate
    return row


def _fmt(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"
    return str(value)


def markdown(header: dict[str, Any], rows: Sequence[dict[str, Any]]) -> str:
    lines = [f"## Wall time of README's commands on {header['device']} ({header['platform']}; jax {header['jax']})",
             "", *[f"- `{r['command']}` launch {r['launch']}: `{r['argv']}`" for r in rows], "",
             "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Launch:
    """One timed launch: the command's name, its argv (after ``python -m``), its cache and run directories."""

    command: str
    number: int
    argv: tuple[str, ...]
    cache: pathlib.Path
    log: pathlib.Path


def run_launch(launch: Launch, record_path: pathlib.Path) -> dict[str, Any]:
    """Runs one launch in a child process; returns its table row."""
    env = {**os.environ, "CPGRL_JAX_CACHE": str(launch.cache),
           "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    cold = not launch.cache.is_dir() or not any(launch.cache.iterdir())
    t_launch = time.time()
    with launch.log.open("w") as log:
        subprocess.run([sys.executable, "-m", "benchmarks.walltime", "--child", str(record_path), *launch.argv],
                       cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT, check=False)
    t_exit = time.time()
    record = json.loads(record_path.read_text()) if record_path.is_file() else {"exit": "no record",
                                                                                "train_calls": [], "compiles": [],
                                                                                "cache_hits": 0}
    row = {"command": launch.command, "launch": f"{launch.number} ({'cold' if cold else 'warm'} cache)",
           "argv": shlex.join(["python", "-m", *launch.argv])}
    row.update(summarize(record, t_launch, t_exit))
    for key in ("device", "platform", "jax"):
        row[key] = record.get(key)
    return row


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--child"]:
        return child(argv[1], argv[2], argv[3:])
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--commands", nargs="+", choices=COMMANDS, default=["flat", "gap"])
    parser.add_argument("--num_envs", type=int, default=None, help=f"default: README's {README_NUM_ENVS} "
                        "(the quickstart's own 32)")
    parser.add_argument("--num_timesteps", type=float, default=None,
                        help="samples per command (gap: both phases, split as README's); default README's")
    parser.add_argument("--launches", type=int, default=2, help="launches per command (the first one cold)")
    parser.add_argument("--cache", default=None, help="compilation cache of every launch (default: a fresh one "
                                                      "per command)")
    for name in COMMANDS:
        parser.add_argument(f"--{name}_args", default="", help=f"more arguments of the {name} command (one string)")
    parser.add_argument("--out", default="results/walltime")
    args = parser.parse_args(argv)
    if args.launches < 1:
        parser.error(f"--launches must be >= 1, got {args.launches}")
    out = pathlib.Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="walltime-"))
    try:
        for name in args.commands:
            cache = pathlib.Path(args.cache).resolve() if args.cache else scratch / f"cache_{name}"
            for number in range(1, args.launches + 1):
                run_dir = scratch / f"{name}_{number}"
                launch = Launch(command=name, number=number, cache=cache, log=out / f"{name}_{number}.log",
                                argv=tuple(command_argv(name, run_dir, args.num_envs, args.num_timesteps,
                                                        shlex.split(getattr(args, f"{name}_args")))))
                print(f"[walltime] {shlex.join(launch.argv)}", flush=True)
                rows.append(run_launch(launch, out / f"{name}_{number}.json"))
                print(f"[walltime] {json.dumps({k: rows[-1].get(k) for k in COLUMNS})}", flush=True)
                header = {k: rows[-1].get(k) or "?" for k in ("device", "platform", "jax")}
                (out / "walltime.json").write_text(json.dumps({**header, "rows": rows}, indent=1) + "\n")
                (out / "walltime.md").write_text(markdown(header, rows))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print((out / "walltime.md").read_text(), flush=True)
    return 0 if all(r.get("exit") == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
