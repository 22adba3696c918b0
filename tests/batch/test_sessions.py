"""Sessions of a batch: discovery from files, folders and globs; run-folder names."""

from __future__ import annotations

import os

import pytest

from pointshape.batch import discover_sessions, run_folder_name
from pointshape.errors import ConfigError


@pytest.fixture()
def tree(tmp_path):
    for name in ("a", "b", "c"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "recording.txt").write_text("x\n")
    (tmp_path / "folder_session").mkdir()
    return tmp_path


class TestDiscoverSessions:
    def test_glob_matches_sorted_one_session_each(self, tree):
        sessions = discover_sessions([str(tree / "*" / "recording.txt")])
        assert [s.input for s in sessions] == [tree / n / "recording.txt" for n in "abc"]

    def test_files_and_folders_in_the_order_given(self, tree):
        sessions = discover_sessions(
            [str(tree / "c" / "recording.txt"), str(tree / "folder_session")]
        )
        assert [s.input for s in sessions] == [
            tree / "c" / "recording.txt",
            tree / "folder_session",
        ]

    def test_recursive_glob(self, tree):
        sessions = discover_sessions([str(tree / "**" / "recording.txt")])
        assert len(sessions) == 3

    def test_same_input_twice_is_one_session(self, tree, monkeypatch):
        monkeypatch.chdir(tree)
        sessions = discover_sessions(
            ["a/recording.txt", str(tree / "a" / "recording.txt"), "a/*.txt"]
        )
        assert len(sessions) == 1

    def test_missing_plain_path_is_kept_for_its_own_error(self, tree):
        sessions = discover_sessions([str(tree / "nope.txt")])
        assert sessions[0].input == tree / "nope.txt"

    def test_glob_matching_nothing_is_a_config_error(self, tree):
        with pytest.raises(ConfigError, match=r"matches no file"):
            discover_sessions([str(tree / "*" / "missing*.txt")])

    def test_no_inputs_is_a_config_error(self):
        with pytest.raises(ConfigError, match="at least one INPUT"):
            discover_sessions([])


class TestRunFolderName:
    def test_readable_parent_and_file_name(self, tree):
        name = run_folder_name(tree / "a" / "recording.txt")
        assert name.startswith("a_recording.txt-") and len(name.split("-")[-1]) == 8

    def test_unique_for_same_file_name_in_different_folders(self, tree):
        names = {run_folder_name(tree / n / "recording.txt") for n in "abc"}
        assert len(names) == 3

    def test_stable_whatever_the_working_folder_and_spelling(self, tree, monkeypatch):
        absolute = run_folder_name(tree / "a" / "recording.txt")
        monkeypatch.chdir(tree / "b")
        assert run_folder_name(os.path.join("..", "a", "recording.txt")) == absolute

    def test_unsafe_characters_replaced(self, tmp_path):
        name = run_folder_name(tmp_path / "sub ject 1" / "trial #2.txt")
        assert " " not in name and "#" not in name
