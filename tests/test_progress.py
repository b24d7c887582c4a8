"""Render progress: our rules on top of tqdm (where it shows, time budgets, the work rate in the
postfix, errors swallowed). tqdm's own drawing is tqdm's business; its clock is frozen here so
the rates and times are exact."""

import io
import sys
import types

import pytest
import tqdm.std

from vrlcl.progress import Progress


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(tqdm.std, "time", c)      # the clock every tqdm bar reads
    return c


def last_line(out):
    return out.getvalue().split("\r")[-1]


def test_terminal_line_shows_passes_rate_eta_and_pairs_rate(clock):
    out = FakeTTY()
    with Progress(total=10, stream=out, work_unit="pairs", min_interval=0) as p:
        assert p.enabled and not p.timed
        for _ in range(4):
            clock.t += 0.5
            p.update(1, work=2e6, mse=0.00123456)
        # 4 of 10 passes in 2 s: 2 passes/s, 3 s left; 8e6 pairs in 2 s
        assert "render:  40%" in last_line(out)
        assert last_line(out).endswith("| 4/10 [00:02<00:03,  2.00pass/s, 4.00Mpairs/s, "
                                       "mse=0.00123]")
        assert p.postfix_text() == "4.00Mpairs/s, mse=0.00123"
        assert p.n == 4 and p.work == 8e6
    assert out.getvalue().endswith("]\n")            # close() ends the line
    assert "\n" not in out.getvalue()[:-1]           # one line rewritten in place


def test_no_work_rate_before_any_work(clock):
    p = Progress(total=2, stream=FakeTTY(), work_unit="pairs")
    clock.t += 1
    p.update()
    assert p.postfix_text() == ""                    # no "0 pairs/s" before work is reported
    p.close()
    p.close()                                        # idempotent


def test_time_budget_is_a_bar_of_seconds(clock):
    out = FakeTTY()
    p = Progress(seconds=60, desc="vrl", stream=out, work_unit="pairs", min_interval=0)
    assert p.timed
    clock.t += 15
    p.update(3, work=6e7)
    assert last_line(out) == ("vrl:  25%|##5       | 00:15/01:00 "
                              "[<00:45, 3 passes, 0.20pass/s, 4.00Mpairs/s]")
    clock.t += 50                                    # the last pass overran the budget
    p.update(1)
    p.close()
    line = last_line(out)
    assert line.startswith("vrl: 100%|##########| 01:05/01:00 [<00:00, 4 passes,")
    assert p._bar is None
    # both budgets: the bar counts passes (the pass budget ends it, or the time budget first)
    q = Progress(total=100, seconds=60, stream=FakeTTY())
    assert not q.timed and q._bar.total == 100
    q.close()


def test_shown_only_on_a_terminal_or_in_a_notebook(monkeypatch):
    out = io.StringIO()                              # a pipe / log file: silent
    with Progress(total=3, stream=out) as p:
        for _ in range(3):
            p.update(work=5)
    assert out.getvalue() == "" and not p.enabled and p.n == 3 and p.work == 15

    tty = FakeTTY()
    with Progress(total=3, stream=tty, enable=False) as p:
        p.update()
    assert tty.getvalue() == "" and not p.enabled

    forced = io.StringIO()
    with Progress(total=3, stream=forced, enable=True) as p:
        p.update()
    assert "1/3" in forced.getvalue() and forced.getvalue().endswith("\n")

    # A Jupyter kernel: an IPython shell with a kernel. Shown although the stream is no TTY.
    ipy = types.ModuleType("IPython")
    ipy.get_ipython = lambda: types.SimpleNamespace(kernel=object())
    monkeypatch.setitem(sys.modules, "IPython", ipy)
    nb = io.StringIO()
    with Progress(total=2, stream=nb) as p:
        assert p.enabled
        p.update(2)
    assert "2/2" in nb.getvalue()
    assert not Progress(total=2, stream=io.StringIO(), enable=False).enabled
    # IPython loaded but no kernel (terminal IPython, scripts): silent
    ipy.get_ipython = lambda: types.SimpleNamespace(kernel=None)
    assert not Progress(total=1, stream=io.StringIO()).enabled
    ipy.get_ipython = lambda: None
    assert not Progress(total=1, stream=io.StringIO()).enabled


def test_drawing_errors_never_stop_a_render():
    class Broken(FakeTTY):
        def write(self, s):
            raise BrokenPipeError

    p = Progress(total=2, stream=Broken(), min_interval=0)
    p.update(work=1)
    p.close()
    assert p.n == 1 and p._bar is None

    class BreaksLater(FakeTTY):
        writes = 0

        def write(self, s):
            self.writes += 1
            if self.writes > 2:
                raise OSError(32, "Broken pipe")
            return super().write(s)

    out = BreaksLater()
    with Progress(total=5, stream=out, min_interval=0) as p:
        assert p._bar is not None
        for _ in range(5):
            p.update()
    assert p.n == 5 and p._bar is None
