"""The package's OpenMP wait default: a bounded spin, unless the user chose a policy."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.serial

PROBE = "import os, fenics_sph; print(os.environ.get('GOMP_SPINCOUNT', '-'))"


def _spin_after_import(**env: str) -> str:
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=base | env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_a_bounded_spin_by_default():
    assert _spin_after_import() == "100000"


@pytest.mark.parametrize(("env", "spin"), [({"OMP_WAIT_POLICY": "passive"}, "-"),
                                           ({"OMP_WAIT_POLICY": "active"}, "-"),
                                           ({"GOMP_SPINCOUNT": "7"}, "7")])  # fmt: skip
def test_the_users_choice_wins(env, spin):
    assert _spin_after_import(**env) == spin
