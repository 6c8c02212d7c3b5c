"""What a response study's report needs before its cases have run, prepared while they run
(`Preparation`): the rigid model's response of each case and matplotlib (`pyplot`, on Agg, the
figures' one way to it).

The rigid responses give the moments' oscillating part tau - tau_rigid in every row of cases.csv;
`rigid_responses` computes the rigid motion (the inverse kinematics of the trajectory at the
output instants) once per distinct motion: the cases of a sweep over masses, sections or the
discretization share it, and only the driving moments are computed per case. matplotlib's import
is about a third of a short sweep's report. `studies.sweep` runs `Preparation.run` in a thread of
the parent while the pool's workers run the cases (`studies.runner.run_tasks`, `meanwhile`): the
parent has nothing else to do then. What the preparation did not get done (a case it could not
compute, an error of its own) the report computes itself, where any error is raised.
"""
from __future__ import annotations

from planar_robot.dynamics import rigid_response
from planar_robot.kinematics import commanded_motion
from planar_robot.response import Response
from planar_robot.scenario import Scenario, ScenarioError
from studies.study import Study


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend (no screen here or in CI)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def motion_key(scenario: Scenario) -> tuple:
    """What the commanded rigid motion at the output instants depends on: the robot's geometry
    (`Robot.geometry`, what the rigid kinematics read), the trajectory's content and the instants."""
    return repr(scenario.robot.geometry()), repr(scenario.trajectory.content()), scenario.output_times().tobytes()


def rigid_responses(scenarios: dict[int, Scenario], into: dict[int, Response] | None = None) -> dict[int, Response]:
    """`simulate_rigid` of each scenario (by case index), the same numbers, each distinct rigid
    motion (`motion_key`) computed once; added to `into` (a dict kept if a case raises)."""
    out = {} if into is None else into
    motions: dict[tuple, object] = {}
    for i, scenario in scenarios.items():
        key = motion_key(scenario)
        if key not in motions:
            motions[key] = commanded_motion(scenario, scenario.output_times())
        out[i] = rigid_response(scenario, motions[key])
    return out


class Preparation:
    """The report's preparation of a response study (`run`), its rigid responses in `rigid`."""

    def __init__(self, study: Study) -> None:
        self.study = study
        self.rigid: dict[int, Response] = {}

    def run(self) -> None:
        """Import matplotlib (on Agg) and compute the rigid response of every case that has a
        valid scenario; best effort: the report computes whatever is missing."""
        try:
            import pandas  # noqa: F401 (the case table's: the sweep's modules load it only when a table is made)

            pyplot()
            scenarios = {}
            for i, case in enumerate(self.study.cases):
                try:
                    scenarios[i] = self.study.scenario(case)
                except ScenarioError:  # an invalid case: recorded as such, nothing to compare
                    continue
            rigid_responses(scenarios, into=self.rigid)
        except Exception:  # noqa: BLE001 (an optimisation only: the report computes what is missing, and raises)
            pass
