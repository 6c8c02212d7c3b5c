"""The planar 3-RRR robot shared by both models: scenario files, nominal trajectory, rigid
kinematics and rigid dynamics, the response table. Imports neither model."""
from planar_robot.scenario import Scenario, ScenarioError, load_scenario, paper_case, scenario_from_dict
from planar_robot.response import Response

__all__ = ["Scenario", "ScenarioError", "Response", "load_scenario", "paper_case", "scenario_from_dict"]
