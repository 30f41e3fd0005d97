"""When a training call evaluates and checkpoints: by wall time, at brax's progress reports.

brax's `ppo.train` hands control back to Python `PPOConfig.num_evals` times (its *reports*): after each
training epoch it calls `policy_params_fn`, runs its evaluator and calls `progress_fn`, and before the first
epoch it evaluates the untrained policy. brax evaluates and `train` checkpoints at every report; on a GPU
an evaluation (128 episodes of 1000 sequential steps) costs about as much as 2M training samples, so
README's flat command spent about two thirds of its wall time there (benchmarks/NOTES.md 17). A `Cadence`
keeps the reports (a metrics row and a progress update each, and where a time limit can stop a call) and
decides at each by the wall clock whether to evaluate and whether to checkpoint; `Schedule` holds one call's
decisions and the durations they rest on (monotonic seconds from the caller, so tests drive it with a fake
clock), and `evaluations_on_request` makes brax's evaluator run only when the schedule asks for it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from typing import Any
from unittest import mock

from brax.training import acting

from cpgrl_jax import validation

TIME_LIMIT_MARGIN = 1.1
"""Factor on the next training epoch's estimated duration in the time-limit decision."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cadence:
    """When `training.train` evaluates (brax's evaluator) and checkpoints, by wall time.

    Attributes:
      eval_share: the most share of the call's wall time, in [0, 1], that its evaluations may take,
        compilation included. A report evaluates when the evaluations so far plus this one (estimated by
        `Schedule.eval_estimate_s`) take at most this share of the wall time up to its end. 1: every
        report; 0: none (but `final_eval`).
      checkpoint_s: wall time between checkpoints, s (>= 0): a report checkpoints when this long has passed
        since the call's previous checkpoint (or its start). The run's last report and the report a time
        limit stops a call at always checkpoint. 0: every report.
      initial_eval: also evaluate the untrained policy before the first update (brax's step-0 evaluation,
        which puts the evaluator's compilation before training starts).
      final_eval: also evaluate at the run's last report, and at the report a time limit stops a call at,
        whatever `eval_share` says. Off by default: the training scripts evaluate the final policy themselves.
      snapshot_samples: keep the policy of the first report at or past every multiple of this many samples in
        `<run>/snapshots/<step>/` (`checkpoint.save_snapshot`: no optimizer state, never deleted), to score a run
        along its training (a gait that comes and goes). 0: none.
    """

    eval_share: float = 0.03
    checkpoint_s: float = 300.0
    initial_eval: bool = False
    final_eval: bool = False
    snapshot_samples: int = 0

    def __post_init__(self):
        validation.require_float("eval_share", self.eval_share, low=0.0, high=1.0)
        validation.require_float("checkpoint_s", self.checkpoint_s, low=0.0)
        validation.require_count("snapshot_samples", self.snapshot_samples, least=0)
        for name in ("initial_eval", "final_eval"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")


def snapshot_due(step: int, last: int, every: int) -> bool:
    """Whether a report at ``step`` keeps a policy snapshot (`Cadence.snapshot_samples` = ``every``): a multiple of
    ``every`` lies in (``last``, ``step``], ``last`` being the step of the previous snapshot or, before one, of the
    call's start (so a resumed call keeps none in an interval whose snapshot the call before it kept). Never for
    ``every`` 0."""
    return every > 0 and step // every > last // every


EVERY_REPORT = Cadence(eval_share=1.0, checkpoint_s=0.0, initial_eval=True, final_eval=True)
"""brax's own cadence: an evaluation at every report and at step 0, a checkpoint at every report (what
`train` does unless given another cadence)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Decision:
    """What a report does: save a checkpoint, run the evaluation that follows it, end the call there."""

    checkpoint: bool
    evaluate: bool
    stop: bool = False


class Schedule:
    """One `train` call's decisions at brax's reports, and the durations they rest on (monotonic s).

    brax's loop as the call sees it: [evaluation] -> `training_starts` -> per report: a training epoch ->
    `report` (then `checkpointed` if it saves) -> [evaluation, `evaluated`] -> the metrics row.
    """

    def __init__(self, cadence: Cadence, t0: float, time_limit_s: float | None = None, eval_epochs: float = 1.0):
        """`eval_epochs`: an evaluation's sequential env steps over a training epoch's (`train`: episode_length
        over unroll_length x the updates of an epoch), at least 1."""
        self.cadence, self.t0, self.time_limit_s = cadence, t0, time_limit_s
        self.eval_epochs = max(float(eval_epochs), 1.0)
        self.evaluate_next = cadence.initial_eval  # the evaluation brax runs next is wanted
        self.mark = t0  # the latest report (or the start of training)
        self.side_s = 0.0  # evaluation and checkpoint time since `mark`
        self.last_checkpoint = t0
        self.epoch_s: float | None = None  # the latest training epoch's duration
        self.first_epoch_s: float | None = None  # the first one's, compilation included
        self.first_report: float | None = None
        self.reports = 0
        self.eval_s, self.evals, self.latest_eval_s = 0.0, 0, None
        self.checkpoint_s, self.checkpoints, self.latest_checkpoint_s = 0.0, 0, 0.0

    def training_starts(self, now: float) -> None:
        """brax's `policy_params_fn` at step 0: the first training epoch starts now."""
        self.mark, self.side_s = now, 0.0

    def eval_estimate_s(self) -> float:
        """How long the next evaluation will take, s: as long as the latest one. Before the first: its
        compilation as long as the training epoch's (the first epoch minus the latest, as both step the same
        env) plus `eval_epochs` latest epochs (a GPU steps a small batch about as fast as a large one; a CPU
        takes less); after a single epoch, `eval_epochs` times that epoch; inf before any."""
        if self.latest_eval_s is not None:
            return self.latest_eval_s
        if self.first_epoch_s is None:
            return math.inf
        if self.reports < 2:
            return self.eval_epochs * self.first_epoch_s
        return self.first_epoch_s + (self.eval_epochs - 1.0) * self.epoch_s

    def report(self, now: float, *, last: bool) -> Decision:
        """A report at `now` (`last`: the run's last); returns what it does."""
        self.epoch_s, self.mark, self.side_s = now - self.mark - self.side_s, now, 0.0
        self.reports += 1
        if self.first_report is None:
            self.first_report, self.first_epoch_s = now, self.epoch_s
        evaluate, stop = self._evaluation_due(now), False
        if not last and self._past_limit(now, evaluate):  # an evaluation that does not fit gives way to training
            evaluate, stop = False, not (evaluate and not self._past_limit(now, False))
        if last or stop:
            evaluate = (evaluate and last) or self.cadence.final_eval
        checkpoint = last or stop or now - self.last_checkpoint >= self.cadence.checkpoint_s
        self.evaluate_next = evaluate
        return Decision(checkpoint=checkpoint, evaluate=evaluate, stop=stop)

    def _evaluation_due(self, now: float) -> bool:
        share = self.cadence.eval_share
        if share >= 1.0 or share <= 0.0:
            return share >= 1.0
        estimate = self.eval_estimate_s()
        return math.isfinite(estimate) and self.eval_s + estimate <= share * (now - self.t0 + estimate)

    def _past_limit(self, now: float, evaluate: bool) -> bool:
        """Whether going on to the next report (this report's checkpoint if due and its evaluation if `evaluate`,
        an epoch as long as the latest, the checkpoint that report would need) ends past the time limit. With
        `final_eval`, the evaluation at the report a limit stops the call comes on top."""
        if self.time_limit_s is None:
            return False
        saves = self.latest_checkpoint_s * (1 + (now - self.last_checkpoint >= self.cadence.checkpoint_s))
        evaluation = self.eval_estimate_s() if evaluate else 0.0
        return now - self.t0 + saves + evaluation + TIME_LIMIT_MARGIN * self.epoch_s > self.time_limit_s

    def evaluated(self, seconds: float) -> None:
        """An evaluation took `seconds`."""
        self.eval_s, self.evals, self.latest_eval_s = self.eval_s + seconds, self.evals + 1, seconds
        self.side_s += seconds

    def checkpointed(self, start: float, end: float) -> None:
        """A checkpoint was saved from `start` to `end`."""
        seconds = end - start
        self.checkpoint_s, self.checkpoints, self.latest_checkpoint_s = (self.checkpoint_s + seconds,
                                                                         self.checkpoints + 1, seconds)
        self.last_checkpoint = end
        self.side_s += seconds


@contextlib.contextmanager
def evaluations_on_request(schedule: Schedule, clock: Callable[[], float] = time.monotonic) -> Iterator[None]:
    """Makes the evaluators brax's `ppo.train` builds run only when `schedule.evaluate_next` asks.

    brax looks `acting.Evaluator` up when `train` starts; this puts in a subclass of the one there
    (`compat.PlacedEvaluator` after `compat.install()`) that builds brax's evaluator only at its first
    evaluation (brax's constructor compiles and runs the eval env's reset, before any training), returns the
    training metrics alone where the schedule wants no evaluation, and reports each evaluation's duration,
    construction and compilation included, to `schedule.evaluated`.
    """
    base = acting.Evaluator

    class OnRequest(base):  # type: ignore[misc, valid-type]
        """brax's evaluator, built at its first evaluation and run only when the schedule asks."""

        def __init__(self, *args: Any, **kwargs: Any):  # pylint: disable=super-init-not-called
            self._pending: tuple[tuple[Any, ...], dict[str, Any]] | None = (args, kwargs)

        def run_evaluation(self, policy_params, training_metrics, aggregate_episodes=True):
            if not schedule.evaluate_next:
                return dict(training_metrics)
            t0 = clock()
            if self._pending is not None:
                args, kwargs = self._pending
                self._pending = None
                base.__init__(self, *args, **kwargs)
            metrics = super().run_evaluation(policy_params, training_metrics, aggregate_episodes)
            schedule.evaluated(clock() - t0)
            return metrics

    with mock.patch.object(acting, "Evaluator", OnRequest):
        yield
