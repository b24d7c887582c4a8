"""A plain ``pip install .`` must run every command: every third-party module that vrlcl imports
outside an ``except ImportError`` guard is in install_requires (scipy once was only a test
extra, and ``vrlcl compare`` failed with a traceback on a plain install)."""
import ast
import configparser
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DIST_OF = {"OpenEXR": "openexr", "pyopencl": "pyopencl", "PIL": "pillow"}   # import -> dist
ELSEWHERE = {
    "mitsuba": "imported only in the Python that has Mitsuba (the reference extra, or "
               "VRLCL_MITSUBA_PYTHON), which experiments/reference.py runs as a subprocess",
    "IPython": "imported only inside a running notebook kernel (progress display)",
}


def _guarded(node, parents):
    """True where the import sits in a try whose handlers catch ImportError."""
    for p in parents:
        if isinstance(p, ast.Try):
            for h in p.handlers:
                names = [h.type] if not isinstance(h.type, ast.Tuple) else h.type.elts
                if any(isinstance(n, ast.Name) and n.id in ("ImportError", "ModuleNotFoundError",
                                                            "Exception") for n in names):
                    return True
    return False


def imported_modules():
    required, optional = set(), set()
    for path in (ROOT / "vrlcl").rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        stack = [(tree, [])]
        while stack:
            node, parents = stack.pop()
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for n in names:
                top = n.split(".")[0]
                if top != "vrlcl" and top not in sys.stdlib_module_names:
                    (optional if _guarded(node, parents) else required).add(top)
            for child in ast.iter_child_nodes(node):
                stack.append((child, parents + [node]))
    return required - optional, optional   # guarded once: the code runs without it


def test_every_unguarded_import_is_an_install_requirement():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    reqs = {re.split(r"[<>=!~ ]", line.strip())[0].lower()
            for line in cfg["options"]["install_requires"].splitlines() if line.strip()}
    required, _ = imported_modules()
    assert required, "found no imports: the scan is broken"
    missing = {m for m in required - set(ELSEWHERE) if DIST_OF.get(m, m).lower() not in reqs}
    assert not missing, f"imported but not in install_requires: {sorted(missing)}"
