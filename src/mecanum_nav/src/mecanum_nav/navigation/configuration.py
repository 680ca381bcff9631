"""The mpc_dcbf node's controller settings, from its options (ROS-free): the scenario's, or the
file ``controller_config`` with the mapping ``controller`` over it, then ``controller_overrides``;
every error a ParameterError naming the parameter (and the field), the value and the range."""
import os
import re

import yaml

from mecanum_common.settings import ParameterError
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.scenario import scenario_parameter


def controller_parameter_error(parameter, value, error, namespace):
    """ParameterError for a ControllerSettings ValueError, naming the field when the message
    starts with one that ``value`` (a mapping of fields) sets."""
    text = str(error)
    match = re.match(r'(?:unknown controller setting\(s\) \[\')?([A-Za-z_]\w*)', text)
    if isinstance(value, dict) and match and match.group(1) in value:
        field = match.group(1)
        return ParameterError('%s.%s' % (parameter, field), value[field],
                              'a valid ControllerSettings value (%s)' % text, namespace)
    return ParameterError(parameter, value, 'valid ControllerSettings fields (%s)' % text,
                          namespace)


def controller_settings(options, namespace=''):
    """ControllerSettings: the scenario's (file block over the defaults), else the file
    ``controller_config`` (e.g. config/controller.yaml) with the mapping ``controller`` over it,
    then ``controller_overrides``; validated by the core. Raises ParameterError."""
    scenario = None
    if options.scenario:
        scenario = scenario_parameter(options.scenario, namespace)
        settings = scenario.controller
    else:
        block = {}
        if options.controller_config:
            # read here, not through the parameter server: YAML nulls (e.g. cbf_horizon: null)
            # cannot travel over XML-RPC
            try:
                with open(os.path.expanduser(options.controller_config)) as stream:
                    block = yaml.safe_load(stream) or {}
            except (OSError, yaml.YAMLError) as error:
                raise ParameterError('controller_config', options.controller_config,
                                     'a readable YAML file (cannot read: %s)' % error, namespace)
            if not isinstance(block, dict):
                raise ParameterError('controller_config', options.controller_config,
                                     'a YAML file holding a mapping of ControllerSettings fields',
                                     namespace)
        block = dict(block, **options.controller)
        try:
            settings = ControllerSettings.from_dict(block)
        except (TypeError, ValueError) as error:
            raise controller_parameter_error('controller', block, error, namespace)
    if options.controller_overrides:
        try:
            settings = settings.replace(**options.controller_overrides)
        except (TypeError, ValueError) as error:
            raise controller_parameter_error('controller_overrides',
                                             options.controller_overrides, error, namespace)
    try:
        settings.validate()
    except ValueError as error:
        raise controller_parameter_error('controller_overrides' if options.controller_overrides
                                         else 'controller', options.controller_overrides or
                                         options.controller, error, namespace)
    return settings, scenario



def goal_tolerance_m(options, scenario, explicit):
    """The navigator's goal tolerance [m]: a scenario's own when larger than the node's, unless
    ``~goal_tolerance_m`` was set ``explicit``-ly; None = the node's setting."""
    if scenario is None or explicit:
        return None
    return max(scenario.goal_tolerance_m, options.goal_tolerance_m)


__all__ = ['controller_parameter_error', 'controller_settings', 'goal_tolerance_m']
