from os import PathLike
from typing import Any, Union

import numpy as np
import numpy.typing as npt

ScenarioSource = Union["Scenario", str, PathLike[str], dict[str, Any]]

class ScenarioError(ValueError):
    """A scenario that does not parse or breaks a rule; the message is the CLI's."""

class Scenario:
    """A scenario. ``Scenario()`` is the paper's case (iii); ``Scenario(x)`` takes a path, a
    TOML string or a dict in the TOML's shape."""

    def __init__(self, source: ScenarioSource | None = None) -> None: ...
    @staticmethod
    def load(path: Union[str, PathLike[str]]) -> Scenario: ...
    @staticmethod
    def from_toml(text: str) -> Scenario: ...
    @staticmethod
    def from_dict(table: dict[str, Any]) -> Scenario: ...
    def validate(self) -> None:
        """Raises ScenarioError with every violation (field, value and rule)."""
    def set(self, field: str, value: Any) -> None:
        """Sets the dotted field (``"sensing.eta"``, ``"agents.3.initial_position"``)."""
    def get(self, field: str) -> Any: ...
    def to_toml(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    def save(self, path: Union[str, PathLike[str]]) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def agent_ids(self) -> list[int]:
        """The agents' ids in the scenario's order: the order of every array of a Simulation."""
    @property
    def dimension(self) -> int: ...

class Simulation:
    """One row every ``simulation.record_period`` and the final state."""

    t: npt.NDArray[np.float64]
    """(T,) seconds."""
    positions: npt.NDArray[np.float64]
    """(T, N, d) metres, agents in the scenario's order."""
    velocities: npt.NDArray[np.float64]
    """(T, N, d) m/s."""
    modes: npt.NDArray[np.uint8]
    """(T, F) each follower's mode: 0 bearing-guided, 1 rigidity-critical."""
    log10_det: npt.NDArray[np.float64]
    """(T,) log10 |det B_ff|, floored at -16."""
    lambda_min: npt.NDArray[np.float64]
    """(T,) the smallest eigenvalue of B_ff."""
    formation_error: npt.NDArray[np.float64]
    bearing_error: npt.NDArray[np.float64]
    agent_ids: list[int]
    follower_ids: list[int]
    report: dict[str, Any]
    """report.json as a dict."""

def simulate(scenario: ScenarioSource) -> Simulation:
    """Simulates the scenario to its end, as ``orchestrator sim`` does, bit for bit. The GIL
    is released while it runs."""

class Controller:
    """The controller of one agent of a scenario, as the runtime builds it."""

    def __init__(self, scenario: ScenarioSource, agent_id: int) -> None: ...
    def step(self, measurement: dict[str, Any]) -> dict[str, Any]:
        """One step. The measurement: ``time``, ``own_velocity``, optional ``own_position``,
        ``own_heading``, ``own_speed``, ``tick``, ``neighbours`` (dicts with ``id``,
        ``relative_position``, ``relative_velocity``, optional ``last_input``) and
        ``obstacles``. Returns ``input``, ``mode``, ``target``, ``nominal_input``,
        ``barrier``, ``qp_status``, ``qp_active`` and the other diagnostics."""

def sweep_size(
    base: str | None, sets: list[str], draws: int | None = None, draw_seed: int = 1
) -> int:
    """How many runs the sweep of ``sets`` (``FIELD=VALUES``) from the TOML ``base`` has."""

def sweep_rows(
    base: str | None, sets: list[str], jobs: int, draws: int | None = None, draw_seed: int = 1
) -> list[dict[str, Any]]:
    """Every run of the sweep on ``jobs`` threads; see ``swarm_formation.sweep``."""

def sweep_run(
    base: str | None, sets: list[str], index: int, draws: int | None = None, draw_seed: int = 1
) -> dict[str, Any]:
    """Run ``index`` of the sweep alone (a distributed worker's task)."""

def read_recording(path: Union[str, PathLike[str]]) -> dict[str, Any]:
    """A recording.mcap as arrays: ``agent_ids``; the world's states ``state_tick``, ``state_t``
    (S,), ``positions``, ``velocities`` (S, N, 3); every command physics received
    ``command_tick``, ``command_agent``, ``command_accepted`` (C,), ``command_input`` (C, 3);
    ``measurements``, how many it holds. A cut or corrupt file raises ValueError naming the
    byte."""
