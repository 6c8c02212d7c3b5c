"""Pictures of the robot: the robot figure, the animation of the deformed robot, mode-shape
figures and the link-deflection plot.

The legs are drawn by their kind: an RRR leg from its ground symbol at the base A, a PRR leg on
its rail (a hatched ground line over the slider's stroke along the run) with its slider B as a
rectangle that rides the commanded motion. The robot figure's labels (joints, dimensions, rails)
are placed where none overlaps another or a line (`studies.label_layout`). The paper's figures
are committed results, checked by their pixels (`planar_robot.result_files`).

All take the models' shapes in the shared form of `planar_robot.shapes` (centre lines in global
coordinates), so one drawing serves every model. Deformations are magnified linearly: a point
drawn at nominal + scale (actual - nominal), the platform too (through its magnified vertices),
with the scale written in the picture. Every file is written atomically, with no metadata that
changes from run to run (matplotlib's Software key, dates).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from planar_robot.description import Robot
from planar_robot.kinematics import J, RigidMotion, commanded_motion, platform_vertices
from planar_robot.response import naming_file
from planar_robot.result_files import write_picture
from planar_robot.scenario import Scenario
from planar_robot.shapes import ACTIVE, DEFAULT_POINTS, PASSIVE, LinkShapes, ModeShapes, straight_links, tip_deflection
from studies.report import pyplot, save_figure

COLOURS = ["C0", "C3", "C2", "C1", "C4"]
NOMINAL = "0.72"  # grey of the nominal (rigid) robot
ANIMATION_DPI = 64
ANIMATION_FIGSIZE = (6.0, 6.2)  # inches at ANIMATION_DPI
ANIMATION_SIZE = tuple(int(ANIMATION_DPI * x) for x in ANIMATION_FIGSIZE)  # the default frame: 384 x 396 pixels
SIZE_RANGE = (64, 4096)  # pixels a frame's side may have
# Memory of a GIF animation per pixel of each frame: the 8-bit palette frames are all held until the
# file is written, and pillow copies them while it writes (measured: 2.15 bytes per pixel, 3001
# frames of the paper robot took 1.1 GB). An MP4 streams its frames to ffmpeg and holds none.
GIF_BYTES_PER_PIXEL = 2.5


def animation_formats() -> list[str]:
    """Output suffixes an animation can be written as here: GIF always, MP4 only with ffmpeg."""
    import shutil

    return [".gif"] + ([".mp4"] if shutil.which("ffmpeg") else [])


class FrameSink:
    """Collects rendered RGBA frames and writes them atomically as a GIF (pillow) or an MP4
    (ffmpeg, through a pipe); GIF frames are kept as 8-bit palette images (one byte per pixel)."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        self.path, self.fps, self.frames = Path(path), float(fps), []
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.stem}.", suffix=self.path.suffix)
        os.close(fd)
        self.proc = None
        try:
            self._start(size)
        except BaseException:  # ffmpeg did not start, or a signal: no temporary file left
            Path(self.tmp).unlink(missing_ok=True)
            raise

    def _start(self, size: tuple[int, int]) -> None:
        import subprocess

        if self.path.suffix == ".mp4":
            w, h = size
            self.proc = subprocess.Popen(
                ["ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{w}x{h}",
                 "-r", f"{self.fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p",
                 "-fflags", "+bitexact", self.tmp], stdin=subprocess.PIPE)

    def add(self, rgba: np.ndarray) -> None:
        from PIL import Image

        if self.proc is not None:
            self.proc.stdin.write(np.ascontiguousarray(rgba).tobytes())
        else:
            self.frames.append(Image.fromarray(np.ascontiguousarray(rgba[..., :3])).convert(
                "P", palette=Image.Palette.ADAPTIVE))

    def close(self) -> None:
        """Write the file (a rename of the finished temporary file)."""
        with naming_file(self.path):
            if self.proc is not None:
                self.proc.stdin.close()
                if self.proc.wait() != 0:
                    raise RuntimeError(f"ffmpeg failed writing {self.path}")
            else:
                self.frames[0].save(self.tmp, format="GIF", save_all=True, append_images=self.frames[1:],
                                    duration=round(1000.0 / self.fps), loop=0, optimize=False)
            write_picture(self.tmp, self.path)  # keeps a GIF there that shows the same

    def discard(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        Path(self.tmp).unlink(missing_ok=True)


def magnified(nominal: np.ndarray, actual: np.ndarray, scale: float) -> np.ndarray:
    """nominal + scale (actual - nominal)."""
    return nominal + scale * (actual - nominal)


def draw_links(ax, points: np.ndarray, colour: str, lw: float = 2.0, label: str | None = None,
               robot: Robot | None = None, **kw) -> list:
    """The six centre lines (3, 2, p, 2) as lines; returns the line artists (six, in that order).
    With `robot`, the proximal slot of a PRR leg (no link: its points all sit at the slider) is
    hidden, so that no dot of the line's round cap covers the slider."""
    lines = []
    for i in range(3):
        for k in (ACTIVE, PASSIVE):
            hidden = robot is not None and robot.legs[i].prismatic and k == ACTIVE
            first = not hidden and all(not line.get_visible() for line in lines)  # carries the label
            (line,) = ax.plot(points[i, k, :, 0], points[i, k, :, 1], color=colour, lw=lw,
                              label=label if first else None, solid_capstyle="round", **kw,
                              **({"visible": False} if hidden else {}))
            lines.append(line)
    return lines


def draw_platform(ax, vertices: np.ndarray, colour: str, alpha: float = 0.35, **kw):
    """The platform triangle through its three joints (3, 2)."""
    from matplotlib.patches import Polygon

    patch = Polygon(vertices, closed=True, facecolor=colour, edgecolor=colour, alpha=alpha, **kw)
    ax.add_patch(patch)
    return patch


def draw_bases(ax, bases: np.ndarray, size: float) -> None:
    """Ground symbols under the base hinges A_i."""
    for x, y in bases:
        ax.fill([x - size, x + size, x], [y - 1.4 * size, y - 1.4 * size, y], color="0.35", zorder=1)
        ax.plot([x - 1.6 * size, x + 1.6 * size], [y - 1.4 * size] * 2, color="0.2", lw=1.5)


# A PRR leg's rail is drawn over the slider's stroke and this much beyond it at each end: a
# quarter of the stroke and 20 mm (room for the slider's rectangle at the ends of its travel).
RAIL_MARGIN = (0.25, 0.02)


def rail_segments(robot: Robot, joint: np.ndarray, vertex: np.ndarray) -> dict[int, tuple[np.ndarray, int]]:
    """Per PRR leg i: the rail's drawn ends (2, 2), covering the slider positions `joint[:, i]`
    (n, 3) with RAIL_MARGIN, and the side of the rail (+1, -1: along J d) the platform joint
    `vertex[i]` (3, 2) lies on."""
    out = {}
    for i, leg in enumerate(robot.legs):
        if leg.prismatic:
            lo, hi = float(np.min(joint[:, i])), float(np.max(joint[:, i]))
            margin = RAIL_MARGIN[0] * (hi - lo) + RAIL_MARGIN[1]
            d, base = robot.rail_directions[i], robot.base_joints[i]
            to_joint = vertex[i] - base
            side = 1 if d[0] * to_joint[1] - d[1] * to_joint[0] >= 0 else -1
            out[i] = (base + np.outer([lo - margin, hi + margin], d), side)
    return out


def draw_rails(ax, rails: dict[int, tuple[np.ndarray, int]], size: float) -> None:
    """Each rail (`rail_segments`) as a ground line, hatched on the side away from the platform."""
    for ends, side in rails.values():
        ax.plot(ends[:, 0], ends[:, 1], color="0.2", lw=1.5, solid_capstyle="butt", zorder=1)
        along = ends[1] - ends[0]
        length = float(np.hypot(*along))
        d = along / length
        away = -side * (J @ d)
        for p in np.linspace(ends[0], ends[1], max(int(length / size), 2) + 1)[1:]:
            tick = np.array([p, p + 0.8 * size * (away - d)])
            ax.plot(tick[:, 0], tick[:, 1], color="0.35", lw=0.8, zorder=1)


def slider_corners(robot: Robot, elbow: np.ndarray, size: float) -> np.ndarray:
    """Corners (..., k, 4, 2) of a rectangle along the rail centred on each PRR leg's slider B
    (`elbow` (..., 3, 2)), k the number of PRR legs: 2.5 size long, 1.3 size across."""
    legs = np.flatnonzero(robot.prismatic)
    d = robot.rail_directions[legs]                            # (k, 2)
    across = d @ J.T                                          # J d
    corner = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * [1.25 * size, 0.65 * size]
    offsets = corner[None, :, 0, None] * d[:, None, :] + corner[None, :, 1, None] * across[:, None, :]
    return elbow[..., legs, None, :] + offsets


def draw_sliders(ax, corners: np.ndarray, colour: str, **kw) -> list:
    """The sliders (k, 4, 2) as rectangles over the rails and the links' ends; returns the patches."""
    from matplotlib.patches import Polygon

    patches = [Polygon(c, closed=True, facecolor=colour, edgecolor="0.15", lw=1.0, zorder=4, **kw) for c in corners]
    for patch in patches:
        ax.add_patch(patch)
    return patches


def robot_name(robot: Robot) -> str:
    """"3-RRR", "3-PRR", or the legs' kinds in order ("RRR-RRR-PRR")."""
    kinds = [leg.kind for leg in robot.legs]
    return f"3-{kinds[0]}" if len(set(kinds)) == 1 else "-".join(kinds)


def nominal_path(scenario: Scenario) -> np.ndarray:
    """The nominal path of P over the run (n, 2)."""
    from planar_robot.trajectory import nominal_pose

    return nominal_pose(scenario.trajectory, scenario.output_times())[0][:, :2]


def workspace_limits(scenario: Scenario, motion: RigidMotion, margin: float,
                     extra: np.ndarray | None = None) -> tuple[tuple, tuple]:
    """x and y limits around the joints of the motion (the bases of the RRR legs, the elbows and
    sliders, the platform joints) and the `extra` points (k, 2), with a margin."""
    r = scenario.robot
    bases = motion.base if r.all_revolute else motion.base[~r.prismatic]  # a rail point may lie off its drawn rail
    pts = [np.broadcast_to(bases, (len(motion.t),) + bases.shape).reshape(-1, 2),
           motion.elbow.reshape(-1, 2), motion.vertex.reshape(-1, 2)]
    pts = np.concatenate(pts + ([] if extra is None else [np.asarray(extra).reshape(-1, 2)]))
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    return (lo[0], hi[0]), (lo[1], hi[1])


def _alike(scenario: Scenario) -> bool:
    """The legs are copies of one another but for their place: one kind, the same lengths, every
    link flexible with the [links] section (the legend then describes them all in one line)."""
    legs = scenario.robot.legs
    return (len({(leg.kind, leg.link_lengths) for leg in legs}) == 1
            and all(all(leg.flexible) and all(ln == scenario.links for ln in leg.links) for leg in legs))


def _leg_line(scenario: Scenario, i: int) -> str:
    """One legend line describing leg i: its kind, place, links (rigid ones and their own sections
    said), slider and branch."""
    leg = scenario.robot.legs[i]
    links = []
    names = ["l1", "l2"] if leg.kind == "RRR" else ["l"]
    for name, length, flexible, section in zip(names, leg.link_lengths, leg.flexible, leg.links):
        text = f"{name} = {length:g} m"
        if section != scenario.links:
            text += f" ({section.width * 1e3:g} x {section.height * 1e3:g} mm)"
        links.append(text + ("" if flexible else " rigid"))
    if leg.prismatic:
        where = f"slider {leg.slider_mass:g} kg on a rail at {leg.rail_angle_deg:g} deg"
    else:
        where = f"motor at A{i + 1} ({leg.base[0]:g}, {leg.base[1]:g})"
    return f"leg {i + 1} {leg.kind}: {where}, {', '.join(links)}, branch {leg.branch:+d}"


def around(xy, distance: float, angles=(45, -45, 135, -135, 0, 180, 90, -90), first: dict | None = None) -> list[dict]:
    """Candidate places (annotate keywords) for a label near the point xy: `distance` points away
    in each direction of `angles` (deg), aligned to run away from the point; `first` before them."""
    out = [first] if first else []
    for a in angles:
        c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
        out.append({"xy": xy, "xytext": (distance * c, distance * s), "textcoords": "offset points",
                    "ha": "left" if c > 0.3 else "right" if c < -0.3 else "center",
                    "va": "bottom" if s > 0.3 else "top" if s < -0.3 else "center"})
    return out


def near(xy, offset: tuple[float, float]) -> list[dict]:
    """Candidate places for a joint's name: its usual `offset` (points), then around it, 5 and 10
    points away."""
    return around(xy, 5, first={"xy": xy, "xytext": offset, "textcoords": "offset points"}) + around(xy, 10)


def along(X: np.ndarray, Y: np.ndarray, gap: float, fractions=(0.5, 0.35, 0.65, 0.22, 0.78),
          sides=(1, -1)) -> list[dict]:
    """Candidate places for a label written along the segment X -> Y (a link, a rail), upright,
    `gap` (data units) off it on either side."""
    d = (Y - X) / np.linalg.norm(Y - X)
    d = d if d[0] > 1e-12 or (abs(d[0]) <= 1e-12 and d[1] > 0) else -d  # text reads left to right (or upwards)
    normal = np.array([-d[1], d[0]])
    angle = float(np.degrees(np.arctan2(d[1], d[0])))
    return [{"xy": X + f * (Y - X) + side * gap * normal, "rotation": angle, "rotation_mode": "anchor",
             "ha": "center", "va": "bottom" if side > 0 else "top"} for side in sides for f in fractions]


def robot_axes(scenario: Scenario, t: float = 0.0, joint_motion=None):
    """The figure of `robot_figure` and its labels (texts), placed so that none overlaps another,
    a line or a shape (`studies.label_layout`)."""
    from studies.label_layout import Shapes, obstacles, place

    plt = pyplot()
    r = scenario.robot
    motion = commanded_motion(scenario, np.array([float(t)]), joint_motion)
    points = straight_links(motion, r)[0]
    rails = {}
    if not r.all_revolute:
        run = commanded_motion(scenario, scenario.output_times(), joint_motion)
        rails = rail_segments(r, run.joint, motion.vertex[0])
    fig, ax = plt.subplots(figsize=(7.5, 5.6))
    draw_bases(ax, r.base_joints if r.all_revolute else r.base_joints[~r.prismatic], 0.012)
    draw_rails(ax, rails, 0.012)
    draw_links(ax, points, "C0", lw=3.0, robot=None if r.all_revolute else r)
    if rails:
        draw_sliders(ax, slider_corners(r, motion.elbow[0], 0.012), "0.6")
    draw_platform(ax, motion.vertex[0], "C1", alpha=0.45)
    track = nominal_path(scenario)
    ax.plot(track[:, 0], track[:, 1], ":", color="C3", lw=1.5, label="trajectory of P")
    P = motion.pose[0, :2]
    ax.plot(*P, "+", color="k", ms=8)
    # text, candidate places, style, and whether it must also keep off lines and shapes (a joint's
    # name may cross the trajectory or lie on the platform when nothing else is free): placed at the end
    labels: list[tuple[str, list[dict], dict, bool]] = []
    joint = {"fontsize": 9}
    for i, leg in enumerate(r.legs):
        A, B, C = r.base_joints[i], motion.elbow[0, i], motion.vertex[0, i]
        for X in ((B, C) if leg.prismatic else (A, B, C)):
            ax.plot(*X, "o", color="k", ms=4, zorder=5, mfc="w")
        if leg.prismatic:  # the rail, its slider B and the platform joint C
            d = r.rail_directions[i]
            ends, side = rails[i]
            toward = side * (J @ d)  # the platform's side of the rail
            # "slider B" in the wider gap between the link and the rail, on the platform's side
            link = (C - B) / np.linalg.norm(C - B)
            gap = link - (1.0 if np.dot(link, d) >= 0 else -1.0) * d + toward
            gap /= np.linalg.norm(gap)
            beside = {"xy": B + 0.025 * gap, "va": "center", "ha": "left" if gap[0] >= 0 else "right"}
            labels.append((f"slider B{i + 1}", around(B, 12, first=beside), joint, True))
            labels.append((f"C{i + 1}", near(C, (5, -2)), joint, False))
            # the rail's label along it, beyond its hatching (the link is on the other side)
            away = [e - 0.035 * toward for e in ends]
            labels.append((f"rail {i + 1} ({leg.rail_angle_deg:g} deg)",
                           along(away[0], away[1], 0.0, sides=(1,))
                           + along(ends[0], ends[1], 0.05, sides=(-side, side)),
                           {"fontsize": 7, "color": "0.3"}, True))
            continue
        for X, name, off in ((A, "A", (-14, 6)), (B, "B", (5, 5)), (C, "C", (5, -2))):
            labels.append((f"{name}{i + 1}", near(X, off), joint, False))
        below = (-90, -60, -120, -30, -150, 0, 180)
        labels.append((f"({A[0]:g}, {A[1]:g})", around(A, 20, angles=below, first={
            "xy": A, "xytext": (-20, -26), "textcoords": "offset points"}) + around(A, 30, angles=below),
            {"fontsize": 7, "color": "0.3"}, True))
    labels.append(("P", near(P, (2, -11)), joint, False))
    alike = _alike(scenario)
    if alike:  # the lengths on leg 1's links (the legend gives each leg's when they differ)
        first = r.legs[0]
        if first.prismatic:
            spans = [((motion.elbow[0, 0], motion.vertex[0, 0]), f"l = {first.link_lengths[0]:g} m")]
        else:
            spans = [((r.base_joints[0], motion.elbow[0, 0]), f"l1 = {first.link_lengths[0]:g} m"),
                     ((motion.elbow[0, 0], motion.vertex[0, 0]), f"l2 = {first.link_lengths[-1]:g} m")]
        for (X, Y), text in spans:
            labels.append((text, along(X, Y, 0.008), {"fontsize": 8, "color": "C0"}, True))
    tr = scenario.trajectory
    if tr.kind == "circle":  # its radius, from the centre to the start
        centre = np.array([tr.start[0] - tr.radius, tr.start[1]])
        ax.plot(*np.column_stack([centre, tr.start]), color="C3", lw=0.8)
        rim = [(centre + tr.radius * np.array([np.cos(np.radians(a)), np.sin(np.radians(a))]), a)
               for a in (-90, 90, 180, -135, 135, -45, 45)]
        labels.append((f"r = {tr.radius * 1e3:g} mm", [c for xy, a in rim for c in around(xy, 3, angles=(a,))],
                       {"fontsize": 7, "color": "C3"}, True))
    C = motion.vertex[0]
    edge = 0.5 * (C[1] + C[2])
    outward = edge - P
    labels.append((f"a = {r.platform_side * 1e3:g} mm",
                   around(edge, 6, angles=np.degrees(np.arctan2(*outward[::-1])) + np.array([0, 30, -30, 60, -60]),
                          first={"xy": edge, "xytext": (6, 8), "textcoords": "offset points"})
                   + around(P, 20) + around(P, 32), {"fontsize": 7, "color": "C1"}, True))
    lines = [f"links {scenario.links.width * 1e3:g} x {scenario.links.height * 1e3:g} mm steel-like "
             f"(E = {scenario.links.youngs_modulus:.3g} Pa, rho = {scenario.links.density:g} kg/m3)",
             f"platform: side a = {r.platform_side * 1e3:g} mm, m = {r.platform_mass:g} kg; "
             f"vertices at {', '.join(f'{g:g}' for g in r.platform_vertex_angles_deg)} deg"]
    if alike and r.all_revolute:
        lines.append(f"lumped mass {r.lumped_mass:g} kg per link end; elbow branches {r.branches.astype(int).tolist()}")
    elif alike:  # PRR legs alike
        lines += [f"lumped mass {r.lumped_mass:g} kg per link end (at a slider: riding with it); sliders "
                  f"{', '.join(f'{leg.slider_mass:g}' for leg in r.legs)} kg",
                  f"rails at {', '.join(f'{leg.rail_angle_deg:g}' for leg in r.legs)} deg; "
                  f"slider branches {r.branches.astype(int).tolist()}"]
    else:
        lines += [_leg_line(scenario, i) for i in range(3)]
        lines.append(f"lumped mass {r.lumped_mass:g} kg per link end" + ("" if r.all_revolute else
                                                                            " (at a slider: riding with it)"))
    if tr.kind == "circle":
        lines.append(f"trajectory: circle r = {tr.radius * 1e3:g} mm from ({tr.start[0]:g}, {tr.start[1]:g}) m, "
                     f"{tr.frequency:g} Hz, ramp {tr.ramp_time:g} s, phi amplitude {tr.orientation_amplitude:g} rad")
    else:
        lines.append(f"trajectory: {tr.kind}, {tr.duration:g} s")
    legend_box = ax.text(0.01, 0.99, "\n".join(lines), transform=ax.transAxes, va="top", fontsize=7.5,
                         bbox=dict(facecolor="w", edgecolor="0.8", alpha=0.9))
    # the rails with room for the labels beyond their hatching
    extra = np.concatenate([np.concatenate([ends, ends - 0.05 * side * (J @ r.rail_directions[i])])
                            for i, (ends, side) in rails.items()]) if rails else None
    (xl, yl) = workspace_limits(scenario, motion, 0.04, extra)
    if not r.all_revolute:  # wide enough for the legend above a tall robot (the 3-RRR's limits as they were)
        grow = max(0.0, 1.3 * (yl[1] - yl[0]) - (xl[1] - xl[0])) / 2.0
        xl = (xl[0] - grow, xl[1] + grow)
    ax.set_xlim(xl)
    # room for the legend of dimensions: four lines in 0.06 m, more for the lines of differing legs
    ax.set_ylim(yl[0], yl[1] + 0.06 + 0.016 * max(0, len(lines) - 4))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)  # where no line runs (the labels keep off it)
    if r.all_revolute:
        parts = "bases A, elbows B, platform joints C"
    elif r.prismatic.all():
        parts = "rails, sliders B, platform joints C"
    else:
        parts = "bases A, rails, elbows and sliders B, platform joints C"
    ax.set_title(f"The planar {robot_name(r)} robot at t = {t:g} s ({parts})")
    ax.grid(True, alpha=0.25)
    fig.canvas.draw()  # the layout (limits, aspect, legend) is final: the labels' places can be judged
    avoid = Shapes(obstacles(ax))
    placed = [legend_box]
    for text, candidates, style, strict in labels:
        place(ax, lambda o, text=text, style=style: ax.annotate(text, **{**o, **style}), candidates, placed, avoid,
              strict)
    return fig, placed


def robot_figure(scenario: Scenario, path: Path, t: float = 0.0, joint_motion=None) -> None:
    """The robot at the pose of time t: bases (RRR legs) or rails and sliders (PRR legs), links,
    platform, numbered joints, the trajectory of P and the dimensions of the scenario, no label
    over another or over a line (`robot_axes`). A PRR leg's rail is drawn over its slider's stroke
    along the run."""
    fig, _ = robot_axes(scenario, t, joint_motion)
    save_figure(fig, path)


# What an animation file can hold: a GIF stores each frame's delay in 1/100 s in 16 bits (0.01 s to
# 655 s: 100 to 0.0015 frames per second); a magnification beyond a million turns the largest
# deformation a model accepts (a quarter of a link) into a picture of nothing but it.
FPS_RANGE = (0.01, 100.0)
MAX_SCALE = 1e6


def animation_geometry(size: tuple[int, int] | None = None) -> tuple[tuple[float, float], float]:
    """(figure size in inches, dpi) of frames of `size` (width, height) pixels: the drawing's width
    stays ANIMATION_FIGSIZE's, the dpi scales with the pixel width (so everything grows together)."""
    if size is None:
        return ANIMATION_FIGSIZE, ANIMATION_DPI
    width, height = size
    dpi = ANIMATION_DPI * width / ANIMATION_SIZE[0]
    # matplotlib truncates inches x dpi to whole pixels: a hundredth of a pixel more keeps the size exact
    return ((width + 0.01) / dpi, (height + 0.01) / dpi), dpi


def check_animation_options(scale: float, fps: float, size: tuple[int, int] | None = None) -> None:
    """Refuse (ValueError naming the option) a magnification, frame rate or frame size an animation
    cannot use."""
    if size is not None:
        low, high = SIZE_RANGE
        if (len(size) != 2 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in size)
                or not all(low <= v <= high for v in size)):
            raise ValueError(f"--size {size!r}: width and height must be whole numbers of pixels in "
                             f"[{low}, {high}]")
        if not 0.25 <= size[1] / size[0] <= 4.0:
            raise ValueError(f"--size {size[0]}x{size[1]}: height / width must lie in [0.25, 4] (the robot "
                             "and its error trace need room in both directions)")
    if not (np.isfinite(scale) and 0 < scale <= MAX_SCALE):
        raise ValueError(f"--scale {scale!r}: the magnification must lie in (0, {MAX_SCALE:g}]")
    low, high = FPS_RANGE
    if not (np.isfinite(fps) and low <= fps <= high):
        raise ValueError(f"--fps {fps!r}: must lie in [{low:g}, {high:g}] frames per second (a GIF stores "
                         "each frame's delay in 1/100 s)")


def frame_indices(scenario: Scenario, frame_step: float) -> np.ndarray:
    """Indices of the output instants that are frames: every frame_step from 0 to the duration.
    Refuses a frame step that is not a positive whole multiple of the output step, no longer than
    the run."""
    h = scenario.discretization.output_step
    if not (np.isfinite(frame_step) and 0 < frame_step <= scenario.trajectory.duration * (1 + 1e-9)):
        raise ValueError(f"--frame-step {frame_step} s must be a positive whole multiple of "
                         f"discretization.output_step = {h} s, at most trajectory.duration = "
                         f"{scenario.trajectory.duration} s")
    ratio = frame_step / h
    if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio) or round(ratio) < 1:
        raise ValueError(f"--frame-step {frame_step} s must be a positive whole multiple of "
                         f"discretization.output_step = {h} s")
    return np.arange(0, len(scenario.output_times()), int(round(ratio)))


def frame_count(scenario: Scenario, frame_step: float) -> int:
    """len(frame_indices(scenario, frame_step)), without building them."""
    from planar_robot.limits import samples

    ratio = int(round(frame_step / scenario.discretization.output_step))
    return (samples(scenario.trajectory.duration, scenario.discretization.output_step) - 1) // ratio + 1


def animation_bytes(scenario: Scenario, models: int, frame_step: float, suffix: str = ".gif",
                    points_per_link: int = DEFAULT_POINTS, size: tuple[int, int] | None = None) -> dict[str, float]:
    """Estimated memory (bytes) of an animation, by part: `frames` (a GIF holds every frame:
    GIF_BYTES_PER_PIXEL per pixel; an MP4 none) and `shapes` (per model its centre lines and their
    magnified copy, the nominal robot and the rigid motion, at every output instant)."""
    from planar_robot.limits import MOTION_FLOATS, samples

    width, height = ANIMATION_SIZE if size is None else size
    frames = 0.0 if suffix == ".mp4" else frame_count(scenario, frame_step) * width * height * GIF_BYTES_PER_PIXEL
    n = samples(scenario.trajectory.duration, scenario.discretization.output_step)
    per_instant = 3 * 2 * points_per_link * 2  # floats of one robot's centre lines
    return {"frames": frames, "shapes": 8.0 * n * ((2 * models + 1) * per_instant + MOTION_FLOATS)}


def check_animation(scenario: Scenario, models: int, frame_step: float, path: Path, given: str | None = None,
                    size: tuple[int, int] | None = None) -> None:
    """Refuse (InputError), before anything is simulated, an animation whose estimated memory
    (`animation_bytes`) exceeds `planar_robot.limits.MEMORY_LIMIT`, naming the sizes and the options
    that set them, and an output file that cannot be created: its nearest existing folder is probed
    with a temporary file, removed at once (so a read-only place is found also for root and on a
    read-only file system). `given`: --out as the user wrote it."""
    from planar_robot.errors import InputError
    from planar_robot.limits import GIB, MEMORY_LIMIT

    path = Path(path)
    given = str(path) if given is None else given
    need = animation_bytes(scenario, models, frame_step, path.suffix, size=size)
    total = sum(need.values())
    if total > MEMORY_LIMIT:
        raise InputError(
            f"the animation would need about {total / GIB:.3g} GiB (limit {MEMORY_LIMIT / GIB:.3g} GiB): "
            f"{frame_count(scenario, frame_step)} frames held for the GIF ({need['frames'] / GIB:.3g} GiB; "
            f"--frame-step {frame_step:g} s over trajectory.duration = {scenario.trajectory.duration:g} s) "
            f"and the shapes of {models} model(s) at every output instant ({need['shapes'] / GIB:.3g} GiB; "
            f"discretization.output_step = {scenario.discretization.output_step:g} s): raise --frame-step or "
            "shorten the trajectory" + (" or a smaller --size" if size is not None else "")
            + (", or write .mp4 (streamed, no frame held)" if ".mp4" in animation_formats() else ""))
    folder = next(p for p in path.parents if p.exists())
    if not folder.is_dir():
        raise InputError(f"--out {given}: {folder} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{path.stem}.", suffix=".probe")
    except OSError as err:
        raise InputError(f"--out {given}: cannot write in {folder} ({err.strerror})") from None
    os.close(fd)
    os.unlink(probe)


class _TerminateAsExit:
    """Within the block, SIGTERM raises SystemExit(128 + SIGTERM) so that the unwinding removes the
    temporary file; only in the main thread and only where SIGTERM has its default action (a
    program's own handler is left alone). The previous handler is restored after."""

    def __enter__(self):
        import signal
        import threading

        self.installed = (threading.current_thread() is threading.main_thread()
                          and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)
        if self.installed:
            signal.signal(signal.SIGTERM, self._raise)
        return self

    @staticmethod
    def _raise(signum, frame):
        raise SystemExit(128 + signum)

    def __exit__(self, *exc):
        import signal

        if self.installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
        return False


def animate(scenario: Scenario, shapes: dict[str, LinkShapes], path: Path, scale: float = 20.0,
            fps: float = 25.0, frame_step: float = 0.02, progress: bool = False,
            joint_motion=None, size: tuple[int, int] | None = None) -> int:
    """Animation of the deformed robot (one frame per instant, every frame_step); returns the number
    of frames. Links drawn as their centre lines with the deformation magnified by `scale`, the
    nominal rigid robot in grey beneath, a trace of the platform error below. The still parts are
    drawn once and each frame redraws only the moving ones (blitting). `size`: (width, height) of
    the frames in pixels (default ANIMATION_SIZE; `animation_geometry`)."""
    from planar_robot.progress import progress_bar

    path = Path(path)
    if path.suffix not in animation_formats():
        raise ValueError(f"--out {path}: the animation is written as {' or '.join(animation_formats())} here"
                         + ("" if ".mp4" in animation_formats() else " (MP4 needs ffmpeg, not installed)"))
    check_animation_options(scale, fps, size)
    frames = frame_indices(scenario, frame_step)
    plt = pyplot()
    first = next(iter(shapes.values()))
    t = first.t
    motion = commanded_motion(scenario, t, joint_motion)
    nominal = straight_links(motion, scenario.robot)
    drawn_points = {}
    for name, sh in shapes.items():
        if len(sh.t) != len(t) or not np.allclose(sh.t, t):
            raise ValueError(f"shapes of '{name}' are not at the output instants of the others")
        drawn_points[name] = magnified(nominal, sh.points, scale)
    figsize, dpi = animation_geometry(size)
    fig = plt.figure(figsize=figsize, dpi=dpi)
    grid = fig.add_gridspec(2, 1, height_ratios=[3.2, 1.0], hspace=0.28)
    ax, trace = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    r = scenario.robot
    rails = {} if r.all_revolute else rail_segments(r, motion.joint, motion.vertex[0])
    everything = np.concatenate([nominal.reshape(-1, 2)] + [p[frames].reshape(-1, 2) for p in drawn_points.values()]
                                + [ends for ends, _ in rails.values()])
    lo, hi = everything.min(axis=0) - 0.02, everything.max(axis=0) + 0.02
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x (m)", fontsize=7, labelpad=1)
    ax.set_ylabel("y (m)", fontsize=7, labelpad=1)
    draw_bases(ax, r.base_joints if r.all_revolute else r.base_joints[~r.prismatic], 0.01)
    draw_rails(ax, rails, 0.01)
    hide = None if r.all_revolute else r  # a PRR leg's empty proximal slot (the paper's robot: as always)
    track = nominal_path(scenario)
    ax.plot(track[:, 0], track[:, 1], ":", color="0.5", lw=1.0)
    moving = draw_links(ax, nominal[0], NOMINAL, lw=3.5, label="nominal (rigid)", robot=hide)
    grey_platform = draw_platform(ax, motion.vertex[0], NOMINAL, alpha=0.5)
    moving.append(grey_platform)
    drawn = {}
    for j, ((name, sh), colour) in enumerate(zip(shapes.items(), COLOURS)):
        lines = draw_links(ax, nominal[0], colour, lw=2.4 if j == 0 else 1.3, label=name, robot=hide)
        patch = draw_platform(ax, motion.vertex[0], colour, alpha=0.3)
        drawn[name] = (lines, patch, magnified(motion.vertex, platform_vertices(scenario.robot, sh.pose)[0], scale))
        moving += lines + [patch]
        for channel, style in ((0, "-"), (1, "--")):
            trace.plot(t, 1e3 * sh.errors[:, channel], style, color=colour, lw=1.0,
                       label=f"{name} d{'xy'[channel]}")
    # the sliders ride the commanded motion (every model drives them along it), over the links' ends
    sliders = draw_sliders(ax, slider_corners(r, motion.elbow[0], 0.01), "0.6") if rails else []
    moving += sliders
    ax.legend(loc="lower left", fontsize=7)
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.text(0.98, 0.97, f"deformation x {scale:g}", transform=ax.transAxes, va="top", ha="right", fontsize=9)
    cursor = trace.axvline(0.0, color="k", lw=0.8)
    moving += [clock, cursor]
    trace.set_xlabel("time t (s)", fontsize=8)
    trace.set_ylabel("platform error (mm)", fontsize=8)
    trace.tick_params(labelsize=7)
    trace.grid(True, alpha=0.3)
    trace.legend(fontsize=6, ncol=2, loc="lower left")
    for artist in moving:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    try:
        with _TerminateAsExit():  # SIGTERM from here on: the temporary file is removed
            sink = FrameSink(path, fps, canvas.get_width_height())
            bar = progress_bar(frames, desc="animate", unit="frame", enabled=progress, leave=False)
            try:
                for n in bar:
                    canvas.restore_region(background)
                    for line, pts in zip(moving[:6], nominal[n].reshape(6, -1, 2)):  # the grey links
                        line.set_data(pts[:, 0], pts[:, 1])
                    grey_platform.set_xy(motion.vertex[n])
                    if sliders:
                        for slider, corners in zip(sliders, slider_corners(r, motion.elbow[n], 0.01)):
                            slider.set_xy(corners)
                    for name, (lines, patch, vertices) in drawn.items():
                        for line, p in zip(lines, drawn_points[name][n].reshape(6, -1, 2)):
                            line.set_data(p[:, 0], p[:, 1])
                        patch.set_xy(vertices[n])
                    clock.set_text(f"t = {t[n]:.3f} s")
                    cursor.set_xdata([t[n], t[n]])
                    for artist in moving:
                        artist.axes.draw_artist(artist)
                    sink.add(np.asarray(canvas.buffer_rgba()))
                sink.close()
            except BaseException:
                sink.discard()
                raise
    finally:
        plt.close(fig)
    return len(frames)


def mode_figures(modes: dict[str, ModeShapes], out: Path, magnification: float = 0.02,
                 prefix: str = "mode") -> list[str]:
    """One figure per mode: the locked robot in grey and each model's mode shape, its largest link
    displacement drawn as `magnification` metres. Returns the file names written; removes the
    `<prefix>_<k>.png` of higher k that an earlier, larger set left in `out`."""
    plt = pyplot()
    first = next(iter(modes.values()))
    count = min(len(m.frequencies) for m in modes.values())
    files = []
    for k in range(count):
        fig, ax = plt.subplots(figsize=(6.0, 4.8))
        draw_links(ax, first.nominal, NOMINAL, lw=3.5, label="locked robot")
        draw_platform(ax, first.nominal[:, PASSIVE, -1], NOMINAL, alpha=0.5)
        reference = first.displacement[k]
        parts = []
        for j, ((name, m), colour) in enumerate(zip(modes.items(), COLOURS)):
            d = m.displacement[k]
            sign = 1.0 if np.sum(d * reference) >= 0 else -1.0  # an eigenvector's sign is arbitrary
            shape = m.nominal + magnification * sign * d
            draw_links(ax, shape, colour, lw=2.4 if j == 0 else 1.3, label=name)
            draw_platform(ax, shape[:, PASSIVE, -1], colour, alpha=0.3)  # through the passive tips
            parts.append(f"{name} {m.frequencies[k]:.4g} Hz")
        pts = first.nominal.reshape(-1, 2)
        lo, hi = pts.min(axis=0) - 2 * magnification, pts.max(axis=0) + 2 * magnification
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.25)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, loc="lower left")
        ax.set_title(f"Mode {k + 1}: {', '.join(parts)}\n(largest link displacement drawn "
                     f"{1e3 * magnification:g} mm)", fontsize=9)
        name = f"{prefix}_{k + 1}.png"
        save_figure(fig, out / name)
        files.append(name)
    remove_stale_figures(out, count, prefix)
    return files


def remove_stale_figures(out: Path, count: int, prefix: str = "mode") -> None:
    """Remove the `<prefix>_<k>.png` of k above `count`: an earlier, larger set's, not of these modes."""
    for old in Path(out).glob(f"{prefix}_*.png"):
        k = old.stem.removeprefix(f"{prefix}_")
        if k.isascii() and k.isdigit() and old.name == f"{prefix}_{int(k)}.png" and int(k) > count:
            old.unlink()


def link_deflections(scenario: Scenario, shapes: dict[str, LinkShapes], joint_motion=None) -> dict[str, np.ndarray]:
    """Per model the tip deflection of each link relative to its nominal chord (n, 3, 2), m."""
    out = {}
    for name, sh in shapes.items():
        motion = commanded_motion(scenario, sh.t, joint_motion)
        out[name] = tip_deflection(sh.points, motion, scenario.robot)
    return out


def deflection_figure(t: np.ndarray, deflections: dict[str, np.ndarray], path: Path,
                      styles: dict[str, tuple] | None = None) -> None:
    """Tip deflection of each link against time, one panel per link, the models overlaid
    (`styles`: model -> (line style, width), `studies.report.MODEL_STYLES`)."""
    from planar_robot.units import channel_label, with_unit
    from studies.report import hidden_under

    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.2), sharex=True)
    hidden = hidden_under({m: [w[:, i, k] for k in (ACTIVE, PASSIVE) for i in range(3)]
                           for m, w in deflections.items()})
    for k, row in zip((ACTIVE, PASSIVE), axes):
        for i, ax in enumerate(row):
            for name, w in deflections.items():
                style, width = (styles or {}).get(name, ("-", 1.1))
                ax.plot(t, 1e3 * w[:, i, k], linestyle=style, lw=width,
                        label=name + (f" (under {hidden[name]})" if name in hidden else ""))
            ax.set_title(f"chain {i + 1}, {'active' if k == ACTIVE else 'passive'} link", fontsize=9)
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_ylabel(with_unit("tip deflection", "mm"))
            if k == PASSIVE:
                ax.set_xlabel(channel_label("t"))
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Tip deflection of each link relative to its nominal chord: v(L) - v(0) in the link frame")
    fig.tight_layout()
    save_figure(fig, path)
