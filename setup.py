"""Builds the compiled extensions: ``vibrissa._core`` (the rod) and one
``vibrissa._core_<plant>`` per further shipped plant.

Each compiles the committed C of one plant in ``generated/`` (the rod at its top, the
others in a folder each; written by ``make generate``, never by hand) together with the
hand-written integrator in ``csrc/``. Only a C compiler and the Python headers are
needed; CasADi and code generation are not. ``vibrissa.compile`` builds user-described
plants the same way at run time (``vibrissa.runtime_build``, which holds the flags).
"""
import importlib.util
from pathlib import Path

from setuptools import Extension, setup

HERE = Path(__file__).parent
_spec = importlib.util.spec_from_file_location("_build_flags", HERE / "src" / "vibrissa" / "runtime_build.py")
_flags = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_flags)

csrc = sorted(str(p.relative_to(HERE)) for p in (HERE / "csrc").glob("*.c"))
headers = sorted(str(p.relative_to(HERE)) for p in (HERE / "csrc").glob("*.h"))
extensions = []
for folder in [HERE / "generated"] + sorted(p for p in (HERE / "generated").glob("*") if p.is_dir()):
    gen = sorted(str(p.relative_to(HERE)) for p in folder.glob("*.c"))
    if not gen:
        continue
    module = "_core" if folder.name == "generated" else f"_core_{folder.name}"
    extensions.append(Extension(
        f"vibrissa.{module}",
        sources=csrc + gen,
        include_dirs=["csrc", str(folder.relative_to(HERE))],
        # headers, so that changing one rebuilds the objects that include it
        depends=headers + sorted(str(p.relative_to(HERE)) for p in folder.glob("*.h")),
        define_macros=[("VIB_MODULE", module)],
        extra_compile_args=list(_flags.COMPILE_ARGS),
        extra_link_args=list(_flags.LINK_ARGS),
    ))

setup(ext_modules=extensions)
