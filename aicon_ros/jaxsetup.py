"""Process-wide JAX set-up, shared by aicon_node, the experiments, the benchmarks and the
install-time precompile (no ROS; nothing here imports the rest of the package).

* **Before the first compile**, or it has no effect: :func:`configure_jax` (CPU dispatch and
  XLA's CPU thread pool) and :func:`enable_compilation_cache` (JAX's persistent cache).
* **Install cache** (:func:`install_cache_dir`, ``<prefix>/share/aicon_ros/jax_cache``): what
  ``make setup`` compiles (``python -m aicon_ros.tools.precompile``). :func:`seed_cache` copies
  its entries into another cache directory where that one lacks them, so a node's first start
  with an empty cache does not compile.
* **Invalidation** is JAX's own: an entry's key hashes the computation, the compile options,
  the JAX/jaxlib version and the backend, so after a change of any of them a seeded entry is
  simply not found and the step is compiled as before (then cached).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

XLA_THREAD_VARS = ("PJRT_NPROC", "NPROC")  # what XLA's CPU client reads for its pool size


def configure_jax(xla_threads: int = 1) -> tuple[str, bool]:
    """Process-wide JAX settings for a latency-bound node, unless the user set them. Returns
    a line for the start-up log and whether it is a warning (the pool size came too late).

    The node always waits for the step's result at once, so CPU async dispatch only adds a
    thread hand-off (and a wake-up) per tick. `xla_threads` sizes XLA's CPU intra-op pool
    (through ``PJRT_NPROC``, read when JAX's CPU backend starts; 0: XLA's default, one thread
    per CPU). The step is a chain of tiny kernels: a second pool thread only adds hand-offs,
    which after the idle time between ticks cost more than they give (docs/design.md,
    "Latency after idle"). An environment that sets ``PJRT_NPROC`` or ``NPROC`` wins.
    """
    import jax

    if "JAX_CPU_ENABLE_ASYNC_DISPATCH" not in os.environ:
        jax.config.update("jax_cpu_enable_async_dispatch", False)
    for var in XLA_THREAD_VARS:
        if var in os.environ:
            return f"XLA CPU threads: {var}={os.environ[var]} from the environment", False
    if xla_threads == 0:
        return "XLA CPU threads: XLA's default (one per CPU)", False
    if _cpu_backend_started():
        return (f"XLA CPU threads: xla_threads={xla_threads} has no effect, JAX's CPU backend "
                "already started in this process", True)
    os.environ["PJRT_NPROC"] = str(int(xla_threads))
    return f"XLA CPU threads: {int(xla_threads)}", False


def _cpu_backend_started() -> bool:
    # JAX has no public query for a started backend; its registry is private, so a JAX
    # without it counts as started (nothing is changed then)
    try:
        from jax._src import xla_bridge
    except ImportError:
        return True
    return bool(getattr(xla_bridge, "_backends", {"unknown": None}))


def install_cache_dir() -> Path:
    return Path(sys.prefix) / "share" / "aicon_ros" / "jax_cache"


def seed_cache(cache_dir: str | os.PathLike[str], source: Path | None = None) -> int:
    """Copy install-time entries missing from ``cache_dir``; returns how many were copied.
    Never raises: a failed copy only means a compile at start-up."""
    source = install_cache_dir() if source is None else Path(source)
    copied = 0
    try:
        if not source.is_dir() or Path(cache_dir).resolve() == source.resolve():
            return 0
        for entry in source.iterdir():
            target = Path(cache_dir) / entry.name
            if entry.is_file() and not target.exists():
                tmp = target.with_name(f".{entry.name}.{os.getpid()}.tmp")
                shutil.copyfile(entry, tmp)
                os.replace(tmp, target)  # atomic: a concurrent reader sees all or nothing
                copied += 1
    except OSError:
        pass
    return copied


def enable_compilation_cache(path: str, seed: bool = True) -> str | None:
    """Turn on JAX's persistent compilation cache (before the first compile). Returns the dir.
    With ``seed``, install-time entries (:func:`seed_cache`) that the dir lacks are copied in
    first: a first start does not compile."""
    if not path:
        return None
    import jax

    path = os.path.expanduser(path)
    os.makedirs(path, exist_ok=True)
    if seed:
        seed_cache(path)
    jax.config.update("jax_compilation_cache_dir", path)
    # JAX's default also turns on a GPU autotune cache *inside this dir*, whose path then goes
    # into every entry's key (measured: the same step got a new key per cache dir, so entries
    # compiled at install time were never hit). CPU only: off, keys are path-free.
    jax.config.update("jax_persistent_cache_enable_xla_caches", "none")
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
