"""The known limitation: glossy highlights under a moving light (camera fixed).

The glossy scene (``bench.glossy_scene``) and a diffuse one of the same geometry
(``bench.glossy_compare_scene``) under the same light motion; PSNR over the frame and over the
pixels of the objects that are glossy in the glossy scene, and a ground truth / ours / error triplet.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.reproject.evaluation import bench_methods, evaluate_case, search_params
from bench.reproject.ground_truth import case_frames
from bench.reproject.metrics import masked_psnr
from bench.reproject.motions import scenario_motion


def _scene_cfg(cfg, name: str, run_dir=None):
    """A copy of ``cfg`` for built-in scene ``name`` (boxes unset), its model from ``run_dir`` or the cache."""
    from omegaconf import OmegaConf, open_dict

    c = OmegaConf.merge(cfg, {"scene": {"name": name, "path": None, "light_box": None, "camera_box": None,
                                        "target_box": None}})
    with open_dict(c):
        c.run_dir = run_dir
    return c


def _scenes_and_models(cfg, main_scene, main_model) -> dict:
    """{scene name: (scene, model)} of the compared and the glossy scene; the run's own is reused."""
    from rrf.realtime.from_config import load_scene_from_config, obtain_model

    b = cfg.bench
    loaded = {}
    for name in (b.glossy_compare_scene, b.glossy_scene):
        if name == main_scene.name:
            loaded[name] = (main_scene, main_model)
        else:
            gcfg = _scene_cfg(cfg, name, b.glossy_run_dir if name == b.glossy_scene else None)
            scene = load_scene_from_config(gcfg.scene)
            loaded[name] = (scene, obtain_model(gcfg, scene)[0])
    return loaded


def _glossy_case(cfg, scene, model, name: str, glossy_names: list, params, methods, log) -> tuple[list[dict], dict]:
    """Rows of one scene under the light motion, and its ground truth / ours images at alpha = k / n, k = n // 2."""
    b = cfg.bench
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    n = int(b.glossy_n)
    motion = scenario_motion(scene, "light", 0.0, W, H, light_path=(list(b.glossy_light_start), list(b.glossy_light_end)),
                             camera_offset=list(b.camera_offset))
    fr = case_frames(scene, model, motion, [n], None)
    sweep = float(np.linalg.norm(np.subtract(list(b.glossy_light_end), list(b.glossy_light_start))))
    meta = {"scenario": "light", "speed": f"light {sweep:.2g} units", "scene": name,
            "glossy": bool(scene.glossy.any()), "target_px": 0.0, "amplitude": sweep,
            "width": W, "height": H, "supersample": 1, "max_px": fr.flow["max_px"]}
    rs, outs = evaluate_case(fr, n, params, methods, int(b.repeats), bool(b.flip), meta, keep_images=True)
    # PSNR on the pixels of the objects that are glossy in the glossy scene (the same geometry in both).
    idx = [scene.object_ids.index(o) for o in glossy_names if o in scene.object_ids]
    for r in rs:
        mask = np.isin(fr.object_ids[n][r["k"] - 1], idx)
        r["psnr_glossy_objects"] = masked_psnr(outs[r["method"]][r["k"] - 1]["rgb"], fr.gts[n][r["k"] - 1], mask)
        r["glossy_objects"] = ",".join(glossy_names)
    k = n // 2
    ours = [r for r in rs if r["method"] == "bidirectional"]
    log(f"[light/{name}] bidirectional: PSNR {np.mean([r['psnr'] for r in ours]):.2f} dB, on "
        f"{'/'.join(glossy_names)} {np.mean([r['psnr_glossy_objects'] for r in ours]):.2f} dB")
    return rs, {"gt": fr.gts[n][k - 1], "ours": outs["bidirectional"][k - 1]["rgb"], "alpha": k / n}


def run_glossy(cfg, out_dir, main_scene, main_model, log=print) -> tuple[list[dict], dict]:
    """(rows of both scenes, triplet files): the glossy scene vs the diffuse one under the same light motion."""
    b = cfg.bench
    params = search_params(cfg.reproject)[0]
    methods = [m for m in bench_methods(b)]
    loaded = _scenes_and_models(cfg, main_scene, main_model)
    gscene = loaded[b.glossy_scene][0]
    glossy_names = [o for o, g in zip(gscene.object_ids, gscene.glossy) if g]
    rows, images = [], {}
    for name in (b.glossy_compare_scene, b.glossy_scene):
        rs, images[name] = _glossy_case(cfg, *loaded[name], name, glossy_names, params, methods, log)
        rows += rs
    files = {}
    if b.plots:
        from bench.reproject.plots import glossy_triplet

        files = glossy_triplet(Path(out_dir) / "glossy", images[b.glossy_scene], f"{b.glossy_scene}, light moving "
                               f"{list(b.glossy_light_start)} -> {list(b.glossy_light_end)}, camera fixed, "
                               f"alpha = {images[b.glossy_scene]['alpha']:g}")
        files.update(glossy_triplet(Path(out_dir) / "glossy", images[b.glossy_compare_scene],
                                    f"{b.glossy_compare_scene}, same light motion", prefix=f"{b.glossy_compare_scene}_"))
    return rows, files

