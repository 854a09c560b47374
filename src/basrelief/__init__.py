"""basrelief: bas-reliefs from face photographs (after Wu et al., NPR and photometric stereo).

The public API::

    from basrelief import make_relief, write_outputs, read_image, Relief

    relief = make_relief(read_image("face.jpg", colour=True))   # Relief: heights, normals, mask, images, timings
    write_outputs(relief, "face-relief")                       # the folder `basrelief make` writes

``make_folder(photo, run_config(options), out)`` is the whole of ``basrelief make`` (options as on its
command line, by name). The names are imported on first use, so ``import basrelief`` stays light.
"""

from .core.errors import BasReliefError, ConfigError, FaceNotFoundError, InputError, OutputError
from .version import __version__

_API = {
    "make_relief": "relief.pipeline", "Relief": "relief.pipeline",
    "write_outputs": "outputs", "make_folder": "outputs",
    "read_image": "core.imageio",
    "run_config": "options", "RunConfig": "options",
    "PipelineConfig": "config", "ExportConfig": "config",
}

__all__ = ["__version__", "BasReliefError", "ConfigError", "FaceNotFoundError", "InputError", "OutputError", *_API]


def __getattr__(name: str):
    if name in _API:
        from importlib import import_module

        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'basrelief' has no attribute {name!r}")
