"""Files of the legacy LWR joint convention (A2, A6 about +y) load converted, or are refused clearly.

The legacy files are written here the way the old flexirob wrote them: the same format without
the ``joint_convention`` field, joint arrays of the old signs, models trained on them.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from flexirob_core.cell.scene import scene_from_text, scene_path
from flexirob_core.errors import DatasetError, LearnerError, SessionError
from flexirob_core.learning.base import learner_class
from flexirob_core.learning.dataset import load_dataset
from flexirob_core.learning.model_file import load_model, save_model
from flexirob_core.persistence.session import Session, load_session, save_session
from flexirob_core.persistence.stream import StateStream
from flexirob_core.robot.joint_convention import JOINT_CONVENTION, LEGACY_SIGNS, legacy_to_public
from flexirob_core.robot.model import RobotModel
from flexirob_core.teaching.recorder import AreaRecord

S = LEGACY_SIGNS


@pytest.fixture(scope="module")
def legacy():
    """Samples of two areas around home in today's convention, and the same in the legacy one."""
    robot = RobotModel.lwr()
    rng = np.random.default_rng(5)
    q_pub = robot.home + rng.uniform(-0.25, 0.25, (120, 7))
    x = np.array([robot.fk_ee(q) for q in q_pub])
    dq = rng.normal(0.0, 0.1, (120, 7))
    areas = []
    for i, sl in enumerate((slice(0, 60), slice(60, 120))):
        n = sl.stop - sl.start
        areas.append(
            AreaRecord(
                name=f"area {i + 1}",
                q_init=q_pub[sl.start] * S,
                t=np.arange(n) * 0.05,
                x=x[sl],
                q=q_pub[sl] * S,
                dq=dq[sl] * S,
                force=np.zeros((n, 3)),
            )
        )
    return {"q": q_pub, "x": x, "dq": dq, "areas": areas}


def _legacy_stream(q_legacy: np.ndarray) -> StateStream:
    n = len(q_legacy)
    z3, z4 = np.zeros((n, 3), np.float32), np.tile(np.float32([0, 0, 0, 1]), (n, 1))
    return StateStream(
        rate_hz=50.0,
        joint_names=tuple(f"lwr_a{i}" for i in range(1, 8)),
        handles=("hand",),
        modes=("idle",),
        columns={
            "t": np.arange(n) * 0.02,
            "q": q_legacy.astype(np.float32),
            "dq": (0.5 * q_legacy).astype(np.float32),
            "hand_position": z3,
            "hand_orientation": z4,
            "elbow_position": z3.copy(),
            "elbow_orientation": z4.copy(),
            "force": np.zeros((n, 1, 3), np.float32),
            "mode": np.zeros(n, np.uint8),
        },
    )


def _as_legacy_file(path, dst):
    """The file as the old flexirob wrote it: no ``joint_convention`` in the manifest."""
    with zipfile.ZipFile(path) as zf:
        manifest, arrays = json.loads(zf.read("session.json")), zf.read("arrays.npz")
    assert manifest.pop("joint_convention") == JOINT_CONVENTION
    with zipfile.ZipFile(dst, "w") as zf:
        zf.writestr("session.json", json.dumps(manifest))
        zf.writestr("arrays.npz", arrays)
    return dst


def _legacy_scene_b() -> str:
    text = scene_path("B").read_text()
    new = "start_q = [0.3, -1.2, 0.0, 1.0, 0.0, -1.2, 0.0]"
    assert new in text
    return text.replace(new, "start_q = [0.3, 1.2, 0.0, 1.0, 0.0, 1.2, 0.0]")


def _trained(name: str, x: np.ndarray, q: np.ndarray, **options):
    learner = learner_class(name)(**options)
    learner.fit(x, q)
    return learner


@pytest.mark.parametrize(
    ("learner", "options"),
    [
        ("esn-ridge", {"seed": 1}),
        ("reservoir", {"seed": 1, "n_reservoir": 40, "max_epochs": 3}),
        ("issgpr", {}),
    ],
)
def test_a_legacy_session_loads_converted_with_its_model_exact(legacy, tmp_path, learner, options):
    x, q_legacy = legacy["x"], legacy["q"] * S
    old = _trained(learner, x, q_legacy, **options)
    config, arrays = old.export_params()
    session = Session(
        scene_name="B",
        scene_text=_legacy_scene_b(),
        areas=legacy["areas"],
        learner_name=learner,
        model=(config, arrays),
        stream=_legacy_stream(q_legacy[:20]),
    )
    path = _as_legacy_file(save_session(session, tmp_path / "new.flexirob"), tmp_path / "old.flexirob")
    loaded = load_session(path)

    a = loaded.areas[0]
    assert np.array_equal(a.q, legacy["q"][:60]) and np.array_equal(a.q_init, legacy["q"][0])
    assert np.array_equal(a.dq, legacy["dq"][:60]) and np.array_equal(a.x, x[:60])
    assert np.array_equal(loaded.stream.columns["q"], legacy_to_public(q_legacy[:20].astype(np.float32)))
    assert np.array_equal(loaded.stream.columns["dq"], legacy_to_public((0.5 * q_legacy[:20]).astype(np.float32)))
    assert scene_from_text(loaded.scene_text, "B").start_q == (0.3, -1.2, 0.0, 1.0, 0.0, -1.2, 0.0)
    # The converted model predicts exactly S times what the legacy model predicted.
    new = learner_class(learner).import_params(*loaded.model)
    assert np.array_equal(new.predict(x[:30]), old.predict(x[:30]) * S)
    assert any("model converted exactly" in n for n in loaded.migration_notes)
    assert any("120 samples" in n for n in loaded.migration_notes)
    # Saved again it is a current file: loads unchanged, no notes.
    again = load_session(save_session(loaded, tmp_path / "again.flexirob"))
    assert again.migration_notes == [] and np.array_equal(again.areas[1].q, legacy["q"][60:])
    assert np.array_equal(learner_class(learner).import_params(*again.model).predict(x[:5]), new.predict(x[:5]))


def test_a_legacy_model_that_cannot_be_converted_is_dropped_with_a_note(legacy, tmp_path):
    x, q_legacy = legacy["x"], legacy["q"] * S
    old = _trained("lwpr", x[:40], q_legacy[:40])
    session = Session(scene_name="A", areas=legacy["areas"], learner_name="lwpr", model=old.export_params())
    loaded = load_session(_as_legacy_file(save_session(session, tmp_path / "n.flexirob"), tmp_path / "o.flexirob"))
    assert loaded.model is None and loaded.learner_name == "lwpr"
    assert any("model dropped" in n and "retrain" in n for n in loaded.migration_notes)
    assert np.array_equal(loaded.areas[0].q, legacy["q"][:60])  # the samples are kept, converted


def test_an_unknown_joint_convention_is_refused(legacy, tmp_path):
    path = save_session(Session(scene_name="A", areas=legacy["areas"]), tmp_path / "s.flexirob")
    with zipfile.ZipFile(path) as zf:
        manifest, arrays = json.loads(zf.read("session.json")), zf.read("arrays.npz")
    manifest["joint_convention"] = "kuka-dh"
    bad = tmp_path / "bad.flexirob"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("session.json", json.dumps(manifest))
        zf.writestr("arrays.npz", arrays)
    with pytest.raises(SessionError, match=r"bad.flexirob: session.json: joint_convention 'kuka-dh' is unknown"):
        load_session(bad)


def test_a_current_session_is_not_converted(legacy, tmp_path):
    loaded = load_session(save_session(Session(scene_name="A", areas=legacy["areas"]), tmp_path / "s.flexirob"))
    assert loaded.migration_notes == [] and np.array_equal(loaded.areas[0].q, legacy["areas"][0].q)


def test_a_legacy_model_file_loads_converted(legacy, tmp_path):
    x, q_legacy = legacy["x"], legacy["q"] * S
    old = _trained("esn-ridge", x, q_legacy, seed=2)
    path = save_model(tmp_path / "m.npz", old)
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["__model__"]))
    assert meta.pop("joint_convention") == JOINT_CONVENTION
    arrays["__model__"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "old.npz", **arrays)
    assert np.array_equal(load_model(tmp_path / "old.npz").predict(x[:10]), old.predict(x[:10]) * S)
    assert np.array_equal(load_model(path).predict(x[:10]), old.predict(x[:10]))  # a current file as it is
    lw = _trained("lwpr", x[:30], q_legacy[:30])
    arrays = {k: v for k, v in np.load(save_model(tmp_path / "l.npz", lw), allow_pickle=False).items()}
    meta = json.loads(str(arrays["__model__"]))
    del meta["joint_convention"]
    arrays["__model__"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "old_lwpr.npz", **arrays)
    with pytest.raises(
        LearnerError, match=r"old_lwpr.npz: a 'lwpr' model trained in the legacy joint convention .* retrain"
    ):
        load_model(tmp_path / "old_lwpr.npz")


def test_dataset_files_name_their_convention(legacy, tmp_path):
    x, q = legacy["x"], legacy["q"]
    np.savez(tmp_path / "old.npz", x=x, q=q * S, joint_convention=np.array("legacy"))
    old = load_dataset(tmp_path / "old.npz")
    assert np.array_equal(old.q, q) and len(old.notes) == 1 and "legacy" in old.notes[0]
    np.savez(tmp_path / "new.npz", x=x, q=q, joint_convention=np.array("lwr4-public"))
    new = load_dataset(tmp_path / "new.npz")
    assert np.array_equal(new.q, q) and new.notes == ()
    # Unmarked (issue 27): today's convention, as written from the shipped URDF; the note says
    # how to mark an old file.
    np.savez(tmp_path / "unmarked.npz", x=x, q=q)
    unmarked = load_dataset(tmp_path / "unmarked.npz")
    assert np.array_equal(unmarked.q, q) and len(unmarked.notes) == 1
    assert "today's LWR convention" in unmarked.notes[0] and "joint_convention = 'legacy'" in unmarked.notes[0]
    np.savez(tmp_path / "bad.npz", x=x, q=q, joint_convention=np.array("mirrored"))
    with pytest.raises(DatasetError, match="joint_convention 'mirrored' is unknown"):
        load_dataset(tmp_path / "bad.npz")
    np.savez(tmp_path / "str.npz", x=x, q=q, note=np.array("hello"))
    with pytest.raises(DatasetError, match="array 'note' holds strings"):
        load_dataset(tmp_path / "str.npz")
    buf = io.BytesIO()
    np.savez(buf, x=x, q=q, joint_convention=np.array("x" * 40))
    (tmp_path / "long.npz").write_bytes(buf.getvalue())
    with pytest.raises(DatasetError, match="one string of ≤ 32 characters"):
        load_dataset(tmp_path / "long.npz")
