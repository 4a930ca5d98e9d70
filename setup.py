"""Build of the compiled modules; everything else is in setup.cfg.

``nao_walk_env._cycle`` (the controller's per-cycle arithmetic, bit for bit the
Python's) is optional: without a C compiler the install still succeeds and the
controller runs its Python (BENCHMARKS.md, "Residual env against raw physics").
No floating-point contraction: a fused multiply-add would round differently
from Python, and the walks would no longer be the Python's, bit for bit.

``nao_walk_env._ode`` (the ``engine="ode"`` binding, SimSpark's physics) links
Debian's ODE (``apt-get install libode-dev``). It is optional too: without ODE
the install succeeds and ``engine="ode"`` raises an ImportError naming that line.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "nao_walk_env._cycle",
            ["nao_walk_env/_cycle.c"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        ),
        Extension(
            "nao_walk_env._ode",
            ["nao_walk_env/_ode.c"],
            define_macros=[("dDOUBLE", None)],
            libraries=["ode"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        ),
    ]
)
