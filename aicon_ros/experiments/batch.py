"""Every AICON run of an experiment planned up front, then run batched: one compiled runner per
model, episode length and tick, whatever scenarios, worlds and seeds ride in it.

    jobs = [Job("C/base", prep, scenario_keys(prep, 100, first_seed=100)), ...]
    plan = Plan(jobs)
    with plan.compiling(workers=2):      # compiles in background threads from here
        ...                              # other work (the baselines, the landscapes)
        records = plan.run()             # {job name: (out, covs)}, numpy, seeds first

A job is one scenario (a `scenarios.Prepared`) with its PRNG keys; jobs of one model, episode
length, tick and obstacle count share a runner (`scenarios._runner(per_trial=True)`: world and
model params carry one entry per trial), so a drawn world or a second condition costs run time
only, no compile (compilation is most of a cold `make paper`). The records are those of
`scenarios.run`, trial for trial (the per-trial runner equals the shared one to ~1e-13).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import time
from dataclasses import dataclass

import numpy as np


@dataclass
class Job:
    name: str
    prep: object  # scenarios.Prepared
    keys: np.ndarray  # (trials, 2) uint32 PRNG keys
    steps: int | None = None  # None: the scenario's own episode length
    run_steps: int | None = None  # run this long (>= steps), records cut to `steps`: jobs of
    #                               several lengths then share the longest one's runner

    @property
    def episode_steps(self):
        return int(self.steps or self.prep.scenario.episode_steps)

    @property
    def runner_steps(self):
        return max(self.episode_steps, int(self.run_steps or 0))


def scenario_keys(prep, seeds, first_seed=0):
    """The keys `scenarios.run(prep, seeds, first_seed=...)` uses: 1000 * the scenario's seed +
    first_seed + 0..seeds-1."""
    import jax

    return np.asarray(jax.vmap(jax.random.PRNGKey)(
        np.arange(seeds) + 1000 * prep.scenario.seed + int(first_seed)))


def trial_keys(first, n):
    """Keys PRNGKey(first + 0..n-1) (the comparison's: every method the same)."""
    import jax

    return np.asarray(jax.vmap(jax.random.PRNGKey)(np.arange(n) + int(first)))


def _group_key(job):
    sc = job.prep.scenario
    return (id(job.prep.model), job.runner_steps, float(sc.params.dt),
            int(sc.params.obstacles.radius.shape[0]), sc.params.static)


class Plan:
    """The jobs grouped by runner, each group's arguments stacked (`sim_node.world.stack_params`
    pads schedules to the group's longest); `compiler_options` as `scenarios.run` takes it
    (None: `scenarios.quick_for` over these jobs)."""

    def __init__(self, jobs, compiler_options=None):
        from aicon_ros.experiments import scenarios as S

        names = [j.name for j in jobs]
        if len(set(names)) != len(names):
            raise ValueError("job names must be unique")
        self.jobs = {j.name: j for j in jobs}
        groups: dict = {}
        for j in jobs:
            groups.setdefault(_group_key(j), []).append(j)
        self.groups = list(groups.values())
        if compiler_options is None:
            compiler_options = S.quick_for([(g[0].prep, g[0].runner_steps,
                                             sum(len(j.keys) for j in g)) for g in self.groups])
        self._options = compiler_options
        self._futures: dict = {}
        self._pool = None
        self.compile_s: dict = {}  # group label -> seconds its compile took (in its thread)
        self.timing: dict = {}  # group label -> seconds its run took

    def _args(self, group):
        import jax

        from sim_node import world as W

        counts = [len(j.keys) for j in group]
        rows = np.repeat(np.arange(len(group)), counts)
        wp = W.stack_params([j.prep.scenario.params for j in group])
        wp = jax.tree.map(lambda x: np.asarray(x)[rows], wp)
        p0 = group[0].prep.params
        flat = np.stack([np.asarray(j.prep.params.flat) for j in group])[rows]
        return np.concatenate([j.keys for j in group]), type(p0)(flat, p0.layout), wp

    def _compile(self, i):
        from aicon_ros.experiments import scenarios as S

        group = self.groups[i]
        prep, steps = group[0].prep, group[0].runner_steps
        every = max(1, int(round(S.SAMPLE_PERIOD_S / float(prep.scenario.params.dt))))
        args = self._args(group)
        fn = S._runner(prep.model, steps, every, per_trial=True)
        options = S._options(self._options, prep, steps)
        t0 = time.perf_counter()
        exe = fn.lower(*args).compile(dict(options) if options else None)
        self.compile_s[self._label(group)] = time.perf_counter() - t0
        return exe, args

    @staticmethod
    def _label(group):
        return f"{group[0].prep.model.name}/{group[0].runner_steps}"

    def _future(self, i):
        if i not in self._futures:
            f = concurrent.futures.Future()
            try:
                f.set_result(self._compile(i))
            except Exception as exc:  # noqa: BLE001 - raised by result()
                f.set_exception(exc)
            self._futures[i] = f
        return self._futures[i]

    def _order(self):
        from aicon_ros.experiments.scenarios import compile_cost

        return sorted(range(len(self.groups)), key=lambda i: compile_cost(self.groups[i][0].prep),
                      reverse=True)

    @contextlib.contextmanager
    def compiling(self, workers=1):
        """Within the block, `workers` threads compile the groups' runners, biggest first
        (XLA compiles without the GIL); `run` takes each as it is ready. workers=0: `run`
        compiles them itself."""
        if workers > 0:
            self._pool = concurrent.futures.ThreadPoolExecutor(
                workers, thread_name_prefix="plan-compile")
            for i in self._order():
                self._futures[i] = self._pool.submit(self._compile, i)
        try:
            yield self
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def run(self, progress=None):
        """{job name: (out, covs)} for every job (numpy; out's arrays (trials, steps, ...),
        covs (trials, samples, 2, n, n)); self.timing and self.compile_s say how long each
        group's run and compile took.
        Groups run as their compiles finish; one still queued in the background pool is
        compiled here instead, so the calling thread never idles while compiles wait.
        `progress(done, total, label)` after each group."""
        import jax

        from aicon_ros.experiments import scenarios as S

        records = {}
        pending = self._order()
        total = len(pending)
        while pending:
            ready = [i for i in pending if i in self._futures and self._futures[i].done()
                     and not self._futures[i].cancelled()]
            if not ready:
                # the first one not yet started, taken from the pool (cancel() fails once a
                # worker runs it)
                mine = next((i for i in pending if i not in self._futures
                             or self._futures[i].cancelled() or self._futures[i].cancel()),
                            None)
                if mine is None:
                    concurrent.futures.wait([self._futures[i] for i in pending],
                                            return_when=concurrent.futures.FIRST_COMPLETED)
                    continue
                self._futures.pop(mine, None)
                ready = [mine]
            i = ready[0]
            pending.remove(i)
            group = self.groups[i]
            exe, args = self._future(i).result()
            t0 = time.perf_counter()
            out, covs = exe(*args)
            out = jax.tree.map(np.asarray, out)
            covs = np.asarray(covs)
            label = self._label(group)
            self.timing[label] = time.perf_counter() - t0
            every = max(1, int(round(S.SAMPLE_PERIOD_S / float(group[0].prep.scenario.params.dt))))
            start = 0
            for j in group:
                part = slice(start, start + len(j.keys))
                n = j.episode_steps  # a job run longer than its episode: cut back to it
                records[j.name] = ({key: v[part, :n] for key, v in out.items()},
                                   covs[part, :-(-n // every)])
                start = part.stop
            if progress is not None:
                progress(total - len(pending), total, label)
        return records
