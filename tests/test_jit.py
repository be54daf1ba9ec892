"""The kernel cache: no edit can make it stale, NUMBA_CACHE_DIR is honoured and reused."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import meshslide

PACKAGE = Path(meshslide.__file__).resolve().parent

CALLEE = "from .._jit import kernel\n\n\n@kernel\ndef callee(x):\n    return x + {k}\n"
CALLER = ("from .._jit import kernel\nfrom ._callee_for_test import callee\n\n\n"
          "@kernel\ndef caller(x):\n    return 10 * callee(x)\n")
RUN = ("import sys, numba\nfrom meshslide.core._caller_for_test import caller\n"
       "from meshslide._jit import kernel_cache_dir\n"
       "print(caller(1), caller.stats.cache_hits and 'hit' or 'compiled', kernel_cache_dir())\n")


@pytest.fixture
def package_copy(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(PACKAGE, src / "meshslide", ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (src / "meshslide" / "core" / "_caller_for_test.py").write_text(CALLER)
    return src


def _run(src, cache=None):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(src)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    value, how, folder = out.stdout.split()
    return int(value), how, Path(folder)


@pytest.mark.parametrize("user_dir", [False, True], ids=["beside the sources", "NUMBA_CACHE_DIR"])
def test_an_edited_callee_in_another_file_is_never_served_stale(package_copy, tmp_path, user_dir):
    cache = tmp_path / "user-cache" if user_dir else None
    callee = package_copy / "meshslide" / "core" / "_callee_for_test.py"
    callee.write_text(CALLEE.format(k=1))
    first = _run(package_copy, cache)
    assert first[:2] == (20, "compiled")
    assert _run(package_copy, cache)[:2] == (20, "hit")  # the next process reuses the cache
    callee.write_text(CALLEE.format(k=2))  # the caller's file is unchanged
    second = _run(package_copy, cache)
    assert second[:2] == (30, "compiled")
    assert second[2] != first[2]
    if user_dir:
        assert first[2].parent == cache and second[2].parent == cache
        assert any(first[2].rglob("*.nbi")) and any(second[2].rglob("*.nbi"))
    else:
        # Beside the sources; the folder of the edited-away sources is removed.
        assert second[2].parent == package_copy / "meshslide" / "__pycache__"
        assert not first[2].exists()


def test_the_digest_ignores_modules_without_kernels(package_copy):
    callee = package_copy / "meshslide" / "core" / "_callee_for_test.py"
    callee.write_text(CALLEE.format(k=1))
    before = _run(package_copy)[2]
    (package_copy / "meshslide" / "errors.py").write_text(
        (package_copy / "meshslide" / "errors.py").read_text() + "\n# an edit\n")
    after = _run(package_copy)
    assert after[2] == before and after[1] == "hit"

