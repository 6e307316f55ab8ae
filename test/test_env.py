"""Environment defaults: what every process of the venv starts with."""

from __future__ import annotations

import os
import subprocess
import sys

from launch_scripts.ros.env import blas_coretype


def test_venv_start_pins_the_same_blas_kernels_as_apply_defaults():
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_CORETYPE'}
    out = subprocess.run([sys.executable, '-c', 'import os; print(os.environ.get('
                          "'OPENBLAS_CORETYPE', 'unset'))"], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == (blas_coretype() or 'unset')
