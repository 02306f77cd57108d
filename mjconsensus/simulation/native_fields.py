"""The compiled controller's context ``mjc_ctx``: one field table makes the C struct and its ctypes mirror.

:data:`FIELDS` is the only place the layout is written. :func:`c_header` turns it into the C
``typedef struct {...} mjc_ctx;`` that ``native.py`` writes beside ``native_controller.c`` when
it compiles it (the header is part of the cache key), and :func:`ctypes_structure` into the
``ctypes.Structure`` that Python fills. ``mjc_ctx_size()`` is still compared on load, as a
last check that the compiler laid the struct out as ctypes does.
"""

from __future__ import annotations

import ctypes
from typing import Any

__all__ = ["FIELDS", "FLAGS", "WORK", "WORK_COLUMNS", "c_header", "ctypes_structure"]

# (name, C type, count (0: a scalar), what it holds). Types: int, long long, double, and
# pointers to them ("const int*", "double*", "const unsigned char*").
FIELDS: tuple[tuple[str, str, int, str], ...] = (
    ("n", "int", 0, "arms"),
    ("ngraph", "int", 0, "graphs"),
    ("graph", "int", 0, "active graph, 0..ngraph-1; set between steps"),
    ("flags", "int", 0, "F_* (FLAGS)"),
    ("period", "int", 0, "time steps per sample"),
    ("stage", "int", 0, "forward passes so far in this step (0 before the first)"),
    ("nedge", "int", 0, "directed edges of the union of the graphs"),
    ("nch", "int", 0, "measured channels per arm: 1 (link angle) or 4 (joints)"),
    ("net_delay", "int", 0, "network delay [samples]"),
    ("act_delay", "int", 0, "actuation delay [samples]"),
    ("step", "long long", 0, "the step being taken; advanced by mjc_run"),
    ("ncall", "long long", 0, "callback invocations"),
    ("recorded", "long long", 0, "rows of tau_out/u_out/y_out written (steps 0..recorded-1)"),
    ("nrow", "long long", 0, "rows available in the records"),
    ("noise_base", "long long", 0, "sample of the first row of noise"),
    ("lost_base", "long long", 0, "sample of the first row of lost"),
    ("sent", "long long", 0, "messages due so far (delivered or lost)"),
    ("nlost", "long long", 0, "of them, lost"),
    ("link_qpos", "const int*", 0, "(n,) index arrays, arm 1 first"),
    ("link_dof", "const int*", 0, ""),
    ("rotor_qpos", "const int*", 0, ""),
    ("rotor_dof", "const int*", 0, ""),
    ("actuator", "const int*", 0, ""),
    ("sensor", "const int*", 0, "(n,) sensordata address of the link-angle sensor"),
    ("obs_act", "const int*", 0, "(n,) act address of s_i1 (s_i1..s_i4 consecutive)"),
    ("obs_ctrl", "const int*", 0, "(n,) ctrl index of observer_1 (four consecutive)"),
    ("indptr", "const int*", 0, "(ngraph, n + 1) CSR row pointers into indices/data/edge"),
    ("indices", "const int*", 0, "column indices, all graphs one after another"),
    ("data", "const double*", 0, "Laplacian entries"),
    ("edge", "const int*", 0, "union edge id of each entry; -1 on the diagonal"),
    ("I", "const double*", 0, "(n,) nominal link inertia"),
    ("J", "const double*", 0, "(n,) nominal rotor inertia"),
    ("k", "const double*", 0, "(n,) nominal stiffness"),
    ("mgl", "const double*", 0, "(n,) nominal MgL"),
    ("noise", "const double*", 0, "(samples, n, nch) standard normal draws, or NULL"),
    ("lost", "const unsigned char*", 0, "(samples, nedge) 1 = lost, or NULL"),
    ("hist", "double*", 0, "(net_delay + 1, n) K2 x sent at each sample, a ring"),
    ("hist_graph", "int*", 0, "(net_delay + 1,) the graph whose edges carried them"),
    ("last", "double*", 0, "(nedge,) last message received; NaN: none yet"),
    ("fifo", "double*", 0, "(act_delay + 1, 2, n) (tau, u) of each sample, a ring"),
    ("tau_app", "double*", 0, "(n,) torque applied (held between samples)"),
    ("u_app", "double*", 0, "(n,) the u it realises"),
    ("y", "double*", 0, "(n,) measured link angle"),
    ("work", "double*", 0, "(MJC_WORK n,) per arm: measured joints, K2 x, K1 x, y, x3, x4"),
    ("action", "const double*", 0, "(n,) F_EXTERNAL: the action of this sample (u, or tau with F_TORQUE)"),
    ("tau_out", "double*", 0, "(nrow, n) records at the first stage of each step, or NULL"),
    ("u_out", "double*", 0, ""),
    ("y_out", "double*", 0, ""),
    ("K1", "double", 4, "protocol gains"),
    ("K2", "double", 4, ""),
    ("K3", "double", 4, "observer gain"),
    ("noise_std", "double", 0, "[rad, rad/s]"),
    ("angle_step", "double", 0, "encoder resolution [rad], 0: none"),
    ("saturation", "double", 0, "the motor's range [N m], inf: none"),
    ("max_abs_torque", "double", 0, "largest |tau| asked for; NaN once a torque was NaN"),
    ("peak_applied", "double", 0, "largest |tau| applied (after saturation)"),
)

# The bits of ``flags``.
FLAGS: dict[str, int] = {
    "F_OBSERVER": 1,  # link angle measured, observers in the activations
    "F_CONTINUOUS": 2,  # evaluated at every integrator stage
    "F_IDEAL_NET": 4,  # neighbours' current values
    "F_EXTERNAL": 8,  # the action of each sample is given (action), not computed: a Python controller
    "F_TORQUE": 16,  # with F_EXTERNAL: the action is the torque (else u, linearised here)
}

# Per arm, what measure() in native_controller.c writes into ``work`` (``W_<NAME>`` in C): x =
# columns 0..3, then the rotor's measured joint, the protocol's two dot products and the link angle.
WORK_COLUMNS = ("q_link", "dq_link", "x3", "x4", "q_rotor", "dq_rotor", "k2x", "k1x", "y")
WORK = len(WORK_COLUMNS)

_CTYPES = {"int": ctypes.c_int, "long long": ctypes.c_longlong, "double": ctypes.c_double}
_POINTED = {"int": ctypes.c_int, "double": ctypes.c_double, "unsigned char": ctypes.c_ubyte}


def _ctype(kind: str, count: int) -> Any:
    if kind.endswith("*"):
        return ctypes.POINTER(_POINTED[kind.removeprefix("const ").removesuffix("*").strip()])
    base: Any = _CTYPES[kind]
    return base * count if count else base


def c_header() -> str:
    """The C text of ``mjc_ctx`` and the ``F_*`` flags (``#include``d by native_controller.c)."""
    lines = [
        "/* Generated by mjconsensus/simulation/native_fields.py at build time: do not edit. */",
        "#ifndef MJC_CTX_H",
        "#define MJC_CTX_H",
        "enum { " + ", ".join(f"W_{c.upper()} = {i}" for i, c in enumerate(WORK_COLUMNS)) + f", MJC_WORK = {WORK} }};",
        "enum { " + ", ".join(f"{k} = {v}" for k, v in FLAGS.items()) + " };",
        "typedef struct {",
    ]
    for name, kind, count, doc in FIELDS:
        decl = f"{kind} {name}{f'[{count}]' if count else ''};"
        lines.append(f"  {decl:<40}" + (f"/* {doc} */" if doc else "").rstrip())
    lines += ["} mjc_ctx;", "#endif", ""]
    return "\n".join(line.rstrip() for line in lines)


def ctypes_structure() -> type[ctypes.Structure]:
    """The ``ctypes.Structure`` with the layout of :func:`c_header`'s ``mjc_ctx``."""
    return type("MjcContext", (ctypes.Structure,), {"_fields_": [(n, _ctype(k, c)) for n, k, c, _ in FIELDS]})
