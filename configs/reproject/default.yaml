# Bidirectional scene reprojection (reproject.params.SearchParams; keys as experiments/config.py ReprojectConfig).
iterations: 3     # fixed-point iterations per seed
eps1: 0.5         # screen residual tolerance, pixels (sweep: python -m reproject.evaluate)
eps2: 0.05        # relative depth tolerance: same surface if |zf - zb| < eps2 * max(zf, zb)
init_plain: true  # seed at the pixel itself
init_dual: true   # seed from the other direction's flow
init_latest: true # seed from the previous B-frame's displacement, scaled
fallback: residual  # failed pixels: colour of the lower-residual direction
fill: residual    # failed pixels' colour source: residual | farther
