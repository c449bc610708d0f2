"""The compiled Kalman kernels (tcpest.estimate.jit): the same results as the plain-Python run of
the same functions (NUMBA_DISABLE_JIT=1), a working package where no cache can be written, a
cache that notices edits of the modules a kernel calls, and filterpy in one module only."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from test_ekf import BOOM, noisy_log, with_nans
from tcpest.estimate.pipelines import get_pipeline
from tcpest.log import Gap

REPO = Path(__file__).resolve().parents[2]
TESTS = REPO / "tests"
PIPES = ("ekf_attitude", "ekf", "ekf_rts")

RUN_PIPELINES = """
import sys
import numpy as np
sys.path[:0] = [{tests!r}, {tests_estimate!r}]
from test_ekf_jit import small_log
from test_ekf import BOOM
from tcpest.estimate import jit
from tcpest.estimate.pipelines import get_pipeline
import tcpest
log = small_log()
out = {{"caching": np.array(jit.CACHING), "package": np.array(tcpest.__file__)}}
for name in {pipes!r}:
    res = get_pipeline(name)(log, BOOM)
    out[name + ".theta"], out[name + ".y_tcp"] = res.theta, res.y_tcp
    for key, val in res.channels.items():
        out[name + "." + key] = val
np.savez({out!r}, **out)
"""


def small_log():
    log = with_nans(noisy_log(4.0, seed=8))
    log.meta.gaps.append(Gap(index=180, t_before=1.79, t_after=1.8))
    return log


def _run(tmp_path, env_extra, pipes=PIPES, pythonpath=None):
    out = tmp_path / "out.npz"
    script = RUN_PIPELINES.format(tests=str(TESTS), tests_estimate=str(TESTS / "estimate"),
                                  pipes=tuple(pipes), out=str(out))
    env = {**os.environ, **env_extra}
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=900, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return dict(np.load(out))


def _assert_equal_to_this_process(got, pipes):
    log = small_log()
    for name in pipes:
        res = get_pipeline(name)(log, BOOM)
        np.testing.assert_allclose(got[name + ".theta"], res.theta, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[name + ".y_tcp"], res.y_tcp, rtol=0, atol=1e-12)
        for key, val in res.channels.items():
            np.testing.assert_allclose(got[name + "." + key], val, rtol=1e-12, atol=1e-14,
                                       err_msg=f"{name}.{key}")


def test_plain_python_run_equals_the_compiled_one(tmp_path):
    got = _run(tmp_path, {"NUMBA_DISABLE_JIT": "1"})
    _assert_equal_to_this_process(got, PIPES)


def test_the_package_works_where_no_cache_can_be_written(tmp_path):
    """A copy of the package whose __pycache__ cannot be created, and no usable NUMBA_CACHE_DIR
    or home cache folder (paths below a regular file: unwritable even for root): the kernels are
    compiled in memory and give the same results."""
    pkg = tmp_path / "site"
    import shutil
    shutil.copytree(REPO / "tcpest", pkg / "tcpest", ignore=shutil.ignore_patterns("__pycache__"))
    for d in [pkg / "tcpest", *(p for p in (pkg / "tcpest").rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("not a folder")
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    env = {"NUMBA_CACHE_DIR": str(blocker / "numba"), "HOME": str(blocker / "home"),
           "XDG_CACHE_HOME": str(blocker / "cache"), "PYTHONDONTWRITEBYTECODE": "1"}
    got = _run(tmp_path, env, pipes=("ekf_attitude",), pythonpath=str(pkg))
    assert str(got["package"]).startswith(str(pkg))
    assert not bool(got["caching"])
    _assert_equal_to_this_process(got, ("ekf_attitude",))
    assert not list(pkg.rglob("*.nbi")) and not list(pkg.rglob("*.nbc"))


def test_a_cached_kernel_is_recompiled_when_a_module_it_calls_changes(tmp_path):
    """numba alone checks a cached function against its own file only; here an edit of the
    called module must reach the caller's cached code."""
    (tmp_path / "callee_mod.py").write_text(textwrap.dedent("""
        from tcpest.estimate.jit import jit

        @jit(inline=True)
        def value():
            return 1.0
    """))
    (tmp_path / "caller_mod.py").write_text(textwrap.dedent("""
        from tcpest.estimate.jit import jit
        from callee_mod import value

        @jit
        def twice():
            return 2.0 * value()
    """))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    script = "from caller_mod import twice; from tcpest.estimate import jit; print(twice(), jit.CACHING)"

    def run():
        proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                              timeout=300, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.split()

    assert run() == ["2.0", "True"]
    assert list((tmp_path / "cache").rglob("caller_mod.twice*.nbi"))  # cached on disk
    assert run() == ["2.0", "True"]
    (tmp_path / "callee_mod.py").write_text((tmp_path / "callee_mod.py").read_text()
                                            .replace("return 1.0", "return 5.0"))
    assert run() == ["10.0", "True"]


def _imported_packages(path):
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            yield node.module.split(".")[0]


def test_filterpy_is_imported_by_one_library_module():
    users = sorted(str(p.relative_to(REPO)) for p in (REPO / "tcpest").rglob("*.py")
                   if "filterpy" in set(_imported_packages(p)))
    assert users == ["tcpest/estimate/ekf_reference.py"]


@pytest.mark.parametrize("name", PIPES)
def test_fast_equals_filterpy_on_the_sample_logs(name):
    """Both sample logs (first 40 s; 4000 samples), all channels, default parameters."""
    from tcpest.io import read_log

    for path in sorted((REPO / "sample_logs").glob("*.csv")):
        log = read_log(path).slice(slice(0, 4000))
        fn = get_pipeline(name)
        a = fn(log, BOOM, {"implementation": "fast"})
        b = fn(log, BOOM, {"implementation": "filterpy"})
        np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-11, err_msg=path.name)
        np.testing.assert_allclose(a.y_tcp, b.y_tcp, rtol=0, atol=1e-11, err_msg=path.name)
        for key in a.channels:
            np.testing.assert_allclose(a.channels[key], b.channels[key], rtol=1e-9, atol=1e-12,
                                       err_msg=f"{path.name} {key}")
