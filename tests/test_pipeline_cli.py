"""Integration: the headless CLI verbs (teach, evaluate, reproduce) end to end, and their
one-line errors. (A separate module from test_pipeline.py so that parallel test workers can
share the slow integration work.)"""

from __future__ import annotations

import json

import pytest

from app.cli import main
from flexirob_core.evaluation import pipeline
from flexirob_core.persistence.session import load_session, save_session

pytestmark = pytest.mark.slow


def test_cli_teach_and_evaluate(tmp_path, capsys):
    out = tmp_path / "c.session"
    assert main(["teach", "C", "--out", str(out), "--quiet"]) == 0
    assert "taught scene C" in capsys.readouterr().out
    session = load_session(out)
    pipeline.train(session, "esn-ridge")
    save_session(session, out)
    report = tmp_path / "eval.json"
    assert main(["evaluate", str(out), "--json", str(report)]) == 0
    text = capsys.readouterr().out
    assert "interpolation" in text and "baseline" in text
    data = json.loads(report.read_text())
    assert data["scene"] == "C" and len(data["points"]) == 2
    assert load_session(out).evaluation is not None  # stored in the session


def test_cli_bad_inputs_are_one_line(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "missing.session")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.session" in err[0]
    assert main(["reproduce", "--setups", "A,Q"]) == 1
    assert "unknown setup 'Q'" in capsys.readouterr().err
    assert main(["reproduce", "--learners", "nope"]) == 1
    assert "unknown learner 'nope'" in capsys.readouterr().err
    assert main(["teach", "A", "--out", str(tmp_path / "no" / "dir.session")]) == 1
    assert "does not exist" in capsys.readouterr().err


def test_cli_reproduce_json_contract(tmp_path, capsys):
    report = tmp_path / "t2.json"
    figures = tmp_path / "figs"
    code = main(
        [
            "reproduce",
            "--setups",
            "D",
            "--learners",
            "esn-ridge",
            "--workers",
            "1",
            "--json",
            str(report),
            "--figures",
            str(figures),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "Table II" in out and "paper" in out and "ours" in out
    data = json.loads(report.read_text())
    d = data["D"]
    assert len(d["points"]) == 2 and all(p > 100 for p in d["points"])
    assert {"epochs", "mse", "areas"} <= set(d)
    for name in ("left", "right", "interpolation"):
        a = d["areas"][name]
        assert {"error_mm_mean", "error_mm_std", "collisions", "trajectories", "baseline_collisions"} <= set(a)
    assert (figures / "setup_D.png").stat().st_size > 10_000
