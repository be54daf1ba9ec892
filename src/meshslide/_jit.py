"""The one place that sets numba's compilation flags.

Every kernel in meshslide is decorated with :func:`kernel`: cached (the compiled
code is kept in the kernel cache, :func:`kernel_cache_dir`, so a fresh process pays the
compile once per install and edit), ``nogil=True`` (a viewer or a bake can run kernels on threads),
and no ``fastmath`` (results must be reproducible bit for bit, and must not depend
on the thread count).  Kernels never set their own flags.
"""

from __future__ import annotations

import os

# numba's OpenMP threads wait for work between parallel kernels.  libgomp's default
# spins about 300k times before sleeping; with OMP_WAIT_POLICY=PASSIVE they sleep at
# once.  Both are wrong here: on a machine with other busy processes (a DCC app beside
# the brush, a farm node, CI) long spinning steals the cores the work needs (a 15k-vertex
# displace on 2 shared cores: 42-50 ms spinning, 23-27 ms passive), while sleeping at
# once makes every parallel kernel pay a wake-up (measured 120-160 us a launch, ten
# launches a stroke: 1.6 ms of a 4 ms stroke on 500 vertices).  A short spin keeps
# back-to-back kernels of one stroke warm (4-5 us a launch) and sleeps within tens of
# microseconds after.  The user's own settings win; they only take effect if set before
# OpenMP starts, which is the first parallel kernel.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = os.environ.get("MESHSLIDE_SPINCOUNT", "30000")

import hashlib  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba.core import caching as _caching  # noqa: E402
from numba.core import config as _numba_config  # noqa: E402
from numba.core.registry import CPUDispatcher as _Dispatcher  # noqa: E402

__all__ = ["kernel", "kernel_cache_dir", "kernel_sources_digest", "prange", "get_num_threads", "threads_for", "launch_seconds", "PARALLEL_MIN_WORK",
           "worker_slices", "slice_bounds"]

prange = numba.prange
# The threads the calling thread's parallel kernels run on, read in Python and handed to
# kernels that size their chunks by it (called inside a kernel it would stop the
# kernel from being cached).
get_num_threads = numba.get_num_threads

# Whether a slide's parallel kernels wake the pool's threads or run on the calling
# thread is decided by what a launch costs now, measured: back to back it was 3-7 us on
# most days and 0.6-2.6 ms on others (a shared virtual machine whose idle vCPU has to be
# scheduled again), when a 500-vertex stroke of ten kernels is 2-10 ms in all.  A fixed
# threshold was wrong on one kind of day or the other (8192 active vertices, set on a
# slow day, made the 4.4k-vertex stroke of the 221k-vertex sphere 25 ms where two
# threads took 17 ms on a quick one).  The work runs in parallel when the time two
# threads save on it exceeds twice the launches' cost; below PARALLEL_MIN_WORK items
# it never does (waking threads for a handful of vertices buys nothing measurable).
PARALLEL_MIN_WORK = 64
LAUNCH_REMEASURE = 10.0  # seconds a measured launch cost is trusted
_launch_cost: dict = {}  # thread count -> (seconds a launch, when measured)


def launch_seconds(n: int | None = None) -> float:
    """What one parallel loop's launch costs on ``n`` (default: the calling thread's)
    threads: the best of three empty launches, measured again after ``LAUNCH_REMEASURE``
    seconds (the first of the three pays the wake-up of sleeping threads)."""
    n = numba.get_num_threads() if n is None else n
    now = time.monotonic()
    cost, when = _launch_cost.get(n, (None, -np.inf))
    if cost is None or now - when > LAUNCH_REMEASURE:
        out = np.empty(2 * n)
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            _wake(out)
            best = min(best, time.perf_counter() - t0)
        cost = best
        _launch_cost[n] = (cost, now)
    return cost


@contextmanager
def threads_for(work: int, item_seconds: float = 4e-6, launches: int = 10):
    """Run the kernels inside on numba's configured threads when that pays, else on the
    calling thread alone.  ``work`` items (active vertices) of about ``item_seconds``
    each on one thread (a space's build: 2-8 us a vertex; a drag's locate: 0.3 us),
    done in ``launches`` parallel loops: they run in parallel when the time the threads
    save exceeds twice what the launches cost now (:func:`launch_seconds`).  Yields the
    thread count the kernels inside run on.  Results do not depend on the thread count
    (every parallel loop writes rows of its own); the setting is numba's per calling
    thread, so threads of a viewer or a bake do not affect each other."""
    n = numba.get_num_threads()
    if n == 1 or (work >= PARALLEL_MIN_WORK and
                  work * item_seconds * (1.0 - 1.0 / n) > 2.0 * launches * launch_seconds(n)):
        yield n
        return
    numba.set_num_threads(1)
    try:
        yield 1
    finally:
        numba.set_num_threads(n)


# --------------------------------------------------------------------------- the kernel cache
#
# numba's own cache=True keys a function's compiled code on its own file only: a kernel
# that calls a kernel of another file (locate_targets -> chart_point -> normal_curve ->
# vertex_normal_at cross four) keeps returning what the old callee computed after the
# callee is edited.  Here every kernel's cache lives in one folder named by a digest of
# all the package's kernel sources (and of numba's, numpy's and Python's versions), so
# an edit anywhere in them starts a new folder and no compiled code can be stale.  The
# folder is under NUMBA_CACHE_DIR when the user sets it (numba's own setting), else
# beside the sources (as numba's cache=True is), else in the user's cache folder when
# the package's folder cannot be written (a system-wide install).
_PACKAGE = Path(__file__).resolve().parent
_digest: str | None = None


def kernel_sources_digest() -> str:
    """The digest naming the kernel cache's folder: the package's modules that define or
    call kernels (those importing this module), and the versions that compiled them."""
    global _digest
    if _digest is None:
        h = hashlib.sha256(f"{numba.__version__} {np.__version__} {sys.version}".encode())
        for p in sorted(_PACKAGE.rglob("*.py")):
            text = p.read_bytes()
            if p.name == "_jit.py" or b"_jit import" in text:
                h.update(p.relative_to(_PACKAGE).as_posix().encode() + b"\0" + text + b"\0")
        _digest = h.hexdigest()[:16]
    return _digest


def _roots() -> list[Path]:
    """Where the kernel cache may live, first choice first."""
    if _numba_config.CACHE_DIR:
        return [Path(_numba_config.CACHE_DIR) / f"meshslide-{kernel_sources_digest()}"]
    from numba.misc.appdirs import AppDirs

    return [_PACKAGE / "__pycache__" / f"kernels-{kernel_sources_digest()}",
            Path(AppDirs(appname="meshslide", appauthor=False).user_cache_dir) / f"kernels-{kernel_sources_digest()}"]


def kernel_cache_dir() -> Path:
    """The folder the compiled kernels are kept in (created on first use)."""
    for root in _roots():
        try:
            root.mkdir(parents=True, exist_ok=True)
            if os.access(root, os.W_OK):
                return root
        except OSError:
            continue
    return _roots()[0]


def _prune_in_tree(current: Path) -> None:
    """Remove the in-tree folders of earlier sources: no process of this install can use
    them again (a user's NUMBA_CACHE_DIR is left to the user)."""
    for old in current.parent.glob("kernels-*"):
        if old != current and old.is_dir():
            shutil.rmtree(old, ignore_errors=True)


class _KernelLocator(_caching._SourceFileBackedLocatorMixin, _caching._CacheLocator):
    """numba's cache locator for meshslide's kernels: the folder of :func:`kernel_cache_dir`,
    one subfolder a subpackage (file names repeat across them)."""

    _root: Path | None = None

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        if _KernelLocator._root is None:
            root = kernel_cache_dir()
            fresh = not any(root.iterdir()) if root.is_dir() else True
            if fresh and root.parent == _PACKAGE / "__pycache__":
                _prune_in_tree(root)
            _KernelLocator._root = root
        try:
            sub = Path(py_file).resolve().parent.relative_to(_PACKAGE).as_posix().replace("/", "_") or "meshslide"
        except ValueError:
            sub = self.get_suitable_cache_subpath(py_file)
        self._cache_path = str(_KernelLocator._root / sub)

    def get_cache_path(self):
        return self._cache_path


class _KernelCacheImpl(_caching.CompileResultCacheImpl):
    _locator_classes = [_KernelLocator]


class _KernelCache(_caching.FunctionCache):
    _impl_class = _KernelCacheImpl

    def save_overload(self, sig, data):
        # numba saves a specialization by reading the function's index, adding it, writing
        # the index whole and naming the data file by the count: two processes saving
        # specializations of one function at once (the compile processes of a cold run,
        # or two tools started together) could drop one from the index or, interleaved,
        # leave one's data under the other's name.  One lock a cache folder orders them.
        with _folder_lock(Path(self._cache_path)):
            super().save_overload(sig, data)


@contextmanager
def _folder_lock(folder: Path):
    """An exclusive lock between processes on ``folder`` (its ``.lock`` file), where the
    platform has one (POSIX ``flock``); elsewhere none."""
    fd = None
    try:
        import fcntl

        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
        fcntl.flock(fd, fcntl.LOCK_EX)
    except (ImportError, OSError):
        # Not POSIX, or a folder that cannot be written (numba's save then fails quietly on
        # its own): numba's behaviour, unlocked.
        pass
    try:
        yield
    finally:
        if fd is not None:
            os.close(fd)


def kernel(fn=None, *, parallel: bool = False, nrt: bool = True):
    """Compile ``fn`` with meshslide's flags; ``parallel=True`` enables ``prange``.

    ``nrt=False`` is for the helpers the walking kernels call in their inner loops: they
    read and write the arrays they are handed but never allocate or keep one, so they
    need no reference counting.  With numba's runtime on, every call of a function
    taking arrays increfs and decrefs each of them with a locked (atomic) instruction on
    entry and exit, and a normal-curve step calls helpers handed ten arrays: half of a
    walk's time was spent in ``NRT_incref``/``NRT_decref`` (perf), and the walk ran 4.7
    times faster without them (8.3 -> 1.8 us over eight edges on a quad sphere).  A
    helper compiled this way that tried to allocate would fail to compile, not misbehave.
    """

    def wrap(f):
        # A kernel called from a kernel keeps numba's specialization for each call site's
        # types, constants (literals) and prange indices (uint64) included: compiled for
        # plain types it compiles once, but runs slower without its constants folded and
        # with signed indices checked for wraparound (docs/algorithm.md, the first run).
        d = numba.njit(nogil=True, parallel=parallel, fastmath=False, error_model="numpy", _nrt=nrt)(f)
        if isinstance(d, _Dispatcher):  # not with NUMBA_DISABLE_JIT=1
            d._cache = _KernelCache(f)  # what cache=True does (Dispatcher.enable_caching), with the locator above
        return d

    return wrap if fn is None else wrap(fn)


@kernel(parallel=True)
def _wake(out):  # an empty parallel loop: what a launch costs beyond its work
    for i in prange(out.size):
        out[i] = i


# How the walking kernels (the locate, the normal-curve transport, the fan) share their
# items: one worker a thread, each with its scratch allocated once (per chunk of items,
# the allocations, a 16 kB normals cache among them, were a quarter of a 69-vertex
# drag), worker ``w`` taking the slices ``w, w + n_workers, ...`` of SLICES_PER_WORKER a
# worker.  numba's OpenMP loop gives each thread a run of consecutive iterations (a
# static split; ``numba.parallel_chunksize`` does not change that with the OpenMP
# layer), so consecutive slices gave one thread most of the costly items where they sit
# together (near the handle the vertices walk beyond their ring: the koala's first drag
# took 1.8 ms on one thread and 1.7 on two; interleaved, 0.9 on two).  Which worker takes
# an item never changes its result.
SLICES_PER_WORKER = 8


@kernel(nrt=False)
def worker_slices(n, n_threads):
    """``(n_workers, n_slices)`` for ``n`` items on ``n_threads`` threads (see above)."""
    n_workers = max(1, min(n, n_threads))
    return n_workers, max(1, min(n, SLICES_PER_WORKER * n_workers))


@kernel(nrt=False)
def slice_bounds(sl, n, n_slices):
    """Items ``lo`` to ``hi`` of slice ``sl``."""
    return sl * n // n_slices, (sl + 1) * n // n_slices
