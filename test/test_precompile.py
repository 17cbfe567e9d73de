"""Install-time compilation cache (no ROS): seeding a node's cache, path-free cache keys."""

from __future__ import annotations

import subprocess
import sys

import pytest

from aicon_ros.jaxsetup import seed_cache


def test_seed_copies_only_missing_entries_and_never_raises(tmp_path):
    src, dst = tmp_path / "install", tmp_path / "user"
    src.mkdir()
    dst.mkdir()
    (src / "jit_a-cache").write_bytes(b"a")
    (src / "jit_b-cache").write_bytes(b"b")
    (dst / "jit_b-cache").write_bytes(b"mine")
    assert seed_cache(dst, src) == 1
    assert (dst / "jit_a-cache").read_bytes() == b"a"
    assert (dst / "jit_b-cache").read_bytes() == b"mine"  # never overwritten
    assert seed_cache(dst, src) == 0
    assert seed_cache(dst, tmp_path / "missing") == 0
    assert seed_cache(src, src) == 0  # the install cache itself


def test_cache_keys_do_not_name_the_cache_dir(tmp_path):
    """JAX's default puts a GPU autotune dir inside the cache dir into the compile options,
    hence into every key (measured for the node's step: one key per cache dir, so install-time
    entries were never hit). It must be off once the cache is on."""
    code = ("import sys, jax; from aicon_ros.jaxsetup import enable_compilation_cache; "
            "enable_compilation_cache(sys.argv[1], seed=False); "
            "print(jax.config.jax_persistent_cache_enable_xla_caches)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "c")], check=True,
                         capture_output=True, text=True, timeout=120).stdout
    assert out.strip() == "none"


def _ticks(runtime, n=30, seed=0):
    import numpy as np

    rng = np.random.default_rng(seed)
    m = runtime.model
    size = sum(m.channels.values())
    state, outs = runtime.prior, []
    for _ in range(n):
        z = 1.0 + 0.1 * rng.normal(size=size)
        state, out = runtime.tick(state, z, np.full(size, np.nan),
                                  np.ones(len(m.channels), dtype=bool), runtime.params)
        outs.append(np.asarray(out))
    return np.array(outs)


@pytest.fixture(scope="module")
def base_export(tmp_path_factory):
    """(traced runtime of base, directory holding its export): one export for these tests."""
    from aicon_ros.core import load_model
    from aicon_ros.nodes.runtime import ControllerRuntime, export_tick, host_defaults

    m = load_model("base")
    traced = ControllerRuntime(m, host_defaults(m))
    directory = tmp_path_factory.mktemp("exports")
    export_tick(traced, "base", directory)
    return traced, directory


def test_exported_tick_is_loaded_and_computes_what_the_traced_one_does(base_export):
    """The install-time export replaces the trace at start-up; its results must be the traced
    tick's (same program; XLA may round an operation differently, ~1e-16, which 30 ticks of
    the filter amplify to ~1e-12)."""
    import numpy as np

    from aicon_ros.nodes.runtime import ControllerRuntime, host_defaults

    traced, directory = base_export
    m = traced.model
    loaded = ControllerRuntime(m, host_defaults(m), model_ref="base", export_from=directory)
    assert loaded.tick.source == "export"
    assert loaded.tick.info_layout == traced.tick.info_layout
    np.testing.assert_allclose(_ticks(loaded), _ticks(traced), rtol=1e-6, atol=1e-9)
    action, info, beliefs, _ = loaded.tick.unpack(_ticks(loaded, 1)[0])
    assert np.all(np.isfinite(action)) and "goal" in info and "target" in beliefs


def test_an_export_is_used_only_for_the_model_and_core_it_was_made_from(tmp_path, base_export):
    import shutil

    from aicon_ros.config import find_config
    from aicon_ros.core import load_model
    from aicon_ros.nodes.runtime import (
        ControllerRuntime,
        _export_paths,
        export_key,
        export_tick,
        host_defaults,
    )

    text = find_config("models", "base").read_text()
    same, changed = tmp_path / "same.yaml", tmp_path / "changed.yaml"
    same.write_text(text)
    changed.write_text(text.replace("iterations: 2", "iterations: 3"))
    assert export_key(str(same)) == export_key("base")
    assert export_key(str(changed)) != export_key("base")
    assert export_key("no_r3") != export_key("base")
    assert export_key("base", contributions=True) != export_key("base")

    m = load_model("base")
    exports = tmp_path / "exports"
    shutil.copytree(base_export[1], exports)  # a copy: this test breaks a file
    other = ControllerRuntime(load_model(str(changed)), host_defaults(m), model_ref=str(changed),
                              export_from=exports)
    assert other.tick.source.startswith("traced (no install-time export")
    blob, _ = _export_paths(exports, export_key("base"))
    blob.write_bytes(b"not an export")
    broken = ControllerRuntime(m, host_defaults(m), model_ref="base", export_from=exports)
    assert broken.tick.source.startswith("traced (install-time export unusable")
    assert _ticks(broken, 2).shape[0] == 2  # and it still runs

    # an export that loads but does not run (here: made for other input sizes) is dropped at
    # warm-up, which then traces
    e5 = load_model("e5_camera")
    export_tick(ControllerRuntime(e5, host_defaults(e5)), "e5_camera", exports)
    shutil.copy(_export_paths(exports, export_key("e5_camera"))[0], blob)
    shutil.copy(_export_paths(exports, export_key("e5_camera"))[1], _export_paths(
        exports, export_key("base"))[1])
    wrong = ControllerRuntime(m, host_defaults(m), model_ref="base", export_from=exports)
    assert wrong.tick.source == "export"
    wrong.warm_up()
    assert wrong.tick.source.startswith("traced (install-time export failed to run")
    assert _ticks(wrong, 2).shape[0] == 2
