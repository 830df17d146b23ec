"""MkDocs hook: the reference pages generated from the code at build time, so they cannot drift.

- ``reference/cli.md``: every command and option, read from quarc's argparse parsers
  (:func:`quarc.apps.cli.build_parser`, the command modules of every installed plugin included).
- ``reference/formats.md``: the task, plan and result-row formats as JSON Schema, from the
  pydantic models that check every file (``quarc/tasks/schema.py``, ``quarc/eval/planfile.py``,
  ``quarc/eval/rows.py``).

Both pages are added to the site's files in ``on_files``; ``mkdocs.yml`` names them in its
navigation like any written page.
"""

from __future__ import annotations

import argparse
import json
import os
import re

from mkdocs.structure.files import File

CLI_PAGE = "reference/cli.md"
FORMATS_PAGE = "reference/formats.md"


# ---- the command line --------------------------------------------------------------------------

def _cell(text: str) -> str:
    """Text for one cell of a Markdown table (no pipes or newlines; angle brackets kept visible)."""
    return " ".join(str(text).split()).replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def _subparsers(parser: argparse.ArgumentParser):
    """(name, help, subparser) of each subcommand of ``parser``, in the order they were added."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, helps.get(name, ""), sub


def _option_rows(parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)) or action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            names = ", ".join(f"`{s}`" for s in action.option_strings)
            if action.nargs != 0:
                metavar = formatter._format_args(action, formatter._get_default_metavar_for_optional(action))
                names += f" `{metavar}`"
        else:
            names = f"`{formatter._format_args(action, formatter._get_default_metavar_for_positional(action))}`"
        help_text = formatter._expand_help(action) if action.help else ""
        if action.choices is not None and not isinstance(action.choices, dict):
            help_text += f" (one of: {', '.join(map(str, action.choices))})"
        default = action.default
        shown = "" if default in (None, False, argparse.SUPPRESS) or action.nargs == 0 or default == [] else f"`{default}`"
        rows.append(f"| {names.replace('|', chr(92) + '|')} | {_cell(help_text)} | {_cell(shown)} |")
    return rows


def _command(parser: argparse.ArgumentParser, path: list[str], help_text: str, out: list[str]) -> None:
    subs = list(_subparsers(parser))
    level = min(len(path) + 1, 4)
    out.append(f"{'#' * level} `{' '.join(path)}`\n")
    about = parser.description or help_text
    if about:
        out.append(f"{about}\n")
    usage = parser.format_usage().strip()
    out.append(f"```\n{usage}\n```\n")
    rows = _option_rows(parser)
    if rows:
        out.append("| argument | meaning | default |\n|---|---|---|")
        out.extend(rows)
        out.append("")
    if parser.epilog:
        out.append(f"{parser.epilog}\n")
    for name, sub_help, sub in subs:
        _command(sub, path + [name], sub_help, out)


def cli_markdown() -> str:
    from quarc.apps.cli import build_parser

    out = ["# Command line reference\n",
           "Generated at build time from the argument parsers of the `quarc` command "
           "(`quarc/apps/cli.py` and its command modules), with the commands of every installed "
           "plugin: what `quarc COMMAND --help` prints, as tables. Every option is checked before "
           "anything runs; an unknown one is refused with \"did you mean\" "
           "([what is checked](../inputs.md)).\n"]
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps the usage lines at the terminal's width
    try:
        parser = build_parser()
        _command(parser, ["quarc"], "", out)
    finally:
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved
    return "\n".join(out) + "\n"


# ---- the file formats --------------------------------------------------------------------------

def _schema_block(model) -> str:
    schema = model.model_json_schema(mode="validation")
    return "```json\n" + json.dumps(schema, indent=2, ensure_ascii=False) + "\n```\n"


def formats_markdown() -> str:
    from quarc.eval.planfile import PlanLine
    from quarc.eval.rows import REQUIRED, ResultRow
    from quarc.tasks.schema import FORMAT, SuiteDoc, V1Task

    kinds = "\n".join(f"- `{kind}`: " + ", ".join(f"`{k}`" for k in keys) for kind, keys in REQUIRED.items())
    return f"""# File formats

Generated at build time as JSON Schema from the pydantic models that read and write every file
(`model_json_schema()` of each). The schemas are strict: an unknown key is refused with "did you
mean", a value must have the file's own type (`"false"` is not a boolean, `"1400"` not an
amount), NaN and infinities are refused. Checks that span several fields (bowls that overlap, a
reference answer that fails the judge) are made beside the schema and are described in
[what is checked](../inputs.md) and [the benchmarks](../benchmarks.md).

## Task suite (JSON, `"format": "{FORMAT}"`)

The format of the built-in suites (`quarc/tasks/data/*.json`) and of `quarc tasks generate
--out`. Model `quarc.tasks.schema.SuiteDoc`; each task is a `SuiteTask`.

{_schema_block(SuiteDoc)}
## QuARC v1 task (YAML)

One task of the original files (`category_key -> index -> task`), as read before the v1 quirks
are repaired. Model `quarc.tasks.schema.V1Task`.

{_schema_block(V1Task)}
## Plan file (JSONL)

One JSON object per line, read by `quarc replay --plans FILE`. Model
`quarc.eval.planfile.PlanLine`.

{_schema_block(PlanLine)}
## Result row (JSONL)

Every line of `results.jsonl` (`quarc eval`), of `quarc replay --json` and of `quarc models try`.
Model `quarc.eval.rows.ResultRow`; besides the schema, each kind of row must carry these keys
(`quarc.eval.rows.REQUIRED`):

{kinds}

{_schema_block(ResultRow)}"""


# ---- the Python API: the docstrings' reST roles, read as Markdown -------------------------------

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const):(<code>)~?")
_LITERAL_MARK = re.compile(r"<p>::</p>\s*")


def on_page_content(html, page, config, files):
    """The docstrings write ``:class:`~quarc.x.Y``` and end a paragraph with ``::`` (reST); in the
    API page these become plain code and nothing, instead of a stray role name or ``::``."""
    if page.file.src_uri != "reference/api.md":
        return html
    html = _ROLE.sub(r"\1", html)
    html = re.sub(r"(<code>)~", r"\1", html)
    return _LITERAL_MARK.sub("", html)


# ---- the hook ----------------------------------------------------------------------------------

def on_files(files, config):
    for path, make in ((CLI_PAGE, cli_markdown), (FORMATS_PAGE, formats_markdown)):
        files.append(File.generated(config, path, content=make()))
    return files
