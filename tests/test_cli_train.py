"""`flexirob train` / `flexirob predict` end to end, and their bad-input paths (exit 1, one line)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from synthetic import two_area_dataset

from app.cli import main


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("data")
    x, q, area = two_area_dataset(180, seed=0)
    np.savez(d / "ds.npz", x=x, q=q, area=area, joint_convention=np.array("lwr4-public"))
    np.savez(d / "in.npz", x=x[::7])
    return d, x, q


@pytest.mark.parametrize("learner", ["reservoir", "esn-ridge"])
def test_train_then_predict(dataset, learner, capsys):
    d, x, q = dataset
    model, report, out = d / f"{learner}.npz", d / f"{learner}.json", d / f"{learner}-q.npz"
    assert (
        main(
            [
                "train",
                str(d / "ds.npz"),
                "--learner",
                learner,
                "--seed",
                "1",
                "--out",
                str(model),
                "--json",
                str(report),
            ]
        )
        == 0
    )
    r = json.loads(report.read_text())
    assert {"epochs", "mse", "mse_rad", "seconds", "converged", "learner", "samples"} <= set(r)
    assert r["learner"] == learner and r["samples"] == len(x) and r["converged"] and r["mse"] < 0.2
    with np.load(model, allow_pickle=False) as f:  # no pickle inside
        assert "__model__" in f.files
    assert main(["predict", str(model), str(d / "in.npz"), "--out", str(out)]) == 0
    with np.load(out, allow_pickle=False) as f:
        qp = f["q"]
    assert qp.shape == (len(x[::7]), 7)
    assert np.degrees(np.abs(qp - q[::7])).mean() < 10.0
    assert not list(d.glob(".*.tmp"))  # atomic writes leave no temp files


def _one_line_error(capsys, argv):
    capsys.readouterr()
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and "Traceback" not in err[0]
    return err[0]


def test_bad_files_and_values(dataset, tmp_path, capsys):
    d, x, q = dataset
    ds = str(d / "ds.npz")
    out = str(tmp_path / "m.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    np.savez(tmp_path / "nan.npz", x=np.full((30, 3), np.nan), q=np.zeros((30, 7)))
    np.savez(tmp_path / "noq.npz", x=x)
    np.savez(tmp_path / "short.npz", x=x[:5], q=q[:5])
    (tmp_path / "data.txt").write_text("1 2 3")
    assert "no such file" in _one_line_error(capsys, ["train", str(tmp_path / "missing.npz"), "--out", out])
    assert "not an .npz file" in _one_line_error(capsys, ["train", str(garbage), "--out", out])
    assert "NaN" in _one_line_error(capsys, ["train", str(tmp_path / "nan.npz"), "--out", out])
    assert "not a dataset" in _one_line_error(capsys, ["train", str(tmp_path / "noq.npz"), "--out", out])
    assert "too few" in _one_line_error(capsys, ["train", str(tmp_path / "short.npz"), "--out", out])
    # other suffixes go to the session loader when it exists, else "not a dataset"
    assert "not a" in _one_line_error(capsys, ["train", str(tmp_path / "data.txt"), "--out", out])
    assert "unknown learner" in _one_line_error(capsys, ["train", ds, "--learner", "magic", "--out", out])
    assert "--seed" in _one_line_error(capsys, ["train", ds, "--seed", "abc", "--out", out])
    assert "--max-epochs" in _one_line_error(capsys, ["train", ds, "--max-epochs", "0", "--out", out])
    assert "--mse-threshold" in _one_line_error(capsys, ["train", ds, "--mse-threshold", "nan", "--out", out])
    assert "--out" in _one_line_error(capsys, ["train", ds])
    assert "does not exist" in _one_line_error(
        capsys, ["train", ds, "--learner", "esn-ridge", "--out", str(tmp_path / "nodir" / "m.npz")]
    )
    assert not (tmp_path / "m.npz").exists()
    # predict
    assert "not a readable model" in _one_line_error(capsys, ["predict", str(garbage), ds, "--out", out])
    assert "not a flexirob model" in _one_line_error(capsys, ["predict", ds, ds, "--out", out])
    assert main(["train", ds, "--learner", "esn-ridge", "--out", out]) == 0
    assert "no array 'x'" in _one_line_error(capsys, ["predict", out, out, "--out", str(tmp_path / "q.npz")])
    np.savez(tmp_path / "x2.npz", x=np.zeros((4, 2)))
    assert "shape" in _one_line_error(
        capsys, ["predict", out, str(tmp_path / "x2.npz"), "--out", str(tmp_path / "q.npz")]
    )


def test_an_unmarked_dataset_trains_the_same_model_as_a_marked_one(dataset, capsys):
    """Issue 27: a dataset without joint_convention is today's convention (the shipped URDF's), so
    the same x, q train the same model marked or not; the note says how to mark an old file."""
    d, x, q = dataset
    np.savez(d / "unmarked.npz", x=x, q=q)
    models = {}
    for name in ("ds", "unmarked"):
        capsys.readouterr()
        out = d / f"same-{name}.npz"
        assert main(["train", str(d / f"{name}.npz"), "--learner", "esn-ridge", "--out", str(out), "--quiet"]) == 0
        err = capsys.readouterr().err
        models[name] = out
        if name == "unmarked":
            assert "no joint_convention" in err and "joint_convention = 'legacy'" in err
        else:
            assert "joint_convention" not in err
    assert main(["predict", str(models["ds"]), str(d / "in.npz"), "--out", str(d / "p1.npz")]) == 0
    assert main(["predict", str(models["unmarked"]), str(d / "in.npz"), "--out", str(d / "p2.npz")]) == 0
    with np.load(d / "p1.npz") as a, np.load(d / "p2.npz") as b:
        assert np.array_equal(a["q"], b["q"])
        assert np.degrees(np.abs(a["q"] - q[::7])).mean() < 10.0  # not A2, A6 negated
