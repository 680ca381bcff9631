"""The robot's hedgehogs as plain data: address and mounting point in base_link, and the parser of the
``robot_hedgehogs`` parameter shared by the bridge and the simulator."""
import math
from dataclasses import dataclass
from typing import List, Sequence


@dataclass
class RobotHedgehog:
    """One hedgehog on the robot: its address and where it is mounted in base_link [m]."""
    address: int
    offset_x_m: float = 0.0   # mounting point in base_link
    offset_y_m: float = 0.0



def parse_robot_hedgehogs(value: Sequence) -> List[RobotHedgehog]:
    """Parses the ``robot_hedgehogs`` parameter: a list of {address, offset_x_m, offset_y_m}.

    Raises ValueError naming the offending entry.
    """
    if not isinstance(value, (list, tuple)) or not value:
        raise ValueError('robot_hedgehogs must be a non-empty list of {address, offset_x_m, '
                         'offset_y_m}, got %r' % (value,))
    result = []
    for i, item in enumerate(value):
        if not isinstance(item, dict) or 'address' not in item:
            raise ValueError('robot_hedgehogs[%d] must be a dict with key address (and optional '
                             'offset_x_m, offset_y_m), got %r' % (i, item))
        unknown = set(item) - {'address', 'offset_x_m', 'offset_y_m'}
        if unknown:
            raise ValueError('robot_hedgehogs[%d] has unknown keys %s' % (i, sorted(unknown)))
        try:
            address = int(item['address'])
            ox = float(item.get('offset_x_m', 0.0))
            oy = float(item.get('offset_y_m', 0.0))
        except (TypeError, ValueError):
            raise ValueError('robot_hedgehogs[%d] has non-numeric values: %r' % (i, item))
        if not 1 <= address <= 255:
            raise ValueError('robot_hedgehogs[%d].address = %r, accepted range 1 .. 255'
                             % (i, address))
        if not (math.isfinite(ox) and math.isfinite(oy) and abs(ox) <= 2.0 and abs(oy) <= 2.0):
            raise ValueError('robot_hedgehogs[%d] offsets (%r, %r) m, accepted range -2 .. 2 m'
                             % (i, ox, oy))
        result.append(RobotHedgehog(address, ox, oy))
    if len({h.address for h in result}) != len(result):
        raise ValueError('robot_hedgehogs addresses must be distinct, got %r'
                         % [h.address for h in result])
    return result
