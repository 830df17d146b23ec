"""GBNF grammars (llama.cpp) that force an answer into the planners' output format.

Only the form is forced (``Output: <letter>. <skill>`` lines, a description line, a sequence that
ends with DONE); which skill to choose is still the model's. Bounded repetitions (``x{0,240}``)
make llama.cpp's grammar sampler very slow, so the rules use open repetitions and the token
budget bounds the length; a sequence ends at its first DONE.
"""

from __future__ import annotations

from quarc.planners.parsing import lettered


def _alts(items) -> str:
    return " | ".join('"' + s.replace('"', '\\"') + '"' for s in items)


def answer_grammar(skills, kind: str, step: int = 1) -> str:
    """A grammar for ``kind`` in ("single", "cot", "sequence")."""
    names = lettered(skills)
    done = [s for s in names if s.endswith(". DONE")]
    rules = [f"skill ::= {_alts(names)}", 'text ::= [^\\n]+']
    if kind == "single":
        rules.insert(0, 'root ::= "Output: " skill')
    elif kind == "cot":
        rules.insert(0, 'root ::= "Description: " text "\\n" "Output: " skill')
    elif kind == "sequence":
        rules = [
            'root ::= "Description: " text "\\n" it* last',
            'it ::= "Iteration " num ":\\n    Output: " step "\\n"',
            'last ::= "Iteration " num ":\\n    Output: " done',
            'num ::= [1-9] [0-9]?',
            f"step ::= {_alts([s for s in names if s not in done])}",
            f"done ::= {_alts(done)}",
            'text ::= [^\\n]+',
        ]
    else:
        raise ValueError(f"unknown answer kind {kind!r}")
    return "\n".join(rules) + "\n"
