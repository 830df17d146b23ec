"""The run configuration (:class:`EvalConfig`, one pydantic model), and the rules for the folder a
run writes into.

:class:`EvalConfig` is the one declaration of a run's options: each field's type, bounds and
default are written on it once (the planners' settings take their defaults from
:mod:`quarc.planners.options`); the fields that decide which episodes a run holds are marked
:data:`IDENTITY` on the field itself; ``quarc eval``'s arguments are made from its fields
(:mod:`quarc.apps.eval_commands`); a worker receives it as it is (it pickles). Building one checks
types and ranges (``workers >= 1``, ``samples >= 1``, ``0 <= temperature <= 2``, image sizes,
unique seeds, planners and task ids, known worlds, faults and presets): a bad value is
:class:`~quarc.errors.QuarcError` with one line.

:func:`check_config` then refuses what cannot run in this combination: unknown planner names, the
model backend's options, and options that would do nothing (``retry_errors`` without ``resume``,
``video`` in the symbolic world, ``physics`` other than the default in the symbolic world,
``ray_address`` without the Ray backend, a planner setting such as ``max_replans`` or
``samples`` given (:meth:`EvalConfig.given`) while no planner of the run declares it in its
``run_settings``, model settings with model-free planners only). Each problem is one line.

:func:`read_run_record` reads ``config.json`` of a run folder through the same model.
:func:`prepare_folder` decides whether a run may write into its folder: a new run needs a new or
empty folder (it never overwrites what it did not write); ``--resume`` needs a folder that holds
a quarc run (its ``config.json``), or an empty or missing one (then there is nothing to resume).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from quarc.errors import QuarcError
from quarc.eval.paper import PRESETS
from quarc.eval.lock import LOCK_NAME
from quarc.files import is_scratch
from quarc.models.cache import DEFAULT_PATH as DEFAULT_CACHE_PATH
from quarc.models.registry import backend_name, check_options
from quarc.planners.options import MAX_REPLANS, SAMPLES, TEMPERATURE
from quarc.planners.registry import declared, names, needs_model
from quarc.secrets import public_options, public_url
from quarc.strict import Strict, did_you_mean, one_line
from quarc.tasks.variants import MAX_VARIANTS
from quarc.world.faults import FAULTS, check_world
from quarc.world.judge import EXTRA_STEPS
from quarc.world.perception import PERTURBATIONS
from quarc.world.worlds import WORLDS

RUN_FORMAT = "quarc-run/1"
#: The paper's camera image (width, height): the default observation of `eval`, `bench loop` and `play`.
PAPER_IMAGE_SIZE = (1920, 1080)
Positive = Annotated[int, Field(ge=1)]
NonNegative = Annotated[int, Field(ge=0)]
Side = Annotated[int, Field(ge=16, le=7680)]
Rate = Annotated[float, Field(ge=0.0, le=1.0)]
Variants = Annotated[int, Field(ge=0, le=MAX_VARIANTS)]


class _Identity:
    """The mark of a field that decides which episodes a run holds (``Annotated[T, IDENTITY]``):
    a resumed run must match the run it continues in each of them."""

    def __repr__(self) -> str:
        return "IDENTITY"


IDENTITY = _Identity()

#: Backend options that change how a request is made, not what it answers: not part of a run's identity.
_TRANSPORT_OPTIONS = ("timeout", "max_retries", "key_env", "base_url", "rpm", "tpm", "pause_file")


def _unique(name: str, values) -> None:
    seen = set()
    for v in values:
        if v in seen:
            raise ValueError(f"{name}: {v!r} is given twice")
        seen.add(v)


class EvalConfig(Strict):
    """A run: which episodes (the fields marked :data:`IDENTITY`), and how they are run."""

    tasks: Annotated[str, Field(min_length=1), IDENTITY] = "quarc"  # suite name, task file or folder
    planners: Annotated[list[str], Field(min_length=1), IDENTITY] = ["cot-sc-sa"]
    #: "local" (embedded Gemma), an OpenAI-compatible model name, "replay:FILE", ...
    model: Annotated[str, Field(min_length=1), IDENTITY] = "local"
    #: an OpenAI-compatible server (credentials in it are used, never recorded: public_record)
    base_url: Annotated[str | None, IDENTITY] = None
    #: backend options (timeout, max_retries, key_env, vision, ...); identity: those that change answers
    model_options: Annotated[dict[str, Any], IDENTITY] = {}
    categories: Annotated[list[str], IDENTITY] = []  # empty: all five
    task_ids: Annotated[list[str], IDENTITY] = []  # empty: all
    limit: Annotated[Positive | None, IDENTITY] = None  # at most this many tasks per category
    seeds: Annotated[list[NonNegative], Field(min_length=1), IDENTITY] = [0]
    workers: Positive = 1
    #: episodes in flight per worker (a model behind a server); None: :func:`concurrency` decides
    concurrency: Annotated[int, Field(ge=1, le=1024)] | None = None
    backend: Literal["local", "ray"] = "local"  # local processes or a Ray cluster
    ray_address: str | None = None  # an existing Ray cluster; None starts a local one
    out: Annotated[str, Field(min_length=1)] = "runs/eval"
    resume: bool = False
    retry_errors: bool = False  # with resume: run again the episodes that ended in an error
    sim: Annotated[str, IDENTITY] = "mujoco"  # a registered world (quarc.world.worlds.WORLDS: built-in or a plugin's)
    physics: Annotated[Literal["fast", "full"], IDENTITY] = "fast"
    #: observation images (the paper's 1920x1080); None: none
    image_size: Annotated[tuple[Side, Side] | None, IDENTITY] = PAPER_IMAGE_SIZE
    video: bool = False
    temperature: Annotated[float, Field(ge=0.0, le=2.0), IDENTITY] = TEMPERATURE
    max_tokens: Annotated[Positive | None, IDENTITY] = None
    constrain: Annotated[bool | None, IDENTITY] = None  # grammar-constrained answers; None: on for the embedded model
    knowledge: Annotated[bool | None, IDENTITY] = None  # tell the suite's scene facts; None: the planner's default
    cache: Literal["off", "read", "write", "readwrite"] = "readwrite"
    cache_path: str = str(DEFAULT_CACHE_PATH)
    max_replans: Annotated[NonNegative, IDENTITY] = MAX_REPLANS
    samples: Annotated[Positive, IDENTITY] = SAMPLES
    extra_steps: Annotated[NonNegative, IDENTITY] = EXTRA_STEPS
    progress: bool = True
    #: stop scheduling after this many episodes in a row cannot reach the model (0: never)
    stop_after_unreachable: NonNegative = 3
    #: execution faults, name -> P (quarc.world.faults); empty: none
    faults: Annotated[dict[str, Rate], IDENTITY] = {}
    perturb: Annotated[dict[str, Rate], IDENTITY] = {}  # perception perturbations, name -> P (quarc.world.perception)
    #: K phrasings per task (the task's own first; 0: only its own), quarc.suites.variants
    paraphrases: Annotated[Variants, IDENTITY] = 0
    jitter: Annotated[Variants, IDENTITY] = 0  # N layouts per task (the task's own first; 0: only its own)
    variant_seed: Annotated[NonNegative, IDENTITY] = 0  # draws other phrasings and layouts
    #: the named settings the run was made with (quarc.eval.paper.PRESETS: "paper")
    preset: Annotated[str | None, IDENTITY] = None

    def __init__(self, **data):
        try:
            super().__init__(**data)
        except ValidationError as e:
            raise QuarcError(one_line(e, "run configuration")) from None

    @field_validator("image_size", mode="before")
    @classmethod
    def _pair(cls, v):
        return tuple(v) if isinstance(v, list) else v  # JSON (config.json) has no tuples

    @model_validator(mode="after")
    def _sensible(self):
        known_worlds = WORLDS.names()
        if self.sim not in known_worlds:
            raise ValueError(f"sim: unknown world {self.sim!r}{did_you_mean(self.sim, known_worlds)} "
                             f"(known: {', '.join(known_worlds)})")
        for field_name, known in (("faults", FAULTS), ("perturb", PERTURBATIONS)):
            for k in getattr(self, field_name):
                if k not in known:
                    raise ValueError(f"{field_name}: unknown name {k!r}{did_you_mean(k, known)}")
        if self.preset is not None and self.preset not in PRESETS:
            raise ValueError(f"preset: unknown preset {self.preset!r}{did_you_mean(self.preset, PRESETS)} "
                             f"(known: {', '.join(PRESETS)})")
        _unique("planners", self.planners)
        _unique("seeds", self.seeds)
        _unique("task ids", self.task_ids)
        _unique("categories", self.categories)
        return self

    @classmethod
    def identity_fields(cls) -> list[str]:
        """The fields marked :data:`IDENTITY`, in their order."""
        return [k for k, f in cls.model_fields.items() if IDENTITY in f.metadata]

    @classmethod
    def default(cls, name: str):
        """The default of the field ``name`` (the one place it is written)."""
        return cls.model_fields[name].get_default(call_default_factory=True)

    def given(self, name: str) -> bool:
        """Whether ``name`` was set when the configuration was made (not left to its default; None
        is "not set" for the fields whose default is None)."""
        return name in self.model_fields_set and getattr(self, name) is not None

    def replace(self, **changes) -> EvalConfig:
        """This configuration with ``changes``, checked as a new one (what was given stays given)."""
        return EvalConfig(**{**{k: getattr(self, k) for k in self.model_fields_set}, **changes})

    def record(self) -> dict:
        """The configuration as ``config.json`` holds it (:func:`public_record`; without ``progress``)."""
        d = public_record(self.model_dump())
        d.pop("progress", None)
        return d

    def identity(self) -> dict:
        d = public_record(self.model_dump())  # as config.json holds it (a resume compares the two)
        d["model_options"] = {k: v for k, v in sorted((d.get("model_options") or {}).items())
                              if k not in _TRANSPORT_OPTIONS and v is not None}
        return {k: (list(d[k]) if isinstance(d[k], tuple) else d[k]) for k in self.identity_fields()}


def public_record(d: dict) -> dict:
    """A run's configuration (:meth:`EvalConfig.model_dump`) as it is recorded and shown: the base
    URL without user, password or credential-like query values, the model options without the
    values of credential-like names (:func:`quarc.secrets.public_options`). The one place a
    configuration is redacted; the writers guard the rest (:mod:`quarc.files`)."""
    d = dict(d)
    d["base_url"] = public_url(d.get("base_url"))
    d["model_options"] = public_options(d.get("model_options") or {})
    return d


def _model_planners(planners) -> list[str]:
    return [p for p in planners if needs_model(p)]


def _takers(planners, setting: str) -> list[str]:
    """The planners of ``planners`` whose class takes the run setting ``setting`` (``run_settings``)."""
    return [p for p in planners if setting in declared(p).run_settings]


_WAITING_BACKENDS = ("openai",)  # backends whose calls wait on a server (asynchronous client)


def waits_on_server(c) -> bool:
    """Whether the run has model planners whose model answers from behind a server."""
    if not _model_planners(c.planners):
        return False
    opts = {"base_url": c.base_url} if c.base_url else {}
    try:
        return backend_name(c.model, **opts) in _WAITING_BACKENDS
    except QuarcError:
        return False


#: Episodes in flight per worker for a model behind a server when ``--concurrency`` is not given:
#: enough to hide a 2 s answer behind the CPU work of the others on a laptop, far from an API's
#: rate limits (~130-280 MB per episode in MuJoCo, docs/PERFORMANCE.md).
DEFAULT_SERVER_CONCURRENCY = 8


def concurrency(c) -> int:
    """Episodes in flight per worker: ``c.concurrency`` if given; else
    :data:`DEFAULT_SERVER_CONCURRENCY` for model planners behind a server (per local worker
    process, or per Ray worker: :mod:`quarc.eval.ray_backend`), and 1 for everything that
    computes in the process (the embedded, replayed and scripted models, model-free planners:
    threads would only share its cores). With more than one in flight, a dead server still stops the run after
    ``stop_after_unreachable`` episodes, and the ones already in flight end as errors."""
    if c.concurrency is not None:
        return c.concurrency
    if waits_on_server(c):
        return DEFAULT_SERVER_CONCURRENCY
    return 1


def idle_options(c: EvalConfig) -> list[str]:
    """Options set to something that changes nothing in this combination (one line each). What a
    planner takes is what its class declares in ``run_settings``, what the world can do what its
    class declares (``records_video``, ``run_settings``); no planner or world is named here."""
    out = []
    if c.retry_errors and not c.resume:
        out.append("--retry-errors only acts with --resume (it reruns the errored episodes of a run)")
    world = WORLDS.load(c.sim)  # what the world can do is what its class declares (quarc.world.interface.World)
    if c.video and not world.records_video:
        out.append(f"--video records MuJoCo episodes; the {c.sim} world records no video (use --sim mujoco)")
    if c.physics != EvalConfig.default("physics") and "physics" not in world.run_settings:
        out.append(f"--physics {c.physics} is a MuJoCo setting; the {c.sim} world takes no physics setting")
    if c.ray_address and c.backend != "ray":
        out.append("--ray-address only acts with --backend ray")
    for k in ("rpm", "tpm"):
        if (c.model_options or {}).get(k) is not None and _model_planners(c.planners) and not waits_on_server(c):
            out.append(f"--{k} limits the requests to a model server; {c.model!r} computes in the process")
    if c.concurrency is not None and c.concurrency > 1:
        if not waits_on_server(c):
            out.append(f"--concurrency {c.concurrency} only acts on a model behind a server (an OpenAI-compatible "
                       f"--model or --base-url); {c.model!r} with {', '.join(c.planners)} computes in the process")
    for flag, k in (("--paraphrases", c.paraphrases), ("--jitter", c.jitter)):
        if k == 1:
            out.append(f"{flag} 1 runs only the task's own {'phrasing' if flag == '--paraphrases' else 'layout'}; "
                       "give 2 or more (the task's own is the first)")
    if c.variant_seed and not (c.paraphrases or c.jitter):
        out.append("--variant-seed only acts with --paraphrases or --jitter")
    planners = ", ".join(c.planners)
    if not _model_planners(c.planners):
        for name, value in (("--base-url", c.base_url),
                            ("--model-option/--timeout/--max-retries/--rpm/--tpm", c.model_options or None)):
            if value is not None:
                out.append(f"{name} only acts on model planners, and {planners} use no model")
    for setting in ("max_replans", "samples", "temperature", "max_tokens", "constrain", "knowledge"):
        if c.given(setting) and not _takers(c.planners, setting):
            out.append(f"--{setting.replace('_', '-')} acts on no planner of this run ({planners} do not take it)")
    return out


def check_config(cfg: EvalConfig) -> EvalConfig:
    """``cfg`` when it can run; :class:`QuarcError` with one line when not (its types and ranges
    were checked when it was made)."""
    c = cfg
    known = names()
    for p in c.planners:
        if p not in known:
            raise QuarcError(f"unknown planner {p!r}{did_you_mean(p, known)} (known: {', '.join(known)})")
    idle = idle_options(c)
    if idle:
        raise QuarcError("; ".join(idle))
    if c.faults:  # before any episode, not in each: a fault that could never strike is refused
        world = WORLDS.load(c.sim)
        settings = {k: getattr(c, k) for k in world.run_settings if hasattr(c, k)}
        check_world(c.sim, world, c.faults, settings)
    if _model_planners(c.planners):  # the model's options, before the first episode (not in each one)
        opts = {k: v for k, v in c.model_options.items() if v is not None}
        if c.base_url:
            opts["base_url"] = c.base_url
        check_options(c.model, **opts)
    return c


class RunRecord(Strict):
    """``config.json`` of a run folder."""

    format: Literal["quarc-run/1"] | None = None  # absent in runs made before the format was named
    config: dict[str, Any]
    episodes: NonNegative
    versions: dict[str, Any] = {}
    git_revision: str | None = None
    machine: dict[str, Any] = {}
    api_key_set: bool = False
    suite: dict[str, Any] | None = None


def read_run_record(folder: Path) -> tuple[RunRecord, EvalConfig]:
    """The record and the configuration of the run in ``folder``; :class:`QuarcError` when
    ``folder/config.json`` is not a quarc run's."""
    p = Path(folder) / "config.json"
    if Path(folder).exists() and not Path(folder).is_dir():
        raise QuarcError(f"{folder} is a file, not the folder of a quarc run")
    try:
        text = p.read_text("utf-8")
    except FileNotFoundError:
        raise QuarcError(f"{folder} holds no quarc run (no config.json)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise QuarcError(f"cannot read {p}: {e}") from None
    try:
        rec = RunRecord.model_validate_json(text)
        cfg = EvalConfig.model_validate(rec.config)
    except ValidationError as e:
        raise QuarcError(one_line(e, f"{p} is not the configuration of a quarc run")) from None
    return rec, cfg


def _own_scratch(name: str) -> bool:
    """A file of quarc's own that holds no run: the folder's lock, or a scratch file left when
    killed at the wrong moment (a write probe, a temporary file of an atomic write)."""
    return name == LOCK_NAME or name.startswith(".quarc-write-test-") or is_scratch(name) or (
        ".tmp" in name and name.split(".tmp")[0] in ("config.json", "results.jsonl", "summary.json",
                                                     "invalid_tasks.json"))


def prepare_folder(out: Path, resume: bool, log=print) -> bool:
    """Check that a run may write into ``out``; returns whether there is a run to resume."""
    if out.exists() and not out.is_dir():
        raise QuarcError(f"--out {out} is a file, not a folder")
    entries = sorted(x.name for x in out.iterdir() if not _own_scratch(x.name)) if out.is_dir() else []
    has_run = (out / "config.json").is_file()
    if not resume:
        if (out / "results.jsonl").exists() or has_run:
            raise QuarcError(f"{out} already holds a run: pass --resume to continue it, or choose another --out")
        if entries:
            shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
            raise QuarcError(f"{out} is not empty ({shown}) and holds no quarc run: choose a new or empty --out "
                             "(a run does not overwrite files it did not write)")
        return False
    if not entries:
        log(f"nothing to resume in {out}: starting a new run there")
        return False
    if not has_run:
        raise QuarcError(f"--resume: {out} holds no quarc run (no config.json); refusing to write into it")
    return True
