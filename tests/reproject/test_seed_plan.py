"""The B-frames' seed plan (reproject.kernel.seed_plan): an interval's first frame leaves out the latest seed
(there it is the plain seed's duplicate), and ``latest_first`` runs the previous B-frame's displacement first
with fewer iterations; both against the path that runs every seed (independent of the plan)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from frames.metrics import psnr
from reproject import kernel
from reproject.interpolate import check_pair, interpolate
from reproject.params import SearchParams
from reproject.synthetic import LayeredScene, demo_scene


def test_plan_of_the_first_frame_and_the_others():
    p = SearchParams()
    assert kernel.seed_plan(p, chained=False) == kernel.SeedPlan(("plain",), ("dual",), 3)
    assert kernel.seed_plan(p, chained=True) == kernel.SeedPlan(("plain",), ("dual", "latest"), 3)
    lf = SearchParams(latest_first=True, latest_iterations=2)
    assert kernel.seed_plan(lf, chained=False) == kernel.SeedPlan(("plain",), ("dual",), 3)
    assert kernel.seed_plan(lf, chained=True) == kernel.SeedPlan(("latest",), ("plain", "dual"), 2)
    # without plain the latest seed (p itself on a first frame) is no duplicate: it stays
    assert kernel.seed_plan(SearchParams(plain=False), chained=False).rest == ("latest",)
    assert kernel.seed_plan(SearchParams(extra_seeds="everywhere"), chained=False) == kernel.SeedPlan(("plain", "dual"), (), 3)


@pytest.mark.parametrize("scene", ["demo", "layered"])
def test_first_frame_without_the_latest_seed_is_bit_identical(scene):
    # The first frame computed by the plan that still runs the latest seed (chained=True with zero
    # displacement and scale: q0 = p) against the interval kernel's first frame, which leaves it out.
    prev, nxt = (demo_scene(24, 32) if scene == "demo" else
                 LayeredScene(height=24, width=32, fg_box=(8.0, 6.0, 18.0, 18.0), fg_velocity=(9.0, 2.0))).frames()
    arrs = [jnp.asarray(x) for x in check_pair(prev, nxt)]
    h, w = arrs[1].shape
    buf = kernel.pack_fn(*arrs)
    zero = jnp.zeros((h * w, 2), jnp.float32)
    lat = kernel.Latest(zero, zero, jnp.float32(0), jnp.float32(0))
    params = SearchParams()
    for a in (0.25, 0.5):
        full = jax.device_get(kernel.frame(buf, h, w, jnp.float32(a), lat, params, chained=True))
        skip = jax.device_get(kernel.frame(buf, h, w, jnp.float32(a), lat, params, chained=False))
        for x, y in zip(full[:4], skip[:4]):
            np.testing.assert_array_equal(x, y)
        assert int(skip.extra_count) == int(full.extra_count) > 0  # the same pixels ran their extra seeds


@pytest.mark.parametrize("iterations", [1, 2])
def test_latest_first_against_every_seed_on_the_demo_ground_truth(iterations):
    # The latest seed first (frames 2 and 3 of n = 4) with 1 or 2 iterations, plain and dual only where its
    # searches do not converge on one surface, against every seed everywhere (the dense rule): frame 1 is
    # bit-identical to the default; frames 2, 3 within 0.5 dB of the dense rule's PSNR against the exact
    # ground truth (48x64, frames 2, 3: -0.15 and +0.71 dB with 1 iteration, -0.002 and +0.72 dB with 2),
    # the fail fraction no higher.
    scene = demo_scene(48, 64)
    prev, nxt = scene.frames()
    gts = scene.ground_truth(4)
    every = interpolate(prev, nxt, 4, SearchParams(extra_seeds="everywhere"))
    default = interpolate(prev, nxt, 4, SearchParams())
    lf = interpolate(prev, nxt, 4, SearchParams(latest_first=True, latest_iterations=iterations))
    np.testing.assert_array_equal(lf[0].rgb, default[0].rgb)
    for e, f, gt in zip(every[1:], lf[1:], gts[1:]):
        assert psnr(f.rgb, gt) > psnr(e.rgb, gt) - 0.5
        assert f.fail_fraction <= e.fail_fraction + 0.002


def test_latest_first_needs_the_latest_seed_where_needed():
    with pytest.raises(ValueError, match="latest_first needs"):
        SearchParams(latest_first=True, latest=False)
    with pytest.raises(ValueError, match="latest_first needs"):
        SearchParams(latest_first=True, extra_seeds="everywhere")
    with pytest.raises(ValueError, match="latest_iterations"):
        SearchParams(latest_iterations=-1)
