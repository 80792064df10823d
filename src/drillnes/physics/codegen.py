"""The vector field, its Jacobian and its event functions specialised to a chain's topology, generated from
the packed description.

The generic kernels (:mod:`drillnes.physics.field`) loop over nodes, contacts and absorbers and read every offset
from ``ipar``. On the paper's rig the generic field costs about 140 ns an evaluation, against about 25 ns for the
same equations written out (``benchmarks/bench_chain_field.py``). A chain's *topology* fixes all of that: its
counts, which node carries which contact with which law, where the absorbers hang, the drive's kind, and whether
the speed loop's reference lags. That is everything ``ipar`` holds, plus the lag flag. So for a small chain the
field is generated as straight-line code: the same scalar laws of :mod:`~drillnes.physics.field`
(``spring_torque``, ``absorber_law``, ``friction_law``, ``switch_law``, ``loop_error``, ``loop_torque``), summed
in the generic code's order, with the offsets as literals. The generated field, Jacobian, event values and event
rates equal the generic ones bit for bit (``tests/test_codegen.py``), so the laws are still written once and
the generated code only wires them. Parameter values stay in ``fpar``: a new drive value or parameter does not
recompile.

The kernels take the topology inside their settings, as a value of a numba type that carries it
(:class:`TopologyType`). numba therefore compiles, and caches on disk, one kernel per topology (about 20 s on
this project's 2-core machines). The type's name also holds a hash of this file and of ``field.py``, so after
an edit to either the kernels recompile instead of loading stale code from the cache. The event-driven field
and the switch model's are topologies of their own: with both in one function, the event-driven field costs 2.5
times as much. Chains of more than :data:`MAX_SPECIALISED_NODES` nodes use the generic code: their loops cost
little per state, and each topology costs a compile.
"""

from __future__ import annotations

import hashlib
import inspect
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import numpy as np
import numpy.typing as npt
from numba import types
from numba.core import cgutils
from numba.extending import NativeValue, models, overload, register_model, typeof_impl, unbox

from . import field as F
from .chain import (
    AB_C,
    AB_J,
    AB_K_LIN,
    AB_K_NL,
    CT_B,
    CT_DELTA,
    CT_OMEGA_S,
    CT_T_C,
    CT_T_S,
    DR_IMPEDANCE,
    DR_INV_IMPEDANCE,
    DR_K_I,
    DR_K_M,
    DR_K_P,
    DR_OMEGA_REF,
    DR_TAU_HP,
    DR_TAU_REF,
    DR_TORQUE,
    DR_U,
    DRIVE_IMPEDANCE,
    DRIVE_PI,
    DRIVE_TORQUE,
    DRIVE_VOLTAGE,
    IP_ABSORBER_NODE,
    IP_ABSORBER_PAR,
    IP_CONTACT_LAW,
    IP_CONTACT_PAR,
    IP_DRIVE_KIND,
    IP_DRIVE_PAR,
    IP_N_ABSORBERS,
    IP_N_NODES,
    IP_NODE_CONTACT,
    IP_NODE_D,
    IP_NODE_J,
    IP_SPRING_C,
    IP_SPRING_K,
    N_AB_PAR,
    N_CT_PAR,
)

MAX_SPECIALISED_NODES = 4
# About a second of the generic kernels' work: a topology's own kernels take about 20 s to compile (2 cores), once
# per machine, and then make every integration of it 1.2-1.4 times as fast (benchmarks/bench_orbit.py).
SPECIALISE_AFTER_STEPS = 1_000_000
# A claim to compile a topology's kernels (_claim) older than this is stale [s]: compiling takes about 20 s.
CLAIM_LIFETIME = 600.0
# numba's option to compile a function without reference counting (private, and stable since numba 0.49): for the
# integration kernel's step loop and what it calls, which allocate nothing (see drillnes.solvers.kernel). numba
# refuses to compile a function so marked if it allocates.
NO_REFCOUNTS: Any = {"_nrt": False}  # Any: numba's typed option dicts do not list it
ARGUMENTS = ("topo", "x", "modes", "fpar", "ipar", "switch", "eta", "push", "out")
GENERIC = "generic"
# What the generated code is made from: a change to either file changes every topology's type, so numba's cache
# (keyed by the kernel's own file and the argument types) cannot hand back a kernel built from older code.
SOURCE_HASH = hashlib.sha1(
    b"".join(Path(__file__).with_name(name).read_bytes() for name in ("codegen.py", "field.py"))
).hexdigest()[:12]


class Topology:
    """The topology of a packed chain, as the kernels take it: ``spec`` is ``ipar`` and the lag flag written out
    (``"generic"`` for chains the generic field serves). Build it with :func:`topology`."""

    __slots__ = ("numba_type", "spec")

    def __init__(self, spec: str) -> None:
        self.spec = spec
        # numba types every argument of every call from Python; built once, the type costs that call nothing.
        self.numba_type = TopologyType(spec)

    def __repr__(self) -> str:
        return f"Topology({self.spec!r})"


class TopologyType(types.Type):
    """numba type of a :class:`Topology`: it carries the topology (and the generator's source hash), so each
    topology gets its own compiled kernels. It holds no data at run time."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        super().__init__(name=f"Topology({spec}; {SOURCE_HASH})")


@typeof_impl.register(Topology)
def _typeof_topology(value: Topology, context: Any) -> TopologyType:
    return value.numba_type


register_model(TopologyType)(models.OpaqueModel)


@unbox(TopologyType)  # type: ignore[untyped-decorator, no-untyped-call]  # numba leaves unbox unannotated
def _unbox_topology(typ: TopologyType, obj: Any, c: Any) -> NativeValue:
    return NativeValue(c.context.get_dummy_value(), is_error=cgutils.false_bit)  # type: ignore[no-untyped-call]  # as unbox


GENERIC_TOPOLOGY = Topology(GENERIC)
_specialised: dict[tuple[bytes, bool, bool], Topology] = {}
_steps: dict[tuple[bytes, bool, bool], int] = {}
_marked: set[str] = set()


def _key(fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64], switch: bool) -> tuple[bytes, bool, bool]:
    return ipar.tobytes(), bool(F.speed_loop(ipar) and F.has_lag(fpar, ipar)), bool(switch)


def _spec(ipar: npt.NDArray[np.int64], lag: bool, switch: bool) -> str:
    return ",".join(str(int(v)) for v in ipar) + (";lag" if lag else "") + (";switch" if switch else "")


def _marker(spec: str) -> Path:
    """A file that says this machine has compiled (so numba has cached) the kernels of ``spec`` from these
    sources: then later processes use them from their first run."""
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    name = hashlib.sha1(f"{SOURCE_HASH};{spec}".encode()).hexdigest()[:16]
    return Path(home) / "drillnes" / "kernels" / name


def topology(
    fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64], switch: bool, specialise: bool | None = None
) -> Topology:
    """The topology whose kernels integrate the packed chain (``fpar``, ``ipar``), event-driven or, with
    ``switch``, by Leine's switch model.

    By default (``specialise=None``) a chain of at most MAX_SPECIALISED_NODES nodes gets its own topology once
    this process has integrated it for SPECIALISE_AFTER_STEPS steps (:func:`count_steps`), or at once where this
    machine has compiled its kernels before (numba cached them); otherwise, and for longer chains, the generic
    one. Of the processes that cross the threshold together (a pool's workers), one compiles them (a lock file
    beside the record) and the others stay on the generic kernels until it has. So a single run never waits for
    a compile, and a batch, a continuation or a study pays it once on a machine and then runs at full speed. The
    two give the same trajectories bit for bit. ``specialise=True``
    asks for the chain's own topology at once (benchmarks, tests) and ``False`` for the generic one."""
    if not 2 <= int(ipar[IP_N_NODES]) <= MAX_SPECIALISED_NODES or specialise is False:
        return GENERIC_TOPOLOGY
    key = _key(fpar, ipar, switch)
    found = _specialised.get(key)
    if found is None:
        found = Topology(_spec(ipar, key[1], key[2]))
    if (
        specialise is None
        and not _marker(found.spec).exists()
        and (_steps.get(key, 0) < SPECIALISE_AFTER_STEPS or not _claim(found.spec))
    ):
        return GENERIC_TOPOLOGY
    _specialised[key] = found
    return found


def _claim(spec: str) -> bool:
    """Whether this process is to compile the kernels of ``spec``: True unless another live process of this
    machine has claimed them (a lock file beside the record, holding its pid) and is compiling them, so that
    the workers of a pool do not all compile the same kernels at once; they go on with the generic ones until
    the record appears. Where no lock can be written, every process compiles for itself."""
    lock = _marker(spec).with_suffix(".compiling")
    for _ in range(2):
        try:
            lock.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                pid = int(lock.read_text() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid == os.getpid():
                return True
            if pid > 0 and time.time() - lock.stat().st_mtime < CLAIM_LIFETIME and _alive(pid):
                return False
            lock.unlink(missing_ok=True)  # its process died (or it was never written): claim it afresh
            continue
        except OSError:
            return True
        with os.fdopen(fd, "w") as fh:
            fh.write(str(os.getpid()))
        return True
    return True


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def count_steps(
    fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64], switch: bool, steps: int, used: Topology
) -> None:
    """Record ``steps`` more integration steps of the chain (``fpar``, ``ipar``) in this process, integrated
    with the kernels of topology ``used`` (see :func:`topology`)."""
    key = _key(fpar, ipar, switch)
    _steps[key] = _steps.get(key, 0) + int(steps)
    if used.spec != GENERIC and used.spec not in _marked:
        _marked.add(used.spec)
        marker = _marker(used.spec)
        try:  # a cache that cannot be written costs later processes a second of generic work, no more
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
            marker.with_suffix(".compiling").unlink(missing_ok=True)
        except OSError:
            pass


def _parse(spec: str) -> tuple[list[int], bool, bool]:
    """(ipar, lag, switch) of a topology's spec."""
    ints, *flags = spec.split(";")
    return [int(v) for v in ints.split(",")], "lag" in flags, "switch" in flags


class _Layout:
    """Where a topology's parts sit in ``x``, ``fpar`` and ``ipar``, and the source of the terms the generated
    functions share (named as the generic field's: springs, absorbers, the speed loop's error, applied torques)."""

    def __init__(self, spec: str) -> None:
        ip, self.lag, self.switch = _parse(spec)
        self.ip = ip
        n, na = self.n, self.na = ip[IP_N_NODES], ip[IP_N_ABSORBERS]
        self.kind = ip[IP_DRIVE_KIND]
        self.speed_loop = self.kind in (DRIVE_PI, DRIVE_IMPEDANCE)
        self.nj, self.nd, self.cp = ip[IP_NODE_J], ip[IP_NODE_D], ip[IP_CONTACT_PAR]
        self.sk, self.sc, self.ap, self.dp = ip[IP_SPRING_K], ip[IP_SPRING_C], ip[IP_ABSORBER_PAR], ip[IP_DRIVE_PAR]
        self.node_contact = ip[ip[IP_NODE_CONTACT] : ip[IP_NODE_CONTACT] + n]
        self.contact_node = [i for i in range(n) if self.node_contact[i] >= 0]
        self.absorber_node = ip[ip[IP_ABSORBER_NODE] : ip[IP_ABSORBER_NODE] + na]
        self.idr = int(F.drive_index.py_func(n, na))
        self.n_states = self.idr + (1 + int(self.lag) + int(self.kind == DRIVE_IMPEDANCE) if self.speed_loop else 0)
        self.mean = self.idr + (2 if self.lag else 1) * (1 if self.kind == DRIVE_IMPEDANCE else 0)

    def om(self, i: int) -> int:
        return int(F.omega_index.py_func(i, self.n))

    def ia(self, j: int) -> int:
        return int(F.absorber_index.py_func(j, self.n))

    def absorber_par(self, j: int, column: int) -> str:
        return f"fpar[{self.ap + N_AB_PAR * j + column}]"

    def contact_pars(self, c: int) -> str:
        """The law code and the five parameters of contact c, as friction_law takes them."""
        q = self.cp + N_CT_PAR * c
        pars = ", ".join(f"fpar[{q + k}]" for k in (CT_T_S, CT_T_C, CT_OMEGA_S, CT_DELTA, CT_B))
        return f"{self.ip[self.ip[IP_CONTACT_LAW] + c]}, {pars}"

    def spring(self, i: int) -> str:
        """spring_i, the torque of spring i (twist alpha[i + 1]). The generic field computes the same expression
        at both its ends, so sums using it once equal its own."""
        rel = f"x[{self.om(i + 1)}] - x[{self.om(i)}]"
        return f"spring_{i} = F.spring_torque(fpar[{self.sk + i}], fpar[{self.sc + i}], x[{i}], {rel})"

    def absorber(self, j: int) -> list[str]:
        ia = self.ia(j)
        pars = ", ".join(self.absorber_par(j, k) for k in (AB_K_LIN, AB_K_NL, AB_C))
        return [
            f"rel_{j} = x[{ia + 1}] - x[{self.om(self.absorber_node[j])}]",
            f"absorber_{j} = F.absorber_law({pars}, x[{ia}], rel_{j})",
        ]

    def error(self, v: str = "x", rate: bool = False) -> str:
        """The speed loop's error (loop_error) at ``v``, or its rate along ``v`` = dx/dt (speed_error_rate)."""
        ref = f"{v}[{self.idr + 1}]" if self.lag else ("0.0" if rate else f"fpar[{self.dp + DR_OMEGA_REF}]")
        w0, w1 = f"{v}[{self.om(0)}]", f"{v}[{self.om(1)}]"
        rest = f"{v}[{self.mean}], fpar[{self.dp + DR_INV_IMPEDANCE}]"
        return f"F.loop_error({ref}, {w0}, fpar[{self.sk}], fpar[{self.sc}], {v}[0], {w1}, {rest})"

    def node_terms(self, i: int) -> list[str]:
        """Statements computing what applied_i needs: the springs on either side, the node's absorbers and, on
        the top of a speed loop, the error."""
        lines = [self.spring(k) for k in (i - 1, i) if 0 <= k < self.n - 1]
        for j, node in enumerate(self.absorber_node):
            if node == i:
                lines += self.absorber(j)
        if i == 0 and self.speed_loop:
            lines.append(f"error = {self.error()}")
        return lines

    def applied(self, i: int) -> str:
        """applied_i, the torque on node i from everything but its contact (applied_torque), summed left to
        right as the generic applied_torque accumulates (t = -d w; t += ...; t -= ...)."""
        expr = f"applied_{i} = -fpar[{self.nd + i}] * x[{self.om(i)}]"
        if i == 0:
            dp = self.dp
            if self.kind == DRIVE_VOLTAGE:
                expr += f" + fpar[{dp + DR_K_M}] * fpar[{dp + DR_U}]"
            elif self.kind == DRIVE_TORQUE:
                expr += f" + fpar[{dp + DR_TORQUE}]"
            else:
                expr += f" + F.loop_torque(fpar[{dp + DR_K_P}], fpar[{dp + DR_K_I}], error, x[{self.idr}])"
        if i > 0:
            expr += f" - spring_{i - 1}"
        if i < self.n - 1:
            expr += f" + spring_{i}"
        return expr + "".join(f" + absorber_{j}" for j, node in enumerate(self.absorber_node) if node == i)

    def applied_rate(self, i: int) -> list[str]:
        """Statements computing rate_i, d applied_i / dt along f = dx/dt (applied_torque_rate), in its order."""
        iw = self.om(i)
        lines = [f"rate_{i} = -fpar[{self.nd + i}] * f[{iw}]"]
        if i == 0 and self.speed_loop:
            dp = self.dp
            rate = f"fpar[{dp + DR_K_P}] * {self.error('f', rate=True)} + fpar[{dp + DR_K_I}] * f[{self.idr}]"
            lines.append(f"rate_{i} += {rate}")
        if i > 0:
            k = i - 1
            rel = f"f[{iw}] - f[{self.om(k)}]"
            lines.append(f"rate_{i} -= F.spring_torque(fpar[{self.sk + k}], fpar[{self.sc + k}], f[{k}], {rel})")
        if i < self.n - 1:
            rel = f"f[{self.om(i + 1)}] - f[{iw}]"
            lines.append(f"rate_{i} += F.spring_torque(fpar[{self.sk + i}], fpar[{self.sc + i}], f[{i}], {rel})")
        for j, node in enumerate(self.absorber_node):
            if node == i:
                ia, k_lin, k_nl = self.ia(j), self.absorber_par(j, AB_K_LIN), self.absorber_par(j, AB_K_NL)
                damping = f"{self.absorber_par(j, AB_C)} * (f[{ia + 1}] - f[{iw}])"
                lines.append(f"rate_{i} += ({k_lin} + 3.0 * {k_nl} * x[{ia}] * x[{ia}]) * f[{ia}] + {damping}")
        return lines


def _function(arguments: str, lines: list[str], name: str = "impl") -> str:
    """Source of ``def name(arguments)`` with the given body. Its arguments are annotated as the overload's own
    typing function's: numba checks that the two signatures are the same."""
    annotated = ", ".join(f"{a.strip()}: Any" for a in arguments.split(","))
    return "\n".join([f"def {name}({annotated}):", *("    " + line for line in lines)]) + "\n"


def field_source(spec: str) -> str:
    """Python source of ``impl(topo, x, modes, fpar, ipar, switch, eta, push, out)``, the field of topology
    ``spec`` (the generic chain_field's arguments and result; the scalar laws are referenced as ``F.*``). A
    topology of the switch model ignores ``modes``; an event-driven one ignores ``switch``, ``eta`` and ``push``."""
    t = _Layout(spec)
    lines = [f"out[{i - 1}] = x[{t.om(i)}] - x[{t.om(i - 1)}]" for i in range(1, t.n)]
    lines += [t.spring(i) for i in range(t.n - 1)]
    for j in range(t.na):
        lines += t.absorber(j)
    if t.speed_loop:
        lines.append(f"error = {t.error()}")
    for i in range(t.n):
        iw, c, inertia = t.om(i), t.node_contact[i], f"fpar[{t.nj + i}]"
        lines.append(t.applied(i))
        if c < 0:
            lines.append(f"out[{iw}] = (applied_{i} - 0.0) / {inertia}")
        elif t.switch:
            friction = f"F.switch_law({t.contact_pars(c)}, x[{iw}], applied_{i}, {inertia}, eta, push)"
            lines.append(f"out[{iw}] = (applied_{i} - {friction}) / {inertia}")
        else:
            friction = f"F.friction_law({t.contact_pars(c)}, float(modes[{c}]), x[{iw}])"
            lines += [
                f"if modes[{c}] == 0:",
                f"    out[{iw}] = 0.0",
                "else:",
                f"    out[{iw}] = (applied_{i} - {friction}) / {inertia}",
            ]
    for j in range(t.na):
        ia = t.ia(j)
        lines += [f"out[{ia}] = rel_{j}", f"out[{ia + 1}] = -absorber_{j} / {t.absorber_par(j, AB_J)}"]
    if t.speed_loop:
        dp, idr = t.dp, t.idr
        lines.append(f"out[{idr}] = error")
        if t.lag:
            lines.append(f"out[{idr + 1}] = (fpar[{dp + DR_OMEGA_REF}] - x[{idr + 1}]) / fpar[{dp + DR_TAU_REF}]")
        if t.kind == DRIVE_IMPEDANCE:
            im = idr + (2 if t.lag else 1)
            lines.append(f"out[{im}] = (-spring_0 - x[{im}]) / fpar[{dp + DR_TAU_HP}]")
    return _function(", ".join(ARGUMENTS), lines)


def event_value_source(spec: str) -> str:
    """Python source of ``impl(topo, c, mode, x, fpar, ipar)``, event_value of topology ``spec``: mode * omega in
    slip, T_s (1 + STICK_MARGIN) - |applied torque| in stick."""
    t = _Layout(spec)
    lines = []
    for c, i in enumerate(t.contact_node):
        t_s = f"fpar[{t.cp + N_CT_PAR * c + CT_T_S}]"
        lines += [f"if c == {c}:", "    if mode != 0:", f"        return mode * x[{t.om(i)}]"]
        lines += ["    " + line for line in [*t.node_terms(i), t.applied(i)]]
        lines.append(f"    return {t_s} * (1.0 + {F.STICK_MARGIN!r}) - abs(applied_{i})")
    return _function("topo, c, mode, x, fpar, ipar", [*lines, "return 0.0"])


def event_rate_source(spec: str) -> str:
    """Python source of ``impl(topo, c, mode, x, f, fpar, ipar)``, event_rate of topology ``spec``: d event_value
    / dt along the field ``f`` at ``x``."""
    t = _Layout(spec)
    lines = []
    for c, i in enumerate(t.contact_node):
        lines += [f"if c == {c}:", "    if mode != 0:", f"        return mode * f[{t.om(i)}]"]
        lines += ["    " + line for line in [*t.node_terms(i), t.applied(i), *t.applied_rate(i)]]
        lines.append(f"    return (-1.0 if applied_{i} > 0 else 1.0) * rate_{i}")
    return _function("topo, c, mode, x, f, fpar, ipar", [*lines, "return 0.0"])


def jacobian_source(spec: str) -> str:
    """Python source of ``impl(topo, x, modes, fpar, ipar, a)``, the analytic Jacobian of the event-driven field
    of topology ``spec``: the generic chain_jacobian's statements in its order, with the offsets resolved."""
    t = _Layout(spec)
    m, idr, dp, sk, sc = t.n_states, t.idr, t.dp, t.sk, t.sc
    lines = [f"for r in range({m}):", f"    for k in range({m}):", "        a[r, k] = 0.0"]

    def speed_error_gradient(row: int, scale: str) -> list[str]:
        """a[row] += scale * d speed_error / dx (add_speed_error_gradient)."""
        out = [f"a[{row}, {t.om(0)}] -= {scale}"]
        if t.lag:
            out.append(f"a[{row}, {idr + 1}] += {scale}")
        if t.kind == DRIVE_IMPEDANCE:
            out += [
                f"s_imp = {scale} / fpar[{dp + DR_IMPEDANCE}]",
                f"a[{row}, 0] += s_imp * fpar[{sk}]",
                f"a[{row}, {t.om(1)}] += s_imp * fpar[{sc}]",
                f"a[{row}, {t.om(0)}] -= s_imp * fpar[{sc}]",
                f"a[{row}, {idr + (2 if t.lag else 1)}] += s_imp",
            ]
        return out

    for i in range(1, t.n):
        lines += [f"a[{i - 1}, {t.om(i)}] = 1.0", f"a[{i - 1}, {t.om(i - 1)}] = -1.0"]
    for i in range(t.n):
        iw, c = t.om(i), t.node_contact[i]
        row = [f"a[{iw}, {iw}] -= fpar[{t.nd + i}]"]  # applied_torque_gradient, then the friction's slope
        if i == 0 and t.speed_loop:
            row += [*speed_error_gradient(iw, f"fpar[{dp + DR_K_P}]"), f"a[{iw}, {idr}] += fpar[{dp + DR_K_I}]"]
        if i > 0:
            k = i - 1
            row += [
                f"a[{iw}, {k}] -= fpar[{sk + k}]",
                f"a[{iw}, {iw}] -= fpar[{sc + k}]",
                f"a[{iw}, {t.om(k)}] += fpar[{sc + k}]",
            ]
        if i < t.n - 1:
            row += [
                f"a[{iw}, {i}] += fpar[{sk + i}]",
                f"a[{iw}, {t.om(i + 1)}] += fpar[{sc + i}]",
                f"a[{iw}, {iw}] -= fpar[{sc + i}]",
            ]
        for j, node in enumerate(t.absorber_node):
            if node == i:
                ia, k_lin, k_nl, damping = (t.ia(j), *(t.absorber_par(j, q) for q in (AB_K_LIN, AB_K_NL, AB_C)))
                row += [
                    f"a[{iw}, {ia}] += {k_lin} + 3.0 * {k_nl} * x[{ia}] * x[{ia}]",
                    f"a[{iw}, {ia + 1}] += {damping}",
                    f"a[{iw}, {iw}] -= {damping}",
                ]
        if c >= 0:
            row.append(f"a[{iw}, {iw}] -= F.friction_law_slope({t.contact_pars(c)}, float(modes[{c}]), x[{iw}])")
        row += [f"inv = 1.0 / fpar[{t.nj + i}]", f"for k in range({m}):", f"    a[{iw}, k] *= inv"]
        # A stuck node's row stays zero.
        lines += [f"if modes[{c}] != 0:", *("    " + r for r in row)] if c >= 0 else row
    for j, node in enumerate(t.absorber_node):
        ia, iw = t.ia(j), t.om(node)
        k_lin, k_nl, damping = (t.absorber_par(j, q) for q in (AB_K_LIN, AB_K_NL, AB_C))
        lines += [
            f"a[{ia}, {ia + 1}] = 1.0",
            f"a[{ia}, {iw}] = -1.0",
            f"ja = {t.absorber_par(j, AB_J)}",
            f"a[{ia + 1}, {ia}] = -({k_lin} + 3.0 * {k_nl} * x[{ia}] * x[{ia}]) / ja",
            f"a[{ia + 1}, {ia + 1}] = -{damping} / ja",
            f"a[{ia + 1}, {iw}] = {damping} / ja",
        ]
    if t.speed_loop:
        lines += speed_error_gradient(idr, "1.0")
        if t.lag:
            lines.append(f"a[{idr + 1}, {idr + 1}] = -1.0 / fpar[{dp + DR_TAU_REF}]")
        if t.kind == DRIVE_IMPEDANCE:
            im = idr + (2 if t.lag else 1)
            lines += [
                f"inv = 1.0 / fpar[{dp + DR_TAU_HP}]",
                f"a[{im}, 0] = -fpar[{sk}] * inv",
                f"a[{im}, {t.om(1)}] = -fpar[{sc}] * inv",
                f"a[{im}, {t.om(0)}] = fpar[{sc}] * inv",
                f"a[{im}, {im}] = -inv",
            ]
    return _function("topo, x, modes, fpar, ipar, a", lines)


def _compiled(source: str, name: str = "impl", **names: Any) -> Any:
    """The function ``name`` that ``source`` defines, with the field's module as ``F``."""
    namespace: dict[str, Any] = {"F": F, "Any": Any, **names}
    # Compiled with this module's future flags, so its annotations are strings as the overload's own are.
    exec(compile(source, "<drillnes.physics.codegen>", "exec"), namespace)
    return namespace[name]


_StubT = TypeVar("_StubT", bound=Callable[..., Any])


def _by_topology(source: Callable[[str], str] | None = None) -> Callable[[_StubT], _StubT]:
    """Decorator of a stub taking the topology first: registers numba's implementation of it, ``source(spec)``
    for a specialised topology (where given) and otherwise the generic function of drillnes.physics.field of
    the same name. Compiled without reference counting, as the kernel's step loop that calls it."""

    def register(stub: _StubT) -> _StubT:
        arguments = ", ".join(inspect.signature(stub).parameters)
        generic = _function(arguments, [f"return F.{stub.__name__}({arguments.partition(', ')[2]})"])

        def implementation(topo: Any) -> Any:
            if not isinstance(topo, TopologyType):
                return None
            return _compiled(generic if source is None or topo.spec == GENERIC else source(topo.spec))

        # numba requires the typing function to take the stub's arguments by name.
        typer = _compiled(
            _function(arguments, ["return implementation(topo)"], name="typer"), "typer", implementation=implementation
        )
        overload(stub, jit_options=NO_REFCOUNTS)(typer)
        return stub

    return register


# The functions the kernels call, by topology (compiled code only: numba resolves them by the topology's type).
# Each is compiled once per topology as a function of its own: inlined where the kernel calls them, the generic
# event functions made the kernel take a minute to compile.
def _compiled_only() -> NoReturn:
    raise NotImplementedError("compiled code only: a kernel's functions of a topology")


@_by_topology(field_source)
def chain_field(
    topo: Topology, x: Any, modes: Any, fpar: Any, ipar: Any, switch: bool, eta: float, push: float, out: Any
) -> None:
    """:func:`drillnes.physics.field.chain_field` of topology ``topo``."""
    _compiled_only()


@_by_topology(jacobian_source)
def chain_jacobian(topo: Topology, x: Any, modes: Any, fpar: Any, ipar: Any, a: Any) -> None:
    """:func:`drillnes.physics.field.chain_jacobian` of topology ``topo``."""
    _compiled_only()


@_by_topology(event_value_source)
def event_value(topo: Topology, c: int, mode: int, x: Any, fpar: Any, ipar: Any) -> float:
    """:func:`drillnes.physics.field.event_value` of topology ``topo``."""
    _compiled_only()


@_by_topology(event_rate_source)
def event_rate(topo: Topology, c: int, mode: int, x: Any, f: Any, fpar: Any, ipar: Any) -> float:
    """:func:`drillnes.physics.field.event_rate` of topology ``topo``."""
    _compiled_only()


@_by_topology()
def event_gradient(topo: Topology, c: int, mode: int, x: Any, fpar: Any, ipar: Any, g: Any) -> None:
    """:func:`drillnes.physics.field.event_gradient` of topology ``topo`` (the generic one: called at events)."""
    _compiled_only()


@_by_topology()
def applied_torque(topo: Topology, i: int, x: Any, fpar: Any, ipar: Any) -> float:
    """:func:`drillnes.physics.field.applied_torque` of topology ``topo`` (the generic one: called at events)."""
    _compiled_only()


@_by_topology()
def mode_at_zero_speed(topo: Topology, c: int, x: Any, fpar: Any, ipar: Any) -> int:
    """:func:`drillnes.physics.field.mode_at_zero_speed` of topology ``topo`` (the generic one)."""
    _compiled_only()


@_by_topology()
def switch_mode(topo: Topology, c: int, x: Any, fpar: Any, ipar: Any, eta: float) -> int:
    """:func:`drillnes.physics.field.switch_mode` of topology ``topo`` (the generic one)."""
    _compiled_only()


@_by_topology()
def power_flows(
    topo: Topology,
    x: Any,
    modes: Any,
    fpar: Any,
    ipar: Any,
    switch: bool,
    eta: float,
    push: float,
    out: Any,
    offset: int,
) -> None:
    """:func:`drillnes.physics.field.power_flows` of topology ``topo`` (the generic one)."""
    _compiled_only()
