"""What drillnes writes: it replaces only its own results (recognised by their metadata), whole; a target held
by another drillnes is refused; a checkpoint goes only into a checkpoint; a directory that cannot be written is
said before any work, naming the path the user gave. Read-only targets are a read-only bind mount, since the
tests run as root, where file modes do not protect."""

import contextlib
import os
import subprocess
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from drillnes import io, plots
from drillnes.errors import ParameterError
from test_errors import cli, refused

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture
def read_only_dir(tmp_path):
    """A directory on a read-only bind mount of an empty directory."""
    source, target = tmp_path / "source", tmp_path / "read-only"
    source.mkdir()
    target.mkdir()
    mounted = subprocess.run(["mount", "--bind", str(source), str(target)], capture_output=True)
    if mounted.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"CI must be able to make a read-only bind mount: {mounted.stderr.decode()}")
        pytest.skip("no bind mounts here (not root?): the read-only tests need one")
    try:
        subprocess.run(["mount", "-o", "remount,ro,bind", str(target)], check=True, capture_output=True)
        with pytest.raises(OSError):  # the mount protects even from root
            (target / "probe").touch()
        yield target
    finally:
        subprocess.run(["umount", str(target)], check=True)


def store_listing(path):
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


def test_a_zarr_out_over_a_foreign_directory_is_refused_and_its_files_kept(tmp_path):
    target = tmp_path / "mydata.zarr"
    target.mkdir()
    (target / "notes.txt").write_text("x\n")
    refused(["basins", "--grid", "3x3", "--t-end", "20", "--out", "mydata.zarr"], "drillnes did not write", tmp_path)
    assert (target / "notes.txt").read_text() == "x\n" and store_listing(target) == ["notes.txt"]


def test_a_zarr_store_of_drillnes_is_replaced_whole(tmp_path):
    args = ["basins", "--t-end", "20", "--out", "grid.zarr", "--grid"]
    assert cli([*args, "3x3"], tmp_path).returncode == 0
    first = xr.open_zarr(tmp_path / "grid.zarr")
    assert first.sizes["omega_l"] == 3 and first.attrs[io.OUTPUT_MARK]
    r = cli([*args, "2x4"], tmp_path)
    assert r.returncode == 0, r.stderr
    second = xr.open_zarr(tmp_path / "grid.zarr")
    assert (second.sizes["omega_l"], second.sizes["alpha"]) == (2, 4)
    # nothing of the first store's chunks is left beside the second's, and no lock or temporary file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.zarr"]


def test_an_empty_directory_may_become_a_store(tmp_path):
    (tmp_path / "grid.zarr").mkdir()
    assert cli(["basins", "--grid", "2x2", "--t-end", "20", "--out", "grid.zarr"], tmp_path).returncode == 0
    assert xr.open_zarr(tmp_path / "grid.zarr").sizes["omega_l"] == 2


@pytest.mark.parametrize(
    ("name", "foreign"),
    [
        ("run.nc", b"my own measurements\n"),
        ("fig.png", None),  # a figure matplotlib wrote, not drillnes
        ("designs.json", b'{"mine": 1}'),
    ],
)
def test_files_drillnes_did_not_write_are_refused(tmp_path, name, foreign):
    path = tmp_path / name
    if foreign is None:
        fig = plt.figure()
        fig.savefig(path)
        plt.close(fig)
    else:
        path.write_bytes(foreign)
    before = path.read_bytes()
    assert not io.written_by_drillnes(path)
    with pytest.raises(ParameterError, match="drillnes did not write"):
        io.check_target(path)
    option = {".nc": "--out", ".png": "--plot"}.get(path.suffix)
    if option is not None:
        refused(["simulate", "--t-end", "5", option, name], "drillnes did not write", tmp_path)
    assert path.read_bytes() == before


def test_outputs_of_drillnes_carry_their_mark_and_are_replaced(tmp_path):
    from drillnes.design import save_json

    for name in ("fig.png", "fig.svg", "fig.pdf"):
        for _ in range(2):  # the second write replaces the first's file
            fig = plt.figure()
            fig.gca().plot([0, 1], [1, 0])
            plots.save(fig, tmp_path / name)
        assert io.written_by_drillnes(tmp_path / name), name
    ds = xr.Dataset({"x": ("t", np.arange(3.0))})
    io.write_netcdf(ds, tmp_path / "run.nc")
    io.write_netcdf(ds.isel(t=slice(0, 2)), tmp_path / "run.nc")
    with xr.open_dataset(tmp_path / "run.nc", engine="h5netcdf") as back:
        assert back.attrs[io.OUTPUT_MARK] and back.sizes["t"] == 2
    save_json({"a": 1}, tmp_path / "d.json")
    save_json({"a": 2}, tmp_path / "d.json")
    assert io.written_by_drillnes(tmp_path / "d.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", "fig.pdf", "fig.png", "fig.svg", "run.nc"]
    r = cli(["simulate", "--t-end", "5", "--out", "run.nc"], tmp_path)  # the command line replaces it too
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(tmp_path / "run.nc", engine="h5netcdf") as back:
        assert back.sizes["time"] == 501


def test_a_target_another_drillnes_holds_is_refused(tmp_path):
    with io.hold_target(tmp_path / "run.nc", "--out"):
        err = refused(["simulate", "--t-end", "5", "--out", "run.nc"], "another drillnes process", tmp_path)
        assert f"pid {os.getpid()}" in err
    assert not (tmp_path / ".run.nc.lock").exists()  # released: the lock file is gone


def test_two_processes_writing_the_same_out_one_is_refused(tmp_path):
    """The long run holds its --out from its start; the second, started while it computes, is refused, and the
    first's result is what is on disk."""
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    first = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "drillnes.cli",
            "simulate",
            "--t-end",
            "20000",
            "--dt",
            "0.5",
            "--u",
            "1.0",
            "--out",
            "run.nc",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / ".run.nc.lock").exists() and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.05)
        assert (tmp_path / ".run.nc.lock").exists(), "the first run never held its output"
        second = cli(["simulate", "--t-end", "5", "--u", "3.0", "--out", "run.nc"], tmp_path)
        assert second.returncode == 2 and "another drillnes process" in second.stderr, second.stderr
        assert first.wait(timeout=120) == 0, first.stderr.read()
    finally:
        with contextlib.suppress(ProcessLookupError):
            first.kill()
        first.wait()
    with xr.open_dataset(tmp_path / "run.nc", engine="h5netcdf") as ds:
        assert float(ds.attrs["u_c"]) == 1.0 and float(ds["time"][-1]) == pytest.approx(20000.0)


def test_the_same_file_for_two_outputs_is_refused(tmp_path):
    refused(["wavelet", "--t-end", "20", "--plot", "a.png", "--energy-plot", "a.png"], "two outputs", tmp_path)


def test_resume_into_a_folder_of_unrelated_files_is_refused(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "thesis.tex").write_text("\\begin{document}")
    refused(["basins", "--grid", "2x2", "--t-end", "20", "--resume", "mine"], "not a drillnes checkpoint", tmp_path)
    assert sorted(p.name for p in folder.iterdir()) == ["thesis.tex"]


def test_resume_continues_in_its_own_checkpoint(tmp_path):
    args = ["basins", "--grid", "2x2", "--t-end", "20", "--resume", "ck", "--json"]
    assert cli(args, tmp_path).returncode == 0
    names = sorted(p.name for p in (tmp_path / "ck").iterdir())
    assert "manifest.json" in names and all(n == "manifest.json" or n.startswith("chunk_") for n in names)
    again = cli(args, tmp_path)
    assert again.returncode == 0 and "not a drillnes checkpoint" not in again.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--t-end", "5", "--out", "{ro}/run.nc"],
        ["basins", "--grid", "3x3", "--t-end", "20", "--out", "{ro}/grid.nc"],
        ["basins", "--grid", "3x3", "--t-end", "20", "--out", "{ro}/grid.zarr"],
        ["optimize", "--budget", "4", "--no-verify", "--out", "{ro}/designs.json"],
        ["reproduce", "--quick", "--out", "{ro}/report"],
    ],
    ids=["simulate", "basins-nc", "basins-zarr", "optimize", "reproduce"],
)
def test_a_read_only_target_is_refused_before_any_work(tmp_path, read_only_dir, args):
    argv = [a.format(ro=read_only_dir) for a in args]
    err = refused(argv, "Read-only file system", tmp_path)
    assert str(read_only_dir) in err and ".tmp" not in err  # the directory given, not a temporary file's
    assert "/" not in err.split("drillnes: error: ")[1].split(":")[0]  # begins with the option, one line
    assert list(read_only_dir.iterdir()) == []


def test_library_write_errors_name_the_path_asked_for(read_only_dir):
    ds = xr.Dataset({"x": ("t", np.arange(3.0))})
    target = read_only_dir / "out.nc"
    with pytest.raises(OSError) as info:
        io.write_netcdf(ds, target)
    assert info.value.filename == str(target)
    fig = plt.figure()
    with pytest.raises(OSError) as info:
        plots.save(fig, read_only_dir / "fig.png")
    assert info.value.filename == str(read_only_dir / "fig.png")


def test_a_report_directory_of_other_files_is_refused(tmp_path):
    from drillnes.report import check_report_directory

    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "results.json").write_text('{"mine": true}')
    refused(["reproduce", "--quick", "--out", "report"], "not a drillnes report", tmp_path)
    (tmp_path / "report" / "results.json").write_text('{"drillnes_version": "0.1.0"}')
    check_report_directory(tmp_path / "report")  # a report of drillnes' own may be written again


def test_a_lone_manifest_of_the_user_is_not_a_checkpoint(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "manifest.json").write_text('["my", "packing", "list"]')
    refused(["basins", "--grid", "2x2", "--t-end", "20", "--resume", "mine"], "not a drillnes checkpoint", tmp_path)
    assert (folder / "manifest.json").read_text() == '["my", "packing", "list"]'


def test_a_folder_with_a_cache_subfolder_is_not_a_report(tmp_path):
    from drillnes.report import check_report_directory

    (tmp_path / "report" / "cache").mkdir(parents=True)
    (tmp_path / "report" / "thesis.tex").write_text("\\begin{document}")
    with pytest.raises(ParameterError, match="not a drillnes report"):
        check_report_directory(tmp_path / "report")


def test_only_drillnes_metadata_marks_a_figure_and_odd_metadata_is_not_a_crash(tmp_path):
    (tmp_path / "notes.svg").write_text("<svg><text>drillnes run 3</text></svg>")
    assert not io.written_by_drillnes(tmp_path / "notes.svg")
    (tmp_path / "odd.zarr").mkdir()
    (tmp_path / "odd.zarr" / "zarr.json").write_text("[1, 2]")
    assert not io.written_by_drillnes(tmp_path / "odd.zarr")
    with pytest.raises(ParameterError, match="drillnes did not write"):
        io.check_target(tmp_path / "odd.zarr")
