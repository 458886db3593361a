"""Figures, video and the Markdown report of an animated run (``experiments.animate``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from report.figures import pyplot, save_figure
from report.tables import markdown_table
from rrf.realtime.training import stop_summary


def frame_png(out_dir: Path, f: int) -> np.ndarray:
    """The shown image of frame ``f`` as the sequence wrote it (``frames/frame_NNNN.png``, uint8 sRGB)."""
    import imageio.v2 as iio2

    return np.asarray(iio2.imread(Path(out_dir) / "frames" / f"frame_{f:04d}.png"))[..., :3]


def write_video(out_dir: Path, num_frames: int, fps: int) -> str:
    """MP4 of the sequence's frame PNGs through imageio-ffmpeg when available, else an animated GIF
    (frames streamed: memory holds one); returns the file name."""
    import imageio.v2 as iio2

    from frames.atomic import write_atomic

    def frames():
        for f in range(int(num_frames)):
            im = frame_png(out_dir, f)
            h, w = im.shape[:2]  # H.264 wants even sizes: pad by edge replication
            yield np.pad(im, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")

    def write(tmp, **writer):
        with iio2.get_writer(tmp, mode="I", **writer) as wr:
            for im in frames():
                wr.append_data(im)

    try:
        import imageio_ffmpeg  # noqa: F401

        write_atomic(out_dir / "sequence.mp4", lambda tmp: write(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8,
                                                                 macro_block_size=1), suffix=".mp4")
        return "sequence.mp4"
    except Exception:
        write_atomic(out_dir / "sequence.gif", lambda tmp: write(tmp, format="GIF", duration=1.0 / fps), suffix=".gif")
        return "sequence.gif"


def contact_sheet(out_dir: Path, records: list, columns: int = 6) -> str:
    """Up to 12 of the sequence's frames (B-frames among them), from their PNGs."""
    plt = pyplot()

    fs = [r["frame"] for r in records]
    step = max(1, len(fs) // 12)
    n = next((r["frame"] for r in records[1:] if r["kind"] == "I"), 0)
    if n and step % n == 0:
        step += 1  # show B-frames too
    pick = fs[::step][:12]
    rows = int(np.ceil(len(pick) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 2.3 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, f in zip(axes.ravel(), pick):
        ax.imshow(frame_png(out_dir, f))
        ax.set_title(f"{f} ({records[f]['kind']})", fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir / "contact_sheet.png", dpi=110, tight=False)
    return "contact_sheet.png"


def metric_plots(out_dir: Path, records: list) -> str:
    plt = pyplot()

    rs = [r for r in records if "relmse" in r]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for ax, key, label in zip(axes, ("relmse", "psnr", "flip"), ("relMSE (linear)", "PSNR (dB, sRGB)", "FLIP")):
        for kind, marker in (("I", "o"), ("B", "s")):
            pts = [(r["frame"], r[key]) for r in rs if r["kind"] == kind]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, marker, label=f"{kind}-frames")
        if key in ("relmse", "psnr"):
            every = [(r["frame"], r[f"rrf_{key}"]) for r in rs]
            x, y = zip(*every)
            ax.plot(x, y, "k.", alpha=0.5, label="RRF every frame")
        ax.set_xlabel("frame")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir / "metrics_over_time.png", dpi=110, tight=False)
    return "metrics_over_time.png"


def error_maps(out_dir: Path, records: list) -> str:
    plt = pyplot()

    rs = [r for r in records if "relmse" in r]
    pick = [next((r for r in rs if r["kind"] == k), None) for k in ("I", "B")]
    pick = [r for r in pick if r is not None]
    fig, axes = plt.subplots(1, len(pick), figsize=(4.2 * len(pick), 3.6), squeeze=False)
    for ax, r in zip(axes.ravel(), pick):
        m = np.load(out_dir / "frames" / f"relmse_map_{r['frame']:04d}.npy")
        im = ax.imshow(m, cmap="magma", vmin=0, vmax=max(float(np.percentile(m, 99)), 1e-6))
        ax.set_title(f"relMSE map, frame {r['frame']} ({r['kind']})", fontsize=9)
        ax.axis("off")
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    save_figure(fig, out_dir / "error_maps.png", dpi=110, tight=False)
    return "error_maps.png"


def timing_table(scene_name: str, model_bytes: int, stats: dict, bframe_ms: dict, warmed: dict | None = None) -> str:
    """The paper's per-scene table, on this machine: medians (min-max) in ms of the sequence's RRF
    renders of frames in motion, and (a second row, if given) of re-rendering one warmed view."""
    fmt = lambda s: f"{s['median']:.2f} ({s['min']:.2f}-{s['max']:.2f})"  # noqa: E731
    head = ["Scene", "Frames timed", "RRF size", "FPS (RRF)", "G-buffer ms", "Dir. shading ms", "Tree trav. ms",
            "RRF eval. ms", "Total ms", "B-frame ms"]
    rows = []
    for label, st, b in (("in motion (sequence)", stats, fmt(bframe_ms)), ("one warmed view", warmed, "-")):
        if st is None:
            continue
        row = [scene_name, label, f"{model_bytes / 1e6:.3f} MB", f"{1000.0 / st['total']['median']:.1f}"]
        rows.append(row + [fmt(st[s]) for s in ("gbuffer", "direct", "traversal", "rrf", "total")] + [b])
    return markdown_table(head, rows)


def fast_mode_lines(s: dict) -> list[str]:
    """The report's two-mode table (``summary["fast_mode"]``, main_job.fast_mode_summary): the shown
    B-frames (rejection rules on) against the same intervals' B-frames with the rules off; none without it."""
    fm = s.get("fast_mode")
    if not fm:
        return []
    rrf_fps = fm["rrf_every_frame_fps"]

    def row(name, fps, bms, rel):
        err = ([f"{rel:.4f}", f"{rel / fm['b_rrf_relmse']:.2f}x"] if rel is not None and "b_rrf_relmse" in fm else ["-", "-"])
        return [name, f"{fps:.1f}", f"{fps / rrf_fps:.2f}x", f"{bms:.1f}", *err]

    head = ["B-frames", "effective fps", "/ RRF every frame", "B-frame ms (median)", "B relMSE", "/ RRF renders"]
    table = markdown_table(head, [
        row("shown: rejection rules on, their pixels re-rendered", fm["shown_effective_fps"], s["bframe_ms"]["median"],
            fm.get("shown_b_relmse")),
        row(f"fast: {fm['rules']}", fm["effective_fps"], fm["bframe_ms"]["median"], fm.get("b_relmse"))])
    return ["", "Both B-frame modes on the same I-frames (one run; B-frame relMSE on the checked B-frames, "
            f"against {fm.get('b_rrf_relmse', float('nan')):.4f} for RRF renders of the same frames):", "", table, ""]


def timing_lines(s: dict, table: str, files: dict) -> list[str]:
    """The report's title, video, contact sheet and timings (the table, the rates, the two B-frame modes)."""
    return [
        f"# Animated sequence: {s['scene']}",
        "",
        f"{s['num_frames']} frames at {s['width']}x{s['height']}, an RRF I-frame every {s['n']} frames, "
        f"{s['n'] - 1} reprojected B-frames between. Backend {s['backend']}; seed {s['seed']}.",
        "",
        f"Video: [{files['video']}]({files['video']})",
        "",
        f"![contact sheet]({files['contact']})",
        "",
        "## Timings (this machine; median (min-max) in ms)",
        "",
        f"How each figure was measured: {s['timing_note']}.",
        "",
        table,
        "",
        f"- Effective frame rate (frames shown per second of compute): **{s['effective_fps']:.1f} fps**",
        f"- Rendering every frame with the RRF: {s['rrf_every_frame_fps']:.1f} fps "
        f"(median of {s['rrf_renders_in_motion']} RRF renders in motion)",
        f"- I-frame ms {s['iframe_ms']['median']:.1f} ({s['iframe_ms']['min']:.1f}-{s['iframe_ms']['max']:.1f}); "
        f"B-frame ms {s['bframe_ms']['median']:.1f} ({s['bframe_ms']['min']:.1f}-{s['bframe_ms']['max']:.1f}), of which "
        f"its share of the interval's motion flows {s.get('bframe_flow_ms', {}).get('median', 0.0):.1f} and "
        f"re-rendering failed pixels {s['bframe_fallback_ms']['median']:.1f} "
        f"({s['bframe_fallback_ms']['min']:.1f}-{s['bframe_fallback_ms']['max']:.1f})",
        *fast_mode_lines(s),
        f"- Path tracing at equal error (relMSE {s['equal_error']['target_relmse']:.4f}): "
        f"{s['path_tracing_equal_error_fps']:.3f} fps ({s['equal_error']['seconds_at_target']:.2f} s per frame"
        f"{'' if s['equal_error']['reached'] else ', extrapolated'})",
        "",
    ]


def model_lines(s: dict) -> list[str]:
    """The report's model section: attributes, size, why the leaves stopped, training."""
    return [
        "## Model",
        "",
        f"- Attributes: {', '.join(s['attributes'])}",
        f"- Partitions: {s['num_partitions']}, parameters: {s['num_params']}, size {s['model_bytes'] / 1e6:.3f} MB",
        *([f"- {stop_summary(s)}"] if stop_summary(s) else []),
        f"- Training: data {s['datagen_s']:.1f} s, fit {s['train_s']:.1f} s; validation indirect relMSE {s['val_relmse_indirect']:.4f}",
        "",
    ]


def error_lines(s: dict, files: dict) -> list[str]:
    """The report's error section: the table by frame kind, the plots, the fallback's share of pixels
    and what the errors come from."""
    lines = [
        "## Error against path-traced references",
        "",
        f"References: {s['reference_spp']} spp at pixel centres; their own noise is relMSE "
        f"{s['reference_noise_relmse']:.4f} (half the relMSE between two independent references), which is "
        "included in every error below. Mean over the checked frames:",
        "",
    ]
    head = ["frames", "relMSE", "PSNR dB", "FLIP", "RRF render of the same frames: relMSE", "PSNR dB"]
    rows = []
    for kind in ("I", "B"):
        if kind in s["error_by_kind"]:
            e = s["error_by_kind"][kind]
            rrf = ([f"{e['rrf_relmse']:.4f}", f"{e['rrf_psnr']:.2f}"] if "rrf_relmse" in e else ["-", "-"])
            rows.append([kind, f"{e['relmse']:.4f}", f"{e['psnr']:.2f}", f"{e['flip']:.4f}", *rrf])
    return lines + [
        markdown_table(head, rows),
        "",
        f"![metrics]({files['plots']})",
        "",
        f"![error maps]({files['errors']})",
        "",
        f"Mean B-frame fraction of pixels the fallback shaded: {s.get('mean_rerendered_fraction', s['mean_fail_fraction']):.4%}: "
        f"{s['mean_fail_fraction']:.4%} where no search converged, "
        f"{s.get('mean_color_rejected_fraction', 0.0):.4%} converged but failed the colour-consistency test "
        f"(reproject.color_tol = {s.get('color_tol', 0.0):g}; 0 = off) and "
        f"{s.get('mean_silhouette_fraction', 0.0):.4%} lay on an edge that crossed the pixel between the I-frames "
        f"(reproject.silhouettes = {s.get('silhouettes', 'nearer')}; reject: re-rendered).",
        "",
        motion_sentence(s) + " " + bframe_error_sentence(s),
        "",
    ]


def _listed(names: list) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def pixel_sentence(s: dict) -> str:
    """How far the run's motion moved things on screen (metrics.json ``pixel_motion``, measured from
    the motion flows of its first and last frames: rrf.scene.motion.pixel_motion); empty without it."""
    pm, moving = s.get("pixel_motion"), s.get("moving") or {}
    if not pm:
        return ""
    parts = []
    if moving.get("camera"):
        parts.append(f"the camera moves the static surfaces by {pm['camera_px']:.1f} px on average")
    for oid, o in pm.get("objects", {}).items():
        parts.append(f"object {oid} moves by {o['px']:.1f} px with the camera held (over {o['pixels']} of its pixels)")
    if moving.get("light") and pm.get("lights"):
        parts += [f"point light {n} moves {d['world']:.4g} world units ({d['scene_units']:.3g} scene units) inside its box"
                  for n, d in pm["lights"].items() if n in moving.get("lights", [])]
    elif moving.get("light"):
        parts.append(f"the light moves {pm['light_world']:.4g} world units ({pm['light_scene_units']:.3g} scene units)")
    for oid in moving.get("spots", []):
        d = (pm.get("spots") or {}).get(oid)
        if d:
            parts.append(f"spot light {oid} moves {d['world']:.4g} world units ({d['scene_units']:.3g} scene units) "
                         f"and turns its aim {d['angle_deg']:.3g} degrees")
    if moving.get("fixed_lights"):
        parts.append(f"point light{'s' if len(moving['fixed_lights']) > 1 else ''} {', '.join(moving['fixed_lights'])} "
                     f"stay{'' if len(moving['fixed_lights']) > 1 else 's'} where the file places "
                     f"{'them' if len(moving['fixed_lights']) > 1 else 'it'}")
    return f" From its first frame to its last, {_listed(parts)}." if parts else ""


def motion_sentence(s: dict) -> str:
    """What the sequence moves, by how much on screen (:func:`pixel_sentence`) and whether the RRF
    takes each moving object's pose as an input, from the run itself: ``moving`` (what its motion
    changes, sequence.main_job.moving_parts) and ``attributes`` (the model's inputs, where a pose is
    ``pose_<id>``). It claims nothing the run did not measure."""
    moving = s.get("moving") or {}
    parts = [p for p in ("camera", "light") if moving.get(p) and not (p == "light" and "lights" in moving)]
    objs = moving.get("objects", [moving["object"]] if moving.get("object") else [])
    spots = moving.get("spots", [])
    poses = sorted(a[len("pose_"):] for a in s.get("attributes", []) if a.startswith("pose_") and a[len("pose_"):] not in spots)
    names = ([f"the {p}" for p in parts] + [f"point light {n}" for n in moving.get("lights", [])]
             + [f"spot light {n}" for n in spots] + [f"object {o}" for o in objs])
    if not names:
        return "Nothing moves in this sequence."
    head = f"In this sequence {_listed(names)} move{'s' if len(names) == 1 else ''}." + pixel_sentence(s)
    if spots:
        head += (f" The RRF takes {'the spot light' if len(spots) == 1 else 'the spot lights'}' pose"
                 f"{'' if len(spots) == 1 else 's'} as an input ({', '.join('pose_' + o for o in spots)}).")
    if not objs:
        still = f" ({', '.join(poses)}, whose pose the model takes as an input, stays at rest)" if poses else ""
        return f"{head} No object moves{still}: the geometry is static, as in the paper."
    posed, rest = [o for o in objs if o in poses], [o for o in objs if o not in poses]
    out = head
    if posed:
        which = "the moving object's pose" if len(posed) == 1 else "the moving objects' poses"
        out += f" The RRF takes {which} as an input ({', '.join('pose_' + o for o in posed)})."
    if rest:
        out += (f" The RRF was trained with {_listed(rest)} at rest, without {'its pose' if len(rest) == 1 else 'their poses'} "
                f"as an input (attributes: {', '.join(s.get('attributes', []))}), so the moving object's indirect light is "
                f"extrapolated from its rest pose.")
    return out


def bframe_error_sentence(s: dict) -> str:
    """Where the B-frames' own error comes from, naming the moving light's shadows only when the light
    moves and the rejection rules only when they are on."""
    light = " (the moving light's shadows)" if (s.get("moving") or {}).get("light") else ""
    rules = s.get("color_tol", 0.0) > 0 or s.get("silhouettes") == "reject"
    return ("B-frames add the reprojection error, which sits on geometric edges, where surfaces were hidden in "
            f"one I-frame, and where the shading changed between the I-frames{light}"
            + (", which the rejection rules hand to the renderer." if rules else "."))


def write_report(out_dir: Path, summary: dict, table: str, files: dict) -> Path:
    """``report.md`` of the main job's ``summary`` (metrics.json's body), its timing ``table`` and the
    names of its video and figures (``files``: video, contact, plots, errors); returns its path."""
    from frames.atomic import write_atomic

    from sequence.rerender_paths import report_lines

    lines = timing_lines(summary, table, files) + report_lines(summary) + model_lines(summary) + error_lines(summary, files)
    path = out_dir / "report.md"
    write_atomic(path, lambda tmp: Path(tmp).write_text("\n".join(lines)))
    return path
