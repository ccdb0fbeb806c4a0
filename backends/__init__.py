"""Built-in solver backends (installed as ``polarinterp.backends``).

One module per family — ``poisson_*``, ``lp_*``, ``sdp_*``, ``geodesic_*`` — each
holding backend classes that implement an interface of :mod:`polarinterp.solvers`.
:mod:`polarinterp.backends.catalog` lists them all in ``BACKENDS``; importing it
imports no optional solver module. See ``docs/backends.md``.
"""
