"""Foreign wheel reports, converted to the canonical ``sensor_msgs/msg/JointState``.

Real vehicles log wheel speeds in their own message types, for example
Dataspeed's ``dbw_ford_msgs/msg/WheelSpeedReport`` (one float field per
wheel, rad/s) or ``dbw_ford_msgs/msg/WheelPositionReport`` (one int16 encoder
counter per wheel). A YAML mapping (``config/wheel_speed_mappings.yaml``)
says, per message type, which field is which wheel, what unit it has and
where the measurement stamp is; this module validates such a mapping against
the type's definition in the type store and converts messages with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from rosbags.interfaces import Nodetype

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.typestore import make_typestore
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.paramfile import read_yaml
from tirefriction_ros.interfaces import JOINT_STATE, NS_PER_S, ns_to_stamp, stamp_to_ns
from tirefriction_ros.resources import find_share, share_candidates

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping, Sequence

    from numpy.typing import NDArray

DEFAULT_MAPPINGS = 'config/wheel_speed_mappings.yaml'
TIME = 'builtin_interfaces/msg/Time'

# bits of the integer field types a counter may have
_INTEGER_BITS = {
    'byte': 8, 'char': 8, 'int8': 8, 'uint8': 8, 'int16': 16, 'uint16': 16,
    'int32': 32, 'uint32': 32, 'int64': 64, 'uint64': 64,
}
_FLOAT_TYPES = {'float32', 'float64'}


class WheelKind(Enum):
    """What the fields of a foreign wheel report hold."""

    #: wheel angular speeds
    SPEED = 'speed'
    #: encoder counters that roll over at the width of their integer type
    TICKS = 'ticks'


@dataclass(frozen=True)
class WheelMapping:
    """How one foreign message type maps to the canonical JointState.

    Attributes
    ----------
    msgtype : str
        The foreign type, e.g. ``'dbw_ford_msgs/msg/WheelSpeedReport'``.
    names : tuple of str
        Canonical wheel names, in output order.
    fields : tuple of str
        The message field of each wheel in `names`.
    kind : WheelKind
        Speeds or encoder counts.
    scale : float
        SPEED: rad/s per unit of the field. TICKS: factor on the counts.
    ticks_per_rev : float or None
        TICKS: counts per wheel revolution; None for SPEED.
    counter_bits : int
        TICKS: width of the counters' integer type, bits; 0 for SPEED.
    stamp : str
        Dotted path of the ``builtin_interfaces/Time`` field with the
        measurement time, e.g. ``'header.stamp'``.
    """

    msgtype: str
    names: tuple[str, ...]
    fields: tuple[str, ...]
    kind: WheelKind
    scale: float
    ticks_per_rev: float | None
    counter_bits: int
    stamp: str

    @property
    def rad_per_count(self) -> float:
        """TICKS: wheel angle per count, rad; NaN for SPEED."""
        if self.ticks_per_rev is None:
            return math.nan
        return self.scale * 2.0 * math.pi / self.ticks_per_rev

    def report(
        self, header: Any, names: Sequence[str], omega_radps: NDArray[np.float64]
    ) -> Any:
        """The foreign message that converts back to the given speeds: the reverse mapping.

        Parameters
        ----------
        header : object
            The message's ``std_msgs/msg/Header`` (rosbags type), at `stamp`.
        names : sequence of str
            Wheel names of the columns of ``omega_radps``; must hold every
            wheel of the mapping.
        omega_radps : ndarray, shape (len(names),)
            Wheel angular speeds, rad/s.

        Returns
        -------
        object
            A rosbags message of type `msgtype`, each wheel's field set to its
            speed divided by `scale` (rounded to the field's type on writing).

        Raises
        ------
        ValueError
            If the mapping is of tick counters (their counts depend on the
            whole history), its stamp is not ``header.stamp``, the type has
            fields besides the header and the wheels, or a wheel is missing
            from ``names``.
        """
        others = sorted(
            {name for name, _ in make_typestore().fielddefs[self.msgtype][1]}
            - {'header', *self.fields}
        )
        if others:
            msg = f'{self.msgtype}: cannot write its fields {others!r}, which map to no wheel'
            raise ValueError(msg)
        if self.kind is not WheelKind.SPEED or self.stamp != 'header.stamp':
            msg = (f'{self.msgtype}: only speed reports stamped at header.stamp can be '
                   f'written, not kind {self.kind.value!r} stamped at {self.stamp!r}')
            raise ValueError(msg)
        missing = sorted(set(self.names) - set(names))
        if missing:
            msg = f'{self.msgtype}: names {list(names)!r} lack the wheels {missing!r}'
            raise ValueError(msg)
        column = {name: i for i, name in enumerate(names)}
        values = {
            field: float(omega_radps[column[name]]) / self.scale
            for name, field in zip(self.names, self.fields, strict=True)
        }
        return make_typestore().types[self.msgtype](header=header, **values)


class WheelSample(NamedTuple):
    """One foreign message in canonical form.

    Attributes
    ----------
    stamp_ns : int
        Measurement time, ns.
    names : tuple of str
        Canonical wheel names.
    velocity : ndarray, shape (n_wheels,) or (0,)
        Wheel angular speeds, rad/s; empty where not known yet (the first
        message of a tick counter, or a stamp that does not advance).
    position : ndarray, shape (n_wheels,) or (0,)
        Wheel angles, rad: the counters times rad per count, unwrapped from
        the stream's first message on; empty for speed reports.
    """

    stamp_ns: int
    names: tuple[str, ...]
    velocity: NDArray[np.float64]
    position: NDArray[np.float64]


def _field_type(msgtype: str, path: str) -> tuple[int, Any]:
    """Return the (Nodetype, detail) of the dotted field ``path`` of ``msgtype``.

    Raises
    ------
    KeyError
        If ``msgtype`` has no such field.
    """
    fielddefs = make_typestore().fielddefs
    node: tuple[int, Any] = (Nodetype.NAME, msgtype)
    for part in path.split('.'):
        if node[0] != Nodetype.NAME or node[1] not in fielddefs:
            raise KeyError(path)
        node = dict(fielddefs[node[1]][1])[part]
    return node


def _wheels(
    where: str, msgtype: str, kind: WheelKind, wheels: Any
) -> tuple[tuple[str, ...], tuple[str, ...], int]:
    """Validate ``wheels:``; return the names, their fields and the counter width, bits."""
    if not isinstance(wheels, dict) or not wheels:
        msg = f'{where}.wheels must map wheel names to fields, got {wheels!r}'
        raise ConfigError(msg)
    names = tuple(str(n) for n in wheels)
    fields = tuple(str(f) for f in wheels.values())
    if len(set(fields)) < len(fields):
        msg = f'{where}.wheels: two wheels read the same field: {wheels!r}'
        raise ConfigError(msg)
    allowed = set(_INTEGER_BITS) | (_FLOAT_TYPES if kind is WheelKind.SPEED else set())
    types = []
    for name, field in zip(names, fields, strict=True):
        try:
            node, detail = _field_type(msgtype, field)
        except KeyError:
            msg = f'{where}.wheels.{name}: {msgtype} has no field {field!r}'
            raise ConfigError(msg) from None
        if node != Nodetype.BASE or detail[0] not in allowed:
            msg = f'{where}.wheels.{name}: {field!r} is not a {kind.value} field: {detail!r}'
            raise ConfigError(msg)
        types.append(detail[0])
    if kind is WheelKind.SPEED:
        return names, fields, 0
    if len(set(types)) > 1:
        msg = f'{where}.wheels: tick counters of mixed types {sorted(set(types))!r}'
        raise ConfigError(msg)
    return names, fields, _INTEGER_BITS[types[0]]


def _mapping(msgtype: str, tree: Any, source: str) -> WheelMapping:
    where = f'{source}: mappings.{msgtype}'
    store = make_typestore()
    if msgtype not in store.fielddefs:
        msg = f'{where}: unknown message type; add its .msg under msg_defs/<package>/msg/'
        raise ConfigError(msg)
    if not isinstance(tree, dict):
        msg = f'{where}: must be a mapping, got {tree!r}'
        raise ConfigError(msg)
    unknown = sorted(set(tree) - {'kind', 'wheels', 'scale', 'ticks_per_rev', 'stamp'})
    if unknown:
        msg = f'{where}: unknown keys {unknown!r}'
        raise ConfigError(msg)
    try:
        kind = WheelKind(tree.get('kind'))
    except ValueError:
        msg = f"{where}.kind must be 'speed' or 'ticks', got {tree.get('kind')!r}"
        raise ConfigError(msg) from None
    names, fields, bits = _wheels(where, msgtype, kind, tree.get('wheels'))
    try:
        scale = float(tree.get('scale', 1.0))
    except (TypeError, ValueError):
        scale = math.nan
    if not math.isfinite(scale) or scale == 0.0:
        msg = f"{where}.scale must be a finite non-zero number, got {tree.get('scale')!r}"
        raise ConfigError(msg)
    ticks = tree.get('ticks_per_rev')
    if kind is WheelKind.TICKS:
        positive = (isinstance(ticks, (int, float)) and not isinstance(ticks, bool)
                    and math.isfinite(ticks) and ticks > 0)
        if not positive:
            msg = f'{where}.ticks_per_rev must be a positive number for ticks, got {ticks!r}'
            raise ConfigError(msg)
    elif ticks is not None:
        msg = f'{where}.ticks_per_rev is only for kind ticks, got {ticks!r}'
        raise ConfigError(msg)
    stamp = str(tree.get('stamp', 'header.stamp'))
    try:
        stamp_node = _field_type(msgtype, stamp)
    except KeyError:
        stamp_node = (Nodetype.BASE, None)
    if stamp_node != (Nodetype.NAME, TIME):
        msg = f'{where}.stamp: {stamp!r} is not a {TIME} field of {msgtype}'
        raise ConfigError(msg)
    return WheelMapping(
        msgtype=msgtype,
        names=names,
        fields=fields,
        kind=kind,
        scale=scale,
        ticks_per_rev=None if ticks is None else float(ticks),
        counter_bits=bits,
        stamp=stamp,
    )


def mappings_from_dict(tree: Any, *, source: str = 'mapping') -> dict[str, WheelMapping]:
    """Validate a wheel-report mapping document.

    Parameters
    ----------
    tree : mapping
        ``{'mappings': {msgtype: {kind, wheels, scale, ticks_per_rev, stamp}}}``,
        as in ``config/wheel_speed_mappings.yaml``.
    source : str, optional
        Where the document comes from, for error messages; default 'mapping'.

    Returns
    -------
    dict of str to WheelMapping
        Keyed by message type.

    Raises
    ------
    ConfigError
        On an unknown message type or key, a field the type does not have or
        of the wrong kind, a zero or non-finite scale, a missing or misplaced
        ``ticks_per_rev``, or a stamp that is not a ``builtin_interfaces/Time``.
    """
    mappings = tree.get('mappings') if isinstance(tree, dict) else None
    if not isinstance(mappings, dict) or not mappings:
        msg = f"{source}: expected a non-empty 'mappings:' section, got {tree!r}"
        raise ConfigError(msg)
    return {str(t): _mapping(str(t), spec, source) for t, spec in mappings.items()}


def default_mappings_path() -> Path:
    """The shipped ``config/wheel_speed_mappings.yaml``, from the source tree or share."""
    found = find_share(DEFAULT_MAPPINGS)
    if found is None:
        looked = [str(p) for p in share_candidates(DEFAULT_MAPPINGS)]
        msg = f'the wheel-speed mapping is not installed; looked in {looked!r}'
        raise ConfigError(msg)
    return found


def load_wheel_mappings(path: Path | None = None) -> dict[str, WheelMapping]:
    """Read and validate a wheel-report mapping file.

    Parameters
    ----------
    path : pathlib.Path, optional
        A YAML file; None by default: the shipped mapping.

    Returns
    -------
    dict of str to WheelMapping
        Keyed by message type.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable or invalid (see `mappings_from_dict`).
    """
    path = default_mappings_path() if path is None else Path(path)
    try:
        stat = path.stat()
        key: tuple[str, int, int] | None = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    except OSError:
        key = None  # read_yaml words the error
    cached = _MAPPINGS.get(key) if key is not None else None
    if cached is None:
        cached = mappings_from_dict(read_yaml(path, 'wheel-speed mapping'), source=str(path))
        if key is not None:
            _MAPPINGS.clear()  # the file changed, or another one: keep only the latest
            _MAPPINGS[key] = cached
    return dict(cached)


#: The last mapping file read, by (path, mtime, size): every bag of a fleet reads it.
_MAPPINGS: dict[tuple[str, int, int], dict[str, WheelMapping]] = {}


def find_mapping(mappings: Mapping[str, WheelMapping], msgtype: str) -> WheelMapping:
    """The mapping of ``msgtype``.

    Raises
    ------
    BagFormatError
        If ``msgtype`` has none: the bag's wheel speeds cannot be read.
    """
    if msgtype not in mappings:
        msg = (f'wheel speeds of type {msgtype!r} have no mapping; mapped types are '
               f'{sorted(mappings)!r} (see {DEFAULT_MAPPINGS})')
        raise BagFormatError(msg)
    return mappings[msgtype]


def _attribute(message: Any, path: str) -> Any:
    for part in path.split('.'):
        message = getattr(message, part)
    return message


class WheelConverter:
    r"""Convert the successive messages of one foreign wheel-report stream.

    Speed reports convert one by one. Tick counters are unwrapped across
    messages into cumulative angles, and the speed is their backward
    difference over the stamps, stamped at the later message.

    Parameters
    ----------
    mapping : WheelMapping
        The stream's mapping.

    Notes
    -----
    For tick counters of width :math:`b` bits the count step is taken modulo
    :math:`2^b` into :math:`[-2^{b-1}, 2^{b-1})`, which undoes a roll-over as
    long as a wheel turns less than half a counter period between messages.
    With :math:`\phi = \mathrm{scale}\, 2\pi / \mathrm{ticks\_per\_rev}`
    rad per count,

    .. math:: \omega_k = \phi \frac{n_k - n_{k-1}}{t_k - t_{k-1}}

    Examples
    --------
    >>> from types import SimpleNamespace as M
    >>> mapping = load_wheel_mappings()['dbw_ford_msgs/msg/WheelPositionReport']
    >>> conv = WheelConverter(mapping)
    >>> def report(sec, counts):
    ...     stamp = M(sec=sec, nanosec=0)
    ...     fl, fr, rl, rr = counts
    ...     return M(header=M(stamp=stamp), front_left=fl, front_right=fr,
    ...              rear_left=rl, rear_right=rr)
    >>> conv.convert(report(1, [32700, 0, 0, 0])).velocity.size
    0
    >>> float(conv.convert(report(2, [-32700, 0, 0, 0])).velocity[0] / mapping.rad_per_count)
    136.0
    """

    def __init__(self, mapping: WheelMapping) -> None:
        self.mapping = mapping
        self._raw: NDArray[np.int64] | None = None
        self._counts = np.zeros(len(mapping.names), dtype=np.int64)
        self._stamp_ns = 0

    def _angles(self, counts: NDArray[np.int64]) -> NDArray[np.float64]:
        """Cumulative wheel angles of unwrapped counts, rad."""
        return (counts * self.mapping.rad_per_count).astype(np.float64)

    def convert(self, message: Any) -> WheelSample:
        """Convert one decoded message of the mapped type.

        Parameters
        ----------
        message : object
            A decoded message (rosbags, mcap or rclpy); fields are read by name.

        Returns
        -------
        WheelSample
            The canonical form; see `WheelSample` for when velocity is empty.
        """
        m = self.mapping
        stamp = _attribute(message, m.stamp)
        stamp_ns = stamp_to_ns(stamp.sec, stamp.nanosec)
        values = [_attribute(message, f) for f in m.fields]
        empty = np.zeros(0, dtype=np.float64)
        if m.kind is WheelKind.SPEED:
            return WheelSample(stamp_ns, m.names, m.scale * np.array(values, np.float64), empty)
        raw = np.array(values, dtype=np.int64)
        velocity = empty
        if self._raw is None:
            counts = raw
        else:
            half = 1 << (m.counter_bits - 1)
            # step modulo the counter period, into [-half, half): undoes a roll-over
            counts = self._counts + (raw - self._raw + half) % (2 * half) - half
            dt_ns = stamp_ns - self._stamp_ns
            if dt_ns <= 0:
                # no time has passed: no speed, and the last good sample stays the reference
                return WheelSample(stamp_ns, m.names, empty, self._angles(counts))
            # omega = phi (n_k - n_k-1) / (t_k - t_k-1)
            velocity = ((counts - self._counts) * m.rad_per_count * (NS_PER_S / dt_ns)).astype(
                np.float64
            )
        self._raw, self._counts, self._stamp_ns = raw, counts, stamp_ns
        return WheelSample(stamp_ns, m.names, velocity, self._angles(counts))

    def joint_state(self, message: Any) -> Any | None:
        """Convert one decoded message to a canonical JointState, if it gives speeds.

        Returns
        -------
        object or None
            A rosbags ``sensor_msgs/msg/JointState`` of the project's type
            store (velocity in rad/s, position for tick counters, the source
            header's frame kept), or None where `convert` gives no velocity.
        """
        sample = self.convert(message)
        if not sample.velocity.size:
            return None
        store = make_typestore()
        sec, nanosec = ns_to_stamp(sample.stamp_ns)
        header = store.types['std_msgs/msg/Header'](
            stamp=store.types[TIME](sec=sec, nanosec=nanosec),
            frame_id=str(getattr(getattr(message, 'header', None), 'frame_id', '')),
        )
        return store.types[JOINT_STATE](
            header=header,
            name=list(sample.names),
            position=np.ascontiguousarray(sample.position, dtype=np.float64),
            velocity=np.ascontiguousarray(sample.velocity, dtype=np.float64),
            effort=np.zeros(0, dtype=np.float64),
        )


def to_joint_states(
    mappings: Mapping[str, WheelMapping], msgtype: str, messages: Iterable[Any]
) -> list[Any]:
    """Convert a stream of foreign wheel reports to JointStates with speeds.

    Parameters
    ----------
    mappings : mapping of str to WheelMapping
        From `load_wheel_mappings`.
    msgtype : str
        Type of ``messages``.
    messages : iterable of object
        Decoded messages, in stream order.

    Returns
    -------
    list of object
        rosbags ``sensor_msgs/msg/JointState`` messages, one per message with
        a known speed (a tick stream's first message has none); the source
        header's frame is kept.

    Raises
    ------
    BagFormatError
        If ``msgtype`` has no mapping.
    """
    converter = WheelConverter(find_mapping(mappings, msgtype))
    states = (converter.joint_state(message) for message in messages)
    return [state for state in states if state is not None]
