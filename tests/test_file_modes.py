"""Files and folders ikgym writes get the modes a normal program's get under the user's umask
(0644 and 0755 under 022), not the 0600 and 0700 of the temporary files they are staged in."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from ikgym.fitting.files import stage_set

MASKS = [0o022, 0o027, 0o077]


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("mask", MASKS)
def test_a_saved_map_has_the_mode_of_a_normal_file(tmp_path, mask):
    subprocess.run([sys.executable, "-m", "ikgym", "fit", "--points", "64", "--quiet", "--save",
                    "map.json", "--out", str(tmp_path)], check=True, capture_output=True,
                   preexec_fn=lambda: os.umask(mask))
    assert _mode(tmp_path / "map.json") == 0o666 & ~mask


@pytest.mark.parametrize("mask", MASKS)
def test_a_result_set_and_its_folder_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        folder = stage_set(tmp_path, {"leaderboard.json": "{}\n", "figure.png": b"png"}).commit()
    finally:
        os.umask(old)
    assert _mode(folder) == 0o777 & ~mask
    for name in ("leaderboard.json", "figure.png"):
        assert _mode(tmp_path / name) == 0o666 & ~mask  # through the set's pointer
