"""Physical validity of a flexible run: the links' peak surface stress against their yield strength.

For each flexible link (leg i, link k as the strain gauges count them, `planar_robot.gauges`), the
surface stress where the response measures it:
- at mid-span, from the strain gauge: sigma = E |eps_<i>_<k>| (eps the bending strain of the
  surface fibre);
- at the root of an RRR leg's active link, where its bending moment peaks (clamped at the motor;
  the other links are pinned at both ends, their moment zero there): the motor's moment is the
  root's bending moment, sigma = |tau_i| (h / 2) / I, I = b h^3 / 12 (h in the plane of motion).

`links.yield_strength` (and per link `robot.legs.yield_strengths`, Pa) is optional; when it is given,
`warn_yield` names on stderr every link whose peak exceeds it (leg, link, where, stress, limit and
instant): the run stays a result (exit 0), the linear-elastic model just left its validity.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from planar_robot.description import Scenario
from planar_robot.gauges import gauge_links
from planar_robot.response import Response


@dataclass(frozen=True)
class LinkStress:
    """The peak surface stress of one link at one place over the run."""

    leg: int
    link: int
    where: str          # "mid-span" or "root"
    stress: float       # Pa
    time: float         # s, the instant of the peak
    limit: float | None  # the link's yield strength (Pa), if given


def peak_stresses(scenario: Scenario, response: Response) -> list[LinkStress]:
    """Every flexible link's peak surface stress at mid-span (its gauge) and, for an RRR leg's
    active link, at its root; none for a response without gauges (rigid links)."""
    out = []
    for leg, link, _, _ in gauge_links(scenario):
        name = f"eps_{leg}_{link}"
        if name not in response.gauges:
            continue
        section = scenario.robot.legs[leg - 1].links[link - 1]
        sigma = section.youngs_modulus * np.abs(response.gauges[name])
        out.append(peak_of(leg, link, "mid-span", sigma, response.t, section.yield_strength))
        if scenario.robot.legs[leg - 1].kind == "RRR" and link == 1:
            root = np.abs(response.tau[:, leg - 1]) * (section.height / 2) / section.second_moment
            out.append(peak_of(leg, link, "root", root, response.t, section.yield_strength))
    return out


def peak_of(leg: int, link: int, where: str, sigma: np.ndarray, t: np.ndarray, limit: float | None) -> LinkStress:
    k = int(np.argmax(sigma))
    return LinkStress(leg, link, where, float(sigma[k]), float(t[k]), limit)


def peak_stress(scenario: Scenario, response: Response) -> float:
    """The largest surface stress over the flexible links and the run (Pa; nan without any)."""
    found = peak_stresses(scenario, response)
    return max(s.stress for s in found) if found else float("nan")


def beyond_yield(scenario: Scenario, response: Response) -> list[LinkStress]:
    """The peaks above their link's yield strength (links without one are never beyond)."""
    return [s for s in peak_stresses(scenario, response) if s.limit is not None and s.stress > s.limit]


def warn_yield(scenario: Scenario, response: Response, model: str) -> list[LinkStress]:
    """Name on stderr every link stressed beyond its yield strength; returns them."""
    found = beyond_yield(scenario, response)
    for s in found:
        print(f"warning: {model}: leg {s.leg} link {s.link}: peak surface stress {s.stress / 1e6:.4g} MPa at its "
              f"{s.where} at t = {s.time:.6g} s exceeds its yield strength {s.limit / 1e6:.4g} MPa "
              f"(links.yield_strength): the linear-elastic link is not valid there", file=sys.stderr)
    return found
