"""A user's controller for ``fesmj evaluate``: found by ``package.module:Class`` or
``path/to/file.py:Class``, its parameters read and checked, registered under a name.

:func:`load_controller` imports the class (a file path through :mod:`importlib.util`, under a
module name of its own), checks that it is a :class:`~fesmj.parts.controller.Controller` subclass
and that its constructor takes every parameter given, and registers it with
:func:`fesmj.experiment.registry.register` (kind ``controller``) so that the scenarios build it
as they build a registered controller: ``Class(reference, **setup, **params)``. A registration
reaches this process and the workers the process executor forks after it; Ray's workers start
fresh, so only a controller declared as a ``fesmj.controller`` entry point runs there
(:func:`check_executor`). :func:`check_rig` builds one instance with a rig's arguments and checks
that it drives that rig's outputs in its units.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import json
import re
import sys
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fesmj.errors import ParameterError
from fesmj.experiment import registry
from fesmj.parts.controller import Controller


@dataclass(frozen=True)
class UserController:
    """A controller class to evaluate: its registered ``name``, the ``cls`` and the constructor
    keywords ``params`` (beside the reference and the set-up arguments the rig passes)."""

    name: str
    cls: type
    params: Mapping[str, Any] = field(default_factory=dict)
    source: str = ""


def parse_value(text: str) -> Any:
    """A ``--param`` value: a JSON literal (``60``, ``0.5``, ``true``, ``[1, 2]``) or else the
    string itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def parse_params(pairs: Sequence[str] = (), files: Sequence[str] = ()) -> dict[str, Any]:
    """Constructor keywords from ``name=value`` pairs and TOML / JSON files (a table of name ->
    value each); later ones win, pairs over files."""
    out: dict[str, Any] = {}
    for path in files:
        p = Path(path)
        if not p.is_file() or p.suffix not in (".toml", ".json"):
            raise ParameterError("--params", path, "an existing .toml or .json file")
        try:
            data = (
                tomllib.loads(p.read_text()) if p.suffix == ".toml" else json.loads(p.read_text())
            )
        except (ValueError, OSError) as exc:
            raise ParameterError(
                "--params", path, f"a readable table of name = value ({exc})"
            ) from None
        if not isinstance(data, dict):
            raise ParameterError("--params", path, "a table of name = value")
        out.update(data)
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name.strip().isidentifier():
            raise ParameterError("--param", pair, "NAME=VALUE with NAME a constructor argument")
        out[name.strip()] = parse_value(value.strip())
    return out


def _import_class(reference: str) -> tuple[type, str]:
    """The object ``package.module:Class`` or ``path/file.py:Class`` names, and its module."""
    where, sep, attr = reference.rpartition(":")
    if not sep or not where or not attr:
        raise ParameterError(
            "CONTROLLER", reference, "package.module:Class or path/to/file.py:Class"
        )
    if where.endswith(".py") or Path(where).is_file():
        path = Path(where)
        if not path.is_file():
            raise ParameterError("CONTROLLER", reference, f"an existing file ({path} is not one)")
        module_name = "fesmj_user_" + re.sub(r"\W", "_", path.stem)
        loaded = sys.modules.get(module_name)
        if loaded is not None and Path(getattr(loaded, "__file__", "")) == path.resolve():
            return _attribute(loaded, where, attr, reference)  # loaded before: the same class
        spec = importlib.util.spec_from_file_location(module_name, path.resolve())
        if spec is None or spec.loader is None:
            raise ParameterError("CONTROLLER", reference, "a Python file (.py)")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # forked workers and pickles find it by this name
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            sys.modules.pop(module_name, None)
            raise ParameterError(
                "CONTROLLER", reference, f"a file that imports ({exc!r})"
            ) from None
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            raise ParameterError("CONTROLLER", reference, f"an importable module ({exc})") from None
    return _attribute(module, where, attr, reference)


def _attribute(module: Any, where: str, attr: str, reference: str) -> tuple[type, str]:
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            classes = sorted(
                n
                for n, v in vars(module).items()
                if isinstance(v, type)
                and issubclass(v, Controller)
                and v.__module__ == module.__name__
            )
            raise ParameterError(
                "CONTROLLER",
                reference,
                f"a class of {where}: {', '.join(classes) or 'it defines no Controller subclass'}",
            )
        obj = getattr(obj, part)
    return obj, where


def _registry_name(cls: type, name: str | None) -> str:
    """The name to register: ``name``, else the class's own ``name`` (when it sets one), else its
    class name in kebab case (``MyPD`` -> ``my-pd``)."""
    if name:
        return name
    own = vars(cls).get("name")
    if isinstance(own, str) and own and own != Controller.name:
        return own
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "-", cls.__name__).lower()


def constructor_parameters(cls: type) -> tuple[list[str], list[str], bool]:
    """The constructor's keyword parameters, those without a default, and whether it takes
    ``**kwargs``."""
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return [], [], True
    named = [
        p
        for p in sig.parameters.values()
        if p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    ]
    required = [p.name for p in named if p.default is inspect.Parameter.empty]
    var_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values())
    return [p.name for p in named], required, var_kw


def load_controller(
    reference: str, params: Mapping[str, Any] | None = None, name: str | None = None
) -> UserController:
    """Import, check and register the controller ``reference`` names (see the module docstring).
    Raises :class:`~fesmj.errors.ParameterError` naming what is wrong and what is allowed."""
    cls, _ = _import_class(reference)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ParameterError(
            "CONTROLLER",
            reference,
            "a subclass of fesmj.Controller (README, 'Adding a controller'); "
            f"{reference.rpartition(':')[2]} is a {type(cls).__name__}",
        )
    params = dict(params or {})
    accepted, _, var_kw = constructor_parameters(cls)
    if not accepted or accepted[0] != "reference":
        raise ParameterError(
            f"{cls.__name__}.__init__",
            accepted,
            "a constructor whose first argument is 'reference' (the scenarios build "
            "Class(reference, **gains))",
        )
    for key in params:
        if key == "reference" or (key not in accepted and not var_kw):
            raise ParameterError(
                "--param", key, f"one of {cls.__name__}'s parameters: {', '.join(accepted[1:])}"
            )
    registered = _registry_name(cls, name)
    try:
        registry.register(registered, cls, kind="controller")
    except ParameterError as exc:
        raise ParameterError(
            "controller name (--name)", registered, f"a name not taken ({exc})"
        ) from None
    return UserController(registered, cls, params, reference)


def check_executor(user: UserController | None, executor: str) -> None:
    """A controller registered at run time cannot run on Ray (its workers do not see this
    process's registrations): a typed error unless it is a declared entry point."""
    if user is None or executor != "ray":
        return
    from importlib import metadata

    declared = {ep.name for ep in metadata.entry_points(group="fesmj.controller")}
    if user.name not in declared:
        raise ParameterError(
            "--executor",
            executor,
            f"serial or process for '{user.name}', loaded at run time (Ray's workers start "
            "without this process's fesmj.register; declare it as a fesmj.controller entry point "
            "of an installed package to run it on Ray)",
        )


def check_rig(
    user: UserController,
    rig: str,
    reference: Mapping[str, Any],
    setup: Mapping[str, Any],
    outputs: Sequence[str],
    units: str,
    signals: Sequence[str] = (),
) -> dict[str, Any]:
    """Build one instance as the rig's protocols will (``reference``, the ``setup`` arguments its
    constructor names, the parameters) and check that its outputs are among the rig's ``outputs``
    and its ``units`` (if it states any) are the rig's stimulator's, and that it records the
    ``signals`` the protocols' metrics read (``controller/<name>/<signal>``). Returns the set-up
    arguments passed."""
    accepted, required, var_kw = constructor_parameters(user.cls)
    passed = {k: v for k, v in setup.items() if k in accepted and k not in user.params}
    missing = [k for k in required if k != "reference" and k not in passed and k not in user.params]
    if missing:
        raise ParameterError(
            f"{user.cls.__name__}.__init__ argument",
            missing[0],
            f"a default or --param {missing[0]}=VALUE (on the {rig} evaluate passes the "
            f"reference and, if the constructor names them: {', '.join(setup) or 'nothing else'})",
        )
    try:
        made = registry.build(
            {"type": user.name, "reference": dict(reference), **passed, **user.params}
        )
    except ParameterError:
        raise
    except Exception as exc:
        raise ParameterError(
            f"controller '{user.name}'", dict(user.params), f"arguments it accepts ({exc!r})"
        ) from exc
    wrong = [o for o in made.outputs if o not in outputs]
    if wrong or not made.outputs:
        raise ParameterError(
            f"{user.cls.__name__}.outputs",
            list(made.outputs),
            f"outputs of the {rig}: {', '.join(outputs)}",
        )
    if made.units and made.units != units:
        raise ParameterError(
            f"{user.cls.__name__}.units", made.units, f"'{units}', the {rig} stimulator's units"
        )
    lacking = [s for s in signals if s not in made.signal_names]
    if lacking:
        raise ParameterError(
            f"{user.cls.__name__}.signal_names",
            list(made.signal_names),
            f"names including {', '.join(signals)} (the {rig} protocols' metrics read "
            f"controller/<name>/{lacking[0]})",
        )
    return passed
