"""Renderer-neutral frame layer: the frame EXR contract, image metrics, PNG previews (the one tone map and
PNG writer), and the one timer and timing summary.

Nothing here imports Mitsuba, so `reproject/` and any external tool can use it.
"""
