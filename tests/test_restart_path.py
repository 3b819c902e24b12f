"""What a restart of ``flexirob serve`` does before it is ready, and what it no longer does: a cleanly
closed journal is known from its last record (not replayed), and the command line imports only the
verb it runs. (The seconds are ``benchmarks/bench_restart.py``'s; no timing is asserted here.)"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import flexirob_core.persistence.journal as journal_module
from app.cli import VERB_MODULES, main
from flexirob_core.persistence.journal import JOURNAL_NAME, SessionJournal
from flexirob_core.persistence.session import Session
from flexirob_core.teaching.events import Event

ROOT = Path(__file__).resolve().parents[1]


def _journal(folder: Path, close: bool) -> Path:
    j = SessionJournal(folder, session=Session(scene_name="A"))
    j.append_event(Event(t=0.5, kind="mode", from_mode="holding", to_mode="gravity_compensation", reason="pushed"))
    if close:
        j.close()
    else:
        j.flush()
    return folder / JOURNAL_NAME


def test_a_closed_journal_is_not_replayed_an_open_one_is(tmp_path, monkeypatch):
    replayed: list[Path] = []
    real = journal_module._replay

    def spy(path):
        replayed.append(path)
        return real(path)

    monkeypatch.setattr(journal_module, "_replay", spy)
    closed = tmp_path / "closed"
    closed.mkdir()
    _journal(closed, close=True)
    assert SessionJournal.recover(closed) is None
    assert replayed == []  # known from the tail: ended cleanly
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    path = _journal(crashed, close=False)
    session = SessionJournal.recover(crashed)
    assert replayed == [path]
    assert session is not None and [e.kind for e in session.events] == ["mode"]


@pytest.mark.parametrize("tail", [b"", b'0000000 {"k":"close"}\n', b"garbage\n", b'{"k":"close"}'])
def test_a_journal_whose_tail_is_not_a_good_close_record_is_replayed(tmp_path, monkeypatch, tail):
    path = _journal(tmp_path, close=False)
    with open(path, "ab") as f:
        f.write(tail)
    replayed: list[Path] = []
    real = journal_module._replay
    monkeypatch.setattr(journal_module, "_replay", lambda p: replayed.append(p) or real(p))
    session = SessionJournal.recover(tmp_path)
    assert replayed == [path] and session is not None  # interrupted: recovered, the bad tail dropped


def test_the_command_line_imports_only_the_verb_it_runs(tmp_path):
    code = (
        "import sys; from app.cli import main; main(['scenes', 'list']); "
        "print(sorted(m for m in sys.modules if m.startswith('app.cli.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "['app.cli.scenes']"


def test_help_still_lists_every_verb(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert all(verb in text for verb in VERB_MODULES)
    with pytest.raises(SystemExit):
        main(["nosuchverb"])
    assert "invalid choice: 'nosuchverb'" in capsys.readouterr().err
