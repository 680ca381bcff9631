"""Unit tests of the node-settings pattern: defaults from YAML, conversion, ranges, unknown keys."""
import dataclasses
import os
from typing import List, Optional

import pytest

from mecanum_common.settings import (NodeSettings, ParameterError, PARAMETER_EXIT_CODE,
                                     describe_range, load_defaults, setting)

HERE = os.path.dirname(os.path.abspath(__file__))


@dataclasses.dataclass
class DemoSettings(NodeSettings):
    DEFAULTS = (('mecanum_common', 'test/fixture_pkg/config/demo.yaml'),)
    timeout_s: float = setting('s', 'stop after this long', low=0.0, high=10.0, low_open=True)
    retries: int = setting('-', 'attempts', low=1, high=5)
    enabled: bool = setting(doc='switch')
    mode: str = setting(doc='how', choices=('fast', 'safe'))
    gains: List[float] = setting('-', 'three gains', length=3, low=0.0)
    horizon: Optional[int] = setting('steps', 'null = all', low=1)

    def check(self, namespace=''):
        if self.mode == 'fast' and self.timeout_s > 1.0:
            raise ParameterError('timeout_s', self.timeout_s, '<= 1 s when mode is fast', namespace)


def test_defaults_come_from_the_yaml():
    s = DemoSettings.from_dict({})
    assert (s.timeout_s, s.retries, s.enabled, s.mode, s.gains, s.horizon) == \
        (0.5, 3, True, 'safe', [1.0, 2.0, 3.0], None)
    assert isinstance(s.timeout_s, float) and isinstance(s.gains[0], float)


def test_values_override_defaults_and_ints_become_floats():
    s = DemoSettings.from_dict({'timeout_s': 2, 'horizon': 7})
    assert s.timeout_s == 2.0 and isinstance(s.timeout_s, float) and s.horizon == 7


@pytest.mark.parametrize('name, value, accepted', [
    ('timeout_s', 0.0, 'accepted a finite number in (0, 10] s'),
    ('timeout_s', 10.5, 'accepted a finite number in (0, 10] s'),
    ('timeout_s', 'long', 'accepted a finite number in (0, 10] s'),
    ('timeout_s', float('nan'), 'accepted a finite number in (0, 10] s'),
    ('timeout_s', True, 'accepted a finite number'),
    ('retries', 2.5, 'accepted an integer in [1, 5]'),
    ('retries', 0, 'accepted an integer in [1, 5]'),
    ('enabled', 1, 'accepted true or false'),
    ('mode', 'slow', 'accepted one of fast, safe'),
    ('gains', [1.0, 2.0], 'accepted 3 values, each a list in [0, inf)'),
    ('gains', [1.0, -2.0, 3.0], 'accepted 3 values'),
    ('horizon', 0, 'accepted an integer in [1, inf)'),
])
def test_bad_values_name_parameter_value_and_range(name, value, accepted):
    with pytest.raises(ParameterError) as info:
        DemoSettings.from_dict({name: value}, namespace='/demo/')
    text = str(info.value)
    assert text.startswith('parameter /demo/%s = %r is invalid: ' % (name, value))
    assert accepted in text
    assert info.value.name == name


def test_unknown_keys_are_rejected_with_the_known_ones_listed():
    with pytest.raises(ParameterError) as info:
        DemoSettings.from_dict({'timeout': 1.0}, namespace='/demo/')
    assert 'parameter /demo/timeout = 1.0 is invalid: accepted no such parameter' in str(info.value)
    assert 'timeout_s' in str(info.value)


def test_cross_parameter_check_runs_after_conversion():
    with pytest.raises(ParameterError, match='<= 1 s when mode is fast'):
        DemoSettings.from_dict({'mode': 'fast', 'timeout_s': 2.0})
    assert DemoSettings.from_dict({'mode': 'fast', 'timeout_s': 1.0}).mode == 'fast'


def test_missing_default_is_an_error_naming_the_yaml(tmp_path):
    @dataclasses.dataclass
    class Partial(NodeSettings):
        DEFAULTS = (('mecanum_common', 'test/fixture_pkg/config/demo.yaml'),)
        not_in_yaml: float = setting('m')
    with pytest.raises(ParameterError, match='required, no default in test/fixture_pkg'):
        Partial.from_dict({})
    assert Partial.from_dict({'not_in_yaml': 1}).not_in_yaml == 1.0


def test_describe_range_text():
    assert describe_range(dict(low=0.0, high=None, unit='m'), 'a number') == 'a number in [0, inf) m'
    assert describe_range(dict(accepted='each +1 or -1')) == 'each +1 or -1'
    assert describe_range(dict(low=0.0, high=10.0, low_open=True, unit='s')) == '(0, 10] s'
    assert describe_range(dict(choices=('fast', 'safe'))) == 'one of fast, safe'


def test_later_yaml_files_win(tmp_path):
    merged = load_defaults((('mecanum_common', 'test/fixture_pkg/config/demo.yaml'),
                            ('mecanum_common', 'test/fixture_pkg/config/override.yaml')),
                           near=__file__)
    assert merged['retries'] == 4 and merged['timeout_s'] == 0.5


def test_exit_code_is_the_stacks_one():
    assert PARAMETER_EXIT_CODE == 2


def test_diagnostic_period_is_never_an_unknown_key():
    """make_updater writes ~diagnostic_period; a respawned node must still start."""
    assert DemoSettings.from_dict({'diagnostic_period': 2.0}).retries == 3
