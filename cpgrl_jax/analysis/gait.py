"""Gait classification from per-leg footfalls and from the CPG phases; all-four-feet flight events.

Input of the footfall functions is ``contacts``: a (T, 4) boolean array, True while a foot touches
the ground, legs in the order ``LEG_NAMES`` of ``cpgrl_jax.robots.spec`` (FL, FR, HL, HR), sampled
every ``dt`` seconds. All functions except :func:`transitions` and :func:`flight_events` are
``jax.numpy`` code with fixed shapes, so they work under ``jax.jit`` (``dt``, ``window_s`` and
tolerances are static Python numbers) and under ``jax.vmap`` over episodes, e.g.
``jax.vmap(classify_gait, in_axes=(0, None))(contacts_NT4, dt)``. Called eagerly, the feature and
classification kernels run as one compiled function each (compiled once per input shape and static
arguments), not primitive by primitive.

Debouncing: simulated contacts flicker (a foot that grazes the ground for one sample during swing,
or loses contact for one sample during stance). Every feature function first removes stance and
flight runs of at most ``2 * debounce`` samples (``debounce_contacts``: a morphological closing,
then an opening, per leg), so such flicker neither adds touchdowns nor splits strides. The default
``debounce = 1`` drops runs of 1-2 samples (10-20 ms at the 100 Hz policy rate); 0 turns it off.

Touchdown phases: each touchdown of a leg at sample ``t`` is placed in the FL stride that contains
it, ``phase = (t - t_FL_prev) / (t_FL_next - t_FL_prev)`` in [0, 1) cycles, so varying stride
frequency is handled. The per-leg phase is the circular mean over its touchdowns, and the length of
the mean resultant (``coherence`` in [0, 1]) says how regular it is: a random footfall sequence has
low coherence and is classified "other".

Gait from the oscillator phases (:func:`classify_phases`): from CPG phases ``theta`` (T, 4) rad over a
window, each leg's phase lag behind FL (circular mean of ``theta_FL - theta_leg``, in cycles, the same
convention as the touchdown phases) and its locking (the mean resultant length); the class is the gait
of ``cpg.coupling`` with the nearest lags, when within a tolerance and phase locked. A window needs no
complete stride, only the phases, so short windows in front of a gap get a class.

Flight events (:func:`flight_mask`, :func:`flight_events`): runs of samples with all four feet off the
ground that last at least a minimum duration (raw contacts, not debounced).
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from cpgrl_jax.cpg.coupling import leg_phase_lags
from cpgrl_jax.robots.spec import LEG_NAMES

GAITS: tuple[str, ...] = ("walk", "trot", "pace", "bound", "pronk", "other")
"""Gait labels; :func:`classify_gait` returns an index into this tuple."""

WALK, TROT, PACE, BOUND, PRONK, OTHER = range(len(GAITS))

_FL, _FR, _HL, _HR = (LEG_NAMES.index(name) for name in ("FL", "FR", "HL", "HR"))

WALK_PHASES: tuple[float, ...] = tuple(float(lag) for lag in leg_phase_lags("walk") / (2.0 * np.pi))
"""Lateral-sequence walk touchdown phases relative to FL, in cycles (FL 0, FR 0.5, HL 0.75, HR 0.25: FL, HR, FR,
HL a quarter cycle apart), from the walk coupling's phase lags (``cpg.coupling``)."""


class GaitFeatures(NamedTuple):
    """Footfall features of one contact sequence (a pytree, so it can be returned from jit/vmap).

    Attributes:
      duty_factor: (4,) fraction of samples in stance per leg.
      stride_period: () mean interval between FL touchdowns (s); NaN with fewer than 2.
      phase: (4,) touchdown phase relative to FL in [0, 1) cycles (FL is 0); 0 where undefined.
      coherence: (4,) mean resultant length of each leg's touchdown phases in [0, 1]; 0 where
        the leg has no touchdown inside a complete FL stride.
      n_strides: () number of complete FL strides (FL touchdowns minus one, at least 0).
    """

    duty_factor: jnp.ndarray
    stride_period: jnp.ndarray
    phase: jnp.ndarray
    coherence: jnp.ndarray
    n_strides: jnp.ndarray


def _check_contacts(contacts) -> jnp.ndarray:
    contacts = jnp.asarray(contacts)
    if contacts.ndim != 2 or contacts.shape[1] != len(LEG_NAMES):
        raise ValueError(f"contacts must have shape (T, {len(LEG_NAMES)}) with legs {LEG_NAMES}, got {contacts.shape}")
    if contacts.shape[0] < 2:
        raise ValueError(f"contacts needs at least 2 samples, got {contacts.shape[0]}")
    return contacts.astype(bool)


def _check_dt(dt: float) -> None:
    if not isinstance(dt, numbers.Real) or isinstance(dt, bool):
        raise ValueError(f"dt must be a Python number of seconds (a static argument), got {type(dt).__name__}")
    if not dt > 0.0:
        raise ValueError(f"dt must be a positive number of seconds, got {dt}")


DEBOUNCE = 1
"""Default debounce radius (samples): stance and flight runs of up to 2 samples are removed."""


def _check_debounce(debounce: int) -> None:
    if isinstance(debounce, bool) or not isinstance(debounce, numbers.Integral) or debounce < 0:
        raise ValueError(f"debounce must be a Python int >= 0 (samples), got {debounce!r}")


def _shifted_reduce(x: jnp.ndarray, radius: int, reduce) -> jnp.ndarray:
    """``reduce`` (jnp.any / jnp.all) of x over the window [t - radius, t + radius], edges padded."""
    n = x.shape[0]
    padded = jnp.concatenate([jnp.repeat(x[:1], radius, axis=0), x, jnp.repeat(x[-1:], radius, axis=0)])
    return reduce(jnp.stack([padded[k:k + n] for k in range(2 * radius + 1)]), axis=0)


def debounce_contacts(contacts, debounce: int = DEBOUNCE) -> jnp.ndarray:
    """Contacts without the short runs that simulated contacts flicker with.

    A closing (dilate, then erode) fills flight runs of up to ``2 * debounce`` samples inside
    stance; an opening (erode, then dilate) then removes stance runs of up to ``2 * debounce``
    samples inside flight. Longer runs keep their exact start and end samples.

    Args:
      contacts: (T, 4) bool stance flags.
      debounce: radius (samples, static); 0 returns the contacts unchanged.

    Returns:
      (T, 4) bool.
    """
    contacts = _check_contacts(contacts)
    _check_debounce(debounce)
    if debounce == 0:
        return contacts
    closed = _shifted_reduce(_shifted_reduce(contacts, debounce, jnp.any), debounce, jnp.all)
    return _shifted_reduce(_shifted_reduce(closed, debounce, jnp.all), debounce, jnp.any)


def touchdown_mask(contacts) -> jnp.ndarray:
    """Touchdown events: samples where a foot is in contact and was not at the previous sample.

    Args:
      contacts: (T, 4) bool stance flags.

    Returns:
      (T, 4) bool, True at touchdown samples; row 0 is always False (no previous sample).
    """
    contacts = _check_contacts(contacts)
    first = jnp.zeros_like(contacts[:1])
    return jnp.concatenate([first, contacts[1:] & ~contacts[:-1]], axis=0)


def touchdown_times(contacts, dt: float) -> jnp.ndarray:
    """Touchdown times per leg as a fixed-shape array.

    Args:
      contacts: (T, 4) bool stance flags.
      dt: sample period (s).

    Returns:
      (T, 4) float: the time (s) of sample t where it is a touchdown of that leg, NaN elsewhere.
    """
    _check_dt(dt)
    mask = touchdown_mask(contacts)
    t = jnp.arange(mask.shape[0], dtype=jnp.float32)[:, None] * dt
    return jnp.where(mask, t, jnp.nan)


def duty_factor(contacts) -> jnp.ndarray:
    """Fraction of samples each foot is in stance.

    Args:
      contacts: (T, 4) bool stance flags.

    Returns:
      (4,) duty factor in [0, 1].
    """
    return jnp.mean(_check_contacts(contacts).astype(jnp.float32), axis=0)


def stride_period(contacts, dt: float) -> jnp.ndarray:
    """Mean stride period from the FL touchdowns.

    Args:
      contacts: (T, 4) bool stance flags.
      dt: sample period (s).

    Returns:
      () mean interval between consecutive FL touchdowns (s); NaN with fewer than two touchdowns.
    """
    _check_dt(dt)
    fl = touchdown_mask(contacts)[:, _FL]
    n_samples = fl.shape[0]
    count = jnp.sum(fl)
    first = jnp.argmax(fl)
    last = n_samples - 1 - jnp.argmax(fl[::-1])
    period = (last - first) * dt / jnp.maximum(count - 1, 1)
    return jnp.where(count >= 2, period, jnp.nan)


def _fl_stride_phase(fl_touchdown: jnp.ndarray):
    """Phase within the enclosing FL stride of every sample; valid only inside complete strides."""
    n_samples = fl_touchdown.shape[0]
    idx = jnp.arange(n_samples)
    prev = jax.lax.cummax(jnp.where(fl_touchdown, idx, -1))
    next_incl = jax.lax.cummin(jnp.where(fl_touchdown, idx, n_samples), reverse=True)
    nxt = jnp.concatenate([next_incl[1:], jnp.array([n_samples])])
    valid = (prev >= 0) & (nxt < n_samples)
    span = jnp.where(valid, nxt - prev, 1)
    return (idx - prev) / span, valid


def touchdown_phases(contacts):
    """Each leg's touchdown phase relative to FL within an FL stride (circular mean).

    Args:
      contacts: (T, 4) bool stance flags.

    Returns:
      phase: (4,) in [0, 1) cycles (FL is 0); 0 for a leg without touchdowns inside a stride.
      coherence: (4,) mean resultant length in [0, 1] (1 = the same phase every stride).
    """
    td = touchdown_mask(contacts)
    stride_phase, valid = _fl_stride_phase(td[:, _FL])
    weight = td & valid[:, None]
    return circular_mean(jnp.broadcast_to(stride_phase[:, None], weight.shape), weight, axis=0)


def circular_mean(phases, weights=None, axis: int = 0):
    """Weighted circular mean of phases in cycles, and the length of the mean resultant.

    Args:
      phases: (..., N, ...) phases in cycles (any real numbers; 1 cycle = 2 pi).
      weights: same shape (or broadcastable) non-negative weights or bool mask; None: all 1.
      axis: the axis averaged over (static).

    Returns:
      mean: phases' shape without ``axis``, in [0, 1) cycles; 0 where the weights sum to 0.
      resultant: same shape, in [0, 1] (1: all phases equal, ~0: spread evenly); 0 where the
        weights sum to 0.
    """
    phases = jnp.asarray(phases, jnp.float32)
    weights = jnp.ones_like(phases) if weights is None else jnp.broadcast_to(
        jnp.asarray(weights, jnp.float32), phases.shape)
    total = jnp.sum(weights, axis=axis)
    safe = jnp.maximum(total, jnp.finfo(jnp.float32).tiny)
    angle = 2.0 * jnp.pi * phases
    c = jnp.sum(weights * jnp.cos(angle), axis=axis) / safe
    s = jnp.sum(weights * jnp.sin(angle), axis=axis) / safe
    mean = jnp.mod(jnp.arctan2(s, c) / (2.0 * jnp.pi), 1.0)
    mean = jnp.where(mean >= 1.0, mean - 1.0, mean)
    has = total > 0
    return jnp.where(has, mean, 0.0), jnp.where(has, jnp.sqrt(c**2 + s**2), 0.0)


def gait_features(contacts, dt: float, debounce: int = DEBOUNCE) -> GaitFeatures:
    """All footfall features of one sequence (after ``debounce_contacts``), see :class:`GaitFeatures`.

    Args:
      contacts: (T, 4) bool stance flags.
      dt: sample period (s).
      debounce: debounce radius (samples); 0 uses the raw contacts.

    Returns:
      GaitFeatures.
    """
    contacts = _check_contacts(contacts)
    _check_dt(dt)
    _check_debounce(debounce)
    return _gait_features(contacts, float(dt), int(debounce))


@functools.partial(jax.jit, static_argnames=("dt", "debounce"))
def _gait_features(contacts: jnp.ndarray, dt: float, debounce: int = DEBOUNCE) -> GaitFeatures:
    contacts = debounce_contacts(contacts, debounce)
    phase, coherence = touchdown_phases(contacts)
    n_fl = jnp.sum(touchdown_mask(contacts)[:, _FL])
    return GaitFeatures(
        duty_factor=duty_factor(contacts),
        stride_period=stride_period(contacts, dt),
        phase=phase,
        coherence=coherence,
        n_strides=jnp.maximum(n_fl - 1, 0),
    )


def phase_distance(a, b) -> jnp.ndarray:
    """Circular distance between phases in cycles, in [0, 0.5]."""
    d = jnp.mod(a - b, 1.0)
    return jnp.minimum(d, 1.0 - d)


def classify_features(
    features: GaitFeatures,
    phase_tol: float = 0.125,
    min_coherence: float = 0.8,
    walk_duty: float = 0.5,
) -> jnp.ndarray:
    """Gait class from footfall features.

    Rules (``~`` means within ``phase_tol`` cycles, circularly), first match wins:
      pronk: all four legs in phase.
      trot: FL ~ HR and FR ~ HL, FL-FR half a cycle apart.
      pace: FL ~ HL and FR ~ HR, FL-FR half a cycle apart.
      bound: FL ~ FR and HL ~ HR, FL-HL half a cycle apart.
      walk: mean duty factor > ``walk_duty`` and touchdowns FL, HR, FR, HL a quarter cycle apart.
      other: anything else, or fewer than one complete FL stride, or a leg whose touchdown phase
        coherence is below ``min_coherence`` (irregular footfalls).

    Args:
      features: from :func:`gait_features`.
      phase_tol: phase tolerance (cycles), in (0, 0.25); from 0.125 up the walk and trot patterns
        overlap and the rule order decides.
      min_coherence: least mean resultant length of every leg's touchdown phases, in [0, 1].
      walk_duty: mean duty factor a walk must exceed.

    Returns:
      () int32 index into ``GAITS``.
    """
    _check_rule_args(phase_tol, min_coherence)
    return _classify_features(features, phase_tol, min_coherence, walk_duty)


def _check_rule_args(phase_tol: float, min_coherence: float) -> None:
    if not 0.0 < phase_tol < 0.25:
        raise ValueError(f"phase_tol must be in (0, 0.25) cycles so 'in phase' and 'half a cycle' stay distinct, got {phase_tol}")
    if not 0.0 <= min_coherence <= 1.0:
        raise ValueError(f"min_coherence must be in [0, 1], got {min_coherence}")


@functools.partial(jax.jit, static_argnames=("phase_tol", "min_coherence", "walk_duty"))
def _classify_features(features: GaitFeatures, phase_tol: float, min_coherence: float, walk_duty: float):
    p = features.phase

    def same(i, j):
        return phase_distance(p[i], p[j]) <= phase_tol

    def half(i, j):
        return phase_distance(p[i], p[j]) >= 0.5 - phase_tol

    pronk = same(_FL, _FR) & same(_FL, _HL) & same(_FL, _HR) & same(_FR, _HL) & same(_FR, _HR) & same(_HL, _HR)
    trot = same(_FL, _HR) & same(_FR, _HL) & half(_FL, _FR)
    pace = same(_FL, _HL) & same(_FR, _HR) & half(_FL, _FR)
    bound = same(_FL, _FR) & same(_HL, _HR) & half(_FL, _HL)
    walk_phase = jnp.all(phase_distance(p - p[_FL], jnp.asarray(WALK_PHASES)) <= phase_tol)
    walk = walk_phase & (jnp.mean(features.duty_factor) > walk_duty)
    regular = (features.n_strides >= 1) & jnp.all(features.coherence >= min_coherence)
    label = jnp.select(
        [~regular, pronk, trot, pace, bound, walk],
        [OTHER, PRONK, TROT, PACE, BOUND, WALK],
        default=OTHER,
    )
    return label.astype(jnp.int32)


def classify_gait(
    contacts,
    dt: float,
    phase_tol: float = 0.125,
    min_coherence: float = 0.8,
    walk_duty: float = 0.5,
    debounce: int = DEBOUNCE,
) -> jnp.ndarray:
    """Gait class of a contact sequence (rules in :func:`classify_features`).

    Args:
      contacts: (T, 4) bool stance flags; should span at least two FL strides.
      dt: sample period (s).
      phase_tol: phase tolerance (cycles), in (0, 0.25).
      min_coherence: least touchdown phase coherence of every leg, in [0, 1].
      walk_duty: mean duty factor a walk must exceed.
      debounce: debounce radius (samples), see ``debounce_contacts``.

    Returns:
      () int32 index into ``GAITS``.
    """
    _check_rule_args(phase_tol, min_coherence)
    return _classify_features(gait_features(contacts, dt, debounce), phase_tol, min_coherence, walk_duty)


def classify_windows(
    contacts,
    dt: float,
    window_s: float,
    hop_s: float | None = None,
    phase_tol: float = 0.125,
    min_coherence: float = 0.8,
    walk_duty: float = 0.5,
    debounce: int = DEBOUNCE,
):
    """Gait class over consecutive time windows (each debounced on its own).

    Args:
      contacts: (T, 4) bool stance flags.
      dt: sample period (s).
      window_s: window length (s); make it span two or more strides.
      hop_s: start-to-start spacing of the windows (s); None means ``window_s`` (no overlap).
      phase_tol, min_coherence, walk_duty: as in :func:`classify_features`.
      debounce: debounce radius (samples), see ``debounce_contacts``.

    Returns:
      classes: (W,) int32 indices into ``GAITS``, W = 1 + (T - window) // hop samples.
      t_center: (W,) time of each window's centre (s), sample 0 at t = 0.
    """
    contacts = _check_contacts(contacts)
    _check_dt(dt)
    hop_s = window_s if hop_s is None else hop_s
    window, hop = int(round(window_s / dt)), int(round(hop_s / dt))
    n_samples = contacts.shape[0]
    if not 2 <= window <= n_samples:
        raise ValueError(f"window_s={window_s} s is {window} samples; need 2 to {n_samples} (the sequence length)")
    if hop < 1:
        raise ValueError(f"hop_s={hop_s} s must be at least one sample (dt={dt} s)")
    starts = jnp.arange(1 + (n_samples - window) // hop) * hop
    windows = contacts[starts[:, None] + jnp.arange(window)[None, :]]
    _check_rule_args(phase_tol, min_coherence)
    _check_debounce(debounce)
    classes = _classify_batch(windows, float(dt), phase_tol, min_coherence, walk_duty, int(debounce))
    t_center = (starts + 0.5 * (window - 1)) * dt
    return classes, t_center


@functools.partial(jax.jit, static_argnames=("dt", "phase_tol", "min_coherence", "walk_duty", "debounce"))
def _classify_batch(windows, dt, phase_tol, min_coherence, walk_duty, debounce) -> jnp.ndarray:
    features = jax.vmap(_gait_features, in_axes=(0, None, None))(windows, dt, debounce)
    return jax.vmap(_classify_features, in_axes=(0, None, None, None))(features, phase_tol, min_coherence, walk_duty)


def transition_mask(classes) -> jnp.ndarray:
    """Fixed-shape (jit-friendly) marker of class changes.

    Args:
      classes: (W,) integer gait classes.

    Returns:
      (W,) bool, True at index i where ``classes[i] != classes[i - 1]`` (index 0 is False).
    """
    classes = jnp.asarray(classes)
    if classes.ndim != 1:
        raise ValueError(f"classes must be 1-D (W,), got shape {classes.shape}")
    return jnp.concatenate([jnp.zeros((1,), bool), classes[1:] != classes[:-1]])


def transitions(classes) -> np.ndarray:
    """Indices where the gait class changes (NumPy: the result has a data-dependent length).

    Args:
      classes: (W,) integer gait classes, e.g. from :func:`classify_windows`.

    Returns:
      (K,) int indices i with ``classes[i] != classes[i - 1]``; ``classes[i - 1]`` is the gait
      before and ``classes[i]`` the one after the change.
    """
    return np.flatnonzero(np.asarray(transition_mask(classes)))


def all_feet_airborne_fraction(contacts) -> jnp.ndarray:
    """Fraction of samples with all four feet in flight.

    Args:
      contacts: (T, 4) bool stance flags.

    Returns:
      () fraction in [0, 1].
    """
    return jnp.mean(~jnp.any(_check_contacts(contacts), axis=-1))


# ----- gait from the oscillator phases ------------------------------------------------------------
GAIT_LAGS: np.ndarray = np.stack([leg_phase_lags(name) for name in GAITS[:OTHER]]) / (2.0 * np.pi)
"""(len(GAITS) - 1, 4) phase lag of each leg behind FL (cycles) of each regular gait, rows in ``GAITS`` order,
from the couplings of ``cpg.coupling`` (coupled oscillators lock at ``theta_i = theta_FL - 2 pi lag_i``)."""


def _gait_separation() -> float:
    """Smallest distance between two gaits' lag patterns: the largest circular distance of any leg (cycles)."""
    d = np.mod(GAIT_LAGS[:, None] - GAIT_LAGS[None], 1.0)
    d = np.max(np.minimum(d, 1.0 - d), axis=-1)
    return float(np.min(d[~np.eye(len(GAIT_LAGS), dtype=bool)]))


PHASE_TOL_MAX: float = 0.5 * _gait_separation()
"""Largest ``PhaseGaitConfig.phase_tol`` (cycles): half the smallest distance between two gaits' lags (walk and
trot or pace differ by a quarter cycle in two legs), so at most one gait lies within the tolerance."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PhaseGaitConfig:
    """Rules of :func:`classify_phases`.

    Attributes:
      phase_tol: largest circular distance (cycles) of any leg's mean phase lag behind FL from the gait's, in
        (0, ``PHASE_TOL_MAX``].
      min_locking: least phase locking (mean resultant length of the phase difference to FL over the window) of
        every leg, in [0, 1]; drifting, unlocked oscillators fall below it.
    """

    phase_tol: float = 0.1
    min_locking: float = 0.8

    def __post_init__(self):
        if not 0.0 < self.phase_tol <= PHASE_TOL_MAX:
            raise ValueError(f"phase_tol must be in (0, {PHASE_TOL_MAX:g}] cycles so that at most one gait is within "
                             f"it, got {self.phase_tol}")
        if not 0.0 <= self.min_locking <= 1.0:
            raise ValueError(f"min_locking must be in [0, 1], got {self.min_locking}")


class PhaseGait(NamedTuple):
    """Gait of oscillator phases over windows (a pytree); leading shape S of the windows.

    Attributes:
      lag: (S..., 4) circular mean phase lag of each leg behind FL over the window, in [0, 1) cycles (FL 0);
        the same convention as the footfalls' touchdown phases and ``GAIT_LAGS``.
      locking: (S..., 4) mean resultant length of exp(i (theta_leg - theta_FL)) over the window, in [0, 1]
        (FL 1): 1 for a constant phase difference, ~0 for oscillators drifting at different frequencies.
      gait: (S...) int32 index into ``GAITS``.
    """

    lag: jnp.ndarray
    locking: jnp.ndarray
    gait: jnp.ndarray


def classify_phases(theta, cfg: PhaseGaitConfig = PhaseGaitConfig()) -> PhaseGait:
    """Gait from CPG phases: the regular gait whose lags are nearest, if within tolerance and phase locked.

    The window's phase lag of leg i behind FL is the circular mean of ``theta_FL - theta_i``; the nearest gait is
    the one of ``GAIT_LAGS`` with the smallest largest-over-legs circular distance. The label is that gait when
    the distance is at most ``cfg.phase_tol`` and every leg's locking is at least ``cfg.min_locking``, "other"
    otherwise. With uncoupled oscillators the policy sets each leg's frequency, and the phase differences say the
    gait it makes without needing a complete stride of footfalls inside the window.

    Args:
      theta: (S..., T, 4) oscillator phases (rad, any real numbers) of T >= 2 samples per window, legs in the
        order of ``LEG_NAMES``; any leading shape S (windows, episodes).
      cfg: tolerance and locking threshold.

    Returns:
      PhaseGait with leaves of leading shape S.
    """
    theta = jnp.asarray(theta, jnp.float32)
    if theta.ndim < 2 or theta.shape[-1] != len(LEG_NAMES) or theta.shape[-2] < 2:
        raise ValueError(f"theta must have shape (..., T, {len(LEG_NAMES)}) with T >= 2 and legs {LEG_NAMES}, "
                         f"got {theta.shape}")
    return _classify_phases(theta, cfg.phase_tol, cfg.min_locking)


@functools.partial(jax.jit, static_argnames=("phase_tol", "min_locking"))
def _classify_phases(theta: jnp.ndarray, phase_tol: float, min_locking: float) -> PhaseGait:
    behind = (theta[..., _FL:_FL + 1] - theta) / (2.0 * jnp.pi)
    lag, locking = circular_mean(behind, axis=-2)
    distance = jnp.max(phase_distance(lag[..., None, :], jnp.asarray(GAIT_LAGS, jnp.float32)), axis=-1)
    nearest = jnp.argmin(distance, axis=-1)
    ok = (jnp.min(distance, axis=-1) <= phase_tol) & jnp.all(locking >= min_locking, axis=-1)
    return PhaseGait(lag=lag, locking=locking, gait=jnp.where(ok, nearest, OTHER).astype(jnp.int32))


# ----- all-four-feet flight -----------------------------------------------------------------------
MIN_FLIGHT_S: float = 0.05
"""Default shortest all-four-feet flight that counts as a flight event (s): 5 samples at the 100 Hz policy rate."""


def flight_samples(min_duration: float, dt: float) -> int:
    """A flight duration (s) in whole samples of ``dt`` (rounded, at least 1).

    Raises:
      ValueError: ``min_duration`` is not a positive number of seconds, or ``dt`` not a positive Python number.
    """
    _check_dt(dt)
    if isinstance(min_duration, bool) or not isinstance(min_duration, numbers.Real) or not min_duration > 0.0:
        raise ValueError(f"min_duration must be a positive number of seconds, got {min_duration!r}")
    return max(int(round(min_duration / dt)), 1)


def _run_lengths(x: jnp.ndarray) -> jnp.ndarray:
    """(T,) int length (samples) of the run of True values each sample belongs to; 0 where False."""
    n = x.shape[0]
    idx = jnp.arange(n)
    prev_false = jax.lax.cummax(jnp.where(x, -1, idx))
    next_false = jax.lax.cummin(jnp.where(x, n, idx), reverse=True)
    return jnp.where(x, next_false - prev_false - 1, 0)


def flight_mask(contacts, dt: float, min_duration: float = MIN_FLIGHT_S) -> jnp.ndarray:
    """Samples inside an all-four-feet flight of at least ``min_duration``.

    A flight is a run of consecutive samples with no foot in contact (raw contacts, not debounced: a one-sample
    touch ends a flight); it lasts its number of samples times ``dt``. Runs cut by the ends of the sequence count
    with the part inside it.

    Args:
      contacts: (T, 4) bool stance flags.
      dt: sample period (s).
      min_duration: shortest flight that counts (s), rounded to whole samples (``flight_samples``).

    Returns:
      (T,) bool, True at the samples of every flight of at least ``min_duration``.
    """
    min_samples = flight_samples(min_duration, dt)
    return _run_lengths(~jnp.any(_check_contacts(contacts), axis=-1)) >= min_samples


def flight_events(contacts, dt: float, min_duration: float = MIN_FLIGHT_S) -> np.ndarray:
    """Start and end times of the all-four-feet flights of at least ``min_duration`` (see :func:`flight_mask`).

    NumPy: the result has a data-dependent length.

    Args:
      contacts: (T, 4) bool stance flags, sample 0 at t = 0.
      dt: sample period (s).
      min_duration: shortest flight that counts (s).

    Returns:
      (K, 2) float: each flight's start (time of its first airborne sample) and end (start plus its duration,
      the time of the next touchdown), in s, in time order.
    """
    mask = np.concatenate([[False], np.asarray(flight_mask(contacts, dt, min_duration)), [False]])
    edges = np.flatnonzero(np.diff(mask.astype(np.int8)))
    return edges.reshape(-1, 2) * dt
