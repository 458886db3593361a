"""Every command's config as Hydra composes it (experiments/config.py schemas, configs/*.yaml), with and
without ``preset=debug``: job keys only where they belong, enum options, the reprojection parameters'
one definition, and what the debug preset shrinks."""
import dataclasses

import pytest
from omegaconf import OmegaConf

from experiments.common import CONFIG_DIR, check_overrides
from experiments.config import SCHEMAS

COMMANDS = ["train_rrf", "render_rrf", "reference", "interpolate", "animate", "bench_rrf", "bench_reproject",
            "bench_scaling", "train_rrf_cluster", "bench_scene_load", "bench_stages"]
TRAINING = {"scene", "backend", "data", "model", "partition", "train", "seed"}
#: The sections (and seed) each command reads: its schema holds these and no others.
SECTIONS = {
    "train_rrf": TRAINING,
    "render_rrf": {"camera", "backend", "render", "seed"},  # the scene is its run's; seed: recorded
    "reference": {"scene", "camera", "backend", "seed"},
    "interpolate": {"reproject", "seed"},
    "animate": TRAINING | {"camera", "render", "reproject", "animate"},
    "bench_rrf": TRAINING | {"camera", "render"},
    "bench_reproject": TRAINING | {"camera", "reproject"},
    "bench_scaling": {"scene", "backend", "render", "reproject", "seed"},
    "train_rrf_cluster": TRAINING | {"cluster"},
    "bench_scene_load": {"backend"},  # its scenes are generated; generation is deterministic
    "bench_stages": TRAINING | {"camera", "render"},
}
JOB_KEYS = {
    "train_rrf": {"resume"},
    "render_rrf": {"run_dir", "light", "lights", "light_colors", "pose", "out", "png", "next_camera", "next_light",
                   "next_pose", "prev_camera", "prev_light", "prev_pose"},
    "reference": {"light", "spp", "out", "png"},
    "interpolate": {"prev", "next", "n", "out_dir", "png"},
    "animate": {"run_dir", "resume"},  # its frame PNGs make the video and contact sheet: not optional
    "bench_rrf": {"spp", "resume", "bench"},
    "bench_reproject": {"resume", "bench"},
    "bench_scaling": {"scaling"},
    "train_rrf_cluster": {"resume"},
    "bench_scene_load": {"scene_load"},
    "bench_stages": {"resume", "bench"},
}


def _compose(command, overrides=()):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
        return compose(config_name=command, overrides=list(overrides))


@pytest.fixture(scope="module")
def composed():
    return {(c, p): _compose(c, ["preset=debug"] if p else []) for c in COMMANDS for p in (False, True)}


def test_every_command_has_its_own_schema():
    assert sorted(SCHEMAS) == sorted(COMMANDS + ["compare"])  # compare: two frame files, no sections, no preset
    for command in SCHEMAS:
        assert f"- {command}_schema" in (CONFIG_DIR / f"{command}.yaml").read_text()


@pytest.mark.parametrize("command", COMMANDS)
def test_each_command_has_only_the_keys_it_reads(composed, command):
    for debug in (False, True):
        keys = set(composed[command, debug])
        assert keys == SECTIONS[command] | JOB_KEYS[command] | {"progress"}, (command, debug, keys)


# The model cache folders (rrf.realtime.runs.model_dir_for, scene fingerprint "fp") of the commands that
# train on demand. They change only when a training section's keys or defaults change on purpose (the last
# time: partition.time_budget_s and the nullable leaf caps); a change here retrains every cached model once.
CACHE_DIRS = {
    ("train_rrf", False): "cornell_box-8569cc4d07", ("train_rrf", True): "cornell_box-be2c6c34bf",
    ("animate", False): "cornell_box-1c34ecdf54", ("animate", True): "cornell_box-00e579dd65",
    ("bench_reproject", False): "cornell_box-8ecde3e82c", ("bench_reproject", True): "cornell_box-5d51de7d57",
    ("bench_rrf", False): "cornell_box-8569cc4d07", ("bench_rrf", True): "cornell_box-be2c6c34bf",
    ("bench_stages", False): "cornell_box-8569cc4d07", ("bench_stages", True): "cornell_box-be2c6c34bf",
}
#: preset=fixed's model folders: the fixed budget's models, which the figures marked "fixed" were made with
FIXED_CACHE_DIRS = {"train_rrf": "cornell_box-431c046a7c", "animate": "cornell_box-369fb5e056",
                    "bench_rrf": "cornell_box-431c046a7c", "bench_stages": "cornell_box-431c046a7c"}


@pytest.mark.parametrize("command", sorted(FIXED_CACHE_DIRS))
def test_the_fixed_budget_keeps_its_model_folders(command):
    from report.provenance import resolved_config
    from rrf.realtime.runs import model_dir_for

    cfg = resolved_config(_compose(command, ["preset=fixed"]))
    assert model_dir_for(cfg, "fp") == "runs/models/" + FIXED_CACHE_DIRS[command]


@pytest.mark.parametrize("command, debug", sorted(CACHE_DIRS))
def test_the_model_cache_key_is_unchanged(composed, command, debug):
    from report.provenance import resolved_config
    from rrf.realtime.runs import model_dir_for

    assert model_dir_for(resolved_config(composed[command, debug]), "fp") == "runs/models/" + CACHE_DIRS[command, debug]


@pytest.mark.parametrize("command, argv, words", [
    ("train_rrf", ["n=5", "prev=x"], "unknown config key 'n'"),
    ("train_rrf", ["out=a.exr"], "unknown config key 'out'"),
    ("reference", ["resume=false"], "unknown config key 'resume'"),
    ("interpolate", ["spp=4"], "unknown config key 'spp'"),
    ("render_rrf", ["scene=cornell_glossy"], "scene"),
    ("bench_scaling", ["bench.scenes=[cornell_box]"], "unknown config key 'bench.scenes'"),
    ("train_rrf", ["train.optimizer=sgd"], "bad value for train.optimizer: Invalid value 'sgd', expected one of [adam, lm]"),
    ("interpolate", ["reproject.fill=nearest"], "bad value for reproject.fill"),
    ("interpolate", ["reproject.fallback=rerender"], "bad value for reproject.fallback"),
    ("interpolate", ["reproject.color_filter=cubic"], "bad value for reproject.color_filter"),
    ("animate", ["backend.variant=cuda_ad_rgb"], "expected one of [auto, llvm_ad_rgb, scalar_rgb]"),
    ("bench_reproject", ["bench.methods=[bidirectional,warp]"], "bad value for bench.methods[1]"),
    ("bench_reproject", ["bench.timing_scenario=light"], "bad value for bench.timing_scenario"),
    ("bench_scaling", ["scaling.costs=[memory]"], "bad value for scaling.costs[0]"),
    ("bench_rrf", ["-m", "bench.rate_repeats=2,x"], "bad value for bench.rate_repeats"),  # every sweep job is composed
    ("reference", ["preset=tiny"], "unknown preset 'tiny'; choose one of adaptive, debug, fixed, none"),
    # a key of a section the command does not read, whatever the section, names the whole key
    ("train_rrf", ["animate.n=0"], "unknown config key 'animate.n'"),
    ("train_rrf", ["camera.width=0"], "unknown config key 'camera.width'"),
    ("train_rrf", ["render.repeats=1"], "unknown config key 'render.repeats'"),
    ("train_rrf", ["reproject.eps1=1"], "unknown config key 'reproject.eps1'"),
    ("interpolate", ["data.spp=3"], "unknown config key 'data.spp'"),
    ("interpolate", ["backend.variant=scalar_rgb"], "unknown config key 'backend.variant'"),
    ("render_rrf", ["train.iterations=3"], "unknown config key 'train.iterations'"),
    ("render_rrf", ["data.spp=3"], "unknown config key 'data.spp'"),
    ("reference", ["render.repeats=3"], "unknown config key 'render.repeats'"),
    ("bench_scaling", ["camera.width=40"], "unknown config key 'camera.width'"),
    ("bench_reproject", ["animate.frames=4"], "unknown config key 'animate.frames'"),
    ("train_rrf", ["png=false"], "unknown config key 'png'"),
])
def test_bad_overrides_give_one_line(capsys, command, argv, words):
    with pytest.raises(SystemExit) as e:
        check_overrides(command, argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and words in err, err


def test_enums_are_plain_strings_downstream(composed):
    from experiments.common import resolved_config

    cfg = composed["bench_reproject", False]
    assert cfg.train.optimizer == "adam" and f"{cfg.reproject.fill}" == "residual"
    plain = resolved_config(cfg)
    assert type(plain["train"]["optimizer"]) is str and type(plain["bench"]["methods"][0]) is str
    assert type(plain["backend"]["variant"]) is str


def test_reproject_section_is_search_fields():
    """One definition: the reproject section's keys and defaults are SearchFields' (plus fallback)."""
    from reproject.checks import SearchFields, config_key
    from reproject.run import params_from_config

    section = OmegaConf.to_container(_compose("interpolate").reproject)
    fields = dataclasses.fields(SearchFields)
    assert list(section) == [config_key(f) for f in fields] + ["fallback"]
    assert [section[config_key(f)] for f in fields] == [f.default for f in fields]
    assert {"eps1", "eps2", "iterations", "init_plain", "init_dual", "init_latest", "fill"} <= set(section)
    kwargs, fallback = params_from_config(OmegaConf.to_container(
        _compose("interpolate", ["reproject.init_dual=false", "reproject.eps1=0.25"]).reproject))
    assert SearchFields(**kwargs) == SearchFields(dual=False, eps1=0.25) and fallback == "residual"


def _numbers(node) -> float:
    """Sum of the numbers in a config section (lists included): a size measure."""
    c = OmegaConf.to_container(node) if OmegaConf.is_config(node) else node
    if isinstance(c, dict):
        return sum(_numbers(v) for v in c.values())
    if isinstance(c, list):
        return sum(_numbers(v) for v in c) + len(c)
    return float(c) if isinstance(c, (int, float)) and not isinstance(c, bool) else 0.0


@pytest.mark.parametrize("command", COMMANDS)
def test_debug_preset_shrinks_every_section_it_touches(composed, command):
    full, debug = composed[command, False], composed[command, True]
    for key in {"data", "model", "partition", "train", "render", "animate"} & SECTIONS[command]:
        assert _numbers(debug[key]) < _numbers(full[key]), (command, key)
    if "data" in full:
        assert debug.data.spp <= 32 and debug.train.iterations <= 20
    if "render" in full:
        assert debug.render.repeats <= 2
    if "camera" in full and command != "animate":  # animate.yaml sets its own frame size after the preset
        assert debug.camera.width * debug.camera.height < full.camera.width * full.camera.height
    for key in ("bench", "scaling", "spp", "scene_load"):
        if key in full:
            assert _numbers(debug[key]) < _numbers(full[key]), (command, key)


def test_the_debug_preset_has_one_file_per_section_and_each_command_composes_its_own():
    """Every section file of the debug preset is a section some command reads, and each command's YAML
    composes exactly the files of the sections it has."""
    files = {p.parent.name for p in (CONFIG_DIR / "preset_section").glob("*/debug.yaml")}
    assert files == {"camera", "data", "model", "partition", "train", "render", "animate"}
    for command in COMMANDS:
        text = (CONFIG_DIR / f"{command}.yaml").read_text()
        composed_files = {s for s in files if f"optional preset_section/{s}@{s}: ${{preset}}" in text}
        assert composed_files == files & SECTIONS[command], command


def test_debug_preset_shrinks_the_benchmarks(composed):
    b0, b1 = composed["bench_rrf", False].bench, composed["bench_rrf", True].bench
    assert len(b1.scenes) == 1 < len(b0.scenes) and len(b1.spp_ladder) < len(b0.spp_ladder)
    assert b1.optim.adam_steps < b0.optim.adam_steps and b1.matmul_size < b0.matmul_size
    assert composed["bench_rrf", True].spp < composed["bench_rrf", False].spp
    # the debug training budget as Hydra composes it, in both runs
    for debug in (False, True):
        budget = composed["bench_rrf", debug].bench.budget_sections.debug
        assert budget.data.spp == composed["bench_rrf", True].data.spp and list(budget.model.hidden) == [8, 4]
    r0, r1 = composed["bench_reproject", False].bench, composed["bench_reproject", True].bench
    assert len(r1.run_speeds) < len(r0.run_speeds) and len(r1.ns) < len(r0.ns) and r1.timing_size < r0.timing_size
    s0, s1 = composed["bench_scaling", False].scaling, composed["bench_scaling", True].scaling
    assert max(s1.resolutions) < max(s0.resolutions) and s1.leaves < s0.leaves and len(s1.partitions) < len(s0.partitions)


def test_a_user_override_beats_the_preset():
    cfg = _compose("bench_scaling", ["preset=debug", "scaling.size=48", "render.repeats=4"])
    assert cfg.scaling.size == 48 and cfg.render.repeats == 4 and max(cfg.scaling.resolutions) == 32
    cfg = _compose("bench_rrf", ["preset=debug", "camera.width=40"])
    assert cfg.camera.width == 40 and cfg.data.spp == 32


def test_every_key_of_every_schema_has_a_description():
    from experiments.command_help import is_section

    def walk(cls, prefix):
        import typing

        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            assert 8 <= len(f.metadata.get("help", "")) <= 130 and "\n" not in f.metadata["help"], prefix + f.name
            if is_section(hints[f.name]):
                walk(hints[f.name], prefix + f.name + ".")
            elif typing.get_origin(hints[f.name]) is list and is_section(typing.get_args(hints[f.name])[0]):
                walk(typing.get_args(hints[f.name])[0], prefix + f.name + "[].")

    for command, schema in SCHEMAS.items():
        walk(schema, command + ":")


def test_the_reprojection_keys_are_described_by_their_one_definition():
    """The reproject section's descriptions are the first clauses of SearchFields' docstring entries."""
    from experiments.schema_sections import ReprojectConfig

    helps = {f.name: f.metadata["help"] for f in dataclasses.fields(ReprojectConfig)}
    assert helps["eps1"] == "screen residual tolerance in pixels"
    assert helps["iterations"] == "fixed-point iterations m per seed"
    assert helps["init_dual"].startswith("which search initialisations run")
    assert all("(" not in h or ")" in h for h in helps.values())


def test_the_fixed_preset_and_the_fixed_budget_are_one_definition():
    """preset=fixed (any training command) and the benchmarks' ``fixed`` budget compose the same files:
    the box's middle, at most 64 leaves and depth 6, 256 samples to split and half the default views."""
    train = _compose("train_rrf", ["preset=fixed"])
    plain = _compose("train_rrf")
    assert train.partition.split_rule == "box" and train.partition.max_leaves == 64
    assert train.partition.max_depth == 6 and train.partition.min_samples == 256
    assert 2 * train.data.train_lights == plain.data.train_lights and train.model == plain.model
    assert plain.partition.max_leaves is None and plain.partition.max_depth is None
    for command in ("bench_rrf", "bench_stages"):
        budget = _compose(command).bench.budget_sections.fixed
        assert OmegaConf.to_container(budget.partition) == {k: train.partition[k] for k in budget.partition}
        assert OmegaConf.to_container(budget.data) == {"train_lights": train.data.train_lights}


