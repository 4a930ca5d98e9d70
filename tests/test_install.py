"""A plain (non-editable) install carries its URDF and compiled module and works alone."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_plain_install_finds_its_urdf(tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(ROOT)],
        check=True,
    )  # fmt: skip
    code = (
        "import gymnasium as gym, nao_walk_env, nao_walk_env.sim.base as b;"
        f"assert str(b.model_path('nao.urdf')).startswith({str(target)!r});"
        f"assert str(b.model_path('nao.xml')).startswith({str(target)!r});"
        "e = gym.make('NaoWalk-v1', trial_seconds=0.1); e.reset(seed=0);"
        "print(e.step(nao_walk_env.DEFAULT_ACTION)[4]['sim_time_s'])"
    )
    if not os.environ.get("NAO_WALK_PURE_PYTHON"):
        # the compiled per-cycle module is built and installed with the package
        code += (
            ";import nao_walk_env.cycle_kernel as k;"
            f"assert k.KERNEL is not None and k.KERNEL.__file__.startswith({str(target)!r})"
        )
    env = {**os.environ, "PYTHONPATH": str(target)}
    # run from an empty folder, so the source tree cannot be imported
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "0.1"
