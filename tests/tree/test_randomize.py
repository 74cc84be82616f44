"""The randomize: section: validation at FILE:LINE:COL, pure sampling, application to the scene
and data, and `routing run --seed N` reproducing it."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from routing.errors import ConfigError
from routing.tree.loader import load_tree

REPO = Path(__file__).resolve().parents[2]

BASE = """\
name: rnd
data:
  points:
    guess: [0.40, -0.41, 0.05]
  vectors:
    slot: [1.0, 0.0, 0.0]
scene:
  cable: {preset: usb, length_m: 0.6}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708}
  fixtures:
    - {name: clip_b, position_m: [0.46, -0.16], yaw_rad: 0.0}
randomize:
RANDOMIZE
tree:
  skill: WriteValue
  params: {value: 1.0}
"""

GOOD = """\
  cable.preset: {choice: [usb, rope, tube], p: [0.5, 0.25, 0.25]}
  cable.shape: {choice: [straight, random]}
  cable.friction: {fraction: [-0.3, 0.3]}
  cable.bending_stiffness: {fraction: [-30 %, 30 %]}
  clamp.position_m: {offset: [-2 cm, 2 cm], also: [points.guess]}
  fixtures.clip_b.yaw_rad: {offset: [-5 deg, 5 deg], also: [vectors.slot]}
  data.points.guess: {offset: [[-1 cm, 1 cm], [-1 cm, 1 cm], [0, 0]]}
  sensor.noise_scale: {uniform: [0.8, 1.2]}"""


def _write(tmp_path: Path, randomize: str, name: str = "t.yaml") -> Path:
    p = tmp_path / name
    p.write_text(BASE.replace("RANDOMIZE", randomize), encoding="utf-8")
    return p


def test_sampling_is_a_pure_function_of_file_and_seed(tmp_path):
    p = _write(tmp_path, GOOD)
    a = [load_tree(p, seed=s).randomized["factors"] for s in range(6)]
    b = [load_tree(p, seed=s).randomized["factors"] for s in range(6)]
    assert a == b
    # different seeds give different episodes
    assert len({repr(x) for x in a}) == 6
    # one factor's draws do not depend on the other factors (own generator per factor)
    q = _write(tmp_path, "  clamp.position_m: {offset: [-2 cm, 2 cm], also: [points.guess]}",
               "q.yaml")
    for s in range(6):
        assert load_tree(q, seed=s).randomized["factors"]["clamp.position_m"] == \
            a[s]["clamp.position_m"]
    # changing a factor's range changes its draws
    r = _write(tmp_path, "  clamp.position_m: {offset: [-3 cm, 3 cm]}", "r.yaml")
    assert load_tree(r, seed=0).randomized["factors"]["clamp.position_m"] != \
        a[0]["clamp.position_m"]


def test_sample_is_applied_to_scene_and_data(tmp_path):
    from routing.scene import DLO_PRESETS

    p = _write(tmp_path, GOOD)
    for seed in range(8):
        tf = load_tree(p, seed=seed)
        f = tf.randomized["factors"]
        assert tf.scene.cable.preset.startswith(f["cable.preset"])
        base = DLO_PRESETS[f["cable.preset"]]
        assert tf.scene.cable.material.friction == pytest.approx(
            base.friction * (1 + f["cable.friction"]))
        assert -0.3 <= f["cable.friction"] <= 0.3
        assert tf.scene.cable.material.young_pa == pytest.approx(
            base.young_pa * (1 + f["cable.bending_stiffness"]))
        dx, dy = f["clamp.position_m"]
        assert max(abs(dx), abs(dy)) <= 0.02
        assert tf.scene.clamp.position_m == pytest.approx((0.40 + dx, -0.45 + dy))
        yaw = f["fixtures.clip_b.yaw_rad"]
        assert abs(yaw) <= math.radians(5) + 1e-12
        assert tf.scene.fixture("clip_b").yaw_rad == pytest.approx(yaw)
        ex, ey, ez = f["data.points.guess"]
        assert ez == 0.0 and max(abs(ex), abs(ey)) <= 0.01
        assert tf.randomized["data"]["points"]["guess"] == pytest.approx(
            [0.40 + dx + ex, -0.41 + dy + ey, 0.05])
        assert tf.randomized["data"]["vectors"]["slot"] == pytest.approx(
            [math.cos(yaw), math.sin(yaw), 0.0])
        assert tf.backend_options == {"tactile_noise_scale": f["sensor.noise_scale"]}
    # without a seed: the nominal file
    tf = load_tree(p)
    assert tf.scene.clamp.position_m == (0.40, -0.45) and tf.backend_options == {}


def test_choice_probabilities_are_respected(tmp_path):
    p = _write(tmp_path, "  cable.preset: {choice: [usb, rope], p: [0.9, 0.1]}")
    picks = [load_tree(p, seed=s).randomized["factors"]["cable.preset"] for s in range(60)]
    assert 45 <= picks.count("usb") <= 59


@pytest.mark.parametrize("text, at, words", [
    # at: the text where the error must point (its first character)
    ("  cable.colour: {choice: [red]}", "cable.colour", "unknown factor 'cable.colour'"),
    ("  cable.length_m: {uniform: [0.9, 0.5]}", "[0.9", "inverted range [0.9, 0.5]"),
    ("  cable.preset: {choice: [usb, rope], p: [0.5, 0.6]}", "[0.5", "sum to 1.1"),
    ("  cable.preset: {choice: [usb, rope], p: [1.0]}", "[1.0]", "list of 2 probabilities"),
    ("  cable.preset: {choice: [usb, cotton]}", "cotton", "'cotton' is not allowed"),
    ("  cable.friction: {uniform: [0.1, 0.2]}", "uniform", "'uniform' is not valid"),
    ("  fixtures.clip_z.yaw_rad: {offset: [-1, 1]}", "fixtures", "no fixture 'clip_z'"),
    ("  data.points.nope: {offset: [-1, 1]}", "data", "has no 'nope'"),
    ("  clamp.yaw_rad: {offset: [-3 s, 3 deg]}", "-3 s", "not a unit of the factor"),
    ("  clamp.position_m: {offset: [-1, 1], also: [points.missing]}", "points.missing",
     "no 'missing'"),
    ("  cable.shape: {choice: [straight], uniform: [0, 1]}", "{choice", "exactly one"),
    ("  cable.mass: {fraction: [-1.5, 0.3]}", "[-1.5", "lo > -1"),
])
def test_bad_randomize_input_names_file_line_col(tmp_path, text, at, words):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_tree(p, seed=0)
    msg = str(exc.value)
    assert msg.startswith(f"{p}:13:{text.index(at) + 1}: "), msg
    assert words in msg, msg
    # `routing validate` (no seed) reports the same error
    with pytest.raises(ConfigError, match=re.escape(words)):
        load_tree(p)


def test_sample_off_the_table_is_an_error_at_the_factor(tmp_path):
    p = _write(tmp_path, "  clamp.position_m: {offset: [2.0, 2.5]}")
    with pytest.raises(ConfigError, match=r"off the table") as exc:
        load_tree(p, seed=0)
    # at the factor that moved the clamp, with the episode's seed
    assert str(exc.value).startswith(f"{p}:13:3: randomize (episode seed 0): "
                                     "scene.clamp.position_m: "), str(exc.value)


def test_cable_routing_distribution_is_valid_and_varied():
    tree = REPO / "trees" / "cable_routing.yaml"
    tfs = [load_tree(tree, seed=s) for s in range(12)]
    presets = {tf.scene.cable.preset.split("-")[0] for tf in tfs}
    shapes = {tf.scene.cable.shape for tf in tfs}
    assert presets == {"usb", "rope", "tube"} and shapes == {"straight", "random"}
    for tf in tfs:
        f = tf.randomized["factors"]
        # the clip's slot direction in the tree follows the sampled clip yaw
        place = next(n for n in tf.root.iterate() if n.skill == "PlaceOnFixture")
        yaw = tf.scene.fixture("clip_b").yaw_rad
        d = place.params["slot_direction"]
        assert math.atan2(d[1], d[0]) == pytest.approx(yaw, abs=2e-3)
        assert abs(yaw - 1.3309) <= math.radians(3) + 1e-9
        # the grasp guess: clamp offset + its own error (<= 1 cm per axis)
        grasp = next(n for n in tf.root.iterate() if n.skill == "RobustGrasp")
        dx, dy = f["clamp.position_m"]
        err = grasp.params["point_m"][:2] - [0.40 + dx, -0.41 + dy]
        assert max(abs(err)) <= 0.01 + 1e-12


def test_routing_run_nominal_ignores_randomize(tmp_path, fake_backend):
    from routing.cli import main

    p = _write(tmp_path, GOOD)
    assert main(["run", str(p), "--backend", "fake", "--seed", "3", "--out",
                 str(tmp_path / "a")]) == 0
    assert main(["run", str(p), "--backend", "fake", "--seed", "3", "--nominal", "--out",
                 str(tmp_path / "b")]) == 0
    import json

    a = json.loads((tmp_path / "a" / "result.json").read_text())
    b = json.loads((tmp_path / "b" / "result.json").read_text())
    assert a["randomized"]["factors"] == load_tree(p, seed=3).randomized["factors"]
    assert b["randomized"]["nominal"] is True and "factors" not in b["randomized"]


def test_sensor_noise_scale_reaches_the_gelsight_simulation():
    pytest.importorskip("mujoco")
    from routing.errors import BackendError
    from sim.backend import _noise_scaled, create
    from sim.gelsight import GelSightParams

    base = GelSightParams()
    p = _noise_scaled(0.5)
    for b0, b in zip(base.background, p.background, strict=True):
        assert b.noise_std == pytest.approx(0.5 * b0.noise_std)
        assert b.drift_std == pytest.approx(0.5 * b0.drift_std)
        assert b.temporal_std == pytest.approx(0.5 * b0.temporal_std)
        assert b.level == b0.level  # only the noise, not the background level
    assert p.marker_noise_px == pytest.approx(0.5 * base.marker_noise_px)
    assert _noise_scaled(1.0) is None  # the defaults: episodes without the factor unchanged
    with pytest.raises(BackendError, match="tactile_noise_scale"):
        create(tactile_noise_scale=0.0)
