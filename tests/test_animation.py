"""formflight animate: an animation of a run folder's vehicles."""

from __future__ import annotations

from click.testing import CliRunner
from PIL import Image

from formflight.cli import main


def _run(tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "paper-formation", "--t-final", "1", "--no-figures", "--format", "npz",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_animate_writes_a_gif_of_the_run(tmp_path):
    """1 s of experiment 2 as 1.5 s at 8 frames a second: a GIF of 12 frames, in the run folder by default."""
    run = _run(tmp_path)
    res = CliRunner().invoke(main, ["animate", str(run), "--fps", "8", "--seconds", "1.5"])
    assert res.exit_code == 0, res.output
    with Image.open(run / "animation.gif") as im:
        assert im.n_frames == 12 and im.size[0] > 400


def test_animate_refuses_what_it_cannot_write_and_leaves_nothing(tmp_path):
    run = _run(tmp_path)
    before = sorted(p.name for p in run.iterdir())
    for args, key in ((["--out", str(run / "a.avi")], "--out"), (["--run", "pd"], "--run"),
                      (["--seconds", "0"], "--seconds")):
        res = CliRunner().invoke(main, ["animate", str(run), *args])
        assert res.exit_code == 2 and key in res.output, res.output
    res = CliRunner().invoke(main, ["animate", str(tmp_path / "nothing")])
    assert res.exit_code == 2 and "RUN_DIR" in res.output
    assert sorted(p.name for p in run.iterdir()) == before
