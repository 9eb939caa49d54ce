"""The demos run end to end (coarse settings) and report physically right figures.

Each demo is run as a script with ``--json`` (``runpy`` as ``__main__``, in the test's process:
a subprocess would import DOLFINx and Numba and load the kernels again, 2 s of CPU a demo; the
console script runs in new processes in ``test_cli`` and ``test_restart``, the demos under
``mpiexec`` here), and its summary is checked against the physics it demonstrates. Some demos
also run under ``mpiexec -n 2`` and must give the serial figures.
"""

from __future__ import annotations

import contextlib
import json
import os
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
DEMOS = ROOT / "demos"
pytestmark = pytest.mark.serial


def _run(tmp_path: Path, script: str, *args: str, mpi: int = 0) -> dict:
    """Run ``demos/script`` with ``args`` (``mpi`` ranks under mpiexec, else in this process)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / Path(script).stem
    summary = tmp_path / f"{Path(script).stem}.json"
    argv = [str(DEMOS / script), "--out", str(out), "--json", str(summary), *args]
    if mpi:
        mpiexec = Path(sys.prefix) / "bin" / "mpiexec"
        cmd = [str(mpiexec), "-n", str(mpi), sys.executable, *argv]
        env = dict(os.environ, NUMBA_NUM_THREADS="1")
        res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                             timeout=600)  # fmt: skip
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-4000:]
    else:
        _run_script(argv, tmp_path)
    figures = json.loads(summary.read_text())["figures"]
    return {k: v["value"] for k, v in figures.items()}


def _run_script(argv: list[str], cwd: Path) -> None:
    """``python argv...`` in this process: ``__main__``, its own ``sys.argv`` and folder."""
    old_argv = sys.argv
    sys.argv = argv
    try:
        with contextlib.chdir(cwd):
            runpy.run_path(argv[0], run_name="__main__")
    except SystemExit as stop:
        assert stop.code in (0, None), f"{argv[0]} exited with {stop.code}"
    finally:
        sys.argv = old_argv


def test_sod_demo(tmp_path):
    """Sod at 225 particles: L1(rho) below 1e-2 (6e-3 is reached at 450, see the fluid tests),
    energy conserved within 0.5 %. (Distributed over the MPI pass's ranks, in process: the
    tests of tests/test_sph_fluids.py at 450-1800 particles.)"""
    f = _run(tmp_path, "demo_sod.py", "--n", "225")
    assert f["l1_density"] < 1.0e-2
    assert abs(f["energy_ratio"] - 1.0) < 5e-3


def test_taylor_bar_demo(tmp_path):
    """The copper bar carries the 239.8 J the issue states; it shortens plastically (Taylor's
    rigid-plastic estimate 18.2 mm, FE references about 21.5 mm: a coarse bar lies between 19
    and 23.5 mm), spreads at the wall, and the energy balance closes within 1 %."""
    f = _run(tmp_path, "demo_taylor_bar.py", "--dx", "0.8e-3")
    assert f["initial_kinetic_energy"] == pytest.approx(239.8, abs=0.5)
    assert 19.0e-3 < f["final_length"] < 23.5e-3
    assert f["mushroom_radius"] > 1.5 * 3.2e-3
    assert f["plastic_work"] > 0.5 * f["initial_kinetic_energy"]
    assert abs(f["energy_ratio"] - 1.0) < 0.01


def test_dam_break_demo(tmp_path):
    """A coarse dam break: gravity work becomes kinetic energy (ratio within 1 %) and the
    surge front stays within the lag band of Martin & Moyce's data (|dZ| < 0.45)."""
    f = _run(tmp_path, "demo_dam_break.py", "--dx", "0.025", "--T-end", "1.5")
    assert abs(f["energy_ratio"] - 1.0) < 0.01
    assert f["max_deviation_Z"] < 0.45
    assert f["column_height"] == pytest.approx(2.0 * f["column_width"], rel=1e-12)
    # (a dam break of this kind, Tait water with gravity in mirror walls, distributed over 2
    # and 3 ranks: tests/test_sph_mpi.py, to 1e-10 of the serial state)


def test_rubber_rings_demo(tmp_path):
    """Coarse rubber rings, first 10 ms: both cases conserve energy within 1 % and the rings
    have been slowed by the impact (rebound ratio below 1 in magnitude)."""
    f = _run(tmp_path, "demo_rubber_rings.py", "--dx", "0.25", "--t-end", "0.01")
    for case in ("with_stress", "without_stress"):
        assert abs(f[f"energy_ratio_{case}"] - 1.0) < 0.01
        assert abs(f[f"rebound_ratio_{case}"]) < 1.0


def test_taylor_bar_bricks_demo(tmp_path):
    """The brick Taylor bar (320 one-point hexes) carries the same 239.8 J, turns most of it
    into plastic work, keeps hourglass energy a small share and closes the balance within 1 %."""
    f = _run(tmp_path, "demo_taylor_bar_bricks.py", "--n", "4")
    assert f["initial_kinetic_energy"] == pytest.approx(239.8, abs=0.5)
    assert 20.5e-3 < f["final_length"] < 22.5e-3
    assert f["plastic_work"] > 0.85 * f["initial_kinetic_energy"]
    assert f["hourglass_energy"] < 0.05 * f["initial_kinetic_energy"]
    assert abs(f["energy_ratio"] - 1.0) < 0.01


def test_sphere_on_block_demo_serial_and_two_ranks(tmp_path):
    """An elastic SPH sphere on an elastic brick block: the peak contact force is within 25 %
    of Hertz's (the lattice sphere has a flat bottom about as wide as the Hertz contact), no
    particle gets through the contact thickness, the sphere rebounds with most of its speed and
    the energy balance holds within 1 %; two ranks give the serial answer.

    The contact time is 24 % shorter than Hertz's because the lattice sphere's lowest layer is a
    flat punch wider than Hertz's contact: against the impact on the faceted sphere's own spring
    (flat layers in series with the penalty springs, computed by the demo from the particle
    positions and SLSFAC) it agrees within 3 % (measured 0.7 % here; 0.7 % over SLSFAC 0.1-3),
    and the peak force within 10 % (the sphere's own compliance and viscosity put it 3.9 %
    below)."""
    f = _run(tmp_path, "demo_sphere_on_block.py")
    assert abs(f["peak_force_ratio"] - 1.0) < 0.25
    assert abs(f["contact_time_ratio_faceted"] - 1.0) < 0.03
    assert abs(f["peak_force_ratio_faceted"] - 1.0) < 0.10
    assert f["max_penetration_over_thickness"] < 1.0
    assert 0.7 < f["rebound_speed_ratio"] <= 1.0
    assert abs(f["energy_ratio_min"] - 1.0) < 0.01 and abs(f["energy_ratio_max"] - 1.0) < 0.01
    # the block distributed over two ranks, the sphere replicated: the same contact history
    g = _run(tmp_path / "mpi", "demo_sphere_on_block.py", mpi=2)
    assert g["peak_force"] == pytest.approx(f["peak_force"], rel=1e-8)
    assert g["steps"] == f["steps"]


def test_sphere_on_block_hertz_geometry_coarse(tmp_path):
    """The Hertz geometry (shell sphere as TL-SPH, graded 20 R x 10 R block) at the coarse R/dx
    6: peak force and contact time within 5 % of Hertz's (measured -1.4 % and -0.4 %; the
    three resolutions of ``demos/validate.py``, R/dx 6, 12, 18, land within 3 %); the lattice
    sphere's flat pole gives -26 % in the contact time at this resolution, so a faceted or
    rigidly backed model fails. The block is a half-space for the contact time: its first
    P-wave echo comes back after more than t_c. The energy balance holds within 1 %."""
    f = _run(tmp_path, "demo_sphere_on_block.py", "--geometry", "hertz", "--ppr", "6")
    assert abs(f["peak_force_ratio"] - 1.0) < 0.05
    assert abs(f["contact_time_ratio"] - 1.0) < 0.05
    assert f["reflection_time_over_contact_time"] > 1.0
    assert f["max_penetration_over_thickness"] < 1.0
    assert abs(f["energy_ratio_min"] - 1.0) < 0.01 and abs(f["energy_ratio_max"] - 1.0) < 0.01


def test_projectile_shell_demo(tmp_path):
    """A steel SPH sphere (136 particles) at 200 m/s onto a clamped 304 plate of 16 x 16 BT
    shells, 250 us. The clamped edges act on the plate, so the momentum check is the impulse
    balance of the projectile: the leapfrog sum of the contact force equals the projectile's
    momentum change to round-off (its SPH forces are internal; measured 9e-16 of m v0). No
    particle centre gets inside the plate (closer to the mid-surface than H/2; measured 2.07 mm
    for H/2 = 1.5 mm) nor deeper than its contact thickness; energy balance within 1 %
    (measured 0.9965-1.0000); the plate bends away from the projectile and keeps a permanent
    deflection between the rigid-plastic pyramid estimates with hinge lines at the mean flow
    stress and of the bare membrane at the yield stress (measured 5.25 mm in [3.48, 7.43] mm);
    the contact stops the projectile (impulse above 0.99 m v0; measured 1.04: a slow rebound),
    which leaves with less kinetic energy than it brought. A second, short run with free edges
    checks the total momentum."""
    f = _run(tmp_path, "demo_projectile_shell.py", "--ppr", "3", "--cells", "16",
             "--t-end", "2.5e-4")  # fmt: skip
    assert f["impulse_balance_error"] < 1.0e-12
    m_v0 = f["initial_kinetic_energy"] * 2.0 / f["impact_velocity"]
    assert f["contact_impulse"] > 0.99 * m_v0  # the contact has stopped the projectile
    assert f["min_clearance_mid_surface"] > 0.5 * 3.0e-3
    assert f["max_penetration_over_thickness"] < 1.0
    assert abs(f["energy_ratio_min"] - 1.0) < 0.01 and abs(f["energy_ratio_max"] - 1.0) < 0.01
    assert f["max_centre_deflection"] > f["permanent_centre_deflection"] > 0.0
    assert (f["rigid_plastic_membrane_bending_deflection"] < f["permanent_centre_deflection"]
            < f["rigid_plastic_membrane_deflection_at_sigy"])  # fmt: skip
    assert f["plastic_work_plate"] > 0.5 * f["initial_kinetic_energy"]
    assert f["kinetic_energy_projectile"] < f["initial_kinetic_energy"]
    # edges free (8 x 8 shells, the first 50 us): no constraint acts, so the contact's equal and
    # opposite forces conserve the total momentum of sphere and plate (measured 4e-15 of m v0)
    g = _run(tmp_path / "free", "demo_projectile_shell.py", "--ppr", "3", "--cells", "8",
             "--t-end", "5e-5", "--free")  # fmt: skip
    assert g["total_momentum_drift"] < 1.0e-12
    assert g["impulse_balance_error"] < 1.0e-12
    assert g["min_clearance_mid_surface"] > 0.5 * 3.0e-3


def test_water_gate_demo_serial_and_two_ranks(tmp_path):
    """The first 30 ms of the water column against the rubber gate (Antoci et al. 2007), coarse:
    the hydrostatic load pushes the gate's free end downstream by millimetres (its tip may not
    exceed twice the quasi-static deflection under that load, the overshoot bound of a suddenly
    loaded elastic structure, nor move upstream), no particle passes through the gate or deeper
    than its contact thickness, and the energy balance holds within 1 % of the gravity work.
    Two ranks (gate distributed, water replicated) give the serial tip displacement over the
    first 10 ms (723 steps) to 1e-7 (measured 6e-10); later the round-off of the distributed
    force sums grows like any chaotic flow's (1.7e-3 at 30 ms)."""
    f = _run(tmp_path, "demo_water_gate.py", "--t-end", "0.03")
    assert f["water_width"] == 0.1 and f["water_height"] == 0.14
    assert f["gate_length"] == 0.079 and f["gate_thickness"] == 0.005
    assert 1.0e-3 < f["final_dx_tip"] < 2.0 * f["quasi_static_dx_tip"]
    assert f["peak_dx_tip"] < 2.0 * f["quasi_static_dx_tip"]
    assert f["particles_through_gate"] == 0
    assert f["max_penetration_over_thickness"] < 1.0
    assert f["energy_balance_error"] < 0.01
    # two ranks over the first 10 ms against the same steps of the serial run (its tip history;
    # the last step of the short run is left out: a run shortens it to land on its end time)
    g = _run(tmp_path / "mpi", "demo_water_gate.py", "--t-end", "0.01", mpi=2)
    serial = _tip_history(tmp_path / "demo_water_gate" / "gate_tip.csv")
    ranks = _tip_history(tmp_path / "mpi" / "demo_water_gate" / "gate_tip.csv")
    k = int(g["steps"]) - 1
    assert ranks.shape[0] >= k and serial.shape[0] > ranks.shape[0]
    assert np.allclose(ranks[:k, 0], serial[:k, 0], rtol=1e-12, atol=0.0)  # the same steps
    assert np.abs(ranks[:k, 1] - serial[:k, 1]).max() <= 1e-7 * np.abs(serial[:k, 1]).max()


def _tip_history(path: Path) -> np.ndarray:
    """(steps, 2) time and horizontal tip displacement from the water gate demo's gate_tip.csv."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return np.column_stack([data["t"], data["dx_tip"]])


def test_convergence_taylor_demo_quick(tmp_path):
    """TL-SPH (FORM 8 defaults) against bricks, quick mode (10 us, two coarse spacings each):
    every run carries the exact 239.8 J and closes its energy balance within 1 %; refining the
    SPH brings its length and face diameter closer to the finer brick mesh; the viscous heat
    stays below 3 % of the kinetic energy."""
    f = _run(tmp_path, "demo_convergence_taylor.py", "--quick")
    assert f["initial_kinetic_energy_exact"] == pytest.approx(239.8, abs=0.05)
    ref_l, ref_d = f["bricks_1.07mm_length"], f["bricks_1.07mm_face_diameter"]
    for tag in ("sph_1.2mm", "sph_0.9mm", "bricks_1.6mm", "bricks_1.07mm"):
        assert abs(f[f"{tag}_energy_ratio"] - 1.0) < 0.01
        assert f[f"{tag}_viscous_fraction"] < 0.03
    assert 28e-3 < ref_l < 32.4e-3  # shortened by 10 us of impact
    dl = [abs(f[f"sph_{h}mm_length"] / ref_l - 1.0) for h in ("1.2", "0.9")]
    # the particle-centre measure (the face layer's outermost centres plus their initial gap to
    # R0) at this early time; the F-extrapolated rim is compared at 80 us by demos/validate.py
    dd = [abs(f[f"sph_{h}mm_face_diameter_centres"] / ref_d - 1.0) for h in ("1.2", "0.9")]
    assert dl[1] < dl[0] < 0.03
    assert dd[1] < dd[0] < 0.25
    assert f["finest_sph_length_error"] == pytest.approx(f["sph_0.9mm_length"] / ref_l - 1.0)
