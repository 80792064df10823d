"""docs/architecture.md is held to drillnes.LAYERS: the page's diagram and module table are generated from it at
build time (docs/_ext/architecture.py), and its prose describes every layer, in order, and names no module that
the layers do not hold. The site itself is not built here: the generator is called and its text read, as the
directive puts it on the page."""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

import drillnes

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "architecture.md"
EXTENSION = ROOT / "docs" / "_ext" / "architecture.py"

#: A row of the generated table: the layer (on its first row only), the module's text and its target.
ROW = re.compile(r"^\| (\w*) \| \{py:mod\}`([\w.]+) <drillnes\.([\w.]+)>` \| (.*) \|$", re.M)
#: A box of the generated diagram: the layer's name and its modules.
BOX = re.compile(
    r"^:::\{container\} dn-layer dn-layer-\d+\n```\{container\} dn-layer-name\n(\w+)\n```\n"
    r"```\{container\} dn-layer-modules\n(.*)\n```\n:::$",
    re.M,
)
#: A cross-reference to a module, {py:mod}`drillnes.x` or {py:mod}`text <drillnes.x>`.
MODULE_ROLE = re.compile(r"\{py:mod\}`(?:[^`<]*<)?drillnes\.([\w.]+?)>?`")
#: Any dotted name under the package, drillnes.x.y (a module, or a name the package exports).
DOTTED = re.compile(r"\bdrillnes\.(\w(?:[\w.]*\w)?)")


def load_extension():
    spec = importlib.util.spec_from_file_location("drillnes_docs_architecture", EXTENSION)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def ext():
    return load_extension()


@pytest.fixture(scope="module")
def page():
    return PAGE.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def generated(ext):
    return ext.layers_markdown()


def disagreements(layers, page: str, generated: str, ext) -> list[str]:
    """Where the page (its prose and the text its directive generates) and ``layers`` disagree."""
    problems = []
    expected = [(layer, list(modules)) for layer, modules in layers]
    held = {m for _, modules in layers for m in modules}

    if page.count(f"```{{{ext.DIRECTIVE}}}") != 1:
        problems.append(f"the page does not generate its layers with one {{{ext.DIRECTIVE}}} directive")

    table: list[tuple[str, list[str]]] = []
    for layer, text, target, summary in ROW.findall(generated):
        if text != target:
            problems.append(f"table: {text!r} links to drillnes.{target}")
        if not summary.strip():
            problems.append(f"table: drillnes.{target} has no description")
        if layer:
            table.append((layer, []))
        elif not table:
            problems.append(f"table: drillnes.{target} comes before the first layer")
            continue
        if "." not in target:  # a package's submodules follow it
            table[-1][1].append(target)
        elif target.split(".")[0] not in table[-1][1]:
            problems.append(f"table: drillnes.{target} is not under its package")
    if table != expected:
        problems.append(f"table: layers and modules {table}, drillnes.LAYERS {expected}")

    boxes = [(name, re.findall(r"<drillnes\.([\w.]+)>", chips)) for name, chips in BOX.findall(generated)]
    if boxes != expected[::-1]:
        problems.append(f"diagram, top first: {boxes}, drillnes.LAYERS reversed {expected[::-1]}")

    section = page.split("\n## What each layer holds\n", 1)[-1].split("\n## ", 1)[0]
    headings = [h.strip().lower() for h in re.findall(r"^### (.+)$", section, re.M)]
    if headings != [layer for layer, _ in layers]:
        problems.append(f"the prose describes the layers {headings}, drillnes.LAYERS has {[n for n, _ in layers]}")

    for where, text in (("page", page), ("generated text", generated)):
        for name in MODULE_ROLE.findall(text):
            if name.split(".")[0] not in held:
                problems.append(f"the {where} links to drillnes.{name}, which no layer holds")
            else:
                try:
                    ext.module_path(name)
                except LookupError:
                    problems.append(f"the {where} links to drillnes.{name}, which is no module")
        for name in DOTTED.findall(text):
            if name.split(".")[0] not in held | set(drillnes.__all__):
                problems.append(f"the {where} names drillnes.{name}, which is neither in a layer nor exported")
    return problems


def test_the_page_agrees_with_the_layers(ext, page, generated):
    assert disagreements(drillnes.LAYERS, page, generated, ext) == []


def test_the_page_is_in_the_site_and_the_site_loads_its_generator():
    conf = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    assert re.search(r'^\s*"architecture",$', conf, re.M), "docs/conf.py does not load docs/_ext/architecture.py"
    assert '/ "_ext"' in conf
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    assert re.search(r"^architecture$", index, re.M), "the architecture page is in no toctree of docs/index.md"


def test_the_table_is_generated_from_drillnes_layers_as_they_are(ext, monkeypatch):
    """The generator reads drillnes.LAYERS when it runs: a different tuple gives a different page."""
    swapped = tuple(reversed(drillnes.LAYERS))
    monkeypatch.setattr(drillnes, "LAYERS", swapped)
    rows = [layer for layer, *_ in ROW.findall(ext.layers_markdown()) if layer]
    assert rows == [layer for layer, _ in swapped]


def test_every_module_of_a_package_follows_it_with_its_docstring(ext, generated):
    rows = {target: summary for _, _, target, summary in ROW.findall(generated)}
    for name in ("physics", "physics.field", "solvers.kernel"):
        assert rows[name] == ext.summary(ext.module_path(name)).replace("|", "\\|")
    assert rows.keys() >= set(ext.submodule_names("physics")) | set(ext.submodule_names("solvers"))


def test_docstring_markup_becomes_myst(ext):
    assert ext.rst_to_myst("runs :mod:`drillnes.cli` with ``--json`` and :py:func:`~x.f`") == (
        "runs {py:mod}`drillnes.cli` with `--json` and {py:func}`~x.f`"
    )


# The check is not vacuous: each disagreement between the layers and the page is found.


def test_a_module_the_page_does_not_list_is_found(ext, page, generated):
    layers = [(name, (*modules, "pools") if name == "support" else modules) for name, modules in drillnes.LAYERS]
    problems = disagreements(layers, page, generated, ext)
    assert any(p.startswith("table:") for p in problems) and any(p.startswith("diagram") for p in problems)


def test_a_module_the_layers_do_not_hold_is_found(ext, page, generated):
    layers = [(name, tuple(m for m in modules if m != "integrate")) for name, modules in drillnes.LAYERS]
    problems = disagreements(layers, page, generated, ext)
    assert "the page links to drillnes.integrate, which no layer holds" in problems
    assert any(p.startswith("table:") for p in problems)


def test_modules_out_of_order_are_found(ext, page, generated):
    layers = [(name, tuple(reversed(modules))) for name, modules in drillnes.LAYERS]
    assert any(p.startswith("table:") for p in disagreements(layers, page, generated, ext))


def test_layers_out_of_order_or_renamed_are_found_in_the_prose(ext, page):
    """Even where the generated text follows the layers (it always does), the prose must describe them."""
    for layers in (
        [drillnes.LAYERS[1], drillnes.LAYERS[0], *drillnes.LAYERS[2:]],
        [("base" if name == "support" else name, modules) for name, modules in drillnes.LAYERS],
    ):
        problems = disagreements(layers, page, ext.layers_markdown(layers), ext)
        assert len(problems) == 1 and problems[0].startswith("the prose describes the layers"), problems


def test_a_page_that_does_not_generate_its_layers_is_found(ext, page, generated):
    written_out = page.replace(f"```{{{ext.DIRECTIVE}}}\n```", "physics, solvers and the rest")
    assert disagreements(drillnes.LAYERS, written_out, generated, ext)[0].startswith("the page does not generate")


def test_a_page_naming_a_module_outside_the_layers_is_found(ext, page, generated):
    extra = page + "\nOld result keys live in {py:mod}`drillnes.nowhere`.\n"
    problems = disagreements(drillnes.LAYERS, extra, generated, ext)
    assert "the page links to drillnes.nowhere, which no layer holds" in problems


def test_a_layer_naming_no_module_stops_the_build(ext):
    with pytest.raises(LookupError, match="nowhere"):
        ext.layers_markdown([("support", ("version", "nowhere"))])
