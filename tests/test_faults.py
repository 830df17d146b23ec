"""Execution faults, perception perturbations and the verifying planner, in the symbolic world:
the faults' effects on hand-built states, their seeding, every task still solvable by the oracle
under each of them, the recovery rate in the outputs, and cot-sc-sav against cot-sc-sa."""

import json
from dataclasses import replace

import pytest

from helpers import bowl, task
from quarc.apps.cli import main
from quarc.errors import QuarcError
from quarc.eval.episode import run_episode
from quarc.eval.robustness import by_perturbation, recovery
from quarc.models.scripted import ScriptedModel
from quarc.planners.oracle import OraclePlanner
from quarc.planners.parsing import lettered
from quarc.planners.registry import create
from quarc.planners.scripted import ReferencePlanner
from quarc.suites import load_tasks
from quarc.tasks.skills import skill_set
from quarc.world.faults import FAULTS, FaultPlan, Injected, check_world, draw, parse_faults, untaken
from quarc.world.judge import judge
from quarc.world.perception import perceive, parse_perturbations
from quarc.world.interface import CAPABILITIES, World, undeclared
from quarc.world.symbolic import SymbolicWorld

SRC = bowl("white", 0.45, 0.1, "taro balls")
DST = bowl("purple", 0.45, -0.12, tofu=True)
FAR = bowl("white", 0.82, 0.2, "taro balls")  # pulled before scooping; halfway is still too far
SCOOP_ANSWER = ["grasp_spoon", "move_to_white_bowl", "scoop", "move_to_purple_bowl", "drop_food", "put_spoon_back", "DONE"]
PULL_ANSWER = ["move_to_white_bowl", "pull_bowl_closer", *SCOOP_ANSWER]


def episode(t, faults, planner=None, seed=0):
    return run_episode(t, planner or OraclePlanner(), faults=FaultPlan(faults, seed, t.id))


def test_each_fault_has_its_effect_and_the_oracle_recovers():
    t = task([SRC, DST], SCOOP_ANSWER)
    ep = episode(t, {"scoop-empty": 1.0})
    assert ep.verdict.success
    assert [i["fault"] for i in ep.injected] == ["scoop-empty"]
    assert "holds 0 balls" in ep.steps[2].outcome.effect and ep.steps[2].verified == ("the spoon holds 0 balls",)
    assert ep.plan[2:4] == ["scoop", "scoop"]  # scooped again, within the budget grown by one step
    ep = episode(t, {"grasp-slip": 1.0})
    assert ep.verdict.success and ep.plan[:2] == ["grasp_spoon", "grasp_spoon"]
    ep = episode(t, {"scoop-short": 1.0})
    assert ep.verdict.success and "only 20 balls" in ep.steps[2].outcome.effect
    ep = episode(t, {"drop-miss": 1.0})
    drop = ep.steps[4]
    assert ep.verdict.success and "fell on the table" in drop.outcome.effect
    assert drop.verified and "fell on the table beside the purple bowl" in drop.verified[0]
    tp = task([FAR, DST], PULL_ANSWER)
    ep = episode(tp, {"pull-short": 1.0})
    assert ep.verdict.success and ep.plan[1:3] == ["pull_bowl_closer", "pull_bowl_closer"], ep.plan


def test_injected_spills_are_not_the_planners_but_its_own_are():
    t = task([SRC, DST], SCOOP_ANSWER)
    w = SymbolicWorld(t)
    ep = run_episode(t, ReferencePlanner(), w, faults=FaultPlan({"drop-miss": 1.0}, 0, t.id))
    assert ep.verdict.success and w.state.spills and all(sp.injected for sp in w.state.spills)
    spilled = replace(w.state, spills=w.state.spills + (replace(w.state.spills[0], cause="planner"),))
    assert not judge(t, spilled, ep.verdict.steps).success


def test_faults_are_off_by_default_and_a_blind_plan_fails_under_them():
    t = task([SRC, DST], SCOOP_ANSWER)
    assert run_episode(t, ReferencePlanner()).injected is None
    ep = run_episode(t, ReferencePlanner(), faults=FaultPlan({"scoop-empty": 1.0}, 0, t.id))
    assert not ep.verdict.success and ep.injected  # replaying the reference does not recover


def test_faults_are_seeded_by_seed_task_and_step():
    assert draw(3, "distance/1", 4, "scoop-empty") == draw(3, "distance/1", 4, "scoop-empty")
    assert len({draw(s, "distance/1", 4, "scoop-empty") for s in range(20)}) == 20
    ts = load_tasks("quarc")
    runs = [[(t.id, tuple((i["step"], i["fault"]) for i in episode(t, {"scoop-empty": 0.5, "grasp-slip": 0.5}, seed=s).injected))
             for t in ts.tasks[:10]] for s in (1, 1, 2)]
    assert runs[0] == runs[1] and runs[0] != runs[2]
    assert any(inj for _, inj in runs[0]) and not all(inj for _, inj in runs[0])


@pytest.mark.parametrize("source", ["quarc", "../shared/quarc-v1"])
@pytest.mark.parametrize("every", [pytest.param(1, marks=pytest.mark.slow), 8])
def test_every_task_stays_solvable_under_every_fault(source, every):
    """Every fault at its first chance (P = 1), all at once: the oracle, replanning from the
    observed state, still succeeds on every task of both suites (the default selection: every
    8th task; each fault alone on every task: the slow test below)."""
    ts = load_tasks(source)
    failed = []
    for t in ts.tasks[::every]:
        ep = episode(t, {name: 1.0 for name in FAULTS})
        assert ep.injected
        if not ep.verdict.success:
            failed.append((t.id, ep.verdict.reasons))
    assert not failed


@pytest.mark.slow
@pytest.mark.parametrize("source", ["quarc", "../shared/quarc-v1"])
@pytest.mark.parametrize("name", sorted(FAULTS))
def test_every_task_stays_solvable_under_each_fault(source, name):
    ts = load_tasks(source)
    failed = [t.id for t in ts.tasks if not episode(t, {name: 1.0}).verdict.success]
    assert not failed


def test_fault_and_perturbation_options_are_checked():
    assert parse_faults(["scoop-empty", "drop-miss=0.25"]) == {"drop-miss": 0.25, "scoop-empty": FAULTS["scoop-empty"].default}
    for bad, msg in ((["scop-empty"], "did you mean 'scoop-empty'"), (["scoop-empty=2"], "from 0 to 1"),
                     (["scoop-empty=x"], "a number"), (["scoop-empty=nan"], "from 0 to 1"),
                     (["scoop-empty", "scoop-empty=0.1"], "given twice")):
        with pytest.raises(QuarcError, match=msg):
            parse_faults(bad)
    with pytest.raises(QuarcError, match="did you mean 'miss-bowl'"):
        parse_perturbations(["mis-bowl"])


def test_cli_lists_faults_and_perturbations_and_refuses_bad_ones(capsys, tmp_path):
    assert main(["faults", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [f["name"] for f in listed] == list(FAULTS) and all(f["meaning"] and "default" in f for f in listed)
    assert main(["perturbations"]) == 0 and "swap-colors" in capsys.readouterr().out
    assert main(["eval", "--planner", "oracle", "--sim", "symbolic", "--faults", "pull-shrt", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'pull-short'" in err and len(err.strip().splitlines()) == 1
    assert main(["eval", "--planner", "oracle", "--sim", "symbolic", "--perturb", "miss-bowl=-1", "--out", str(tmp_path / "r")]) == 2


def test_a_world_that_takes_no_faults_is_refused_before_the_run(tmp_path, capsys):
    from quarc.world import worlds

    class PlainWorld(SymbolicWorld):  # a plugin world that does not execute fault courses
        name = "plain"
        takes_faults = False

    worlds.WORLDS.register("plain", PlainWorld)
    try:
        argv = ["eval", "--planner", "oracle", "--sim", "plain", "--faults", "scoop-empty", "--image-size", "none",
                "--out", str(tmp_path / "r")]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "the plain world does not support --faults" in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "r" / "results.jsonl").exists()
    finally:
        worlds.WORLDS.unregister("plain")


def test_a_fault_that_finds_nothing_to_act_on_does_not_strike():
    # amount 20: a spoonful of one ball, which cannot come up short
    t = task([bowl("white", 0.45, 0.1, "taro balls", amount=20), DST], SCOOP_ANSWER)
    ep = episode(t, {"scoop-short": 1.0})
    assert ep.verdict.success and ep.injected == []
    assert ep.steps[2].outcome.effect == "the spoon holds taro balls from the white bowl"
    plan = FaultPlan({"scoop-short": 1.0}, 0, t.id, step=3, injected=[Injected(2, "grasp-slip", "grasp_spoon", "x"),
                                                                        Injected(3, "scoop-short", "scoop")])
    plan.withdraw()  # only this step's, unsettled
    assert [i.fault for i in plan.injected] == ["grasp-slip"]
    plan.withdraw()
    assert [i.fault for i in plan.injected] == ["grasp-slip"]


class _PartWorld(SymbolicWorld):  # a plugin world that executes drop-miss only in one of its modes
    name = "part"
    run_settings = ("physics",)

    def __init__(self, task, physics="fast"):
        super().__init__(task)

    @staticmethod
    def faults_taken(settings):
        return [n for n in FAULTS if n != "drop-miss" or settings.get("physics") == "fast"]


def test_a_fault_that_cannot_strike_in_a_world_mode_is_refused_in_one_line():
    assert untaken(_PartWorld, FAULTS, {"physics": "fast"}) == []
    assert untaken(_PartWorld, ["scoop-empty", "drop-miss"], {"physics": "full"}) == ["drop-miss"]
    check_world("part", _PartWorld, ["scoop-empty", "drop-miss"], {"physics": "fast"})
    with pytest.raises(QuarcError) as e:
        check_world("part", _PartWorld, {"drop-miss": 1.0, "scoop-empty": 0.3}, {"physics": "full"})
    msg = str(e.value)
    assert msg.startswith("--faults drop-miss: cannot strike in the part world with physics full") and "\n" not in msg
    assert "scoop-empty" in msg.split("executes there:")[1] and "drop-miss" not in msg.split("executes there:")[1]


class _Structural:  # a world class that implements the protocol without subclassing it
    takes_faults, renders, records_video, run_settings = True, False, False, ()


class _Plain(World):  # one that subclasses it and takes no faults
    takes_faults, renders, records_video, run_settings = False, False, False, ()


def test_faults_taken_is_on_the_world_protocol_with_its_default():
    assert SymbolicWorld.faults_taken({}) == tuple(FAULTS) == World.faults_taken.__func__(SymbolicWorld, {})
    assert _Plain.faults_taken({"physics": "full"}) == () and untaken(_Plain, ["grasp-slip"]) == ["grasp-slip"]
    assert "faults_taken" in CAPABILITIES and undeclared(_Structural) == ["faults_taken"]  # refused when loaded
    assert undeclared(SymbolicWorld) == [] and undeclared(_PartWorld) == []


def test_eval_refuses_a_fault_the_world_cannot_execute_before_the_run(tmp_path, capsys):
    from quarc.world import worlds

    class NoDropMiss(SymbolicWorld):
        name = "nodrop"
        faults_taken = staticmethod(lambda settings: [n for n in FAULTS if n != "drop-miss"])

    worlds.WORLDS.register("nodrop", NoDropMiss)
    try:
        base = ["eval", "--planner", "oracle", "--sim", "nodrop", "--image-size", "none", "--task", "general_easy/1", "--quiet"]
        assert main([*base, "--faults", "scoop-empty", "drop-miss=1", "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err
        assert "--faults drop-miss: cannot strike in the nodrop world" in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())
        assert main([*base, "--faults", "scoop-empty=1", "--out", str(tmp_path / "ok")]) == 0
        rows = [json.loads(x) for x in (tmp_path / "ok" / "results.jsonl").read_text().splitlines()]
        assert len(rows) == 1 and rows[0]["faults"] == {"scoop-empty": 1.0}
    finally:
        worlds.WORLDS.unregister("nodrop")


def test_perturbations_change_the_object_list_only():
    t = task([SRC, DST, bowl("red", 0.5, 0.3, "mung beans")], SCOOP_ANSWER)
    for name, word in (("miss-bowl", "not listed"), ("swap-colors", "each other's colour"), ("wrong-topping", "listed as")):
        objs, applied = perceive(t, {name: 1.0}, 0)
        assert applied and word in applied[0]["detail"] and objs != t.object_list()
        assert perceive(t, {name: 1.0}, 0) == (objs, applied)  # seeded
        assert perceive(t, {name: 0.0}, 0) == (t.object_list(), [])
        ep = run_episode(t, OraclePlanner(), objects=objs, perturbed=applied)
        assert ep.verdict.success and ep.perturbed == applied  # the world and the judge see the real scene


def test_eval_rows_summary_table_and_report_carry_recovery(tmp_path):
    out = tmp_path / "run"
    assert main(["eval", "--planner", "oracle", "--planner", "reference", "--sim", "symbolic", "--task", "general_easy/1",
                 "--task", "distance/1", "--faults", "scoop-empty=1", "--perturb", "swap-colors=1", "--out", str(out), "--quiet"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert all(r["faults"] == {"scoop-empty": 1.0} and r["injected"] and r["perturbed"] for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recovery"]["oracle"]["Average"]["rate"] == 100.0
    assert summary["recovery"]["reference"]["Average"]["rate"] == 0.0
    assert summary["perturbation"]["oracle"]["perturbed"]["episodes"] == 2
    assert "Recovery rate" in (out / "table.md").read_text()
    html = (out / "report.html").read_text()
    assert 'id="recovery-table"' in html and 'id="perturbation-table"' in html
    page = next((out / "episodes").glob("oracle*general_easy*1*.html")).read_text()
    assert "Injected fault</b> at step" in page and "Perturbed object list" in page
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["faults"] == {"scoop-empty": 1.0} and config["perturb"] == {"swap-colors": 1.0}
    assert recovery([{k: v for k, v in r.items() if k != "injected"} for r in rows]) == {}
    assert by_perturbation([]) == {}


def test_rows_without_faults_are_as_before(tmp_path):
    out = tmp_path / "run"
    assert main(["eval", "--planner", "oracle", "--sim", "symbolic", "--task", "general_easy/1", "--out", str(out), "--quiet"]) == 0
    row = json.loads((out / "results.jsonl").read_text())
    assert not {"faults", "injected", "perturb", "perturbed"} & set(row)
    summary = json.loads((out / "summary.json").read_text())
    assert "recovery" not in summary and "perturbation" not in summary
    assert "Recovery" not in (out / "table.md").read_text()


# --- cot-sc-sav ---------------------------------------------------------------------------------
def follower(t):
    """A scripted model that follows the reference answer and repeats a skill whose verification
    says it failed: it reads the iterations so far (and their verification lines) from the prompt."""
    skills = skill_set(t.colors)
    by_letter = {lettered(skills)[i].split(".")[0]: s for i, s in enumerate(skills)}
    letter = {s: lettered(skills)[i] for i, s in enumerate(skills)}
    ref = list(t.answer)

    def answer(messages, params):
        text = messages[1].text
        done = text.split("Iteration 1:", 1)[-1].splitlines() if "Iteration 1:" in text else []
        ptr = 0  # how much of the reference is done
        for ln in (x.strip() for x in done):
            if ln.startswith("Output:") and ln != "Output:":
                s = by_letter[ln.split(":", 1)[1].strip().split(".")[0]]
                ptr += 1 if ptr < len(ref) and s == ref[ptr] else 0
            elif ln.startswith("Verification:") and "fell" not in ln:
                ptr -= 1  # the skill failed: do it again
        cur = text.rstrip().count("Iteration")
        return "Description: follow the plan\n" + "\n".join(
            f"Iteration {cur + i}:\n    Output: {letter[s]}" for i, s in enumerate(ref[ptr:] or ["DONE"]))

    return answer


def test_cot_sc_sav_recovers_from_scoop_faults_more_often_than_cot_sc_sa():
    ts = load_tasks("quarc")
    sample = [t for t in ts.tasks if t.category.key == "amount_ambiguity"][:6]
    wins = {}
    for name in ("cot-sc-sa", "cot-sc-sav"):
        wins[name] = sum(run_episode(t, create(name, model=ScriptedModel(follower(t))),
                                     faults=FaultPlan({"scoop-empty": 1.0}, 0, t.id)).verdict.success for t in sample)
    assert wins["cot-sc-sav"] == len(sample) and wins["cot-sc-sa"] < len(sample), wins
    clean = [run_episode(t, create("cot-sc-sav", model=ScriptedModel(follower(t)))) for t in sample]
    assert all(ep.verdict.success and ep.plan == list(t.answer) for ep, t in zip(clean, sample))


def test_cot_sc_sav_prompt_adds_one_section_and_the_observed_effects():
    t = task([SRC, DST], SCOOP_ANSWER)
    m = ScriptedModel(follower(t))
    ep = run_episode(t, create("cot-sc-sav", model=m), faults=FaultPlan({"scoop-empty": 1.0}, 0, t.id))
    assert ep.verdict.success
    system, users = m.calls[0][0][0].text, [c[0][1].text for c in m.calls]
    assert system.count("# Verification") == 1
    assert "Observed effect: the spoon came up empty" in users[3] and "Verification: the spoon holds 0 balls" in users[3]
    assert ep.steps[3].trace["verification"] == ["the spoon holds 0 balls"]
    sa = ScriptedModel(follower(t))
    run_episode(t, create("cot-sc-sa", model=sa))
    assert "# Verification" not in sa.calls[0][0][0].text and "Observed effect" not in sa.calls[-1][0][1].text


def test_cot_sc_sav_reports_food_that_fell_without_asking_for_a_repeat():
    t = task([SRC, DST], SCOOP_ANSWER)
    m = ScriptedModel(follower(t))
    ep = run_episode(t, create("cot-sc-sav", model=m), faults=FaultPlan({"drop-miss": 1.0}, 0, t.id))
    assert ep.verdict.success and ep.plan == SCOOP_ANSWER  # the drop counted: nothing is repeated
    fb = ep.steps[5].trace["feedback"]
    assert any("fell on the table" in f and "cannot be put back" in f for f in fb)
    assert not any("Repeat it" in f for f in fb)
