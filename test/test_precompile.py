"""Install-time compilation cache (no ROS): seeding a node's cache, path-free cache keys."""

from __future__ import annotations

import subprocess
import sys

from aicon_ros.nodes.precompile import seed_cache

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
    code = ("import sys, jax; from aicon_ros.nodes.runtime import enable_compilation_cache; "
            "enable_compilation_cache(sys.argv[1], seed=False); "
            "print(jax.config.jax_persistent_cache_enable_xla_caches)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "c")], check=True,
                         capture_output=True, text=True, timeout=120).stdout
    assert out.strip() == "none"
