"""``routing bench ik``: JSON shape and content (numbers, not timings)."""

from __future__ import annotations

import json

import numpy as np

from routing.cli import main


def test_bench_json(capsys):
    assert main(["bench", "ik", "--json", "--repeats", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    for block in (out, out["slsqp"], out["dls"]):
        for task in ("global_rotation", "v_shape_rotation"):
            entry = block[task]
            for key in ("ms", "weighted_error", "iterations"):
                assert len(entry[key]) == 5, (task, key)
            assert all(t > 0 for t in entry["ms"])
            assert all(e > 0 for e in entry["weighted_error"])
    assert out["method"] == "fast"
    assert np.all(np.array(out["v_shape_rotation"]["grip_angle_deg"]) > [5, 15, 25, 35, 45])
    assert np.all(np.array(out["global_rotation"]["weighted_error"])
                  <= np.array(out["dls"]["global_rotation"]["weighted_error"]))


def test_bench_table_and_bad_repeats(capsys):
    assert main(["bench", "ik", "--repeats", "1"]) == 0
    text = capsys.readouterr().out
    assert "global_rotation" in text and "v_shape_rotation" in text and "slsqp ms" in text
    assert main(["bench", "ik", "--repeats", "0"]) == 2
    assert "--repeats: expected an integer >= 1" in capsys.readouterr().err
