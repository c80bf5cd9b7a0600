"""``workbench reproduce --acf JSON``: detector options for every experiment, checked first."""

import pytest

import workbench.experiments as experiments
from workbench.cli import main


@pytest.mark.parametrize("value, message", [
    ("{n_jitter: 12", "--acf is not JSON"),
    ("[12]", "--acf must be a JSON object"),
    ('{"n_jiter": 12}', "--acf names an option AcfOptions does not have"),
    ('{"n_jitter": -1}', "n_jitter must be >= 0"),
])
def test_bad_acf_overrides_are_a_user_error_before_anything_runs(tmp_path, capsys, monkeypatch,
                                                                 value, message):
    def never(*args, **kwargs):
        raise AssertionError("reproduce ran with bad options")

    monkeypatch.setattr(experiments, "reproduce", never)
    assert main(["reproduce", "--quick", "--out", str(tmp_path), "--acf", value]) == 2
    assert message in capsys.readouterr().err


def test_acf_overrides_reach_the_reproduction_options(tmp_path, monkeypatch):
    seen = {}

    def fake(options, out, **kwargs):
        seen["acf"] = options.acf
        raise SystemExit(0)

    monkeypatch.setattr(experiments, "reproduce", fake)
    with pytest.raises(SystemExit):
        main(["reproduce", "--quick", "--out", str(tmp_path), "--acf",
              '{"n_jitter": 12, "n_weak": [32, 128]}'])
    assert seen["acf"] == {"n_jitter": 12, "n_weak": [32, 128]}
