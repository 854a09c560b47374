"""Shape priors, where a relief's low frequencies come from: a 3D face model fitted to this person's
landmarks (:mod:`.fit`) and refined by the photo's own shading (:mod:`.shading`), and inflation of a
silhouette where no face template reaches, with the bounded slope where a relief meets the flat field
(:mod:`.inflate`)."""

from .fit import FitConfig, FittedFace, fit_face, fitted_maps, fitted_mesh
from .inflate import bounded_edge, inflate

__all__ = ["FitConfig", "FittedFace", "fit_face", "fitted_maps", "fitted_mesh", "bounded_edge", "inflate"]
