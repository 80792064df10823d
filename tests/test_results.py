"""Results that fit the ecosystem: a trajectory as an xarray.Dataset and a pandas.DataFrame with CF
attributes, and the command line's netCDF files with a ``history`` of the command that made them."""

import subprocess
import sys

import numpy as np
import pytest

import paper_laws
from drillnes import preset, simulate
from drillnes.physics import Chain, Contact, Drive, Node, Spring


@pytest.fixture(scope="module")
def run_nes():
    return simulate(preset(nes="set1"), 2.0, 60.0)


def test_the_dataset_carries_the_states_with_units_and_the_model(run_nes):
    ds = run_nes.to_xarray()
    assert ds.attrs["Conventions"] == "CF-1.10" and ds.attrs["u_c"] == 2.0
    assert ds["time"].attrs["standard_name"] == "time" and ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["omega_l"].values, run_nes.y[2])
    assert ds["omega_l"].attrs["units"] == "rad/s" and ds["alpha"].attrs["units"] == "rad"
    assert "lower disc" in ds["omega_l"].attrs["long_name"]
    assert ds["motor_work"].attrs["units"] == "J"
    assert ds.attrs["model_k_nl"] == preset(nes="set1").absorbers[0].k_nl
    assert ds.sizes["event"] == len(run_nes.events)


def test_the_energy_balance_closes_on_the_dataframe(run_nes):
    """The frame's columns are the integrator's: drive work = stored energy change + dissipations, to the
    integration's accuracy, computed from the DataFrame alone."""
    m = preset(nes="set1")
    df = run_nes.to_dataframe()
    assert df.index.name == "time" and df.attrs["units"]["omega_u"] == "rad/s"
    d = paper_laws.rig_parameters(m)
    stored = (
        0.5 * d.J_u * df.omega_u**2
        + 0.5 * d.J_l * df.omega_l**2
        + 0.5 * d.J_add * df.omega_a**2
        + 0.5 * d.k_theta * df.alpha**2
        + 0.25 * d.k_nl * df.alpha_a**4
    )
    dissipated = (
        df.upper_friction_dissipation
        + df.lower_friction_dissipation
        + df.damper_dissipation
        + df.ground_damping_dissipation
        + df.spring_damper_dissipation
    )
    residual = df.motor_work - (stored - stored.iloc[0]) - dissipated
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(df.motor_work))


def test_a_chain_s_states_are_named_and_described():
    nodes = (Node(J=1.0, contact=None), Node(J=0.5, contact=Contact(law="coulomb", T_s=0.1, T_c=0.1)))
    chain = Chain(nodes=nodes, springs=(Spring(k=2.0),), drive=Drive(kind="torque", torque=0.5))
    ds = simulate(chain, None, 5.0).to_xarray()
    assert ds["omega[1]"].attrs["long_name"] == "speed of node 1"
    assert ds["alpha[1]"].attrs["long_name"] == "twist of spring 1: theta[1] - theta[0]"
    assert ds.attrs["torque"] == 0.5 and ds.attrs["torque_units"] == "N m"


def test_the_command_line_s_netcdf_says_which_command_made_it(tmp_path):
    import xarray as xr

    out = tmp_path / "run.nc"
    subprocess.run(
        [sys.executable, "-m", "drillnes.cli", "simulate", "--u", "2", "--t-end", "20", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    with xr.open_dataset(out) as ds:
        assert ds.attrs["history"].endswith(f"drillnes simulate --u 2 --t-end 20 --out {out}")
        assert ds.attrs["Conventions"] == "CF-1.10" and ds["omega_l"].attrs["units"] == "rad/s"


def test_parameters_show_as_tables_with_their_units_in_jupyter():
    """A model's HTML display lists every parameter once, with its value and its unit."""
    import html.parser

    from drillnes import paper

    class Rows(html.parser.HTMLParser):
        def __init__(self):
            super().__init__()
            self.rows, self.cell = [], None

        def handle_starttag(self, tag, attrs):
            if tag == "tr":
                self.rows.append([])
            elif tag in ("td", "th"):
                self.cell = ""

        def handle_data(self, data):
            if self.cell is not None:
                self.cell += data

        def handle_endtag(self, tag):
            if tag in ("td", "th"):
                self.rows[-1].append(self.cell)
                self.cell = None

    m = preset(nes="set3")
    parser = Rows()
    parser.feed(m._repr_html_())
    table = {r[0]: r[1:] for r in parser.rows if r and r[0] != "parameter"}
    # The rig's parameters by the paper's names (Tables 2 and 7) and the drive's voltage, each once; beside
    # them the chain's parameters the rig holds at 0 (damping to ground, the spring's damper), by path.
    named = {*paper.TABLE2, *paper.NES_SETS["set3"], "k_lin", "u_c"}
    assert named <= set(table)
    assert {k: float(v[0]) for k, v in table.items() if k not in named} == {
        "node[0].d": 0.0,
        "node[1].d": 0.0,
        "spring[0].c": 0.0,
    }
    assert float(table["c_a"][0]) == paper.NES_SETS["set3"]["c_a"] and table["c_a"][1:] == [
        "N m s/rad",
        "absorber[0].c",
    ]
    assert float(table["k_theta"][0]) == paper.TABLE2["k_theta"] and table["k_theta"][1:] == ["N m/rad", "spring[0].k"]
    assert len(parser.rows) - 1 == len(table)  # no name twice (T_su stands for both upper friction levels)


def test_a_trajectory_dataset_plots_its_speeds_through_the_accessor(run_nes, tmp_path):
    """``ds.drillnes.plot()`` draws the saved data itself, also after a round trip through netCDF."""
    import xarray as xr

    import drillnes.plots  # registers the accessor
    from drillnes.io import write_netcdf

    path = tmp_path / "run.nc"
    write_netcdf(run_nes.to_xarray(), path)
    with xr.open_dataset(path) as ds:
        assert ds.drillnes.result == "trajectory"
        fig = ds.drillnes.plot()
        long_names = {name: ds[name].attrs["long_name"] for name in run_nes.model.state_names}
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    speeds = [n for n in run_nes.model.state_names if n.startswith("omega")]
    assert len(lines) == len(speeds) == 3
    for i, name in enumerate(run_nes.model.state_names):
        if name in speeds:
            np.testing.assert_array_equal(lines[long_names[name]].get_ydata(), run_nes.y[i])
    assert fig.axes[0].get_xlabel() == "time [s]"
    drillnes.plots.plt.close(fig)


def test_a_basin_grid_plots_its_kinds_and_refuses_what_is_not_a_result():
    """The basin figure colours each grid point by the kind the grid holds; a dataset that is no drillnes result is
    refused with a message, not a traceback from deep inside matplotlib."""
    import xarray as xr

    import drillnes.plots
    from drillnes.batch import KIND_CODES, BatchSettings, basin_grid

    ds = basin_grid(preset(nes="set1"), 2.0, shape=(5, 4), settings=BatchSettings(t_end=120.0), workers=1)
    assert ds["kind"].attrs["long_name"] == "steady-state kind"
    assert ds["kind"].attrs["flag_meanings"].split() == sorted(KIND_CODES, key=KIND_CODES.get)
    assert ds.drillnes.result == "basins"
    fig = ds.drillnes.plot()
    mesh = fig.axes[0].collections[0]
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(ds["kind"].shape), ds["kind"].values)
    drillnes.plots.plt.close(fig)
    with pytest.raises(ValueError, match="not a drillnes result"):
        xr.Dataset({"x": ("y", [1.0, 2.0])}).drillnes.plot()


def test_shell_completion_completes_the_commands():
    """Completion as typer offers it: the bash script, and the completion of a partial command name."""
    import os
    from pathlib import Path

    exe = Path(sys.executable).with_name("drillnes")
    # --show-completion is a flag that detects the calling shell from the process tree, so it runs under bash
    # (not exec'd by it): from a shell-less parent (a detached job) detection fails and typer prints no script.
    script = subprocess.run(
        ["bash", "-c", '"$0" --show-completion; exit $?', str(exe)], capture_output=True, text=True, timeout=60
    )
    assert script.returncode == 0 and "_drillnes_completion" in script.stdout
    env = {**os.environ, "_DRILLNES_COMPLETE": "complete_bash", "COMP_WORDS": "drillnes sim", "COMP_CWORD": "1"}
    done = subprocess.run([exe], capture_output=True, text=True, env=env, timeout=60)
    assert done.stdout.split() == ["simulate"]
