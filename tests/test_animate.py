"""`swarm plot --animate`: a GIF of the run is written (every frame the same size, the last
step included); MP4 without ffmpeg says so in one line."""

from __future__ import annotations

import shutil

import pytest
from PIL import Image

from quietswarm.analysis.animate import animate_record, frame_steps
from quietswarm.cli import main
from tests.records import synthetic_record


def test_gif_is_written(tmp_path):
    rec = synthetic_record(tmp_path / "run.qsrec", steps=30)
    out = animate_record(rec, tmp_path / "anim" / "run.gif", fps=10, every=4)
    with Image.open(out) as gif:
        assert gif.n_frames == len(frame_steps(31, 4)) == 9           # 0, 4, ..., 28 and 30
        assert gif.info["duration"] == 100
        gif.seek(gif.n_frames - 1)
        assert len(gif.convert("RGB").getcolors(1 << 16)) > 20        # drawn, not blank


def test_frame_choice():
    assert frame_steps(10, 1).tolist() == list(range(10))
    assert frame_steps(10, 4).tolist() == [0, 4, 8, 9]
    assert len(frame_steps(5000, None)) <= 401


@pytest.mark.skipif(shutil.which("ffmpeg") is not None, reason="ffmpeg is installed here")
def test_mp4_without_ffmpeg_says_so_in_one_line(tmp_path, capsys):
    rec = synthetic_record(tmp_path / "run.qsrec", steps=5)
    assert main(["plot", str(rec), "--animate", str(tmp_path / "a.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ffmpeg" in err[0]
    assert not (tmp_path / "a.mp4").exists()


def test_cli_animates_instead_of_the_pngs(tmp_path, capsys):
    rec = synthetic_record(tmp_path / "run.qsrec", steps=12)
    assert main(["plot", str(rec), "--animate", str(tmp_path / "a.gif"), "--every", "3"]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "a.gif")]
    assert not list(tmp_path.glob("*.png"))
    assert main(["plot", str(rec), "--animate", str(tmp_path / "a.avi")]) == 2
