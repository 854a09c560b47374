"""NPR abstraction of a face (paper section 4): flow, FDoG lines, set morphology, the 3-level mix."""

from .abstract import NPRResult, abstract_face, abstract_face_stages, clean_lines, match_midtone, three_tone
from .flow import edge_tangent_flow, edge_tangent_flow_planes
from .lines import dog_across_flow, fdog_line_pair, fdog_lines, fdog_response, smooth_along_flow, threshold_lines
from .setmorph import area_closing, area_opening, large_components

__all__ = [
    "NPRResult", "abstract_face", "abstract_face_stages", "clean_lines", "match_midtone", "three_tone",
    "edge_tangent_flow", "edge_tangent_flow_planes", "dog_across_flow", "fdog_line_pair", "fdog_lines",
    "fdog_response", "smooth_along_flow", "threshold_lines", "area_closing", "area_opening", "large_components",
]
