"""Progress reporting: terminal line, silence on pipes, notebook display, ETA arithmetic."""

import io
import sys
import types

import pytest

from vrlcl.progress import Progress, format_si, format_time


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_tty_line_shows_passes_rate_eta():
    out, clock = FakeTTY(), FakeClock()
    with Progress(total=10, stream=out, work_unit="pairs", clock=clock, min_interval=0) as p:
        for _ in range(4):
            clock.t += 0.5
            p.update(work=2e6, mse=0.00123456)
        text = out.getvalue()
        last = text.split("\r")[-1]
        assert "render: 4/10 passes" in last
        assert "2 passes/s" in last                    # 4 passes in 2 s
        assert "4 Mpairs/s" in last                    # 8e6 pairs in 2 s
        assert "00:02<00:03" in last                   # 6 passes left at 2/s
        assert "mse=0.001235" in last
        assert p.eta == pytest.approx(3.0) and not p.finished
    assert out.getvalue().endswith("\n")              # close() ends the line
    assert "\n" not in out.getvalue()[:-1]             # one line rewritten in place


def test_tty_pads_shorter_line_and_throttles():
    out, clock = FakeTTY(), FakeClock()
    p = Progress(total=100, stream=out, clock=clock, min_interval=1.0)
    clock.t += 2
    p.update(long_postfix="x" * 30)
    n_draws = out.getvalue().count("\r")
    p.update()                                         # same instant: throttled
    assert out.getvalue().count("\r") == n_draws
    p.postfix.clear()
    clock.t += 2
    p.update()
    last = out.getvalue().split("\r")[-1]
    assert last.endswith(" " * 10)                     # old longer text blanked out
    p.close()
    p.close()                                          # idempotent


def test_non_tty_is_silent_by_default():
    out = io.StringIO()
    with Progress(total=3, stream=out) as p:
        for _ in range(3):
            p.update(work=5)
    assert out.getvalue() == ""
    assert p.mode == "off" and p.n == 3 and p.finished


def test_enable_false_silences_tty_and_enable_true_logs_lines():
    tty = FakeTTY()
    with Progress(total=3, stream=tty, enable=False) as p:
        p.update()
    assert tty.getvalue() == ""
    out, clock = io.StringIO(), FakeClock()
    with Progress(total=3, stream=out, enable=True, clock=clock) as p:
        clock.t += 1
        p.update()                                     # first update draws
        p.update()                                     # throttled (5 s default)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in out.getvalue()
    assert lines[-1].startswith("render: 2/3 passes")


def test_time_budget():
    out, clock = FakeTTY(), FakeClock()
    p = Progress(seconds=60, desc="vrl", stream=out, clock=clock, min_interval=0)
    clock.t += 15
    p.update(3)
    last = out.getvalue().split("\r")[-1]
    assert "vrl: 3 passes, 00:15/01:00" in last and "<00:45" in last and "0.2 passes/s" in last
    clock.t += 50
    assert p.finished and p.eta == 0.0
    # both budgets: the sooner one wins
    q = Progress(total=100, seconds=60, stream=io.StringIO(), clock=clock)
    clock.t += 10
    q.update(50)                                       # 5 passes/s: 10 s left by passes
    assert q.eta == pytest.approx(10.0)


def test_write_keeps_line_intact():
    out, clock = FakeTTY(), FakeClock()
    p = Progress(total=2, stream=out, clock=clock, min_interval=0)
    p.update()
    p.write("warning: 3 NaN samples")
    assert "warning: 3 NaN samples\n" in out.getvalue()
    assert out.getvalue().endswith(p.text())           # progress redrawn after the message
    silent = io.StringIO()
    Progress(stream=silent).write("msg")               # messages still go out when quiet
    assert silent.getvalue() == "msg\n"


def test_broken_stream_never_raises():
    class Broken(FakeTTY):
        def write(self, s):
            raise BrokenPipeError

    p = Progress(total=2, stream=Broken())
    p.update()
    p.close()
    assert p.mode == "off"


def test_notebook_display(monkeypatch):
    shown = []

    class Handle:
        def update(self, obj):
            shown.append(("update", obj.text))

    def display(obj, display_id=False):
        shown.append(("display", obj.text))
        return Handle()

    class Pretty:
        def __init__(self, text):
            self.text = text

    ipy = types.ModuleType("IPython")
    ipy.get_ipython = lambda: types.SimpleNamespace(kernel=object())
    disp = types.ModuleType("IPython.display")
    disp.display, disp.Pretty = display, Pretty
    ipy.display = disp
    monkeypatch.setitem(sys.modules, "IPython", ipy)
    monkeypatch.setitem(sys.modules, "IPython.display", disp)
    clock = FakeClock()
    with Progress(total=4, stream=io.StringIO(), clock=clock, min_interval=0) as p:
        assert p.mode == "notebook"
        clock.t += 1
        p.update(2)
    assert shown[0][0] == "display" and all(k == "update" for k, _ in shown[1:])
    assert "2/4 passes" in shown[-1][1]
    # IPython present but not in a kernel (plain terminal IPython / scripts): quiet
    ipy.get_ipython = lambda: None
    assert Progress(total=1, stream=io.StringIO()).mode == "off"


def test_formatters():
    assert format_time(5) == "00:05" and format_time(3725) == "1:02:05"
    assert format_time(None) == "?" and format_time(float("inf")) == "?"
    assert format_si(4.1e6, "pairs") == "4.1 Mpairs" and format_si(12, "rays") == "12 rays"
