"""The install layout: one import namespace, every package folder listed in pyproject."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import mtjo_bench

ROOT = Path(__file__).resolve().parents[1]


def _listed_packages() -> set[str]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return set(cfg["tool"]["setuptools"]["packages"])


def test_every_package_folder_is_listed_in_pyproject():
    found = {"mtjo_bench"}
    for top in ("framework", "plugins", "scenarios"):
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT).parts
            found.add(".".join(("mtjo_bench", *rel)))
    listed = _listed_packages()
    assert found - listed == set(), f"package folders missing from pyproject.toml: {sorted(found - listed)}"
    assert listed - found == set(), f"pyproject.toml lists packages with no folder: {sorted(listed - found)}"


def test_public_api_is_reexported_from_the_top_package():
    from mtjo_bench import framework
    for name in framework.__all__:
        assert getattr(mtjo_bench, name) is getattr(framework, name), name


def test_the_installed_namespace_is_mtjo_bench():
    assert mtjo_bench.framework.__name__ == "mtjo_bench.framework"
    from mtjo_bench.plugins import optimizers
    assert optimizers.__name__ == "mtjo_bench.plugins.optimizers"


def test_importing_the_top_package_loads_no_framework_until_a_name_is_used():
    """The console script imports ``mtjo_bench`` first; kept light, a Ctrl-C that early is one
    line (``mtjo_bench._console``), and the API names still resolve on first use."""
    import subprocess
    import sys

    code = ("import sys, mtjo_bench\n"
            "assert not [m for m in sys.modules if m.startswith('mtjo_bench.')], sorted(sys.modules)\n"
            "from mtjo_bench import *\n"
            "assert Optimizer is sys.modules['mtjo_bench.framework'].Optimizer\n"
            "assert set(mtjo_bench.__all__) <= set(dir(mtjo_bench))\n"
            "print(mtjo_bench.__version__)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and res.stdout.strip() == mtjo_bench.__version__, res.stderr
    res = subprocess.run([sys.executable, "-c", "import mtjo_bench; print(mtjo_bench.framework.loop.__name__)"],
                         capture_output=True, text=True, timeout=600)
    assert res.stdout.strip() == "mtjo_bench.framework.loop", res.stderr  # the subpackages on first use too
    with pytest.raises(AttributeError, match="no attribute 'Optimiser'"):
        mtjo_bench.Optimiser  # noqa: B018 - a misspelt name is an AttributeError, as without lazy loading


def test_a_ctrl_c_while_the_console_script_imports_is_one_line_and_exit_130():
    import subprocess
    import sys

    code = ("import sys\n"
            "class Interrupt:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'mtjo_bench.framework.cli':\n"
            "            raise KeyboardInterrupt\n"
            "sys.meta_path.insert(0, Interrupt())\n"
            "from mtjo_bench._console import main\n"
            "sys.exit(main())\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert (res.returncode, res.stderr) == (130, "mtjo-bench: interrupted while starting; nothing was done\n")


def test_the_console_script_is_the_guarded_entry_point():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert cfg["project"]["scripts"] == {"mtjo-bench": "mtjo_bench._console:main"}


# ------------------------------------------------------------------ the built wheel
# building the wheel and a venv for it costs about 10 s of CPU: these run with the long
# tests (`pytest -m slow`, in .ci/run, which also installs the wheel with its dependencies)
WHEEL_SOURCES = ("pyproject.toml", "README.md", "LICENSE", "MANIFEST.in", "framework", "plugins", "scenarios",
                 "mtjo_bench")


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """The project built as a wheel (from a copy: the build writes build/ and egg-info) and
    installed, without its dependencies, into a venv that takes those from the environment
    running these tests but does not see that environment's (editable) mtjo-bench."""
    import shutil
    import subprocess
    import sys

    from _venv import TempVenv

    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in WHEEL_SOURCES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(p, src / name)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                           "--wheel-dir", str(tmp / "dist"), str(src)], capture_output=True, text=True,
                          timeout=1800)
    assert proc.returncode == 0, proc.stderr
    wheel = next((tmp / "dist").glob("mtjo_bench-*.whl"))
    env = TempVenv(tmp / "venv", inherit="packages")
    env.pip_install("--no-deps", wheel)
    work = tmp / "work"  # outside the checkout: nothing resolves through the repository
    work.mkdir()
    return wheel, env, work


@pytest.mark.slow
@pytest.mark.xdist_group("wheel_env")
def test_wheel_carries_the_builtin_scenarios(wheel_env):
    import zipfile

    wheel, _, _ = wheel_env
    names = set(zipfile.ZipFile(wheel).namelist())
    for toml in (ROOT / "scenarios").rglob("*.toml"):
        rel = toml.relative_to(ROOT / "scenarios").as_posix()
        assert f"mtjo_bench/scenarios/{rel}" in names, rel
    published = [p.name for p in (ROOT / "plugins" / "reporters" / "published").glob("*.toml")]
    assert published and all(f"mtjo_bench/plugins/reporters/published/{n}" in names for n in published)
    # the licence ships with it (MIT asks for its notice in every copy)
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "License-Expression: MIT" in meta and "License-File: LICENSE" in meta
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


@pytest.mark.slow
@pytest.mark.xdist_group("wheel_env")
def test_the_installed_wheel_stores_the_same_build_version_as_the_checkout(wheel_env):
    # the code fingerprint is of the files, wherever they are installed
    from mtjo_bench.framework.runs import package_version

    import subprocess

    _, env, work = wheel_env
    res = subprocess.run([str(env.python), "-c", "import mtjo_bench.framework.runs as r; print(r.__file__); "
                          "print(r.package_version())"], capture_output=True, text=True, cwd=work, env=env.environ(),
                         timeout=300)
    assert res.returncode == 0, res.stderr
    where, version = res.stdout.split()
    assert not where.startswith(str(ROOT)) and version == package_version(), (where, version)


@pytest.mark.slow
def test_the_sdist_holds_the_docs_example_and_licence_and_no_half_test_suite(tmp_path):
    # it held tests/test_*.py without their conftest and helpers (38 collection errors), and no docs
    import shutil
    import subprocess
    import sys
    import tarfile

    src = tmp_path / "src"
    src.mkdir()
    for name in (*WHEEL_SOURCES, "docs", "examples", "tests"):
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("*.egg-info", "build"))
        else:
            shutil.copy2(p, src / name)
    # stray bytecode and a plugin example's build leftovers, as a working checkout has them
    for junk in (src / "framework" / "__pycache__" / "cli.cpython-311.pyc",
                 src / "examples" / "plugin-example" / "build" / "lib" / "x.py"):
        junk.parent.mkdir(parents=True, exist_ok=True)
        junk.write_bytes(b"junk")
    proc = subprocess.run([sys.executable, "-c", "import sys; from setuptools import build_meta; "
                           "print(build_meta.build_sdist(sys.argv[1]))", str(tmp_path / "dist")],
                          cwd=src, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    sdist = next((tmp_path / "dist").glob("mtjo_bench-*.tar.gz"))
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    assert {"LICENSE", "README.md", "pyproject.toml", "framework/cli.py", "scenarios/demo.toml"} <= names
    assert {f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")} <= names
    assert {f"examples/{p}" for p in ("plugin-example/pyproject.toml", "plugin-example/mtjo_example_plugin.py")} <= names
    assert not any(n.startswith("tests/") or "__pycache__" in n or "/build/" in n for n in names), \
        sorted(n for n in names if n.startswith("tests/"))[:5]


@pytest.mark.slow
@pytest.mark.xdist_group("wheel_env")
def test_installed_wheel_resolves_builtins_by_name_outside_the_checkout(wheel_env):
    _, env, work = wheel_env
    import subprocess

    loc = subprocess.run([env.python, "-c", "import mtjo_bench; print(mtjo_bench.__file__)"], cwd=work,
                         capture_output=True, text=True, check=True).stdout
    assert str(env.root) in loc, f"the wheel's package must be imported, not the checkout: {loc}"
    assert env.run("--version", cwd=work).stdout.startswith("mtjo-bench ")
    assert "experiment 'demo'" in env.run("validate", "demo", cwd=work).stdout
    scen = env.run("scenarios", cwd=work).stdout
    assert "scenario1" in scen and "two_uav" in scen and str(env.root) in scen.replace("\n", "")
    assert "8 of 8 checks passed" in env.run("check", "tjo", cwd=work).stdout


@pytest.mark.slow
@pytest.mark.xdist_group("wheel_env")
def test_installed_wheel_runs_the_demo(wheel_env):
    _, env, work = wheel_env
    out = env.run("run", "demo", "--out", work / "demo", "--jobs", "2", cwd=work).stdout
    assert "demo: 9 run(s) done, 0 failed" in out and "demo: 2UAV-S1" in out
    assert (work / "demo" / "report" / "report.md").is_file()
    assert "MTJO" in env.run("show", work / "demo", cwd=work).stdout


@pytest.mark.slow
@pytest.mark.xdist_group("wheel_env")
def test_installed_wheel_runs_the_demo_from_inside_the_checkout(wheel_env, tmp_path):
    # the README's first command: `pip install . && mtjo-bench run demo` in the clone. The
    # pool's fork server has the working folder on its path and found the checkout's
    # mtjo_bench/ before the installed one: every run failed ("No module named
    # 'mtjo_bench.framework'"), and once its subpackages were found beside it, the workers
    # ran the checkout's code while the parent ran the installed one
    import shutil
    import subprocess

    wheel, env, work = wheel_env
    checkout = tmp_path / "checkout"  # a copy of the checkout the wheel was built from
    shutil.copytree(wheel.parent.parent / "src", checkout)
    marker = tmp_path / "imported.txt"
    init = checkout / "mtjo_bench" / "__init__.py"  # says who imports the checkout's package
    future = "from __future__ import annotations\n"
    init.write_text(init.read_text(encoding="utf-8").replace(future, future + (
        "import os as _os, sys as _sys\n"
        "open(_os.environ['MTJO_TEST_MARKER'], 'a').write(' '.join(_sys.argv) + '\\n')\n"), 1), encoding="utf-8")
    envvars = {**env.environ(), "MTJO_TEST_MARKER": str(marker)}
    proc = subprocess.run([env.bin / "mtjo-bench", "run", "demo", "--out", work / "demo_in_checkout", "--jobs", "2",
                           "--no-report"], cwd=checkout, capture_output=True, text=True, timeout=1800, env=envvars)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "demo: 9 run(s) done, 0 failed" in proc.stdout and "No module named" not in proc.stderr
    assert not marker.exists(), f"processes imported the checkout's package: {marker.read_text()}"
