"""The rosbags type store: ROS 2 Jazzy plus the project's own message definitions."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.resources import find_share, share_candidates

if TYPE_CHECKING:
    from pathlib import Path

    from rosbags.interfaces.typing import Typesdict
    from rosbags.typesys.store import Typestore

def msg_defs_dir() -> Path:
    """Directory holding the project's ``.msg`` files.

    Returns
    -------
    pathlib.Path
        The first existing of ``msg_defs/`` in the source tree, in
        ``<sys.prefix>/share/tirefriction_ros`` and in the package's ament
        share directory.

    Raises
    ------
    BagFormatError
        If none of these exists.
    """
    found = find_share('msg_defs')
    if found is None or not found.is_dir():
        looked = [str(p) for p in share_candidates('msg_defs')]
        msg = f'no msg_defs directory found; looked in {looked!r}'
        raise BagFormatError(msg)
    return found


@functools.cache
def make_typestore() -> Typestore:
    """Type store of ROS 2 Jazzy with every ``msg_defs/<pkg>/msg/<Name>.msg`` added.

    The store is built once and shared; do not register further types in it.

    Returns
    -------
    rosbags.typesys.store.Typestore
        Knows the standard Jazzy messages and e.g. ``tirefriction_ros/msg/RoadEstimate``.

    Raises
    ------
    BagFormatError
        If ``msg_defs/`` is not found.

    Examples
    --------
    >>> 'tirefriction_ros/msg/RoadEstimate' in make_typestore().types
    True
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types: Typesdict = {}
    for path in sorted(msg_defs_dir().glob('*/msg/*.msg')):
        name = f'{path.parents[1].name}/msg/{path.stem}'
        types.update(get_types_from_msg(path.read_text(encoding='utf-8'), name))
    store.register(types)
    return store
