"""Display names a preset carries: what its states, contacts, energy terms and parameters are called.

A chain's own names are structural (``alpha[1]``, ``omega[0]``, ``node[1]``, ``spring[0].k``, ``drive.u``) and
hold for every chain. A preset may carry names of its own, for the reader who knows it by them: the paper's rig
calls its states ``alpha, omega_u, omega_l, alpha_a, omega_a``, its input voltage ``u_c`` and its absorber
the NES. They are names only: every computation runs on the structural layout, and a name that its chain no
longer has (an absorber removed) is simply not shown.
"""

from __future__ import annotations

from dataclasses import dataclass

Pairs = tuple[tuple[str, str], ...]


@dataclass(frozen=True, kw_only=True)
class Names:
    """Display names of a chain (empty: its structural names).

    ``states``, ``quadratures``: structural name -> display name. ``long_names``: display name -> its CF
    long name. ``contacts``: a display name per contact, in node order. ``parameters``: display name ->
    parameter path; a name standing for several fields of one part (the rig's T_su is both friction levels of
    its upper disc) lists them with ``|`` (``node[0].friction.T_s|node[0].friction.T_c``). ``drive_value``: the
    drive parameter's display name. ``absorber``: what an absorber is called. ``spans``: the studies' spans of
    the drive parameter ``span_parameter`` (``diagram``, ``criterion1`` ... ``criterion3``, and the
    ``seeds``), when the preset has published ones; they hold while the chain's drive parameter is that one
    (:meth:`drillnes.physics.Chain.published_span`), and a chain without them takes its spans from
    ``[drive] range``."""

    title: str = ""
    states: Pairs = ()
    quadratures: Pairs = ()
    long_names: Pairs = ()
    contacts: tuple[str, ...] = ()
    parameters: Pairs = ()
    drive_value: str = ""
    absorber: str = "absorber"
    spans: tuple[tuple[str, tuple[float, ...]], ...] = ()
    span_parameter: str = ""

    def state(self, name: str) -> str:
        return dict(self.states).get(name, name)

    def quadrature(self, name: str) -> str:
        return dict(self.quadratures).get(name, name)

    def long_name(self, name: str) -> str | None:
        return dict(self.long_names).get(name)

    def paths(self, name: str) -> tuple[str, ...]:
        """The parameter path(s) a display name stands for (a path stands for itself)."""
        path = dict(self.parameters).get(name.replace(" ", ""))
        return tuple(path.split("|")) if path is not None else (name,)

    def parameter_name(self, path: str) -> str:
        """The display name of a parameter path (the path itself when the preset has none)."""
        for name, paths in self.parameters:
            if path in paths.split("|"):
                return name
        return path

    def span(self, key: str) -> tuple[float, ...] | None:
        return dict(self.spans).get(key)
