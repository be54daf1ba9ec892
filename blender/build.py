"""Build the Blender extension: ``python blender/build.py`` -> ``dist/meshslide-<version>-<platform>.zip``.

Each zip is a Blender 4.2+ extension that carries its Python dependencies as wheels
(``wheels = [...]`` in its ``blender_manifest.toml``): meshslide's own wheel, built
from this checkout, and numba and llvmlite for that platform, downloaded unmodified
from the package index (numpy is Blender's own).  Installing is *Install from Disk*
and nothing else.  One zip is made for every platform whose numba and llvmlite wheels
exist for Blender's Python (3.11); a platform without them is named and skipped.

    python blender/build.py                          # every platform with wheels
    python blender/build.py --platform linux-x64     # one (repeatable)
    python blender/build.py --no-wheels              # dist/meshslide-<version>.zip, no dependencies

The zip is assembled here with :mod:`zipfile` rather than by Blender's own builder
(``blender --command extension build``) so that building needs no Blender; the tests
install every zip into Blender and validate it with Blender's builder.  A zip is
written to a temporary name in ``dist/`` and renamed when whole, so a failed or
interrupted build leaves no partial zip.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SOURCE = HERE / "meshslide_blender"

# Blender's Python.  Blender 4.2 to 5.0 ship Python 3.11 and numpy 1.26; these numba and
# llvmlite releases support that numpy (the tests run them in bpy 5.0 with numpy 1.26.4).
PYTHON_VERSION = "3.11"
DEPENDENCIES = ("numba==0.68.1", "llvmlite==0.50.0")

# Blender's platform names -> the wheel platform tags its builds run.  pip expands a
# macOS tag to the older macOS versions; manylinux tags are listed one by one (Blender
# 4.2+ needs glibc 2.28).
PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "macos-arm64": ["macosx_14_0_arm64"],
    "macos-x64": ["macosx_14_0_x86_64"],
    "windows-x64": ["win_amd64"],
    "windows-arm64": ["win_arm64"],
}

EXCLUDE = re.compile(r"(^|/)(__pycache__|\.git)(/|$)|\.py[co]$|\.zip$|(^|/)\.")


class BuildError(RuntimeError):
    """A build step failed; the message says which and why."""


def manifest() -> dict:
    return tomllib.loads((SOURCE / "blender_manifest.toml").read_text())


def _pip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pip", *args], capture_output=True, text=True)


def meshslide_wheel(dest: Path) -> Path:
    """Build meshslide's own wheel from this checkout into ``dest``.

    It is built from a copy of the package's files, so that the checkout is left as it
    was (no ``build/`` folder) and no numba cache file beside the sources goes in."""
    src = dest / "src-copy"
    ignore = shutil.ignore_patterns("__pycache__", "*.py[co]", "*.nbi", "*.nbc", "*.egg-info")
    shutil.copytree(ROOT / "src", src / "src", ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    r = _pip("wheel", "--no-deps", "--quiet", "-w", str(dest), str(src))
    wheels = sorted(dest.glob("meshslide-*.whl"))
    if r.returncode or not wheels:
        raise BuildError(f"building meshslide's wheel failed:\n{r.stderr.strip()}")
    return wheels[-1]


def dependency_wheels(platform: str, dest: Path) -> list[Path] | None:
    """numba's and llvmlite's wheels for ``platform`` (downloaded into ``dest``), or None
    when the package index has none for it."""
    dest.mkdir(parents=True, exist_ok=True)
    tags = [a for tag in PLATFORMS[platform] for a in ("--platform", tag)]
    r = _pip("download", "--quiet", "--no-deps", "--only-binary=:all:", "--python-version", PYTHON_VERSION,
             "--implementation", "cp", *tags, "-d", str(dest), *DEPENDENCIES)
    if r.returncode:
        if "No matching distribution" in r.stderr or "Could not find a version" in r.stderr:
            return None
        raise BuildError(f"downloading the wheels for {platform} failed:\n{r.stderr.strip()}")
    found = sorted(dest.glob("*.whl"))
    names = {w.name.split("-")[0].lower() for w in found}
    if names != {"numba", "llvmlite"}:
        raise BuildError(f"expected numba's and llvmlite's wheels for {platform}; got {[w.name for w in found]}")
    return found


def manifest_text(wheels: list[str], platforms: list[str] | None) -> str:
    """The source manifest with ``wheels`` (and ``platforms``) set: inserted before its
    first table, so that they are top-level keys."""
    text = (SOURCE / "blender_manifest.toml").read_text()
    lines = text.splitlines(keepends=True)
    first_table = next((i for i, ln in enumerate(lines) if ln.startswith("[")), len(lines))
    extra = []
    if platforms is not None:
        extra.append("platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n")
    if wheels:
        extra.append("wheels = [\n" + "".join(f'  "./wheels/{w}",\n' for w in wheels) + "]\n")
    out = "".join(lines[:first_table]) + "".join(extra) + ("\n" if extra else "") + "".join(lines[first_table:])
    parsed = tomllib.loads(out)
    if parsed.get("wheels", []) != [f"./wheels/{w}" for w in wheels]:
        raise BuildError("the manifest's wheels did not come out as written")
    return out


def write_zip(target: Path, wheels: list[Path], platforms: list[str] | None) -> Path:
    """The extension zip: the add-on's files, the manifest with its wheels, the wheels."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            for path in sorted(SOURCE.rglob("*")):
                rel = path.relative_to(SOURCE).as_posix()
                if path.is_dir() or EXCLUDE.search(rel) or rel == "blender_manifest.toml":
                    continue
                z.write(path, rel)
            z.writestr("blender_manifest.toml", manifest_text([w.name for w in wheels], platforms))
            for w in wheels:
                # Wheels are compressed already: stored as they are, unmodified.
                z.write(w, f"wheels/{w.name}", compress_type=zipfile.ZIP_STORED)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)                   # mkstemp makes it private
        os.replace(tmp, target)
    except BaseException:
        os.unlink(tmp)
        raise
    return target


def build(platforms=None, *, wheels: bool = True, out: Path = ROOT / "dist", log=print) -> list[Path]:
    """Build the zips; returns their paths.  ``platforms`` None: every platform with wheels."""
    version = manifest()["version"]
    if not wheels:
        z = write_zip(out / f"meshslide-{version}.zip", [], None)
        log(f"no wheels: {z} (it needs meshslide, numba and llvmlite in Blender's Python already)")
        return [z]
    unknown = sorted(set(platforms or ()) - set(PLATFORMS))
    if unknown:
        raise BuildError(f"unknown platform {unknown[0]!r}; expected one of {', '.join(PLATFORMS)}")
    made = []
    with tempfile.TemporaryDirectory(prefix="meshslide-build-") as tmp:
        tmp = Path(tmp)
        own = meshslide_wheel(tmp / "own")
        if not own.name.startswith(f"meshslide-{version}-"):
            raise BuildError(f"the add-on's manifest says version {version}, meshslide's wheel is {own.name}")
        for platform in platforms or PLATFORMS:
            deps = dependency_wheels(platform, tmp / platform)
            if deps is None:
                log(f"{platform}: skipped (no numba / llvmlite wheels for Python {PYTHON_VERSION} on the package index)")
                continue
            z = write_zip(out / f"meshslide-{version}-{platform}.zip", [own, *deps], [platform])
            log(f"{platform}: {z} ({z.stat().st_size / 2**20:.1f} MiB: {', '.join(w.name for w in [own, *deps])})")
            made.append(z)
    if not made:
        raise BuildError("no platform had its wheels: nothing built")
    return made


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python blender/build.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--platform", action="append", choices=sorted(PLATFORMS),
                   help="a platform to build for (repeatable; default: every one with wheels)")
    p.add_argument("--no-wheels", action="store_true", help="build one zip without the dependencies' wheels")
    p.add_argument("--out", type=Path, default=ROOT / "dist", help="output folder (default: dist/)")
    a = p.parse_args(argv)
    try:
        build(a.platform, wheels=not a.no_wheels, out=a.out)
    except BuildError as e:
        print(f"build.py: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
