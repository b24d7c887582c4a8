"""Render progress: passes done, rates and ETA, on a terminal line or in a notebook.

Pure host code, no dependencies. ``Progress`` counts *passes* toward a pass budget (``total``)
and/or a time budget (``seconds``), and shows::

    render: 12/100 passes  12% [00:05<00:37, 2.35 passes/s, 4.10 Mpairs/s] mse=0.0012

* elapsed time and ETA as ``[H:]MM:SS``; with a time budget (and no pass budget) the counter
  reads ``elapsed/budget`` and the ETA is the remaining budget; with both it is the sooner of
  the two; with neither the ETA is ``?``;
* the pass rate in passes/s, and optionally a work rate: give ``work_unit="pairs"`` and pass
  ``update(work=n_pairs)``; it is shown with an SI prefix (``k``, ``M``, ``G``) per second;
* any other keyword of :meth:`update` is shown as ``key=value`` (floats to 4 significant digits).

Where it goes (``enable=None``, the default, picks automatically):

* a terminal (``stream.isatty()``; ``stream`` defaults to ``sys.stderr``): one line rewritten
  in place with ``\\r``, at most every ``min_interval`` s (0.1), finished with a newline on
  :meth:`close`;
* a Jupyter kernel (IPython importable and ``get_ipython()`` has a ``kernel``): a display
  handle updated in place (plain text, no ipywidgets needed);
* anything else (CI logs, pipes, files): silent. ``enable=True`` forces output there: one
  ``\\n``-terminated line at most every ``min_interval`` s (default 5) and one on close;
  ``enable=False`` silences everything.

Use as a context manager, or call :meth:`close`. :attr:`finished` says when either budget is
reached, so a render loop can be ``while not prog.finished: run_pass(); prog.update()``.
:meth:`write` prints a message (in every mode) without garbling the progress line. ``clock`` (seconds,
default ``time.monotonic``) can be replaced for tests.
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Progress", "format_time", "format_si"]


def format_time(seconds) -> str:
    """``MM:SS`` or ``H:MM:SS``; ``?`` for None or non-finite."""
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = int(round(max(0.0, float(seconds))))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def format_si(value: float, unit: str = "") -> str:
    """``4.10 Munit`` style: 3 significant digits, SI prefixes up to T."""
    v = float(value)
    for prefix, scale in (("T", 1e12), ("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(v) >= scale:
            return f"{v / scale:.3g} {prefix}{unit}"
    return f"{v:.3g} {unit}".rstrip()


def _in_notebook() -> bool:
    try:
        import IPython
    except Exception:
        return False
    try:
        ip = IPython.get_ipython()
    except Exception:
        return False
    return ip is not None and getattr(ip, "kernel", None) is not None


def _fmt_value(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


class Progress:
    """Progress of a render in passes: ``Progress(total=None, seconds=None, desc="render",
    stream=None, enable=None, work_unit=None, min_interval=None, clock=time.monotonic)``.
    """

    def __init__(self, total=None, seconds=None, desc="render", stream=None, enable=None,
                 work_unit=None, min_interval=None, clock=time.monotonic):
        self.total = None if total is None else int(total)
        self.seconds = None if seconds is None else float(seconds)
        self.desc = desc
        self.stream = sys.stderr if stream is None else stream
        self.work_unit = work_unit
        self._clock = clock
        self.n = 0
        self.work = 0.0
        self.postfix: dict = {}
        self._closed = False
        self._last_len = 0
        self._handle = None

        isatty = bool(getattr(self.stream, "isatty", lambda: False)())
        if enable is False:
            self.mode = "off"
        elif isatty:
            self.mode = "tty"
        elif _in_notebook():
            self.mode = "notebook"
        elif enable:
            self.mode = "lines"
        else:
            self.mode = "off"
        if min_interval is None:
            min_interval = 5.0 if self.mode == "lines" else 0.1
        self.min_interval = float(min_interval)
        self.start = self._clock()
        self._last_draw = None
        if self.mode in ("tty", "notebook"):
            self._draw()

    # ----------------------------------------------------------------------------------------
    @property
    def enabled(self) -> bool:
        return self.mode != "off"

    @property
    def elapsed(self) -> float:
        return self._clock() - self.start

    @property
    def rate(self):
        """Passes per second so far (None before any pass or time)."""
        t = self.elapsed
        return self.n / t if self.n and t > 0 else None

    @property
    def work_rate(self):
        """Work units (``update(work=...)``) per second so far, or None."""
        t = self.elapsed
        return self.work / t if self.work and t > 0 else None

    @property
    def eta(self):
        """Seconds left until the pass or time budget is reached (the sooner), or None."""
        cands = []
        if self.total is not None:
            if self.n >= self.total:
                cands.append(0.0)
            elif self.rate:
                cands.append((self.total - self.n) / self.rate)
        if self.seconds is not None:
            cands.append(max(0.0, self.seconds - self.elapsed))
        return min(cands) if cands else None

    @property
    def finished(self) -> bool:
        """True once ``total`` passes are done or ``seconds`` have elapsed."""
        return ((self.total is not None and self.n >= self.total)
                or (self.seconds is not None and self.elapsed >= self.seconds))

    # ----------------------------------------------------------------------------------------
    def text(self) -> str:
        """The current progress line (without ``\\r`` or newline)."""
        t = self.elapsed
        if self.total is not None:
            pct = 100.0 * self.n / self.total if self.total else 100.0
            count = f"{self.n}/{self.total} passes {pct:3.0f}%"
        elif self.seconds is not None:
            pct = min(100.0, 100.0 * t / self.seconds) if self.seconds > 0 else 100.0
            count = (f"{self.n} passes, {format_time(t)}/{format_time(self.seconds)} "
                     f"{pct:3.0f}%")
        else:
            count = f"{self.n} passes"
        rate = self.rate
        parts = [f"{format_time(t)}<{format_time(self.eta)}",
                 f"{rate:.3g} passes/s" if rate else "? passes/s"]
        if self.work_unit:
            wr = self.work_rate
            parts.append(format_si(wr, self.work_unit) + "/s" if wr else f"? {self.work_unit}/s")
        line = f"{self.desc}: {count} [{', '.join(parts)}]"
        if self.postfix:
            line += " " + " ".join(f"{k}={_fmt_value(v)}" for k, v in self.postfix.items())
        return line

    def _draw(self, final=False):
        self._last_draw = self._clock()
        if self.mode == "off":
            return
        line = self.text()
        try:
            if self.mode == "tty":
                pad = max(0, self._last_len - len(line))
                self.stream.write("\r" + line + " " * pad + ("\n" if final else ""))
                self._last_len = len(line)
                self.stream.flush()
            elif self.mode == "lines":
                self.stream.write(line + "\n")
                self.stream.flush()
            elif self.mode == "notebook":
                self._draw_notebook(line)
        except Exception:
            # Progress must never stop a render (closed pipe, detached kernel, ...).
            self.mode = "off"

    def _draw_notebook(self, line):
        from IPython.display import Pretty, display
        if self._handle is None:
            self._handle = display(Pretty(line), display_id=True)
        else:
            self._handle.update(Pretty(line))

    # ----------------------------------------------------------------------------------------
    def update(self, n: int = 1, work=None, **postfix):
        """Record ``n`` more passes (and ``work`` more work units); ``postfix`` keywords are
        shown as ``key=value`` (they replace earlier values of the same key)."""
        if self._closed:
            raise RuntimeError("Progress.update after close")
        self.n += int(n)
        if work is not None:
            self.work += float(work)
        self.postfix.update(postfix)
        now = self._clock()
        if self._last_draw is None or now - self._last_draw >= self.min_interval:
            self._draw()

    def write(self, message: str):
        """Print ``message`` on its own line without garbling the progress line."""
        if self.mode == "tty":
            self.stream.write("\r" + " " * self._last_len + "\r" + message + "\n")
            self._last_len = 0
            if not self._closed:
                self._draw()
        elif self.mode == "notebook":
            print(message)
        else:   # lines, and off: silencing progress does not silence messages
            self.stream.write(message + "\n")
            self.stream.flush()

    def close(self):
        """Draw the final state (newline-terminated on a terminal). Idempotent."""
        if self._closed:
            return
        if self.mode != "off":
            self._draw(final=True)
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self):
        return f"Progress({self.text()!r}, mode={self.mode})"
