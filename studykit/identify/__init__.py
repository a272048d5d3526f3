"""Target identification (paper §5, Fig. 5, Appendix F): from keyframes and coarse 2D boxes
to the 3D bounding cylinder of the target each keyframe frames.

1. :func:`saliency_map` / :func:`salient_box` / :func:`propose_box` — the most salient area
   of a keyframe image (OpenCV spectral-residual or fine-grained saliency with a centre
   prior; DeepGaze II/IIE in :mod:`studykit.identify.deepgaze` with user-supplied weights);
2. :func:`refine` (batch) or :func:`refine_widget` (Jupyter) — the user adjusts the box;
3. :func:`cast_boxes` — rays through each box into the scene → one point cloud;
4. :func:`cluster_hits` — ground removed, DBSCAN;
5. :func:`fit_cylinder` — vertical cylinder per cluster (radius = half the spread);
6. :func:`identify` / :func:`identify_targets` — each keyframe gets the cluster its box
   shows (or the one nearest its centre ray, the paper's rule), with the cylinder of the
   whole object (:func:`object_cylinder`, object ids) or completed from more views
   (:func:`complete_cylinder`, no ids); :meth:`Identification.report` tabulates what happened.

Heavy libraries (open3d, cv2, torch) are imported on first use.
"""

from __future__ import annotations

from .boxes import (
    FULL_SCREEN,
    JITTER_DISTRIBUTIONS,
    box_area,
    center_box,
    check_box,
    jitter_box,
    pixel_box_to_screen,
    projected_box,
    refine,
    screen_box_to_pixel,
)
from .cluster import GROUND_KINDS, cluster_hits, dbscan_parameters, ground_mask, group_by_object, object_kinds
from .cylinder import FIT_METHODS, cylinder_iou, cylinder_volume, farthest_pair_xz, fit_cylinder
from .extent import EXTENTS, complete_cylinder, object_cylinder
from .pipeline import ASSIGN_RULES, Candidate, Identification, identify, identify_rules, identify_targets, ray_cylinder_distance
from .raycast import BoxHits, box_rays, cast_boxes, default_spacing, scene_scale
from .saliency import SALIENCY_MODELS, center_bias_log_density, propose_box, saliency_map, salient_box
from .widget import BoxRefiner, refine_shot_widgets, refine_widget

__all__ = [
    "ASSIGN_RULES",
    "EXTENTS",
    "FIT_METHODS",
    "FULL_SCREEN",
    "GROUND_KINDS",
    "JITTER_DISTRIBUTIONS",
    "SALIENCY_MODELS",
    "BoxHits",
    "BoxRefiner",
    "Candidate",
    "Identification",
    "box_area",
    "box_rays",
    "cast_boxes",
    "center_bias_log_density",
    "center_box",
    "check_box",
    "cluster_hits",
    "complete_cylinder",
    "cylinder_iou",
    "cylinder_volume",
    "dbscan_parameters",
    "default_spacing",
    "farthest_pair_xz",
    "fit_cylinder",
    "ground_mask",
    "group_by_object",
    "identify",
    "identify_rules",
    "identify_targets",
    "jitter_box",
    "object_cylinder",
    "object_kinds",
    "pixel_box_to_screen",
    "projected_box",
    "propose_box",
    "ray_cylinder_distance",
    "refine",
    "refine_shot_widgets",
    "refine_widget",
    "saliency_map",
    "salient_box",
    "scene_scale",
    "screen_box_to_pixel",
]
