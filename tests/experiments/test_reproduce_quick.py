"""End to end: the README's main job, ``workbench reproduce --quick``, on generated data."""

import json

from workbench.cli import main


def test_reproduce_quick_writes_the_report_and_a_second_run_reuses_the_cache(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["reproduce", "--quick", "--out", str(out), "--jobs", "1", "--no-progress",
                 "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    md = (out / "report.md").read_text()
    for heading in ("Feature extractors", "Effect of training size", "Scene analysis + ACF"):
        assert heading in md
    assert "| 900 | 48 |" in md  # the thesis row of 900 images, trained on 48 in quick runs
    assert "0.800" in md  # the thesis's raw door AP (6.2.2) stands beside ours
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3
    rows = first["experiments"]["scene_analysis"]
    assert set(rows) == {f"{c}/{p}" for c in ("doors-full", "doors-partial", "text-sign")
                         for p in ("raw", "overlay", "prior")}
    assert first["cache_misses"] > 0
    # text + sign in prior mode also scans the wall views (TEXT_SIGN_ACF); the others not
    assert "Rows text-sign/prior (text, sign) also scan the wall views" in md

    assert main(["reproduce", "--quick", "--out", str(out), "--jobs", "1", "--no-progress",
                 "--json"]) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["cache_misses"] == 0
    assert second["cache_hits"] == first["cache_misses"] + first["cache_hits"]
    assert second["experiments"] == first["experiments"]


def test_the_scene_table_says_which_rows_have_thin_object_models():
    from workbench.experiments.reproduce import _thin_note

    thin = {"stretch": 3.0, "n_models": 2}
    rows = {"doors-full/raw": {"thin": thin}, "doors-full/prior": {"thin": thin},
            "doors-partial/raw": {"thin": {"stretch": 3.0, "skipped": "no class has 8 boxes"}},
            "text-sign/raw": {}}
    note = _thin_note(rows)
    assert "doors-full/raw, doors-full/prior also have thin-object models" in note
    assert "stretched 3x" in note and "partial" not in note
    assert _thin_note({"text-sign/raw": {}, "x": "an error"}) == ""


def test_the_scene_table_says_which_rows_scan_the_wall_views():
    from workbench.experiments.reproduce import _views_note

    rows = {"text-sign/raw": {}, "text-sign/prior": {"wall_views": ["text", "sign"]},
            "doors-full/prior": {"wall_views": []}, "x": "an error"}
    note = _views_note(rows)
    assert note.startswith("Rows text-sign/prior (text, sign) also scan the wall views")
    assert "doors" not in note and "AcfOptions.wall_views" in note
    assert _views_note({"text-sign/raw": {}}) == ""
