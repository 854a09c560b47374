"""Shape priors, where a relief's low frequencies come from: a 3D face model fitted to this person's
landmarks (:mod:`.fit`) and refined by the photo's own shading (:mod:`.shading`), the whole subject's depth
(:mod:`.portrait`), inflation of a silhouette where no face template reaches (:mod:`.inflate`), and the prior as a
relief, fused with the recovered detail (:mod:`.relief`)."""

from .fit import FittedFace, fit_face, fitted_maps, fitted_mesh
from .inflate import inflate

__all__ = ["FittedFace", "fit_face", "fitted_maps", "fitted_mesh", "inflate"]
