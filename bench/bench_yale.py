"""One real person under the paper's six Fig. 11 lights (issue 31): the cropped Extended Yale B photos of one
subject, each made into the default relief, the reliefs brought back into the photo's pixels and their spread
measured as bench_light.py measures it (the RMS spread across the lights as a share of the mean relief's range,
over the pixels every relief holds), with the lights under which a face was found.

    PYTHONPATH=src:tests:bench .venv/bin/python bench/bench_yale.py [--folder ../shared/data/yale-b/yaleB01]

The photos are 168x192 grey PGMs (the database's cropped set: the face fills the frame), named
``<subject>_P00A<azimuth>E<elevation>.pgm``. The data are for research use only and live outside the repository
(../shared/data/README.md); with no folder the script says so and exits 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_light import stability  # noqa: E402
from experiments import FIG11_LIGHTS  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "yale-b" / "yaleB01"


def measure(folder: Path) -> dict:
    from PIL import Image

    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief
    from support.groundtruth import heights_in_frame, mask_in_frame

    back, masks, found = [], [], {}
    for az, el in FIG11_LIGHTS:
        path = next(folder.glob(f"*_P00A{az:+04d}E{el:+03d}.pgm"))
        photo = np.asarray(Image.open(path), np.float32) / 255.0
        r = make_relief(photo, PipelineConfig())
        found[f"az{az:+d} el{el:+d}"] = len(r.landmarks) > 0
        size = photo.shape[::-1]
        back.append(heights_in_frame(r.heights, r.affine, size, inverse=True))
        masks.append(mask_in_frame(r.mask, r.affine, size, inverse=True))
    return {"folder": str(folder), "faces_found": found, "stability": stability(back, masks)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", type=Path, default=DEFAULT)
    args = ap.parse_args(argv)
    if not args.folder.is_dir():
        print(f"{args.folder}: no Extended Yale B folder here (the data live outside the repository)", file=sys.stderr)
        return 2
    out = measure(args.folder)
    for light, face in out["faces_found"].items():
        print(f"{light}: {'face found' if face else 'no face: the subject relief'}")
    print(f"faces found under {sum(out['faces_found'].values())} of {len(out['faces_found'])} lights; "
          f"stability {out['stability']:.2%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
