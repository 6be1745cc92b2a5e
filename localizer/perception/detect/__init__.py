"""Sign plate detection: four sub-pixel corners per plate, with non-plates rejected.

Sign plates in a roadway are flat rectangles of one strong colour (mileage yellow,
location blue, refuge green) or white, printed with a border line and text, on a grey
wall. The seed's detector is a DBNet (section 2.3.1); PnP needs the plate's four
corners, not a text box, so this one is classic OpenCV. :class:`PlateDetector` runs the
stages in this order (one module each; every tuned number is a field of
:class:`DetectorParams`, ``params.py``):

1. **Input checks** (``frame.py``): an (H, W, 3) uint8 RGB frame (of the camera's size,
   when given), else status ``"bad_input"``; not black, saturated or noise (read on its
   half-resolution copy), else ``"unusable"``.
2. **Candidate proposal**, by a :class:`PlateProposer` (``proposal.py``: the contract),
   by default the hand-written :class:`MaskProposer` (``mask_proposer.py``) on the
   half-resolution copy: candidate masks (``masks.py``: pixels of strong colour, split
   into windows of hue; pixels of low chroma much brighter than their background, outside
   the coloured plates), then per region a shape filter and a rough quad
   (``regions.py``: size, elongation, solidity, quad fill; halves of a plate cut by an
   occluder joined, a pipe of the plate's colour across it cut off; one candidate per
   object). A frame with no candidate pixels ends here: the cheap path of frames
   without a plate.
3. **Checks and edge refinement** per candidate (``verify.py``): the text tests on the
   rough quad (``ink.py``: dark ink spread along a white plate; text of any colour on a
   coloured one), edge refinement at full resolution twice (``refine.py``: colour
   profiles across each edge, two edge estimates per profile, a robust line per edge,
   corners where adjacent lines meet), each edge supported by enough of its profiles and
   straight, the text test again on the refined quad. A candidate whose edges are not
   found is kept with its rough corners (``precise=False``); one cut by the image border
   is kept unrefined (``truncated``).
4. **Overlap suppression** (``geometry.py``): of overlapping detections the best, but a
   whole plate wins over a part of it; at most ``max_detections``.
5. **Corners from the printed border line** (``border.py``), last, on the kept refined
   detections: a model of the line fitted across each half edge places the edges on the
   plate's front face (free of the edge face seen obliquely, and of blur); an edge whose
   line is not found keeps the silhouette's, and a large move is refused.

A :class:`DetectionTrace` passed to :meth:`PlateDetector.detect` records the stage that
dropped each region (:data:`DetectionStage`; ``tools/analyze_detection.py`` tabulates the
misses by stage).

**A detection** (:class:`~localizer.perception.types.PlateDetection`, in a
:class:`DetectionResult` of status ``"ok"``, best first: whole before truncated, refined
before rough, then by score):

* ``corners_px``: (4, 2) [px], top-left, top-right, bottom-right, bottom-left as read
  (upright plates; camera roll up to about ±40° keeps the order), in OpenCV's pixel
  convention (the centre of the top-left pixel is (0, 0));
* ``precise``: the edges were refined to sub-pixel corners; False: the candidate's rough
  corners (a few px off), good enough to read the plate but never to feed PnP;
* ``truncated``: the plate touches the image border (within ``border_margin_px``): its
  corners are not the plate's; never a pose fix;
* ``corner_sigma_px``: the 1-σ corner error for PnP's covariance and gates:
  ``border_corner_sigma_px`` where all four edges were placed on the border line, else
  ``silhouette_corner_sigma_px``; NaN (unknown) for rough and truncated detections;
* ``score`` in [0, 1]: refined, the edges' support × straightness × contrast; rough,
  ``rough_score``; truncated, ``truncated_score``.

Known limits (``tools/analyze_detection.py`` counts the misses by cause): two plates of one
colour side by side taken as one, a part of a plate taken for the whole, masks that never
form (dark, dusty frames), white plates merged with bright wall. On steeply oblique views
the border line is found less often on the near vertical edge, which then keeps the
silhouette's bias.
Where the line is not found the silhouette's corners stay, with their limits: (a) the
near edge face on oblique views; (b) where the background rim outside the border line
is about a pixel wide and the line is dark against a dark wall (yellow and white plates)
or light against a dim one (blue, green), an edge may lie on the border line, up to rim
+ line (``border_inset + border_width`` × the plate height) inside the plate, and the
border model does not recover it (it searches near the silhouette); (c) a plate partly
hidden (a cable, a prop) can be detected as its visible part. The border model assumes
the texture's proportions: a plate printed otherwise gets corners off by the
difference. Far, small detections are less clean than near ones.
"""

from localizer.perception.detect.border import border_refine
from localizer.perception.detect.detector import DetectionResult, PlateDetector
from localizer.perception.detect.frame import FramePlanes, check_frame
from localizer.perception.detect.geometry import order_corners, quad_iou
from localizer.perception.detect.mask_proposer import MaskProposer
from localizer.perception.detect.params import DetectorParams
from localizer.perception.detect.proposal import PlateCandidate, PlateProposer, Proposal
from localizer.perception.detect.refine import EdgeFit, refine_quad
from localizer.perception.detect.trace import DETECTION_STAGES, DetectionStage, DetectionTrace

__all__ = [
    "DETECTION_STAGES",
    "DetectionResult",
    "DetectionStage",
    "DetectionTrace",
    "DetectorParams",
    "EdgeFit",
    "FramePlanes",
    "MaskProposer",
    "PlateCandidate",
    "PlateDetector",
    "PlateProposer",
    "Proposal",
    "border_refine",
    "check_frame",
    "order_corners",
    "quad_iou",
    "refine_quad",
]
