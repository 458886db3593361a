"""Command-line glue shared by the entry points: ``--help`` (``experiments.command_help``), flags that
stand for overrides (``--no-png``), override checks before a job runs, one-line errors, the output-path
check and the process start (``entry``). Config sections become library objects in
``rrf.realtime.from_config``."""
from __future__ import annotations

import functools
import logging
import os
import sys
from pathlib import Path

from report.provenance import package_versions, resolved_config  # noqa: F401  (re-exported for the tests that import them from here)

logging.getLogger("jax._src.xla_bridge").setLevel(logging.ERROR)  # no "no TPU" warning on CPU machines

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def _hydra_record():
    """(run dir, record subdir name) when this Hydra job writes its record (``.hydra``) into its run
    directory, else None."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hc = HydraConfig.get()
        if not hc.output_subdir:
            return None
        return Path(hc.runtime.output_dir), str(hc.output_subdir)
    except Exception:
        return None


def _remove_bare_run_dir(record) -> None:
    """Remove a run directory that holds nothing but Hydra's record of this failed job.

    Anything else in it (results or resume state of an earlier run, files this run wrote) keeps the
    whole directory as it is."""
    if record is None:
        return
    run_dir, sub = record
    try:
        if not run_dir.is_dir() or set(os.listdir(run_dir)) - {sub}:
            return
        import shutil

        shutil.rmtree(run_dir / sub, ignore_errors=True)
        if run_dir.resolve() != Path.cwd().resolve():
            run_dir.rmdir()
    except OSError:
        pass


def one_line_errors(fn):
    """Turn expected failures (bad input) into ``error: ...`` on stderr and exit status 2.

    A run directory that Hydra created for the job and that holds nothing but its ``.hydra`` record
    is removed, so bad input leaves no output behind."""

    from omegaconf.errors import OmegaConfBaseException

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            if args and hasattr(args[0], "get"):  # the composed config: its progress key, for every bar
                from report.progress import set_enabled

                set_enabled(bool(args[0].get("progress", True)))
            return fn(*args, **kwargs)
        except (ValueError, FileNotFoundError, RuntimeError, KeyError, OmegaConfBaseException) as exc:
            msg = error_line(exc) if isinstance(exc, OmegaConfBaseException) else " ".join(str(exc).split())
            msg = msg or type(exc).__name__
            print(f"error: {msg}", file=sys.stderr)
            _remove_bare_run_dir(_hydra_record())
            sys.exit(2)

    return wrapper


def require_output_path(out, suffix: str = ".exr") -> Path:
    if not out:
        raise ValueError(f"out=FILE{suffix} is required")
    p = Path(out)
    if p.suffix.lower() != suffix:
        raise ValueError(f"out must end in {suffix}, got {out}")
    return p


def error_line(exc: BaseException) -> str:
    """One line saying what Hydra's or OmegaConf's error ``exc`` rejects (their messages span several
    lines: the key, then ``full_key:``/``object_type=`` details and hints)."""
    from hydra.errors import MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException, ValidationError

    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file:
        group, _, option = exc.missing_cfg_file.rpartition("/")
        options = f"; choose one of {', '.join(exc.options)}" if exc.options else ""
        return f"unknown {group or 'config'} {option!r}{options}"
    cause = exc
    while cause.__cause__ is not None and not isinstance(cause, OmegaConfBaseException):
        cause = cause.__cause__
    lines = [ln.strip() for ln in str(cause).splitlines() if ln.strip()]
    first = lines[0] if lines else type(cause).__name__
    key = getattr(cause, "full_key", None)
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and key:
        return f"unknown config key {key!r}"
    if isinstance(cause, ValidationError) and key:
        return f"bad value for {key}: {first}"
    if isinstance(exc, OverrideParseException):
        return f"bad override: {first}"
    # The first line says what is wrong; the rest are hints and details.
    return f"{first} (--multirun sweeps it)" if "--multirun" in str(cause) else first


def compose_jobs(command: str, argv: list[str]) -> list:
    """Compose ``configs/<command>.yaml`` with the command line's overrides as Hydra will, before any
    job runs: the run's config, and for a multirun (``-m``, or a ``+sweep=`` that sets it) every job's
    (the basic sweeper's product of the command line's and ``hydra.sweeper.params``' sweeps).

    Returns the composed configs; raises Hydra's or OmegaConf's own exception for an override they
    reject. Command lines with other Hydra flags (``--cfg``, ``-cn``...) are left to Hydra; ``--help`` is
    answered before (``entry``)."""
    from hydra import initialize_config_dir
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.types import RunMode

    import experiments.config  # noqa: F401  (registers the schemas)

    overrides = [a for a in argv if not a.startswith("-")]
    flags = set(argv) - set(overrides)
    if flags - {"-m", "--multirun"}:
        return []
    parser = OverridesParser.create()
    parsed = parser.parse_overrides(overrides)
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None, job_name=command):
        hydra = GlobalHydra.instance().hydra
        compose = lambda ovs, mode: hydra.compose_config(command, ovs, run_mode=mode,  # noqa: E731
                                                          with_log_configuration=False)
        cfg = compose(overrides, RunMode.MULTIRUN)  # as Hydra decides the mode (a sweep config may set it)
        if not flags and cfg.hydra.mode != RunMode.MULTIRUN:
            return [compose(overrides, RunMode.RUN)]
        params = cfg.hydra.sweeper.get("params") or {}
        sweep = parser.parse_overrides([f"{k}={v}" for k, v in params.items()]) + parsed
        return [compose(list(job), RunMode.RUN) for job in BasicSweeper.split_arguments(sweep, None)[0]]


def check_overrides(command: str, argv: list[str]) -> None:
    """``compose_jobs``; an override it rejects: ``error: <error_line>`` on stderr, exit status 2."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        compose_jobs(command, argv)
    except (HydraException, OmegaConfBaseException) as exc:
        print(f"error: {_name_the_override(error_line(exc), command, argv)}", file=sys.stderr)
        sys.exit(2)


def _name_the_override(msg: str, command: str, argv: list[str]) -> str:
    """An unknown key's line names the whole key of the override (``animate.n``, not the section
    ``animate`` the schema lacks) and where the command's keys are listed."""
    prefix = "unknown config key '"
    if not msg.startswith(prefix):
        return msg
    known = msg[len(prefix):].split("'", 1)[0]
    keys = [a.split("=", 1)[0].lstrip("+~") for a in argv if "=" in a and not a.startswith("-")]
    full = next((k for k in keys if k == known or k.startswith(known + ".")), known)
    return f"{prefix}{full}' ({command} does not read it; python -m experiments.{command} --help lists its keys)"


#: Flags that stand for an override (``--no-png``: ``png=false``).
FLAG_OVERRIDES = {"--no-png": "png=false"}


def flags_as_overrides(argv: list[str]) -> list[str]:
    """``argv`` with every flag of FLAG_OVERRIDES replaced by its override."""
    return [FLAG_OVERRIDES.get(a, a) for a in argv]


def help_page(command: str, topic: str | None = None, overrides=()) -> str:
    """The command's ``--help`` page, or its section ``topic``'s, with the defaults it composes with
    ``overrides`` (experiments.command_help). Raises KeyError for a topic the command lacks."""
    from experiments.command_help import command_help, section_help

    cfg = compose_jobs(command, list(overrides))[0]
    return section_help(command, topic, cfg) if topic else command_help(command, cfg, CONFIG_DIR)


def print_help(command: str, topic: str | None, overrides: list[str]) -> int:
    """Print ``help_page``; the exit status: 0, or 2 after one ``error:`` line."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        text = help_page(command, topic, overrides)
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2
    except (HydraException, OmegaConfBaseException) as exc:
        print(f"error: {error_line(exc)}", file=sys.stderr)
        return 2
    try:
        print(text, flush=True)
    except BrokenPipeError:  # ``--help | head``: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def entry(main_fn, command: str) -> None:
    """Run a Hydra main after checking its command line (``if __name__ == '__main__': entry(main, "NAME")``).

    ``--help``/``-h`` [SECTION] prints the command's help (experiments.command_help) and exits, before
    Hydra. Otherwise the process starts itself again with glibc's malloc tunables for XLA
    (frames.allocator), once; flags that stand for overrides become them; the overrides are checked."""
    from experiments.command_help import help_request

    request = help_request(sys.argv[1:])
    if request is not None:
        sys.exit(print_help(command, *request))
    from frames.allocator import restart_with_tunables

    restart_with_tunables()
    sys.argv[1:] = flags_as_overrides(sys.argv[1:])
    check_overrides(command, sys.argv[1:])
    main_fn()
