"""Every figure of exodesign: matplotlib is imported in this subpackage only.

One module per concern: ``design`` (a design's profile, tissue, force map and report),
``device`` (the device posed on the leg), ``control`` (closed-loop runs like Fig. 10),
``population`` (sweeps, size charts, robustness), ``fabrication`` (the kit's previews) and
``canvas`` (the Agg canvas they draw on). Each function computes nothing it could be given:
call the library first, then plot (python-control's ``*_response`` / ``*_plot``).

The names are each submodule's ``__all__``, loaded on first use (PEP 562), so that
``from exodesign.plots import report_png`` imports only the design figures.
"""

from importlib import import_module

#: the submodules whose ``__all__`` this package re-exports, in lookup order
_SUBMODULES = ("design", "device", "control", "population", "fabrication")


def _all_names() -> list[str]:
    names: list[str] = []
    for sub in _SUBMODULES:
        names.extend(import_module(f"{__name__}.{sub}").__all__)
    return names


def __getattr__(name: str):
    if name == "__all__":
        return _all_names()
    if name.startswith("__"):
        raise AttributeError(name)
    for sub in _SUBMODULES:
        module = import_module(f"{__name__}.{sub}")
        if name in module.__all__:
            value = getattr(module, name)
            globals()[name] = value  # later lookups skip this function
            return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_all_names()))
