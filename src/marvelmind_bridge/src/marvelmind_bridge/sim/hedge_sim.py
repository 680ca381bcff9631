"""Simulated Marvelmind hedgehogs: what the upstream driver would publish, from ground truth.

ROS-free core of the sim_hedgehogs node.

The ultrasonic system time-shares between mobile beacons (TDMA): slots follow each other at the
total update rate and go round-robin to the hedgehogs present, so each of N hedgehogs is measured
at ``total_rate_hz / N``. A slot samples the hedgehog's true point (the robot's base_link pose plus
the mounting offset, or an obstacle's position) at the slot time, adds Gaussian noise, occasionally
an outlier jump, or marks the sample as a dropout (``flags`` bit 0, coordinates stale), stamps it
with the device clock (ms since the device's wake-up, not ROS time, ``flags`` bit 1 set) and
releases it ``latency_s`` later, like a real hedgehog whose fix reaches the host after the
ultrasound flight, processing and transfer.

A fleet shares one Marvelmind system, so one simulator serves every robot: ``robots`` maps each
robot's name to its hedgehogs (default: one robot, name ``''``, with ``config.robot_hedgehogs``),
ground truth arrives per robot (``update_robot(..., robot=name)``) and every hedgehog of every
robot and obstacle takes part in the one TDMA cycle. Each robot's host receives every sample, with
``flags`` bit 6 (other hedgehog) on those not on that robot (:meth:`received_by`).
"""
import math
from dataclasses import dataclass, field, replace
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from marvelmind_bridge.estimation.validation import (FLAG_COORDINATES_UNAVAILABLE, FLAG_OTHER_HEDGEHOG,
                                                     FLAG_TIMESTAMP_MS)
from marvelmind_bridge.hedgehogs import RobotHedgehog  # noqa: F401  (part of SimConfig)


@dataclass
class SimConfig:
    """Every knob of the simulated Marvelmind system (SI units unless stated)."""
    robot_hedgehogs: List[RobotHedgehog] = field(default_factory=lambda: [RobotHedgehog(5)])
    total_rate_hz: float = 16.0          # system update rate shared by all hedgehogs (TDMA)
    latency_s: float = 0.05              # emission -> publication
    noise_enabled: bool = True
    noise_std_m: float = 0.02
    dropouts_enabled: bool = True
    dropout_probability: float = 0.02    # per sample
    outliers_enabled: bool = True
    outlier_probability: float = 0.005   # per sample
    outlier_min_m: float = 0.3
    outlier_max_m: float = 1.0
    seed: int = 0
    device_clock_start_ms: int = 5000    # device clock reading at the first slot
    reboot_at_s: float = 0.0             # robot hedgehogs reboot this long after the first slot
                                         # (device clock restarts); 0 = never
    reboot_clock_start_ms: int = 300     # device clock reading right after the reboot
    hedgehog_height_m: float = 0.25      # z reported for every hedgehog
    pair_angle_enabled: bool = False     # fill hedge_pos_ang.angle from the robot's heading
    pair_angle_offset_deg: float = 0.0   # angle reported when the robot's heading is 0
    mark_other_hedgehogs: bool = True    # flags bit 6 on samples of non-robot hedgehogs
    ground_truth_timeout_s: float = 1.0  # a hedgehog without ground truth for this long is absent

    def validate(self) -> None:
        def check(name, ok, accepted):
            if not ok:
                raise ValueError('%s = %r is invalid; accepted: %s'
                                 % (name, getattr(self, name), accepted))
        check('total_rate_hz', math.isfinite(self.total_rate_hz) and 0.05 <= self.total_rate_hz
              <= 200.0, '0.05 .. 200 Hz')
        check('latency_s', math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 5.0,
              '0 .. 5 s')
        check('noise_std_m', math.isfinite(self.noise_std_m) and 0.0 <= self.noise_std_m <= 1.0,
              '0 .. 1 m')
        for name in ('dropout_probability', 'outlier_probability'):
            value = getattr(self, name)
            check(name, math.isfinite(value) and 0.0 <= value <= 1.0, '0 .. 1')
        check('outlier_min_m', math.isfinite(self.outlier_min_m) and self.outlier_min_m >= 0.0,
              '>= 0 m')
        check('outlier_max_m', math.isfinite(self.outlier_max_m)
              and self.outlier_max_m >= self.outlier_min_m, '>= outlier_min_m')
        check('ground_truth_timeout_s', self.ground_truth_timeout_s > 0.0, '> 0 s')
        check('device_clock_start_ms', 0 <= self.device_clock_start_ms < 2 ** 62, '0 .. 2^62')
        check('reboot_at_s', math.isfinite(self.reboot_at_s) and self.reboot_at_s >= 0.0,
              '>= 0 s (0 = never)')
        check('reboot_clock_start_ms', 0 <= self.reboot_clock_start_ms < 2 ** 62, '0 .. 2^62')
        addresses = [h.address for h in self.robot_hedgehogs]
        check('robot_hedgehogs', len(addresses) >= 1 and len(set(addresses)) == len(addresses)
              and all(1 <= a <= 255 for a in addresses),
              'one or more distinct addresses 1 .. 255')


@dataclass
class SimSample:
    """One driver-style sample: the fields of hedge_pos_ang plus when to publish it."""
    address: int
    timestamp_ms: int
    x_m: float
    y_m: float
    z_m: float
    flags: int
    angle_deg: float
    emit_time_s: float
    measured_time_s: float


@dataclass
class _Truth:
    t: float
    x: float
    y: float
    vx: float
    vy: float
    yaw: float = 0.0
    omega: float = 0.0


class HedgehogSimulator:
    """Feed ground truth with :meth:`update_robot` / :meth:`update_obstacle`, call :meth:`step`.
    ``robots``: name -> that robot's hedgehogs (module docstring); None = one robot ``''`` with
    ``config.robot_hedgehogs``. Raises ValueError for an empty robot or an address used twice."""

    def __init__(self, config: SimConfig = SimConfig(),
                 robots: Optional[Mapping[str, Sequence[RobotHedgehog]]] = None):
        config.validate()
        self.config = config
        if robots is None:
            robots = {'': list(config.robot_hedgehogs)}
        self.robots: Dict[str, List[RobotHedgehog]] = {str(name): list(hedgehogs)
                                                       for name, hedgehogs in robots.items()}
        addresses = [h.address for hedgehogs in self.robots.values() for h in hedgehogs]
        if not self.robots or any(not hedgehogs for hedgehogs in self.robots.values()):
            raise ValueError('robots: every robot needs at least one hedgehog, got %r'
                             % {name: [h.address for h in hs] for name, hs in self.robots.items()})
        if len(set(addresses)) != len(addresses) or not all(1 <= a <= 255 for a in addresses):
            raise ValueError('robots: hedgehog addresses must be distinct and 1 .. 255, got %r'
                             % sorted(addresses))
        self._owner: Dict[int, Tuple[str, RobotHedgehog]] = {
            h.address: (name, h) for name, hedgehogs in self.robots.items() for h in hedgehogs}
        self._rng = np.random.default_rng(config.seed)
        self._robot_truth: Dict[str, _Truth] = {}
        self._obstacles: Dict[int, _Truth] = {}
        self._next_slot_s: Optional[float] = None
        self._first_slot_s: Optional[float] = None
        self._slot_index = 0
        self._pending: List[SimSample] = []
        self._last_reported: Dict[int, Tuple[float, float]] = {}
        self.silent = frozenset()   # obstacle addresses that do not report (set_silent)
        self.counts = {'samples': 0, 'dropouts': 0, 'outliers': 0, 'reboots': 0}
        self.rebooted = False

    def update_robot(self, t: float, x: float, y: float, yaw: float,
                     vx: float, vy: float, omega: float, robot: str = '') -> None:
        """Robot base_link ground truth of the robot named ``robot`` (KeyError for a name not in
        ``robots``); vx, vy are map-frame velocities."""
        if robot not in self.robots:
            raise KeyError('robot %r is not one of %s' % (robot, sorted(self.robots)))
        self._robot_truth[robot] = _Truth(t, x, y, vx, vy, yaw, omega)

    def update_obstacle(self, address: int, t: float, x: float, y: float,
                        vx: float, vy: float) -> None:
        """An obstacle hedgehog's ground truth (map-frame velocities); an address that is a
        robot's hedgehog raises ValueError."""
        if int(address) in self._owner:
            raise ValueError('obstacle address %d is a hedgehog of robot %r'
                             % (int(address), self._owner[int(address)][0]))
        self._obstacles[int(address)] = _Truth(t, x, y, vx, vy)

    def robot_addresses(self, robot: str = '') -> List[int]:
        """The hedgehog addresses of the robot named ``robot``."""
        return [h.address for h in self.robots[robot]]

    def received_by(self, samples: Sequence[SimSample], robot: str = '') -> List[SimSample]:
        """The samples as the host of robot ``robot`` receives them: ``flags`` bit 6 (other
        hedgehog) set on every sample not of its own hedgehogs (when mark_other_hedgehogs),
        cleared on its own."""
        own = set(self.robot_addresses(robot))
        out = []
        for sample in samples:
            flags = sample.flags & ~FLAG_OTHER_HEDGEHOG
            if sample.address not in own and self.config.mark_other_hedgehogs:
                flags |= FLAG_OTHER_HEDGEHOG
            out.append(sample if flags == sample.flags else replace(sample, flags=flags))
        return out

    def set_silent(self, addresses) -> None:
        """These obstacle hedgehogs stop reporting (a flat battery, an occlusion) until the
        next call without them: they leave the TDMA cycle, as a dead hedgehog does."""
        self.silent = frozenset(int(a) for a in addresses)

    def present_addresses(self, t: float) -> List[int]:
        """Hedgehogs taking part in the TDMA cycle at time t, in slot order."""
        timeout = self.config.ground_truth_timeout_s
        present = []
        for name, truth in self._robot_truth.items():
            if t - truth.t <= timeout:
                present += [h.address for h in self.robots[name]]
        present += [a for a, tr in self._obstacles.items()
                    if t - tr.t <= timeout and a not in self.silent]
        return sorted(set(present))

    def step(self, now: float) -> List[SimSample]:
        """Takes the measurements of every slot up to now; returns the samples due by now."""
        period = 1.0 / self.config.total_rate_hz
        if self._next_slot_s is None:
            self._next_slot_s = now
            self._first_slot_s = now
        if now - self._next_slot_s > 10.0:
            # Time jumped (sim restart or a stalled clock): don't flood with old slots.
            self._next_slot_s = now
        while self._next_slot_s <= now:
            self._measure_slot(self._next_slot_s)
            self._slot_index += 1
            self._next_slot_s = self._first_slot_s + self._slot_index * period
        due = [s for s in self._pending if s.emit_time_s <= now]
        self._pending = [s for s in self._pending if s.emit_time_s > now]
        return due

    def _clamped_dt(self, t: float, truth: _Truth) -> float:
        # Negative when a late tick measures a slot older than the newest ground truth: going
        # back along the twist is as right as going forward.
        limit = self.config.ground_truth_timeout_s
        return min(max(t - truth.t, -limit), limit)

    def _truth_point(self, address: int, t: float) -> Optional[Tuple[float, float, float]]:
        """(x, y, yaw) of the hedgehog at t, extrapolated from the latest ground truth."""
        owner = self._owner.get(address)
        if owner is not None:
            name, h = owner
            tr = self._robot_truth.get(name)
            if tr is not None:
                dt = self._clamped_dt(t, tr)
                yaw = tr.yaw + tr.omega * dt
                c, s = math.cos(yaw), math.sin(yaw)
                return (tr.x + tr.vx * dt + c * h.offset_x_m - s * h.offset_y_m,
                        tr.y + tr.vy * dt + s * h.offset_x_m + c * h.offset_y_m, yaw)
            return None
        tr = self._obstacles.get(address)
        if tr is None:
            return None
        dt = self._clamped_dt(t, tr)
        return tr.x + tr.vx * dt, tr.y + tr.vy * dt, 0.0

    def _device_clock_ms(self, t: float, is_robot: bool) -> int:
        """Device timestamp of a slot at t: ms since the first slot from device_clock_start_ms,
        or, for the robot's hedgehogs after their reboot, from reboot_clock_start_ms again."""
        cfg = self.config
        since_start_s = t - self._first_slot_s
        if is_robot and cfg.reboot_at_s > 0.0 and since_start_s >= cfg.reboot_at_s:
            if not self.rebooted:
                self.rebooted = True
                self.counts['reboots'] += 1
            return cfg.reboot_clock_start_ms + int(round((since_start_s - cfg.reboot_at_s)
                                                         * 1000.0))
        return cfg.device_clock_start_ms + int(round(since_start_s * 1000.0))

    def _measure_slot(self, t: float) -> None:
        present = self.present_addresses(t)
        if not present:
            return
        cfg = self.config
        address = present[self._slot_index % len(present)]
        truth = self._truth_point(address, t)
        if truth is None:
            return
        x, y, yaw = truth
        z = cfg.hedgehog_height_m
        is_robot = address in self._owner
        flags = FLAG_TIMESTAMP_MS
        if not is_robot and cfg.mark_other_hedgehogs:
            flags |= FLAG_OTHER_HEDGEHOG
        # Random draws happen in a fixed order per slot so a seed reproduces a run exactly.
        noise = self._rng.normal(0.0, 1.0, 3)
        u_drop, u_out, u_dir, u_mag = self._rng.random(4)
        if cfg.noise_enabled:
            x += noise[0] * cfg.noise_std_m
            y += noise[1] * cfg.noise_std_m
            z += noise[2] * cfg.noise_std_m
        if cfg.outliers_enabled and u_out < cfg.outlier_probability:
            magnitude = cfg.outlier_min_m + u_mag * (cfg.outlier_max_m - cfg.outlier_min_m)
            x += magnitude * math.cos(2.0 * math.pi * u_dir)
            y += magnitude * math.sin(2.0 * math.pi * u_dir)
            self.counts['outliers'] += 1
        if cfg.dropouts_enabled and u_drop < cfg.dropout_probability:
            flags |= FLAG_COORDINATES_UNAVAILABLE
            x, y = self._last_reported.get(address, (0.0, 0.0))
            self.counts['dropouts'] += 1
        else:
            self._last_reported[address] = (x, y)
        angle = 0.0
        if is_robot and cfg.pair_angle_enabled:
            angle = round((math.degrees(yaw) + cfg.pair_angle_offset_deg) % 360.0, 1)
        stamp_ms = self._device_clock_ms(t, is_robot)
        self._pending.append(SimSample(address, stamp_ms, x, y, z, flags, angle,
                                       t + cfg.latency_s, t))
        self.counts['samples'] += 1
