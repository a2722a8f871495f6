"""Compiled extensions per plant: the shipped ones, and user plants built at run time.

Every plant's closed loop runs in its own extension module, compiled from the plant's
generated C (:mod:`vibrissa.codegen.emit`) and the integrator in ``csrc/``:

* the shipped plants (:data:`vibrissa.codegen.emit.SHIPPED_PLANTS`) are built at
  install time by ``setup.py`` with the flags below: ``vibrissa._core`` (the rod),
  ``vibrissa._core_elastic_2``, ...;
* any other plant is generated and compiled on first use (:func:`compile_plant`, also
  ``vibrissa.compile``) into a cache folder keyed by the SHA-256 of everything the
  build reads (the generated C, the integrator's sources, the flags, the Python ABI), so
  a plant is compiled once per machine and a changed plant never loads stale code.
  Only a C compiler is needed (``$CC``, else Python's configured ``CC``, else ``cc``,
  ``gcc`` or ``clang``); without one, or with a ``$CC`` that is not found, the error says
  so. The cache is ``$VIBRISSA_CACHE``, else ``$XDG_CACHE_HOME/vibrissa``, else
  ``~/.cache/vibrissa``.

This module is also read by ``setup.py`` (for the flags only), so its top level needs
nothing but the standard library.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.machinery
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vibrissa.model.parameters import Layout
    from vibrissa.model.plants import Plant

#: C compiler flags of every closed-loop extension. No fast-math: results must be
#: bit-reproducible whatever the thread count.
COMPILE_ARGS: tuple[str, ...] = ("-O3", "-std=c11", "-fno-fast-math", "-fno-math-errno", "-Wall",
                                 "-Wno-unused-variable", "-Wno-unused-but-set-variable",
                                 "-Wno-unused-function")
LINK_ARGS: tuple[str, ...] = ("-lpthread", "-lm")

#: Seconds a run-time compilation may take before it is stopped with an error.
COMPILE_TIMEOUT = 900.0
#: Age (s) from which a private build folder is a killed build's, removed by the next build.
STALE_BUILD = 2 * COMPILE_TIMEOUT

_LOADED: dict[str, ModuleType] = {}
_LOCK = threading.Lock()


class CompilerError(RuntimeError):
    """A plant's C could not be compiled (no compiler, or the compiler failed)."""


def _module_name(plant_name: str) -> str | None:
    """The shipped extension of a plant (None if it is not shipped)."""
    from vibrissa.codegen.emit import SHIPPED_PLANTS, plant_folder

    if plant_name not in SHIPPED_PLANTS:
        return None
    folder = plant_folder(plant_name)
    return "_core" if not folder else f"_core_{folder}"


def csrc_dir() -> Path:
    """The integrator's C sources: installed with the package (``vibrissa/_csrc``) or,
    in a source tree, ``csrc/`` beside ``src/``."""
    here = Path(__file__).resolve().parent
    for cand in (here / "_csrc", here.parent.parent / "csrc"):
        if (cand / "hybrid.c").is_file():
            return cand
    raise CompilerError(f"the integrator's C sources are not installed (looked in {here / '_csrc'})")


def state_limit() -> int:
    """The integrator's largest state dimension (R5_NMAX of radau5.h)."""
    m = re.search(r"#define\s+R5_NMAX\s+(\d+)", (csrc_dir() / "radau5.h").read_text())
    if not m:
        raise CompilerError("radau5.h does not define R5_NMAX")
    return int(m.group(1))


_ENGINE: list[str] = []


def engine_fingerprint() -> str:
    """SHA-256 (16 hex digits) of what turns a point's inputs into its results besides the
    options: the integrator's C sources and the generator's inputs (model/, codegen/, the
    CasADi version), as installed. A stored sweep resumes only under the same fingerprint,
    so that its parts and the new ones come from the same computation (the package version
    alone does not change with every change of the integrator)."""
    if not _ENGINE:
        from vibrissa.codegen import emit

        h = hashlib.sha256()
        for path in sorted(csrc_dir().glob("*.[ch]")):
            h.update(f"csrc/{path.name}\n".encode())
            h.update(path.read_bytes())
        h.update(emit.input_hash().encode())
        _ENGINE.append(h.hexdigest()[:16])
    return _ENGINE[0]


def check_state_size(name: str, lay: "Layout") -> None:
    """Refuse (ValueError) plant ``name`` if its closed-loop state (layout ``lay``)
    exceeds :func:`state_limit`."""
    limit = state_limit()
    if lay.nx > limit:
        raise ValueError(f"plant {name!r}: its closed-loop state has {lay.nx} components "
                         f"(2 x {lay.n} coordinates + the gain), more than the integrator's limit {limit}")


def cache_dir() -> Path:
    """Where run-time built plants are kept: ``$VIBRISSA_CACHE/plants``, else
    ``$XDG_CACHE_HOME/vibrissa/plants`` (an absolute ``$XDG_CACHE_HOME`` only, as the XDG
    base directory specification says), else ``~/.cache/vibrissa/plants``."""
    root = os.environ.get("VIBRISSA_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        base = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "vibrissa")
    return Path(root) / "plants"


def _remove_stale_builds(folder: Path) -> None:
    """Remove the private build folders (``.build-*``) in ``folder`` that no build can
    still be using: older than STALE_BUILD, twice the longest a compilation may take
    (those of a build killed before its clean-up ran)."""
    now = time.time()
    with contextlib.suppress(OSError):
        for entry in folder.glob(".build-*"):
            with contextlib.suppress(OSError):
                if entry.is_dir() and now - entry.stat().st_mtime > STALE_BUILD:
                    shutil.rmtree(entry, ignore_errors=True)


def _compiler() -> list[str]:
    """The C compiler's command: ``$CC`` (refused, naming it, if its program is not
    found), else Python's configured ``CC`` where its program exists, else the first of
    ``cc``, ``gcc``, ``clang`` found."""
    own = os.environ.get("CC", "").split()
    if own:
        if shutil.which(own[0]) is None:
            raise CompilerError(f"$CC is {os.environ['CC']!r}, whose program {own[0]!r} is not found; set "
                                "$CC to a working C compiler, or unset it to use cc, gcc or clang")
        return own
    cmd = (sysconfig.get_config_var("CC") or "").split()
    if not cmd or shutil.which(cmd[0]) is None:
        for name in ("cc", "gcc", "clang"):
            if shutil.which(name):
                return [name]
        raise CompilerError("no C compiler found (set $CC, or install gcc): a plant other than the "
                            "shipped ones is compiled at run time and needs one")
    return cmd


_IDENTITY: dict[tuple[str, ...], str] = {}


def _compiler_identity() -> str:
    """The compiler's command and the first line of its ``--version`` (part of the cache
    key: an extension built by another compiler is not reused); '' without a compiler
    (the build then reports that)."""
    try:
        cc = _compiler()
    except CompilerError:
        return ""
    key = tuple(cc)
    if key not in _IDENTITY:
        try:
            res = subprocess.run(cc + ["--version"], capture_output=True, text=True, timeout=30)
            first = (res.stdout or res.stderr).strip().splitlines()[:1]
        except (OSError, subprocess.TimeoutExpired):
            first = []
        _IDENTITY[key] = " ".join(cc) + " | " + (first[0] if first else "?")
    return _IDENTITY[key]


def core_for(plant: "str | Plant") -> ModuleType:
    """The extension module that integrates the closed loop of ``plant`` (a name of
    :func:`vibrissa.model.plants.plant` or a Plant): imported for a shipped plant,
    compiled (once, cached) for any other."""
    from vibrissa.model.plants import plant as resolve

    p = resolve(plant)
    shipped = _module_name(p.name)
    if shipped is not None and p != resolve(p.name):
        shipped = None          # a modified copy under a shipped name: built like a user plant
    with _LOCK:
        mod = _LOADED.get(p.name)
        if mod is not None and getattr(mod, "_vib_plant", p) == p:
            return mod
        mod = importlib.import_module(f"vibrissa.{shipped}") if shipped else _build(p)
        if shipped:
            mod._vib_plant = p
        _LOADED[p.name] = mod
        return mod


def compile_plant(plant: "Plant") -> ModuleType:
    """Generate, compile and load the closed loop of ``plant`` and register it by name
    (:func:`vibrissa.model.plants.register`), so that ``Scenario(plant=plant.name)``
    runs it. Shipped plants load their installed extension. Returns the module."""
    from vibrissa.model.plants import Plant, register
    from vibrissa.model.plants import plant as resolve

    from vibrissa.model.plants import unregister
    from vibrissa.scenario import check_parameter_names

    if not isinstance(plant, Plant):
        raise ValueError(f"compile needs a vibrissa.plants.Plant, got {type(plant).__name__}")
    check_parameter_names(plant)
    try:
        known = resolve(plant.name) == plant      # e.g. elastic(4): known by its name
    except ValueError:
        known = False
    if not known:
        register(plant)
    try:
        return core_for(plant)
    except BaseException:
        if not known:  # a plant that does not build is not left registered under its name
            unregister(plant)
        raise


def _build(plant: "Plant") -> ModuleType:
    """Generate, compile (unless cached) and import the extension of a user plant."""
    from vibrissa.codegen import emit
    from vibrissa.model import parameters as P

    lay = P.layout(plant)
    check_state_size(plant.name, lay)
    texts = emit.plant_texts(lay, emit.input_hash())
    src = csrc_dir()
    csrc = {p.name: p.read_text() for p in sorted(src.glob("*.[ch]"))}
    h = hashlib.sha256()
    for label, items in (("generated", texts), ("csrc", csrc)):
        for fname in sorted(items):
            h.update(f"{label}/{fname}\n".encode())
            h.update(items[fname].encode())
    h.update(" ".join(COMPILE_ARGS + LINK_ARGS).encode())
    h.update(sys.version.encode())
    h.update(_compiler_identity().encode())
    key = h.hexdigest()
    module = f"_plant_{key[:20]}"
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    folder = cache_dir() / key[:20]
    target = folder / f"{module}{suffix}"
    for attempt in (1, 2):
        if not target.is_file():
            cc = _compiler()  # before anything is written
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise CompilerError(f"cannot build plant {plant.name!r} in the cache folder {folder} "
                                    f"({exc}); set $VIBRISSA_CACHE to a writable folder") from None
            _compile(cc, texts, src, folder, module, target)
        try:
            if not _whole_elf(target):  # the loader maps it: a cut file would crash the process
                raise ImportError(f"{target} is cut short")
            spec = importlib.util.spec_from_file_location(f"vibrissa.{module}", target)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
        except ImportError as exc:
            if attempt == 2:
                raise CompilerError(f"the extension built for plant {plant.name!r} does not load "
                                    f"({exc})") from None
            # a damaged cache entry (e.g. copied in part): build it again, once
            with contextlib.suppress(OSError):
                target.unlink()
            continue
        mod._vib_plant = plant
        return mod
    raise AssertionError("unreachable")  # pragma: no cover


def _whole_elf(path: Path) -> bool:
    """False if ``path`` is an ELF file cut short: its program headers, the segments they
    map or its section headers reach past the end of the file (a partial copy; loading
    one ends the process with SIGBUS rather than an ImportError). Other files (not ELF:
    the loader judges them) and whole ELF files: True."""
    import struct

    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError:
        return True  # the import reports it
    if data[:4] != b"\x7fELF" or len(data) < 6 or data[4] not in (1, 2) or data[5] not in (1, 2):
        return True
    end = "<" if data[5] == 1 else ">"
    wide = data[4] == 2
    head = end + ("HHIQQQIHHHHHH" if wide else "HHIIIIIHHHHHH")
    if len(data) < 16 + struct.calcsize(head):
        return False
    (_, _, _, _, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum, _) = struct.unpack_from(head, data, 16)
    size = len(data)
    if phoff + phnum * phentsize > size or shoff + shnum * shentsize > size:
        return False
    word = end + ("Q" if wide else "I")
    offset_at, filesz_at = (8, 32) if wide else (4, 16)  # p_offset, p_filesz in a program header
    for i in range(phnum):
        base = phoff + i * phentsize
        (offset,) = struct.unpack_from(word, data, base + offset_at)
        (filesz,) = struct.unpack_from(word, data, base + filesz_at)
        if offset + filesz > size:
            return False
    return True


def _compile(cc: list[str], texts: dict[str, str], src: Path, folder: Path, module: str,
             target: Path) -> None:
    """Build ``target`` from the generated C ``texts`` and ``src`` with the compiler ``cc``.

    Every build works in a private temporary folder inside ``folder`` (its own copy of the
    generated C and its own output), which is removed afterwards; the output is renamed
    to ``target`` only when complete, readable by all (umask permitting). So builds of one
    plant in several processes at once cannot read each other's half-written files, and
    ``target`` is either absent or whole. The generated C of the last build is kept in
    ``folder / "generated"`` for reading."""
    _remove_stale_builds(folder)
    try:
        work = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
    except OSError as exc:
        raise CompilerError(f"cannot build {module} in {str(folder)!r} ({exc.strerror or exc}); set "
                            "$VIBRISSA_CACHE to a writable folder") from None
    try:
        gen = work / "generated"
        gen.mkdir()
        for fname, text in texts.items():
            (gen / fname).write_text(text)
        include = sysconfig.get_paths()["include"]
        sources = [str(p) for p in sorted(src.glob("*.c"))] + [str(gen / f) for f in sorted(texts) if f.endswith(".c")]
        out = work / f"{module}.so"
        cmd = (cc + ["-shared", "-fPIC", *COMPILE_ARGS, f"-DVIB_MODULE={module}", f"-I{include}",
                     f"-I{src}", f"-I{gen}", *sources, "-o", str(out), *LINK_ARGS])
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise CompilerError(f"compiling {module} took more than {COMPILE_TIMEOUT:.0f} s") from None
        except OSError as exc:
            raise CompilerError(f"cannot run the C compiler {cmd[0]!r} ({exc}); set $CC to a working "
                                "compiler") from None
        if res.returncode != 0 or not out.is_file():
            raise CompilerError(f"compiling the plant failed ({cmd[0]} exit {res.returncode}):\n"
                                + res.stderr[-4000:])
        from vibrissa._files import umask  # (not at the top: setup.py loads this file alone)

        os.chmod(out, 0o755 & ~umask())  # mkstemp-like 0700 would lock out other users
        try:
            os.replace(out, target)
        except OSError as exc:
            raise CompilerError(f"cannot build in the cache folder {folder} ({exc}); set "
                                "$VIBRISSA_CACHE to a writable folder") from None
        with contextlib.suppress(OSError):  # for reading only; another build may have kept it
            os.rename(gen, folder / "generated")
    finally:
        shutil.rmtree(work, ignore_errors=True)
