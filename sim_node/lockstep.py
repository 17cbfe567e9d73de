"""The lock-step protocol of a world node, shared by sim_node and aicon-mujoco. ROS-free: the
node that mixes it in provides the publishers and the world.

* **Commands** (`_on_command`): a non-finite command stops the robot (counted, warned once).
  Real time: the newest command is kept for the next tick. Lock-step: nothing is answered
  before the first step is published or after the episode ended; a command whose stamp is
  neither 0 nor the current step's time is stale or from the future, counted and ignored;
  otherwise the world advances by one step with it.
* **Ticks** (real time, `_on_tick`): the kept command if it is at most `command_timeout` old
  (its stamp, or its receive time when unstamped), else the stop command.
* **Watch** (lock-step, `_on_watch`): step 0 is published once a controller subscribes and
  `start_subscribers` listen to ground truth, `start_settle` s after; then, with no command
  for `lockstep_timeout` s, the world steps with the robot stopped; `_resend(now)` may repeat
  the current measurements.
* **Reset** (the `reset` service): a new episode from its own seed, published at once.

The node provides: ``p`` (its parameters), ``counts``, ``latest``, ``episode_over``,
``_started``, ``_controller_seen_at``, ``_published_at``, ``cmd_sub``, ``gt_robot_pub``,
``gt_target_pub``, ``now_ns``, ``episode``, ``seed`` and the methods ``_warn_once``,
``_stop_command``, ``_advance``, ``_publish_step``, ``_reset_episode``, ``_resend``.
"""

from __future__ import annotations

import time

import numpy as np

from aicon_ros import messages as msgs


class LockstepWorld:
    """The protocol above as methods of a world node (a mixin)."""

    def _on_command(self, msg):
        stamp, cmd = msgs.command_values(msg)
        cmd = np.asarray(cmd, dtype=np.float64)
        if not np.all(np.isfinite(cmd)):
            self.counts["non_finite"] += 1
            self._warn_once("nf", "non-finite command: robot stopped")
            cmd = np.full_like(cmd, np.nan)  # the world stops the robot
        if self.p["mode"] == "realtime":
            self.latest = (stamp, self.now_ns, cmd)
            return
        if not self._started:
            return  # nothing published yet: no step to answer
        if self.episode_over:
            self.counts["after_end"] += 1
            return
        now = self.now_ns
        if stamp != 0 and stamp != now:
            key = "stale" if stamp < now else "future"
            self.counts[key] += 1
            self._warn_once(key, f"{key} command (stamp {stamp} ns, step {now} ns) ignored")
            return
        self._advance(cmd)

    def _on_tick(self):
        if self.episode_over:
            return
        cmd = None
        if self.latest is not None:
            stamp, received, c = self.latest
            ref = stamp if stamp != 0 else received
            if self.now_ns - ref <= self.p["command_timeout"] * 1e9:
                cmd = c
            else:
                self.counts["timeout"] += 1
        self._advance(self._stop_command() if cmd is None else cmd)  # no fresh command: stop

    def _on_watch(self):
        if self.episode_over:
            return
        now = time.monotonic()
        if not self._started:
            if self._controller_seen_at is None:
                need = self.p["start_subscribers"]
                if self.cmd_sub.get_publisher_count() > 0 and all(
                        pub.get_subscription_count() >= need
                        for pub in (self.gt_robot_pub, self.gt_target_pub)):
                    self._controller_seen_at = now
                return
            if now - self._controller_seen_at >= self.p["start_settle"]:
                self._started = True
                self._publish_step()
            return
        timeout = self.p["lockstep_timeout"]
        if timeout > 0 and now - self._published_at >= timeout:
            self.counts["timeout"] += 1
            self._warn_once("lt", f"no command for the current step within {timeout:g} s: "
                            "stepping with the robot stopped")
            self._advance(self._stop_command())
            return
        self._resend(now)

    def _on_reset(self, _req, resp):
        self._reset_episode()
        self.episode_over = False
        self.latest = None
        self._started = True
        self._publish_step()
        resp.success = True
        resp.message = (f"episode {self.episode}, seed {self.seed + self.episode}, "
                        f"t {self.now_ns} ns")
        return resp
