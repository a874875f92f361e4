"""Parameter sweeps: the CLI's ``orchestrator sweep`` from Python, on this machine's cores or on
a distributed engine's workers (anything with Dask's ``Client.map``/``Client.gather``)."""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional

from . import _native
from ._native import Scenario


def _set_argument(field: str, values: Any) -> str:
    """``FIELD=VALUES`` as ``--set`` takes it: a string as it is (``"1.2:1.6:5"``, ``"1..100"``,
    ``"a,b"``), a range of step 1 as ``from..to``, any other sequence as a list."""
    if isinstance(values, str):
        return f"{field}={values}"
    if isinstance(values, range) and values.step == 1 and len(values) > 0:
        return f"{field}={values.start}..{values.stop - 1}"
    items = list(values) if isinstance(values, (list, tuple, range)) else [values]
    if not items:
        raise ValueError(f"{field}: no values")
    words = []
    for v in items:
        if isinstance(v, bool):
            words.append("true" if v else "false")
        elif isinstance(v, (int, float)):
            words.append(repr(v))
        elif isinstance(v, str) and "," not in v:
            words.append(v)
        else:
            raise ValueError(f"{field}: {v!r} is not a number, a bool or a word without commas")
    return f"{field}={','.join(words)}"


def sweep(
    scenario: Any = None,
    fields: Optional[Mapping[str, Any]] = None,
    *,
    jobs: Optional[int] = None,
    draws: Optional[int] = None,
    draw_seed: int = 1,
    client: Any = None,
) -> list[dict[str, Any]]:
    """Runs ``scenario`` (a Scenario, path, TOML string or dict; ``None``: the paper's case (iii),
    or generated swarms when a ``generate.*`` or ``seed`` field is swept) over every combination
    of ``fields`` (dotted field -> values: ``"1.2:1.6:5"``, ``"1..100"``, a list or a range), or
    ``draws`` random draws from them. One dict per run, in run order, as ``sweep.csv`` has it:
    ``run``, the fields, ``status`` (``"ok"`` or ``"failed"``), ``error``, the report's figures.

    Runs on ``jobs`` threads here (default: every core), or, given a Dask ``client``, one run per
    task on its workers (each needs this package installed); the rows are the same either way.
    """
    if not fields:
        raise ValueError("fields: name at least one field to sweep")
    sets = [_set_argument(f, v) for f, v in fields.items()]
    base = None if scenario is None else Scenario(scenario).to_toml()
    if client is None:
        return _native.sweep_rows(base, sets, jobs or os.cpu_count() or 1, draws, draw_seed)
    n = _native.sweep_size(base, sets, draws, draw_seed)
    futures = client.map(
        _native.sweep_run, [base] * n, [sets] * n, range(n), [draws] * n, [draw_seed] * n
    )
    return client.gather(futures)
