"""The demo's all-or-nothing output folder (cursorial.stages.StagedOutput)."""

import pytest

from cursorial.stages import StagedOutput
from robots.errors import CursorialError


def test_output_appears_only_on_commit(tmp_path):
    target = tmp_path / "a" / "b" / "demo"
    staged = StagedOutput(target).check()
    (staged.tmp / "report.md").write_text("new")
    assert not (tmp_path / "a").exists()  # nothing named after the target before commit
    assert staged.commit() == target
    assert (target / "report.md").read_text() == "new"
    assert sorted(p.name for p in (tmp_path / "a" / "b").iterdir()) == ["demo"]


def test_discard_leaves_nothing(tmp_path):
    staged = StagedOutput(tmp_path / "demo").check()
    (staged.tmp / "half.png").write_text("x")
    staged.discard()
    assert list(tmp_path.iterdir()) == []


def test_previous_output_is_replaced_whole(tmp_path):
    target = tmp_path / "demo"
    target.mkdir()
    (target / "demo.json").write_text("old")
    (target / "stale.png").write_text("old")
    staged = StagedOutput(target).check()
    (staged.tmp / "demo.json").write_text("new")
    staged.commit()
    assert sorted(p.name for p in target.iterdir()) == ["demo.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]


def test_foreign_folder_is_refused(tmp_path):
    (tmp_path / "thesis.tex").write_text("precious")
    with pytest.raises(CursorialError, match="not an output"):
        StagedOutput(tmp_path).check()
    assert [p.name for p in tmp_path.iterdir()] == ["thesis.tex"]
