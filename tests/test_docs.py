"""The documentation's sources stay complete and in step with the code and with CI (the site itself is built,
executed and opened in Chromium by .ci/run; see docs/check_site.py)."""

import json
import pkgutil
import re
from pathlib import Path

import drillnes

ROOT = Path(__file__).resolve().parents[1]


def test_every_module_of_the_package_is_on_the_api_page():
    modules = {m.name for m in pkgutil.walk_packages(drillnes.__path__, "drillnes.")}
    listed = set(re.findall(r"^   (drillnes[\w.]*)$", (ROOT / "docs" / "api.md").read_text(), re.M))
    assert modules - listed == set(), "modules missing from docs/api.md"
    assert listed - modules - {"drillnes"} == set(), "docs/api.md lists modules that do not exist"


def test_every_command_of_the_cli_has_a_section_on_the_cli_page():
    import typer.main

    from drillnes.cli import app

    page = (ROOT / "docs" / "guide" / "cli.md").read_text()
    commands = set(typer.main.get_command(app).commands)
    documented = set(re.findall(r"^## `([\w-]+)`", page, re.M))
    assert len(commands) >= 18 and {"simulate", "basins", "compare-absorbers"} <= commands
    assert commands - {"version"} <= documented, f"undocumented commands: {sorted(commands - documented)}"


def test_ci_builds_the_docs_with_the_readme_s_command():
    """The README's documentation command is the one CI runs (with its venv renamed), warnings as errors."""
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Documentation") :]
    command = re.search(r"```bash\n(.*?)\n```", section, re.S).group(1)
    assert "sphinx-build -W" in command and "'.[docs]'" in command
    assert command.replace(".venv", ".ci-docs-venv") in (ROOT / ".ci" / "run").read_text()


def test_the_tutorial_is_an_unexecuted_notebook_that_tells_the_paper_s_story():
    """It is executed at every build (so it is stored without outputs), and covers what the issue names."""
    nb = json.loads((ROOT / "docs" / "tutorial.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(not c.get("outputs") for c in code)
    text = "".join("".join(c["source"]) for c in nb["cells"])
    for needed in ("simulate(bare, 2.0", 'preset(nes="set1")', "Fig. 8", "basin_grid", "analyse("):
        assert needed in text
