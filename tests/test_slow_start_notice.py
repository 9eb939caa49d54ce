"""A run whose start is slow (Numba compiling its kernels) says why, once, on rank 0."""

from __future__ import annotations

import time

from mpi4py import MPI

from fenics_sph import simulation as sm
from fenics_sph.materials import Elastic, Material
from fenics_sph.sph.generators import box
from fenics_sph.sph.part import SPHPart


def _sim(progress: bool) -> sm.Simulation:
    ps = box((0.0, 0.0, 0.0), (0.003, 0.003, 0.003), dx=0.001, density=7800.0)
    part = SPHPart(ps, Material(Elastic(7800.0, e=2.0e11, pr=0.3)), comm=MPI.COMM_SELF)
    return sm.Simulation([part], comm=MPI.COMM_SELF, progress=progress)


def _record(monkeypatch, after: float) -> list:
    """Every notice a run makes, its wait set to ``after`` seconds."""
    made: list = []

    class Recorded(sm._SlowStartNotice):
        def __init__(self) -> None:
            super().__init__()
            made.append(self)

    monkeypatch.setattr(Recorded, "after", after)
    monkeypatch.setattr(sm._SlowStartNotice, "said", False)  # (class-wide: once a process)
    monkeypatch.setattr(sm, "_SlowStartNotice", Recorded)
    return made


def test_a_slow_start_says_why_once(monkeypatch, capsys):
    made = _record(monkeypatch, 0.05)
    start = sm.Simulation._start

    def slow_start(self):
        time.sleep(0.3)  # what a cold Numba cache costs, in miniature
        start(self)

    monkeypatch.setattr(sm.Simulation, "_start", slow_start)
    sim = _sim(progress=True)
    sim.run(1.0, max_steps=3)
    assert len(made) == 1 and made[0].printed
    assert capsys.readouterr().err.count(sm._SlowStartNotice.message) == 1
    sim.run(1.0, max_steps=2)  # a started run does not say it again
    assert len(made) == 1


def test_a_quick_start_stops_its_timer(monkeypatch, capsys):
    made = _record(monkeypatch, 60.0)
    _sim(progress=True).run(1.0, max_steps=3)
    (notice,) = made
    assert notice._timer.finished.is_set() and not notice.printed  # cancelled after step 1
    assert sm._SlowStartNotice.message not in capsys.readouterr().err


def test_no_notice_without_progress(monkeypatch):
    made = _record(monkeypatch, 0.0)
    _sim(progress=False).run(1.0, max_steps=2)
    assert made == []


def test_the_line_comes_once_a_process(monkeypatch, capsys):
    """The CLI's build and the run's start each arm a notice: one line in all."""
    made = _record(monkeypatch, 0.0)
    first, second = sm._SlowStartNotice(), sm._SlowStartNotice()
    for notice in (first, second):
        notice._timer.join()
    assert len(made) == 2 and first.printed != second.printed
    assert capsys.readouterr().err.count(sm._SlowStartNotice.message) == 1
