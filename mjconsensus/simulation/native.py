"""The consensus controller compiled to C and installed as MuJoCo's native control callback.

A Python ``mjcb_control`` takes the GIL and runs numpy code at every RK4 stage, which costs
an order of magnitude more than MuJoCo's own step for Example 1. This module compiles
``native_controller.c`` (the same formulas as :class:`~mjconsensus.simulation.controller.ConsensusController`,
sparse Laplacians) with the system C compiler against the headers and library shipped in
the ``mujoco`` package, and loads it with ctypes. It also holds a small stepping loop that
steps, checks for divergence and copies ``qpos``/``qvel`` after every step, so a whole dwell
interval runs without returning to Python.

Compilation happens at first use, never at import, into a cache directory
(``$MJCONSENSUS_CACHE``, else ``$XDG_CACHE_HOME/mjconsensus``, else ``~/.cache/mjconsensus``),
in a file named by a hash of the source, the MuJoCo version and the compile command, beside
a ``.sha256`` file with the library's own digest: a cached library whose digest does not match
(a damaged or truncated file), or that does not load, is compiled again. Processes that need
it at once (test workers, a parallel sweep) build it once: one compiles, holding a lock on
the directory, into a temporary file that it renames into place; the others wait and take it.
If anything fails (no compiler, no headers), :func:`load_library` raises
:class:`NativeUnavailable` saying why, and callers fall back to the Python controller.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjconsensus._util.files import write_atomic
from mjconsensus.simulation.control_plan import ControlPlan, Draws, Tally, first_sample, quantise
from mjconsensus.simulation.native_fields import FLAGS, WORK, c_header, ctypes_structure

__all__ = [
    "NativeUnavailable",
    "load_library",
    "native_available",
    "NativeController",
    "active",
    "cache_dir",
    "STOP_REASONS",
]

SOURCE = Path(__file__).with_name("native_controller.c")
CFLAGS = ("-O2", "-std=c11", "-fPIC", "-shared", "-fno-strict-aliasing")
DRAW_BLOCK = 64  # samples of draws a per-sample caller prepares at once (prepare_sample)

# mjc_run's return codes.
STOP_OK, STOP_WARNING, STOP_NONFINITE_STATE, STOP_NONFINITE_TORQUE, STOP_TORQUE_LIMIT = range(5)
STOP_REASONS = {
    STOP_WARNING: "warning",
    STOP_NONFINITE_STATE: "non-finite state",
    STOP_NONFINITE_TORQUE: "non-finite torque",
    STOP_TORQUE_LIMIT: "torque limit",
}

_INT_P = ctypes.POINTER(ctypes.c_int)
_DBL_P = ctypes.POINTER(ctypes.c_double)


class NativeUnavailable(RuntimeError):
    """The compiled controller cannot be built or loaded here (the message says why)."""


_Context = ctypes_structure()  # the ctypes mirror of mjc_ctx, from the same table as the C header
_F = FLAGS


def _mujoco_dir() -> Path:
    return Path(mujoco.__file__).resolve().parent


def _mujoco_library(pkg: Path) -> Path:
    libs = sorted(pkg.glob("libmujoco.so*")) + sorted(pkg.glob("libmujoco*.dylib"))
    if not libs:
        raise NativeUnavailable(f"no libmujoco shared library found in {pkg}")
    return libs[-1]


def cache_dir() -> Path:
    """Where the compiled library is kept: ``$MJCONSENSUS_CACHE``, else the user cache directory."""
    env = os.environ.get("MJCONSENSUS_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mjconsensus"


def compiler_command() -> list[str]:
    """``$CC`` split into words as make and a shell would (``CC="cc -DFOO"``), default ``cc``."""
    text = os.environ.get("CC") or "cc"
    try:
        words = shlex.split(text)
    except ValueError as e:
        raise NativeUnavailable(f"CC = {text!r} cannot be split into words ({e})") from None
    return words or ["cc"]


def _compile_command(compiler: list[str], src: Path, out: Path, pkg: Path, lib: Path, gen: Path) -> list[str]:
    return [
        *compiler,
        *CFLAGS,
        f"-I{gen}",
        f"-I{pkg / 'include'}",
        str(src),
        "-o",
        str(out),
        str(lib),
        f"-Wl,-rpath,{pkg}",
        "-lm",
    ]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _intact(library: Path, stamp: Path) -> bool:
    """The cached library is there and is what was built (its digest matches the one recorded)."""
    try:
        return library.is_file() and stamp.read_text().strip() == _digest(library)
    except OSError:
        return False


def _build(*, rebuild: bool = False) -> Path:
    """The path of the compiled library: the cached one if it is intact, else built now (``rebuild``: always)."""
    if not SOURCE.is_file():
        raise NativeUnavailable(f"C source {SOURCE.name} is not installed beside {Path(__file__).name}")
    if sys.platform not in ("linux", "darwin"):
        raise NativeUnavailable(
            f"building the native controller is only supported on Linux and macOS, not {sys.platform}"
        )
    compiler = compiler_command()
    if shutil.which(compiler[0]) is None:
        raise NativeUnavailable(f"no C compiler: {compiler[0]!r} is not on PATH (set CC to choose one)")
    pkg = _mujoco_dir()
    if not (pkg / "include" / "mujoco" / "mujoco.h").is_file():
        raise NativeUnavailable(f"the MuJoCo C headers are not in {pkg / 'include'}")
    lib = _mujoco_library(pkg)
    key_cmd = _compile_command(compiler, Path("SRC"), Path("OUT"), pkg, lib, Path("GEN"))
    headers = sorted((pkg / "include" / "mujoco").glob("*.h"))  # the struct layouts the library is built for
    header = c_header().encode()  # mjc_ctx, generated from native_fields.FIELDS
    parts = [SOURCE.read_bytes(), header, mujoco.__version__.encode(), " ".join(key_cmd).encode()] + [
        h.read_bytes() for h in headers
    ]
    key = hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]
    root = cache_dir()
    final = root / f"native_controller-{key}.so"
    stamp = final.with_suffix(".sha256")  # the library's own digest: a damaged cache file is rebuilt
    if not rebuild and _intact(final, stamp):
        return final
    try:
        root.mkdir(parents=True, exist_ok=True)
        lock = os.open(root, os.O_RDONLY)  # the directory itself is the lock: no file of its own
    except OSError as e:
        raise NativeUnavailable(f"cannot write to the cache directory {root} (set MJCONSENSUS_CACHE): {e}") from None
    try:
        # One build at a time (test workers, parallel sweeps): the others wait and take its library,
        # and a library and its digest file are always written by the same build.
        import fcntl  # Linux and macOS (checked above)

        fcntl.flock(lock, fcntl.LOCK_EX)
        if not rebuild and _intact(final, stamp):
            return final
        return _compile(compiler, pkg, lib, root, final, stamp, header)
    finally:
        os.close(lock)  # and the lock with it


def _compile(compiler: list[str], pkg: Path, lib: Path, root: Path, final: Path, stamp: Path, header: bytes) -> Path:
    """Compile into a temporary file, then its digest and the library into place (under the build lock)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=final.stem + ".", suffix=".tmp.so", dir=root)
        gen = Path(tempfile.mkdtemp(prefix=final.stem + ".", suffix=".include", dir=root))
        (gen / "mjc_ctx.h").write_bytes(header)
    except OSError as e:
        raise NativeUnavailable(f"cannot write to the cache directory {root} (set MJCONSENSUS_CACHE): {e}") from None
    os.close(fd)
    try:
        cmd = _compile_command(compiler, SOURCE, Path(tmp), pkg, lib, gen)
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise NativeUnavailable(f"running the C compiler failed: {e}") from None
        if res.returncode != 0:
            raise NativeUnavailable(f"compiling {SOURCE.name} failed ({' '.join(cmd)}):\n{res.stderr.strip()}")
        try:
            write_atomic(stamp, _digest(Path(tmp)).encode())
            os.replace(tmp, final)  # atomic: a concurrent build of the same key is identical
        except OSError as e:
            raise NativeUnavailable(
                f"cannot write to the cache directory {root} (set MJCONSENSUS_CACHE): {e}"
            ) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        shutil.rmtree(gen, ignore_errors=True)
    return final


_LIB: ctypes.CDLL | None = None
_LIB_ERROR: NativeUnavailable | None = None


def _open(path: Path) -> ctypes.CDLL:
    try:
        lib = ctypes.CDLL(str(path))
        size = lib.mjc_ctx_size()
    except (OSError, AttributeError) as e:
        raise NativeUnavailable(f"loading {path} failed: {e}") from None
    if size != ctypes.sizeof(_Context):
        raise NativeUnavailable(f"context layout mismatch: C {size} bytes, Python {ctypes.sizeof(_Context)}")
    return lib


def load_library() -> ctypes.CDLL:
    """Build (once per source/MuJoCo version, cached on disk) and load the native library."""
    global _LIB, _LIB_ERROR
    if _LIB is not None:
        return _LIB
    if _LIB_ERROR is not None:
        raise _LIB_ERROR
    try:
        try:
            lib = _open(_build())
        except NativeUnavailable as e:
            if "loading" not in str(e):
                raise
            lib = _open(_build(rebuild=True))  # a cached library that does not load (a damaged file): build it again
    except NativeUnavailable as e:
        _LIB_ERROR = e
        raise
    ctx_p = ctypes.POINTER(_Context)
    lib.mjc_set_context.argtypes = [ctx_p]
    lib.mjc_set_context.restype = None
    lib.mjc_torque.argtypes = [ctx_p, _DBL_P, _DBL_P, _DBL_P, _DBL_P]
    lib.mjc_torque.restype = None
    lib.mjc_measure.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctx_p, ctypes.c_longlong]
    lib.mjc_measure.restype = None
    lib.mjc_control.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.mjc_control.restype = None
    lib.mjc_run.argtypes = [
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctx_p,
        ctypes.c_int,
        ctypes.c_void_p,  # qpos_out, qvel_out, act_out: addresses (or None)
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_double,
        _INT_P,
    ]
    lib.mjc_run.restype = ctypes.c_int
    _LIB = lib
    return lib


def native_available() -> tuple[bool, str]:
    """``(True, "")`` if the native controller can be used, else ``(False, reason)``."""
    try:
        load_library()
    except NativeUnavailable as e:
        return False, str(e)
    return True, ""


def _int32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int32)


def _ptr(a: np.ndarray, kind):
    return a.ctypes.data_as(kind)


class _CSR:
    """A dense ``(n, n)`` matrix in compressed sparse rows, column indices sorted: what the C loop
    takes (built with numpy, so that a run does not import scipy.sparse for it)."""

    def __init__(self, L: np.ndarray) -> None:
        self.shape = L.shape
        rows, self.indices = np.nonzero(L)  # row-major: columns sorted within each row
        self.data = L[rows, self.indices]
        self.indptr = np.searchsorted(rows, np.arange(L.shape[0] + 1))
        self.nnz = len(self.data)

    @classmethod
    def of(cls, L) -> _CSR:
        L = np.asarray(L, dtype=float)
        if L.ndim != 2:
            raise ValueError(f"a Laplacian must be a matrix, got shape {L.shape}")
        return cls(L)


class NativeController:
    """Same torques as :class:`~mjconsensus.simulation.controller.ConsensusController`, in C.

    Built from the same :class:`~mjconsensus.simulation.control_plan.ControlPlan` and fed the
    same :class:`~mjconsensus.simulation.control_plan.Draws`. ``graph`` (an index into the
    plan's Laplacians) is set between steps; ``max_abs_torque`` is the largest torque asked for
    since construction, ``peak_applied`` the largest applied (:meth:`tally`). ``callback`` is the ctypes
    function pointer to install with :func:`~mjconsensus.simulation.mujoco_engine.control_callback`;
    it reads this controller only while :meth:`activate` is in effect.
    """

    error: BaseException | None = None  # the C code cannot raise; kept for the divergence check
    interrupted = False  # likewise: Ctrl-C is seen between calls into the C loop

    def __init__(self, world, plan: ControlPlan, records=None, *, external: str | None = None):
        lib = load_library()
        self._lib = lib
        n = plan.n
        if plan.observer and not world.has_observers:
            raise ValueError("the plan runs observers, the world has no observer actuators")
        csr = [_CSR.of(L) for L in plan.laplacians]
        edge_id = -np.ones((n, n), dtype=np.int32)
        edge_id[plan.edges[:, 0], plan.edges[:, 1]] = np.arange(plan.n_edges)
        for g, L in enumerate(csr):
            if L.shape != (n, n):
                raise ValueError(f"Laplacian {g} must be ({n}, {n}), got {L.shape}")
        offsets = np.cumsum([0] + [L.nnz for L in csr])
        keep: list[np.ndarray] = []  # every array the context points into lives as long as this controller
        self._keep = keep

        def arr(a, dtype=np.float64):
            a = np.ascontiguousarray(a, dtype=dtype)
            if a.size == 0:
                a = np.zeros(1, dtype=dtype)
            keep.append(a)
            return a

        rows = [np.repeat(np.arange(n), np.diff(L.indptr)) for L in csr]
        entries_edge = [edge_id[r, L.indices] for r, L in zip(rows, csr)]
        c = _Context()
        c.n, c.ngraph, c.graph = n, len(csr), 0
        c.flags = (
            (_F["F_OBSERVER"] if plan.observer else 0)
            | (_F["F_CONTINUOUS"] if plan.continuous else 0)
            | (_F["F_IDEAL_NET"] if plan.ideal_network else 0)
        )
        if external is not None:  # a Python controller gives each sample's action (u, or the torque)
            c.flags |= _F["F_EXTERNAL"] | (_F["F_TORQUE"] if external == "torque" else 0)
        self.action = arr(np.zeros(n))
        c.action = _ptr(self.action, _DBL_P)
        c.period, c.nedge, c.nch = plan.period, plan.n_edges, plan.channels
        c.net_delay, c.act_delay = plan.network_delay, plan.actuation_delay
        index = [world.link_qpos, world.link_dof, world.rotor_qpos, world.rotor_dof, world.actuator, world.link_sensor]
        c.link_qpos, c.link_dof, c.rotor_qpos, c.rotor_dof, c.actuator, c.sensor = (
            _ptr(arr(a, np.int32), _INT_P) for a in index
        )
        if plan.observer:
            c.obs_act = _ptr(arr(world.observer_act, np.int32), _INT_P)
            c.obs_ctrl = _ptr(arr(world.observer_ctrl, np.int32), _INT_P)
        c.indptr = _ptr(arr(np.concatenate([L.indptr + off for L, off in zip(csr, offsets[:-1])]), np.int32), _INT_P)
        c.indices = _ptr(arr(np.concatenate([L.indices for L in csr]), np.int32), _INT_P)
        c.data = _ptr(arr(np.concatenate([L.data for L in csr])), _DBL_P)
        c.edge = _ptr(arr(np.concatenate(entries_edge), np.int32), _INT_P)
        p = plan.nominal
        c.I, c.J, c.k, c.mgl = (_ptr(arr(a), _DBL_P) for a in (p.link_inertia, p.rotor_inertia, p.stiffness, p.mgl))
        c.hist = _ptr(arr(np.full((plan.network_delay + 1) * n, np.nan)), _DBL_P)
        c.hist_graph = _ptr(arr(np.zeros(plan.network_delay + 1), np.int32), _INT_P)
        c.last = _ptr(arr(np.full(plan.n_edges, np.nan)), _DBL_P)
        c.fifo = _ptr(arr(np.zeros((plan.actuation_delay + 1) * 2 * n)), _DBL_P)
        self._held = [arr(np.zeros(n)) for _ in range(3)]
        c.tau_app, c.u_app, c.y = (_ptr(a, _DBL_P) for a in self._held)
        c.work = _ptr(arr(np.zeros((n, WORK))), _DBL_P)
        self.observed = arr(np.zeros((WORK, n)))  # mjc_measure's result, one row per WORK_COLUMNS entry
        c.observed = _ptr(self.observed, _DBL_P)
        self.records = records
        if records is not None:
            for name in ("torque", "u", "measured"):
                a = getattr(records, name)
                if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape[1:] != (n,):
                    raise ValueError(f"records.{name} must be a C-contiguous float64 (rows, {n}) array")
            c.tau_out, c.u_out, c.y_out = (_ptr(getattr(records, k), _DBL_P) for k in ("torque", "u", "measured"))
            c.nrow = len(records.torque)
        c.K1[:], c.K2[:] = plan.K1.tolist(), plan.K2.tolist()
        if plan.K3 is not None:
            c.K3[:] = plan.K3.tolist()
        c.noise_std, c.angle_step, c.saturation = plan.noise_std, plan.angle_step, plan.saturation
        c.max_abs_torque = c.peak_applied = 0.0
        self._ctx = c
        self._ctx_p = ctypes.pointer(c)
        self._done = ctypes.c_int(0)
        self._done_p = ctypes.pointer(self._done)
        self.world, self.plan = world, plan
        self.K1, self.K2 = plan.K1, plan.K2
        self.n_graphs = len(csr)
        self.draws = Draws(plan)
        self._draws: tuple = (None, None)
        self._window = (0, 0)  # the samples whose draws the C code has: _window[0] .. _window[1] - 1

    @property
    def callback(self):
        return self._lib.mjc_control

    @property
    def graph(self) -> int:
        return self._ctx.graph

    @graph.setter
    def graph(self, g: int) -> None:
        if not 0 <= g < self.n_graphs:
            raise IndexError(f"graph index must be in 0..{self.n_graphs - 1}, got {g}")
        self._ctx.graph = int(g)

    @property
    def max_abs_torque(self) -> float:
        return float(self._ctx.max_abs_torque)

    @property
    def peak_applied(self) -> float:
        return float(self._ctx.peak_applied)

    @property
    def messages_sent(self) -> int:
        return int(self._ctx.sent)

    @property
    def messages_lost(self) -> int:
        return int(self._ctx.nlost)

    def tally(self) -> Tally:
        """The peaks and message counts so far."""
        c = self._ctx
        return Tally(float(c.peak_applied), float(c.max_abs_torque), int(c.sent), int(c.nlost))

    def restore(self, t: Tally) -> None:
        """Set the peaks and message counts back to ``t`` (a pass the run does not keep; mjc_run
        takes back a step that fails its checks itself)."""
        c = self._ctx
        c.peak_applied, c.max_abs_torque = t.peak_applied, t.peak_requested
        c.sent, c.nlost = t.messages_sent, t.messages_lost

    def activate(self) -> None:
        """Make the callback read this controller (one controller at a time per process)."""
        self._lib.mjc_set_context(self._ctx_p)

    def deactivate(self) -> None:
        """Detach it (the callback then does nothing)."""
        self._lib.mjc_set_context(None)

    def prepare(self, first_step: int, stop_step: int) -> None:
        """Hand the C code the draws of the samples taken on steps ``first_step .. stop_step - 1``."""
        a, b = first_sample(first_step, self.plan.period), first_sample(stop_step, self.plan.period)
        noise, lost = self.draws.take(a, b)
        self._draws = (noise, lost)  # kept alive while the C code reads them
        self._window = (a, b)
        c = self._ctx
        c.noise = None if noise is None else _ptr(noise, _DBL_P)
        c.lost = None if lost is None else lost.view(np.uint8).ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte))
        c.noise_base = c.lost_base = a

    def prepare_sample(self, k: int, stop_step: int) -> None:
        """:meth:`prepare` for the sample at step ``k`` (a multiple of the period), unless its draws
        are at hand already: else draws ahead, up to :data:`DRAW_BLOCK` samples (to ``stop_step``)."""
        s = k // self.plan.period
        if not self._window[0] <= s < self._window[1]:
            self.prepare(k, min(stop_step, k + DRAW_BLOCK * self.plan.period))

    def begin_step(self, k: int) -> None:
        """Step ``k`` is next: its first forward pass is its first integrator stage."""
        self._ctx.step, self._ctx.stage = int(k), 0

    def measure_link_angles(self, true_angles: np.ndarray, sample: int) -> np.ndarray:
        """What the encoders read at ``sample`` (the Python formula: used before the first step only)."""
        y = np.array(true_angles, dtype=float)
        noise = self._draws[0]
        if noise is not None:
            y = y + self.plan.noise_std * noise[sample - self._ctx.noise_base][:, 0]
        return quantise(y, self.plan.angle_step)

    def torque(self, q1: ArrayLike, dq1: ArrayLike, q2: ArrayLike, dq2: ArrayLike) -> np.ndarray:
        """``(N,)`` ideal torques for ``(N,)`` joint arrays (the C code, called directly; for tests)."""
        w = self.world
        m = w.model
        qpos, qvel, ctrl = np.zeros(m.nq), np.zeros(m.nv), np.zeros(m.nu)
        qpos[w.link_qpos], qvel[w.link_dof] = q1, dq1
        qpos[w.rotor_qpos], qvel[w.rotor_dof] = q2, dq2
        scratch = np.empty(3 * self.plan.n)  # the torque, u and y the C code holds are left alone
        args = (_ptr(a, _DBL_P) for a in (qpos, qvel, ctrl, scratch))
        self._lib.mjc_torque(self._ctx_p, *args)
        return ctrl[w.actuator]

    def measure(self, m: mujoco.MjModel, d: mujoco.MjData, sample: int) -> np.ndarray:
        """The measurement at ``sample`` between steps (its draws prepared): ``(WORK, N)``, one row per
        entry of ``native_fields.WORK_COLUMNS`` (the array is overwritten by the next call)."""
        self._lib.mjc_measure(m._address, d._address, self._ctx_p, sample)
        return self.observed

    def run(
        self,
        m: mujoco.MjModel,
        d: mujoco.MjData,
        first_step: int,
        nstep: int,
        qpos_out: np.ndarray | None,
        qvel_out: np.ndarray | None,
        act_out: np.ndarray | None,
        torque_limit: float | None,
    ) -> tuple[int, int]:
        """Take up to ``nstep`` steps from step ``first_step``; record into ``(nstep, nq)`` ... rows.

        Returns ``(steps_done, stop_code)``; ``stop_code`` is 0 unless a check failed after
        step ``steps_done + 1`` (which is then not recorded). The callback must be installed
        and :meth:`prepare` called for these steps.
        """
        for name, out, width in (
            ("qpos_out", qpos_out, m.nq),
            ("qvel_out", qvel_out, m.nv),
            ("act_out", act_out, m.na),
        ):
            if out is not None and (
                out.dtype != np.float64
                or not out.flags.c_contiguous
                or out.shape[0] < nstep
                or out.shape[1:] != (width,)
            ):
                raise ValueError(
                    f"{name} must be a C-contiguous float64 ({nstep}, {width}) array, got {out.dtype} {out.shape}"
                )
        return self.run_unchecked(
            m,
            d,
            first_step,
            nstep,
            None if qpos_out is None else qpos_out.ctypes.data,
            None if qvel_out is None else qvel_out.ctypes.data,
            None if act_out is None or m.na == 0 else act_out.ctypes.data,
            -1.0 if torque_limit is None else float(torque_limit),
        )

    def run_unchecked(
        self,
        m: mujoco.MjModel,
        d: mujoco.MjData,
        first_step: int,
        nstep: int,
        qpos_out: int | None,
        qvel_out: int | None,
        act_out: int | None,
        torque_limit: float,
    ) -> tuple[int, int]:
        """:meth:`run` with the rows given as addresses of ``(nstep, nq)`` ... float64 arrays
        and ``torque_limit < 0`` for none, unchecked (the per-sample loop of a Python controller)."""
        self._ctx.step = int(first_step)
        done = self._done
        calls = self._ctx.ncall
        code = self._lib.mjc_run(
            m._address, d._address, self._ctx_p, int(nstep), qpos_out, qvel_out, act_out, torque_limit, self._done_p
        )
        if self.records is not None:
            self.records.recorded = int(self._ctx.recorded)
        if nstep and self._ctx.ncall == calls:  # e.g. a second copy of libmujoco: its steps are not controlled
            raise RuntimeError(
                "MuJoCo stepped without calling the native controller: is it installed with control_callback?"
            )
        return done.value, code


@contextlib.contextmanager
def active(ctrl: NativeController) -> Iterator[None]:
    """Make ``ctrl`` the controller the native callback reads; always detach it after."""
    ctrl.activate()
    try:
        yield
    finally:
        ctrl.deactivate()
