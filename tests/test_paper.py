"""The paper's table side by side: the figures as data, ``quarc eval --preset paper`` (its
planners and settings), the comparison's arithmetic, and ``quarc report --compare-paper`` on a
tiny v1 run with a scripted model (symbolic world; no network, no model)."""

from __future__ import annotations

import json

import pytest

from quarc.apps.cli import build_parser, main
from quarc.errors import QuarcError
from quarc.eval import paper
from quarc.eval.table import success_table
from quarc.planners.registry import describe, names, needs_model
from quarc.tasks.model import TABLE_ORDER

CATS = [c.title for c in TABLE_ORDER]


@pytest.fixture
def fetched(v1_path, tmp_path, monkeypatch):
    """quarc-v1 fetched from the reference copy into a data folder of the test's own."""
    monkeypatch.setenv("QUARC_DATA_DIR", str(tmp_path / "data"))
    assert main(["tasks", "fetch", "quarc-v1", "--from", str(v1_path)]) == 0
    return tmp_path / "data" / "quarc-v1"


def _config(*argv):
    from quarc.apps.eval_commands import config_from_args

    return config_from_args(build_parser().parse_args(["eval", *argv]))


def test_the_figures_are_the_papers_table():
    assert list(paper.PLANNERS) == ["naive-llm", "naive-mllm", "cot", "cot-sc", "cot-sc-sa"]
    for p, label in paper.PLANNERS.items():
        assert p in names() and needs_model(p)
        assert "paper" in describe(p), p  # the registry says which of the paper's methods it is
    assert paper.FIGURES["cot-sc-sa"]["Average"] == 76.7 and paper.FIGURES["naive-mllm"]["Relative Positioning"] == 6.6
    assert paper.FIGURES["cot-sc-sa"]["Reachability Analysis"] == 76.7 and paper.FIGURES["cot-sc"]["Collision Avoidance"] == 0.0
    for p, figs in paper.FIGURES.items():  # the published average is the mean of its five categories
        assert set(figs) == set(CATS) | {"Average"}
        assert abs(sum(figs[c] for c in CATS) / 5 - figs["Average"]) < 0.05, p


def test_the_preset_is_the_papers_planners_and_settings(fetched):
    c = _config("--preset", "paper")
    assert c.preset == "paper" and c.tasks == "quarc-v1"
    assert c.planners == ["naive-llm", "naive-mllm", "cot", "cot-sc", "cot-sc-sa"]
    assert c.model == "gpt-4o" and c.temperature == 0.0 and c.max_replans == 5
    assert c.image_size == (1920, 1080) and c.extra_steps == 3 and c.seeds == [0]
    assert paper.PRESETS["paper"]["planners"] == c.planners
    # another model may be named (the table says which); a subset of the planners may be run
    local = _config("--preset", "paper", "--model", "local", "--planner", "cot-sc-sa")
    assert local.model == "local" and local.planners == ["cot-sc-sa"] and local.preset == "paper"
    # without the preset, nothing changes
    plain = _config()
    assert plain.tasks == "quarc" and plain.model == "local" and plain.planners == ["cot-sc-sa"] and plain.preset is None


def test_the_preset_refuses_what_would_make_it_another_run(v1_path, capsys):
    for argv, word in ((["--planner", "oracle"], "oracle"), (["--temperature", "0.7"], "--temperature"),
                       (["--max-replans", "2"], "--max-replans"), (["--image-size", "none"], "--image-size"),
                       (["--tasks", "quarc"], "--tasks quarc")):
        with pytest.raises(QuarcError, match=word):
            _config("--preset", "paper", *argv)
    assert _config("--preset", "paper", "--tasks", str(v1_path)).tasks == str(v1_path)  # the original files
    with pytest.raises(SystemExit) as e:
        main(["eval", "--preset", "papr"])
    assert e.value.code == 2
    assert "did you mean 'paper'" in capsys.readouterr().err


def test_the_comparison_arithmetic_on_hand_made_rows():
    def rows(planner, cat, k, n, model="m"):
        return [{"planner": planner, "category": cat, "success": i < k, "model": model, "task": f"{cat}/{i}", "seed": 0}
                for i in range(n)]

    rs = rows("cot-sc-sa", "Semantic Reasoning", 2, 3) + rows("cot-sc-sa", "Collision Avoidance", 1, 4) \
        + rows("naive-llm", "Semantic Reasoning", 3, 3, "other") + rows("oracle", "Semantic Reasoning", 3, 3, None)
    table = success_table(rs, ["cot-sc-sa", "naive-llm", "oracle"])
    got = {(e["category"], e["planner"]): e for e in paper.comparison(table, rs)}
    assert set(got) == {(c, p) for c in ("Semantic Reasoning", "Collision Avoidance", "Average")
                        for p in ("naive-llm", "cot-sc-sa")}  # only the paper's planners, only the run's categories
    assert got["Semantic Reasoning", "cot-sc-sa"]["difference"] == round(200 / 3 - 100.0, 1) == -33.3
    assert got["Collision Avoidance", "cot-sc-sa"]["difference"] == round(25.0 - 66.7, 1)
    assert got["Semantic Reasoning", "naive-llm"]["difference"] == round(100.0 - 86.7, 1)
    assert got["Semantic Reasoning", "naive-llm"]["model"] == "other" and got["Semantic Reasoning", "naive-llm"]["paper_model"] == "GPT-4o"
    assert got["Collision Avoidance", "naive-llm"]["run"] is None and got["Collision Avoidance", "naive-llm"]["difference"] is None
    # an average over two of the five categories is not set against the paper's average over all five
    assert got["Average", "cot-sc-sa"]["difference"] is None and got["Average", "cot-sc-sa"]["paper"] == 76.7
    full = [r for c in CATS for r in rows("cot", c, 1, 2)]
    avg = {e["category"]: e for e in paper.comparison(success_table(full, ["cot"]), full)}["Average"]
    assert avg["difference"] == round(50.0 - 36.7, 1)


def _answers(*plans) -> str:
    return "scripted:" + "|".join(f"Output: {s}" for plan in plans for s in plan)


def test_preset_run_and_compare_paper_on_a_tiny_v1_run(fetched, tmp_path, capsys, v1_path):
    from quarc.suites import load_tasks

    v1 = load_tasks("quarc-v1")
    ge, aa = v1.get("general_easy/1").answer, v1.get("amount_ambiguity/1").answer
    # episodes run in order: naive-llm on amount_ambiguity/1 then general_easy/1, then naive-mllm
    model = _answers(["DONE"], ge, aa, ["DONE"])
    out = tmp_path / "run"
    assert main(["eval", "--preset", "paper", "--planner", "naive-llm", "--planner", "naive-mllm", "--model", model,
                 "--sim", "symbolic", "--task", "general_easy/1", "--task", "amount_ambiguity/1", "--out", str(out),
                 "--cache", "off", "--quiet"]) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    got = {(e["category"], e["planner"]): e["difference"] for e in summary["paper"]}
    assert got == {("Semantic Reasoning", "naive-llm"): round(100.0 - 86.7, 1),
                   ("Semantic Reasoning", "naive-mllm"): round(0.0 - 26.7, 1),
                   ("Quantity Estimation", "naive-llm"): round(0.0 - 20.0, 1),
                   ("Quantity Estimation", "naive-mllm"): round(100.0 - 20.0, 1),
                   ("Average", "naive-llm"): None, ("Average", "naive-mllm"): None}
    md = (out / "table.md").read_text()
    assert "| Semantic Reasoning | Naive LLM (naive-llm) | 100.0 (1/1) | scripted:" in md
    assert "| 86.7 | GPT-4o | +13.3 |" in md and "| 20.0 | GPT-4o | +80.0 |" in md
    assert "GPT-4o in IsaacGym" in md
    html = (out / "report.html").read_text()
    assert 'id="paper-table"' in html and "GPT-4o in IsaacGym" in html and "+80.0" in html

    # the web app's run page shows it too
    from starlette.testclient import TestClient

    from quarc.apps.web.app import create_app

    client = TestClient(create_app(tmp_path), base_url="http://127.0.0.1")
    page = client.get("/runs/run/?part=finished").text
    assert 'id="paper-table"' in page and "+13.3" in page and "-26.7" in page
    assert "preset <b>paper</b>" in client.get("/runs/run/").text


def test_report_compare_paper_for_any_v1_run_and_only_those(fetched, tmp_path, capsys, v1_path):
    aa = ["DONE"]
    plain = tmp_path / "plain"
    assert main(["eval", "--tasks", str(v1_path), "--planner", "cot-sc-sa", "--model", _answers(aa), "--sim",
                 "symbolic", "--task", "amount_ambiguity/1", "--out", str(plain), "--cache", "off", "--quiet"]) == 0
    assert "paper" not in json.loads((plain / "summary.json").read_text())
    assert 'id="paper-table"' not in (plain / "report.html").read_text()
    capsys.readouterr()
    assert main(["report", str(plain), "--compare-paper"]) == 0
    assert "| Quantity Estimation | CoT+SC+SA (cot-sc-sa) | 0.0 (0/1) |" in capsys.readouterr().out
    summary = json.loads((plain / "summary.json").read_text())
    assert [(e["category"], e["difference"]) for e in summary["paper"]] == [("Quantity Estimation", -76.7),
                                                                              ("Average", None)]
    assert 'id="paper-table"' in (plain / "report.html").read_text()

    # a run that is not on v1, or has none of the paper's planners: refused with one line, nothing rewritten
    other = tmp_path / "other"
    assert main(["eval", "--tasks", "quarc", "--planner", "oracle", "--sim", "symbolic", "--limit", "1",
                 "--out", str(other), "--quiet"]) == 0
    before = (other / "table.md").read_text()
    capsys.readouterr()
    assert main(["report", str(other), "--compare-paper"]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and "not QuARC v1" in err[0]
    assert (other / "table.md").read_text() == before
    free = tmp_path / "free"
    assert main(["eval", "--tasks", "quarc-v1", "--planner", "oracle", "--sim", "symbolic", "--limit", "1",
                 "--out", str(free), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["report", str(free), "--compare-paper"]) == 2
    assert "none of the paper's planners" in capsys.readouterr().err
