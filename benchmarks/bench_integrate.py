"""Hand-run benchmark of drillnes' integrators against a plain-scipy event-driven reference.

Not part of the test suite. Run::

    python benchmarks/bench_integrate.py [--t-end 400]

What it does

1. ``solve_ivp_event_driven``: an event-driven integrator written here with nothing but
   ``scipy.integrate.solve_ivp(method="DOP853")``. Each disc (upper: speed x[1], lower: speed x[2]) is in
   mode stick (0), slip+ (+1) or slip- (-1); one smooth solve_ivp run per mode combination, stopped by
   terminal events (slip: the speed crosses zero; stick: |applied torque| reaches the static limit) and
   restarted in the new mode. The equations are written out below from the paper's form of the rig's equations
   (the docstring of :mod:`drillnes.physics.presets`), using only the parameter values the rig's chain gives by
   the paper's names (``model.parameter("k_theta")``, ...), so the baseline doubles as an independent check of
   drillnes' compiled kernels. Maxima of omega_l are located
   by a non-terminal event on d(omega_l)/dt = 0 (direction -1) and read from ``sol.y_events``.
2. Cases: u_c = 2 V, from rest, ``t_end`` s (400 by default), without NES (stick-slip limit cycle) and with
   NES set 1 (which suppresses the stick-slip: the run decays onto the slipping equilibrium).
3. Matched accuracy: for each method (drillnes ``event``, drillnes ``switch`` with eta = 1e-6, the
   solve_ivp baseline) the loosest rtol of the ladder 1e-6 ... 1e-12 (atol = rtol * 1e-2) whose accuracy
   measure is within 1e-6 of a drillnes ``event`` reference at rtol = 1e-12, atol = 1e-14. The measure is
   the largest located maximum of omega_l over the last 100 s, or, for the NES case (no maxima left in the
   tail, the motion has decayed), |omega_l(t_end) - omega_l_ref(t_end)|.
4. Timing: compile/cache-load time of a fresh process (three subprocesses: numba cache in
   ``src/drillnes/__pycache__`` twice, then a cold compile into an empty ``NUMBA_CACHE_DIR``), then best-of-3
   wall time of each method at its matched tolerance (solve_ivp best of 2 when a run is slower than 2 s).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
from scipy.integrate import solve_ivp

from drillnes import preset
from drillnes.integrate import simulate

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
MODE_NAMES = {STICK: "stick", SLIP_POS: "slip+", SLIP_NEG: "slip-"}
LADDER = [10.0**-k for k in range(6, 13)]
ATOL_FACTOR = 1e-2
MATCH = 1e-6
REF_RTOL, REF_ATOL = 1e-12, 1e-14
SWITCH_ETA = 1e-6
U_C = 2.0


# --------------------------------------------------------------------------------------------------------
# Plain-scipy event-driven reference integrator (independent of drillnes' kernels)
# --------------------------------------------------------------------------------------------------------


class _Physics:
    """Equations of motion of the rig (the docstring of drillnes.physics.presets), for fixed disc modes, in plain
    Python floats.

    Friction in slip mode ``s`` (+1/-1) is ``s * T_c(|w|)``; inside the mode's domain (s*w >= 0) ``|w|``
    equals ``s*w``. With ``extension="analytic"`` (default) ``|w|`` is replaced by ``s*w`` in the viscous
    term, i.e. the slip field is continued analytically a little past w = 0, which only matters for the
    trial stages of the step that overshoots the zero-speed event (a kink there costs step rejections and
    accuracy of the dense output that locates the event). ``extension="abs"`` keeps ``|w|`` literally.
    The Stribeck exponential always uses |w| (it is C^2 at w = 0 for delta_sl > 2)."""

    def __init__(self, model, u_c, extension="analytic"):
        p = model.parameter  # the rig's parameters by the paper's names
        self.n = 3 if not model.absorbers else 5
        self.J_u, self.J_l = p("J_u"), p("J_l")
        self.drive = p("k_m") * float(u_c)
        self.k_theta = p("k_theta")
        self.T_su, self.b_u = p("T_su"), p("b_u")
        self.T_sl, self.T_cbl, self.omega_sl, self.delta_sl, self.b_l = (
            p(name) for name in ("T_sl", "T_cbl", "omega_sl", "delta_sl", "b_l")
        )
        if model.absorbers:
            self.k_nl, self.J_add, self.c_a = p("k_nl"), p("J_add"), p("c_a")
        else:
            self.k_nl, self.J_add, self.c_a = 0.0, 1.0, 0.0
        if extension not in ("analytic", "abs"):
            raise ValueError("extension must be 'analytic' or 'abs'")
        self.analytic = extension == "analytic"

    # friction magnitudes T_c(speed) (Eqs. 4, 5); `v` is |w| (or s*w with the analytic extension)
    def T_cu(self, v):
        return self.T_su + self.b_u * v

    def T_cl(self, v, w):
        return (
            self.T_cbl
            + (self.T_sl - self.T_cbl) * math.exp(-((abs(w) / self.omega_sl) ** self.delta_sl))
            + self.b_l * v
        )

    def static_limit(self, disc):
        return self.T_su if disc == 0 else self.T_sl

    def applied(self, disc, y):
        """Torque on a disc from everything except its own friction."""
        if disc == 0:
            return self.drive + self.k_theta * y[0]
        t = -self.k_theta * y[0]
        if self.n == 5:
            t += self.k_nl * y[3] ** 3 + self.c_a * (y[4] - y[2])
        return t

    def friction(self, disc, mode, w, t_app):
        if mode == STICK:
            return t_app
        v = mode * w if self.analytic else abs(w)
        return mode * (self.T_cu(v) if disc == 0 else self.T_cl(v, w))

    def field(self, modes):
        """f(t, y) for fixed modes (a closure; solve_ivp calls it many times)."""
        mu, ml = modes
        n = self.n
        J_u, J_l, J_add, drive, k_theta, k_nl, c_a = (
            self.J_u,
            self.J_l,
            self.J_add,
            self.drive,
            self.k_theta,
            self.k_nl,
            self.c_a,
        )
        friction = self.friction

        def f(t, y):
            y = y.tolist()
            a, wu, wl = y[0], y[1], y[2]
            tu = drive + k_theta * a
            tl = -k_theta * a
            if n == 5:
                aa, wa = y[3], y[4]
                spring = k_nl * aa * aa * aa + c_a * (wa - wl)
                tl += spring
            dwu = 0.0 if mu == STICK else (tu - friction(0, mu, wu, tu)) / J_u
            dwl = 0.0 if ml == STICK else (tl - friction(1, ml, wl, tl)) / J_l
            if n == 5:
                return [wl - wu, dwu, dwl, wa - wl, -spring / J_add]
            return [wl - wu, dwu, dwl]

        return f

    def mode_event(self, disc, mode):
        """Terminal event: positive inside the mode, zero at its boundary."""
        if mode == STICK:
            ts = self.static_limit(disc)

            def g(t, y):
                return ts - abs(self.applied(disc, y))
        else:

            def g(t, y):
                return mode * y[1 + disc]

        g.terminal = True
        g.direction = -1
        return g

    def max_event(self, f):
        """Non-terminal event d(omega_l)/dt = 0 from above: a maximum of omega_l."""

        def g(t, y):
            return f(t, y)[2]

        g.terminal = False
        g.direction = -1
        return g

    def mode_at_zero_speed(self, disc, y):
        ta = self.applied(disc, y)
        if abs(ta) <= self.static_limit(disc):
            return STICK
        return SLIP_POS if ta > 0 else SLIP_NEG


class RefResult:
    """What the baseline returns: final state and modes, located maxima of omega_l, switching events."""

    def __init__(self):
        self.max_t, self.max_x = [], []
        self.ev_t, self.ev_disc, self.ev_from, self.ev_to = [], [], [], []
        self.steps = 0
        self.nfev = 0
        self.segments = 0
        self.t_final = None
        self.final_state = None
        self.final_modes = None
        self.wall_s = 0.0

    def finish(self):
        self.max_t = np.array(self.max_t)
        self.max_x = np.array(self.max_x).reshape(-1, self.final_state.size)
        self.ev_t = np.array(self.ev_t)
        self.ev_disc = np.array(self.ev_disc, dtype=int)
        self.ev_from = np.array(self.ev_from, dtype=int)
        self.ev_to = np.array(self.ev_to, dtype=int)
        return self


def solve_ivp_event_driven(
    model, u_c, t_end, x0=None, rtol=1e-9, atol=1e-11, *, t0=0.0, extension="analytic", max_segments=1_000_000
):
    """Event-driven integration of the stick/slip drill string (with NES if the model has one) with
    ``scipy.integrate.solve_ivp(method="DOP853")``, restarted at each switching event.

    Mode logic (the same rules drillnes documents): at zero speed a disc sticks if |T_app| <= T_s, else it
    slips in the direction of T_app; a stuck disc whose |T_app| reaches T_s slips in the direction of
    T_app. A disc that stops gets its speed set exactly to 0."""
    wall = time.perf_counter()
    ph = _Physics(model, u_c, extension)
    n = ph.n
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=float).ravel()
    if x.size != n:
        raise ValueError(f"x0 must have {n} entries")
    modes = [0, 0]
    for d in range(2):
        w = x[1 + d]
        modes[d] = SLIP_POS if w > 0 else SLIP_NEG if w < 0 else ph.mode_at_zero_speed(d, x)
    res = RefResult()
    t = float(t0)
    zeno_t, zeno_count = t, 0
    while t < t_end:
        if res.segments >= max_segments:
            raise RuntimeError(f"too many segments at t = {t}")
        f = ph.field(modes)
        events = [ph.mode_event(0, modes[0]), ph.mode_event(1, modes[1])]
        if modes[1] != STICK:  # d(omega_l)/dt is identically 0 while the lower disc sticks
            events.append(ph.max_event(f))
        sol = solve_ivp(f, (t, t_end), x, method="DOP853", rtol=rtol, atol=atol, events=events)
        res.segments += 1
        res.nfev += sol.nfev
        res.steps += sol.t.size - 1
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
        if len(events) == 3:
            res.max_t.extend(sol.t_events[2].tolist())
            res.max_x.extend(row.tolist() for row in sol.y_events[2])
        t = float(sol.t[-1])
        x = sol.y[:, -1].copy()
        if sol.status == 0:
            break
        # terminal event: the disc(s) whose boundary was reached at this time
        hit = [d for d in range(2) if sol.t_events[d].size and sol.t_events[d][-1] == t]
        for d in range(2):
            if d not in hit and events[d](t, x) > 0.0:
                continue  # inside its mode: no simultaneous event on this disc
            old = modes[d]
            if old == STICK:
                new = SLIP_POS if ph.applied(d, x) > 0 else SLIP_NEG
            else:
                x[1 + d] = 0.0
                new = ph.mode_at_zero_speed(d, x)
            modes[d] = new
            res.ev_t.append(t)
            res.ev_disc.append(d)
            res.ev_from.append(old)
            res.ev_to.append(new)
        if t - zeno_t > 1e-9 * max(1.0, abs(t)):
            zeno_t, zeno_count = t, 0
        else:
            zeno_count += 1
            if zeno_count > 200:
                raise RuntimeError(f"event storm (Zeno) at t = {t}")
    res.t_final = t
    res.final_state = x
    res.final_modes = tuple(modes)
    res.wall_s = time.perf_counter() - wall
    return res.finish()


# --------------------------------------------------------------------------------------------------------
# Benchmark helpers
# --------------------------------------------------------------------------------------------------------


def _tail_max(max_t, max_w, t_end, tail):
    sel = np.asarray(max_t) >= t_end - tail
    return float(np.max(np.asarray(max_w)[sel])) if np.any(sel) else math.nan


def _tail_period(max_t, t_end, tail):
    mt = np.asarray(max_t)
    mt = mt[mt >= t_end - tail]
    return float(np.mean(np.diff(mt))) if mt.size >= 2 else math.nan


class Run:
    """Uniform view of one integration: located maxima, final state, counters, wall time."""

    def __init__(self, method, rtol, atol, max_t, max_w, final_state, steps, rhs, events, wall, kernel=None):
        self.method, self.rtol, self.atol = method, rtol, atol
        self.max_t, self.max_w = np.asarray(max_t), np.asarray(max_w)
        self.final_state = np.asarray(final_state)
        self.steps, self.rhs, self.events = steps, rhs, events
        self.wall, self.kernel = wall, kernel


def run_method(method, model, t_end, rtol, atol):
    if method == "solve_ivp":
        t = time.perf_counter()
        r = solve_ivp_event_driven(model, U_C, t_end, None, rtol, atol)
        wall = time.perf_counter() - t
        return Run(
            method,
            rtol,
            atol,
            r.max_t,
            r.max_x[:, 2] if r.max_x.size else [],
            r.final_state,
            r.steps,
            r.nfev,
            r.ev_t.size,
            wall,
        )
    # Same output as the baseline (located maxima, final state): no dense samples, no energy quadratures.
    # "event_dense" adds what a user run writes: 100 Hz dense output and the energy quadratures.
    opts = {
        "event": dict(method="event", t_eval=[t_end], quadratures=False),
        "switch": dict(method="switch", eta=SWITCH_ETA, t_eval=[t_end], quadratures=False),
        "event_dense": dict(method="event", dt=0.01, quadratures=True),
    }[method]
    t = time.perf_counter()
    tr = simulate(model, U_C, t_end, None, rtol=rtol, atol=atol, **opts)
    wall = time.perf_counter() - t
    s = tr.stats
    return Run(
        method,
        rtol,
        atol,
        tr.monitors.max_t,
        tr.monitors.max_x[:, 2],
        tr.final_state,
        s["steps"],
        s["rhs_evals"],
        s["events"],
        wall,
        s["wall_s"],
    )


def accuracy(run, ref, measure, t_end, tail):
    if measure == "tail_max":
        return abs(_tail_max(run.max_t, run.max_w, t_end, tail) - _tail_max(ref.max_t, ref.max_w, t_end, tail))
    return abs(run.final_state[2] - ref.final_state[2])


def compile_times(repo_root):
    """Fresh-process time to import drillnes and run a 1 s simulation (compile or cache load)."""
    cmd = [
        sys.executable,
        "-c",
        "import time;t=time.time();from drillnes import preset;from drillnes.integrate import simulate;"
        "simulate(preset(),2.0,1.0);print(time.time()-t)",
    ]
    imp = [
        sys.executable,
        "-c",
        "import time;t=time.time();from drillnes import preset;from drillnes.integrate import simulate;"
        "print(time.time()-t)",
    ]
    out = []

    def once(label, c, env=None):
        r = subprocess.run(c, capture_output=True, text=True, cwd=repo_root, env=env, timeout=600)
        if r.returncode != 0:
            out.append((label, math.nan, r.stderr.strip().splitlines()[-1] if r.stderr else "failed"))
        else:
            out.append((label, float(r.stdout.strip().splitlines()[-1]), ""))

    once("fresh process #1 (numba cache in src/drillnes/__pycache__)", cmd)
    once("fresh process #2 (numba cache in src/drillnes/__pycache__)", cmd)
    with tempfile.TemporaryDirectory(prefix="drillnes-numba-") as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        once("fresh process, empty NUMBA_CACHE_DIR (cold compile)", cmd, env)
    once("fresh process, import only (no simulate), for reference", imp)
    return out


def _fmt_tol(r):
    return f"{r:.0e}"


def _table(headers, rows, align=None, indent="  "):
    cols = list(zip(*([headers] + rows))) if rows else [[h] for h in headers]
    widths = [max(len(str(c)) for c in col) for col in cols]
    align = align or ["<"] + [">"] * (len(headers) - 1)
    line = "  ".join(f"{h:{a}{w}}" for h, a, w in zip(headers, align, widths))
    sep = "  ".join("-" * w for w in widths)
    print(indent + line)
    print(indent + sep)
    for r in rows:
        print(indent + "  ".join(f"{c!s:{a}{w}}" for c, a, w in zip(r, align, widths)))


# --------------------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------------------


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=400.0, help="simulated time from rest [s] (default 400)")
    args = ap.parse_args(argv)
    t_end = float(args.t_end)
    tail = 100.0 if t_end >= 200.0 else t_end / 2
    repo_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    print("drillnes integrator benchmark")
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"{platform.machine()} ({os.cpu_count()} CPUs)"
    )
    print(
        f"u_c = {U_C} V, from rest, t_end = {t_end:g} s; matched accuracy: within {MATCH:g} of the drillnes "
        f"event reference (rtol={REF_RTOL:g}, atol={REF_ATOL:g}); ladder rtol 1e-6..1e-12, atol = rtol*1e-2"
    )
    print()

    print("Compile / cache-load time of a fresh process (import + simulate(preset(), 2.0, 1.0)):")
    for label, t, err in compile_times(repo_root):
        print(f"  {label:<62s} {t:8.3f} s {err}")
    print()

    # warm up in this process (one call each way)
    simulate(preset(), U_C, 1.0)
    simulate(preset(), U_C, 1.0, method="switch", eta=SWITCH_ETA)

    cases = [("no NES (stick-slip limit cycle)", preset(), "tail_max"), ("NES set1", preset(nes="set1"), "final")]
    methods = ["event", "switch", "solve_ivp"]
    summary = []
    validations = []
    for title, model, measure in cases:
        print("=" * 100)
        print(f"Case: {title}")
        if measure == "tail_max":
            print(f"  accuracy measure: |max omega_l over the last {tail:g} s - reference|")
        else:
            print("  accuracy measure: |omega_l(t_end) - reference omega_l(t_end)| (the final state).")
            print("  The NES suppresses the stick-slip: the motion decays onto the slipping equilibrium,")
            print("  so there is no limit-cycle maximum of omega_l in the tail to compare.")
        ref = run_method("event", model, t_end, REF_RTOL, REF_ATOL)
        ref_val = _tail_max(ref.max_t, ref.max_w, t_end, tail) if measure == "tail_max" else ref.final_state[2]
        print(
            f"  reference (drillnes event, rtol={REF_RTOL:g}, atol={REF_ATOL:g}): "
            f"{'max omega_l' if measure == 'tail_max' else 'omega_l(t_end)'} = {ref_val:.12f} rad/s, "
            f"events = {ref.events}, steps = {ref.steps}, "
            f"located maxima of omega_l in the last {tail:g} s: {int(np.sum(ref.max_t >= t_end - tail))}"
        )
        if measure == "tail_max":
            print(
                f"  reference period (mean spacing of maxima in the tail) = "
                f"{_tail_period(ref.max_t, t_end, tail):.12f} s"
            )
        print()
        ladder_rows = []
        matched = {}
        for meth in methods:
            chosen = None
            for rt in LADDER:
                r = run_method(meth, model, t_end, rt, rt * ATOL_FACTOR)
                err = accuracy(r, ref, measure, t_end, tail)
                ok = err <= MATCH
                ladder_rows.append(
                    [
                        meth,
                        _fmt_tol(rt),
                        _fmt_tol(rt * ATOL_FACTOR),
                        f"{err:.2e}",
                        "yes" if ok else "no",
                        r.steps,
                        r.rhs,
                        r.events,
                    ]
                )
                if ok:
                    chosen = (rt, err)
                    break
            if chosen is None:
                chosen = (LADDER[-1], err)
                ladder_rows[-1][4] = "no (tightest used)"
            matched[meth] = chosen
        print("  Tolerance ladder (stops at the first rung within the match):")
        _table(
            ["method", "rtol", "atol", "error", "matched", "steps", "rhs evals", "events"], ladder_rows, indent="    "
        )
        loosest = [m for m in methods if matched[m][0] == LADDER[0] and matched[m][1] <= MATCH]
        if loosest:
            print(
                f"  note: {', '.join(loosest)} already match at the loosest rung ({_fmt_tol(LADDER[0])}); "
                "a looser tolerance might match too."
            )
        print()

        # timing at matched tolerance
        timed = {}
        matched["event_dense"] = matched["event"]
        for meth in methods + ["event_dense"]:
            rt, err = matched[meth]
            best = None
            reps = 3
            i = 0
            while i < reps:
                r = run_method(meth, model, t_end, rt, rt * ATOL_FACTOR)
                if best is None or r.wall < best.wall:
                    best = r
                if meth == "solve_ivp" and i == 0 and r.wall > 2.0:
                    reps = 2
                i += 1
            best.reps = reps
            best.err = err
            timed[meth] = best
        rows = []
        for meth in methods + ["event_dense"]:
            r = timed[meth]
            name = {
                "event": "drillnes event",
                "switch": f"drillnes switch (eta={SWITCH_ETA:g})",
                "solve_ivp": "solve_ivp DOP853 events",
                "event_dense": "drillnes event + 100 Hz output + energy",
            }[meth]
            rows.append(
                [
                    name,
                    _fmt_tol(r.rtol),
                    _fmt_tol(r.atol),
                    f"{r.err:.1e}",
                    r.steps,
                    r.rhs,
                    r.events,
                    f"{r.wall * 1e3:.2f}",
                    "-" if r.kernel is None else f"{r.kernel * 1e3:.2f}",
                    f"best of {r.reps}",
                ]
            )
        print("  Timing at matched tolerance:")
        _table(
            ["method", "rtol", "atol", "error", "steps", "rhs evals", "events", "wall [ms]", "kernel [ms]", ""],
            rows,
            align=["<", ">", ">", ">", ">", ">", ">", ">", ">", "<"],
            indent="    ",
        )
        s = timed["solve_ivp"].wall
        print(
            f"  speed-up: solve_ivp / drillnes event = {s / timed['event'].wall:.1f}x, "
            f"solve_ivp / drillnes switch = {s / timed['switch'].wall:.1f}x, "
            f"solve_ivp / (drillnes event + 100 Hz output + energy) = {s / timed['event_dense'].wall:.1f}x "
            f"(wall time of the whole call)"
        )
        print()
        summary.append((title, {m: timed[m] for m in methods}))

        # independent validation: baseline at the reference tolerance vs the drillnes reference
        base = solve_ivp_event_driven(model, U_C, t_end, None, REF_RTOL, REF_ATOL)
        bw = base.max_x[:, 2] if base.max_x.size else np.array([])
        print(f"  Validation: solve_ivp baseline vs drillnes event, both at rtol={REF_RTOL:g}, atol={REF_ATOL:g}:")
        vrows = [["switching events", ref.events, base.ev_t.size, "-"]]
        if measure == "tail_max":
            m_ref, m_b = _tail_max(ref.max_t, ref.max_w, t_end, tail), _tail_max(base.max_t, bw, t_end, tail)
            p_ref, p_b = _tail_period(ref.max_t, t_end, tail), _tail_period(base.max_t, t_end, tail)
            vrows.append(["max omega_l in tail [rad/s]", f"{m_ref:.12f}", f"{m_b:.12f}", f"{abs(m_ref - m_b):.1e}"])
            vrows.append(["period [s]", f"{p_ref:.12f}", f"{p_b:.12f}", f"{abs(p_ref - p_b):.1e}"])
            lt_ref = ref.max_t[ref.max_t >= t_end - tail]
            lt_b = base.max_t[base.max_t >= t_end - tail]
            if lt_ref.size == lt_b.size and lt_ref.size:
                vrows.append(
                    [
                        "time of last maximum [s]",
                        f"{lt_ref[-1]:.10f}",
                        f"{lt_b[-1]:.10f}",
                        f"{abs(lt_ref[-1] - lt_b[-1]):.1e}",
                    ]
                )
            validations.append((title, abs(m_ref - m_b), abs(p_ref - p_b)))
        else:
            validations.append((title, abs(ref.final_state[2] - base.final_state[2]), math.nan))
        for i, name in enumerate(model.state_names):
            vrows.append(
                [
                    f"{name}(t_end)",
                    f"{ref.final_state[i]:.12f}",
                    f"{base.final_state[i]:.12f}",
                    f"{abs(ref.final_state[i] - base.final_state[i]):.1e}",
                ]
            )
        _table(["quantity", "drillnes event", "solve_ivp", "|diff|"], vrows, indent="    ")
        print()

    print("=" * 100)
    print("Summary (wall time at matched tolerance, best of N):")
    rows = []
    for title, t in summary:
        s = t["solve_ivp"].wall
        rows.append(
            [
                title,
                f"{t['event'].wall * 1e3:.2f} ms ({_fmt_tol(t['event'].rtol)})",
                f"{t['switch'].wall * 1e3:.2f} ms ({_fmt_tol(t['switch'].rtol)})",
                f"{s * 1e3:.1f} ms ({_fmt_tol(t['solve_ivp'].rtol)})",
                f"{s / t['event'].wall:.1f}x",
                f"{s / t['switch'].wall:.1f}x",
            ]
        )
    _table(["case", "event", "switch", "solve_ivp", "ivp/event", "ivp/switch"], rows, indent="")
    ok = all(v[1] <= MATCH and (math.isnan(v[2]) or v[2] <= MATCH) for v in validations)
    print(
        f"independent validation (baseline vs drillnes at rtol=1e-12): {'agree' if ok else 'DISAGREE'} "
        f"to {MATCH:g} in max omega_l / period / final omega_l"
    )


if __name__ == "__main__":
    main()
