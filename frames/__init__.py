"""Renderer-neutral frame layer: the frame EXR contract and image metrics.

Nothing here imports Mitsuba, so `reproject/` and any external tool can use it.
"""
