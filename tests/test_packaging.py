"""Packaging: the sdist holds what it needs and builds a working wheel on its own.

The end-to-end check builds the sdist, unpacks it far from the checkout, builds the wheel
from it alone (compiling the extension: ~10 s on 2 cores), installs the wheel into a fresh
venv (its dependencies are taken from this interpreter's site-packages, so nothing is
downloaded) and runs a smoke test there.
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Paths (prefixes) the sdist must contain, below its top folder.
REQUIRED = ("LICENSE", "README.md", "pyproject.toml", "setup.py", "MANIFEST.in", "requirements.lock",
            "requirements-docs.lock", "Makefile", "src/vibrissa/__init__.py", "src/vibrissa/__main__.py",
            "src/vibrissa/py.typed", "csrc/radau5.c", "csrc/hybrid.c", "generated/vib_model.h",
            "generated/vib_model.c", "model/metrics.py", "model/automaton.py", "codegen/emit.py",
            "tests/handwritten.py", "tests/reference.py", "tests/metrics_reference.py",
            "tests/test_provenance.py", "docs/conf.py", "docs/index.md", "docs/hybrid.md",
            "docs/metrics.md", "docs/extending.md", "docs/changelog.md", "docs/tutorial_src/plot_tutorial.py")


def _git_tree() -> bool:
    return (ROOT / ".git").exists()


def build_sdist(dest: Path) -> Path:
    """The sdist of this checkout (setuptools' PEP 517 hook, no isolation: no download)."""
    code = ("import sys; from setuptools import build_meta as b; "
            "print(b.build_sdist(sys.argv[1]))")
    out = subprocess.run([sys.executable, "-c", code, str(dest)], cwd=ROOT, capture_output=True,
                         text=True, check=True)
    return dest / out.stdout.strip().splitlines()[-1]


@pytest.fixture(scope="module")
def sdist(tmp_path_factory):
    if not (ROOT / "setup.py").exists():
        pytest.skip("not a source checkout")
    return build_sdist(tmp_path_factory.mktemp("sdist"))


def test_sdist_contains_sources_generated_code_docs_and_test_helpers(sdist):
    with tarfile.open(sdist) as tar:
        names = tar.getnames()
    top = names[0].split("/")[0]
    inside = {n[len(top) + 1:] for n in names}
    for path in REQUIRED:
        assert path in inside, f"the sdist lacks {path}"
    assert not any(n.startswith(("docs/_build", ".venv", "build/")) or n.endswith((".so", ".pyc"))
                   for n in inside)


def test_metadata_states_versions_license_and_typing():
    from importlib.metadata import metadata

    import vibrissa

    md = metadata("vibrissa")
    assert md["Version"] == vibrissa.__version__
    classifiers = md.get_all("Classifier")
    for minor in ("3.11", "3.12", "3.13"):
        assert f"Programming Language :: Python :: {minor}" in classifiers
    assert "Typing :: Typed" in classifiers
    assert md["License-Expression"] == "MIT"
    assert (Path(vibrissa.__file__).parent / "py.typed").is_file()
    assert "MIT License" in (ROOT / "LICENSE").read_text() and "vibrissa developers" in (ROOT / "LICENSE").read_text()


@pytest.mark.slow  # ~1 min: builds the extension and a venv; the sdist's contents are checked above
def test_wheel_built_from_the_sdist_alone_works_in_a_fresh_venv(sdist, tmp_path):
    # unpack the sdist far from the checkout, build the wheel from it alone
    with tarfile.open(sdist) as tar:
        tar.extractall(tmp_path / "src", filter="data")
    (src,) = (tmp_path / "src").iterdir()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--no-index", "-q", "-w", str(tmp_path / "wheels"), str(src)],
                   check=True, cwd=tmp_path)
    (wheel,) = (tmp_path / "wheels").glob("vibrissa-*.whl")
    # a fresh venv; its dependencies come from this interpreter's site-packages (no download)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                   check=True)
    # after the install, so that pip does not take this interpreter's vibrissa for it
    (Path(site) / "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    smoke = (
        "import sys, vibrissa, numpy as np\n"
        "assert vibrissa.__file__.startswith(sys.prefix), vibrissa.__file__\n"
        "tr = vibrissa.simulate(vibrissa.Scenario.paper('foveal', adaptor='dual', t_end=0.2), metrics=True)\n"
        "assert tr.ok and np.all(np.isfinite(tr.k)) and tr.metrics['accepted'] > 0\n"
        "ds = vibrissa.sweep(vibrissa.Scenario.paper('passive', t_end=0.5), gamma=[10.0, 50.0])\n"
        "assert (ds.status.values == 0).all() and ds.attrs['vibrissa_version'] == vibrissa.__version__\n"
        "print(vibrissa.__version__)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    out = subprocess.run([str(py), "-c", smoke], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    version = out.stdout.strip()
    cli = subprocess.run([str(venv / "bin" / "vibrissa"), "--version"], capture_output=True, text=True,
                         check=True, env=env, cwd=tmp_path)
    assert cli.stdout.strip() == f"vibrissa {version}"
    analyze = subprocess.run([str(py), "-m", "vibrissa", "analyze", "--json"], capture_output=True,
                             text=True, check=True, env=env, cwd=tmp_path)
    assert '"relative_degree": 2' in analyze.stdout
