"""Skill registration: typed parameters with units, defaults, ranges; ports; errors."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from routing.errors import ConfigError
from routing.tree.registry import (
    Param,
    Port,
    Skill,
    SkillSpec,
    get_skill,
    load_skills,
    register_skill,
    unregister_skill,
)


def test_float_with_units_converts_to_the_declared_unit():
    p = Param("distance_m", "float", unit="m", min=0.0, max=2.0)
    assert p.coerce(0.3, "w") == 0.3
    assert p.coerce("30 cm", "w") == pytest.approx(0.3)
    assert p.coerce("250mm", "w") == pytest.approx(0.25)
    assert p.coerce(1, "w") == 1.0 and isinstance(p.coerce(1, "w"), float)
    assert Param("a", "float", unit="rad").coerce("90 deg", "w") == pytest.approx(np.pi / 2)
    assert Param("t", "float", unit="s").coerce("200 ms", "w") == pytest.approx(0.2)
    assert Param("v", "float", unit="m/s").coerce("5 mm/s", "w") == pytest.approx(0.005)


def test_wrong_unit_lists_the_accepted_units():
    p = Param("distance_m", "float", unit="m")
    with pytest.raises(ConfigError, match=r"^w: unit 's' is not a unit of length; accepted: m, cm, mm"):
        p.coerce("3 s", "w")
    with pytest.raises(ConfigError, match=r"expected a number in m"):
        p.coerce("far", "w")
    with pytest.raises(ConfigError, match=r"expected a number in m"):
        p.coerce(True, "w")


def test_range_and_choices():
    p = Param("force_n", "float", unit="N", min=0.0, max=5.0)
    with pytest.raises(ConfigError, match=r"7 N is above the maximum 5 N \(range \[0, 5 N\]\)"):
        p.coerce(7, "w")
    with pytest.raises(ConfigError, match=r"-1 N is below the minimum 0 N"):
        p.coerce(-1.0, "w")
    c = Param("mode", "str", choices=("rigid", "follow"))
    assert c.coerce("follow", "w") == "follow"
    with pytest.raises(ConfigError, match=r"'slide' is not allowed; valid: follow, rigid"):
        c.coerce("slide", "w")


def test_int_bool_vector_pose():
    assert Param("n", "int").coerce("4", "w") == 4
    with pytest.raises(ConfigError, match="expected an integer"):
        Param("n", "int").coerce(2.5, "w")
    assert Param("b", "bool").coerce("true", "w") is True
    with pytest.raises(ConfigError, match="expected true or false"):
        Param("b", "bool").coerce(1, "w")
    v = Param("p", "vector", unit="m", length=3, min=-1, max=1).coerce([0.1, 0, 0.2], "w")
    assert isinstance(v, np.ndarray) and v.tolist() == [0.1, 0.0, 0.2]
    with pytest.raises(ConfigError, match="expected 3 numbers, got 2"):
        Param("p", "vector", length=3).coerce([1, 2], "w")
    pose = Param("pose", "pose").coerce({"position_m": [0.4, 0.1, 0.2], "rpy_deg": [180, 0, 90]},
                                        "w")
    assert pose.shape == (4, 4)
    assert pose[:3, 3].tolist() == [0.4, 0.1, 0.2]
    # Rz(90) Ry(0) Rx(180): x axis -> +y, z axis -> -z
    assert np.allclose(pose[:3, 0], [0, 1, 0], atol=1e-12)
    assert np.allclose(pose[:3, 2], [0, 0, -1], atol=1e-12)
    with pytest.raises(ConfigError, match="a 4x4 pose needs a rotation block"):
        Param("pose", "pose").coerce(np.full((4, 4), 2.0).tolist(), "w")


def _spec(**kw) -> SkillSpec:
    return SkillSpec(name=kw.pop("name", "Tmp"), doc="tmp", **kw)


def test_register_rejects_bad_declarations():
    class BadUnit(Skill):
        SPEC = _spec(params=(Param("x", "float", unit="furlong"),))

    with pytest.raises(ConfigError, match=r"skill 'Tmp': x: unknown unit 'furlong'; valid:"):
        register_skill(BadUnit)

    class Reserved(Skill):
        SPEC = _spec(params=(Param("name", "str", default="a"),))

    with pytest.raises(ConfigError, match="reserved names"):
        register_skill(Reserved)

    class NoSpec(Skill):
        pass

    with pytest.raises(ConfigError, match="has no SPEC"):
        register_skill(NoSpec)


def test_ordered_parameters_are_checked_in_the_declaration_and_in_the_values():
    lo_hi = (Param("lo", "float", default=1.0), Param("hi", "float", default=2.0))

    class BadPair(Skill):
        SPEC = _spec(params=lo_hi, ordered=(("lo", "nope"),))

    with pytest.raises(ConfigError, match=r"ordered pair \('lo', 'nope'\): 'nope' is not a "
                                          r"float or int parameter"):
        register_skill(BadPair)

    class BadDefaults(Skill):
        SPEC = _spec(params=lo_hi, ordered=(("hi", "lo"),))

    with pytest.raises(ConfigError, match=r"defaults: Tmp.hi = 2.0 is above Tmp.lo = 1.0: "
                                          r"expected hi <= lo"):
        register_skill(BadDefaults)

    spec = _spec(params=lo_hi, ordered=(("lo", "hi"),))
    assert spec.resolve_params({"lo": 2.0}) == {"lo": 2.0, "hi": 2.0}
    with pytest.raises(ConfigError, match=r"^w: Tmp.lo = 3.0 is above Tmp.hi = 2.0: expected "
                                          r"lo <= hi$"):
        spec.resolve_params({"lo": 3.0}, "w")


def test_two_classes_with_one_name_are_an_error():
    class A(Skill):
        SPEC = _spec(name="Twice")

    class B(Skill):
        SPEC = _spec(name="Twice")

    register_skill(A)
    try:
        with pytest.raises(ConfigError, match="skill name 'Twice' is registered twice"):
            register_skill(B)
    finally:
        unregister_skill("Twice")


def test_spec_becomes_py_trees_ports_and_params():
    cls = get_skill("CheckValue")
    assert set(cls.INPUT_PORTS) == {"value"}
    assert cls.INPUT_PORTS["value"].data_type is float
    node = cls(name="c", expected="3 cm")
    assert node.params == {"expected": pytest.approx(0.03)}
    with pytest.raises(ConfigError, match="unknown parameter 'expectd' of skill CheckValue"):
        cls(name="c", expectd=1.0)
    with pytest.raises(ConfigError, match="missing parameter 'expected'"):
        cls(name="c")
    text = cls.SPEC.describe()
    assert "expected: float [m]" in text and "value: float [m]  (required)" in text


def test_an_exception_in_a_skill_is_its_failure():
    node = get_skill("Raise")(name="r", at_tick=2)
    node.setup_ports({}, "/")
    node.tick_once()
    assert node.status == Status.RUNNING
    node.tick_once()
    assert node.status == Status.FAILURE
    assert node.error == "RuntimeError: boom"
    assert "Traceback" in node.error_traceback


def test_setup_keeps_the_backend():
    node = get_skill("Counter")(name="c")
    sentinel = object()
    node.setup(backend=sentinel)
    assert node.backend is sentinel
    assert isinstance(node, py_trees.behaviour.Behaviour)


def test_load_skills_returns_the_registry():
    reg = load_skills()
    assert "Counter" in reg and reg["Counter"].SPEC.group == "testing"


def test_port_defaults_make_an_input_optional():
    port = Port("speed_m_s", "float", unit="m/s", default=0.01)
    info = port.info()
    assert info.has_default and info.default_value == 0.01


def test_a_broken_skill_module_is_named(tmp_path, monkeypatch):
    pkg = tmp_path / "brokenskills"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "good.py").write_text("X = 1\n")
    (pkg / "bad.py").write_text("import not_a_module_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match=r"could not import skill module brokenskills.bad: "
                                          r"ModuleNotFoundError: No module named 'not_a_module_xyz'"):
        load_skills(package="brokenskills")


def test_load_skills_imports_every_module_of_the_package(tmp_path, monkeypatch):
    pkg = tmp_path / "extraskills"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "wave.py").write_text(
        "from py_trees.common import Status\n"
        "from routing.tree.registry import Skill, SkillSpec, register_skill\n"
        "@register_skill\n"
        "class Wave(Skill):\n"
        "    SPEC = SkillSpec(name='Wave', doc='wave')\n"
        "    def update(self):\n"
        "        return Status.SUCCESS\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        reg = load_skills(package="extraskills")
        assert reg["Wave"].__module__ == "extraskills.wave"
    finally:
        unregister_skill("Wave")


def test_record_port_kinds_are_registered_once_and_checked():
    from routing.tree.registry import PORT_KINDS, register_port_kind

    class Record:
        pass

    class Other:
        pass

    register_port_kind("test_record", Record, "a record for this test")
    try:
        register_port_kind("test_record", Record, "again: a no-op")
        with pytest.raises(ConfigError, match="registered twice"):
            register_port_kind("test_record", Other, "another type")
        with pytest.raises(ConfigError, match="expected a new identifier"):
            register_port_kind("float", Other, "a parameter kind")
        assert Port("r", "test_record").data_type is Record
        SkillSpec("UsesRecord", outputs=(Port("r", "test_record", default_key="rec"),)).check()
        with pytest.raises(ConfigError, match="unknown kind 'test_recrod'"):
            SkillSpec("Typo", outputs=(Port("r", "test_recrod"),)).check()
        with pytest.raises(ConfigError, match="default_key must be a key name"):
            SkillSpec("BadKey", outputs=(Port("r", "test_record", default_key="/a b"),)).check()
        with pytest.raises(ConfigError, match="unknown kind"):  # params take no record kinds
            SkillSpec("RecordParam", params=(Param("r", "test_record"),)).check()
    finally:
        PORT_KINDS.pop("test_record", None)
