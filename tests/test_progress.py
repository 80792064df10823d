"""Progress reporting on stderr, and figures that are never left half-written."""

import io
import re
import time

import pytest

from drillnes import progress


def test_line_reporter_counts_and_outcomes():
    out = io.StringIO()
    with progress.reporting(progress.LineReporter(out, interval=0.0)):
        with progress.task("chunks", total=4, completed=3) as t:  # a resumed task starts at what it holds
            t.advance()
        with pytest.raises(RuntimeError), progress.task("stage that breaks", total=2):
            raise RuntimeError("boom")
        progress.message("a note")
    lines = out.getvalue().splitlines()
    assert lines[0] == "chunks: 3/4" and lines[1] == "chunks: 4/4" and lines[2].startswith("chunks: done in")
    assert lines[3] == "stage that breaks: 0/2" and lines[4].startswith("stage that breaks: failed after")
    assert lines[5] == "a note"


def test_a_late_task_stays_silent_at_first_then_says_its_whole_duration():
    """A LateTask says nothing for its first quiet_for seconds; once it shows, its count goes on from where the
    work is, and its duration counts from the start of the work, not from when it was first shown."""
    out = io.StringIO()
    with (
        progress.reporting(progress.LineReporter(out, interval=0.0)),
        progress.LateTask("steps", total=3, quiet_for=0.3) as late,
    ):
        late.update(1)  # too early: nothing shown
        time.sleep(0.4)
        late.update(2)
    lines = out.getvalue().splitlines()
    assert lines[:2] == ["steps: 2/3", "steps: 3/3"], lines
    seconds = float(re.fullmatch(r"steps: done in ([0-9.]+) s", lines[2]).group(1))
    assert 0.4 <= seconds < 5.0 and len(lines) == 3


def test_no_reporter_no_output(capsys):
    with progress.task("silent", total=3) as t:
        t.advance(3)
    progress.message("nobody listens")
    assert capsys.readouterr() == ("", "")


def test_an_interrupted_figure_leaves_no_file(tmp_path):
    import matplotlib.pyplot as plt

    from drillnes import plots

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])

    def broken_savefig(*args, **kwargs):
        open(args[0], "wb").write(b"partial")
        raise KeyboardInterrupt

    fig.savefig = broken_savefig
    with pytest.raises(KeyboardInterrupt):
        plots.save(fig, tmp_path / "fig.png")
    assert list(tmp_path.iterdir()) == []


def test_a_quick_failure_before_any_output_stays_silent():
    # A command that fails at once prints only its error line: the task it had started says nothing.
    out = io.StringIO()
    with progress.reporting(progress.LineReporter(out)):
        with pytest.raises(ValueError), progress.task("continuation"):
            raise ValueError("no start")
        with progress.task("stage"):
            progress.message("inside")
    assert out.getvalue().splitlines()[:2] == ["stage ...", "inside"]
    assert out.getvalue().splitlines()[2].startswith("stage: done in")
