"""Plants as plug-ins: a scenario's ``plant`` names a built-in plant, an entry point of
the group ``nnac_ros.plants`` that an installed package registers, or ``module:Class``.

Resolution (:func:`load_plant_factory`), in this order:

1. ``module:Attr`` (any spec with a colon): ``importlib.import_module(module)``, then
   the attribute (dotted for a nested one, ``pkg.mod:Outer.Inner``);
2. a built-in name (:data:`nnac_ros.core.plant.PLANTS`: ``paper``, ``paper_unmodelled``,
   ``first_order``), consulted first so they never depend on installed metadata;
   then a plant that ships with nnac_ros behind an optional extra (:data:`EXTRA_PLANTS`:
   ``mujoco``, ``pip install 'nnac-ros[mujoco]'``);
3. an entry point of :data:`GROUP` with that name
   (``importlib.metadata.entry_points(group="nnac_ros.plants")``).

What is found is a *factory*: a :class:`~nnac_ros.core.plant.Plant` class (or any
callable) called as ``factory()`` for the nominal coefficients and ``factory(k=(...))``
to override them.  A factory that reads ``plant_node`` parameters beyond the
coefficients names them in its attribute ``plant_parameters`` (a tuple of names of the
schema, :mod:`nnac_ros.core.params`) and gets them as keyword arguments.
:func:`make_plant` builds the plant and checks it against the protocol documented in
:class:`~nnac_ros.core.plant.Plant`.  Every failure is a :class:`PlantSpecError` (a
``ValueError``, so the CLI and the nodes end with exit status 2) of one line: ``plant '<spec>': <what is wrong>``.

ROS-free: imports only the standard library and :mod:`nnac_ros.core.plant`.
"""
from __future__ import annotations

import functools
import importlib
import math
import os
import sys
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from importlib import metadata

from ..interface import UsageError
from .plant import PLANTS, Plant

#: the entry-point group under which installed packages register plants
GROUP = "nnac_ros.plants"
#: the relative degrees the controller supports (the schema's range of relative_degree)
R_MIN, R_MAX = 1, 5


#: plants that ship with nnac_ros behind an optional extra: name -> (package, extra).  The
#: package is light to import; its ``plant_class()`` imports the engine, and its
#: ``environment_of(params)`` tells what decides the plant's bits without importing it
EXTRA_PLANTS = {"mujoco": ("nnac_ros.mujoco", "mujoco")}


class PlantSpecError(UsageError):
    """A plant spec that cannot be used: ``plant '<spec>': <reason>``, one line.
    ``param``: the ``plant_node`` parameter at fault, when it is not ``plant`` itself."""

    def __init__(self, spec: str, reason: str, param: str | None = None):
        self.spec = spec
        self.reason = " ".join(str(reason).split())
        self.param = param
        super().__init__(f"plant {spec!r}: {self.reason}")


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}" if str(exc) else type(exc).__name__


def entry_point_plants() -> dict:
    """Installed plug-ins: name -> ``importlib.metadata.EntryPoint`` of :data:`GROUP`."""
    return {ep.name: ep for ep in metadata.entry_points(group=GROUP)}


def allowed_plants() -> str:
    """What a plant spec may be, for error messages."""
    eps = sorted(set(entry_point_plants()) - set(PLANTS) - set(EXTRA_PLANTS))
    return (f"a built-in plant ({', '.join([*PLANTS, *EXTRA_PLANTS])}), "
            + (f"an installed plug-in ({', '.join(eps)}; entry points of {GROUP})" if eps
               else f"an installed plug-in (none registered under {GROUP})")
            + " or module:Class")


def _import_attr(spec: str) -> object:
    mod_name, _, attr = spec.partition(":")
    mod_name, attr = mod_name.strip(), attr.strip()
    if not mod_name or not attr:
        raise PlantSpecError(spec, "expected module:Class (a module name, a colon, a class name)")
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:  # noqa: BLE001  (any import failure of a plug-in is the plug-in's)
        raise PlantSpecError(spec, f"cannot import module {mod_name!r}: {_one_line(exc)}") from None
    obj = mod
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PlantSpecError(spec, f"module {mod_name!r} has no attribute {attr!r}") from None
    return obj


@functools.cache
def load_plant_factory(spec: str) -> Callable[..., object]:
    """The factory a plant spec names (see the module docstring); cached per spec
    (failures are not cached)."""
    if not isinstance(spec, str) or not spec.strip():
        raise PlantSpecError(str(spec), f"empty plant name; allowed: {allowed_plants()}")
    if ":" in spec:
        obj = _import_attr(spec)
    elif spec in PLANTS:
        obj = PLANTS[spec]
    elif spec in EXTRA_PLANTS:
        obj = _extra_plant(spec)
    else:
        ep = entry_point_plants().get(spec)
        if ep is None:
            raise PlantSpecError(spec, f"unknown plant; allowed: {allowed_plants()}")
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001
            raise PlantSpecError(spec, f"cannot load entry point {ep.name} = {ep.value} of {GROUP}: "
                                       f"{_one_line(exc)}") from None
    if not callable(obj):
        raise PlantSpecError(spec, f"names a {type(obj).__name__}, not a plant class")
    return obj


def _extra_plant(spec: str):
    """The plant class of an optional extra (:data:`EXTRA_PLANTS`), or why not."""
    package, extra = EXTRA_PLANTS[spec]
    try:
        return importlib.import_module(package).plant_class()
    except ImportError as exc:
        raise PlantSpecError(spec, f"needs the optional extra {extra}: pip install 'nnac-ros[{extra}]' "
                                   f"({_one_line(exc)})") from None


def plant_environment(spec: str, params: dict | None = None) -> dict:
    """What beyond nnac's versions decides the bits of the plant ``spec`` with these
    ``plant_node`` parameters (``Plant.environment``), without building it: for a bag's
    ``nnac.plant_environment``.  ``{}`` for nnac's RK4 plants and for a plant that cannot
    be resolved here (the recorder records what it can)."""
    if spec in EXTRA_PLANTS:
        try:
            return dict(importlib.import_module(EXTRA_PLANTS[spec][0]).environment_of(params or {}))
        except (ImportError, ValueError, OSError):
            return {}
    try:
        factory = load_plant_factory(spec)
    except PlantSpecError:
        return {}
    of = getattr(factory, "environment_of", None)
    try:
        return dict(of(params or {})) if callable(of) else {}
    except (ValueError, OSError):
        return {}


class PluginPlant(Plant):
    """A plant of a class that implements the protocol without deriving from
    :class:`~nnac_ros.core.plant.Plant`: its methods are bound here as they are (no extra
    call per evaluation), the rest (RK4 :meth:`integrate`, NaN ``y_r`` when it has none)
    comes from :class:`~nnac_ros.core.plant.Plant`."""

    def __init__(self, obj):
        self.wrapped = obj
        self.name = getattr(obj, "name", type(obj).__name__)
        self.n_states = obj.n_states
        self.relative_degree = obj.relative_degree
        self.k = tuple(getattr(obj, "k", ()) or ())
        self.stepped = bool(getattr(obj, "stepped", False))
        if self.stepped:
            self.x0 = tuple(obj.x0)
            self.guarded_states = getattr(obj, "guarded_states", None)
        else:
            self.dynamics = obj.dynamics
        self.output = obj.output
        for opt in ("y_r", "integrate", "modelling_error", "environment"):
            f = getattr(obj, opt, None)
            if callable(f):
                setattr(self, opt, f)


def _has(plant, method: str) -> bool:
    """``plant`` implements ``method`` (a Plant subclass must override the base's)."""
    f = getattr(plant, method, None)
    if not callable(f):
        return False
    if isinstance(plant, Plant) and not isinstance(plant, PluginPlant):
        return getattr(type(plant), method, None) is not getattr(Plant, method)
    return True


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) or hasattr(v, "__float__")


def check_plant(spec: str, plant, x0: Sequence[float] | None = None) -> Plant:
    """Check ``plant`` against the protocol of :class:`~nnac_ros.core.plant.Plant` and
    return it as a ``Plant`` (wrapped in :class:`PluginPlant` if it does not derive
    from it).  Its methods are evaluated once, at ``x0`` (zeros by default; a stepped
    plant's own ``x0``) with u = 0."""
    stepped = bool(getattr(plant, "stepped", False))
    required = ((("integrate", "integrate(x, u, h, n)") if stepped else ("dynamics", "dynamics(x, u)")),
                ("output", "output(x)"))
    for method, sig in required:
        if not _has(plant, method):
            raise PlantSpecError(spec, f"lacks the method {sig} of the plant protocol (nnac_ros.core.plant.Plant)")
    for attr, lo, hi in (("n_states", 1, 10**6), ("relative_degree", R_MIN, R_MAX)):
        v = getattr(plant, attr, None)
        if v is None:
            raise PlantSpecError(spec, f"lacks the attribute {attr} of the plant protocol (nnac_ros.core.plant.Plant)")
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise PlantSpecError(spec, f"{attr} = {v!r} is invalid; allowed: integer in [{lo}, {hi}]")
    k = getattr(plant, "k", ())
    if not isinstance(k, (tuple, list)) or not all(_real(c) for c in k):
        raise PlantSpecError(spec, f"k = {k!r} is invalid; allowed: a tuple of float coefficients (may be empty)")
    if not isinstance(plant, Plant):
        plant = PluginPlant(plant)
    n = plant.n_states
    if stepped:
        x0 = getattr(plant, "x0", ())
        if not isinstance(x0, (tuple, list)) or len(x0) != n or not all(_real(v) for v in x0):
            raise PlantSpecError(spec, f"x0 = {x0!r} is invalid; allowed: a stepped plant's initial state, "
                                       f"n_states = {n} floats")
        g = getattr(plant, "guarded_states", None)
        if g is not None and (isinstance(g, bool) or not isinstance(g, int) or not 0 <= g <= n):
            raise PlantSpecError(spec, f"guarded_states = {g!r} is invalid; allowed: None or an integer in [0, {n}]")
    x = tuple(float(v) for v in (x0 or ()))[:n]
    x = x + (0.0,) * (n - len(x))

    def call(what, f, *args):
        try:
            return f(*args)
        except Exception as exc:  # noqa: BLE001
            raise PlantSpecError(spec, f"{what} raised {_one_line(exc)}") from None

    if not stepped:
        d = call("dynamics(x0, 0.0)", plant.dynamics, x, 0.0)
        if not isinstance(d, (tuple, list)) or len(d) != n or not all(_real(v) for v in d):
            got = f"{len(d)} values" if isinstance(d, (tuple, list)) else repr(d)
            raise PlantSpecError(spec, f"dynamics(x, u) returned {got}; expected a tuple of n_states = {n} floats")
    for what, f, args in (("output(x0)", plant.output, (x,)), ("y_r(x0, 0.0)", plant.y_r, (x, 0.0))):
        v = call(what, f, *args)
        if not _real(v):
            raise PlantSpecError(spec, f"{what} returned {v!r}; expected a float")
    xi = call("integrate(x0, 0.0, h, 1)", plant.integrate, x, 0.0, 1e-4, 1)
    if not isinstance(xi, (tuple, list)) or len(xi) != n:
        raise PlantSpecError(spec, f"integrate(x, u, h, n) returned {xi!r}; expected a tuple of {n} floats")
    return plant


def plant_options(factory, params: dict | None) -> dict:
    """The ``plant_node`` parameters the factory reads beyond ``k`` (its
    ``plant_parameters``), from ``params`` (absent ones: the factory's defaults)."""
    names = getattr(factory, "plant_parameters", ()) or ()
    return {n: params[n] for n in names if params is not None and n in params}


def make_plant(spec: str, k: Sequence[float] | None = None, x0: Sequence[float] | None = None,
               params: dict | None = None) -> Plant:
    """Build and check the plant ``spec`` names; ``k`` (non-empty) overrides its
    nominal coefficients and must have as many values; ``params``: the ``plant_node``
    parameters, of which the factory gets those it names (:func:`plant_options`)."""
    factory = load_plant_factory(spec)
    options = plant_options(factory, params)

    def build(**kw):
        try:
            return factory(**kw, **options)
        except PlantSpecError:
            raise
        except Exception as exc:  # noqa: BLE001
            what = "with coefficients k = " + repr(list(kw["k"])) if kw else "with its nominal coefficients"
            raise PlantSpecError(spec, f"cannot be built {what}: {_one_line(exc)}") from None

    nominal = build()
    n_k = len(getattr(nominal, "k", ()) or ())
    if not k:
        return check_plant(spec, nominal, x0)
    if len(k) != n_k:
        raise PlantSpecError(spec, f"takes {n_k} coefficients, but parameter 'coefficients' has {len(k)} values; "
                                   f"allowed: [] (the nominal ones)" + (f" or {n_k} values" if n_k else ""))
    return check_plant(spec, build(k=tuple(float(v) for v in k)), x0)


def plant_problem(spec: str, k, relative_degree: int, x0, options: dict | None = None,
                  defaults: dict | None = None):
    """The schema's rule on ``plant_node`` parameters: ``None`` when ``spec`` builds a
    plant with these coefficients and ``options`` (the plant-specific parameters), of
    this relative degree, with enough initial state; else what is wrong (the rest of
    ``parameter 'plant' = '<spec>' ...``), or ``(name, why)`` when the parameter at
    fault is another: an option the plant reads, or one it does not read but that differs
    from its default (``defaults``)."""
    try:
        factory = load_plant_factory(spec)
    except PlantSpecError as exc:
        return f"is invalid: {exc.reason}"
    reads = set(getattr(factory, "plant_parameters", ()) or ())
    for name, value in (options or {}).items():
        if name not in reads and defaults is not None and name in defaults and value != defaults[name]:
            return name, f"is set, but plant {spec!r} does not read it"
    try:
        plant = make_plant(spec, k, x0, options)
    except PlantSpecError as exc:
        return (exc.param, f"is invalid: {exc.reason}") if exc.param else f"is invalid: {exc.reason}"
    if plant.relative_degree != relative_degree:
        return f"has relative degree {plant.relative_degree}, but relative_degree = {relative_degree}"
    if getattr(plant, "stepped", False):
        return None                 # its own x(0): initial_state is not read
    if x0 and len(x0) < plant.n_states:
        return (f"has {plant.n_states} states, but initial_state has {len(x0)} values; allowed: "
                f"[] (zeros) or at least {plant.n_states} values")
    if not all(math.isfinite(v) for v in (x0 or ())):
        return "is invalid: initial_state is not finite"
    return None


@contextmanager
def on_python_path(directory):
    """``directory`` first on ``sys.path`` and on ``PYTHONPATH`` (for node processes started
    meanwhile) while the block runs, then both as they were: a plug-in package's source
    used without installing it."""
    saved = os.environ.get("PYTHONPATH")
    sys.path.insert(0, str(directory))
    os.environ["PYTHONPATH"] = os.pathsep.join([str(directory)] + ([saved] if saved else []))
    try:
        yield directory
    finally:
        sys.path.remove(str(directory))
        if saved is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = saved
