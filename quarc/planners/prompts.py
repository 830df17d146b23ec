"""Prompt templates (files beside this module) and their rendering.

Templates use ``$name`` placeholders (:class:`string.Template`). A user swaps any of them, for
example for the paper's exact text, by putting a file of the same name in a folder and passing
that folder as ``prompt_dir``; missing files fall back to the built-in ones.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

from quarc.planners.parsing import display, lettered
from quarc.tasks import read_tasks
from quarc.tasks.skills import KINDS, skill_set
from quarc.world.specs import descriptions

TEMPLATES = ("system", "user", "output_single", "output_cot", "output_sequence", "reasoning",
             "discrepancy", "format_reminder", "verification")
#: Built-in tasks used as the two worked examples; another pair is used when one of them is under test.
EXAMPLE_IDS = (("obstacles/6", "general_easy/2"), ("obstacles/7", "general_easy/5"))


def prompt_hash(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


class PromptSet:
    def __init__(self, prompt_dir: str | Path | None = None):
        self.dir = Path(prompt_dir) if prompt_dir else None
        self._cache: dict[str, Template] = {}

    def template(self, name: str) -> Template:
        if name not in self._cache:
            text = None
            if self.dir is not None and (self.dir / f"{name}.txt").is_file():
                text = (self.dir / f"{name}.txt").read_text("utf-8")
            if text is None:
                text = resources.files("quarc.planners").joinpath("prompts", f"{name}.txt").read_text("utf-8")
            self._cache[name] = Template(text)
        return self._cache[name]

    def render(self, name: str, **values) -> str:
        return self.template(name).safe_substitute(**values).rstrip() + "\n"


@dataclass(frozen=True)
class PromptMode:
    output: str  # "single" | "cot" | "sequence"
    feedback: bool  # the planner sends affordance feedback
    image: bool  # the planner sends the current image
    verify: bool = False  # the planner is told each executed skill's observed effect and its verification


def skill_descriptions() -> str:
    lines = descriptions()
    return "\n".join(f"{i}. {display(k)}: {lines[k]}" for i, k in enumerate(KINDS, 1))


def _skill_list(skills) -> str:
    return "[" + ", ".join(repr(s) for s in lettered(skills)) + "]"


def _explain(task) -> list[str]:
    ans = list(task.answer)
    out = []
    srcs = [ans[i - 1][8:-5] for i, s in enumerate(ans) if s == "scoop"]
    dsts = [ans[i - 1][8:-5] for i, s in enumerate(ans) if s == "drop_food"]
    if srcs:
        n = len(srcs)
        out.append(f"The food comes from the {srcs[0]} bowl and goes into the {dsts[0]} bowl, "
                   f"{n} scoop{'s' if n > 1 else ''}: move, scoop, move, drop each time.")
    if "pull_bowl_closer" in ans:
        pulled = ans[ans.index("pull_bowl_closer") - 1][8:-5]
        why = "the dumbwaiter door" if "open_dumbwaiter" in ans else "the tool holder"
        out.append(f"The {pulled} bowl stands in the way of {why}, so it is pulled closer first, with an empty gripper.")
    if "put_bowl_into_dumbwaiter" in ans:
        out.append("The bowl goes into the dumbwaiter only after the spoon is back and the door is open.")
    return out


def render_example(n: int, task, skill_numbers: bool = True) -> str:
    skills = skill_set(task.colors)
    letters = {s: lettered(skills)[i] for i, s in enumerate(skills)}
    lines = [f"Example {n}:", f"    Skill set: {_skill_list(skills)}",
             f"    Initial object list: {task.object_list()!r}", f"    Instruction: {task.instruction}", ""]
    for i, s in enumerate(task.answer, 1):
        lines += [f"    Iteration {i}:", f"        Output: {letters[s]}"]
    lines += ["", "    Explanation:"] + [f"        - {e}" for e in _explain(task)]
    return "\n".join(lines)


@lru_cache(maxsize=1)
def _builtin_suite():
    return read_tasks("quarc")  # its examples only: the judge's check of the suite is a layer above


def pick_examples(task_under_test) -> list:
    suite = _builtin_suite()
    for pair in EXAMPLE_IDS:
        chosen = [suite.get(i) for i in pair]
        if all(not _same_task(c, task_under_test) for c in chosen):
            return chosen
    raise RuntimeError("no example pair differs from the task under test")


def _same_task(a, b) -> bool:
    return a.instruction == b.instruction and a.bowls == b.bowls


def scene_facts(knowledge) -> str:
    """The task's scene facts (``Task.knowledge``) as further items of "Additional knowledge",
    numbered on from the template's four; empty without facts (the paper's prompt)."""
    return "".join(f"\n{i}. {text}" for i, (_, text) in enumerate(knowledge, 5))


def render_system(prompts: PromptSet, mode: PromptMode, examples, knowledge=()) -> str:
    """The system prompt; ``knowledge``: the scene facts the planner is told (none: the paper's text)."""
    feedback_format = ("Previous affordance feedback: skills that could not be executed in earlier iterations, "
                       "why, and what to do instead. Take it into account.\n") if mode.feedback else ""
    image_format = "Current observation: an image of the table as it is now.\n" if mode.image else ""
    reasoning = prompts.render("reasoning").rstrip() if mode.output != "single" else ""
    if mode.verify:  # one more section, after the reasoning (other planners' prompts are unchanged)
        reasoning += "\n\n" + prompts.render("verification").rstrip()
    if mode.verify:
        feedback_format += ("Observed effect: under each executed iteration, what the skill did and, when it did not "
                            "do what it should, what the verification found.\n")
    return prompts.render(
        "system",
        reasoning=reasoning,
        skill_descriptions=skill_descriptions(),
        feedback_format=feedback_format,
        image_format=image_format,
        output_requirements=prompts.render(f"output_{mode.output}").rstrip(),
        examples="\n\n".join(render_example(i, t) for i, t in enumerate(examples, 1)),
        scene_facts=scene_facts(knowledge),
    )


def render_user(prompts: PromptSet, mode: PromptMode, obs, feedback: list[str], image_attached: bool) -> str:
    skills = list(obs.skills)
    lettered_skills = lettered(skills)
    letters = {s: lettered_skills[i] for i, s in enumerate(skills)}
    fb = ""
    if mode.feedback:
        fb = "    Previous affordance feedback:" + ("".join(f"\n        {f}" for f in feedback) if feedback else " none") + "\n"
    image_note = "    Current observation: the attached image.\n" if image_attached else ""
    its = []
    effects = list(obs.outcomes) if mode.verify else []
    checks = list(obs.verification) if mode.verify else []
    for i, s in enumerate(obs.history, 1):
        its += [f"    Iteration {i}:", f"        Output: {letters.get(s, display(s))}"]
        if i <= len(effects):
            its.append(f"        Observed effect: {effects[i - 1].effect}")
            if i <= len(checks) and checks[i - 1]:
                its.append(f"        Verification: {'; '.join(checks[i - 1])}")
    its += [f"    Iteration {obs.step}:", "        Output:"]
    return prompts.render(
        "user",
        skill_set=_skill_list(skills),
        object_list=repr(list(obs.objects)),
        instruction=obs.instruction,
        feedback=fb,
        image_note=image_note,
        iterations="\n".join(its),
    )
