"""``quarc models ...`` and ``quarc bench model``; and the model options other commands share.

Imports nothing heavy at module level (``quarc --help`` stays fast). Other command modules add
the model options with :func:`add_model_arguments` and build the model with
:func:`model_from_args`::

    add_model_arguments(parser)           # --model --base-url --api-key-env --timeout --max-retries
                                          # --model-option KEY=VALUE --cache --cache-path
    model = model_from_args(args)         # a Model, behind the cache when --cache is not off
"""

from __future__ import annotations

import argparse
import json
import sys

from quarc.apps.argtypes import non_negative_int, output_file, positive_float, positive_int
from quarc.apps.bench_model import bench_model
from quarc.apps.output import open_output
from quarc.apps.trial import errors_line, try_model
from quarc.errors import QuarcError
from quarc.models.base import GenerationParams, Message
from quarc.models.cache import CachedModel, CacheStore
from quarc.models.catalogue import KNOWN_MODELS
from quarc.models.pricing import price_table
from quarc.models.registry import backends, create_cached, default_constrain

CACHE_MODES = ("off", "read", "write", "readwrite")


def add_model_arguments(p, default: str = "local", cache_default: str = "off") -> None:
    g = p.add_argument_group("model")
    g.add_argument("--model", default=default,
                   help="local (embedded Gemma, offline, the default), gpt-4o (needs $OPENAI_API_KEY), "
                        "replay:<file>, or a model name on --base-url")
    g.add_argument("--base-url", default=None,
                   help="an OpenAI-compatible server, e.g. http://127.0.0.1:8000/v1 (vLLM, Ollama, LM Studio, llama.cpp)")
    g.add_argument("--api-key-env", default="OPENAI_API_KEY",
                   help="environment variable that holds the API key (default OPENAI_API_KEY); keys are never "
                        "taken on the command line")
    g.add_argument("--timeout", type=positive_float, default=None, help="seconds per request attempt (default 120)")
    g.add_argument("--max-retries", type=non_negative_int, default=None, help="retries on 429/5xx/timeouts/connection errors (default 4)")
    g.add_argument("--model-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a backend option, e.g. vision=false, grammar_field=guided_grammar, n_ctx=4096 (repeatable)")
    g.add_argument("--cache", default=cache_default, choices=CACHE_MODES,
                   help=f"model answer cache (default {cache_default})")
    g.add_argument("--cache-path", default=None, help="cache database (default $QUARC_CACHE or .quarc-cache/models.sqlite)")


def _value(v: str):
    low = v.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    if v[:1] in "{[":
        try:
            return json.loads(v)
        except ValueError:
            pass
    return v


def model_options(args) -> dict:
    """The backend options the arguments name (``--model-option``, and for a remote model
    ``--timeout``, ``--max-retries``, ``--api-key-env`` when given), without ``base_url`` (an
    argument of its own)."""
    opts: dict = {}
    for kv in getattr(args, "model_option", None) or []:
        k, sep, v = kv.partition("=")
        if not sep or not k:
            raise QuarcError(f"--model-option takes KEY=VALUE, not {kv!r}")
        if "key" in k.lower() and k.lower() != "key_env":
            raise QuarcError("API keys are read from the environment (--api-key-env), never from the command line")
        if k.replace("-", "_") == "base_url":
            raise QuarcError("the server is given with --base-url, not --model-option base_url=...")
        opts[k.replace("-", "_")] = _value(v)
    spec = getattr(args, "model", "local") or "local"
    remote = bool(getattr(args, "base_url", None)) or not (spec == "local" or spec.startswith(("local:", "replay:", "scripted:")))
    _refuse_idle_model_arguments(args, spec, remote)
    if remote:
        for k in ("timeout", "max_retries"):
            if getattr(args, k, None) is not None:
                opts.setdefault(k, getattr(args, k))
        env = getattr(args, "api_key_env", None)
        if env and env != "OPENAI_API_KEY":
            opts.setdefault("key_env", env)
    return opts


def _refuse_idle_model_arguments(args, spec: str, remote: bool) -> None:
    """Request options for a backend that makes no requests, or a cache path without a cache,
    would do nothing: refused in one line."""
    if not remote:
        given = [flag for flag, v in (("--timeout", getattr(args, "timeout", None)),
                                      ("--max-retries", getattr(args, "max_retries", None))) if v is not None]
        env = getattr(args, "api_key_env", None)
        if env and env != "OPENAI_API_KEY":
            given.append("--api-key-env")
        if given:
            raise QuarcError(f"{', '.join(given)} only act on OpenAI-compatible servers (--base-url or a remote model); "
                             f"--model {spec} sends no requests")
    if getattr(args, "cache", "off") == "off" and getattr(args, "cache_path", None):
        raise QuarcError("--cache-path only acts with --cache read, write or readwrite")


def model_from_args(args):
    """The model the options name, behind the cache for ``--cache``."""
    return create_cached(getattr(args, "model", "local") or "local", cache=getattr(args, "cache", "off") or "off",
                         cache_path=getattr(args, "cache_path", None), base_url=getattr(args, "base_url", None),
                         **model_options(args))


# --- commands -------------------------------------------------------------------------------
def cmd_models_list(args) -> int:
    bs = backends()
    if args.json:
        for b in bs:
            c = b.capabilities
            print(json.dumps({"backend": b.name, "description": b.description,
                              "capabilities": None if c is None else c.__dict__}))
        for m in KNOWN_MODELS:
            print(json.dumps({"model": m.pattern, "capabilities": m.capabilities.__dict__, "system_role": m.system_role,
                              "note": m.note}))
        return 0
    print("Backends (--model):")
    for b in bs:
        print(f"  {b.name:10s} {b.description}")
    print("\nKnown models (any other name: an OpenAI-compatible model; capabilities assumed: vision, 8k, no structured output):")
    print(f"  {'pattern':16s} {'vision':6s} {'context':>9s}  {'structured':10s} note")
    for m in KNOWN_MODELS:
        c = m.capabilities
        print(f"  {m.pattern:16s} {'yes' if c.vision else 'no':6s} {c.max_context:>9,d}  "
              f"{'yes' if c.structured_output else 'no':10s} {m.note}")
    t = price_table()
    print(f"\nPrices (USD per million tokens, {t.source}, checked {t.checked or '?'}; override with $QUARC_PRICES):")
    for name, p in sorted(t.prices.items()):
        cached = f", cached input {p.cached_input:g}" if p.cached_input is not None else ""
        print(f"  {name:18s} input {p.input:g}{cached}, output {p.output:g}")
    return 0


def cmd_models_check(args) -> int:
    model = model_from_args(args)
    inner = model.model if isinstance(model, CachedModel) else model
    print(f"model: {model!r}", file=sys.stderr)
    if hasattr(inner, "check"):
        ids = inner.check()
        print(f"server models: {', '.join(ids) if ids else '(none listed)'}")
    c = model.complete([Message("user", args.prompt)], GenerationParams(0.0, args.max_tokens, 0))
    print(json.dumps({"model": c.model, "text": c.text, "prompt_tokens": c.prompt_tokens,
                      "completion_tokens": c.completion_tokens, "latency_s": round(c.latency_s, 3),
                      "cost_usd": c.cost_usd, "cached": c.cached, "retries": c.retries}))
    return 0


def cmd_models_try(args) -> int:
    """A few closed-loop episodes of a model planner (the whole loop on a real model)."""
    model = model_from_args(args)
    opts = {"max_replans": args.max_replans} if args.max_replans is not None else {}
    constrain = args.constrain if args.constrain is not None else default_constrain(args.model)
    rows = try_model(model, args.task, args.planner, args.tasks, constrain=constrain, max_tokens=args.max_tokens,
                     step_limit=args.step_limit, planner_options=opts, out=args.json)
    stats = getattr(model, "stats", None)
    if stats:
        print(f"cache: {stats()}", file=sys.stderr)

    line = errors_line(rows)
    if line:
        print(f"quarc: {line}", file=sys.stderr)
    return 1 if line else 0


def cmd_models_export(args) -> int:
    n = CacheStore(args.cache_path, readonly=True).export_jsonl(args.out)
    print(f"wrote {n} recorded answers to {args.out} (serve them with --model replay:{args.out})", file=sys.stderr)
    return 0


def cmd_bench_model(args) -> int:
    model = model_from_args(args)
    res = bench_model(model, prompts=args.prompts, max_tokens=args.max_tokens, planner=args.planner,
                      speed_runs=args.speed_runs, log=lambda s: print(s, file=sys.stderr))
    with open_output(args.json) as f:
        f.write(json.dumps(res, indent=1) + "\n")
    s = res["speed"]
    print(f"generation {s['generation']['tokens_per_s']} tokens/s; planner call {s['planner_call_prefix_cache']['mean_latency_s']} s "
          f"with the prefix cache" + (f", {s['planner_call_no_prefix_cache']['mean_latency_s']} s without"
                                      if "planner_call_no_prefix_cache" in s else ""), file=sys.stderr)
    for k in ("free", "grammar"):
        r = res[k]
        print(f"{k:8s} parse {r['parse_rate']:.0%}, valid skill {r['valid_skill_rate']:.0%}, reference match "
              f"{r['reference_match_rate']:.0%}, {r['mean_latency_s']} s per call", file=sys.stderr)
    return 0


def add_parsers(sub, bench_sub) -> None:
    m = sub.add_parser("models", help="model backends: list, check, try a planner, export the cache")
    msub = m.add_subparsers(dest="models_command", required=True)
    q = msub.add_parser("list", help="registered backends, known models' capabilities, prices")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_models_list)

    q = msub.add_parser("check", help="reach the model and get one short answer")
    add_model_arguments(q)
    q.add_argument("--prompt", default="Say OK.")
    q.add_argument("--max-tokens", type=positive_int, default=8)
    q.set_defaults(func=cmd_models_check)

    q = msub.add_parser("try", help="run a model planner closed loop on a few tasks")
    add_model_arguments(q)
    q.add_argument("--tasks", default="quarc")
    q.add_argument("--task", action="append", help="task id (repeatable; default: the first task)")
    q.add_argument("--planner", default="cot-sc-sa")
    q.add_argument("--constrain", action=argparse.BooleanOptionalAction, default=None,
                   help="grammar-constrained answers (llama.cpp backends; default: on for --model local)")
    q.add_argument("--max-tokens", type=positive_int, default=None)
    q.add_argument("--step-limit", type=positive_int, default=None)
    q.add_argument("--max-replans", type=non_negative_int, default=None, help="cot-sc-sa: replans per step (default 5)")
    q.add_argument("--json", default=None, type=output_file, help="write the episodes with their traces to this JSONL file")
    q.set_defaults(func=cmd_models_try)

    q = msub.add_parser("export", help="write a cache database as JSONL for the replay backend")
    q.add_argument("--cache-path", default=None, help="cache database (default $QUARC_CACHE or .quarc-cache/models.sqlite)")
    q.add_argument("--out", required=True, type=output_file)
    q.set_defaults(func=cmd_models_export)

    q = bench_sub.add_parser("model", help="model speed and answer-format quality with and without the grammar")
    add_model_arguments(q)
    q.add_argument("--planner", default="cot-sc-sa")
    q.add_argument("--prompts", type=positive_int, default=20)
    q.add_argument("--max-tokens", type=positive_int, default=160)
    q.add_argument("--speed-runs", type=positive_int, default=3)
    q.add_argument("--json", default="-", type=output_file, help="output file, or - for stdout")
    q.set_defaults(func=cmd_bench_model)
