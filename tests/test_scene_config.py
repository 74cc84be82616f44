"""routing.scene: presets, parsing and validation (pure data, no MuJoCo)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from routing.errors import ConfigError, RoutingError
from routing.scene import DLO_PRESETS, SceneConfig, default_scene, parse_scene


def test_five_presets_with_plausible_values():
    assert set(DLO_PRESETS) == {"usb", "power", "rope", "wire", "tube"}
    usb = DLO_PRESETS["usb"]
    assert usb.diameter_m == pytest.approx(0.004)
    # the power cable is the thickest and heaviest, the rope the limpest, the wire the stiffest
    assert max(DLO_PRESETS.values(), key=lambda p: p.diameter_m).name == "power"
    assert max(DLO_PRESETS.values(), key=lambda p: p.linear_density_kg_m).name == "power"
    assert min(DLO_PRESETS.values(), key=lambda p: p.bending_stiffness_nm2).name == "rope"
    assert max(DLO_PRESETS.values(), key=lambda p: p.young_pa).name == "wire"
    for p in DLO_PRESETS.values():
        assert 0.001 <= p.diameter_m <= 0.02
        assert 0.0 <= p.poisson < 0.5
        assert 0.1 <= p.friction <= 1.5
        # linear density within a factor 3 of a solid rod of density 300..3000 kg/m^3
        area = math.pi * p.diameter_m**2 / 4
        assert 300 * area / 3 <= p.linear_density_kg_m <= 9000 * area
        assert p.justification and p.description
    assert usb.bending_stiffness_nm2 == pytest.approx(3e7 * math.pi * 0.004**4 / 64)


def test_docs_justify_every_preset(repo_root):
    doc = (repo_root / "docs" / "scene.md").read_text()
    for name, p in DLO_PRESETS.items():
        assert f"`{name}`" in doc, name
        assert p.justification in doc, name


def test_defaults_and_full_parse():
    assert parse_scene({}) == SceneConfig()
    scene = parse_scene({
        "name": "demo",
        "cable": {"preset": "power", "length_m": 0.8, "shape": "random", "seed": 4},
        "clamp": {"position_m": [0.3, -0.4], "yaw_rad": 1.2},
        "fixtures": [{"name": "a", "position_m": [0.5, 0.1], "yaw_rad": 0.5},
                     {"name": "b", "position_m": [0.4, 0.3], "slot_width_m": 0.007}],
        "targets": {"end": [0.4, 0.3, 0.05]},
        "directions": {"follow": [0, 2, 0]},
    })
    assert scene.cable.preset == "power" and scene.cable.length_m == 0.8
    assert scene.cable.shape == "random" and scene.cable.seed == 4
    assert scene.cable.n_vertices == 41
    assert scene.clamp.position_m == (0.3, -0.4)
    assert [f.name for f in scene.fixtures] == ["a", "b"]
    assert scene.fixture("b").slot_width_m == 0.007
    assert scene.directions["follow"] == (0.0, 1.0, 0.0)
    assert scene.targets["end"] == (0.4, 0.3, 0.05)
    assert scene.fixture_names() == ("clamp", "a", "b")
    assert default_scene().cable.preset == "usb"


def test_custom_material_overrides_a_preset():
    scene = parse_scene({"cable": {"preset": "usb", "diameter_m": 0.005, "friction": 0.6}})
    m = scene.cable.material
    assert m.name == "usb-custom" and m.diameter_m == 0.005 and m.friction == 0.6
    assert m.linear_density_kg_m == DLO_PRESETS["usb"].linear_density_kg_m


@pytest.mark.parametrize("data, field, expected", [
    ({"cable": {"preset": "hdmi"}}, "scene.cable.preset", "valid: power, rope, tube, usb, wire"),
    ({"cable": {"length_m": -1.0}}, "scene.cable.length_m", "valid: 0.05 .. 5"),
    ({"cable": {"diameter_m": -0.004}}, "scene.cable.diameter_m", "valid: 0.0005 .. 0.03"),
    ({"cable": {"diameter_m": "thick"}}, "scene.cable.diameter_m", "expected a number"),
    ({"cable": {"shape": "spiral"}}, "scene.cable.shape", "valid: random, straight"),
    ({"cable": {"seed": 1.5}}, "scene.cable.seed", "expected an integer"),
    ({"cable": {"colour": "red"}}, "scene.cable.colour", "unknown key"),
    ({"cable": {"length_m": 3.0}}, "scene.cable.length_m", "ends off the table"),
    ({"fixtures": [{"name": "a", "position_m": [3.0, 0.0]}]}, "scene.fixtures.0.position_m",
     "off the table; valid: x in -0.28 .. 0.98, y in -0.78 .. 0.78 m"),
    ({"fixtures": [{"name": "a"}]}, "scene.fixtures.0", "missing required key 'position_m'"),
    ({"fixtures": [{"name": "a", "position_m": [0.5, 0]}, {"name": "a", "position_m": [0.5, 0.1]}]},
     "scene.fixtures.1.name", "duplicate fixture name"),
    ({"fixtures": [{"name": "a", "position_m": [0.5, 0], "slot_width_m": 0.01}]},
     "scene.fixtures.0.slot_width_m", "would not hold"),
    ({"fixtures": {"name": "a"}}, "scene.fixtures", "expected a list"),
    ({"clamp": {"position_m": [0.4]}}, "scene.clamp.position_m", "expected a list of 2 numbers"),
    ({"directions": {"up": [0, 0, 0]}}, "scene.directions.up", "non-zero"),
    ({"targets": {"t": [0, 0, float("nan")]}}, "scene.targets.t.2", "finite"),
    ({"table": {"size_m": [0.01, 1.0]}}, "scene.table.size_m", "valid: each 0.1 .. 5 m"),
    ({"cable": {"segment_length_m": 0.005}}, "scene.cable.segment_length_m", "too short"),
    ({"robot": {}}, "scene.robot", "unknown key 'robot'"),
    ([1, 2], "scene", "expected a mapping"),
])
def test_bad_input_names_the_field_and_the_valid_range(data, field, expected):
    with pytest.raises(ConfigError) as exc:
        parse_scene(data, source="trees/demo.yaml")
    msg = str(exc.value)
    assert isinstance(exc.value, RoutingError)
    assert msg.startswith("trees/demo.yaml: ")
    assert f"{field}:" in msg, msg
    assert expected in msg, msg


def test_locate_prefixes_the_yaml_position():
    calls = []

    def locate(path):
        calls.append(path)
        return "trees/demo.yaml:7:12"

    with pytest.raises(ConfigError, match=r"^trees/demo.yaml:7:12: scene.cable.preset: unknown"):
        parse_scene({"cable": {"preset": "x"}}, locate=locate)
    assert calls == [("cable", "preset")]


def test_scene_module_does_not_import_mujoco(repo_root: Path):
    tree = ast.parse((repo_root / "routing" / "scene.py").read_text())
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
             for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree)
              if isinstance(n, ast.ImportFrom) and n.module}
    assert "mujoco" not in names and "sim" not in names


def test_clamp_height_is_parsed_range_checked_and_raises_the_clamped_end():
    from sim.cable import cable_points_w

    scene = parse_scene({"clamp": {"height_m": 0.05}})
    assert scene.clamp.height_m == pytest.approx(0.05)
    pts = cable_points_w(scene)
    lying = cable_points_w(default_scene())
    assert pts[0, 2] - lying[0, 2] == pytest.approx(0.05)
    assert pts[1, 2] - lying[1, 2] == pytest.approx(0.05)  # the pinned edge is horizontal
    # on the table after the drape (usb: 0.29 m, sim.cable.drape_length_m) and not before
    assert np.allclose(pts[17:, 2], lying[17:, 2]) and pts[14, 2] - lying[14, 2] > 1e-4
    with pytest.raises(ConfigError, match="clamp.height_m"):
        parse_scene({"clamp": {"height_m": 0.5}})


def test_clamp_drape_is_elastic_by_default_or_a_stress_free_set_drop():
    from sim.cable import DRAPE_SET_LENGTH_M, cable_points_w, cable_rest_points_w

    elastic = parse_scene({"cable": {"preset": "wire"}, "clamp": {"height_m": 0.05}})
    assert elastic.clamp.drape == "elastic"
    rest = cable_rest_points_w(elastic)
    assert np.ptp(rest[:, 2]) == 0.0  # straight and level at rest, bent by its weight
    assert cable_points_w(elastic)[20, 2] - rest[-1, 2] < -0.01
    set_ = parse_scene({"cable": {"preset": "wire"}, "clamp": {"height_m": 0.05, "drape": "set"}})
    pts = cable_points_w(set_)
    assert np.array_equal(cable_rest_points_w(set_), pts)  # laid down bent: stress-free
    lying = pts[-1, 2]
    n_drop = int(round(DRAPE_SET_LENGTH_M / 0.02)) + 1
    assert np.allclose(pts[n_drop + 1:, 2], lying) and pts[n_drop - 2, 2] > lying
    for bad in ("plastic", 1, None):
        with pytest.raises(ConfigError, match=r"clamp\.drape: expected one of elastic, set"):
            parse_scene({"clamp": {"height_m": 0.05, "drape": bad}})


def test_hold_far_end_pins_both_ends_at_height():
    import mujoco

    from sim.world import build_world, cable_vertices

    scene = parse_scene({"cable": {"preset": "power", "length_m": 0.3},
                         "clamp": {"height_m": 0.05, "hold_far_end": True}})
    world = build_world(scene, robot=False)
    data = world.make_data()
    p0 = cable_vertices(world, data)
    assert np.allclose(p0[:, 2], p0[0, 2])  # initial shape at the clamp height all along
    for _ in range(int(0.5 / world.model.opt.timestep)):
        mujoco.mj_step(world.model, data)
    p1 = cable_vertices(world, data)
    assert np.abs(p1[[0, 1, -2, -1]] - p0[[0, 1, -2, -1]]).max() < 1e-6  # both ends held
    assert p1[:, 2].min() > 0.03  # a 0.3 m power cable sags less than 2 cm between them
    with pytest.raises(ConfigError, match="hold_far_end"):
        parse_scene({"clamp": {"hold_far_end": "yes"}})


def test_flap_stiffness_is_validated_and_only_for_flap_clips():
    base = {"name": "c", "position_m": [0.4, 0.0], "entrance": "flaps"}
    scene = parse_scene({"fixtures": [{**base, "flap_stiffness_nm_rad": 3e-6}]})
    assert scene.fixtures[0].flap_stiffness_nm_rad == 3e-6
    assert parse_scene({"fixtures": [base]}).fixtures[0].flap_stiffness_nm_rad is None
    with pytest.raises(ConfigError, match=r"flap_stiffness_nm_rad.*out of range"):
        parse_scene({"fixtures": [{**base, "flap_stiffness_nm_rad": 1.0}]})
    with pytest.raises(ConfigError, match=r"flap_stiffness_nm_rad.*only valid with entrance: flaps"):
        parse_scene({"fixtures": [{"name": "c", "position_m": [0.4, 0.0],
                                   "flap_stiffness_nm_rad": 3e-6}]})
