"""``quarc bench loop``: what one planning step costs the harness itself.

The model is a zero-latency replay of the reference answer in the planner's output format, so
the figures are the harness: observe, render, build the prompt, parse, check affordance,
execute, judge.
"""

from __future__ import annotations

import os
import platform
import time

from quarc.eval.episode import run_episode
from quarc.eval.runconfig import PAPER_IMAGE_SIZE
from quarc.models.base import Capabilities, Completion
from quarc.models.scripted import ScriptedModel
from quarc.planners import create, factory
from quarc.planners.parsing import lettered
from quarc.suites import load_tasks
from quarc.tasks.model import TABLE_ORDER
from quarc.world.goal import goal_for
from quarc.world.judge import judge
from quarc.tasks.skills import skill_set
from quarc.world.worlds import create_for_run, takes_setting


def reference_answers(task, sequence: bool):
    """A callable model answer that follows the task's reference, in the planner's format: the
    whole remaining sequence (``sequence``, as ``cot-sc*`` ask) or one step."""
    skills = skill_set(task.colors)
    L = dict(zip(skills, lettered(skills)))
    ref = list(task.answer)

    def answer(messages, params):
        step = max(1, messages[-1].text.count("Iteration") - 0)
        step = min(step, len(ref))
        if sequence:
            if "disagree" in messages[-1].text:
                return f"Output: {L[ref[step - 1]]}"
            return "Description: replay\n" + "\n".join(
                f"Iteration {step + i}:\n    Output: {L[s]}" for i, s in enumerate(ref[step - 1:]))
        return f"Description: replay\nOutput: {L[ref[step - 1]]}"

    return answer


class ReferenceFollower:
    """A zero-latency model that answers every planner prompt with the task's reference step.

    It finds the task by the instruction in the prompt (among ``tasks``) and answers in the
    format the system prompt asks for. For benchmarks of the harness and tests of the plumbing.
    """

    name = "reference-follower"

    def __init__(self, tasks):
        self.capabilities = Capabilities(vision=True, max_context=1_000_000)
        self.tasks = list(tasks)
        self.calls = 0

    def complete(self, messages, params=None):
        self.calls += 1
        user = messages[-1].text
        task = next(t for t in self.tasks if f"Instruction: {t.instruction}\n" in user)
        text = reference_answers(task, "Plan the whole rest" in messages[0].text)(messages, params)
        return Completion(text=text, model=self.name, prompt_tokens=len(user.split()), completion_tokens=len(text.split()))


def bench_loop(sim="mujoco", physics="fast", image_size=PAPER_IMAGE_SIZE, planner="cot-sc-sa", tasks="quarc", episodes=5) -> dict:
    ts = load_tasks(tasks)
    chosen = [next(t for t in ts.tasks if t.category is c) for c in TABLE_ORDER]
    chosen = (chosen * ((episodes + len(chosen) - 1) // len(chosen)))[:episodes]
    steps = plan_s = exec_s = render_s = wall = judge_s = 0.0
    n_steps = 0
    sequence = factory(planner).mode.output == "sequence"
    for task in chosen:
        world = create_for_run(sim, task, {"physics": physics})
        model = ScriptedModel(reference_answers(task, sequence))
        p = create(planner, model=model)
        t0 = time.perf_counter()
        ep = run_episode(task, p, world, image_size=image_size)
        wall += time.perf_counter() - t0
        tj = time.perf_counter()
        judge(task, world.state, len(ep.steps), goal=goal_for(task), layout=world.layout)
        judge_s += time.perf_counter() - tj
        world.close()
        n_steps += len(ep.steps)
        plan_s += sum(s.wall_s for s in ep.steps)
        exec_s += sum(s.exec_s for s in ep.steps)
        render_s += sum(s.render_s for s in ep.steps)
        assert ep.verdict.success, (task.id, ep.verdict.reasons)
    steps = max(n_steps, 1)
    return {
        "ms_per_step": round(1000 * wall / steps, 2),
        "ms_per_step_render": round(1000 * render_s / steps, 2),
        "ms_per_step_sim": round(1000 * exec_s / steps, 2),
        "ms_per_step_plan": round(1000 * plan_s / steps, 2),
        "ms_per_episode_judge": round(1000 * judge_s / max(1, len(chosen)), 2),
        "steps": n_steps, "episodes": len(chosen), "sim": sim, "physics": physics if takes_setting(sim, "physics") else None,
        "image_size": list(image_size) if image_size else None, "planner": planner,
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
    }
