"""A study expanded into runs, each with its own seed and identity.

Every grid point is repeated ``seeds`` times; repetition r of point p draws its ``[random]``
values and its scenario ``seed`` from ``numpy.random.SeedSequence([study seed, p's digest,
r])`` — the same draws for every controller (a paired comparison), and nothing that depends on
the order runs are executed in, the executor or the number of workers. A run's id is the hash
of what determines its result: the full scenario, the controller and the package version.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ConfigError
from ..scenario.core import Scenario, scenario_to_dict
from .study_file import StudySpec, set_keys

__all__ = ["StudyRun", "expand", "run_id"]


@dataclass(frozen=True)
class StudyRun:
    """One run of a study.

    Attributes:
        index: its place in the study's order (the rows of results.csv).
        id: :func:`run_id` of its scenario and controller.
        controller: the controller's registry name.
        point: the grid values, (key, value) in the file's order.
        repetition: which of the ``seeds`` repetitions (0-based).
        drawn: the ``[random]`` values, (key, value) in the file's order.
        scenario: the complete scenario (its ``seed`` drawn too).
    """

    index: int
    id: str
    controller: str
    point: tuple[tuple[str, Any], ...]
    repetition: int
    drawn: tuple[tuple[str, Any], ...]
    scenario: Scenario


def _digest(value: Any) -> int:
    text = json.dumps(value, sort_keys=True, allow_nan=False)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def run_id(scenario: Scenario, controller: str) -> str:
    """16 hex digits naming a run: a hash of its scenario, controller and package version."""
    key = {"scenario": scenario_to_dict(scenario), "controller": controller,
           "version": __version__}  # fmt: skip
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def expand(spec: StudySpec) -> list[StudyRun]:
    """Every run of ``spec``, in order: grid point, then repetition, then controller.

    Raises:
        ConfigError: a drawn value the scenario refuses (naming the key and the draw).
    """
    keys = [k for k, _ in spec.grid]
    runs: list[StudyRun] = []
    for values in itertools.product(*(v for _, v in spec.grid)):
        point = tuple(zip(keys, values, strict=True))
        digest = _digest([list(p) for p in point])
        for rep in range(spec.seeds):
            sequence = np.random.SeedSequence([spec.seed, digest, rep])
            rng = np.random.default_rng(sequence)
            drawn = tuple((key, dist.draw(rng)) for key, dist in spec.random)
            seed = int(sequence.generate_state(1, np.uint32)[0])
            settings = {**dict(point), **dict(drawn), "seed": seed}
            try:
                scenario = set_keys(spec.base, settings)
            except ConfigError as exc:
                raise ConfigError(
                    f"repetition {rep} of grid point {dict(point)} draws {dict(drawn)}: {exc}",
                    key=exc.key,
                ) from None
            for controller in spec.controllers:
                runs.append(StudyRun(len(runs), run_id(scenario, controller), controller,
                                     point, rep, drawn, scenario))  # fmt: skip
    return runs
