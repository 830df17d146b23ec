"""``quarc eval --serve`` prints the tables ``quarc eval`` prints (issue 32, item 7): the main
table, the recovery rate of a run with faults, the variants' mean and worst-of-K."""

from __future__ import annotations

from web_helpers import Quarc, quarc

ARGS = ["--planner", "oracle", "--tasks", "quarc", "--task", "obstacles/1", "--sim", "symbolic", "--image-size", "none",
        "--faults", "scoop-empty=1", "--paraphrases", "2", "--quiet", "--cache", "off"]


def _tables(stdout: str) -> str:
    return stdout.split("\nresults:")[0].strip()


def test_eval_serve_prints_the_tables_eval_prints(tmp_path):
    plain = quarc("eval", *ARGS, "--out", tmp_path / "plain")
    assert plain.returncode == 0, plain.stderr
    want = _tables(plain.stdout)
    assert "Recovery rate" in want and "Robustness over 2 variants" in want
    run = Quarc("eval", "--serve", "--port", "0", *ARGS, "--out", tmp_path / "served")
    try:
        run.wait_for(r"the run is finished", 180)
    finally:
        run.stop()
    assert _tables("".join(run.out).split("quarc: serving the run at")[-1].split("\n", 1)[1]) == want
