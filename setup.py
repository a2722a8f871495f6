"""Builds the compiled extension ``vibrissa._core``.

It compiles the committed C in ``generated/`` (written by ``make generate``, never
by hand) together with the hand-written integrator in ``csrc/``.  Only a C compiler
and the Python headers are needed; CasADi and code generation are not.
"""
from pathlib import Path

from setuptools import Extension, setup

HERE = Path(__file__).parent
sources = sorted(str(p.relative_to(HERE)) for p in (HERE / "csrc").glob("*.c"))
sources += sorted(str(p.relative_to(HERE)) for p in (HERE / "generated").glob("*.c"))

core = Extension(
    "vibrissa._core",
    sources=sources,
    include_dirs=["csrc", "generated"],
    # headers, so that changing one rebuilds the objects that include it
    depends=sorted(str(p.relative_to(HERE)) for d in ("csrc", "generated") for p in (HERE / d).glob("*.h")),
    # No fast-math: results must be bit-reproducible whatever the thread count.
    extra_compile_args=["-O3", "-std=c11", "-fno-fast-math", "-fno-math-errno", "-Wall", "-Wno-unused-variable",
                        "-Wno-unused-but-set-variable", "-Wno-unused-function"],
    extra_link_args=["-lpthread", "-lm"],
)

setup(ext_modules=[core] if sources else [])
