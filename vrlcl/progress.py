"""Render progress on a terminal line or in a notebook, drawn by :mod:`tqdm`.

``Progress`` counts *passes* toward a pass budget (``total``) or a time budget (``seconds``) and
shows them through ``tqdm.auto`` (the ipywidgets bar in Jupyter, the text bar elsewhere)::

    render:  40%|████      | 4/10 [00:02<00:03,  2.00pass/s, 4.00Mpairs/s, mse=0.00123]
    render:  25%|██▌       | 00:15/01:00 [<00:45, 3 passes, 0.20pass/s, 4.00Mpairs/s]

* a pass budget is a bar of passes; a time budget alone (``seconds`` without ``total``) is a bar
  of seconds against the budget, with the passes done and their rate in the postfix;
* ``work_unit="pairs"`` and ``update(work=n_pairs)`` add the work rate (SI prefix) to the
  postfix; any other keyword of :meth:`update` is shown as ``key=value``.

Where it goes: ``enable=None`` (the default) shows progress on a terminal (``stream.isatty()``,
``stream`` defaults to ``sys.stderr``) or in a Jupyter kernel, and nothing anywhere else (CI
logs, pipes, files); ``enable=True`` forces it on, ``enable=False`` off. Drawing never stops a
render: an error from tqdm or the stream switches the display off. Rates and times are tqdm's
(its clock, average rates).
"""

from __future__ import annotations

import sys

from tqdm.auto import tqdm

__all__ = ["Progress"]


def _in_notebook() -> bool:
    """True inside a Jupyter kernel (IPython shell with a ``kernel``); never imports IPython."""
    try:
        ipython = sys.modules.get("IPython")
        shell = ipython.get_ipython() if ipython is not None else None
        return shell is not None and getattr(shell, "kernel", None) is not None
    except Exception:
        return False


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except Exception:
        return False


class Progress:
    """Progress of a render in passes: ``Progress(total=None, seconds=None, desc="render",
    stream=None, enable=None, work_unit=None, min_interval=0.1)``.
    Use as a context manager (or call :meth:`close`) and call :meth:`update` after each pass.
    """

    def __init__(self, total=None, seconds=None, desc="render", stream=None, enable=None,
                 work_unit=None, min_interval=0.1):
        self.total = None if total is None else int(total)
        self.seconds = None if seconds is None else float(seconds)
        self.work_unit = work_unit
        self.n = 0
        self.work = 0.0
        self.postfix: dict = {}
        stream = sys.stderr if stream is None else stream
        if enable is None:
            self.enabled = _isatty(stream) or _in_notebook()
        else:
            self.enabled = bool(enable)
        #: True where the bar counts seconds of the time budget instead of passes.
        self.timed = self.total is None and self.seconds is not None
        self._bar = None
        if not self.enabled:
            return
        kw = dict(desc=desc, file=stream, mininterval=float(min_interval), miniters=0,
                  smoothing=0)                   # average rates, like the work rate
        if self.timed:
            budget = tqdm.format_interval(self.seconds)
            kw.update(total=self.seconds, unit="s",
                      bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}/" + budget
                                 + " [<{remaining}{postfix}]")
        else:
            kw.update(total=self.total, unit="pass")
        try:
            self._bar = tqdm(**kw)
        except Exception:                        # no usable display: render without one
            self._bar = None

    @property
    def elapsed(self) -> float:
        """Seconds since the bar started, on tqdm's clock (0 without a display)."""
        return self._bar.format_dict["elapsed"] if self._bar is not None else 0.0

    def postfix_text(self) -> str:
        """The postfix after the rates tqdm shows: in a time-budget bar the passes and their
        rate, then the work rate and the :meth:`update` keywords (empty before any work)."""
        t = self.elapsed
        parts = []
        if self.timed:
            rate = f"{self.n / t:.2f}" if t > 0 else "?"
            parts += [f"{self.n} passes", f"{rate}pass/s"]
        if self.work_unit and self.work and t > 0:
            parts.append(tqdm.format_sizeof(self.work / t) + f"{self.work_unit}/s")
        parts += [f"{k}={tqdm.format_num(v)}" for k, v in self.postfix.items()]
        return ", ".join(parts)

    def _sync(self, n):
        """Move the bar by ``n`` passes (or, timed, to the elapsed time) with a fresh postfix."""
        bar = self._bar
        if bar is None:
            return
        try:
            bar.set_postfix_str(self.postfix_text(), refresh=False)
            if self.timed:
                bar.update(max(0.0, min(self.elapsed, self.seconds) - bar.n))
            else:
                bar.update(n)
        except Exception:                        # closed pipe, detached kernel, ...
            self._drop()

    def _drop(self):
        bar, self._bar = self._bar, None
        if bar is not None:
            bar.disable = True                   # so tqdm's __del__/close writes nothing more

    def update(self, n: int = 1, work=None, **postfix):
        """Record ``n`` more passes (and ``work`` more work units); ``postfix`` keywords are
        shown as ``key=value`` (they replace earlier values of the same key)."""
        self.n += int(n)
        if work is not None:
            self.work += float(work)
        self.postfix.update(postfix)
        self._sync(int(n))

    def close(self):
        """Draw the final state (newline-terminated on a terminal). Idempotent."""
        bar = self._bar
        if bar is None:
            return
        self._sync(0)
        try:
            bar.close()
        except Exception:
            pass
        self._drop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
