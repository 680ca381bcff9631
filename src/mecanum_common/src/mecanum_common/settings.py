"""Node settings: one dataclass per node declares every parameter once, with its type, unit, accepted
range and meaning; the package's config YAML holds every default (the single source of defaults).

    @dataclass
    class BaseNodeSettings(NodeSettings):
        DEFAULTS = (('mecanum_base', 'config/base.yaml'),)
        cmd_vel_timeout: float = setting('s', 'stop the wheels after this long without /cmd_vel',
                                         low=0.0, high=10.0, low_open=True)

    settings = BaseNodeSettings.from_dict(rospy.get_param('~'), namespace='/base_node/')

``from_dict`` rejects unknown keys, fills missing keys from the YAML files, converts and checks each
value and raises one error type, :class:`ParameterError`, whose message names the parameter, the
value and the accepted range. A node that gets one exits with :data:`PARAMETER_EXIT_CODE`
(``mecanum_common.ros.node.read_settings`` does both). No rospy here: the nodes' settings are
testable in plain pytest.
"""
import dataclasses
import math
import os
import typing
from dataclasses import MISSING, field

import yaml

PARAMETER_EXIT_CODE = 2
"""Exit code of every node of the stack that stops on a bad parameter."""

LIBRARY_KEYS = ('diagnostic_period',)
"""Private parameters every node has that a library reads itself (diagnostic_updater's period):
never rejected as unknown."""


class ParameterError(ValueError):
    """A parameter failed validation. ``str()`` names the parameter, the value and what is accepted."""

    def __init__(self, name, value, accepted, namespace=''):
        self.name = name
        self.value = value
        self.accepted = accepted
        super().__init__('parameter %s%s = %r is invalid: accepted %s'
                         % (namespace, name, value, accepted))


def setting(unit='', doc='', low=None, high=None, low_open=False, high_open=False, choices=None,
            length=None, accepted=None, check=None, ros_only=False):
    """A dataclass field of a node's settings. The default lives in the YAML (``DEFAULTS``).

    unit: SI unit or '' / '-' for none; low/high (+ *_open) bound numbers and every number of a
    list; choices: allowed values (strings, or numbers); length: exact list length; check: a
    predicate for anything else, described by ``accepted``.
    """
    meta = dict(unit=unit, doc=doc, low=low, high=high, low_open=low_open, high_open=high_open,
                choices=tuple(choices) if choices is not None else None, length=length,
                accepted=accepted, check=check, ros_only=ros_only)
    return field(default=MISSING, metadata=meta)


def describe_range(meta, kind=''):
    """Human text of what a field accepts, as used in the error messages and README tables."""
    if meta.get('accepted'):
        return meta['accepted']
    if meta.get('choices') is not None:
        return 'one of %s' % ', '.join(str(c) for c in meta['choices'])
    low, high = meta.get('low'), meta.get('high')
    if low is None and high is None:
        text = kind
    else:
        text = '%s%s, %s%s' % ('(' if meta.get('low_open') or low is None else '[',
                               '-inf' if low is None else '%g' % low,
                               'inf' if high is None else '%g' % high,
                               ')' if meta.get('high_open') or high is None else ']')
        text = '%s in %s' % (kind, text) if kind else text
    if meta.get('length') is not None:
        text = '%d values, each %s' % (meta['length'], text or 'any')
    unit = meta.get('unit')
    return '%s %s' % (text, unit) if unit and unit != '-' and text else text


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _in_range(value, meta):
    low, high = meta.get('low'), meta.get('high')
    if low is not None and (value <= low if meta.get('low_open') else value < low):
        return False
    if high is not None and (value >= high if meta.get('high_open') else value > high):
        return False
    return True


def _base_type(annotation):
    """(type, optional) of a field annotation: float, int, bool, str, list, dict."""
    origin = getattr(annotation, '__origin__', None)
    if origin is typing.Union:
        args = [a for a in annotation.__args__ if a is not type(None)]
        return _base_type(args[0])[0], True
    if origin in (list, typing.List, tuple, typing.Tuple):
        return list, False
    if origin in (dict, typing.Dict):
        return dict, False
    if annotation in (tuple,):
        return list, False
    return annotation, False


def convert(name, value, annotation, meta, namespace=''):
    """Check and convert one raw parameter value; raises ParameterError."""
    kind, optional = _base_type(annotation)
    accepted_kind = {float: 'a finite number', int: 'an integer', bool: 'true or false',
                     str: 'a string', list: 'a list', dict: 'a mapping'}.get(kind, str(kind))

    def fail():
        raise ParameterError(name, value, describe_range(meta, accepted_kind), namespace)

    if value is None:
        if optional:
            return None
        fail()
    if kind is float:
        if not _is_number(value) or not math.isfinite(value) or not _in_range(value, meta):
            fail()
        value = float(value)
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int) or not _in_range(value, meta):
            fail()
    elif kind is bool:
        if not isinstance(value, bool):
            fail()
    elif kind is str:
        if not isinstance(value, str):
            fail()
    elif kind is list:
        if not isinstance(value, (list, tuple)):
            fail()
        value = list(value)
        if meta.get('length') is not None and len(value) != meta['length']:
            fail()
        if meta.get('low') is not None or meta.get('high') is not None:
            if not all(_is_number(v) and math.isfinite(v) and _in_range(v, meta) for v in value):
                fail()
    elif kind is dict:
        if not isinstance(value, dict):
            fail()
        value = dict(value)
    if meta.get('choices') is not None:
        items = value if kind is list else [value]
        if not all(v in meta['choices'] for v in items):
            fail()
    if meta.get('check') is not None and not meta['check'](value):
        fail()
    return value


def _package_root(module_file):
    here = os.path.dirname(os.path.abspath(module_file))
    while here != os.path.dirname(here):
        if os.path.isfile(os.path.join(here, 'package.xml')):
            return here
        here = os.path.dirname(here)
    return None


def package_file(package, relative, near=None):
    """Path of a file of a catkin package: found next to the source tree of ``near`` (a module
    file of that package), else through rospkg (installed packages)."""
    root = _package_root(near) if near else None
    if root is not None and os.path.basename(root) == package:
        candidate = os.path.join(root, relative)
        if os.path.isfile(candidate):
            return candidate
    import rospkg
    return os.path.join(rospkg.RosPack().get_path(package), relative)


_DEFAULTS_CACHE = {}


def load_defaults(files, near=None):
    """Merged mapping of the YAML files ``((package, relative path), ...)``, later files winning."""
    merged = {}
    for package, relative in files:
        path = package_file(package, relative, near)
        if path not in _DEFAULTS_CACHE:
            with open(path) as stream:
                data = yaml.safe_load(stream) or {}
            if not isinstance(data, dict):
                raise ValueError('%s: expected a mapping of parameters' % path)
            _DEFAULTS_CACHE[path] = data
        merged.update(_DEFAULTS_CACHE[path])
    return merged


class NodeSettings:
    """Base of the per-node settings dataclasses (see the module docstring)."""

    DEFAULTS = ()
    """((package, path relative to the package), ...): YAML files holding every default."""
    IGNORED_KEYS = ()
    """Private parameters read by something else (e.g. a library's own keys); never rejected."""

    @classmethod
    def fields(cls):
        return [f for f in dataclasses.fields(cls) if f.init]

    @classmethod
    def defaults(cls):
        import sys
        module = sys.modules.get(cls.__module__)
        near = getattr(module, '__file__', None)
        return load_defaults(cls.DEFAULTS, near)

    @classmethod
    def from_dict(cls, values=None, namespace=''):
        """Settings from a parameter mapping (e.g. ``rospy.get_param('~')``) over the YAML defaults.

        Unknown keys and missing required values raise ParameterError; so does a failed check().
        """
        values = dict(values or {})
        known = {f.name for f in cls.fields()}
        unknown = sorted(set(values) - known - set(cls.IGNORED_KEYS) - set(LIBRARY_KEYS))
        if unknown:
            raise ParameterError(unknown[0], values[unknown[0]],
                                 'no such parameter (known: %s)' % ', '.join(sorted(known)),
                                 namespace)
        defaults = cls.defaults()
        hints = typing.get_type_hints(cls)
        kwargs = {}
        for f in cls.fields():
            if f.name in values:
                raw = values[f.name]
            elif f.name in defaults:
                raw = defaults[f.name]
            elif f.default is not MISSING:
                raw = f.default
            else:
                raise ParameterError(f.name, None, 'a value (required, no default in %s)' % (
                    ', '.join(p for _, p in cls.DEFAULTS) or 'the settings'), namespace)
            kwargs[f.name] = convert(f.name, raw, hints[f.name], f.metadata, namespace)
        settings = cls(**kwargs)
        settings.check(namespace)
        return settings

    def check(self, namespace=''):
        """Cross-parameter rules of the node; raise ParameterError. Default: none."""


__all__ = ['NodeSettings', 'ParameterError', 'PARAMETER_EXIT_CODE', 'LIBRARY_KEYS', 'setting',
           'convert', 'describe_range', 'load_defaults', 'package_file']
