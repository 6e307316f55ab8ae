"""The cell's graph, written once: every node, every topic, who feeds whom.

Everything that lists nodes, topics or joint names derives from this module: the runners
(direct, lockstep, live), scenario loading, the recorder's default topic set, the bag
catalogue, the generic node adapter, the ``ros2 run`` tests, the architecture diagram in
``docs/architecture.md`` (:func:`mermaid`). Adding a node is a :class:`NodeSpec` here, a block
next to its core, its node module in ``launch_scripts/ros/nodes/`` and a params file in
``config/`` (``docs/architecture.md``, "Adding a node").

A node's wiring is a pure *block* (``launch_scripts.common.block.Block``) with named ports; the
:class:`NodeSpec` binds each port to a topic. An input is

- ``trigger``: a message on it makes the block compute (and publish) at the message's stamp;
- ``held``: kept by stamp; used at a later computation at ``t`` only if stamped strictly before
  ``t`` (the stamp rule, ``launch_scripts.common.block.Held``);
- ``event``: an on-change message (a program or process event), held like ``held``.

A port may exist only for one value of a parameter of its node (``when``: e.g. the RSI
Ethernet ports with ``rsi.transport: udp``); :meth:`Graph.configured` keeps the ports whose
condition the resolved parameters meet (a scenario's graph, a node's own ports).

A message of a type without a stamp (std_msgs) counts as stamped with the receiving node's sim
time (in a direct run: the sim time of the exchange that published it).

This module is pure data (no rclpy, no cores): any layer may read it. Joint and frame names are
facts of the robot; they are taken from ``fsw_robot_sim.description``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import importlib
from typing import Any, Iterable, Sequence

from fsw_robot_sim.description import JOINT_NAMES

#: Message types whose CDR payload starts with a std_msgs/Header or a builtin Time.
STAMPED_TYPES = frozenset({
    'rosgraph_msgs/msg/Clock', 'sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
    'geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/WrenchStamped',
    'geometry_msgs/msg/Vector3Stamped', 'sensor_msgs/msg/Temperature',
})

ROLES = ('trigger', 'held', 'event')
QOS_KINDS = ('sensor', 'event', 'clock')


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the catalogue.

    Attributes
    ----------
    name : str
        Topic name.
    msgtype : str
        ROS type, e.g. ``sensor_msgs/msg/JointState``.
    qos : str
        QoS kind (``launch_scripts.ros.qos``): ``sensor`` (reliable, depth 100, volatile),
        ``event`` (reliable, depth 1, transient local), ``clock`` (best effort, depth 1).
    period : float or None
        Publish period [s] with the default parameters; None: on change.
    frame : str
        ``header.frame_id`` of a stamped type ('' for JointState, whose names are checked).
    doc : str
        One line: what the message carries, with units.
    sub_qos : str or None
        QoS kind of the subscriptions when it differs from the offered one.
    multi : bool
        Several nodes publish it, each its own part (``/tf_static``, ``/cell/markers``: the ROS
        way for static transforms and marker arrays).
    """

    name: str
    msgtype: str
    qos: str
    period: float | None
    frame: str
    doc: str
    sub_qos: str | None = None
    multi: bool = False

    @property
    def stamped(self) -> bool:
        return self.msgtype in STAMPED_TYPES


#: ``(parameter, value)``: a port that exists only when its node's parameter has that value.
When = tuple[str, str]


def _holds(when: When | None, values: dict[str, Any]) -> bool:
    """Whether a port's condition holds for a node's parameters (a parameter the node leaves
    unset has its default, which no condition names: the default ports need no condition)."""
    return when is None or str(values.get(when[0], '')) == when[1]


@dataclass(frozen=True)
class Input:
    """A block input port bound to a topic, with its role (see the module docstring) and the
    condition it exists under."""

    port: str
    topic: str
    role: str
    when: When | None = None


@dataclass(frozen=True)
class Output:
    """A block output port bound to a topic; ``optional``: published only when a node of the
    run subscribes it (a stream for an optional node); ``when``: the condition it exists
    under."""

    port: str
    topic: str
    optional: bool = False
    when: When | None = None


@dataclass(frozen=True)
class Service:
    """A service of a node: name, type (``std_srvs/srv/SetBool``), the block method it calls."""

    name: str
    srvtype: str
    method: str


@dataclass(frozen=True)
class ParamGroup:
    """A params dataclass a node declares (``module:Class``).

    ``prefix`` is put before its field names in the node's parameters (``robot.``); ``source``
    names the node whose resolved values of the same class a scenario copies into this node
    (one source per fact: the robot description is resolved once, for the plant, and every node
    that needs it takes the same values). ``adapter``: the parameters are the node adapter's
    (``launch_scripts.ros.block_node``), not passed to the block.
    """

    cls: str
    prefix: str = ''
    source: str | None = None
    adapter: bool = False

    def load(self) -> type:
        module, name = self.cls.split(':')
        found: type = getattr(importlib.import_module(module), name)
        return found


#: The adapter's screening of input stamps, a parameter group of every node (``input.*``).
INPUT_PARAMS = ParamGroup('launch_scripts.common.block:InputParams', prefix='input.',
                          adapter=True)
#: The adapter's choice of optional outputs, a parameter group of every node (``output.*``).
OUTPUT_PARAMS = ParamGroup('launch_scripts.common.block:OutputParams', prefix='output.',
                           adapter=True)


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph.

    Attributes
    ----------
    name : str
        Node name (also its params-file section).
    executable : str
        Executable under ``lib/fsw_cell/`` (``ros2 run fsw_cell <executable>``).
    entry : str
        Its console-script target, ``module:function`` (setup.py is checked against it).
    block : str
        Block class, ``module:Class``.
    params : tuple of ParamGroup
        Params dataclasses, in the order the block (or its factory) takes them.
    config : str or None
        Params file in ``config/`` with the node's defaults.
    seeds : tuple of (str, int)
        ``(parameter, offset)``: seeded from the scenario seed plus offset.
    inputs, outputs, services
        Ports bound to topics, services bound to block methods.
    time_master : bool
        Owns sim time (publishes ``/clock``; ``advance()`` runs one exchange).
    optional : bool
        Runs only when a scenario asks for it (``nodes:``; :meth:`Graph.run_graph`).
    factory : str or None
        ``module:function`` that builds the block from the params dataclasses, for a block
        that takes values derived from them in another package (``launch_scripts.graph.wiring``:
        the seam of the program for the process block); None: the block class itself.
    """

    name: str
    executable: str
    entry: str
    block: str
    params: tuple[ParamGroup, ...]
    config: str | None
    inputs: tuple[Input, ...] = ()
    outputs: tuple[Output, ...] = ()
    services: tuple[Service, ...] = ()
    seeds: tuple[tuple[str, int], ...] = ()
    time_master: bool = False
    optional: bool = False
    factory: str | None = None

    def load_block(self) -> type:
        module, name = self.block.split(':')
        found: type = getattr(importlib.import_module(module), name)
        return found

    def new_block(self, params: Sequence[Any]) -> Any:
        """The node's block from its params dataclasses (in the order of :meth:`all_params`;
        the adapter's groups at the end are left out)."""
        make: Any = self.load_block()
        if self.factory is not None:
            module, name = self.factory.split(':')
            make = getattr(importlib.import_module(module), name)
        return make(*params[:len(self.params)])

    def all_params(self) -> tuple[ParamGroup, ...]:
        """The node's parameter groups: its own, the adapter's input screening and optional
        outputs."""
        return self.params + (INPUT_PARAMS, OUTPUT_PARAMS)

    def param_classes(self) -> list[tuple[type, str]]:
        """``(params dataclass, prefix)`` of each parameter group, in order (the block's, then
        the adapter's)."""
        return [(g.load(), g.prefix) for g in self.all_params()]

    def build_block(self, values: dict[str, Any]) -> Any:
        """The node's block from its resolved parameters (unknown keys and bad values raise
        ValueError naming node, key, value and range)."""
        from launch_scripts.common.paramspec import build_many
        params = build_many(self.param_classes(), values, where=self.name)
        return self.new_block(params)

    def configured(self, values: dict[str, Any]) -> NodeSpec:
        """The node with the ports whose condition its parameters ``values`` meet; a port
        whose condition names a parameter the node does not set is left out unless the
        condition is on the parameter's default."""
        values = {**self.defaults(), **values}
        return replace(self, inputs=tuple(i for i in self.inputs if _holds(i.when, values)),
                       outputs=tuple(o for o in self.outputs if _holds(o.when, values)))

    def defaults(self) -> dict[str, Any]:
        """Default value of every parameter a port condition names."""
        ports: list[Input | Output] = [*self.inputs, *self.outputs]
        names = {p.when[0] for p in ports if p.when is not None}
        if not names:
            return {}
        from dataclasses import fields
        out: dict[str, Any] = {}
        for group in self.params:
            for f in fields(group.load()):
                if group.prefix + f.name in names:
                    out[group.prefix + f.name] = f.default
        return out

    def input_topics(self) -> dict[str, Input]:
        return {i.topic: i for i in self.inputs}

    def output_topics(self) -> dict[str, str]:
        """Output port -> topic."""
        return {o.port: o.topic for o in self.outputs}


@dataclass(frozen=True)
class Tool:
    """An executable that is not a node of the cell (recorder, player, the CLI): its
    console-script target and the node it creates (None: a command without a node)."""

    executable: str
    entry: str
    node: str | None = None


@dataclass(frozen=True)
class Graph:
    """Nodes (in the order a direct run lets them react within one exchange) and topics."""

    nodes: tuple[NodeSpec, ...]
    topics: tuple[TopicSpec, ...]
    tools: tuple[Tool, ...] = field(default=())
    #: ``(node, parameter)`` that a scenario's ``program`` sets.
    program: tuple[str, str] = ('trajectory_generator', 'program')
    #: The graph before :meth:`configured` (None: this one).
    base: Graph | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [n.name for n in self.nodes]
        if len(set(names)) != len(names):
            raise ValueError(f'graph: duplicate node names in {names}')
        catalogue = {t.name for t in self.topics}
        multi = {t.name for t in self.topics if t.multi}
        producers: dict[str, str] = {}
        for n in self.nodes:
            for o in n.outputs:
                if o.topic in producers and o.topic not in multi:
                    raise ValueError(f'graph: {o.topic} is published by both '
                                     f'{producers[o.topic]} and {n.name}')
                producers.setdefault(o.topic, n.name)
            for i in n.inputs:
                if i.role not in ROLES:
                    raise ValueError(f'graph: node {n.name} input {i.port}: role {i.role!r} '
                                     f'is not one of {ROLES}')
            for used in [i.topic for i in n.inputs] + [o.topic for o in n.outputs]:
                if used not in catalogue:
                    raise ValueError(f'graph: node {n.name} uses {used}, which is not in the '
                                     'topic catalogue')
        for t in self.topics:
            if t.qos not in QOS_KINDS:
                raise ValueError(f'graph: topic {t.name}: QoS kind {t.qos!r} is not one of '
                                 f'{QOS_KINDS}')
            if t.name not in producers:
                raise ValueError(f'graph: topic {t.name} has no producer')
        if sum(n.time_master for n in self.nodes) != 1:
            raise ValueError('graph: exactly one node must be the time master')

    # --- lookups ---------------------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.nodes)

    def node(self, name: str) -> NodeSpec:
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(f'no node {name!r} in the graph; nodes: {", ".join(self.names)}')

    @property
    def time_master(self) -> NodeSpec:
        return next(n for n in self.nodes if n.time_master)

    def topic(self, name: str) -> TopicSpec:
        for t in self.topics:
            if t.name == name:
                return t
        raise KeyError(f'no topic {name!r} in the catalogue')

    @property
    def catalogue(self) -> dict[str, TopicSpec]:
        return {t.name: t for t in self.topics}

    def producers(self, topic: str) -> list[str]:
        """The nodes that publish ``topic`` (one, unless the topic is ``multi``)."""
        return [n.name for n in self.nodes for o in n.outputs if o.topic == topic]

    def producer(self, topic: str) -> str:
        """The (first) node that publishes ``topic``."""
        return self.producers(topic)[0]

    def consumers(self, topic: str) -> list[tuple[str, Input]]:
        """``(node, input)`` of every subscription of ``topic``, in node order."""
        return [(n.name, i) for n in self.nodes for i in n.inputs if i.topic == topic]

    def required_outputs(self, name: str) -> list[str]:
        """The topics the rest of the graph consumes from node ``name``: what a replacement
        must publish (its outputs only the recorder reads are optional)."""
        return [o.topic for o in self.node(name).outputs
                if any(node != name for node, _ in self.consumers(o.topic))]

    def writers(self, topic: str, replaced: Iterable[str] = ()) -> int:
        """Publishers ``topic`` has in a run: one per producer, a ``replaced`` one only where
        the topic is among what its replacement must publish."""
        gone = set(replaced)
        return sum(p not in gone or topic in self.required_outputs(p)
                   for p in self.producers(topic))

    def executables(self) -> dict[str, str]:
        """Executable -> console-script target, nodes and tools."""
        out = {n.executable: n.entry for n in self.nodes}
        out.update({t.executable: t.entry for t in self.tools})
        return out

    # --- building --------------------------------------------------------------------------

    def run_graph(self, enabled: Iterable[str] = ()) -> Graph:
        """The graph a run uses: every node that is not optional, the optional ones named in
        ``enabled``; inputs whose topic no remaining node publishes and optional outputs that no
        remaining node subscribes are dropped, with the topics nobody publishes any more."""
        wanted = set(enabled)
        unknown = sorted(wanted - {n.name for n in self.nodes if n.optional})
        if unknown:
            optional = [n.name for n in self.nodes if n.optional]
            raise ValueError(f'nodes {unknown} are not optional nodes of the graph; optional: '
                             f'{optional}')
        keep = [n for n in self.nodes if not n.optional or n.name in wanted]
        produced = {o.topic for n in keep for o in n.outputs}
        consumed = {i.topic for n in keep for i in n.inputs if i.topic in produced}
        nodes = tuple(replace(n, inputs=tuple(i for i in n.inputs if i.topic in produced),
                              outputs=tuple(o for o in n.outputs
                                            if not o.optional or o.topic in consumed))
                      for n in keep)
        published = {o.topic for n in nodes for o in n.outputs}
        return replace(self, nodes=nodes,
                       topics=tuple(t for t in self.topics if t.name in published))

    def configured(self, params: dict[str, dict[str, Any]]) -> Graph:
        """The graph for resolved parameters (node -> parameter -> value): each node with the
        ports its parameters call for (:meth:`NodeSpec.configured`), the topics that some
        node still publishes. The unconfigured graph is kept (:attr:`base`), so that a
        configuration can be redone with other parameters."""
        base = self.base or self
        nodes = tuple(n.configured(params.get(n.name, {})) for n in base.nodes)
        published = {o.topic for n in nodes for o in n.outputs}
        nodes = tuple(replace(n, inputs=tuple(i for i in n.inputs if i.topic in published))
                      for n in nodes)
        return replace(base, nodes=nodes,
                       topics=tuple(t for t in base.topics if t.name in published), base=base)

    def with_node(self, node: NodeSpec, topics: Iterable[TopicSpec] = (), *,
                  after: str | None = None) -> Graph:
        """This graph plus ``node`` (placed after node ``after``, default last) and its new
        topics."""
        nodes = list(self.nodes)
        at = len(nodes) if after is None else self.names.index(after) + 1
        nodes.insert(at, node)
        return replace(self, nodes=tuple(nodes), topics=self.topics + tuple(topics))


def codec(topic: TopicSpec) -> Any:
    """The :class:`~launch_scripts.common.codec.Codec` of a catalogue topic (its type, frame
    and, for JointState, the robot's joint names)."""
    from launch_scripts.common.codec import Codec
    names = JOINT_NAMES if topic.msgtype == 'sensor_msgs/msg/JointState' else ()
    return Codec(topic.msgtype, topic=topic.name, frame=topic.frame, names=names)


def mermaid(graph: Graph) -> str:
    """A Mermaid flowchart of ``graph``: one box per node, one edge per subscription, labelled
    with the topic (and the condition of a conditional input); held and event inputs are
    dashed (they never trigger a computation)."""
    lines = ['flowchart LR']
    for n in graph.nodes:
        lines.append(f'  {n.name}["{n.name}"]')
    for n in graph.nodes:
        for i in n.inputs:
            arrow = '-->' if i.role == 'trigger' else '-.->'
            label = i.topic if i.when is None else f'{i.topic} ({i.when[0]}: {i.when[1]})'
            for src in graph.producers(i.topic):
                lines.append(f'  {src} {arrow}|{label}| {n.name}')
    return '\n'.join(lines) + '\n'


def _t(name: str, msgtype: str, qos: str, period: float | None, frame: str, doc: str,
       sub_qos: str | None = None, multi: bool = False) -> TopicSpec:
    return TopicSpec(name, msgtype, qos, period, frame, doc, sub_qos, multi)


_EX = 0.004   # exchange period [s] (robot_plant.exchange_period default)
_RSI = 0.004  # RSI cycle [s] (force_controller.rsi_period default)
_CMD = 0.004  # command cycle [s]: IPO_FAST while RSI runs

TOPICS: tuple[TopicSpec, ...] = (
    # In the order of the bags' channels (a channel id is part of every message record).
    _t('/clock', 'rosgraph_msgs/msg/Clock', 'sensor', _EX, '',
       "sim time, offered reliable; subscribed best effort so that a bag player's clock "
       'matches too', sub_qos='clock'),
    _t('/joint_command', 'sensor_msgs/msg/JointState', 'sensor', _CMD, '',
       'IPO setpoint: position [rad], velocity [rad/s]'),
    _t('/joint_states', 'sensor_msgs/msg/JointState', 'sensor', _EX, '',
       'link side: position [rad], velocity [rad/s], effort = joint torque [N*m]'),
    _t('/motor_states', 'sensor_msgs/msg/JointState', 'sensor', _EX, '',
       'motor side in joint units: position [rad], velocity [rad/s], motor torque [N*m]'),
    _t('/tcp_pose', 'geometry_msgs/msg/PoseStamped', 'sensor', _EX, 'world',
       'actual (deflected) TCP pose [m, unit quaternion]'),
    _t('/tcp_twist', 'geometry_msgs/msg/TwistStamped', 'sensor', _EX, 'world',
       'TCP twist [m/s, rad/s]'),
    _t('/tcp_pose_nominal', 'geometry_msgs/msg/PoseStamped', 'sensor', _EX, 'world',
       'rigid FK of the motor angles: the pose the controller believes [m]'),
    _t('/tcp_pose_programmed', 'geometry_msgs/msg/PoseStamped', 'sensor', _CMD, 'world',
       'programmed TCP pose without the RSI correction: the reference of path deviation [m]'),
    _t('/fsw/wrench', 'geometry_msgs/msg/WrenchStamped', 'sensor', _EX, 'tool',
       'wrench the process exerts on the tool, about the pin tip [N, N*m]'),
    _t('/fsw/contact_jacobian', 'std_msgs/msg/Float64MultiArray', 'sensor', _EX, '',
       '[k_d N/m, c_d N*s/m, n_x, n_y, n_z, stamp_ns]: local linearisation of the axial force'),
    _t('/fsw/plunge_depth', 'std_msgs/msg/Float64', 'sensor', _EX, '',
       'true plunge depth [m], > 0 inside the material'),
    _t('/fsw/plunge_depth_nominal', 'std_msgs/msg/Float64', 'sensor', _EX, '',
       'plunge depth from the nominal (motor-side) pose [m]'),
    _t('/fsw/plunge_depth_compensated', 'std_msgs/msg/Float64', 'sensor', _EX, '',
       'nominal plunge depth corrected by the robot compliance [m]'),
    _t('/fsw/phase', 'std_msgs/msg/String', 'event', None, '',
       'approach, plunge, dwell, weld, retract, done'),
    _t('/fsw/fault', 'std_msgs/msg/String', 'event', None, '',
       'latched process fault text (e.g. plunge through)'),
    _t('/fsw/tool_temperature', 'sensor_msgs/msg/Temperature', 'sensor', _EX, 'tool',
       'tool temperature [degC]'),
    _t('/fsw/spindle_speed', 'std_msgs/msg/Float64', 'event', None, '', 'spindle speed [rad/s]'),
    _t('/fsw/force_control_enable', 'std_msgs/msg/Bool', 'event', None, '',
       'program event: force control on/off'),
    _t('/ft_sensor/wrench', 'geometry_msgs/msg/WrenchStamped', 'sensor', _EX, 'ft_sensor',
       'measured wrench on the tool (noise, bias, filter) [N, N*m]'),
    _t('/fsw/force_reference', 'std_msgs/msg/Float64', 'event', None, '',
       'axial force reference [N]'),
    _t('/rsi/correction', 'geometry_msgs/msg/Vector3Stamped', 'sensor', _RSI, 'tool',
       'absolute TCP offset [m] in the tool frame'),
    _t('/force_controller/state', 'std_msgs/msg/String', 'sensor', _RSI, '',
       'JSON: law, mode, fault, saturation, counters'),
    # Deflection compensation (the optional deflection_compensator node).
    _t('/deflection/correction', 'geometry_msgs/msg/Vector3Stamped', 'sensor', _EX, 'tool',
       'online deflection compensation [m] in the tool x-y plane (z = 0)'),
    _t('/tcp_offset_programmed', 'geometry_msgs/msg/Vector3Stamped', 'sensor', _CMD, 'tool',
       'pre-deformation the program applies [m, tool x-y] (offline compensation)'),
    # Visualisation (RViz, Foxglove): the URDF once, the TF tree, the cell's markers.
    _t('/robot_description', 'std_msgs/msg/String', 'event', None, '',
       'URDF generated from the robot description, once (as robot_state_publisher offers it)'),
    _t('/tf_static', 'tf2_msgs/msg/TFMessage', 'event', None, '',
       'once: world->base_link, flange->ft_sensor->tool (robot_plant); world->workpiece '
       '(fsw_process)', multi=True),
    _t('/tf', 'tf2_msgs/msg/TFMessage', 'sensor', 0.02, '',
       'base_link->link1..link6->flange from the link-side joint angles (tf_period)'),
    _t('/cell/markers', 'visualization_msgs/msg/MarkerArray', 'sensor', 0.1, '',
       'plate, programmed seam, tool path, axial-force arrow, plunge depth text '
       '(fsw_process, marker period)', multi=True),
    # KUKA RSI Ethernet (trajectory_generator rsi.transport: udp): what the robot applied.
    _t('/rsi/krc/correction', 'geometry_msgs/msg/Vector3Stamped', 'sensor', _RSI, 'tool',
       'rsi.transport udp: the RSI correction the simulated KRC took from the replies (mode, '
       "HOLDON, POSCORR), in the tool frame [m], before the generator's own bounds"),
    _t('/rsi/krc/state', 'std_msgs/msg/String', 'sensor', _RSI, '',
       'rsi.transport udp: JSON per RSI cycle: IPOC, telegrams sent, replies taken, late '
       '(Delay), refused by reason, correction [mm, deg], axis correction [deg], stop'),
)

CELL = Graph(
    nodes=(
        NodeSpec(
            name='robot_plant', executable='robot_plant',
            entry='launch_scripts.ros.nodes.plant_node:main',
            block='fsw_robot_sim.plant_block:PlantBlock',
            params=(ParamGroup('fsw_robot_sim.description:RobotParams'),
                    ParamGroup('fsw_robot_sim.plant_types:PlantParams'),
                    ParamGroup('fsw_robot_sim.plant_types:PlantNodeParams'),
                    ParamGroup('fsw_robot_sim.structure:StructureParams', prefix='structure.')),
            config='robot_kr500_2mt.yaml', seeds=(('ft_seed', 0),), time_master=True,
            inputs=(Input('command', '/joint_command', 'held'),
                    Input('wrench', '/fsw/wrench', 'held'),
                    Input('contact_jacobian', '/fsw/contact_jacobian', 'held')),
            outputs=(Output('clock', '/clock'), Output('joint_states', '/joint_states'),
                     Output('motor_states', '/motor_states'), Output('tcp_pose', '/tcp_pose'),
                     Output('tcp_pose_nominal', '/tcp_pose_nominal'),
                     Output('tcp_twist', '/tcp_twist'),
                     Output('ft_wrench', '/ft_sensor/wrench'),
                     Output('robot_description', '/robot_description'),
                     Output('tf_static', '/tf_static'), Output('tf', '/tf'))),
        NodeSpec(
            name='fsw_process', executable='fsw_process',
            entry='launch_scripts.ros.nodes.process_node:main',
            block='fsw_process_model.process_block:ProcessBlock',
            factory='launch_scripts.graph.wiring:process_block',
            params=(ParamGroup('fsw_process_model.params:ProcessParams'),
                    ParamGroup('fsw_process_model.markers:MarkerParams', prefix='markers.'),
                    ParamGroup('fsw_robot_sim.trajectory_params:TrajectoryNodeParams',
                               prefix='trajectory.', source='trajectory_generator')),
            config='process_aa6061.yaml', seeds=(('seed', 1),),
            inputs=(Input('tcp_pose', '/tcp_pose', 'trigger'),
                    Input('tcp_twist', '/tcp_twist', 'trigger'),
                    Input('tcp_pose_nominal', '/tcp_pose_nominal', 'trigger'),
                    Input('spindle_speed', '/fsw/spindle_speed', 'event')),
            outputs=(Output('wrench', '/fsw/wrench'),
                     Output('contact_jacobian', '/fsw/contact_jacobian'),
                     Output('plunge_depth', '/fsw/plunge_depth'),
                     Output('tool_temperature', '/fsw/tool_temperature'),
                     Output('plunge_depth_nominal', '/fsw/plunge_depth_nominal'),
                     Output('plunge_depth_compensated', '/fsw/plunge_depth_compensated'),
                     Output('phase', '/fsw/phase'), Output('fault', '/fsw/fault'),
                     Output('tf_static', '/tf_static'), Output('markers', '/cell/markers'))),
        NodeSpec(
            name='force_controller', executable='force_controller',
            entry='launch_scripts.ros.nodes.controller_node:main',
            block='fsw_force_controller.controller_block:ControllerBlock',
            params=(ParamGroup('fsw_force_controller.law:ControllerParams'),
                    ParamGroup('fsw_force_controller.design:DesignSpec'),
                    ParamGroup('fsw_force_controller.loop_model:LoopParams'),
                    ParamGroup('fsw_force_controller.rsi_client:RsiClientParams',
                               prefix='rsi.')),
            config='force_controller.yaml',
            inputs=(Input('ft_wrench', '/ft_sensor/wrench', 'trigger',
                          when=('rsi.transport', 'topic')),
                    Input('clock', '/clock', 'trigger'),
                    Input('force_reference', '/fsw/force_reference', 'event'),
                    Input('enable', '/fsw/force_control_enable', 'event'),
                    Input('fault', '/fsw/fault', 'event')),
            outputs=(Output('correction', '/rsi/correction'),
                     Output('state', '/force_controller/state')),
            services=(Service('/force_controller/enable', 'std_srvs/srv/SetBool',
                              'set_enabled'),)),
        NodeSpec(
            name='trajectory_generator', executable='trajectory_generator',
            entry='launch_scripts.ros.nodes.trajectory_node:main',
            block='fsw_robot_sim.trajectory_block:TrajectoryBlock',
            params=(ParamGroup('fsw_robot_sim.description:RobotParams', prefix='robot.',
                               source='robot_plant'),
                    ParamGroup('fsw_robot_sim.trajectory_params:TrajectoryParams'),
                    ParamGroup('fsw_robot_sim.trajectory_params:TrajectoryNodeParams'),
                    ParamGroup('fsw_robot_sim.rsi:RsiParams', prefix='rsi.')),
            config='trajectory_generator.yaml',
            inputs=(Input('clock', '/clock', 'trigger'),
                    Input('correction', '/rsi/correction', 'held',
                          when=('rsi.transport', 'topic')),
                    Input('motor_states', '/motor_states', 'held'),
                    Input('compensation', '/deflection/correction', 'held'),
                    Input('ft_wrench', '/ft_sensor/wrench', 'held', when=('rsi.transport', 'udp')),
                    Input('tcp_pose_nominal', '/tcp_pose_nominal', 'held',
                          when=('rsi.transport', 'udp'))),
            outputs=(Output('joint_command', '/joint_command'),
                     Output('tcp_pose_programmed', '/tcp_pose_programmed'),
                     Output('offset', '/tcp_offset_programmed', optional=True),
                     Output('spindle_speed', '/fsw/spindle_speed'),
                     Output('force_reference', '/fsw/force_reference'),
                     Output('force_control', '/fsw/force_control_enable'),
                     Output('rsi_correction', '/rsi/krc/correction',
                            when=('rsi.transport', 'udp')),
                     Output('rsi_state', '/rsi/krc/state', when=('rsi.transport', 'udp'))),
            services=(Service('/trajectory_generator/start', 'std_srvs/srv/Trigger',
                              'start_program'),)),
        NodeSpec(
            name='deflection_compensator', executable='deflection_compensator',
            entry='launch_scripts.ros.nodes.deflection_node:main',
            block='fsw_robot_sim.deflection_block:DeflectionBlock',
            params=(ParamGroup('fsw_robot_sim.description:RobotParams', prefix='robot.',
                               source='robot_plant'),
                    ParamGroup('fsw_robot_sim.deflection:CompensatorParams')),
            config='deflection_compensator.yaml', optional=True,
            inputs=(Input('ft_wrench', '/ft_sensor/wrench', 'trigger'),
                    Input('joint_states', '/joint_states', 'trigger'),
                    Input('motor_states', '/motor_states', 'trigger'),
                    Input('tcp_pose_programmed', '/tcp_pose_programmed', 'held'),
                    Input('offset', '/tcp_offset_programmed', 'held')),
            outputs=(Output('correction', '/deflection/correction'),)),
    ),
    topics=TOPICS,
    tools=(Tool('bag_recorder', 'launch_scripts.ros.nodes.recorder_node:main', 'bag_recorder'),
           Tool('bag_player', 'launch_scripts.ros.nodes.player_node:main', 'bag_player'),
           Tool('fsw-cell', 'launch_scripts.app.cli:main')),
)

__all__ = ['CELL', 'codec', 'Graph', 'Input', 'JOINT_NAMES', 'NodeSpec', 'Output', 'ParamGroup',
           'Service', 'STAMPED_TYPES', 'TOPICS', 'TopicSpec', 'Tool', 'mermaid']
