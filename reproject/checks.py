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
        position is on the screen. Default 0.5 px.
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
        a background surface; "residual" often paints it with the occluder's colour, "farther" with the
        background's (bench_reproject compares the two).

    extra_seeds: "where_needed" (default): the first enabled seed (plain, else dual, else latest) runs at
        every pixel; the other enabled seeds run only at pixels where the first seed's two searches did not
        both converge on the same surface, on a compacted fixed-capacity set of pixels. "everywhere": every
        seed at every pixel (the dense rule; where_needed differs only where both first-seed searches
        converged and agree and yet another seed converged on a nearer surface or to a lower residual).
    nearest_iterations: the first this many fixed-point iterations use nearest flow lookups (one texel
        instead of four); the last iteration is always bilinear (the number is capped at iterations - 1).
    latest_first: B-frames after an interval's first: the latest seed (the previous B-frame's converged
        displacement, scaled) is the first seed, run at every pixel with ``latest_iterations`` iterations;
        plain and dual run (``iterations`` each) only where its two searches did not both converge on the
        same surface (needs ``latest`` and ``extra_seeds="where_needed"``). Off by default.
    latest_iterations: fixed-point iterations of that first latest-seeded search (default 1: it starts
        next to the fixed point, the previous frame's solution moved by the alpha ratio).
    coarse_levels: k > 0 starts the first seed from the fixed point solved at 1/2^k resolution, 0 (default)
        off (reproject.coarse). The plain-seeded fixed point (``iterations`` iterations) is solved on the
        flows downsampled by 2^k, and the first seed's full-resolution search starts at that solution,
        upsampled, with ``coarse_finish_iterations`` iterations; the other seeds run where needed as usual (on an interval's first frame the latest
        seed, there the pixel itself, stays in). Needs extra_seeds=where_needed and latest_first=false.
    coarse_finish_iterations: full-resolution iterations of the coarse-started first seed (default 1).
    coarse_only: with coarse_levels = k > 0, the whole search at 1/2^k instead (reproject.coarse_search):
        every enabled seed, every iteration and the residual tests on the downsampled flows, then one
        full-resolution lookup per direction at the upsampled solution (``coarse_finish_iterations``
        unused); pixels whose two lookups do not both converge on one surface run the full search
        (every seed, ``iterations`` each), except where one direction converged and the other failed at
        both levels (reproject.kernel.needs_full). Off by default.
    coarse_near_only: with coarse_only, one full-resolution lookup, in the I-frame nearer in time, where
        both directions agree at the coarse level. There (the block and its 8 neighbours converged on one
        surface both ways) frame t is read for alpha <= 1/2, frame t + 1 above, and its colour pair
        blended; every other pixel runs the full search. Off by default.
    coarse_all_seeds: with coarse_only, every enabled seed runs at the coarse level (default true);
        false: the plain seed alone there (the full search keeps every seed).
    color_tol: colour consistency of the blend (reproject.blend.color_disagree): a pixel whose two
        searches converged on the same surface but whose two colours disagree by more than this
        (relative, with the relMSE metric's + 0.01 regulariser) is marked failed, so a re-render
        callback shades it; without one it keeps the blend. 0 (default) switches the test off: with
        only the built-in fill there is nothing better to show. The main job sets it
        (configs/animate.yaml).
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
    latest_first: bool = False
    latest_iterations: int = 1
    coarse_levels: int = 0
    coarse_finish_iterations: int = 1
    coarse_only: bool = False
    coarse_all_seeds: bool = True
    coarse_near_only: bool = False
    color_tol: float = 0.0
    silhouettes: Silhouettes = Silhouettes.nearer

    def __post_init__(self):
        """ValueError (one line) for a value the search does not accept. Static fields are plain Python
        values; eps1, eps2 and color_tol may be tracers inside jit, and are then not checked."""
        it, near = self.iterations, self.nearest_iterations
        if not isinstance(it, int) or isinstance(it, bool) or it < 0:
            raise ValueError(f"iterations must be an integer >= 0, got {it!r}")
        for name in ("plain", "dual", "latest"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"init flag {name} must be true or false, got {getattr(self, name)!r}")
        if not (self.plain or self.dual or self.latest):
            raise ValueError("at least one search initialisation (plain, dual, latest) must be enabled")
        for name, choices in (("color_filter", COLOR_FILTERS), ("fill", FILLS), ("extra_seeds", EXTRA_SEEDS)):
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        if not isinstance(near, int) or isinstance(near, bool) or near < 0:
            raise ValueError(f"nearest_iterations must be an integer >= 0, got {near!r}")
        li = self.latest_iterations
        if not isinstance(li, int) or isinstance(li, bool) or li < 0:
            raise ValueError(f"latest_iterations must be an integer >= 0, got {li!r}")
        if not isinstance(self.latest_first, bool):
            raise ValueError(f"latest_first must be true or false, got {self.latest_first!r}")
        if self.latest_first and not (self.latest and self.extra_seeds == "where_needed"):
            raise ValueError("latest_first needs init_latest=true and extra_seeds=where_needed")
        for name in ("coarse_levels", "coarse_finish_iterations"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= 10:
                raise ValueError(f"{name} must be an integer in 0..10, got {v!r}")
        for name in ("coarse_only", "coarse_all_seeds", "coarse_near_only"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.coarse_only and not self.coarse_levels:
            raise ValueError("coarse_only needs coarse_levels >= 1")
        if self.coarse_near_only and not self.coarse_only:
            raise ValueError("coarse_near_only needs coarse_only=true")
        if self.coarse_levels and (self.latest_first or self.extra_seeds != "where_needed"):
            raise ValueError("coarse_levels > 0 needs latest_first=false and extra_seeds=where_needed")
        eps1, eps2, color_tol = self.eps1, self.eps2, self.color_tol
        if isinstance(eps1, (int, float)) and not (math.isfinite(eps1) and eps1 > 0):
            raise ValueError(f"eps1 must be a finite number > 0 (pixels), got {eps1!r}")
        if isinstance(eps2, (int, float)) and not (math.isfinite(eps2) and eps2 >= 0):
            raise ValueError(f"eps2 must be a finite number >= 0 (relative depth), got {eps2!r}")
        if self.silhouettes not in SILHOUETTES:
            raise ValueError(f"silhouettes must be one of {SILHOUETTES}, got {self.silhouettes!r}")
        if isinstance(color_tol, (int, float)) and (isinstance(color_tol, bool) or not (math.isfinite(color_tol) and color_tol >= 0)):
            raise ValueError(f"color_tol must be a finite number >= 0 (0: no colour test), got {color_tol!r}")
        for name in ("color_filter", "fill", "extra_seeds", "silhouettes"):  # plain strings in the pytree metadata and records
            object.__setattr__(self, name, str(getattr(self, name)))


def config_key(f: dataclasses.Field) -> str:
    """The ``reproject`` config key of a SearchFields field."""
    return f.metadata.get("config_key", f.name)
