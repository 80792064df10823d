"""The reproduction report: results.json against Table 8, and the page in headless Chromium."""

import json
import re
import shutil
import subprocess

import pytest

from drillnes.report import PAPER_TABLE8, reproduce

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    results = reproduce(out, "test", workers=2)
    return out, results


def test_results_json_table8(report):
    out, _ = report
    res = json.loads((out / "results.json").read_text())
    for key in ("set1", "set3"):
        for c, tol in (("criterion1", 0.5), ("criterion2", 0.5), ("criterion3", 2.5)):
            assert res["table8"][key][c] == pytest.approx(PAPER_TABLE8[key][c], abs=tol), (key, c)
    assert len(res["tables_4_6"]) == 15


def test_rerun_reuses_the_stored_results(report):
    out, first = report
    again = reproduce(out, "test", workers=2)
    assert "diagram_set1" in again["cache_hits"] and "basin_2.0_none" in again["cache_hits"]
    assert again["table8"] == first["table8"]
    assert again["wall_s"] < first["wall_s"]


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium(report, tmp_path):
    out, _ = report
    page = (out / "index.html").as_uri()
    dom = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000",
                          "--dump-dom", page], capture_output=True, text=True, timeout=120).stdout
    images = int(re.search(r'data-images="(\d+)"', dom).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', dom).group(1))
    rows = int(re.search(r'data-tables="(\d+)"', dom).group(1))
    assert images >= 11 and loaded == images
    assert rows > 30
    for title in ("Fig. 8", "Fig. 12", "Fig. 13", "Fig. 14", "Fig. 15", "Fig. 16", "Tables 4-6", "Table 8"):
        assert title in dom
    shot = out / "screenshot.png"
    subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile2'}", "--window-size=1300,3000",
                    f"--screenshot={shot}", page], capture_output=True, timeout=120)
    assert shot.exists() and shot.stat().st_size > 50_000
