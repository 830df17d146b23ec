"""``quarc bench model``: a model's speed and how well it answers in the planners' format.

- speed: generation tokens/s on a short prompt, prompt-evaluation tokens/s on the planners'
  full prompt, and seconds per planner call with the real system prompt, with and without
  llama.cpp's prefix cache (embedded model only: the cache is dropped before each call), and
  per grammar-constrained call with the fast grammar check and with the full one;
- format: over ``prompts`` planner prompts from the built-in suite (several categories, at
  step 1 and later steps of the reference trajectory), with and without the grammar
  constraint: the parse rate, the rate of first skills that are feasible in the world (skill
  validity) and the rate that match the reference plan's next skill.
"""

from __future__ import annotations

import platform
import statistics
import time

from quarc.models.base import GenerationParams, Message
from quarc.models.local import LocalModel, cpu_count
from quarc.planners import create
from quarc.planners.base import Observation
from quarc.planners.parsing import parse_answer, sequence_from
from quarc.planners.prompts import render_user
from quarc.suites import load_tasks
from quarc.tasks.skills import DONE, skill_set
from quarc.world.symbolic import SymbolicWorld


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    return {"cpus": cpu_count(), "cpu": _cpu_model(), "python": platform.python_version(), "system": platform.system()}


def planner_prompts(n: int = 20, planner: str = "cot-sc-sa", max_steps_in: int = 3):
    """``n`` planner prompts: (task id, step, messages, grammar, skills, observation, reference next skill)."""
    suite = load_tasks("quarc")
    by_cat: dict[str, list] = {}
    for t in suite.tasks:
        by_cat.setdefault(t.category.key, []).append(t)
    cats = sorted(by_cat)
    out = []
    i = 0
    while len(out) < n:
        cat = cats[i % len(cats)]
        task = by_cat[cat][(i // len(cats)) % len(by_cat[cat])]
        step = 1 + (i // len(cats)) % max_steps_in
        i += 1
        p = create(planner, model=_NoModel(), constrain=True)
        p.reset(task)
        world = SymbolicWorld(task)
        world.reset()
        history = list(task.answer[: step - 1])
        outcomes = tuple(world.execute(s) for s in history)
        skills = skill_set(task.colors)
        obs = Observation(task.id, task.instruction, tuple(task.object_list()), skills, step, task.reference_steps + 3,
                          tuple(history), outcomes, world.state, world.check)
        user = render_user(p.prompts, p.mode, obs, [], False)
        kind = {"sequence": "sequence", "cot": "cot", "single": "single"}[p.mode.output]
        grammar = p.constraint(obs, kind)
        out.append({"task": task.id, "step": step, "messages": [Message("system", p.system), Message("user", user)],
                    "constraint": grammar, "skills": skills, "obs": obs, "reference": task.answer[step - 1],
                    "max_tokens": p.params.max_tokens, "kind": kind})
    return out


class _NoModel:
    name = "none"

    def complete(self, *a, **k):  # pragma: no cover - never called
        raise RuntimeError("no model")


def _first_skill(text: str, prompt: dict) -> tuple[bool, str | None]:
    parsed = parse_answer(text, prompt["skills"])
    if not parsed.ok:
        return False, None
    seq = sequence_from(parsed, prompt["step"]) if prompt["kind"] == "sequence" else parsed.skills
    return True, (seq[0] if seq else None)


def format_quality(model, prompts: list[dict], constrained: bool, max_tokens: int | None = None) -> dict:
    rows = []
    for pr in prompts:
        params = GenerationParams(0.0, max_tokens or pr["max_tokens"], 0, (), pr["constraint"] if constrained else None)
        cpu0 = time.process_time()
        c = model.complete(pr["messages"], params)
        cpu = time.process_time() - cpu0
        ok, skill = _first_skill(c.text, pr)
        feasible = bool(skill) and (skill == DONE or pr["obs"].check(skill).feasible)
        rows.append({"task": pr["task"], "step": pr["step"], "parsed": ok, "skill": skill, "feasible": feasible,
                     "matches_reference": skill == pr["reference"], "latency_s": round(c.latency_s, 3),
                     "cpu_s": round(cpu, 3),
                     "prompt_tokens": c.prompt_tokens, "completion_tokens": c.completion_tokens,
                     "raw_head": c.text[:120]})
    n = len(rows) or 1
    lat = [r["latency_s"] for r in rows]
    toks = sum(r["completion_tokens"] for r in rows)
    return {
        "constrained": constrained, "prompts": len(rows),
        "parse_rate": round(sum(r["parsed"] for r in rows) / n, 3),
        "valid_skill_rate": round(sum(r["feasible"] for r in rows) / n, 3),
        "reference_match_rate": round(sum(r["matches_reference"] for r in rows) / n, 3),
        "mean_latency_s": round(statistics.mean(lat), 3) if lat else None,
        "median_latency_s": round(statistics.median(lat), 3) if lat else None,
        "median_cpu_s": round(statistics.median(r["cpu_s"] for r in rows), 3) if rows else None,
        "completion_tokens_per_s": round(toks / sum(lat), 2) if sum(lat) else None,
        "mean_prompt_tokens": round(statistics.mean(r["prompt_tokens"] for r in rows), 1) if rows else None,
        "rows": rows,
    }


def speed(model, prompts: list[dict], runs: int = 3, max_tokens: int = 64) -> dict:
    """Generation and prompt speed; per-call time with and without the prefix cache (local model)."""
    res: dict = {}
    gen = GenerationParams(0.0, 128, 0)
    short = [Message("user", "Write a long story about a robot that makes tofu pudding.")]
    model.complete(short, GenerationParams(0.0, 8, 0))  # warm up (load)
    c = model.complete(short, gen)
    res["generation"] = {"completion_tokens": c.completion_tokens, "latency_s": round(c.latency_s, 3),
                         "tokens_per_s": round(c.completion_tokens / c.latency_s, 2) if c.latency_s else None}
    p = GenerationParams(0.0, max_tokens, 0)
    local = isinstance(model, LocalModel)
    if local:
        llm, lock = model.llama()
        with lock:
            llm.reset()
        c = model.complete(prompts[0]["messages"], GenerationParams(0.0, 1, 0))
        res["prompt_eval"] = {"prompt_tokens": c.prompt_tokens, "latency_s": round(c.latency_s, 3),
                              "tokens_per_s": round(c.prompt_tokens / c.latency_s, 1) if c.latency_s else None}
    chosen = prompts[:runs]
    warm = []
    model.complete(chosen[0]["messages"], p)  # the system prompt is now evaluated
    for pr in chosen:
        c = model.complete(pr["messages"], p)
        warm.append((c.latency_s, c.prompt_tokens, c.completion_tokens))
    res["planner_call_prefix_cache"] = _summary(warm, max_tokens)
    if local:
        was = model.prefix_cache
        model.prefix_cache = False
        try:
            cold = []
            for pr in chosen:
                c = model.complete(pr["messages"], p)
                cold.append((c.latency_s, c.prompt_tokens, c.completion_tokens))
        finally:
            model.prefix_cache = was
        res["planner_call_no_prefix_cache"] = _summary(cold, max_tokens)
        was = model.fast_grammar
        for fast in (True, False):  # the grammar check: the greedy token first, or the whole vocabulary
            model.fast_grammar = fast
            try:
                calls, texts = [], []
                for pr in chosen:
                    c = model.complete(pr["messages"], GenerationParams(0.0, max_tokens, 0, (), pr["constraint"]))
                    calls.append((c.latency_s, c.prompt_tokens, c.completion_tokens))
                    texts.append(c.text)
            finally:
                model.fast_grammar = was
            res["grammar_call_fast_check" if fast else "grammar_call_full_check"] = _summary(calls, max_tokens)
            res.setdefault("_texts", []).append(texts)
        t = res.pop("_texts")
        res["grammar_checks_same_answers"] = t[0] == t[1]
    return res


def _summary(calls, max_tokens) -> dict:
    return {"calls": len(calls), "max_tokens": max_tokens,
            "mean_latency_s": round(statistics.mean(c[0] for c in calls), 3),
            "mean_prompt_tokens": round(statistics.mean(c[1] for c in calls), 1),
            "mean_completion_tokens": round(statistics.mean(c[2] for c in calls), 1)}


def bench_model(model, prompts: int = 20, max_tokens: int | None = 160, planner: str = "cot-sc-sa",
                speed_runs: int = 3, log=None) -> dict:
    say = log or (lambda s: None)
    t0 = time.perf_counter()
    prs = planner_prompts(prompts, planner)
    say(f"{len(prs)} prompts of planner {planner} from the built-in suite")
    out = {"model": getattr(model, "name", "?"), "config": model.config() if hasattr(model, "config") else {},
           "planner": planner, "machine": machine()}
    say("speed ...")
    out["speed"] = speed(model, prs, speed_runs)
    for constrained in (False, True):
        say(f"format quality, {'with' if constrained else 'without'} the grammar ...")
        out["grammar" if constrained else "free"] = format_quality(model, prs, constrained, max_tokens)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out
