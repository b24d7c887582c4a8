"""The ``vrlcl`` sub-commands, one module each (``render``, ``devices``, ``reference``,
``compare``, ``bench``), every one with ``add_parser(sub)``, which adds its sub-parser to an
argparse sub-parser set, and ``run(args)``, which runs it and returns the exit status. They turn
parsed arguments into plain calls of the library (:mod:`vrlcl.integrator`,
:mod:`vrlcl.experiments`); the argument types they share are in :mod:`vrlcl.commands.args`, and
:mod:`vrlcl.cli` puts them together. Heavy imports (pyopencl) wait until a command runs, so that
``vrlcl --help`` stays fast.
"""
EXIT_USAGE = 2              # bad input: one line ``vrlcl: error: ...``
EXIT_INTERRUPTED = 130      # Ctrl-C: what was rendered is written first
