"""Wrong arguments of the Python API fail where they are passed, naming the argument.

Each case used to be accepted (a part given twice moved twice as far, ``max_steps=2.5`` ran,
``box(dx="0.1")`` parsed the string) or to fail deep inside with an ``AttributeError``.
"""

from __future__ import annotations

import re

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.materials.strength import Elastic, Material
from fenics_sph.simulation import Output, Simulation
from fenics_sph.sph.generators import box, cylinder
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.particles import ParticleSet

COMM = MPI.COMM_WORLD
STEEL = Elastic(7850.0, e=200e9, pr=0.3)


def _block() -> SPHPart:
    return SPHPart(box((0, 0, 0), (0.01, 0.01, 0.01), dx=0.0025, density=7850.0), Material(STEEL))


def test_the_same_part_twice_is_refused():
    part = _block()
    with pytest.raises(ValueError, match=r"parts\[1\] is parts\[0\] again \('sph'\)"):
        Simulation([part, part], comm=COMM)


def test_a_part_given_once_moves_as_far_as_its_velocity_says():
    """The duplicate check must not stop the ordinary case: one free part drifts v t exactly."""
    ps = box((0, 0, 0), (0.01, 0.01, 0.01), dx=0.0025, density=7850.0, velocity=(3.0, 0.0, 0.0))
    part = SPHPart(ps, Material(STEEL))
    x0 = part.x.copy()
    sim = Simulation([part], comm=COMM, progress=False)
    res = sim.run(1e-6)
    x0 = x0[part.ps.gid[: part.n_owned]]  # (the part stores its particles in cell order)
    np.testing.assert_allclose(part.x[:, 0] - x0[:, 0], 3.0 * res.time, rtol=1e-12)


@pytest.mark.parametrize(
    ("parts", "error", "message"),
    [
        ([object()], TypeError, r"parts\[0\] is a object, not a part .* lacks x, v, m, f"),
        ([], ValueError, "no parts given"),
        ("sph", TypeError, "parts must be a sequence of parts"),
    ],
)
def test_what_is_not_a_part_is_named(parts, error, message):
    with pytest.raises(error, match=message):
        Simulation(parts, comm=COMM)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"comm": None}, TypeError, "comm must be an mpi4py communicator"),
        ({"tssfac": "0.9"}, TypeError, re.escape("tssfac (TSSFAC) must be a number, got '0.9'")),
        ({"tssfac": 1.5}, ValueError, re.escape("tssfac (TSSFAC) must be <= 1, got 1.5")),
        ({"dt_init": -1.0}, ValueError, "dt_init must be > 0, got -1.0"),
        ({"checkpoint_every": 2.5}, TypeError, "checkpoint_every must be an integer, got 2.5"),
        ({"output": "out"}, TypeError, "output must be an Output or None, got 'out'"),
    ],
)
def test_simulation_arguments(kwargs, error, message):
    args = {"comm": COMM, **kwargs}
    with pytest.raises(error, match=message):
        Simulation([_block()], **args)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"end_time": 1e-6, "max_steps": 2.5}, TypeError, "max_steps must be an integer, got 2.5"),
        ({"end_time": 1e-6, "max_steps": 0}, ValueError, "max_steps must be >= 1, got 0"),
        ({"end_time": float("inf")}, ValueError, "end_time must be a finite number, got inf"),
        ({"end_time": "1e-6"}, TypeError, "end_time must be a number"),
        ({"end_time": -1.0}, ValueError, "end_time must be > 0, got -1.0"),
    ],
)
def test_run_arguments(kwargs, error, message):
    sim = Simulation([_block()], comm=COMM, progress=False)
    with pytest.raises(error, match=message):
        sim.run(**kwargs)


def test_an_infinite_end_time_runs_max_steps():
    sim = Simulation([_block()], comm=COMM, progress=False)
    assert sim.run(float("inf"), max_steps=3).steps == 3


def test_sph_part_arguments():
    ps = box((0, 0, 0), (0.01, 0.01, 0.01), dx=0.0025, density=7850.0)
    with pytest.raises(TypeError, match=r"materials of part 0 must be a Material, got Elastic"):
        SPHPart(ps, STEEL)
    with pytest.raises(TypeError, match=r"Material\(Elastic\(\.\.\.\)\)"):
        SPHPart(ps, STEEL)
    with pytest.raises(TypeError, match="SPHPart: comm must be an mpi4py communicator"):
        SPHPart(ps, Material(STEEL), comm=None)
    with pytest.raises(TypeError, match="rebalance_every must be an integer"):
        SPHPart(ps, Material(STEEL), rebalance_every=1.5)
    empty = ParticleSet(dim=3, x=np.zeros((0, 3)), v=np.zeros((0, 3)), m=np.zeros(0),
                        rho=np.zeros(0), h=np.zeros(0))  # fmt: skip
    with pytest.raises(ValueError, match="SPHPart 'sph': the particle set is empty"):
        SPHPart(empty, Material(STEEL))


def test_material_arguments():
    with pytest.raises(TypeError, match=r"Material: strength must be a strength model .* 'steel'"):
        Material("steel")
    with pytest.raises(TypeError, match="Material: eos must be an EOS"):
        Material(STEEL, eos=1.0)
    with pytest.raises(TypeError, match="Elastic: E must be a number, got '1e7'"):
        Elastic(1000.0, e="1e7", pr=0.3)


def test_generator_and_output_arguments():
    with pytest.raises(TypeError, match="box: dx must be a number or one number per axis"):
        box((0, 0, 0), (1, 1, 1), dx="0.1", density=1.0)
    with pytest.raises(TypeError, match=re.escape("cylinder: dx must be a number, got '0.1'")):
        cylinder((0, 0, 0), (0, 0, 1), 0.1, 0.2, dx="0.1", density=1.0)
    with pytest.raises(TypeError, match="Output: directory must be a path, got None"):
        Output(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="Output: dt_out must be >= 0"):
        Output("o", dt_out=-1.0)
