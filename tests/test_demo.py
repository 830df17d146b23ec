import json

from quarc.eval.demo import run_demo


def test_demo_runs_and_writes_results(tmp_path, capsys):
    assert run_demo(tmp_path) == 0
    out = capsys.readouterr().out
    assert "| Average | 100.0 (150/150) | 100.0 (150/150) |" in out
    rows = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 300 and {r["planner"] for r in rows} == {"reference", "oracle"}
    assert "failure" in out and "too far" in out
