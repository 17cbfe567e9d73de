"""Install-time compilation of aicon_node's step, so that a first start with an empty cache
neither compiles nor traces (``make setup`` runs ``python -m aicon_ros.tools.precompile``).

For each model it warms up the node's compiled tick (as aicon_node does at start-up) with JAX's
persistent compilation cache pointed at :func:`aicon_ros.jaxsetup.install_cache_dir`, emptied
first so it holds only this install's entries (a node seeds its own cache from there), and
exports the tick (:func:`aicon_ros.nodes.runtime.export_tick`) into
``<prefix>/share/aicon_ros/exported``, so a node need not even trace it; the export's key (model
YAML, core source, JAX version) decides whether a node uses it.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from aicon_ros.jaxsetup import configure_jax, enable_compilation_cache, install_cache_dir


def precompile(models: list[str], cache_dir: Path, add: bool = False,
               exports: Path | None = None, contributions: list[str] = ()) -> None:
    """Compile each model's tick into `cache_dir` and export it into `exports` (default
    runtime.export_dir(); add=False empties both first); the models in `contributions` also
    with the per-regularity contributions on (aicon_node's `contributions:=true`, the demo)."""
    from aicon_ros.core import load_model
    from aicon_ros.nodes.runtime import ControllerRuntime, export_dir, export_tick, host_defaults

    exports = export_dir() if exports is None else Path(exports)
    if not add:
        shutil.rmtree(cache_dir, ignore_errors=True)
        shutil.rmtree(exports, ignore_errors=True)
    configure_jax()
    enable_compilation_cache(str(cache_dir), seed=False)
    for name, with_contributions in [(m, False) for m in models] + [
            (m, True) for m in contributions]:
        t0 = time.perf_counter()
        model = load_model(name)
        runtime = ControllerRuntime(model, host_defaults(model), with_contributions)
        runtime.warm_up()
        export_tick(runtime, name, exports)
        what = f"{name} with contributions" if with_contributions else name
        print(f"precompiled and exported {what} in {time.perf_counter() - t0:.1f} s",
              flush=True)


def main(argv=None) -> int:
    from aicon_ros.config import config_names

    p = argparse.ArgumentParser(prog="python -m aicon_ros.tools.precompile",
                                description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="*", help="model names (default: every config/models file)")
    p.add_argument("--cache-dir", default=str(install_cache_dir()))
    p.add_argument("--export-dir", default=None, help="where the exported ticks go (default "
                   "<prefix>/share/aicon_ros/exported)")
    p.add_argument("--contributions", nargs="*", default=[], metavar="MODEL",
                   help="models to compile with contributions on as well")
    p.add_argument("--add", action="store_true",
                   help="add to the cache instead of emptying it first (e.g. other XLA_FLAGS)")
    args = p.parse_args(argv)
    precompile(args.models or list(config_names("models")), Path(args.cache_dir), args.add,
               args.export_dir, args.contributions)
    return 0


if __name__ == "__main__":
    sys.exit(main())
