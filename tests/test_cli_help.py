"""What the command line says about itself: every option's default in --help, the preset names of the registries,
no issue numbers, which NES a command used, the documented schema of ``simulate --json``, and progress counts
that match the options."""

import io
import json
import re
from pathlib import Path

import pytest
import typer.main
from typer.testing import CliRunner

from drillnes import preset, progress, simulate
from drillnes.cli import DESIGN_NES, SIMULATE_JSON, STUDIED_NES, app
from drillnes.physics import WELL_PRESETS
from drillnes.physics.presets import NES_PRESETS
from drillnes.steady import classify
from test_chain_files import THREE_NODE_PI, run

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = typer.main.get_command(app).commands
ISSUE_NUMBER = re.compile(r"(?:issue ?#[0-9]+|\(#[0-9]+\)|(?:before|see|in|of) #[0-9]+|the issue's)", re.IGNORECASE)
NES_DEFAULTS = {"compare": STUDIED_NES, "criteria": STUDIED_NES, "wavelet": STUDIED_NES}
NES_DEFAULTS.update(robustness=DESIGN_NES, tmd=DESIGN_NES)


def _help(command: str) -> str:
    r = CliRunner().invoke(app, [command, "--help"])
    assert r.exit_code == 0, r.output
    return r.output


def _option_blocks(text: str) -> dict[str, str]:
    """Each option's entry in a --help text, its lines joined and every space removed (the help wraps anywhere)."""
    blocks: dict[str, str] = {}
    name = None
    for line in text.split("Options:", 1)[1].splitlines():
        m = re.match(r"  (--[a-z0-9-]+)", line)
        if m:
            name = m.group(1)
            blocks[name] = ""
        if name is not None:
            blocks[name] += re.sub(r"\s", "", line)
    return blocks


def _listed(text: str, before: str, after: str) -> list[str]:
    """The names listed between ``before`` and ``after`` in a help text (spaces and line breaks ignored)."""
    flat = re.sub(r"\s", "", text)
    m = re.search(re.escape(before) + r"(.*?)" + re.escape(after), flat)
    assert m, (before, after)
    return m.group(1).split(",")


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_shows_every_default(command):
    """Every option but --help and the flags that are off unless given shows its default, and --nes the NES the
    command takes without it."""
    blocks = _option_blocks(_help(command))
    for param in COMMANDS[command].params:
        name = param.opts[0]
        off_flag = getattr(param, "is_flag", False) and not param.secondary_opts and param.default is False
        if name == "--help" or off_flag:
            continue
        assert "[default:" in blocks[name], f"{command} {name}: {blocks[name]}"
    if "--nes" in blocks:
        assert f"[default:({NES_DEFAULTS.get(command, 'none')};" in blocks["--nes"], blocks["--nes"]


def test_preset_names_in_help_and_docs_are_the_registries():
    names = list(NES_PRESETS)
    for command, params in COMMANDS.items():
        text = _help(command)
        if any(p.opts[0] == "--nes" for p in params.params):
            assert _listed(text, "NES:none,", ",orK,J,C") == names, command
        if "presetwell:" in re.sub(r"\s", "", text):
            assert _listed(text, "presetwell:", "[default:") == list(WELL_PRESETS), command
    assert _listed(_help("compare-absorbers"), "[well]fileorpreset(", "):") == list(WELL_PRESETS)
    readme = (ROOT / "README.md").read_text()
    assert re.search(r"--nes none\|(.*?)\|K,J,C", readme).group(1).split("|") == names
    files = (ROOT / "docs/guide/files.md").read_text()
    assert re.findall(r"`(\w+)`", re.search(r"a preset well: (.*?);", files, re.S).group(1)) == list(WELL_PRESETS)


def test_no_issue_numbers_in_help_code_or_docs():
    texts = {f"{c} --help": _help(c) for c in COMMANDS} | {
        "drillnes --help": CliRunner().invoke(app, ["--help"]).output
    }
    for folder, pattern in (
        ("src", "*.py"),
        ("docs", "*.md"),
        ("docs", "*.py"),
        ("docs", "*.ipynb"),
        ("tests", "*.py"),
    ):
        texts |= {
            str(p): p.read_text()
            for p in (ROOT / folder).rglob(pattern)
            if "_build" not in p.parts and p != Path(__file__).resolve()  # this file names the patterns
        }
    texts["README.md"] = (ROOT / "README.md").read_text()
    found = {where: ISSUE_NUMBER.findall(text) for where, text in texts.items()}
    assert {k: v for k, v in found.items() if v} == {}


def test_every_model_command_takes_any_model_file(tmp_path):
    """Every command with --model takes a chain, a well or the rig; reproduce, the paper's, takes none."""
    for command in ("friction", "sweep", "simulate", "bifurcation"):
        assert "achainora[well]" in _option_blocks(_help(command))["--model"]
    assert "no model file" in re.sub(r"\s+", " ", _help("reproduce"))
    (tmp_path / "three.toml").write_text(THREE_NODE_PI)
    r = run(["friction", "--model", "three.toml", "--plot", "f.png"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_wavelet_says_which_nes_it_used(tmp_path):
    r = run(["wavelet", "--t-end", "20"], tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == f"u_c = 2 V, NES {STUDIED_NES} (default)"
    assert any(line.startswith("NES dashpot dissipated") for line in lines)
    r = run(["wavelet", "--t-end", "20", "--nes", "none"], tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "u_c = 2 V, no NES"
    assert not any("dashpot" in line for line in lines) and any("no absorber" in line for line in lines)


def _keys(obj, prefix=""):
    """Every key of a JSON object, an object's keys joined to its own by dots."""
    out = []
    for k, v in obj.items():
        out.append(prefix + k)
        if isinstance(v, dict):
            out += _keys(v, prefix + k + ".")
    return out


def _schema(models):
    return {k for k, (for_models, _, _) in SIMULATE_JSON.items() if for_models in (models, "all")}


def test_simulate_json_has_the_documented_keys_and_one_period(tmp_path):
    r = run(["simulate", "--u", "2", "--t-end", "100", "--nes", "set1", "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    rig_keys = ["<parameter>" if k == "u_c" else k for k in _keys(json.loads(r.stdout))]
    assert sorted(rig_keys) == sorted(_schema("rig"))
    r = run(["simulate", "--u", "2", "--t-end", "100", "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    bare = json.loads(r.stdout)
    assert bare["absorber_parameters"] is None and bare["absorbers"] == 0 and bare["u_c"] == 2.0
    bare_keys = ["<parameter>" if k == "u_c" else k for k in _keys(bare)]
    assert sorted(bare_keys) == sorted(k for k in _schema("rig") if not k.startswith("absorber_parameters."))
    # One period, the classifier's (a stick-slip cycle here), beside the bit's and the string's other figures.
    assert [k for k in _keys(bare) if k.endswith("period")] == ["steady.period"]
    assert bare["steady"]["period"] == classify(simulate(preset(), 2.0, 100.0)).period
    assert bare["string"]["break_aways"] > 0
    (tmp_path / "three.toml").write_text(THREE_NODE_PI)
    r = run(["simulate", "--model", "three.toml", "--t-end", "60", "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    chain = json.loads(r.stdout)
    # A chain's absorber parameters are named by their paths (absorber[0].k_nl, ...): not listed one by one.
    keys = ["<parameter>" if k == "omega_ref" else k for k in _keys(chain) if not k.startswith("absorber_parameters.")]
    assert sorted(keys) == sorted(_schema("chain"))
    assert set(chain["absorber_parameters"]) == {f"absorber[0].{k}" for k in ("k_nl", "J", "c", "k_lin")}
    assert len(chain["string"]["stick_fraction_per_node"]) == chain["n_nodes"] == 3


@pytest.mark.parametrize("page", ["README.md", "docs/guide/cli.md"])
def test_the_docs_list_the_simulate_json_schema(page):
    text = (ROOT / page).read_text()
    rows = re.findall(r"^\| `([^`]+)` \| ([^|]*) \| ([^|]*) \| ([^|]*) \|$", text, re.M)
    assert [(k, m.strip(), u.strip(), t.strip()) for k, m, u, t in rows] == [(k, *v) for k, v in SIMULATE_JSON.items()]


def test_robustness_counts_the_draws_it_was_asked_for(monkeypatch):
    """--n 2 counts to 2: the nominal friction is its own step, not a third draw."""
    from drillnes import design

    score = {"criterion1": 50.0, "criterion2": 60.0, "criterion3": 70.0}
    monkeypatch.setattr(design, "score_system", lambda *args, **kwargs: score)
    monkeypatch.setattr(design, "_robust_sample", lambda *args, **kwargs: score)
    out = io.StringIO()
    with progress.reporting(progress.LineReporter(out, interval=0.0)):
        res = design.robustness(preset(nes="set3"), n=2, workers=1)
    lines = out.getvalue().splitlines()
    counts = [line for line in lines if re.search(r": \d+/\d+$", line)]
    assert counts == [
        "robustness: friction draws: 0/2",
        "robustness: friction draws: 1/2",
        "robustness: friction draws: 2/2",
    ]
    assert any(line.startswith("robustness: the nominal friction: done") for line in lines)
    assert len(res["samples"]) == 2
