"""Where a traced stretch of time went: summaries of a ``jax.profiler`` trace (issue 55).

``jax.profiler.start_trace(dir, create_perfetto_trace=True)`` writes, beside its XPlane file, a Chrome-trace JSON
(``plugins/profile/<run>/perfetto_trace.json.gz``): complete events (``"ph": "X"``, start ``ts`` and ``dur`` in us)
on processes (``/host:CPU``, ``/device:GPU:0``, ...) and threads (``python``, GPU streams, XLA's CPU threads) named by
metadata events. ``summarise`` reduces it to, per process: the span of its events, the time at least one of them ran
(the union of their intervals: a GPU's busy time) and the events with the most total time, per thread. The full
trace opens in TensorBoard's profile plugin or ui.perfetto.dev.
"""
from __future__ import annotations

import collections
import gzip
import json
import pathlib
from collections.abc import Iterable
from typing import Any


def find_trace(log_dir: str | pathlib.Path) -> pathlib.Path:
    """The newest ``perfetto_trace.json.gz`` under ``log_dir``; FileNotFoundError if none."""
    found = sorted(pathlib.Path(log_dir).glob("plugins/profile/*/perfetto_trace.json.gz"))
    if not found:
        raise FileNotFoundError(f"no perfetto_trace.json.gz under {log_dir}/plugins/profile")
    return found[-1]


def busy_us(intervals: Iterable[tuple[float, float]]) -> float:
    """Length of the union of ``(start, end)`` intervals (us)."""
    total, end = 0.0, -float("inf")
    for lo, hi in sorted(intervals):
        if hi <= end:
            continue
        total += hi - max(lo, end)
        end = hi
    return total


def summarise(events: list[dict[str, Any]], top: int = 15) -> list[dict[str, Any]]:
    """Per process of a Chrome trace's ``events``: name, span_ms (first start to last end), busy_ms (union of its
    events), busy_pct, and ``top`` (thread, event, total_ms, count) rows, most total time first."""
    names = {e["pid"]: e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}
    threads = {(e["pid"], e.get("tid")): e["args"]["name"] for e in events
               if e.get("ph") == "M" and e.get("name") == "thread_name"}
    spans: dict[Any, list[tuple[float, float]]] = collections.defaultdict(list)
    totals: dict[Any, collections.Counter] = collections.defaultdict(collections.Counter)
    counts: dict[Any, collections.Counter] = collections.defaultdict(collections.Counter)
    for e in events:
        if e.get("ph") != "X":
            continue
        start, dur = float(e["ts"]), float(e.get("dur", 0.0))
        spans[e["pid"]].append((start, start + dur))
        key = (threads.get((e["pid"], e.get("tid")), str(e.get("tid"))), e["name"])
        totals[e["pid"]][key] += dur
        counts[e["pid"]][key] += 1
    out = []
    for pid, intervals in spans.items():
        span = max(hi for _, hi in intervals) - min(lo for lo, _ in intervals)
        busy = busy_us(intervals)
        out.append({"process": names.get(pid, str(pid)), "span_ms": span / 1e3, "busy_ms": busy / 1e3,
                    "busy_pct": 100.0 * busy / span if span > 0 else float("nan"),
                    "top": [{"thread": thread, "event": name, "total_ms": total / 1e3,
                             "count": counts[pid][(thread, name)]}
                            for (thread, name), total in totals[pid].most_common(top)]})
    return sorted(out, key=lambda p: p["process"])


def load_events(trace: str | pathlib.Path) -> list[dict[str, Any]]:
    """The events of a (gzipped) Chrome-trace JSON file: its ``traceEvents`` or a bare list."""
    path = pathlib.Path(trace)
    with (gzip.open(path, "rt") if path.suffix == ".gz" else open(path)) as f:
        data = json.load(f)
    return data["traceEvents"] if isinstance(data, dict) else data


def markdown(summary: list[dict[str, Any]], title: str) -> str:
    """``summarise``'s output as one table per process."""
    lines = [f"## {title}", ""]
    for proc in summary:
        lines += [f"### {proc['process']}: busy {proc['busy_ms']:.1f} of {proc['span_ms']:.1f} ms "
                  f"({proc['busy_pct']:.1f}%)", "", "| thread | event | total_ms | count |", "|---|---|---|---|"]
        lines += [f"| {r['thread']} | {r['event'].replace('|', '/')[:80]} | {r['total_ms']:.2f} | {r['count']} |"
                  for r in proc["top"]]
        lines.append("")
    return "\n".join(lines)
