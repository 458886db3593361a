"""Every command's config as Hydra composes it (experiments/config.py schemas, configs/*.yaml), with and
without ``preset=debug``: job keys only where they belong, enum options, the reprojection parameters'
one definition, and what the debug preset shrinks."""
import dataclasses

import pytest
from omegaconf import OmegaConf

from experiments.common import CONFIG_DIR, check_overrides
from experiments.config import SCHEMAS

COMMANDS = ["train_rrf", "render_rrf", "reference", "interpolate", "animate", "bench_rrf", "bench_reproject",
            "bench_scaling"]
SHARED = {"camera", "backend", "data", "model", "partition", "train", "render", "reproject", "animate", "seed"}
JOB_KEYS = {
    "train_rrf": {"resume"},
    "render_rrf": {"run_dir", "light", "lights", "light_colors", "pose", "out", "next_camera", "next_light", "next_pose",
                   "prev_camera", "prev_light", "prev_pose"},
    "reference": {"light", "spp", "out"},
    "interpolate": {"prev", "next", "n", "out_dir"},
    "animate": {"run_dir", "resume"},
    "bench_rrf": {"spp", "resume", "bench"},
    "bench_reproject": {"resume", "bench"},
    "bench_scaling": {"scaling"},
}


def _compose(command, overrides=()):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
        return compose(config_name=command, overrides=list(overrides))


@pytest.fixture(scope="module")
def composed():
    return {(c, p): _compose(c, ["preset=debug"] if p else []) for c in COMMANDS for p in (False, True)}


def test_every_command_has_its_own_schema():
    assert sorted(SCHEMAS) == sorted(COMMANDS)
    for command in COMMANDS:
        assert f"- {command}_schema" in (CONFIG_DIR / f"{command}.yaml").read_text()


@pytest.mark.parametrize("command", COMMANDS)
def test_job_keys_only_where_they_belong(composed, command):
    for debug in (False, True):
        keys = set(composed[command, debug])
        scene = set() if command == "render_rrf" else {"scene"}  # render_rrf renders its run's scene
        assert keys == SHARED | scene | JOB_KEYS[command], (command, debug, keys)


@pytest.mark.parametrize("command, argv, words", [
    ("train_rrf", ["n=5", "prev=x"], "unknown config key 'n'"),
    ("train_rrf", ["out=a.exr"], "unknown config key 'out'"),
    ("reference", ["resume=false"], "unknown config key 'resume'"),
    ("interpolate", ["spp=4"], "unknown config key 'spp'"),
    ("render_rrf", ["scene=cornell_glossy"], "scene"),
    ("bench_scaling", ["bench.scenes=[cornell_box]"], "unknown config key 'bench'"),
    ("train_rrf", ["train.optimizer=sgd"], "bad value for train.optimizer: Invalid value 'sgd', expected one of [adam, lm]"),
    ("interpolate", ["reproject.fill=nearest"], "bad value for reproject.fill"),
    ("interpolate", ["reproject.fallback=rerender"], "bad value for reproject.fallback"),
    ("interpolate", ["reproject.color_filter=cubic"], "bad value for reproject.color_filter"),
    ("animate", ["backend.variant=cuda_ad_rgb"], "expected one of [auto, llvm_ad_rgb, scalar_rgb]"),
    ("bench_reproject", ["bench.methods=[bidirectional,warp]"], "bad value for bench.methods[1]"),
    ("bench_reproject", ["bench.timing_scenario=light"], "bad value for bench.timing_scenario"),
    ("bench_scaling", ["scaling.costs=[memory]"], "bad value for scaling.costs[0]"),
    ("bench_rrf", ["-m", "bench.rate_repeats=2,x"], "bad value for bench.rate_repeats"),  # every sweep job is composed
    ("reference", ["preset=tiny"], "unknown preset 'tiny'; choose one of debug, none"),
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
    for key in ("data", "model", "partition", "train", "render"):
        assert _numbers(debug[key]) < _numbers(full[key]), (command, key)
    assert debug.data.spp <= 32 and debug.train.iterations <= 20 and debug.render.repeats <= 2
    if command != "animate":  # animate.yaml sets its own frame size after the preset
        assert debug.camera.width * debug.camera.height < full.camera.width * full.camera.height
    assert debug.animate.frames < full.animate.frames
    for key in ("bench", "scaling", "spp"):
        if key in full:
            assert _numbers(debug[key]) < _numbers(full[key]), (command, key)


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
    cfg = _compose("bench_scaling", ["preset=debug", "scaling.size=48", "camera.width=40"])
    assert cfg.scaling.size == 48 and cfg.camera.width == 40 and max(cfg.scaling.resolutions) == 32
