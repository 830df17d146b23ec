"""The model-based planners of the paper's experiments, sharing one prompt and parsing pipeline.

=============  =======  =====  ==========================================================
planner        image    CoT    per step
=============  =======  =====  ==========================================================
naive-llm      no       no     one answer, one skill
naive-mllm     yes      no     one answer, one skill
cot            yes      yes    "Description:" of this iteration's goal, then one skill (ViLa)
cot-sc         yes      yes    the whole remaining sequence; vote against the sequence buffer;
                               on a discrepancy a second prompt chooses between the two
cot-sc-sa      yes      yes    cot-sc + affordance check of the chosen skill; on failure the
                               feedback goes into the prompt, the buffer is cleared, and the
                               model replans (at most ``max_replans`` times per step)
cot-sc-sav     yes      yes    cot-sc-sa + verification: each executed skill's observed effect
                               in the prompt; a skill that failed clears the buffer and becomes
                               feedback (repeat or repair), within the same replan budget
sc-sample      yes      yes    classic self-consistency: ``samples`` answers per step, majority
=============  =======  =====  ==========================================================

Every decision carries a trace: prompts (hash and text), raw answers, parsed skills, the buffer,
votes, discrepancy resolution, affordance verdicts and feedback, tokens and latency; and its typed
statistics (:class:`~quarc.planners.stats.StepStats`: each call's tokens and cost, the discrepancy,
the replans), which are what the result rows count.
"""

from __future__ import annotations

import time
from collections import Counter

from quarc.errors import QuarcError
from quarc.models.base import Completion, GenerationParams, Message
from quarc.planners.base import Decision, Observation, Planner, encode_png
from quarc.planners.grammar import answer_grammar
from quarc.planners.options import (CONSTRAIN, MAX_REPLANS, PARSE_RETRIES, SAMPLE_TEMPERATURE, SAMPLES, TEMPERATURE, CoTSCSAOptions,
                                    ModelPlannerOptions, SCSampleOptions)
from quarc.planners.parsing import ParsedAnswer, display, lettered, parse_answer, sequence_from
from quarc.planners.prompts import PromptMode, PromptSet, pick_examples, prompt_hash, render_system, render_user
from quarc.planners.stats import CallStats, StepStats
from quarc.tasks.model import Task
from quarc.tasks.skills import DONE
from quarc.world.verify import failures
from quarc.world.affordance import DONE_AFFORDANCE


class ModelPlanner(Planner):
    """Shared machinery: prompts, one model call, parsing with one format reminder, traces."""

    name = "model-planner"
    mode = PromptMode("single", feedback=False, image=False)
    needs_model = True
    run_settings = ("temperature", "max_tokens", "constrain", "knowledge")
    #: whether the planner is told the suite's scene facts (``Task.knowledge``) when ``knowledge``
    #: is not given: not the paper's planners, whose prompt stays the paper's
    tells_knowledge = False

    option_schema = ModelPlannerOptions

    def __init__(self, model=None, prompt_dir=None, temperature: float = TEMPERATURE, max_tokens: int | None = None,
                 parse_retries: int = PARSE_RETRIES, constrain: bool = CONSTRAIN, knowledge: bool | None = None):
        if model is None:
            raise QuarcError(f"planner {self.name!r} needs a model (for example --model local)")
        self.model = model
        self.prompts = PromptSet(prompt_dir)
        self.params = GenerationParams(temperature=temperature,
                                       max_tokens=max_tokens or (384 if self.mode.output == "sequence" else 160))
        self.parse_retries = parse_retries
        self.constrain = constrain
        self.knowledge = self.tells_knowledge if knowledge is None else knowledge

    @property
    def uses_image(self) -> bool:  # type: ignore[override]
        return self.mode.image

    # --- episode ---------------------------------------------------------------------------
    def reset(self, task: Task) -> None:
        super().reset(task)
        self.system = render_system(self.prompts, self.mode, pick_examples(task),
                                    task.knowledge if self.knowledge else ())
        self.feedback: list[str] = []
        self._begin_step()

    def _begin_step(self) -> None:
        """The statistics of the step being chosen: every call, a discrepancy, the replans."""
        self._calls: list[CallStats] = []
        self._discrepancy = False
        self._replans = 0

    # --- calls -----------------------------------------------------------------------------
    def _image(self, obs: Observation) -> tuple[bytes, ...]:
        if not self.mode.image or obs.image is None:
            return ()
        img = obs.image
        if isinstance(img, (bytes, bytearray)):
            return (bytes(img),)
        return (encode_png(img),)  # an array from the renderer

    def constraint(self, obs: Observation, kind: str) -> dict | None:
        """The grammar constraint of an answer of ``kind`` at this step, when the planner constrains."""
        if not self.constrain:
            return None
        return {"grammar": answer_grammar(obs.skills, kind, obs.step)}

    def call(self, obs: Observation, user_text: str, trace: dict, purpose: str, kind: str | None = None,
             params: GenerationParams | None = None) -> tuple[Completion, ParsedAnswer]:
        images = self._image(obs)
        msgs = [Message("system", self.system), Message("user", user_text, images)]
        p = params or self.params
        c = self.constrain and kind
        if c:
            p = GenerationParams(p.temperature, p.max_tokens, p.seed, p.stop, self.constraint(obs, kind))
        t0 = time.perf_counter()
        comp = self.model.complete(msgs, p)
        latency = comp.latency_s or (time.perf_counter() - t0)
        parsed = parse_answer(comp.text, obs.skills)
        self._calls.append(CallStats.of(comp))
        trace.setdefault("calls", []).append({
            "purpose": purpose,
            "system_hash": prompt_hash(self.system),
            "user_hash": prompt_hash(user_text),
            "user": user_text,
            "images": len(images),
            "images_dropped": comp.images_dropped,
            "raw": comp.text,
            "parsed": parsed.to_dict(),
            "prompt_tokens": comp.prompt_tokens,
            "completion_tokens": comp.completion_tokens,
            "latency_s": round(latency, 4),
            "cached": comp.cached,
            "cost_usd": comp.cost_usd,
        })
        return comp, parsed

    def ask(self, obs: Observation, trace: dict, purpose: str, kind: str) -> ParsedAnswer:
        """The main prompt, re-asked with a format reminder while the answer cannot be read."""
        user = render_user(self.prompts, self.mode, obs, self.feedback, bool(self._image(obs)))
        _, parsed = self.call(obs, user, trace, purpose, kind)
        for _ in range(self.parse_retries):
            if parsed.ok:
                break
            _, parsed = self.call(obs, user + "\n" + self.prompts.render("format_reminder"), trace, purpose + "-retry", kind)
        return parsed

    def finish(self, trace: dict, skill: str) -> Decision:
        """Decide ``skill``, with the statistics of the calls made since the last decision."""
        stats = StepStats(tuple(self._calls), self._discrepancy, self._replans)
        self._begin_step()
        return Decision(skill, trace, stats)


class NaiveLLMPlanner(ModelPlanner):
    name = "naive-llm"
    mode = PromptMode("single", feedback=False, image=False)

    def act(self, obs: Observation) -> Decision:
        """One answer, one skill (with a description first for the CoT prompt)."""
        trace: dict = {"planner": self.name}
        parsed = self.ask(obs, trace, "plan", self.mode.output)
        if parsed.description:
            trace["description"] = parsed.description
        if not parsed.ok:
            trace["unparsed"] = True
            trace["policy"] = "the answer could not be read; the planner stops"
            return self.finish(trace, DONE)
        return self.finish(trace, parsed.skills[0])


class NaiveMLLMPlanner(NaiveLLMPlanner):
    name = "naive-mllm"
    mode = PromptMode("single", feedback=False, image=True)


class CoTPlanner(NaiveLLMPlanner):
    name = "cot"
    mode = PromptMode("cot", feedback=False, image=True)


class CoTSCPlanner(ModelPlanner):
    """Self-consistency over the step-by-step sequence buffer (Section III-D)."""

    name = "cot-sc"
    mode = PromptMode("sequence", feedback=False, image=True)

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.buffer: dict[int, list[list[str]]] = {}  # step -> earlier sequences' predictions from that step on
        self.discrepancies = 0

    def buffer_state(self) -> dict:
        return {str(k): [seq[0] for seq in v] for k, v in sorted(self.buffer.items())}

    def majority(self, step: int) -> tuple[str | None, int, int, list[str] | None]:
        preds = self.buffer.get(step, [])
        if not preds:
            return None, 0, 0, None
        counts = Counter(seq[0] for seq in preds)
        top = max(counts.values())
        # ties go to the most recent prediction
        best = next(seq for seq in reversed(preds) if counts[seq[0]] == top)
        return best[0], top, len(preds), best

    def store(self, step: int, seq: list[str]) -> None:
        for i in range(1, len(seq)):
            self.buffer.setdefault(step + i, []).append(seq[i:])

    def choose(self, obs: Observation, trace: dict) -> tuple[str | None, list[str]]:
        """One full-sequence answer, the vote against the buffer, and the discrepancy prompt.

        Returns the chosen skill and the fresh sequence to store once the skill is confirmed
        (empty when the skill came from the buffer).
        """
        parsed = self.ask(obs, trace, "plan", "sequence")
        trace["description"] = parsed.description
        seq = sequence_from(parsed, obs.step)
        trace.setdefault("sequences", []).append(seq)
        maj, votes, total, maj_seq = self.majority(obs.step)
        trace["vote"] = {"candidate": seq[0] if seq else None, "majority": maj, "votes": votes, "total": total}
        if not seq:
            if maj is not None:
                trace["policy"] = "the answer could not be read; the buffer's majority is used"
                return maj, []
            return None, []
        cand = seq[0]
        if maj is None or maj == cand:
            return cand, seq
        self.discrepancies += 1
        self._discrepancy = True
        letters = dict(zip(obs.skills, lettered(obs.skills)))
        text = self.prompts.render(
            "discrepancy", iteration=obs.step, candidate=letters.get(cand, display(cand)),
            majority=letters.get(maj, display(maj)), majority_votes=votes, total_votes=total,
            candidate_sequence=", ".join(display(s) for s in seq), majority_sequence=", ".join(display(s) for s in maj_seq),
        )
        user = render_user(self.prompts, self.mode, obs, self.feedback, bool(self._image(obs))) + "\n" + text
        _, choice = self.call(obs, user, trace, "discrepancy", "single")
        picked = choice.skills[0] if choice.ok and choice.skills[0] in (cand, maj) else None
        chosen = picked or cand
        trace["discrepancy"] = {"candidate": cand, "majority": maj, "chosen": chosen,
                                "answer_readable": picked is not None}
        # only a confirmed fresh answer feeds the buffer; the majority's sequence is already in it
        return chosen, (seq if chosen == cand else [])

    def stop_unread(self, trace: dict, **extra) -> Decision:
        """DONE: nothing could be read and the buffer had no majority to fall back on."""
        trace["unparsed"] = True
        trace["policy"] = "the answer could not be read and the buffer is empty; the planner stops"
        trace.update(extra)
        return self.finish(trace, DONE)

    def commit(self, obs: Observation, trace: dict, skill: str, seq: list[str], **extra) -> Decision:
        """Decide ``skill``; a fresh sequence that starts with it goes into the buffer."""
        if seq and seq[0] == skill:
            self.store(obs.step, seq)
        trace["buffer_after"] = self.buffer_state()
        trace.update(extra)
        return self.finish(trace, skill)

    def act(self, obs: Observation) -> Decision:
        trace: dict = {"planner": self.name, "buffer_before": self.buffer_state()}
        skill, seq = self.choose(obs, trace)
        if skill is None:
            return self.stop_unread(trace)
        return self.commit(obs, trace, skill, seq)


class CoTSCSAPlanner(CoTSCPlanner):
    """The paper's method: CoT + self-consistency + skill affordance with bounded replanning."""

    name = "cot-sc-sa"
    mode = PromptMode("sequence", feedback=True, image=True)
    run_settings = (*CoTSCPlanner.run_settings, "max_replans")
    option_schema = CoTSCSAOptions

    def __init__(self, *args, max_replans: int = MAX_REPLANS, on_replan_exhausted: str = "stop", **kw):
        super().__init__(*args, **kw)
        if on_replan_exhausted not in ("stop", "execute"):
            raise QuarcError("on_replan_exhausted must be 'stop' or 'execute'")
        self.max_replans = max_replans
        self.on_replan_exhausted = on_replan_exhausted

    def act(self, obs: Observation) -> Decision:
        trace: dict = {"planner": self.name, "buffer_before": self.buffer_state(), "affordance": []}
        replans = 0
        while True:
            skill, seq = self.choose(obs, trace)
            if skill is None:
                return self.stop_unread(trace, replans=replans)
            aff = obs.check(skill) if skill != DONE else None
            trace["affordance"].append(aff.to_dict() if aff is not None else DONE_AFFORDANCE.to_dict())
            if aff is None or aff.feasible:
                break
            self.feedback.append(f"In iteration {obs.step}, {aff.feedback}")
            self.buffer.clear()
            trace.setdefault("buffer_cleared", 0)
            trace["buffer_cleared"] += 1
            if replans >= self.max_replans:
                trace["replan_exhausted"] = True
                if self.on_replan_exhausted == "stop":
                    trace["policy"] = f"no feasible skill after {replans} replans; the planner stops"
                    trace["replans"] = replans
                    return self.finish(trace, DONE)
                break
            replans += 1
            self._replans = replans
        trace["replans"] = replans
        return self.commit(obs, trace, skill, seq, feedback=list(self.feedback))


class CoTSCSAVPlanner(CoTSCSAPlanner):
    """The paper's method plus verification: after each skill the planner is told its observed
    effect and what the verification of that effect found (:mod:`quarc.world.verify`). A skill
    that did not do what it should clears the sequence buffer (its predictions assumed success)
    and becomes a feedback line, so that the model repeats or repairs it; replanning stays within
    the same ``max_replans`` per step."""

    name = "cot-sc-sav"
    mode = PromptMode("sequence", feedback=True, image=True, verify=True)
    tells_knowledge = True  # the project's planner: told every scene fact its suite states

    def act(self, obs: Observation) -> Decision:
        found = obs.verification[-1] if obs.verification else ()
        failed = failures(found)
        fell = [f for f in found if f not in failed]
        last, k = (obs.history[-1] if obs.history else ""), obs.step - 1
        if failed:  # the buffer's predictions assumed it had worked
            self.feedback.append(f"In iteration {k}, {display(last)} did not do what it should: "
                                 f"{'; '.join(failed)}. Repeat it or repair the plan.")
            self.buffer.clear()
        if fell:
            self.feedback.append(f"In iteration {k}, after {display(last)}: {'; '.join(fell)}. "
                                 "That food cannot be put back; go on with the order.")
        d = super().act(obs)
        if found:
            d.trace["verification"] = list(found)
        return d


class SCSamplePlanner(ModelPlanner):
    """Classic self-consistency: ``samples`` independent CoT answers per step, majority vote."""

    name = "sc-sample"
    mode = PromptMode("cot", feedback=False, image=True)
    run_settings = ("max_tokens", "constrain", "samples")  # it samples at its own temperature
    option_schema = SCSampleOptions

    def __init__(self, *args, samples: int = SAMPLES, temperature: float = SAMPLE_TEMPERATURE, **kw):
        super().__init__(*args, temperature=temperature, **kw)
        self.samples = samples

    def act(self, obs: Observation) -> Decision:
        trace: dict = {"planner": self.name}
        votes: list[str] = []
        for k in range(self.samples):
            p = GenerationParams(self.params.temperature, self.params.max_tokens,
                                 None if self.params.seed is None else self.params.seed + k)
            user = render_user(self.prompts, self.mode, obs, self.feedback, bool(self._image(obs)))
            _, parsed = self.call(obs, user, trace, f"sample-{k + 1}", "cot", params=p)
            if parsed.ok:
                votes.append(parsed.skills[0])
        counts = Counter(votes)
        trace["vote"] = {"samples": votes, "counts": dict(counts)}
        if not votes:
            trace["unparsed"] = True
            trace["policy"] = "no sample could be read; the planner stops"
            return self.finish(trace, DONE)
        top = max(counts.values())
        skill = next(v for v in votes if counts[v] == top)
        return self.finish(trace, skill)
