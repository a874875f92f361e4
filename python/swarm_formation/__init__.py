"""Rigidity-aware bearing formation tracking (reach-CBF QP) from Python.

The same crates as the ``orchestrator`` CLI: scenarios load, edit and validate with its rules
and its messages; :func:`simulate` runs its in-process simulator (the numbers of
``orchestrator sim``, bit for bit) and returns numpy arrays; a :class:`Controller` is one
agent's controller, stepped on measurements you write.

>>> import swarm_formation as sf
>>> run = sf.simulate(sf.Scenario())          # the paper's case (iii)
>>> run.positions.shape                       # (rows, agents, 2)
"""

from ._native import Controller, Scenario, ScenarioError, Simulation, read_recording, simulate
from .sweeps import sweep

__all__ = [
    "Controller",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "read_recording",
    "simulate",
    "sweep",
]
