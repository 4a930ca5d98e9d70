"""The envs' keywords and the controller's configuration: one source for each setting.

Every keyword of the envs is declared once, here, with its type, default,
unit, one-line meaning and check. From these declarations come:

- :class:`ControllerConfig` (the stride reflex nested in it as
  :class:`StrideReflexConfig`): the frozen, validated configuration
  :class:`~nao_walk_env.controller.CPGController` is built from. The envs keep
  the flat keywords Gymnasium users expect (``gym.make("NaoWalk-v1",
  reflex_threshold=1.6)``) and build the configuration from them: the flat
  keyword of a reflex field is ``reflex_<field>``
  (``ControllerConfig.reflex.threshold``);
- :data:`ENV_SPECS` and :data:`RESIDUAL_SPECS`, one :class:`Spec` row per
  keyword, from which the envs check, normalize and store their keywords
  (:func:`resolve_keywords`) and get their signature
  (``inspect.signature(NaoWalkEnv)`` lists every keyword with its default);
- :func:`controller_keys`, the keywords the run machinery hands on as a gait's
  controller (``nao_walk_runs.conditions.CONTROLLER_KEYS``);
- every Arguments table of the env docstrings, written between markers by
  ``python -m nao_walk_env.keyword_docs`` (:mod:`nao_walk_env.keyword_docs`);
  a test holds the committed docstrings to the generated text, and the envs'
  signatures to the specs.

## Adding a controller keyword

Add one field to :class:`ControllerConfig` (or to :class:`StrideReflexConfig`,
whose keywords are ``reflex_<field>``) with its type annotation and a
:func:`setting` (default, unit, meaning, check), read it in the controller
(``config.<field>``), and run ``python -m nao_walk_env.keyword_docs``.
Nothing else: the envs accept, check and record the keyword
(``env.unwrapped.keywords``, ``env.unwrapped.controller_config``), their
signatures show it, the run machinery keeps it with a gait in every test
condition, and the Arguments tables list it. Keep its default "off" (the
paper's controller, bit for bit), so every shipped gait and result stays as
it is; a test of the new behaviour goes with it.

The presets of the reset distribution (``preset="robust"``) are in
:mod:`nao_walk_env.presets`.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
import numbers
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from nao_walk_env.gaits import resolve_gait
from nao_walk_env.presets import preset_keywords
from nao_walk_env.sim import DEFAULT_ENGINE, ENGINE_DEFAULTS, check_engine
from nao_walk_env.sim.base import DEFAULT_TORQUE_LIMIT
from nao_walk_env.stance_profile import STANCE_PROFILES

#: A check: ``(keyword, value) -> normalized value``, or ``ValueError`` naming the
#: keyword, what it allows and the value given.
Check = Callable[[str, Any], Any]

#: The render modes of the envs (their ``metadata["render_modes"]``).
RENDER_MODES = ("human", "rgb_array", "rgb_array_list")

# -- checks --------------------------------------------------------------------------


def _bad(name: str, allowed: str, value: Any) -> ValueError:
    return ValueError(f"{name} must be {allowed}, got {value!r}")


def _is_real(value: Any) -> bool:
    """A finite real number, not a bool."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, (bool, np.bool_))
        and math.isfinite(value)
    )


def positive(name: str, value: Any) -> float:
    """A finite number > 0, as a float."""
    if not (_is_real(value) and value > 0):
        raise _bad(name, "a positive number", value)
    return float(value)


def non_negative(name: str, value: Any) -> float:
    """A finite number >= 0, as a float."""
    if not (_is_real(value) and value >= 0):
        raise _bad(name, "a non-negative number", value)
    return float(value)


def fraction(name: str, value: Any) -> float:
    """A number in [0, 1], as a float."""
    if not (_is_real(value) and 0.0 <= value <= 1.0):
        raise _bad(name, "a number in [0, 1]", value)
    return float(value)


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def count(minimum: int) -> Check:
    """The check of an int >= ``minimum``."""

    def check(name: str, value: Any) -> int:
        if not (_is_int(value) and value >= minimum):
            raise _bad(name, f"an int >= {minimum}", value)
        return int(value)

    check.__doc__ = f"An int >= {minimum}."
    return check


def count_or_none(minimum: int) -> Check:
    """The check of None or an int >= ``minimum``."""
    inner = count(minimum)

    def check(name: str, value: Any) -> int | None:
        return None if value is None else inner(name, value)

    check.__doc__ = f"None or an int >= {minimum}."
    return check


def positive_or_none(name: str, value: Any) -> float | None:
    """None or a finite number > 0, as a float."""
    return None if value is None else positive(name, value)


def settings_or_none(name: str, value: Any) -> dict[str, Any] | None:
    """None or a dict of str keys (an engine binding checks the keys and values)."""
    if value is None:
        return None
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise _bad(name, "None or a dict of settings by name", value)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in value.items()}


def int_or_none(name: str, value: Any) -> int | None:
    """None or an int."""
    if value is not None and not _is_int(value):
        raise _bad(name, "None or an int", value)
    return None if value is None else int(value)


def flag(name: str, value: Any) -> bool:
    """True or False."""
    if not isinstance(value, (bool, np.bool_)):
        raise _bad(name, "True or False", value)
    return bool(value)


def one_of(*choices: str | None) -> Check:
    """The check of one of ``choices`` (strings, or None)."""

    def check(name: str, value: Any) -> str | None:
        if not ((value is None or isinstance(value, str)) and value in choices):
            raise _bad(name, f"one of {choices}", value)
        return value

    check.__doc__ = f"One of {choices}."
    return check


def _pair(name: str, value: Any, allowed: str) -> tuple[float, float]:
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError("a string")
        low, high = (float(v) for v in value)
    except (TypeError, ValueError) as e:
        raise _bad(name, allowed, value) from e
    if not (math.isfinite(low) and math.isfinite(high)):
        raise _bad(name, allowed, value)
    return low, high


def positive_range(name: str, value: Any) -> tuple[float, float] | None:
    """None or ``(low, high)`` with 0 < low <= high."""
    if value is None:
        return None
    allowed = "None or (low, high) with 0 < low <= high"
    low, high = _pair(name, value, allowed)
    if not 0.0 < low <= high:
        raise _bad(name, allowed, value)
    return low, high


def phase_window(name: str, value: Any) -> tuple[float, float] | None:
    """None or ``(low, high)`` in rad with -pi <= low < high <= pi."""
    if value is None:
        return None
    allowed = "None or (low, high) in rad with -pi <= low < high <= pi"
    low, high = _pair(name, value, allowed)
    if not -math.pi <= low < high <= math.pi:
        raise _bad(name, allowed, value)
    return low, high


def engine(name: str, value: Any) -> str:
    """A physics engine of :data:`nao_walk_env.sim.ENGINES`."""
    del name
    return check_engine(value)


def gait(name: str, value: Any) -> Any:
    """A gait :func:`~nao_walk_env.gaits.resolve_gait` takes (kept as given)."""
    try:
        resolve_gait(value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: {e}") from e
    return value


def preset(name: str, value: Any) -> str | None:
    """None or a name of :data:`nao_walk_env.presets.PRESETS`."""
    if value is not None:
        preset_keywords(value)  # the one error naming the known presets
    return value


# -- the specs -----------------------------------------------------------------------


@dataclass(frozen=True)
class Spec:
    """One env keyword: what the signature, the checks and the Arguments table show.

    :param name: the keyword.
    :param type: its type as documented (``"float"``, ``"(float, float) or None"``).
    :param default: its default.
    :param unit: its unit (``"1"``: dimensionless; ``""``: not a quantity).
    :param meaning: one line, markdown with reST roles; ``(*)``-style marks
        refer to :data:`FOOTNOTES`.
    :param check: ``(name, value) -> normalized value``, ``ValueError`` if bad.
    """

    name: str
    type: str
    default: Any
    unit: str
    meaning: str
    check: Check = field(repr=False, compare=False)


def setting(default: Any, unit: str, meaning: str, check: Check) -> Any:
    """A configuration field: its default and, as metadata, its unit, meaning and check.

    :param default: the default (immutable: the configurations are frozen).
    :param unit: the unit (``"1"``: dimensionless; ``""``: not a quantity).
    :param meaning: one line for the Arguments tables.
    :param check: ``(keyword, value) -> normalized value``.
    """
    return field(default=default, metadata={"unit": unit, "meaning": meaning, "check": check})


def nested(cls: type) -> Any:
    """A configuration field holding another configuration (defaults: ``cls()``).

    :param cls: the inner configuration class; its keywords carry its ``KEYWORD_PREFIX``.
    """
    return field(default_factory=cls, metadata={"nested": cls})


def _type_name(annotation: Any) -> str:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    text = text or str(annotation)
    return text.replace("tuple[float, float]", "(float, float)").replace(" | ", " or ")


def _walk(cls: type) -> Iterator[tuple[str, tuple[str, ...], dataclasses.Field]]:
    """``(keyword, attribute path, field)`` of every leaf field of a configuration class."""
    prefix = getattr(cls, "KEYWORD_PREFIX", "")
    for f in dataclasses.fields(cls):
        inner = f.metadata.get("nested")
        if inner is not None:
            for key, path, g in _walk(inner):
                yield key, (f.name, *path), g
        else:
            yield prefix + f.name, (f.name,), f


def _check_fields(config: Any) -> None:
    """Check and normalize a frozen configuration's fields in place (``__post_init__``)."""
    prefix = getattr(config, "KEYWORD_PREFIX", "")
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        inner = f.metadata.get("nested")
        if inner is not None:
            if not isinstance(value, inner):
                raise _bad(f.name, f"a {inner.__name__}", value)
            continue
        object.__setattr__(config, f.name, f.metadata["check"](prefix + f.name, value))


class _Keywords:
    """The flat keywords of a configuration class (mixed into the configurations)."""

    KEYWORD_PREFIX: ClassVar[str] = ""

    @classmethod
    def from_keywords(cls, keywords: Mapping[str, Any]) -> Any:
        """The configuration of flat keywords (:func:`controller_keys`); others: defaults.

        :param keywords: flat keyword -> value (``{"reflex_threshold": 1.6}``).
        :raises TypeError: a keyword that is not the configuration's.
        :raises ValueError: a bad value (its check's message).
        """
        keys = controller_keys(cls)
        for name in keywords:
            if name not in keys:
                raise TypeError(_unknown_message(cls.__name__, name, keys))
        values: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            inner = f.metadata.get("nested")
            if inner is not None:
                mine = controller_keys(inner)
                inner_kw = {k: keywords[k] for k in mine if k in keywords}
                values[f.name] = inner.from_keywords(inner_kw)
            elif cls.KEYWORD_PREFIX + f.name in keywords:
                values[f.name] = keywords[cls.KEYWORD_PREFIX + f.name]
        return cls(**values)

    def keywords(self) -> dict[str, Any]:
        """The configuration as flat keywords (those :meth:`from_keywords` takes)."""
        out = {}
        for key, path, _ in _walk(type(self)):
            value: Any = self
            for name in path:
                value = getattr(value, name)
            out[key] = value
        return out


@dataclass(frozen=True)
class StrideReflexConfig(_Keywords):
    """The stride reflex (:mod:`nao_walk_env.stride_reflex`), beyond the paper; off by default.

    Its env keywords are ``reflex_<field>``. A landing window needs the reflex
    on (``threshold > 0``): it is one of the reflex's triggers.
    """

    KEYWORD_PREFIX: ClassVar[str] = "reflex_"

    threshold: float = setting(
        0.0, "rad^2/s^2", "yaw-rate energy firing the stride reflex; 0: off (*)", non_negative
    )
    stride: float = setting(0.03, "m", "stride cap once the reflex fired (*)", non_negative)
    tau: float = setting(0.6, "s", "time constant of the reflex's yaw-rate energy (*)", positive)
    landing_window: tuple[float, float] | None = setting(
        None, "rad", "``(low, high)``; a landing outside fires the reflex (*)", phase_window
    )
    landing_after: float = setting(
        1.0, "s", "landings before this time do not fire the reflex (*)", non_negative
    )

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.landing_window is not None and not self.on:
            raise ValueError(
                "reflex_landing_window is a trigger of the stride reflex: "
                "it needs reflex_threshold > 0"
            )

    @property
    def on(self) -> bool:
        """Whether the reflex is on (``threshold > 0``)."""
        return self.threshold > 0.0


@dataclass(frozen=True)
class ControllerConfig(_Keywords):
    """How :class:`~nao_walk_env.controller.CPGController` runs a gait (beyond its 17 parameters).

    The defaults are the paper's controller; the fields marked (*) in the
    Arguments tables are extensions beyond the paper, each off by default
    (then the paper's controller, bit for bit). Checked at construction: one
    ``ValueError`` naming the keyword, what it allows and the value given.
    ``ControllerConfig.from_keywords({"reflex_threshold": 1.6})`` builds one
    from the envs' flat keywords; :meth:`keywords` gives them back.
    """

    stride_update: bool = setting(True, "", "eq. (7) on (the paper's first ablation)", flag)
    touch_feedback: bool = setting(True, "", "eq. (2) touch reset on (the second ablation)", flag)
    stance_profile: str = setting(
        "cosine",
        "",
        '``"cosine"``: eq. (3); ``"linear"``: even support speed (*)',
        one_of(*STANCE_PROFILES),
    )
    heading_gain: float = setting(
        0.0, "rad/rad", "hip yaw-pitch per rad of gyro-integrated heading (*)", non_negative
    )
    ankle_gain: float = setting(
        0.0, "rad/rad", "support-ankle correction per rad of torso tilt (*)", non_negative
    )
    reflex: StrideReflexConfig = nested(StrideReflexConfig)
    target_lookahead: float = setting(
        0.0, "cycles", "targets extrapolated this far ahead, for late commands (*)", non_negative
    )

    def __post_init__(self) -> None:
        _check_fields(self)


def controller_keys(config: type | None = None) -> tuple[str, ...]:
    """The flat env keywords of a controller configuration class, in order.

    :param config: the class (None: :class:`ControllerConfig`).
    """
    return tuple(key for key, _, _ in _walk(config or ControllerConfig))


def controller_specs(config: type | None = None) -> tuple[Spec, ...]:
    """The :class:`Spec` rows of a controller configuration class's fields.

    :param config: the class (None: :class:`ControllerConfig`).
    """
    return tuple(
        Spec(
            key,
            _type_name(f.type),
            f.default,
            f.metadata["unit"],
            f.metadata["meaning"],
            f.metadata["check"],
        )
        for key, _, f in _walk(config or ControllerConfig)
    )


#: The preset keyword, resolved before the others (:mod:`nao_walk_env.presets`).
PRESET_SPEC = Spec(
    "preset",
    "str or None",
    None,
    "",
    "a preset name (:mod:`nao_walk_env.presets`), overridden by given keywords",
    preset,
)

_PHYSICS = (
    Spec(
        "engine",
        "str",
        DEFAULT_ENGINE,
        "",
        '``"pybullet"``, ``"mujoco"`` or ``"ode"`` (SimSpark\'s physics)',
        engine,
    ),
    Spec(
        "trial_seconds",
        "float",
        10.0,
        "s",
        "simulated length of a trial (of an episode)",
        positive,
    ),
    Spec(
        "control_dt",
        "float",
        0.02,
        "s",
        "control cycle (the residual env's step; SimSpark: 20 ms)",
        positive,
    ),
    Spec(
        "physics_substeps",
        "int or None",
        None,
        "1",
        "physics steps per cycle; None: the engine's (4; ``ode``: 1)",
        count_or_none(1),
    ),
    Spec(
        "solver_iterations",
        "int",
        50,
        "1",
        "constraint solver iterations (MuJoCo: Newton's cap)",
        count(1),
    ),
    Spec(
        "torque_limit",
        "float",
        DEFAULT_TORQUE_LIMIT,
        "N m",
        "maximal motor torque of every joint",
        positive,
    ),
    Spec(
        "friction",
        "float or None",
        None,
        "1",
        "foot-ground friction; None: the engine's (1.0; ``ode``: infinite)",
        positive_or_none,
    ),
    Spec(
        "engine_settings",
        "dict or None",
        None,
        "",
        "the engine's calibration settings (its binding's ``SETTINGS``)",
        settings_or_none,
    ),
    Spec(
        "foot",
        "str",
        "2012",
        "",
        '``"2012"``: today\'s 2 cm foot; ``"2008"``: the paper\'s era\'s 3 cm',
        one_of("2012", "2008"),
    ),
)

_RANGE = "(float, float) or None"
_RESETS = (
    Spec(
        "reset_noise",
        "float",
        0.01,
        "rad",
        "joint angle noise at reset (uniform half-width)",
        non_negative,
    ),
    Spec(
        "terrain",
        "str",
        "flat",
        "",
        '``"flat"`` or ``"rough"`` (heightfield)',
        one_of("flat", "rough"),
    ),
    Spec(
        "terrain_amplitude",
        "float",
        0.02,
        "m",
        "height range of the rough terrain (0.05 m cells)",
        non_negative,
    ),
    Spec(
        "terrain_seed",
        "int or None",
        None,
        "",
        "None: a new rough floor per reset; an int: one fixed floor",
        int_or_none,
    ),
    Spec(
        "rough_fraction",
        "float",
        1.0,
        "1",
        "share of resets on a rough floor, the others flat (**)",
        fraction,
    ),
    Spec(
        "push_impulse",
        "float",
        0.0,
        "N s",
        "size of each push (horizontal, random direction)",
        non_negative,
    ),
    Spec(
        "push_count",
        "int",
        0,
        "1",
        "pushes per trial, at uniform random times after 1 s",
        count(0),
    ),
    Spec(
        "randomize_friction",
        _RANGE,
        None,
        "1",
        "``(low, high)`` friction drawn per reset",
        positive_range,
    ),
    Spec(
        "randomize_torque",
        _RANGE,
        None,
        "N m",
        "``(low, high)`` torque limit drawn per reset",
        positive_range,
    ),
    Spec(
        "randomize_mass",
        _RANGE,
        None,
        "1",
        "``(low, high)`` scale of each body's mass per reset",
        positive_range,
    ),
)

_REWARD = (
    Spec("c1", "float", 1.0, "1", "weight of the sideways drift", non_negative),
    Spec("c2", "float", 0.1, "m/rad", "weight of the roll-rate integral", non_negative),
    Spec(
        "fall_penalty",
        "float",
        0.0,
        "m",
        "subtracted from the reward of a fall (not in the paper)",
        non_negative,
    ),
    Spec(
        "fall_height",
        "float",
        0.20,
        "m",
        "torso centre height below which the robot has fallen",
        non_negative,
    ),
    Spec(
        "fall_tilt",
        "float",
        0.8,
        "rad",
        "torso tilt beyond which the robot has fallen",
        non_negative,
    ),
)

_OUTPUT = (
    Spec(
        "info_wall_time",
        "bool",
        False,
        "",
        "report ``wall_time_s`` (opt-in: the one non-deterministic entry)",
        flag,
    ),
    Spec(
        "render_mode",
        "str or None",
        None,
        "",
        '``"rgb_array"``, ``"rgb_array_list"`` (25 fps) or ``"human"``',
        one_of(None, *RENDER_MODES),
    ),
    Spec("render_width", "int", 320, "px", "frame width", count(1)),
    Spec("render_height", "int", 240, "px", "frame height", count(1)),
)


def env_specs(config: type | None = None) -> tuple[Spec, ...]:
    """The keywords of ``NaoWalk-v0``/``-v1`` (without ``preset``) for a controller configuration.

    In the Arguments tables' order: engine and physics, the controller, the
    reset distribution (terrain, pushes, randomization), the reward and fall
    rules, output and rendering.

    :param config: the controller's configuration class (None: :class:`ControllerConfig`).
    """
    return _PHYSICS + controller_specs(config) + _RESETS + _REWARD + _OUTPUT


#: The keywords of ``NaoWalk-v0``/``-v1`` (and of the residual envs, after theirs).
ENV_SPECS: tuple[Spec, ...] = env_specs()

#: The residual envs' own keywords, before :data:`ENV_SPECS`.
RESIDUAL_SPECS: tuple[Spec, ...] = (
    Spec(
        "residual_scale",
        "float",
        1.0,
        "1",
        "multiplies every channel's scale (0 makes the policy powerless)",
        non_negative,
    ),
    Spec(
        "base_gait",
        "str or 17 floats",
        "default",
        "",
        "a :data:`~nao_walk_env.GAITS` name (per version) or a 17-vector",
        gait,
    ),
    Spec(
        "residual_after_reflex",
        "bool",
        False,
        "",
        "the action acts only after the stride reflex fired (***)",
        flag,
    ),
)

#: The notes the meanings refer to with ``(*)``, ``(**)``, ``(***)``.
FOOTNOTES: dict[str, str] = {
    "(*)": (
        "Controller extensions beyond the paper, off by default (then the paper's "
        "controller, bit for bit): :mod:`nao_walk_env.stance_profile`, "
        ":mod:`nao_walk_env.heading`, :mod:`nao_walk_env.ankle`, "
        ":mod:`nao_walk_env.stride_reflex`, :mod:`nao_walk_env.lookahead` "
        "(:class:`~nao_walk_env.config.ControllerConfig`). "
        "With the reflex on, the trial's summary in ``info`` also holds "
        "``reflex_fired``, ``reflex_time_s`` (when it fired; 0.0 if it did not) and "
        "``reflex_peak_energy`` (the largest yaw-rate energy of the trial, "
        "rad^2/s^2); with ``reflex_landing_window`` also ``reflex_by_landing`` "
        "(whether a landing, not the yaw-rate energy, fired it) and "
        "``reflex_landing_range_rad`` (the lowest and highest landing offsets that "
        "counted without firing it, or None)."
    ),
    "(**)": (
        'Only with the per-reset rough floors (``terrain="rough"``, '
        '``terrain_seed=None``): see "Rough terrain" in :mod:`nao_walk_env.nao_walk_v0`.'
    ),
    "(***)": (
        "Needs ``reflex_threshold`` > 0. Until the reflex fires, every cycle is the "
        "base gait's (the action is checked, then ignored), so wherever the reflex "
        "does not fire (on flat ground, by design) the episode is the base gait's "
        "trial bit for bit whatever the policy does: a policy trained this way is "
        "a rough-floor specialist that the reflex switches on."
    ),
}


# -- resolving an env's keywords -------------------------------------------------------


def _unknown_message(owner: str, name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=3)
    hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
    return f"{owner} got an unexpected keyword argument {name!r}{hint}"


def check_combinations(keywords: Mapping[str, Any]) -> None:
    """The rules between keywords (each keyword alone is checked by its :class:`Spec`).

    :raises ValueError: ``rough_fraction < 1`` without per-reset rough floors;
        ``residual_after_reflex`` without the reflex; pushes in a trial that
        ends before the first second, after which they come.
    """
    if keywords.get("rough_fraction", 1.0) < 1.0 and (
        keywords["terrain"] != "rough" or keywords["terrain_seed"] is not None
    ):
        raise ValueError(
            "rough_fraction < 1 mixes flat resets into the per-reset rough floors: "
            "it needs terrain='rough' and terrain_seed=None"
        )
    if keywords.get("residual_after_reflex") and not keywords["reflex_threshold"] > 0:
        raise ValueError("residual_after_reflex needs the stride reflex (reflex_threshold > 0)")
    if keywords.get("push_count") and keywords["push_impulse"] > 0:
        dt = keywords["control_dt"]
        if max(1, round(keywords["trial_seconds"] / dt)) <= int(1.0 / dt):
            raise ValueError(
                "push_count > 0 needs a trial longer than 1 s (pushes come after the first "
                f"second), got trial_seconds={keywords['trial_seconds']!r}"
            )


def resolve_keywords(
    specs: Sequence[Spec], preset_name: str | None, given: Mapping[str, Any], owner: str = "env"
) -> dict[str, Any]:
    """Every keyword of ``specs``: the given value, else the preset's, else the default; checked.

    :param specs: the env's keywords (:data:`ENV_SPECS`, :data:`RESIDUAL_SPECS`).
    :param preset_name: None or a name of :data:`~nao_walk_env.presets.PRESETS`.
    :param given: the keywords passed.
    :param owner: the env's name, for the unknown-keyword error.
    :return: name -> normalized value, in ``specs``' order.
    :raises TypeError: a keyword not in ``specs`` (the message suggests close ones).
    :raises ValueError: a bad value or preset (the message names the keyword
        and what it allows).
    """
    merged = {**({} if preset_name is None else preset_keywords(preset_name)), **given}
    names = [s.name for s in specs]
    for name in merged:
        if name not in names:
            raise TypeError(_unknown_message(owner, name, names))
    out = {s.name: s.check(s.name, merged.get(s.name, s.default)) for s in specs}
    if "engine" in out:  # None means the engine's own (nao_walk_env.sim.ENGINE_DEFAULTS)
        for name, value in ENGINE_DEFAULTS[out["engine"]].items():
            if name in out and out[name] is None:
                out[name] = value
    check_combinations(out)
    return out


def signature(specs: Sequence[Spec]) -> inspect.Signature:
    """The keyword-only signature of an env with these keywords (``preset`` first).

    :param specs: the env's keywords (its ``keyword_specs``).
    """
    return inspect.Signature(
        [
            inspect.Parameter(s.name, inspect.Parameter.KEYWORD_ONLY, default=s.default)
            for s in (PRESET_SPEC, *specs)
        ]
    )
