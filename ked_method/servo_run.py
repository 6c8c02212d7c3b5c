"""A KED run on servo drives (docs/howto/servo.md): the command, the run along it, its response.

Owns `servo_run` (the commanded rigid motion of q_cmd and the servo run along it, from
`planar_robot.drive.servo_command`: q_cmd the rigid inverse kinematics, a joint-motion file or the
ked2 Newton inverse's joint motion; tau_ff none, rigid, ked2 or a file) and `simulate_servo` (what
`ked_method.simulate` returns for a servo scenario: the platform errors, the servo's moments or
forces tau, the joint deviations e_1..e_3, the gauges; with its estimate of its own discrepancy,
`ked_method.servo_estimate`). The model's servo terms are `ked_method.servo`'s.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from planar_robot.drive import check_servo_step, prescribed_twin, servo_command, servo_of
from planar_robot.kinematics import commanded_motion, motion_from_joints
from planar_robot.trajectory import nominal_pose

from .output import solution_response
from .servo import ServoRun, check_servo_legs, servo_gains
from .servo_estimate import servo_run_estimate
from .simulation import simulate_motion

if TYPE_CHECKING:
    from planar_robot.description import Scenario
    from planar_robot.joint_motion import JointMotion
    from planar_robot.kinematics import RigidMotion
    from planar_robot.response import Response

    from .terms import Terms


def servo_run(scenario: Scenario, joint_motion: JointMotion | None = None) -> tuple[RigidMotion, ServoRun] | None:
    """The commanded rigid motion (of q_cmd) at the integration instants and the servo run along it
    (`planar_robot.drive.servo_command`), for a scenario whose drive is a servo; None for the
    prescribed drive. A servo the KED step does not resolve is refused (`check_servo_step`)."""
    servo = servo_of(scenario)
    if servo is None:
        return None
    check_servo_legs(scenario)
    t = scenario.integration_times()
    check_servo_step(scenario, float(t[1] - t[0]), "discretization.time_step", "ked")
    twin = prescribed_twin(scenario)
    if servo.feedforward == "ked2":  # the inverse's own joint motion, the pose by forward kinematics
        command = servo_command(scenario, t, joint_motion)
        pose = nominal_pose(twin.trajectory, t)[0]
        motion = motion_from_joints(twin.robot, t, command.q, command.q_d, command.q_dd, pose)
    else:  # the commanded motion once: the command reads it
        motion = commanded_motion(twin, t, joint_motion)
        command = servo_command(scenario, t, joint_motion, motion)
    return motion, ServoRun(servo_gains(servo), command.tau_ff)


def simulate_servo(scenario: Scenario, joint_motion: JointMotion | None = None, terms: Terms | None = None,
                   order: int = 1, estimate: bool = False) -> Response:
    """`ked_method.simulate` of a servo scenario: the response with the servo's tau and e_1..e_3;
    estimate: with the run's estimate of its own discrepancy (`ked_method.servo_estimate`: ked2's
    from its own two passes, ked's from both passes on a coarser step, its response unchanged)."""
    motion, run = servo_run(scenario, joint_motion)
    sol = simulate_motion(scenario, motion, terms, order=order, servo=run, with_first=estimate)
    response = solution_response(scenario, motion, sol.z, sol.tau, sol.Q, sol.eps1, sol.Q1, terms, sol.e)
    if not estimate:
        return response
    found = (servo_run_estimate(scenario, motion, run, terms, 2, sol, response) if order == 2
             else servo_run_estimate(scenario, motion, run, terms, 1))
    return replace(response, estimate=found)
