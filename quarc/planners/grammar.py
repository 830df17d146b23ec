"""GBNF grammars (llama.cpp) that force an answer into the planners' output format.

Only the form is forced (``Output: <letter>. <skill>`` lines, a description line, a sequence that
ends with DONE); which skill to choose is still the model's.
"""

from __future__ import annotations

from quarc.planners.parsing import lettered


def _skill_rule(skills) -> str:
    alts = " | ".join('"' + s.replace('"', '\\"') + '"' for s in lettered(skills))
    return f"skill ::= {alts}"


def _done_rule(skills) -> str:
    done = next(s for s in lettered(skills) if s.endswith(". DONE"))
    return f'done ::= "{done}"'


def answer_grammar(skills, kind: str, step: int = 1, max_steps: int = 16) -> str:
    """A grammar for ``kind`` in ("single", "cot", "sequence")."""
    rules = [_skill_rule(skills), 'text ::= [^\\n]{1,240}']
    if kind == "single":
        rules.insert(0, 'root ::= "Output: " skill')
    elif kind == "cot":
        rules.insert(0, 'root ::= "Description: " text "\\n" "Output: " skill')
    elif kind == "sequence":
        rules.insert(0, 'root ::= "Description: " text "\\n" it{0,%d} last' % max_steps)
        rules += [
            'it ::= "Iteration " num ":\\n    Output: " skill "\\n"',
            'last ::= "Iteration " num ":\\n    Output: " done',
            'num ::= [1-9] [0-9]?',
            _done_rule(skills),
        ]
    else:
        raise ValueError(f"unknown answer kind {kind!r}")
    return "\n".join(rules) + "\n"
