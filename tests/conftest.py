"""Shared fixtures: the paper case and its rigid motion at the output instants; hypothesis's profile.

Property-based tests explore new examples on every local run (they found real defects that way);
under CI (the environment variable CI set, as `.ci/run` is run) they replay a fixed set
(`derandomize`), so that a submission's verdict does not depend on the draw. FUZZ_EXAMPLES raises
the count of examples for a longer local search."""
import os

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

from planar_robot import paper_case
from planar_robot.kinematics import commanded_motion


@pytest.fixture(scope="session")
def paper():
    return paper_case()


@pytest.fixture(scope="session")
def paper_motion(paper):
    return commanded_motion(paper, paper.output_times())
