"""Figures in the paper's style. Every function takes library results and returns a matplotlib Figure;
nothing here re-derives the physics."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .integrate import Trajectory  # noqa: E402
from .model import Model  # noqa: E402


def friction_curves(model: Model, w_max: float = 10.0):
    """Figs. 5 and 6: friction torque against disc speed, with the set-valued part at zero speed."""
    d = model.drillstring
    w = np.linspace(-w_max, w_max, 2001)
    w = w[w != 0]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, mag, ts, title in ((axes[0], d.upper_friction_magnitude, d.T_su, "upper disc $T_{fu}$ (Fig. 5)"),
                               (axes[1], d.lower_friction_magnitude, d.T_sl, "lower disc $T_{fl}$ (Fig. 6)")):
        neg, pos = w[w < 0], w[w > 0]
        ax.plot(neg, -mag(neg), "b")
        ax.plot(pos, mag(pos), "b")
        ax.plot([0, 0], [-ts, ts], "b", lw=2, label=r"set-valued at $\omega=0$")
        ax.set_xlabel(r"$\omega$ [rad/s]")
        ax.set_ylabel("friction torque [N m]")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
    return fig


def time_series(trajs: list[Trajectory], labels: list[str], title: str = ""):
    """Figs. 9 and 11: omega_u, omega_l (and omega_a) and the twist alpha over time, one column per run."""
    ncol = len(trajs)
    fig, axes = plt.subplots(2, ncol, figsize=(5.5 * ncol, 6), squeeze=False, sharex="col",
                             constrained_layout=True)
    for j, (tr, lab) in enumerate(zip(trajs, labels)):
        ax = axes[0, j]
        ax.plot(tr.t, tr.y[1], label=r"$\omega_u$", lw=1)
        ax.plot(tr.t, tr.y[2], label=r"$\omega_l$", lw=1)
        if tr.y.shape[0] == 5:
            ax.plot(tr.t, tr.y[4], label=r"$\omega_a$ (NES)", lw=0.8, alpha=0.8)
        ax.set_ylabel("speed [rad/s]")
        ax.set_title(f"{lab}, $u_c$ = {tr.u_c:g} V")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
        ax = axes[1, j]
        ax.plot(tr.t, tr.y[0], "k", lw=1, label=r"$\alpha$")
        if tr.y.shape[0] == 5:
            ax.plot(tr.t, tr.y[3], "g", lw=0.8, label=r"$\alpha_a$ (NES)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("twist [rad]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def equilibrium_branch(curve: dict, hopf: list[dict], u_e: float, title: str = ""):
    """Equilibrium speed over input voltage, stable solid, unstable dotted, Hopf points and u_E marked."""
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    u, wl, stable = curve["u"], curve["wl"], curve["stable"]
    ax.plot(u, np.where(stable, wl, np.nan), "b-", label="stable equilibria")
    ax.plot(u, np.where(~stable, wl, np.nan), "b:", label="unstable equilibria")
    for h in hopf:
        ax.plot(h["u"], h["omega"], "ko")
        ax.annotate(f"Hopf {h['u']:.4f} V", (h["u"], h["omega"]), textcoords="offset points", xytext=(5, -12))
    ax.axvline(u_e, color="gray", lw=0.8, ls="--")
    ax.annotate(f"$u_E$ = {u_e:.4f} V", (u_e, 0), textcoords="offset points", xytext=(4, 8), color="gray")
    ax.set_xlabel("$u_c$ [V]")
    ax.set_ylabel(r"$\omega_l$ at equilibrium [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    if title:
        ax.set_title(title)
    return fig


def save(fig, path) -> None:
    fig.savefig(path, dpi=120)
    plt.close(fig)
