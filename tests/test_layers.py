"""The architecture: every module of drillnes belongs to one layer, and imports (at the top or inside a
function) only from its own layer or the ones below. The layers are listed in drillnes/__init__.py."""

import ast
from pathlib import Path

import drillnes

SRC = Path(drillnes.__file__).parent


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(parts)


def imported_modules(path: Path) -> set[str]:
    """drillnes modules imported by the file, as names relative to the package (``physics.field``)."""
    here = module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module and node.module.startswith("drillnes"):
                    base = node.module.split(".")[1:]
                else:
                    continue
            else:
                base = (package[: len(package) - node.level + 1] if node.level > 1 else package) + (
                    node.module.split(".") if node.module else []
                )
            names = [a.name for a in node.names]
            for name in names:
                candidate = ".".join(base + [name])
                out.add(
                    candidate
                    if (SRC / Path(*candidate.split("."))).with_suffix(".py").exists()
                    or (SRC / Path(*candidate.split("."))).is_dir()
                    else ".".join(base)
                )
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("drillnes."):
                    out.add(a.name.split(".", 1)[1])
    return {m for m in out if m}


def layer_of(module: str) -> int:
    for i, (_, members) in enumerate(drillnes.LAYERS):
        for m in members:
            if module == m or module.startswith(m + "."):
                return i
    raise AssertionError(f"module {module!r} is in no layer of drillnes.LAYERS")


def test_every_module_is_in_a_layer_and_imports_only_downwards():
    violations = []
    for path in sorted(SRC.rglob("*.py")):
        mod = module_name(path)
        if mod == "":
            continue  # the package's front door re-exports from several layers
        mine = layer_of(mod)
        for dep in imported_modules(path):
            if layer_of(dep) > mine:
                violations.append(
                    f"{mod} ({drillnes.LAYERS[mine][0]}) imports {dep} ({drillnes.LAYERS[layer_of(dep)][0]})"
                )
    assert not violations, "\n".join(violations)


def test_the_version_is_the_project_s():
    import tomllib

    from drillnes.version import __version__

    project = tomllib.loads((SRC.parent.parent / "pyproject.toml").read_text())["project"]
    assert __version__ == project["version"] == drillnes.__version__


def test_the_package_loads_its_names_and_modules_on_first_use():
    """``import drillnes`` loads no numpy (the command line sets BLAS up first), yet its names and its modules are
    there as attributes, as with any package."""
    import subprocess
    import sys

    script = (
        "import sys, drillnes; assert 'numpy' not in sys.modules; "
        "print(drillnes.checks.U_RANGE, drillnes.preset().parameter('J_u'))"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["(0.0,", "50.0)", "0.4765"]
