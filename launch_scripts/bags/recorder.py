"""Parameters of the bag_recorder node (pure: no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass

from launch_scripts.common.paramspec import param


@dataclass(frozen=True)
class RecorderParams:
    """Parameters of the bag_recorder node."""

    output: str = param('', unit='', desc='bag folder to create (empty: bags/runs/<UTC time>_'
                        'record)', source='[est: rosbag2 default naming]')
    topics: tuple[str, ...] = param(('',), unit='', size=-1,
                                    desc="topics to record ('' or empty: every topic of "
                                    'docs/architecture.md §3)', source='[est: record everything]')
    foxglove: str = param('', unit='', desc='serve the recorded topics to Foxglove over a '
                          'WebSocket at [HOST:]PORT as they are recorded (empty: no server; '
                          'HOST defaults to 127.0.0.1)', source='[est: live view off unless '
                          'asked]')
    writers: tuple[str, ...] = param(('',), unit='', size=-1,
                                     desc="'topic=n' per recorded topic: once each "
                                     'subscription has matched n publishers, the recorder '
                                     "reports it is ready (a file in the live runner's counts "
                                     "folder); '' = no report",
                                     source='[est: no message published before it is matched]')
    clock_reliability: str = param('best_effort', unit='', choices=('best_effort', 'reliable'),
                                   desc='QoS reliability of the /clock subscription: '
                                   "'best_effort' matches every publisher (ros2 bag play "
                                   "--clock, bag_player); 'reliable' matches only a reliable "
                                   'one (robot_plant) and gets every tick back that the '
                                   'transport dropped while this process was starved',
                                   source='[est: best effort matches any player; the live '
                                   "runner asks for reliable, its /clock is robot_plant's]")
