"""One episode key (quarc.eval.results.EpisodeKey): built, matched and named the same everywhere."""

import pickle
from types import SimpleNamespace

import pytest

from quarc.eval.results import EpisodeKey, episode_keys, expected_rows, read_results
from quarc.eval.rows import row_line

pytestmark = pytest.mark.unit


def _row(planner, task, seed, model=None):
    return {"task": task, "category": "General", "planner": planner, "model": model, "seed": seed, "success": True,
            "reasons": [], "steps": 1, "model_calls": 0, "tokens": 0, "cost_usd": 0, "wall_s": 0.0, "trace": None,
            "plan": ["DONE"], "done": True}


def test_the_key_its_string_and_its_file_name():
    k = EpisodeKey("oracle", "general_easy/1", 0)
    assert k.id == "oracle/general_easy/1/0" and k.fid == "oracle__general_easy__1__0"
    assert EpisodeKey.of(_row("oracle", "general_easy/1", 0)) == k
    assert (k.planner, k.task, k.seed) == ("oracle", "general_easy/1", 0)
    assert pickle.loads(pickle.dumps(k)) == k and type(pickle.loads(pickle.dumps(k))) is EpisodeKey  # to workers


def test_a_runs_keys_and_the_rows_it_expects(tmp_path):
    tasks = [SimpleNamespace(id="a/1"), SimpleNamespace(id="a/2")]
    keys = episode_keys(["oracle", "cot"], tasks, [0, 1])
    assert keys[:3] == [EpisodeKey("oracle", "a/1", 0), EpisodeKey("oracle", "a/2", 0), EpisodeKey("oracle", "a/1", 1)]
    assert len(keys) == 8 and all(type(k) is EpisodeKey for k in keys)
    expected = expected_rows(keys, lambda p: "m" if p == "cot" else None)
    assert expected[EpisodeKey("cot", "a/2", 1)] == "m" and expected[EpisodeKey("oracle", "a/1", 0)] is None
    path = tmp_path / "results.jsonl"
    path.write_text(row_line(_row("oracle", "a/1", 0), "eval") + row_line(_row("cot", "a/2", 1, "m"), "eval")
                    + row_line(_row("cot", "a/1", 7, "m"), "eval") + row_line(_row("cot", "a/1", 0, "other"), "eval"))
    rows = read_results(path, expected=expected)
    assert [EpisodeKey.of(r) for r in rows] == [EpisodeKey("oracle", "a/1", 0), EpisodeKey("cot", "a/2", 1)]
    assert "a row for cot/a/1 seed 7, which is not an episode of this run" in rows.warnings[0]
    assert "cot/a/1 seed 0 made with model 'other'" in rows.warnings[1]
    # keys in the other order, (task, planner, seed), name no episode of the run: every row is set aside
    swapped = {(k.task, k.planner, k.seed): m for k, m in expected.items()}
    assert len(read_results(path, expected=swapped)) == 0
