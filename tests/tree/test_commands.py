"""`routing validate | show | skills | export`: output, exit codes, no tracebacks."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from routing.cli import main


def _cli(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def test_validate_ok_and_errors(data_dir, write, capsys):
    good = data_dir / "with_includes.yaml"
    bad = write("bad.yaml", "tree:\n  sequence:\n    - skill: Countr\n")
    empty = write("empty.yaml", "")
    binary = write("bin.yaml", "")
    binary.write_bytes(b"\x00\x01\x02")
    code, out, err = _cli(["validate", str(good), str(bad), str(empty), str(binary)], capsys)
    assert code == 2
    assert f"{good}: ok (9 nodes, skills: CheckValue, MoveHand, WriteValue, 1 included file(s), " \
           "2 success criteria, scene)" in out
    assert f"{bad}:3:14: unknown skill 'Countr' (did you mean 'Counter'?)" in err
    assert f"{empty}:1:1: file is empty" in err
    assert f"{binary}:1:1: file contains NUL bytes" in err
    assert "3 of 4 file(s) invalid" in err
    code, _, _ = _cli(["validate", str(good)], capsys)
    assert code == 0


def test_validate_missing_file(capsys, tmp_path):
    code, _, err = _cli(["validate", str(tmp_path / "nope.yaml")], capsys)
    assert code == 2 and "nope.yaml: file not found" in err


def test_show_ascii_dot_png(data_dir, tmp_path, capsys):
    f = str(data_dir / "with_includes.yaml")
    code, out, _ = _cli(["show", f], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[1] == "[sequence] main memory=True"
    assert "├── [sequence] left memory=True  <- include (namespace /left/)" in lines
    assert any(line.endswith("WriteValue (value=0.45)  out -> /left/local") for line in lines)
    code, out, _ = _cli(["show", f, "--format", "dot"], capsys)
    assert code == 0 and out.startswith("digraph")
    assert "main -> left;" in out and "main -> right;" in out
    png = tmp_path / "t.png"
    code, _, _ = _cli(["show", f, "--format", "png", "--out", str(png)], capsys)
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = _cli(["show", f, "--format", "svg"], capsys)
    assert code == 2 and "unknown format 'svg'; valid: ascii, dot, png" in err


def test_skills_lists_and_describes(capsys):
    code, out, _ = _cli(["skills"], capsys)
    assert code == 0 and "Counter  [testing]" in out and "MoveHand  [testing]" in out
    code, out, _ = _cli(["skills", "MoveHand"], capsys)
    assert code == 0
    assert "q_rad: float [rad]  (default 0.5; range [-3.2, 3.2 rad]; units rad, deg)" in out
    assert "hand_q_rad: vector [rad]" in out
    code, _, err = _cli(["skills", "Teleport"], capsys)
    assert code == 2 and "unknown skill 'Teleport'; valid: " in err


def test_export_writes_xml(data_dir, tmp_path, capsys):
    out_file = tmp_path / "t.xml"
    code, _, _ = _cli(["export", str(data_dir / "run_ok.yaml"), "--out", str(out_file)], capsys)
    assert code == 0
    root = ET.parse(out_file).getroot()
    seq = root.find("BehaviorTree/Sequence")
    assert seq.attrib == {"name": "main", "memory": "true"}
    assert [c.tag for c in seq] == ["Counter", "CheckValue", "Timeout"]
