"""The search parameters' one definition and their validation, without importing JAX (the command line
checks them before JAX loads; ``experiments.config`` builds the ``reproject`` config section from them).
"""
from __future__ import annotations

import dataclasses
import enum
import math


class ColorFilter(enum.StrEnum):
    """Colour lookups at the found source positions."""

    bilinear = "bilinear"
    nearest = "nearest"


class Fill(enum.StrEnum):
    """Colour of a failed pixel (blend.shade)."""

    residual = "residual"
    farther = "farther"


class ExtraSeeds(enum.StrEnum):
    """Where the search's second and third seeds run (reproject.kernel)."""

    where_needed = "where_needed"
    everywhere = "everywhere"


class Silhouettes(enum.StrEnum):
    """What a B-frame shows at a pixel an edge crossed between the I-frames (reproject.blend)."""

    nearer = "nearer"
    reject = "reject"
    mix = "mix"


class Fallback(enum.StrEnum):
    """What a failed pixel shows when no re-render callback is passed (library callers may pass one)."""

    residual = "residual"


COLOR_FILTERS = tuple(c.value for c in ColorFilter)
FILLS = tuple(f.value for f in Fill)
EXTRA_SEEDS = tuple(e.value for e in ExtraSeeds)
SILHOUETTES = tuple(e.value for e in Silhouettes)


def _init_flag(config_key: str):
    return dataclasses.field(default=True, metadata={"config_key": config_key})


@dataclasses.dataclass(frozen=True)
class SearchFields:
    """Search and visibility settings (reproject.params.SearchParams adds the JAX pytree registration).

    eps1: screen residual tolerance in pixels; a search converged where e < eps1 and its final
        position is on the screen. Default 0.5 px (measurements: reproject/README.md).
    eps2: relative depth tolerance; two converged searches see the same surface where
        |z^f - z^b| < eps2 * max(|z^f|, |z^b|) (or z^f == z^b, which covers both at +inf).
    iterations: fixed-point iterations m per seed (default 3).
    plain / dual / latest: which search initialisations run (config keys ``init_plain``, ``init_dual``,
        ``init_latest``): the pixel itself, the other direction's flow, the previous B-frame's
        displacement scaled; per pixel the nearest converged seed wins, else the lowest residual
        (search.best_of_seeds).
    color_filter: "bilinear" (default) or "nearest" colour lookups.
    fill: colour of a failed pixel (no search converged) in the compiled frame: "residual" (default)
        the lower-residual direction's own lookup; "farther" the direction whose search ended on the
        farther surface (larger extrapolated depth; ties by residual). A failed pixel is mostly a
        disocclusion whose surface is hidden in one I-frame and hidden or off screen in the other, i.e.
        a background surface; "residual" often paints it with the occluder's colour (+1.1-2.4 dB for
        "farther" on moderate/fast camera motion in bench_reproject).

    extra_seeds: "where_needed" (default): the first enabled seed (plain, else dual, else latest) runs at
        every pixel; the other enabled seeds run only at pixels where the first seed's two searches did not
        both converge on the same surface, on a compacted fixed-capacity set of pixels. "everywhere": every
        seed at every pixel (the dense rule; where_needed differs only where both first-seed searches
        converged and agree and yet another seed converged on a nearer surface or to a lower residual).
    nearest_iterations: the first this many fixed-point iterations use nearest flow lookups (one texel
        instead of four); the last iteration is always bilinear (the number is capped at iterations - 1).
    color_tol: colour consistency of the blend (reproject.blend.color_disagree): a pixel whose two
        searches converged on the same surface but whose two colours disagree by more than this
        (relative, with the relMSE metric's + 0.01 regulariser) is marked failed, so a re-render
        callback shades it; without one it keeps the blend. 0 (default) switches the test off: with
        only the built-in fill there is nothing better to show. The main job sets it
        (configs/animate.yaml; its trade curve: README, "The main job on this machine").
    silhouettes: pixels shown from one direction alone whose surface the other I-frame lacks where its
        motion puts it (an edge crossed the pixel centre between the I-frames; reproject.blend; one
        nearest depth lookup per pixel when not "nearer"). "nearer" (default): the nearer surface, the
        plain rule; "reject": marked failed, so a re-render callback shades them (without one they keep
        the nearer surface); "mix": no renderer, the expected colour over the unknown crossing time,
        (1 - alpha) I_t + alpha I_{t+1} of the shown surface's pair (half the squared error of either
        guess at alpha = 1/2). The main job uses "reject" (configs/animate.yaml).

    A field's config key (``reproject.KEY``) is its name unless its metadata names another.
    """

    eps1: float = 0.5
    eps2: float = 0.05
    iterations: int = 3
    plain: bool = _init_flag("init_plain")
    dual: bool = _init_flag("init_dual")
    latest: bool = _init_flag("init_latest")
    color_filter: ColorFilter = ColorFilter.bilinear
    fill: Fill = Fill.residual
    extra_seeds: ExtraSeeds = ExtraSeeds.where_needed
    nearest_iterations: int = 0
    color_tol: float = 0.0
    silhouettes: Silhouettes = Silhouettes.nearer

    def __post_init__(self):
        # Static fields are always plain Python values; eps may be tracers inside jit (then unchecked).
        check_search_params(self.eps1, self.eps2, self.iterations, self.plain, self.dual, self.latest, self.color_filter,
                            self.fill, self.extra_seeds, self.nearest_iterations, self.color_tol,
                            self.silhouettes)
        for name in ("color_filter", "fill", "extra_seeds", "silhouettes"):  # plain strings in the pytree metadata and records
            object.__setattr__(self, name, str(getattr(self, name)))


def config_key(f: dataclasses.Field) -> str:
    """The ``reproject`` config key of a SearchFields field."""
    return f.metadata.get("config_key", f.name)


def check_search_params(eps1=0.5, eps2=0.05, iterations=3, plain=True, dual=True, latest=True, color_filter="bilinear",
                        fill="residual", extra_seeds="where_needed", nearest_iterations=0, color_tol=0.0,
                        silhouettes="nearer") -> None:
    """ValueError (one line) for values SearchParams does not accept; traced eps values are not checked."""
    if not isinstance(iterations, int) or isinstance(iterations, bool) or iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    for name, v in (("plain", plain), ("dual", dual), ("latest", latest)):
        if not isinstance(v, bool):
            raise ValueError(f"init flag {name} must be true or false, got {v!r}")
    if not (plain or dual or latest):
        raise ValueError("at least one search initialisation (plain, dual, latest) must be enabled")
    if color_filter not in COLOR_FILTERS:
        raise ValueError(f"color_filter must be one of {COLOR_FILTERS}, got {color_filter!r}")
    if fill not in FILLS:
        raise ValueError(f"fill must be one of {FILLS}, got {fill!r}")
    if extra_seeds not in EXTRA_SEEDS:
        raise ValueError(f"extra_seeds must be one of {EXTRA_SEEDS}, got {extra_seeds!r}")
    if not isinstance(nearest_iterations, int) or isinstance(nearest_iterations, bool) or nearest_iterations < 0:
        raise ValueError(f"nearest_iterations must be an integer >= 0, got {nearest_iterations!r}")
    if isinstance(eps1, (int, float)) and not (math.isfinite(eps1) and eps1 > 0):
        raise ValueError(f"eps1 must be a finite number > 0 (pixels), got {eps1!r}")
    if isinstance(eps2, (int, float)) and not (math.isfinite(eps2) and eps2 >= 0):
        raise ValueError(f"eps2 must be a finite number >= 0 (relative depth), got {eps2!r}")
    if silhouettes not in SILHOUETTES:
        raise ValueError(f"silhouettes must be one of {SILHOUETTES}, got {silhouettes!r}")
    if isinstance(color_tol, (int, float)) and (isinstance(color_tol, bool) or not (math.isfinite(color_tol) and color_tol >= 0)):
        raise ValueError(f"color_tol must be a finite number >= 0 (0: no colour test), got {color_tol!r}")
