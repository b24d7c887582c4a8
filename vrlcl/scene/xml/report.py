"""How the loader reports problems: :class:`SceneWarning`, errors and warnings located at a scene
element (``file:line: message``), and numbers formatted for those messages."""
import warnings

import numpy as np

from ...errors import VrlclError


class SceneWarning(UserWarning):
    """A scene that loads but probably does not render what its author meant."""


def err(msg, where):
    """A :class:`VrlclError` at ``where`` (anything with ``file`` and ``line``)."""
    return VrlclError(msg, where.file, where.line)


def warn(msg, file, line, stacklevel):
    """Warn ``file:line: msg`` (just ``msg`` without a file); ``stacklevel`` as seen by the
    caller."""
    at = f"{file}:{line}: " if file else ""
    warnings.warn(at + msg, SceneWarning, stacklevel=stacklevel + 1)


def fmt(v):
    """A number or vector as "a, b, c"."""
    v = np.atleast_1d(np.asarray(v, dtype=np.float64))
    return ", ".join(f"{x:g}" for x in v)
