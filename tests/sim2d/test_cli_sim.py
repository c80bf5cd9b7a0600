"""``workbench sim``: the files it writes and its errors."""

from __future__ import annotations

import argparse
import json

import pytest

from workbench.cli import sim as sim_cli
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan


def parse(argv):
    parser = argparse.ArgumentParser()
    sim_cli.register(parser.add_subparsers())
    return parser.parse_args(["sim", *argv])


def test_sim_writes_map_trajectories_landmarks_scene_and_metrics(tmp_path, capsys):
    world = FloorPlan.box_room(4.0, 3.0, name="box").save(tmp_path / "box.json")
    out = tmp_path / "run"
    args = parse(["--world", str(world), "--task", "wander", "--seconds", "6",
                  "--spawn", "1,1.5,0", "--out", str(out), "--json"])
    assert args.func(args) == 0
    for name in ("map.pgm", "map.yaml", "trajectory.csv", "trajectory.json",
                 "landmarks.json", "scene.html", "metrics.json"):
        assert (out / name).is_file(), name
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((out / "metrics.json").read_text())
    assert printed == saved
    assert saved["world"] == "box" and saved["sim_time_s"] == pytest.approx(6.0)
    assert "rmse_m" in saved["ate"] and "iou" in saved["map"]
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,gt_x_m,gt_y_m,gt_theta_rad,est_x_m")
    assert (out / "map.yaml").read_text().startswith("image: map.pgm")


def test_workbench_cli_does_not_import_sim2d_until_sim_runs():
    import subprocess
    import sys

    code = ("import sys, argparse; from workbench.cli import sim; "
            "p = argparse.ArgumentParser(); sim.register(p.add_subparsers()); "
            "print(any(m == 'sim2d' or m.startswith('sim2d.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


def test_bad_spawn_text_is_an_error(tmp_path):
    args = parse(["--spawn", "1,2", "--out", str(tmp_path / "x")])
    with pytest.raises(WorkbenchError, match="--spawn must be 'x,y,yaw'"):
        args.func(args)


def test_malformed_world_file_is_named(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    args = parse(["--world", str(bad), "--out", str(tmp_path / "x")])
    with pytest.raises(WorkbenchError, match="bad.json"):
        args.func(args)
