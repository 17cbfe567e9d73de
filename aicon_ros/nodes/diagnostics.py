"""Diagnostics of aicon_node: statistics and status levels, ROS-free except :func:`to_msg`.

One :class:`NodeDiagnostics` collects, per control tick, the tick time, the core's step time, the
joint covariance, the measurements' information and the robot's speed;
:meth:`NodeDiagnostics.statuses` turns them into :class:`Status` entries
(``diagnostic_msgs/DiagnosticStatus`` semantics: OK / WARN / ERROR / STALE) for
``/diagnostics``:

* ``rate``: achieved control rate over the window vs the expected one (real-time mode only);
* ``step time``: median and max of the core step in the window, WARN/ERROR above the bands;
  also the node's command latency: receive of the message that completed a measurement set ->
  command published, and (wall clock only) measurement stamp -> command published;
* ``inputs``: age of the newest message per topic, accepted and rejected counts (reasons from
  :mod:`aicon_ros.nodes.inputs`), timeout state;
* ``filter``: std of every state, estimator resets after a non-finite state, and the
  unobservability check of :mod:`aicon_ros.diagnosis` (one sample per diagnostics period: a
  combination of states that no measurement informs, period after period while the robot
  moves, and whose variance does not shrink by half) reported as WARN
  ``unobservable: <combination of estimator.state>``; ERROR once its variance exceeds
  ``error_variance`` (e.g. acceleration control without velocity measurements: the common
  velocity of robot and target);
* ``command``: published / zero / clipped / non-finite-guard counts.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from aicon_ros.diagnosis import MIN_SPEED, UnobservableMonitor

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


@dataclass
class Status:
    level: int
    name: str
    message: str
    values: list[tuple[str, str]] = field(default_factory=list)


class WindowStats:
    """Rolling window of floats (tick times, step times)."""

    def __init__(self, maxlen: int = 200):
        self.values: deque[float] = deque(maxlen=maxlen)

    def add(self, v: float) -> None:
        self.values.append(float(v))

    def clear(self) -> None:
        self.values.clear()

    def __len__(self) -> int:
        return len(self.values)

    def median(self) -> float:
        return float(np.median(self.values)) if self.values else float("nan")

    def max(self) -> float:
        return float(np.max(self.values)) if self.values else float("nan")

    def percentile(self, q: float) -> float:
        return float(np.percentile(self.values, q)) if self.values else float("nan")


def _fmt(x: float) -> str:
    return f"{x:.6g}"


class NodeDiagnostics:
    """Everything aicon_node reports on ``/diagnostics``."""

    def __init__(self, prefix: str, estimator_labels: dict[str, list[str]], *,
                 expected_rate: float | None, step_warn_s: float, step_error_s: float,
                 rate_tolerance: float = 0.2, unobservable_window: int = 1,
                 unobservable_growth: float = -0.5, unobservable_error_variance: float = 1e4,
                 unobservable_sample_period: float | None = None):
        self.prefix = prefix
        self.expected_rate = expected_rate
        self.set_step_bands(step_warn_s, step_error_s)
        self.rate_tolerance = rate_tolerance
        self.tick_times = WindowStats()  # node clock seconds of control ticks
        self.step_times = WindowStats()
        self.receive_to_publish = WindowStats()  # s, message-triggered ticks
        self.stamp_to_publish = WindowStats()  # s, wall clock only (stamps on the node's clock)
        self.state_labels = [f"{name}.{lab}" for name, labels in estimator_labels.items()
                             for lab in labels]
        self.unobservable = UnobservableMonitor(self.state_labels, unobservable_window,
                                                unobservable_growth)
        self.unobservable_error_variance = unobservable_error_variance
        self._information = None  # summed over the current diagnostics period
        self._speeds: list[float] = []
        self._cov = None  # newest joint covariance
        self.sample_period = unobservable_sample_period  # s of measurement time, or None
        self._last_sample_s = None
        self._finding_since_s = None
        self._finding_reported = True  # the held finding went out in a report
        self._finding = None  # newest unobservability finding (stamp-driven sampling)
        self.estimator_resets: dict[str, int] = {name: 0 for name in estimator_labels}
        self.last_reset_reason = ""
        self._resets_reported: dict[str, int] = dict(self.estimator_resets)
        self.commands = {"published": 0, "zero": 0, "clipped": 0, "non_finite": 0,
                         "repeat": 0}
        self._non_finite_reported = 0

    def set_step_bands(self, warn_s: float, error_s: float) -> None:
        """Median step time above which the step-time status is WARN / ERROR (seconds)."""
        self.step_warn_s, self.step_error_s = warn_s, error_s

    # ---- per tick -----------------------------------------------------------------------

    def on_tick(self, now_s: float, step_time_s: float | None) -> None:
        self.tick_times.add(now_s)
        if step_time_s is not None:
            self.step_times.add(step_time_s)

    def on_latency(self, receive_to_publish_s: float | None,
                   stamp_to_publish_s: float | None) -> None:
        if receive_to_publish_s is not None:
            self.receive_to_publish.add(receive_to_publish_s)
        if stamp_to_publish_s is not None:
            self.stamp_to_publish.add(stamp_to_publish_s)

    def on_filter(self, cov, information, robot_speed: float,
                  stamp_s: float | None = None) -> None:
        """One tick's joint covariance, the Fisher information of its measurement updates
        (the core's info["information"]) and the robot's speed (its velocity belief).

        With ``stamp_s`` (the measurement time of the tick) the unobservability check samples
        once per ``sample_period`` of measurement time, so what it finds depends on the data
        only, not on when the diagnostics timer happens to fire under load; the next report
        carries the newest finding. Without stamps it samples at each report."""
        self._cov = cov
        self._information = (np.array(information, dtype=np.float64)
                             if self._information is None else self._information + information)
        self._speeds.append(float(robot_speed))
        if stamp_s is None or self.sample_period is None:
            return
        if self._last_sample_s is None or stamp_s < self._last_sample_s:
            self._last_sample_s = stamp_s  # first tick, or time went backwards (bag loop)
            self._information, self._speeds = None, []
            return
        if stamp_s - self._last_sample_s >= self.sample_period - 1e-9:
            found = self._sample()
            self._last_sample_s = stamp_s
            # A finding is held until one report has carried it: whether the report timer
            # fires before or after the tick that samples decided whether a one-period finding
            # was reported at all (measured under load: at 3 s in one run, never in the next,
            # with equal commands). It goes out with its measurement time.
            if found is not None:
                if self._finding is None:
                    self._finding_since_s = stamp_s
                self._finding, self._finding_reported = found, False
            elif self._finding_reported:
                self._finding, self._finding_since_s = None, None

    def _sample(self):
        moving = bool(self._speeds) and float(np.mean(self._speeds)) > MIN_SPEED
        found = (self.unobservable.sample(self._cov, self._information, moving)
                 if self._information is not None else None)
        self._information, self._speeds = None, []
        return found

    def on_estimator_reset(self, name: str, reason: str) -> None:
        self.estimator_resets[name] = self.estimator_resets.get(name, 0) + 1
        self.last_reset_reason = f"{name}: {reason}"
        self.unobservable.reset()

    def on_command(self, event: str) -> None:
        self.commands["published"] += 1
        if event in self.commands:
            self.commands[event] += 1

    # ---- report -------------------------------------------------------------------------

    def achieved_rate(self) -> float:
        t = self.tick_times.values
        if len(t) < 2 or t[-1] <= t[0]:
            return float("nan")
        return (len(t) - 1) / (t[-1] - t[0])

    def statuses(self, now_s: float, inputs: dict[str, dict], watchdog_state: str) -> list[Status]:
        """Build the status list. ``inputs``: topic -> {"age": s or None, "required": bool,
        "counts": {reason: n}}. Called once per diagnostics period (samples the variances)."""
        p = self.prefix
        out = []

        # rate
        rate = self.achieved_rate()
        lvl, msg = OK, "ok"
        if self.expected_rate:
            if not np.isfinite(rate):
                lvl, msg = STALE, "no control ticks"
            elif abs(rate - self.expected_rate) > self.rate_tolerance * self.expected_rate:
                lvl, msg = WARN, f"rate {rate:.1f} Hz, expected {self.expected_rate:.1f} Hz"
        out.append(Status(lvl, f"{p}: rate", msg, [
            ("achieved_hz", _fmt(rate)),
            ("expected_hz", _fmt(self.expected_rate) if self.expected_rate else "event-driven"),
        ]))

        # step time
        med, mx = self.step_times.median(), self.step_times.max()
        lvl, msg = OK, "ok"
        if not np.isfinite(med):
            lvl, msg = STALE, "no steps yet"
        elif med > self.step_error_s:
            lvl, msg = ERROR, f"step time {med * 1e3:.2f} ms above {self.step_error_s * 1e3:g} ms"
        elif med > self.step_warn_s or mx > self.step_error_s:
            lvl, msg = WARN, f"step time {med * 1e3:.2f} ms (max {mx * 1e3:.2f} ms) high"
        out.append(Status(lvl, f"{p}: step time", msg, [
            ("median_ms", _fmt(med * 1e3)), ("max_ms", _fmt(mx * 1e3)),
            ("warn_ms", _fmt(self.step_warn_s * 1e3)), ("error_ms", _fmt(self.step_error_s * 1e3)),
        ] + [
            (f"{name}_{stat}_ms", _fmt(fn(q) * 1e3 if q else fn() * 1e3))
            for name, w in (("receive_to_publish", self.receive_to_publish),
                            ("stamp_to_publish", self.stamp_to_publish)) if len(w)
            for stat, fn, q in (("median", w.median, None), ("p99", w.percentile, 99),
                                ("max", w.max, None))
        ]))

        # inputs
        values = [("timeout_state", watchdog_state)]
        lvl, problems = OK, []
        for topic, info in inputs.items():
            age = info.get("age")
            values.append((f"{topic}.age_s", "never" if age is None else _fmt(age)))
            for reason, n in sorted(info.get("counts", {}).items()):
                values.append((f"{topic}.{reason}", str(n)))
                if reason not in ("accepted", "zero_stamp") and n:
                    problems.append(f"{topic} {reason} {n}")
                    lvl = max(lvl, WARN)
                if reason == "zero_stamp" and n:
                    problems.append(f"{topic} zero stamps re-stamped {n}")
                    lvl = max(lvl, WARN)
            if info.get("required") and age is None:
                problems.append(f"{topic} never received")
                lvl = max(lvl, WARN)
        if watchdog_state in ("stopping", "quiet"):
            lvl = ERROR
            problems.insert(0, f"input timeout ({watchdog_state})")
        out.append(Status(lvl, f"{p}: inputs", "; ".join(problems) or "ok", values))

        # filter health
        lvl, problems, values = OK, [], []
        if self._cov is not None:
            var = np.diagonal(self._cov)
            for label, v in zip(self.state_labels, var):
                values.append((f"{label}.std", _fmt(float(np.sqrt(max(v, 0.0))))))
            found = self._finding if self.sample_period is not None else self._sample()
            self._finding_reported = True
            if found is not None:
                beyond = found.variance > self.unobservable_error_variance
                problems.append(f"unobservable: {found.describe()} (variance "
                                f"{_fmt(found.variance)}, no measurement informs it)")
                if self.sample_period is not None and self._finding_since_s is not None:
                    values.append(("unobservable_since", f"{self._finding_since_s:.3f}"))
                lvl = max(lvl, ERROR if beyond else WARN)
        for name, n in self.estimator_resets.items():
            values.append((f"{name}.resets", str(n)))
            new = n - self._resets_reported.get(name, 0)
            if new:  # ERROR in the report that follows a reset; the count stays visible
                lvl = max(lvl, ERROR)
                problems.append(f"{name} reset to prior {new}x after non-finite state")
            self._resets_reported[name] = n
        if self.last_reset_reason:
            values.append(("last_reset", self.last_reset_reason))
        out.append(Status(lvl, f"{p}: filter", "; ".join(problems) or "ok", values))

        # command guard
        c = self.commands
        new = c["non_finite"] - self._non_finite_reported
        self._non_finite_reported = c["non_finite"]
        lvl = ERROR if new else OK
        msg = f"non-finite command replaced by zero {new}x" if new else "ok"
        out.append(Status(lvl, f"{p}: command", msg, [(k, str(v)) for k, v in c.items()]))
        return out


def to_msg(statuses: list[Status], stamp_ns: int, hardware_id: str):
    """DiagnosticArray from statuses, stamped ``stamp_ns``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from aicon_ros.messages import set_stamp

    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, stamp_ns)
    for s in statuses:
        st = DiagnosticStatus()
        st.level = bytes([s.level])
        st.name = s.name
        st.message = s.message
        st.hardware_id = hardware_id
        st.values = [KeyValue(key=k, value=v) for k, v in s.values]
        arr.status.append(st)
    return arr
