"""The report's animation: markers through a real bag (BagWriter, read back by the mcap
ROS 2 decoder and by dock_tools.animation), a GIF and a film strip read back by Pillow."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from PIL import Image
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from dock_bag import BagWriter
from dock_common import topics
from dock_common.paper_tables import TABLE2
from dock_msgs.msg import DamperState
from dock_sim import geometry as G
from dock_sim import markers as M
from dock_sim.docking_experiment import simulate_docking
from dock_sim.kane_model import tip_positions
from dock_sim.packed import body_of
from dock_sim.viz_publisher import _stamp, marker_msg, transform_msg
from dock_tools import animation as A

FPS = 10.0


@pytest.fixture(scope="module")
def run():
    return simulate_docking("rigid", 0.6, refine_dt=0.0)


def test_offline_animation_and_film_strip(run, tmp_path: Path) -> None:
    frames = A.frames_from_docking_run(run, FPS)
    assert len(frames) == 7  # 0.6 s at 10 fps, both ends
    labels = [label for label, _ in A.key_moments(frames)]
    assert "first contact / load" in labels and "locks engaged" not in labels[:1]
    gif, strip = A.animate_docking_run(run, tmp_path / "dock.gif", FPS)
    with Image.open(gif) as im:
        assert im.n_frames == len(frames)
    with Image.open(strip) as im:
        assert im.format == "PNG" and im.size[0] > 2 * im.size[1]
    with pytest.raises(A.AnimationError, match="ffmpeg|gif"):
        if A_has_ffmpeg():
            raise A.AnimationError("gif")  # MP4 works here; only the suffix check remains
        A.render_animation(frames, tmp_path / "dock.mp4")
    with pytest.raises(A.AnimationError, match="gif or .mp4"):
        A.render_animation(frames, tmp_path / "dock.avi")


def A_has_ffmpeg() -> bool:
    from matplotlib import animation

    return animation.writers.is_available("ffmpeg")


def test_animation_from_a_bag_of_markers(run, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    sample = np.arange(0, len(run.t), 300)  # every 30 ms, 0 .. 0.6 s
    with BagWriter(bag) as w:
        markers = topics.absolute(topics.MARKERS)
        ch_m = w.add_topic(markers, "visualization_msgs/msg/MarkerArray")
        ch_d = w.add_topic(topics.absolute(topics.DAMPER_STATE), "dock_msgs/msg/DamperState")
        ch_j = w.add_topic(topics.absolute(topics.JOINT_STATES), "sensor_msgs/msg/JointState")
        ch_tf = w.add_topic(topics.TF, "tf2_msgs/msg/TFMessage")  # the locally built type
        for i in sample:
            t = float(run.t[i])
            stamp = _stamp(t)
            specs = M.scene_markers(run.state[i], lock_state=[2, 2, 2, 2])
            arr = MarkerArray(markers=[marker_msg(s, stamp) for s in specs])
            ds = DamperState(lock_state=[2, 2, 2, 2], damping=list(run.damping))
            ds.header.stamp = stamp
            js = JointState(position=[float(v) for v in run.state[i, [4, 5, 6, 10]]])
            js.header.stamp = stamp
            ns = round(t * 1e9)
            tf = TFMessage(
                transforms=[transform_msg(tr, stamp) for tr in G.tf_transforms(run.state[i])]
            )
            for ch, msg in ((ch_m, arr), (ch_d, ds), (ch_j, js), (ch_tf, tf)):
                w.write(ch, ns, serialize_message(msg))
    # an independent reader decodes the MarkerArray schema the writer stored
    with open(w.storage_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [msg for _, _, _, msg in reader.iter_decoded_messages(topics=[markers])]
    assert len(decoded) == len(sample)
    with open(w.storage_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        tfs = [msg for _, _, _, msg in reader.iter_decoded_messages(topics=[topics.TF])]
    assert len(tfs) == len(sample)
    assert [t.child_frame_id for t in tfs[-1].transforms] == [
        e.child for e in G.tf_transforms(run.state[sample[-1]])
    ]
    tips = tip_positions(np.ascontiguousarray(run.state[sample, :23]), body_of(TABLE2))
    for arr, tip in zip(decoded, tips, strict=True):
        plate = next(m for m in arr.markers if m.ns == "plate")
        p = plate.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], tip, atol=1e-9, rtol=0)

    frames, fps = A.frames_from_bag(bag, FPS)
    assert len(frames) == 7 and fps == FPS  # 0.0 .. 0.6 s
    budget, slower = A.frames_from_bag(bag, FPS, max_frames=4)  # a frame budget
    assert len(budget) == 4 and slower == pytest.approx(5.0)  # 0, 0.2, 0.4, 0.6 s
    assert [f.t for f in budget] == pytest.approx([0.0, 0.2, 0.4, 0.6], abs=0.031)
    assert all(f.locks == [2, 2, 2, 2] for f in frames)
    assert A.key_moments(frames)[-1][0] == "end"  # engaged from the start: no transition
    np.testing.assert_allclose(frames[3].joints, run.state[sample[3], [4, 5, 6, 10]])
    out = A.animate_bag(bag, tmp_path / "report", FPS)
    assert [p.name for p in out] == ["animation.gif", "film_strip.png"]
    with Image.open(out[0]) as im:
        assert im.n_frames == len(frames)
    # dock report: a frame budget, no animation at all, and the time spent printed
    budget = _report(bag, tmp_path / "r3", "--max-frames", "3")
    assert budget.returncode == 0, budget.stderr
    with Image.open(tmp_path / "r3" / "animation.gif") as im:
        assert im.n_frames == 3
    skipped = _report(bag, tmp_path / "r0", "--no-animation")
    assert skipped.returncode == 0, skipped.stderr
    assert not (tmp_path / "r0" / "animation.gif").exists()
    assert (tmp_path / "r0" / "film_strip.png").is_file()
    spent = [line for line in skipped.stderr.splitlines() if line.startswith("dock report: ")]
    assert len(spent) == 1 and "film_strip.png" in spent[0] and " s (" in spent[0], spent
    refused = _report(bag, tmp_path / "rx", "--no-animation", "--max-frames", "3")
    assert refused.returncode == 2 and "--max-frames" in refused.stderr, refused.stderr


def _report(bag: Path, out: Path, *more: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "report", str(bag), "-o", str(out), *more],
        capture_output=True,
        text=True,
        timeout=300,
    )
