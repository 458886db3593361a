"""What a results file records about its run: the config as plain values, package versions, the machine."""
from __future__ import annotations

import os
import platform
from importlib import metadata

PACKAGES = ("jax", "jaxlib", "optax", "flax", "mitsuba", "drjit", "numpy", "hydra-core", "OpenEXR", "flip-evaluator")


def package_versions() -> dict:
    """{package: installed version or None} for the packages whose versions change results, and Python's."""
    out = {"python": platform.python_version()}
    for p in PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = None
    return out


def resolved_config(cfg) -> dict:
    """The config as plain values (enum options as their strings), for records and cache keys."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False, enum_to_str=True)


def plain(cfg) -> dict:
    """A config node as plain Python containers, interpolations resolved (enum options kept as enums)."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)


def machine() -> dict:
    """The machine a benchmark ran on: CPU count, platform, JAX backend and devices, load average."""
    import jax

    return {"cpu_count": os.cpu_count(), "platform": platform.platform(), "processor": platform.processor(),
            "jax_backend": jax.default_backend(), "jax_devices": [str(d) for d in jax.devices()],
            "loadavg_start": list(os.getloadavg())}
