"""The 3-D motion of a run as an animation (GIF, or MP4 where ffmpeg exists) and a film strip.

Frames are lists of :class:`dock_sim.markers.MarkerSpec` — the scene ``/dock/markers``
carries — taken from a bag's ``/dock/markers`` (:func:`frames_from_bag`) or built from
the model's states of an offline run (:func:`frames_from_docking_run`), so the
animation shows what RViz/Foxglove show. Two views: the whole system (left, fixed)
and a close-up of the wrist that follows the gyro point (right), with the time and
each lock's state written on every frame. :func:`film_strip` picks the key moments
(first contact or load, peak joint displacement, locks engaged / end) as one PNG.

Speed: frames are downsampled to ``fps`` (default 15) and the matplotlib artists are
created once and updated in place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import LIMITED_AMPLITUDE
from dock_sim import markers as M
from dock_sim.attitude import quat_to_matrix

FPS_DEFAULT = 15.0
#: Most frames of a report's animation (``dock report --max-frames``): a longer run is
#: sampled more sparsely (and played at that rate, so the GIF keeps real time).
DEFAULT_MAX_FRAMES = 300
CLOSE_UP_HALF_WIDTH = 0.35  # [m] of the wrist view
JOINT_LABELS = ("Gyro-X", "Gyro-Y", "Gyro-Z", "Slide-Z")
LOCK_ENGAGED = 2


class AnimationError(RuntimeError):
    """No frames to draw, or the output format is not available; the message says why."""


@dataclass
class Frame:
    """One instant: time [s], the scene, lock states (4,), joints (4,) [rad ×3, m]."""

    t: float
    markers: list[M.MarkerSpec]
    locks: list[int] = field(default_factory=lambda: [0, 0, 0, 0])
    joints: NDArray[np.float64] = field(default_factory=lambda: np.zeros(4))

    @property
    def contact(self) -> bool:
        return any(m.ns == "contact" for m in self.markers)


# ------------------------------------------------------------------ frames
def frame_times(t0: float, t1: float, fps: float) -> NDArray[np.float64]:
    n = max(int(math.floor((t1 - t0) * fps + 1e-9)) + 1, 1)
    return t0 + np.arange(n) / fps


def budget_fps(span: float, fps: float, max_frames: int | None) -> float:
    """``fps``, lowered so that ``span`` seconds give at most ``max_frames`` frames
    (:func:`frame_times`); None: no budget."""
    if max_frames is None or span <= 0.0:
        return fps
    if max_frames < 2:
        raise ValueError(f"max_frames: must be >= 2, got {max_frames}")
    return min(fps, (max_frames - 1) / span)


def frames_from_docking_run(run: Any, fps: float = FPS_DEFAULT) -> list[Frame]:
    """Frames of a :class:`dock_sim.docking_experiment.DockingRun` (offline, the model's states).

    The contact arrow of a frame is the largest contact force of the samples since the
    previous frame (as sim_node's markers), so millisecond contacts show.
    """
    from dock_sim.geometry import Contact, contact

    extra = run.scenario.extra(False)
    locked = run.mode == "rigid"
    locks = [LOCK_ENGAGED] * 4 if locked else [0] * 4
    out: list[Frame] = []
    prev = -1
    sc = run.scenario
    force = np.linalg.norm(run.force, axis=1)
    for tf in frame_times(float(run.t[0]), float(run.t[-1]), fps):
        i = min(int(np.searchsorted(run.t, tf - 1e-9)), len(run.t) - 1)
        held = None
        lo = min(prev + 1, i)  # the samples since the previous frame: lo..i
        j = lo + int(np.argmax(force[lo : i + 1]))
        if force[j] > 0.0:
            c = contact(run.state[j], extra, run.mechanism)
            held = Contact(math.nan, c.point, c.force_on_plate)
        prev = i
        specs = M.scene_markers(
            run.state[i],
            run.mechanism,
            damping=run.damping,
            lock_state=locks,
            contact=held,
            plate_radius=sc.plate_radius,
            probe_radius=sc.probe_radius,
            probe_offset=sc.probe_offset,
        )
        out.append(Frame(float(run.t[i]), specs, list(locks), run.state[i, [4, 5, 6, 10]].copy()))
    return out


def _spec_of(m: Any) -> M.MarkerSpec | None:
    """MarkerSpec of a decoded visualization_msgs/Marker (ADD only)."""
    if m.action != 0:
        return None
    kinds = {v: k for k, v in M.MARKER_TYPE.items()}
    kind = kinds.get(m.type)
    if kind is None:
        return None
    p, o = m.pose.position, m.pose.orientation
    return M.MarkerSpec(
        m.ns,
        m.id,
        kind,
        np.array([p.x, p.y, p.z]),
        np.array([o.w, o.x, o.y, o.z]),
        (m.scale.x, m.scale.y, m.scale.z),
        (m.color.r, m.color.g, m.color.b, m.color.a),
        tuple(np.array([q.x, q.y, q.z]) for q in m.points),
        m.text,
    )


def frames_from_bag(
    bag: str | Path,
    fps: float = FPS_DEFAULT,
    t_origin: float | None = None,
    max_frames: int | None = None,
) -> tuple[list[Frame], float]:
    """Frames from a bag's ``/dock/markers``, with lock states from ``/dock/damper_state``
    and joints from ``/joint_states`` (each the latest at or before the frame), and the
    frame rate they were taken at [Hz]: ``fps``, or lower for ``max_frames``
    (:func:`budget_fps`).

    ``t_origin``: simulated time shown as t = 0 (default: the first marker's stamp).

    Raises:
        AnimationError: the bag has no /dock/markers.
    """
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from dock_bag import BagReader
    from dock_common import topics
    from dock_msgs.msg import DamperState

    reader = BagReader(bag)
    markers, damper, joint_states = (
        topics.absolute(n) for n in (topics.MARKERS, topics.DAMPER_STATE, topics.JOINT_STATES)
    )
    if markers not in reader.topics:
        raise AnimationError(
            f"{bag} has no {markers} (recorded before sim_node "
            "published markers, or with marker_rate 0)"
        )
    wanted = [n for n in (markers, damper, joint_states) if n in reader.topics]
    classes = {markers: MarkerArray, damper: DamperState, joint_states: JointState}

    def stamp(h: Any) -> float:
        return h.stamp.sec + h.stamp.nanosec * 1e-9

    arrays: list[tuple[float, list[M.MarkerSpec]]] = []
    locks: list[tuple[float, list[int]]] = []
    joints: list[tuple[float, NDArray[np.float64]]] = []
    for msg in reader.messages(wanted):
        m = deserialize_message(msg.data, classes[msg.topic])
        if msg.topic == markers:
            if m.markers:
                specs = [s for s in (_spec_of(x) for x in m.markers) if s is not None]
                arrays.append((stamp(m.markers[0].header), specs))
        elif msg.topic == damper:
            locks.append((stamp(m.header), [int(v) for v in m.lock_state]))
        elif len(m.position) >= 4:
            joints.append((stamp(m.header), np.array(m.position[:4], dtype=float)))
    if not arrays:
        raise AnimationError(f"{bag}: {markers} holds no markers")
    arrays.sort(key=lambda a: a[0])
    locks.sort(key=lambda a: a[0])
    joints.sort(key=lambda a: a[0])
    t_m = np.array([a[0] for a in arrays])
    t_l = np.array([a[0] for a in locks])
    t_j = np.array([a[0] for a in joints])
    origin = float(t_m[0]) if t_origin is None else float(t_origin)
    out: list[Frame] = []
    last = -1
    first = float(t_m[0]) if t_origin is None else max(float(t_m[0]), float(t_origin))
    fps = budget_fps(float(t_m[-1]) - first, fps, max_frames)
    for tf in frame_times(first, float(t_m[-1]), fps):
        i = min(int(np.searchsorted(t_m, tf - 1e-9)), len(t_m) - 1)  # first at or after tf
        specs = list(arrays[i][1])
        # a contact shown by any array since the previous frame is kept (held) in this one
        if not any(s.ns == "contact" for s in specs):
            for k in range(i, last, -1):
                held = [s for s in arrays[k][1] if s.ns == "contact"]
                if held:
                    specs += held
                    break
        last = i
        lk = locks[max(int(np.searchsorted(t_l, tf + 1e-9)) - 1, 0)][1] if locks else [0] * 4
        jt = joints[max(int(np.searchsorted(t_j, tf + 1e-9)) - 1, 0)][1] if joints else np.zeros(4)
        out.append(Frame(float(t_m[i]) - origin, specs, lk, jt))
    return out, fps


# ------------------------------------------------------------------ drawing
def _box_faces(spec: M.MarkerSpec) -> list[NDArray[np.float64]]:
    R = quat_to_matrix(spec.orientation)
    h = 0.5 * np.asarray(spec.scale)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts = spec.position + (corners * h) @ R.T
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [pts[list(f)] for f in idx]


def _disc(spec: M.MarkerSpec, n: int = 28) -> NDArray[np.float64]:
    R = quat_to_matrix(spec.orientation)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 0.5 * spec.scale[0]
    local = np.column_stack([r * np.cos(a), r * np.sin(a), np.zeros(n)])
    return spec.position + local @ R.T


def _segment(spec: M.MarkerSpec) -> NDArray[np.float64]:
    R = quat_to_matrix(spec.orientation)
    h = 0.5 * spec.scale[2] * R[:, 2]
    return np.array([spec.position - h, spec.position + h])


def _is_disc(spec: M.MarkerSpec) -> bool:
    return spec.kind == M.CYLINDER and spec.scale[0] > 3.0 * spec.scale[2]


class _View:
    """One 3-D axes whose artists are created once per marker and updated in place."""

    def __init__(
        self, ax: Any, half_width: float, follow: bool, centre: NDArray[np.float64], px_per_m: float
    ) -> None:
        from matplotlib.ticker import MaxNLocator

        self.ax = ax
        self.half = half_width
        self.follow = follow
        self.centre = centre
        self.px_per_m = px_per_m  # for line widths and marker sizes
        self.artists: dict[tuple[str, int], Any] = {}
        ax.set_xlabel("X [m]", labelpad=-8)
        ax.set_ylabel("Y [m]", labelpad=-8)
        ax.set_zlabel("Z [m]", labelpad=-8)
        ax.tick_params(labelsize=6, pad=-2)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=18, azim=-60)
        self._limits(centre)

    def _limits(self, c: NDArray[np.float64]) -> None:
        h = self.half
        self.ax.set_xlim(c[0] - h, c[0] + h)
        self.ax.set_ylim(c[1] - h, c[1] + h)
        self.ax.set_zlim(c[2] - h, c[2] + h)

    def _width(self, diameter: float) -> float:
        return max(0.8, min(diameter * self.px_per_m / self.half * 0.3, 9.0))

    def update(self, specs: Sequence[M.MarkerSpec], centre: NDArray[np.float64]) -> None:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        if self.follow:
            self._limits(centre)
        seen = set()
        for s in specs:
            key = (s.ns, s.id)
            seen.add(key)
            art = self.artists.get(key)
            colour = s.color
            if s.kind == M.CUBE or _is_disc(s):
                verts = _box_faces(s) if s.kind == M.CUBE else [_disc(s)]
                if art is None:
                    art = Poly3DCollection(
                        verts, facecolor=colour[:3], edgecolor="k", linewidths=0.3, alpha=colour[3]
                    )
                    self.ax.add_collection3d(art)
                else:
                    art.set_verts(verts)
                    if s.kind == M.CUBE:  # a cube's colour follows its state (locks)
                        art.set_facecolor(colour[:3])
            elif s.kind == M.CYLINDER:
                seg = _segment(s)
                if art is None:
                    (art,) = self.ax.plot(
                        seg[:, 0],
                        seg[:, 1],
                        seg[:, 2],
                        color=colour[:3],
                        lw=self._width(s.scale[0]),
                        solid_capstyle="butt",
                    )
                else:
                    art.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
                    art.set_color(colour[:3])
            elif s.kind == M.SPHERE:
                size = (s.scale[0] / (2.0 * self.half) * self.px_per_m * 1.2) ** 2
                p = s.position
                if art is None:
                    art = self.ax.scatter(
                        [p[0]],
                        [p[1]],
                        [p[2]],
                        s=size,
                        color=colour[:3],
                        alpha=max(colour[3], 0.5),
                        depthshade=False,
                    )
                else:
                    art._offsets3d = ([p[0]], [p[1]], [p[2]])
            elif s.kind == M.ARROW and len(s.points) == 2:
                a, b = s.points
                if art is None:
                    (art,) = self.ax.plot(
                        [a[0], b[0]],
                        [a[1], b[1]],
                        [a[2], b[2]],
                        color=colour[:3],
                        lw=2.2,
                        marker=">",
                        markevery=[1],
                        ms=5,
                    )
                else:
                    art.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
            else:
                continue
            art.set_visible(True)
            self.artists[key] = art
        for key, art in self.artists.items():
            if key not in seen:
                art.set_visible(False)


def _gyro_point(specs: Sequence[M.MarkerSpec]) -> NDArray[np.float64]:
    for s in specs:
        if s.ns == "joints" and s.id == 0:
            return s.position
    return np.zeros(3)


def _wrist_centre(specs: Sequence[M.MarkerSpec]) -> NDArray[np.float64]:
    """Centre of the close-up: midway between the gyro point and the docking plate."""
    gyro = _gyro_point(specs)
    plate = next((s.position for s in specs if s.ns == "plate" and s.id == 0), gyro)
    return 0.5 * (gyro + plate)


def _lock_line(locks: Sequence[int]) -> str:
    return "locks: " + ", ".join(
        f"{n} {M.LOCK_NAMES.get(int(v), str(v))}" for n, v in zip(JOINT_LABELS, locks, strict=False)
    )


class _Scene:
    """A figure with the two views and the text, ready to draw any frame."""

    def __init__(
        self, first: Frame, title: str, size: tuple[float, float] = (8.0, 4.2), dpi: int = 80
    ) -> None:
        from dock_tools.figures.common import pyplot

        plt = pyplot()

        self.fig = plt.figure(figsize=size, dpi=dpi)
        gyro = _gyro_point(first.markers)
        base = next((s.position for s in first.markers if s.ns == "base" and s.id == 0), gyro)
        whole_c = 0.5 * (gyro + base)
        whole_half = 0.6 * float(np.linalg.norm(gyro - base)) + 1.0
        px = size[1] * dpi * 0.5
        self.whole = _View(
            self.fig.add_subplot(1, 2, 1, projection="3d"), whole_half, False, whole_c, px
        )
        self.close = _View(
            self.fig.add_subplot(1, 2, 2, projection="3d"),
            CLOSE_UP_HALF_WIDTH,
            True,
            _wrist_centre(first.markers),
            px,
        )
        self.whole.ax.set_title("whole system", fontsize=8)
        self.close.ax.set_title("wrist close-up (follows the gyro point)", fontsize=8)
        self.fig.subplots_adjust(left=0.0, right=1.0, bottom=0.08, top=0.86, wspace=0.02)
        self.fig.suptitle(title, fontsize=9, y=0.985)
        self.clock = self.fig.text(0.01, 0.93, "", fontsize=9, family="monospace")
        self.locks = self.fig.text(0.01, 0.02, "", fontsize=8, family="monospace")
        self.flag = self.fig.text(0.99, 0.93, "", fontsize=9, ha="right", color="#c00000")

    def draw(self, frame: Frame) -> list[Any]:
        self.whole.update(frame.markers, _gyro_point(frame.markers))
        self.close.update(frame.markers, _wrist_centre(frame.markers))
        self.clock.set_text(f"t = {frame.t:7.3f} s")
        self.locks.set_text(_lock_line(frame.locks))
        self.flag.set_text("contact" if frame.contact else "")
        return []


def render_animation(
    frames: Sequence[Frame], path: str | Path, title: str = "", fps: float = FPS_DEFAULT
) -> Path:
    """Write the frames as a GIF (Pillow) or, for a ``.mp4`` path, an MP4 (ffmpeg).

    Raises:
        AnimationError: no frames, or ``.mp4`` asked for where ffmpeg is missing.
    """
    from matplotlib import animation

    if not frames:
        raise AnimationError("no frames to animate")
    out = Path(path)
    if out.suffix.lower() == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise AnimationError("MP4 needs ffmpeg, which is not installed; use a .gif path")
        writer: Any = animation.FFMpegWriter(fps=fps, bitrate=1200)
    elif out.suffix.lower() == ".gif":
        writer = animation.PillowWriter(fps=fps)
    else:
        raise AnimationError(f"{out.name}: the animation must be a .gif or .mp4 file")
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = _Scene(frames[0], title)
    # the writer's own loop (matplotlib's "saving" pattern): one draw per frame, in
    # grab_frame. FuncAnimation.save drew every frame twice (its draw_idle after each
    # update, then grab_frame's savefig): half of dock report's time on a long bag.
    with writer.saving(scene.fig, str(out), scene.fig.dpi):
        for frame in frames:
            scene.draw(frame)
            writer.grab_frame()
    from dock_tools.figures.common import pyplot

    pyplot().close(scene.fig)
    return out


def key_moments(frames: Sequence[Frame]) -> list[tuple[str, int]]:
    """(label, frame index) of: first contact (or load), peak joint displacement
    (largest fraction of a Table 1 limited amplitude), locks engaged (all four), else
    the last frame. In time order, without duplicates."""
    out: list[tuple[str, int]] = [("start", 0)]
    first = next((i for i, f in enumerate(frames) if f.contact), None)
    if first is not None:
        out.append(("first contact / load", first))
    ratio = [float(np.max(np.abs(f.joints) / LIMITED_AMPLITUDE)) for f in frames]
    peak = int(np.argmax(ratio))
    if ratio[peak] > 0.0:
        out.append(("peak joint displacement", peak))
    engaged = next(
        (i for i, f in enumerate(frames) if all(v == LOCK_ENGAGED for v in f.locks)), None
    )
    if engaged is not None and engaged > 0:
        out.append(("locks engaged", engaged))
    else:
        out.append(("end", len(frames) - 1))
    seen: set[int] = set()
    unique = []
    for label, i in sorted(out, key=lambda a: a[1]):
        if i not in seen:
            seen.add(i)
            unique.append((label, i))
    return unique


#: Length of the film strip's scale bar [m].
SCALE_BAR_M = 0.1


def _scale_bar(ax: Any, centre: NDArray[np.float64], half_width: float) -> None:
    """A SCALE_BAR_M bar along X at the front bottom edge of a 3-D view of
    ``half_width`` about ``centre`` (its tick labels are hidden in the film strip, so
    this is what gives the picture its size), labelled in mm."""
    x0 = centre[0] - 0.9 * half_width
    y = centre[1] - 0.95 * half_width
    z = centre[2] - 0.95 * half_width
    ax.plot([x0, x0 + SCALE_BAR_M], [y, y], [z, z], color="k", lw=2.5, solid_capstyle="butt")
    ax.text(
        x0 + 0.5 * SCALE_BAR_M,
        y,
        z + 0.06 * half_width,
        f"{SCALE_BAR_M * 1e3:g} mm",
        ha="center",
        fontsize=7,
    )


def film_strip(frames: Sequence[Frame], path: str | Path, title: str = "", dpi: int = 90) -> Path:
    """One PNG with the wrist close-up at each key moment (:func:`key_moments`)."""
    from dock_tools.figures.common import pyplot

    plt = pyplot()

    if not frames:
        raise AnimationError("no frames for the film strip")
    moments = key_moments(frames)
    n = len(moments)
    fig = plt.figure(figsize=(2.6 * n, 3.1), dpi=dpi)
    for k, (label, i) in enumerate(moments):
        f = frames[i]
        centre = _wrist_centre(f.markers)
        view = _View(
            fig.add_subplot(1, n, k + 1, projection="3d"),
            CLOSE_UP_HALF_WIDTH,
            True,
            centre,
            3.1 * dpi * 0.6,
        )
        view.update(f.markers, centre)
        view.ax.set_xlabel("")
        view.ax.set_ylabel("")
        view.ax.set_zlabel("")
        view.ax.set_xticklabels([])
        view.ax.set_yticklabels([])
        view.ax.set_zticklabels([])
        view.ax.set_title(f"{label}\nt = {f.t:.3f} s", fontsize=8)
        _scale_bar(view.ax, centre, CLOSE_UP_HALF_WIDTH)
        locks = " ".join(M.LOCK_NAMES.get(int(v), "?")[0].upper() for v in f.locks)
        view.ax.text2D(
            0.5,
            -0.02,
            f"locks X Y Z S: {locks}",
            transform=view.ax.transAxes,
            ha="center",
            fontsize=7,
            family="monospace",
        )
    fig.suptitle(title, fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.04, top=0.8, wspace=0.0)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


_REPORT_FRAMES: dict[tuple[str, float, int | None], tuple[list[Frame], float]] = {}


def _report_frames(
    run: Any, summary: dict[str, Any], max_frames: int | None
) -> tuple[list[Frame], float] | None:
    """The frames of a report's run and their rate (cached for its two outputs); None
    when the bag has no /dock/markers (older bags, marker_rate 0): the report then has
    no animation."""
    key = (str(run.bag), float(run.origin), max_frames)
    if key not in _REPORT_FRAMES:
        origin = run.origin if run.time_base.startswith("header") else None
        try:
            _REPORT_FRAMES.clear()
            _REPORT_FRAMES[key] = frames_from_bag(run.bag, FPS_DEFAULT, origin, max_frames)
        except AnimationError:  # no /dock/markers: like any figure without its data
            _REPORT_FRAMES[key] = ([], FPS_DEFAULT)
    frames, fps = _REPORT_FRAMES[key]
    return (frames, fps) if frames else None


def _report_title(run: Any) -> str:
    name = Path(run.bag).name
    return f"{name}: {run.scenarios[0].name}" if run.scenarios else name


def report_animation(
    run: Any, summary: dict[str, Any], out: Path, max_frames: int | None = DEFAULT_MAX_FRAMES
) -> Path | None:
    """``animation.gif`` of a report (dock_tools.report.OUTPUTS), at most ``max_frames``
    frames; t = 0 as the report's."""
    got = _report_frames(run, summary, max_frames)
    if got is None:
        return None
    frames, fps = got
    return render_animation(frames, out / "animation.gif", _report_title(run), fps)


def report_film_strip(
    run: Any, summary: dict[str, Any], out: Path, max_frames: int | None = DEFAULT_MAX_FRAMES
) -> Path | None:
    """``film_strip.png`` of a report (dock_tools.report.OUTPUTS)."""
    got = _report_frames(run, summary, max_frames)
    return None if got is None else film_strip(got[0], out / "film_strip.png", _report_title(run))


def animate_bag(bag: str | Path, output: str | Path, fps: float = FPS_DEFAULT) -> list[Path]:
    """``animation.gif`` and ``film_strip.png`` of a bag into ``output`` (dock report).

    t = 0 is the first scenario's start time (/dock/scenario) when the bag has one.

    Raises:
        AnimationError: the bag has no /dock/markers.
    """
    from rclpy.serialization import deserialize_message

    from dock_bag import BagReader
    from dock_common import topics
    from dock_msgs.msg import ScenarioEvent

    reader = BagReader(bag)
    origin = None
    title = Path(bag).name
    event = topics.absolute(topics.SCENARIO_EVENT)
    if event in reader.topics:
        for msg in reader.messages([event]):
            ev = deserialize_message(msg.data, ScenarioEvent)
            origin, title = ev.start_time, f"{Path(bag).name}: {ev.scenario}"
            break
    frames, fps = frames_from_bag(bag, fps, origin)
    out = Path(output)
    return [
        render_animation(frames, out / "animation.gif", title, fps),
        film_strip(frames, out / "film_strip.png", title),
    ]


def animate_docking_run(run: Any, path: str | Path, fps: float = FPS_DEFAULT) -> list[Path]:
    """The animation of an offline docking run at ``path`` and its film strip beside it
    (``<stem>_film_strip.png``): ``dock simulate --scenario docking --animate FILE``."""
    frames = frames_from_docking_run(run, fps)
    out = Path(path)
    title = f"Section 6 docking, mode {run.mode} (offline model)"
    return [
        render_animation(frames, out, title, fps),
        film_strip(frames, out.with_name(f"{out.stem}_film_strip.png"), title),
    ]
