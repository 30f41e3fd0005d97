"""Plots write non-empty PNG files and reject bad shapes."""

import numpy as np
import pytest

from cpgrl_jax.viz import plots as P

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
T = 200


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 2000


@pytest.fixture
def series():
    t = np.arange(T) * 0.01
    phase = 2 * np.pi * 2.0 * t[:, None] + np.array([0.0, np.pi, np.pi, 0.0])
    return t, phase


def test_gait_diagram(tmp_path, series):
    _, phase = series
    contacts = np.mod(phase, 2 * np.pi) < np.pi
    fig = P.plot_gait_diagram(contacts, 0.01, tmp_path / "sub" / "gait.png", title="trot")
    assert_png(tmp_path / "sub" / "gait.png")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time (s)"
    assert [tick.get_text() for tick in ax.get_yticklabels()] == ["HR", "HL", "FR", "FL"]
    with pytest.raises(ValueError, match="contacts"):
        P.plot_gait_diagram(contacts[:, :3], 0.01, tmp_path / "bad.png")
    over_gap = np.zeros(contacts.shape[0], bool)
    over_gap[20:40] = True
    fig = P.plot_gait_diagram(contacts, 0.01, tmp_path / "shaded.png", shade=over_gap)
    assert_png(tmp_path / "shaded.png")
    spans = [p for p in fig.axes[0].patches if p.get_facecolor()[:3] != (0.0, 0.0, 0.0)]
    assert len(spans) == 1 and spans[0].get_x() == pytest.approx(0.2)  # one shaded span, from 0.2 s
    with pytest.raises(ValueError, match="shade"):
        P.plot_gait_diagram(contacts, 0.01, tmp_path / "bad.png", shade=over_gap[1:])


def test_cpg_states(tmp_path, series):
    t, phase = series
    r = 1.5 + 0.1 * np.sin(phase)
    P.plot_cpg_states(t, r, phase, tmp_path / "states.png", stance=np.sin(phase) < 0)
    assert_png(tmp_path / "states.png")
    P.plot_cpg_states(t, r, phase, tmp_path / "states_plain.png")
    assert_png(tmp_path / "states_plain.png")
    with pytest.raises(ValueError, match="theta"):
        P.plot_cpg_states(t, r, phase[:-1], tmp_path / "bad.png")


def test_cpg_commands(tmp_path, series):
    t, phase = series
    freq, amp, off = 2 + np.cos(phase), 1.5 + 0.2 * np.sin(phase), 0.02 * np.sin(phase)
    over_gap = (t > 0.5) & (t < 0.8)
    fig = P.plot_cpg_commands(t, freq, amp, off, tmp_path / "cmd.png", shade=over_gap)
    assert_png(tmp_path / "cmd.png")
    assert len(fig.axes) == 12
    fig = P.plot_cpg_commands(t, freq, amp, None, tmp_path / "cmd2.png", shade=np.sin(phase) > 0, title="a course")
    assert_png(tmp_path / "cmd2.png")
    assert len(fig.axes) == 8 and fig.axes[0].get_ylabel() == "frequency (Hz)"
    assert fig.get_suptitle() == "a course"
    with pytest.raises(ValueError, match="shade"):
        P.plot_cpg_commands(t, freq, amp, off, tmp_path / "bad.png", shade=over_gap[:-1])


def test_orientation(tmp_path, series):
    t, _ = series
    fig = P.plot_orientation(t, 0.1 * np.sin(t), 0.05 * np.cos(t), tmp_path / "rp.png")
    assert_png(tmp_path / "rp.png")
    assert fig.axes[0].get_ylabel() == "angle (deg)"
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), np.degrees(0.1 * np.sin(t)))
    with pytest.raises(ValueError, match="roll"):
        P.plot_orientation(t, np.zeros(3), np.zeros(T), tmp_path / "bad.png")
    over = np.zeros(T, bool)
    over[10:20] = True
    fig = P.plot_orientation(t, 0.1 * np.sin(t), 0.05 * np.cos(t), tmp_path / "gap.png", shade=over, title="course")
    assert fig.axes[0].get_title() == "course" and "over a gap" in fig.axes[0].get_xlabel()
    assert len(fig.axes[0].patches) == 1  # one shaded span
    with pytest.raises(ValueError, match="shade"):
        P.plot_orientation(t, np.zeros(T), np.zeros(T), tmp_path / "bad.png", shade=np.zeros(3, bool))


def test_gait_transition_three_panels(tmp_path):
    speeds = np.linspace(0.2, 1.6, 8)
    band = lambda m: (m, m - 0.1 * np.abs(m), m + 0.1 * np.abs(m))  # noqa: E731
    bands = {"cot": {"walk": band(1.0 / speeds), "trot": band(0.8 / speeds)},
             "dcm_lateral_m": {"walk": band(0.02 + 0.01 * speeds), "trot": band(0.01 + 0.0 * speeds)},
             "max_push_N": {"walk": band(80 - 20 * speeds), "trot": (90 - 10 * speeds, *[np.full(8, np.nan)] * 2)}}
    fig = P.plot_gait_transition(speeds, bands, tmp_path / "gt.png", transition_speed=0.9, title="t")
    assert_png(tmp_path / "gt.png")
    ax_cot, ax_dcm, ax_push = fig.axes[:3]
    assert ax_cot.get_ylabel() == "cost of transport (-)" and "(m)" in ax_dcm.get_ylabel()
    assert ax_push.yaxis_inverted() and not ax_dcm.yaxis_inverted() and ax_cot.get_xlabel() == "speed (m/s)"
    assert len(ax_cot.collections) == 2 and len(ax_push.collections) == 1  # no band for a single seed
    assert any(list(line.get_xdata()) == [0.9, 0.9] for line in ax_cot.lines)  # v*
    with pytest.raises(ValueError, match="lacks the measures"):
        P.plot_gait_transition(speeds, {"cot": bands["cot"]}, tmp_path / "bad.png")
    with pytest.raises(ValueError, match="three"):
        P.plot_gait_transition(speeds, {**bands, "cot": {"walk": band(np.ones(3))}}, tmp_path / "bad.png")


def test_training_curves_and_plot_runs_cli(tmp_path, monkeypatch):
    from experiments import plot_runs

    for name, slope in (("a", 0.1), ("b", -0.1)):
        run = tmp_path / name
        run.mkdir()
        rows = ["step,eval/episode_fall,training/policy_dist_mean_std", "0,1.0,"]
        rows += [f"{k * 1000},{1 - 0.1 * k},{1 + slope * k}" for k in range(1, 6)]
        (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    columns = plot_runs.read_metrics(tmp_path / "a")
    assert columns["step"][-1] == 5000.0 and np.isnan(columns["training/policy_dist_mean_std"][0])
    fig = P.plot_training_curves({"a": columns}, ["eval/episode_fall", "training/policy_dist_mean_std"],
                                 tmp_path / "a.png")
    assert_png(tmp_path / "a.png")
    std_line = fig.axes[1].lines[0]
    assert len(std_line.get_xdata()) == 5 and std_line.get_xdata()[0] == pytest.approx(0.001)  # NaN left out, x in 1e6
    assert plot_runs.main([str(tmp_path / "a"), str(tmp_path / "b"), "--metrics", "eval/episode_fall",
                           "training/policy_dist_mean_std", "--out", str(tmp_path / "ab.png")]) == 0
    assert_png(tmp_path / "ab.png")
    with pytest.raises(ValueError, match="no column"):
        P.plot_training_curves({"a": columns}, ["eval/gaps"], tmp_path / "x.png")
    assert plot_runs.main([str(tmp_path / "a"), "--authors_log", "--metrics", "train/episode_reward",
                           "eval/episode_fall", "--out", str(tmp_path / "authors.png")]) == 2  # a has no train/ column
    (tmp_path / "a" / "metrics.csv").write_text("step,train/episode_reward\n49152,-3.0\n98304,-1.0\n")
    assert plot_runs.main([str(tmp_path / "a"), "--x", "updates", "--out", str(tmp_path / "u.png"),
                           "--metrics", "train/episode_reward"]) == 2  # no checkpoint to read the update size from
    from cpgrl_jax import pretrained

    (tmp_path / "a" / "policy").symlink_to(pretrained.resolve("deeptransition_a1"), target_is_directory=True)
    per_update = plot_runs.samples_per_update(tmp_path / "a")
    runs = {}
    original = P.plot_training_curves

    def capture(r, metrics, path, **kw):
        runs.update(r, kw=kw)
        return original(r, metrics, path, **kw)

    monkeypatch.setattr(P, "plot_training_curves", capture)
    assert plot_runs.main([str(tmp_path / "a"), "--x", "updates", "--authors_log", "--metrics",
                           "train/episode_reward", "--out", str(tmp_path / "u.png")]) == 0
    assert_png(tmp_path / "u.png")
    assert runs["a"]["step"] == [49152 / per_update, 98304 / per_update]
    authors = runs[plot_runs.AUTHORS_LABEL]
    assert authors["step"][0] == 1.0 and len(authors["step"]) == 3000 and runs["kw"]["x_label"] == "PPO updates"
    assert plot_runs.main([str(tmp_path / "missing"), "--out", str(tmp_path / "y.png")]) == 2
    assert plot_runs.main([str(tmp_path / "a"), str(tmp_path / "b"), "--labels", "x", "--out",
                           str(tmp_path / "z.png")]) == 2
