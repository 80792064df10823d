"""Hand-run check that the drillnes under test gives the results of a stored reference. Not part of the test suite.

It runs a fixed list of commands (:data:`COMMANDS`) with whichever ``drillnes`` package this interpreter
imports (pick it with PYTHONPATH) and stores or compares their outputs:

* ``drillnes reproduce --quick``: its ``results.json``;
* the ``--json`` output of every command that has a ``--json`` option, on the paper's rig (the default model,
  with an NES where the command takes ``--nes``) and on a three-node chain, ``chain3.toml`` (:data:`CHAIN3`: a
  voltage drive, a friction contact on every node, NES set 1's absorber on the bit), with small arguments so
  that each run takes seconds (``fig12``, which has none, and ``compare-absorbers`` at its smallest settings
  take about a minute; ``reproduce --quick`` about 13 minutes on 2 cores, the whole check about 18).

Record (the stored copy, ``benchmarks/reference_outputs``, was recorded so with the tree before the refactor,
commit 119332f, checked out as a worktree)::

    PYTHONPATH=/path/to/old/src python benchmarks/results_against_reference.py --record benchmarks/reference_outputs

It writes ``<command>__<rig|chain3>.json`` (the command's output as printed; ``reproduce__rig.json`` is the
report's ``results.json``), ``<name>.stderr.txt`` (its stderr, for reference only: it holds timings),
``chain3.toml`` and ``commands.json``, the manifest: the exact argv of each command (run in an empty temporary
directory holding ``chain3.toml``), its exit code and run time, and the drillnes that recorded them. ``--only``
re-records some of the commands and keeps the others in the manifest.

Check (from the repository root, with the code under test)::

    python benchmarks/results_against_reference.py --check [DIR] [--rtol 0] [--only simulate__rig,tmd__chain3]

It runs every command of DIR's manifest (default DIR: ``benchmarks/reference_outputs``) again and compares the
output with the stored one, both passed through ``drillnes.legacy.upgrade`` of the code under test (the renaming
of old keys, :data:`drillnes.legacy.LEGACY_KEYS`; where the code under test has no ``drillnes.legacy``, as the
old tree, nothing is renamed). The comparison is recursive: every stored key is there (a key the code under test adds is listed, not a
difference: a result added), lists of the same length, strings,
booleans and nulls equal, numbers exactly equal and of the same JSON type (integer or not) unless ``--rtol``
allows a relative difference; the exit code must be the recorded one. Ignored: timings, any key containing
``time``, ``seconds``, ``wall``, ``elapsed``, ``duration`` or ``per_minute`` (``wall_s`` wherever it is,
``stats.wall_s``, ``designs_per_minute_per_core``, reproduce's ``stage_wall_s``) but reproduce's
``time_series``, a result; and what names the code or a file rather than a result (:data:`IGNORED_KEYS`:
reproduce's ``source_hash`` and ``drillnes_version``, compare's ``plot``; no output holds a date or another
path). It prints one line per command, ``ok`` or the number of differences with the first few (path: stored ->
new), and exits with 1 on any difference. ``--save DIR`` keeps the new outputs, to diff them.

Every ``--json`` command is in the list, and none fails on the old tree. The chain runs skip the commands that
take only the paper's rig: ``fig12`` and ``sweep`` (no --model of a chain), ``compare-absorbers`` (its --model
is a [well]). ``study`` on the rig runs the rows of c_a only (``--param c_a``: 20 s; k_nl's take minutes).
Run twice on the same code, the check found no difference: no value is non-deterministic, so none is ignored
for that. The runs name their workers (``--workers 1``; ``reproduce`` 2) rather than take all the machine's cores.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
DEFAULT_DIR = HERE / "reference_outputs"
MANIFEST = "commands.json"
CHAIN_FILE = "chain3.toml"

#: The three-node chain of the chain runs.
CHAIN3 = """\
# A three-node torsional chain driven by the paper's motor (a voltage drive), a friction contact on every node
# and NES set 1's absorber on the bit: the chain model of benchmarks/results_against_reference.py.
[drive]
kind = "voltage"
k_m = 4.3228
u = 2.0
range = [1.0, 3.0]
[[node]]
J = 0.4765
friction = { law = "coulomb", T_s = 0.37975, T_c = 0.37975, b = 2.4245 }
[[node]]
J = 0.05
d = 0.002
friction = { law = "coulomb", T_s = 0.05, T_c = 0.05, b = 0.01 }
[[node]]
J = 0.0414
friction = { law = "stribeck", T_s = 0.2781, T_c = 0.0473, omega_s = 1.4302, delta = 2.0575, b = 0.0105 }
[[spring]]
k = 0.155
[[spring]]
k = 0.155
c = 0.001
[[absorber]]
node = -1
J = 0.025895
k_nl = 0.002515
c = 0.0105
"""

RIG = ["--nes", "set1"]
CHAIN = ["--model", CHAIN_FILE]
ONE = ["--workers", "1"]

#: (name, argv after ``drillnes``): ``<command>__<rig|chain3>``. The report of reproduce goes to ``report/``.
COMMANDS: list[tuple[str, list[str]]] = [
    ("reproduce__rig", ["reproduce", "--quick", "--out", "report", "--workers", "2"]),
    ("simulate__rig", ["simulate", *RIG, "--u", "1", "--t-end", "100", "--json"]),
    ("simulate__chain3", ["simulate", *CHAIN, "--u", "1", "--t-end", "100", "--json"]),
    ("compare__rig", ["compare", *RIG, "--u", "1", "--t-end", "100", "--plot", "compare.png", "--json"]),
    ("compare__chain3", ["compare", *CHAIN, "--u", "1", "--t-end", "100", "--plot", "compare.png", "--json"]),
    ("equilibria__rig", ["equilibria", *RIG, "--n", "21", "--hopf-grid", "200", "--json"]),
    ("equilibria__chain3", ["equilibria", *CHAIN, "--hopf-grid", "200", "--json"]),
    ("periodic__rig", ["periodic", *RIG, "--u", "1", "--json"]),
    ("periodic__chain3", ["periodic", *CHAIN, "--u", "1", "--json"]),
    ("bifurcation__rig", ["bifurcation", *RIG, "--range", "0.8,2.4", "--max-points", "60", "--json"]),
    ("bifurcation__chain3", ["bifurcation", *CHAIN, "--max-points", "60", "--json"]),
    ("fig12__rig", ["fig12", "--plot", "fig12.png", "--json"]),
    ("criteria__rig", ["criteria", *RIG, "--no-confirm", *ONE, "--json"]),
    ("criteria__chain3", ["criteria", *CHAIN, "--no-confirm", *ONE, "--json"]),
    ("basins__rig", ["basins", *RIG, "--u", "2", "--grid", "6x6", "--t-end", "100", *ONE, "--json"]),
    ("basins__chain3", ["basins", *CHAIN, "--u", "2", "--grid", "6x6", "--t-end", "100", *ONE, "--json"]),
    (
        "sweep__rig",
        ["sweep", *RIG, "--u-range", "0.5,2.5", "--n", "5", "--t-end", "100", "--no-branches", *ONE, "--json"],
    ),
    ("study__rig", ["study", "--param", "c_a", "--no-brute-force", *ONE, "--json"]),
    (
        "study__chain3",
        ["study", *CHAIN, "--param", "absorber[0].k_nl", "--values", "0.002515", "--no-brute-force", *ONE, "--json"],
    ),
    ("wavelet__rig", ["wavelet", *RIG, "--u", "1", "--t-end", "60", "--dt", "0.05", "--n-freq", "20", "--json"]),
    ("wavelet__chain3", ["wavelet", *CHAIN, "--u", "1", "--t-end", "60", "--dt", "0.05", "--n-freq", "20", "--json"]),
    ("optimize__rig", ["optimize", "--budget", "3", "--no-verify", *ONE, "--json"]),
    (
        "optimize__chain3",
        [
            "optimize",
            *CHAIN,
            "--search",
            "absorber[0].k_nl=0.001:0.01:log",
            "--search",
            "absorber[0].c=0.005:0.02:log",
            "--budget",
            "2",
            "--no-verify",
            *ONE,
            "--json",
        ],
    ),
    ("robustness__rig", ["robustness", *RIG, "--n", "2", *ONE, "--json"]),
    ("robustness__chain3", ["robustness", *CHAIN, "--n", "2", *ONE, "--json"]),
    (
        "compare-absorbers__rig",
        ["compare-absorbers", "--budget", "0", "--set-points", "2", "--robustness", "0", *ONE, "--json"],
    ),
    ("tmd__rig", ["tmd", *RIG, "--json"]),
    ("tmd__chain3", ["tmd", *CHAIN, "--json"]),
]

#: Keys containing one of these (any case) hold timings: ignored ...
TIMING_PARTS = ("time", "seconds", "wall", "elapsed", "duration", "per_minute")
#: ... except these, which hold results (reproduce's runs of Figs. 9 and 11).
NOT_TIMINGS = frozenset({"time_series"})
#: Keys that name the code or a file rather than a result: ignored (reproduce's hash of its sources and its
#: version; the figure path that compare echoes). No output holds a date or another path.
IGNORED_KEYS = frozenset({"source_hash", "drillnes_version", "plot"})
#: Differences shown per command.
SHOWN = 5


class Marker(str):
    """What stands in a difference for a missing key or a list's length (printed as it is)."""


MISSING = Marker("<missing>")


def ignored(key: str) -> bool:
    low = key.lower()
    return key in IGNORED_KEYS or (key not in NOT_TIMINGS and any(part in low for part in TIMING_PARTS))


def _env() -> dict[str, str]:
    """The environment of the commands: this one, less what would send work elsewhere or change errors."""
    env = {k: v for k, v in os.environ.items() if k not in ("DRILLNES_SCHEDULER", "DRILLNES_DEBUG")}
    env["MPLBACKEND"] = "Agg"
    return env


def run(name: str, argv: list[str], chain_file: Path, timeout: float) -> dict[str, Any]:
    """Run ``drillnes argv`` in an empty temporary directory holding the chain file: its exit code, stderr,
    run time and output (the JSON it printed, or reproduce's results.json; None if there is none)."""
    with tempfile.TemporaryDirectory(prefix=f"drillnes-{name}-") as tmp:
        shutil.copy(chain_file, Path(tmp) / CHAIN_FILE)
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "drillnes", *argv],
            cwd=tmp,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        seconds = time.perf_counter() - t0
        if argv[0] == "reproduce":
            results = Path(tmp) / argv[argv.index("--out") + 1] / "results.json"
            text = results.read_text() if results.exists() else None
        else:
            text = proc.stdout if proc.stdout.strip() else None
    output = None
    if text is not None:
        try:
            output = json.loads(text)
        except json.JSONDecodeError:
            output = None
    return {
        "exit_code": proc.returncode,
        "stderr": proc.stderr,
        "seconds": seconds,
        "text": text,
        "output": output,
    }


def compare(
    ref: Any, new: Any, rtol: float, path: str = "", added: list[str] | None = None
) -> list[tuple[str, Any, Any]]:
    """The differences of ``new`` from ``ref``: (path, stored, new) for each. A key ``new`` has beyond the stored
    ones is a result added, not a difference: its path goes into ``added``."""
    where = path or "(top)"
    if isinstance(ref, dict) and isinstance(new, dict):
        diffs = []
        for key in list(ref) + [k for k in new if k not in ref]:
            if ignored(key):
                continue
            sub = f"{path}.{key}" if path else key
            if key not in new:
                diffs.append((sub, ref[key], MISSING))
            elif key not in ref:
                if added is not None:
                    added.append(sub)
            else:
                diffs += compare(ref[key], new[key], rtol, sub, added)
        return diffs
    if isinstance(ref, list) and isinstance(new, list):
        if len(ref) != len(new):
            return [(where, Marker(f"<{len(ref)} items>"), Marker(f"<{len(new)} items>"))]
        diffs = []
        for i, (a, b) in enumerate(zip(ref, new)):
            diffs += compare(a, b, rtol, f"{path}[{i}]", added)
        return diffs
    numbers = (int, float)
    if isinstance(ref, bool) or isinstance(new, bool) or not (isinstance(ref, numbers) and isinstance(new, numbers)):
        same = type(ref) is type(new) and ref == new
        return [] if same else [(where, ref, new)]
    if type(ref) is not type(new):  # 1 against 1.0: printed differently
        return [(where, ref, new)]
    if ref == new or (math.isnan(ref) and math.isnan(new)):
        return []
    if rtol > 0 and math.isclose(ref, new, rel_tol=rtol, abs_tol=0.0):
        return []
    return [(where, ref, new)]


def _short(value: Any) -> str:
    text = str(value) if isinstance(value, Marker) else json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _legacy_upgrade() -> tuple[Any, str]:
    """drillnes.legacy.upgrade of the code under test, as ``upgrade(result, command)``, or the identity where it
    has none."""
    try:
        from drillnes.legacy import LEGACY_KEYS, upgrade
    except ImportError:
        return (lambda result, command: result), "no drillnes.legacy here: no key renamed"
    renamed = sum(len(v) if isinstance(v, dict) else 1 for v in LEGACY_KEYS.values())
    return upgrade, f"drillnes.legacy.upgrade ({renamed} keys renamed)"


def _under_test() -> dict[str, str]:
    import drillnes

    where = Path(drillnes.__file__).parent
    found = {"file": str(where), "version": getattr(drillnes, "__version__", "?")}
    try:  # the commit of its checkout, and whether its sources differ from it
        git = ["git", "-C", str(where)]
        commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout
        dirty = subprocess.run([*git, "status", "--porcelain", "--", "."], capture_output=True, text=True).stdout
        found["commit"] = commit.strip() + (" (with changes)" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        pass
    return found


def _describe(who: dict[str, str]) -> str:
    return f"drillnes {who['version']} from {who['file']}" + (f" at {who['commit']}" if "commit" in who else "")


def _pick(names: list[str], only: str | None) -> list[str]:
    if only is None:
        return names
    wanted = [n.strip() for n in only.split(",") if n.strip()]
    unknown = [n for n in wanted if n not in names]
    if unknown:
        sys.exit(f"--only: unknown command(s) {', '.join(unknown)}; known: {', '.join(names)}")
    return [n for n in names if n in wanted]


def record(directory: Path, only: str | None, timeout: float) -> int:
    directory.mkdir(parents=True, exist_ok=True)
    chain_file = directory / CHAIN_FILE
    chain_file.write_text(CHAIN3)
    manifest_path = directory / MANIFEST
    kept: dict[str, dict[str, Any]] = {}
    if only is not None and manifest_path.exists():
        kept = {c["name"]: c for c in json.loads(manifest_path.read_text())["commands"]}
    argvs = dict(COMMANDS)
    todo = _pick(list(argvs), only)
    who = _under_test()
    print(f"recording with {_describe(who)} into {directory}")
    failed = []
    for name in todo:
        argv = argvs[name]
        r = run(name, argv, chain_file, timeout)
        (directory / f"{name}.stderr.txt").write_text(r["stderr"])
        if r["exit_code"] != 0 or r["output"] is None:
            failed.append(name)
            kept.pop(name, None)
            (directory / f"{name}.json").unlink(missing_ok=True)
            last = r["stderr"].strip().splitlines()[-1:] or [""]
            print(f"FAILED  {name:24s} exit code {r['exit_code']}, {r['seconds']:.1f} s: {last[0]} (left out)")
            continue
        (directory / f"{name}.json").write_text(r["text"])
        kept[name] = {
            "name": name,
            "argv": ["drillnes", *argv],
            "output": f"{name}.json",
            "source": "report/results.json" if argv[0] == "reproduce" else "stdout",
            "stderr": f"{name}.stderr.txt",
            "exit_code": r["exit_code"],
            "seconds": round(r["seconds"], 1),
        }
        print(f"ok      {name:24s} {r['seconds']:7.1f} s  {len(r['text']):8d} bytes")
    order = [n for n in argvs if n in kept]
    manifest = {
        "recorded": datetime.datetime.now().isoformat(timespec="seconds"),
        "drillnes": who,
        "python": platform.python_version(),
        "cwd": f"an empty temporary directory holding {CHAIN_FILE}",
        "commands": [kept[n] for n in order],
    }
    manifest_path.write_text(_manifest_text(manifest))
    print(f"{len(order)} commands in {manifest_path}" + (f"; failed, left out: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


def _manifest_text(manifest: dict[str, Any]) -> str:
    """The manifest as JSON, one command a line."""
    head = {k: v for k, v in manifest.items() if k != "commands"}
    lines = [f" {json.dumps(k)}: {json.dumps(v)}," for k, v in head.items()]
    commands = ",\n".join(f"  {json.dumps(c)}" for c in manifest["commands"])
    return "{\n" + "\n".join(lines) + '\n "commands": [\n' + commands + "\n ]\n}\n"


def check(directory: Path, rtol: float, only: str | None, timeout: float, save: Path | None) -> int:
    manifest_path = directory / MANIFEST
    if not manifest_path.exists():
        sys.exit(f"no {MANIFEST} in {directory}: record one with --record")
    manifest = json.loads(manifest_path.read_text())
    entries = {c["name"]: c for c in manifest["commands"]}
    upgrade, how = _legacy_upgrade()
    who = _under_test()
    rec = manifest["drillnes"]
    print(f"checking {_describe(who)}")
    print(f"against {directory}, recorded {manifest['recorded']} with {_describe(rec)}; {how}")
    print("numbers " + (f"within a relative {rtol:g}" if rtol > 0 else "exactly equal"))
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
    bad = 0
    for name in _pick(list(entries), only):
        entry = entries[name]
        argv = entry["argv"][1:]
        r = run(name, argv, directory / CHAIN_FILE, timeout)
        took = f"{r['seconds']:6.1f} s (recorded {entry['seconds']:.1f} s)"
        if save is not None:
            (save / f"{name}.stderr.txt").write_text(r["stderr"])
            if r["text"] is not None:
                (save / f"{name}.json").write_text(r["text"])
        if r["exit_code"] != entry["exit_code"] or r["output"] is None:
            bad += 1
            last = r["stderr"].strip().splitlines()[-1:] or [""]
            print(f"FAILED  {name:24s} {took}: exit code {r['exit_code']}, no output read: {last[0]}")
            continue
        stored = json.loads((directory / entry["output"]).read_text())
        command = name.split("__")[0]
        added: list[str] = []
        diffs = compare(upgrade(stored, command), upgrade(r["output"], command), rtol, added=added)
        more = f" (and {len(added)} result(s) added: {', '.join(added[:SHOWN])}{', ...' if len(added) > SHOWN else ''})"
        if not diffs:
            print(f"ok      {name:24s} {took}" + (more if added else ""))
            continue
        bad += 1
        shown = "; ".join(f"{p}: {_short(a)} -> {_short(b)}" for p, a, b in diffs[:SHOWN])
        print(
            f"DIFF    {name:24s} {took}: {len(diffs)} difference(s): {shown}" + ("; ..." if len(diffs) > SHOWN else "")
        )
    print("all results unchanged" if not bad else f"{bad} command(s) with different results")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--record", type=Path, metavar="DIR", help="run the commands and store their outputs in DIR")
    mode.add_argument(
        "--check",
        type=Path,
        metavar="DIR",
        nargs="?",
        const=DEFAULT_DIR,
        help=f"compare with the outputs stored in DIR (default: {DEFAULT_DIR.relative_to(HERE.parent)})",
    )
    ap.add_argument("--rtol", type=float, default=0.0, help="relative tolerance of numbers (default 0: exact)")
    ap.add_argument("--only", metavar="NAMES", help="comma-separated names (e.g. simulate__rig): only these")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per command (default 3600)")
    ap.add_argument("--save", type=Path, metavar="DIR", help="--check: also write the new outputs into DIR")
    args = ap.parse_args()
    if args.rtol < 0:
        ap.error("--rtol must be >= 0")
    if args.record is not None:
        return record(args.record, args.only, args.timeout)
    return check(args.check, args.rtol, args.only, args.timeout, args.save)


if __name__ == "__main__":
    sys.exit(main())
