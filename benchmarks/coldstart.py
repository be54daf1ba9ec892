"""The first run: what a fresh install spends compiling kernels, and where.

Run: ``python benchmarks/coldstart.py [--src DIR] [--label NAME] [--only NAMES] [--out DIR]
[--beside OTHER_SRC --beside-label before]``;
``python benchmarks/coldstart.py --write-plan`` records the compile plan the cold path's
worker processes follow (``meshslide.warmup.PLAN_FILE``) after the kernels change.

Every measurement runs in a fresh subprocess (``python coldstart.py --child ...``, which
runs the ``meshslide`` command line or a few lines of the API), with ``NUMBA_CACHE_DIR``
set to a cache folder of its own:

cold demo
    ``meshslide demo`` with an empty cache: what a new user waits for.
warm demo
    The same again on the cache the cold demo filled (the cache reused by the next
    process: it must compile nothing).
after the demo: FEATURE
    The first use of each other feature, each from a copy of the cache as the demo
    left it: the surface region, each transport, ``--boundary slide``, gather, spread,
    a slide in parts, ``--near``, several handles, and the first drag of the brush
    (its ``BrushSession``: press, drag, release, as the page runs them).
cold warm_up / after warm_up: ...
    ``meshslide.warm_up()`` with an empty cache, then the demo and the features on
    what it left (they should compile nothing).

Wall time is the child's, measured from outside; CPU time is the child's user + system
time with its compile processes' (``os.wait4``), which the load of a shared machine
changes less, though not little: a cold demo took 93 s of CPU at load 2.3, and one
with less to compile 141 s at load 6.  ``--beside OTHER_SRC`` runs another checkout's cold demo at the same
time as this one's, each with its own empty cache, so that both see the same load (the
figures before a change, side by side).  The
child records numba's compiler events (``numba:compile``): every function compiled,
with its time including the callees it compiles and without them ("self"); the table
lists the kernels that cost the most in the cold demo.  ``--src`` measures another
checkout's ``src`` folder (the figures before a change), ``--label`` names its column.
Writes ``coldstart-LABEL.json`` and ``coldstart.md`` (from every JSON there) to
``benchmarks/results/``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
ICT = ROOT / "src" / "meshslide" / "data" / "ict_face.obj"


# --------------------------------------------------------------------------- the child


def _watch_stages() -> dict:
    """Where numba's time goes, by stage: each compiler pass's own seconds (``numba:run_pass``
    events, the nested compiles of callees and the LLVM calls taken out), the seconds spent
    in LLVM (``numba:llvm_lock``: every llvmlite call holds the lock: optimisation, machine
    code, linking, IR parsing) and in the kernel cache's saves and loads (pickling the
    compiled objects).  Returns the dict the listeners fill (stage -> seconds)."""
    from numba.core import caching, event

    totals: dict = {}
    local = threading.local()

    def stack():
        s = getattr(local, "s", None)
        if s is None:
            s = local.s = []
        return s

    def begin():
        stack().append([time.perf_counter(), 0.0])

    def finish(stage):
        t0, inner = stack().pop()
        dt = time.perf_counter() - t0
        if stack():
            stack()[-1][1] += dt
        totals[stage] = totals.get(stage, 0.0) + dt - inner

    class Passes(event.Listener):
        def on_start(self, ev):
            begin()

        def on_end(self, ev):
            finish("pass: " + ev.data["name"].split(" [")[0])

    class Compiles(event.Listener):
        def on_start(self, ev):
            begin()

        def on_end(self, ev):
            finish("dispatcher, outside the passes")

    class Llvm(event.Listener):
        def on_start(self, ev):
            begin()

        def on_end(self, ev):
            finish("LLVM calls")

    event.register("numba:run_pass", Passes())
    event.register("numba:compile", Compiles())
    event.register("numba:llvm_lock", Llvm())

    def timed(name, fn):
        def wrapper(*a, **k):
            begin()
            try:
                return fn(*a, **k)
            finally:
                finish(name)
        return wrapper

    caching.Cache.save_overload = timed("cache: save (serialise, pickle, write)", caching.Cache.save_overload)
    caching.Cache.load_overload = timed("cache: load", caching.Cache.load_overload)
    return totals


def _child(out_json: str, what: str, argv: list[str]) -> int:
    """Run one measurement in this (fresh) process and write what numba compiled."""
    from numba.core import event

    records, stack = [], threading.local()

    class Compiles(event.Listener):
        def on_start(self, ev):
            s = getattr(stack, "s", None)
            if s is None:
                s = stack.s = []
            s.append([time.perf_counter(), 0.0])

        def on_end(self, ev):
            t0, inner = stack.s.pop()
            dt = time.perf_counter() - t0
            if stack.s:
                stack.s[-1][1] += dt
            d = ev.data["dispatcher"]
            f = d.py_func
            # A parallel kernel's serial twin (meshslide._jit.ParallelKernel) by a name of its own.
            twin = ":serial" if str(getattr(getattr(d, "_cache", None), "kernel_name", "")).endswith(":serial") else ""
            records.append({"name": f"{f.__module__}.{f.__qualname__}{twin}", "seconds": dt, "self": dt - inner,
                            "args": str(ev.data.get("args")), "nested": bool(stack.s)})

    event.register("numba:compile", Compiles())
    stages = _watch_stages()
    t0 = time.perf_counter()
    status = 0
    extra = {}
    if what == "cli":
        from meshslide.cli import main

        status = main(argv)
    elif what == "warm_up":
        import meshslide

        w = meshslide.warm_up()
        if w.error is not None:
            raise w.error
        extra["warm_up_steps"] = w.step_seconds
    elif what == "brush":
        import numpy as np

        from meshslide import load, warm_up
        from meshslide.viewer.session import BrushSession

        # As the page does: its warm-up in the background, the first press once it is ready
        # (the parallel loops go on compiling behind the drag).
        if not warm_up(background=True).wait():
            raise SystemExit("the warm-up failed")
        mesh = load(argv[0])
        near = np.array([float(x) for x in argv[1:4]])
        b = BrushSession(mesh, radius=float(argv[4]))
        pick = b.nearest(near)
        b.press_vertex(pick.vertex, pick)
        b.drag(np.array([0.0, float(argv[5]), 0.0]))
        b.release()
    else:
        raise SystemExit(f"unknown child kind {what!r}")
    seconds = time.perf_counter() - t0
    import meshslide

    pool = getattr(sys.modules.get("meshslide.warmup"), "last_compile", None) or {}
    extra["in_processes"] = {k: pool.get(k) for k in ("compiled", "processes", "seconds", "first_seconds", "failed")}
    # What the compile processes compiled, as records of their own (a job's callees are
    # compiled before it, so its seconds are its own).
    records += [{"name": j["name"], "seconds": j["seconds"], "self": j["seconds"], "args": j["args"],
                 "nested": False, "process": j["process"]} for j in pool.get("jobs", [])]
    pathlib.Path(out_json).write_text(json.dumps({"seconds_in_child": seconds, "compiles": records,
                                                  "stages": stages, "package": meshslide.__file__, **extra}))
    return status


# --------------------------------------------------------------------------- the parent


def _ict_geometry():
    """The demo's handle point, radius and a displacement, read from the OBJ with numpy
    alone (so that the parent compiles nothing)."""
    import numpy as np

    V = np.array([line.split()[1:4] for line in ICT.read_text().splitlines() if line.startswith("v ")], float)
    lo, hi = V.min(axis=0), V.max(axis=0)
    target = [lo[0] + 0.64 * (hi[0] - lo[0]), lo[1] + 0.80 * (hi[1] - lo[1]), hi[2]]
    radius = 0.12 * float(np.linalg.norm(hi - lo))
    return [f"{x:.6g}" for x in target], radius


def _scenarios(tmp: pathlib.Path):
    target, r = _ict_geometry()
    ict, out = str(ICT), str(tmp / "out.obj")
    near = ["--near", *target, "--radius", f"{r:.6g}"]
    d = ["-d", "0", f"{0.08 * r:.6g}", "0"]
    slide = ["-q", "slide", ict, out, *near, *d]
    handles = tmp / "handles.json"
    handles.write_text(json.dumps([
        {"near": [float(x) for x in target], "displacement": [0, 0.08 * r, 0], "radius": r},
        {"near": [-float(target[0]), float(target[1]), float(target[2])], "displacement": [0, 0.08 * r, 0], "radius": r}]))
    features = {
        "--near (default slide)": ("cli", slide),
        "surface region": ("cli", slide + ["--region", "surface"]),
        "normal-curve transport": ("cli", slide + ["--transport", "normal-curve"]),
        "upwind transport": ("cli", slide + ["--transport", "upwind"]),
        "paper's transport and chart": ("cli", slide + ["--transport", "paper", "--chart", "paper"]),
        "boundary slide": ("cli", slide + ["--boundary", "slide"]),
        "gather": ("cli", ["-q", "gather", ict, out, *near]),
        "spread": ("cli", ["-q", "spread", ict, out, *near]),
        "slide in parts (4)": ("cli", ["-q", "slide", ict, out, *near, "-d", "0", f"{0.5 * r:.6g}", "0", "--steps", "4"]),
        "several handles": ("cli", ["-q", "slide", ict, out, "--handles", str(handles)]),
        "first brush drag": ("brush", [ict, *target, f"{r:.6g}", f"{0.08 * r:.6g}"]),
    }
    demo = ("cli", ["-q", "demo", str(tmp / "demo")])
    return demo, features


def _start(src: pathlib.Path, cache: pathlib.Path, kind: str, argv: list[str], tmp: pathlib.Path) -> dict:
    """Start one measurement's child process (see :func:`_measure`)."""
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(cache)
    env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="child-", dir=tmp))
    out_json, err = tmp / "child.json", tmp / "stderr"
    with open(err, "w") as e:
        p = subprocess.Popen([sys.executable, __file__, "--child", str(out_json), kind, "--", *argv], env=env,
                             stdout=subprocess.DEVNULL, stderr=e)
    return {"p": p, "t0": time.perf_counter(), "out": out_json, "err": err, "src": src, "cache": cache,
            "what": f"{kind} {' '.join(argv)}"}


def _finish(h: dict) -> dict:
    """Wait for a child of :func:`_start` and read what it measured.  Its CPU time is its
    own user + system time with its compile processes' (``os.wait4``: the child's, so that
    two children running at once are told apart)."""
    _, status, usage = os.wait4(h["p"].pid, 0)
    wall = time.perf_counter() - h["t0"]
    h["p"].returncode = os.waitstatus_to_exitcode(status)
    if h["p"].returncode != 0:
        raise SystemExit(f"{h['what']} failed ({h['p'].returncode}):\n{h['err'].read_text()[-3000:]}")
    child = json.loads(h["out"].read_text())
    if not pathlib.Path(child["package"]).resolve().is_relative_to(h["src"]):
        raise SystemExit(f"the child imported {child['package']}, not the package in {h['src']}")
    load1 = os.getloadavg()[0]
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "load": load1, "n_compiled": len(child["compiles"]), "compiles": child["compiles"],
            "cache_files": sum(1 for _ in h["cache"].rglob("*.nbi")),
            "in_this_process": sum(1 for c in child["compiles"] if "process" not in c),
            **{k: v for k, v in child.items() if k in ("warm_up_steps", "stages", "in_processes")}}


def _measure(src: pathlib.Path, cache: pathlib.Path, kind: str, argv: list[str], tmp: pathlib.Path) -> dict:
    return _finish(_start(src, cache, kind, argv, tmp))


def _commit(src: pathlib.Path) -> str:
    try:
        return subprocess.run(["git", "-C", str(src), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (subprocess.CalledProcessError, OSError):
        return "?"


def run(src: pathlib.Path, label: str, only: set | None, say=print, save=None, commit=None, beside=None) -> dict:
    """Every measurement in turn; ``save(results)`` after each (a long run on a loaded
    machine keeps what it measured if it is stopped).  ``beside``: ``(src, results)`` of
    another version whose cold demo runs at the same time as this one's, into ``results``."""
    results = {"label": label, "src": str(src), "commit": commit or _commit(src),
               "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
               "cpus": os.cpu_count(), "runs": {}}
    with tempfile.TemporaryDirectory(prefix="meshslide-coldstart-") as t:
        tmp = pathlib.Path(t)
        demo, features = _scenarios(tmp)

        def want(name):
            return only is None or any(o in name for o in only)

        def record(name, cache, kind, argv):
            r = _measure(src, cache, kind, argv, tmp)
            results["runs"][name] = r
            say(f"{label:>8} {name:<40} wall {r['wall']:7.2f} s  cpu {r['cpu']:7.2f} s  "
                f"compiled {r['n_compiled']:4d}  load {r['load']:.1f}", flush=True)
            if save is not None:
                save(results)
            return r

        demo_cache = tmp / "cache-demo"
        if beside is not None:
            # The cold demo of both versions at once: the same load on both (a shared
            # machine's load swings from 2 to 6 within minutes).
            other_src, other = beside
            h = _start(other_src, tmp / "cache-beside", *demo, tmp)
            record("cold demo", demo_cache, *demo)
            r = _finish(h)
            other["runs"]["cold demo"] = r
            if save is not None:
                save(results)  # the other version's row too (save writes both)
            say(f"{other['label']:>8} {'cold demo':<40} wall {r['wall']:7.2f} s  cpu {r['cpu']:7.2f} s  "
                f"compiled {r['n_compiled']:4d}  load {r['load']:.1f}  (beside)", flush=True)
            if save is not None:
                save(results)  # with the other version's cold demo, which record() saved before it ended
        else:
            record("cold demo", demo_cache, *demo)
        if want("warm demo"):
            scratch = tmp / "cache-scratch"
            shutil.copytree(demo_cache, scratch)
            record("warm demo", scratch, *demo)
            shutil.rmtree(scratch)
        for name, (kind, argv) in features.items():
            if want(name):
                scratch = tmp / "cache-scratch"
                shutil.copytree(demo_cache, scratch)
                record(f"after the demo: {name}", scratch, kind, argv)
                shutil.rmtree(scratch)
        if want("warm_up") and (src / "meshslide" / "warmup.py").exists():
            wu_cache = tmp / "cache-warm-up"
            r = record("cold warm_up", wu_cache, "warm_up", [])
            if r is not None:
                for name, (kind, argv) in [("demo", demo)] + list(features.items()):
                    if want(name) or name == "demo":
                        record(f"after warm_up: {name}", wu_cache, kind, argv)
    return results


# --------------------------------------------------------------------------- the table


def _per_kernel(run: dict) -> dict:
    agg = {}
    for c in run["compiles"]:
        a = agg.setdefault(c["name"], {"n": 0, "self": 0.0, "incl": 0.0})
        a["n"] += 1
        a["self"] += c["self"]
        a["incl"] = max(a["incl"], c["seconds"])
    return agg


def _compiled_cell(m: dict) -> str:
    here = m.get("in_this_process", m["n_compiled"])
    return str(m["n_compiled"]) if here == m["n_compiled"] else f"{m['n_compiled']} ({here} here)"


def write_table(folder: pathlib.Path) -> pathlib.Path:
    runs = [json.loads(p.read_text()) for p in sorted(folder.glob("coldstart-*.json"))]
    runs.sort(key=lambda r: ({"before": 0, "after": 2}.get(r["label"], 1), r["label"]))
    lines = ["# The first run: compile times", "",
             "From `python benchmarks/coldstart.py` (each row a fresh process; `NUMBA_CACHE_DIR` a folder of its",
             "own, empty for the cold rows). Wall is the child's time from outside, CPU its user + system time;",
             "the machine has 2 cores shared with other work, so the load (1-minute average at the end of",
             "each row) says how far wall exceeds CPU (the compile processes' CPU included). \"compiled\" counts",
             "the functions numba compiled, \"(k here)\" those of them the command's own process compiled when",
             "compile processes did the rest. A column whose cold demo ran beside another's (`--beside`) ran at",
             "the same time as it, each with an empty cache of its own: the two saw one load, and each had",
             "about half the machine.", ""]
    for r in runs:
        lines.append(f"- **{r['label']}**: commit {r['commit']}, {r['date']}, {r['cpus']} CPUs")
    lines.append("")
    names = []
    for r in runs:
        for n in r["runs"]:
            if n not in names:
                names.append(n)
    head = "| measurement | " + " | ".join(f"{r['label']}: wall s | CPU s | compiled | load" for r in runs) + " |"
    lines += [head, "| --- |" + " ---: | ---: | ---: | ---: |" * len(runs)]
    for n in names:
        cells = []
        for r in runs:
            m = r["runs"].get(n)
            cells.append("| | | " if m is None else
                         f"{m['wall']:.1f} | {m['cpu']:.1f} | {_compiled_cell(m)} | {m['load']:.1f}")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines += ["", "## Where the cold demo's compile goes", "",
              "Per function numba compiled in the cold demo: specializations, seconds of its own (its callees'",
              "compiles taken out) summed over them, and its longest compile including callees. These are",
              "wall seconds in the child, so the load stretches them (compare a column's rows with each",
              "other, the columns by their CPU totals above). Sorted by the first column's own time.",
              "Where compile processes compiled, their seconds are in the column too (they run at once:",
              "the split is below the table).", ""]
    per = [_per_kernel(r["runs"]["cold demo"]) if "cold demo" in r["runs"] else {} for r in runs]
    keys = sorted(set().union(*per), key=lambda k: -max(p.get(k, {"self": 0})["self"] for p in per))
    lines += ["| kernel | " + " | ".join(f"{r['label']}: n | self s | incl s" for r in runs) + " |",
              "| --- |" + " ---: | ---: | ---: |" * len(runs)]
    totals = [(sum(a["n"] for a in p.values()), sum(a["self"] for a in p.values())) for p in per]
    lines.append("| **all** | " + " | ".join(f"**{n}** | **{s:.1f}** | " for n, s in totals) + " |")
    for k in keys[:40]:
        cells = []
        for p in per:
            a = p.get(k)
            cells.append("| | " if a is None else f"{a['n']} | {a['self']:.2f} | {a['incl']:.2f}")
        lines.append(f"| `{k.removeprefix('meshslide.')}` | " + " | ".join(cells) + " |")
    if len(keys) > 40:
        lines.append(f"| ({len(keys) - 40} more) | " + " | ".join("| | " for _ in per) + " |")
    # The stages are recorded in the command's own process: a run whose compile processes
    # did the compiling has none worth a column.
    staged = [r for r in runs if r["runs"].get("cold demo", {}).get("stages")
              and not (r["runs"]["cold demo"].get("in_processes") or {}).get("processes")]
    if staged:
        lines += ["", "## Where inside numba the cold demo's compile goes", "",
                  "Seconds of the cold demo's child by numba stage (`numba:run_pass` events, each pass's own",
                  "time with the nested compiles and the LLVM calls taken out; `numba:llvm_lock` for every",
                  "call into LLVM; the kernel cache's saves and loads timed around numba's methods). Wall",
                  "seconds in the child; the share of their sum beside each.", ""]
        st = [r["runs"]["cold demo"]["stages"] for r in staged]
        order = sorted(set().union(*st), key=lambda k: -max(s.get(k, 0.0) for s in st))
        lines += ["| stage | " + " | ".join(f"{r['label']}: s | share" for r in staged) + " |",
                  "| --- |" + " ---: | ---: |" * len(staged)]
        sums = [sum(s.values()) for s in st]
        lines.append("| **all** | " + " | ".join(f"**{t:.1f}** | " for t in sums) + " |")
        for k in order[:25]:
            lines.append(f"| {k} | " + " | ".join(
                f"{s.get(k, 0.0):.1f} | {100 * s.get(k, 0.0) / max(t, 1e-9):.0f} %" for s, t in zip(st, sums)) + " |")
    for r in runs:
        demo = r["runs"].get("cold demo", {})
        pool = demo.get("in_processes") or {}
        if pool.get("processes"):
            split = {}
            for c in demo["compiles"]:
                if "process" in c:
                    split[c["process"]] = split.get(c["process"], 0.0) + c["seconds"]
            here = sum(c["self"] for c in demo["compiles"] if "process" not in c)
            first = pool.get("first_seconds")
            lines += ["", f"{r['label']}: the cold demo's compile processes: " + ", ".join(
                f"process {k + 1} {v:.1f} s" for k, v in sorted(split.items())) +
                f" of compiling (wall, in the process); the demo's own process {here:.1f} s." +
                (f" The demo's own specializations were all compiled after {first:.1f} s of the "
                 f"{pool['seconds']:.1f} s the compile processes ran." if first else "")]
    for r in runs:
        steps = r["runs"].get("cold warm_up", {}).get("warm_up_steps")
        if steps:
            lines += ["", f"## {r['label']}: the cold warm_up's steps (wall s, in the child)", "",
                      "| step | s |", "| --- | ---: |"] + [f"| {k} | {v:.1f} |" for k, v in steps.items()]
    out = folder / "coldstart.md"
    out.write_text("\n".join(lines) + "\n")
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        rest = argv[argv.index("--") + 1:]
        return _child(argv[1], argv[2], rest)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--src", default=str(ROOT / "src"), help="the src folder to measure (default: this checkout's)")
    ap.add_argument("--label", default="after", help="the column's name in the table (default: after)")
    ap.add_argument("--only", nargs="*", help="measure only these (substrings of the names; the cold demo always runs)")
    ap.add_argument("--commit", help="the commit the measured src is at (default: asked of git in --src)")
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("--table-only", action="store_true", help="write coldstart.md from the JSON files already there")
    ap.add_argument("--beside", metavar="SRC", help="another src folder whose cold demo runs at the same time as this "
                                                    "one's (the same load on both), written as --beside-label")
    ap.add_argument("--beside-label", default="before")
    ap.add_argument("--beside-commit", help="the commit the --beside src is at (default: asked of git there)")
    ap.add_argument("--write-plan", action="store_true",
                    help="record what each warm-up step compiles into src/meshslide/compile_plan.json (after kernel edits)")
    a = ap.parse_args(argv)
    if a.write_plan:
        sys.path.insert(0, a.src)
        from meshslide.warmup import _write_plan

        return _write_plan()
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if not a.table_only:
        def save(res):
            tmp = out / f".coldstart-{a.label}.json.tmp"
            tmp.write_text(json.dumps(res, indent=1))
            tmp.replace(out / f"coldstart-{a.label}.json")

        beside = None
        if a.beside:
            other_src = pathlib.Path(a.beside).resolve()
            other = {"label": a.beside_label, "src": str(other_src), "commit": a.beside_commit or _commit(other_src),
                     "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                     "cpus": os.cpu_count(), "runs": {}}
            beside = (other_src, other)

        def save_both(res):
            save(res)
            if beside is not None and beside[1]["runs"]:
                tmp = out / f".coldstart-{beside[1]['label']}.json.tmp"
                tmp.write_text(json.dumps(beside[1], indent=1))
                tmp.replace(out / f"coldstart-{beside[1]['label']}.json")

        run(pathlib.Path(a.src).resolve(), a.label, set(a.only) if a.only else None, save=save_both, commit=a.commit,
            beside=beside)
    print(write_table(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
