"""Physics of the landing gear: parameters, the model interface, components and the models.

Built-in models are registered by name in :data:`MODELS` (``module:Class``) and imported on
demand.  :func:`get_model` also takes a user's model: ``path/to/file.py:Class`` (a Python
file defining a :class:`~shimmylab.model.base.Model` subclass), ``package.module:Class``
(an importable module), or the name of an installed plugin (entry-point group
``shimmylab.models``).
"""

from __future__ import annotations

import os
import stat
import sys
from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model

MODELS: dict[str, str] = {
    "thota2009": "shimmylab.model.thota2009:Thota2009",
    "thota2009_freeplay": "shimmylab.model.freeplay:Thota2009Freeplay",
    "torsion_only": "shimmylab.model.torsion_only:TorsionOnly",
    "thota2010": "shimmylab.model.thota2010:Thota2010",
}
"""Built-in models: name → ``module:Class``."""

ENTRY_POINTS = "shimmylab.models"
"""Entry-point group of installed model plugins (name → ``module:Class``)."""

_ALLOWED = ("a built-in model (" + ", ".join(MODELS) + "), an installed plugin, "
            "file.py:Class or package.module:Class")


def get_model(name: str, **laws: str) -> Model:
    """An instance of the model ``name`` with the component laws ``laws`` chosen.

    Parameters
    ----------
    name
        A built-in name (:data:`MODELS`), an installed plugin's name (entry-point group
        :data:`ENTRY_POINTS`), ``path/to/file.py:Class`` or ``package.module:Class``.
    **laws
        Kind → law name for the model's components, e.g. ``tyre="magic_formula"``.

    Raises
    ------
    InputError
        In one line: unknown name, a file that cannot be loaded or is not safe to run (see
        :func:`model_class`), a class that is not a model, or an unknown law.
    """
    cls = model_class(name)
    model = cls(**laws)
    model.import_name = name  # how worker processes find the same model
    return model


ModelSpec = tuple[str, tuple[tuple[str, str], ...]]
"""What a worker process needs to build the same model: (import name, non-default laws)."""


def model_spec(model: Model) -> ModelSpec:
    """The :data:`ModelSpec` of ``model``: how :func:`get_model` found it (or, for a model
    built directly from its class, ``module:Class``) and its non-default laws.  Pass this,
    not the object, to worker processes; :func:`from_spec` builds the model there."""
    name = model.import_name or next(
        (k for k, v in MODELS.items() if v == f"{type(model).__module__}:"
         f"{type(model).__qualname__}"), "")
    if not name:
        module = sys.modules.get(type(model).__module__)
        path = getattr(module, "__file__", None)
        if type(model).__module__.startswith("shimmylab_user_model_") and path:
            name = f"{path}:{type(model).__qualname__}"
        else:
            name = f"{type(model).__module__}:{type(model).__qualname__}"
    return name, tuple(model.variant)


def from_spec(spec: ModelSpec) -> Model:
    """The model of a :data:`ModelSpec` (memoised per process)."""
    return _from_spec(spec[0], tuple(spec[1]))


def _from_spec(name: str, variant: tuple[tuple[str, str], ...]) -> Model:
    key = (name, variant)
    if key not in _BUILT:
        _BUILT[key] = get_model(name, **dict(variant))
    return _BUILT[key]


_BUILT: dict[tuple[str, tuple[tuple[str, str], ...]], Model] = {}


def model_class(name: str) -> type[Model]:
    """The :class:`~shimmylab.model.base.Model` subclass that ``name`` refers to.

    A model file is run only if it is a regular file owned by the current user (or root)
    and neither it nor its folder can be written by others (no group or other write
    permission): shimmylab loads no code someone else could have put there.
    """
    if not isinstance(name, str) or not name:
        raise InputError("model", name, _ALLOWED)
    if name in MODELS:
        target = MODELS[name]
    elif ":" in name:
        target = name
    else:
        target = _plugin(name)
    where, _, attr = target.rpartition(":")
    if not where or not attr.isidentifier():
        raise InputError("model", name, _ALLOWED)
    if where.endswith(".py"):
        module = _load_file(name, Path(where))
    else:
        try:
            module = import_module(where)
        except ImportError as err:
            raise InputError("model", name, f"cannot import {where} ({err}); allowed: "
                             f"{_ALLOWED}") from None
        except Exception as err:  # noqa: BLE001 - the user's module raised while importing
            raise InputError("model", name, f"importing {where} failed: "
                             f"{type(err).__name__}: {err}") from None
    cls = getattr(module, attr, None)
    return _checked_class(name, cls)


def _plugin(name: str) -> str:
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        if ep.name == name:
            return str(ep.value)
    raise InputError("model", name, _ALLOWED)


def group_colour(group: str, default: str = "k") -> str:
    """The plot colour the built-in models give a mode group (``Model.group_colours``),
    else ``default``."""
    for name in MODELS:
        colours = model_class(name).group_colours
        if group in colours:
            return colours[group]
    return default


def installed_plugins() -> dict[str, str]:
    """Installed model plugins: name → ``module:Class``."""
    from importlib.metadata import entry_points

    return {ep.name: str(ep.value) for ep in entry_points(group=ENTRY_POINTS)}


def _checked_class(name: str, cls: object) -> type[Model]:
    from shimmylab.model.base import Model

    if not (isinstance(cls, type) and issubclass(cls, Model)):
        raise InputError("model", name, "must name a subclass of shimmylab.model.base.Model")
    missing = [a for a in ("name", "states", "parameters", "outputs")
               if not hasattr(cls, a)]
    if missing:
        raise InputError("model", name, f"the class does not declare {', '.join(missing)}")
    if "V" not in cls.parameters or "Fz" not in cls.parameters:
        raise InputError("model", name, "its parameters must include V (m/s) and Fz (N)")
    return cls


def _unsafe(path: Path) -> str:
    """Why ``path`` (file or folder) may not hold code for this user ('' if it may)."""
    try:
        st = path.stat()
    except OSError as err:
        return f"{path} cannot be read ({err.strerror or type(err).__name__})"
    uid = os.geteuid() if hasattr(os, "geteuid") else st.st_uid
    if st.st_uid not in (uid, 0):
        return f"{path} belongs to another user"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"{path} can be written by others"
    return ""


def _load_file(name: str, path: Path) -> object:
    import importlib.util

    path = path.expanduser()
    try:
        real = path.resolve(strict=True)
    except OSError:
        raise InputError("model", name, "no such file") from None
    if not real.is_file():
        raise InputError("model", name, "must be a Python file (file.py:Class)")
    why = _unsafe(real) or _unsafe(real.parent)
    if why:
        raise InputError("model", name, f"not loaded: {why} (shimmylab runs only code "
                         "that nobody else can change)")
    module_name = "shimmylab_user_model_" + "".join(
        c if c.isalnum() else "_" for c in str(real))
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, real)
    if spec is None or spec.loader is None:
        raise InputError("model", name, "cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as err:  # noqa: BLE001 - the user's file raised while running
        del sys.modules[module_name]
        raise InputError("model", name, f"running the file failed: {type(err).__name__}: "
                         f"{err}") from None
    return module
