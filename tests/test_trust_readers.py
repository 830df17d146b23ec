"""The readers of task, suite and plan files: bounded work (issue 27, class 5), unknown values and
the limits (class 7), and the formats' own specifications (class 8)."""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quarc.errors import PlanFileError, QuarcError, TaskSourceError
from quarc.eval.planfile import MAX_LINE, MAX_PLAN_STEPS, MAX_STEP_CHARS, read_plans
from quarc.suites import load_tasks
from quarc.tasks import limits
from quarc.tasks.bounded import MAX_DEPTH, MAX_YAML_NODES
from quarc.tasks.colors import CSS4_NAMES
from quarc.tasks.sources import parse_text, read_file

from test_trust_tasks import SUITE_TASK, V1_TASK, _suite

pytestmark = pytest.mark.unit  # pure units: make test-fast

ROOT = Path(__file__).resolve().parents[1]
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _v1(task=None, key="general_easy", index=1) -> dict:
    return {key: {index: copy.deepcopy(task or V1_TASK)}}


def _write(tmp_path, name, text) -> Path:
    p = tmp_path / name
    p.write_text(text, "utf-8")
    return p


def _bounded(fn):
    """Run ``fn``; the QuarcError it raises, its time and its peak Python memory (of a second call:
    the first imports what the readers look up by name)."""
    try:
        fn()
    except QuarcError:
        pass
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        fn()
    except QuarcError as e:
        err = e
    else:
        err = None
    took = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return err, took, peak


# --- class 5: bounded parsing ------------------------------------------------------------------------------
def _laughs(levels: int, width: int = 9) -> str:
    """The "billion laughs" document: each level an anchored list of ``width`` aliases of the last."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("levels", [8, 9])
def test_a_yaml_alias_bomb_is_refused_at_once_in_one_short_line(tmp_path, levels):
    p = _write(tmp_path, "bomb.yaml", _laughs(levels))  # 12 lines at 9 levels: 9**10 strings
    err, took, peak = _bounded(lambda: read_file(p))
    assert isinstance(err, TaskSourceError)
    msg = str(err)
    assert "\n" not in msg and len(msg) < 400 and "lol" not in msg
    assert "expands to more than" in msg
    assert took < 0.5 and peak < 5_000_000


def test_the_alias_bomb_inside_a_task_is_refused_too(tmp_path):
    """The bomb as a task's answer, where validating the task expanded it (and its error text
    printed the expansion)."""
    bomb = "".join(f"  {line}\n" for line in _laughs(9).splitlines())
    text = "x-anchors:\n" + bomb + yaml.safe_dump(_v1()).replace("  answer:", "  answer: *a9\n    old:", 1)
    err, took, peak = _bounded(lambda: read_file(_write(tmp_path, "tasks.yaml", text)))
    assert isinstance(err, TaskSourceError) and "lol" not in str(err)
    assert took < 0.5 and peak < 5_000_000


def test_a_few_aliases_are_read_as_yaml_defines_them(tmp_path):
    """Anchors, aliases and merge keys are YAML: a file that shares its bowls by alias is read."""
    text = ("general_easy:\n"
            f"  1:\n    instruction: {json.dumps(V1_TASK['instruction'])}\n"
            f"    answer: &answer {json.dumps(V1_TASK['answer'])}\n"
            f"    containers: &bowls {json.dumps(V1_TASK['containers'])}\n"
            f"  2:\n    <<: {{instruction: {json.dumps(V1_TASK['instruction'])}}}\n"
            "    answer: *answer\n    containers: *bowls\n")
    ts = load_tasks(_write(tmp_path, "t.yaml", text))
    assert [t.id for t in ts.tasks] == ["general_easy/1", "general_easy/2"], ts.invalid
    assert ts.tasks[0].bowls == ts.tasks[1].bowls


@pytest.mark.parametrize("name, text, fragment", [
    ("deep flow sequence", "[" * 100_000 + "]" * 100_000, "nested more than"),  # crashed libyaml's composer
    ("deep flow mapping", "{a: " * 50_000 + "1" + "}" * 50_000, "nested more than"),
    ("recursive alias", "a: &a [1, *a]\n", "recursive"),
    ("wide expansion", "a: &a [" + ", ".join(["x"] * 1000) + "]\nb: [" + ", ".join(["*a"] * 1000) + "]\n",
     "expands to more than"),
    ("enormous integer", "general_easy:\n  1:\n    amount: " + "9" * 5000 + "\n", "digits"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 30 else "")
def test_yaml_beyond_the_bounds_is_refused_in_one_line(tmp_path, name, text, fragment):
    p = _write(tmp_path, "t.yaml", text)
    err, took, peak = _bounded(lambda: read_file(p))
    assert isinstance(err, TaskSourceError), name
    assert fragment in str(err) and "\n" not in str(err) and len(str(err)) < 400
    assert took < 0.5 and peak < 8_000_000


@pytest.mark.parametrize("name, text, fragment", [
    ("deep nesting", '{"tasks": [' + "[" * 50_000 + "]" * 50_000 + "]}", "nested"),
    ("enormous integer", '{"tasks": [' + "9" * 5000 + "]}", "digits"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 30 else "")
def test_json_beyond_the_bounds_is_refused_in_one_line(tmp_path, name, text, fragment):
    p = _write(tmp_path, "t.json", text)
    err, took, _ = _bounded(lambda: read_file(p))
    assert isinstance(err, TaskSourceError) and fragment in str(err) and len(str(err)) < 400
    assert took < 0.5


def test_a_huge_file_is_refused_before_it_is_read(tmp_path):
    from quarc.tasks.bounded import MAX_FILE_BYTES

    p = tmp_path / "huge.yaml"
    with p.open("wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: costs no disk
    err, took, peak = _bounded(lambda: read_file(p))
    assert isinstance(err, TaskSourceError) and "bytes" in str(err)
    assert took < 0.1 and peak < 1_000_000


def test_plan_files_are_bounded_too(tmp_path):
    big = '{"task": "general_easy/1", "plan": [' + "9" * 5000 + "]}\n"
    deep = '{"task": "general_easy/1", "plan": ["DONE"], "meta": ' + "[" * 10_000 + "]" * 10_000 + "}\n"
    for text, fragment in ((big, "digits"), (deep, "nested")):
        with pytest.raises(PlanFileError, match=fragment):
            read_plans(_write(tmp_path, "p.jsonl", text))


def test_the_bounds_leave_the_sources_as_they_were():
    """Every task of both built-in suites and of v1 is within the bounds (none refused)."""
    for src in ("quarc", "quarc-plus", "/work/shared/quarc-v1"):
        if src.startswith("/") and not Path(src).is_dir():
            continue
        ts = load_tasks(src)
        assert len(ts.tasks) >= 149 and all("nested" not in i.error and "digits" not in i.error for i in ts.invalid)


# --- class 7: unknown values, and the limits in one place ---------------------------------------------------
def test_an_unknown_colour_code_is_refused_with_did_you_mean(tmp_path):
    """It was read and the blue bowl drawn mid grey."""
    bad = copy.deepcopy(V1_TASK)
    bad["containers"][0]["colorcode"] = "notacolour"
    ts = load_tasks(_write(tmp_path, "t.yaml", yaml.safe_dump(_v1(bad))))
    assert not ts.tasks and "unknown colour code 'notacolour'" in ts.invalid[0].error
    assert "did you mean 'cornflowerblue'" in ts.invalid[0].error


def _with(task: dict, path: tuple, value) -> dict:
    """A deep copy of ``task`` with ``value`` at ``path`` (keys and list indices)."""
    bad = copy.deepcopy(task)
    d = bad
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    return bad


@pytest.mark.parametrize("where, code, hint", [
    (("containers", 0, "food", "colorcode", 0), "blak", "'black'"),
    (("containers", 1, "colorcode"), "slategrye", "'slategrey'"),
])
def test_a_misspelt_colour_code_of_a_topping_or_bowl_is_refused(tmp_path, where, code, hint):
    bad = _with(V1_TASK, where, code)
    ts = load_tasks(_write(tmp_path, "t.yaml", yaml.safe_dump(_v1(bad))))
    assert not ts.tasks and f"did you mean {hint}" in ts.invalid[0].error


@pytest.mark.parametrize("path, code", [(("bowls", 0, "colorcode"), "bleu"),
                                        (("bowls", 0, "toppings", 0, "colorcode"), "rgb(1,2,3)")])
def test_a_suite_colour_code_is_checked_the_same_way(tmp_path, path, code):
    bad = _with(SUITE_TASK, path, code)
    ts = load_tasks(_write(tmp_path, "s.json", json.dumps(_suite(bad))))
    assert not ts.tasks and "unknown colour code" in ts.invalid[0].error


@pytest.mark.parametrize("code", ["Dark Red", "#ff8800", "#f80", "GRAY"])
def test_colour_codes_the_renderer_draws_are_read(tmp_path, code):
    ok = copy.deepcopy(V1_TASK)
    ok["containers"][0]["colorcode"] = code
    ts = load_tasks(_write(tmp_path, "t.yaml", yaml.safe_dump(_v1(ok))))
    assert len(ts.tasks) == 1, ts.invalid


def test_the_colour_names_are_the_renderers():
    pytest.importorskip("PIL")
    from PIL import ImageColor

    assert CSS4_NAMES == set(ImageColor.colormap)


def _task_at(tmp_path, x, y):
    t = copy.deepcopy(V1_TASK)
    t["containers"][0]["x"], t["containers"][0]["y"] = x, y
    t["containers"][1]["x"], t["containers"][1]["y"] = 0.45, -0.3  # out of the first bowl's way
    return load_tasks(_write(tmp_path, "t.yaml", yaml.safe_dump(_v1(t))))


@pytest.mark.parametrize("x, y, ok", [
    (0.870, 0.0, True),  # refused while the message said "within 0.19..0.87"
    (0.19, 0.0, True), (0.8700001, 0.0, False), (0.1899999, 0.0, False),
    (0.5, 0.396, True), (0.5, 0.398, False),  # README said 0.40
    (0.5, -0.48, True), (0.5, -0.4800001, False),
])
def test_a_bowl_at_a_limit_is_what_the_message_says(tmp_path, x, y, ok):
    ts = _task_at(tmp_path, x, y)
    if ok:
        assert all("on the table" not in i.error for i in ts.invalid), ts.invalid  # (the judge may refuse it)
        return
    err = ts.invalid[0].error
    lo, hi = re.search(r"within [xy] (\S+)\.\.(\S+) m", err).groups()
    v = x if "x=" in err else y
    assert not float(lo) <= v <= float(hi)  # the value is outside the range the message prints


def _readme() -> str:
    """README and the documentation's pages, as one text (the limits are stated on docs/inputs.md)."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    return " ".join(" ".join(p.read_text("utf-8").split()) for p in pages if p.name != "PERFORMANCE.md")


def test_readme_states_the_limits_of_the_code():
    text = _readme()
    m = re.search(r"centre within x (\S+)\.\.(\S+) m and y (\S+)\.\.(\S+) m", text)
    assert m, "README no longer states the bowl ranges"
    assert tuple(map(float, m.groups())) == limits.BOWL_X + limits.BOWL_Y
    m = re.search(r"amounts are whole numbers of balls from 0 to (\d+), at most (\d+) bowls and (\d+) answer steps",
                  text)
    assert m and tuple(map(int, m.groups())) == (limits.MAX_AMOUNT, limits.MAX_BOWLS, limits.MAX_ANSWER_STEPS)
    m = re.search(r"a line longer than ([\d,]+) characters, a plan of more than ([\d,]+) steps or a step longer "
                  r"than ([\d,]+) characters", text)
    assert m and tuple(int(g.replace(",", "")) for g in m.groups()) == (MAX_LINE, MAX_PLAN_STEPS, MAX_STEP_CHARS)
    m = re.search(r"nested more than (\d+) levels, expanding to more than ([\d,]+) values", text)
    assert m and (int(m.group(1)), int(m.group(2).replace(",", ""))) == (MAX_DEPTH, MAX_YAML_NODES)
    from quarc.eval import planfile
    from quarc.tasks import bounded

    m = re.search(r"a task or plan file over (\d+) MiB \(plan files (\d+) MiB\)", text)
    assert m and (int(m.group(1)) << 20, int(m.group(2)) << 20) == (bounded.MAX_FILE_BYTES, planfile.MAX_FILE_BYTES)
    m = re.search(r"an integer of more than (\d+) digits", text)
    assert m and int(m.group(1)) == bounded.MAX_INT_DIGITS


def test_the_messages_print_the_bounds_of_the_code():
    assert limits.off_table(0.9, 0.0).endswith(
        f"within x {limits.num(limits.BOWL_X[0])}..{limits.num(limits.BOWL_X[1])} m and "
        f"y {limits.num(limits.BOWL_Y[0])}..{limits.num(limits.BOWL_Y[1])} m)")
    assert limits.BOWL_X == (0.19, 0.87) and limits.BOWL_Y == (-0.48, 0.396)


# --- class 8: the formats' own specifications ---------------------------------------------------------------
_ODD = ["\u2028", "\u2029", "\x85", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\r", "\x00", "\ufeff", "é", "😀", "\\"]


@pytest.mark.parametrize("ch", _ODD)
def test_a_plan_file_is_read_whatever_its_strings_hold(tmp_path, ch):
    """JSON Lines: only "\\n" ends a line. U+2028 and the like inside a string split the line
    (``str.splitlines``) and refused a valid file."""
    line = json.dumps({"task": "general_easy/1", "plan": [f"grasp{ch}spoon", "DONE"], "note": ch}, ensure_ascii=False)
    if ch in "\r\x00\x0b\x0c\x1c\x1d\x1e\x85":
        line = json.dumps({"task": "general_easy/1", "plan": [f"grasp{ch}spoon", "DONE"], "note": ch})  # escaped
    p = _write(tmp_path, "p.jsonl", line + "\n" + line + "\n")
    got = read_plans(p)
    assert [e.plan for e in got] == [(f"grasp{ch}spoon", "DONE")] * 2 and [e.line for e in got] == [1, 2]


@pytest.mark.parametrize("name, text, lines", [
    ("CRLF endings", '{"task": "a/1", "plan": []}\r\n{"task": "a/2", "plan": []}\r\n', [1, 2]),
    ("no final newline", '{"task": "a/1", "plan": []}\n{"task": "a/2", "plan": []}', [1, 2]),
    ("blank last lines", '{"task": "a/1", "plan": []}\n\n\n', [1]),
    ("byte order mark", '\ufeff{"task": "a/1", "plan": []}\n', [1]),
])
def test_plan_files_of_every_shape_json_lines_allows(tmp_path, name, text, lines):
    p = tmp_path / "p.jsonl"
    p.write_bytes(text.encode("utf-8"))
    assert [e.line for e in read_plans(p)] == lines


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_a_task_file_may_start_with_a_byte_order_mark(tmp_path, suffix):
    text = yaml.safe_dump(_v1()) if suffix == ".yaml" else json.dumps(_suite(SUITE_TASK))
    p = tmp_path / f"t{suffix}"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert len(load_tasks(p).tasks) == 1


def test_a_yaml_file_with_crlf_endings_and_comments_is_read(tmp_path):
    text = "# tasks\r\n" + yaml.safe_dump(_v1()).replace("\n", "  # c\r\n").replace(":  # c", ":")
    p = tmp_path / "t.yaml"
    p.write_bytes(text.encode("utf-8"))
    assert len(load_tasks(p).tasks) == 1


_text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)


@FAST
@given(_text, st.booleans())
def test_property_a_plan_file_holds_any_strings(tmp_path_factory, s, ascii_only):
    """Any string a JSON string may hold, written either way (escaped or raw), reads back as written."""
    p = tmp_path_factory.mktemp("plans") / "p.jsonl"
    lines = [json.dumps({"task": "general_easy/1", "plan": [s, "DONE"], "note": s}, ensure_ascii=ascii_only),
             json.dumps({"task": f"x/{s}", "plan": []}, ensure_ascii=ascii_only)]
    p.write_bytes(("\r\n" if ascii_only else "\n").join(lines).encode("utf-8"))
    got = read_plans(p)
    assert [(e.task, e.plan) for e in got] == [("general_easy/1", (s, "DONE")), (f"x/{s}", ())]


@FAST
@given(_text, st.sampled_from([".yaml", ".json"]), st.booleans())
def test_property_a_task_file_reads_any_instruction_text(tmp_path_factory, s, suffix, raw):
    """A task's instruction may hold any text (YAML and JSON can say every string), escaped or
    written as it is: the task is read with the instruction as written (stripped)."""
    if raw and suffix == ".yaml":  # in YAML 1.1, NEL, LS and PS written raw are line breaks (folded)
        assume(not set(s) & set("\x85\u2028\u2029"))
    task = dict(copy.deepcopy(SUITE_TASK), instruction="Put bubble " + s)
    v1 = dict(copy.deepcopy(V1_TASK), instruction="Put bubble " + s)
    text = (json.dumps(_suite(task), ensure_ascii=not raw) if suffix == ".json"
            else yaml.safe_dump(_v1(v1), allow_unicode=raw))
    p = tmp_path_factory.mktemp("tasks") / f"t{suffix}"
    p.write_bytes(text.encode("utf-8"))
    ts = load_tasks(p)
    assert [t.instruction for t in ts.tasks] == [("Put bubble " + s).strip()], ts.invalid


@FAST
@given(st.lists(st.sampled_from(["&a ", "*a", "[1, 2]", "{k: v}", "x", "'q'", "\"d\"", "- ", ": ", "\n", " "]),
                max_size=30).map("".join))
def test_property_any_yaml_is_read_or_refused_in_one_line(tmp_path_factory, text):
    try:
        parse_text(text, "mem", ".yaml")
    except QuarcError as e:
        assert "\n" not in str(e)


def test_the_cli_refuses_a_bomb_with_exit_2(tmp_path):
    p = _write(tmp_path, "bomb.yaml", _laughs(9))
    r = subprocess.run([sys.executable, "-m", "quarc", "tasks", "list", "--tasks", str(p)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "expands" in r.stderr


def test_bench_readers_times_the_sources_and_the_refusal(tmp_path):
    from quarc.apps.cli import main

    out = tmp_path / "readers.json"
    assert main(["bench", "readers", "--tasks", "quarc", "--repeat", "1", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    q = res["sources"]["quarc"]
    assert q["tasks"] == 150 and q["parse"]["best_ms"] > 0 and q["load_tasks"]["best_ms"] > 0
    assert 0 < res["billion_laughs"]["refused_ms"] < 500 and res["billion_laughs"]["peak_kb"] < 5000


@pytest.mark.parametrize("odd", ["\u2028", "\u2029", "\x85", "\r", "\x0b\x0c\x1c"])
def test_a_replay_export_is_read_whatever_its_answers_hold(tmp_path, odd):
    """``models export`` writes answers as they are (``ensure_ascii=False``): a model's answer with
    U+2028 in it split its line and the export could not be replayed."""
    from quarc.models import create
    from quarc.models.base import Completion, GenerationParams, Message
    from quarc.models.cache import CacheStore, request_record

    db = tmp_path / "c.sqlite"
    msgs = [Message("user", f"say{odd}it")]
    record = request_record({"backend": "x", "model": "m"}, msgs, GenerationParams())
    CacheStore(db).put(record, Completion(text=f"grasp_spoon{odd}DONE", model="m"))
    out = tmp_path / "run.jsonl"
    assert CacheStore(db).export_jsonl(out) == 1
    r = create(f"replay:{out}")
    assert r.recorded == 1


def test_readme_states_the_command_line_ranges_of_the_code():
    from quarc.apps import argtypes

    text = _readme()
    m = re.search(r"`--image-size WxH`[ |]*(?:with )?sides (\d+)\.\.(\d+)", text)
    assert m and (int(m.group(1)), int(m.group(2))) == (argtypes.MIN_SIDE, argtypes.MAX_SIDE)
    m = re.search(r"`--paraphrases`, `--jitter`[ |]*(\d+)\.\.(\d+)", text)
    assert m and int(m.group(2)) == argtypes.MAX_VARIANTS
    for bad in (str(argtypes.MIN_SIDE - 1), str(argtypes.MAX_SIDE + 1)):
        with pytest.raises(Exception):
            argtypes.image_size(f"{bad}x100")
    assert argtypes.image_size(f"{argtypes.MAX_SIDE}x{argtypes.MIN_SIDE}") == (argtypes.MAX_SIDE, argtypes.MIN_SIDE)
    assert argtypes.variant_count(str(argtypes.MAX_VARIANTS)) == argtypes.MAX_VARIANTS
    with pytest.raises(Exception):
        argtypes.variant_count(str(argtypes.MAX_VARIANTS + 1))
