"""Check a built documentation site, as CI does after ``sphinx-build``.

1. Every internal link and image of every page resolves: the file exists and so does the ``#anchor`` it names.
2. Headless Chromium opens the start page, the API reference, the tutorial, the command-line page and the
   gallery: no script or resource errors, every image loaded, and the API page and the tutorial hold what they
   must (the documented modules; the tutorial's figures), with every formula typeset by MathJax.

External links (those of the theme and of sphinx-gallery) are listed, not fetched: CI has no network beyond the
package registries.

Usage: ``python docs/check_site.py docs/_build/html [--screenshots DIR]``; exits 1 with one line per problem.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

#: Pages opened in the browser, with the least number of images each must show and texts it must contain.
PAGES = {
    "index.html": (0, ["drillnes", "Tutorial", "API reference"]),
    "api.html": (0, ["drillnes.integrate", "drillnes.physics", "drillnes.continuation", "drillnes.batch"]),
    "generated/drillnes.integrate.html": (0, ["simulate", "Trajectory", "to_xarray", "SolverSettings"]),
    "guide/model.html": (0, ["Erratum", "set-point"]),
    "tutorial.html": (6, ["stick-slip", "Fig. 8", "Basins of attraction", "Resonance capture"]),
    "guide/cli.html": (10, ["$ drillnes simulate", "$ drillnes basins", "$ drillnes wavelet"]),
    "auto_examples/index.html": (6, ["Fig. 11", "Fig. 14"]),
}


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name in ("id", "name"):
                self.ids.add(value)
            elif (name == "href" and tag in ("a", "link")) or (name == "src" and tag in ("img", "script")):
                self.links.append(value)


def check_links(site: Path) -> tuple[list[str], set[str]]:
    site = site.resolve()
    # _static holds the theme's own templates, not pages.
    pages = {p: _parse(p) for p in site.rglob("*.html") if "_static" not in p.relative_to(site).parts}
    problems, external = [], set()
    for page, parsed in pages.items():
        for link in parsed.links:
            parts = urlsplit(link)
            if parts.scheme in ("http", "https"):
                external.add(link)
                continue
            if parts.scheme in ("mailto", "javascript", "data") or link.startswith("//"):
                continue
            target = (page.parent / unquote(parts.path)).resolve() if parts.path else page
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                problems.append(f"{page.relative_to(site)}: broken link {link}")
            elif parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(parts.fragment) not in ids:
                    problems.append(f"{page.relative_to(site)}: no anchor #{parts.fragment} in {link}")
    return problems, external


def _parse(path: Path) -> _Links:
    parser = _Links()
    parser.feed(path.read_text(encoding="utf-8", errors="replace"))
    return parser


def check_in_browser(site: Path, screenshots: Path | None) -> list[str]:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        return ["chromium is not installed (Debian's package chromium)"]
    problems = []
    site = site.resolve()
    with tempfile.TemporaryDirectory() as profile:
        for name, (min_images, texts) in PAGES.items():
            page = site / name
            if not page.exists():
                problems.append(f"{name}: missing")
                continue
            dom = subprocess.run(
                [
                    chromium,
                    *CHROMIUM_FLAGS,
                    f"--user-data-dir={profile}",
                    "--virtual-time-budget=10000",
                    "--dump-dom",
                    page.as_uri(),
                ],
                capture_output=True,
                text=True,
                timeout=180,
            ).stdout
            state = {k: re.search(rf'data-{k}="(\d+)"', dom) for k in ("images", "images-loaded", "script-errors")}
            if any(v is None for v in state.values()):
                problems.append(f"{name}: the page did not finish loading in Chromium")
                continue
            images, loaded, errors = (int(v.group(1)) for v in state.values())
            if errors:
                listed = re.search(r'data-script-error-list="([^"]*)"', dom)
                problems.append(f"{name}: {errors} script or resource errors in Chromium: {listed and listed.group(1)}")
            if loaded != images:
                problems.append(f"{name}: {images - loaded} of {images} images did not load")
            if images < min_images:
                problems.append(f"{name}: {images} images, expected at least {min_images}")
            problems += [f"{name}: does not contain {t!r}" for t in texts if t not in dom]
            formulas, typeset = dom.count('class="math notranslate'), dom.count('type="math/tex')
            if typeset < formulas:
                problems.append(f"{name}: MathJax typeset {typeset} of its {formulas} formulas")
            if screenshots is not None:
                screenshots.mkdir(parents=True, exist_ok=True)
                shot = screenshots / (name.replace("/", "_").removesuffix(".html") + ".png")
                subprocess.run(
                    [
                        chromium,
                        *CHROMIUM_FLAGS,
                        f"--user-data-dir={profile}",
                        "--window-size=1400,1800",
                        "--hide-scrollbars",
                        f"--screenshot={shot}",
                        page.as_uri(),
                    ],
                    capture_output=True,
                    timeout=180,
                )
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("site", type=Path, help="the built HTML, e.g. docs/_build/html")
    parser.add_argument("--screenshots", type=Path, default=None, help="also save a screenshot of each page here")
    args = parser.parse_args()
    if not (args.site / "index.html").exists():
        print(f"check_site: {args.site} holds no built site (index.html)", file=sys.stderr)
        return 2
    problems, external = check_links(args.site)
    problems += check_in_browser(args.site, args.screenshots)
    n_pages = sum(1 for p in args.site.rglob("*.html") if "_static" not in p.parts)
    print(f"check_site: {n_pages} pages; {len(external)} external links not fetched (no network in CI)")
    for p in problems:
        print(f"check_site: {p}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
