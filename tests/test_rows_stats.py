"""The typed per-step statistics (quarc.planners.stats) and the one eval row builder (quarc.eval.rows)."""

import pytest

from quarc.eval.episode import run_episode
from quarc.eval.rows import check_row, episode_row, error_row
from quarc.eval.summary import summarise
from quarc.models.base import ModelUnavailable
from quarc.models.scripted import ScriptedModel
from quarc.planners import create
from quarc.planners.base import Decision, Planner
from quarc.planners.stats import CallStats, EpisodeStats, StepStats, total_cost
from quarc.tasks.skills import DONE

pytestmark = pytest.mark.unit

from test_planners_llm import letters, seq  # noqa: E402 - the scripted answers of the planner tests


@pytest.fixture
def easy(v1):
    return v1.get("general_easy/4")


@pytest.fixture
def far(v1):
    return v1.get("distance/1")


def _from_trace(ep) -> dict:
    """What the rows counted from the planners' traces before the statistics were typed."""
    calls = [c for s in ep.steps for c in s.trace.get("calls", [])]
    costs = [c.get("cost_usd") for c in calls]
    return {"model_calls": len(calls), "tokens": sum(c["prompt_tokens"] + c["completion_tokens"] for c in calls),
            "cost_usd": None if any(c is None for c in costs) and calls else round(sum(c or 0.0 for c in costs), 6),
            "cached_calls": sum(1 for c in calls if c.get("cached")),
            "images_dropped": sum(c.get("images_dropped", 0) for c in calls),
            "discrepancies": sum(1 for s in ep.steps if "discrepancy" in s.trace),
            "replans": sum(s.trace.get("replans", 0) for s in ep.steps)}


def _row_stats(row: dict) -> dict:
    return {k: row[k] for k in ("model_calls", "tokens", "cost_usd", "cached_calls", "images_dropped", "discrepancies",
                                "replans")}


def test_a_discrepancy_and_its_calls_are_counted_from_the_typed_statistics(easy):
    ref = list(easy.answer)
    wrong = ["grasp_spoon", "move_to_purple_bowl", "scoop", "move_to_white_bowl", "drop_food", "put_spoon_back", "DONE"]
    answers = [seq(easy, 1, ref), seq(easy, 2, wrong[1:]), "Output: " + letters(easy)["move_to_white_bowl"]]
    answers += [seq(easy, k, ref[k - 1:]) for k in range(3, len(ref) + 1)]
    ep = run_episode(easy, create("cot-sc", model=ScriptedModel(answers)))
    assert ep.steps[1].stats.discrepancy and len(ep.steps[1].stats.calls) == 2
    row = episode_row(ep, "scripted", 0, 1.0, "traces/x.json")
    assert _row_stats(row) == _from_trace(ep)
    assert row["discrepancies"] == 1 and row["model_calls"] == len(ref) + 1 and row["tokens"] > 0


def test_replans_are_counted_from_the_typed_statistics(far):
    bad = ["grasp_spoon", "move_to_white_bowl", "scoop", "DONE"]
    model = ScriptedModel([seq(far, 1, bad), seq(far, 2, bad[1:])] + [seq(far, 3, bad[2:])] * 3)
    ep = run_episode(far, create("cot-sc-sa", model=model, max_replans=2))
    assert ep.steps[-1].stats.replans == 2
    row = episode_row(ep, "scripted", 0, 1.0, "traces/x.json")
    assert _row_stats(row) == _from_trace(ep) and row["replans"] == 2 and row["model_calls"] == 5


def test_a_row_counts_the_statistics_not_the_trace(easy):
    """A planner whose trace keys are renamed (or absent) still gets its calls counted; a
    statistic is never read from a trace key."""

    class Renamed(Planner):
        name = "renamed"

        def act(self, obs):
            call = CallStats(prompt_tokens=7, completion_tokens=3, cost_usd=0.25, cached=obs.step == 1,
                             images_dropped=1)
            trace = {"model_requests": [{"prompt_tokens": 999}], "replanned_times": 9}
            return Decision(DONE if obs.step == 2 else "grasp_spoon", trace, StepStats((call,), obs.step == 2, 1))

    ep = run_episode(easy, Renamed())
    row = episode_row(ep, None, 0, 0.5, None)
    assert _row_stats(row) == {"model_calls": 2, "tokens": 20, "cost_usd": 0.5, "cached_calls": 1, "images_dropped": 2,
                               "discrepancies": 1, "replans": 2}
    assert row["calls_per_step"] == 1.0


def test_a_misspelt_or_untyped_statistic_fails_loudly(easy):
    with pytest.raises(TypeError):
        StepStats(replan=1)  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="StepStats"):
        Decision("grasp_spoon", {}, {"replans": 1})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="count"):
        StepStats(replans="1")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="CallStats"):
        StepStats(calls=({"prompt_tokens": 3},))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="count"):
        CallStats(prompt_tokens=-1)

    class Misspelt(Planner):
        name = "misspelt"

        def act(self, obs):
            return Decision("grasp_spoon", {}, StepStats(replan=1))  # type: ignore[call-arg]

    ep = run_episode(easy, Misspelt())  # a recorded failure of the planner, not a row with 0 replans
    assert ep.error and "replan" in ep.error and not ep.verdict.success

    class Swapped(Planner):
        name = "swapped"

        def act(self, obs):
            d = Decision("grasp_spoon")
            d.stats = {"replans": 1}  # type: ignore[assignment]
            return d

    with pytest.raises(TypeError, match="StepStats"):
        run_episode(easy, Swapped())


def test_a_planner_that_returns_no_statistics_has_zeros(easy):
    ep = run_episode(easy, create("reference"))
    row = episode_row(ep, None, 0, 0.1, "traces/r.json")
    assert ep.stats == EpisodeStats() and row["cost_usd"] == 0
    assert _row_stats(row) == {"model_calls": 0, "tokens": 0, "cost_usd": 0, "cached_calls": 0, "images_dropped": 0,
                               "discrepancies": 0, "replans": 0}
    check_row(row, "eval")


def test_error_and_success_rows_have_the_same_fields(easy):
    ok = episode_row(run_episode(easy, create("reference")), None, 0, 0.1, "traces/r.json")
    err = error_row("cot-sc-sa", easy.id, 0, "local", ModelUnavailable("no server at localhost:8080"))
    assert list(err) == list(ok)
    check_row(err, "eval")
    assert err["category"] == easy.category.title and err["error_kind"] == "unavailable"
    assert err["model_calls"] == 0 and err["cost_usd"] is None and err["steps"] == 0 and not err["success"]
    assert err["reasons"] == ["the episode could not run: ModelUnavailable: no server at localhost:8080"]
    assert error_row("oracle", "no-such-task", 1, None, RuntimeError("x"))["category"] == ""


def test_the_cost_rule():
    assert total_cost([]) == 0
    assert total_cost([(0.1, 1), (0.2, 2)]) == 0.3
    assert total_cost([(0.1, 1), (None, 1)]) is None  # a call of unknown price: the total is unknown
    assert total_cost([(0.1, 1), (None, 0)]) == 0.1  # nothing ran (an episode that could not run): nothing spent
    steps = [StepStats((CallStats(cost_usd=0.1), CallStats(cost_usd=None))), StepStats()]
    assert EpisodeStats.of(steps).cost_usd is None
    rows = [{"planner": "p", "category": "c", "success": True, "steps": 2, "model_calls": 2, "tokens": 4,
             "cost_usd": 0.1, "wall_s": 0.0},
            {"planner": "p", "category": "c", "success": False, "steps": 0, "model_calls": 0, "tokens": 0,
             "cost_usd": None, "wall_s": 0.0, "error": "ModelUnavailable: down"}]
    assert summarise(rows, ["p"])["planners"]["p"]["cost_usd"] == 0.1
    rows[0]["cost_usd"] = None
    assert summarise(rows, ["p"])["planners"]["p"]["cost_usd"] is None

