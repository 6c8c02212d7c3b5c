"""Shared fixtures: the paper case and its rigid motion at the output instants."""
import pytest

from planar3rrr import paper_case
from planar3rrr.kinematics import commanded_motion


@pytest.fixture(scope="session")
def paper():
    return paper_case()


@pytest.fixture(scope="session")
def paper_motion(paper):
    return commanded_motion(paper, paper.output_times())
