"""Reading model answers: ``Description: ...`` then ``Iteration k:`` / ``Output: X. skill`` lines.

The parser accepts a skill by letter, by name or both, in the formatting noise real models
produce (markdown bold, quotes, backticks, bullets, "Output - J) grasp spoon", skills written
with spaces or underscores, the iteration and the output on one line). When letter and name
disagree the name wins and a note says so. Nothing here raises on a bad answer: the result says
what could not be read, and the raw text is kept. Work is bounded: only the first
:data:`MAX_ANSWER_CHARS` characters of an answer and :data:`MAX_LINE_CHARS` of each line are read
(a note says when more was cut).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from quarc.tasks.skills import DONE, letter, normalise_skill

_OUTPUT = re.compile(r"(?:^|\b)(?:final\s+)?(?:output|answer|action|skill)\s*[:\-=]\s*(.+)$", re.IGNORECASE)
_ITER = re.compile(r"\biteration\s*(\d+)\s*[:.)]?", re.IGNORECASE)
_DESC = re.compile(r"^\s*description\s*[:\-]\s*(.*)$", re.IGNORECASE)
_LETTERED = re.compile(r"^\(?([A-Za-z]{1,2})\s*[.):\]]\s*(.*)$")
_LETTER_ONLY = re.compile(r"^\(?([A-Z]{1,2})\)?\s*[.):]?$")
_NOISE = str.maketrans({c: " " for c in "*`\"'[]{}#>|"})
MAX_ANSWER_CHARS = 64_000
MAX_LINE_CHARS = 2_000


def display(skill: str) -> str:
    """How the prompts write a skill: ``grasp spoon``, ``move to white bowl``, ``DONE``."""
    return skill if skill == DONE else skill.replace("_", " ")


def lettered(skills) -> list[str]:
    return [f"{letter(i)}. {display(s)}" for i, s in enumerate(skills)]


@dataclass
class ParsedStep:
    skill: str
    iteration: int | None = None
    text: str = ""


@dataclass
class ParsedAnswer:
    raw: str
    description: str = ""
    steps: list[ParsedStep] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.steps)

    @property
    def skills(self) -> list[str]:
        return [s.skill for s in self.steps]

    def to_dict(self) -> dict:
        return {"description": self.description, "skills": self.skills,
                "iterations": [s.iteration for s in self.steps], "problems": self.problems}


def read_skill(text: str, skills) -> tuple[str | None, str | None]:
    """One skill from ``text`` (``J. grasp spoon``, ``J``, ``grasp_spoon``); (skill, note)."""
    skills = list(skills)
    letters = {letter(i): s for i, s in enumerate(skills)}
    colors = [s[len("move_to_"):-len("_bowl")] for s in skills if s.startswith("move_to_")]
    t = text.translate(_NOISE).strip().rstrip(".;,")
    t = re.sub(r"^[-\u2022]\s*", "", t).strip()
    if not t:
        return None, "empty output"
    by_letter = None
    m = _LETTERED.match(t)
    if m and m.group(1).upper() in letters and (m.group(1).isupper() or len(m.group(1)) == 1):
        by_letter, t = letters[m.group(1).upper()], m.group(2).strip()
    elif _LETTER_ONLY.match(t) and _LETTER_ONLY.match(t).group(1) in letters:
        return letters[_LETTER_ONLY.match(t).group(1)], None
    name = t.split("(")[0].split(" - ")[0].split(":")[0].strip()
    by_name, note = normalise_skill(name, colors) if name else (None, None)
    if by_name is not None and by_name not in skills:
        by_name = None
    if by_name is None and name:  # "move to the white bowl", trailing words
        words = re.findall(r"[a-z]+|DONE", name, flags=re.IGNORECASE)
        for n in range(min(len(words), 6), 0, -1):
            cand, _ = normalise_skill(" ".join(w for w in words[:n] if w.lower() != "the"), colors, fuzzy=False)
            if cand in skills:
                by_name = cand
                break
    if by_letter and by_name and by_letter != by_name:
        return by_name, f"letter says {by_letter!r} but the name says {by_name!r}; the name is used"
    if by_letter or by_name:
        return by_letter or by_name, None
    return None, f"cannot read a skill in {text.strip()!r}"


def parse_answer(text: str, skills) -> ParsedAnswer:
    """Every ``Output:`` in order, with the iteration it belongs to when one is given."""
    ans = ParsedAnswer(raw=text or "")
    if not text or not text.strip():
        ans.problems.append("empty answer")
        return ans
    if len(text) > MAX_ANSWER_CHARS:
        ans.problems.append(f"the answer is {len(text)} characters long; only the first {MAX_ANSWER_CHARS} are read")
        text = text[:MAX_ANSWER_CHARS]
    current_iter = None
    for line in text.splitlines():
        clean = line[:MAX_LINE_CHARS].translate(_NOISE).strip()
        if not clean:
            continue
        d = _DESC.match(clean)
        if d and not ans.description:
            ans.description = d.group(1).strip()
            continue
        it = _ITER.search(clean)
        if it:
            current_iter = int(it.group(1))
            clean = clean[it.end():].strip()
            if not clean:
                continue
        m = _OUTPUT.search(clean)
        body = m.group(1) if m else (clean if it else None)
        if body is None:
            continue
        skill, note = read_skill(body, skills)
        if skill is None:
            ans.problems.append(note)
            continue
        if note:
            ans.problems.append(note)
        ans.steps.append(ParsedStep(skill, current_iter, line.strip()))
        current_iter = None
    if not ans.steps:
        # a bare answer such as "J. grasp spoon" or "grasp_spoon"
        lines = [ln for ln in text.strip().splitlines() if ln.strip()]
        if len(lines) == 1:
            skill, note = read_skill(lines[0], skills)
            if skill:
                ans.steps.append(ParsedStep(skill, None, lines[0]))
                return ans
        ans.problems.append("no 'Output:' line names a skill")
    return ans


def sequence_from(parsed: ParsedAnswer, step: int) -> list[str]:
    """The skills for iterations ``step, step+1, ...`` of a full-sequence answer.

    Models often restate the executed iterations; steps numbered before ``step`` are dropped.
    """
    numbered = [s for s in parsed.steps if s.iteration is not None]
    if numbered and len(numbered) == len(parsed.steps):
        return [s.skill for s in parsed.steps if s.iteration >= step]
    return parsed.skills
