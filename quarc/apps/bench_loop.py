"""``quarc bench loop``: what one planning step costs the harness itself.

The model is a zero-latency replay of the reference answer in the planner's output format, so
the figures are the harness: observe, render, build the prompt, parse, check affordance,
execute, judge.

Wall times per step (``ms_per_step*``) and the process's CPU time (``cpu_*``: user + system of
every thread, so the GL rasterizer's threads are counted, which a wall clock or a Python
profiler of the main thread misses): per episode in all (world built, episodes run, judged,
closed), and per step the frame (drawing the scene and reading its pixels back), its PNG, the
skill, and the rest (the planner, the observation, the judge's and the point-of-no-return
checks). Episodes run one after another, so the process's CPU time between two points is the
work between them.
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


def _cpu_s() -> float:
    """User + system CPU seconds of this process, all its threads (``CLOCK_PROCESS_CPUTIME_ID``:
    nanoseconds, where ``os.times`` counts in clock ticks of 10 ms)."""
    return time.process_time()


class _CpuSplit:
    """The process's CPU time in a world's frames, in the PNG of each, and in its skills: the
    world's ``render`` and ``execute`` are timed on the instance, and the PNG is what lies between
    a frame's end and the episode loop's ``image_sink`` (which it calls right after encoding)."""

    def __init__(self):
        self.render = self.png = self.execute = 0.0
        self._frame_end: float | None = None

    def attach(self, world) -> None:
        render, execute = world.render, world.execute

        def timed_render(*a, **k):
            c = _cpu_s()
            out = render(*a, **k)
            self._frame_end = _cpu_s()
            self.render += self._frame_end - c
            return out

        def timed_execute(skill):
            c = _cpu_s()
            try:
                return execute(skill)
            finally:
                self.execute += _cpu_s() - c

        world.render, world.execute = timed_render, timed_execute

    def sink(self, step: int, png: bytes) -> None:
        if self._frame_end is not None:
            self.png += _cpu_s() - self._frame_end
            self._frame_end = None
        return None  # nothing is stored: a path of None, as without a sink


def bench_loop(sim="mujoco", physics="fast", image_size=PAPER_IMAGE_SIZE, planner="cot-sc-sa", tasks="quarc", episodes=5) -> dict:
    ts = load_tasks(tasks)
    chosen = [next(t for t in ts.tasks if t.category is c) for c in TABLE_ORDER]
    chosen = (chosen * ((episodes + len(chosen) - 1) // len(chosen)))[:episodes]
    steps = plan_s = exec_s = render_s = wall = judge_s = 0.0
    n_steps = 0
    sequence = factory(planner).mode.output == "sequence"
    split = _CpuSplit()
    cpu0 = _cpu_s()
    for task in chosen:
        world = create_for_run(sim, task, {"physics": physics})
        split.attach(world)
        model = ScriptedModel(reference_answers(task, sequence))
        p = create(planner, model=model)
        t0 = time.perf_counter()
        ep = run_episode(task, p, world, image_size=image_size, image_sink=split.sink)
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
    cpu = _cpu_s() - cpu0
    steps = max(n_steps, 1)
    per_step = lambda x: round(1000 * x / steps, 2)  # noqa: E731
    return {
        "ms_per_step": round(1000 * wall / steps, 2),
        "ms_per_step_render": round(1000 * render_s / steps, 2),
        "ms_per_step_sim": round(1000 * exec_s / steps, 2),
        "ms_per_step_plan": round(1000 * plan_s / steps, 2),
        "ms_per_episode_judge": round(1000 * judge_s / max(1, len(chosen)), 2),
        "cpu_s_per_episode": round(cpu / max(1, len(chosen)), 3),
        "cpu_ms_per_step": per_step(cpu),
        "cpu_ms_per_step_frame": per_step(split.render), "cpu_ms_per_step_png": per_step(split.png),
        "cpu_ms_per_step_skill": per_step(split.execute),
        "cpu_ms_per_step_rest": per_step(cpu - split.render - split.png - split.execute),
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "steps": n_steps, "episodes": len(chosen), "sim": sim, "physics": physics if takes_setting(sim, "physics") else None,
        "image_size": list(image_size) if image_size else None, "planner": planner,
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
    }
