"""The package's import structure: ``import vrlcl`` and its numpy-only parts do not import OpenCL,
the argument types are a leaf, argparse stays in the command line, and the lazy top-level names
still work."""
import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _fresh(code):
    """Run ``code`` in a fresh interpreter and return what it printed as JSON."""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       cwd=ROOT)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("stmt", [
    "import vrlcl.clustering",
    "import vrlcl",
    "import vrlcl.experiments.reference, vrlcl.experiments.convergence",
    "import vrlcl.cli; vrlcl.cli.build_parser()",
])
def test_numpy_only_parts_import_without_pyopencl(stmt):
    assert _fresh(f"import json, sys; {stmt}; print(json.dumps('pyopencl' in sys.modules))") is False


def test_argument_types_import_nothing_from_vrlcl_but_errors():
    mods = _fresh("import json, sys, vrlcl.commands.args; "
                  "print(json.dumps(sorted(m for m in sys.modules if m.startswith('vrlcl'))))")
    # vrlcl.runtimes: stdlib only, run by ``import vrlcl`` before any OpenCL call
    assert set(mods) <= {"vrlcl", "vrlcl.errors", "vrlcl.runtimes", "vrlcl.commands",
                         "vrlcl.commands.args"}, mods


def test_argparse_only_in_the_command_line():
    users = set()
    for path in (ROOT / "vrlcl").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            if "argparse" in names:
                users.add(path.relative_to(ROOT / "vrlcl").as_posix())
    assert users and all(u == "cli.py" or u.startswith("commands/") for u in users), sorted(users)


def test_lazy_top_level_names():
    import vrlcl
    import vrlcl.cl
    import vrlcl.integrator
    import vrlcl.scene
    assert vrlcl.Renderer is vrlcl.integrator.Renderer and vrlcl.Settings is vrlcl.integrator.Settings
    assert vrlcl.load_scene is vrlcl.scene.load_scene and vrlcl.list_devices is vrlcl.cl.list_devices
    assert set(vrlcl.__all__) <= set(dir(vrlcl))
    with pytest.raises(AttributeError):
        vrlcl.no_such_name
