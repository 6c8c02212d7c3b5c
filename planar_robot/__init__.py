"""The planar parallel robot shared by both models, a rigid platform on three legs of kind RRR or
PRR mixed freely (the paper's 3-RRR by default): scenario files, nominal trajectory, rigid
kinematics and rigid dynamics, the response table. Imports neither model."""
from planar_robot.scenario import Scenario, ScenarioError, load_scenario, paper_case, scenario_from_dict
from planar_robot.response import Response

__all__ = ["Scenario", "ScenarioError", "Response", "load_scenario", "paper_case", "scenario_from_dict"]
