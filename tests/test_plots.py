"""Figures as a reader sees them: diagrams drawn within the range asked for, branches cut short by max_points
marked, and labels that do not cover one another (Fig. 12 (a), the equilibrium branch)."""

from itertools import combinations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from drillnes import equilibria as eq
from drillnes import plots, preset
from drillnes.continuation import ContinuationSettings, Problem, bifurcation_diagram
from drillnes.paper import DIAGRAM_RANGE


@pytest.fixture(scope="module")
def fig8():
    return bifurcation_diagram(Problem(preset(), "u"), DIAGRAM_RANGE, seeds=(2.0,))


def _drawn_x(ax):
    """The x values of every line drawn with data (legend proxies are empty), NaN breaks left out."""
    xs = [np.asarray(line.get_xdata(), float) for line in ax.lines]
    return np.concatenate([x[np.isfinite(x)] for x in xs if x.size])


def test_a_diagram_is_drawn_within_the_range_asked_for():
    """Over 1.5-2 V the continuation steps past 2 V and a seeded branch starts below 1.5 V; the figure shows
    neither, and no close-up of 0-0.3 V: its second panel is the period of the cycles, over the same range."""
    lo, hi = 1.5, 2.0
    diagram = bifurcation_diagram(Problem(preset(), "u"), (lo, hi), seeds=(1.6,))
    computed = np.concatenate([b.arrays()["param"] for b in diagram.branches])
    assert computed.min() < lo and computed.max() > hi  # what the figure must cut
    fig = plots.bifurcation_figure(diagram, "no NES")
    for ax in fig.axes:
        x0, x1 = ax.get_xlim()
        assert lo <= x0 < x1 <= hi
        drawn = _drawn_x(ax)
        assert drawn.size and lo <= drawn.min() and drawn.max() <= hi
    # The clipped branches still reach the range's ends: cut there, not short of them.
    assert _drawn_x(fig.axes[0]).max() == hi
    assert fig.axes[1].get_title().startswith("(b) period")
    plt.close(fig)


def test_a_branch_cut_by_max_points_is_marked():
    diagram = bifurcation_diagram(Problem(preset(), "u"), (0.5, 1.0), ContinuationSettings(max_points=10), seeds=())
    assert diagram.equilibria.truncated
    last = diagram.equilibria.arrays()
    fig = plots.bifurcation_figure(diagram)
    ax = fig.axes[0]
    marks = [line for line in ax.lines if line.get_marker() == plots.CUT_MARKER[0] and len(line.get_xdata())]
    assert len(marks) == 1
    assert marks[0].get_xdata()[0] == last["param"][-1] and marks[0].get_ydata()[0] == last["bit_speed"][-1]
    assert plots.CUT_LABEL in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(fig)


def test_a_complete_diagram_has_no_cut_mark(fig8):
    fig = plots.bifurcation_figure(fig8)
    assert not fig8.truncated
    assert not any(line.get_marker() == plots.CUT_MARKER[0] for line in fig.axes[0].lines)
    assert plots.CUT_LABEL not in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    plt.close(fig)


def _text_boxes(fig, axes):
    """The window extents of the titles, axis and tick labels, annotations and legends of ``axes``."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = []
    for ax in axes:
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label, *ax.texts, *ax.get_xticklabels(), *ax.get_yticklabels()]
        boxes += [(t.get_text(), t.get_window_extent(renderer)) for t in texts if t.get_visible() and t.get_text()]
        if ax.get_legend() is not None:
            boxes.append(("legend", ax.get_legend().get_window_extent(renderer)))
    return boxes


def _overlaps(boxes):
    return [(a, b) for (a, box_a), (b, box_b) in combinations(boxes, 2) if box_a.overlaps(box_b)]


def test_the_labels_of_fig12_a_do_not_cover_one_another(fig8):
    """Panel (a) names the paper's points and branches; those of the low-voltage corner (B, D, e1, e2, p1) are
    in an inset, which covers none of the others."""
    fig = plots.fig12(dict.fromkeys(("none", "set1", "set2", "set3"), fig8))
    ax = fig.axes[0]
    (inset,) = ax.child_axes
    boxes = _text_boxes(fig, [ax, inset])
    names = {text for text, _ in boxes}
    assert {"B", "C", "D", "E", "e1", "e2", "e3", "e4", "p1", "p2", "p3"} <= names
    assert _overlaps(boxes) == []
    inset_box = inset.get_tightbbox(fig.canvas.get_renderer())
    assert [text for text, box in _text_boxes(fig, [ax]) if box.overlaps(inset_box)] == []
    plt.close(fig)


def test_the_labels_of_the_equilibrium_branch_cover_no_label_and_no_line():
    m = preset()
    curve = eq.equilibrium_curve(m, 0.0, 4.2, 421)
    fig = plots.equilibrium_branch(curve, eq.hopf_points(m), eq.stuck_voltage(m))
    boxes = _text_boxes(fig, fig.axes)
    assert _overlaps(boxes) == []
    # No label lies on a drawn line: points along every segment, in pixels, against each label's box.
    ax = fig.axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("Hopf points") for t in legend) and any("u_E" in t for t in legend)
    for line in ax.lines:
        xy = line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
        if line.get_linestyle() not in ("None", ""):  # a drawn line: points along each of its segments
            t = np.linspace(0.0, 1.0, 50)[:, None]
            xy = np.concatenate([a + t * (b - a) for a, b in zip(xy[:-1], xy[1:]) if np.isfinite([a, b]).all()])
        for text, box in boxes:
            on = (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)
            assert not on.any(), (text, line.get_label())
    plt.close(fig)
