"""The layers of drillnes on the architecture page, generated from ``drillnes.LAYERS`` when the site is built.

A page writes the directive ``{drillnes-layers}`` (with no content) and gets, in place of it, a box diagram of the
layers (top layer first, each box naming its modules) and a table of every module, bottom layer first, with one
line on what it holds: the first paragraph of its docstring. Packages bring their submodules along.

The docstrings are read from the source files with :mod:`ast`, so nothing of drillnes is imported beyond the
package itself (``import drillnes`` loads no numpy). The functions above :func:`setup` need neither Sphinx nor
docutils: ``tests/test_architecture.py`` calls them to hold the page against ``drillnes.LAYERS``.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import drillnes

#: The directive's name, as a page writes it.
DIRECTIVE = "drillnes-layers"

#: Sphinx's cross-reference roles, as docstrings write them (``:mod:`x```), in the Python domain.
_PY_ROLES = ("mod", "func", "class", "meth", "data", "attr", "exc", "obj")

Layers = Sequence[tuple[str, Sequence[str]]]


@dataclass(frozen=True)
class Module:
    """One module of the package: its name relative to ``drillnes`` (``physics.chain``), its source file and
    the first paragraph of its docstring in MyST Markdown."""

    name: str
    path: Path
    summary: str

    @property
    def is_package(self) -> bool:
        return self.path.name == "__init__.py"


def package_dir() -> Path:
    return Path(drillnes.__file__).resolve().parent


def module_path(name: str, root: Path | None = None) -> Path:
    """The source file of ``drillnes.<name>`` (a package's ``__init__.py``)."""
    base = (root or package_dir()).joinpath(*name.split("."))
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    raise LookupError(f"drillnes.LAYERS names {name!r}, which is no module of drillnes (no {base}.py)")


def submodule_names(name: str, root: Path | None = None) -> list[str]:
    """The public submodules of a package, depth first and by name; none for a plain module."""
    path = module_path(name, root)
    if path.name != "__init__.py":
        return []
    out = []
    for child in sorted(path.parent.iterdir()):
        stem = child.name.removesuffix(".py")
        if stem.startswith("_") or not stem.isidentifier():
            continue
        if child.suffix == ".py" or (child / "__init__.py").is_file():
            out.append(f"{name}.{stem}")
            out += submodule_names(f"{name}.{stem}", root)
    return out


def rst_to_myst(text: str) -> str:
    """The inline reStructuredText of a docstring in MyST: ````code```` and ``:mod:`x``` roles."""
    roles = "|".join(_PY_ROLES)
    text = re.sub(rf":(?:py:)?({roles}):`([^`]+)`", r"{py:\1}`\2`", text)
    return re.sub(r"``(.+?)``", r"`\1`", text)


def summary(path: Path) -> str:
    """The first paragraph of a module's docstring, on one line, in MyST."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
    if not doc:
        raise LookupError(f"{path} has no docstring: the architecture page takes its description from it")
    return rst_to_myst(" ".join(doc.split("\n\n", 1)[0].split()))


def layer_modules(layers: Layers | None = None, root: Path | None = None) -> list[tuple[str, list[Module]]]:
    """The layers, bottom first, each with its modules in the order of ``drillnes.LAYERS``, a package followed
    by its submodules."""
    layers = drillnes.LAYERS if layers is None else layers
    out = []
    for layer, names in layers:
        modules = []
        for name in names:
            for full in (name, *submodule_names(name, root)):
                path = module_path(full, root)
                modules.append(Module(full, path, summary(path)))
        out.append((layer, modules))
    return out


def _ref(name: str, text: str | None = None) -> str:
    return f"{{py:mod}}`{text or name} <drillnes.{name}>`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def layers_markdown(layers: Layers | None = None, root: Path | None = None) -> str:
    """What the directive puts on the page, in MyST: the diagram, top layer first, then the table of modules,
    bottom layer first."""
    stack = layer_modules(layers, root)
    lines = ["::::{container} dn-layers", ""]
    for depth, (layer, modules) in enumerate(reversed(stack)):
        top = [m for m in modules if "." not in m.name]
        lines += [
            f":::{{container}} dn-layer dn-layer-{depth}",
            "```{container} dn-layer-name",
            layer,
            "```",
            "```{container} dn-layer-modules",
            " ".join(_ref(m.name) for m in top),
            "```",
            ":::",
            "",
        ]
    lines += ["::::", ""]
    lines += [
        "Top to bottom, each box is a layer and names its modules; a module imports only from its own box and "
        "the boxes under it. Every module, bottom layer first, with the first paragraph of its docstring:",
        "",
        "| layer | module | what it holds |",
        "| --- | --- | --- |",
    ]
    for layer, modules in stack:
        for i, m in enumerate(modules):
            lines.append(f"| {layer if i == 0 else ''} | {_ref(m.name)} | {_cell(m.summary)} |")
    return "\n".join(lines) + "\n"


def source_files(layers: Layers | None = None, root: Path | None = None) -> list[Path]:
    """The files the generated text depends on: the package's ``__init__.py`` (which holds LAYERS) and every
    module it describes."""
    stack = layer_modules(layers, root)
    return [(root or package_dir()) / "__init__.py", *(m.path for _, modules in stack for m in modules)]


def setup(app: Any) -> dict[str, Any]:
    from docutils import nodes
    from docutils.statemachine import StringList
    from sphinx.errors import ExtensionError
    from sphinx.util.docutils import SphinxDirective

    class LayersDirective(SphinxDirective):
        """``{drillnes-layers}``: the diagram and the table of :func:`layers_markdown`, parsed where it stands."""

        has_content = False

        def run(self) -> list[nodes.Node]:
            try:
                text = layers_markdown()
                files = source_files()
            except (LookupError, SyntaxError) as exc:
                raise ExtensionError(f"{DIRECTIVE}: {exc}") from exc
            for path in files:  # an edit of LAYERS or of a docstring reads the page again
                self.env.note_dependency(str(path))
            container = nodes.container(classes=["dn-architecture"])
            self.state.nested_parse(StringList(text.splitlines(), source="drillnes.LAYERS"), 0, container)
            return [container]

    app.add_directive(DIRECTIVE, LayersDirective)
    app.add_css_file("architecture.css")
    return {"parallel_read_safe": True, "parallel_write_safe": True}
