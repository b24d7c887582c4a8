"""The paper's experiments and the benchmarks, apart from the renderer: they drive the pipeline
through its Python API and measure it, and nothing in the pipeline imports them. ``convergence``
holds converged VRL references, convergence constants, the fixed-β sweep (Fig. 2) and the
equal-work renders (Fig. 1); ``reference`` the Mitsuba 3 reference renders and the statistical
comparison of two images; ``pairs``, ``transport`` and ``geometry`` the pair-rate, Mitsuba
comparison and BVH ray-rate benchmarks (``geometry`` also has the single-ray kernel probes the
tests use). The command line over them is :mod:`vrlcl.commands`; importing this package imports
none of its modules.
"""
