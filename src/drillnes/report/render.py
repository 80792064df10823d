"""The report's page, ``index.html``: the sections of the stages and the record of the run (command, cache hits,
stage times, versions). Every value is escaped."""

from __future__ import annotations

import html
import platform
import shlex
import sys
from collections.abc import Iterable, Sequence
from typing import Any

from ..version import __version__
from .cache import library_versions, source_hash
from .profiles import Profile
from .stage import Section


def versions() -> dict[str, str]:
    """The versions the report was computed with: drillnes (and its source's hash), the libraries, the platform."""
    import matplotlib
    import xarray

    return {
        "drillnes": __version__,
        "drillnes source (sha256)": source_hash()[:16],
        **library_versions(),
        "xarray": xarray.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
    }


def _table_html(headers: Iterable[object], rows: Iterable[Iterable[object]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def render_page(sections: Sequence[Section], results: dict[str, Any], prof: Profile) -> str:
    """``index.html`` for the sections of a run and its ``results`` (wall times, cache hits, failed stages)."""
    parts = []
    toc = []
    for i, sec in enumerate(sections):
        anchor = f"s{i}"
        mark = " (FAILED)" if sec.error else ""
        toc.append(f'<li><a href="#{anchor}">{html.escape(sec.title + mark)}</a></li>')
        if sec.error:
            parts.append(
                f'<section id="{anchor}" class="failed"><h2>{html.escape(sec.title)}: not computed</h2>'
                f'<p class="error">This stage failed: <code>{html.escape(sec.error)}</code></p></section>'
            )
            continue
        imgs = "".join(f'<img src="{html.escape(im)}" alt="{html.escape(sec.title)}">' for im in sec.images)
        tab = _table_html(sec.table.headers, sec.table.rows) if sec.table else ""
        parts.append(
            f'<section id="{anchor}"><h2>{html.escape(sec.title)}</h2><p>{html.escape(sec.caption)}</p>'
            f"{imgs}{tab}</section>"
        )
    failed = results["failed_stages"]
    banner = (
        ""
        if not failed
        else '<p class="error"><b>Incomplete report:</b> '
        + html.escape(f"{len(failed)} stage(s) failed: {', '.join(failed)}.")
        + "</p>"
    )
    version_table = _table_html(["package", "version"], sorted(versions().items()))
    stage_rows = [[k, f"{v:.1f}", "FAILED" if k in failed else "ok"] for k, v in results["stage_wall_s"].items()]
    cmd = " ".join(
        shlex.quote(a)
        for a in (["drillnes"] + sys.argv[1:] if sys.argv and "drillnes" in sys.argv[0] else ["drillnes", "reproduce"])
    )
    hits = ", ".join(results["cache_hits"]) or "none"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="generator" content="drillnes {__version__}"><title>drillnes: reproduction of Viguie et al. (2009)</title>
<style>
body {{ font-family: sans-serif; max-width: 1250px; margin: 2em auto; color: #222; }}
img {{ max-width: 100%; display: block; margin: 0.8em 0; border: 1px solid #ddd; }}
table {{ border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }}
th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }}
th {{ background: #eef; }}
section {{ margin-bottom: 2.5em; }}
.error {{ color: #a00; }}
</style></head><body>
<h1>Using passive nonlinear targeted energy transfer to stabilize drill-string systems: reproduced</h1>
{banner}
<p>Viguie, Kerschen, Golinval, McFarland, Bergman, Vakakis, van de Wouw, Mech. Syst. Signal Process. (2009),
recomputed by drillnes {html.escape(__version__)}. Profile <b>{prof.name}</b>; total wall time
<b id="wall">{results["wall_s"]:.1f} s</b>. Erratum used: T_fu(omega_u) in Eq. (12) (the paper prints its argument
as alpha' + omega_l).</p>
<ul>{"".join(toc)}</ul>
{"".join(parts)}
<section><h2>How this report was made</h2>
<p>Command: <code>{html.escape(cmd)}</code>. Stored results are reused only when the stage, its inputs, the profile,
drillnes's source (hashed) and the numerical libraries are unchanged (cache hits this run: {html.escape(hits)}).</p>
{_table_html(["stage", "wall time [s]", "status"], stage_rows)}
{version_table}
</section>
<script>
window.addEventListener('load', function () {{
  var imgs = Array.prototype.slice.call(document.images);
  document.body.setAttribute('data-images', imgs.length);
  document.body.setAttribute('data-images-loaded', imgs.filter(function (i) {{ return i.complete && i.naturalWidth > 0; }}).length);
  document.body.setAttribute('data-tables', document.querySelectorAll('table tbody tr').length);
}});
</script>
</body></html>
"""
