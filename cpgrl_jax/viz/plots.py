"""Figures of rollouts and analysis results, written as PNG files.

Each function takes arrays (NumPy or JAX) and an output path, draws with matplotlib's Agg canvas
(no pyplot, no global state, no display needed), writes the PNG, and returns the
``matplotlib.figure.Figure`` for further inspection. Parent folders of ``path`` are created.
Per-leg arrays are (T, 4) in the order ``LEG_NAMES`` of ``cpgrl_jax.robots.spec``.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from cpgrl_jax.robots.spec import LEG_NAMES

_DPI = 120


def _save(fig: Figure, path) -> Figure:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI, format="png")
    return fig


def _time_axis(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of at least 2 times (s), got shape {t.shape}")
    return t


def _per_leg(name: str, x, n_samples: int, dtype=float) -> np.ndarray:
    x = np.asarray(x, dtype=dtype)
    if x.shape != (n_samples, len(LEG_NAMES)):
        raise ValueError(f"{name} must have shape ({n_samples}, {len(LEG_NAMES)}) (T, legs {LEG_NAMES}), got {x.shape}")
    return x


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of True samples in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return list(zip(starts.tolist(), (stops - starts).tolist()))


def _shade(ax, t: np.ndarray, flags: np.ndarray, color: str = "0.6", alpha: float = 0.3) -> None:
    """Shade the time spans where ``flags`` is True, full height of ``ax``."""
    step = np.median(np.diff(t))
    for start, length in _runs(flags):
        ax.axvspan(t[start], t[start + length - 1] + step, color=color, alpha=alpha, lw=0)


def plot_gait_diagram(contacts, dt: float, path, title: str | None = None, shade=None) -> Figure:
    """Footfall diagram: one bar per leg while its foot is in stance.

    Args:
      contacts: (T, 4) bool stance flags, legs FL, FR, HL, HR.
      dt: sample period (s).
      path: output PNG path.
      title: optional figure title.
      shade: optional (T,) bool, shaded where the base is over a gap.

    Returns:
      The figure (already written to ``path``).
    """
    contacts = np.asarray(contacts, dtype=bool)
    if contacts.ndim != 2 or contacts.shape[1] != len(LEG_NAMES):
        raise ValueError(f"contacts must have shape (T, {len(LEG_NAMES)}), got {contacts.shape}")
    if not dt > 0.0:
        raise ValueError(f"dt must be positive (s), got {dt}")
    fig = Figure(figsize=(8, 2.5), layout="constrained")
    ax = fig.add_subplot()
    n_legs = len(LEG_NAMES)
    if shade is not None:
        shade = np.asarray(shade, dtype=bool)
        if shade.shape != contacts.shape[:1]:
            raise ValueError(f"shade must have shape ({contacts.shape[0]},), got {shade.shape}")
        _shade(ax, np.arange(contacts.shape[0]) * dt, shade, color="tab:orange")
    for row in range(n_legs):
        bars = [(start * dt, length * dt) for start, length in _runs(contacts[:, row])]
        ax.broken_barh(bars, (n_legs - 1 - row - 0.35, 0.7), color="k")
    ax.set_yticks(range(n_legs), labels=LEG_NAMES[::-1])
    ax.set_ylim(-0.6, n_legs - 0.4)
    ax.set_xlim(0.0, contacts.shape[0] * dt)
    ax.set_xlabel("time (s)" + ("; shaded: base over a gap" if shade is not None else ""))
    ax.set_ylabel("leg (stance bars)")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_cpg_states(t, r, theta, path, stance=None) -> Figure:
    """CPG amplitude and phase per leg (Supplementary Fig. 5 style).

    Args:
      t: (T,) time (s).
      r: (T, 4) oscillator amplitudes (dimensionless).
      theta: (T, 4) oscillator phases (rad); drawn wrapped to [0, 2 pi).
      path: output PNG path.
      stance: optional (T, 4) bool, shaded where the leg is in stance.

    Returns:
      The figure (already written to ``path``).
    """
    t = _time_axis(t)
    r = _per_leg("r", r, t.size)
    theta = np.mod(_per_leg("theta", theta, t.size), 2.0 * np.pi)
    stance = None if stance is None else _per_leg("stance", stance, t.size, bool)
    fig = Figure(figsize=(10, 8), layout="constrained")
    axes = fig.subplots(len(LEG_NAMES), 2, sharex=True, squeeze=False)
    for leg, name in enumerate(LEG_NAMES):
        for ax, y, label in ((axes[leg, 0], r[:, leg], "r (-)"), (axes[leg, 1], theta[:, leg], "θ (rad)")):
            if stance is not None:
                _shade(ax, t, stance[:, leg])
            ax.plot(t, y, lw=1.0)
            ax.set_ylabel(f"{name} {label}")
    axes[0, 0].set_title("CPG amplitude")
    axes[0, 1].set_title("CPG phase" + (" (shaded: stance)" if stance is not None else ""))
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    return _save(fig, path)


def plot_cpg_commands(t, freq, amp, offset, path, shade=None, title: str | None = None) -> Figure:
    """Per-leg CPG frequency, amplitude and offset commands (Supplementary Fig. 8 style).

    Args:
      t: (T,) time (s).
      freq: (T, 4) oscillator frequency (Hz).
      amp: (T, 4) amplitude command mu (dimensionless).
      offset: (T, 4) foot x offset (m), or None to leave that row out.
      path: output PNG path.
      shade: optional (T,) or (T, 4) bool, shaded where the foot is over a gap.
      title: optional figure title.

    Returns:
      The figure (already written to ``path``).
    """
    t = _time_axis(t)
    rows = [("frequency (Hz)", _per_leg("freq", freq, t.size)), ("amplitude μ (-)", _per_leg("amp", amp, t.size))]
    if offset is not None:
        rows.append(("offset x (m)", _per_leg("offset", offset, t.size)))
    if shade is not None:
        shade = np.asarray(shade, dtype=bool)
        if shade.shape == (t.size,):
            shade = np.repeat(shade[:, None], len(LEG_NAMES), axis=1)
        shade = _per_leg("shade", shade, t.size, bool)
    fig = Figure(figsize=(12, 2.4 * len(rows)), layout="constrained")
    axes = fig.subplots(len(rows), len(LEG_NAMES), sharex=True, sharey="row", squeeze=False)
    for row, (label, values) in enumerate(rows):
        for leg, name in enumerate(LEG_NAMES):
            ax = axes[row, leg]
            if shade is not None:
                _shade(ax, t, shade[:, leg])
            ax.plot(t, values[:, leg], lw=1.0)
            if row == 0:
                ax.set_title(name + (" (shaded: over gap)" if shade is not None and leg == 0 else ""))
            if leg == 0:
                ax.set_ylabel(label)
            if row == len(rows) - 1:
                ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_orientation(t, roll, pitch, path, shade=None, title: str | None = None) -> Figure:
    """Body roll and pitch over time (Supplementary Fig. 7 style).

    Args:
      t: (T,) time (s).
      roll: (T,) roll angle (rad); drawn in degrees.
      pitch: (T,) pitch angle (rad); drawn in degrees.
      path: output PNG path.
      shade: optional (T,) bool, shaded where the base is over a gap.
      title: optional figure title.

    Returns:
      The figure (already written to ``path``).
    """
    t = _time_axis(t)
    roll, pitch = np.asarray(roll, dtype=float), np.asarray(pitch, dtype=float)
    if roll.shape != t.shape or pitch.shape != t.shape:
        raise ValueError(f"roll {roll.shape} and pitch {pitch.shape} must have the shape of t {t.shape}")
    fig = Figure(figsize=(8, 3), layout="constrained")
    ax = fig.add_subplot()
    if shade is not None:
        shade = np.asarray(shade, dtype=bool)
        if shade.shape != t.shape:
            raise ValueError(f"shade must have the shape of t {t.shape}, got {shade.shape}")
        _shade(ax, t, shade, color="tab:orange")
    if title:
        ax.set_title(title)
    ax.plot(t, np.degrees(roll), label="roll")
    ax.plot(t, np.degrees(pitch), label="pitch")
    ax.set_xlabel("time (s)" + ("; shaded: base over a gap" if shade is not None else ""))
    ax.set_ylabel("angle (deg)")
    ax.legend()
    return _save(fig, path)


def _speeds(speeds) -> np.ndarray:
    speeds = np.asarray(speeds, dtype=float)
    if speeds.ndim != 1 or speeds.size == 0:
        raise ValueError(f"speeds must be a non-empty 1-D array (m/s), got shape {speeds.shape}")
    return speeds


TRANSITION_PANELS = (("cot", "cost of transport (-)", False), ("dcm_lateral_m", "lateral DCM offset (m)", False),
                     ("max_push_N", "max lateral push survived (N), reversed", True))
"""(measure, axis label, axis reversed) of :func:`plot_gait_transition`'s panels, left to right."""


def plot_gait_transition(speeds, bands: Mapping[str, Mapping[str, tuple]], path,
                         transition_speed: float | None = None, title: str | None = None) -> Figure:
    """The study's Fig. 2 f-g layout: cost of transport, lateral DCM offset and largest lateral push survived vs
    speed, one curve per gait with its seed interval.

    Args:
      speeds: (S,) commanded speeds (m/s).
      bands: measure (``TRANSITION_PANELS``' names) -> gait -> (mean, low, high), each (S,); NaN bounds (one
        seed) draw the mean alone.
      path: output PNG path.
      transition_speed: the walk -> trot cost-of-transport crossover (m/s), drawn as a dashed line; None: none.
      title: optional figure title.

    Returns:
      The figure (already written to ``path``); axes in ``TRANSITION_PANELS`` order.
    """
    speeds = _speeds(speeds)
    missing = [name for name, _, _ in TRANSITION_PANELS if name not in bands]
    if missing:
        raise ValueError(f"bands lacks the measures {missing}")
    fig = Figure(figsize=(13, 4), layout="constrained")
    axes = fig.subplots(1, len(TRANSITION_PANELS), sharex=True)
    for ax, (name, label, reversed_) in zip(axes, TRANSITION_PANELS):
        if not bands[name]:
            raise ValueError(f"bands[{name!r}] must map at least one gait to (mean, low, high)")
        for gait, band in bands[name].items():
            mean, low, high = (np.asarray(x, dtype=float) for x in band)
            if not mean.shape == low.shape == high.shape == speeds.shape:
                raise ValueError(f"bands[{name!r}][{gait!r}] must be three ({speeds.size},) arrays")
            (line,) = ax.plot(speeds, mean, "o-", label=gait)
            if np.isfinite(low).any():
                ax.fill_between(speeds, low, high, color=line.get_color(), alpha=0.25, linewidth=0)
        if transition_speed is not None:
            ax.axvline(transition_speed, color="0.4", linestyle="--", linewidth=1)
        if reversed_:
            ax.invert_yaxis()
        ax.set_xlabel("speed (m/s)")
        ax.set_ylabel(label)
        ax.legend(title="gait (band: 95% over seeds)")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_speed_tracking(commands, mean_speeds, fall_rates, path) -> Figure:
    """Mean forward speed vs commanded speed (with the ideal line) and the fall rate.

    Args:
      commands: (S,) commanded speeds (m/s).
      mean_speeds: (S,) measured mean forward speeds (m/s).
      fall_rates: (S,) fraction of episodes that fell.
      path: output PNG path.

    Returns:
      The figure (already written to ``path``).
    """
    commands, mean_speeds, fall_rates = (np.asarray(a, dtype=float) for a in (commands, mean_speeds, fall_rates))
    fig = Figure(figsize=(9, 3.5), layout="constrained")
    ax, ax_fall = fig.subplots(1, 2)
    ax.plot(commands, commands, "k--", lw=1, label="command")
    ax.plot(commands, mean_speeds, "o-", label="measured")
    ax.set_xlabel("commanded speed (m/s)")
    ax.set_ylabel("mean forward speed (m/s)")
    ax.legend()
    ax_fall.bar(commands, 100 * fall_rates, width=0.08)
    ax_fall.set_xlabel("commanded speed (m/s)")
    ax_fall.set_ylabel("falls (% of episodes)")
    return _save(fig, path)


def plot_gap_success(widths, success_by_setting, path, title: str | None = None) -> Figure:
    """Gap-crossing success vs gap width, one curve per setting.

    Args:
      widths: (W,) gap widths (m).
      success_by_setting: legend label -> (W,) success rate in [0, 1] (drawn in %).
      path: output PNG path.
      title: optional axes title.

    Returns:
      The figure (already written to ``path``).
    """
    widths = np.asarray(widths, dtype=float)
    if widths.ndim != 1 or widths.size == 0 or not success_by_setting:
        raise ValueError(f"need (W,) widths (m) and at least one setting, got {widths.shape}, "
                         f"{len(success_by_setting)}")
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for label, success in success_by_setting.items():
        success = np.asarray(success, dtype=float)
        if success.shape != widths.shape:
            raise ValueError(f"success_by_setting[{label!r}] must have shape {widths.shape}, got {success.shape}")
        ax.plot(widths, 100.0 * success, "o-", label=label)
    ax.set_xlabel("gap width (m)")
    ax.set_ylabel("crossing success (% of courses)")
    ax.set_ylim(-5.0, 105.0)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_gait_shares(settings, gaits, near, away, airborne_near, airborne_away, path) -> Figure:
    """Gait shares and all-feet-airborne fraction near vs away from gaps, per setting.

    Args:
      settings: S setting names.
      gaits: L gait labels.
      near: (S, L) share of each gait among the windows at gaps, in [0, 1] (NaN: no windows).
      away: (S, L) the same away from gaps.
      airborne_near: (S,) fraction of samples near gaps with all four feet airborne.
      airborne_away: (S,) the same away from gaps.
      path: output PNG path.

    Returns:
      The figure (already written to ``path``); axes[0] gait shares, axes[1] airborne fraction.
    """
    settings, gaits = list(settings), list(gaits)
    shape = (len(settings), len(gaits))
    near, away = np.asarray(near, dtype=float), np.asarray(away, dtype=float)
    air_near, air_away = np.asarray(airborne_near, dtype=float), np.asarray(airborne_away, dtype=float)
    if near.shape != shape or away.shape != shape or air_near.shape != shape[:1] or air_away.shape != shape[:1]:
        raise ValueError(f"near/away must be (S, L) = {shape} and airborne_near/away (S,), got {near.shape}, "
                         f"{away.shape}, {air_near.shape}, {air_away.shape}")
    fig = Figure(figsize=(max(9.0, 1.6 * len(settings) + 5.0), 5.5), layout="constrained")
    ax, ax_air = fig.subplots(1, 2, width_ratios=(2, 1))
    x = np.arange(len(settings), dtype=float)
    for offset, shares, hatch in ((-0.2, near, None), (0.2, away, "//")):
        bottom = np.zeros(len(settings))
        for i, name in enumerate(gaits):
            value = 100.0 * np.nan_to_num(shares[:, i])
            ax.bar(x + offset, value, 0.38, bottom=bottom, color=f"C{i}", hatch=hatch, edgecolor="k", lw=0.3,
                   label=name if hatch is None else None)
            bottom += value
        _mark_missing(ax, x + offset, np.all(np.isnan(shares), axis=1))
    ax.set_xticks(x, settings, rotation=30, ha="right", fontsize="small")
    ax.set_ylabel("share of gait windows (%)")
    ax.set_ylim(0.0, 100.0)
    ax.set_title("left bars: windows ending at gap crossings; right (hatched): away from gaps", fontsize="small")
    ax.legend(title="gait", fontsize="small", ncol=len(gaits), loc="lower left", bbox_to_anchor=(0.0, 1.08))
    ax_air.bar(x - 0.2, 100.0 * np.nan_to_num(air_near), 0.38, label="near gaps")
    ax_air.bar(x + 0.2, 100.0 * np.nan_to_num(air_away), 0.38, hatch="//", label="away from gaps")
    _mark_missing(ax_air, x - 0.2, np.isnan(air_near))
    _mark_missing(ax_air, x + 0.2, np.isnan(air_away))
    ax_air.set_xticks(x, settings, rotation=30, ha="right", fontsize="small")
    ax_air.set_ylabel("samples with all four feet airborne (%)")
    ax_air.legend(fontsize="small")
    return _save(fig, path)


def plot_training_curves(runs: Mapping[str, Mapping[str, object]], metrics, path, *,
                         x_label: str = "samples (millions)", x_scale: float = 1e6) -> Figure:
    """Training metrics against samples, one panel per metric and one curve per run.

    Args:
      runs: run label -> column name -> (R,) values, with a "step" column (samples, or what ``x_label`` says);
        NaN values (e.g. training metrics missing from the row of step 0) are left out of the curve.
      metrics: M column names, each present in every run.
      path: output PNG path.
      x_label, x_scale: the horizontal axis' label, and what "step" is divided by for it.

    Returns:
      The figure (already written to ``path``); axes in the order of ``metrics``.
    """
    metrics = list(metrics)
    if not runs or not metrics:
        raise ValueError(f"need at least one run and one metric, got {len(runs)} runs, {len(metrics)} metrics")
    for label, columns in runs.items():
        missing = [name for name in ["step", *metrics] if name not in columns]
        if missing:
            raise ValueError(f"run {label!r} has no column(s) {missing}; it has {sorted(columns)}")
    ncols = min(3, len(metrics))
    nrows = -(-len(metrics) // ncols)
    fig = Figure(figsize=(4.2 * ncols, 3.2 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, name in zip(axes, metrics):
        for label, columns in runs.items():
            steps, values = np.asarray(columns["step"], dtype=float), np.asarray(columns[name], dtype=float)
            if steps.shape != values.shape or steps.ndim != 1:
                raise ValueError(f"run {label!r}: step and {name!r} must be equal-length 1-D arrays, got "
                                 f"{steps.shape}, {values.shape}")
            keep = np.isfinite(values)
            ax.plot(steps[keep] / x_scale, values[keep], ".-" if keep.sum() < 200 else "-", label=label)
        ax.set_xlabel(x_label)
        ax.set_title(name, fontsize="small")
    axes[0].legend(fontsize="small")
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    return _save(fig, path)


def _mark_missing(ax, x: np.ndarray, missing: np.ndarray) -> None:
    """Writes "none" at the foot of the bars at ``x`` that have no data."""
    for xi in x[np.asarray(missing, dtype=bool)]:
        ax.text(xi, 0.0, "none", rotation=90, ha="center", va="bottom", fontsize=7)
