"""The bundled runs (``bags/``): a metro run, its odometry variant, a high-speed run and a run
with deliberate faults.

Changing anything here changes the bundled bags: regenerate them with ``fst-make-bags`` and
commit them together with the change (tests/sim/test_bag_generator.py compares them byte for
byte).
"""
from __future__ import annotations

from fst_ros.sim.faults import FaultSpec
from fst_ros.sim.kinematics import ProfileBuilder
from fst_ros.sim.runs import RunSpec
from fst_ros.sim.sensors import POSITION_TOPIC, SPEED_TOPIC, PositionSensor, SpeedSensor
from fst_ros.track.layout import Section

__all__ = ['run_specs']


def _underground():
    """Return the metro station-to-station run (stations at 120 m and 1620 m)."""
    profile = (ProfileBuilder(120.0).hold(20.0).change_speed(20.0, 1.0, 0.8)
               .stop_at(1620.0, 1.0, 0.8).hold(20.0).build())
    sections = (Section('fst_underground', 450.0, 1152.0, 450.0),)
    return profile, sections


def run_specs():
    """Return the bundled runs.

    Returns
    -------
    dict of str to fst_ros.sim.runs.RunSpec
        {name: spec} in writing order.
    """
    metro, metro_sections = _underground()
    metro_balises = (120.0, 620.0, 1120.0, 1605.0)
    hs = (ProfileBuilder(20000.0, 290 / 3.6).hold(2.0).change_speed(300 / 3.6, 0.2, 0.3)
          .cruise_to(24800.0).build())
    faulty = (ProfileBuilder(5000.0).hold(10.0).change_speed(60 / 3.6, 1.1, 0.9)
              .stop_at(5900.0, 1.0, 0.9).hold(10.0).build())
    specs = [
        RunSpec('underground_run',
                'metro station-to-station run, 20 s dwell, 0 to 72 km/h, cruise, service '
                'braking (1.0 m/s^2) to the next station, 20 s dwell',
                '2026-03-02T07:30:00Z', metro, metro_sections,
                SpeedSensor(rate_hz=20.0, phase_s=0.0137),
                PositionSensor(rate_hz=25.0, phase_s=0.0311, balises_m=metro_balises),
                seed=1),
        RunSpec('underground_run_odom',
                'the underground run (same profile) as one odometry topic',
                '2026-03-02T07:30:00Z', metro, metro_sections,
                SpeedSensor(rate_hz=10.0),
                PositionSensor(rate_hz=10.0, phase_s=0.0213, balises_m=metro_balises),
                odometry=True, layout_name='underground_run', seed=2),
        RunSpec('high_speed_run',
                'high-speed run entering at 290 km/h, 0.2 m/s^2 to 300 km/h, cruising over '
                '3 km of floating slab',
                '2026-03-02T09:12:00Z', hs,
                (Section('fst_high_speed', 21500.0, 24500.0, 21500.0),),
                SpeedSensor(rate_hz=20.0, phase_s=0.0071, noise_mps=0.05, ticks_per_mps=36.0,
                            scale_error=-0.0003, min_speed_mps=0.1),
                PositionSensor(rate_hz=50.0, phase_s=0.0093, noise_m=0.1, scale_error=-0.0003,
                               balises_m=(21000.0, 22000.0, 23000.0, 24000.0)),
                seed=3),
        RunSpec('faulty_run',
                'short metro run with deliberate faults, 10 s dwell, 0 to 60 km/h, braking '
                'to a stop, 10 s dwell',
                '2026-03-02T16:45:00Z', faulty,
                (Section('fst_faulty', 5030.0, 5870.0, 5030.0),),
                SpeedSensor(rate_hz=20.0, phase_s=0.0137),
                PositionSensor(rate_hz=10.0, phase_s=0.0289, balises_m=(5000.0, 5450.0,
                                                                         5890.0)),
                faults=(
                    FaultSpec('nan', SPEED_TOPIC, 14.0),
                    FaultSpec('nan', SPEED_TOPIC, 14.04),
                    FaultSpec('wrong_frame', SPEED_TOPIC, 18.0, note='map'),
                    FaultSpec('nan', POSITION_TOPIC, 22.0),
                    FaultSpec('out_of_order', SPEED_TOPIC, 30.0, 3),
                    FaultSpec('wrong_frame', POSITION_TOPIC, 33.0, note='map'),
                    FaultSpec('position_jump', POSITION_TOPIC, 36.0, 25.0),
                    FaultSpec('absurd_speed', SPEED_TOPIC, 39.0, 900.0),
                    FaultSpec('nan', SPEED_TOPIC, 41.0),
                    FaultSpec('out_of_order', POSITION_TOPIC, 44.0, 2),
                    FaultSpec('nan', POSITION_TOPIC, 47.5),
                    FaultSpec('gap', '*', 52.0, 2.0),
                    FaultSpec('out_of_order', SPEED_TOPIC, 58.0, 3),
                ),
                seed=4),
    ]
    return {s.name: s for s in specs}
